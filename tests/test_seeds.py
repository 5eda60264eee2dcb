"""Local seeds: via points stay within the limits and a half turn of the midpoint."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax import make_seeds
from chomp_jax.planners.metric import make_metric
from chomp_jax.problems.builtin import seed_point2d
from chomp_jax.solver.seeds import VIA_REACH

T, S = 33, 64  # odd T: waypoint T // 2 is s = 1/2, where a via-point seed passes its via


@jax.jit
def _make_seeds(problem):
    """The metric and seeds in one compiled call (op by op, they cost more than a compile)."""
    metric = make_metric(T, (0.0, 1.0), problem.start, problem.goal)
    return make_seeds(problem, metric, jax.random.PRNGKey(3), S, T, 0.5)


def _seeds(lower, upper):
    base = seed_point2d()
    robot = dataclasses.replace(base.robot, lower=jnp.asarray(lower, float),
                                upper=jnp.asarray(upper, float))
    problem = dataclasses.replace(base, robot=robot)
    seeds = _make_seeds(problem)
    mid = 0.5 * (np.asarray(problem.start) + np.asarray(problem.goal))
    return np.asarray(seeds), mid


def test_via_points_of_wide_joints_stay_within_a_half_turn_of_the_midpoint():
    seeds, mid = _seeds([-4 * np.pi, -4 * np.pi], [4 * np.pi, 4 * np.pi])
    via = seeds[1::2, T // 2]  # odd seeds are via-point seeds
    dev = np.abs(via - mid)
    assert np.all(dev <= VIA_REACH + 1e-9)
    # They do use the reach: uniform in the box, blended toward the midpoint by [0.25, 1].
    assert dev.max() > 0.6 * VIA_REACH


def test_via_points_stay_within_narrow_limits():
    seeds, mid = _seeds([-1.2, -0.3], [1.2, 0.9])
    via = seeds[1::2, T // 2]
    assert np.all((via >= [-1.2, -0.3]) & (via <= [1.2, 0.9]))
    assert np.all(seeds >= np.array([-1.2, -0.3]) - 1e-12)
    assert np.all(seeds <= np.array([1.2, 0.9]) + 1e-12)
