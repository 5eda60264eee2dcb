"""Built-in problems: the lesson's 2-D example and a planar-arm scene."""

from __future__ import annotations

from collections.abc import Callable

import jax.numpy as jnp
import numpy as np

from chomp_jax.geometry.world import Boxes, Capsules, Cylinders, Planes, Spheres, World
from chomp_jax.problems.problem import Problem
from chomp_jax.robots.planar import planar_arm
from chomp_jax.robots.point import point_robot


def spheres_world(centers, radii, dtype=None) -> World:
    """A world of spheres only (other groups empty).

    Args:
      centers: (N, 3) sphere centres.
      radii: (N,) radii.
      dtype: float dtype.

    Returns:
      ``World``.
    """
    dtype = dtype or jnp.result_type(float)
    c = jnp.asarray(np.asarray(centers, float).reshape(-1, 3), dtype)
    r = jnp.asarray(np.asarray(radii, float).reshape(-1), dtype)
    z3 = jnp.zeros((0, 3), dtype)
    z33 = jnp.zeros((0, 3, 3), dtype)
    z = jnp.zeros((0,), dtype)
    m = jnp.zeros((0,), bool)
    return World(
        spheres=Spheres(c, r, jnp.ones(r.shape, bool)),
        boxes=Boxes(z3, z33, z3, m),
        cylinders=Cylinders(z3, z33, z, z, m),
        capsules=Capsules(z3, z33, z, z, m),
        planes=Planes(z3, z3, m),
    )


def seed_point2d(dtype=None) -> Problem:
    """The lesson's example: a 2-D point from (−1, 0) to (1, 0) around a disc of radius 0.5.

    The disc at the origin is a sphere in the plane z = 0. The straight line runs through
    the disc's centre, a symmetric trap for gradient descent (the obstacle gradient on the
    line points along it), which seeds break.

    Args:
      dtype: float dtype.

    Returns:
      ``Problem`` named ``"seed_point2d"``.
    """
    dtype = dtype or jnp.result_type(float)
    return Problem(
        robot=point_robot(2, lower=-3.0, upper=3.0, dtype=dtype),
        world=spheres_world([[0.0, 0.0, 0.0]], [0.5], dtype),
        start=jnp.asarray([-1.0, 0.0], dtype),
        goal=jnp.asarray([1.0, 0.0], dtype),
        name="seed_point2d",
    )


def planar_arm_problem(dtype=None) -> Problem:
    """A 3-link planar arm that must fold its elbow to swing past a disc.

    The straight line in joint space sweeps the forearm through the disc; bending the
    elbow on the way clears it.

    Args:
      dtype: float dtype.

    Returns:
      ``Problem`` named ``"planar_arm"``.
    """
    dtype = dtype or jnp.result_type(float)
    return Problem(
        robot=planar_arm((1.0, 0.8, 0.6), radius=0.05, spheres_per_link=5, limit=2.2,
                         dtype=dtype),
        world=spheres_world([[1.0, 1.7, 0.0], [-1.5, 0.5, 0.0]], [0.25, 0.3], dtype),
        start=jnp.asarray([0.0, 0.2, 0.2], dtype),
        goal=jnp.asarray([2.0, -0.2, -0.2], dtype),
        name="planar_arm",
    )


FACTORIES: dict[str, Callable[..., Problem]] = {
    "seed_point2d": seed_point2d,
    "planar_arm": planar_arm_problem,
}
"""The built-in problem factories by their config name (``problems.kind``)."""
