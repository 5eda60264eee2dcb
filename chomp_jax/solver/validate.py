"""Checks of user input before anything is traced: one clear error per bad field.

``validate_inputs`` runs the parts: ``validate_problem`` (shapes, finiteness, endpoint
limits, obstacle sizes), ``validate_planner`` (the planner's hyperparameter ranges),
``validate_options`` (the static options of ``solve``) and ``validate_terms`` (user cost
terms: types, output shapes and dtypes, weights). The command line calls them one by
one, so that an error names the problem file, the planner key or the option key it belongs
to.
"""

from __future__ import annotations

import numbers
from typing import Any

import jax
import numpy as np

from chomp_jax.goals.ik import IK_OPTIONS
from chomp_jax.goals.kinds import goal_kind, pose_goals
from chomp_jax.planners.base import Planner
from chomp_jax.robots.base import ENDPOINT_LIMIT_TOLERANCE
from chomp_jax.robots.frames import link_names
from chomp_jax.solver.goal_set import GOAL_STRATEGIES
from chomp_jax.terms import as_terms, check_differentiable
from chomp_jax.timing.spec import TimingSpec

_INT_FIELDS = ("num_iterations", "num_rollouts", "num_reuse")
"""Static planner fields that must be Python (or NumPy) integers."""

_UNIT_RANGES = {
    # field: (low, high, low inclusive, high inclusive)
    "momentum": (0.0, 1.0, True, False),
    "noise_decay": (0.0, 1.0, False, True),
}
"""Planner fields that are factors in a bounded range (checked when a planner has them)."""

_SIZE_FIELDS = {
    "spheres": ("radius",),
    "boxes": ("half",),
    "cylinders": ("radius", "half_height"),
    "capsules": ("radius", "half_length"),
}
"""Obstacle sizes that must be >= 0 (a negative radius would make the obstacle vanish)."""


def _is_int(x: Any) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, bool)


def _batch_shape(world: Any) -> tuple[int, ...]:
    """Leading (batch) axes of a world: every group's mask is (..., count)."""
    return tuple(np.shape(world.spheres.mask)[:-1])


