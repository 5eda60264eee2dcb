"""Summed potential of sphere-pair distances, with analytic derivatives.

The self-collision cost of a configuration is Σ_p c(d_p, ε_p) over the checked sphere pairs
p = (i, j), with d_p = ‖x_i − x_j‖ − r_i − r_j and c an elementwise potential (CHOMP's
``costs.obstacle_potential``). Differentiated by plain autodiff, every intermediate array of
the pair layout (differences, norms, distances, the potential's branches) is kept for the
reverse pass and read back once per branch. These kernels compute the value and its partial
derivatives in one pass instead:

  ∂/∂x_i = Σ_j c′(d_ij) (x_i − x_j) / ‖x_i − x_j‖,   ∂/∂r_i = −Σ_j c′(d_ij),
  ∂/∂ε_p = ∂c/∂ε (d_p, ε_p),

and hand them to a ``jax.custom_jvp`` rule whose tangent is their dot product with the input
tangents. Reverse mode transposes that linear map (a product with the precomputed
derivatives), forward mode evaluates it, and higher derivatives (``jax.jvp`` of ``jax.grad``:
Hessian-vector products) differentiate the derivative formulas themselves, which are plain
JAX. The potential's own derivatives come from ``jax.jvp`` of the elementwise potential, so
any differentiable ``c(d, ε)`` works.

Two layouts, one configuration at a time (``jax.vmap`` adds configurations):

* ``block_pair_cost``: the pairs are the row-major enumeration of index rectangles
  [a0, a1) × [b0, b1) (``robots.base.pair_blocks``); each block is evaluated on contiguous
  slices.
* ``dense_pair_cost``: scattered pairs; all S × S distances from the Gram matrix of the
  centres, masked by a symmetric 0/1 matrix of the pairs (each pair counted once).

References: N. Ratliff et al., "CHOMP: Gradient optimization techniques for efficient motion
planning", ICRA 2009 (the potential and its gradient).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import jax
import jax.numpy as jnp
from jax.custom_derivatives import SymbolicZero

__all__ = ["block_pair_cost", "dense_pair_cost"]

Potential = Callable[[jax.Array, jax.Array], jax.Array]

_MIN_SQUARED = 1e-12
"""Floor of a squared centre distance (coincident centres give a finite, zero-direction
gradient instead of a division by zero)."""


def _potential_parts(potential: Potential, d: jax.Array, eps: jax.Array, with_eps: bool):
    """c(d, ε), ∂c/∂d and (if ``with_eps``) ∂c/∂ε, elementwise."""
    c, dc = jax.jvp(lambda x: potential(x, eps), (d,), (jnp.ones_like(d),))
    de = None
    if with_eps:
        de = jax.jvp(lambda e: potential(d, e), (eps,), (jnp.ones_like(eps),))[1]
    return c, dc, de


def _is_zero(t) -> bool:
    return isinstance(t, SymbolicZero)


def _dot(a: jax.Array | None, t, dtype) -> jax.Array:
    """Σ a·t, or 0 for a symbolic-zero tangent (then ``a`` may be None: not computed)."""
    if _is_zero(t) or a is None:
        return jnp.zeros((), dtype)
    return jnp.sum(a * t).astype(dtype)


# --------------------------------------------------------------------------------------------
# Blocks of contiguous index rectangles.


def _each_block(blocks, x: jax.Array, r: jax.Array, eps: jax.Array):
    """The pieces of each block of ``block_pair_cost``, in order.

    Yields per block its row range, column range, clearances (a, b), centre differences
    (a, b, 3), floored centre distances (a, b) and sphere distances (a, b).
    """
    offset = 0
    for a0, a1, b0, b1 in blocks:
        n = (a1 - a0) * (b1 - b0)
        e = eps[offset:offset + n].reshape(a1 - a0, b1 - b0)
        offset += n
        diff = x[a0:a1, None, :] - x[None, b0:b1, :]
        dist = jnp.sqrt(jnp.maximum(jnp.sum(diff * diff, axis=-1), _MIN_SQUARED))
        yield (a0, a1), (b0, b1), e, diff, dist, dist - r[a0:a1, None] - r[None, b0:b1]


def _block_value(potential: Potential, blocks, x: jax.Array, r: jax.Array,
                 eps: jax.Array) -> jax.Array:
    """The value alone of the block layout (see ``block_pair_cost``).

    What a call that is not differentiated traces: no derivative arrays (``_block_parts``).
    """
    total = jnp.zeros((), x.dtype)
    for _, _, e, _, _, d in _each_block(blocks, x, r, eps):
        total = total + jnp.sum(potential(d, e))
    return total


def _block_parts(potential: Potential, blocks, x: jax.Array, r: jax.Array, eps: jax.Array,
                 with_eps: bool):
    """Value and derivatives of the block layout (see ``block_pair_cost``)."""
    total = jnp.zeros((), x.dtype)
    gx = jnp.zeros_like(x)
    gr = jnp.zeros_like(r)
    ge = []
    for (a0, a1), (b0, b1), e, diff, dist, d in _each_block(blocks, x, r, eps):
        c, dc, de = _potential_parts(potential, d, e, with_eps)
        total = total + jnp.sum(c)
        f = (dc / dist)[..., None] * diff
        gx = gx.at[a0:a1].add(jnp.sum(f, axis=1)).at[b0:b1].add(-jnp.sum(f, axis=0))
        gr = gr.at[a0:a1].add(-jnp.sum(dc, axis=1)).at[b0:b1].add(-jnp.sum(dc, axis=0))
        if with_eps:
            ge.append(de.reshape(-1))
    return total, gx, gr, (jnp.concatenate(ge) if with_eps else None)


@partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _block_cost(potential, blocks, x, r, eps):
    return _block_value(potential, blocks, x, r, eps)


@partial(_block_cost.defjvp, symbolic_zeros=True)
def _block_cost_jvp(potential, blocks, primals, tangents):
    x, r, eps = primals
    tx, tr, te = tangents
    value, gx, gr, ge = _block_parts(potential, blocks, x, r, eps, with_eps=not _is_zero(te))
    return value, _dot(gx, tx, value.dtype) + _dot(gr, tr, value.dtype) + _dot(ge, te, value.dtype)


def block_pair_cost(centers: jax.Array, radii: jax.Array, eps: jax.Array,
                    blocks: tuple[tuple[int, int, int, int], ...],
                    potential: Potential) -> jax.Array:
    """Σ_p c(d_p, ε_p) over pairs given as index rectangles, for one configuration.

    Args:
      centers: (S, 3) sphere centres.
      radii: (S,) sphere radii.
      eps: (P,) clearance of each pair, in the pairs' order (block after block, row-major
        within a block); P = Σ (a1 − a0)(b1 − b0).
      blocks: static ``((a0, a1, b0, b1), ...)`` (``robots.base.pair_blocks``).
      potential: elementwise ``c(d, ε)``, differentiable in both arguments.

    Returns:
      () the summed potential; differentiable (any order) in ``centers``, ``radii``, ``eps``.
    """
    return _block_cost(potential, tuple(blocks), centers, radii, eps)


# --------------------------------------------------------------------------------------------
# Dense S × S layout, masked to the pairs.


def _dense_distances(x: jax.Array, r: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(S, S) centre distances (floored) and sphere distances, from the Gram matrix."""
    sq = jnp.sum(x * x, axis=-1)
    d2 = sq[:, None] + sq[None, :] - 2.0 * (x @ x.T)
    dist = jnp.sqrt(jnp.maximum(d2, _MIN_SQUARED))
    return dist, dist - r[:, None] - r[None, :]


