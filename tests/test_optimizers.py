"""CHOMP's covariant step, the optax preconditioner, smooth joint-limit correction and STOMP
(noise covariance, gradient-free search with a boolean collision cost)."""

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from chomp_jax import Chomp, PlanContext, Stomp, covariant_preconditioner, make_seeds, solve
from chomp_jax.collision import SpheresBackend
from chomp_jax.geometry import world_distance
from chomp_jax.planners.metric import make_metric, smooth_limit_correction
from chomp_jax.problems.builtin import seed_point2d, spheres_world
from chomp_jax.problems.problem import Problem
from chomp_jax.robots.point import point_robot

# Jitted once: eager dispatch of the banded factorization would dominate the test time.
metric_of = jax.jit(make_metric, static_argnums=0)


def dense_k(num_waypoints, weights):
    """Reference K (n, n): interior block of Σ_d w_d dt^{1−2d} A_dᵀA_d with A_d from np.diff."""
    dt = 1.0 / (num_waypoints - 1)
    f = np.zeros((num_waypoints, num_waypoints))
    for d, w in enumerate(weights, start=1):
        a = np.diff(np.eye(num_waypoints), n=d, axis=0)
        f += w * dt ** (1 - 2 * d) * a.T @ a
    return f[1:-1, 1:-1]


def line(start, goal, num_waypoints):
    s = np.linspace(0.0, 1.0, num_waypoints)[:, None]
    return (1 - s) * np.asarray(start) + s * np.asarray(goal)


def free_problem(dim=3):
    """A point robot in an empty world (no obstacles, unlimited joints)."""
    return Problem(
        robot=point_robot(dim),
        world=spheres_world(np.zeros((0, 3)), np.zeros((0,))),
        start=jnp.asarray([-1.0, 0.5, 2.0][:dim]),
        goal=jnp.asarray([1.0, -0.3, 0.0][:dim]),
        name="free",
    )


# ---------------------------------------------------------------- CHOMP covariant step


@partial(jax.jit, static_argnums=(0, 4))
def _one_chomp_step(num_waypoints, cfg, problem, q0, variant):
    cfg = dataclasses.replace(cfg, variant=variant)
    metric = make_metric(num_waypoints, cfg.derivative_weights, problem.start, problem.goal)
    ctx = PlanContext(problem, metric, cfg.state_cost(problem, SpheresBackend()))
    state = cfg.init(ctx, q0)
    new, _ = cfg.step(ctx, state, None)
    return new.q


@pytest.mark.parametrize("variant", ["covariant", "optax"])
@pytest.mark.parametrize("weights", [(0.0, 1.0), (0.3, 1.0, 0.2)])
def test_one_covariant_step_lands_on_straight_line(variant, weights):
    """Smoothness only: q − K⁻¹(Kq + b) = −K⁻¹b, the straight line, from any start."""
    num_waypoints = 16
    problem = free_problem()
    cfg = Chomp(step_size=1.0, max_update=1e6, derivative_weights=weights)
    ref = line(problem.start, problem.goal, num_waypoints)[1:-1]
    rng = np.random.default_rng(0)
    for _ in range(2):
        q0 = jnp.asarray(rng.normal(scale=2.0, size=(num_waypoints - 2, 3)))
        q1 = _one_chomp_step(num_waypoints, cfg, problem, q0, variant)
        np.testing.assert_allclose(q1, ref, rtol=1e-8, atol=1e-8)


def test_max_update_scales_the_step_as_a_whole():
    num_waypoints = 16
    problem = free_problem()
    cfg = Chomp(step_size=1.0, max_update=0.05)
    ref = line(problem.start, problem.goal, num_waypoints)[1:-1]
    q0 = np.random.default_rng(1).normal(size=(num_waypoints - 2, 3))
    q1 = np.asarray(_one_chomp_step(num_waypoints, cfg, problem, jnp.asarray(q0), "covariant"))
    full_step = ref - q0
    np.testing.assert_allclose(np.abs(q1 - q0).max(), 0.05, rtol=1e-10)
    # Same direction as the full Newton step (not elementwise clipping).
    np.testing.assert_allclose(q1 - q0, full_step * 0.05 / np.abs(full_step).max(), atol=1e-10)


