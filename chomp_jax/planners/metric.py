"""Pieces shared by CHOMP and STOMP: the factored metric and smooth joint-limit handling."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.linalg import cho_solve_banded
from chomp_jax.smoothness import difference_matrix, smoothness_metric


class Metric(NamedTuple):
    """Smoothness metric of one problem, factored once.

    Attributes:
      k_ab: (bw + 1, n) K in lower banded storage.
      chol: (bw + 1, n) banded Cholesky factor L of K.
      b: (n, dof) endpoint term.
      c: () constant term.
      kinv: (n, n) K⁻¹, from n banded solves against the identity (O(n² bw), once per
        problem). Updates never use it (they are two banded triangular solves); its columns
        are the smooth bumps of the joint-limit correction, and its diagonal and column
        maxima normalise STOMP's noise and smoothing matrix.
    """

    k_ab: jax.Array
    chol: jax.Array
    b: jax.Array
    c: jax.Array
    kinv: jax.Array


def make_metric(num_waypoints: int, weights, start, goal) -> Metric:
    """Build and factor the smoothness metric (see ``smoothness.smoothness_metric``).

    The banded Cholesky factor L of K (K = L Lᵀ, lower banded storage as
    ``linalg.cholesky_banded`` returns it) is computed from K's square root instead of K:
    K = Σ_d w_d dt^{1−2d} A_dᵀA_d (interior columns) = DᵀD with D the stacked, scaled
    difference operators, and the R of a QR factorization of D is Lᵀ (rows signed so the
    diagonal is positive). QR of D is backward stable with cond(D) = √cond(K), where a
    Cholesky of K sees cond(K) itself: with a jerk term K's condition number grows as n⁶
    and passes 1/eps of float32 at a few tens of waypoints (a NaN factor), while the QR
    factor stays accurate. D is dense ((Σ_d (T − d)) × n, built once per problem); the
    solves with L stay banded (``linalg.cho_solve_banded``).
    """
    weights = jnp.asarray(weights)
    k_ab, b, c = smoothness_metric(num_waypoints, weights, start, goal)
    chol = _factor_from_root(num_waypoints, weights, k_ab)
    kinv = cho_solve_banded(chol, jnp.eye(k_ab.shape[1], dtype=k_ab.dtype))
    return Metric(k_ab, chol, b, c, kinv)


def _factor_from_root(num_waypoints: int, weights: jax.Array, k_ab: jax.Array) -> jax.Array:
    """Lower banded Cholesky factor of K from a QR of its square root D (``make_metric``)."""
    dtype = k_ab.dtype
    bw, n = k_ab.shape[0] - 1, k_ab.shape[1]
    dt = 1.0 / (num_waypoints - 1)
    rows = []
    for d in range(1, weights.shape[0] + 1):
        if num_waypoints - d <= 0:
            continue
        a = jnp.asarray(difference_matrix(num_waypoints, d)[:, 1:-1], dtype)
        rows.append(jnp.sqrt(weights[d - 1] * dt ** (1 - 2 * d)).astype(dtype) * a)
    r = jnp.linalg.qr(jnp.concatenate(rows, axis=0), mode="r")[:n]  # (n, n), K = RᵀR
    r = r * jnp.where(jnp.diagonal(r) < 0, -1.0, 1.0).astype(dtype)[:, None]
    j = jnp.arange(n)
    bands = [jnp.where(j + off < n, r[j, jnp.minimum(j + off, n - 1)], 0.0)
             for off in range(bw + 1)]
    return jnp.stack(bands).astype(dtype)  # ab[off, j] = L[j + off, j] = R[j, j + off]


SPLINE_LIMIT_FRACTIONS = (0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875)
"""Points of every segment (as fractions of it) at which ``smooth_limit_correction`` also
keeps the natural C² spline through the waypoints inside the limits when it is given the
endpoints: that spline is the curve the fine check validates, and it overshoots a limit
between two waypoints that lie on it (its largest excursion on a segment lies near these
points)."""

SPLINE_LIMIT_MARGIN = 1e-4
"""Share of a joint's range by which ``smooth_limit_correction`` keeps the spline's points
at ``SPLINE_LIMIT_FRACTIONS`` inside its limits (the waypoints keep 1e-6 of it): the spline
can still rise slightly between those points, and the fine check allows nothing beyond a
limit."""


def spline_sample_map(num_waypoints: int, fractions=SPLINE_LIMIT_FRACTIONS) -> np.ndarray:
    """(M, T) linear map from the T waypoints to the spline's values between them.

    Row ``k · len(fractions) + i`` is the natural cubic spline on uniform knots
    s_j = j / (T − 1) (``chomp_jax.timing.fit_spline``, the fine check's curve) at
    s = (k + fractions[i]) / (T − 1): the spline is linear in the waypoints, so the values
    are ``map @ waypoints``. Built with SciPy (``CubicSpline``, ``bc_type="natural"``) on
    the host, at trace time.
    """
    from scipy.interpolate import CubicSpline

    knots = np.linspace(0.0, 1.0, num_waypoints)
    s = (np.arange(num_waypoints - 1)[:, None] + np.asarray(fractions)[None, :]).ravel()
    return CubicSpline(knots, np.eye(num_waypoints), bc_type="natural")(s / (num_waypoints - 1))


def smooth_limit_correction(
    q: jax.Array, kinv: jax.Array, lower: jax.Array, upper: jax.Array, num_passes: int = 8,
    start: jax.Array | None = None, goal: jax.Array | None = None,
) -> jax.Array:
    """Bring waypoints inside joint limits by adding smooth K⁻¹ bumps (not by clipping).

    As CHOMP (Zucker et al. 2013, §3.3) and MoveIt's ``handleJointLimits``: for each joint,
    take the waypoint with the largest violation, and subtract the column of K⁻¹ through it,
    scaled so that waypoint lands on the limit; the bump is the smoothest deformation that
    moves that waypoint. Repeated up to ``num_passes`` times, stopping as soon as no
    waypoint violates (a pass without violation is exactly the identity, so stopping early
    changes no result; under ``jax.vmap`` the loop runs while any member violates, and a
    feasible batch — the usual case — costs one check instead of the passes); a final clip
    removes what is left (rounding-sized after the passes).

    With ``start`` and ``goal`` the points of the natural spline through the waypoints at
    ``SPLINE_LIMIT_FRACTIONS`` of every segment are corrected too (the spline is the curve
    the fine check validates; it overshoots a limit between waypoints that lie on it): each
    is a fixed linear combination aᵀ[start; q; goal] of the waypoints
    (``spline_sample_map``), and the smoothest deformation that moves it is K⁻¹a (over the
    interior waypoints), scaled so that the point lands on the limit. For a waypoint, a is
    a unit vector and the bump is the column of K⁻¹ above.

    Args:
      q: (n, dof) interior waypoints.
      kinv: (n, n) K⁻¹ (``Metric.kinv``).
      lower: (dof,) limits (−inf allowed).
      upper: (dof,) limits (+inf allowed).
      num_passes: static number of correction passes.
      start: optional (dof,) first waypoint (with ``goal``: correct the spline too).
      goal: optional (dof,) last waypoint.

    Returns:
      (n, dof) corrected waypoints.
    """
    span = jnp.where(jnp.isfinite(upper - lower), upper - lower, 0.0)
    cols = jnp.arange(q.shape[1])
    n = q.shape[0]
    margin = jnp.broadcast_to(1e-6 * span, (n, q.shape[1]))
    if start is None or goal is None:
        rows = jnp.eye(n, dtype=q.dtype)  # the waypoints themselves
        offset = jnp.zeros((n, q.shape[1]), q.dtype)
    else:
        smap = jnp.asarray(spline_sample_map(n + 2), q.dtype)  # (M, n + 2)
        rows = jnp.concatenate([jnp.eye(n, dtype=q.dtype), smap[:, 1:-1]])  # (n + M, n)
        offset = jnp.concatenate([
            jnp.zeros((n, q.shape[1]), q.dtype),
            smap[:, :1] * start[None, :] + smap[:, -1:] * goal[None, :]])
        margin = jnp.concatenate([
            margin, jnp.broadcast_to(SPLINE_LIMIT_MARGIN * span, (smap.shape[0], q.shape[1]))])
    lo, hi = lower + margin, upper - margin  # (R, dof)
    bumps = rows @ kinv  # (R, n): row r is (K⁻¹ a_r)ᵀ, the bump that moves point r
    peaks = jnp.sum(bumps * rows, axis=1)  # (R,): a_rᵀ K⁻¹ a_r, how far point r moves

    def points(q):
        return rows @ q + offset

    def violates(q):
        p = points(q)
        return jnp.any((p < lo) | (p > hi))

    def one_pass(carry):
        q, i = carry
        p = points(q)
        viol = p - jnp.clip(p, lo, hi)  # (R, dof); zero where inside
        r_star = jnp.argmax(jnp.abs(viol), axis=0)  # (dof,)
        v = viol[r_star, cols]  # (dof,)
        return q - bumps[r_star].T * (v / peaks[r_star])[None, :], i + 1

    q, _ = jax.lax.while_loop(
        lambda c: (c[1] < num_passes) & violates(c[0]), one_pass, (q, jnp.asarray(0, jnp.int32))
    )
    return jnp.clip(q, lower, upper)
