"""Benchmarks of chomp_jax against a NumPy/SciPy reference, in one run.

Usage:
  python benchmarks/run.py [--quick] [--out benchmarks/results.json] [--only SECTION ...]

Sections (each runs in its own subprocess, so that its peak resident memory is its own):

* ``point2d``: throughput of one CHOMP / STOMP iteration on the 2-D point robot (64
  waypoints) at batch 1, 16, 256, 1,024: ours = one ``jax.jit(jax.vmap(step))`` call over the
  batch (float32, JAX's default; float64 too), timed after compile, median of repeats; also
  10 iterations fused in one jitted ``lax.scan``; the reference = ``benchmarks/reference.py``
  in a Python loop over the trajectories. Speedup = ours over the reference per
  trajectory-iteration, measured in the same run.
* ``panda``: the same for the Panda (59 spheres, 690 self pairs) on an MBM ``box`` scene at 32
  and 64 waypoints; the reference uses MuJoCo C ``mj_kinematics`` for FK, NumPy sphere–box /
  sphere–cylinder distances and exact Jacobians (MuJoCo's joint axes and anchors, the formula
  of ``mj_jacGeom``; see ``reference.py``).
* ``collision``: µs per configuration of the obstacle term per backend ("spheres", "mjx"),
  value and value+gradient, from ``benchmarks/collision_backends.py`` (run as is, its table
  parsed); a breakdown of the spheres backend (FK, distances, self pairs, gradient); XLA's
  FLOP count and a rough hand count per configuration; all against this CPU's float32 peak
  measured in the same run (a 2048³ matmul).
* ``solve``: time to a valid trajectory on the Panda scenes: ``jax.jit(partial(solve,
  num_waypoints=32, num_seeds=16))`` with ``Chomp(obstacle_weight=1000, clearance=0.1)`` on
  ``pad_problems(load_scene_folder(scene))``: compile time and per-problem solve time after
  compile (median, p95), success; then waypoints 24/32/48 and seeds 8/16/32 on a few problems.
* ``terms``: the cost of user cost terms (``chomp_jax.CostTerm``): the Panda (box scene, T=32,
  16 seeds) solved with the built-in costs, with the README's three hand terms (a height
  constraint, a tilt cost, a point-bump cost, each through ``link_pose``) at weight 0 (the
  same iterations and trajectory, so the ratio is the terms' own cost in every step and
  check) and at their README weights, problem by problem interleaved; also one vmapped
  CHOMP step (16 seeds) with and without the terms, and the same on the 2-D point robot.
  Key number ``custom_cost_solve_ratio`` (weight-0 terms over built-in, median over the
  problems of the per-problem time ratio; target ≤ 1.2).
* ``memory``: only ours at the largest point-robot batch (1,024), for its peak RSS.
* ``probes``: components of the steps at batch 1,024 (where the time goes) and a few
  alternative kernels that show measurable slack in the library's hot path.

Every worker records the load average before and after itself; the machine is shared, so
read the numbers with the load next to them.
"""

from __future__ import annotations

import argparse
import datetime
import functools
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time

XLA_FLAGS_AT_START = os.environ.get("XLA_FLAGS")
"""XLA_FLAGS before anything here imports chomp_jax (which appends its own options)."""

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(1, ROOT)

BATCHES = (1, 16, 256, 1024)
T_POINT = 64
SECTIONS = ("point2d", "panda", "collision", "memory", "probes", "solve", "terms")
SCENES = ("box", "bookshelf_small", "table_pick")
LEGACY_EMITTERS = "--xla_cpu_use_fusion_emitters=false"
"""XLA:CPU's legacy fusion emitters: the library's process-wide default up to 5672dab."""


# ---------------------------------------------------------------------------------------
# Small helpers


