"""Polishing after the first valid trajectory (``solve(..., polish_blocks=k)``).

References: the natural cubic spline through the returned waypoints (SciPy) checked densely
against the 2-D point's disc in NumPy; the ``polish_blocks=0`` solve for the first valid
trajectory; the (polishing) objective recomputed for the criterion.
"""

import dataclasses
from functools import partial

import jax
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import chomp_jax as cj
from chomp_jax.problems.builtin import seed_point2d, spheres_world
from chomp_jax.solver.solve import plan_context
from chomp_jax.solver.validate import validate_options

OPTIONS = dict(num_waypoints=16, num_seeds=4, check_points=256, seeding="local")
POLISH = 6


def _spline(traj, n=4000):
    s = np.linspace(0.0, 1.0, len(traj))
    return CubicSpline(s, np.asarray(traj, np.float64), bc_type="natural")(
        np.linspace(0.0, 1.0, n))


def _point_clearance(traj):
    # The 2-D point against the disc of radius 0.5 at the origin (seed_point2d).
    return float(np.min(np.linalg.norm(_spline(traj), axis=1) - 0.5))


SOLVE = jax.jit(partial(cj.solve, **OPTIONS, polish_blocks=0))  # stops at the first valid
SOLVE_POLISHED = jax.jit(partial(cj.solve, **OPTIONS, polish_blocks=POLISH))
PLANNERS = {
    # Polishing gains: the first valid seed is far from converged.
    "gains": cj.Chomp(clearance=0.2, num_iterations=100),
    # A weak obstacle term: the polishing candidates drift into the disc and fail the check,
    # so the first valid trajectory stays the best.
    "drifts": cj.Chomp(clearance=0.05, obstacle_weight=10.0, num_iterations=100),
}


@pytest.mark.parametrize("name", list(PLANNERS))
def test_polish_valid_and_never_worse_than_first_valid(name):
    problem, planner, key = seed_point2d(), PLANNERS[name], jax.random.PRNGKey(0)
    first = SOLVE(problem, planner, key)
    got = SOLVE_POLISHED(problem, planner, key)
    assert bool(first.success) and bool(got.success)
    # The first valid trajectory is what the solve without polishing returns.
    np.testing.assert_allclose(np.asarray(got.first_valid_trajectory),
                               np.asarray(first.trajectory), atol=1e-9)
    # The criterion: the planner's objective with the clearance scaled for polishing.
    polish = dataclasses.replace(planner,
                                 clearance=planner.clearance * planner.polish_clearance_scale)
    ctx = plan_context(problem, polish, OPTIONS["num_waypoints"])
    np.testing.assert_allclose(float(got.first_valid_cost),
                               float(polish.objective(ctx, first.trajectory[1:-1])), rtol=1e-9)
    assert int(first.polished_blocks) == 0 and 1 <= int(got.polished_blocks) <= POLISH
    # The returned trajectory: valid by the independent check, ends exact, and its
    # objective (the stated criterion, recomputed) no higher than the first valid one's.
    traj = np.asarray(got.trajectory)
    assert _point_clearance(traj) >= 0.0
    np.testing.assert_array_equal(traj[0], np.asarray(problem.start))
    np.testing.assert_array_equal(traj[-1], np.asarray(problem.goal))
    objective = float(polish.objective(ctx, got.trajectory[1:-1]))
    np.testing.assert_allclose(float(got.cost), objective, rtol=1e-9)
    assert float(got.cost) <= float(got.first_valid_cost)
    if name == "gains":
        assert float(got.cost) < 0.5 * float(got.first_valid_cost)


