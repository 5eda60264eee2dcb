"""One pure solve for every planner: seeds, a blocked optimization loop, the fine check.

``solve(problem, planner, key)`` is a pure function of pytrees. ``jax.jit`` it (the keyword
options are static), ``jax.vmap`` it over problems (a Problem whose world/start/goal carry a
leading axis), over keys, or over a planner whose float fields carry a leading axis: a grid
sweep of hyperparameters is one compile.

The loop is planner-agnostic (``chomp_jax.planners.base``): it vmaps the planner's ``init``
and ``step`` over seeds, runs blocks of steps in a fixed-length ``lax.scan`` inside a
``lax.while_loop`` over blocks, fine-checks the most promising seed after each block, restarts
seeds that stalled in collision, and stops once a seed is valid, every seed is done or the
budget is spent. Finished seeds are frozen by masks, so shapes never change.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from chomp_jax import _xla
from chomp_jax.collision import CollisionBackend, get_backend
from chomp_jax.goals.kinds import goal_kind
from chomp_jax.planners.base import PlanContext, Planner
from chomp_jax.planners.metric import make_metric
from chomp_jax.solver.check import (
    CURVES,
    MAX_CHECK_CHUNKS,
    Check,
    fine_check,
    waypoint_clearance,
)
from chomp_jax.solver.differentiable import guard_inputs
from chomp_jax.solver.goal_set import NUM_GOALS, solve_goal_set
from chomp_jax.solver.result import Result
from chomp_jax.solver.rrt import MAX_ITERATIONS, GlobalPath, resample_path, rrt_connect
from chomp_jax.solver.seeds import make_seeds, seeds_along
from chomp_jax.solver.status import Status
from chomp_jax.solver.validate import validate_inputs
from chomp_jax.terms import (
    as_terms,
    check_differentiable,
    check_scalar_leaves,
    term_values,
    waypoint_constraint_min,
    with_terms,
)
from chomp_jax.timing.spec import TimingSpec

STALL_ITERATIONS = 5
"""Consecutive iterations with relative cost change below ``tol`` that make a seed converged."""

SEEDING = ("auto", "local", "graph")
"""Values of ``solve(..., seeding=...)``."""

GLOBAL_SEED_SCALE = 0.1
"""Largest marginal deviation of the seeds around a global path, as a share of ``seed_noise``."""

CHECK_EVERY = 5
"""Default ``solve(..., check_every=...)``: planner iterations per block, between candidate
checks. A problem ends at the first check that finds a valid trajectory, so a shorter block
ends most easy problems sooner: on the MotionBenchMaker Panda scenes most seeds that are
valid after 10 iterations are valid after 5 already, and a check (the coarse clearance of
every seed and one fine check) costs less than the iterations it saves
(benchmarks/README.md, "Checks every 5 iterations"). The block counts below are blocks of
this length."""

AUTO_FIRST_ITERATIONS = 30
"""``seeding="auto"`` runs the global stage after this many iterations (rounded up to whole
blocks, ``schedule_blocks``) when no seed is free even at its waypoints. Local seeds often
leave collision within the first few blocks (on the easy MotionBenchMaker Panda scenes most
that are in collision after 10 iterations are free after 30): a later first trigger
restarts fewer problems that the local seeds would solve with smoother trajectories, for a
few blocks more on the problems that need the global stage."""

AUTO_LATE_ITERATIONS = 50
"""``seeding="auto"`` also restarts along a new global path every this many iterations (in
whole blocks) since the start or the last restart (up to ``GLOBAL_ATTEMPTS`` runs) while no
seed is valid and no global path gave valid waypoints (seeds free at their waypoints can
still cross a thin wall between them; a global search can fail)."""

GLOBAL_RESOLUTION_FACTOR = 8
"""The global stage checks its tree edges and shortcuts at this multiple of
``check_resolution``. Its path is then fine-checked at ``check_resolution``: one that fails
is only a seed for the optimizer, which pushes it clear. The edge checks are the stage's
cost, so a coarser check is a proportionally cheaper search (most on arms with many joints,
whose trees grow slowly); on the MotionBenchMaker Panda and Baxter scenes the solves ended
the same as at 2 (``experiments/ab_defaults.py``)."""

GLOBAL_MARGIN = 0.005
"""World clearance (m) the first global search keeps (``rrt_connect(margin=...)``, none at
the endpoints): the natural spline through the path's waypoints, the curve the fine check
validates, rounds the path's corners, and a path that grazes an obstacle leaves it no room.
The last of the ``GLOBAL_ATTEMPTS`` searches keeps none (a passage narrower than the
margin)."""

GLOBAL_ATTEMPTS = 3
"""Most runs of the global stage in one solve (``seeding="auto"``): two with
``GLOBAL_MARGIN``, the last without. On arms with many joints a search that failed once
rarely succeeds on a later try, and each costs blocks."""

GLOBAL_GUIDED = True
"""``seeding="auto"``'s searches from the ``GLOBAL_GUIDED_FROM``-th on start from the free
ends of the candidate seed (``rrt_connect(guide=...)``): its points up to its first blocked
segment seed the start tree, those back from the goal to its last blocked segment the goal
tree. The optimizer often clears all of a path but one stretch (on the MotionBenchMaker
Baxter shelves, the approach to a goal about a centimetre from a board), which a search from
the endpoints alone rarely bridges within its budget on an arm of many joints."""

GLOBAL_GUIDED_FROM = 0
"""Index of the first search of a solve that is guided (``GLOBAL_GUIDED``; 0: all)."""

GLOBAL_KEEP_LOCAL = 4
"""Seeds a restart along a global path (``seeding="auto"``) keeps as they are: the ones of
best coarse clearance at their waypoints (the candidate's ranking: the smallest world or
self distance, with constraint terms the smaller of it and their g; non-finite seeds are
never kept), at most ``num_seeds - 1`` of them. The others restart along the global path
(its own waypoints first), their planner state re-initialised and their done, stall and
non-finite flags cleared; kept seeds keep their state, flags and iteration counts. Local
seeds that are still in collision when the first global stage runs often leave it a few
blocks later, so discarding all of them for the path's loses those; 0: every seed
restarts along the path. Four: with the 16 seeds the MotionBenchMaker configs had then, on
all 300 MotionBenchMaker Baxter problems, 4 solved 236 of the 245 feasible against 232 with
0 (benchmarks/README, "Restarts that keep the best local seeds"); the configs' 8 seeds keep
4 too (benchmarks/README, "Eight seeds by default")."""

GLOBAL_FIRST_ITERATIONS = 32
"""Iteration budget of the first global-stage run of ``seeding="auto"`` (later runs get
``rrt.MAX_ITERATIONS``): the first one runs after ``AUTO_FIRST_ITERATIONS``, when the
local seeds may still succeed, so it must be cheap (a later run, ``AUTO_LATE_ITERATIONS``
later, searches longer)."""

GLOBAL_POLISH_ITERATIONS = 30
"""Iterations (in whole blocks) the optimizer runs after a restart along a global path before
a valid candidate ends the solve: the first valid candidate still has the global path's
corners, so it is kept (``LoopState.fallback``) and smoothed further; the last valid one is
returned."""

POLISH_BLOCKS = 2
"""Default ``solve(..., polish_blocks=...)``: blocks of polishing after the first valid
trajectory (0: the first valid trajectory ends the solve). The first valid seed has just left
collision and is far from converged: two blocks (10 iterations at ``CHECK_EVERY``) of the
objective with the clearance halved (``polish_clearance_scale``) shorten and straighten it,
most of what more blocks give, for the time of those blocks (``experiments/motion_time.py``
and ``experiments/timing_mbm.py --results`` measure it; ``benchmarks/README.md`` and the
README have the figures). Pass ``polish_blocks=0`` for the fastest time to a valid
trajectory."""

GLOBAL_ITERATIONS = 50
"""Most iterations (in whole blocks) the optimizer gets after a restart along a global path
whose own waypoints passed the check; then the last valid trajectory (those waypoints, or a
kept candidate) is returned."""


class Schedule(NamedTuple):
    """The global stage's schedule of one solve, in blocks of its ``check_every`` iterations.

    Attributes:
      first: block after which the first global stage may run (``AUTO_FIRST_ITERATIONS``).
      late: blocks between later global stages (``AUTO_LATE_ITERATIONS``).
      global_polish: blocks of smoothing after a restart along a global path before a
        valid candidate ends the solve (``GLOBAL_POLISH_ITERATIONS``).
      global_blocks: most blocks after a restart whose path was valid
        (``GLOBAL_ITERATIONS``).
    """

    first: int
    late: int
    global_polish: int
    global_blocks: int


def schedule_blocks(check_every: int = CHECK_EVERY) -> Schedule:
    """The iteration counts of the global stage's schedule as whole blocks (rounded up).

    The schedule is set in iterations so that the block length (how often candidates are
    checked) does not move the global stage: at ``check_every`` 5 and 10 it runs after the
    same 30 iterations.

    Args:
      check_every: iterations per block.

    Returns:
      ``Schedule`` in blocks, each at least 1.
    """
    def blocks(iterations: int) -> int:
        return max(1, -(-int(iterations) // int(check_every)))

    return Schedule(blocks(AUTO_FIRST_ITERATIONS), blocks(AUTO_LATE_ITERATIONS),
                    blocks(GLOBAL_POLISH_ITERATIONS), blocks(GLOBAL_ITERATIONS))



class LoopState(NamedTuple):
    """Carry of the solve loop (S seeds, I = budget rounded up to whole blocks).

    Attributes:
      block: () blocks run so far.
      states: the planner states of the S seeds (leading axis S).
      done: (S,) seeds that stopped (converged, non-finite); frozen until restarted.
      nonfinite: (S,) seeds that produced a non-finite cost or iterate.
      check: ``Check`` of the last fine-checked candidate.
      candidate: () int32 index of the seed of best ranking at that check (the candidate;
        the guide of a global search).
      candidate_trajectory: (T, dof) the trajectory that check validated, as checked (a seed
        may restart after its check; the result describes what was checked): the
        candidate's, or, in the block after a restart along a global path, that path's own
        waypoints (``pending``).
      candidate_cost: () its objective, as ``finish`` reports it (``polish_blocks`` > 0: the
        polishing objective of the check's block; else unused).
      checked_seed: () int32 seed index of ``candidate_trajectory`` (−1: the global path's
        waypoints).
      ranks: (S,) every seed's ranking at that check (its coarse clearance at the waypoints,
        with constraint terms the smaller of it and their g; −inf where non-finite), which
        picked the candidate and picks the seeds a global restart keeps.
      iterations: (S,) accepted iterations per seed.
      history: (I, S) cost per iteration and seed (NaN where not accepted).
      key: PRNG key of the loop.
      stall: (S,) consecutive iterations whose relative cost change was below ``tol``.
      global_seeded: () the seeds were replaced by seeds along a global path.
      fallback: (T, dof) the last valid trajectory since the restart along a global path:
        the path's own waypoints, then each valid candidate (returned if the last check
        fails).
      fallback_check: ``Check`` of ``fallback`` (fails where there is none).
      fallback_cost: () the polishing objective of ``fallback`` (``polish_blocks`` > 0; else
        unused), evaluated with the seeds' in every block.
      pending: () the fallback is a global path's waypoints not checked yet: the next
        block's fine check validates them instead of the candidate (one fine-check call
        site in the program).
      restart_block: () block at which the seeds restarted along the global path.
      fallback_seed: () seed index of ``fallback`` (−1: the global path's waypoints).
      attempts: () global-stage runs so far.
      best: (T, dof) the best valid trajectory seen since the first valid one, by the
        planner's objective (``polish_blocks`` > 0; else unused).
      best_check: ``Check`` of ``best`` (fails where there is none).
      best_cost: () the planner's objective of ``best`` (inf where there is none).
      best_seed: () seed index of ``best``.
      first_valid: (T, dof) the first valid trajectory (the one a solve without polishing
        returns).
      first_cost: () its objective (NaN where there is none).
      first_block: () block after which it was found (−1: none yet).
    """

    block: jax.Array
    states: Any
    done: jax.Array
    nonfinite: jax.Array
    check: Check
    candidate: jax.Array
    candidate_trajectory: jax.Array
    candidate_cost: jax.Array
    checked_seed: jax.Array
    ranks: jax.Array
    iterations: jax.Array
    history: jax.Array
    key: jax.Array
    stall: jax.Array
    global_seeded: jax.Array
    fallback: jax.Array
    fallback_check: Check
    fallback_cost: jax.Array
    pending: jax.Array
    restart_block: jax.Array
    fallback_seed: jax.Array
    attempts: jax.Array
    best: jax.Array
    best_check: Check
    best_cost: jax.Array
    best_seed: jax.Array
    first_valid: jax.Array
    first_cost: jax.Array
    first_block: jax.Array


def _where_seeds(mask: jax.Array, a: Any, b: Any) -> Any:
    """Per seed, leaves of ``a`` where ``mask`` (S,) is true, else of ``b``."""
    return jax.tree_util.tree_map(
        lambda x, y: jnp.where(mask.reshape((-1,) + (1,) * (x.ndim - 1)), x, y), a, b)


def _run_if(pred: jax.Array, fn: Callable[[Any], Any], x: Any) -> Any:
    """``fn(x)`` where ``pred`` else ``x``, as a ``lax.while_loop`` that runs at most once.

    Unlike ``lax.cond``, which ``jax.vmap`` turns into a select that evaluates both
    branches for every member, a batched while loop runs its body only while some member's
    predicate holds: under ``vmap`` ``fn`` costs nothing when no member needs it.
    """
    def body(carry):
        return jnp.zeros_like(carry[0]), fn(carry[1])

    return jax.lax.while_loop(lambda carry: carry[0], body, (pred, x))[1]


def _status(check: Check, nonfinite: jax.Array, done: jax.Array) -> jax.Array:
    """The ``Status`` code of the returned seed, from its last check (first match wins)."""
    return jnp.select(
        [
            jnp.all(nonfinite) | ~check.finite,
            ~check.endpoints_free,
            check.valid,
            ~check.in_limits,
            check.collision_free & ~check.fine_enough,
            check.collision_free & ~check.constraints_ok,
            done,
        ],
        [Status.NONFINITE, Status.INFEASIBLE_ENDPOINTS, Status.SUCCESS, Status.JOINT_LIMITS,
         Status.CHECK_TOO_COARSE, Status.CONSTRAINT_VIOLATED, Status.IN_COLLISION],
        Status.MAX_ITERATIONS,
    ).astype(jnp.int32)


def solve(
    problem: Any,
    planner: Planner,
    key: jax.Array,
    terms: Any = (),
    *,
    num_waypoints: int = 32,
    num_seeds: int = 4,
    backend: str | CollisionBackend = "spheres",
    check_resolution: float = 0.005,
    check_points: int = 1024,
    max_check_chunks: int = MAX_CHECK_CHUNKS,
    check_every: int = CHECK_EVERY,
    cost_fn: Callable | None = None,
    restarts: bool = True,
    seeding: str = "auto",
    curve: str = "spline",
    timing: TimingSpec | None = None,
    polish_blocks: int = POLISH_BLOCKS,
    num_goals: int = NUM_GOALS,
    goal_strategy: str = "sequential",
    ik_options: Any = None,
) -> Result:
    """Plan one problem with several seeds in one batch; return the best valid seed.

    Args:
      problem: ``Problem`` (robot, world, start (dof,), goal). The goal is a joint goal
        (dof,), a ``JointGoalSet`` (reach any of its configurations) or a pose goal
        (``PoseGoal`` or a tuple of them, one per link): the last two are solved by
        ``chomp_jax.solver.goal_set`` as K joint-goal solves (IK solutions for a pose),
        ``Result.goal_index`` (and ``position_error`` / ``orientation_error``) say which
        goal was reached and how well.
      planner: a ``Planner`` (``Chomp``, ``Stomp``); float leaves may be traced.
      key: PRNG key (seeds and STOMP noise).
      terms: user cost terms, a ``CostTerm`` or a sequence of them
        (``chomp_jax.terms``), added to the planner's built-in state costs (or to
        ``cost_fn``): CHOMP differentiates them, STOMP evaluates them; the fine check
        enforces every constraint among them; ``Result.term_values`` and
        ``Result.constraint_min`` report them. A traced pytree argument (positional, so
        ``jax.vmap`` can leave it unbatched or map a weight, ``CostTerm.axes``); their
        functions, kinds and scopes are static. They are an argument rather than a field
        of the ``Problem`` so that problems stay what scene files describe (stacking and
        padding untouched) and one tuple of terms serves a batch of problems, and rather
        than a static option so that weights are traced: a sweep over a weight is one
        compile. The global seeding stage plans around obstacles only; its paths pass
        the same fine check, constraints included.
      num_waypoints: static T ≥ 3, endpoints included.
      num_seeds: static number of seeds.
      backend: static collision backend of the planner's costs: a name in
        ``chomp_jax.collision.BACKENDS`` or a ``CollisionBackend``. The fine check always
        uses the exact ``"spheres"`` distances.
      check_resolution: largest per-joint step between configurations of the fine check.
      check_points: static number of configurations per chunk of the fine check; a check
        evaluates as many chunks as ``check_resolution`` needs on the path's length
        (``chomp_jax.solver.check.fine_check``).
      max_check_chunks: static largest number of chunks of one fine check; a path longer
        than ``max_check_chunks * check_points * check_resolution`` (max-joint arclength)
        ends ``CHECK_TOO_COARSE``.
      check_every: static iterations per block between checks (``CHECK_EVERY``).
      cost_fn: static optional ``f(problem, traj (T, dof)) -> (T,)`` per-waypoint state cost
        replacing the obstacle, self-collision and joint-limit costs (planners that do not
        differentiate it only, i.e. STOMP; it need not be differentiable). Kept for
        compatibility: to add a cost to the built-in ones, for either planner, use
        ``terms``.
      restarts: static; seeds that converge while still in collision restart from new
        random seeds (within the same iteration budget).
      seeding: static; where the seeds come from. ``"auto"`` (default): local seeds first;
        when after ``AUTO_FIRST_ITERATIONS`` no seed is free even at its waypoints, or
        every ``AUTO_LATE_ITERATIONS`` (since the start or the last restart) while none is
        valid, all seeds (all but the ``GLOBAL_KEEP_LOCAL`` of best clearance at their
        waypoints) restart along a new global path (``chomp_jax.solver.rrt``; its edges
        checked at ``GLOBAL_RESOLUTION_FACTOR * check_resolution``, its waypoints' path at
        ``check_resolution``). Seeds along
        a global path are smoothed for ``GLOBAL_POLISH_ITERATIONS`` before a valid
        one ends the solve (the last valid one is returned); if none passes within
        ``GLOBAL_ITERATIONS``, the path's own waypoints are (``seed_index`` −1).
        Under ``jax.vmap`` the global stage runs (for every member) only in blocks where
        some member needs it. ``"local"``:
        only the straight line, via-point and smooth random seeds (``make_seeds``).
        ``"graph"``: seeds along a global path from the start, local seeds where it finds
        none.
      curve: static; the motion between the waypoints that the fine check validates:
        ``"spline"`` (default) the natural C² cubic spline through them, the curve
        ``timing`` times; ``"linear"`` the straight segments
        (``chomp_jax.solver.check.fine_check``).
      timing: static optional ``TimingSpec``: the returned trajectory's spline is timed
        under its limits in the same call (``Result.timed``; None: not timed). Timing
        follows the spline, so it goes with ``curve="spline"``.
      polish_blocks: static; after the first valid trajectory the seeds keep optimizing for
        up to this many blocks (within the ``num_iterations`` budget). Each of these blocks
        fine-checks the seed of lowest objective among those free at their waypoints, and
        the valid trajectory of lowest objective seen (the first valid one included) is
        returned: never an invalid one, never one of higher objective than the first
        valid. No seed restarts and the global stage does not run while polishing, nor in
        the budget's last block (the block after a restart evaluates the objective of the
        new global path, which may be returned). The
        objective of the polishing blocks, and of this comparison, is the planner's with
        its ``clearance`` scaled by the planner's ``polish_clearance_scale`` (CHOMP,
        STOMP); ``Result.cost`` and ``first_valid_cost`` are then values of it.
        ``Result.first_valid_cost`` / ``first_valid_trajectory`` /
        ``first_valid_duration`` describe the first valid trajectory,
        ``Result.polished_blocks`` counts the blocks run after it. 0: the first valid
        trajectory ends the solve. Default ``POLISH_BLOCKS``.
      num_goals: static; a pose goal is planned to this many IK solutions (at most).
      goal_strategy: static, for a goal set or a pose goal: ``"sequential"`` (default) plans
        to the goals one by one, nearest the start first, until one succeeds;
        ``"batch"`` plans to all of them in one ``vmap`` and keeps the valid trajectory of
        lowest objective.
      ik_options: static keyword options of ``chomp_jax.ik`` for a pose goal (a dict, or a
        tuple of (name, value) pairs to keep it hashable).

    Returns:
      ``Result`` of the best seed.

    Not differentiable (its loop stops on a check): ``jax.grad`` or ``jax.jvp`` through it
    raise a ``TypeError`` that points to ``chomp_jax.solve_differentiable``.
    """
    problem, planner, terms = guard_inputs((problem, planner, terms))
    if goal_kind(problem.goal) != "joint":
        options = dict(
            num_waypoints=num_waypoints, num_seeds=num_seeds, backend=backend,
            check_resolution=check_resolution, check_points=check_points,
            max_check_chunks=max_check_chunks, check_every=check_every, cost_fn=cost_fn,
            restarts=restarts, seeding=seeding, curve=curve, timing=timing,
            polish_blocks=polish_blocks)
        return solve_goal_set(solve, problem, planner, key, terms, num_goals=num_goals,
                              goal_strategy=goal_strategy, ik_options=ik_options,
                              **options).result
    loop = build_loop(problem, planner, key, terms, num_waypoints=num_waypoints,
                      num_seeds=num_seeds, backend=backend,
                      check_resolution=check_resolution, check_points=check_points,
                      max_check_chunks=max_check_chunks, check_every=check_every,
                      cost_fn=cost_fn, restarts=restarts, seeding=seeding, curve=curve,
                      timing=timing, polish_blocks=polish_blocks)
    return loop.finish(jax.lax.while_loop(loop.running, loop.advance, loop.init()))


class Loop(NamedTuple):
    """The solve loop of one joint-goal problem as four pure functions (``build_loop``).

    ``solve`` is ``finish(while_loop(running, advance, init()))``; a work queue that refills
    the lanes of a vmapped batch (``chomp_jax.runtime``) calls them one block at a time.
    """

    init: Callable[[], LoopState]
    """The state before the first block (seeds initialised; the global stage's first run
    with ``seeding="graph"``)."""
    advance: Callable[[LoopState], LoopState]
    """One block: ``check_every`` planner steps, the candidate's fine check, restarts."""
    running: Callable[[LoopState], jax.Array]
    """Whether the loop goes on (bool scalar): no valid seed yet, budget left, ..."""
    finish: Callable[[LoopState], Result]
    """The ``Result`` of a stopped loop (the best valid seed or the kept fallback)."""
    begin: Callable[[LoopState], tuple[LoopState, jax.Array]]
    """The block up to the global stage: ``(state, need)``, ``need`` a () bool saying
    whether the global stage runs in this block (always False unless ``seeding="auto"``).
    ``advance(s)`` is ``end(global_stage(s1) if need else s1)`` with ``s1, need =
    begin(s)``."""
    global_stage: Callable[[LoopState], LoopState]
    """The global stage of ``seeding="auto"``: all seeds (all but the
    ``GLOBAL_KEEP_LOCAL`` of best clearance at their waypoints) restart along a new global
    path where one is found."""
    end: Callable[[LoopState], LoopState]
    """The block after the global stage (restarts of seeds stalled in collision)."""