def peak_rss_mib() -> dict:
    """Peak resident memory of this process: VmHWM (/proc) and ru_maxrss."""
    out = {"ru_maxrss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(("VmHWM", "VmRSS")):
                    k, v = line.split(":")
                    out[k.strip() + "_mib"] = int(v.split()[0]) / 1024
    except OSError:
        pass
    return out


def time_fn(fn, *args, min_time=0.3, min_repeats=5, max_repeats=200, sync=None):
    """Median (and min) wall time of fn(*args) over repeats, after one untimed call."""
    sync = sync or (lambda x: x)
    sync(fn(*args))
    times = []
    start = time.perf_counter()
    while len(times) < max_repeats and (len(times) < min_repeats
                                        or time.perf_counter() - start < min_time):
        t0 = time.perf_counter()
        sync(fn(*args))
        times.append(time.perf_counter() - t0)
    return {"median_s": statistics.median(times), "min_s": min(times), "repeats": len(times)}


def time_calls(fn, min_time, min_repeats, max_repeats):
    """Median wall time of fn() (no warm-up: for the reference loops)."""
    times = []
    start = time.perf_counter()
    while len(times) < max_repeats and (len(times) < min_repeats
                                        or time.perf_counter() - start < min_time):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return {"median_s": statistics.median(times), "min_s": min(times), "repeats": len(times)}


def percentile(xs, p):
    import numpy as np

    return float(np.percentile(np.asarray(xs, float), p)) if len(xs) else float("nan")


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def log(*a):
    print(*a, flush=True)


# ---------------------------------------------------------------------------------------
# Worker: 2-D point robot throughput


def _point_setup(dtype_name):
    import jax
    import jax.numpy as jnp

    from chomp_jax import Chomp, Stomp, make_seeds
    from chomp_jax.costs import collision_state_costs
    from chomp_jax.planners.metric import make_metric
    from chomp_jax.problems.builtin import seed_point2d

    dtype = jnp.float64 if dtype_name == "float64" else jnp.float32
    problem = seed_point2d(dtype)
    # Plain CHOMP (no momentum): the iterations the NumPy reference implements.
    chomp, stomp = Chomp(variant="covariant"), Stomp()
    metric = jax.jit(make_metric, static_argnums=0)(T_POINT, chomp.derivative_weights,
                                                    problem.start, problem.goal)

    def seeds(batch, key=0):
        return make_seeds(problem, metric, jax.random.key(key), batch, T_POINT, 0.5)[:, 1:-1]

    def state_cost(traj):
        return collision_state_costs(problem, traj, stomp.obstacle_weight, stomp.clearance,
                                     stomp.joint_limit_weight)

    return problem, chomp, stomp, metric, seeds, state_cost


def _ours_step_fns(problem, chomp, stomp, metric, state_cost, backend="spheres"):
    """Jitted vmapped CHOMP and STOMP steps (and init), plus 10-step scans."""
    import jax

    from chomp_jax import PlanContext
    from chomp_jax.collision import get_backend

    c_ctx = PlanContext(problem, metric, chomp.state_cost(problem, get_backend(backend)))
    s_ctx = PlanContext(problem, metric, state_cost)
    c_init = jax.jit(jax.vmap(lambda q: chomp.init(c_ctx, q)))
    c_step = jax.jit(jax.vmap(lambda s: chomp.step(c_ctx, s, None)))
    s_init = jax.jit(jax.vmap(lambda q: stomp.init(s_ctx, q)))
    s_step = jax.jit(jax.vmap(lambda s, k: stomp.step(s_ctx, s, k)))

    def c_scan(states):
        def body(s, _):
            return jax.vmap(lambda x: chomp.step(c_ctx, x, None))(s)
        return jax.lax.scan(body, states, None, length=10)[0]

    def s_scan(states, keys):
        def body(s, k):
            ks = jax.random.split(k, keys.shape[0])
            return jax.vmap(lambda x, kk: stomp.step(s_ctx, x, kk))(s, ks)[0], None
        return jax.lax.scan(body, states, jax.random.split(keys[0], 10))[0]

    return c_init, c_step, s_init, s_step, jax.jit(c_scan), jax.jit(s_scan)


def worker_point2d(args):
    import jax

    if args.dtype == "float64":
        jax.config.update("jax_enable_x64", True)
    import numpy as np
    import reference as ref

    rss0 = peak_rss_mib()
    problem, chomp, stomp, metric, seeds, state_cost = _point_setup(args.dtype)
    c_init, c_step, s_init, s_step, c_scan, s_scan = _ours_step_fns(
        problem, chomp, stomp, metric, state_cost)
    rp = ref.problem_from_jax(problem)
    rmetric = ref.smoothness_metric(T_POINT, chomp.derivative_weights, rp.start, rp.goal)
    quick = args.quick
    sync = jax.block_until_ready
    rows = []
    for batch in BATCHES:
        q0 = seeds(batch)
        keys = jax.random.split(jax.random.key(1), batch)
        row = {"batch": batch}
        t0 = time.perf_counter()
        cs = c_init(q0)
        cs = sync(c_step(cs)[0])  # compiles; also makes the state non-initial
        row["ours_chomp_compile_s"] = time.perf_counter() - t0
        row["ours_chomp"] = time_fn(c_step, cs, sync=sync, min_time=0.3 if quick else 1.0)
        t0 = time.perf_counter()
        ss = s_init(q0)
        ss = sync(s_step(ss, keys)[0])
        row["ours_stomp_compile_s"] = time.perf_counter() - t0
        row["ours_stomp"] = time_fn(s_step, ss, keys, sync=sync, min_time=0.3 if quick else 1.0)
        t0 = time.perf_counter()
        sync(c_scan(cs))
        row["ours_chomp_scan10_compile_s"] = time.perf_counter() - t0
        row["ours_chomp_scan10"] = time_fn(c_scan, cs, sync=sync, min_time=0.3, min_repeats=3)
        sync(s_scan(ss, keys))
        row["ours_stomp_scan10"] = time_fn(s_scan, ss, keys, sync=sync, min_time=0.3,
                                           min_repeats=3)

        # The reference: a Python loop over the batch (float64 NumPy, as a user writes it).
        qs = np.asarray(q0, np.float64)
        rng = np.random.default_rng(0)
        rstates = [ref.stomp_step(stomp, rp, rmetric, ref.stomp_init(stomp, rmetric, q),
                                  rng=rng)[0] for q in qs]
        slow = batch >= 256
        row["ref_chomp"] = time_calls(lambda qs=qs: ref.chomp_batch(chomp, rp, rmetric, qs),
                                      min_time=0.3 if quick else 1.0,
                                      min_repeats=2 if slow else 5, max_repeats=100)
        row["ref_stomp"] = time_calls(lambda rs=rstates, g=rng: ref.stomp_batch(stomp, rp,
                                                                                rmetric, rs, g),
                                      min_time=0.3 if quick else 1.0,
                                      min_repeats=2 if slow else 5, max_repeats=100)
        for algo in ("chomp", "stomp"):
            ours = row[f"ours_{algo}"]["median_s"]
            refs = row[f"ref_{algo}"]["median_s"]
            row[f"ours_{algo}_traj_it_per_s"] = batch / ours
            row[f"ours_{algo}_scan10_traj_it_per_s"] = 10 * batch / row[
                f"ours_{algo}_scan10"]["median_s"]
            row[f"ref_{algo}_traj_it_per_s"] = batch / refs
            row[f"{algo}_speedup"] = refs / ours
            # The same from the fastest call of each side: the rate without contention (on
            # a shared machine ours, on both cores, loses more to other tenants than the
            # single-threaded reference). An upper estimate — ours makes many more calls, so
            # its minimum is the more extreme — reported beside the median ratio, not instead.
            row[f"{algo}_speedup_min"] = row[f"ref_{algo}"]["min_s"] / row[f"ours_{algo}"]["min_s"]
            row[f"{algo}_speedup_scan10"] = row[f"ours_{algo}_scan10_traj_it_per_s"] / (
                batch / refs)
        log(f"  point2d {args.dtype} b{batch}: chomp ours {row['ours_chomp_traj_it_per_s']:.0f}"
            f" ref {row['ref_chomp_traj_it_per_s']:.0f} traj-it/s (x{row['chomp_speedup']:.1f});"
            f" stomp ours {row['ours_stomp_traj_it_per_s']:.0f} ref "
            f"{row['ref_stomp_traj_it_per_s']:.0f} (x{row['stomp_speedup']:.1f}); load {load()}")
        rows.append(row)
    return {"dtype": args.dtype, "num_waypoints": T_POINT, "rows": rows,
            "xla_flags": os.environ.get("XLA_FLAGS", ""), "rss_after_import": rss0}


# ---------------------------------------------------------------------------------------
# Worker: memory of the largest point-robot batch (ours only)


def worker_memory(args):
    import jax

    rss0 = peak_rss_mib()
    problem, chomp, stomp, metric, seeds, state_cost = _point_setup("float32")
    c_init, c_step, s_init, s_step, _, _ = _ours_step_fns(problem, chomp, stomp, metric,
                                                          state_cost)
    batch = BATCHES[-1]
    q0 = seeds(batch)
    keys = jax.random.split(jax.random.key(1), batch)
    cs = c_init(q0)
    ss = s_init(q0)
    for _ in range(5):
        cs = jax.block_until_ready(c_step(cs)[0])
        ss = jax.block_until_ready(s_step(ss, keys)[0])
    return {"batch": batch, "num_waypoints": T_POINT, "rss_after_import": rss0}


# ---------------------------------------------------------------------------------------
# Worker: Panda throughput


def _panda_problem(dtype=None, scene="box", index=0):
    from chomp_jax.data import mbm_root
    from chomp_jax.problems.mbm import load_scene_folder
    from chomp_jax.robots.mujoco_robot import load_robot

    robot, host = load_robot(mbm_root() / "panda")
    problem = load_scene_folder(mbm_root() / "panda" / scene, robot, limit=index + 1,
                                dtype=dtype)[index]
    return robot, host, problem


def worker_panda(args):
    import jax
    import numpy as np
    import reference as ref

    from chomp_jax import Chomp, Stomp, make_seeds
    from chomp_jax.costs import collision_state_costs
    from chomp_jax.planners.metric import make_metric

    rss0 = peak_rss_mib()
    robot, host, problem = _panda_problem()
    chomp = Chomp(obstacle_weight=1000.0, clearance=0.1, variant="covariant")  # as the reference
    stomp = Stomp(obstacle_weight=1000.0, clearance=0.1)
    quick = args.quick
    # Memory grows as batch x rollouts x waypoints x 690 self pairs: T=64, batch 64 STOMP
    # already peaks at ~2 GiB, so the largest batches stop there.
    ours_batches = {32: (1, 16), 64: (16,)} if quick else {32: (1, 16, 64, 128),
                                                             64: (1, 16, 64)}
    ref_batches = (1,) if quick else (1, 4)
    sync = jax.block_until_ready
    rp = ref.problem_from_jax(problem, jacobian="axes")
    out = {"scene": "box/0001", "num_spheres": int(robot.num_spheres),
           "num_self_pairs": int(robot.self_pairs.shape[0]),
           "obstacles": {"boxes": int(np.sum(problem.world.boxes.mask)),
                         "cylinders": int(np.sum(problem.world.cylinders.mask))},
           "reference_jacobian": "axes (mj_jacGeom's formula from MuJoCo's xaxis/xanchor, "
                                 "vectorised; equal to mj_jacGeom, tests)",
           "rows": [], "rss_after_import": rss0}

    def state_cost(traj):
        return collision_state_costs(problem, traj, stomp.obstacle_weight, stomp.clearance,
                                     stomp.joint_limit_weight)

    for num_t in (32, 64):
        metric = jax.jit(make_metric, static_argnums=0)(num_t, chomp.derivative_weights,
                                                        problem.start, problem.goal)
        c_init, c_step, s_init, s_step, _, _ = _ours_step_fns(problem, chomp, stomp, metric,
                                                              state_cost)
        rmetric = ref.smoothness_metric(num_t, chomp.derivative_weights, rp.start, rp.goal)
        compiled = {}
        for batch in ours_batches[num_t]:
            q0 = make_seeds(problem, metric, jax.random.key(0), batch, num_t, 0.5)[:, 1:-1]
            keys = jax.random.split(jax.random.key(1), batch)
            row = {"num_waypoints": num_t, "batch": batch}
            t0 = time.perf_counter()
            cs = sync(c_step(c_init(q0))[0])
            row["ours_chomp_compile_s"] = time.perf_counter() - t0
            row["ours_chomp"] = time_fn(c_step, cs, sync=sync, min_time=0.3 if quick else 1.0,
                                        min_repeats=3)
            t0 = time.perf_counter()
            ss = sync(s_step(s_init(q0), keys)[0])
            row["ours_stomp_compile_s"] = time.perf_counter() - t0
            row["ours_stomp"] = time_fn(s_step, ss, keys, sync=sync,
                                        min_time=0.3 if quick else 1.0, min_repeats=3)
            for algo in ("chomp", "stomp"):
                row[f"ours_{algo}_traj_it_per_s"] = batch / row[f"ours_{algo}"]["median_s"]
            compiled[batch] = (q0, row)
            log(f"  panda T{num_t} b{batch}: chomp {row['ours_chomp_traj_it_per_s']:.1f} "
                f"stomp {row['ours_stomp_traj_it_per_s']:.1f} traj-it/s; load {load()}")
            out["rows"].append(row)
        # The reference, on the same seeds (float64).
        q_all = np.asarray(compiled[ours_batches[num_t][-1]][0], np.float64)
        rng = np.random.default_rng(0)
        for batch in ref_batches:
            qs = q_all[:batch]
            rstates = [ref.stomp_init(stomp, rmetric, q) for q in qs]
            rstates = ref.stomp_batch(stomp, rp, rmetric, rstates, rng)
            rrow = {"num_waypoints": num_t, "batch": batch}
            rrow["ref_chomp"] = time_calls(lambda qs=qs, m=rmetric: ref.chomp_batch(chomp, rp, m,
                                                                                    qs),
                                           min_time=0.3, min_repeats=2, max_repeats=20)
            rrow["ref_stomp"] = time_calls(
                lambda rs=rstates, m=rmetric, g=rng: ref.stomp_batch(stomp, rp, m, rs, g),
                min_time=0.3, min_repeats=2, max_repeats=20)
            for algo in ("chomp", "stomp"):
                rrow[f"ref_{algo}_traj_it_per_s"] = batch / rrow[f"ref_{algo}"]["median_s"]
            log(f"  panda T{num_t} reference b{batch}: chomp "
                f"{rrow['ref_chomp_traj_it_per_s']:.1f} stomp "
                f"{rrow['ref_stomp_traj_it_per_s']:.1f} traj-it/s; load {load()}")
            out.setdefault("ref_rows", []).append(rrow)
        # Accuracy of the float32 step against the float64 reference (same input).
        q1 = q_all[:1]
        q1j = jax.numpy.asarray(np.repeat(q1, ours_batches[num_t][-1], axis=0), q0.dtype)
        ours_q = np.asarray(c_step(c_init(q1j))[0].q)[0]
        ref_q = ref.chomp_step(chomp, rp, rmetric, q1[0])[0]
        out.setdefault("float32_vs_reference_max_abs_diff_rad", {})[str(num_t)] = float(
            np.max(np.abs(ours_q - ref_q)))
    return out


# ---------------------------------------------------------------------------------------
# Alternative kernels (probes of slack, not library code)


def soa_box_cyl_distance(radii, analytic_grad: bool):
    """``f(x (S, 3), world) -> (S,)``: sphere distances to the boxes/cylinders of a world.

    The same formulas as ``chomp_jax.geometry.distance``, written structure-of-arrays (x, y,
    z as separate (S,) planes) and unrolled over the padded obstacle slots (static count);
    the world stays a traced argument (masked slots give ``FAR``), as inside ``solve``. With
    ``analytic_grad`` the spatial gradient of each SDF comes from its closed form (as in
    ``reference.py``) through a ``jax.custom_vjp``; otherwise from autodiff.
    """
    import jax
    import jax.numpy as jnp

    far = 1e3

    def norm_inv(s2):
        pos = s2 > 0
        n = jnp.where(pos, jnp.sqrt(jnp.where(pos, s2, 1.0)), 0.0)
        return n, jnp.where(pos, 1.0 / jnp.where(pos, n, 1.0), 0.0)

    def local(xs, c, r):
        return [sum((xs[i] - c[i]) * r[i, j] for i in range(3)) for j in range(3)]

    def dist_grad(x, world):
        xs = [x[:, 0], x[:, 1], x[:, 2]]
        ds, gs = [], []
        b = world.boxes
        for k in range(b.mask.shape[0]):
            r, h = b.rot[k], b.half[k]
            p = local(xs, b.center[k], r)
            q = [jnp.abs(p[j]) - h[j] for j in range(3)]
            qp = [jnp.maximum(v, 0.0) for v in q]
            out, inv = norm_inv(qp[0] * qp[0] + qp[1] * qp[1] + qp[2] * qp[2])
            qm = jnp.maximum(jnp.maximum(q[0], q[1]), q[2])
            ds.append(jnp.where(b.mask[k], out + jnp.minimum(qm, 0.0), far))
            if analytic_grad:
                gl = [jnp.sign(p[j]) * (qp[j] * inv + jnp.where((qm < 0) & (q[j] == qm), 1.0,
                                                                 0.0)) for j in range(3)]
                gs.append([sum(r[i, j] * gl[j] for j in range(3)) for i in range(3)])
        cy = world.cylinders
        for k in range(cy.mask.shape[0]):
            r = cy.rot[k]
            p = local(xs, cy.center[k], r)
            rho, irho = norm_inv(p[0] * p[0] + p[1] * p[1])
            dr, da = rho - cy.radius[k], jnp.abs(p[2]) - cy.half_height[k]
            a, bb = jnp.maximum(dr, 0.0), jnp.maximum(da, 0.0)
            out, inv = norm_inv(a * a + bb * bb)
            inner = jnp.minimum(jnp.maximum(dr, da), 0.0)
            ds.append(jnp.where(cy.mask[k], out + inner, far))
            if analytic_grad:
                wr = a * inv + jnp.where((inner < 0) & (dr >= da), 1.0, 0.0)
                wa = bb * inv + jnp.where((inner < 0) & (da > dr), 1.0, 0.0)
                gl = [wr * p[0] * irho, wr * p[1] * irho, wa * jnp.sign(p[2])]
                gs.append([sum(r[i, j] * gl[j] for j in range(3)) for i in range(3)])
        d = jnp.stack(ds, -1)
        k = jnp.argmin(d, -1)
        dmin = jnp.take_along_axis(d, k[:, None], -1)[:, 0] - radii
        if not analytic_grad:
            return dmin, None
        g = jnp.stack([jnp.stack(gi, -1) for gi in gs], -2)
        return dmin, jnp.take_along_axis(g, k[:, None, None], -2)[:, 0]

    if not analytic_grad:
        return lambda x, world: dist_grad(x, world)[0]

    @jax.custom_vjp
    def dist(x, world):
        return dist_grad(x, world)[0]

    def fwd(x, world):
        d, g = dist_grad(x, world)
        return d, (g, world)

    def bwd(res, ct):
        g, world = res
        return ct[:, None] * g, jax.tree_util.tree_map(jnp.zeros_like, world)

    dist.defvjp(fwd, bwd)
    return dist


# ---------------------------------------------------------------------------------------
# Worker: cost of the collision term


def _matmul_peak(n=2048, repeats=5):
    import jax
    import jax.numpy as jnp
    import numpy as np

    a = jax.random.normal(jax.random.key(0), (n, n), jnp.float32)
    b = jax.random.normal(jax.random.key(1), (n, n), jnp.float32)
    f = jax.jit(jnp.matmul)
    t_jax = time_fn(f, a, b, sync=jax.block_until_ready, min_repeats=repeats, min_time=0.5)
    an, bn = np.asarray(a), np.asarray(b)
    t_np = time_fn(np.matmul, an, bn, min_repeats=repeats, min_time=0.5)
    flops = 2.0 * n ** 3
    return {"n": n, "jax_gflops": flops / t_jax["min_s"] / 1e9,
            "numpy_gflops": flops / t_np["min_s"] / 1e9,
            "jax_gflops_median": flops / t_jax["median_s"] / 1e9,
            "peak_gflops": max(flops / t_jax["min_s"], flops / t_np["min_s"]) / 1e9}


def _xla_flops(jitted, *args) -> float:
    try:
        ca = jitted.lower(*args).compile().cost_analysis()
        if isinstance(ca, list):
            ca = ca[0]
        return float(ca.get("flops", float("nan")))
    except Exception:  # noqa: BLE001 - cost analysis is best effort
        return float("nan")


def _parse_md_table(text: str) -> list[dict]:
    """Rows of the first markdown table in text as dicts keyed by the header."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("|")]
    if len(lines) < 3:
        return []
    header = [h.strip() for h in lines[0].strip("|").split("|")]
    rows = []
    for ln in lines[2:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        if len(cells) != len(header) or cells[0].startswith("---"):
            break
        rows.append(dict(zip(header, cells, strict=True)))
    return rows


def hand_flops(num_bodies, num_moving, num_spheres, num_boxes, num_cyl, num_pairs):
    """A rough FLOP count per configuration (forward), by the structure of the kernels."""
    fk = num_moving * (25 + 2 * 45 + 2 * 15) + (num_bodies - num_moving) * (45 + 15) \
        + num_spheres * 18
    dist = num_spheres * (num_boxes * 40 + num_cyl * 45 + (num_boxes + num_cyl))
    pot = num_spheres * 6
    selfp = num_pairs * (3 + 5 + 2 + 6)
    return {"fk": fk, "world_distances": dist, "potential": pot, "self_pairs": selfp,
            "obstacle_cost_forward": fk + dist + pot,
            "obstacle_cost_value_and_grad_approx": 3 * (fk + dist + pot)}


def worker_collision(args):
    import jax
    import jax.numpy as jnp
    import numpy as np

    from chomp_jax.costs import obstacle_costs, obstacle_potential
    from chomp_jax.data import mbm_root
    from chomp_jax.geometry import world_distance
    from chomp_jax.problems.mbm import load_scene
    from chomp_jax.problems.problem import Problem

    rss0 = peak_rss_mib()
    quick = args.quick
    n = 256 if quick else 1024
    out = {"n_configs": n, "scene": "box/scene0001.yaml", "rss_after_import": rss0}
    out["peak"] = _matmul_peak()
    peak = out["peak"]["peak_gflops"]
    log(f"  float32 matmul peak {peak:.1f} GFLOP/s; load {load()}")

    # 1. The colleague's backend benchmark, run as is.
    cmd = [sys.executable, "-u", os.path.join(HERE, "collision_backends.py"), "--n", str(n),
           "--repeats", "5" if quick else "7"]
    if quick:
        cmd += ["--kinematics", "chain"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    out["collision_backends"] = {"command": " ".join(["python"] + cmd[1:]).replace(ROOT + "/",
                                                                                 ""),
                                 "wall_s": time.perf_counter() - t0,
                                 "stdout": proc.stdout[-4000:], "returncode": proc.returncode}
    backends = []
    for r in _parse_md_table(proc.stdout):
        try:
            vg, fw = float(r["v+g median ms"]), float(r["fwd median ms"])
        except (KeyError, ValueError):
            continue
        backends.append({"backend": r.get("backend"), "kinematics": r.get("kinematics", "?"),
                         "value_us_per_config": fw * 1e3 / n,
                         "value_and_grad_us_per_config": vg * 1e3 / n,
                         "value_compile_s": float(r.get("fwd compile s", "nan")),
                         "value_and_grad_compile_s": float(r.get("v+g compile s", "nan"))})
    out["backends"] = backends
    log(f"  collision_backends.py rc={proc.returncode}: {len(backends)} rows; load {load()}")

    # 2. A breakdown of the spheres backend with the default (chain) kinematics. The world is
    # a traced argument of every kernel (as inside solve), never a compile-time constant.
    robot, host, _ = _panda_problem()
    world = load_scene(mbm_root() / "panda" / "box" / "scene0001.yaml")
    rng = np.random.default_rng(0)
    qs = jnp.asarray(rng.uniform(robot.lower, robot.upper, size=(n, robot.dof)), jnp.float32)
    clearance = 0.1
    centers = jax.jit(jax.vmap(robot.sphere_centers))(qs)
    wc = jnp.asarray(rng.normal(size=centers.shape[1:]), jnp.float32)

    def fk_sum(q, w):
        del w
        return jnp.sum(robot.sphere_centers(q) * wc)

    def dist_sum(x, w):
        return jnp.sum(obstacle_potential(world_distance(w, x, robot.radii), clearance))

    def obstacle(q, w):
        return dist_sum(robot.sphere_centers(q), w)

    def self_sum(q, w):
        del w
        return jnp.sum(obstacle_potential(robot.self_distances(robot.sphere_centers(q)),
                                          clearance))

    num_t = 32
    trajs = qs.reshape(n // num_t, num_t, robot.dof)

    def traj_obstacle(traj, w):
        return jnp.sum(obstacle_costs(Problem(robot, w, traj[0], traj[-1]), traj, clearance))

    soa_ad = soa_box_cyl_distance(robot.radii, analytic_grad=False)
    soa_an = soa_box_cyl_distance(robot.radii, analytic_grad=True)

    def soa_dist_sum(x, w):
        return jnp.sum(obstacle_potential(soa_ad(x, w), clearance))

    def soa_an_sum(x, w):
        return jnp.sum(obstacle_potential(soa_an(x, w), clearance))

    def soa_obstacle(q, w):
        return soa_an_sum(robot.sphere_centers(q), w)

    # Self pairs as 21 dense link-pair blocks (the pairs are all sphere pairs of the checked
    # link pairs, and each link's spheres are contiguous): broadcast differences, no gather
    # (whose transpose is a scatter-add) — the same value.
    spheres_of = {}
    for i, lk in enumerate(host.sphere_link):
        spheres_of.setdefault(lk, []).append(i)
    blocks = []
    for a, b in host.self_link_pairs:
        ia, ib = spheres_of[a], spheres_of[b]
        if ia != list(range(ia[0], ia[-1] + 1)) or ib != list(range(ib[0], ib[-1] + 1)):
            blocks = None
            break
        blocks.append((ia[0], ia[-1] + 1, ib[0], ib[-1] + 1))
    radii_np = np.asarray(robot.radii)

    def self_blocks(q, w):
        del w
        x = robot.sphere_centers(q)
        total = 0.0
        for a0, a1, b0, b1 in blocks:
            d = x[a0:a1, None, :] - x[None, b0:b1, :]
            s2 = jnp.sum(d * d, -1)
            pos = s2 > 0
            dist = (jnp.where(pos, jnp.sqrt(jnp.where(pos, s2, 1.0)), 0.0)
                    - radii_np[a0:a1, None] - radii_np[None, b0:b1])
            total = total + jnp.sum(obstacle_potential(dist, clearance))
        return total

    vm = lambda f: jax.vmap(f, in_axes=(0, None))  # noqa: E731
    g_lib = jax.jit(vm(jax.grad(dist_sum)))(centers, world)
    g_alt = jax.jit(vm(jax.grad(soa_an_sum)))(centers, world)
    out["alt_agreement"] = {
        "value_max_abs_diff": float(jnp.max(jnp.abs(jax.jit(vm(dist_sum))(centers, world)
                                                    - jax.jit(vm(soa_an_sum))(centers, world)))),
        "grad_max_abs_diff": float(jnp.max(jnp.abs(g_lib - g_alt))),
        "grad_max_abs": float(jnp.max(jnp.abs(g_lib)))}
    if blocks is not None:
        out["alt_agreement"]["self_blocks_value_max_abs_diff"] = float(jnp.max(jnp.abs(
            jax.jit(vm(self_sum))(qs, world) - jax.jit(vm(self_blocks))(qs, world))))
    kernels = [
        ("fk (chain)", fk_sum, qs),
        ("world distances + potential, given centres", dist_sum, centers),
        ("obstacle cost per configuration (fk + distances + potential)", obstacle, qs),
        ("self-collision cost (fk + 690 pairs)", self_sum, qs),
        (f"obstacle cost of trajectories (T={num_t}, speed-weighted)", traj_obstacle, trajs),
        ("alt: distances + potential, SoA, obstacle slots unrolled (autodiff grad)",
         soa_dist_sum, centers),
        ("alt: distances + potential, SoA, closed-form SDF gradient (custom_vjp)", soa_an_sum,
         centers),
        ("alt: obstacle cost per configuration, fk + the closed-form SoA distances",
         soa_obstacle, qs),
    ]
    if blocks is not None:
        kernels.append(("alt: self-collision cost by 21 link-pair blocks (no gather/scatter)",
                        self_blocks, qs))
    rows = []
    for name, fn, x in kernels:
        fwd = jax.jit(vm(fn))
        vg = jax.jit(vm(jax.value_and_grad(fn)))
        tf = time_fn(fwd, x, world, sync=jax.block_until_ready, min_time=0.3, min_repeats=5)
        tg = time_fn(vg, x, world, sync=jax.block_until_ready, min_time=0.3, min_repeats=5)
        ff, fg = _xla_flops(fwd, x, world), _xla_flops(vg, x, world)
        row = {"kernel": name,
               "value_us_per_config": tf["median_s"] * 1e6 / n,
               "value_and_grad_us_per_config": tg["median_s"] * 1e6 / n,
               "value_min_us_per_config": tf["min_s"] * 1e6 / n,
               "value_and_grad_min_us_per_config": tg["min_s"] * 1e6 / n,
               "xla_flops_value_per_config": ff / n,
               "xla_flops_value_and_grad_per_config": fg / n}
        row["value_gflops"] = ff / tf["median_s"] / 1e9
        row["value_and_grad_gflops"] = fg / tg["median_s"] / 1e9
        row["value_fraction_of_peak"] = row["value_gflops"] / peak
        row["value_and_grad_fraction_of_peak"] = row["value_and_grad_gflops"] / peak
        rows.append(row)
        log(f"  {name}: {row['value_us_per_config']:.2f} / "
            f"{row['value_and_grad_us_per_config']:.2f} us per config; load {load()}")
    out["breakdown"] = rows
    m = host.mj_model
    moving = sum(1 for b in range(1, m.nbody) if m.body_jntnum[b] > 0)
    h = out["hand_flops_per_config"] = hand_flops(
        m.nbody - 1, moving, int(robot.num_spheres), int(np.sum(world.boxes.mask)),
        int(np.sum(world.cylinders.mask)), int(robot.self_pairs.shape[0]))
    # The useful work by hand (XLA's count includes the placement product's zeros and every
    # padded slot): value, and value + gradient as about 3x the value, for the rows whose
    # structure the hand count describes.
    hand_value = {"fk (chain)": h["fk"],
                  "world distances + potential, given centres":
                      h["world_distances"] + h["potential"],
                  "obstacle cost per configuration (fk + distances + potential)":
                      h["obstacle_cost_forward"],
                  "self-collision cost (fk + 690 pairs)": h["fk"] + h["self_pairs"]}
    for row in rows:
        fv = hand_value.get(row["kernel"])
        if fv is None:
            continue
        row["hand_value_fraction_of_peak"] = (
            fv / (row["value_us_per_config"] * 1e-6) / 1e9 / peak)
        row["hand_value_and_grad_fraction_of_peak"] = (
            3 * fv / (row["value_and_grad_us_per_config"] * 1e-6) / 1e9 / peak)
    return out


# ---------------------------------------------------------------------------------------
# Worker: probes of the hot path (point robot, batch 1024)


def _normal_via_primitive(key, count, dtype):
    """``standard_normal`` as of b2f2e25: the words from JAX's threefry primitive."""
    import jax
    import numpy as np
    from jax import lax
    from jax.extend.random import threefry_2x32

    from chomp_jax.linalg.random import normals_from_words

    return normals_from_words(threefry_2x32(jax.random.key_data(key),
                                             lax.iota(np.uint32, count)), dtype)


def worker_probes(args):
    import jax
    import jax.numpy as jnp

    from chomp_jax import PlanContext
    from chomp_jax.collision import SpheresBackend
    from chomp_jax.linalg import cho_solve_banded, sample_banded
    from chomp_jax.planners.metric import smooth_limit_correction
    from chomp_jax.planners.optax_transform import scale_to_max_abs

    rss0 = peak_rss_mib()
    problem, chomp, stomp, metric, seeds, state_cost = _point_setup("float32")
    batch = BATCHES[-1]
    q = seeds(batch)
    n, dof = q.shape[1:]
    num_new = stomp.num_rollouts - stomp.num_reuse
    keys = jax.random.split(jax.random.key(1), batch)
    traj = jnp.concatenate([jnp.broadcast_to(problem.start, (batch, 1, dof)), q,
                            jnp.broadcast_to(problem.goal, (batch, 1, dof))], axis=1)
    rollouts = jnp.broadcast_to(traj[:, None], (batch, num_new) + traj.shape[1:])
    c_ctx = PlanContext(problem, metric, chomp.state_cost(problem, SpheresBackend()))
    s_ctx = PlanContext(problem, metric, state_cost)
    cost = functools.partial(chomp.objective, c_ctx)
    v = lambda f: jax.jit(jax.vmap(f))  # noqa: E731

    from chomp_jax.costs import sphere_world_distances
    from chomp_jax.linalg import standard_normal
    from chomp_jax.numerics import safe_norm

    sph = problem.world.spheres
    w = jnp.asarray(chomp.derivative_weights, q.dtype)

    def cost_direct(x):
        # U of the point robot written directly (2-D, one formula per term, no padding to
        # 3-D, no obstacle groups or masks): the same value as Chomp.objective.
        t = jnp.concatenate([problem.start[None], x, problem.goal[None]], 0)
        dt = 1.0 / (t.shape[0] - 1)
        d = safe_norm(t[:, None, :] - sph.center[None, :, :2], -1) - sph.radius
        d = jnp.min(d, -1)
        eps = chomp.clearance
        pot = jnp.where(d < 0, -d + 0.5 * eps, jnp.where(d < eps, 0.5 * (d - eps) ** 2 / eps,
                                                         0.0))
        speed = safe_norm(jnp.gradient(t, dt, axis=0), -1)
        over = jnp.maximum(t - problem.robot.upper, 0) + jnp.maximum(problem.robot.lower - t, 0)
        smooth = 0.0
        for k in range(w.shape[0]):
            diff = jnp.diff(t, n=k + 1, axis=0)
            smooth = smooth + 0.5 * w[k] * dt ** (1 - 2 * (k + 1)) * jnp.sum(diff * diff)
        return (chomp.obstacle_weight * jnp.sum(pot * speed) * dt
                + chomp.joint_limit_weight * 0.5 * jnp.sum(over * over) * dt
                + chomp.smoothness_weight * smooth)

    def full1(x):
        return jnp.concatenate([problem.start[None], x, problem.goal[None]], 0)

    num_k = stomp.num_rollouts
    costs = jax.random.uniform(jax.random.key(3), (batch, num_k, n), q.dtype)
    rollouts16 = jnp.broadcast_to(q[:, None], (batch, num_k, n, dof))

    def probabilities(c, r, x):
        # The probability-weighted noise of Stomp.step (finite costs; same formulas).
        lo, hi = jnp.min(c, axis=0), jnp.max(c, axis=0)
        norm = (c - lo) / jnp.maximum(hi - lo, 1e-12)
        e = jnp.exp(-stomp.temperature * norm)
        return jnp.sum((e / jnp.sum(e, axis=0))[:, :, None] * (r - x), axis=0)

    def reuse_topk(c, r):
        _, keep = jax.lax.top_k(-jnp.sum(c, axis=1), stomp.num_reuse)
        return r[keep], c[keep]

    def reuse_argsort(c, r):
        keep = jnp.argsort(jnp.sum(c, axis=1))[: stomp.num_reuse]
        return r[keep], c[keep]

    # The whole STOMP step, and the same step traced with b2f2e25's normals (identical
    # numbers, checked below): the effect of the unrolled hash inside the fused step.
    from chomp_jax.linalg import banded as banded_mod

    s_state = jax.jit(jax.vmap(lambda x: stomp.init(s_ctx, x)))(q)
    s_step = v(lambda st, k: stomp.step(s_ctx, st, k))
    s_step_primitive = v(lambda st, k: stomp.step(s_ctx, st, k))
    shipped = banded_mod.standard_normal
    banded_mod.standard_normal = lambda key, shape, dtype: _normal_via_primitive(
        key, math.prod(shape), dtype).reshape(shape)
    try:
        same = s_step_primitive(s_state, keys)[0].q  # traced now, with the old normals
    finally:
        banded_mod.standard_normal = shipped
    if not bool(jnp.all(same == s_step(s_state, keys)[0].q)):
        raise RuntimeError("the two normal generators disagree")

    agree = float(jnp.max(jnp.abs(v(cost_direct)(q) - v(lambda x: cost(q=x))(q))))
    scale = float(jnp.max(jnp.abs(v(lambda x: cost(q=x))(q))))
    probes = [
        ("CHOMP: U value", v(lambda x: cost(q=x)), (q,)),
        ("CHOMP: U value+grad (autodiff)", v(jax.value_and_grad(lambda x: cost(q=x))), (q,)),
        ("alt: U value+grad of the same U written directly (2-D, no padding/masks)",
         v(jax.value_and_grad(cost_direct)), (q,)),
        ("CHOMP: sphere_world_distances value+grad (library path)",
         v(jax.value_and_grad(lambda x: jnp.sum(sphere_world_distances(problem, full1(x))[1]))),
         (q,)),
        ("alt: the same distances as safe_norm(x - c) - r directly",
         v(jax.value_and_grad(lambda x: jnp.sum(safe_norm(
             problem.robot.sphere_centers(full1(x))[:, :, None, :] - sph.center, -1)
             - sph.radius))), (q,)),
        ("CHOMP: K^-1 g (two banded scans)", v(lambda x: cho_solve_banded(metric.chol, x)), (q,)),
        ("CHOMP: cap (scale_to_max_abs)",
         v(lambda x: scale_to_max_abs(0.1).update(x, None)[0]), (q,)),
        ("both: smooth joint-limit correction (stops at once: nothing violates)",
         v(lambda x: smooth_limit_correction(x, metric.kinv, problem.robot.lower,
                                             problem.robot.upper)), (q,)),
        ("both: the same, 8 passes forced (limits tightened so every pass runs)",
         v(lambda x: smooth_limit_correction(x, metric.kinv, problem.robot.lower * 0 - 1e-3,
                                             problem.robot.lower * 0 + 1e-3)), (q,)),
        ("STOMP: sample_banded (12 rollouts x 62 x 2)",
         v(lambda k: sample_banded(metric.chol, k, (num_new,), num_cols=dof)), (keys,)),
        ("STOMP: standard_normal (62, 24) only (both Threefry words)",
         v(lambda k: standard_normal(k, (n, num_new * dof), q.dtype)), (keys,)),
        ("alt: the same normals, hash through JAX's threefry primitive (up to b2f2e25)",
         v(lambda k: _normal_via_primitive(k, n * num_new * dof, q.dtype)), (keys,)),
        ("alt: jax.random.normal (62, 24)",
         v(lambda k: jax.random.normal(k, (n, num_new * dof), q.dtype)), (keys,)),
        ("alt: jax.random.normal (62, 12, 2) (the draw up to 5672dab)",
         v(lambda k: jax.random.normal(k, (n, num_new, dof), q.dtype)), (keys,)),
        ("STOMP: state costs of 12 rollouts (64 waypoints)", v(jax.vmap(state_cost)),
         (rollouts,)),
        ("STOMP: probabilities and weighted noise (16 rollouts)", v(probabilities),
         (costs, rollouts16, q)),
        ("STOMP: reuse selection, lax.top_k + gather", v(reuse_topk), (costs, rollouts16)),
        ("alt: reuse selection, argsort + gather (up to 5672dab)", v(reuse_argsort),
         (costs, rollouts16)),
        ("STOMP: one whole step (as in the throughput table)", s_step, (s_state, keys)),
        ("alt: the same step, normals hashed through JAX's threefry primitive (b2f2e25)",
         s_step_primitive, (s_state, keys)),
    ]
    rows = []
    for name, fn, a in probes:
        t = time_fn(fn, *a, sync=jax.block_until_ready, min_time=0.5, min_repeats=7)
        rows.append({"probe": name, "us_per_trajectory": t["median_s"] * 1e6 / batch,
                     "min_us_per_trajectory": t["min_s"] * 1e6 / batch})
        log(f"  {name}: {rows[-1]['us_per_trajectory']:.2f} us/traj; load {load()}")
    return {"batch": batch, "num_waypoints": T_POINT, "rows": rows, "rss_after_import": rss0,
            "direct_cost_max_abs_diff": agree, "cost_max_abs": scale}


# ---------------------------------------------------------------------------------------
# Worker: time to a valid trajectory on the Panda scenes


def worker_solve(args):
    import jax

    import chomp_jax as cj
    from chomp_jax.data import mbm_root
    from chomp_jax.problems.mbm import load_scene_folder, pad_problems
    from chomp_jax.robots.mujoco_robot import load_robot

    rss0 = peak_rss_mib()
    quick = args.quick
    limit = 10 if quick else None
    planner = cj.Chomp(obstacle_weight=1000.0, clearance=0.1)
    robot, _ = load_robot(mbm_root() / "panda")
    out = {"planner": "Chomp(obstacle_weight=1000.0, clearance=0.1)", "num_waypoints": 32,
           "num_seeds": 16, "limit_per_scene": limit, "scenes": [], "rss_after_import": rss0}
    sync = jax.block_until_ready

    def compile_solve(prob, num_waypoints, num_seeds):
        solve = jax.jit(functools.partial(cj.solve, num_waypoints=num_waypoints,
                                          num_seeds=num_seeds))
        t0 = time.perf_counter()
        compiled = solve.lower(prob, planner, jax.random.key(0)).compile()
        compile_s = time.perf_counter() - t0
        sync(compiled(prob, planner, jax.random.key(0)))  # untimed warm-up
        return compiled, compile_s

    def run_all(compiled, probs):
        recs = []
        for i, p in enumerate(probs):
            t0 = time.perf_counter()
            r = sync(compiled(p, planner, jax.random.key(i)))
            dt = time.perf_counter() - t0
            recs.append({"problem": p.name, "solve_s": dt, "success": bool(r.success),
                         "status": cj.status_name(int(r.status)),
                         "iterations": int(r.iterations),
                         "min_distance": float(r.min_distance)})
        return recs

    def summary(recs):
        ts = [r["solve_s"] for r in recs]
        ok = [r["solve_s"] for r in recs if r["success"]]
        return {"num_problems": len(recs), "num_success": len(ok),
                "success_rate": len(ok) / max(1, len(recs)),
                "median_solve_s": statistics.median(ts), "p95_solve_s": percentile(ts, 95),
                "max_solve_s": max(ts),
                "median_solve_s_success": statistics.median(ok) if ok else None,
                "p95_solve_s_success": percentile(ok, 95) if ok else None,
                "median_iterations": statistics.median([r["iterations"] for r in recs])}

    box_probs = None
    for scene in SCENES:
        t0 = time.perf_counter()
        probs = pad_problems(load_scene_folder(mbm_root() / "panda" / scene, robot, limit=limit))
        load_s = time.perf_counter() - t0
        load0 = load()
        compiled, compile_s = compile_solve(probs[0], 32, 16)
        recs = run_all(compiled, probs)
        s = {"scene": scene, "compile_s": compile_s, "load_s": load_s, **summary(recs),
             "load_avg_before": load0, "load_avg_after": load(), "problems": recs}
        out["scenes"].append(s)
        log(f"  solve {scene}: compile {compile_s:.1f} s, median {s['median_solve_s']:.3f} s, "
            f"p95 {s['p95_solve_s']:.3f} s, success {s['num_success']}/{len(recs)}; "
            f"load {load()}")
        if scene == "box":
            box_probs, box_recs = probs, recs
    all_t = [r["solve_s"] for s in out["scenes"] for r in s["problems"]]
    ok_t = [r["solve_s"] for s in out["scenes"] for r in s["problems"] if r["success"]]
    out["median_solve_s"] = statistics.median(all_t)
    out["p95_solve_s"] = percentile(all_t, 95)
    out["median_solve_s_success"] = statistics.median(ok_t) if ok_t else None
    out["success_rate"] = len(ok_t) / len(all_t)

    # Scaling with waypoints and seeds on the first few problems of the box scene.
    few = 3 if quick else 10
    sub = box_probs[:few]
    scaling = [{"num_waypoints": 32, "num_seeds": 16,
                "compile_s": out["scenes"][0]["compile_s"],
                **summary(box_recs[:few])}]
    for num_t, num_s in ((24, 16), (48, 16), (32, 8), (32, 32)):
        compiled, compile_s = compile_solve(sub[0], num_t, num_s)
        recs = run_all(compiled, sub)
        scaling.append({"num_waypoints": num_t, "num_seeds": num_s, "compile_s": compile_s,
                        **summary(recs)})
        log(f"  scaling T={num_t} seeds={num_s}: compile {compile_s:.1f} s, median "
            f"{scaling[-1]['median_solve_s']:.3f} s; load {load()}")
    out["scaling"] = {"scene": "box", "problems": [p.name for p in sub],
                      "rows": sorted(scaling, key=lambda r: (r["num_seeds"],
                                                             r["num_waypoints"]))}
    return out


def worker_solve_variant(args):
    """One scene subset, for comparing XLA settings: compile and solve times in this env."""
    import jax

    import chomp_jax as cj
    from chomp_jax.data import mbm_root
    from chomp_jax.problems.mbm import load_scene_folder, pad_problems
    from chomp_jax.robots.mujoco_robot import load_robot

    rss0 = peak_rss_mib()
    num = 10 if args.quick else 30
    scene = "bookshelf_small"
    planner = cj.Chomp(obstacle_weight=1000.0, clearance=0.1)
    robot, _ = load_robot(mbm_root() / "panda")
    probs = pad_problems(load_scene_folder(mbm_root() / "panda" / scene, robot, limit=num))
    solve = jax.jit(functools.partial(cj.solve, num_waypoints=32, num_seeds=16))
    t0 = time.perf_counter()
    compiled = solve.lower(probs[0], planner, jax.random.key(0)).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(probs[0], planner, jax.random.key(0)))
    ts, ok = [], 0
    for i, p in enumerate(probs):
        t0 = time.perf_counter()
        r = jax.block_until_ready(compiled(p, planner, jax.random.key(i)))
        ts.append(time.perf_counter() - t0)
        ok += bool(r.success)
    log(f"  solve variant ({os.environ.get('XLA_FLAGS', '')}): compile {compile_s:.1f} s, "
        f"median {statistics.median(ts):.3f} s, mean {sum(ts) / len(ts):.3f} s, "
        f"success {ok}/{len(ts)}; load {load()}")
    return {"scene": scene, "num_problems": len(ts), "num_success": ok, "compile_s": compile_s,
            "median_solve_s": statistics.median(ts), "mean_solve_s": sum(ts) / len(ts),
            "p95_solve_s": percentile(ts, 95), "xla_flags": os.environ.get("XLA_FLAGS", ""),
            "rss_after_import": rss0}


