"""The robot contract shared by every kinematic model.

A robot is a pytree: joint limits and collision spheres are traced arrays, the forward
kinematics function and joint names are static. Every robot, from a 2-D point to a Panda
loaded through MuJoCo, is seen by the costs and optimizers only through ``sphere_centers``:
the world positions of its collision spheres (points are spheres of radius 0).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax._pytree import pytree_dataclass, static_field
from chomp_jax.numerics import safe_norm


@pytree_dataclass
class Robot:
    """A kinematic chain covered by collision spheres.

    Attributes:
      lower: (dof,) lower joint limits; ``-inf`` for an unlimited joint.
      upper: (dof,) upper joint limits; ``+inf`` for an unlimited joint.
      radii: (S,) collision sphere radii (0 for a point).
      self_pairs: (P, 2) int32 indices of sphere pairs checked for self-collision (P may be 0).
      params: pytree of traced kinematic parameters handed to ``fk`` (link lengths, an
        ``mjx.Model``, ...).
      fk: static function ``fk(params, q) -> (S, 3)`` sphere centres in the world frame for
        one configuration ``q`` of shape (dof,).
      joint_names: static tuple of dof joint names.
      name: static robot name.
      sphere_link: static tuple of S link names, one per sphere (for reports).
      self_blocks: static ``((a0, a1, b0, b1), ...)``: ``self_pairs`` is, in order, the
        row-major enumeration of the sphere-index rectangles [a0, a1) x [b0, b1) (all sphere
        pairs of a checked link pair; see ``pair_blocks``). When given, self distances are
        computed block by block from contiguous slices (no gather, whose gradient is a
        scatter-add, so the value and gradient are cheaper). Empty: the gather path.
    """

    lower: jax.Array
    upper: jax.Array
    radii: jax.Array
    self_pairs: jax.Array
    params: Any
    fk: Callable[[Any, jax.Array], jax.Array] = static_field()
    joint_names: tuple[str, ...] = static_field()
    name: str = static_field(default="robot")
    sphere_link: tuple[str, ...] = static_field(default=())
    self_blocks: tuple[tuple[int, int, int, int], ...] = static_field(default=())

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def num_spheres(self) -> int:
        """Number of collision spheres S."""
        return self.radii.shape[0]

    def sphere_centers(self, q: jax.Array) -> jax.Array:
        """World positions of the collision spheres.

        Args:
          q: (..., dof) configurations; leading axes are vmapped.

        Returns:
          (..., S, 3) sphere centres.
        """
        fn = lambda x: self.fk(self.params, x)  # noqa: E731
        for _ in range(q.ndim - 1):
            fn = jax.vmap(fn)
        return fn(q)

    def self_distances(self, centers: jax.Array) -> jax.Array:
        """Signed distances between the checked self-collision sphere pairs.

        Args:
          centers: (..., S, 3) sphere centres from ``sphere_centers``.

        Returns:
          (..., P) surface-to-surface distances (negative when penetrating).
        """
        num_pairs = self.self_pairs.shape[0]
        if self.self_blocks and sum((a1 - a0) * (b1 - b0)
                                    for a0, a1, b0, b1 in self.self_blocks) == num_pairs:
            parts = []
            for a0, a1, b0, b1 in self.self_blocks:
                diff = centers[..., a0:a1, None, :] - centers[..., None, b0:b1, :]
                d = (safe_norm(diff, axis=-1) - self.radii[a0:a1, None]
                     - self.radii[None, b0:b1])
                parts.append(d.reshape(d.shape[:-2] + (-1,)))
            return jnp.concatenate(parts, axis=-1)
        i, j = self.self_pairs[:, 0], self.self_pairs[:, 1]
        diff = centers[..., i, :] - centers[..., j, :]
        dist = safe_norm(diff, axis=-1)
        return dist - self.radii[i] - self.radii[j]


def pair_blocks(pairs: Any) -> tuple[tuple[int, int, int, int], ...]:
    """Split sphere pairs into row-major rectangles of contiguous indices, if they are.

    Args:
      pairs: (P, 2) integer sphere-index pairs (host array).

    Returns:
      ``((a0, a1, b0, b1), ...)`` such that enumerating ``i in range(a0, a1)``,
      ``j in range(b0, b1)`` block after block reproduces ``pairs`` in order; ``()`` if the
      pairs are not of that form or there are none (then the gather path is used).
    """
    p = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    blocks, s = [], 0
    while s < len(p):
        i0, j0 = int(p[s, 0]), int(p[s, 1])
        nb = 1
        while s + nb < len(p) and p[s + nb, 0] == i0 and p[s + nb, 1] == j0 + nb:
            nb += 1
        na = 1
        while s + (na + 1) * nb <= len(p):
            row = p[s + na * nb: s + (na + 1) * nb]
            if not (np.all(row[:, 0] == i0 + na) and np.array_equal(row[:, 1],
                                                                    np.arange(j0, j0 + nb))):
                break
            if s + (na + 1) * nb < len(p) and p[s + (na + 1) * nb, 0] == i0 + na:
                break  # that row continues past j0 + nb: not part of this rectangle
            na += 1
        blocks.append((i0, i0 + na, j0, j0 + nb))
        s += na * nb
    if len(blocks) > max(1, len(p) // 4):
        return ()  # scattered pairs: many tiny blocks would cost more than the gather
    return tuple(blocks)
