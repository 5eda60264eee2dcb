"""solve's default curve (the spline) and its optional timing, against independent references.

References: SciPy's natural ``CubicSpline`` (``densify_path(..., "spline")``) for the checked
curve, dense NumPy distances for the 2-D disc world, finite differences of the timed samples
for the limits.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import chomp_jax as cj
from chomp_jax.collision.check import densify_path
from chomp_jax.problems.builtin import seed_point2d, spheres_world
from chomp_jax.timing import fit_spline, joint_limits, spline_eval

LIMITS = joint_limits([1.5, 1.0], [4.0, 3.0], [60.0, 40.0], ("x", "y"))
SPEC = cj.TimingSpec.from_limits(LIMITS, dt=0.005, max_duration=8.0)
OPTIONS = dict(num_waypoints=16, num_seeds=4, timing=SPEC, seeding="local")  # timing under test


def _problem(center=(0.0, 0.05), radius=0.5):
    base = seed_point2d()
    return dataclasses.replace(base, world=spheres_world([list(center) + [0.0]], [radius]))


@pytest.fixture(scope="module")
def timed_result():
    problem = _problem()
    res = cj.jit_solve(**OPTIONS)(problem, cj.Chomp(), jax.random.key(0))
    return problem, jax.device_get(res)


def test_densify_spline_follows_the_library_spline_within_resolution():
    rng = np.random.default_rng(0)
    traj = np.cumsum(rng.normal(0.0, 0.3, (9, 3)), axis=0)
    dense = densify_path(traj, 0.01, "spline")
    assert np.max(np.abs(np.diff(dense, axis=0))) <= 0.01
    # Every waypoint is among the samples, in order, and every sample lies on the JAX spline.
    hits = [int(np.argmin(np.max(np.abs(dense - w), axis=1))) for w in traj]
    assert hits == sorted(hits) and np.allclose(dense[hits], traj)
    with jax.enable_x64(True):
        ref = np.asarray(spline_eval(fit_spline(jnp.asarray(traj)),
                                     jnp.linspace(0.0, 1.0, 400_001)))
    gap = np.min(np.linalg.norm(dense[:, None, :] - ref[None, ::50], axis=-1), axis=1)
    assert np.max(gap) < 0.02  # within a coarse reference step
    line = densify_path(traj, 0.01, "linear")
    off = np.min(np.max(np.abs(dense[:, None, :] - line[None]), axis=-1), axis=1)
    assert np.max(off) > 0.05  # the spline is not the polyline


def test_solve_success_means_the_spline_is_free(timed_result):
    problem, res = timed_result
    assert bool(res.success)
    dense = densify_path(res.trajectory, 0.001, "spline")
    clearance = np.linalg.norm(dense[:, :2] - np.asarray([0.0, 0.05]), axis=1) - 0.5
    assert np.min(clearance) >= 0.0
    # The reported minimum is the spline's, within the check's spacing.
    assert float(res.min_distance) == pytest.approx(np.min(clearance),
                                                    abs=float(res.check_spacing))


def test_result_is_timed_within_the_limits(timed_result):
    problem, res = timed_result
    tr = res.timed
    n = int(tr.length)
    assert bool(tr.ok) and n > 2
    assert float(tr.duration) == pytest.approx((n - 1) * SPEC.dt)
    q = np.asarray(tr.position)[:n]
    np.testing.assert_array_equal(q[0], np.asarray(problem.start))
    np.testing.assert_allclose(q[-1], np.asarray(problem.goal), atol=1e-6)
    assert np.allclose(np.asarray(tr.velocity)[[0, n - 1]], 0.0)
    limits = (LIMITS.velocity, LIMITS.acceleration, LIMITS.jerk)
    for k, lim in enumerate(limits, start=1):
        fd = np.abs(np.diff(q, k, axis=0)).max(axis=0) / SPEC.dt**k
        assert np.all(fd <= np.asarray(lim) * (1 + 1e-3)), (k, fd, lim)
    # The timed positions lie on the spline through the returned waypoints.
    ref = densify_path(res.trajectory, 0.0005, "spline")
    gap = np.min(np.max(np.abs(q[:, None, :] - ref[None]), axis=-1), axis=1)
    assert np.max(gap) <= 0.0005
    # At least one limit is nearly reached: as fast as the limits allow.
    peak = max(float(np.max(tr.velocity_ratio)), float(np.max(tr.acceleration_ratio)),
               float(np.max(tr.jerk_ratio)))
    assert peak > 0.9


def test_timing_is_off_by_default_and_validated():
    problem = _problem()
    res = cj.jit_solve(num_waypoints=16, num_seeds=2, seeding="local")(problem, cj.Chomp(),
                                                                      jax.random.key(0))
    assert res.timed is None
    with pytest.raises(ValueError, match="timing: limits for 3 joints"):
        cj.jit_solve(num_waypoints=16, timing=cj.TimingSpec((1.0,) * 3, (1.0,) * 3,
                                                            (1.0,) * 3))(
            problem, cj.Chomp(), jax.random.key(0))
    with pytest.raises(ValueError, match="curve='spline'"):
        cj.jit_solve(num_waypoints=16, curve="linear", timing=SPEC)(
            problem, cj.Chomp(), jax.random.key(0))
    with pytest.raises(ValueError, match="timing.dt"):
        cj.TimingSpec.from_limits(LIMITS, dt=0.0)
    with pytest.raises(ValueError, match="timing.acceleration"):
        cj.TimingSpec((1.0, 1.0), (1.0, -1.0), (1.0, 1.0))
