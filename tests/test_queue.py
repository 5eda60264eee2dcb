"""The work queue (``runtime.queue.solve_items``) against per-item ``cj.solve`` calls."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import chomp_jax as cj
from chomp_jax import runtime
from chomp_jax.problems.builtin import seed_point2d
from chomp_jax.runtime.queue import solve_items

OPTIONS = dict(num_waypoints=16, num_seeds=2, check_points=256, restarts=False,
               curve="linear")  # smaller programs: faster compiles
# Step sizes whose solves stop after very different block counts: lanes stop at different
# times and are refilled while the others run; with seeding "auto" (the default) some items
# run the global stage and others do not, so the queue's global stage, gathered from the
# lanes that need it, must leave the other lanes as they are.
PLANNERS = [cj.Chomp(clearance=0.2, num_iterations=60, step_size=s, obstacle_weight=w)
            for s, w in ((0.05, 100.0), (0.3, 1.0), (0.2, 3.0), (1.0, 300.0))]


@pytest.fixture(scope="module")
def setup():
    base = seed_point2d()
    other = dataclasses.replace(base, name="seed_point2d/1", start=jnp.asarray([-1.1, 0.1]),
                                goal=jnp.asarray([1.0, -0.2]))
    problems = runtime.ProblemSet.from_problems([base, other])
    keys = runtime.problem_keys(0, len(problems))
    items = np.array([(c, j) for c in range(len(PLANNERS)) for j in range(len(problems))])
    single = jax.jit(lambda p, pl, k: cj.solve(p, pl, k, **OPTIONS))
    want = [single(_one(problems, j), runtime.planner_arrays(PLANNERS[c]), keys[j])
            for c, j in items]
    return problems, keys, items, want


def _one(problems, j):
    p = problems.take(np.asarray([j]))
    return dataclasses.replace(p, world=jax.tree.map(lambda x: x[0], p.world),
                               start=p.start[0], goal=jax.tree.map(lambda x: x[0], p.goal))


def test_refilled_lanes_equal_single_solves(setup):
    # The "vmap" and "loop" engines are compared with single solves through the sweep
    # command (tests/test_sweep.py); each engine is one more compile.
    engine = "queue"
    problems, keys, items, want = setup
    seen = []
    got = solve_items(problems, PLANNERS, items, keys, OPTIONS, engine=engine, width=3,
                      on_done=lambda pos, part, t: seen.extend(pos.tolist()))
    assert got.engine == engine
    assert sorted(seen) == list(range(len(items)))  # every item streamed exactly once
    res = got.result
    for i, w in enumerate(want):
        assert int(res.status[i]) == int(w.status), i
        assert int(res.iterations[i]) == int(w.iterations), i
        assert int(res.seed_index[i]) == int(w.seed_index), i
        assert bool(res.global_seeded[i]) == bool(w.global_seeded), i
        # vmapped and unbatched compiles may differ in the last bits of a float.
        np.testing.assert_allclose(res.trajectory[i], np.asarray(w.trajectory),
                                   rtol=0, atol=1e-9)
    seeded = np.asarray(res.global_seeded, bool)
    assert seeded.any() and not seeded.all()  # the global stage ran in some lanes only
    assert np.all(got.time_s > 0) and got.compile_time_s > 0
    # Blocks per item are what the loop ran: iterations fit in them.
    assert np.all(got.blocks * 10 >= res.iterations)
    assert got.blocks.max() > got.blocks.min()  # lanes did stop at different blocks
    # Refilling: fewer block calls than batches of 3 each run to their slowest member.
    batches = [got.blocks[s:s + 3].max() for s in range(0, len(items), 3)]
    assert got.calls < sum(batches)


def test_bad_items():
    problems = runtime.ProblemSet.from_problems([seed_point2d()])
    keys = runtime.problem_keys(0, 1)
    with pytest.raises(ValueError, match="out of range"):
        solve_items(problems, PLANNERS[:1], [(1, 0)], keys, OPTIONS)
    with pytest.raises(ValueError, match="engine"):
        solve_items(problems, PLANNERS[:1], [(0, 0)], keys, OPTIONS, engine="fast")
