"""Host-side measurements of solved trajectories (for reports and plots)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import jax
import numpy as np

from chomp_jax import _xla
from chomp_jax.costs import trajectory_clearance
from chomp_jax.problems.problem import problem_axes
from chomp_jax.runtime.problem_set import ProblemSet


def waypoint_clearance(problems: ProblemSet, trajectories: Any, mjx: bool = False
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Smallest signed distances to the world and between self pairs at every waypoint.

    Args:
      problems: N problems.
      trajectories: (N, T, dof) trajectories.
      mjx: compile with the MJX-friendly XLA:CPU options.

    Returns:
      ``(world, self)``: two (N, T) host arrays (``self`` is a large constant for robots
      without self-collision pairs).
    """

    def fn(p: Any, t: Any) -> Any:
        return jax.vmap(trajectory_clearance, in_axes=(problem_axes(p), 0))(p, t)

    stacked = problems.take(np.arange(len(problems)))
    world, self_ = _xla.cpu_jit(fn, mjx=mjx)(stacked, trajectories)
    return np.asarray(world), np.asarray(self_)


def arm_centers(problems: ProblemSet, records: Sequence[Mapping[str, Any]],
                limit: int = 6) -> dict[tuple[str, str], np.ndarray]:
    """Sphere centres (T, S, 3) along the first ``limit`` records' trajectories (for plots)."""
    fk = jax.jit(problems.robot.sphere_centers)
    return {(r["problem"], r["label"]): np.asarray(fk(np.asarray(r["trajectory"])))
            for r in records[:limit]}
