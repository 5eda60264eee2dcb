"""CHOMP's covariant step as optax transformations, for ``optax.chain``."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from chomp_jax.linalg import cho_solve_banded


class _Empty(NamedTuple):
    pass


def covariant_preconditioner(chol: jax.Array) -> optax.GradientTransformation:
    """Precondition gradients by K⁻¹ with a banded Cholesky factor (two triangular solves).

    Args:
      chol: (bw + 1, n) lower banded Cholesky factor of the smoothness metric K.

    Returns:
      A stateless transformation mapping gradients (n, dof) (or (n,)) to K⁻¹ g.

    Example:
      >>> tx = optax.chain(covariant_preconditioner(chol), optax.scale(-0.1))
    """

    def init(params):
        del params
        return _Empty()

    def update(updates, state, params=None):
        del params
        return jax.tree_util.tree_map(lambda g: cho_solve_banded(chol, g), updates), state

    return optax.GradientTransformation(init, update)


def scale_to_max_abs(max_abs) -> optax.GradientTransformation:
    """Scale each update as a whole so that its largest entry is at most ``max_abs``.

    Unlike elementwise clipping this keeps the shape (and so the smoothness) of the update.
    """

    def init(params):
        del params
        return _Empty()

    def update(updates, state, params=None):
        del params

        def scale(u):
            peak = jnp.max(jnp.abs(u))
            return u * jnp.minimum(1.0, max_abs / jnp.maximum(peak, 1e-30))

        return jax.tree_util.tree_map(scale, updates), state

    return optax.GradientTransformation(init, update)
