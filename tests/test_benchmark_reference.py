"""The NumPy/SciPy reference of benchmarks/ computes the library's CHOMP and STOMP steps.

One step of ``benchmarks/reference.py`` equals ``Chomp.step`` / ``Stomp.step`` to 1e-8 in
float64 on the 2-D point problem (perturbed off the symmetric line, with and without active
joint limits and update cap), and STOMP gets the library's noise by drawing the same
standard normals with ``jax.random``. The Panda reference (MuJoCo C kinematics, NumPy
distances, hand-written gradient) is checked against the library's cost and gradient, and its
vectorised Jacobian against ``mj_jacGeom``.
"""

import os
import sys
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import SHARED_MBM

from chomp_jax import Chomp, PlanContext, Stomp
from chomp_jax.collision import SpheresBackend
from chomp_jax.costs import collision_state_costs
from chomp_jax.linalg.random import standard_normal
from chomp_jax.planners.metric import make_metric
from chomp_jax.problems.builtin import seed_point2d
from chomp_jax.problems.problem import Problem
from chomp_jax.robots.point import point_robot

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import reference as ref  # noqa: E402

T = 64
TOL = 1e-8

# Jitted once: eager dispatch of the banded factorization would dominate the test time.
metric_of = jax.jit(make_metric, static_argnums=0)


@partial(jax.jit, static_argnums=0)
def _lib_value_and_grad(num_waypoints, cfg, problem, q):
    metric = make_metric(num_waypoints, cfg.derivative_weights, problem.start, problem.goal)
    ctx = PlanContext(problem, metric, cfg.state_cost(problem, SpheresBackend()))
    return jax.value_and_grad(lambda x: cfg.objective(ctx, x))(q)


def _perturbed(problem, num_waypoints, seed=0, amp=0.35):
    """Interior waypoints off the symmetric line: a bump in y plus smooth noise."""
    s = np.linspace(0.0, 1.0, num_waypoints)[1:-1, None]
    line = (1 - s) * np.asarray(problem.start) + s * np.asarray(problem.goal)
    rng = np.random.default_rng(seed)
    bump = np.sin(np.pi * s) * np.array([0.0, amp])
    wiggle = 0.05 * np.sin(np.pi * s * rng.uniform(1, 4, size=(1, 2)) + rng.uniform(0, 6, (1, 2)))
    return line + bump + wiggle


def _tight(problem):
    """The same problem with limits the step pushes against (y ≤ 0.32, x ≥ −1.05)."""
    robot = point_robot(2, lower=np.array([-1.05, -3.0]), upper=np.array([3.0, 0.32]),
                        dtype=jnp.float64)
    return Problem(robot, problem.world, problem.start, problem.goal, "tight")


@partial(jax.jit, static_argnums=0)
def _lib_chomp(num_waypoints, cfg, problem, q0):
    metric = make_metric(num_waypoints, cfg.derivative_weights, problem.start, problem.goal)
    ctx = PlanContext(problem, metric, cfg.state_cost(problem, SpheresBackend()))
    new, cost = cfg.step(ctx, cfg.init(ctx, q0), None)
    return new.q, cost


@pytest.mark.parametrize("tight", [False, True])
@pytest.mark.parametrize("max_update", [0.1, 10.0])
def test_chomp_step_matches_library(tight, max_update):
    problem = seed_point2d(jnp.float64)
    if tight:
        problem = _tight(problem)
    cfg = Chomp(max_update=max_update, clearance=0.2, step_size=0.3)
    q0 = _perturbed(problem, T)
    q_lib, cost_lib = _lib_chomp(T, cfg, problem, jnp.asarray(q0))
    rp = ref.problem_from_jax(problem)
    metric = ref.smoothness_metric(T, cfg.derivative_weights, rp.start, rp.goal)
    q_ref, cost_ref = ref.chomp_step(cfg, rp, metric, q0)
    np.testing.assert_allclose(q_ref, np.asarray(q_lib), rtol=0, atol=TOL)
    np.testing.assert_allclose(cost_ref, float(cost_lib), rtol=TOL)
    assert np.max(np.abs(q_ref - q0)) > 1e-3  # the step really moved
    if tight:
        # The limit correction was active: the peak lands on the limit, less the margin
        # that keeps the spline through the waypoints inside it.
        assert 0.32 - 1e-3 < q_ref[:, 1].max() <= 0.32


def test_chomp_gradient_matches_autodiff():
    problem = seed_point2d(jnp.float64)
    cfg = Chomp(clearance=0.2)
    q0 = _perturbed(problem, T, seed=1)
    cost, grad = _lib_value_and_grad(T, cfg, problem, jnp.asarray(q0))
    rp = ref.problem_from_jax(problem)
    rm = ref.smoothness_metric(T, cfg.derivative_weights, rp.start, rp.goal)
    c_ref, g_ref = ref.chomp_cost_and_grad(cfg, rp, rm, q0)
    np.testing.assert_allclose(c_ref, float(cost), rtol=TOL)
    np.testing.assert_allclose(g_ref, np.asarray(grad), rtol=0, atol=TOL * np.abs(g_ref).max())