@pytest.mark.parametrize("weights", [(0.0, 1.0), (0.3, 1.0, 0.2)])
def test_covariant_preconditioner_matches_dense_solve(weights):
    num_waypoints = 14
    n = num_waypoints - 2
    metric = metric_of(num_waypoints, jnp.asarray(weights), jnp.zeros(2), jnp.ones(2))
    k = dense_k(num_waypoints, weights)
    rng = np.random.default_rng(2)
    grads = {"a": jnp.asarray(rng.normal(size=(n, 3))), "b": jnp.asarray(rng.normal(size=n))}
    tx = covariant_preconditioner(metric.chol)
    out, _ = jax.jit(tx.update)(grads, tx.init(grads))
    for name in grads:
        np.testing.assert_allclose(
            out[name], np.linalg.solve(k, np.asarray(grads[name])), rtol=1e-10, atol=1e-14
        )
    chained = optax.chain(covariant_preconditioner(metric.chol), optax.scale(-0.5))
    upd, _ = chained.update(grads, chained.init(grads))
    np.testing.assert_allclose(
        upd["a"], -0.5 * np.linalg.solve(k, np.asarray(grads["a"])), rtol=1e-10, atol=1e-14
    )


# ---------------------------------------------------------------- smooth joint limits


def test_smooth_limit_correction_is_inside_and_smooth():
    num_waypoints = 32
    metric = metric_of(num_waypoints, jnp.asarray([0.0, 1.0]), jnp.zeros(2), jnp.zeros(2))
    s = np.linspace(0, 1, num_waypoints)[1:-1]
    q = np.stack([1.5 * np.sin(np.pi * s), 0.8 * np.sin(2 * np.pi * s)], axis=1)
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    corrected = np.asarray(
        jax.jit(smooth_limit_correction)(
            jnp.asarray(q), metric.kinv, jnp.asarray(lo), jnp.asarray(hi)
        )
    )
    assert np.all(corrected >= lo) and np.all(corrected <= hi)
    assert corrected[:, 0].max() > 0.99  # it moves the peak onto the limit, not far below
    np.testing.assert_allclose(corrected[:, 1], q[:, 1], atol=1e-12)  # joint inside: untouched

    def second_diff(x):
        pad = np.zeros((1, x.shape[1]))
        return np.abs(np.diff(np.concatenate([pad, x, pad]), n=2, axis=0))

    clipped = np.clip(q, lo, hi)
    # Clipping leaves corners (second differences O(dt)); the K⁻¹ bump keeps them O(dt²).
    assert second_diff(corrected)[:, 0].max() < 0.2 * second_diff(clipped)[:, 0].max()
    assert second_diff(corrected)[:, 0].max() < 2 * second_diff(q)[:, 0].max()


# ---------------------------------------------------------------- STOMP noise


