"""One pure solve for every planner: seeds, optimization loop, fine check, result.

``solve(problem, planner, key)`` is a pure function of pytrees. ``jax.jit`` it (the keyword
options are static), ``jax.vmap`` it over problems (a Problem whose world/start/goal carry a
leading axis), over keys, or over a planner whose float fields carry a leading axis: a grid
sweep of hyperparameters is one compile.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.costs import collision_state_costs, trajectory_clearance
from chomp_jax.linalg import sample_banded
from chomp_jax.planners.chomp import Chomp, chomp_init, chomp_step
from chomp_jax.planners.chomp import total_cost as chomp_total_cost
from chomp_jax.planners.metric import make_metric
from chomp_jax.planners.stomp import Stomp, stomp_init, stomp_step, stomp_total_cost
from chomp_jax.solver import result as R
from chomp_jax.trajectory import resample_by_arclength, straight_line, via_point_seed

STALL_ITERATIONS = 5
"""Consecutive iterations with relative cost change below ``tol`` that make a seed converged."""


def make_seeds(problem: Any, metric, key, num_seeds: int, num_waypoints: int, seed_noise,
               include_line: bool = True):
    """Initial trajectories: the straight line, via-point seeds and smooth perturbations.

    Seed 0 is the straight line. Odd seeds pass through a random configuration drawn
    uniformly within the joint limits (the line's midpoint ± ``2 seed_noise`` for unlimited
    joints), blended toward the midpoint with a random fraction in [0.25, 1]; even seeds add
    N(0, K⁻¹) noise, normalised to a largest marginal deviation of ``seed_noise``.

    Args:
      problem: ``Problem``.
      metric: ``Metric`` of the problem.
      key: PRNG key.
      num_seeds: static S.
      num_waypoints: static T.
      seed_noise: traced scale (rad or world units).
      include_line: static; seed 0 is the straight line (else a via-point seed).

    Returns:
      (S, T, dof) trajectories, endpoints exactly equal to start and goal.
    """
    start, goal = problem.start, problem.goal
    lo, hi = problem.robot.lower, problem.robot.upper
    dof = start.shape[0]
    line = straight_line(start, goal, num_waypoints)
    mid = 0.5 * (start + goal)
    k_via, k_mix, k_noise = jax.random.split(key, 3)
    u = jax.random.uniform(k_via, (num_seeds, dof), line.dtype)
    finite = jnp.isfinite(lo) & jnp.isfinite(hi)
    span = jnp.where(finite, hi - lo, 0.0)
    box = jnp.where(finite, lo + u * span, mid + (4 * u - 2) * seed_noise)
    mix = jax.random.uniform(k_mix, (num_seeds, 1), line.dtype, 0.25, 1.0)
    via = mid + mix * (box - mid)
    via_seeds = jax.vmap(lambda v: via_point_seed(start, goal, v, num_waypoints))(via)
    eps = sample_banded(metric.chol, k_noise, (num_seeds,), num_cols=dof)
    # Normalise by the largest marginal std of N(0, K⁻¹), sqrt(max_t (K⁻¹)_tt).
    eps = eps * (seed_noise / jnp.sqrt(jnp.max(jnp.diagonal(metric.kinv))))
    pad = jnp.zeros((num_seeds, 1, dof), line.dtype)
    noise_seeds = line + jnp.concatenate([pad, eps, pad], axis=1)
    idx = jnp.arange(num_seeds)[:, None, None]
    seeds = jnp.where(idx % 2 == 1, via_seeds, noise_seeds)
    if include_line:
        seeds = jnp.where(idx == 0, line, seeds)
    else:
        seeds = jnp.where(idx == 0, via_seeds, seeds)
    return jnp.clip(seeds, lo, hi)


def fine_check(problem: Any, traj: jax.Array, resolution, check_points: int):
    """Validate a trajectory at fine resolution, independently of the optimizer's cost.

    Args:
      problem: ``Problem``.
      traj: (T, dof) trajectory with endpoints.
      resolution: largest allowed per-joint step between checked configurations.
      check_points: static number of extra configurations placed by arclength.

    Returns:
      dict of () arrays: valid, collision_free, in_limits, fine_enough, finite,
      endpoints_ok, endpoints_free, min_distance, spacing.
    """
    pts, spacing = resample_by_arclength(traj, check_points)
    world_min, self_min = trajectory_clearance(problem, pts)
    clearance = jnp.minimum(world_min, self_min)
    min_d = jnp.min(clearance)
    # The waypoints come first in pts: rows 0 and T − 1 are the endpoints.
    endpoints_free = (clearance[0] >= 0.0) & (clearance[traj.shape[0] - 1] >= 0.0)
    lo, hi = problem.robot.lower, problem.robot.upper
    in_limits = jnp.all((traj >= lo) & (traj <= hi))
    finite = jnp.all(jnp.isfinite(traj)) & jnp.all(jnp.isfinite(clearance))
    endpoints_ok = jnp.all(traj[0] == problem.start) & jnp.all(traj[-1] == problem.goal)
    free = min_d >= 0.0
    fine_enough = spacing <= resolution
    valid = free & in_limits & finite & endpoints_ok & fine_enough
    return dict(valid=valid, collision_free=free, in_limits=in_limits, fine_enough=fine_enough,
                finite=finite, endpoints_ok=endpoints_ok, endpoints_free=endpoints_free,
                min_distance=min_d, spacing=spacing)


def _min_clearance(problem: Any, traj: jax.Array) -> jax.Array:
    """Smallest world or self distance over the waypoints of one trajectory (coarse)."""
    world_min, self_min = trajectory_clearance(problem, traj)
    return jnp.minimum(jnp.min(world_min), jnp.min(self_min))


def _planner_fns(planner, backend: str, cost_fn: Callable | None):
    """(init, step, objective) of a planner, closed over the static backend and cost."""
    if isinstance(planner, Chomp):
        if cost_fn is not None:
            raise ValueError("cost_fn replaces the obstacle cost of STOMP only: CHOMP needs "
                             "the gradient of the built-in differentiable costs")
        init = lambda cfg, prob, met, q: chomp_init(cfg, prob, met, q, backend)  # noqa: E731
        step = lambda cfg, prob, met, s, k: chomp_step(cfg, prob, met, s, k, backend)  # noqa: E731
        objective = lambda cfg, prob, met, q: chomp_total_cost(  # noqa: E731
            cfg, prob, met, q, backend)
        return init, step, objective
    if isinstance(planner, Stomp):

        def state_cost_of(cfg, prob):
            if cost_fn is not None:
                return lambda traj: cost_fn(prob, traj)
            return lambda traj: collision_state_costs(
                prob, traj, cfg.obstacle_weight, cfg.clearance, cfg.joint_limit_weight, backend
            )

        init = lambda cfg, prob, met, q: stomp_init(  # noqa: E731
            cfg, prob, met, q, state_cost_of(cfg, prob))
        step = lambda cfg, prob, met, s, k: stomp_step(  # noqa: E731
            cfg, prob, met, s, k, state_cost_of(cfg, prob))
        objective = lambda cfg, prob, met, q: stomp_total_cost(  # noqa: E731
            cfg, prob, met, q, state_cost_of(cfg, prob))
        return init, step, objective
    raise TypeError(f"planner must be Chomp or Stomp, got {type(planner).__name__}")


def solve(
    problem: Any,
    planner: Chomp | Stomp,
    key: jax.Array,
    *,
    num_waypoints: int = 32,
    num_seeds: int = 4,
    backend: str = "spheres",
    check_resolution: float = 0.005,
    check_points: int = 1024,
    check_every: int = 10,
    cost_fn: Callable | None = None,
    restarts: bool = True,
) -> R.Result:
    """Plan one problem with several seeds in one batch; return the best valid seed.

    The optimizer runs in blocks of ``check_every`` iterations (a ``lax.while_loop`` over
    blocks, a fixed-length ``lax.scan`` inside); after each block every seed is checked at
    fine resolution, and the loop stops as soon as one seed is valid or all seeds have
    converged. Finished seeds are frozen by masks, so shapes never change.

    Args:
      problem: ``Problem`` (robot, world, start (dof,), goal (dof,)).
      planner: ``Chomp`` or ``Stomp`` hyperparameters (float leaves may be traced).
      key: PRNG key (seeds and STOMP noise).
      num_waypoints: static T ≥ 3, endpoints included.
      num_seeds: static number of seeds.
      backend: static collision backend for the optimizer's costs ("spheres" | "mjx").
      check_resolution: largest per-joint step between configurations of the final check.
      check_points: static number of configurations added by the fine check.
      check_every: static iterations per block between checks.
      cost_fn: static optional ``f(problem, traj (T, dof)) -> (T,)`` per-waypoint state cost
        replacing the obstacle, self-collision and joint-limit costs (STOMP only; it need not
        be differentiable).
      restarts: static; seeds that converge while still in collision restart from new
        random seeds (within the same iteration budget).

    Returns:
      ``Result`` of the best seed.
    """
    init, step, objective = _planner_fns(planner, backend, cost_fn)
    metric = make_metric(num_waypoints, planner.derivative_weights, problem.start, problem.goal)
    k_seed, k_loop = jax.random.split(key)
    seeds = make_seeds(problem, metric, k_seed, num_seeds, num_waypoints, planner.seed_noise)
    states = jax.vmap(lambda q: init(planner, problem, metric, q))(seeds[:, 1:-1])

    num_blocks = max(1, math.ceil(planner.num_iterations / check_every))
    num_iters = num_blocks * check_every
    dtype = seeds.dtype
    start_b = jnp.broadcast_to(problem.start, (num_seeds, 1, problem.start.shape[0]))
    goal_b = jnp.broadcast_to(problem.goal, (num_seeds, 1, problem.goal.shape[0]))
    full = lambda q: jnp.concatenate([start_b, q, goal_b], axis=1)  # noqa: E731

    def candidate_check(trajs, nonfinite):
        # Fine-check only the seed with the best clearance at its waypoints: one seed's
        # check per block instead of every seed's. The loop stops right after a check, so
        # the last check describes the returned trajectory and no final check is needed.
        coarse = jax.vmap(lambda t: _min_clearance(problem, t))(trajs)
        cand = jnp.argmax(jnp.where(nonfinite, -jnp.inf, coarse))
        info = fine_check(problem, trajs[cand], check_resolution, check_points)
        info["valid"] = info["valid"] & ~nonfinite[cand]
        info["index"] = cand.astype(jnp.int32)
        return info

    def one_iter(carry, it):
        states, done, nonfinite, iters, history, key, stall = carry
        key, sub = jax.random.split(key)
        keys = jax.random.split(sub, num_seeds)
        new, cost = jax.vmap(lambda s, k: step(planner, problem, metric, s, k))(states, keys)
        ok = jnp.isfinite(cost) & jnp.all(jnp.isfinite(new.q), axis=(1, 2))
        accept = ~done & ok
        nonfinite = nonfinite | (~done & ~ok)
        prev_cost = states.cost
        states = jax.tree_util.tree_map(
            lambda a, b: jnp.where(accept.reshape((-1,) + (1,) * (a.ndim - 1)), a, b),
            new, states)
        rel = jnp.abs(prev_cost - states.cost) / (jnp.abs(states.cost) + 1e-12)
        # Converged: the cost changed by less than tol for STALL_ITERATIONS iterations in a
        # row (one flat step, e.g. of a piecewise-constant cost, is not convergence).
        stall = jnp.where(accept & (rel < planner.tol), stall + 1, jnp.where(accept, 0, stall))
        converged = stall >= STALL_ITERATIONS
        done = done | nonfinite | converged
        iters = iters + accept.astype(jnp.int32)
        history = history.at[it].set(jnp.where(accept, cost, jnp.nan))
        return (states, done, nonfinite, iters, history, key, stall), None

    def block(carry):
        b, states, done, nonfinite, _, iters, history, key, stall = carry
        its = b * check_every + jnp.arange(check_every)
        (states, done, nonfinite, iters, history, key, stall), _ = jax.lax.scan(
            one_iter, (states, done, nonfinite, iters, history, key, stall), its)
        info = candidate_check(full(states.q), nonfinite)
        if restarts:
            # Seeds that converged in collision start over from fresh random seeds.
            key, k_restart = jax.random.split(key)
            fresh = make_seeds(problem, metric, k_restart, num_seeds, num_waypoints,
                               planner.seed_noise, include_line=False)
            fresh_states = jax.vmap(lambda q: init(planner, problem, metric, q))(fresh[:, 1:-1])
            stalled = done & ~nonfinite & ~info["valid"]
            states = jax.tree_util.tree_map(
                lambda a, f: jnp.where(stalled.reshape((-1,) + (1,) * (a.ndim - 1)), f, a),
                states, fresh_states)
            done = done & ~stalled
            stall = jnp.where(stalled, 0, stall)
        return b + 1, states, done, nonfinite, info, iters, history, key, stall

    def keep_going(carry):
        b, _, done, _, info, *_ = carry
        return (b < num_blocks) & ~info["valid"] & ~jnp.all(done)

    false = jnp.zeros((), bool)
    zero = jnp.zeros((), dtype)
    info0 = dict(valid=false, collision_free=false, in_limits=false, fine_enough=false,
                 finite=false, endpoints_ok=false, endpoints_free=false, min_distance=zero,
                 spacing=zero, index=jnp.zeros((), jnp.int32))
    carry0 = (
        jnp.asarray(0), states, jnp.zeros(num_seeds, bool), jnp.zeros(num_seeds, bool),
        info0, jnp.zeros(num_seeds, jnp.int32),
        jnp.full((num_iters, num_seeds), jnp.nan, dtype), k_loop,
        jnp.zeros(num_seeds, jnp.int32),
    )
    b, states, done, nonfinite, info, iters, history, _, _ = jax.lax.while_loop(
        keep_going, block, carry0)

    best = info["index"]
    traj = full(states.q)[best]
    cost = objective(planner, problem, metric, states.q[best])
    code = jnp.select(
        [
            jnp.all(nonfinite) | ~info["finite"],
            ~info["endpoints_free"],
            info["valid"],
            ~info["in_limits"],
            info["collision_free"] & ~info["fine_enough"],
            done[best],
        ],
        [R.NONFINITE, R.INFEASIBLE_ENDPOINTS, R.SUCCESS, R.JOINT_LIMITS, R.CHECK_TOO_COARSE,
         R.IN_COLLISION],
        R.MAX_ITERATIONS,
    ).astype(jnp.int32)
    # History of the returned seed: cost per accepted iteration, then the final cost.
    hist = history[:, best]
    hist = jnp.where(jnp.isnan(hist), cost, hist)
    hist = jnp.where(jnp.arange(num_iters) < iters[best], hist, cost)
    return R.Result(
        trajectory=traj,
        success=(code == R.SUCCESS),
        status=code,
        iterations=iters[best],
        cost=cost,
        cost_history=hist,
        min_distance=info["min_distance"],
        seed_index=best.astype(jnp.int32),
        check_spacing=info["spacing"],
        seeds_success=(jnp.arange(num_seeds) == best) & info["valid"],
    )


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
      ``f(problem, planner, key) -> Result``.
    """
    from chomp_jax._xla import cpu_jit, uses_mjx

    # Two lazily built compilations: MJX kinematics needs the legacy XLA:CPU fusion
    # emitters, everything else runs faster without them (see chomp_jax._xla).
    jitted = cpu_jit(partial(solve, **options))
    jitted_mjx = cpu_jit(partial(solve, **options), mjx=True)
    backend = options.get("backend", "spheres")

    def run(problem, planner, key):
        if validate and not any(
            isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves((problem, planner))
        ):
            validate_inputs(problem, planner, options.get("num_waypoints", 32),
                            options.get("num_seeds", 4))
        fn = jitted_mjx if uses_mjx(problem, backend) else jitted
        return fn(problem, planner, key)

    run.jitted = jitted
    run.jitted_mjx = jitted_mjx
    return run