def build_loop(problem: Any, planner: Planner, key: jax.Array, terms: Any = (), *,
               num_waypoints: int = 32, num_seeds: int = 4,
               backend: str | CollisionBackend = "spheres", check_resolution: float = 0.005,
               check_points: int = 1024, max_check_chunks: int = MAX_CHECK_CHUNKS,
               check_every: int = CHECK_EVERY, cost_fn: Callable | None = None,
               restarts: bool = True, seeding: str = "auto", curve: str = "spline",
               timing: TimingSpec | None = None,
               polish_blocks: int = POLISH_BLOCKS) -> Loop:
    """The loop of ``solve`` on a joint-goal problem, as ``Loop`` (same options as ``solve``).

    Every function closes over the arguments only, so ``build_loop`` may be called again,
    with the same arguments, inside each jitted call of a stepped solve: the state is a
    ``LoopState`` pytree of fixed shapes (``num_seeds``, ``num_waypoints``, the problem's
    dof), the same on every block.
    """
    backend = get_backend(backend)
    if seeding not in SEEDING:
        raise ValueError(f"seeding must be one of {SEEDING}, got {seeding!r}")
    if curve not in CURVES:
        raise ValueError(f"curve must be one of {CURVES}, got {curve!r}")
    if (isinstance(polish_blocks, bool) or not isinstance(polish_blocks, numbers.Integral)
            or polish_blocks < 0):
        raise ValueError(f"polish_blocks must be an integer >= 0, got {polish_blocks!r}")
    polish_blocks = int(polish_blocks)
    if timing is not None and curve != "spline":
        raise ValueError("timing follows the spline through the waypoints: it needs "
                         "curve='spline' (the checked curve must be the timed one)")
    terms = as_terms(terms)
    ctx = plan_context(problem, planner, num_waypoints, backend, cost_fn, terms)
    metric = ctx.metric
    init = jax.vmap(lambda q: planner.init(ctx, q[1:-1]))
    # The polishing objective: the planner's own, with its clearance scaled by
    # ``polish_clearance_scale`` where the planner has one (a traced float).
    polish_planner = planner
    if polish_blocks and hasattr(planner, "polish_clearance_scale"):
        polish_planner = dataclasses.replace(
            planner, clearance=planner.clearance * planner.polish_clearance_scale)
    polish_ctx = PlanContext(problem, metric, _state_cost(problem, polish_planner, backend,
                                                          cost_fn, terms))

    def step(states, keys, polishing=None):
        if polishing is None:
            return jax.vmap(lambda st, k: planner.step(ctx, st, k))(states, keys)
        # One step of the objective of the phase: the planner's own, or the polishing one.
        eff = jax.tree_util.tree_map(lambda a, b: jnp.where(polishing, a, b),
                                     polish_planner, planner)
        eff_ctx = PlanContext(problem, metric, _state_cost(problem, eff, backend, cost_fn,
                                                           terms))
        return jax.vmap(lambda st, k: eff.step(eff_ctx, st, k))(states, keys)

    k_seed, k_loop = jax.random.split(key)
    seeds = make_seeds(problem, metric, k_seed, num_seeds, num_waypoints, planner.seed_noise)
    # The global stage's key is its own, so "local" draws exactly the numbers it always did.
    k_global = jax.random.fold_in(key, 0x676C6F62)

    def global_seeds(attempt: jax.Array, budget: Any = MAX_ITERATIONS,
                     margin: Any = GLOBAL_MARGIN, guide: jax.Array | None = None,
                     use_guide: Any = True
                     ) -> tuple[jax.Array, jax.Array, jax.Array]:
        # Seeds along a global path; the path's own waypoints (corners kept, so free when
        # the path is) are kept as the fallback result, checked by the next block's fine
        # check (``LoopState.pending``). ``guide``: a trajectory whose free ends the
        # search's trees start from (``rrt_connect(guide=...)``).
        k_rrt, k_along = jax.random.split(jax.random.fold_in(k_global, attempt))
        found: GlobalPath = rrt_connect(problem, k_rrt,
                                        GLOBAL_RESOLUTION_FACTOR * check_resolution,
                                        max_iterations=budget, margin=margin, guide=guide,
                                        use_guide=use_guide)
        # Interior waypoints into the limits (an endpoint may lie up to
        # ENDPOINT_LIMIT_TOLERANCE outside them; the check validates what is returned).
        traj = resample_path(found.path, num_waypoints)
        traj = traj.at[1:-1].set(jnp.clip(traj[1:-1], problem.robot.lower, problem.robot.upper))
        along = seeds_along(traj, problem, metric, k_along, num_seeds,
                            GLOBAL_SEED_SCALE * planner.seed_noise)
        return found.found, along, traj

    num_blocks = max(1, math.ceil(planner.num_iterations / check_every))
    sched = schedule_blocks(check_every)
    num_iters = num_blocks * check_every
    dtype = seeds.dtype
    dof = problem.start.shape[0]
    start_b = jnp.broadcast_to(problem.start, (num_seeds, 1, dof))
    goal_b = jnp.broadcast_to(problem.goal, (num_seeds, 1, dof))

    def full(q):
        return jnp.concatenate([start_b, q, goal_b], axis=1)

    def objectives(trajs):
        # The polishing objective of each trajectory (T, dof) (the polishing criterion).
        return jax.vmap(lambda t: polish_planner.objective(polish_ctx, t[1:-1]))(trajs)

    def keep_local(s: LoopState, fresh: LoopState, num_keep: int) -> LoopState:
        # ``fresh`` (every seed along the global path) with the ``num_keep`` seeds of ``s``
        # of best ranking (that of this block's candidate check) kept as they are; the
        # replaced seeds take the path's seeds in order (the path's own waypoints first).
        order = jnp.argsort(-s.ranks, stable=True)
        keep = jnp.zeros(num_seeds, bool).at[order[:num_keep]].set(True) & ~s.nonfinite
        slot = jnp.maximum(jnp.cumsum(~keep) - 1, 0)
        along = jax.tree_util.tree_map(lambda x: x[slot], fresh.states)
        return fresh._replace(
            states=_where_seeds(keep, s.states, along), done=keep & s.done,
            nonfinite=keep & s.nonfinite, stall=jnp.where(keep, s.stall, 0))

    def candidate_check(trajs, nonfinite, polishing=None, costs=None, pending=None,
                        fallback=None):
        # Fine-check only the seed with the best clearance at its waypoints: one seed's
        # check per block instead of every seed's. The loop stops right after a check, so
        # the last check describes the returned trajectory and no final check is needed.
        # With constraint terms the ranking is the smaller of the clearance and the
        # constraints' g at the waypoints (both ≥ 0 for a seed that can pass); the global
        # stage's trigger looks at the clearance alone (its search ignores the terms).
        # While polishing, the candidate is the seed of lowest objective among those that
        # can pass (rank ≥ 0), the best-ranked seed where none can. With ``pending`` the
        # check validates ``fallback`` (a global path's waypoints) instead; the ranking is
        # the seeds' all the same.
        rows = trajs if pending is None else jnp.concatenate([trajs, fallback[None]])
        at_rows = jax.vmap(lambda t: waypoint_clearance(problem, t))(rows)
        at_waypoints = at_rows[:num_seeds]  # (S, T)
        coarse = jnp.where(nonfinite, -jnp.inf, jnp.min(at_waypoints, axis=1))
        rank = coarse
        if any(t.is_constraint for t in terms):
            g = jax.vmap(lambda t: waypoint_constraint_min(terms, problem, t))(trajs)
            rank = jnp.where(nonfinite, -jnp.inf, jnp.minimum(coarse, g))
        cand = jnp.argmax(rank)
        if polishing is not None:
            free = rank >= 0.0
            cheapest = jnp.argmin(jnp.where(free, costs, jnp.inf))
            cand = jnp.where(polishing & jnp.any(free), cheapest, cand)
        # A candidate in collision at a waypoint cannot pass: its check runs no chunk
        # (``fine_check(waypoint_clearance=...)``), and reports its waypoints.
        checked, at_checked, ok = trajs[cand], at_waypoints[cand], ~nonfinite[cand]
        if pending is not None:
            checked = jnp.where(pending, fallback, checked)
            at_checked = jnp.where(pending, at_rows[-1], at_checked)
            ok = ok | pending
        check = fine_check(problem, checked, check_resolution, check_points,
                           max_check_chunks, curve, terms, at_checked)
        return (check._replace(valid=check.valid & ok), cand.astype(jnp.int32),
                coarse[cand], rank)

    def restart_globally(s: LoopState) -> LoopState:
        first = s.attempts == 0
        budget = jnp.where(first, GLOBAL_FIRST_ITERATIONS, MAX_ITERATIONS)
        last = s.attempts == GLOBAL_ATTEMPTS - 1
        # The search starts from the free ends of the candidate (the seed of best clearance
        # at its waypoints): the optimizer often clears all but one stretch of the path
        # (the approach to a goal in a narrow space), which the search then bridges.
        found, along, traj = global_seeds(s.block, budget,
                                                 jnp.where(last, 0.0, GLOBAL_MARGIN),
                                                 full(s.states.q)[s.candidate]
                                                 if GLOBAL_GUIDED else None,
                                                 s.attempts >= GLOBAL_GUIDED_FROM)
        s = s._replace(attempts=s.attempts + 1)
        fresh = s._replace(
            states=init(along), done=jnp.zeros(num_seeds, bool),
            nonfinite=jnp.zeros(num_seeds, bool), stall=jnp.zeros(num_seeds, jnp.int32),
            global_seeded=jnp.asarray(True), fallback=traj,
            fallback_check=Check.failed(dtype, len(terms)), pending=jnp.asarray(True),
            restart_block=s.block, fallback_seed=jnp.asarray(-1, jnp.int32))
        # Read at trace time, so a patched module constant is what the compile keeps.
        num_keep = min(int(GLOBAL_KEEP_LOCAL), num_seeds - 1)
        if num_keep > 0:
            fresh = keep_local(s, fresh, num_keep)
        return jax.tree_util.tree_map(lambda a, b: jnp.where(found, a, b), fresh, s)

    def one_iteration(s: LoopState, it) -> tuple[LoopState, None]:
        key, sub = jax.random.split(s.key)
        new, cost = step(s.states, jax.random.split(sub, num_seeds),
                         (s.first_block >= 0) if polish_blocks else None)
        ok = jnp.isfinite(cost) & jnp.all(jnp.isfinite(new.q), axis=(1, 2))
        accept = ~s.done & ok
        nonfinite = s.nonfinite | (~s.done & ~ok)
        states = _where_seeds(accept, new, s.states)
        rel = jnp.abs(s.states.cost - states.cost) / (jnp.abs(states.cost) + 1e-12)
        # Converged: the cost changed by less than tol for STALL_ITERATIONS iterations in a
        # row (one flat step, e.g. of a piecewise-constant cost, is not convergence).
        stall = jnp.where(accept & (rel < planner.tol), s.stall + 1,
                          jnp.where(accept, 0, s.stall))
        done = s.done | nonfinite | (stall >= STALL_ITERATIONS)
        return s._replace(
            states=states, done=done, nonfinite=nonfinite,
            iterations=s.iterations + accept.astype(jnp.int32),
            history=s.history.at[it].set(jnp.where(accept, cost, jnp.nan)),
            key=key, stall=stall), None

    def begin_block(s: LoopState) -> tuple[LoopState, jax.Array]:
        # A block up to the global stage: the steps, the candidate's fine check, and
        # whether the global stage runs (``need``, a () bool).
        s, _ = jax.lax.scan(one_iteration, s, s.block * check_every + jnp.arange(check_every))
        trajs = full(s.states.q)
        # In the block after a restart along a global path (``pending``) the fine check
        # validates that path's own waypoints (the fallback) instead of the candidate: one
        # fine-check call site serves both.
        local = seeding == "local"
        pend = None if local else s.pending
        fallback = None if local else s.fallback
        if polish_blocks:
            polishing = s.first_block >= 0
            # The polishing objective of every seed and of the kept fallback in one call:
            # ``finish`` reports one of these, so the program holds one value-only objective.
            raw = objectives(trajs if local else jnp.concatenate([trajs, s.fallback[None]]))
            costs = jnp.where(jnp.isfinite(raw), raw, jnp.inf)[:num_seeds]
            check, cand, coarse, ranks = candidate_check(trajs, s.nonfinite, polishing, costs,
                                                         pend, fallback)
            cand_cost = raw[cand]
        else:
            check, cand, coarse, ranks = candidate_check(trajs, s.nonfinite, pending=pend,
                                                         fallback=fallback)
            cand_cost = s.candidate_cost
        checked, checked_cost, checked_seed = trajs[cand], cand_cost, cand
        cand_valid = check.valid  # a candidate's check passed (not a pending path's)
        if not local:
            checked = jnp.where(pend, s.fallback, checked)
            checked_seed = jnp.where(pend, -1, checked_seed)
            if polish_blocks:
                checked_cost = jnp.where(pend, raw[-1], checked_cost)
            cand_valid = check.valid & ~pend
        s = s._replace(block=s.block + 1, check=check, candidate=cand, ranks=ranks,
                       candidate_trajectory=checked, candidate_cost=checked_cost,
                       checked_seed=jnp.asarray(checked_seed, jnp.int32))
        if polish_blocks:
            if not local:
                s = s._replace(fallback_cost=raw[-1])
            # The first valid candidate starts the polishing; later valid candidates of
            # lower objective replace the best one.
            first = cand_valid & ~polishing
            better = cand_valid & (first | (costs[cand] < s.best_cost))
            s = s._replace(
                best=jnp.where(better, trajs[cand], s.best),
                best_check=jax.tree_util.tree_map(lambda a, b: jnp.where(better, a, b),
                                                  check, s.best_check),
                best_cost=jnp.where(better, costs[cand], s.best_cost),
                best_seed=jnp.where(better, cand, s.best_seed),
                first_valid=jnp.where(first, trajs[cand], s.first_valid),
                first_cost=jnp.where(first, costs[cand], s.first_cost),
                first_block=jnp.where(first, s.block, s.first_block))
        if not local:
            # Along a global path, a valid candidate is kept while the optimizer goes on
            # smoothing (the path's corners are still in it) for GLOBAL_POLISH_ITERATIONS;
            # a pending path's check is the fallback's.
            keep = cand_valid & s.global_seeded
            s = s._replace(
                fallback=jnp.where(keep, trajs[cand], s.fallback),
                fallback_check=jax.tree_util.tree_map(
                    lambda a, b: jnp.where(keep | pend, a, b), check, s.fallback_check),
                fallback_cost=jnp.where(keep, cand_cost, s.fallback_cost),
                fallback_seed=jnp.where(keep, cand, s.fallback_seed),
                pending=jnp.zeros((), bool))
        if seeding == "auto":
            # No seed free even at its waypoints after AUTO_FIRST_ITERATIONS, or none valid
            # every AUTO_LATE_ITERATIONS: the seeds are in the wrong homotopy class; restart
            # every seed along a (new) global path, until one gives valid waypoints.
            since = s.block - s.restart_block
            need = ~check.valid & ~s.fallback_check.valid & check.endpoints_free & (
                ((s.block == sched.first) & (coarse < 0.0) & ~s.global_seeded)
                | ((since > 0) & (since % sched.late == 0))) & (
                    s.attempts < GLOBAL_ATTEMPTS)
            # Not in the last block: the next block checks the new global path's waypoints
            # (and evaluates their objective), which ``finish`` may return.
            need = need & (s.block < num_blocks)
            if polish_blocks:
                need = need & (s.first_block < 0)
            return s, need
        return s, jnp.zeros((), bool)

    def end_block(s: LoopState) -> LoopState:
        # The rest of a block, after the global stage: restarts of stalled seeds.
        check = s.check
        if restarts:
            # Seeds that converged in collision start over from fresh random seeds.
            key, k_restart = jax.random.split(s.key)
            fresh = make_seeds(problem, metric, k_restart, num_seeds, num_waypoints,
                               planner.seed_noise, include_line=False)
            stalled = s.done & ~s.nonfinite & ~check.valid
            if polish_blocks:
                stalled = stalled & (s.first_block < 0)
            s = s._replace(states=_where_seeds(stalled, init(fresh), s.states),
                           done=s.done & ~stalled, key=key,
                           stall=jnp.where(stalled, 0, s.stall))
        return s

    def one_block(s: LoopState) -> LoopState:
        s, need = begin_block(s)
        if seeding == "auto":
            s = _run_if(need, restart_globally, s)
        return end_block(s)

    def keep_going(s: LoopState) -> jax.Array:
        since = s.block - s.restart_block
        polishing = s.global_seeded & (since < sched.global_polish)
        spent = s.fallback_check.valid & (since >= sched.global_blocks)
        # Start or goal in collision: no trajectory can pass (the endpoints never move).
        infeasible = (s.block > 0) & s.check.finite & ~s.check.endpoints_free
        if polish_blocks:
            # A valid trajectory ends the solve once it has been polished long enough.
            polished = (s.first_block >= 0) & (s.block - s.first_block >= polish_blocks)
            return ((s.block < num_blocks) & ~(polished & ~polishing) & ~jnp.all(s.done)
                    & ~spent & ~infeasible)
        return ((s.block < num_blocks) & ~(s.check.valid & ~polishing) & ~jnp.all(s.done)
                & ~spent & ~infeasible)

    def init_state() -> LoopState:
        global0 = jnp.asarray(False)
        fallback0, first = seeds[0], seeds
        fallback_check0 = Check.failed(dtype, len(terms))
        global_attempts0 = jnp.asarray(0, jnp.int32)
        if seeding == "graph":
            # The path's waypoints are checked by the first block (``pending``).
            global0, along, fallback0 = global_seeds(jnp.asarray(0))
            global_attempts0 = jnp.asarray(1, jnp.int32)
            first = jnp.where(global0, along, seeds)
        return LoopState(
            block=jnp.asarray(0), states=init(first), done=jnp.zeros(num_seeds, bool),
            nonfinite=jnp.zeros(num_seeds, bool), check=Check.failed(dtype, len(terms)),
            candidate=jnp.zeros((), jnp.int32), candidate_trajectory=seeds[0],
            candidate_cost=jnp.asarray(jnp.nan, dtype), checked_seed=jnp.zeros((), jnp.int32),
            ranks=jnp.full(num_seeds, -jnp.inf, dtype),
            iterations=jnp.zeros(num_seeds, jnp.int32),
            history=jnp.full((num_iters, num_seeds), jnp.nan, dtype), key=k_loop,
            stall=jnp.zeros(num_seeds, jnp.int32), global_seeded=global0, fallback=fallback0,
            fallback_check=fallback_check0, fallback_cost=jnp.asarray(jnp.nan, dtype),
            pending=jnp.asarray(global0), restart_block=jnp.asarray(0),
            fallback_seed=jnp.asarray(-1, jnp.int32), attempts=global_attempts0,
            best=seeds[0], best_check=Check.failed(dtype, len(terms)),
            best_cost=jnp.asarray(jnp.inf, dtype), best_seed=jnp.asarray(-1, jnp.int32),
            first_valid=seeds[0], first_cost=jnp.asarray(jnp.nan, dtype),
            first_block=jnp.asarray(-1, jnp.int32))

    def finish(s: LoopState) -> Result:
        # The last check failed, but a trajectory since the global restart passed (and its
        # objective, which may hold a user's cost_fn, is finite): return that one.
        both = jnp.stack([s.candidate_trajectory, s.fallback])
        if polish_blocks:
            # Evaluated in the loop (``begin_block``): the polishing objective.
            costs = jnp.stack([s.candidate_cost, s.fallback_cost])
        else:
            costs = jax.vmap(lambda t: planner.objective(ctx, t[1:-1]))(both)
        use_fallback = ~s.check.valid & s.fallback_check.valid & jnp.isfinite(costs[1])
        index = jnp.where(use_fallback, s.fallback_seed, s.checked_seed).astype(jnp.int32)
        best = jnp.maximum(index, 0)
        check = jax.tree_util.tree_map(lambda a, b: jnp.where(use_fallback, a, b),
                                       s.fallback_check, s.check)
        traj = jnp.where(use_fallback, both[1], both[0])
        cost = jnp.where(use_fallback, costs[1], costs[0])
        nonfinite = s.nonfinite & ~use_fallback
        if polish_blocks:
            # The best valid trajectory since the first valid one, if there is one.
            use_best = s.best_check.valid
            index = jnp.where(use_best, s.best_seed, index).astype(jnp.int32)
            best = jnp.maximum(index, 0)
            check = jax.tree_util.tree_map(lambda a, b: jnp.where(use_best, a, b),
                                           s.best_check, check)
            traj = jnp.where(use_best, s.best, traj)
            cost = jnp.where(use_best, s.best_cost, cost)
            nonfinite = nonfinite & ~use_best
            # No optimized candidate passed, but the kept global path did: that one is the
            # first (and only) valid trajectory.
            found = s.first_block >= 0
            have_first = found | check.valid
            first_valid = jnp.where(found, s.first_valid, traj)
            first_cost = jnp.where(found, s.first_cost, jnp.where(check.valid, cost, jnp.nan))
            polished = jnp.where(found, s.block - s.first_block, 0)
        else:
            first_valid, have_first = traj, check.valid
            first_cost = jnp.where(have_first, cost, jnp.nan)
            polished = jnp.zeros((), jnp.int32)
        code = _status(check, nonfinite, s.done[best])
        # History of the returned seed: cost per accepted iteration, then the final cost.
        hist = s.history[:, best]
        hist = jnp.where(jnp.isnan(hist) | (index < 0), cost, hist)
        hist = jnp.where(jnp.arange(num_iters) < s.iterations[best], hist, cost)
        timed = first_duration = None
        if timing is not None:
            timed = timing.apply(traj)
            first_duration = timed.duration
            if polish_blocks:
                first_duration = timing.apply(first_valid).duration
            first_duration = jnp.where(have_first, first_duration, jnp.nan)
        return Result(
            trajectory=traj,
            success=(code == Status.SUCCESS),
            status=code,
            iterations=s.iterations[best],
            cost=cost,
            cost_history=hist,
            min_distance=check.min_distance,
            seed_index=index,
            check_spacing=check.spacing,
            seeds_success=(jnp.arange(num_seeds) == index) & check.valid,
            global_seeded=s.global_seeded,
            timed=timed,
            term_values=term_values(terms, problem, traj),
            constraint_min=check.constraint_min,
            first_valid_cost=first_cost,
            first_valid_trajectory=first_valid,
            first_valid_duration=first_duration,
            polished_blocks=polished.astype(jnp.int32),
        )

    return Loop(init_state, one_block, keep_going, finish, begin_block, restart_globally,
                end_block)


