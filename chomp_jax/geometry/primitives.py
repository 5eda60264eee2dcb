"""Exact signed distance functions of analytic primitives (negative inside).

Every ``sdf_*`` takes a query point ``x`` of shape (3,) (any leading axes broadcast against
the parameters) and returns the signed distance to the primitive's surface: positive
outside, negative inside, and for solids the exact Euclidean distance on both sides (inside,
minus the distance to the nearest face). Parameters follow ``chomp_jax.geometry.world``:
rotations are 3x3 matrices whose columns are the local axes in the world frame.

Gradients are finite everywhere, including the centre of a sphere, the axis of a cylinder
or capsule and the edges, corners and faces of a box: every square root goes through
``safe_norm`` (double ``where``), and the kinks (``abs``, ``max``, ``clip``) have bounded
one-sided derivatives. At such non-smooth points the gradient is one valid subgradient (or
zero at a sphere centre), not a NaN.

The ``*_local`` functions take points already expressed in the primitive's frame; the
batched world distances (``chomp_jax.geometry.distance``) share them so that the per-point
and the batched code are the same formulas.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from chomp_jax.numerics import safe_norm

__all__ = [
    "box_sdf_local",
    "capsule_sdf_local",
    "cylinder_sdf_local",
    "sdf_box",
    "sdf_capsule",
    "sdf_cylinder",
    "sdf_plane",
    "sdf_sphere",
    "to_local",
]


def to_local(x: jax.Array, center: jax.Array, rot: jax.Array) -> jax.Array:
    """Express world points in a primitive's frame.

    Args:
      x: (..., 3) world points.
      center: (..., 3) frame origin in the world.
      rot: (..., 3, 3) rotation whose columns are the local axes in world coordinates.

    Returns:
      (..., 3) local coordinates ``rotᵀ (x - center)``.

    """
    return jnp.einsum("...i,...ij->...j", x - center, rot)


def box_sdf_local(p: jax.Array, half: jax.Array) -> jax.Array:
    """Signed distance to an axis-aligned box centred at the origin.

    Args:
      p: (..., 3) points in the box frame.
      half: (..., 3) half side lengths (broadcast against ``p``).

    Returns:
      (...,) signed distance: outside the distance to the box, inside minus the distance to
      the nearest face.

    """
    q = jnp.abs(p) - half
    outside = safe_norm(jnp.maximum(q, 0.0), axis=-1)
    # Pairwise maxima instead of jnp.max(q, axis=-1): the reduction's gradient rule splits
    # the cotangent among tied maxima (compare, count, divide), pairwise maxima pass it to
    # one argument; the reverse pass of this function is cheaper that way (benchmarks/README.md,
    # "Design figures quoted from the code").
    qmax = jnp.maximum(jnp.maximum(q[..., 0], q[..., 1]), q[..., 2])
    return outside + jnp.minimum(qmax, 0.0)


def cylinder_sdf_local(p: jax.Array, radius: jax.Array, half_height: jax.Array) -> jax.Array:
    """Signed distance to a finite solid cylinder along local z, centred at the origin.

    Args:
      p: (..., 3) points in the cylinder frame.
      radius: (...,) radius.
      half_height: (...,) half the height along z.

    Returns:
      (...,) exact signed distance (the 2-D box distance in (radial, axial) coordinates).

    """
    rho = safe_norm(p[..., :2], axis=-1)  # zero gradient on the axis instead of NaN
    d_rad = rho - radius
    d_ax = jnp.abs(p[..., 2]) - half_height
    outside = safe_norm(jnp.stack([jnp.maximum(d_rad, 0.0), jnp.maximum(d_ax, 0.0)], -1), -1)
    return outside + jnp.minimum(jnp.maximum(d_rad, d_ax), 0.0)


def capsule_sdf_local(p: jax.Array, radius: jax.Array, half_length: jax.Array) -> jax.Array:
    """Signed distance to a capsule whose segment runs along local z through the origin.

    Args:
      p: (..., 3) points in the capsule frame.
      radius: (...,) radius.
      half_length: (...,) half the length of the core segment (between hemisphere centres).

    Returns:
      (...,) exact signed distance: distance to the segment minus the radius.

    """
    z = jnp.clip(p[..., 2], -half_length, half_length)
    off = jnp.stack([p[..., 0], p[..., 1], p[..., 2] - z], axis=-1)
    return safe_norm(off, axis=-1) - radius


def sdf_sphere(x: jax.Array, center: jax.Array, radius: jax.Array) -> jax.Array:
    """Signed distance from a point to a sphere.

    Args:
      x: (3,) query point (leading axes broadcast).
      center: (3,) sphere centre.
      radius: () radius.

    Returns:
      () signed distance ``|x - center| - radius`` (gradient zero at the centre).

    """
    return safe_norm(x - center, axis=-1) - radius


def sdf_box(x: jax.Array, center: jax.Array, rot: jax.Array, half: jax.Array) -> jax.Array:
    """Signed distance from a point to an oriented box.

    Args:
      x: (3,) query point (leading axes broadcast).
      center: (3,) box centre.
      rot: (3, 3) rotation, columns are the box axes in the world frame.
      half: (3,) half side lengths.

    Returns:
      () exact signed distance (inside: minus the distance to the nearest face).

    """
    return box_sdf_local(to_local(x, center, rot), half)


def sdf_cylinder(
    x: jax.Array, center: jax.Array, rot: jax.Array, radius: jax.Array, half_height: jax.Array
) -> jax.Array:
    """Signed distance from a point to a finite oriented solid cylinder.

    Args:
      x: (3,) query point (leading axes broadcast).
      center: (3,) cylinder centre.
      rot: (3, 3) rotation whose third column is the cylinder axis.
      radius: () radius.
      half_height: () half height along the axis.

    Returns:
      () exact signed distance (caps and side).

    """
    return cylinder_sdf_local(to_local(x, center, rot), radius, half_height)


def sdf_capsule(
    x: jax.Array, center: jax.Array, rot: jax.Array, radius: jax.Array, half_length: jax.Array
) -> jax.Array:
    """Signed distance from a point to a capsule.

    Args:
      x: (3,) query point (leading axes broadcast).
      center: (3,) capsule centre.
      rot: (3, 3) rotation whose third column is the capsule axis.
      radius: () radius.
      half_length: () half length of the core segment.

    Returns:
      () exact signed distance.

    """
    return capsule_sdf_local(to_local(x, center, rot), radius, half_length)


def sdf_plane(x: jax.Array, point: jax.Array, normal: jax.Array) -> jax.Array:
    """Signed distance from a point to the half-space below a plane.

    Args:
      x: (3,) query point (leading axes broadcast).
      point: (3,) a point on the plane.
      normal: (3,) unit normal pointing out of the solid.

    Returns:
      () ``(x - point) · normal`` (negative inside the half-space).

    """
    return jnp.sum((x - point) * normal, axis=-1)
