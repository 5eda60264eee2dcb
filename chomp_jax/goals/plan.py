"""Planning to a pose goal, with the IK solutions and per-slot outcomes in the result.

``plan_to_pose(problem, goal, ...)`` is ``chomp_jax.solve`` on the problem with its goal
replaced by the pose goal (``chomp_jax.solver.goal_set``: ``chomp_jax.goals.ik.ik`` gives K
joint goals, each an ordinary joint-goal solve, ``strategy="batch"`` in one ``jax.vmap``
keeping the valid trajectory of lowest objective, ``"sequential"`` one by one until the
first success), returning a ``PosePlanResult`` that keeps the ``IKResult`` and each slot's
success and cost beside the chosen ``Result``.

Success is judged independently of the optimizer: the solver's fine check passed (its
``Result.success``), the goal came from a valid IK slot, and forward kinematics of the
returned trajectory's last waypoint is within the goal's tolerances
(``chomp_jax.goals.pose.pose_within``); the errors are in the result.
"""

from __future__ import annotations

import enum
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.goals.ik import IKResult
from chomp_jax.goals.pose import PoseGoal
from chomp_jax.problems.problem import Problem
from chomp_jax.solver import Result, solve
from chomp_jax.solver.goal_set import solve_goal_set
from chomp_jax.solver.status import Status

__all__ = ["PosePlanResult", "PoseStatus", "plan_to_pose", "pose_status_name"]


class PoseStatus(enum.IntEnum):
    """Outcome of ``plan_to_pose``."""

    SUCCESS = 0
    NO_IK_SOLUTION = 1
    PLAN_FAILED = 2
    POSE_NOT_REACHED = 3

    @property
    def label(self) -> str:
        """Lower-case name (``"no_ik_solution"``)."""
        return self.name.lower()


def pose_status_name(code: int) -> str:
    """Name of a ``PoseStatus`` code."""
    return PoseStatus(int(code)).label


class PosePlanResult(NamedTuple):
    """Outcome of ``plan_to_pose`` (leading axes appear under vmap).

    Attributes:
      result: ``Result`` of the returned trajectory (the best valid one, else the best
        attempt of a valid IK goal, else slot 0).
      success: () bool: fine check passed, valid IK goal, final pose within tolerances.
      status: () int32 ``PoseStatus`` code.
      goal_index: () int32 IK slot of the returned trajectory.
      position_error: () metres, forward kinematics of the last waypoint.
      orientation_error: () radians.
      goal_success: (K,) bool, success of each slot's plan (same three conditions).
      goal_cost: (K,) objective of each slot's trajectory.
      ik: ``IKResult`` whose K slots were the joint goals.
    """

    result: Result
    success: jax.Array
    status: jax.Array
    goal_index: jax.Array
    position_error: jax.Array
    orientation_error: jax.Array
    goal_success: jax.Array
    goal_cost: jax.Array
    ik: IKResult

    def status_name(self) -> np.ndarray:
        """Status names with the shape of ``status``."""
        return np.vectorize(pose_status_name, otypes=[object])(np.asarray(self.status))


STRATEGIES = ("batch", "sequential")
"""Values of ``plan_to_pose(..., strategy=...)``."""


def plan_to_pose(
    problem: Problem,
    goal: PoseGoal,
    planner: Any,
    key: jax.Array,
    *,
    num_goals: int = 4,
    strategy: str = "batch",
    ik_options: dict[str, Any] | None = None,
    **solve_options: Any,
) -> PosePlanResult:
    """Plan from ``problem.start`` to a pose goal by K IK goals solved in one batch.

    Pure: ``jax.jit`` it with the keyword options bound (``functools.partial``); the
    problem's own ``goal`` is ignored.

    Args:
      problem: ``Problem`` (robot from ``load_robot``, world, start; goal unused).
      goal: ``PoseGoal`` (unbatched).
      planner: a ``Planner`` (``Chomp``, ``Stomp``).
      key: PRNG key (IK seeds and the solves).
      num_goals: static K, IK solutions planned to in one batch.
      strategy: static; ``"batch"``: the K goals are solved together in one ``jax.vmap``
        of ``solve`` and the valid trajectory of lowest objective is kept (the batch runs
        as long as its slowest member). ``"sequential"``: the valid goals are solved one
        after another in IK order (nearest the start first) inside a ``lax.while_loop``,
        which stops at the first success (slots not tried read ``status`` −1 and cost
        +inf in ``goal_cost``).
      ik_options: static keyword options of ``ik`` (``num_seeds``, ``clearance``, ...);
        ``num_solutions`` is ``num_goals``.
      **solve_options: static keyword options of ``chomp_jax.solve`` (``num_waypoints``,
        ``num_seeds``, ...). ``seeding`` defaults to ``"local"`` for ``"batch"``, not
        ``solve``'s ``"auto"`` (which ``"sequential"`` keeps): under ``jax.vmap`` the global
        stage's ``lax.cond`` runs both branches for every member in every block, so
        ``"auto"`` costs several times more per goal on easy problems; pass
        ``seeding="auto"`` for scenes that need the global stage.

    Returns:
      ``PosePlanResult``.
    """
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {STRATEGIES}, got {strategy!r}")
    solve_options.setdefault("seeding", "local" if strategy == "batch" else "auto")
    posed = Problem(problem.robot, problem.world, problem.start, goal, name=problem.name)
    out = solve_goal_set(solve, posed, planner, key, num_goals=num_goals,
                         goal_strategy=strategy, ik_options=ik_options, **solve_options)
    r = out.result
    status = jnp.select(
        [r.status == Status.SUCCESS, r.status == Status.NO_IK_SOLUTION,
         r.status == Status.POSE_NOT_REACHED],
        [PoseStatus.SUCCESS, PoseStatus.NO_IK_SOLUTION, PoseStatus.POSE_NOT_REACHED],
        PoseStatus.PLAN_FAILED).astype(jnp.int32)
    return PosePlanResult(
        result=r._replace(goal_index=None, position_error=None, orientation_error=None),
        success=r.success,
        status=status,
        goal_index=r.goal_index,
        position_error=r.position_error,
        orientation_error=r.orientation_error,
        goal_success=out.goal_success,
        goal_cost=out.goal_cost,
        ik=out.ik,
    )
