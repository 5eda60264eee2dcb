"""The stepped solve (``solve_stepper``) against ``solve``: the same loop, one block per call."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import chomp_jax as cj
from chomp_jax.problems.builtin import seed_point2d

# Blocks of 10 iterations (the default is 5): the scenarios below (a global stage in some
# lanes and not in others, local seeds still in collision when it runs) were built on them.
OPTIONS = dict(num_waypoints=16, num_seeds=2, check_points=256,
               check_every=10)
# Compiled once for the module (each test reuses what the others compiled).
STEPPER = cj.solve_stepper(**OPTIONS)
JIT = {name: jax.jit(getattr(STEPPER, name))
       for name in ("init", "advance", "running", "finish", "begin", "global_stage", "end")}
SOLVE = jax.jit(lambda p, pl, k: cj.solve(p, pl, k, **OPTIONS))
CHOMP = cj.Chomp(clearance=0.2, num_iterations=60)


def _host_loop(problem, planner, key):
    state = JIT["init"](problem, planner, key)
    blocks = 0
    while bool(JIT["running"](problem, planner, key, state)):
        state = JIT["advance"](problem, planner, key, state)
        blocks += 1
    return JIT["finish"](problem, planner, key, state), blocks, state


@pytest.mark.parametrize("planner", [CHOMP,
                                     cj.Stomp(clearance=0.2, obstacle_weight=50.0,
                                              num_iterations=40)],
                         ids=["chomp", "stomp"])
def test_stepper_equals_solve(planner):
    problem = seed_point2d()
    key = jax.random.PRNGKey(3)
    want = SOLVE(problem, planner, key)
    got, blocks, state = _host_loop(problem, planner, key)
    for name in ("trajectory", "status", "iterations", "cost", "seed_index", "success"):
        np.testing.assert_array_equal(np.asarray(getattr(got, name)),
                                      np.asarray(getattr(want, name)), err_msg=name)
    assert blocks == int(state.block) >= 1
    # A stopped state is a fixed point of advance (a vmapped lane waiting to be refilled).
    again = JIT["advance"](problem, planner, key, state)
    for a, b in zip(jax.tree_util.tree_leaves(again), jax.tree_util.tree_leaves(state),
                    strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_stepper_vmapped_lanes_stop_independently():
    # Two keys in one vmapped batch: each lane's result equals its own solve, although the
    # batch advances until both have stopped.
    problem = seed_point2d()
    planner = CHOMP
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    vm = {name: jax.jit(jax.vmap(getattr(STEPPER, name),
                                 in_axes=(None, None, 0) + ((0,) if name != "init" else ())))
          for name in ("init", "advance", "running", "finish")}
    state = vm["init"](problem, planner, keys)
    while bool(jnp.any(vm["running"](problem, planner, keys, state))):
        state = vm["advance"](problem, planner, keys, state)
    got = vm["finish"](problem, planner, keys, state)
    for i in range(2):
        want = SOLVE(problem, planner, keys[i])
        # vmapped and unbatched compiles may differ in the last bit of a float.
        np.testing.assert_allclose(np.asarray(got.trajectory[i]),
                                   np.asarray(want.trajectory), rtol=0, atol=1e-12)
        assert int(got.iterations[i]) == int(want.iterations)
        assert int(got.status[i]) == int(want.status)


def test_stepper_phases_compose_to_advance():
    # begin, then the global stage where ``need``, then end: the block advance runs (what
    # the work queue calls to run the global stage on the lanes that need it only). A step
    # size and obstacle weight whose local seeds stay in collision: seeding "auto" runs the
    # global stage.
    problem = seed_point2d()
    planner = dataclasses.replace(CHOMP, step_size=0.3, obstacle_weight=1.0)
    key = jax.random.PRNGKey(0)
    state = JIT["init"](problem, planner, key)
    needs = []
    while bool(JIT["running"](problem, planner, key, state)):
        want = JIT["advance"](problem, planner, key, state)
        got, need = JIT["begin"](problem, planner, key, state)
        if bool(need):
            got = JIT["global_stage"](problem, planner, key, got)
        got = JIT["end"](problem, planner, key, got)
        needs.append(bool(need))
        for a, b in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want),
                        strict=True):
            # Separate compiles may differ in the last bit of a float.
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-12)
        state = want
    assert any(needs) and not all(needs)
    assert bool(state.global_seeded)


def test_stepper_refuses_pose_goals():
    problem = seed_point2d()
    goal_set = cj.JointGoalSet.make(jnp.stack([problem.goal, problem.goal]))
    with pytest.raises(ValueError, match="joint goals"):
        cj.solve_stepper(**OPTIONS).init(dataclasses.replace(problem, goal=goal_set),
                                        cj.Chomp(), jax.random.PRNGKey(0))
