"""The collision-backend contract shared by every backend."""

from __future__ import annotations

from typing import ClassVar

import jax

from chomp_jax.geometry.world import World
from chomp_jax.robots.base import Robot


class CollisionBackend:
    """Signed distances of robot collision spheres to a world.

    A backend is a frozen, hashable object (a static argument of ``solve``); its options
    are its fields. Subclasses implement ``sphere_distances``; everything else derives
    from it. Gradients are ``jax.grad`` through it.
    """

    name: ClassVar[str] = ""

    def sphere_distances(self, world: World, centers: jax.Array, radii: jax.Array) -> jax.Array:
        """Signed distance of each sphere's surface to the nearest obstacle.

        Args:
          world: one (unbatched) world; padded obstacles are ignored.
          centers: (..., S, 3) sphere centres; leading axes are batched.
          radii: (S,) sphere radii.

        Returns:
          (..., S) signed distances (negative when penetrating).
        """
        raise NotImplementedError

    def distances(self, robot: Robot, world: World, q: jax.Array) -> jax.Array:
        """(S,) signed distances of the robot's spheres at configuration ``q`` (dof,)."""
        return self.sphere_distances(world, robot.sphere_centers(q), robot.radii)

    def __call__(self, robot: Robot, world: World, q: jax.Array) -> jax.Array:
        """Alias of ``distances``."""
        return self.distances(robot, world, q)
