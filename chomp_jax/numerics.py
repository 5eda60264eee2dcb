"""Leaf numerical helpers shared by geometry, robots and costs (imports nothing of chomp_jax)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def safe_norm(x: jax.Array, axis: int = -1, keepdims: bool = False) -> jax.Array:
    """Euclidean norm whose gradient is finite (zero) at the origin.

    ``jnp.linalg.norm`` has a NaN gradient at 0; the double ``where`` keeps both the value
    and the gradient finite.

    Args:
      x: array.
      axis: reduction axis.
      keepdims: keep the reduced axis.

    Returns:
      The norm along ``axis``.
    """
    sq = jnp.sum(x * x, axis=axis, keepdims=keepdims)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)
