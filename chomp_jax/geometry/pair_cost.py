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
  [a0, a1) × [b0, b1) (``robots.base.pair_blocks``). Blocks are evaluated on contiguous
  slices, a few at a time: ``block_layout`` merges neighbouring blocks into bounding
  rectangles while the entries they evaluate stay within ``MERGE_SLACK`` of the pairs, and
  masks the entries that are not pairs.
* ``dense_pair_cost``: scattered pairs; all S × S distances from the Gram matrix of the
  centres, masked by a symmetric 0/1 matrix of the pairs (each pair counted once).

References: N. Ratliff et al., "CHOMP: Gradient optimization techniques for efficient motion
planning", ICRA 2009 (the potential and its gradient).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero

__all__ = ["block_layout", "block_min_distance", "block_pair_cost", "dense_pair_cost"]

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


MERGE_SLACK = 0.1
"""Largest share of entries beyond the pairs that ``block_layout`` evaluates in merged
rectangles (a robot-independent choice). Every rectangle is a few kernels at every call site
of a solve (the costs, their derivatives, the checks), so a robot whose checked link pairs
make many small blocks (two arms: 21) compiled mostly pair blocks; merged into their bounding
rectangles they are a few (six there) for at most this much extra arithmetic. A larger share
merged the two arms' blocks further (three rectangles at 0.25) for little more compile saved,
and made the checks' minimum slower (``benchmarks/README.md``, "Kinematics in a loop, pair
blocks merged")."""


class Rect(NamedTuple):
    """One rectangle of ``block_layout``: sphere rows [a0, a1) × columns [b0, b1).

    Attributes:
      a0, a1, b0, b1: the index ranges.
      pair: (a1 − a0, b1 − b0) int array: the index of each entry's pair in the blocks'
        enumeration, −1 for an entry that is not a pair; None when the rectangle is one
        block (its entries are pairs ``offset`` … in order).
      offset: the first pair of a one-block rectangle (0 otherwise).
    """

    a0: int
    a1: int
    b0: int
    b1: int
    pair: np.ndarray | None
    offset: int

    @property
    def is_pair(self) -> np.ndarray | None:
        """(a1 − a0, b1 − b0) bool: which entries are pairs (None: all, one block)."""
        return None if self.pair is None else self.pair >= 0


def _area(r) -> int:
    return (r[1] - r[0]) * (r[3] - r[2])


def block_layout(blocks, slack: float | None = None) -> tuple[Rect, ...]:
    """Blocks merged into bounding rectangles, greedily, within ``slack`` extra entries.

    Starting from the blocks, the two rectangles whose bounding rectangle adds the fewest
    entries are merged, as long as all rectangles together hold at most (1 + ``slack``) × P
    entries (P pairs). Each pair belongs to exactly one rectangle (rectangles may overlap;
    an entry of a rectangle counts only for its own blocks' pairs), so sums and minima over
    the rectangles' pair entries are those over the pairs.

    Args:
      blocks: static ``((a0, a1, b0, b1), ...)`` (``robots.base.pair_blocks``).
      slack: the extra share of entries allowed (None: ``MERGE_SLACK``, read at trace
        time, so a patched module constant is what a compile keeps).

    Returns:
      ``Rect`` s, the merged ones with their pair map, in the order of their first block.
    """
    slack = MERGE_SLACK if slack is None else slack
    groups = [[k] for k in range(len(blocks))]
    boxes = [tuple(b) for b in blocks]
    num_pairs = sum(_area(b) for b in blocks)
    total = num_pairs
    while len(boxes) > 1:
        arr = np.asarray(boxes)
        lo = np.minimum(arr[:, None, [0, 2]], arr[None, :, [0, 2]])
        hi = np.maximum(arr[:, None, [1, 3]], arr[None, :, [1, 3]])
        sizes = (arr[:, 1] - arr[:, 0]) * (arr[:, 3] - arr[:, 2])
        added = np.prod(hi - lo, axis=-1) - sizes[:, None] - sizes[None, :]
        added[np.tril_indices(len(boxes))] = np.iinfo(np.int64).max
        i, j = np.unravel_index(int(np.argmin(added)), added.shape)
        if total + added[i, j] > (1.0 + slack) * num_pairs:
            break
        total += int(added[i, j])
        boxes[i] = (int(lo[i, j, 0]), int(hi[i, j, 0]), int(lo[i, j, 1]), int(hi[i, j, 1]))
        groups[i] = groups[i] + groups[j]
        del boxes[j], groups[j]
    starts = np.cumsum([0] + [_area(b) for b in blocks])
    rects = []
    for box, members in sorted(zip(boxes, groups, strict=True), key=lambda bg: min(bg[1])):
        a0, a1, b0, b1 = box
        if len(members) == 1:
            rects.append(Rect(a0, a1, b0, b1, None, int(starts[members[0]])))
            continue
        pair = np.full((a1 - a0, b1 - b0), -1, np.int64)
        for k in members:
            c0, c1, d0, d1 = blocks[k]
            pair[c0 - a0:c1 - a0, d0 - b0:d1 - b0] = (
                starts[k] + np.arange((c1 - c0) * (d1 - d0)).reshape(c1 - c0, d1 - d0))
        rects.append(Rect(a0, a1, b0, b1, pair, 0))
    return tuple(rects)


