"""``solve``: jit, vmap over problems and hyperparameters, no recompiles, the fine check
against NumPy, input validation and the non-success statuses."""

import dataclasses
from functools import cache, partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from chomp_jax import (
    Chomp,
    Stomp,
    fine_check,
    jit_solve,
    problem_axes,
    solve,
    stack_problems,
    status_message,
    status_name,
    validate_inputs,
)
from chomp_jax.geometry import world_distance
from chomp_jax.problems.builtin import seed_point2d, spheres_world
from chomp_jax.solver.check import CHECK_MARGIN, waypoint_clearance

T, S = 24, 4
CHECK_POINTS = 1024
# The loop, checks and statuses without the global seeding stage (tests/test_global_seeding.py
# covers it; seeding="auto", the default, roughly doubles each compile). Tests that need the
# default say so.
solve_jit = jax.jit(partial(solve, num_waypoints=T, num_seeds=S, seeding="local"))
solve_default = jax.jit(partial(solve, num_waypoints=T, num_seeds=S))


def np_min_distance(traj, centers, radii):
    """Exact minimum distance from the piecewise-linear path to the discs (NumPy):
    closest point of every segment to every centre by projection."""
    traj = np.asarray(traj, float)
    c = np.asarray(centers, float)[:, : traj.shape[1]]  # (N, dim)
    a, b = traj[:-1, None, :], traj[1:, None, :]  # (T-1, 1, dim)
    ab = b - a
    t = np.sum((c[None] - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
    closest = a + np.clip(t, 0.0, 1.0)[..., None] * ab
    d = np.linalg.norm(closest - c[None], axis=-1) - np.asarray(radii, float)[None]
    return float(d.min())


def disc_problem(center, radius, start, goal, name="seed_point2d"):
    base = seed_point2d()
    return dataclasses.replace(
        base,
        world=spheres_world([list(center) + [0.0]], [radius]),
        start=jnp.asarray(start, float),
        goal=jnp.asarray(goal, float),
        name=name,
    )


def straight_seed_problem():
    """seed_point2d with unlimited joints: with seed_noise 0 every seed is the straight line
    through the disc centre (same shapes, so the same compiled solve)."""
    base = seed_point2d()
    robot = dataclasses.replace(
        base.robot,
        lower=jnp.full_like(base.robot.lower, -jnp.inf),
        upper=jnp.full_like(base.robot.upper, jnp.inf),
    )
    return dataclasses.replace(base, robot=robot)


def assert_result_checks_out(res, problem):
    traj = np.asarray(res.trajectory)
    assert traj.shape == (T, 2)
    np.testing.assert_array_equal(traj[0], problem.start)
    np.testing.assert_array_equal(traj[-1], problem.goal)
    # The checked curve is solve's default, the natural spline through the waypoints (SciPy).
    dense = _dense_curve(traj, "spline", 20_001)
    exact = np_min_distance(dense, problem.world.spheres.center, problem.world.spheres.radius)
    # The check samples the curve, so it can only overestimate the true minimum, by at most
    # the sample spacing (plus the reference's own sampling of 1/20,000 of the path).
    assert exact <= float(res.min_distance) + 1e-6
    assert float(res.min_distance) - exact <= float(res.check_spacing) + 1e-12
    assert bool(res.success) == (exact >= -float(res.check_spacing))


@cache
def default_result(name):
    planner = {"chomp": Chomp(), "stomp": Stomp()}[name]
    return solve_default(seed_point2d(), planner, jax.random.PRNGKey(0))


# ---------------------------------------------------------------- jit, defaults


@pytest.mark.parametrize("name", ["chomp", "stomp"])
def test_jitted_solve_succeeds_with_defaults(name):
    problem = seed_point2d()
    res = default_result(name)
    assert bool(res.success), status_message(res.status)
    assert status_name(res.status) == "success"
    assert float(res.min_distance) >= 0.0
    assert np.isfinite(float(res.cost))
    assert res.cost_history.shape[0] >= (Chomp() if name == "chomp" else Stomp()).num_iterations
    assert np.all(np.isfinite(np.asarray(res.cost_history)))
    assert_result_checks_out(res, problem)
    assert np.all(np.abs(res.trajectory) <= 3.0)


# ---------------------------------------------------------------- fine check vs NumPy


fine_check_jit = jax.jit(fine_check, static_argnums=3, static_argnames="curve")


def _detour(num_waypoints, radius):
    a = np.linspace(np.pi, 0.0, num_waypoints)
    traj = np.stack([np.cos(a), radius * np.sin(a)], axis=1)
    traj[0], traj[-1] = [-1.0, 0.0], [1.0, 0.0]  # exactly the problem's endpoints
    return traj


def _dense_curve(traj, curve, n=200_001):
    """The checked curve, independently: straight segments or SciPy's natural cubic spline."""
    s = np.linspace(0.0, 1.0, len(traj))
    u = np.linspace(0.0, 1.0, n)
    if curve == "linear":
        return np.stack([np.interp(u, s, traj[:, j]) for j in range(traj.shape[1])], axis=1)
    return CubicSpline(s, traj, bc_type="natural")(u)


CHECK_CASES = ["chord_cuts_disc", "free_detour", "straight_line", "grazing"]


def _check_case(case):
    if case == "chord_cuts_disc":
        # Every waypoint is outside the disc, but a segment between two of them cuts it.
        traj = np.array([[-1.0, 0.0], [-0.45, 0.35], [0.45, 0.35], [1.0, 0.0]])
        d_wp = np.linalg.norm(traj, axis=1) - 0.5
        assert np.all(d_wp > 0)
    elif case == "free_detour":
        traj = _detour(T, 0.8)
    elif case == "straight_line":
        traj = np.stack([np.linspace(-1, 1, T), np.zeros(T)], axis=1)
    else:  # a detour at 1e-3 outside the disc at its closest waypoint
        traj = _detour(T, 1.0) * 0.501
        traj[0], traj[-1] = [-1.0, 0.0], [1.0, 0.0]
        assert np.all(np.linalg.norm(traj, axis=1) - 0.5 > 0)
    return traj


@pytest.mark.parametrize("curve", ["linear", "spline"])
@pytest.mark.parametrize("case", CHECK_CASES)
def test_fine_check_agrees_with_dense_numpy(case, curve):
    problem = seed_point2d()
    traj = _check_case(case)
    info = fine_check_jit(problem, jnp.asarray(traj), 0.005, CHECK_POINTS, curve=curve)
    dense = _dense_curve(traj, curve)
    exact = float(np.min(np.linalg.norm(dense, axis=1)) - 0.5)
    if curve == "linear":
        assert exact == pytest.approx(np_min_distance(traj, [[0.0, 0.0]], [0.5]), abs=1e-8)
    spacing = float(info.spacing)
    assert spacing <= 0.005
    # Every checked configuration lies on the curve (the minimum is bracketed by the
    # exact one) and none is farther than the spacing from the curve's closest point.
    assert exact <= float(info.min_distance) + 1e-9
    assert float(info.min_distance) - exact <= spacing
    assert bool(info.collision_free) == (float(info.min_distance) >= CHECK_MARGIN)
    if case != "grazing":
        assert bool(info.valid) == (exact >= 0)
    expected_valid = {"chord_cuts_disc": False, "free_detour": True, "straight_line": False}
    if case in expected_valid:
        assert bool(info.valid) == expected_valid[case]
    if case == "straight_line":
        np.testing.assert_allclose(float(info.min_distance), -0.5, atol=spacing)


@pytest.mark.parametrize("curve", ["linear", "spline"])
@pytest.mark.parametrize("case", CHECK_CASES)
def test_fine_check_given_the_waypoint_clearance(case, curve):
    # Free waypoints: the same check, field for field (two compiled programs: floats to
    # rounding). A waypoint in collision: no chunk runs, and the check describes the
    # waypoints alone (NumPy distances to the disc).
    problem = seed_point2d()
    traj = jnp.asarray(_check_case(case))
    at_w = jax.jit(waypoint_clearance)(problem, traj)
    np.testing.assert_allclose(np.asarray(at_w), np.linalg.norm(traj, axis=1) - 0.5,
                               atol=1e-12)
    plain = fine_check_jit(problem, traj, 0.005, CHECK_POINTS, curve=curve)
    given = fine_check_jit(problem, traj, 0.005, CHECK_POINTS, curve=curve,
                           waypoint_clearance=at_w)
    if case == "straight_line":
        assert float(np.min(at_w)) < 0.0
        assert not bool(given.valid) and not bool(given.collision_free)
        assert not bool(plain.valid)
        assert float(given.min_distance) == float(np.min(at_w))
        assert float(given.spacing) == pytest.approx(
            float(np.max(np.abs(np.diff(np.asarray(traj), axis=0)))), abs=1e-12)
        assert float(plain.spacing) <= 0.005  # the full check sampled the curve finely
        assert bool(given.endpoints_free) and bool(given.finite) and bool(given.in_limits)
    else:
        assert float(np.min(at_w)) >= 0.0
        for a, b in zip(jax.tree_util.tree_leaves(given), jax.tree_util.tree_leaves(plain),
                        strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-12)


def test_fine_check_keeps_a_margin_unless_an_endpoint_has_less():
    # Straight lines from (-1, 0) towards a disc on the x axis (clearance falls monotonically
    # to the goal's): the line that ends 1e-3 from the disc is valid, the one that ends
    # CHECK_MARGIN / 2 from it too (the goal itself has no more), and the line past a disc
    # that it clears by CHECK_MARGIN / 2 on the way is not.
    line = np.stack([np.linspace(-1.0, 1.0, 16), np.zeros(16)], axis=1)
    for goal_gap in (1e-3, CHECK_MARGIN / 2):
        problem = disc_problem((1.2 + goal_gap, 0.0), 0.2, (-1.0, 0.0), (1.0, 0.0))
        info = fine_check_jit(problem, jnp.asarray(line), 0.005, CHECK_POINTS, curve="linear")
        assert float(info.min_distance) == pytest.approx(goal_gap, abs=1e-9)
        assert bool(info.valid) and bool(info.collision_free), goal_gap
    for gap, valid in ((CHECK_MARGIN / 2, False), (2 * CHECK_MARGIN, True)):
        # A disc beside the middle of the line, its closest point ``gap`` away.
        problem = disc_problem((0.0, 0.3 + gap), 0.3, (-1.0, 0.0), (1.0, 0.0))
        info = fine_check_jit(problem, jnp.asarray(line), 0.005, CHECK_POINTS, curve="linear")
        assert float(info.min_distance) == pytest.approx(gap, abs=1e-5)
        assert bool(info.valid) == valid and bool(info.collision_free) == valid, gap


def test_spline_check_catches_a_spline_that_leaves_the_free_space():
    # Waypoints around a disc with a corner: the straight segments keep clear of it, the
    # spline through the same waypoints swings into it. Each check judges its own curve.
    traj = np.array([[-1.0, 0.0], [-0.5, 0.0], [0.0, 0.5], [0.5, 0.0], [1.0, 0.0]])
    spline, line = _dense_curve(traj, "spline", 20_001), _dense_curve(traj, "linear", 20_001)
    off = np.min(np.linalg.norm(spline[:, None] - line[None, ::10], axis=-1), axis=1)
    center = spline[np.argmax(off)]  # the spline's point farthest from the segments
    radius = 0.5 * float(np.max(off))
    problem = disc_problem(tuple(center), radius, (-1.0, 0.0), (1.0, 0.0))
    exact = {c: float(np.min(np.linalg.norm(_dense_curve(traj, c) - center, axis=1))
                      - radius) for c in ("linear", "spline")}
    assert exact["linear"] > 0 > exact["spline"]  # the case does what it says
    for curve in ("linear", "spline"):
        info = fine_check_jit(problem, jnp.asarray(traj), 0.005, CHECK_POINTS, curve=curve)
        assert bool(info.valid) == (exact[curve] > 0)
        assert float(info.min_distance) == pytest.approx(exact[curve], abs=float(info.spacing))


def test_spline_check_enforces_joint_limits_between_waypoints():
    # The waypoints sit at the upper limit of joint 1; the natural spline overshoots it.
    problem = disc_problem((5.0, 5.0), 0.1, (-1.0, 0.0), (1.0, 0.0))
    hi = np.asarray(problem.robot.upper)
    traj = np.array([[-1.0, 0.0], [-0.5, hi[1]], [0.5, hi[1]], [1.0, 0.0]])
    assert np.max(_dense_curve(traj, "spline")[:, 1]) > hi[1]
    lin = fine_check_jit(problem, jnp.asarray(traj), 0.005, CHECK_POINTS, curve="linear")
    spl = fine_check_jit(problem, jnp.asarray(traj), 0.005, CHECK_POINTS, curve="spline")
    assert bool(lin.in_limits) and bool(lin.valid)
    assert not bool(spl.in_limits) and not bool(spl.valid)


@pytest.mark.parametrize("check_points", [64, 97])
def test_fine_check_in_chunks_meets_resolution_on_a_long_path(check_points):
    # A detour of max-joint length ~3 needs ~600 configurations at 0.005: several chunks.
    problem = seed_point2d()
    traj = _detour(T, 0.8)
    length = float(np.sum(np.max(np.abs(np.diff(traj, axis=0)), axis=1)))
    info = jax.jit(fine_check, static_argnums=(3, 4, 5))(problem, jnp.asarray(traj), 0.005,
                                                          check_points, 64, "linear")
    chunks = int(np.ceil(length / (0.005 * check_points)))
    assert chunks > 1
    np.testing.assert_allclose(float(info.spacing), length / (chunks * check_points), rtol=1e-5)
    assert bool(info.fine_enough) and bool(info.valid)
    # Every checked configuration lies on the path: the minimum is bracketed by the exact one.
    exact = np_min_distance(traj, [[0.0, 0.0]], [0.5])
    assert exact <= float(info.min_distance) <= exact + float(info.spacing)
    # Too few chunks allowed: the check says so instead of passing.
    capped = jax.jit(fine_check, static_argnums=(3, 4, 5))(problem, jnp.asarray(traj), 0.005,
                                                           check_points, 2, "linear")
    assert not bool(capped.fine_enough) and not bool(capped.valid)
    np.testing.assert_allclose(float(capped.spacing), length / (2 * check_points), rtol=1e-5)


def test_fine_check_chunks_vmap_over_paths_of_different_length():
    problem = seed_point2d()
    trajs = np.stack([_detour(T, 0.8), np.stack([np.linspace(-1, 1, T), np.zeros(T)], 1),
                      _detour(T, 1.6)])
    check = jax.jit(fine_check, static_argnums=(3, 4))
    batched = jax.vmap(lambda t: check(problem, t, 0.005, 64, 64))(jnp.asarray(trajs))
    for i, t in enumerate(trajs):
        one = check(problem, jnp.asarray(t), 0.005, 64, 64)
        for a, b in zip(one, batched, strict=True):
            np.testing.assert_allclose(np.asarray(b)[i], np.asarray(a), rtol=1e-6)


# ---------------------------------------------------------------- vmap over problems


PROBLEMS = [
    disc_problem((0.0, 0.0), 0.5, (-1.0, 0.0), (1.0, 0.0)),
    disc_problem((0.2, 0.1), 0.4, (-1.2, 0.3), (1.0, -0.2)),
    disc_problem((-0.1, -0.2), 0.6, (-1.0, -0.5), (1.2, 0.4)),
]

FIELDS = (
    "trajectory",
    "success",
    "status",
    "iterations",
    "cost",
    "min_distance",
    "seed_index",
    "cost_history",
)


def assert_results_equal(batched, singles):
    for field in FIELDS:
        b = np.asarray(getattr(batched, field))
        s = np.stack([np.asarray(getattr(r, field)) for r in singles])
        if b.dtype.kind == "f":
            np.testing.assert_allclose(b, s, rtol=1e-7, atol=1e-9, err_msg=field)
        else:
            np.testing.assert_array_equal(b, s, err_msg=field)


def test_vmap_over_problems_equals_loop():
    stacked = stack_problems(PROBLEMS)
    keys = jax.random.split(jax.random.PRNGKey(3), len(PROBLEMS))
    batched_solve = jax.jit(
        jax.vmap(
            partial(solve, num_waypoints=T, num_seeds=S), in_axes=(problem_axes(stacked), None, 0)
        )
    )
    batched = batched_solve(stacked, Chomp(), keys)
    singles = [solve_default(p, Chomp(), k) for p, k in zip(PROBLEMS, keys, strict=True)]
    assert_results_equal(batched, singles)
    assert np.all(np.asarray(batched.success))
    for i, p in enumerate(PROBLEMS):
        np.testing.assert_array_equal(batched.trajectory[i, 0], p.start)
        np.testing.assert_array_equal(batched.trajectory[i, -1], p.goal)


# ---------------------------------------------------------------- vmap over hyperparameters


TRACES = {"sweep": 0}


def _counted_solve(problem, planner, key):
    TRACES["sweep"] += 1  # a Python side effect: runs once per trace, never per call
    return solve(problem, planner, key, num_waypoints=T, num_seeds=S, seeding="local")


PLANNER_AXES = Chomp(
    step_size=0,
    obstacle_weight=0,
    smoothness_weight=None,
    clearance=None,
    joint_limit_weight=None,
    max_update=None,
    tol=None,
    seed_noise=None,
    momentum=None,
    polish_clearance_scale=None,
    derivative_weights=None,
)
sweep = jax.jit(jax.vmap(_counted_solve, in_axes=(None, PLANNER_AXES, None)))


def _grid(step_sizes, weights):
    return Chomp(step_size=jnp.asarray(step_sizes), obstacle_weight=jnp.asarray(weights))


def test_vmap_over_hyperparameters_equals_loop():
    problem = seed_point2d()
    key = jax.random.PRNGKey(5)
    step_sizes, weights = [0.1, 0.3, 0.5, 0.2], [100.0, 300.0, 50.0, 1000.0]
    batched = sweep(problem, _grid(step_sizes, weights), key)
    assert batched.trajectory.shape == (4, T, 2)
    singles = [
        solve_jit(problem, Chomp(step_size=a, obstacle_weight=w), key)
        for a, w in zip(step_sizes, weights, strict=True)
    ]
    assert_results_equal(batched, singles)


def test_new_values_of_same_shapes_do_not_recompile():
    problem = seed_point2d()
    sweep(problem, _grid([0.1, 0.2, 0.3, 0.4], [10.0, 20.0, 30.0, 40.0]), jax.random.PRNGKey(0))
    traces, n_cached = TRACES["sweep"], sweep._cache_size()
    moved = disc_problem((0.1, -0.1), 0.45, (-1.1, 0.2), (0.9, 0.1))
    out = sweep(
        moved, _grid([0.7, 0.05, 0.15, 0.25], [500.0, 5.0, 250.0, 75.0]), jax.random.PRNGKey(9)
    )
    jax.block_until_ready(out)
    assert TRACES["sweep"] == traces
    assert sweep._cache_size() == n_cached == 1
    # The single-problem solve too: new problem and planner values, same compiled function.
    solve_jit(seed_point2d(), Chomp(), jax.random.PRNGKey(0))
    before = solve_jit._cache_size()
    solve_jit(moved, Chomp(step_size=0.7, clearance=0.1, seed_noise=0.2), jax.random.PRNGKey(1))
    assert solve_jit._cache_size() == before


TRACES["named"] = 0


def _counted_single(problem, planner, key):
    TRACES["named"] += 1
    return solve(problem, planner, key, num_waypoints=T, num_seeds=S)


def test_problem_name_does_not_retrace():
    """Problems that differ only in name (every stack_problems batch has its own joined
    name) share one trace."""
    traced = jax.jit(_counted_single)
    key = jax.random.PRNGKey(0)
    traced.lower(seed_point2d(), Chomp(), key)
    traced.lower(disc_problem((0.1, 0.0), 0.4, (-1.0, 0.1), (1.0, 0.0)), Chomp(), key)
    assert TRACES["named"] == 1  # new values, same shapes: traced once
    traced.lower(dataclasses.replace(seed_point2d(), name="box/0002"), Chomp(), key)
    assert TRACES["named"] == 1


# ---------------------------------------------------------------- validation


def _bad(case):
    p = seed_point2d()
    planner, num_waypoints = Chomp(), T
    if case == "start_shape":
        p = dataclasses.replace(p, start=jnp.asarray([-1.0, 0.0, 0.0]))
        match = r"start.*shape"
    elif case == "goal_nan":
        p = dataclasses.replace(p, goal=jnp.asarray([1.0, jnp.nan]))
        match = r"goal.*NaN"
    elif case == "goal_inf":
        p = dataclasses.replace(p, goal=jnp.asarray([jnp.inf, 0.0]))
        match = r"goal.*inf"
    elif case == "start_outside_limits":
        p = dataclasses.replace(p, start=jnp.asarray([-3.5, 0.0]))
        match = r"start.*outside the joint limits"
    elif case == "too_few_waypoints":
        num_waypoints = 2
        match = r"num_waypoints"
    elif case == "zero_obstacle_weight":
        planner = Chomp(obstacle_weight=0.0)
        match = r"obstacle_weight"
    elif case == "negative_stomp_obstacle_weight":
        planner = Stomp(obstacle_weight=-1.0)
        match = r"obstacle_weight"
    elif case == "jerk_only":
        planner = Chomp(derivative_weights=(0.0, 0.0, 1.0))
        match = r"derivative_weights"
    elif case == "nan_world":
        p = dataclasses.replace(p, world=spheres_world([[0.0, 0.0, 0.0]], [np.nan]))
        match = r"world.*NaN"
    else:
        raise AssertionError(case)
    return p, planner, num_waypoints, match


BAD_CASES = [
    "start_shape",
    "goal_nan",
    "goal_inf",
    "start_outside_limits",
    "too_few_waypoints",
    "zero_obstacle_weight",
    "negative_stomp_obstacle_weight",
    "jerk_only",
    "nan_world",
]


@pytest.mark.parametrize("case", BAD_CASES)
def test_validate_inputs_raises_clear_errors(case):
    p, planner, num_waypoints, match = _bad(case)
    with pytest.raises(ValueError, match=match):
        validate_inputs(p, planner, num_waypoints, S)
    # jit_solve runs the same check before tracing anything.
    with pytest.raises(ValueError, match=match):
        jit_solve(num_waypoints=num_waypoints, num_seeds=S)(p, planner, jax.random.PRNGKey(0))


def test_validate_inputs_accepts_good_input():
    validate_inputs(seed_point2d(), Chomp(), T, S)
    validate_inputs(seed_point2d(), Stomp(), T, S)
    validate_inputs(stack_problems(PROBLEMS), _grid([0.1, 0.2], [1.0, 2.0]), T, S)


# ---------------------------------------------------------------- non-success statuses


def test_overflow_during_chomp_ends_nonfinite():
    """Valid-looking hyperparameters whose first step overflows: inf/NaN appear inside the
    loop (every seed is the straight line, so none is valid before the first step)."""
    planner = Chomp(step_size=1e300, max_update=1e300, seed_noise=0.0)
    validate_inputs(straight_seed_problem(), planner, T, S)
    res = solve_jit(straight_seed_problem(), planner, jax.random.PRNGKey(0))
    assert not bool(res.success)
    assert status_name(res.status) == "nonfinite", status_name(res.status)
    # With the global stage (the default), the global path's own waypoints may come back,
    # never an optimized (non-finite) seed, and only if they pass the check.
    res = solve_default(straight_seed_problem(), planner, jax.random.PRNGKey(0))
    if bool(res.success):
        assert int(res.seed_index) == -1 and bool(res.global_seeded)
        assert_result_checks_out(res, straight_seed_problem())
    else:
        assert status_name(res.status) == "nonfinite", status_name(res.status)


def nan_before_free(problem, traj):
    """A collision indicator that turns NaN as soon as any waypoint strays 0.3 from the
    line y = 0: every collision-free path (it must pass |y| ≥ 0.5 near x = 0) is NaN first."""
    d = world_distance(problem.world, problem.robot.sphere_centers(traj), problem.robot.radii)
    hit = (d < 0).any(-1).astype(traj.dtype)
    return jnp.where(jnp.max(jnp.abs(traj[:, 1])) > 0.3, jnp.nan, hit)


def test_nan_cost_during_stomp_is_never_success():
    # The global stage (seeding="auto", the default) restarts the seeds along a free path,
    # where this cost is NaN: its waypoints are never returned as a success.
    auto = jax.jit(partial(solve, num_waypoints=T, num_seeds=S, cost_fn=nan_before_free))
    res = auto(straight_seed_problem(), Stomp(seed_noise=0.0), jax.random.PRNGKey(0))
    assert bool(res.global_seeded)
    assert not bool(res.success) and status_name(res.status) != "success"
    assert np.all(np.isfinite(np.asarray(res.trajectory)))
    stomp_nan = jax.jit(partial(solve, num_waypoints=T, num_seeds=S, cost_fn=nan_before_free,
                                seeding="local"))
    res = stomp_nan(straight_seed_problem(), Stomp(seed_noise=0.0), jax.random.PRNGKey(0))
    assert not bool(res.success)
    assert status_name(res.status) != "success"
    # What comes back is a finite trajectory, never a NaN update.
    assert np.all(np.isfinite(np.asarray(res.trajectory)))
    assert np.isfinite(float(res.cost))
    # (STOMP gives NaN rollouts zero probability, so the mean never reaches the NaN region
    # and the run ends "max_iterations"; test_optimizers.py checks that step directly.)


def test_nan_obstacle_bypassing_validation_is_never_success():
    p = dataclasses.replace(seed_point2d(), world=spheres_world([[0.0, 0.0, 0.0]], [np.nan]))
    with pytest.raises(ValueError):
        validate_inputs(p, Chomp(), T, S)
    res = solve_jit(p, Chomp(), jax.random.PRNGKey(0))
    assert not bool(res.success)
    assert status_name(res.status) != "success"


@pytest.mark.parametrize("planner", [Chomp(), Stomp()], ids=["chomp", "stomp"])
@pytest.mark.parametrize("which", ["start", "goal"])
def test_endpoint_inside_obstacle_is_infeasible(planner, which):
    p = seed_point2d()
    p = dataclasses.replace(p, **{which: jnp.asarray([0.2, 0.1])})  # inside the disc
    res = solve_default(p, planner, jax.random.PRNGKey(0))
    assert not bool(res.success)
    assert status_name(res.status) == "infeasible_endpoints"
    # The loop stops after its first check (the endpoints never move).
    assert int(res.iterations) <= 10 < planner.num_iterations
    assert not bool(res.global_seeded)
    assert "collision" in status_message(res.status)


def test_grad_of_solve_points_to_the_differentiable_solve():
    problem = seed_point2d()

    def f(w):
        return solve(problem, Chomp(obstacle_weight=w), jax.random.PRNGKey(0), num_waypoints=8,
                     num_seeds=1, seeding="local").trajectory.sum()

    with pytest.raises(TypeError, match="solve_differentiable"):
        jax.grad(f)(100.0)
    with pytest.raises(TypeError, match="solve_differentiable"):
        jax.jvp(f, (100.0,), (1.0,))