def validate_problem(problem: Any) -> None:
    """Raise ``ValueError`` for a malformed problem (concrete arrays, possibly stacked).

    Checks that start and goal have shape ``batch + (dof,)`` where ``batch`` is the world's
    leading axes (so an unbatched problem needs (dof,) endpoints, not (1, dof)), that they
    are finite and within the joint limits up to ``ENDPOINT_LIMIT_TOLERANCE``, that every
    float leaf of the world is finite and that obstacle sizes (radii, half lengths) are
    non-negative.

    Args:
      problem: ``Problem`` with concrete arrays.
    """
    robot = problem.robot
    dof = robot.dof
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    batch = _batch_shape(problem.world)
    kind = goal_kind(problem.goal)
    for name in ("start", "goal") if kind == "joint" else ("start",):
        x = np.asarray(getattr(problem, name))
        if x.shape != batch + (dof,):
            want = f"{batch + (dof,)}" if batch else f"({dof},)"
            raise ValueError(f"problem.{name} must have shape {want} for robot {robot.name!r} "
                             f"with joints {list(robot.joint_names)}, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"problem.{name} contains NaN or inf: {x.tolist()}")
        bad = (x < lo - ENDPOINT_LIMIT_TOLERANCE) | (x > hi + ENDPOINT_LIMIT_TOLERANCE)
        if np.any(bad):
            j = int(np.argwhere(bad)[0][-1])
            raise ValueError(
                f"problem.{name} is outside the joint limits: joint {robot.joint_names[j]!r} "
                f"= {x[..., j].tolist()} not in [{lo[j]}, {hi[j]}] (tolerance "
                f"{ENDPOINT_LIMIT_TOLERANCE})")
    if kind == "joint_set":
        _validate_goal_set(problem.goal, robot, batch)
    elif kind == "pose":
        _validate_pose_goals(pose_goals(problem.goal), robot, batch)
    for leaf_path, leaf in jax.tree_util.tree_leaves_with_path(problem.world):
        arr = np.asarray(leaf)
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise ValueError(f"problem.world{jax.tree_util.keystr(leaf_path)} contains NaN/inf")
    for kind, fields in _SIZE_FIELDS.items():
        group = getattr(problem.world, kind)
        mask = np.asarray(group.mask, dtype=bool)
        for field in fields:
            v = np.asarray(getattr(group, field))
            neg = (v < 0) & (mask[..., None] if v.ndim > mask.ndim else mask)
            if np.any(neg):
                i = int(np.argwhere(neg)[0][mask.ndim - 1])
                raise ValueError(f"problem.world.{kind}.{field}[{i}] must be >= 0, got "
                                 f"{v[neg].tolist()[0]}")


def _validate_goal_set(goal: Any, robot: Any, batch: tuple[int, ...]) -> None:
    """One-line errors for a ``JointGoalSet``: shapes, finite, valid slots in the limits."""
    q, valid = np.asarray(goal.q), np.asarray(goal.valid)
    dof = robot.dof
    if q.ndim != len(batch) + 2 or q.shape[:len(batch)] != batch or q.shape[-1] != dof:
        raise ValueError(f"problem.goal.q (JointGoalSet) must have shape {batch + ('K', dof)}"
                         f" for robot {robot.name!r}, got {q.shape}")
    if valid.shape != q.shape[:-1] or valid.dtype != bool:
        raise ValueError(f"problem.goal.valid must be bool of shape {q.shape[:-1]}, got "
                         f"{valid.dtype} {valid.shape}")
    if not np.all(np.any(valid, axis=-1)):
        raise ValueError("problem.goal (JointGoalSet) has no valid goal")
    if not np.all(np.isfinite(q[valid])):
        raise ValueError("problem.goal.q contains NaN or inf")
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    bad = ((q < lo - ENDPOINT_LIMIT_TOLERANCE) | (q > hi + ENDPOINT_LIMIT_TOLERANCE)) & valid[
        ..., None]
    if np.any(bad):
        j = int(np.argwhere(bad)[0][-1])
        raise ValueError(f"problem.goal.q is outside the joint limits: joint "
                         f"{robot.joint_names[j]!r} not in [{lo[j]}, {hi[j]}] (tolerance "
                         f"{ENDPOINT_LIMIT_TOLERANCE})")


def _validate_pose_goals(goals: Any, robot: Any, batch: tuple[int, ...]) -> None:
    """One-line errors for pose goals: known links, shapes, finite, positive tolerances."""
    names = link_names(robot)
    for i, g in enumerate(goals):
        where = "problem.goal" if len(goals) == 1 else f"problem.goal[{i}]"
        if g.link not in names:
            raise ValueError(f"{where}.link {g.link!r} is not a link of robot {robot.name!r}"
                             f" (links: {', '.join(names)})")
        for field, tail in (("position", (3,)), ("orientation", (4,)), ("offset", (3,)),
                            ("position_tolerance", ()), ("orientation_tolerance", ())):
            x = np.asarray(getattr(g, field))
            if x.shape != batch + tail:
                raise ValueError(f"{where}.{field} must have shape {batch + tail}, got "
                                 f"{x.shape}")
            if not np.all(np.isfinite(x)):
                raise ValueError(f"{where}.{field} contains NaN or inf")
        if np.any(np.asarray(g.position_tolerance) <= 0) or np.any(
                np.asarray(g.orientation_tolerance) <= 0):
            raise ValueError(f"{where}: position_tolerance and orientation_tolerance must be "
                             "> 0")
        if np.any(np.linalg.norm(np.asarray(g.orientation), axis=-1) < 1e-6):
            raise ValueError(f"{where}.orientation must be a unit quaternion (w, x, y, z)")


def validate_planner(planner: Any) -> None:
    """Raise ``ValueError`` (``TypeError`` for a non-planner) for bad hyperparameters.

    Runs ``Planner.validate`` (positive weights, a positive-definite smoothness metric, ...)
    and checks that the static counts (``num_iterations``, ``num_rollouts``, ``num_reuse``)
    are integers and that ``momentum`` lies in [0, 1) and ``noise_decay`` in (0, 1] for the
    planners that have them.

    Args:
      planner: a ``Planner`` with concrete values, possibly batched.
    """
    if not isinstance(planner, Planner):
        raise TypeError(f"planner must be a chomp_jax planner (Chomp, Stomp, ...), "
                        f"got {type(planner).__name__}")
    cls = type(planner).__name__
    for name in _INT_FIELDS:
        if hasattr(planner, name) and not _is_int(getattr(planner, name)):
            raise ValueError(f"{cls}.{name} must be an integer, got "
                             f"{getattr(planner, name)!r}")
    for name, (low, high, low_in, high_in) in _UNIT_RANGES.items():
        if not hasattr(planner, name):
            continue
        v = np.asarray(getattr(planner, name), dtype=float)
        ok = np.isfinite(v) & ((v >= low) if low_in else (v > low)) & \
            ((v <= high) if high_in else (v < high))
        if not np.all(ok):
            lb, hb = "[" if low_in else "(", "]" if high_in else ")"
            raise ValueError(f"{cls}.{name} must be in {lb}{low:g}, {high:g}{hb}, got "
                             f"{v.tolist()}")
    planner.validate()


def validate_options(num_waypoints: Any = 32, num_seeds: Any = 4, **options: Any) -> None:
    """Raise ``ValueError`` for bad static options of ``solve``.

    Args:
      num_waypoints: T, an integer >= 3.
      num_seeds: an integer >= 1.
      **options: other keyword options of ``solve``; checked when present:
        ``check_every`` (integer >= 1), ``check_points`` (integer >= 1) and
        ``check_resolution`` (positive and finite), ``timing`` (a ``TimingSpec`` or
        None, its joint count that of the problem when ``dof`` is given), ``curve`` and
        ``polish_blocks`` (integer >= 0).
    """
    if not _is_int(num_waypoints) or num_waypoints < 3:
        raise ValueError(f"num_waypoints must be an integer >= 3 (start, goal and one "
                         f"interior), got {num_waypoints!r}")
    if not _is_int(num_seeds) or num_seeds < 1:
        raise ValueError(f"num_seeds must be an integer >= 1, got {num_seeds!r}")
    for name in ("check_every", "check_points", "max_check_chunks"):
        if name in options:
            v = options[name]
            if not _is_int(v) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    if "check_resolution" in options:
        v = options["check_resolution"]
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not np.isfinite(v) \
                or v <= 0:
            raise ValueError(f"check_resolution must be positive and finite, got {v!r}")
    if "polish_blocks" in options:
        v = options["polish_blocks"]
        if not _is_int(v) or v < 0:
            raise ValueError(f"polish_blocks must be an integer >= 0, got {v!r}")
    if "num_goals" in options:
        v = options["num_goals"]
        if not _is_int(v) or v < 1:
            raise ValueError(f"num_goals must be an integer >= 1, got {v!r}")
    if options.get("goal_strategy", "sequential") not in GOAL_STRATEGIES:
        raise ValueError(f"goal_strategy must be one of {GOAL_STRATEGIES}, got "
                         f"{options['goal_strategy']!r}")
    ik_options = options.get("ik_options")
    if ik_options is not None:
        try:
            names = set(dict(ik_options))
        except (TypeError, ValueError):
            raise ValueError(f"ik_options must be a mapping of chomp_jax.ik options, got "
                             f"{ik_options!r}") from None
        unknown = sorted(names - IK_OPTIONS)
        if unknown:
            raise ValueError(f"ik_options: unknown option(s) {unknown}; chomp_jax.ik takes "
                             f"{sorted(IK_OPTIONS)}")
    timing = options.get("timing")
    if timing is not None:
        if not isinstance(timing, TimingSpec):
            raise ValueError(f"timing must be a chomp_jax.TimingSpec or None, got "
                             f"{type(timing).__name__}")
        if options.get("curve", "spline") != "spline":
            raise ValueError("timing follows the spline through the waypoints: it needs "
                             "curve='spline'")


def _first_member(problem: Any) -> Any:
    """The first problem of a stacked batch (the problem itself when unbatched)."""
    batch = _batch_shape(problem.world)
    if not batch:
        return problem
    idx = (0,) * len(batch)
    return problem.__class__(problem.robot,
                             jax.tree_util.tree_map(lambda x: x[idx], problem.world),
                             problem.start[idx],
                             jax.tree_util.tree_map(lambda x: x[idx], problem.goal))


def _one_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0] if text else ''}"


