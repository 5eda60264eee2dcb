"""A real hyperparameter sweep on MotionBenchMaker Panda problems, and its throughput.

Runs ``chomp-jax sweep configs/sweep_mbm_panda.yaml`` (CHOMP, step size x obstacle weight x
clearance) on the problems of the chosen scenes (default box, bookshelf_small, table_pick:
300 problems, 299 feasible) and prints the best 10 combinations. Then the same sweep, or
the first ``--throughput-limit`` problems per scene of it, on every mode, each a
``chomp-jax sweep`` process of its own:

- ``queue``: in-process, vmapped lanes refilled as items stop (the default engine);
- ``vmap``: in-process, one vmapped solve per chunk of items (no refilling);
- ``loop``: in-process, a Python loop over one compiled solve;
- ``local``: ``--executor local --workers N`` (``--worker-engine``, default loop);
- ``ray``: ``--executor ray --workers N`` on a local Ray cluster (likewise).

Throughput is problem·combinations per second of the solving session's wall time (worker
start, problem loading and compiles included: what a user waits for), and, for the
in-process modes, after compilation too. Every mode's folder is a resumable sweep folder:
run the script again with the same arguments and it continues each mode where it stopped
(``--resume``; a finished mode is only read back). The persistent compilation cache is on
(``$CHOMP_JAX_CACHE_DIR``), as for any ``chomp-jax`` command.

  python experiments/sweep_scale.py --out runs/sweep_scale                  # full
  python experiments/sweep_scale.py --limit 20 --grid-size 4,2,2 \\
      --throughput-limit 5 --out runs/sweep_scale_small                     # reduced
  python experiments/sweep_scale.py --grid-size 4,2,2 --throughput-limit 2 --interleave 2

``--interleave ROUNDS`` times the three in-process engines on the same items in one process,
alternating (queue, vmap, loop, queue, ...), so that their figures share the machine's load.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
CONFIG = os.path.join(ROOT, "configs", "sweep_mbm_panda.yaml")
GRID = {"step_size": [0.1, 0.2, 0.3, 0.5],
        "obstacle_weight": [100.0, 300.0, 1000.0, 3000.0],
        "clearance": [0.05, 0.1]}
MODES = ("queue", "vmap", "loop", "local", "ray")


def problem_folder(out: str, robot: str, scenes: list[str]) -> str:
    """A folder of links to the chosen scene folders and the robot files (in shared data)."""
    from chomp_jax.data import data_root

    src = os.path.join(data_root(), "motionbenchmaker", robot)
    dst = os.path.join(out, "problems")
    os.makedirs(dst, exist_ok=True)
    names = scenes + [n for n in os.listdir(src) if os.path.isfile(os.path.join(src, n))]
    for name in names:
        link = os.path.join(dst, name)
        if not os.path.lexists(link):
            os.symlink(os.path.join(src, name), link)
    return dst


def sweep(mode: str, folder: str, common: list[str], workers: int, log,
          worker_engine: str = "loop") -> dict:
    """Run (or resume) one mode's sweep; return its metadata."""
    args = ["chomp-jax", "sweep", CONFIG, "--out", folder, *common]
    if mode in ("queue", "vmap", "loop"):
        args += ["--set", f"sweep.engine={mode}"]
    else:
        args += ["--executor", mode, "--workers", str(workers),
                 "--set", f"sweep.engine={worker_engine}"]
    meta_path = os.path.join(folder, "metadata.json")
    if os.path.isfile(meta_path):
        with open(meta_path) as fh:
            meta = json.load(fh)
        if meta.get("status") == "complete":
            return meta
    if os.path.isdir(folder) and os.listdir(folder):
        args.append("--resume")
    t0 = time.perf_counter()
    print(f"[{time.strftime('%H:%M:%S')}] {mode}: {' '.join(args)}", file=log, flush=True)
    subprocess.run(args, check=True, stdout=log, stderr=subprocess.STDOUT)
    print(f"[{time.strftime('%H:%M:%S')}] {mode}: {time.perf_counter() - t0:.0f} s",
          file=log, flush=True)
    with open(meta_path) as fh:
        return json.load(fh)


