"""Checks of user input before anything is traced: one clear error per bad field."""

from __future__ import annotations

from typing import Any

import jax
import numpy as np

from chomp_jax.planners.base import Planner


def validate_inputs(problem: Any, planner: Any, num_waypoints: int, num_seeds: int) -> None:
    """Raise ``ValueError`` (``TypeError`` for a non-planner) for bad input before tracing.

    Checks shapes (start/goal (dof,) matching the robot), finiteness, start and goal within
    joint limits, T ≥ 3, num_seeds ≥ 1, and the planner's own hyperparameter ranges
    (``Planner.validate``: positive weights and clearance, a positive-definite smoothness
    metric, ...).

    Args:
      problem: ``Problem`` with concrete (non-traced) arrays, possibly batched.
      planner: a ``Planner`` with concrete values, possibly batched.
      num_waypoints: T.
      num_seeds: number of seeds.
    """
    if not isinstance(planner, Planner):
        raise TypeError(f"planner must be a chomp_jax planner (Chomp, Stomp, ...), "
                        f"got {type(planner).__name__}")
    if int(num_waypoints) < 3:
        raise ValueError(f"num_waypoints must be >= 3 (start, goal and one interior), "
                         f"got {num_waypoints}")
    if int(num_seeds) < 1:
        raise ValueError(f"num_seeds must be >= 1, got {num_seeds}")
    robot = problem.robot
    dof = robot.dof
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    for name in ("start", "goal"):
        x = np.asarray(getattr(problem, name))
        if x.shape[-1:] != (dof,):
            raise ValueError(f"problem.{name} must have shape (..., {dof}) for robot "
                             f"{robot.name!r} with joints {robot.joint_names}, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"problem.{name} contains NaN or inf: {x}")
        bad = (x < lo) | (x > hi)
        if np.any(bad):
            j = int(np.argwhere(bad)[0][-1])
            raise ValueError(
                f"problem.{name} is outside the joint limits: joint {robot.joint_names[j]!r} "
                f"= {x[..., j]} not in [{lo[j]}, {hi[j]}]")
    for leaf_path, leaf in jax.tree_util.tree_leaves_with_path(problem.world):
        arr = np.asarray(leaf)
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise ValueError(f"problem.world{jax.tree_util.keystr(leaf_path)} contains NaN/inf")
    planner.validate()
