"""Standard-normal draws for the exploration noise, half the hashing of ``jax.random.normal``.

``jax.random.normal`` (threefry keys, ``jax_threefry_partitionable`` on, JAX's default) hashes
one counter pair per output word and XORs the hash's two 32-bit outputs into one, so every
normal costs a whole Threefry-2x32 evaluation; and XLA:CPU generates random numbers into a
trailing axis of size 2 or 3 (joints) more slowly than the same count drawn flat. Here
Threefry-2x32 (20 rounds, Salmon et al. 2011, the function of
``jax.extend.random.threefry_2x32``, bit for bit) is applied to a flat counter array and both
output words are kept (as JAX's non-partitionable mode does): half the hashing per normal.

The rounds are written out in ``jnp`` rather than called through JAX's ``threefry2x32``
primitive: JAX lowers that primitive on the CPU as a rolled ``fori_loop`` of five 4-round
groups (to save compile time), and XLA:CPU then copies the loop carry on every trip and
cannot fuse the hash with its consumer; written out, the hash is ~100 integer operations that
fuse with the conversion to normals. The words become normals exactly as
``jax.random.normal`` does it (23 random mantissa bits → a uniform on (−1, 1) → √2 erf⁻¹).
Timings of these choices: ``benchmarks/README.md`` (table "Where the time goes", items 4 and 8
of "What changed in the hot path", and "Design figures quoted from the code").

Keys of other implementations (``rbg``, ``unsafe_rbg``) fall back to ``jax.random.normal``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

__all__ = ["normals_from_words", "standard_normal", "threefry_2x32_words"]


def _threefry_data(key: jax.Array) -> jax.Array | None:
    """(2,) uint32 key words of a threefry key (typed or raw), None for other impls."""
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        if str(jax.random.key_impl(key)) != "threefry2x32":
            return None
        return jax.random.key_data(key)
    if key.dtype == jnp.uint32 and key.shape == (2,):
        return key  # legacy raw jax.random.PRNGKey (threefry by default)
    return None


# Rotation constants of Threefry-2x32 (Salmon et al. 2011; Random123), alternating every 4 rounds.
_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_PARITY = np.uint32(0x1BD11BDA)  # Threefish's key-schedule constant


def _rotl(x: jax.Array, r: int) -> jax.Array:
    return (x << np.uint32(r)) | (x >> np.uint32(32 - r))


def threefry_2x32_words(key_data: jax.Array, count: jax.Array) -> jax.Array:
    """Threefry-2x32 (20 rounds) of a flat uint32 counter array, both words kept.

    The same words as ``jax.extend.random.threefry_2x32(key_data, count)``: the counters are
    split in halves (a zero appended when their number is odd), the two halves are the two
    input words of each hash, and the output is the concatenation of the two output words
    (trimmed back to ``count``'s size).

    Args:
      key_data: (2,) uint32 key words.
      count: (m,) uint32 counters.

    Returns:
      (m,) uint32 random words.
    """
    m = count.shape[0]
    if m % 2:
        count = jnp.concatenate([count, jnp.zeros((1,), jnp.uint32)])
    half = count.shape[0] // 2
    k0, k1 = key_data[0], key_data[1]
    ks = (k0, k1, k0 ^ k1 ^ _PARITY)
    x0, x1 = count[:half] + ks[0], count[half:] + ks[1]
    for i in range(5):
        for r in _ROTATIONS[i % 2]:
            x0 = x0 + x1
            x1 = _rotl(x1, r) ^ x0
        # Key injection after every 4 rounds, with the injection counter.
        x0 = x0 + ks[(i + 1) % 3]
        x1 = x1 + ks[(i + 2) % 3] + np.uint32(i + 1)
    return jnp.concatenate([x0, x1])[:m]


def _uniform_open(bits: jax.Array, dtype) -> jax.Array:
    """Uniform floats on (−1, 1) from uint32 words, as ``jax.random.uniform(lo, 1)``."""
    nmant = jnp.finfo(dtype).nmant
    if dtype == jnp.float64:
        # 32 random bits suffice for exploration noise; spread them over the mantissa top.
        bits = lax.convert_element_type(bits, jnp.uint64) << np.uint64(nmant - 32)
        one = np.array(1.0, np.float64).view(np.uint64)
        f = lax.bitcast_convert_type(bits | one, jnp.float64) - 1.0
    else:
        f = lax.bitcast_convert_type((bits >> np.uint32(32 - nmant)) | np.uint32(0x3F800000),
                                     jnp.float32) - 1.0
        f = f.astype(dtype)
    lo = jnp.nextafter(jnp.asarray(-1.0, dtype), jnp.asarray(0.0, dtype))
    return jnp.maximum(lo, 2.0 * f - 1.0)


def normals_from_words(bits: jax.Array, dtype) -> jax.Array:
    """Standard normals from uint32 words, as ``jax.random.normal`` maps its words.

    Each word becomes a uniform on (−1, 1) (its top mantissa bits; for float64 all 32 bits
    at the top of the mantissa), then ``√2 erf⁻¹`` of it.

    Args:
      bits: (...) uint32 random words.
      dtype: float32 or float64, the dtype of the computation and of the result.

    Returns:
      (...) standard normals, one per word.
    """
    return np.sqrt(2.0).astype(dtype) * lax.erf_inv(_uniform_open(bits, dtype))




def standard_normal(key: jax.Array, shape: Sequence[int], dtype=jnp.float32) -> jax.Array:
    """Independent N(0, 1) draws.

    Args:
      key: a JAX PRNG key (typed ``jax.random.key`` or raw ``jax.random.PRNGKey``).
      shape: static output shape.
      dtype: float32, float64 (or a smaller float, computed in float32).

    Returns:
      ``shape`` array of standard normals. Deterministic in ``key``; not the same numbers
      as ``jax.random.normal(key, shape)`` (each Threefry evaluation yields two of them).

    """
    shape = tuple(int(s) for s in shape)
    dtype = jnp.dtype(dtype)
    data = _threefry_data(key)
    if data is None:
        return jax.random.normal(key, shape, dtype)
    count = math.prod(shape)
    if count == 0:
        return jnp.zeros(shape, dtype)
    work = jnp.float64 if dtype == jnp.float64 else jnp.float32
    z = normals_from_words(threefry_2x32_words(data, lax.iota(jnp.uint32, count)), work)
    return z.reshape(shape).astype(dtype)
