"""The result of a solve."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import numpy as np

from chomp_jax.solver.status import status_name


class Result(NamedTuple):
    """Outcome of ``solve`` for one problem (leading axes appear under vmap).

    Attributes:
      trajectory: (T, dof) best trajectory, endpoints included.
      success: () bool, True only if the fine-resolution check passed.
      status: () int32 ``Status`` code.
      iterations: () int32 iterations the returned seed ran.
      cost: () final total cost of the returned trajectory (the planner's objective; with
        ``polish_blocks`` > 0, the polishing objective: ``clearance`` scaled by the
        planner's ``polish_clearance_scale``).
      cost_history: (num_iterations,) cost of the returned seed per iteration (the last
        value repeats after it stopped).
      min_distance: () smallest signed distance (world or self) along the checked path.
      seed_index: () int32 which seed was returned (−1: the global path's own waypoints,
        returned when no optimized seed passed the check).
      check_spacing: () largest per-joint step between checked configurations.
      seeds_success: (num_seeds,) bool, seeds verified valid (the loop fine-checks one
        candidate seed per check, so unverified seeds read False).
      global_seeded: () bool, the seeds came from the global stage (``seeding``).
      timed: ``TimedTrajectory`` of the returned trajectory when ``solve`` was given a
        ``timing`` spec (time, position, velocity, acceleration and jerk at the control
        period, duration, peak ratios to the limits, a timing status), else None.
      term_values: (num_terms,) unweighted value of each user ``CostTerm`` at the returned
        trajectory, in the order of ``solve``'s ``terms`` (``CostTerm.value``: Σ_t f(q_t)·dt
        or J for a cost, the penalty for a constraint); the objective ``cost`` holds
        ``Σ_i weight_i · term_values_i``. (0,) without terms.
      constraint_min: (num_terms,) smallest g of each constraint term over the
        configurations the fine check checked (per-configuration terms) or on the
        waypoints (trajectory terms); ≥ 0 for all when ``success``; NaN for cost terms.
      goal_index: () int32 goal of a goal set, or IK slot of a pose goal, that the returned
        trajectory ends at (``chomp_jax.solver.goal_set``); None for a joint goal.
      position_error: () metres, forward kinematics of the last waypoint against a pose
        goal (the largest over its links); None unless the goal is a pose.
      orientation_error: () radians, likewise.
      first_valid_cost: () the objective (as ``cost``) of the first valid trajectory the
        solve found (NaN: none); with ``polish_blocks`` > 0 ``cost`` ≤ it on success, else
        equal.
      first_valid_trajectory: (T, dof) that first valid trajectory (the returned one when
        nothing was polished; meaningless where ``first_valid_cost`` is NaN).
      first_valid_duration: () its motion time in seconds under the ``timing`` spec (NaN:
        none); None without ``timing``.
      polished_blocks: () int32 blocks the solve ran after its first valid trajectory.
    """

    trajectory: jax.Array
    success: jax.Array
    status: jax.Array
    iterations: jax.Array
    cost: jax.Array
    cost_history: jax.Array
    min_distance: jax.Array
    seed_index: jax.Array
    check_spacing: jax.Array
    seeds_success: jax.Array
    global_seeded: jax.Array
    timed: Any = None
    term_values: Any = None
    constraint_min: Any = None
    goal_index: Any = None
    position_error: Any = None
    orientation_error: Any = None
    first_valid_cost: Any = None
    first_valid_trajectory: Any = None
    first_valid_duration: Any = None
    polished_blocks: Any = None

    def status_names(self) -> np.ndarray:
        """Status names with the same shape as ``status``."""
        codes = np.asarray(self.status)
        return np.vectorize(status_name, otypes=[object])(codes)
