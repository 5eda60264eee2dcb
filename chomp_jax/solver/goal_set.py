"""Solving to a goal set or a pose goal: K joint goals, each an ordinary joint-goal solve.

A ``Problem`` whose goal is a ``JointGoalSet`` or a pose goal (``PoseGoal`` or a tuple of
them, ``chomp_jax.goals.kinds``) is solved here, by ``chomp_jax.solve``:

1. **Goals.** A set gives its K configurations; a pose goal gives the K slots of
   ``chomp_jax.ik`` (several distinct IK solutions, nearest the start first, each valid or
   not).
2. **Plans.** Each valid goal is planned to by the joint-goal solve, unchanged:
   ``strategy="sequential"`` (default) tries them one after another inside a
   ``lax.while_loop`` (nearest the start first) and stops at the first success;
   ``"batch"`` solves all K in one ``jax.vmap`` and keeps the success of lowest objective
   (the batch runs as long as its slowest member).
3. **Success**, judged independently of the optimizer: the joint solve's fine check
   passed on a valid goal and, for a pose goal, forward kinematics of the returned last
   waypoint is within every goal's tolerances (``chomp_jax.goals.pose.pose_within``).

The returned ``Result`` is the chosen slot's, with ``goal_index`` (and, for a pose goal,
``position_error`` / ``orientation_error``, the largest over the goals' links) filled in.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from chomp_jax.goals.ik import IKResult, ik
from chomp_jax.goals.kinds import goal_kind
from chomp_jax.goals.pose import pose_within
from chomp_jax.problems.problem import Problem
from chomp_jax.solver.result import Result
from chomp_jax.solver.status import Status

__all__ = ["GOAL_STRATEGIES", "GoalSetOutcome", "solve_goal_set"]

GOAL_STRATEGIES = ("sequential", "batch")
"""Values of ``solve(..., goal_strategy=...)``; the first is the default."""

NUM_GOALS = 4
"""Default number of IK solutions a pose goal is planned to (``solve``'s ``num_goals``)."""

IK_SEEDS = 32
"""Default IK seeds per pose goal (``ik``'s ``num_seeds``)."""


class GoalSetOutcome(NamedTuple):
    """Everything ``solve_goal_set`` computed (``solve`` returns ``result``).

    Attributes:
      result: ``Result`` of the returned slot (goal fields filled in).
      goals: (K, dof) the joint goals planned to, in the order tried (a set's goals
        sorted nearest the start first; ``result.goal_index`` is the set's own index).
      goal_valid: (K,) bool, goals that may be planned to (valid IK solution / set member).
      goal_success: (K,) bool, success of each slot (fine check, valid goal, pose reached).
      goal_cost: (K,) objective of each slot's trajectory (+inf for slots not tried).
      ik: ``IKResult`` of a pose goal, else None.
    """

    result: Result
    goals: jax.Array
    goal_valid: jax.Array
    goal_success: jax.Array
    goal_cost: jax.Array
    ik: IKResult | None


def _sequential(solve_one: Callable, start: jax.Array, goals: jax.Array, valid: jax.Array,
                keys: jax.Array, reached: Callable) -> Result:
    """Solve the valid goals one after the other until one succeeds (a while_loop).

    Slots not tried keep ``status`` −1, cost +inf and the straight line to their goal.
    """
    num_goals = goals.shape[0]
    shapes = jax.eval_shape(solve_one, goals[0], keys[0])
    results = jax.tree_util.tree_map(
        lambda s: jnp.zeros((num_goals,) + s.shape, s.dtype), shapes)
    s = jnp.linspace(0.0, 1.0, shapes.trajectory.shape[0], dtype=start.dtype)[None, :, None]
    results = results._replace(
        cost=jnp.full(num_goals, jnp.inf, shapes.cost.dtype),
        status=jnp.full(num_goals, -1, shapes.status.dtype),
        trajectory=(start + s * (goals[:, None, :] - start)).astype(shapes.trajectory.dtype))

    def cond(carry):
        i, _, done = carry
        return (i < num_goals) & ~done

    def body(carry):
        i, res, _ = carry
        r = solve_one(goals[i], keys[i])
        ok = r.success & reached(r.trajectory[-1])
        # An invalid goal (padding, failed IK slot) is skipped: its slot stays untried.
        res = jax.tree_util.tree_map(
            lambda a, b: a.at[i].set(jnp.where(valid[i], b, a[i])), res, r)
        return i + 1, res, ok & valid[i]

    _, results, _ = jax.lax.while_loop(
        cond, body, (jnp.zeros((), jnp.int32), results, jnp.zeros((), bool)))
    return results


def solve_goal_set(solve_joint: Callable, problem: Problem, planner: Any, key: jax.Array,
                   terms: Any = (), *, num_goals: int = NUM_GOALS,
                   goal_strategy: str = "sequential", ik_options: Any = None,
                   **solve_options: Any) -> GoalSetOutcome:
    """Solve a problem whose goal is a ``JointGoalSet`` or a pose goal.

    Args:
      solve_joint: the joint-goal solve, ``f(problem, planner, key, terms, **options)``.
      problem: ``Problem`` with a goal set or a pose goal (unbatched).
      planner: a ``Planner``.
      key: PRNG key (IK seeds and the solves).
      terms: user cost terms, passed to every joint solve.
      num_goals: static K for a pose goal (IK solutions planned to); a set has its own K.
      goal_strategy: static, one of ``GOAL_STRATEGIES`` (see the module docstring).
      ik_options: static ``ik`` keyword options as a tuple of (name, value) pairs or a dict
        (``num_seeds``, ``clearance``, ...); ``num_solutions`` is ``num_goals``.
      **solve_options: static options of the joint solve.

    Returns:
      ``GoalSetOutcome``.

    Raises:
      ValueError: an unknown ``goal_strategy`` or a joint goal.
    """
    if goal_strategy not in GOAL_STRATEGIES:
        raise ValueError(f"goal_strategy must be one of {GOAL_STRATEGIES}, got "
                         f"{goal_strategy!r}")
    kind = goal_kind(problem.goal)
    dtype = problem.start.dtype
    k_ik, k_plan = jax.random.split(key)
    sol = None
    if kind == "pose":
        opts = dict(ik_options or {})
        opts["num_solutions"] = num_goals
        opts.setdefault("num_seeds", max(IK_SEEDS, num_goals))
        sol = ik(problem, problem.goal, k_ik, **opts)
        goals, valid = sol.q.astype(dtype), sol.valid
        order = jnp.arange(goals.shape[0])

        def reached(q):
            return pose_within(problem.robot, problem.goal, q)[0]
    elif kind == "joint_set":
        goals, valid = problem.goal.q.astype(dtype), problem.goal.valid.astype(bool)
        # Nearest the start first (max-joint distance), invalid slots last.
        gap = jnp.max(jnp.abs(goals - problem.start), axis=-1)
        order = jnp.argsort(jnp.where(valid, gap, jnp.inf))
        goals, valid = goals[order], valid[order]

        def reached(q):
            return jnp.ones((), bool)
    else:
        raise ValueError("solve_goal_set: the problem has a joint goal; use solve")

    k = goals.shape[0]
    keys = jax.random.split(k_plan, k)

    def solve_one(goal, key_i):
        p = Problem(problem.robot, problem.world, problem.start, goal, name=problem.name)
        return solve_joint(p, planner, key_i, terms, **solve_options)

    if goal_strategy == "batch":
        results = jax.vmap(solve_one)(goals, keys)
    else:
        results = _sequential(solve_one, problem.start, goals, valid, keys, reached)

    last = results.trajectory[:, -1]
    if kind == "pose":
        within, pos_err, ori_err = pose_within(problem.robot, problem.goal, last)
    else:
        within = jnp.ones(k, bool)
        pos_err = ori_err = None
    tried = valid & (results.status >= 0)
    ok = results.success & tried & within
    cost = jnp.where(tried & jnp.isfinite(results.cost), results.cost, jnp.inf)
    # Best: a success of lowest objective; else the first valid goal's attempt; else slot 0.
    best = jnp.where(jnp.any(ok), jnp.argmin(jnp.where(ok, cost, jnp.inf)),
                     jnp.argmax(tried)).astype(jnp.int32)
    chosen = jax.tree_util.tree_map(lambda a: a[best], results)
    own = jnp.where(tried[best], chosen.status, Status.INFEASIBLE_ENDPOINTS)
    if kind == "pose":
        status = jnp.select(
            [jnp.any(ok), ~sol.success, jnp.any(results.success & tried & ~within)],
            [Status.SUCCESS, Status.NO_IK_SOLUTION, Status.POSE_NOT_REACHED], own)
    else:
        status = jnp.where(jnp.any(ok), Status.SUCCESS, own)
    status = status.astype(chosen.status.dtype)
    result = chosen._replace(
        success=jnp.any(ok), status=status, goal_index=order[best].astype(jnp.int32),
        position_error=None if pos_err is None else pos_err[best],
        orientation_error=None if ori_err is None else ori_err[best])
    return GoalSetOutcome(result=result, goals=goals, goal_valid=valid, goal_success=ok,
                          goal_cost=jnp.where(tried, results.cost, jnp.inf), ik=sol)
