"""A C² cubic spline through a trajectory's waypoints: the curve that is checked and timed.

The planner returns T waypoints on s ∈ [0, 1]. Executing the straight segments between them
means stopping at every corner; the interpolating cubic spline through the same waypoints
is C² (continuous velocity and acceleration along the path), so a time parameterization can
keep moving through the waypoints. The fine check validates the spline's dense samples
(``spline_points``) and the time parameterization follows the same curve
(``chomp_jax.timing.time_parameterize``), so the executed motion is the checked motion.

Choice of spline: the *natural* interpolating cubic (q'' = 0 at both ends) on the planner's
own knots s_k = k / (T − 1) (``knots="uniform"``, default) or on normalised cumulative chord
length (``knots="chord"``). It passes through every waypoint exactly, is the minimiser of
∫‖q''(s)‖² ds among interpolating C² curves (the continuous form of CHOMP's acceleration
smoothness term), and costs one tridiagonal solve. Zero velocity at the endpoints comes from
the time scaling (ṡ = 0), not from the geometry: a clamped spline (q' = 0 at the ends) would
only slow the start (``bc="clamped"`` is offered for comparison).

References:
  C. de Boor, *A Practical Guide to Splines*, ch. IV (cubic spline interpolation).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.lax.linalg import tridiagonal_solve

KNOTS = ("uniform", "chord")
BCS = ("natural", "clamped")


class CubicSpline(NamedTuple):
    """A piecewise cubic q(s) on knots 0 = s_0 < ... < s_{T-1} = 1 (a pytree).

    On segment k, with h = s - s_k: q(s) = c0_k + c1_k h + c2_k h² + c3_k h³.

    Attributes:
      knots: (T,) increasing knots, first 0, last 1.
      coeffs: (T-1, 4, dof) polynomial coefficients c0..c3 of each segment.
    """

    knots: jax.Array
    coeffs: jax.Array


def fit_spline(waypoints: jax.Array, knots: str = "uniform", bc: str = "natural") -> CubicSpline:
    """The interpolating C² cubic spline through the waypoints.

    Pure JAX: jittable, vmappable over a leading batch axis of ``waypoints`` (``jax.vmap``)
    and differentiable.

    Args:
      waypoints: (T, dof) configurations, T ≥ 2, start and goal included.
      knots: static; ``"uniform"`` (s_k = k / (T-1), the planner's parameter) or
        ``"chord"`` (normalised cumulative Euclidean chord length, floored at 1e-3 of the
        uniform spacing so repeated waypoints stay distinct).
      bc: static; ``"natural"`` (q''(0) = q''(1) = 0) or ``"clamped"`` (q'(0) = q'(1) = 0).

    Returns:
      The ``CubicSpline``; ``spline_eval(spline, spline.knots)`` equals ``waypoints``.
    """
    if knots not in KNOTS:
        raise ValueError(f"knots: expected one of {KNOTS}, got {knots!r}")
    if bc not in BCS:
        raise ValueError(f"bc: expected one of {BCS}, got {bc!r}")
    y = jnp.asarray(waypoints)
    if y.ndim != 2 or y.shape[0] < 2:
        raise ValueError(f"waypoints: expected (T >= 2, dof), got shape {y.shape}")
    if not jnp.issubdtype(y.dtype, jnp.floating):
        y = y.astype(jnp.result_type(float))
    n = y.shape[0]
    if knots == "uniform":
        h = jnp.full((n - 1,), 1.0 / (n - 1), y.dtype)
    else:
        chord = jnp.sqrt(jnp.sum(jnp.diff(y, axis=0) ** 2, axis=-1))
        total = jnp.sum(chord)
        floor = 1e-3 * jnp.maximum(total, 1e-12) / (n - 1)
        chord = jnp.maximum(chord, floor)
        h = chord / jnp.sum(chord)
    s = jnp.concatenate([jnp.zeros((1,), y.dtype), jnp.cumsum(h)])
    s = s.at[-1].set(1.0)
    slope = jnp.diff(y, axis=0) / h[:, None]  # (T-1, dof)

    # Second derivatives m_k: h_{k-1} m_{k-1} + 2 (h_{k-1} + h_k) m_k + h_k m_{k+1}
    #   = 6 (slope_k - slope_{k-1}) inside; the boundary rows depend on bc.
    zero = jnp.zeros((1,), y.dtype)
    diag_in = 2.0 * (h[:-1] + h[1:])
    rhs_in = 6.0 * (slope[1:] - slope[:-1])
    if bc == "natural":
        d = jnp.concatenate([jnp.ones((1,), y.dtype), diag_in, jnp.ones((1,), y.dtype)])
        dl = jnp.concatenate([zero, h[:-1], zero])
        du = jnp.concatenate([zero, h[1:], zero])
        rhs = jnp.concatenate([jnp.zeros((1, y.shape[1]), y.dtype), rhs_in,
                               jnp.zeros((1, y.shape[1]), y.dtype)])
    else:  # clamped: q'(0) = q'(1) = 0
        d = jnp.concatenate([2.0 * h[:1], diag_in, 2.0 * h[-1:]])
        dl = jnp.concatenate([zero, h])
        du = jnp.concatenate([h, zero])
        rhs = jnp.concatenate([6.0 * slope[:1], rhs_in, -6.0 * slope[-1:]])
    if n == 2 and bc == "natural":
        m = jnp.zeros_like(y)
    else:
        m = tridiagonal_solve(dl, d, du, rhs)  # (T, dof)
    hh = h[:, None]
    c0 = y[:-1]
    c1 = slope - hh * (2.0 * m[:-1] + m[1:]) / 6.0
    c2 = 0.5 * m[:-1]
    c3 = (m[1:] - m[:-1]) / (6.0 * hh)
    return CubicSpline(s, jnp.stack([c0, c1, c2, c3], axis=1))


def spline_eval(spline: CubicSpline, s: jax.Array, order: int = 0) -> jax.Array:
    """The spline or one of its derivatives d^order q / ds^order at path parameters s.

    Args:
      spline: a ``CubicSpline`` (unbatched).
      s: (...) path parameters; clipped to [0, 1].
      order: static derivative order 0..3 (3 is piecewise constant, taken from the right at
        a knot).

    Returns:
      (..., dof) values.
    """
    if order not in (0, 1, 2, 3):
        raise ValueError(f"order: expected 0..3, got {order}")
    knots, coeffs = spline
    s = jnp.clip(jnp.asarray(s, knots.dtype), 0.0, 1.0)
    seg = _segment(knots, s)
    h = (s - knots[seg])[..., None]
    c = coeffs[seg]  # (..., 4, dof)
    c0, c1, c2, c3 = c[..., 0, :], c[..., 1, :], c[..., 2, :], c[..., 3, :]
    if order == 0:
        return c0 + h * (c1 + h * (c2 + h * c3))
    if order == 1:
        return c1 + h * (2.0 * c2 + 3.0 * h * c3)
    if order == 2:
        return 2.0 * c2 + 6.0 * h * c3
    return 6.0 * c3 + 0.0 * h


def spline_derivatives(spline: CubicSpline, s: jax.Array) -> jax.Array:
    """The spline and its first three derivatives at path parameters s (one segment lookup).

    Args:
      spline: a ``CubicSpline`` (unbatched).
      s: (...) path parameters; clipped to [0, 1].

    Returns:
      (4, ..., dof): q, dq/ds, d²q/ds², d³q/ds³.
    """
    knots, coeffs = spline
    s = jnp.clip(jnp.asarray(s, knots.dtype), 0.0, 1.0)
    seg = _segment(knots, s)
    h = (s - knots[seg])[..., None]
    c = coeffs[seg]
    c0, c1, c2, c3 = c[..., 0, :], c[..., 1, :], c[..., 2, :], c[..., 3, :]
    return jnp.stack([
        c0 + h * (c1 + h * (c2 + h * c3)),
        c1 + h * (2.0 * c2 + 3.0 * h * c3),
        2.0 * c2 + 6.0 * h * c3,
        6.0 * c3 + 0.0 * h,
    ])


def _segment(knots: jax.Array, s: jax.Array) -> jax.Array:
    """Index k of the segment holding each s: s_k <= s < s_{k+1} (the last holds s = 1)."""
    seg = jnp.searchsorted(knots, s, side="right", method="compare_all") - 1
    return jnp.clip(seg, 0, knots.shape[0] - 2)


def spline_points(
    waypoints: jax.Array,
    num_points: int,
    spacing: str = "uniform",
    knots: str = "uniform",
    bc: str = "natural",
) -> tuple[jax.Array, jax.Array]:
    """Dense samples of the spline through the waypoints, for the fine check.

    With ``spacing="uniform"`` the samples are at s = i / (num_points - 1); when
    (num_points - 1) is a multiple of (T - 1) and ``knots="uniform"``, every waypoint is
    one of the samples; the first and last samples are the first and last waypoints exactly.
    With ``spacing="arclength"`` consecutive samples are (nearly)
    equally far apart in the max-norm over joints (the fine check's measure: the largest
    per-joint step), found on a grid of 8 · ``num_points`` path parameters and evaluated exactly
    on the spline. Either way every sample lies on the curve ``time_parameterize`` follows.

    Args:
      waypoints: (T, dof) configurations (vmap for a batch).
      num_points: static number N ≥ 2 of samples, endpoints included.
      spacing: static; ``"uniform"`` in s, or ``"arclength"`` (max-norm).
      knots: static knot choice of ``fit_spline``.
      bc: static boundary condition of ``fit_spline``.

    Returns:
      ``(points, s)``: (N, dof) configurations on the spline and their (N,) path
      parameters (increasing, from 0 to 1).
    """
    if num_points < 2:
        raise ValueError(f"num_points: expected >= 2, got {num_points}")
    if spacing not in ("uniform", "arclength"):
        raise ValueError(f"spacing: expected 'uniform' or 'arclength', got {spacing!r}")
    spline = fit_spline(waypoints, knots=knots, bc=bc)
    dtype = spline.knots.dtype
    if spacing == "uniform":
        s = jnp.linspace(0.0, 1.0, num_points, dtype=dtype)
    else:
        fine = jnp.linspace(0.0, 1.0, 8 * (num_points - 1) + 1, dtype=dtype)
        q = spline_eval(spline, fine)
        step = jnp.max(jnp.abs(jnp.diff(q, axis=0)), axis=-1)
        arc = jnp.concatenate([jnp.zeros((1,), dtype), jnp.cumsum(step)])
        total = arc[-1]
        target = jnp.linspace(0.0, 1.0, num_points, dtype=dtype) * total
        s = jnp.where(total > 0, jnp.interp(target, arc, fine),
                      jnp.linspace(0.0, 1.0, num_points, dtype=dtype))
        s = s.at[0].set(0.0).at[-1].set(1.0)
    points = spline_eval(spline, s)
    # The ends are the waypoints bit for bit (the fine check compares them exactly).
    y = jnp.asarray(waypoints, points.dtype)
    return points.at[0].set(y[0]).at[-1].set(y[-1]), s
