"""User cost terms (chomp_jax.CostTerm): objective, gradient, fine check, sweeps, errors.

References are independent of the library's term code: NumPy evaluations of the terms,
central finite differences of the objective, and SciPy's natural cubic spline densely
sampled for what the fine check must catch between waypoints.
"""

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import CompileCounter
from scipy.interpolate import CubicSpline

import chomp_jax as cj
from chomp_jax.problems.builtin import seed_point2d, spheres_world
from chomp_jax.trajectory import with_endpoints

T = 12
CENTER = np.array([0.0, -0.2])
RADIUS = 0.5
"""A disc-shaped forbidden region that the straight line from (−1, 0) to (1, 0) crosses."""


def open_problem():
    """A 2-D point from (−1, 0) to (1, 0), its only obstacle far away: the line is valid."""
    return cj.Problem(cj.point_robot(2, lower=-3.0, upper=3.0),
                      spheres_world([[10.0, 10.0, 0.0]], [0.1]),
                      jnp.array([-1.0, 0.0]), jnp.array([1.0, 0.0]), name="open")


def outside_disc(problem, q):
    """g(q) = ‖q − c‖ − r ≥ 0 outside the region."""
    return jnp.linalg.norm(q - CENTER, axis=-1) - RADIUS


def outside_disc_np(q):
    return np.linalg.norm(np.asarray(q) - CENTER, axis=-1) - RADIUS


def bump(problem, q, params):
    """A Gaussian bump at params[:2] of width params[2] (stay away from a point)."""
    return jnp.exp(-jnp.sum((q - params[:2]) ** 2, axis=-1) / params[2])


def bump_np(q, params):
    return np.exp(-np.sum((np.asarray(q) - params[:2]) ** 2, axis=-1) / params[2])


def path_length_sq(problem, traj):
    """A trajectory term: Σ‖Δq‖² over segments."""
    return jnp.sum(jnp.diff(traj, axis=0) ** 2)


def potential_np(g, eps):
    g = np.asarray(g, float)
    return np.where(g < 0, -g + eps / 2, np.where(g < eps, (g - eps) ** 2 / (2 * eps), 0.0))


def dense_spline(traj, n=20001):
    """The natural cubic spline through the waypoints on uniform knots, densely (SciPy)."""
    traj = np.asarray(traj)
    s = np.linspace(0.0, 1.0, traj.shape[0])
    return CubicSpline(s, traj, bc_type="natural")(np.linspace(0.0, 1.0, n))


OPTIONS = dict(num_waypoints=T, num_seeds=2, seeding="local", check_points=256)


def make_solve():
    return cj.jit_solve(**OPTIONS)


def test_objective_and_chomp_gradient_with_terms_match_numpy_and_finite_differences():
    problem = seed_point2d(jnp.float64)
    planner = cj.Chomp()
    params = jnp.array([0.1, 0.6, 0.05])
    terms = (cj.CostTerm(bump, weight=30.0, name="away", params=params),
             cj.CostTerm(outside_disc, weight=50.0, kind="constraint", margin=0.05),
             cj.CostTerm(path_length_sq, weight=2.0, scope="trajectory"))
    ctx = cj.plan_context(problem, planner, T, terms=terms)
    base = cj.plan_context(problem, planner, T)
    rng = np.random.default_rng(0)
    line = np.linspace(problem.start, problem.goal, T)[1:-1]
    q = jnp.asarray(line + rng.normal(0.0, 0.3, line.shape))

    # The terms' part of the objective against NumPy (dt = 1/(T − 1) Riemann sums).
    traj = np.asarray(with_endpoints(q, problem.start, problem.goal))
    dt = 1.0 / (T - 1)
    want = (30.0 * np.sum(bump_np(traj, np.asarray(params))) * dt
            + 50.0 * np.sum(potential_np(outside_disc_np(traj), 0.05)) * dt
            + 2.0 * np.sum(np.diff(traj, axis=0) ** 2))
    got = planner.objective(ctx, q) - planner.objective(base, q)
    np.testing.assert_allclose(got, want, rtol=1e-10)  # a difference of two objectives
    assert np.min(outside_disc_np(traj)) < 0 < np.max(outside_disc_np(traj))  # both branches

    # What CHOMP differentiates (Chomp.step: value_and_grad of the objective) against
    # central finite differences of the objective.
    fn = jax.jit(lambda x: planner.objective(ctx, x))
    grad = np.asarray(jax.jit(jax.grad(lambda x: planner.objective(ctx, x)))(q))
    h = 1e-6
    fd = np.zeros_like(grad)
    for idx in np.ndindex(*q.shape):
        e = jnp.zeros_like(q).at[idx].set(h)
        fd[idx] = (fn(q + e) - fn(q - e)) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6)
    # And the terms change the step: the gradient differs from the built-in one.
    grad0 = np.asarray(jax.jit(jax.grad(lambda x: planner.objective(base, x)))(q))
    assert np.max(np.abs(grad - grad0)) > 1.0