def test_stomp_noise_covariance_is_scaled_k_inverse():
    """With equal costs every rollout gets the same probability, so the update is M times
    the mean of the rollouts' noise: the noise is recovered exactly from the step."""
    num_waypoints, dof, num_samples, num_rollouts = 12, 2, 4000, 2
    n = num_waypoints - 2
    problem = free_problem(dof)
    cfg = Stomp(noise_scale=0.3, smoothness_weight=0.0, num_rollouts=num_rollouts, num_reuse=0)
    metric = metric_of(
        num_waypoints, jnp.asarray(cfg.derivative_weights), problem.start, problem.goal
    )
    q0 = jnp.asarray(line(problem.start, problem.goal, num_waypoints)[1:-1])

    def state_cost(traj):
        return jnp.zeros(traj.shape[:1], traj.dtype)

    @jax.jit
    def steps(keys):
        ctx = PlanContext(problem, metric, state_cost)
        state = cfg.init(ctx, q0)
        return jax.vmap(lambda k: cfg.step(ctx, state, k)[0])(keys)

    new = steps(jax.random.split(jax.random.PRNGKey(0), num_samples))
    np.testing.assert_allclose(new.scale, cfg.noise_scale * cfg.noise_decay, rtol=1e-12)
    k = dense_k(num_waypoints, cfg.derivative_weights)
    kinv = np.linalg.inv(k)
    # M = R⁻¹ with column t scaled by 1 / (n max_i R⁻¹_it)  =>  ε̄ = diag(n max) K Δq.
    col = n * kinv.max(axis=0)
    dq = np.asarray(new.q) - np.asarray(q0)  # (N, n, dof)
    eps = col[None, :, None] * np.einsum("ij,sjd->sid", k, dq)
    samples = eps.transpose(0, 2, 1).reshape(-1, n)  # joints are independent draws
    emp = samples.T @ samples / samples.shape[0]
    # Whitened by the Cholesky factor of K (K = LLᵀ, so Lᵀε ~ N(0, c I) iff Cov ε = c K⁻¹),
    # the samples are white. The lesson's K⁻¹·(white noise), with covariance ∝ K⁻², is not.
    chol = np.linalg.cholesky(k)
    white = samples @ chol  # rows are (Lᵀ ε)ᵀ
    w_emp = white.T @ white / white.shape[0]
    c = np.trace(w_emp) / n
    assert np.linalg.norm(w_emp - c * np.eye(n)) / (c * np.sqrt(n)) < 0.1
    k2 = kinv @ kinv
    w_wrong = chol.T @ k2 @ chol
    c_wrong = np.trace(w_wrong) / n
    assert np.linalg.norm(w_wrong - c_wrong * np.eye(n)) / (c_wrong * np.sqrt(n)) > 0.5
    # Scale: noise_scale is the largest marginal std of one rollout's noise, σ² K⁻¹ / max
    # diag K⁻¹; the mean of the rollouts (one of which may be the noiseless mean) has
    # between 1/K and 1/K² of that.
    unit = cfg.noise_scale**2 / kinv.diagonal().max()
    assert 0.9 * unit / num_rollouts**2 <= c <= 1.1 * unit / num_rollouts
    np.testing.assert_allclose(emp, c * kinv, rtol=0, atol=0.1 * c * kinv.max())
    # Joints are independent.
    cross = (eps[:, :, 0].T @ eps[:, :, 1]) / num_samples
    assert np.abs(cross).max() < 0.1 * c * kinv.max()


# ---------------------------------------------------------------- STOMP, no gradient


def collision_indicator(problem, traj):
    """Boolean collision cost per waypoint: no useful gradient exists."""
    d = world_distance(problem.world, problem.robot.sphere_centers(traj), problem.robot.radii)
    return (d < 0).any(-1).astype(traj.dtype)


BOOL_T, BOOL_SEEDS = 24, 4
# STOMP's own search from the local seeds: the global seeding stage (seeding="auto", the
# default; tests/test_global_seeding.py) would restart stuck seeds along a free path.
stomp_bool = jax.jit(
    partial(solve, num_waypoints=BOOL_T, num_seeds=BOOL_SEEDS, cost_fn=collision_indicator,
            seeding="local")
)


def np_min_distance_to_disc(traj, center=(0.0, 0.0), radius=0.5, per_segment=200):
    traj = np.asarray(traj)
    u = np.linspace(0.0, 1.0, per_segment)[:, None, None]
    pts = traj[:-1][None] + u * (traj[1:] - traj[:-1])[None]
    return float((np.linalg.norm(pts - np.asarray(center), axis=-1) - radius).min())


def test_gradient_is_unavailable_for_boolean_cost():
    problem = seed_point2d()
    traj = jnp.asarray(line(problem.start, problem.goal, BOOL_T))
    g = jax.grad(lambda t: jnp.sum(collision_indicator(problem, t)))(traj)
    np.testing.assert_array_equal(g, 0.0)  # nothing for a gradient method to follow


def test_stomp_with_boolean_cost_solves_seed_point2d():
    problem = seed_point2d()
    res = stomp_bool(problem, Stomp(), jax.random.PRNGKey(0))
    assert bool(res.success), res.status_names()
    assert np_min_distance_to_disc(res.trajectory) >= -1e-9


@jax.jit
def _seeds_of(problem, planner, key):
    """The seeds ``solve`` starts from (it splits its key the same way)."""
    k_seed, _ = jax.random.split(key)
    metric = make_metric(BOOL_T, planner.derivative_weights, problem.start, problem.goal)
    return make_seeds(problem, metric, k_seed, BOOL_SEEDS, BOOL_T, planner.seed_noise)