def interleaved(config: str, common: list[str], limit: int | None, rounds: int,
                width: int) -> None:
    """The three in-process engines on the same items, in one process, A B C A B C ...

    Each engine is compiled (and warmed) once; every round solves every item once per
    engine; throughput is items / wall time of the engine's run (no compile).
    """
    import jax
    import numpy as np

    from chomp_jax import runtime
    from chomp_jax.app.commands import build_problems, solve_kwargs
    from chomp_jax.app.config import build_planner, load_config
    from chomp_jax.app.sweep import SweepWorker
    from chomp_jax.runtime.queue import Engine

    sets = []
    for i in range(0, len(common), 2):
        sets.append(common[i + 1])
    sets.append("problems.limit=" + ("null" if limit is None else str(limit)))
    cfg = load_config(config, sets)
    keys_swept, combos = cfg.sweep.combinations()
    with jax.enable_x64(cfg.x64):
        problems = build_problems(cfg)
        spec = SweepWorker(cfg, problems).spec
        keys = runtime.problem_keys(cfg.seed, len(problems))
        pc = cfg.planner(cfg.sweep.planner)
        planners = [build_planner(type(pc)(pc.name, pc.label, {**pc.params, **c}))
                    for c in combos]
        items = np.array([(c, j) for c in range(len(combos)) for j in range(len(problems))])
        engines = {e: Engine(solve_kwargs(cfg, spec), engine=e, width=width)
                   for e in ("queue", "vmap", "loop")}
        walls = {e: [] for e in engines}
        for r in range(rounds + 1):  # round 0 compiles and warms
            for name, eng in engines.items():
                t0 = time.perf_counter()
                out = eng.run(problems, planners, items, keys)
                if r:
                    walls[name].append(time.perf_counter() - t0)
                    print(f"round {r} {name}: {time.perf_counter() - t0:.1f} s, "
                          f"{np.mean(out.result.success):.1%} success, load {load()}",
                          flush=True)
                else:
                    print(f"{name}: compile {eng.compile_time_s:.1f} s", flush=True)
    print(f"\n## In-process engines, interleaved ({len(items)} items, {rounds} round(s), "
          f"{width} lanes)\n")
    print("| engine | wall per round (s) | items/s | vs loop |")
    print("|---|---|---|---|")
    loop = len(items) / float(np.median(walls["loop"]))
    for name, w in walls.items():
        rate = len(items) / float(np.median(w))
        print(f"| {name} | {' / '.join(f'{x:.1f}' for x in w)} | {rate:.3g} | "
              f"{rate / loop:.2f}x |")