def test_a_constraint_pushes_the_path_out_of_a_region_it_otherwise_crosses():
    problem = open_problem()
    solve = make_solve()
    term = cj.CostTerm(outside_disc, weight=100.0, kind="constraint", name="disc")
    free = solve(problem, cj.Chomp(num_iterations=40), jax.random.key(0))
    assert bool(free.success)
    assert np.min(outside_disc_np(dense_spline(free.trajectory))) < -0.2  # crosses it

    out = solve(problem, cj.Chomp(num_iterations=40), jax.random.key(0), (term,))
    assert bool(out.success), cj.status_name(out.status)
    dense = outside_disc_np(dense_spline(out.trajectory))
    assert dense.min() >= -1e-9
    assert float(out.constraint_min[0]) >= 0.0
    np.testing.assert_allclose(out.constraint_min[0], dense.min(), atol=2e-3)
    # Result.term_values: the unweighted penalty at the returned waypoints (NumPy), and the
    # reported cost is the built-in objective plus weight · value.
    dt = 1.0 / (T - 1)
    g = outside_disc_np(out.trajectory)
    np.testing.assert_allclose(out.term_values[0], np.sum(potential_np(g, 0.01)) * dt,
                               rtol=1e-9, atol=1e-12)
    base = cj.plan_context(problem, cj.Chomp(), T)
    builtin = cj.Chomp().objective(base, out.trajectory[1:-1])
    np.testing.assert_allclose(out.cost, builtin + 100.0 * out.term_values[0], rtol=1e-9)


@pytest.mark.parametrize("curve", ["linear", "spline"])
def test_fine_check_rejects_a_constraint_violated_between_waypoints(curve):
    problem = open_problem()
    traj = jnp.asarray(np.linspace([-1.0, 0.0], [1.0, 0.0], 5))  # waypoints at x = ±0.5, 0

    def outside_small(problem, q):  # a small region between the waypoints x = 0 and 0.5
        return jnp.linalg.norm(q - jnp.array([0.25, 0.0]), axis=-1) - 0.05

    term = cj.CostTerm(outside_small, kind="constraint")
    at_waypoints = np.linalg.norm(np.asarray(traj) - [0.25, 0.0], axis=-1) - 0.05
    assert at_waypoints.min() > 0.1  # the waypoints alone satisfy it
    chk = cj.fine_check(problem, traj, 0.005, 256, curve=curve, terms=(term,))
    assert not bool(chk.constraints_ok) and not bool(chk.valid)
    assert bool(chk.collision_free) and bool(chk.fine_enough)
    np.testing.assert_allclose(chk.constraint_min[0], -0.05, atol=0.005)
    # Cost terms are not checked (NaN), and without the constraint the path is valid.
    cost = cj.CostTerm(outside_small)
    chk = cj.fine_check(problem, traj, 0.005, 256, curve=curve, terms=(cost,))
    assert bool(chk.valid) and np.isnan(chk.constraint_min[0])

    # A trajectory constraint is checked on the waypoints: max |y| ≤ 0.3.
    band = cj.CostTerm(lambda p, t: 0.3 - jnp.max(jnp.abs(t[:, 1])), kind="constraint",
                       scope="trajectory")
    chk = cj.fine_check(problem, traj.at[2, 1].set(0.4), 0.005, 256, curve=curve,
                        terms=(band,))
    assert not bool(chk.valid)
    np.testing.assert_allclose(chk.constraint_min[0], -0.1, atol=1e-12)