def _rect_eps(rect: Rect, eps: jax.Array) -> jax.Array:
    """The clearance of every entry of ``rect`` (a positive one where it is not a pair)."""
    if rect.pair is None:
        n = _area(rect)
        return eps[rect.offset:rect.offset + n].reshape(rect.a1 - rect.a0, rect.b1 - rect.b0)
    padded = jnp.concatenate([eps, jnp.ones((1,), eps.dtype)])
    return padded[np.where(rect.pair >= 0, rect.pair, eps.shape[0])]


def _each_block(blocks, x: jax.Array, r: jax.Array, eps: jax.Array):
    """The pieces of each rectangle of ``block_layout(blocks)``, in order.

    Yields per rectangle the ``Rect``, its clearances (a, b), centre differences (a, b, 3),
    floored centre distances (a, b), sphere distances (a, b) and its pair mask (a, b) (None
    for a one-block rectangle).
    """
    for rect in block_layout(blocks):
        a0, a1, b0, b1 = rect.a0, rect.a1, rect.b0, rect.b1
        e = _rect_eps(rect, eps)
        diff = x[a0:a1, None, :] - x[None, b0:b1, :]
        dist = jnp.sqrt(jnp.maximum(jnp.sum(diff * diff, axis=-1), _MIN_SQUARED))
        yield rect, e, diff, dist, dist - r[a0:a1, None] - r[None, b0:b1], rect.is_pair


def _masked(a: jax.Array, mask: np.ndarray | None, fill=0.0) -> jax.Array:
    return a if mask is None else jnp.where(mask, a, fill)


def block_min_distance(centers: jax.Array, radii: jax.Array, blocks,
                       norm: Callable[[jax.Array], jax.Array]) -> jax.Array:
    """Smallest sphere distance ‖x_i − x_j‖ − r_i − r_j over the blocks' pairs.

    The rectangles of ``block_layout``; the entries that are not pairs are left out.

    Args:
      centers: (..., S, 3) sphere centres.
      radii: (S,) radii.
      blocks: static blocks (at least one).
      norm: the norm of the differences along the last axis (the checks' ``safe_norm``).

    Returns:
      (...,) the minimum per configuration.
    """
    mins = []
    for rect in block_layout(blocks):
        a0, a1, b0, b1 = rect.a0, rect.a1, rect.b0, rect.b1
        diff = centers[..., a0:a1, None, :] - centers[..., None, b0:b1, :]
        d = norm(diff) - radii[a0:a1, None] - radii[None, b0:b1]
        if rect.pair is not None:
            # +inf added where an entry is not a pair: a constant offset reduced with the
            # distances ran faster here than a select.
            d = d + np.where(rect.is_pair, 0.0, np.inf).astype(d.dtype)
        mins.append(jnp.min(d, axis=(-2, -1)))
    return jnp.min(jnp.stack(mins), axis=0)


def _block_value(potential: Potential, blocks, x: jax.Array, r: jax.Array,
                 eps: jax.Array) -> jax.Array:
    """The value alone of the block layout (see ``block_pair_cost``).

    What a call that is not differentiated traces: no derivative arrays (``_block_parts``).
    """
    total = jnp.zeros((), x.dtype)
    for _, e, _, _, d, mask in _each_block(blocks, x, r, eps):
        total = total + jnp.sum(_masked(potential(d, e), mask))
    return total


def _block_parts(potential: Potential, blocks, x: jax.Array, r: jax.Array, eps: jax.Array,
                 with_eps: bool):
    """Value and derivatives of the block layout (see ``block_pair_cost``)."""
    total = jnp.zeros((), x.dtype)
    gx = jnp.zeros_like(x)
    gr = jnp.zeros_like(r)
    ge = jnp.zeros_like(eps) if with_eps else None
    for rect, e, diff, dist, d, mask in _each_block(blocks, x, r, eps):
        a0, a1, b0, b1 = rect.a0, rect.a1, rect.b0, rect.b1
        c, dc, de = _potential_parts(potential, d, e, with_eps)
        c, dc = _masked(c, mask), _masked(dc, mask)
        total = total + jnp.sum(c)
        f = (dc / dist)[..., None] * diff
        gx = gx.at[a0:a1].add(jnp.sum(f, axis=1)).at[b0:b1].add(-jnp.sum(f, axis=0))
        gr = gr.at[a0:a1].add(-jnp.sum(dc, axis=1)).at[b0:b1].add(-jnp.sum(dc, axis=0))
        if with_eps:
            if rect.pair is None:
                ge = ge.at[rect.offset:rect.offset + de.size].set(de.reshape(-1))
            else:
                ge = ge.at[rect.pair[mask]].set(de[mask])
    return total, gx, gr, ge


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

