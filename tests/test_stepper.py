"""The stepped solve (``solve_stepper``) against ``solve``: the same loop, one block per call."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import chomp_jax as cj
from chomp_jax.problems.builtin import seed_point2d

OPTIONS = dict(num_waypoints=16, num_seeds=2, check_points=256)


def _host_loop(stepper, problem, planner, key):
    init = jax.jit(stepper.init)
    advance = jax.jit(stepper.advance)
    running = jax.jit(stepper.running)
    state = init(problem, planner, key)
    blocks = 0
    while bool(running(problem, planner, key, state)):
        state = advance(problem, planner, key, state)
        blocks += 1
    return jax.jit(stepper.finish)(problem, planner, key, state), blocks, state


@pytest.mark.parametrize("planner", [cj.Chomp(clearance=0.2, num_iterations=60),
                                     cj.Stomp(clearance=0.2, obstacle_weight=50.0,
                                              num_iterations=40)],
                         ids=["chomp", "stomp"])
def test_stepper_equals_solve(planner):
    problem = seed_point2d()
    key = jax.random.PRNGKey(3)
    want = jax.jit(lambda p, pl, k: cj.solve(p, pl, k, **OPTIONS))(problem, planner, key)
    stepper = cj.solve_stepper(**OPTIONS)
    got, blocks, state = _host_loop(stepper, problem, planner, key)
    for name in ("trajectory", "status", "iterations", "cost", "seed_index", "success"):
        np.testing.assert_array_equal(np.asarray(getattr(got, name)),
                                      np.asarray(getattr(want, name)), err_msg=name)
    assert blocks == int(state.block) >= 1
    # A stopped state is a fixed point of advance (a vmapped lane waiting to be refilled).
    again = jax.jit(stepper.advance)(problem, planner, key, state)
    for a, b in zip(jax.tree_util.tree_leaves(again), jax.tree_util.tree_leaves(state),
                    strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_stepper_vmapped_lanes_stop_independently():
    # Two keys in one vmapped batch: each lane's result equals its own solve, although the
    # batch advances until both have stopped.
    problem = seed_point2d()
    planner = cj.Chomp(clearance=0.2, num_iterations=60)
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    stepper = cj.solve_stepper(**OPTIONS)
    vm = {name: jax.jit(jax.vmap(getattr(stepper, name),
                                 in_axes=(None, None, 0) + ((0,) if name != "init" else ())))
          for name in ("init", "advance", "running", "finish")}
    state = vm["init"](problem, planner, keys)
    while bool(jnp.any(vm["running"](problem, planner, keys, state))):
        state = vm["advance"](problem, planner, keys, state)
    got = vm["finish"](problem, planner, keys, state)
    for i in range(2):
        want = cj.solve(problem, planner, keys[i], **OPTIONS)
        # vmapped and unbatched compiles may differ in the last bit of a float.
        np.testing.assert_allclose(np.asarray(got.trajectory[i]),
                                   np.asarray(want.trajectory), rtol=0, atol=1e-12)
        assert int(got.iterations[i]) == int(want.iterations)
        assert int(got.status[i]) == int(want.status)


def test_stepper_refuses_pose_goals():
    problem = seed_point2d()
    goal_set = cj.JointGoalSet.make(jnp.stack([problem.goal, problem.goal]))
    with pytest.raises(ValueError, match="joint goals"):
        cj.solve_stepper(**OPTIONS).init(dataclasses.replace(problem, goal=goal_set),
                                        cj.Chomp(), jax.random.PRNGKey(0))
