"""The peer benchmark's judge and Drake model (``benchmarks/peers.py``, ``peer_drake.py``).

* ``polyline_duration`` (toppra, one rest-to-rest call per straight segment) equals the
  closed-form time-optimal rest-to-rest time of each segment under per-joint velocity and
  acceleration limits (trapezoid or triangle in the path parameter), summed.
* The Drake model the ``drake`` peer plans in measures the same geometry as the judge: at a
  start, a goal and a few configurations between them (some in contact), Drake's smallest
  robot-world and robot-robot signed distances over its unfiltered pairs equal
  ``check_trajectory_mujoco``'s world and self minima (MuJoCo C) to 1e-6 m. Skipped when
  PyPI ``drake`` is not installed (a benchmark extra, not in CI).
"""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))


def _rest_to_rest(d, vel, acc):
    d = np.abs(d)
    moving = d > 0
    v = np.min(vel[moving] / d[moving])  # largest ds/dt
    a = np.min(acc[moving] / d[moving])  # largest d²s/dt²
    return 2.0 / np.sqrt(a) if v * v >= a else 1.0 / v + v / a


def test_polyline_duration_is_rest_to_rest_per_segment():
    pytest.importorskip("toppra")
    import peers

    rng = np.random.default_rng(3)
    vel = np.array([2.0, 2.5, 1.5])
    acc = np.full(3, 15.0)
    path = np.concatenate([np.zeros((1, 3)), np.cumsum(rng.uniform(-1.5, 1.5, (4, 3)), 0)])
    path[2, 1] = path[1, 1]  # one joint at rest on a segment
    path = np.concatenate([path, path[-1:] + [[0.05, 0.0, 0.0]]])  # a short (triangle) one
    want = sum(_rest_to_rest(b - a, vel, acc) for a, b in zip(path[:-1], path[1:], strict=True))
    got = peers.polyline_duration(path, vel, acc)
    assert got == pytest.approx(want, rel=5e-3)


@pytest.mark.parametrize("problem_set", ["panda_easy", "baxter"])
def test_drake_model_distances_equal_the_judge(problem_set):
    pytest.importorskip("pydrake")
    import jax
    import peer_drake
    import peers

    from chomp_jax.collision.check import check_trajectory_mujoco

    with jax.enable_x64(True):
        _, model, probs = peers.load_set(problem_set, 1, np.float64)
    _, prob = probs[0]
    dm = peer_drake.build(model, prob.world)
    # Drake's positions are its own joint order; the model maps them by name.
    np.testing.assert_array_equal(
        peer_drake.from_drake(dm, peer_drake.to_drake(dm, np.arange(model.dof))),
        np.arange(model.dof))
    start, goal = np.asarray(prob.start), np.asarray(prob.goal)
    line = start + np.linspace(0.0, 1.0, 5)[:, None] * (goal - start)
    spread = np.random.default_rng(0).uniform(model.lower, model.upper, (5, model.dof))
    seen = []
    for k, q in enumerate(np.concatenate([line, spread])):
        chk = check_trajectory_mujoco(model, prob.world, q[None], distmax=0.5)
        world, self_ = peer_drake.distances(dm, peer_drake.to_drake(dm, q))
        assert self_ == pytest.approx(min(chk["self_min"], 0.5), abs=1e-6)
        seen.append(self_)
        if k < len(line):
            # Along the line only: far from it the judge's nearest world pair may be a
            # sphere of the base, which Drake welds to the world and never pairs with the
            # (also welded) obstacles, a distance no motion changes.
            assert world == pytest.approx(chk["world_min"], abs=1e-6)
            seen.append(world)
    assert min(seen) < 0.0 < max(seen)  # contacts and free configurations both compared
