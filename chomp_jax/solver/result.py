"""Result of a solve and its status codes."""

from __future__ import annotations

from typing import NamedTuple

import jax
import numpy as np

SUCCESS = 0
MAX_ITERATIONS = 1
IN_COLLISION = 2
NONFINITE = 3
INFEASIBLE_ENDPOINTS = 4
JOINT_LIMITS = 5
CHECK_TOO_COARSE = 6

STATUS_NAMES = (
    "success",
    "max_iterations",
    "in_collision",
    "nonfinite",
    "infeasible_endpoints",
    "joint_limits",
    "check_too_coarse",
)

STATUS_MESSAGES = (
    "collision-free within joint limits at the check resolution",
    "iteration budget used up while the trajectory was still in collision",
    "optimizer converged (stalled) with the trajectory still in collision",
    "a non-finite value appeared during optimization",
    "start or goal configuration is itself in collision",
    "the trajectory leaves the joint limits",
    "collision-free at the checked points, but the check was coarser than the resolution",
)


def status_name(code: int) -> str:
    """Short name of a status code (e.g. ``"success"``)."""
    return STATUS_NAMES[int(code)]


def status_message(code: int) -> str:
    """Readable message of a status code."""
    return STATUS_MESSAGES[int(code)]


class Result(NamedTuple):
    """Outcome of ``solve`` for one problem (leading axes appear under vmap).

    Attributes:
      trajectory: (T, dof) best trajectory, endpoints included.
      success: () bool, True only if the fine-resolution check passed.
      status: () int32 status code (see ``STATUS_NAMES``).
      iterations: () int32 iterations the returned seed ran.
      cost: () final total cost of the returned trajectory.
      cost_history: (num_iterations,) cost of the returned seed per iteration (the last
        value repeats after it stopped).
      min_distance: () smallest signed distance (world or self) along the checked path.
      seed_index: () int32 which seed was returned.
      check_spacing: () largest per-joint step between checked configurations.
      seeds_success: (num_seeds,) bool, seeds verified valid (the loop fine-checks one
        candidate seed per check, so unverified seeds read False).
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

    def status_names(self) -> np.ndarray:
        """Status names with the same shape as ``status``."""
        codes = np.asarray(self.status)
        return np.vectorize(status_name, otypes=[object])(codes)