class Stepper(NamedTuple):
    """``solve`` of a joint-goal problem cut into pure functions of one block each.

    Every function takes ``(problem, planner, key, ...)`` exactly as ``solve`` does and may
    be jitted and vmapped over problems, planners and keys; ``state`` is a ``LoopState``.
    ``finish(p, pl, k, s)`` after ``s = init(p, pl, k)`` and ``advance`` while ``running``
    is ``solve(p, pl, k)``, bit for bit. ``advance`` on a stopped state returns it unchanged,
    so a vmapped batch can step members that have stopped until their lane is refilled.
    """

    init: Callable[..., LoopState]
    """``init(problem, planner, key, terms=()) -> LoopState``."""
    advance: Callable[..., LoopState]
    """``advance(problem, planner, key, state, terms=()) -> LoopState``: one block."""
    running: Callable[..., jax.Array]
    """``running(problem, planner, key, state, terms=()) -> bool`` scalar."""
    finish: Callable[..., Result]
    """``finish(problem, planner, key, state, terms=()) -> Result``."""
    begin: Callable[..., tuple[LoopState, jax.Array]]
    """``begin(problem, planner, key, state, terms=()) -> (state, need)``: a running
    state's block up to the global stage (``Loop.begin``). For a running ``state``,
    ``advance`` is ``end(global_stage(s1) if need else s1)`` with ``s1, need = begin(...)``:
    a vmapped batch can run the global stage on the lanes that need it only."""
    global_stage: Callable[..., LoopState]
    """``global_stage(problem, planner, key, state, terms=()) -> LoopState``
    (``Loop.global_stage``)."""
    end: Callable[..., LoopState]
    """``end(problem, planner, key, state, terms=()) -> LoopState`` (``Loop.end``)."""


