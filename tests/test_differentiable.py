"""``solve_differentiable``: gradients of a scalar of the planned trajectory against central
finite differences of re-solves (float64, both modes, three robot families), the
``meaningful`` flag where it must be False, and the autodiff guard ``no_autodiff``.

The reference is independent of autodiff: each finite difference re-plans the problem at
θ ± h·v from the same initial trajectory. Every case asserts that its derivative is well
away from zero, so that a wrong (e.g. zero) gradient fails.
"""

import dataclasses
import os
from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import SHARED_MBM

from chomp_jax import (
    Chomp,
    Problem,
    no_autodiff,
    planar_arm,
    point_robot,
    solve_differentiable,
)
from chomp_jax.geometry.build import make_world
from chomp_jax.problems.builtin import spheres_world
from chomp_jax.solver.differentiable import NOT_DIFFERENTIABLE
from chomp_jax.trajectory import straight_line

PANDA = os.path.join(SHARED_MBM, "panda")
F64 = jnp.float64
# These programs hold second (implicit) and third (unrolled Newton) derivatives of the
# costs; XLA's backend optimizations would cost more compile time than they save in runs.
FAST_COMPILE = {"xla_backend_optimization_level": 0}
REL_TOL = 1e-4
H = 1e-6  # relative finite-difference step: well below the distance to a cost switch


@dataclasses.dataclass(frozen=True)
class Case:
    """A problem family: θ0 (the differentiated parameters) and how θ builds the inputs."""

    problem: Problem
    planner: Chomp
    init: jax.Array
    theta0: dict
    obstacle: str  # "spheres" or "boxes": the world group θ["center"], θ["size"] move
    options: dict

    def build(self, theta):
        group = getattr(self.problem.world, self.obstacle)
        size = "radius" if self.obstacle == "spheres" else "half"
        group = dataclasses.replace(group, center=theta["center"], **{size: theta["size"]})
        problem = dataclasses.replace(
            self.problem, world=dataclasses.replace(self.problem.world, **{self.obstacle: group}),
            start=theta["start"], goal=theta["goal"])
        planner = dataclasses.replace(self.planner, obstacle_weight=theta["obstacle_weight"],
                                      smoothness_weight=theta["smoothness_weight"])
        return problem, planner


def _theta(problem, obstacle, size, planner):
    group = getattr(problem.world, obstacle)
    return dict(center=jnp.asarray(group.center, F64), size=jnp.asarray(size, F64),
                start=jnp.asarray(problem.start, F64), goal=jnp.asarray(problem.goal, F64),
                obstacle_weight=jnp.asarray(planner.obstacle_weight, F64),
                smoothness_weight=jnp.asarray(planner.smoothness_weight, F64))


@cache
def point_case():
    """A ball of radius 0.1 in the plane passing a disc off-centre (inside its clearance)."""
    problem = Problem(point_robot(2, radius=0.1), spheres_world([[0.0, -0.1, 0.0]], [0.5]),
                      jnp.asarray([-1.5, 0.2], F64), jnp.asarray([1.5, 0.3], F64), "point")
    planner = Chomp(obstacle_weight=20.0, clearance=0.3)
    return Case(problem, planner, straight_line(problem.start, problem.goal, 12),
                _theta(problem, "spheres", problem.world.spheres.radius, planner), "spheres",
                dict(num_iterations=40, num_newton=8, check_points=256))


@cache
def arm_case():
    """A 3-link planar arm whose tip sweeps past a disc (self-collision pairs included)."""
    robot = planar_arm((1.0, 1.0, 1.0), radius=0.05, spheres_per_link=4)
    problem = Problem(robot, spheres_world([[2.4, 2.4, 0.0]], [0.3]),
                      jnp.asarray([0.2, 0.4, 0.3], F64), jnp.asarray([1.3, -0.2, -0.3], F64),
                      "arm")
    planner = Chomp(obstacle_weight=50.0, clearance=0.2)
    return Case(problem, planner, straight_line(problem.start, problem.goal, 10),
                _theta(problem, "spheres", problem.world.spheres.radius, planner), "spheres",
                dict(num_iterations=40, num_newton=8, check_points=256))


