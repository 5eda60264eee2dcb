"""The fine-resolution validity check: the only judge of success."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from chomp_jax.costs import trajectory_clearance
from chomp_jax.robots.base import limits_with_endpoints
from chomp_jax.terms import CostTerm, configuration_minima, constraint_mask, trajectory_constraints
from chomp_jax.timing.spline import fit_spline, spline_eval
from chomp_jax.trajectory import arclength, points_at_arclength

CURVES = ("spline", "linear")
"""Curves through the waypoints the fine check can validate (``fine_check(curve=...)``)."""

CHECK_MARGIN = 1e-4
"""Clearance (world units: 0.1 mm for metre-scale robots) every configuration the fine check
samples must keep, or the smaller clearance of the start or goal configuration when that is
less (the endpoints never move, so a path cannot keep more than they have near them). A
sampled check cannot see the clearance between its samples: where a sphere slides past an
obstacle's edge the distance dips between two samples, and another check at the same
resolution (an independent judge's, at other sample points) can find a few micrometres of
penetration where every sample of ours was clear (benchmarks/README.md, "Checks every 5
iterations"). The margin leaves room for such dips; it is far below any clearance the
optimizer aims for."""

SPLINE_SUBDIVISIONS = 8
"""Polyline points per spline segment from which the spline's arclength is measured."""

SPLINE_CELL_SHARE = 0.9
"""Spline samples are planned ``SPLINE_CELL_SHARE · resolution`` apart in arclength, so the
measured spacing (the arclength of the spline exceeds that of its polyline) stays within
``resolution``."""


class Check(NamedTuple):
    """Outcome of ``fine_check`` for one trajectory (() arrays but ``constraint_min``).

    Attributes:
      valid: collision-free, within limits, finite, exact endpoints, fine enough, every
        constraint term satisfied.
      collision_free: no world or self distance below ``CHECK_MARGIN`` (or below the
        endpoints' own clearance, where that is smaller) at the checked configurations.
      in_limits: every interior waypoint within the joint limits, start and goal within
        ``ENDPOINT_LIMIT_TOLERANCE`` of them.
      fine_enough: the checked configurations are at most ``resolution`` apart per joint.
      finite: trajectory and distances are finite.
      endpoints_ok: first and last waypoints equal start and goal exactly.
      endpoints_free: start and goal themselves are collision-free.
      min_distance: smallest signed distance (world or self) over the checked configurations.
      spacing: largest per-joint step between checked configurations.
      constraints_ok: every constraint term (``chomp_jax.CostTerm``, ``kind="constraint"``)
        is ≥ 0 at every checked configuration (per-configuration terms) or on the
        waypoints (trajectory terms), and finite; True without constraints.
      constraint_min: (num_terms,) smallest g of each constraint term over what it was
        checked on; NaN for cost terms.
    """

    valid: jax.Array
    collision_free: jax.Array
    in_limits: jax.Array
    fine_enough: jax.Array
    finite: jax.Array
    endpoints_ok: jax.Array
    endpoints_free: jax.Array
    min_distance: jax.Array
    spacing: jax.Array
    constraints_ok: jax.Array = True
    constraint_min: jax.Array = ()

    @classmethod
    def failed(cls, dtype: Any, num_terms: int = 0) -> Check:
        """A check that passed nothing (the loop's value before the first check).

        Args:
          dtype: float dtype of the distances.
          num_terms: static number of cost terms (the length of ``constraint_min``).
        """
        false = jnp.zeros((), bool)
        zero = jnp.zeros((), dtype)
        return cls(false, false, false, false, false, false, false, zero, zero, false,
                   jnp.full((num_terms,), jnp.nan, dtype))


MAX_CHECK_CHUNKS = 16
"""Default most chunks of ``check_points`` configurations one fine check evaluates."""


def fine_check(problem: Any, traj: jax.Array, resolution, check_points: int,
               max_chunks: int = MAX_CHECK_CHUNKS, curve: str = "spline",
               terms: Sequence[CostTerm] = (),
               waypoint_clearance: jax.Array | None = None) -> Check:
    """Validate a trajectory at fine resolution, independently of the optimizer's cost.

    ``curve`` is the motion between the waypoints that is validated: ``"spline"`` (default)
    the natural C² cubic spline through them on uniform knots
    (``chomp_jax.timing.fit_spline``), the curve ``chomp_jax.time_parameterize`` times and a
    robot executes; ``"linear"`` the straight segments between them (a robot would stop at
    every waypoint to follow them).

    The path is sampled at the centres of ``n · check_points`` equal
    cells of max-joint arclength L, with n = ⌈L / (resolution · check_points)⌉ chunks, at
    least one and at most ``max_chunks``: a short path costs one chunk, a long one (wide
    joint ranges, a global path around obstacles) as many as ``resolution`` needs. The
    chunks run in a ``lax.while_loop`` over one compiled body of ``check_points`` + T
    configurations (the waypoints are evaluated with every chunk), so the check compiles
    once for every path length. Only a path longer than
    ``max_chunks · check_points · resolution`` fails ``fine_enough``.

    Args:
      problem: ``Problem``.
      traj: (T, dof) trajectory with endpoints.
      resolution: largest allowed per-joint step between checked configurations.
      check_points: static number of configurations per chunk.
      max_chunks: static largest number of chunks.
      curve: static, ``"spline"`` or ``"linear"`` (see above). For the spline, the cells
        are planned on the arclength of a polyline of ``SPLINE_SUBDIVISIONS`` points per
        segment (at ``SPLINE_CELL_SHARE · resolution``), every checked configuration is
        evaluated on the spline itself, ``spacing`` is the largest measured per-joint step
        between consecutive checked configurations, and every checked configuration must
        lie within the joint limits (widened to the endpoints).
      terms: ``chomp_jax.CostTerm`` s; each constraint among them must hold (g ≥ 0) at
        every checked configuration (the waypoints and the samples of every chunk) for a
        per-configuration term, on the waypoints for a trajectory term. Costs are ignored.
      waypoint_clearance: optional (T,) smallest world or self distance at each waypoint,
        as ``trajectory_clearance`` gives it (the caller's coarse check). Where a waypoint
        is in collision (a value < 0) the trajectory cannot pass, so no chunk runs (a
        traced condition: one compiled check serves both cases). The check then reports
        the waypoints alone as its checked configurations: ``collision_free`` and
        ``valid`` are False, ``min_distance`` is the waypoints' smallest distance,
        ``spacing`` their largest per-joint step, and ``in_limits`` and the
        per-configuration constraint terms cover the waypoints only.

    Returns:
      ``Check`` of () arrays.
    """
    if curve not in CURVES:
        raise ValueError(f"curve: expected one of {CURVES}, got {curve!r}")
    dtype = traj.dtype
    num = traj.shape[0]
    lo, hi = problem.robot.lower, problem.robot.upper
    lo_e, hi_e = limits_with_endpoints(lo, hi, problem.start, problem.goal)
    if curve == "spline":
        spline = fit_spline(traj)
        fine_s = jnp.linspace(0.0, 1.0, (num - 1) * SPLINE_SUBDIVISIONS + 1, dtype=dtype)
        poly = spline_eval(spline, fine_s)
        cum = arclength(poly)
        share = SPLINE_CELL_SHARE
    else:
        cum = arclength(traj)
        share = 1.0
    total = cum[-1]
    needed = jnp.ceil(total / (share * resolution * check_points))
    chunks = jnp.clip(jnp.nan_to_num(needed, nan=1.0, posinf=max_chunks), 1, max_chunks)
    chunks = chunks.astype(jnp.int32)
    cells = (chunks * check_points).astype(dtype)
    cell = jnp.arange(check_points, dtype=dtype)

    def samples(c):
        s = (c.astype(dtype) * check_points + cell + 0.5) / cells * total
        if curve == "linear":
            return points_at_arclength(traj, cum, s)
        return spline_eval(spline, jnp.interp(s, cum, fine_s))

    terms = tuple(terms)
    per_config = any(t.is_constraint and t.scope == "configuration" for t in terms)

    def body(carry):
        c, min_d, finite, _, prev, gap, inside, g_min = carry
        pts = samples(c)
        cfgs = jnp.concatenate([traj, pts])
        world_min, self_min = trajectory_clearance(problem, cfgs)
        clearance = jnp.minimum(world_min, self_min)  # (T + check_points,)
        steps = jnp.abs(jnp.diff(jnp.concatenate([prev[None], pts]), axis=0))
        inside = inside & jnp.all((pts >= lo_e) & (pts <= hi_e))
        if per_config:
            g_min = jnp.minimum(g_min, configuration_minima(terms, problem, cfgs))
        return (c + 1, jnp.minimum(min_d, jnp.min(clearance)),
                finite & jnp.all(jnp.isfinite(clearance)), clearance[:num], pts[-1],
                jnp.maximum(gap, jnp.max(steps)), inside, g_min)

    g0 = jnp.full((len(terms),), jnp.inf, dtype)
    if waypoint_clearance is None:
        # At least one chunk runs, so the initial values never survive.
        skip = jnp.zeros((), bool)
        init = (jnp.full((), jnp.inf, dtype), jnp.ones((), bool),
                jnp.zeros(traj.shape[:1], dtype))
    else:
        # Waypoints in collision: no chunk runs and the waypoints' own values are the
        # result. Otherwise the chunks start from the same values as without them.
        at_w = jnp.asarray(waypoint_clearance, dtype)
        skip = jnp.min(at_w) < 0.0
        init = (jnp.where(skip, jnp.min(at_w), jnp.inf),
                jnp.where(skip, jnp.all(jnp.isfinite(at_w)), True), at_w)
        if per_config:
            g0 = jnp.where(skip, configuration_minima(terms, problem, traj), g0)
    _, min_d, finite_d, at_waypoints, last, gap, inside, g_min = jax.lax.while_loop(
        lambda carry: (carry[0] < chunks) & ~skip, body,
        (jnp.zeros((), jnp.int32), *init, traj[0], jnp.zeros((), dtype),
         jnp.ones((), bool), g0))
    if curve == "linear":
        # Together with the waypoints no gap between checked configurations exceeds one
        # cell (the samples lie on the segments, in limits when the waypoints are).
        spacing = total / cells
        inside = jnp.ones((), bool)
    else:
        spacing = jnp.maximum(gap, jnp.max(jnp.abs(traj[-1] - last)))
    # A skipped check's configurations are the waypoints.
    spacing = jnp.where(skip, jnp.max(jnp.abs(jnp.diff(traj, axis=0))), spacing)
    endpoints_free = (at_waypoints[0] >= 0.0) & (at_waypoints[-1] >= 0.0)
    # Interior waypoints within the limits, endpoints within ENDPOINT_LIMIT_TOLERANCE.
    interior = jnp.arange(num)[:, None] % (num - 1) != 0
    in_limits = inside & jnp.all((traj >= jnp.where(interior, lo, lo_e))
                                 & (traj <= jnp.where(interior, hi, hi_e)))
    finite = jnp.all(jnp.isfinite(traj)) & finite_d
    endpoints_ok = jnp.all(traj[0] == problem.start) & jnp.all(traj[-1] == problem.goal)
    # Every checked configuration keeps CHECK_MARGIN, or what the endpoints keep if less
    # (never below 0: an endpoint in collision fails).
    required = jnp.clip(jnp.minimum(at_waypoints[0], at_waypoints[-1]), 0.0, CHECK_MARGIN)
    free = min_d >= required
    fine_enough = spacing <= resolution
    # Constraint terms: the minimum over the checked configurations (NaN propagates, and
    # NaN >= 0 is false, so a non-finite g fails) or on the waypoints.
    is_con = jnp.asarray(constraint_mask(terms), bool)
    g_min = jnp.minimum(g_min, trajectory_constraints(terms, problem, traj))
    constraints_ok = jnp.all(jnp.where(is_con, g_min >= 0.0, True))
    constraint_min = jnp.where(is_con, g_min, jnp.nan)
    valid = free & in_limits & finite & endpoints_ok & fine_enough & constraints_ok
    return Check(valid=valid, collision_free=free, in_limits=in_limits, fine_enough=fine_enough,
                 finite=finite, endpoints_ok=endpoints_ok, endpoints_free=endpoints_free,
                 min_distance=min_d, spacing=spacing, constraints_ok=constraints_ok,
                 constraint_min=constraint_min)


def waypoint_clearance(problem: Any, traj: jax.Array) -> jax.Array:
    """(T,) smallest world or self distance at each waypoint of one trajectory (coarse)."""
    world_min, self_min = trajectory_clearance(problem, traj)
    return jnp.minimum(world_min, self_min)


def min_clearance(problem: Any, traj: jax.Array) -> jax.Array:
    """Smallest world or self distance over the waypoints of one trajectory (coarse)."""
    return jnp.min(waypoint_clearance(problem, traj))
