"""Initial trajectories of a solve: the straight line, via-point seeds, smooth perturbations."""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp

from chomp_jax.linalg import sample_banded
from chomp_jax.trajectory import straight_line, via_point_seed

VIA_REACH = math.pi
"""Largest distance (rad, or m) of a via point from the midpoint of start and goal, per joint;
within the joint limits, which bound it first on most arms."""


def smooth_noise(metric, key, num_seeds: int, dof: int, scale, dtype) -> jax.Array:
    """(S, T, dof) draws of N(0, K⁻¹) on the interior waypoints, zero at the endpoints.

    Normalised by the largest marginal std of N(0, K⁻¹), sqrt(max_t (K⁻¹)_tt), so that
    ``scale`` is the largest marginal deviation.
    """
    eps = sample_banded(metric.chol, key, (num_seeds,), num_cols=dof)
    eps = eps * (scale / jnp.sqrt(jnp.max(jnp.diagonal(metric.kinv))))
    pad = jnp.zeros((num_seeds, 1, dof), dtype)
    return jnp.concatenate([pad, eps, pad], axis=1)


def make_seeds(problem: Any, metric, key, num_seeds: int, num_waypoints: int, seed_noise,
               include_line: bool = True):
    """Initial trajectories: the straight line, via-point seeds and smooth perturbations.

    Seed 0 is the straight line. Odd seeds pass through a random configuration drawn
    uniformly within the joint limits and ``VIA_REACH`` of the line's midpoint (the
    midpoint ± ``2 seed_noise`` for unlimited joints), blended toward the midpoint with a
    random fraction in [0.25, 1]; even seeds add N(0, K⁻¹) noise, normalised to a largest
    marginal deviation of ``seed_noise``.

    Args:
      problem: ``Problem``.
      metric: ``Metric`` of the problem.
      key: PRNG key.
      num_seeds: static S.
      num_waypoints: static T.
      seed_noise: traced scale (rad or world units).
      include_line: static; seed 0 is the straight line (else a via-point seed).

    Returns:
      (S, T, dof) trajectories, endpoints exactly equal to start and goal.
    """
    start, goal = problem.start, problem.goal
    lo, hi = problem.robot.lower, problem.robot.upper
    dof = start.shape[0]
    line = straight_line(start, goal, num_waypoints)
    mid = 0.5 * (start + goal)
    k_via, k_mix, k_noise = jax.random.split(key, 3)
    u = jax.random.uniform(k_via, (num_seeds, dof), line.dtype)
    finite = jnp.isfinite(lo) & jnp.isfinite(hi)
    # At most VIA_REACH from the midpoint: on a joint whose range exceeds a turn, a via point
    # farther than a half turn is a pose reachable the short way round.
    via_lo = jnp.maximum(lo, mid - VIA_REACH)
    via_hi = jnp.minimum(hi, mid + VIA_REACH)
    span = jnp.where(finite, via_hi - via_lo, 0.0)
    box = jnp.where(finite, via_lo + u * span, mid + (4 * u - 2) * seed_noise)
    mix = jax.random.uniform(k_mix, (num_seeds, 1), line.dtype, 0.25, 1.0)
    via = mid + mix * (box - mid)
    via_seeds = jax.vmap(lambda v: via_point_seed(start, goal, v, num_waypoints))(via)
    noise_seeds = line + smooth_noise(metric, k_noise, num_seeds, dof, seed_noise, line.dtype)
    idx = jnp.arange(num_seeds)[:, None, None]
    seeds = jnp.where(idx % 2 == 1, via_seeds, noise_seeds)
    if include_line:
        seeds = jnp.where(idx == 0, line, seeds)
    else:
        seeds = jnp.where(idx == 0, via_seeds, seeds)
    return jnp.clip(seeds, lo, hi)


def seeds_along(traj: jax.Array, problem: Any, metric, key, num_seeds: int, scale) -> jax.Array:
    """Seeds around one trajectory (T, dof): itself, then smooth N(0, K⁻¹) perturbations.

    The perturbations are normalised to a largest marginal deviation of ``scale`` (as the
    smooth seeds of ``make_seeds``), so the seeds stay in the trajectory's homotopy class.

    Returns:
      (S, T, dof) trajectories, endpoints exactly equal to start and goal.
    """
    seeds = traj + smooth_noise(metric, key, num_seeds, traj.shape[1], scale, traj.dtype)
    seeds = jnp.where(jnp.arange(num_seeds)[:, None, None] == 0, traj, seeds)
    return jnp.clip(seeds, problem.robot.lower, problem.robot.upper)