def test_stomp_with_boolean_cost_escapes_from_straight_line():
    """Every seed is the straight line through the disc centre (unlimited point, no seed
    noise): only STOMP's own exploration can leave it."""
    base = seed_point2d()
    robot = dataclasses.replace(
        base.robot,
        lower=jnp.full_like(base.robot.lower, -jnp.inf),
        upper=jnp.full_like(base.robot.upper, jnp.inf),
    )
    problem = dataclasses.replace(base, robot=robot)
    planner = Stomp(seed_noise=0.0)
    for k in range(3):
        key = jax.random.PRNGKey(k)
        seeds = _seeds_of(problem, planner, key)
        ref_line = line(problem.start, problem.goal, BOOL_T)
        np.testing.assert_allclose(seeds, np.broadcast_to(ref_line, seeds.shape), atol=1e-12)
        res = stomp_bool(problem, planner, key)
        assert bool(res.success), (k, res.status_names())
        assert int(res.iterations) >= 1
        assert np_min_distance_to_disc(res.trajectory) >= -1e-9
        np.testing.assert_array_equal(res.trajectory[0], problem.start)
        np.testing.assert_array_equal(res.trajectory[-1], problem.goal)


def weighted_collision_indicator(problem, traj):
    """The same boolean cost with a large weight (any positive weight is a valid choice)."""
    return 1e4 * collision_indicator(problem, traj)


def test_stomp_plateau_cost_does_not_end_stalled_in_collision():
    """Regression: a seed counts as converged when its cost changes by less than tol in one
    iteration; on a plateau (boolean) cost STOMP's mean cost barely changes while still in
    collision, and without restarts 7 of these 8 runs stopped "in_collision" after 2-4
    iterations. Stalled seeds must keep searching (solve restarts them)."""
    stomp_one = jax.jit(
        partial(solve, num_waypoints=BOOL_T, num_seeds=1, cost_fn=weighted_collision_indicator,
                seeding="local")
    )
    problem = seed_point2d()
    outcomes = []
    for key in jax.random.split(jax.random.PRNGKey(0), 16)[:8]:
        res = stomp_one(problem, Stomp(), key)
        outcomes.append((res.status_names().item(), int(res.iterations)))
    assert all(name == "success" for name, _ in outcomes), outcomes


def test_stomp_nan_rollout_cost_is_not_swallowed():
    """A NaN in some rollouts' costs must not turn every probability uniform (which would
    silently discard the finite rollouts' costs, as a `spread > 1e-12` guard on NaN did)."""
    num_waypoints = 24
    problem = seed_point2d()
    cfg = Stomp(smoothness_weight=0.0)  # state cost only
    metric = metric_of(
        num_waypoints, jnp.asarray(cfg.derivative_weights), problem.start, problem.goal
    )
    q0 = jnp.asarray(line(problem.start, problem.goal, num_waypoints)[1:-1])

    def prefers_up(traj):
        return -10.0 * traj[:, 1]

    def prefers_up_nan_low(traj):  # the same, but NaN for rollouts dipping below y = -0.35
        return jnp.where(jnp.min(traj[:, 1]) < -0.35, jnp.nan, -10.0 * traj[:, 1])

    def flat(traj):
        return jnp.zeros(traj.shape[:1], traj.dtype)

    @jax.jit
    def steps(key):
        out = {}
        for fn in (prefers_up, prefers_up_nan_low, flat):
            ctx = PlanContext(problem, metric, fn)
            out[fn.__name__] = cfg.step(ctx, cfg.init(ctx, q0), key)[0].q
        return out

    out = {k: np.asarray(v) for k, v in steps(jax.random.PRNGKey(1)).items()}
    # Sanity: a cost moves the mean away from the equal-weights update.
    assert np.abs(out["prefers_up"] - out["flat"]).max() > 0.05
    # With some rollouts NaN the step must either fail (non-finite, so solve reports it) or
    # still use the finite rollouts; it must not quietly become the equal-weights update.
    nan_step = out["prefers_up_nan_low"]
    assert not np.allclose(nan_step, out["prefers_up"], rtol=0, atol=1e-12)  # NaNs did occur
    assert (not np.all(np.isfinite(nan_step))) or np.abs(nan_step - out["flat"]).max() > 1e-6