def validate_inputs(problem: Any, planner: Any, num_waypoints: int, num_seeds: int) -> None:
    """Raise ``ValueError`` for bad user input before anything is traced.

    Checks shapes (start/goal (dof,) matching the robot), finiteness, start and goal within
    joint limits, T ≥ 3, num_seeds ≥ 1, positive weights and clearance, and that the
    smoothness metric is positive definite (some weight of order ≤ 2 positive).

    Args:
      problem: ``Problem`` with concrete (non-traced) arrays, possibly batched.
      planner: ``Chomp`` or ``Stomp`` with concrete values, possibly batched.
      num_waypoints: T.
      num_seeds: number of seeds.
    """
    if not isinstance(planner, (Chomp, Stomp)):
        raise TypeError(f"planner must be Chomp or Stomp, got {type(planner).__name__}")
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
    positive = ("step_size", "obstacle_weight", "smoothness_weight", "clearance",
                "max_update", "noise_scale", "temperature", "noise_decay")
    for name in positive:
        if hasattr(planner, name):
            v = np.asarray(getattr(planner, name), dtype=float)
            if not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(f"{type(planner).__name__}.{name} must be positive and "
                                 f"finite, got {v}")
    for name in ("joint_limit_weight", "tol", "seed_noise", "momentum"):
        if hasattr(planner, name):
            v = np.asarray(getattr(planner, name), dtype=float)
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"{type(planner).__name__}.{name} must be >= 0, got {v}")
    w = np.asarray(planner.derivative_weights, dtype=float)
    if w.ndim < 1 or w.shape[0] < 1 or np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError(f"derivative_weights must be non-negative, got {w}")
    if not np.all(np.any(w[:2] > 0, axis=0)):
        raise ValueError("derivative_weights: the velocity or acceleration weight must be "
                         f"positive (a jerk-only K is singular with fixed endpoints), got {w}")
    if isinstance(planner, Stomp) and not 0 <= planner.num_reuse < planner.num_rollouts:
        raise ValueError(f"Stomp.num_reuse must be in [0, num_rollouts), got "
                         f"{planner.num_reuse} with num_rollouts={planner.num_rollouts}")
    if int(planner.num_iterations) < 1:
        raise ValueError(f"num_iterations must be >= 1, got {planner.num_iterations}")
