"""Host-side measurements of solved trajectories (for reports and plots)."""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import numpy as np

from chomp_jax import _xla
from chomp_jax.costs import trajectory_clearance
from chomp_jax.problems.problem import problem_axes
from chomp_jax.runtime.problem_set import ProblemSet


def _clearance(p: Any, t: Any) -> Any:
    return jax.vmap(trajectory_clearance, in_axes=(problem_axes(p), 0))(p, t)


@functools.cache
def _clearance_fn(mjx: bool) -> Any:
    """One jitted clearance function per XLA option set (reused across calls)."""
    return _xla.cpu_jit(_clearance, mjx=mjx)


def waypoint_clearance(problems: ProblemSet, trajectories: Any, mjx: bool = False,
                       indices: Any = None, size: int | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Smallest signed distances to the world and between self pairs at every waypoint.

    Args:
      problems: N problems.
      trajectories: (M, T, dof) trajectories: of every problem, or of ``indices``.
      mjx: compile with the MJX-friendly XLA:CPU options.
      indices: (M,) host indices of the problems the trajectories belong to (None: all).
      size: pad the batch to this many (repeating the last) so that calls of different
        lengths share one compile; None: no padding.

    Returns:
      ``(world, self)``: two (M, T) host arrays (``self`` is a large constant for robots
      without self-collision pairs).
    """
    idx = np.arange(len(problems)) if indices is None else np.asarray(indices)
    traj = np.asarray(trajectories)
    m = idx.shape[0]
    if size is not None and size > m:
        pad = np.full(size - m, m - 1)
        idx = np.concatenate([idx, idx[pad]])
        traj = np.concatenate([traj, traj[pad]])
    world, self_ = _clearance_fn(bool(mjx))(problems.take(idx), traj)
    return np.asarray(world)[:m], np.asarray(self_)[:m]


def arm_centers(problems: ProblemSet, records: Sequence[Mapping[str, Any]],
                limit: int = 6) -> dict[tuple[str, str], np.ndarray]:
    """Sphere centres (T, S, 3) along the first ``limit`` records' trajectories (for plots)."""
    fk = jax.jit(problems.robot.sphere_centers)
    return {(r["problem"], r["label"]): np.asarray(fk(np.asarray(r["trajectory"])))
            for r in records[:limit]}