# ---------------------------------------------------------------------------------------
# Worker: the cost of user cost terms


def _hand_terms(jnp, cj):
    """The README's Panda terms: hand above a height, upright, away from a point."""
    hand = "panda_hand"

    def above_table(problem, q, height):
        x, _ = cj.link_pose(problem.robot, hand, q)
        return x[:, 2] - height

    def tilt(problem, q):
        _, rot = cj.link_pose(problem.robot, hand, q)
        return 1.0 + rot[:, 2, 2]

    def near(problem, q, point):
        x, _ = cj.link_pose(problem.robot, hand, q)
        return jnp.exp(-jnp.sum((x - point) ** 2, axis=-1) / 0.05)

    return (cj.CostTerm(above_table, weight=100.0, kind="constraint", name="above table",
                        params=jnp.asarray(-0.3)),
            cj.CostTerm(tilt, weight=300.0, name="cup upright"),
            cj.CostTerm(near, weight=100.0, name="away from point",
                        params=jnp.array([0.4, -0.1, 0.2])))


def worker_terms(args):
    import dataclasses

    import jax
    import jax.numpy as jnp
    import numpy as np

    import chomp_jax as cj
    from chomp_jax.data import mbm_root
    from chomp_jax.problems.builtin import seed_point2d
    from chomp_jax.problems.mbm import load_scene_folder, pad_problems
    from chomp_jax.robots.mujoco_robot import load_robot

    rss0 = peak_rss_mib()
    num = 5 if args.quick else 20
    sync = jax.block_until_ready
    out = {"rss_after_import": rss0, "sections": []}

    def measure(label, probs, planner, terms, num_waypoints, num_seeds, rounds):
        variants = {"builtin": (), "terms_weight0": tuple(
            dataclasses.replace(t, weight=0.0) for t in terms), "terms": terms}
        compiled, compile_s = {}, {}
        solve = jax.jit(functools.partial(cj.solve, num_waypoints=num_waypoints,
                                          num_seeds=num_seeds))
        for name, ts in variants.items():
            t0 = time.perf_counter()
            compiled[name] = solve.lower(probs[0], planner, jax.random.key(0), ts).compile()
            compile_s[name] = time.perf_counter() - t0
            sync(compiled[name](probs[0], planner, jax.random.key(0), ts))  # warm-up
        load0 = load()
        recs = []
        for i, p in enumerate(probs):
            rec = {"problem": p.name or str(i)}
            best = dict.fromkeys(variants, math.inf)
            for _ in range(rounds):  # the variants interleaved; the best of the rounds
                for name, ts in variants.items():
                    t0 = time.perf_counter()
                    r = sync(compiled[name](p, planner, jax.random.key(i), ts))
                    best[name] = min(best[name], time.perf_counter() - t0)
                    rec[name] = {"solve_s": best[name], "success": bool(r.success),
                                 "iterations": int(r.iterations),
                                 "trajectory": np.asarray(r.trajectory)}
            same = np.array_equal(rec["builtin"]["trajectory"],
                                  rec["terms_weight0"]["trajectory"])
            for name in variants:
                rec[name].pop("trajectory")
            rec["weight0_same_trajectory"] = bool(same)
            recs.append(rec)

        def ratio(name):
            return statistics.median(r[name]["solve_s"] / r["builtin"]["solve_s"] for r in recs)

        # One vmapped CHOMP step over the seeds, with and without the terms.
        metric = cj.plan_context(probs[0], planner, num_waypoints).metric
        q0 = cj.make_seeds(probs[0], metric, jax.random.key(0), num_seeds, num_waypoints,
                           0.5)[:, 1:-1]
        steps = {}
        for name, ts in (("builtin", ()), ("terms", terms)):
            ctx = cj.plan_context(probs[0], planner, num_waypoints, terms=ts)
            states = jax.vmap(lambda q, ctx=ctx: planner.init(ctx, q))(q0)
            steps[name] = (jax.jit(jax.vmap(lambda st, ctx=ctx: planner.step(ctx, st, None))),
                           states)
        step_us = dict.fromkeys(steps, math.inf)
        for _ in range(5):  # interleaved rounds; the smallest median of each
            for name, (step, states) in steps.items():
                t = time_fn(step, states, min_time=0.1, sync=sync)["median_s"] * 1e6
                step_us[name] = min(step_us[name], t)
        sec = {"label": label, "num_problems": len(recs), "num_waypoints": num_waypoints,
               "num_seeds": num_seeds, "terms": [t.name for t in terms],
               "compile_s": compile_s, "load_avg_before": load0, "load_avg_after": load(),
               "median_solve_s": {n: statistics.median(r[n]["solve_s"] for r in recs)
                                  for n in variants},
               "total_solve_s": {n: sum(r[n]["solve_s"] for r in recs) for n in variants},
               "success": {n: sum(r[n]["success"] for r in recs) for n in variants},
               "ratio_weight0": ratio("terms_weight0"), "ratio_terms": ratio("terms"),
               "weight0_same_trajectory": all(r["weight0_same_trajectory"] for r in recs),
               "step_us": step_us, "step_ratio": step_us["terms"] / step_us["builtin"],
               "problems": recs}
        log(f"  terms {label}: solve ratio (weight 0) {sec['ratio_weight0']:.3f}, "
            f"(weights on) {sec['ratio_terms']:.3f}, step ratio {sec['step_ratio']:.3f}, "
            f"same trajectories {sec['weight0_same_trajectory']}; load {load()}")
        return sec

    robot, _ = load_robot(mbm_root() / "panda")
    probs = pad_problems(load_scene_folder(mbm_root() / "panda" / "box", robot, limit=num))
    out["sections"].append(measure("panda box", probs, cj.Chomp(), _hand_terms(jnp, cj),
                                   32, 16, 3 if args.quick else 5))

    def bump(problem, q, point):
        return jnp.exp(-jnp.sum((q - point) ** 2, axis=-1) / 0.05)

    point_terms = (cj.CostTerm(bump, weight=10.0, name="away from a point",
                               params=jnp.array([0.4, -0.7])),)
    out["sections"].append(measure("point2d", [seed_point2d()] * (4 if args.quick else 10),
                                   cj.Chomp(), point_terms, 32, 4, 5))
    out["custom_cost_solve_ratio"] = out["sections"][0]["ratio_weight0"]
    return out