def validate_terms(terms: Any, problem: Any, num_waypoints: int = 32,
                   planner: Any = None) -> None:
    """Raise ``ValueError`` for bad user cost terms (``chomp_jax.CostTerm``), before tracing.

    Checks that ``terms`` is a ``CostTerm`` or a sequence of them, that each ``fn`` runs on
    an abstract (T, dof) input of the problem's dtype (``jax.eval_shape``, nothing is
    compiled) and returns (T,) for a per-configuration term or () for a trajectory term,
    a float for a planner that differentiates (CHOMP), and that weights are finite and
    ≥ 0 and margins positive and finite (concrete values; possibly batched for a vmap).

    Args:
      terms: what ``solve`` receives as ``terms``.
      problem: ``Problem`` with concrete arrays, possibly batched.
      num_waypoints: T.
      planner: the planner (its ``needs_gradient`` decides the dtype check), or None.
    """
    terms = as_terms(terms)
    if not terms:
        return
    one = _first_member(problem)
    dof = one.start.shape[-1]
    dtype = jax.numpy.result_type(one.start)
    traj = jax.ShapeDtypeStruct((num_waypoints, dof), dtype)
    for i, t in enumerate(terms):
        for field, positive in (("weight", False), ("margin", True)):
            v = getattr(t, field)
            if isinstance(v, jax.core.Tracer):
                continue
            try:
                arr = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"terms[{i}] {t.label}: {field} must be a number, got "
                                 f"{v!r}") from None
            if t.kind == "cost" and field == "margin":
                continue  # unused by costs
            bad = ~np.isfinite(arr) | ((arr <= 0) if positive else (arr < 0))
            if np.any(bad):
                what = "positive and finite" if positive else "finite and >= 0"
                raise ValueError(f"terms[{i}] {t.label}: {field} must be {what}, got "
                                 f"{arr.tolist()}")
        try:
            jax.eval_shape(lambda x, t=t: t.raw(one, x), traj)
        except ValueError as err:
            if str(err).startswith("CostTerm"):
                raise ValueError(f"terms[{i}] {str(err).removeprefix('CostTerm ')}") from None
            raise ValueError(f"terms[{i}] {t.label}: fn failed on a trajectory of shape "
                             f"{traj.shape}: {_one_line(err)}") from None
        except Exception as err:  # noqa: BLE001 - the user's function: name what it raised
            raise ValueError(f"terms[{i}] {t.label}: fn failed on a trajectory of shape "
                             f"{traj.shape}: {_one_line(err)}") from None
    if planner is not None and getattr(planner, "needs_gradient", False):
        check_differentiable(terms, one, traj, type(planner).__name__)