def load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="runs/sweep_scale")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--scenes", default="box,bookshelf_small,table_pick")
    ap.add_argument("--limit", type=int, default=None, help="problems per scene (all)")
    ap.add_argument("--grid-size", default="4,4,2",
                    help="values of step_size, obstacle_weight, clearance taken (first n)")
    ap.add_argument("--throughput-limit", type=int, default=None,
                    help="problems per scene of the throughput runs (default: --limit)")
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--worker-engine", default="loop", choices=("queue", "vmap", "loop"),
                    help="engine of the local and ray workers (default: the default)")
    ap.add_argument("--chunk-size", type=int, default=16, help="lanes (sweep.chunk_size)")
    ap.add_argument("--config", default=CONFIG,
                    help="with --interleave: another sweep config (e.g. "
                         "configs/sweep_point2d.yaml: its own problems and grid)")
    ap.add_argument("--interleave", type=int, default=0, metavar="ROUNDS",
                    help="instead: time the in-process engines interleaved in one process "
                         "on the throughput problems, ROUNDS rounds")
    args = ap.parse_args()

    os.makedirs(args.out, exist_ok=True)
    folder = problem_folder(os.path.abspath(args.out), args.robot, args.scenes.split(","))
    sizes = [int(x) for x in args.grid_size.split(",")]
    grid = {k: v[:n] for (k, v), n in zip(GRID.items(), sizes, strict=True)}
    common = ["--set", f"problems.path={folder}", "--set", f"sweep.chunk_size={args.chunk_size}"]
    for k, v in grid.items():
        common += ["--set", f"sweep.grid.{k}={v}"]
    limit = "null" if args.limit is None else str(args.limit)
    tlimit = args.throughput_limit if args.throughput_limit is not None else args.limit
    if args.interleave:
        print(f"load before: {load()}")
        if args.config != CONFIG:
            common = ["--set", f"sweep.chunk_size={args.chunk_size}"]
        interleaved(args.config, common, tlimit, args.interleave, args.chunk_size)
        print(f"load after: {load()}")
        return
    log_path = os.path.join(args.out, "sweep_scale.log")
    with open(log_path, "a") as log:
        print(f"load before: {load()}", file=log, flush=True)
        main_dir = os.path.join(args.out, "main")
        meta = sweep("queue", main_dir, [*common, "--set", f"problems.limit={limit}"],
                     args.workers, log)
        results = {}
        for mode in args.modes.split(","):
            if mode == "queue" and tlimit == args.limit:
                results[mode] = meta
                continue
            results[mode] = sweep(mode, os.path.join(args.out, mode),
                                  [*common, "--set", "problems.limit="
                                   + ("null" if tlimit is None else str(tlimit))],
                                  args.workers, log, args.worker_engine)
        print(f"load after: {load()}", file=log, flush=True)

    with open(os.path.join(main_dir, "sweep.csv")) as fh:
        rows = sorted(csv.DictReader(fh), key=lambda r: int(r["rank"]))
    n = meta["num_problems"]
    print(f"## Best 10 of {meta['num_combinations']} combinations on {n} problems "
          f"({args.scenes}), CHOMP, {meta['engine']} engine\n")
    print("| rank | step_size | obstacle_weight | clearance | success | median time (s) | "
          "p95 time (s) | median length (rad) | median motion (s) |")
    print("|---|---|---|---|---|---|---|---|---|")

    def f(x: str, fmt: str = "{:.3g}") -> str:
        return "-" if x == "" else fmt.format(float(x))

    for r in rows[:10]:
        print(f"| {r['rank']} | {f(r['step_size'])} | {f(r['obstacle_weight'])} | "
              f"{f(r['clearance'])} | {f(r['success_rate'], '{:.1%}')} | "
              f"{f(r['median_time_s'])} | {f(r['p95_time_s'])} | "
              f"{f(r['median_path_length'])} | {f(r['median_duration_s'])} |")
    print(f"\n## Throughput ({tlimit if tlimit is not None else 'all'} problems per scene x "
          f"{meta['num_combinations']} combinations, {args.workers} workers)\n")
    print("| mode | items | session wall (s) | compile (s, summed) | items/s (wall) | "
          "items/s (after compile) | vs loop (wall) |")
    print("|---|---|---|---|---|---|---|")
    base = results.get("loop")
    base_rate = (base["items_solved_this_session"] / base["solve_wall_time_s"]
                 if base and base["items_solved_this_session"] else None)
    for mode, m in results.items():
        items = m["items_solved_this_session"]
        wall = m["solve_wall_time_s"]
        rate = items / wall if items else None
        after = None
        if mode in ("queue", "vmap", "loop") and items and wall > m["compile_time_s"]:
            after = items / (wall - m["compile_time_s"])
        ratio = f"{rate / base_rate:.2f}x" if rate and base_rate else "-"
        print(f"| {mode} | {items} | {wall:.1f} | {m['compile_time_s']:.1f} | "
              f"{'-' if rate is None else f'{rate:.3g}'} | "
              f"{'-' if after is None else f'{after:.3g}'} | {ratio} |")
    print(f"\nLoad (1/5/15 min) now: {load()}; log: {log_path}. Items of a resumed mode "
          "count only the last session's.")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