def solve_stepper(**options: Any) -> Stepper:
    """``solve`` with its static options bound, as a ``Stepper`` (one block per call).

    A host loop over ``advance`` lets a caller stop, inspect or refill members of a vmapped
    batch between blocks (``chomp_jax.runtime``'s work queue). Joint goals only: a goal set
    or a pose goal is several solves (``chomp_jax.solver.goal_set``) and raises here.

    Args:
      **options: static keyword options of ``solve`` except the goal-set ones
        (``num_goals``, ``goal_strategy``, ``ik_options``).

    Returns:
      ``Stepper`` of unjitted pure functions.
    """
    for name in ("num_goals", "goal_strategy", "ik_options"):
        options.pop(name, None)

    def loop(problem: Any, planner: Planner, key: jax.Array, terms: Any) -> Loop:
        problem, planner, terms = guard_inputs((problem, planner, terms))
        if goal_kind(problem.goal) != "joint":
            raise ValueError(f"solve_stepper plans joint goals; this problem's goal is a "
                             f"{goal_kind(problem.goal)} goal (use chomp_jax.solve)")
        return build_loop(problem, planner, key, terms, **options)

    def init(problem, planner, key, terms=()):
        return loop(problem, planner, key, terms).init()

    def advance(problem, planner, key, state, terms=()):
        lp = loop(problem, planner, key, terms)
        return jax.lax.cond(lp.running(state), lp.advance, lambda s: s, state)

    def running(problem, planner, key, state, terms=()):
        return loop(problem, planner, key, terms).running(state)

    def finish(problem, planner, key, state, terms=()):
        return loop(problem, planner, key, terms).finish(state)

    def begin(problem, planner, key, state, terms=()):
        return loop(problem, planner, key, terms).begin(state)

    def global_stage(problem, planner, key, state, terms=()):
        return loop(problem, planner, key, terms).global_stage(state)

    def end(problem, planner, key, state, terms=()):
        return loop(problem, planner, key, terms).end(state)

    return Stepper(init, advance, running, finish, begin, global_stage, end)