def test_an_unsatisfiable_constraint_ends_constraint_violated():
    problem = open_problem()
    above = cj.CostTerm(lambda p, q: q[:, 1] - 0.5, weight=10.0, kind="constraint",
                        name="y above 0.5")  # start and goal violate it: it cannot pass
    out = make_solve()(problem, cj.Chomp(num_iterations=20), jax.random.key(0), above)
    assert not bool(out.success)
    assert int(out.status) == cj.Status.CONSTRAINT_VIOLATED
    assert cj.status_name(out.status) == "constraint_violated"
    assert float(out.constraint_min[0]) <= -0.5 + 1e-9


def test_stomp_takes_a_non_differentiable_term():
    problem = open_problem()

    def inside(problem, q):  # boolean: no gradient anywhere
        return jnp.linalg.norm(q - CENTER, axis=-1) < RADIUS + 0.02

    term = cj.CostTerm(inside, weight=100.0, name="inside (bool)")
    out = make_solve()(problem, cj.Stomp(num_iterations=60), jax.random.key(3), [term])
    assert bool(out.success)
    assert np.min(outside_disc_np(dense_spline(out.trajectory))) >= 0.0
    assert float(out.term_values[0]) == 0.0
    with pytest.raises(ValueError, match="Chomp differentiates its terms"):
        make_solve()(problem, cj.Chomp(), jax.random.key(3), [term])


def test_vmap_over_a_term_weight_equals_separate_solves():
    problem = open_problem()
    term = cj.CostTerm(bump, weight=1.0, name="away", params=jnp.array([0.0, 0.05, 0.1]))
    weights = [0.0, 3.0, 30.0]
    solve = make_solve()
    key = jax.random.key(1)
    sweep = dataclasses.replace(term, weight=jnp.asarray(weights))
    batched = jax.jit(jax.vmap(partial(cj.solve, **OPTIONS),
                               in_axes=(None, None, None, (term.axes(weight=0),))))
    with CompileCounter() as counter:
        out = batched(problem, cj.Chomp(num_iterations=40), key, (sweep,))
        jax.block_until_ready(out)
    assert counter.count == 1
    for i, w in enumerate(weights):
        one = solve(problem, cj.Chomp(num_iterations=40), key,
                    (dataclasses.replace(term, weight=w),))
        np.testing.assert_allclose(out.trajectory[i], one.trajectory, rtol=0, atol=1e-10)
        np.testing.assert_allclose(out.term_values[i], one.term_values, rtol=1e-10)
    values = np.asarray(out.term_values[:, 0])
    assert values[0] > values[1] > values[2]  # a larger weight keeps the path further away
    # The bump's parameters are traced too: moving the point needs no recompile.
    with CompileCounter() as counter:
        solve(problem, cj.Chomp(num_iterations=40), key,
              (dataclasses.replace(term, params=jnp.array([0.1, 0.0, 0.1])),))
    assert counter.count == 0


def _wrong_shape(problem, q):
    return jnp.zeros(q.shape)


def _raises(problem, q):
    raise KeyError("no link 'hand'")


