"""Analytic obstacle geometry: worlds of padded primitives and their signed distances."""

from chomp_jax.geometry.build import (
    KINDS,
    WorldCounts,
    empty_world,
    make_world,
    pad_world,
    pad_worlds,
    quat_to_rot,
    stack_worlds,
    world_counts,
)
from chomp_jax.geometry.distance import FAR, obstacle_distances, world_distance
from chomp_jax.geometry.primitives import (
    box_sdf_local,
    capsule_sdf_local,
    cylinder_sdf_local,
    sdf_box,
    sdf_capsule,
    sdf_cylinder,
    sdf_plane,
    sdf_sphere,
    to_local,
)
from chomp_jax.geometry.world import Boxes, Capsules, Cylinders, Planes, Spheres, World

__all__ = [
    "FAR",
    "KINDS",
    "Boxes",
    "Capsules",
    "Cylinders",
    "Planes",
    "Spheres",
    "World",
    "WorldCounts",
    "box_sdf_local",
    "capsule_sdf_local",
    "cylinder_sdf_local",
    "empty_world",
    "make_world",
    "obstacle_distances",
    "pad_world",
    "pad_worlds",
    "quat_to_rot",
    "sdf_box",
    "sdf_capsule",
    "sdf_cylinder",
    "sdf_plane",
    "sdf_sphere",
    "stack_worlds",
    "to_local",
    "world_counts",
    "world_distance",
]
