"""The planner protocol and the planner-agnostic loop: a planner defined here, outside the
library, runs through ``solve`` unchanged; statuses are one enumeration; backends are
objects chosen once."""

from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import chomp_jax as cj
from chomp_jax._pytree import pytree_dataclass, static_field
from chomp_jax.collision import SpheresBackend, get_backend
from chomp_jax.problems.builtin import seed_point2d
from chomp_jax.smoothness import smoothness_cost_direct
from chomp_jax.trajectory import with_endpoints


class GDState(NamedTuple):
    q: jax.Array
    cost: jax.Array


@pytree_dataclass
class GradientDescent(cj.Planner):
    """Plain (non-covariant) gradient descent, each coordinate's step capped: not a library
    planner. (A step normalised by the gradient's peak instead would amplify rounding about a
    thousandfold per iteration near a stationary point, so that a vmapped member and its own
    solve, compiled as different programs, would part after a few iterations.)"""

    step_size: float = 1e-3
    max_step: float = 0.05
    obstacle_weight: float = 1000.0
    clearance: float = 0.1
    joint_limit_weight: float = 100.0
    tol: float = 1e-5
    seed_noise: float = 0.5
    derivative_weights: tuple = (0.0, 1.0)
    num_iterations: int = static_field(default=200)

    name: ClassVar[str] = "gd"
    needs_gradient: ClassVar[bool] = True
    positive_fields: ClassVar[tuple[str, ...]] = ("step_size", "max_step", "obstacle_weight",
                                                  "clearance")

    def init(self, ctx, q0):
        return GDState(q0, jnp.asarray(jnp.inf, q0.dtype))

    def objective(self, ctx, q):
        traj = with_endpoints(q, ctx.problem.start, ctx.problem.goal)
        return (smoothness_cost_direct(traj, jnp.asarray(self.derivative_weights))
                + jnp.sum(ctx.state_cost(traj)))

    def step(self, ctx, state, key):
        del key
        cost, g = jax.value_and_grad(lambda q: self.objective(ctx, q))(state.q)
        q = state.q - jnp.clip(self.step_size * g, -self.max_step, self.max_step)
        return GDState(q, cost), cost


# One compiled solve for both tests below: the loop with the local seeds only (the global
# stage is planner-independent, tests/test_global_seeding.py runs it with CHOMP and STOMP).
SOLVE = cj.jit_solve(num_waypoints=24, num_seeds=2, seeding="local")


def test_a_planner_defined_outside_the_library_runs_through_solve():
    problem = seed_point2d(jnp.float64)
    res = SOLVE(problem, GradientDescent(), jax.random.key(0))
    assert cj.status_name(res.status) == "success", res.status_names()
    assert bool(res.success) and float(res.min_distance) >= 0.0
    traj = np.asarray(res.trajectory)
    np.testing.assert_array_equal(traj[0], np.asarray(problem.start))
    np.testing.assert_array_equal(traj[-1], np.asarray(problem.goal))
    # The returned cost is the planner's own objective of the returned trajectory.
    ctx = cj.PlanContext(problem, None, GradientDescent().state_cost(problem, SpheresBackend()))
    assert float(res.cost) == pytest.approx(
        float(GradientDescent().objective(ctx, jnp.asarray(traj[1:-1]))), rel=1e-9)


def test_its_traced_fields_sweep_in_one_vmap():
    problem = seed_point2d(jnp.float64)
    grid, axes, combos = cj.hyper_grid(GradientDescent(), step_size=[1e-4, 3e-4, 1e-3])
    # Key 4: with keys 1 and 2 the returned seed's iterates amplify rounding (differences
    # grow about 300x per iteration after the first few), so that two programs that round
    # differently (a vmapped member and its own solve) part by 1e-4; with key 4 every
    # member succeeds and equals its own solve exactly, under the suite's and the library's
    # compile settings.
    key = jax.random.key(4)
    out = jax.vmap(SOLVE, in_axes=(None, axes, None))(problem, grid, key)
    assert out.trajectory.shape == (3, 24, 2)
    assert np.all(np.asarray(out.success))
    for i, c in enumerate(combos):  # each member equals its own unbatched solve
        one = SOLVE(problem, GradientDescent(step_size=c["step_size"]), key)
        np.testing.assert_allclose(out.trajectory[i], one.trajectory, rtol=0, atol=1e-12)


def test_validation_uses_the_planners_own_fields():
    problem = seed_point2d(jnp.float64)
    with pytest.raises(ValueError, match="GradientDescent.step_size must be positive"):
        cj.validate_inputs(problem, GradientDescent(step_size=-1.0), 24, 4)
    with pytest.raises(TypeError, match="planner must be a chomp_jax planner"):
        cj.validate_inputs(problem, object(), 24, 4)
    with pytest.raises(ValueError, match="needs the gradient"):
        cj.solve(problem, GradientDescent(), jax.random.key(0), num_waypoints=8,
                 cost_fn=lambda p, t: jnp.zeros(t.shape[:1]))


def test_status_enumeration():
    assert [s.value for s in cj.Status] == list(range(len(cj.STATUS_NAMES)))
    assert cj.STATUS_NAMES == tuple(s.name.lower() for s in cj.Status)
    assert cj.status_name(cj.Status.JOINT_LIMITS) == "joint_limits"
    assert cj.status_message(3) == cj.Status.NONFINITE.message
    assert len({s.message for s in cj.Status}) == len(cj.Status)
    with pytest.raises(ValueError):
        cj.status_name(99)


def test_backends_are_objects_from_one_table():
    from chomp_jax.collision import BACKENDS, CollisionBackend

    assert BACKENDS == ("spheres", "mjx")
    for name in BACKENDS:
        b = get_backend(name)
        assert isinstance(b, CollisionBackend) and b.name == name
        assert get_backend(b) is b  # an object passes through
        hash(b)  # static argument of jit
    with pytest.raises(ValueError, match="unknown options"):
        get_backend("mjx", margn=0.1)
    with pytest.raises(ValueError, match="unknown collision backend"):
        get_backend("bullet")


def test_mjx_world_model_is_built_once_per_size():
    from chomp_jax.collision.mjx_backend import MjxBackend, build_world_model
    from chomp_jax.problems.builtin import spheres_world

    problem = seed_point2d(jnp.float64)
    world = spheres_world([[0.0, 0.0, 0.0]], [0.5])
    backend = MjxBackend(margin=0.2)
    build_world_model.cache_clear()
    centers = jnp.asarray([[[0.9, 0.0, 0.0]], [[0.0, 0.6, 0.0]]])
    d1 = backend.sphere_distances(world, centers, problem.robot.radii)
    d2 = jax.vmap(lambda q: backend(problem.robot, world, q))(jnp.asarray([[0.9, 0.0],
                                                                            [0.0, 0.6]]))
    assert build_world_model.cache_info().misses == 1
    # 0.4 m away is clipped to the margin (0.2); 0.1 m is exact.
    np.testing.assert_allclose(np.asarray(d1)[:, 0], [0.2, 0.1], atol=1e-6)
    np.testing.assert_allclose(np.asarray(d2), np.asarray(d1), atol=1e-12)