def plan_context(problem: Any, planner: Planner, num_waypoints: int,
                 backend: str | CollisionBackend = "spheres", cost_fn: Callable | None = None,
                 terms: Any = ()) -> PlanContext:
    """The ``PlanContext`` a solve hands its planner: metric and state cost with the terms.

    The state cost is the planner's built-in one (``Planner.state_cost``) or ``cost_fn``,
    plus the weighted per-waypoint contributions of ``terms`` (``chomp_jax.terms``), so
    ``planner.objective(ctx, q)`` is exactly what ``solve`` optimizes.

    Args:
      problem: ``Problem``.
      planner: the ``Planner``.
      num_waypoints: static T.
      backend: static collision backend of the built-in costs.
      cost_fn: optional replacement of the built-in state cost (see ``solve``).
      terms: ``CostTerm`` s.

    Returns:
      ``PlanContext(problem, metric, state_cost)``.

    Raises:
      ValueError: ``cost_fn`` with a gradient-based planner, a term with a non-float output
        for a gradient-based planner, a non-scalar weight or margin, or a term output of
        the wrong shape (all at trace time, before XLA runs).
    """
    backend = get_backend(backend)
    terms = as_terms(terms)
    if cost_fn is not None and planner.needs_gradient:
        raise ValueError(f"cost_fn replaces the obstacle cost of planners that need no "
                         f"gradient (STOMP): {type(planner).__name__} needs the gradient of "
                         "the built-in differentiable costs; add a cost with "
                         "solve(..., terms=[chomp_jax.CostTerm(fn)]) instead")
    check_scalar_leaves(terms)
    dof = problem.start.shape[-1]
    traj = jax.ShapeDtypeStruct((num_waypoints, dof), jnp.result_type(problem.start))
    if planner.needs_gradient:
        check_differentiable(terms, problem, traj, type(planner).__name__)
    state_cost = _state_cost(problem, planner, backend, cost_fn, terms)
    if terms:
        # Shapes of every term's output, checked now with a one-line error.
        jax.eval_shape(state_cost, traj)
    metric = make_metric(num_waypoints, planner.derivative_weights, problem.start, problem.goal)
    return PlanContext(problem, metric, state_cost)


