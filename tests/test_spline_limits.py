"""The joint-limit correction keeps the checked spline inside the limits, not only waypoints.

References: SciPy's natural ``CubicSpline`` (densely sampled) for the curve, and the fine
check's own spline (``chomp_jax.timing.fit_spline``) for the sample map.
"""

import jax
import jax.numpy as jnp
import numpy as np
from scipy.interpolate import CubicSpline

from chomp_jax.planners.metric import (
    SPLINE_LIMIT_FRACTIONS,
    make_metric,
    smooth_limit_correction,
    spline_sample_map,
)
from chomp_jax.timing.spline import fit_spline, spline_eval

T = 32


def _dense_peak(traj: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Largest excursion of the natural spline through ``traj`` beyond the limits."""
    s = np.linspace(0.0, 1.0, T)
    dense = CubicSpline(s, traj, bc_type="natural")(np.linspace(0.0, 1.0, 20001))
    return float(max((dense - hi).max(), (lo - dense).max()))


def test_spline_sample_map_matches_the_checked_spline():
    rng = np.random.default_rng(0)
    w = rng.standard_normal((T, 3))
    smap = spline_sample_map(T)
    frac = np.asarray(SPLINE_LIMIT_FRACTIONS)
    s = ((np.arange(T - 1)[:, None] + frac[None, :]).ravel()) / (T - 1)
    ref = np.asarray(spline_eval(fit_spline(jnp.asarray(w)), jnp.asarray(s)))
    np.testing.assert_allclose(smap @ w, ref, atol=1e-5)


def test_correction_keeps_the_spline_inside_the_limits():
    # Waypoints clipped onto the upper limit of joint 0 (a plateau): every waypoint is inside,
    # but the natural spline through them overshoots where the plateau begins and ends.
    s = np.linspace(0.0, 1.0, T)
    traj = np.stack([np.minimum(1.3 * np.sin(np.pi * s), 1.0), 0.5 * np.sin(np.pi * s)], 1)
    traj[-1] = [0.2, 0.0]
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    start, goal = jnp.asarray(traj[0]), jnp.asarray(traj[-1])
    metric = make_metric(T, jnp.asarray([0.0, 1.0]), start, goal)
    assert _dense_peak(traj, lo, hi) > 1e-3  # the spline leaves the limits

    old = np.asarray(
        jax.jit(smooth_limit_correction)(
            jnp.asarray(traj[1:-1]), metric.kinv, jnp.asarray(lo), jnp.asarray(hi)
        )
    )
    np.testing.assert_allclose(old, traj[1:-1], atol=1e-5)  # waypoints only: ~unchanged

    new = np.asarray(
        jax.jit(smooth_limit_correction)(
            jnp.asarray(traj[1:-1]),
            metric.kinv,
            jnp.asarray(lo),
            jnp.asarray(hi),
            start=start,
            goal=goal,
        )
    )
    full = np.concatenate([traj[:1], new, traj[-1:]])
    assert _dense_peak(full, lo, hi) < 0.0
    assert np.all(new >= lo) and np.all(new <= hi)
    np.testing.assert_allclose(new[:, 1], traj[1:-1, 1], atol=1e-6)  # joint 1: untouched
    assert new[:, 0].max() > 0.99  # pulled just inside, not far below the limit


def test_correction_is_the_identity_inside():
    s = np.linspace(0.0, 1.0, T)[1:-1]
    q = np.stack([0.5 * np.sin(np.pi * s), 0.3 * s], 1)
    metric = make_metric(T, jnp.asarray([0.0, 1.0]), jnp.zeros(2), jnp.asarray([0.0, 0.3]))
    out = smooth_limit_correction(
        jnp.asarray(q),
        metric.kinv,
        -jnp.ones(2),
        jnp.ones(2),
        start=jnp.zeros(2),
        goal=jnp.asarray([0.0, 0.3]),
    )
    np.testing.assert_allclose(np.asarray(out), q, atol=1e-7)
