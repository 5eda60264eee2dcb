"""Batched time parameterization throughput: 1,024 Panda trajectories in one call vs toppra.

Times N Panda paths (T = 32 waypoints) under the Panda's limits (URDF velocity,
``configs/limits/panda.yaml`` acceleration and jerk) with one jitted, vmapped call of
``chomp_jax.time_parameterize`` and compares the per-trajectory time with toppra (PyPI, one
path at a time, velocity and acceleration only: toppra has no jerk limit) on the same splines,
at its default grid (auto-selected gridpoints) and at our grid size.

The paths are the solved MotionBenchMaker paths that ``experiments/timing_mbm.py`` saves
(``--paths runs/timing_mbm/paths.npz``, repeated up to N), or else random smooth paths inside
the Panda's joint limits.

    python benchmarks/timing.py [--num 1024] [--paths runs/timing_mbm/paths.npz] [--x64]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import chomp_jax as cj
from chomp_jax.data import mbm_root

ROOT = Path(__file__).resolve().parents[1]
LOWER = np.array([-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671])
UPPER = np.array([2.9671, 1.8326, 2.9671, 0.0873, 2.9671, 3.8223, 2.9671])


def random_panda_paths(n, seed=0, num_waypoints=32):
    """Smooth random paths inside the Panda's joint limits (line + sine bumps, clipped)."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, num_waypoints)[None, :, None]
    lo, hi = LOWER + 0.2, UPPER - 0.2
    start, goal = rng.uniform(lo, hi, (2, n, 1, 7))
    out = (1 - s) * start + s * goal
    for k in (1, 2, 3):
        out = out + 0.4 / k * rng.normal(size=(n, 1, 7)) * np.sin(k * np.pi * s)
    return np.clip(out, lo, hi)


def load_paths(path, n):
    data = np.load(path)
    paths = np.concatenate([data[k] for k in data.files])
    return np.resize(paths, (n, *paths.shape[1:])), f"{len(paths)} solved MBM paths ({path})"


def toppra_time(paths, vel, acc, gridpoints=None, dt=0.01):
    """Median wall time per path of toppra: path, TOPP-RA, samples at dt."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    cons = [constraint.JointVelocityConstraint(np.stack([-vel, vel], 1)),
            constraint.JointAccelerationConstraint(np.stack([-acc, acc], 1))]
    times, durations = [], []
    for wp in paths:
        t0 = time.perf_counter()
        path = ta.SplineInterpolator(np.linspace(0, 1, len(wp)), wp, bc_type="natural")
        grid = None if gridpoints is None else np.linspace(0, 1, gridpoints)
        traj = algo.TOPPRA(cons, path, gridpoints=grid,
                           parametrizer="ParametrizeConstAccel").compute_trajectory()
        ts = np.arange(0.0, traj.duration + dt, dt)
        traj(ts), traj(ts, 1), traj(ts, 2)
        times.append(time.perf_counter() - t0)
        durations.append(traj.duration)
    return float(np.median(times)), np.array(durations)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num", type=int, default=1024)
    ap.add_argument("--paths", default=None, help="npz of (n, T, 7) paths per scene")
    ap.add_argument("--toppra", type=int, default=64, help="paths timed by toppra")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--x64", action="store_true", help="time in float64")
    args = ap.parse_args()
    if args.x64:
        jax.config.update("jax_enable_x64", True)
    default = ROOT / "runs" / "timing_mbm" / "paths.npz"
    src = args.paths or (str(default) if default.exists() else None)
    if src:
        paths, what = load_paths(src, args.num)
    else:
        paths, what = random_panda_paths(args.num), "random smooth paths in the Panda's limits"
    limits = cj.load_limits(mbm_root() / "panda" / "panda.urdf",
                            ROOT / "configs" / "limits" / "panda.yaml")
    dtype = jnp.result_type(float)
    lim = jax.tree.map(lambda x: jnp.asarray(x, dtype), limits)
    batch = jnp.asarray(paths, dtype)
    print(f"{args.num} paths: {what}; {jax.devices()[0].platform}, {os.cpu_count()} CPUs, "
          f"{jnp.dtype(dtype).name}, load {os.getloadavg()[0]:.1f}")

    rows = []
    for dt, max_duration in ((0.01, 10.0), (0.001, 5.0)):
        fn = jax.jit(jax.vmap(lambda w, lm, dt=dt, md=max_duration: cj.time_parameterize(
            w, lm, dt, max_duration=md), in_axes=(0, None)))
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(batch, lim))
        first = time.perf_counter() - t0
        walls = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            out = jax.block_until_ready(fn(batch, lim))
            walls.append(time.perf_counter() - t0)
        wall = float(np.median(walls))
        rows.append((f"chomp_jax, {args.num} in one call, dt {dt * 1e3:g} ms (v, a, jerk)",
                     first, wall, wall / args.num, args.num / wall, out))
        del out

    vel, acc = np.asarray(limits.velocity), np.asarray(limits.acceleration)
    sub = np.asarray(paths[: args.toppra], np.float64)
    t_def, d_def = toppra_time(sub, vel, acc)
    t_grid, d_grid = toppra_time(sub, vel, acc, gridpoints=32 * (paths.shape[1] - 1) + 1)

    print("| method | compile + first call (s) | wall per call (s) | per trajectory (ms) | "
          "trajectories / s |")
    print("|---|---|---|---|---|")
    for label, first, wall, per, thr, _ in rows:
        print(f"| {label} | {first:.2f} | {wall:.3f} | {per * 1e3:.3f} | {thr:,.0f} |")
    for label, per in ((f"toppra, default grid, one path at a time ({len(sub)} paths; v, a)",
                        t_def),
                       (f"toppra, {32 * (paths.shape[1] - 1) + 1} grid points ({len(sub)} "
                        "paths; v, a)", t_grid)):
        print(f"| {label} | - | - | {per * 1e3:.3f} | {1 / per:,.0f} |")
    ours = np.asarray(rows[0][5].duration)[: len(sub)]
    ok = np.asarray(rows[0][5].ok)
    print(f"\nstatus ok: {int(ok.sum())} / {len(ok)}; motion time median {np.median(ours):.3f} s "
          f"(with jerk), toppra default grid {np.median(d_def):.3f} s, "
          f"{32 * (paths.shape[1] - 1) + 1} points {np.median(d_grid):.3f} s (v, a only); "
          f"speed-up per trajectory vs toppra default grid {t_def / rows[0][3]:.1f}x, "
          f"vs toppra at our grid {t_grid / rows[0][3]:.1f}x")


if __name__ == "__main__":
    main()
