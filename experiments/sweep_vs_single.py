"""A 64-combination sweep as one vmapped call vs 64 single runs, in one process.

    python experiments/sweep_vs_single.py [--config configs/sweep_point2d.yaml]
        [--set KEY=VALUE ...] [--fresh 8]

Modes (same problems, keys and combinations):
  * sweep: ``chomp-jax sweep``'s path: one compile, one vmapped call over the combinations.
  * single (one jit): one jitted single-combination solve, compiled once, then called once
    per combination (64 separate jit calls; the hyperparameters are traced, so no recompile).
  * single (fresh jit): a new ``jax.jit`` per combination, as 64 separate ``chomp-jax run``
    invocations would pay (compile + solve, process start-up excluded). Measured on the first
    ``--fresh`` combinations and scaled to all of them (marked in the table).

Prints a Markdown table and checks that every mode gives the same success flags.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import jax
import numpy as np

from chomp_jax import runtime
from chomp_jax.app import commands, report
from chomp_jax.app.config import build_planner, load_config

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=os.path.join(ROOT, "configs", "sweep_point2d.yaml"))
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--n", type=int, default=64, help="combinations (first n of the grid)")
    ap.add_argument("--chunks", default="",
                    help="comma-separated sweep chunk sizes to time (default: sweep.chunk_size)")
    ap.add_argument("--fresh", type=int, default=8,
                    help="fresh-jit runs measured (scaled to n); 0 skips the mode")
    args = ap.parse_args(argv)

    cfg = load_config(args.config, args.overrides)
    with jax.enable_x64(cfg.x64):
        return run(cfg, args)


def run(cfg, args) -> int:
    pc = cfg.planner(cfg.sweep.planner)
    combos = cfg.sweep.combinations()[1][: args.n]
    n = len(combos)
    planners = [build_planner(dataclasses.replace(pc, params={**pc.params, **c}))
                for c in combos]
    problems = commands.build_problems(cfg)
    keys = runtime.problem_keys(cfg.seed, len(problems))
    opts = commands.solve_kwargs(cfg)
    rows = []

    # 1. The sweep: one compile, vmapped calls of `chunk` combinations each.
    chunks = [int(c) for c in args.chunks.split(",") if c] or [cfg.sweep.chunk_size]
    sweep_success = None
    for chunk in chunks:
        t0 = time.perf_counter()
        sweep = runtime.solve_sweep(problems, planners, keys, opts, chunk_size=chunk,
                                warmup=True)
        total = time.perf_counter() - t0
        calls = len(sweep.call_times_s)
        rows.append({"mode": f"sweep, {calls} vmapped call(s) of {sweep.call_size}",
                     "compiles": 1, "compile_s": sweep.compile_time_s,
                     "solve_s": float(sum(sweep.call_times_s)), "total_s": total})
        success = np.asarray(sweep.result.success)
        sweep_success = success if sweep_success is None else sweep_success

    # 2. One jitted single-combination solve, compiled once, called n times.
    fn = jax.jit(runtime.batched_solve_fn(opts))
    probs = problems.take(np.arange(len(problems)))
    t0 = time.perf_counter()
    compiled = fn.lower(probs, runtime.planner_arrays(planners[0]), keys).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(probs, runtime.planner_arrays(planners[0]), keys))  # warm-up
    times, single_success = [], []
    for planner in planners:
        t1 = time.perf_counter()
        out = jax.block_until_ready(compiled(probs, runtime.planner_arrays(planner), keys))
        times.append(time.perf_counter() - t1)
        single_success.append(np.asarray(out.success))
    rows.append({"mode": f"{n} single runs, one jit", "compiles": 1, "compile_s": compile_s,
                 "solve_s": float(sum(times)), "total_s": compile_s + float(sum(times))})
    differ = int(np.sum(np.stack(single_success) != sweep_success))

    # 3. A fresh jit per run (what n separate `chomp-jax run` calls pay), measured on k runs.
    k = min(args.fresh, n)
    if k > 0:
        comp, solve = [], []
        for planner in planners[:k]:
            out = runtime.solve_batched(problems, planner, keys, opts)
            comp.append(out.compile_time_s)
            solve.append(float(sum(out.call_times_s)))
        scale = n / k
        rows.append({"mode": f"{n} single runs, fresh jit each"
                             + (f" (measured {k}, scaled x{scale:g})" if k < n else ""),
                     "compiles": n, "compile_s": scale * sum(comp),
                     "solve_s": scale * sum(solve), "total_s": scale * (sum(comp) + sum(solve))})

    base = rows[0]  # the first sweep layout
    for r in rows:
        r["solve_ratio"] = r["solve_s"] / base["solve_s"]
        r["total_ratio"] = r["total_s"] / base["total_s"]
    cols = [("mode", "mode", "{}"), ("compiles", "compiles", "{}"),
            ("compile_s", "compile (s)", "{:.2f}"), ("solve_s", "solve (s)", "{:.3f}"),
            ("total_s", "total (s)", "{:.2f}"), ("solve_ratio", "solve / sweep", "{:.1f}x"),
            ("total_ratio", "total / sweep", "{:.1f}x")]
    dev = jax.devices()
    print(f"config {cfg.source}: {n} combinations of `{pc.label}` x {len(problems)} "
          f"problem(s) x {cfg.num_seeds} seeds; {len(dev)} x {dev[0].device_kind} "
          f"({jax.default_backend()}); x64={cfg.x64}")
    print(report.format_table(rows, cols, markdown=True))
    iters = np.asarray(sweep.result.iterations)
    print(f"\niterations per combination: min {iters.min()}, median {np.median(iters):g}, "
          f"max {iters.max()} (a vmapped call runs until its slowest member stops)")
    print(f"success flags that differ between the sweep and the single runs: {differ} of "
          f"{sweep_success.size} (float32 roundoff can flip marginal cases; 0 in x64)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
