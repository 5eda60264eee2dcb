"""Collision backends with one contract (``CollisionBackend``), chosen once from a table.

``get_backend(name_or_backend)`` returns a frozen, hashable backend object; every cost and
check takes that object, never a name. ``backend.sphere_distances(world, centers, radii)``
gives (..., S) signed distances of sphere surfaces to the world, and
``backend(robot, world, q)`` the (S,) distances at one configuration; ``jax.vmap`` and
``jax.grad`` go through both.

* ``"spheres"`` (``SpheresBackend``, default): analytic primitive distances in pure JAX;
  exact for every primitive kind and unclipped; the faster backend on the CPU
  (``benchmarks/collision_backends.py``).
* ``"mjx"`` (``MjxBackend``): MuJoCo MJX's collision pipeline; exact only within its
  ``margin`` (clipped beyond) and inexact for cylinders.

``check_trajectory_mujoco`` (in ``chomp_jax.collision.check``) is an independent MuJoCo-C
checker for confirming results.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from chomp_jax.collision.base import CollisionBackend
from chomp_jax.collision.spheres import SpheresBackend

BACKENDS = ("spheres", "mjx")
"""Names accepted by ``get_backend``, in the order of the docs."""

DEFAULT_BACKEND = "spheres"
"""The default backend (faster at equal accuracy on the CPU)."""


def _backend_class(name: str) -> type[CollisionBackend]:
    if name == "spheres":
        return SpheresBackend
    if name == "mjx":
        # MJX is imported only when its backend is asked for.
        from chomp_jax.collision.mjx_backend import MjxBackend

        return MjxBackend
    raise ValueError(f"unknown collision backend {name!r}; expected one of {BACKENDS}")


def get_backend(backend: str | CollisionBackend = DEFAULT_BACKEND,
                **options: Any) -> CollisionBackend:
    """Return a collision backend object from its name (or the object itself).

    Args:
      backend: ``"spheres"``, ``"mjx"`` or a ``CollisionBackend`` (returned as is).
      **options: the backend's fields (``margin`` for ``"mjx"``); only with a name.

    Returns:
      The frozen, hashable ``CollisionBackend``.

    Raises:
      ValueError: for an unknown name or option.
    """
    if isinstance(backend, CollisionBackend):
        if options:
            raise ValueError("options are given with a backend name, not a backend object")
        return backend
    cls = _backend_class(backend)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise ValueError(f"unknown options for the {backend} backend: {unknown} "
                         f"(known: {sorted(known)})")
    return cls(**options)


def __getattr__(attr: str) -> Any:
    if attr == "check_trajectory_mujoco":
        from chomp_jax.collision.check import check_trajectory_mujoco

        return check_trajectory_mujoco
    raise AttributeError(attr)


__all__ = [
    "BACKENDS",
    "DEFAULT_BACKEND",
    "CollisionBackend",
    "SpheresBackend",
    "check_trajectory_mujoco",
    "get_backend",
]
