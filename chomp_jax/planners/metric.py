"""Pieces shared by CHOMP and STOMP: the factored metric and smooth joint-limit handling."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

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


def smooth_limit_correction(
    q: jax.Array, kinv: jax.Array, lower: jax.Array, upper: jax.Array, num_passes: int = 8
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

    Args:
      q: (n, dof) interior waypoints.
      kinv: (n, n) K⁻¹ (``Metric.kinv``).
      lower: (dof,) limits (−inf allowed).
      upper: (dof,) limits (+inf allowed).
      num_passes: static number of correction passes.

    Returns:
      (n, dof) corrected waypoints.
    """
    span = jnp.where(jnp.isfinite(upper - lower), upper - lower, 0.0)
    margin = 1e-6 * span
    lo, hi = lower + margin, upper - margin
    cols = jnp.arange(q.shape[1])

    def violates(q):
        return jnp.any((q < lo) | (q > hi))

    def one_pass(carry):
        q, i = carry
        viol = q - jnp.clip(q, lo, hi)  # (n, dof); zero where inside
        t_star = jnp.argmax(jnp.abs(viol), axis=0)  # (dof,)
        v = viol[t_star, cols]  # (dof,)
        bump = kinv[:, t_star]  # (n, dof): column j is K⁻¹ e_{t*_j}
        peak = bump[t_star, cols]
        return q - bump * (v / peak)[None, :], i + 1

    q, _ = jax.lax.while_loop(
        lambda c: (c[1] < num_passes) & violates(c[0]), one_pass, (q, jnp.asarray(0, jnp.int32))
    )
    return jnp.clip(q, lower, upper)
