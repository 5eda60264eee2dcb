"""``standard_normal``: N(0, 1), independent, deterministic, both output words of Threefry."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats
from jax.extend.random import threefry_2x32

from chomp_jax.linalg import standard_normal
from chomp_jax.linalg.random import threefry_2x32_words


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_distribution_matches_scipy_normal(dtype):
    z = np.asarray(standard_normal(jax.random.key(0), (200_000,), dtype))  # tests run in x64
    assert z.dtype == np.dtype(dtype)
    assert np.all(np.isfinite(z))
    # Kolmogorov-Smirnov against the exact normal CDF: a wrong transform (uniform, wrong
    # scale, one-sided) fails by orders of magnitude.
    assert scipy.stats.kstest(z, "norm").pvalue > 1e-3
    se = 1.0 / np.sqrt(z.size)
    assert abs(z.mean()) < 5 * se
    assert abs(z.var() - 1.0) < 5 * np.sqrt(2) * se


def test_words_are_independent_and_keys_differ():
    # The two halves of the flat stream come from the two output words of the same hashes;
    # neighbouring entries from consecutive counters.
    z = np.asarray(standard_normal(jax.random.key(1), (2, 50_000)))
    for a, b in ((z[0], z[1]), (z[0, :-1], z[0, 1:])):
        assert abs(np.corrcoef(a, b)[0, 1]) < 5 / np.sqrt(a.size)
    z2 = np.asarray(standard_normal(jax.random.key(2), (2, 50_000)))
    assert abs(np.corrcoef(z.ravel(), z2.ravel())[0, 1]) < 5 / np.sqrt(z.size)
    np.testing.assert_array_equal(z, np.asarray(standard_normal(jax.random.key(1), (2, 50_000))))


def test_uses_jax_threefry_words_and_inverse_erf():
    # Independent recomputation: hash words from JAX's threefry, uniform (−1, 1) from the top
    # 23 bits, then the normal quantile of scipy (√2 erf⁻¹(u) = Φ⁻¹((u + 1) / 2)).
    key = jax.random.key(5)
    bits = np.asarray(threefry_2x32(jax.random.key_data(key), jnp.arange(101, dtype=jnp.uint32)))
    f = (bits >> 9).astype(np.float64) / 2.0**23
    u = np.maximum(2.0 * f - 1.0, np.nextafter(np.float32(-1), np.float32(0)))
    expect = scipy.stats.norm.ppf((u + 1.0) / 2.0)
    got = np.asarray(standard_normal(key, (101,)))
    np.testing.assert_allclose(got, expect, rtol=2e-5, atol=2e-5)
    # Raw uint32 keys are the same threefry keys.
    np.testing.assert_array_equal(got, np.asarray(standard_normal(jax.random.PRNGKey(5), (101,))))


def test_vmap_equals_loop_and_other_impls_fall_back():
    keys = jax.random.split(jax.random.key(3), 4)
    batched = jax.vmap(lambda k: standard_normal(k, (7, 3)))(keys)
    for i in range(4):
        np.testing.assert_array_equal(batched[i], standard_normal(keys[i], (7, 3)))
    rbg = jax.random.key(0, impl="rbg")
    np.testing.assert_array_equal(standard_normal(rbg, (5,), jnp.float32),
                                  jax.random.normal(rbg, (5,), jnp.float32))
    assert standard_normal(jax.random.key(0), (0, 3)).shape == (0, 3)


@pytest.mark.parametrize("size", [1, 2, 7, 744, 1489])
def test_unrolled_threefry_equals_jax_primitive(size):
    # JAX's own threefry_2x32 (the primitive, lowered as a rolled loop on the CPU) is the
    # reference, bit for bit: even and odd counts, several keys, under jit and vmap.
    count = jnp.arange(size, dtype=jnp.uint32) * jnp.uint32(2654435761)  # spread counters
    keys = jax.random.split(jax.random.key(11), 3)
    datas = jnp.concatenate([jax.vmap(jax.random.key_data)(keys),
                             jnp.asarray([[0, 0], [0xFFFFFFFF, 0xFFFFFFFF]], jnp.uint32)])
    ours = jax.jit(jax.vmap(threefry_2x32_words, (0, None)))(datas, count)
    for i, d in enumerate(datas):
        np.testing.assert_array_equal(np.asarray(ours[i]), np.asarray(threefry_2x32(d, count)))


@pytest.mark.parametrize("key, counter, expect", [
    # Known-answer vectors of Random123 (threefry2x32_20), as in JAX's own tests.
    ((0x00000000, 0x00000000), (0x00000000, 0x00000000), (0x6B200159, 0x99BA4EFE)),
    ((0xFFFFFFFF, 0xFFFFFFFF), (0xFFFFFFFF, 0xFFFFFFFF), (0x1CB996FC, 0xBB002BE7)),
    ((0x13198A2E, 0x03707344), (0x243F6A88, 0x85A308D3), (0xC4923A9C, 0x483DF7A0)),
])
def test_unrolled_threefry_known_answers(key, counter, expect):
    got = threefry_2x32_words(jnp.asarray(key, jnp.uint32), jnp.asarray(counter, jnp.uint32))
    assert [int(w) for w in got] == list(expect)
