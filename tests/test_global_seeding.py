"""The global seeding stage (batched RRT-Connect) and ``solve(..., seeding=...)``.

References: exact segment-to-disc distances in NumPy (independent of the library's check);
a piecewise-linear path's corners found in NumPy; per-problem calls for the vmapped stage.
"""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import chomp_jax as cj
from chomp_jax.problems.builtin import spheres_world
from chomp_jax.robots.point import point_robot
from chomp_jax.solver.rrt import resample_path, rrt_connect
from chomp_jax.solver.solve import schedule_blocks

RES = 0.005


def ring_problem(opening_deg=30.0, dtype=jnp.float64):
    """A 2-D point must enter a ring of discs (a cage) through the one opening facing away
    from the start: the straight line and the local seeds all end against the ring."""
    angles = np.deg2rad(np.arange(-180.0, 180.0, 7.5))
    if opening_deg:
        angles = angles[np.abs(angles) > np.deg2rad(opening_deg)]
    centers = np.stack([0.6 * np.cos(angles), 0.6 * np.sin(angles), 0 * angles], axis=1)
    return cj.Problem(point_robot(2, lower=-3.0, upper=3.0, dtype=dtype),
                      spheres_world(centers, np.full(len(angles), 0.06), dtype),
                      jnp.asarray([-2.0, 0.0], dtype), jnp.asarray([0.0, 0.0], dtype), "ring")


def np_path_clearance(path, problem):
    """Exact smallest distance from a 2-D polyline to the discs (NumPy)."""
    path = np.asarray(path, float)
    c = np.asarray(problem.world.spheres.center, float)[:, :2]
    r = np.asarray(problem.world.spheres.radius, float)
    a, b = path[:-1, None, :], path[1:, None, :]
    ab = b - a
    t = np.sum((c[None] - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
    closest = a + np.clip(t, 0.0, 1.0)[..., None] * ab
    return float((np.linalg.norm(closest - c[None], axis=-1) - r[None]).min())


rrt = jax.jit(partial(rrt_connect, resolution=RES))


def test_rrt_finds_a_free_path_into_the_ring():
    problem = ring_problem()
    out = rrt(problem, jax.random.key(0))
    assert bool(out.found)
    path = np.asarray(out.path)
    np.testing.assert_array_equal(path[0], np.asarray(problem.start))
    np.testing.assert_array_equal(path[-1], np.asarray(problem.goal))
    assert np_path_clearance(path, problem) >= 0.0
    # It went through the opening (x > 0 side), not through the ring.
    assert path[:, 0].max() > 0.5


def test_rrt_reports_no_path_when_there_is_none():
    closed = ring_problem(opening_deg=None)  # discs 7.5° apart overlap: no way in
    out = rrt(closed, jax.random.key(0))
    assert not bool(out.found)


def test_rrt_vmaps_over_problems():
    problems = cj.stack_problems([ring_problem(30.0), ring_problem(45.0)])
    keys = jax.random.split(jax.random.key(3), 2)
    batched = jax.vmap(rrt, in_axes=(cj.problem_axes(problems), 0))(problems, keys)
    for i, deg in enumerate((30.0, 45.0)):
        one = rrt(ring_problem(deg), keys[i])
        assert bool(batched.found[i]) == bool(one.found)
        np.testing.assert_allclose(batched.path[i], one.path, rtol=0, atol=1e-12)


def np_corners(path):
    """Indices of the points of a polyline where its direction changes (NumPy)."""
    pts = [path[0]]
    for p in path[1:]:
        if np.linalg.norm(p - pts[-1]) > 1e-9:
            pts.append(p)
    pts = np.asarray(pts)
    out = []
    for i in range(1, len(pts) - 1):
        u, v = pts[i] - pts[i - 1], pts[i + 1] - pts[i]
        if abs(u[0] * v[1] - u[1] * v[0]) > 1e-9 * np.linalg.norm(u) * np.linalg.norm(v):
            out.append(pts[i])
    return np.asarray(out)


@pytest.mark.parametrize("num_waypoints", [8, 32])
def test_resample_path_keeps_the_corners(num_waypoints):
    path = np.array([[0, 0], [1, 0], [1, 0], [1, 1], [1, 1], [1, 1], [3, 1], [3, 2], [3, 2]],
                    float)
    out = np.asarray(jax.jit(resample_path, static_argnums=1)(jnp.asarray(path), num_waypoints))
    assert out.shape == (num_waypoints, 2)
    np.testing.assert_array_equal(out[0], path[0])
    np.testing.assert_array_equal(out[-1], path[-1])
    for c in np_corners(path):
        assert np.min(np.linalg.norm(out - c, axis=1)) < 1e-12, c
    # Every corner is a waypoint, so the waypoints' polyline is the path: same length.
    seg_len = np.linalg.norm(np.diff(out, axis=0), axis=1)
    total = np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))
    np.testing.assert_allclose(seg_len.sum(), total, rtol=1e-12)


def test_solve_with_global_seeds_enters_the_ring():
    problem = ring_problem()
    # Each seeding mode with one planner (each pair is its own compile; the seeds do not
    # depend on the planner): "auto" (the default) with CHOMP, "graph" with STOMP, which
    # takes the same seeds.
    opts = dict(num_waypoints=32, num_seeds=4)
    for seeding, planner in (("auto", cj.Chomp()), ("graph", cj.Stomp())):
        res = cj.jit_solve(seeding=seeding, **opts)(problem, planner, jax.random.key(1))
        assert cj.status_name(res.status) == "success", (seeding, res.status_names())
        assert bool(res.global_seeded), seeding
        assert np_path_clearance(res.trajectory, problem) >= 0.0


def test_local_seeding_never_runs_the_global_stage():
    res = cj.jit_solve(num_waypoints=32, num_seeds=4, seeding="local")(
        ring_problem(), cj.Chomp(), jax.random.key(1))
    assert not bool(res.global_seeded)
    assert int(res.seed_index) >= 0
    if bool(res.success):
        assert np_path_clearance(res.trajectory, ring_problem()) >= 0.0


def test_bad_seeding_is_refused():
    with pytest.raises(ValueError, match="seeding must be one of"):
        cj.solve(ring_problem(), cj.Chomp(), jax.random.key(0), num_waypoints=8,
                 seeding="prm")


def test_the_global_stage_waits_the_same_iterations_at_any_block_length():
    # The schedule is set in iterations and rounded up to whole blocks.
    assert tuple(schedule_blocks(10)) == (3, 5, 3, 5)
    assert tuple(schedule_blocks(5)) == (6, 10, 6, 10)
    assert schedule_blocks(7).first == 5  # 35 iterations: the first block end after 30
    assert tuple(schedule_blocks(100)) == (1, 1, 1, 1)
    # In the ring every local seed is still against the discs after 30 iterations: with
    # blocks of 5 the first global search runs at the end of block 6, not earlier.
    stepper = cj.solve_stepper(num_waypoints=32, num_seeds=4, check_every=5)
    init, advance = jax.jit(stepper.init), jax.jit(stepper.advance)
    problem, planner, key = ring_problem(), cj.Chomp(), jax.random.key(1)
    state = init(problem, planner, key)
    searches = []
    for _ in range(6):
        state = advance(problem, planner, key, state)
        searches.append(int(state.attempts))
    assert searches == [0, 0, 0, 0, 0, 1]
    assert int(state.block) == 6
