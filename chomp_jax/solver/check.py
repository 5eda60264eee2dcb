"""The fine-resolution validity check: the only judge of success."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from chomp_jax.costs import trajectory_clearance
from chomp_jax.trajectory import resample_by_arclength


class Check(NamedTuple):
    """Outcome of ``fine_check`` for one trajectory (all () arrays).

    Attributes:
      valid: collision-free, within limits, finite, exact endpoints, fine enough.
      collision_free: no world or self distance below 0 at the checked configurations.
      in_limits: every waypoint within the joint limits.
      fine_enough: the checked configurations are at most ``resolution`` apart per joint.
      finite: trajectory and distances are finite.
      endpoints_ok: first and last waypoints equal start and goal exactly.
      endpoints_free: start and goal themselves are collision-free.
      min_distance: smallest signed distance (world or self) over the checked configurations.
      spacing: largest per-joint step between checked configurations.
    """

    valid: jax.Array
    collision_free: jax.Array
    in_limits: jax.Array
    fine_enough: jax.Array
    finite: jax.Array
    endpoints_ok: jax.Array
    endpoints_free: jax.Array
    min_distance: jax.Array
    spacing: jax.Array

    @classmethod
    def failed(cls, dtype: Any) -> Check:
        """A check that passed nothing (the loop's value before the first check)."""
        false = jnp.zeros((), bool)
        zero = jnp.zeros((), dtype)
        return cls(false, false, false, false, false, false, false, zero, zero)


def fine_check(problem: Any, traj: jax.Array, resolution, check_points: int):
    """Validate a trajectory at fine resolution, independently of the optimizer's cost.

    Args:
      problem: ``Problem``.
      traj: (T, dof) trajectory with endpoints.
      resolution: largest allowed per-joint step between checked configurations.
      check_points: static number of extra configurations placed by arclength.

    Returns:
      ``Check`` of () arrays.
    """
    pts, spacing = resample_by_arclength(traj, check_points)
    world_min, self_min = trajectory_clearance(problem, pts)
    clearance = jnp.minimum(world_min, self_min)
    min_d = jnp.min(clearance)
    # The waypoints come first in pts: rows 0 and T − 1 are the endpoints.
    endpoints_free = (clearance[0] >= 0.0) & (clearance[traj.shape[0] - 1] >= 0.0)
    lo, hi = problem.robot.lower, problem.robot.upper
    in_limits = jnp.all((traj >= lo) & (traj <= hi))
    finite = jnp.all(jnp.isfinite(traj)) & jnp.all(jnp.isfinite(clearance))
    endpoints_ok = jnp.all(traj[0] == problem.start) & jnp.all(traj[-1] == problem.goal)
    free = min_d >= 0.0
    fine_enough = spacing <= resolution
    valid = free & in_limits & finite & endpoints_ok & fine_enough
    return Check(valid=valid, collision_free=free, in_limits=in_limits, fine_enough=fine_enough,
                 finite=finite, endpoints_ok=endpoints_ok, endpoints_free=endpoints_free,
                 min_distance=min_d, spacing=spacing)


def min_clearance(problem: Any, traj: jax.Array) -> jax.Array:
    """Smallest world or self distance over the waypoints of one trajectory (coarse)."""
    world_min, self_min = trajectory_clearance(problem, traj)
    return jnp.minimum(jnp.min(world_min), jnp.min(self_min))
