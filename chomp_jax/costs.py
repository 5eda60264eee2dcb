"""Pure cost terms on trajectories; gradients come from ``jax.grad``.

All costs take a full trajectory (T, dof), endpoints included, and return per-waypoint
costs of shape (T,) (STOMP uses them per timestep; CHOMP sums them). Integrals are Riemann
sums with dt = 1/(T − 1), like the smoothness term, so weights mean the same at any T.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from chomp_jax.collision import CollisionBackend, SpheresBackend
from chomp_jax.numerics import safe_norm

SPHERES = SpheresBackend()
"""The default collision backend of every cost."""


def obstacle_potential(d: jax.Array, clearance: jax.Array) -> jax.Array:
    """CHOMP's obstacle potential c(d) of a signed distance d with clearance ε.

    c(d) = −d + ε/2 for d < 0; (d − ε)²/(2ε) for 0 ≤ d < ε; 0 for d ≥ ε. It is C¹, so
    its autodiff gradient is continuous across the two switch points.

    Args:
      d: signed distances (any shape).
      clearance: ε > 0 (traced).

    Returns:
      c(d), same shape as d.
    """
    eps = clearance
    inside = -d + 0.5 * eps
    band = 0.5 * (d - eps) ** 2 / eps
    return jnp.where(d < 0, inside, jnp.where(d < eps, band, 0.0))


def sphere_world_distances(problem: Any, traj: jax.Array,
                           backend: CollisionBackend = SPHERES):
    """Sphere centres and signed sphere-to-world distances along a trajectory.

    Args:
      problem: a ``Problem`` (robot, world, start, goal).
      traj: (T, dof) configurations (any number of rows).
      backend: static ``CollisionBackend`` (``chomp_jax.collision.get_backend``).

    Returns:
      centers: (T, S, 3) sphere centres.
      dist: (T, S) signed distance of each sphere's surface to the nearest obstacle.
    """
    robot = problem.robot
    centers = robot.sphere_centers(traj)
    return centers, backend.sphere_distances(problem.world, centers, robot.radii)


def obstacle_costs(
    problem: Any, traj: jax.Array, clearance: jax.Array, backend: CollisionBackend = SPHERES
) -> jax.Array:
    """Per-waypoint obstacle cost weighted by workspace speed (CHOMP paper, eq. 3).

    cost_t = Σ_s c(d_{t,s}) ‖ẋ_{t,s}‖ dt, with ẋ from central differences of the sphere
    centres (one-sided at the endpoints); the speed factor makes the cost invariant to
    reparameterisation of the path, and autodiff differentiates through it as well.

    Args:
      problem: ``Problem``.
      traj: (T, dof) full trajectory.
      clearance: ε (traced).
      backend: static ``CollisionBackend``.

    Returns:
      (T,) per-waypoint costs.
    """
    return _obstacle_costs_at(problem, problem.robot.sphere_centers(traj), clearance, backend)


def _obstacle_costs_at(problem: Any, centers: jax.Array, clearance: jax.Array,
                       backend: CollisionBackend) -> jax.Array:
    """``obstacle_costs`` from the sphere centres (T, S, 3) of the trajectory."""
    dt = 1.0 / (centers.shape[0] - 1)
    dist = backend.sphere_distances(problem.world, centers, problem.robot.radii)
    vel = jnp.gradient(centers, dt, axis=0)  # (T, S, 3)
    speed = safe_norm(vel, axis=-1)
    return jnp.sum(obstacle_potential(dist, clearance) * speed, axis=-1) * dt


def self_collision_costs(problem: Any, traj: jax.Array, clearance: jax.Array) -> jax.Array:
    """Per-waypoint self-collision cost Σ_pairs c(d_pair) dt, shape (T,)."""
    return _self_costs_at(problem, problem.robot.sphere_centers(traj), clearance)


def _self_costs_at(problem: Any, centers: jax.Array, clearance: jax.Array) -> jax.Array:
    """``self_collision_costs`` from the sphere centres (T, S, 3) of the trajectory."""
    robot = problem.robot
    if robot.self_pairs.shape[0] == 0:
        return jnp.zeros(centers.shape[:1], centers.dtype)
    dt = 1.0 / (centers.shape[0] - 1)
    return robot.self_cost(centers, clearance, obstacle_potential) * dt


def joint_limit_costs(problem: Any, traj: jax.Array, margin: float = 0.0) -> jax.Array:
    """Per-waypoint quadratic penalty on joint-limit violations, shape (T,).

    Infinite limits (unlimited joints) never contribute.
    """
    lo = problem.robot.lower + margin
    hi = problem.robot.upper - margin
    over = jnp.maximum(traj - hi, 0.0) + jnp.maximum(lo - traj, 0.0)
    dt = 1.0 / (traj.shape[0] - 1)
    return 0.5 * jnp.sum(over * over, axis=-1) * dt


def collision_state_costs(
    problem: Any,
    traj: jax.Array,
    obstacle_weight: jax.Array,
    clearance: jax.Array,
    joint_limit_weight: jax.Array,
    backend: CollisionBackend = SPHERES,
) -> jax.Array:
    """Weighted sum of the state costs per waypoint (obstacle, self, joint limits), (T,)."""
    # One forward kinematics for both terms: their cotangents add before one backward pass.
    centers = problem.robot.sphere_centers(traj)
    obs = _obstacle_costs_at(problem, centers, clearance, backend)
    slf = _self_costs_at(problem, centers, clearance)
    jl = joint_limit_costs(problem, traj)
    return obstacle_weight * (obs + slf) + joint_limit_weight * jl


def trajectory_clearance(problem: Any, points: jax.Array, backend: CollisionBackend = SPHERES):
    """Minimum signed distances over configurations: world and self.

    Args:
      problem: ``Problem``.
      points: (M, dof) configurations.
      backend: static ``CollisionBackend``.

    Returns:
      world_min: (M,) min sphere-to-world distance per configuration.
      self_min: (M,) min self-pair distance per configuration (+inf-like if no pairs).
    """
    centers, dist = sphere_world_distances(problem, points, backend)
    world_min = jnp.min(dist, axis=-1)
    robot = problem.robot
    if robot.self_pairs.shape[0] == 0:
        self_min = jnp.full(points.shape[:1], 1e3, points.dtype)
    else:
        self_min = robot.self_min_distance(centers)
    return world_min, self_min
