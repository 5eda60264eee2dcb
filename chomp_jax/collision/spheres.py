"""Pure-JAX collision backend: robot sphere centres + analytic primitive distances."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax

from chomp_jax.collision.base import CollisionBackend
from chomp_jax.geometry.distance import world_distance
from chomp_jax.geometry.world import World


@dataclasses.dataclass(frozen=True)
class SpheresBackend(CollisionBackend):
    """The ``"spheres"`` backend: exact, unclipped analytic distances for every primitive.

    The distance of a sphere to a world is the minimum over its real obstacles of the
    primitive's signed distance to the centre, minus the radius (``geometry.world_distance``);
    ``geometry.FAR`` for an empty world.
    """

    name: ClassVar[str] = "spheres"

    def sphere_distances(self, world: World, centers: jax.Array, radii: jax.Array) -> jax.Array:
        """See ``CollisionBackend.sphere_distances``."""
        return world_distance(world, centers, radii)