WORKERS = {"point2d": worker_point2d, "panda": worker_panda, "collision": worker_collision,
           "memory": worker_memory, "probes": worker_probes, "solve": worker_solve,
           "solve_variant": worker_solve_variant, "terms": worker_terms}


# ---------------------------------------------------------------------------------------
# Orchestration and report


def machine_info() -> dict:
    import importlib.metadata as md

    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    versions = {}
    for pkg in ("jax", "jaxlib", "numpy", "scipy", "mujoco", "mujoco-mjx", "optax"):
        try:
            versions[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            versions[pkg] = None
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, cwd=ROOT).stdout.strip()
    except OSError:
        commit = None
    try:
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "chomp_jax"],
                               capture_output=True, text=True, cwd=ROOT).stdout.split("\n")
        dirty = [ln[3:] for ln in dirty if ln.strip()]
    except OSError:
        dirty = None
    try:
        mem_gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 30
    except (ValueError, OSError):
        mem_gib = None
    backend, kinds = _jax_devices()
    return {"cpu_model": cpu, "cores": os.cpu_count(), "memory_gib": mem_gib,
            "python": platform.python_version(), "platform": platform.platform(),
            "versions": versions, "git_commit": commit,
            "library_files_modified_in_working_tree": dirty, "device": backend,
            "jax_devices": kinds,
            "gpu": ", ".join(kinds) if backend == "gpu" else "none"}


