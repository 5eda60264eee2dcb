"""Trajectories of T waypoints with fixed endpoints: initialisation and fine resampling."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def straight_line(start: jax.Array, goal: jax.Array, num_waypoints: int) -> jax.Array:
    """Straight line in joint space.

    Args:
      start: (dof,) first waypoint.
      goal: (dof,) last waypoint.
      num_waypoints: T (static).

    Returns:
      (T, dof) waypoints, endpoints included.
    """
    s = jnp.linspace(0.0, 1.0, num_waypoints, dtype=jnp.result_type(start, float))[:, None]
    return (1.0 - s) * start + s * goal


def with_endpoints(interior: jax.Array, start: jax.Array, goal: jax.Array) -> jax.Array:
    """Concatenate endpoints to interior waypoints (n, dof) -> (n + 2, dof)."""
    return jnp.concatenate([start[None], interior, goal[None]], axis=0)


def via_point_seed(
    start: jax.Array, goal: jax.Array, via: jax.Array, num_waypoints: int
) -> jax.Array:
    """A smooth trajectory from start to goal that passes through ``via`` at mid-time.

    The straight line plus a sin(πs) bump scaled so that q(½) = via: smooth, and exactly
    on the endpoints.

    Args:
      start: (dof,).
      goal: (dof,).
      via: (dof,) configuration reached at s = ½.
      num_waypoints: T (static).

    Returns:
      (T, dof) waypoints.
    """
    line = straight_line(start, goal, num_waypoints)
    s = jnp.linspace(0.0, 1.0, num_waypoints, dtype=line.dtype)[:, None]
    bump = jnp.sin(jnp.pi * s)
    return line + bump * (via - 0.5 * (start + goal))


def arclength(traj: jax.Array) -> jax.Array:
    """(T,) cumulative max-joint arclength at the waypoints of a piecewise-linear path.

    The max-joint (inf-norm) arclength is the measure of the fine check: between two points
    of the path that are ``ds`` apart in it, no joint moves more than ``ds``.
    """
    seg = jnp.max(jnp.abs(jnp.diff(traj, axis=0)), axis=-1)  # (T-1,)
    return jnp.concatenate([jnp.zeros((1,), seg.dtype), jnp.cumsum(seg)])


def points_at_arclength(traj: jax.Array, cum: jax.Array, s: jax.Array) -> jax.Array:
    """Configurations of the piecewise-linear path at max-joint arclengths ``s``.

    Args:
      traj: (T, dof) waypoints.
      cum: (T,) ``arclength(traj)``.
      s: (M,) arclengths in [0, cum[-1]].

    Returns:
      (M, dof) configurations.
    """
    seg = jnp.diff(cum)
    idx = jnp.clip(jnp.searchsorted(cum, s, side="right") - 1, 0, traj.shape[0] - 2)
    seg_len = seg[idx]
    frac = jnp.where(seg_len > 0, (s - cum[idx]) / jnp.where(seg_len > 0, seg_len, 1.0), 0.0)
    return traj[idx] + frac[:, None] * (traj[idx + 1] - traj[idx])