def validate_inputs(problem: Any, planner: Any, num_waypoints: int, num_seeds: int,
                    terms: Any = (), **options: Any) -> None:
    """Raise ``ValueError`` (``TypeError`` for a non-planner) for bad input before tracing.

    Runs ``validate_options``, ``validate_problem``, ``validate_planner`` and
    ``validate_terms``.

    Args:
      problem: ``Problem`` with concrete (non-traced) arrays, possibly batched.
      planner: a ``Planner`` with concrete values, possibly batched.
      num_waypoints: T.
      num_seeds: number of seeds.
      terms: user cost terms (``solve``'s ``terms``).
      **options: other static options of ``solve`` (``check_every``, ...), checked by
        ``validate_options``.
    """
    if not isinstance(planner, Planner):
        raise TypeError(f"planner must be a chomp_jax planner (Chomp, Stomp, ...), "
                        f"got {type(planner).__name__}")
    validate_options(num_waypoints, num_seeds, **options)
    validate_problem(problem)
    validate_planner(planner)
    timing = options.get("timing")
    if timing is not None and timing.dof != problem.start.shape[-1]:
        raise ValueError(f"timing: limits for {timing.dof} joints, the problem has "
                         f"{problem.start.shape[-1]}")
    validate_terms(terms, problem, num_waypoints, planner)
