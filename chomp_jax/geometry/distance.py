"""Signed distances from robot collision spheres to every obstacle of a world.

The computation is laid out for many configurations at once: each obstacle group is
evaluated for all spheres and all obstacles of that group with one small matrix product
(world points into every obstacle frame) followed by elementwise formulas on an
``(..., S, N_k, 3)`` array, so ``jax.vmap`` over configurations or trajectories only adds
leading axes and reverse-mode autodiff stays elementwise too.

Padded (masked) obstacles have their parameters replaced by a harmless unit shape before
any formula runs (so NaN or degenerate padding cannot leak NaN into values or gradients)
and report ``FAR``.

``world_distance`` (the nearest obstacle of each sphere) is the minimum over every
sphere-obstacle pair, and its derivatives (of any order, in the centres, radii or obstacle
parameters) are those of each sphere's nearest obstacle alone: the reverse pass costs one
primitive per sphere instead of one per sphere and obstacle.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from chomp_jax.geometry.primitives import box_sdf_local, capsule_sdf_local, cylinder_sdf_local
from chomp_jax.geometry.world import World
from chomp_jax.numerics import safe_norm

__all__ = ["FAR", "obstacle_distances", "world_distance"]

#: Distance reported for padded (masked) obstacles and for an empty world. Large compared
#: with any workspace, small enough to stay exact and harmless in float32 arithmetic.
FAR = 1e3


def _sanitize(mask: jax.Array, value: jax.Array, default: float | jax.Array) -> jax.Array:
    """Replace the entries of masked-out obstacles by a benign default value."""
    m = mask.reshape(mask.shape + (1,) * (value.ndim - mask.ndim))
    return jnp.where(m, value, jnp.asarray(default, value.dtype))


def _eye_like(rot: jax.Array) -> jax.Array:
    return jnp.broadcast_to(jnp.eye(3, dtype=rot.dtype), rot.shape)


def _local_points(centers: jax.Array, center: jax.Array, rot: jax.Array) -> jax.Array:
    """World points (..., S, 3) in every frame (N, 3) / (N, 3, 3) -> (..., S, N, 3)."""
    # rotᵀ (x - c) = xᵀ rot - cᵀ rot: one (…·S, 3) x (3, N·3) matmul instead of an
    # (…, S, N, 3) difference followed by N batched 3x3 products.
    return jnp.einsum("...si,nij->...snj", centers, rot) - jnp.einsum("ni,nij->nj", center, rot)


def _posed_local_points(group, centers: jax.Array, dtype) -> jax.Array:
    """Points (..., S, 3) in the frame of every obstacle of a posed group -> (..., S, N, 3).

    The group (boxes, cylinders or capsules) has ``center`` (N, 3), ``rot`` (N, 3, 3) and
    ``mask`` (N,); padding entries are posed at the origin with the identity rotation.
    """
    rot = group.rot.astype(dtype)
    rot = jnp.where(group.mask[:, None, None], rot, _eye_like(rot))
    c = _sanitize(group.mask, group.center.astype(dtype), 0.0)
    return _local_points(centers, c, rot)


def _finish(mask: jax.Array, sdf: jax.Array, radii: jax.Array) -> jax.Array:
    """Surface distance sdf - radius for real obstacles, FAR for padding."""
    return jnp.where(mask, sdf - radii[:, None], jnp.asarray(FAR, sdf.dtype))


def obstacle_distances(world: World, centers: jax.Array, radii: jax.Array) -> jax.Array:
    """Signed distances from collision spheres to each obstacle of a world.

    Args:
      world: the obstacles (one world; ``jax.vmap`` over a stacked batch of worlds).
      centers: (..., S, 3) sphere centres in the world frame; leading axes are batch axes
        (configurations, waypoints, ...).
      radii: (S,) sphere radii (0 for points).

    Returns:
      (..., S, N) signed surface distances ``sdf(center) - radius`` (negative when the
      sphere penetrates), where the N obstacles are all groups concatenated in the fixed
      order spheres, boxes, cylinders, capsules, planes (each group's padded count).
      Masked (padding) obstacles give ``FAR``.

    """
    centers = jnp.asarray(centers)
    radii = jnp.asarray(radii)
    if centers.ndim < 2 or centers.shape[-1] != 3:
        raise ValueError(f"centers must have shape (..., S, 3); got {centers.shape}")
    if radii.shape != centers.shape[-2:-1]:
        raise ValueError(f"radii must have shape ({centers.shape[-2]},); got {radii.shape}")
    dtype = jnp.result_type(centers, radii, float)
    centers = centers.astype(dtype)
    radii = radii.astype(dtype)
    parts = []

    s = world.spheres
    if s.mask.shape[0]:
        c = _sanitize(s.mask, s.center.astype(dtype), 0.0)
        r = _sanitize(s.mask, s.radius.astype(dtype), 1.0)
        sdf = safe_norm(centers[..., :, None, :] - c, axis=-1) - r
        parts.append(_finish(s.mask, sdf, radii))

    b = world.boxes
    if b.mask.shape[0]:
        local = _posed_local_points(b, centers, dtype)
        half = _sanitize(b.mask, b.half.astype(dtype), 1.0)
        sdf = box_sdf_local(local, half)
        parts.append(_finish(b.mask, sdf, radii))

    cy = world.cylinders
    if cy.mask.shape[0]:
        local = _posed_local_points(cy, centers, dtype)
        r = _sanitize(cy.mask, cy.radius.astype(dtype), 1.0)
        hh = _sanitize(cy.mask, cy.half_height.astype(dtype), 1.0)
        sdf = cylinder_sdf_local(local, r, hh)
        parts.append(_finish(cy.mask, sdf, radii))

    ca = world.capsules
    if ca.mask.shape[0]:
        local = _posed_local_points(ca, centers, dtype)
        r = _sanitize(ca.mask, ca.radius.astype(dtype), 1.0)
        hl = _sanitize(ca.mask, ca.half_length.astype(dtype), 1.0)
        sdf = capsule_sdf_local(local, r, hl)
        parts.append(_finish(ca.mask, sdf, radii))

    pl = world.planes
    if pl.mask.shape[0]:
        n = pl.normal.astype(dtype)
        n = jnp.where(pl.mask[:, None], n, jnp.asarray([0.0, 0.0, 1.0], dtype))
        p = _sanitize(pl.mask, pl.point.astype(dtype), 0.0)
        sdf = jnp.einsum("...si,ni->...sn", centers, n) - jnp.sum(p * n, axis=-1)
        parts.append(_finish(pl.mask, sdf, radii))

    if not parts:
        return jnp.zeros(centers.shape[:-1] + (0,), dtype)
    return jnp.concatenate(parts, axis=-1)


def _nearest_in_group(world: World, centers: jax.Array, radii: jax.Array,
                      kind: str, index: jax.Array, dtype) -> jax.Array:
    """Distance of each sphere to one obstacle of a group, differentiably.

    Args:
      world: the obstacles.
      centers: (..., S, 3) sphere centres.
      radii: (S,) sphere radii.
      kind: the group (``"spheres"``, ``"boxes"``, ``"cylinders"``, ``"capsules"``,
        ``"planes"``).
      index: (..., S) index into the group of each sphere's obstacle (valid entries only).
      dtype: float dtype of the result.

    Returns:
      (..., S) ``sdf(center) - radius`` of the indexed obstacles (``FAR`` for padding).
    """
    g = jax.tree_util.tree_map(jnp.asarray, getattr(world, kind))  # NumPy leaves: index
    mask = g.mask[index]

    def take(x, default):
        return _sanitize(mask, x.astype(dtype)[index], default)

    if kind == "spheres":
        sdf = safe_norm(centers - take(g.center, 0.0), axis=-1) - take(g.radius, 1.0)
    elif kind == "planes":
        n = jnp.where(mask[..., None], g.normal.astype(dtype)[index],
                      jnp.asarray([0.0, 0.0, 1.0], dtype))
        sdf = jnp.sum((centers - take(g.point, 0.0)) * n, axis=-1)
    else:
        rot = jnp.where(mask[..., None, None], g.rot.astype(dtype)[index],
                        jnp.eye(3, dtype=dtype))
        local = jnp.einsum("...i,...ij->...j", centers - take(g.center, 0.0), rot)
        if kind == "boxes":
            sdf = box_sdf_local(local, take(g.half, 1.0))
        elif kind == "cylinders":
            sdf = cylinder_sdf_local(local, take(g.radius, 1.0), take(g.half_height, 1.0))
        else:
            sdf = capsule_sdf_local(local, take(g.radius, 1.0), take(g.half_length, 1.0))
    return jnp.where(mask, sdf - radii, jnp.asarray(FAR, dtype))


_GROUPS = ("spheres", "boxes", "cylinders", "capsules", "planes")
"""Obstacle groups in the order ``obstacle_distances`` concatenates them."""


def world_distance(world: World, centers: jax.Array, radii: jax.Array) -> jax.Array:
    """Signed distance from each collision sphere to the nearest obstacle.

    The value is the minimum over every sphere-obstacle pair (``obstacle_distances``); the
    derivatives (a ``jax.custom_jvp``) are those of each sphere's nearest obstacle alone,
    evaluated again through autodiff, which is what differentiating the minimum gives away
    from ties (at a tie, the first nearest obstacle's: one valid subgradient). Reverse mode
    then costs one primitive per sphere, not one per sphere and obstacle, and a call that is
    not differentiated computes only the minimum.

    Args:
      world: the obstacles (one world; ``jax.vmap`` over a stacked batch of worlds).
      centers: (..., S, 3) sphere centres in the world frame.
      radii: (S,) sphere radii.

    Returns:
      (..., S) minimum over obstacles of ``obstacle_distances``; ``FAR`` for an empty world
      (or one with only padding).

    """
    centers = jnp.asarray(centers)
    radii = jnp.asarray(radii)
    dtype = jnp.result_type(centers, radii, float)
    return _nearest_distance(world, centers.astype(dtype), radii.astype(dtype))


@jax.custom_jvp
def _nearest_distance(world: World, centers: jax.Array, radii: jax.Array) -> jax.Array:
    d = obstacle_distances(world, centers, radii)
    if d.shape[-1] == 0:
        return jnp.full(d.shape[:-1], FAR, d.dtype)
    return jnp.min(d, axis=-1)


@_nearest_distance.defjvp
def _nearest_distance_jvp(primals, tangents):
    world, centers, radii = primals
    d = obstacle_distances(world, centers, radii)
    if d.shape[-1] == 0:
        value = jnp.full(d.shape[:-1], FAR, d.dtype)
        return value, jnp.zeros_like(value)
    nearest = jnp.argmin(d, axis=-1)

    def selected(w, c, r):
        out = jnp.zeros(d.shape[:-1], d.dtype)
        offset = 0
        for kind in _GROUPS:
            n = getattr(w, kind).mask.shape[0]
            if n == 0:
                continue
            here = (nearest >= offset) & (nearest < offset + n)
            index = jnp.clip(nearest - offset, 0, n - 1)
            out = jnp.where(here, _nearest_in_group(w, c, r, kind, index, d.dtype), out)
            offset += n
        return out

    _, tangent = jax.jvp(selected, primals, tangents)
    return jnp.min(d, axis=-1), tangent