def _jax_devices() -> tuple[str | None, list[str]]:
    """JAX's default backend and its devices' kinds, asked of a fresh interpreter (the
    orchestrator itself never imports JAX; the workers time on that default device)."""
    code = ("import json, jax; print(json.dumps([jax.default_backend(), "
            "[d.device_kind for d in jax.devices()]]))")
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=300, env=base_env())
        backend, kinds = json.loads(out.stdout.strip().splitlines()[-1])
        return backend, list(kinds)
    except (OSError, ValueError, IndexError, subprocess.TimeoutExpired):
        return None, []


def base_env(**changes: str) -> dict:
    """os.environ with XLA_FLAGS as this process found it, plus ``changes``.

    Each worker's own ``import chomp_jax`` (or an older library's) then sets its options.
    """
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    if XLA_FLAGS_AT_START is not None:
        env["XLA_FLAGS"] = XLA_FLAGS_AT_START
    env.update(changes)
    return env


def run_worker(name, quick, extra=(), env=None, tree=ROOT, label=""):
    """Run one worker in a subprocess; return its JSON result (with memory and load).

    ``tree`` is the checkout whose ``benchmarks/run.py`` runs the worker (``run_before``
    passes an older one); ``label`` prefixes the log lines.
    """
    env = base_env() if env is None else env
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        path = f.name
    script = os.path.join(tree, "benchmarks", "run.py")
    cmd = [sys.executable, "-u", script, "--worker", name, "--worker-out",
           path] + (["--quick"] if quick else []) + list(extra)
    name = label + name
    log(f"[{name}{' ' + ' '.join(extra) if extra else ''}] load {load()}")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=tree)
    wall = time.perf_counter() - t0
    try:
        with open(path) as f:
            res = json.load(f)
    except (OSError, json.JSONDecodeError):
        res = {"error": f"worker {name} failed with return code {proc.returncode}"}
    finally:
        if os.path.exists(path):
            os.unlink(path)
    res["wall_s"] = wall
    log(f"[{name}] done in {wall:.0f} s; load {load()}")
    return res


