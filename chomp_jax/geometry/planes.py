"""Nearest-obstacle distances of many spheres in a planes layout, with closed-form gradients.

``geometry.distance`` lays a batch out as (..., S, N, 3) (spheres, obstacles, coordinates):
XLA:CPU then vectorises along the 3 coordinates, and the box and cylinder formulas reduce
along them. Here the coordinates are separate arrays ("planes", structure of arrays) of
shape (..., N, S): every formula is elementwise over the spheres, the minor axis, and the
minimum over obstacles is an elementwise minimum across N slices.

``nearest_planes`` returns each sphere's distance to its nearest obstacle and, on request,
the spatial gradient of that distance in closed form (for the nearest obstacle; zero where
no real obstacle exists):

* sphere: (x − c)/‖x − c‖;   plane: n;
* box, with p the point in the box frame and q = |p| − h: sign(p_j) max(q_j, 0)/‖max(q, 0)‖
  outside, sign(p_j) on the axis of the largest q_j inside;
* cylinder (radial ρ, axial a = |p_z| − h): the 2-D box rule in (ρ − r, a), the radial part
  along (p_x, p_y)/ρ;
* capsule: (p − clip(p_z)e_z)/‖p − clip(p_z)e_z‖;

each rotated back to the world frame (∂p/∂x = Rᵀ). At the non-smooth points (faces, edges,
the axis, a centre) the value is one valid subgradient, finite, as in
``geometry.primitives``. The formulas are those of ``geometry.primitives`` (the reference the
tests compare against); padded obstacles get a benign unit shape and ``FAR``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from chomp_jax.geometry.world import World

__all__ = ["nearest_planes"]


def _sqrt0(s2: jax.Array) -> jax.Array:
    """√s2 with a finite (zero) gradient at 0."""
    pos = s2 > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, s2, 1.0)), 0.0)


def _inv0(n: jax.Array) -> jax.Array:
    """1/n, and 0 where n is 0."""
    pos = n > 0
    return jnp.where(pos, 1.0 / jnp.where(pos, n, 1.0), 0.0)


def _col(a: jax.Array) -> jax.Array:
    """(N,) obstacle parameters -> (N, 1), broadcasting against (..., N, S)."""
    return a[:, None]


def _local(xs, center, rot):
    """World planes (3 × (..., 1, S)) into each obstacle frame: 3 × (..., N, S)."""
    d = [xs[i] - _col(center[:, i]) for i in range(3)]
    return [d[0] * _col(rot[:, 0, j]) + d[1] * _col(rot[:, 1, j]) + d[2] * _col(rot[:, 2, j])
            for j in range(3)]


def _to_world(g, rot):
    """Local gradient planes (3 × (..., N, S)) back to the world frame (x = c + R p)."""
    return [g[0] * _col(rot[:, i, 0]) + g[1] * _col(rot[:, i, 1]) + g[2] * _col(rot[:, i, 2])
            for i in range(3)]


def _sanitized(group, dtype, defaults: dict[str, float]):
    """A group's parameters with padded entries replaced by a benign unit shape."""
    m = jnp.asarray(group.mask)
    out = {}
    for name, default in defaults.items():
        x = jnp.asarray(getattr(group, name)).astype(dtype)
        mm = m.reshape(m.shape + (1,) * (x.ndim - 1))
        if name == "rot":
            out[name] = jnp.where(mm, x, jnp.broadcast_to(jnp.eye(3, dtype=dtype), x.shape))
        else:
            out[name] = jnp.where(mm, x, jnp.asarray(default, dtype))
    return m, out