@cache
def panda_case():
    """The MotionBenchMaker Panda (all its self pairs) moving its hand over one box.

    Its self-collision cost is taken in the dense Gram form (``self_blocks=()``: the same
    pairs, caps and values as the block form), which compiles faster under the second
    derivatives of the implicit rule.
    """
    if not os.path.isdir(PANDA):
        pytest.skip("MotionBenchMaker data missing")
    from chomp_jax.robots.mujoco_robot import load_robot

    robot, _ = load_robot(PANDA)
    robot = dataclasses.replace(robot, self_blocks=())
    world = make_world(boxes=[dict(center=[0.3, 0.3, 0.38], half=[0.08, 0.08, 0.08])],
                       dtype=F64)
    problem = Problem(robot, world, jnp.asarray([0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8], F64),
                      jnp.asarray([1.2, -0.3, 0.2, -1.8, 0.0, 1.5, 0.8], F64), "panda_box")
    planner = Chomp()
    return Case(problem, planner, straight_line(problem.start, problem.goal, 8),
                _theta(problem, "boxes", world.boxes.half, planner), "boxes",
                dict(num_iterations=30, num_newton=8, check_points=256))


CASES = {"point": point_case, "arm": arm_case, "panda": panda_case}


def _options(family, mode):
    options = dict(CASES[family]().options)
    if family == "panda" and mode == "implicit":
        # Newton alone from the straight line (the planner's steps are covered above; here
        # they would only add compile time).
        options["num_iterations"] = 0
    if family == "panda" and mode == "unrolled":
        # Unrolled CHOMP alone (the derivative of the truncated optimizer): unrolled Newton
        # steps on the Panda would compile third derivatives of its 690 self pairs.
        options["num_newton"] = 0
    return options


@cache
def value_and_grad(family, mode):
    """Jitted θ ↦ ((Σ w ⊙ ξ*(θ), result), ∂/∂θ) with fixed random weights w (T, dof)."""
    case = CASES[family]()
    weights = jnp.asarray(np.random.default_rng(0).normal(size=case.init.shape), F64)
    options = _options(family, mode)

    def scalar(theta):
        problem, planner = case.build(theta)
        res = solve_differentiable(problem, planner, case.init, mode=mode, **options)
        return jnp.sum(weights * res.trajectory), res

    return jax.jit(jax.value_and_grad(scalar, has_aux=True), compiler_options=FAST_COMPILE)


def _step(theta, name, direction, sign):
    out = dict(theta)
    out[name] = theta[name] + sign * H * direction
    return out


def _directions(theta):
    """A random direction per parameter, scaled to its size (a relative perturbation)."""
    rng = np.random.default_rng(1)
    out = {}
    for name, value in theta.items():
        scale = max(float(jnp.max(jnp.abs(value))), 0.1)
        out[name] = jnp.asarray(rng.normal(size=np.shape(value)) * scale, F64)
    return out


@pytest.mark.parametrize(("family", "mode"), [
    ("point", "implicit"), ("point", "unrolled"), ("arm", "implicit"), ("arm", "unrolled"),
    ("panda", "implicit"),  # unrolled on the Panda: same code as the arm's, a long compile
])
def test_gradient_matches_central_differences(family, mode):
    case = CASES[family]()
    vg = value_and_grad(family, mode)
    (_, res), grad = vg(case.theta0)
    assert res.trajectory.dtype == F64
    converged = _options(family, mode)["num_newton"] > 0
    # The point the derivative is taken at: a valid, strict, well-separated minimum (the
    # truncated unrolled solve is only required to be valid and away from cost switches).
    assert bool(res.check.valid) and bool(res.active_set_stable)
    assert float(res.switch_distance) > 100 * H
    if converged:
        assert bool(res.meaningful), res
        assert float(res.rel_grad_norm) < 1e-10
    else:
        assert not bool(res.stationary)
    errors = {}
    for name, v in _directions(case.theta0).items():
        plus = vg(_step(case.theta0, name, v, +1.0))[0][0]
        minus = vg(_step(case.theta0, name, v, -1.0))[0][0]
        fd = float(plus - minus) / (2 * H)
        analytic = float(jnp.sum(grad[name] * v))
        errors[name] = abs(analytic - fd) / abs(fd)
        # Far above the differences' rounding noise (~1e-13 / H), so the comparison at
        # REL_TOL is meaningful (and a zero gradient fails it).
        assert abs(fd) > 1e-4, (name, fd)
        assert errors[name] <= REL_TOL, (name, analytic, fd)
    print(f"\n{family} {mode} relative errors:",
          ", ".join(f"{k} {e:.1e}" for k, e in errors.items()))


