"""Planning to a pose goal: IK solutions as joint goals, solved in one batch, best kept.

``plan_to_pose`` runs ``chomp_jax.goals.ik.ik`` for the pose, turns its K slots into K
joint-goal problems (same robot, world and start), solves them in one ``jax.vmap`` of
``chomp_jax.solve`` and keeps the valid trajectory of lowest objective
(``strategy="batch"``), or solves them one by one until the first success
(``strategy="sequential"``). The solver loop is untouched: each is an ordinary joint-goal
solve.

Success is judged independently of the optimizer: the solver's fine check passed (its
``Result.success``), the goal came from a valid IK slot, and forward kinematics of the
returned trajectory's last waypoint is within the goal's tolerances
(``chomp_jax.goals.pose.pose_error``); the errors are in the result.
"""

from __future__ import annotations

import enum
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.goals.ik import IKResult, ik
from chomp_jax.goals.pose import PoseGoal, pose_error
from chomp_jax.problems.problem import Problem
from chomp_jax.solver import Result, solve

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


def _sequential(problem, goal, planner, sol, goals, keys, solve_options):
    """Solve the valid IK goals one after the other until one succeeds (a while_loop)."""
    def one(i):
        p = Problem(problem.robot, problem.world, problem.start, goals[i], name=problem.name)
        return solve(p, planner, keys[i], **solve_options)

    shapes = jax.eval_shape(one, 0)
    num_goals = goals.shape[0]
    results = jax.tree_util.tree_map(
        lambda s: jnp.zeros((num_goals,) + s.shape, s.dtype), shapes)
    results = results._replace(cost=jnp.full(num_goals, jnp.inf, shapes.cost.dtype),
                               status=jnp.full(num_goals, -1, shapes.status.dtype))

    def cond(carry):
        i, _, done = carry
        return (i < num_goals) & ~done & sol.valid[jnp.minimum(i, num_goals - 1)]

    def body(carry):
        i, res, _ = carry
        r = one(i)
        pe, oe = pose_error(problem.robot, goal, r.trajectory[-1])
        ok = r.success & (pe <= goal.position_tolerance) & (oe <= goal.orientation_tolerance)
        res = jax.tree_util.tree_map(lambda a, b: a.at[i].set(b), res, r)
        return i + 1, res, ok

    _, results, _ = jax.lax.while_loop(cond, body, (jnp.zeros((), jnp.int32), results,
                                                    jnp.zeros((), bool)))
    return results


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
    ik_options = dict(ik_options or {})
    ik_options["num_solutions"] = num_goals
    ik_options.setdefault("num_seeds", max(32, num_goals))
    k_ik, k_plan = jax.random.split(key)
    sol = ik(problem, goal, k_ik, **ik_options)

    goals = sol.q.astype(problem.start.dtype)
    keys = jax.random.split(k_plan, num_goals)
    if strategy == "batch":
        problems = Problem(problem.robot, problem.world, problem.start, goals,
                           name=problem.name)
        axes = Problem(robot=jax.tree_util.tree_map(lambda _: None, problem.robot),
                       world=jax.tree_util.tree_map(lambda _: None, problem.world),
                       start=None, goal=0)
        results = jax.vmap(lambda p, k: solve(p, planner, k, **solve_options),
                           in_axes=(axes, 0))(problems, keys)
    else:
        results = _sequential(problem, goal, planner, sol, goals, keys, solve_options)

    # Independent of the optimizer: forward kinematics of each returned last waypoint.
    pos_err, ori_err = pose_error(problem.robot, goal, results.trajectory[:, -1])
    within = (pos_err <= goal.position_tolerance) & (ori_err <= goal.orientation_tolerance)
    ok = results.success & sol.valid & within
    cost = jnp.where(jnp.isfinite(results.cost), results.cost, jnp.inf)
    # Best: a success of lowest objective; else a valid IK goal's attempt; else slot 0.
    best = jnp.where(jnp.any(ok), jnp.argmin(jnp.where(ok, cost, jnp.inf)),
                     jnp.argmax(sol.valid)).astype(jnp.int32)
    status = jnp.select(
        [~sol.success, jnp.any(ok), ~jnp.any(results.success & sol.valid)],
        [PoseStatus.NO_IK_SOLUTION, PoseStatus.SUCCESS, PoseStatus.PLAN_FAILED],
        PoseStatus.POSE_NOT_REACHED).astype(jnp.int32)
    return PosePlanResult(
        result=jax.tree_util.tree_map(lambda a: a[best], results),
        success=jnp.any(ok),
        status=status,
        goal_index=best,
        position_error=pos_err[best],
        orientation_error=ori_err[best],
        goal_success=ok,
        goal_cost=results.cost,
        ik=sol,
    )