def _group_planes(kind: str, group, xs, dtype, with_grad: bool):
    """Signed distances (..., N, S) to one group's obstacles and their world gradients."""
    if kind == "spheres":
        m, g = _sanitized(group, dtype, {"center": 0.0, "radius": 1.0})
        d = [xs[i] - _col(g["center"][:, i]) for i in range(3)]
        n = _sqrt0(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        sdf = n - _col(g["radius"])
        grad = [di * _inv0(n) for di in d] if with_grad else None
    elif kind == "planes":
        m, g = _sanitized(group, dtype, {"point": 0.0, "normal": 0.0})
        normal = jnp.where(m[:, None], g["normal"], jnp.asarray([0.0, 0.0, 1.0], dtype))
        sdf = sum((xs[i] - _col(g["point"][:, i])) * _col(normal[:, i]) for i in range(3))
        grad = [jnp.broadcast_to(_col(normal[:, i]), sdf.shape) for i in range(3)] \
            if with_grad else None
    elif kind == "boxes":
        m, g = _sanitized(group, dtype, {"center": 0.0, "rot": 0.0, "half": 1.0})
        p = _local(xs, g["center"], g["rot"])
        q = [jnp.abs(p[j]) - _col(g["half"][:, j]) for j in range(3)]
        qp = [jnp.maximum(v, 0.0) for v in q]
        outside = _sqrt0(qp[0] * qp[0] + qp[1] * qp[1] + qp[2] * qp[2])
        qmax = jnp.maximum(jnp.maximum(q[0], q[1]), q[2])
        sdf = outside + jnp.minimum(qmax, 0.0)
        grad = None
        if with_grad:
            inv = _inv0(outside)
            inside = qmax < 0
            # The inside term's subgradient goes to one largest coordinate (x before y, z).
            first = [q[0] == qmax, (q[1] == qmax) & (q[0] != qmax),
                     (q[2] == qmax) & (q[0] != qmax) & (q[1] != qmax)]
            gl = [jnp.sign(p[j]) * (qp[j] * inv + jnp.where(inside & first[j], 1.0, 0.0))
                  for j in range(3)]
            grad = _to_world(gl, g["rot"])
    elif kind == "cylinders":
        m, g = _sanitized(group, dtype, {"center": 0.0, "rot": 0.0, "radius": 1.0,
                                         "half_height": 1.0})
        p = _local(xs, g["center"], g["rot"])
        rho = _sqrt0(p[0] * p[0] + p[1] * p[1])
        dr = rho - _col(g["radius"])
        da = jnp.abs(p[2]) - _col(g["half_height"])
        a, b = jnp.maximum(dr, 0.0), jnp.maximum(da, 0.0)
        outside = _sqrt0(a * a + b * b)
        inner = jnp.minimum(jnp.maximum(dr, da), 0.0)
        sdf = outside + inner
        grad = None
        if with_grad:
            inv = _inv0(outside)
            inside = jnp.maximum(dr, da) < 0
            wr = a * inv + jnp.where(inside & (dr >= da), 1.0, 0.0)
            wa = b * inv + jnp.where(inside & (da > dr), 1.0, 0.0)
            irho = _inv0(rho)
            gl = [wr * p[0] * irho, wr * p[1] * irho, wa * jnp.sign(p[2])]
            grad = _to_world(gl, g["rot"])
    elif kind == "capsules":
        m, g = _sanitized(group, dtype, {"center": 0.0, "rot": 0.0, "radius": 1.0,
                                         "half_length": 1.0})
        p = _local(xs, g["center"], g["rot"])
        hl = _col(g["half_length"])
        off = [p[0], p[1], p[2] - jnp.clip(p[2], -hl, hl)]
        n = _sqrt0(off[0] * off[0] + off[1] * off[1] + off[2] * off[2])
        sdf = n - _col(g["radius"])
        grad = _to_world([o * _inv0(n) for o in off], g["rot"]) if with_grad else None
    else:  # pragma: no cover - the groups are fixed
        raise ValueError(kind)
    return m, sdf, grad


GROUPS = ("spheres", "boxes", "cylinders", "capsules", "planes")
"""Obstacle groups in the order ``geometry.distance.obstacle_distances`` concatenates them."""


def nearest_planes(world: World, centers: jax.Array, radii: jax.Array, far: float,
                   with_grad: bool = False):
    """Distance of each sphere to its nearest obstacle, and its spatial gradient.

    Args:
      world: the obstacles.
      centers: (..., S, 3) sphere centres.
      radii: (S,) sphere radii.
      far: the distance reported where no real obstacle exists (``geometry.distance.FAR``).
      with_grad: also return the gradient.

    Returns:
      ``(d, grad)``: d (..., S) = min over real obstacles of sdf − radius (``far`` if none;
      ties go to the first obstacle in ``GROUPS`` order, as ``jnp.argmin``); grad
      (..., S, 3) ∂d/∂centre of that obstacle (zeros where d is ``far``), or None.
    """
    dtype = centers.dtype
    xs = [centers[..., None, :, i] for i in range(3)]  # 3 × (..., 1, S)
    best = jnp.full(centers.shape[:-1], far, dtype)
    gbest = [jnp.zeros(centers.shape[:-1], dtype) for _ in range(3)] if with_grad else None
    for kind in GROUPS:
        group = getattr(world, kind)
        if group.mask.shape[0] == 0:
            continue
        m, sdf, grad = _group_planes(kind, group, xs, dtype, with_grad)
        d = jnp.where(m[:, None], sdf, jnp.asarray(far, dtype))  # (..., N, S)
        k = jnp.argmin(d, axis=-2)  # first minimum of the group
        onehot = jnp.arange(d.shape[-2])[:, None] == k[..., None, :]
        # The minimum read through the one-hot (one term): differentiated, it passes the
        # tangent of the argmin alone. (``jnp.min``'s derivative compares the operand with
        # the minimum, which XLA may recompute in another fusion with other rounding.)
        dk = jnp.sum(jnp.where(onehot, d, 0.0), axis=-2)
        better = dk < best  # strictly: an earlier group keeps a tie
        best = jnp.where(better, dk, best)
        if with_grad:
            onehot = onehot & m[:, None]
            for i in range(3):
                gi = jnp.sum(jnp.where(onehot, grad[i], 0.0), axis=-2)
                gbest[i] = jnp.where(better, gi, gbest[i])
    real = best < far
    d = jnp.where(real, best - radii.astype(dtype), jnp.asarray(far, dtype))
    if not with_grad:
        return d, None
    g = jnp.stack([jnp.where(real, gi, 0.0) for gi in gbest], axis=-1)
    return d, g