def test_forward_mode_and_modes_agree_at_convergence():
    """jax.jvp of the implicit solve equals its reverse-mode gradient along a direction, and
    the unrolled derivative through converged Newton steps equals the implicit one."""
    case = point_case()
    (_, _), g_imp = value_and_grad("point", "implicit")(case.theta0)
    (_, _), g_unr = value_and_grad("point", "unrolled")(case.theta0)
    v = _directions(case.theta0)
    weights = jnp.asarray(np.random.default_rng(0).normal(size=case.init.shape), F64)

    def scalar(theta):
        problem, planner = case.build(theta)
        return jnp.sum(weights * solve_differentiable(problem, planner, case.init,
                                                      **case.options).trajectory)

    _, jvp = jax.jit(lambda t, v: jax.jvp(scalar, (t,), (v,)),
                     compiler_options=FAST_COMPILE)(case.theta0, v)
    dot = sum(float(jnp.sum(g_imp[k] * v[k])) for k in v)
    np.testing.assert_allclose(float(jvp), dot, rtol=1e-9)
    for k in g_imp:
        np.testing.assert_allclose(np.asarray(g_unr[k]), np.asarray(g_imp[k]), rtol=1e-7,
                                   atol=1e-10 * float(jnp.max(jnp.abs(g_imp[k]))) + 1e-14)


def test_float32_gradient_agrees_with_float64():
    """The point case with x64 off (float32 throughout, the default tolerances): meaningful,
    and the gradient within float32 accuracy of the float64 one."""
    case = point_case()
    (_, _), g64 = value_and_grad("point", "implicit")(case.theta0)
    theta = {k: np.asarray(v, np.float32) for k, v in case.theta0.items()}
    weights = np.random.default_rng(0).normal(size=case.init.shape).astype(np.float32)
    with jax.enable_x64(False):
        problem = Problem(point_robot(2, radius=0.1), spheres_world([[0.0, -0.1, 0.0]], [0.5]),
                          jnp.asarray(theta["start"]), jnp.asarray(theta["goal"]))
        case32 = dataclasses.replace(case, problem=problem,
                                     init=jnp.asarray(case.init, jnp.float32))

        def scalar(theta):
            problem, planner = case32.build(theta)
            res = solve_differentiable(problem, planner, case32.init, **case.options)
            return jnp.sum(weights * res.trajectory), res

        (_, res), g32 = jax.jit(jax.value_and_grad(scalar, has_aux=True),
                                compiler_options=FAST_COMPILE)(theta)
        assert res.trajectory.dtype == jnp.float32 and bool(res.meaningful)
    for k in g64:
        assert g32[k].dtype == jnp.float32
        scale = float(jnp.max(jnp.abs(g64[k])))
        np.testing.assert_allclose(np.asarray(g32[k]), np.asarray(g64[k]), rtol=2e-3,
                                   atol=2e-3 * scale, err_msg=k)


@cache
def _point_flags():
    """The flags of the point case for a few settings, one compile."""
    case = point_case()

    def flags(theta):
        problem, planner = case.build(theta)
        init = straight_line(problem.start, problem.goal, case.init.shape[0])
        return solve_differentiable(problem, planner, init, **case.options)

    return jax.jit(flags, compiler_options=FAST_COMPILE)


def test_not_meaningful_without_convergence():
    """The converged point solution bent by a small smooth bump, not optimized further:
    valid and near a strict minimum, but not stationary."""
    case = point_case()
    (_, res), _ = value_and_grad("point", "implicit")(case.theta0)
    s = jnp.linspace(0.0, 1.0, case.init.shape[0])
    bent = res.trajectory + 0.05 * jnp.sin(jnp.pi * s)[:, None]
    out = jax.jit(lambda p, c, t: solve_differentiable(p, c, t, num_iterations=0, num_newton=0,
                                                       check_points=256),
                  compiler_options=FAST_COMPILE)(case.problem, case.planner, bent)
    assert bool(out.check.valid) and bool(out.positive_definite)  # only not stationary
    assert not bool(out.stationary) and not bool(out.meaningful)
    assert float(out.rel_grad_norm) > 1e-4
    np.testing.assert_allclose(out.trajectory, bent)  # no step was taken


