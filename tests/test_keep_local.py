"""A restart along a global path that keeps the best local seeds (``GLOBAL_KEEP_LOCAL``).

References: each seed's clearance at its waypoints in NumPy (a point beside one disc), and
the same global stage with no seed kept (every seed along the path, in order), whose seeds
the replaced ones must be. (The solve's default keeps ``GLOBAL_KEEP_LOCAL`` seeds; the
whole-solve tests of the global stage, ``test_global_seeding``, run with it.)
"""

import dataclasses
import importlib

import jax
import numpy as np

import chomp_jax as cj
from chomp_jax.problems.builtin import seed_point2d

# Blocks of 10 iterations (the default is 5): the scenarios below (a global stage in some
# lanes and not in others, local seeds still in collision when it runs) were built on them.
OPTIONS = dict(num_waypoints=16, num_seeds=4, check_points=256,
               check_every=10)
# A step size and obstacle weight whose local seeds stay in collision (as in
# test_stepper): seeding "auto" runs the global stage.
PLANNER = dataclasses.replace(cj.Chomp(clearance=0.2, num_iterations=60), step_size=0.3,
                              obstacle_weight=1.0)
# The phases that do not read GLOBAL_KEEP_LOCAL, compiled once for the module.
STEPPER = cj.solve_stepper(**OPTIONS)
JIT = {name: jax.jit(getattr(STEPPER, name)) for name in ("init", "running", "begin", "end")}
NUM_KEEP = 2
# The module (``chomp_jax.solver.solve`` the attribute is the function).
solve_module = importlib.import_module("chomp_jax.solver.solve")


def _global_stage(monkeypatch, num_keep):
    """The global stage with ``GLOBAL_KEEP_LOCAL = num_keep`` (call it at once: it traces then)."""
    monkeypatch.setattr(solve_module, "GLOBAL_KEEP_LOCAL", num_keep)
    fn = jax.jit(cj.solve_stepper(**OPTIONS).global_stage)
    return lambda *args: jax.block_until_ready(fn(*args))


def _state_before_global(problem, key):
    """The state of the first block whose global stage runs (after ``begin``)."""
    state = JIT["init"](problem, PLANNER, key)
    while bool(JIT["running"](problem, PLANNER, key, state)):
        begun, need = JIT["begin"](problem, PLANNER, key, state)
        if bool(need):
            return begun
        state = JIT["end"](problem, PLANNER, key, begun)
    raise AssertionError("the global stage never ran")


def _np_clearance(problem, q):
    """(S,) smallest distance from the waypoints (start, q (S, T-2, 2), goal) to the disc."""
    q = np.asarray(q, float)
    s = q.shape[0]
    start = np.broadcast_to(np.asarray(problem.start, float), (s, 1, 2))
    goal = np.broadcast_to(np.asarray(problem.goal, float), (s, 1, 2))
    traj = np.concatenate([start, q, goal], axis=1)
    centre = np.asarray(problem.world.spheres.center, float)[0, :2]
    radius = float(np.asarray(problem.world.spheres.radius)[0])
    return (np.linalg.norm(traj - centre, axis=-1) - radius).min(axis=1)


def _seed(tree, i):
    return [np.asarray(x)[i] for x in jax.tree_util.tree_leaves(tree)]


def test_restart_keeps_the_seeds_of_best_clearance(monkeypatch):
    problem = seed_point2d()
    key = jax.random.PRNGKey(0)
    before = _state_before_global(problem, key)
    stage = _global_stage(monkeypatch, NUM_KEEP)
    got = stage(problem, PLANNER, key, before)
    ref = _global_stage(monkeypatch, 0)(problem, PLANNER, key, before)
    assert bool(ref.global_seeded)  # the search found a path: the seeds were replaced
    assert not np.any(np.asarray(before.nonfinite))

    clear = _np_clearance(problem, before.states.q)
    order = np.argsort(-clear, kind="stable")
    assert clear[order[NUM_KEEP - 1]] - clear[order[NUM_KEEP]] > 1e-9  # an unambiguous choice
    kept = np.sort(order[:NUM_KEEP])
    replaced = np.sort(order[NUM_KEEP:])

    for i in kept:
        # Kept as they were: planner state (waypoints included), flags, counts.
        for a, b in zip(_seed(got.states, i), _seed(before.states, i), strict=True):
            np.testing.assert_array_equal(a, b)
        for name in ("done", "nonfinite", "stall", "iterations"):
            assert np.asarray(getattr(got, name))[i] == np.asarray(getattr(before, name))[i]
        # ... and not what the restart without kept seeds gives there.
        assert not np.allclose(np.asarray(got.states.q[i]), np.asarray(ref.states.q[i]))
    for j, i in enumerate(replaced):
        # The j-th seed along the global path (the path's own waypoints first), its state
        # re-initialised, its flags cleared.
        for a, b in zip(_seed(got.states, i), _seed(ref.states, j), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        assert not bool(got.done[i]) and not bool(got.nonfinite[i])
        assert int(got.stall[i]) == 0
    # The rest of the restart is the same as without kept seeds.
    for name in ("global_seeded", "fallback", "restart_block", "fallback_seed", "attempts",
                 "block", "iterations", "history"):
        np.testing.assert_allclose(np.asarray(getattr(got, name)),
                                   np.asarray(getattr(ref, name)), rtol=0, atol=1e-12,
                                   err_msg=name)

    # Vmapped over lanes (as the work queue runs the global stage): each lane is its own.
    key2 = jax.random.PRNGKey(1)
    before2 = _state_before_global(problem, key2)
    one2 = stage(problem, PLANNER, key2, before2)
    monkeypatch.setattr(solve_module, "GLOBAL_KEEP_LOCAL", NUM_KEEP)
    vm = jax.jit(jax.vmap(cj.solve_stepper(**OPTIONS).global_stage,
                          in_axes=(None, None, 0, 0)))
    lanes = vm(problem, PLANNER, jax.numpy.stack([key, key2]),
               jax.tree_util.tree_map(lambda a, b: jax.numpy.stack([a, b]), before, before2))
    for lane, want in enumerate((got, one2)):
        for a, b in zip(jax.tree_util.tree_leaves(lanes), jax.tree_util.tree_leaves(want),
                        strict=True):
            np.testing.assert_allclose(np.asarray(a)[lane], np.asarray(b), rtol=0, atol=1e-12)