@pytest.mark.parametrize("terms,fragment", [
    (lambda: cj.CostTerm(_wrong_shape),
     "terms[0] <_wrong_shape>: fn(problem, q) with q of shape (8, 2) must return shape (8,)"),
    (lambda: cj.CostTerm(lambda p, t: t[:, 0], scope="trajectory", name="length"),
     "terms[0] 'length': fn(problem, traj) with traj of shape (8, 2) must return a scalar"),
    (lambda: cj.CostTerm(lambda p, q: q[:, 0], weight=-1.0, name="w"),
     "terms[0] 'w': weight must be finite and >= 0"),
    (lambda: cj.CostTerm(lambda p, q: q[:, 0], kind="constraint", margin=0.0, name="m"),
     "terms[0] 'm': margin must be positive and finite"),
    (lambda: cj.CostTerm(lambda p, q: q[:, 0] > 0, name="b"),
     "terms[0] 'b': fn returns bool, but Chomp differentiates its terms"),
    (lambda: cj.CostTerm(_raises), "terms[0] <_raises>: fn failed on a trajectory of shape"),
    (lambda: (cj.CostTerm(lambda p, q: q[:, 0]), lambda p, q: q),
     "terms[1] must be a chomp_jax.CostTerm, got function"),
    (lambda: "costs", "terms must be a CostTerm or a sequence of CostTerm, got str"),
])
def test_bad_terms_raise_one_line_errors_before_tracing(terms, fragment):
    problem = open_problem()
    solve = cj.jit_solve(num_waypoints=8, num_seeds=1)
    with CompileCounter() as counter, pytest.raises(ValueError) as info:
        solve(problem, cj.Chomp(), jax.random.key(0), terms())
    assert fragment in str(info.value)
    assert len(str(info.value).splitlines()) == 1
    assert counter.count == 0


def test_bad_term_fields_raise_at_construction_and_plain_jit_still_checks_shapes():
    with pytest.raises(ValueError, match="fn must be callable, got int"):
        cj.CostTerm(3)
    with pytest.raises(ValueError, match="kind must be one of"):
        cj.CostTerm(outside_disc, kind="soft")
    with pytest.raises(ValueError, match="scope must be one of"):
        cj.CostTerm(outside_disc, scope="waypoint")
    # jax.jit(partial(solve, ...)) skips validate_inputs; the shape check runs at trace time.
    solve = jax.jit(partial(cj.solve, num_waypoints=8, num_seeds=1))
    with CompileCounter() as counter, pytest.raises(ValueError, match="must return shape"):
        solve(open_problem(), cj.Chomp(), jax.random.key(0), cj.CostTerm(_wrong_shape))
    assert counter.count == 0


def test_link_frames_of_point_and_planar_robots_match_numpy():
    arm = cj.planar_arm((1.0, 0.8, 0.6), spheres_per_link=2, base=(0.1, -0.2))
    assert cj.link_names(arm) == ("link1", "link2", "link3", "tip")
    q = np.random.default_rng(0).uniform(-2.0, 2.0, (4, 3))
    lengths = np.array([1.0, 0.8, 0.6])
    for k in range(4):
        a = np.cumsum(q[k])
        joints = np.vstack([[0.1, -0.2], [0.1, -0.2] + np.cumsum(
            lengths[:, None] * np.stack([np.cos(a), np.sin(a)], -1), axis=0)])
        for i, link in enumerate(("link1", "link2", "link3", "tip")):
            x, r = cj.link_pose(arm, link, jnp.asarray(q[k]))
            np.testing.assert_allclose(x, [*joints[i], 0.0], atol=1e-12)
            ang = a[min(i, 2)]
            np.testing.assert_allclose(r, [[np.cos(ang), -np.sin(ang), 0],
                                           [np.sin(ang), np.cos(ang), 0], [0, 0, 1]],
                                       atol=1e-12)
    # A point on a link (offset in the link frame) is a sphere centre; batches broadcast.
    x, _ = cj.link_pose(arm, "link2", jnp.asarray(q), offset=(0.4, 0.0, 0.0))
    np.testing.assert_allclose(x, arm.sphere_centers(jnp.asarray(q))[:, 2], atol=1e-12)
    pos, rot = cj.link_poses(arm, jnp.asarray(q))
    assert pos.shape == (4, 5, 3) and rot.shape == (4, 5, 3, 3)
    point = cj.point_robot(2)
    x, r = cj.link_pose(point, "point", jnp.array([[0.3, -0.4]]))
    np.testing.assert_allclose(x, [[0.3, -0.4, 0.0]])
    np.testing.assert_allclose(r, np.eye(3)[None])
    with pytest.raises(KeyError, match="links: \\['point'\\]"):
        cj.link_pose(point, "hand", jnp.zeros(2))