def _state_cost(problem: Any, planner: Planner, backend: CollisionBackend,
                cost_fn: Callable | None, terms: tuple) -> Callable:
    """The planner's built-in state cost (or ``cost_fn``) plus the terms' contributions."""
    base = (planner.state_cost(problem, backend) if cost_fn is None
            else partial(cost_fn, problem))
    return with_terms(base, terms, problem)


def jit_solve(validate: bool = True, **options) -> Callable:
    """A jitted ``solve`` with its static options bound, validating concrete inputs.

    Compiles with the library's XLA:CPU options (``chomp_jax._xla.compiler_options``; the
    legacy fusion emitters only for robots with MJX kinematics or the mjx backend). Inputs
    that are concrete arrays are checked by ``validate_inputs`` before tracing, so bad input
    raises a clear ``ValueError`` instead of failing inside XLA; under an outer
    ``jax.vmap``/``jit`` (tracers) the check is skipped.

    Args:
      validate: run ``validate_inputs`` on concrete inputs.
      **options: static keyword options of ``solve`` (``num_waypoints``, ``num_seeds``, ...).

    Returns:
      ``f(problem, planner, key, terms=()) -> Result`` (``terms`` as in ``solve``, checked
      by ``validate_inputs`` too: types, output shapes, non-negative weights).
    """
    # Two lazily built compilations: MJX kinematics needs the legacy XLA:CPU fusion
    # emitters, everything else runs faster without them (see chomp_jax._xla).
    jitted = _xla.cpu_jit(partial(solve, **options))
    jitted_mjx = _xla.cpu_jit(partial(solve, **options), mjx=True)
    backend = get_backend(options.get("backend", "spheres")).name

    def run(problem, planner, key, terms=()):
        terms = as_terms(terms)
        if validate and not any(
            isinstance(x, jax.core.Tracer)
            for x in jax.tree_util.tree_leaves((problem, planner, terms))
        ):
            validate_inputs(problem, planner, options.get("num_waypoints", 32),
                            options.get("num_seeds", 4), terms=terms,
                            **{k: v for k, v in options.items()
                               if k not in ("num_waypoints", "num_seeds")})
        fn = jitted_mjx if _xla.uses_mjx(problem, backend) else jitted
        return fn(problem, planner, key, terms)

    run.jitted = jitted
    run.jitted_mjx = jitted_mjx
    return run