def _dense_parts(potential: Potential, x: jax.Array, r: jax.Array, eps_m: jax.Array,
                 sym: jax.Array, with_eps: bool):
    """Value and derivatives of the dense layout (see ``dense_pair_cost``)."""
    dist, d = _dense_distances(x, r)
    c, dc, de = _potential_parts(potential, d, eps_m, with_eps)
    value = 0.5 * jnp.sum(sym * c)
    dc = sym * dc
    w = dc / dist  # symmetric: each pair appears at (i, j) and (j, i)
    gx = jnp.sum(w, axis=-1)[:, None] * x - w @ x
    gr = -jnp.sum(dc, axis=-1)
    ge = 0.5 * sym * de if with_eps else None
    return value, gx, gr, ge


@partial(jax.custom_jvp, nondiff_argnums=(0,))
def _dense_cost(potential, x, r, eps_m, sym):
    # The value alone, as in ``_block_cost``.
    return 0.5 * jnp.sum(sym * potential(_dense_distances(x, r)[1], eps_m))


@partial(_dense_cost.defjvp, symbolic_zeros=True)
def _dense_cost_jvp(potential, primals, tangents):
    x, r, eps_m, sym = primals
    tx, tr, te, _ = tangents  # the pair mask is piecewise constant: no derivative
    value, gx, gr, ge = _dense_parts(potential, x, r, eps_m, sym, with_eps=not _is_zero(te))
    return value, _dot(gx, tx, value.dtype) + _dot(gr, tr, value.dtype) + _dot(ge, te, value.dtype)


def dense_pair_cost(centers: jax.Array, radii: jax.Array, eps_m: jax.Array, sym: jax.Array,
                    potential: Potential) -> jax.Array:
    """Σ_p c(d_p, ε_p) over scattered pairs, from all S × S distances, for one configuration.

    Args:
      centers: (S, 3) sphere centres.
      radii: (S,) sphere radii.
      eps_m: (S, S) symmetric clearances: ε_p at (i, j) and (j, i) of each pair p, any
        positive value elsewhere.
      sym: (S, S) symmetric 0/1 mask: 1 at (i, j) and (j, i) of each pair (each pair is
        counted once; the diagonal must be 0).
      potential: elementwise ``c(d, ε)``, differentiable in both arguments.

    Returns:
      () the summed potential; differentiable (any order) in ``centers``, ``radii``,
      ``eps_m``.
    """
    return _dense_cost(potential, centers, radii, eps_m, sym)

