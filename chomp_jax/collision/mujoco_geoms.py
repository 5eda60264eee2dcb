"""MuJoCo geom types of the obstacle kinds of a ``World``.

One table for every module that turns a world's obstacles into MuJoCo geoms (the MuJoCo-C
checker of ``chomp_jax.collision.check`` and the MJX collision backend). It lives here, not
in ``chomp_jax.geometry``, because the geometry package does not depend on MuJoCo.
"""

from __future__ import annotations

from types import MappingProxyType

import mujoco

from chomp_jax.geometry.build import KINDS

__all__ = ["MJ_GEOM_TYPES"]

MJ_GEOM_TYPES = MappingProxyType({
    "spheres": mujoco.mjtGeom.mjGEOM_SPHERE,
    "boxes": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinders": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsules": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "planes": mujoco.mjtGeom.mjGEOM_PLANE,
})
"""Obstacle kind (a name of ``chomp_jax.geometry.build.KINDS``) -> ``mujoco.mjtGeom``."""

if tuple(MJ_GEOM_TYPES) != KINDS:  # pragma: no cover - a new obstacle kind needs a type here
    raise ImportError(f"MJ_GEOM_TYPES {tuple(MJ_GEOM_TYPES)} does not list KINDS {KINDS}")