@partial(jax.jit, static_argnums=(0, 4))
def _lib_stomp(num_waypoints, cfg, problem, q0, num_steps, keys):
    metric = make_metric(num_waypoints, cfg.derivative_weights, problem.start, problem.goal)
    fn = lambda traj: collision_state_costs(  # noqa: E731
        problem, traj, cfg.obstacle_weight, cfg.clearance, cfg.joint_limit_weight)
    ctx = PlanContext(problem, metric, fn)
    state = cfg.init(ctx, q0)
    out = []
    for i in range(num_steps):
        state, _ = cfg.step(ctx, state, keys[i])
        out.append(state)
    return out


@pytest.mark.parametrize("tight", [False, True])
def test_stomp_steps_match_library(tight):
    problem = seed_point2d(jnp.float64)
    if tight:
        problem = _tight(problem)
    cfg = Stomp(clearance=0.2, noise_scale=0.3)
    q0 = _perturbed(problem, T, seed=2)
    keys = jax.random.split(jax.random.key(3), 2)
    lib_states = _lib_stomp(T, cfg, problem, jnp.asarray(q0), 2, keys)

    rp = ref.problem_from_jax(problem)
    metric = ref.smoothness_metric(T, cfg.derivative_weights, rp.start, rp.goal)
    state = ref.stomp_init(cfg, metric, q0)
    n, dof, num_new = T - 2, 2, cfg.num_rollouts - cfg.num_reuse
    for k, lib in zip(keys, lib_states, strict=True):
        # The library's sample_banded draws z ~ N(0, I) as one (n, K'·dof) block.
        z = np.asarray(standard_normal(k, (n, num_new * dof), jnp.float64)).reshape(
            n, num_new, dof)
        state, cost = ref.stomp_step(cfg, rp, metric, state, z=z)
        np.testing.assert_allclose(state.q, np.asarray(lib.q), rtol=0, atol=TOL)
        np.testing.assert_allclose(state.reuse_q, np.asarray(lib.reuse_q), rtol=0, atol=TOL)
        np.testing.assert_allclose(state.reuse_cost, np.asarray(lib.reuse_cost), rtol=TOL,
                                   atol=TOL)
        np.testing.assert_allclose(cost, float(lib.cost), rtol=TOL)
        np.testing.assert_allclose(state.scale, float(lib.scale), rtol=1e-14)
        assert np.max(np.abs(state.q - q0)) > 1e-4


def test_reference_noise_is_the_library_noise():
    from chomp_jax.linalg import sample_banded

    problem = seed_point2d(jnp.float64)
    metric = metric_of(T, (0.0, 1.0), problem.start, problem.goal)
    key = jax.random.key(7)
    eps = np.asarray(jax.jit(lambda c, k: sample_banded(c, k, (5,), num_cols=2))(metric.chol, key))
    z = np.asarray(standard_normal(key, (T - 2, 10), jnp.float64)).reshape(T - 2, 5, 2)
    rm = ref.smoothness_metric(T, (0.0, 1.0), np.asarray(problem.start), np.asarray(problem.goal))
    np.testing.assert_allclose(ref.sample_noise(rm, z), eps, rtol=0, atol=1e-10)


PANDA = os.path.join(SHARED_MBM, "panda")


@pytest.mark.skipif(not os.path.isdir(PANDA), reason="MotionBenchMaker data not found")
def test_panda_reference_matches_library():
    import mujoco

    from chomp_jax.problems.mbm import load_scene_folder
    from chomp_jax.robots.mujoco_robot import load_robot

    robot, host = load_robot(PANDA)
    problem = load_scene_folder(os.path.join(PANDA, "box"), robot, limit=1)[0]
    num_t = 12
    cfg = Chomp(clearance=0.1, obstacle_weight=1000.0)
    s = np.linspace(0, 1, num_t)[1:-1, None]
    start, goal = np.asarray(problem.start), np.asarray(problem.goal)
    rng = np.random.default_rng(0)
    q0 = (1 - s) * start + s * goal + 0.2 * np.sin(np.pi * s) * rng.normal(size=(1, 7))
    q0 = np.clip(q0, host.lower, host.upper)
    cost, grad = _lib_value_and_grad(num_t, cfg, problem, jnp.asarray(q0))

    rp = ref.problem_from_jax(problem)
    rm = ref.smoothness_metric(num_t, cfg.derivative_weights, rp.start, rp.goal)
    c_ref, g_ref = ref.chomp_cost_and_grad(cfg, rp, rm, q0)
    assert c_ref > 1.0  # some spheres are in collision or in the clearance band
    np.testing.assert_allclose(c_ref, float(cost), rtol=1e-9)
    np.testing.assert_allclose(g_ref, np.asarray(grad), rtol=0, atol=1e-8 * np.abs(g_ref).max())

    # The vectorised Jacobian is MuJoCo's mj_jacGeom.
    x_a, j_a = rp.robot.kinematics(q0[:3])
    x_m, j_m = ref.MujocoRobot(host, jacobian="mj_jac").kinematics(q0[:3])
    np.testing.assert_allclose(x_a, x_m, atol=1e-15)
    np.testing.assert_allclose(j_a, j_m, atol=1e-12)
    assert mujoco.mj_version() > 0

