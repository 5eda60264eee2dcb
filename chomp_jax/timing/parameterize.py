"""Time parameterization under velocity, acceleration and jerk limits, jitted and batched.

``time_parameterize(path, limits, dt)`` maps one geometric path q(s), s ∈ [0, 1] (the C²
cubic spline through a planner's waypoints, ``chomp_jax.timing.spline``) to a timed
trajectory q(t) = q(s(t)) sampled at the control period dt. The path is never changed: every
sample is the spline evaluated at some s. It is pure JAX with fixed shapes (``lax.scan``, no
Python loop over traced values), so ``jax.vmap`` times thousands of paths in one call.

Method, in three stages:

1. **Time-optimal parameterization under velocity and acceleration limits** (TOPP by
   reachability analysis, Pham & Pham 2018). On a grid s_0 < ... < s_{M-1} (``grid`` points
   per spline segment, so the spline knots are grid points) the state is x = ṡ² and the
   control u = s̈, constant on each grid interval: x_{i+1} = x_i + 2 Δ_i u_i. The limits
   at s_i are linear in (u, x): |q'_j| √x ≤ v_j and |q'_j u + q''_j x| ≤ a_j. A backward pass
   computes the largest controllable x_i (from which the end can still be reached at rest),
   a 2-variable LP solved exactly by eliminating u (every lower bound on u against every
   upper bound); a forward pass from x_0 = 0 takes the largest admissible u_i. The result is
   the discrete time-optimal profile; s(t) is piecewise quadratic in t.
2. **Jerk limit by a moving-average (FIR) filter of ṡ(t)** (Biagiotti & Melchiorri 2012):
   ṡ_f(t) = (s(t) − s(t − w)) / w. The filtered profile keeps the same path, ends at rest
   with zero acceleration at both ends (ṡ = s̈ = 0), lasts exactly w longer, and bounds
   s⃛ by the jumps of s̈ divided by w. The first window is w₀ = 2 max_j a_j / j_j (the time
   to swing an acceleration limit to its opposite at the jerk limit); since the switching
   term q' s⃛ of the jerk scales as 1 / w, one refinement w₁ = w₀ · r_j (r_j: the jerk
   ratio found with w₀, clipped to [1/4, 4]) is verified too and the shorter motion kept.
   With an unbounded jerk, w = 0 and the profile is the TOPP one (the acceleration then
   jumps at the endpoints).
3. **Verification and uniform time scaling.** The exact derivatives of q(s_f(t)) (chain rule
   with the spline's q', q'', q''') are evaluated at every breakpoint of the piecewise
   profile and between consecutive ones; if a ratio |q̇|/v, |q̈|/a or |q⃛|/j exceeds
   ``1 − margin`` (discretization and filter effects), time is stretched uniformly by
   k = max(r_v, √r_a, ∛r_j) / (1 − margin), which divides velocity by k, acceleration by k²
   and jerk by k³. Finally the duration is rounded up to a whole number of control periods
   (a further stretch ≥ 1), so the last sample is the goal at rest.

References:
  H. Pham, Q.-C. Pham, "A New Approach to Time-Optimal Path Parameterization Based on
  Reachability Analysis", IEEE T-RO 34(3), 2018 (toppra).
  L. Biagiotti, C. Melchiorri, "FIR filters for online trajectory planning with time- and
  frequency-domain specifications", Control Engineering Practice 20(12), 2012.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.timing.limits import JointLimits
from chomp_jax.timing.spline import CubicSpline, fit_spline, spline_derivatives, spline_eval

STATUS_NAMES = ("ok", "too_long", "nonfinite", "unbounded")
"""Status codes of ``TimedTrajectory.status``: 0 ok; 1 the duration exceeds the sample buffer
(``num_samples``; the arrays hold its first part); 2 a NaN/inf in the path or limits;
3 the path moves a joint whose velocity or acceleration is unbounded in a direction nothing
else limits (no finite time-optimal duration)."""

_XMAX = 1e12  # cap on x = ṡ² (ṡ ≤ 1e6: a path of any real length in microseconds)


class TimedTrajectory(NamedTuple):
    """A timed trajectory at a fixed control period (a pytree; vmapped fields gain a batch axis).

    Arrays are padded to ``num_samples``: samples ``n < length`` are the motion (sample
    ``length - 1`` is at ``duration``, the goal at rest), later ones hold the goal at rest.

    Attributes:
      time: (S,) sample times n · dt.
      position: (S, dof) configurations, all on the path.
      velocity: (S, dof) joint velocities.
      acceleration: (S, dof) joint accelerations.
      jerk: (S, dof) joint jerks (piecewise continuous; the value just after a jump).
      length: () int32 number of valid samples, duration / dt + 1.
      duration: () motion time in seconds, a multiple of dt.
      peak_velocity: (dof,) max |q̇| over the motion (on the dense verification grid).
      peak_acceleration: (dof,) max |q̈|.
      peak_jerk: (dof,) max |q⃛|.
      velocity_ratio: (dof,) peak_velocity / limit (0 where the limit is unbounded).
      acceleration_ratio: (dof,) peak_acceleration / limit.
      jerk_ratio: (dof,) peak_jerk / limit.
      time_scale: () uniform stretch applied after the TOPP + filter stages (≥ 1).
      status: () int32 code, see ``STATUS_NAMES``.
      ok: () bool, status == 0.
    """

    time: jax.Array
    position: jax.Array
    velocity: jax.Array
    acceleration: jax.Array
    jerk: jax.Array
    length: jax.Array
    duration: jax.Array
    peak_velocity: jax.Array
    peak_acceleration: jax.Array
    peak_jerk: jax.Array
    velocity_ratio: jax.Array
    acceleration_ratio: jax.Array
    jerk_ratio: jax.Array
    time_scale: jax.Array
    status: jax.Array
    ok: jax.Array


class _Profile(NamedTuple):
    """The TOPP profile s(t): piecewise quadratic on the grid intervals."""

    t: jax.Array  # (M,) knot times
    s: jax.Array  # (M,) grid
    v: jax.Array  # (M,) ṡ at the knots
    u: jax.Array  # (M-1,) s̈ on each interval
    big_s: jax.Array  # (M,) ∫_0^t s dt' at the knots


def path_grid(spline: CubicSpline, per_segment: int) -> jax.Array:
    """The TOPP grid: ``per_segment`` equal steps on every spline segment.

    Args:
      spline: the path.
      per_segment: static number of grid intervals per spline segment.

    Returns:
      (M,) increasing path parameters, M = (T - 1) · per_segment + 1, knots included.
    """
    k = spline.knots
    frac = jnp.arange(per_segment, dtype=k.dtype) / per_segment
    inner = (k[:-1, None] + (k[1:] - k[:-1])[:, None] * frac[None, :]).reshape(-1)
    return jnp.concatenate([inner, k[-1:]])


def _topp(qd, qdd, s, vel, acc):
    """Discrete time-optimal x = ṡ² on the grid (backward reachability, forward greedy pass).

    The control u_i = s̈ on [s_i, s_{i+1}] must satisfy the acceleration limits at both
    ends of its interval, with x_i at s_i and x_{i+1} = x_i + 2 Δ_i u_i at s_{i+1} (toppra's
    "interpolation" discretization), so the limits hold at every grid point on either side.

    Args:
      qd: (M, dof) q'(s_i).
      qdd: (M, dof) q''(s_i).
      s: (M,) grid.
      vel: (dof,) velocity limits (inf allowed).
      acc: (dof,) acceleration limits (inf allowed).

    Returns:
      (x (M,), unbounded flag).
    """
    dtype = qd.dtype
    big = jnp.asarray(1e30, dtype)
    ds = jnp.diff(s)  # (M-1,)
    scale = jnp.maximum(jnp.max(jnp.abs(qd)), 1e-30)
    tiny = 1e3 * jnp.finfo(dtype).eps * scale
    moving = jnp.abs(qd) > tiny  # (M, dof): joints whose velocity depends on ṡ here
    # Acceleration rows per interval, |A u + B x_i| <= a: at s_i (A = q'_i, B = q''_i) and at
    # s_{i+1} (A = q'_{i+1} + 2 Δ_i q''_{i+1}, B = q''_{i+1}).
    a_rows = jnp.concatenate([qd[:-1], qd[1:] + 2.0 * ds[:, None] * qdd[1:]], axis=-1)
    b_rows = jnp.concatenate([qdd[:-1], qdd[1:]], axis=-1)  # (M-1, 2 dof)
    acc2 = jnp.concatenate([acc, acc])
    finite_a = jnp.isfinite(acc2)[None, :]
    has_u = jnp.abs(a_rows) > tiny
    use = has_u & finite_a
    safe_a = jnp.where(has_u, a_rows, 1.0)
    # u bounds of each row at x: alpha + beta x <= u <= gamma + beta x.
    alpha = jnp.where(use, -acc2 / jnp.abs(safe_a), -big)
    gamma = jnp.where(use, acc2 / jnp.abs(safe_a), big)
    beta = jnp.where(use, -b_rows / safe_a, 0.0)
    # x bounds without u: velocity at s_i, and rows whose u coefficient vanishes.
    xv = jnp.min(jnp.where(moving & jnp.isfinite(vel), vel**2 / jnp.where(moving, qd, 1.0) ** 2,
                           jnp.inf), axis=-1)  # (M,)
    ab = jnp.abs(b_rows)
    xa0 = jnp.min(jnp.where(~has_u & finite_a & (ab > 0), acc2 / jnp.where(ab > 0, ab, 1.0),
                            jnp.inf), axis=-1)  # (M-1,)
    # Row pairs (k lower, m upper): (beta_k - beta_m) x <= gamma_m - alpha_k.
    coef = beta[:, :, None] - beta[:, None, :]
    rhs = gamma[:, None, :] - alpha[:, :, None]
    pos = coef > 0
    xaa = jnp.min(jnp.where(pos, rhs / jnp.where(pos, coef, 1.0), jnp.inf), axis=(-2, -1))
    # With x + 2 Δ u >= 0 (u >= -x / (2 Δ)): (-1 / (2 Δ) - beta_m) x <= gamma_m.
    inv = 1.0 / (2.0 * ds)  # (M-1,)
    c1 = -inv[:, None] - beta
    b1 = jnp.min(jnp.where(c1 > 0, gamma / jnp.where(c1 > 0, c1, 1.0), jnp.inf), axis=-1)
    cap = jnp.minimum(jnp.minimum(xv[:-1], xa0), jnp.minimum(jnp.minimum(xaa, b1), _XMAX))
    # With x + 2 Δ u <= c_{i+1}: (beta_k + 1 / (2 Δ)) x <= c_{i+1} / (2 Δ) - alpha_k.
    c2 = beta + inv[:, None]
    pos2 = c2 > 0
    c2safe = jnp.where(pos2, c2, 1.0)

    def backward(c_next, xs):
        inv_i, alpha_i, c2_i, pos2_i, cap_i = xs
        b2 = (c_next * inv_i - alpha_i) / c2_i
        c = jnp.minimum(cap_i, jnp.min(jnp.where(pos2_i, b2, jnp.inf)))
        c = jnp.maximum(c, 0.0)
        return c, c

    _, c_head = jax.lax.scan(backward, jnp.zeros((), dtype), (inv, alpha, c2safe, pos2, cap),
                             reverse=True)
    c = jnp.concatenate([c_head, jnp.zeros((1,), dtype)])

    def forward(x, xs):
        inv_i, ds_i, gamma_i, beta_i, c_next = xs
        u = jnp.minimum(jnp.min(gamma_i + beta_i * x), (c_next - x) * inv_i)
        x_next = jnp.clip(x + 2.0 * ds_i * u, 0.0, c_next)
        return x_next, x_next

    _, x_tail = jax.lax.scan(forward, jnp.zeros((), dtype), (inv, ds, gamma, beta, c[1:]))
    x = jnp.concatenate([jnp.zeros((1,), dtype), x_tail])
    unbounded = jnp.any((c >= 0.5 * _XMAX) & jnp.any(moving, axis=-1))
    return x, unbounded


def _profile(x: jax.Array, s: jax.Array) -> _Profile:
    """Knot times and the piecewise-quadratic s(t) of a TOPP solution."""
    ds = jnp.diff(s)
    v = jnp.sqrt(jnp.maximum(x, 0.0))
    dt = 2.0 * ds / jnp.maximum(v[:-1] + v[1:], jnp.finfo(x.dtype).tiny)
    u = (v[1:] - v[:-1]) / jnp.where(dt > 0, dt, 1.0)
    t = jnp.concatenate([jnp.zeros((1,), x.dtype), jnp.cumsum(dt)])
    piece = s[:-1] * dt + 0.5 * v[:-1] * dt**2 + u * dt**3 / 6.0
    big_s = jnp.concatenate([jnp.zeros((1,), x.dtype), jnp.cumsum(piece)])
    return _Profile(t, s, v, u, big_s)


def _eval_profile(p: _Profile, t: jax.Array, index: jax.Array | None = None):
    """s, ṡ, s̈ and ∫s of the TOPP profile at times t.

    Args:
      p: the profile.
      t: (N,) times (any; before 0 the path is at its start, after D at its end).
      index: (N,) int piece whose polynomial is evaluated at t: interval 0..M-2, -1 before
        the start, M-1 after the end; default: the piece holding t. With t at an end of
        the given interval, the values are that interval's one-sided limits.

    Returns:
      s, ṡ, s̈, ∫_0^t s, each (N,).
    """
    dur = p.t[-1]
    last = p.t.shape[0] - 1
    if index is None:
        index = jnp.where(t < 0.0, -1, jnp.where(
            t > dur, last, jnp.searchsorted(p.t, jnp.clip(t, 0.0, dur), side="right") - 1))
    before, after = index < 0, index >= last
    i = jnp.clip(index, 0, last - 1)
    tau = jnp.clip(t, 0.0, dur) - p.t[i]
    s = p.s[i] + p.v[i] * tau + 0.5 * p.u[i] * tau**2
    sd = p.v[i] + p.u[i] * tau
    sdd = p.u[i]
    big = p.big_s[i] + p.s[i] * tau + 0.5 * p.v[i] * tau**2 + p.u[i] * tau**3 / 6.0
    s = jnp.where(before, 0.0, jnp.where(after, 1.0, s))
    sd = jnp.where(before | after, 0.0, sd)
    sdd = jnp.where(before | after, 0.0, sdd)
    big = jnp.where(before, 0.0, jnp.where(after, p.big_s[-1] + (t - dur), big))
    return s, sd, sdd, big


def _filtered(p: _Profile, w: jax.Array, t: jax.Array, index: tuple | None = None):
    """s, ṡ, s̈, s⃛ of the profile after a moving average of ṡ over a window w (0: none).

    ``index``: optional (pieces at t, pieces at t - w), as ``_eval_profile``'s.
    """
    i1, i0 = (None, None) if index is None else index
    s1, sd1, sdd1, big1 = _eval_profile(p, t, i1)
    s0, sd0, sdd0, big0 = _eval_profile(p, t - w, i0)
    wpos = w > 0
    ws = jnp.where(wpos, w, 1.0)
    s = jnp.where(wpos, (big1 - big0) / ws, s1)
    sd = jnp.where(wpos, (s1 - s0) / ws, sd1)
    sdd = jnp.where(wpos, (sd1 - sd0) / ws, sdd1)
    sddd = jnp.where(wpos, (sdd1 - sdd0) / ws, 0.0)
    s = jnp.where(t >= p.t[-1] + w, 1.0, jnp.where(t <= 0.0, 0.0, jnp.clip(s, 0.0, 1.0)))
    return s, sd, sdd, sddd


def _joint_derivatives(spline: CubicSpline, s, sd, sdd, sddd):
    """q, q̇, q̈, q⃛ of q(s(t)) by the chain rule, (N, dof) each."""
    q, d1, d2, d3 = spline_derivatives(spline, s)
    sd, sdd, sddd = sd[:, None], sdd[:, None], sddd[:, None]
    qd = d1 * sd
    qdd = d2 * sd**2 + d1 * sdd
    qddd = d3 * sd**3 + 3.0 * d2 * sd * sdd + d1 * sddd
    return q, qd, qdd, qddd


def _ratio(peak, limit):
    return jnp.where(jnp.isfinite(limit), peak / limit, 0.0)


def _check_concrete_limits(limits: JointLimits) -> None:
    """Eager errors for limits that are concrete (skipped under tracing)."""
    try:
        vel, acc, jerk = (np.asarray(x) for x in (limits.velocity, limits.acceleration,
                                                   limits.jerk))
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        return
    for kind, a in (("velocity", vel), ("acceleration", acc), ("jerk", jerk)):
        if np.any(np.isnan(a)) or np.any(a <= 0):
            raise ValueError(f"limits.{kind}: must be positive (inf: unbounded), got {a}")


def time_parameterize(
    path: jax.Array | CubicSpline,
    limits: JointLimits,
    dt: float = 0.01,
    *,
    max_duration: float = 10.0,
    num_samples: int | None = None,
    grid: int = 32,
    margin: float = 1e-3,
    jerk_window: float | None = None,
    knots: str = "uniform",
    bc: str = "natural",
) -> TimedTrajectory:
    """Time one path under velocity, acceleration and jerk limits (module docstring: method).

    Jittable (``dt``, ``max_duration``, ``num_samples``, ``grid``, ``knots`` and ``bc`` are
    static) and vmappable: ``jax.vmap(time_parameterize, in_axes=(0, None))(paths, limits)``
    times a batch in one call (a vmapped call's arrays gain a leading batch axis).

    Args:
      path: (T, dof) waypoints (the spline ``fit_spline(path, knots, bc)`` through them is
        timed, the curve ``spline_points`` samples for the fine check), or a ``CubicSpline``.
      limits: ``JointLimits`` of dof joints. Velocity and acceleration must bound the motion
        (a joint may be unbounded if others limit the path there); jerk may be ``inf``
        (off).
      dt: static control period in seconds (default 0.01; 0.001 works).
      max_duration: static length of the sample buffer in seconds, used when
        ``num_samples`` is None: S = round(max_duration / dt) + 1.
      num_samples: static number S of output samples (overrides ``max_duration``).
      grid: static TOPP grid intervals per spline segment (M = (T - 1) · grid + 1 points).
      margin: the verified peaks are scaled to at most (1 - margin) of each limit.
      jerk_window: the FIR filter length w in seconds, used as is; None: 2 max_j a_j / j_j
        and one refinement from the verified jerk (0 when the jerk is unbounded).
      knots: static knot choice of ``fit_spline`` (when ``path`` is waypoints).
      bc: static boundary condition of ``fit_spline`` (when ``path`` is waypoints).

    Returns:
      The ``TimedTrajectory``, endpoints at rest (zero velocity; zero acceleration too when
      the jerk is limited).

    Raises:
      ValueError: bad static arguments, or concrete limits that are not positive.
    """
    if not dt > 0:
        raise ValueError(f"dt: expected > 0, got {dt}")
    if num_samples is None:
        if not max_duration > 0:
            raise ValueError(f"max_duration: expected > 0, got {max_duration}")
        num_samples = int(round(max_duration / dt)) + 1
    if num_samples < 2:
        raise ValueError(f"num_samples: expected >= 2, got {num_samples}")
    if grid < 1:
        raise ValueError(f"grid: expected >= 1, got {grid}")
    _check_concrete_limits(limits)
    spline = path if isinstance(path, CubicSpline) else fit_spline(path, knots=knots, bc=bc)
    dtype = spline.coeffs.dtype
    if spline.coeffs.shape[-1] != limits.dof:
        raise ValueError(f"limits: {limits.dof} joints for a path of "
                         f"{spline.coeffs.shape[-1]} joints")
    vel = jnp.asarray(limits.velocity, dtype)
    acc = jnp.asarray(limits.acceleration, dtype)
    jrk = jnp.asarray(limits.jerk, dtype)

    # 1. TOPP on the grid.
    s = path_grid(spline, grid)
    x, unbounded = _topp(spline_eval(spline, s, 1), spline_eval(spline, s, 2), s, vel, acc)
    prof = _profile(x, s)

    # 2. FIR window for the jerk limit.
    if jerk_window is None:
        ratio = jnp.where(jnp.isfinite(jrk) & jnp.isfinite(acc), acc / jrk, 0.0)
        w0 = 2.0 * jnp.max(ratio)
    else:
        w0 = jnp.asarray(jerk_window, dtype)
    rho = 1.0 - margin

    # 3. Verify at every breakpoint and between consecutive ones, then scale time uniformly.
    def verify(w):
        # The filtered profile is one polynomial between consecutive breakpoints (the knot
        # times and the knot times + w): check each piece at both ends (one-sided) and middle.
        # The merge order gives each piece's interval at t and at t - w (no search).
        knots = jnp.concatenate([prof.t, prof.t + w])
        order = jnp.argsort(knots)
        events = knots[order]
        is_t = order < prof.t.shape[0]
        i1 = (jnp.cumsum(is_t) - 1)[:-1]
        i0 = (jnp.cumsum(~is_t) - 1)[:-1]
        mid = 0.5 * (events[1:] + events[:-1])
        checks = jnp.concatenate([events[:-1], mid, events[1:]])
        index = (jnp.tile(i1, 3), jnp.tile(i0, 3))
        _, qd, qdd, qddd = _joint_derivatives(spline, *_filtered(prof, w, checks, index))
        peaks = tuple(jnp.max(jnp.abs(a), axis=0) for a in (qd, qdd, qddd))
        rv, ra, rj = (jnp.max(_ratio(p, lim)) for p, lim in zip(peaks, (vel, acc, jrk),
                                                                   strict=True))
        k = jnp.maximum(1.0, jnp.maximum(jnp.maximum(rv / rho, jnp.sqrt(ra / rho)),
                                         jnp.cbrt(rj / rho)))
        return peaks, rj, k, k * (prof.t[-1] + w)

    # The switching term q' s⃛ of the jerk scales as 1 / w: one refinement of the window
    # from the first check's jerk ratio; the shorter of the two motions is kept.
    check0 = verify(w0)
    w1 = jnp.where(jerk_window is None, w0 * jnp.clip(check0[1] / rho, 0.25, 4.0), w0)
    check1 = verify(w1)
    take = check1[3] < check0[3]
    w = jnp.where(take, w1, w0)
    (pv, pa, pj), _, k, _ = jax.tree.map(lambda a, b: jnp.where(take, a, b), check1, check0)
    dur_f = prof.t[-1] + w
    steps = jnp.ceil(k * dur_f / dt - 1e-9)
    duration = steps * dt
    k = jnp.where(dur_f > 0, duration / jnp.where(dur_f > 0, dur_f, 1.0), 1.0)

    # 4. Samples at the control period.
    n = jnp.arange(num_samples)
    time = (n * dt).astype(dtype)
    q, qd_s, qdd_s, qddd_s = _joint_derivatives(spline, *_filtered(prof, w, time / k))
    moving = (time < duration)[:, None]
    # Start and goal exactly (the fine check compares endpoints bit for bit).
    if isinstance(path, CubicSpline):
        q_start = spline_eval(spline, jnp.zeros((), dtype))
        q_goal = spline_eval(spline, jnp.ones((), dtype))
    else:
        q_start, q_goal = jnp.asarray(path, dtype)[0], jnp.asarray(path, dtype)[-1]
    q = jnp.where(moving, q, q_goal).at[0].set(q_start)
    qd_s = jnp.where(moving, qd_s / k, 0.0)
    qdd_s = jnp.where(moving, qdd_s / k**2, 0.0)
    qddd_s = jnp.where(moving, qddd_s / k**3, 0.0)
    length = (jnp.minimum(steps, num_samples - 1) + 1).astype(jnp.int32)

    finite = (jnp.all(jnp.isfinite(spline.coeffs)) & jnp.all(~jnp.isnan(vel))
              & jnp.all(~jnp.isnan(acc)) & jnp.all(~jnp.isnan(jrk)) & jnp.isfinite(duration))
    status = jnp.where(~finite, 2, jnp.where(unbounded, 3, jnp.where(
        steps > num_samples - 1, 1, 0))).astype(jnp.int32)
    pv, pa, pj = pv / k, pa / k**2, pj / k**3
    return TimedTrajectory(
        time=time, position=q, velocity=qd_s, acceleration=qdd_s, jerk=qddd_s,
        length=length, duration=duration.astype(dtype),
        peak_velocity=pv, peak_acceleration=pa, peak_jerk=pj,
        velocity_ratio=_ratio(pv, vel), acceleration_ratio=_ratio(pa, acc),
        jerk_ratio=_ratio(pj, jrk), time_scale=k.astype(dtype), status=status, ok=status == 0,
    )


def valid_samples(traj: TimedTrajectory) -> dict[str, np.ndarray]:
    """The valid part of one (unbatched) timed trajectory as NumPy arrays (host side).

    Args:
      traj: an unbatched ``TimedTrajectory``.

    Returns:
      ``{"time": (L,), "position": (L, dof), "velocity", "acceleration", "jerk"}`` with
      L = ``traj.length``.
    """
    n = int(traj.length)
    return {k: np.asarray(getattr(traj, k))[:n]
            for k in ("time", "position", "velocity", "acceleration", "jerk")}


def status_name(code: int) -> str:
    """The name of a ``TimedTrajectory.status`` code."""
    return STATUS_NAMES[int(code)] if 0 <= int(code) < len(STATUS_NAMES) else f"unknown({code})"