def run_before(commit: str, quick: bool) -> dict:
    """Run the point2d and solve_variant workers of an older commit (its own library).

    A temporary ``git worktree`` of ``commit`` is put first on ``PYTHONPATH`` so that its
    ``chomp_jax`` (and its ``benchmarks/reference.py``) is imported instead of ours.
    """
    sha = subprocess.run(["git", "rev-parse", "--short", commit], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout.strip()
    tree = tempfile.mkdtemp(prefix="chomp_jax_before_")
    subprocess.run(["git", "worktree", "add", "--detach", tree, sha], cwd=ROOT, check=True,
                   capture_output=True)
    out = {"commit": sha}
    try:
        # The old tree's default data path (../shared/data beside it) does not exist.
        from chomp_jax.data import data_root

        env = base_env(PYTHONPATH=tree, CHOMP_JAX_DATA=str(data_root()))
        for name, extra in (("point2d", ["--dtype", "float32"]), ("solve_variant", [])):
            out[name] = run_worker(name, quick, extra, env=env, tree=tree,
                                   label=f"before {sha}: ")
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", tree], cwd=ROOT,
                       capture_output=True)
    return out


def _load_str(la) -> str:
    if isinstance(la, dict):
        return f"{la.get('before', ['?'])[0]} → {la.get('after', ['?'])[0]} (1-min)"
    return str(la)


def _pct(fraction):
    """A fraction as a percentage with two decimals (``–`` where there is none)."""
    return _fmt(None if fraction is None else 100 * fraction, 2)


def _fmt(x, nd=1):
    if x is None:
        return "–"
    if isinstance(x, float):
        if x != x:
            return "nan"
        if abs(x) >= 100:
            return f"{x:,.0f}"
        return f"{x:.{nd}f}"
    return str(x)


