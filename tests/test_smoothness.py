"""Smoothness metric K, endpoint term b and constant c against dense NumPy references."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from chomp_jax.smoothness import (
    difference_matrix,
    smoothness_cost,
    smoothness_cost_direct,
    smoothness_metric,
)

WEIGHT_CASES = [(0.0, 1.0), (1.0,), (0.5, 2.0), (0.3, 1.0, 0.2), (0.0, 1.0, 1.0)]

metric = jax.jit(smoothness_metric, static_argnums=0)
cost_quad = jax.jit(smoothness_cost)
cost_direct = jax.jit(smoothness_cost_direct)


def np_diff_matrix(num_waypoints, order):
    """Forward differences of order d as a matrix, from np.diff (independent of the library)."""
    return np.diff(np.eye(num_waypoints), n=order, axis=0)


def dense_full_metric(num_waypoints, weights):
    """(T, T) F = Σ_d w_d dt^{1-2d} A_dᵀA_d, so Φ = ½ Σ_j q̃_jᵀ F q̃_j for the full trajectory."""
    dt = 1.0 / (num_waypoints - 1)
    f = np.zeros((num_waypoints, num_waypoints))
    for d, w in enumerate(weights, start=1):
        a = np_diff_matrix(num_waypoints, d)
        f += w * dt ** (1 - 2 * d) * a.T @ a
    return f


def dense_terms(num_waypoints, weights, start, goal):
    """Reference K (n, n), b (n, dof), c from F split into interior and endpoint blocks."""
    f = dense_full_metric(num_waypoints, weights)
    ends = np.stack([start, goal])  # (2, dof)
    k = f[1:-1, 1:-1]
    b = f[1:-1][:, [0, -1]] @ ends
    c = 0.5 * np.sum(ends * (f[[0, -1]][:, [0, -1]] @ ends))
    return k, b, c


def dense_from_lower_bands(ab):
    bw1, n = ab.shape
    k = np.zeros((n, n))
    for i in range(bw1):
        for j in range(n - i):
            k[j + i, j] = ab[i, j]
            k[j, j + i] = ab[i, j]
    return k


def test_difference_matrix_matches_np_diff():
    for order in (1, 2, 3):
        np.testing.assert_array_equal(difference_matrix(9, order), np_diff_matrix(9, order))


@pytest.mark.parametrize("weights", WEIGHT_CASES)
@pytest.mark.parametrize("num_waypoints", [5, 16])
def test_k_b_c_match_dense_reference(weights, num_waypoints):
    rng = np.random.default_rng(num_waypoints)
    start, goal = rng.normal(size=3), rng.normal(size=3)
    k_ab, b, c = metric(num_waypoints, jnp.asarray(weights), jnp.asarray(start), jnp.asarray(goal))
    k_ref, b_ref, c_ref = dense_terms(num_waypoints, weights, start, goal)
    assert k_ab.shape == (len(weights) + 1, num_waypoints - 2)
    k = dense_from_lower_bands(np.asarray(k_ab))
    scale = np.abs(k_ref).max()
    np.testing.assert_allclose(k, k_ref, rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_allclose(b, b_ref, rtol=1e-12, atol=1e-12 * np.abs(b_ref).max())
    np.testing.assert_allclose(c, c_ref, rtol=1e-12)
    # Nothing outside the band is lost: the reference K has no entries past bandwidth D.
    bw = len(weights)
    assert np.all(np.tril(k_ref, -bw - 1) == 0)


def test_acceleration_k_is_pentadiagonal_not_tridiagonal():
    num_waypoints = 12
    k_ab, _, _ = metric(num_waypoints, jnp.asarray([0.0, 1.0]), jnp.zeros(2), jnp.ones(2))
    k = dense_from_lower_bands(np.asarray(k_ab))
    dt = 1.0 / (num_waypoints - 1)
    # Interior rows of AᵀA for the second difference: [1, -4, 6, -4, 1] / dt³.
    np.testing.assert_allclose(k[5, 3:8] * dt**3, [1.0, -4.0, 6.0, -4.0, 1.0], rtol=1e-12)
    assert np.all(np.abs(np.diagonal(k, -2)) > 0)  # second off-diagonal present
    assert np.all(np.tril(k, -3) == 0)
    # Velocity alone is tridiagonal [-1, 2, -1] / dt.
    kv_ab, _, _ = metric(num_waypoints, jnp.asarray([1.0]), jnp.zeros(2), jnp.ones(2))
    kv = dense_from_lower_bands(np.asarray(kv_ab))
    np.testing.assert_allclose(kv[5, 4:7] * dt, [-1.0, 2.0, -1.0], rtol=1e-12)


@pytest.mark.parametrize("weights", WEIGHT_CASES)
def test_quadratic_form_equals_direct_cost(weights):
    rng = np.random.default_rng(1)
    num_waypoints, dof = 14, 3
    w = jnp.asarray(weights)
    for _ in range(3):
        traj = rng.normal(size=(num_waypoints, dof))
        k_ab, b, c = metric(num_waypoints, w, jnp.asarray(traj[0]), jnp.asarray(traj[-1]))
        quad = cost_quad(jnp.asarray(traj[1:-1]), k_ab, b, c)
        direct = cost_direct(jnp.asarray(traj), w)
        # Third, fully independent reference: explicit finite differences in NumPy.
        dt = 1.0 / (num_waypoints - 1)
        ref = sum(
            0.5 * wd * dt ** (1 - 2 * d) * np.sum(np.diff(traj, n=d, axis=0) ** 2)
            for d, wd in enumerate(weights, start=1)
        )
        np.testing.assert_allclose(direct, ref, rtol=1e-12)
        np.testing.assert_allclose(quad, ref, rtol=1e-10)


@partial(jax.jit, static_argnums=2)
def _grads(traj, weights, num_waypoints):
    k_ab, b, c = smoothness_metric(num_waypoints, weights, traj[0], traj[-1])
    q = traj[1:-1]

    def direct_of_interior(qi):
        return smoothness_cost_direct(jnp.concatenate([traj[:1], qi, traj[-1:]]), weights)

    from chomp_jax.linalg import banded_matvec

    return banded_matvec(k_ab, q) + b, jax.grad(direct_of_interior)(q)


@pytest.mark.parametrize("weights", [(0.0, 1.0), (0.3, 1.0, 0.2)])
def test_gradient_is_kq_plus_b(weights):
    rng = np.random.default_rng(2)
    num_waypoints, dof = 10, 2
    traj = rng.normal(size=(num_waypoints, dof))
    w = jnp.asarray(weights)
    analytic, autodiff = _grads(jnp.asarray(traj), w, num_waypoints)
    scale = np.abs(autodiff).max()
    np.testing.assert_allclose(analytic, autodiff, rtol=1e-10, atol=1e-10 * scale)
    # Central finite differences of the NumPy reference cost.
    dt = 1.0 / (num_waypoints - 1)

    def ref_cost(x):
        return sum(
            0.5 * wd * dt ** (1 - 2 * d) * np.sum(np.diff(x, n=d, axis=0) ** 2)
            for d, wd in enumerate(weights, start=1)
        )

    h = 1e-6
    fd = np.zeros((num_waypoints - 2, dof))
    for t in range(num_waypoints - 2):
        for j in range(dof):
            xp, xm = traj.copy(), traj.copy()
            xp[t + 1, j] += h
            xm[t + 1, j] -= h
            fd[t, j] = (ref_cost(xp) - ref_cost(xm)) / (2 * h)
    np.testing.assert_allclose(analytic, fd, rtol=1e-6, atol=1e-6 * scale)


@pytest.mark.parametrize("weights", [(0.0, 1.0), (1.0,), (0.3, 1.0, 0.2)])
def test_minimiser_with_fixed_endpoints_is_straight_line(weights):
    num_waypoints = 20
    start, goal = np.array([-1.0, 0.5, 2.0]), np.array([1.0, -0.3, 0.0])
    k_ab, b, c = metric(num_waypoints, jnp.asarray(weights), jnp.asarray(start), jnp.asarray(goal))
    k = dense_from_lower_bands(np.asarray(k_ab))
    q_star = np.linalg.solve(k, -np.asarray(b))
    s = np.linspace(0.0, 1.0, num_waypoints)[:, None]
    line = (1 - s) * start + s * goal
    np.testing.assert_allclose(q_star, line[1:-1], rtol=1e-9, atol=1e-9)
    if weights[0] == 0.0:
        # Acceleration (and jerk) of a straight line vanish: the minimum cost is 0.
        np.testing.assert_allclose(cost_quad(jnp.asarray(line[1:-1]), k_ab, b, c), 0.0, atol=1e-9)


def test_cost_independent_of_resolution():
    """The dt scaling makes Φ a Riemann sum of ∫‖ξ''‖²: it converges as T grows."""
    w = jnp.asarray([0.0, 1.0])
    vals = []
    for num_waypoints in (33, 65):
        s = np.linspace(0.0, 1.0, num_waypoints)
        traj = np.stack([np.sin(np.pi * s), s], axis=1)  # ∫(π² sin πs)² ds = π⁴/2
        vals.append(float(cost_direct(jnp.asarray(traj), w)))
    np.testing.assert_allclose(vals, 0.5 * np.pi**4 / 2, rtol=1e-2)


@pytest.mark.parametrize("num_waypoints", [16, 32, 64])
@pytest.mark.parametrize("weights", [(0.0, 1.0), (0.0, 1.0, 1.0), (0.5, 1.0, 0.2)])
def test_metric_factor_is_backward_stable_in_float32(num_waypoints, weights):
    # K with a jerk term is too ill-conditioned for a float32 Cholesky of K (NaN from
    # T ≈ 24); the factor from a QR of K's square root reproduces K to float32 rounding.
    from chomp_jax.planners.metric import make_metric

    m = make_metric(num_waypoints, jnp.asarray(weights, jnp.float32), jnp.zeros(3, jnp.float32),
                    jnp.ones(3, jnp.float32))
    assert m.chol.dtype == jnp.float32
    n = num_waypoints - 2
    dense_k = sum(w * (num_waypoints - 1) ** (2 * d - 1)
                  * (difference_matrix(num_waypoints, d).T
                     @ difference_matrix(num_waypoints, d))[1:-1, 1:-1]
                  for d, w in enumerate(weights, start=1))
    ab = np.asarray(m.chol, np.float64)
    low = np.zeros((n, n))
    for off in range(ab.shape[0]):
        low[np.arange(off, n), np.arange(n - off)] = ab[off, : n - off]
    assert np.all(np.isfinite(ab)) and np.all(np.diag(low) > 0)
    assert np.max(np.abs(low @ low.T - dense_k)) <= 1e-6 * np.max(np.abs(dense_k))