def test_polish_stepper_equals_solve_and_skips_invalid_candidates():
    # The stepped loop shows polishing candidates that fail the check; the result is the
    # best valid trajectory all the same, and equals solve's.
    problem, planner, key = seed_point2d(), PLANNERS["drifts"], jax.random.PRNGKey(0)
    stepper = cj.solve_stepper(**OPTIONS, polish_blocks=POLISH)
    init, advance, running, finish = (jax.jit(f) for f in stepper[:4])
    state = init(problem, planner, key)
    invalid_after_first = 0
    while bool(running(problem, planner, key, state)):
        state = advance(problem, planner, key, state)
        invalid_after_first += int(state.first_block) >= 0 and not bool(state.check.valid)
    got = finish(problem, planner, key, state)
    want = SOLVE_POLISHED(problem, planner, key)
    for name in ("trajectory", "status", "cost", "seed_index", "first_valid_cost",
                 "polished_blocks", "iterations"):
        np.testing.assert_array_equal(np.asarray(getattr(got, name)),
                                      np.asarray(getattr(want, name)), err_msg=name)
    assert invalid_after_first >= 1
    assert bool(got.success) and _point_clearance(np.asarray(got.trajectory)) >= 0.0
    assert float(got.cost) <= float(got.first_valid_cost)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3"])
def test_polish_blocks_bad_values_raise(bad):
    with pytest.raises(ValueError, match="polish_blocks"):
        validate_options(polish_blocks=bad)
    with pytest.raises(ValueError, match="polish_blocks"):
        cj.solve(seed_point2d(), cj.Chomp(), jax.random.PRNGKey(0), polish_blocks=bad)


def test_polish_blocks_config_key(tmp_path):
    from chomp_jax.app.commands import solve_kwargs
    from chomp_jax.app.config import (
        ConfigError,
        config_from_dict,
        config_to_dict,
        dump_config,
        load_config,
        schema_doc,
    )
    from chomp_jax.solver.solve import POLISH_BLOCKS

    path = tmp_path / "c.yaml"
    path.write_text("problems: {kind: seed_point2d}\npolish_blocks: 3\n")
    cfg = load_config(str(path))
    assert cfg.polish_blocks == 3 and solve_kwargs(cfg)["polish_blocks"] == 3
    assert config_from_dict(config_to_dict(cfg), file=cfg.source) == cfg
    (tmp_path / "d.yaml").write_text(dump_config(cfg))
    assert load_config(str(tmp_path / "d.yaml")).polish_blocks == 3
    path.write_text("problems: {kind: seed_point2d}\n")
    assert load_config(str(path)).polish_blocks == POLISH_BLOCKS
    # One default everywhere: the library's solve, its stepper and a run's config (>= 1: a
    # default solve polishes its first valid trajectory).
    import inspect

    from chomp_jax.solver.solve import build_loop
    assert POLISH_BLOCKS >= 1
    for fn in (cj.solve, build_loop):
        assert inspect.signature(fn).parameters["polish_blocks"].default == POLISH_BLOCKS
    assert "| `polish_blocks` | int |" in schema_doc()
    for bad in ("polish_blocks: -1\n", "polish_blocks: 1.5\n",
                "solve_options: {polish_blocks: 2}\n"):
        path.write_text("problems: {kind: seed_point2d}\n" + bad)
        with pytest.raises(ConfigError, match="polish_blocks"):
            load_config(str(path))


def test_a_failed_solve_reports_what_it_returns():
    # Too few iterations to leave the disc: the result is the last checked candidate, and its
    # cost and distance describe that trajectory (the polishing objective, recomputed, and the
    # smallest clearance of its waypoints in NumPy: a candidate in collision at a waypoint is
    # reported at its waypoints).
    # A disc of radius 0.9 between endpoints 1 apart from its centre.
    problem = dataclasses.replace(seed_point2d(), world=spheres_world([[0.0, 0.0, 0.0]], [0.9]))
    planner, key = cj.Chomp(obstacle_weight=1.0, num_iterations=10), jax.random.PRNGKey(0)
    got = SOLVE_POLISHED(problem, planner, key)
    assert not bool(got.success)
    assert cj.status_name(got.status) == "max_iterations"
    polish = dataclasses.replace(planner,
                                 clearance=planner.clearance * planner.polish_clearance_scale)
    ctx = plan_context(problem, polish, OPTIONS["num_waypoints"])
    np.testing.assert_allclose(float(got.cost),
                               float(polish.objective(ctx, got.trajectory[1:-1])), rtol=1e-9)
    at_waypoints = np.linalg.norm(np.asarray(got.trajectory, np.float64), axis=1) - 0.9
    assert at_waypoints.min() < 0.0
    np.testing.assert_allclose(float(got.min_distance), at_waypoints.min(), atol=1e-6)