def test_not_meaningful_at_a_saddle_in_collision():
    """The straight line through the disc centre of a symmetric problem: Newton stays on
    the symmetry line and converges to a stationary saddle (sideways is downhill) inside
    the disc; a small obstacle weight leaves a stationary strict minimum in collision."""
    flags = _point_flags()
    theta = dict(point_case().theta0)
    theta.update(center=jnp.asarray([[0.0, 0.0, 0.0]], F64),
                 start=jnp.asarray([-1.5, 0.0], F64), goal=jnp.asarray([1.5, 0.0], F64))
    saddle = flags(theta)
    assert np.allclose(np.asarray(saddle.trajectory[:, 1]), 0.0)
    assert bool(saddle.stationary)
    assert float(saddle.min_eigenvalue) < 0 and not bool(saddle.positive_definite)
    assert not bool(saddle.check.valid) and not bool(saddle.meaningful)

    theta["center"] = jnp.asarray([[0.0, -0.1, 0.0]], F64)
    theta["obstacle_weight"] = jnp.asarray(1e-3, F64)
    weak = flags(theta)
    assert bool(weak.stationary) and bool(weak.positive_definite)
    assert not bool(weak.check.collision_free) and not bool(weak.meaningful)
    # The same compiled function with the case's own θ: meaningful (the test can pass).
    assert bool(flags(point_case().theta0).meaningful)


def test_bad_mode_and_shapes_are_refused():
    case = point_case()
    with pytest.raises(ValueError, match="mode"):
        solve_differentiable(case.problem, case.planner, case.init, mode="newton")
    with pytest.raises(ValueError, match="init_trajectory"):
        solve_differentiable(case.problem, case.planner, case.init[:2])
    with pytest.raises(ValueError, match="num_iterations"):
        solve_differentiable(case.problem, case.planner, case.init, num_iterations=-1)


# ---------------------------------------------------------------- the autodiff guard


def _toy(x, scale):
    """A loop that stops on a test, as ``solve``'s does (no reverse-mode derivative)."""
    def body(c):
        return c[0] * scale, c[1] + 1

    return jax.lax.while_loop(lambda c: c[1] < 3, body, (x, 0))[0]


def test_no_autodiff_raises_a_clear_error():
    guarded = no_autodiff(_toy)
    x = jnp.asarray([1.0, 2.0], F64)
    scale = jnp.asarray(2.0, F64)
    # Values, jit and vmap are unchanged.
    np.testing.assert_allclose(guarded(x, scale), _toy(x, scale))
    np.testing.assert_allclose(jax.jit(guarded)(x, scale), _toy(x, scale))
    np.testing.assert_allclose(jax.vmap(guarded, (0, None))(x, scale),
                               jax.vmap(_toy, (0, None))(x, scale))
    # Unguarded, reverse mode fails with JAX's loop error, not ours.
    with pytest.raises(Exception) as unguarded:
        jax.grad(lambda s: jnp.sum(_toy(x, s)))(scale)
    assert "solve_differentiable" not in str(unguarded.value)
    # Guarded: every way to differentiate raises the TypeError naming the alternative,
    # also through jit and with respect to a keyword argument.
    for differentiate in (
        lambda: jax.grad(lambda s: jnp.sum(guarded(x, s)))(scale),
        lambda: jax.grad(lambda s: jnp.sum(jax.jit(guarded)(x, s)))(scale),
        lambda: jax.jvp(lambda y: guarded(y, scale), (x,), (x,)),
        lambda: jax.vjp(lambda s: guarded(x, scale=s), scale),
    ):
        with pytest.raises(TypeError, match="solve_differentiable"):
            differentiate()
    assert "chomp_jax.solve is not differentiable" in NOT_DIFFERENTIABLE
    # Differentiating something else, with the guarded function's inputs constant, works.
    assert float(jax.grad(lambda s: s * jnp.sum(guarded(x, scale)))(scale)) == pytest.approx(
        float(jnp.sum(_toy(x, scale))))