def tables(res: dict) -> str:
    """Markdown tables of a results dict."""
    out = []
    m = res.get("machine", {})
    out.append(f"Machine: {m.get('cpu_model')}, {m.get('cores')} cores; JAX device "
               f"{m.get('device')} ({', '.join(m.get('jax_devices') or []) or '?'}); jax "
               f"{m.get('versions', {}).get('jax')}, numpy {m.get('versions', {}).get('numpy')}, "
               f"scipy {m.get('versions', {}).get('scipy')}, mujoco "
               f"{m.get('versions', {}).get('mujoco')}; {res.get('date')}; "
               f"{'--quick' if res.get('quick') else 'full run'}; load average at start "
               f"{res.get('load_avg_start')}, end {res.get('load_avg_end')}.")
    variant_titles = {"point2d_float32": "",
                      "point2d_float32_xla_default": " — CHOMP_JAX_NO_XLA_FIX=1 (XLA's default"
                                                     " options, YNNPACK fusions on)",
                      "point2d_float64": "",
                      "point2d_float32_legacy_emitters": f" — XLA_FLAGS += {LEGACY_EMITTERS}"
                                                         " (the library's flag up to 5672dab)"}
    for key, title in variant_titles.items():
        sec = res.get(key)
        if not sec or "rows" not in sec:
            continue
        out.append(f"\n### Throughput, 2-D point robot, {T_POINT} waypoints, ours in "
                   f"{sec['dtype']}{title} (reference: NumPy float64), "
                   f"load {_load_str(sec.get('load_avg'))}\n")
        out.append("| batch | CHOMP ours traj-it/s | ours, 10 its in one scan | reference "
                   "| speedup (scan) | STOMP ours traj-it/s | ours, scan | reference "
                   "| speedup (scan) |")
        out.append("|---|---|---|---|---|---|---|---|---|")
        for r in sec["rows"]:
            out.append(
                f"| {r['batch']} | {_fmt(r['ours_chomp_traj_it_per_s'])} "
                f"| {_fmt(r['ours_chomp_scan10_traj_it_per_s'])} "
                f"| {_fmt(r['ref_chomp_traj_it_per_s'])} | {_fmt(r['chomp_speedup'])}× "
                f"({_fmt(r['chomp_speedup_scan10'])}×) "
                f"| {_fmt(r['ours_stomp_traj_it_per_s'])} "
                f"| {_fmt(r['ours_stomp_scan10_traj_it_per_s'])} "
                f"| {_fmt(r['ref_stomp_traj_it_per_s'])} | {_fmt(r['stomp_speedup'])}× "
                f"({_fmt(r['stomp_speedup_scan10'])}×) |")
    sec = res.get("panda")
    if sec and "rows" in sec:
        out.append(f"\n### Throughput, Panda ({sec['num_spheres']} spheres, "
                   f"{sec['num_self_pairs']} self pairs), MBM {sec['scene']}, ours float32, "
                   f"load {_load_str(sec.get('load_avg'))}\n")
        out.append("| waypoints | batch | CHOMP ours traj-it/s | STOMP ours traj-it/s "
                   "| compile s (CHOMP / STOMP) |")
        out.append("|---|---|---|---|---|")
        for r in sec["rows"]:
            out.append(f"| {r['num_waypoints']} | {r['batch']} "
                       f"| {_fmt(r['ours_chomp_traj_it_per_s'])} "
                       f"| {_fmt(r['ours_stomp_traj_it_per_s'])} "
                       f"| {_fmt(r['ours_chomp_compile_s'])} / "
                       f"{_fmt(r['ours_stomp_compile_s'])} |")
        out.append("\n| waypoints | reference batch | CHOMP ref traj-it/s | STOMP ref traj-it/s "
                   "| CHOMP speedup (ours best batch) | STOMP speedup (ours best batch) |")
        out.append("|---|---|---|---|---|---|")
        for r in sec.get("ref_rows", []):
            t = r["num_waypoints"]
            out.append(f"| {t} | {r['batch']} | {_fmt(r['ref_chomp_traj_it_per_s'], 2)} "
                       f"| {_fmt(r['ref_stomp_traj_it_per_s'], 2)} "
                       f"| {_fmt(sec['speedup'][str(t)]['chomp'])}× "
                       f"| {_fmt(sec['speedup'][str(t)]['stomp'])}× |")
    sec = res.get("collision")
    if sec and "breakdown" in sec:
        pk = sec["peak"]
        out.append(f"\n### Collision term, Panda vs MBM {sec['scene']}, {sec['n_configs']} "
                   f"configurations, float32; peak (2048³ float32 matmul): "
                   f"{pk['peak_gflops']:.0f} GFLOP/s (jax {pk['jax_gflops']:.0f}, numpy "
                   f"{pk['numpy_gflops']:.0f}); load {_load_str(sec.get('load_avg'))}\n")
        if sec.get("backends"):
            out.append("| backend (collision_backends.py) | kinematics | value µs/config "
                       "| value+grad µs/config | compile s (value / v+g) |")
            out.append("|---|---|---|---|---|")
            for b in sec["backends"]:
                out.append(f"| {b['backend']} | {b['kinematics']} "
                           f"| {_fmt(b['value_us_per_config'], 2)} "
                           f"| {_fmt(b['value_and_grad_us_per_config'], 2)} "
                           f"| {_fmt(b['value_compile_s'])} / "
                           f"{_fmt(b['value_and_grad_compile_s'])} |")
        out.append("\n| spheres backend, chain FK | value µs/config | v+g µs/config "
                   "| XLA kFLOP/config (value / v+g) | GFLOP/s (value / v+g) "
                   "| % of peak (value / v+g) | % of peak, hand count (value / v+g) |")
        out.append("|---|---|---|---|---|---|---|")
        for r in sec["breakdown"]:
            out.append(f"| {r['kernel']} | {_fmt(r['value_us_per_config'], 2)} "
                       f"| {_fmt(r['value_and_grad_us_per_config'], 2)} "
                       f"| {_fmt(r['xla_flops_value_per_config'] / 1e3)} / "
                       f"{_fmt(r['xla_flops_value_and_grad_per_config'] / 1e3)} "
                       f"| {_fmt(r['value_gflops'], 2)} / {_fmt(r['value_and_grad_gflops'], 2)} "
                       f"| {_fmt(100 * r['value_fraction_of_peak'], 2)} / "
                       f"{_fmt(100 * r['value_and_grad_fraction_of_peak'], 2)} "
                       f"| {_pct(r.get('hand_value_fraction_of_peak'))} / "
                       f"{_pct(r.get('hand_value_and_grad_fraction_of_peak'))} |")
        h = sec["hand_flops_per_config"]
        out.append(f"\nRough hand count per configuration (forward): FK {h['fk']:,}, world "
                   f"distances {h['world_distances']:,}, potential {h['potential']:,} → "
                   f"{h['obstacle_cost_forward']:,} FLOP (value+grad ≈ 3×: "
                   f"{h['obstacle_cost_value_and_grad_approx']:,}); self pairs "
                   f"{h['self_pairs']:,}.")
    sec = res.get("probes")
    if sec and "rows" in sec:
        out.append(f"\n### Where the time goes: point robot, batch {sec['batch']}, "
                   f"{sec['num_waypoints']} waypoints, float32, "
                   f"load {_load_str(sec.get('load_avg'))}\n")
        out.append("| component | µs per trajectory (median) | min |")
        out.append("|---|---|---|")
        for r in sec["rows"]:
            out.append(f"| {r['probe']} | {_fmt(r['us_per_trajectory'], 2)} "
                       f"| {_fmt(r['min_us_per_trajectory'], 2)} |")
    sec = res.get("solve")
    if sec and "scenes" in sec:
        lim = sec.get("limit_per_scene")
        first = f", first {lim} problems per scene" if lim else ""
        out.append(f"\n### Time to a valid trajectory, Panda, {sec['planner']}, T=32, "
                   f"16 seeds{first}\n")
        out.append("| scene | problems | success | compile s | median solve s | p95 solve s "
                   "| median (successes) s | p95 (successes) s | median iterations "
                   "| load (1-min) |")
        out.append("|---|---|---|---|---|---|---|---|---|---|")
        for s in sec["scenes"]:
            out.append(f"| {s['scene']} | {s['num_problems']} | {s['num_success']} "
                       f"| {_fmt(s['compile_s'])} | {_fmt(s['median_solve_s'], 3)} "
                       f"| {_fmt(s['p95_solve_s'], 3)} | {_fmt(s['median_solve_s_success'], 3)} "
                       f"| {_fmt(s['p95_solve_s_success'], 3)} | {s['median_iterations']} "
                       f"| {s['load_avg_before'][0]} |")
        out.append(f"| all | {sum(s['num_problems'] for s in sec['scenes'])} "
                   f"| {sum(s['num_success'] for s in sec['scenes'])} | "
                   f"| {_fmt(sec['median_solve_s'], 3)} | {_fmt(sec['p95_solve_s'], 3)} "
                   f"| {_fmt(sec['median_solve_s_success'], 3)} | | | |")
        sc = sec.get("scaling")
        if sc:
            out.append(f"\nScaling on {len(sc['problems'])} problems of {sc['scene']}:\n")
            out.append("| waypoints | seeds | compile s | median solve s | max solve s "
                       "| success |")
            out.append("|---|---|---|---|---|---|")
            for r in sc["rows"]:
                out.append(f"| {r['num_waypoints']} | {r['num_seeds']} | {_fmt(r['compile_s'])} "
                           f"| {_fmt(r['median_solve_s'], 3)} | {_fmt(r['max_solve_s'], 3)} "
                           f"| {r['num_success']}/{r['num_problems']} |")
    bef = res.get("before")
    if bef and "rows" in bef.get("point2d", {}) and "rows" in res.get("point2d_float32", {}):
        out.append(f"\n### Before / after, same run: library at {bef['commit']} vs this tree "
                   "(each its own process, float32, its own `import chomp_jax` flags)\n")
        out.append("| measure | batch | before | after | after / before |")
        out.append("|---|---|---|---|---|")
        now = {r["batch"]: r for r in res["point2d_float32"]["rows"]}
        for r0 in bef["point2d"]["rows"]:
            r1 = now.get(r0["batch"])
            if r1 is None or r0["batch"] not in (1, 1024):
                continue
            for key, label in (("ours_chomp_traj_it_per_s", "CHOMP ours traj-it/s"),
                               ("ours_chomp_scan10_traj_it_per_s", "CHOMP ours, scan10"),
                               ("ref_chomp_traj_it_per_s", "CHOMP reference traj-it/s"),
                               ("chomp_speedup", "CHOMP speedup over its reference"),
                               ("ours_stomp_traj_it_per_s", "STOMP ours traj-it/s"),
                               ("ours_stomp_scan10_traj_it_per_s", "STOMP ours, scan10"),
                               ("ref_stomp_traj_it_per_s", "STOMP reference traj-it/s"),
                               ("stomp_speedup", "STOMP speedup over its reference")):
                out.append(f"| {label} | {r0['batch']} | {_fmt(r0[key])} | {_fmt(r1[key])} "
                           f"| {_fmt(r1[key] / r0[key], 2)}× |")
        sv0 = bef.get("solve_variant", {})
        sv1 = res.get("solve_xla_variants", {}).get("default", {})
        if "median_solve_s" in sv0 and "median_solve_s" in sv1:
            for key, label in (("median_solve_s", "Panda median solve s"),
                               ("mean_solve_s", "Panda mean solve s"),
                               ("compile_s", "Panda compile s")):
                out.append(f"| {label} ({sv0['scene']} × {sv0['num_problems']}) | | "
                           f"{_fmt(sv0[key], 3)} | {_fmt(sv1[key], 3)} "
                           f"| {_fmt(sv1[key] / sv0[key], 2)}× |")
            out.append(f"| Panda success | | {sv0['num_success']}/{sv0['num_problems']} "
                       f"| {sv1['num_success']}/{sv1['num_problems']} | |")
    var = res.get("solve_xla_variants")
    if var:
        out.append("\n### Panda solve under XLA:CPU settings (same problems, same run)\n")
        out.append("| variant | XLA_FLAGS | problems | success | compile s | median solve s "
                   "| mean solve s |")
        out.append("|---|---|---|---|---|---|---|")
        for k, v in var.items():
            if "median_solve_s" not in v:
                continue
            out.append(f"| {k} | `{v['xla_flags']}` | {v['scene']} × {v['num_problems']} "
                       f"| {v['num_success']} | {_fmt(v['compile_s'])} "
                       f"| {_fmt(v['median_solve_s'], 3)} | {_fmt(v['mean_solve_s'], 3)} |")
    sec = res.get("terms")
    if sec and sec.get("sections"):
        out.append("\n### User cost terms (`CostTerm`): CHOMP solve and step with and without "
                   f"them, load {_load_str(sec.get('load_avg'))}\n")
        out.append("| problems | T × seeds | terms | compile s: built-in / terms | median solve s: "
                   "built-in / weight 0 / weights on | solve ratio, weight 0 (same "
                   "trajectory) | solve ratio, weights on | successes: built-in / weights on "
                   "| step µs: built-in / terms (ratio) |")
        out.append("|---|---|---|---|---|---|---|---|---|")
        for t in sec["sections"]:
            m, c = t["median_solve_s"], t["compile_s"]
            out.append(
                f"| {t['label']} × {t['num_problems']} | {t['num_waypoints']} × "
                f"{t['num_seeds']} | {', '.join(t['terms'])} | {_fmt(c['builtin'])} / "
                f"{_fmt(c['terms_weight0'])} | {_fmt(m['builtin'], 3)} / "
                f"{_fmt(m['terms_weight0'], 3)} / {_fmt(m['terms'], 3)} "
                f"| **{_fmt(t['ratio_weight0'], 2)}×** "
                f"({'yes' if t['weight0_same_trajectory'] else 'no'}) "
                f"| {_fmt(t['ratio_terms'], 2)}× | {t['success']['builtin']} / "
                f"{t['success']['terms']} | {_fmt(t['step_us']['builtin'])} / "
                f"{_fmt(t['step_us']['terms'])} ({_fmt(t['step_ratio'], 2)}×) |")
    mem = res.get("memory_peaks")
    if mem:
        out.append("\n### Peak resident memory (each in its own process)\n")
        out.append("| process | peak RSS MiB (VmHWM) | RSS after imports MiB |")
        out.append("|---|---|---|")
        for k, v in mem.items():
            out.append(f"| {k} | {_fmt(v.get('peak_mib'))} | {_fmt(v.get('after_import_mib'))} |")
    keys = [k for k in res if k.endswith(("_speedup", "_speedup_min"))
            or k.startswith("panda_median") or k == "custom_cost_solve_ratio"]
    if keys:
        out.append("\nKey numbers: " + ", ".join(f"`{k}` = {_fmt(res[k], 2)}" for k in keys))
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="reduced run (< 10 min)")
    parser.add_argument("--out", default=os.path.join(HERE, "results.json"))
    parser.add_argument("--only", nargs="+", choices=SECTIONS, help="run these sections only")
    parser.add_argument("--worker", choices=sorted(WORKERS), help=argparse.SUPPRESS)
    parser.add_argument("--worker-out", help=argparse.SUPPRESS)
    parser.add_argument("--dtype", default="float32", help=argparse.SUPPRESS)
    parser.add_argument("--before", metavar="COMMIT",
                        help="also run the point2d and solve-variant workers of the library "
                             "at COMMIT (a temporary git worktree), back to back in this run")
    args = parser.parse_args()

    if args.worker:
        la0 = load()
        t0 = time.perf_counter()
        res = WORKERS[args.worker](args)
        res["worker_s"] = time.perf_counter() - t0
        res["load_avg"] = {"before": la0, "after": load()}
        res["peak_rss"] = peak_rss_mib()
        res.setdefault("xla_flags", os.environ.get("XLA_FLAGS", ""))
        with open(args.worker_out, "w") as f:
            json.dump(res, f)
        return

    t_start = time.perf_counter()
    sections = args.only or SECTIONS
    res = {"command": "python benchmarks/run.py" + (" --quick" if args.quick else ""),
           "quick": args.quick,
           "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
           "machine": machine_info(), "load_avg_start": load()}
    if args.only:
        res["command"] += " --only " + " ".join(args.only)
    log(f"chomp_jax benchmarks ({'quick' if args.quick else 'full'}): {res['machine']['cpu_model']}"
        f", {res['machine']['cores']} cores, load {res['load_avg_start']}")
    # XLA:CPU variants, each in its own process: what the library installs at import
    # (default: YNNPACK fusions off), XLA's own default, and the previous library default
    # (legacy fusion emitters process-wide, as chomp_jax did up to 5672dab).
    xla_default_env = base_env(CHOMP_JAX_NO_XLA_FIX="1")
    legacy_env = base_env(XLA_FLAGS=((XLA_FLAGS_AT_START or "") + " " + LEGACY_EMITTERS).strip())
    if "point2d" in sections:
        res["point2d_float32"] = run_worker("point2d", args.quick, ["--dtype", "float32"])
        res["point2d_float32_xla_default"] = run_worker(
            "point2d", args.quick, ["--dtype", "float32"], env=xla_default_env)
        if not args.quick:
            res["point2d_float64"] = run_worker("point2d", args.quick, ["--dtype", "float64"])
            res["point2d_float32_legacy_emitters"] = run_worker(
                "point2d", args.quick, ["--dtype", "float32"], env=legacy_env)
    if args.before:
        res["before"] = run_before(args.before, args.quick)
    if "memory" in sections:
        res["memory_b1024"] = run_worker("memory", args.quick)
    if "probes" in sections:
        res["probes"] = run_worker("probes", args.quick)
    if "panda" in sections:
        res["panda"] = run_worker("panda", args.quick)
    if "collision" in sections:
        res["collision"] = run_worker("collision", args.quick)
    if "solve" in sections:
        res["solve"] = run_worker("solve", args.quick)
        variants = {"default": None, "xla_default": xla_default_env}
        if not args.quick:
            variants["legacy_emitters"] = legacy_env
        res["solve_xla_variants"] = {k: run_worker("solve_variant", args.quick, env=e)
                                     for k, e in variants.items()}
    if "terms" in sections:
        res["terms"] = run_worker("terms", args.quick)
        if "custom_cost_solve_ratio" in res["terms"]:
            res["custom_cost_solve_ratio"] = res["terms"]["custom_cost_solve_ratio"]
    res["load_avg_end"] = load()
    res["total_wall_s"] = time.perf_counter() - t_start

    # Key numbers.
    for dt in ("float32", "float64"):
        sec = res.get(f"point2d_{dt}", {})
        for r in sec.get("rows", []):
            if r["batch"] == 1024:
                sfx = "" if dt == "float32" else "_float64"
                res[f"chomp_point2d_b1024_speedup{sfx}"] = r["chomp_speedup"]
                res[f"stomp_point2d_b1024_speedup{sfx}"] = r["stomp_speedup"]
                for a in ("chomp", "stomp"):
                    if f"{a}_speedup_min" in r:
                        res[f"{a}_point2d_b1024_speedup_min{sfx}"] = r[f"{a}_speedup_min"]
                if dt == "float32":
                    res["chomp_point2d_b1024_speedup_scan10"] = r["chomp_speedup_scan10"]
                    res["stomp_point2d_b1024_speedup_scan10"] = r["stomp_speedup_scan10"]
    pan = res.get("panda", {})
    if "rows" in pan and pan.get("ref_rows"):
        pan["speedup"] = {}
        for t in (32, 64):
            best = {a: max(r[f"ours_{a}_traj_it_per_s"] for r in pan["rows"]
                           if r["num_waypoints"] == t) for a in ("chomp", "stomp")}
            refr = [r for r in pan["ref_rows"] if r["num_waypoints"] == t]
            refv = {a: statistics.median(r[f"ref_{a}_traj_it_per_s"] for r in refr)
                    for a in ("chomp", "stomp")}
            pan["speedup"][str(t)] = {a: best[a] / refv[a] for a in best}
            res[f"chomp_panda_T{t}_speedup"] = pan["speedup"][str(t)]["chomp"]
            res[f"stomp_panda_T{t}_speedup"] = pan["speedup"][str(t)]["stomp"]
    if "median_solve_s" in res.get("solve", {}):
        res["panda_median_solve_s"] = res["solve"]["median_solve_s"]
        res["panda_median_solve_s_success"] = res["solve"]["median_solve_s_success"]
        res["panda_success_rate"] = res["solve"]["success_rate"]
    peaks = {}
    names = {"solve": "Panda solve run (3 scenes + scaling)",
             "memory_b1024": "ours only, point robot batch 1024 (largest batch)",
             "panda": "Panda throughput (largest batch: "
                      f"{max((r['batch'] for r in pan.get('rows', [])), default='?')})",
             "point2d_float32": "point robot throughput, all batches + reference",
             "collision": "collision term", "probes": "probes"}
    for k, label in names.items():
        sec = res.get(k)
        if sec and "peak_rss" in sec:
            peaks[label] = {"peak_mib": sec["peak_rss"].get("VmHWM_mib",
                                                            sec["peak_rss"]["ru_maxrss_mib"]),
                            "after_import_mib": sec.get("rss_after_import", {}).get("VmRSS_mib")}
    res["memory_peaks"] = peaks
    if "Panda solve run (3 scenes + scaling)" in peaks:
        res["panda_peak_rss_mib"] = peaks["Panda solve run (3 scenes + scaling)"]["peak_mib"]
    if "ours only, point robot batch 1024 (largest batch)" in peaks:
        res["largest_batch_peak_rss_mib"] = peaks[
            "ours only, point robot batch 1024 (largest batch)"]["peak_mib"]

    res["tables_markdown"] = tables(res)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(res, f, indent=1)
    log("\n" + res["tables_markdown"])
    log(f"\nwrote {args.out} in {res['total_wall_s']:.0f} s")


if __name__ == "__main__":
    main()
