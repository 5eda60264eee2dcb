"""A real hyperparameter sweep on MotionBenchMaker problems (Panda by default), and its throughput.

Runs ``chomp-jax sweep configs/sweep_mbm_panda.yaml`` (CHOMP, step size x obstacle weight x
clearance) on the problems of the chosen scenes (default box, bookshelf_small, table_pick:
300 problems, 299 feasible) and prints the best 10 combinations; its folder is a resumable
sweep folder (run the script again and it continues where it stopped).

Then the throughput table, in this one process, on the first ``--throughput-limit``
problems per scene: every mode solves the same (combination, problem) items, interleaved
round by round (queue, vmap, loop, local, ray, queue, ...), so that the modes share the
machine's load:

- ``queue``: in-process, vmapped lanes refilled as items stop;
- ``vmap``: in-process, one vmapped solve per chunk of items (no refilling);
- ``loop``: in-process, a Python loop over one compiled solve;
- ``local``: ``--workers N`` processes (``--worker-engine``, default loop);
- ``ray``: ``--workers N`` actors on a local Ray cluster (likewise);
- ``queue@W``: the queue at W lanes (``--widths``).

Round 0 starts the workers and compiles; throughput is items per second of the median
later round, with its ratio to the loop, and whether every item's (success, iterations,
status) equals the loop's.

  python experiments/sweep_scale.py --out runs/sweep_scale                  # full
  python experiments/sweep_scale.py --limit 5 --grid-size 4,2,2 \\
      --throughput-limit 2 --out runs/sweep_scale_small                     # reduced
  python experiments/sweep_scale.py --throughput-only --grid-size 4,2,2 --throughput-limit 2
  python experiments/sweep_scale.py --config configs/sweep_point2d.yaml --widths 1,4
  python experiments/sweep_scale.py --robot baxter --no-throughput \\
      --scenes bookshelf_tall_easy,bookshelf_tall_medium,bookshelf_tall_hard --limit 10 \\
      --set timing.enabled=false --main-mode local --workers 2 --out runs/sweep_baxter10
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


def throughput(config: str, sets: list[str], limit: int | None, modes: list[str],
               rounds: int, width: int, workers: int, worker_engine: str,
               widths: list[int]) -> None:
    """Every mode on the same items in this one process, interleaved round by round.

    Modes: ``queue`` / ``vmap`` / ``loop`` (in-process ``SweepWorker`` engines), ``queue@W``
    (the queue at W lanes, ``widths``), ``local`` (``workers`` processes) and ``ray``
    (``workers`` actors on a local cluster), the last two with ``worker_engine``. Tasks are
    cut as ``chomp-jax sweep`` cuts them (4 x the lanes; for local/ray at most a quarter of
    a worker's share). Round 0 starts the workers and compiles (its wall time is the
    "first round" column); every later round solves every item once per mode, A B C A B C,
    so that the modes share the machine's load. Throughput: items / median round wall.
    """
    from functools import partial

    import jax
    import numpy as np

    from chomp_jax.app.commands import build_problems
    from chomp_jax.app.config import load_config
    from chomp_jax.app.sweep import SweepWorker, combo_key, split_static, sweep_tasks
    from chomp_jax.runtime import executors

    sets = [*sets, "problems.limit=" + ("null" if limit is None else str(limit))]
    cfg = load_config(config, sets)
    _, combos = cfg.sweep.combinations()
    if any(split_static(cfg, c)[0] for c in combos):
        raise SystemExit("the throughput run needs a grid of traced parameters only")
    with jax.enable_x64(cfg.x64):
        problems = build_problems(cfg)
    items = [(c, j) for c in range(len(combos)) for j in range(len(problems))]
    width = max(1, min(width, len(items)))
    todo = {(combo_key(c), name) for c in combos for name in problems.names}

    def mode_cfg(engine: str):
        return load_config(config, [*sets, f"sweep.engine={engine}"])

    def tasks(lanes: int, executor: str = "inprocess") -> list:
        # Cut exactly as `chomp-jax sweep` cuts them (app.sweep).
        cut = load_config(config, [*sets, f"sweep.chunk_size={lanes}",
                                   f"sweep.executor={executor}", f"sweep.workers={workers}"])
        return sweep_tasks(cut, list(enumerate(combos)), todo, problems.names)

    inproc = {e: SweepWorker(mode_cfg(e), problems) for e in ("queue", "vmap", "loop")
              if e in modes or (e == "queue" and widths)}
    runs: dict[str, tuple] = {}  # mode -> (executor, tasks, engine, lanes)
    for mode in modes:
        if mode in inproc:
            runs[mode] = (executors.InProcessExecutor(lambda w=inproc[mode]: w),
                          tasks(width), mode, width)
        elif mode in ("local", "ray"):
            runs[mode] = (executors.make_executor(
                mode, partial(SweepWorker, mode_cfg(worker_engine)), workers=workers),
                tasks(width, mode), worker_engine, width)
        else:
            raise SystemExit(f"unknown mode {mode!r}")
    for w in widths:
        runs[f"queue@{w}"] = (executors.InProcessExecutor(lambda: inproc["queue"]),
                              tasks(w), "queue", w)
    walls: dict[str, list[float]] = {m: [] for m in runs}
    outcome: dict[str, dict] = {}
    lane_use: dict[str, float] = {}
    per_call: dict[str, float] = {}  # wall per block call (init/finish included)
    try:
        for r in range(rounds + 1):  # round 0: workers start, functions compile
            for mode, (ex, tasks, _, _) in runs.items():
                got: dict = {}
                # lane-blocks run by items, lane-blocks of the block calls, block calls
                use = [0, 0, 0]

                def on_result(task_id, res, got=got, use=use):
                    for rec in res["records"]:
                        got[(rec["combination"], rec["problem"])] = (
                            rec["success"], rec["iterations"], rec["status"])
                    if res["engine"] == "queue":
                        use[0] += sum(rec["blocks"] for rec in res["records"])
                        use[1] += res["calls"] * res["width"]
                        use[2] += res["calls"]

                t0 = time.perf_counter()
                ex.run(tasks, on_result)
                dt = time.perf_counter() - t0
                walls[mode].append(dt)
                outcome[mode] = got
                if use[1]:
                    lane_use[mode] = use[0] / use[1]
                    per_call[mode] = dt / use[2]
                ok = np.mean([v[0] for v in got.values()])
                print(f"round {r} {mode}: {dt:.1f} s, {len(got)} items, {ok:.1%} success, "
                      f"load {load()}", flush=True)
    finally:
        for ex, *_ in runs.values():
            ex.close()
    n = len(items)
    print(f"\n## Throughput, one process, interleaved ({n} items = {len(combos)} "
          f"combinations x {len(problems)} problems, {rounds} timed round(s), "
          f"{workers} workers)\n")
    print("| mode | engine | lanes | first round (s, compile incl.) | timed rounds (s) | "
          "items/s | vs loop | same as loop | lanes used | s per block call |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    rate = {m: n / float(np.median(w[1:])) for m, w in walls.items()}
    base = rate.get("loop")
    for mode, (_, _, engine, lanes) in runs.items():
        w = walls[mode]
        ratio = f"{rate[mode] / base:.2f}x" if base else "-"
        same = "-" if "loop" not in outcome else (
            "yes" if outcome[mode] == outcome["loop"] else
            f"{sum(outcome[mode].get(k) != v for k, v in outcome['loop'].items())} differ")
        print(f"| {mode} | {engine} | {1 if engine == 'loop' else lanes} | {w[0]:.1f} | "
              f"{' / '.join(f'{x:.1f}' for x in w[1:])} | {rate[mode]:.3g} | {ratio} | "
              f"{same} | {f'{lane_use[mode]:.0%}' if mode in lane_use else '-'} | "
              f"{f'{per_call[mode]:.3g}' if mode in per_call else '-'} |")
    print("\n'same as loop': (success, iterations, status) of every item equal to the "
          "loop's. 'lanes used': the queue's lane-blocks that ran an item (the rest idle, "
          "at the end of each task); 's per block call': the last round's wall / its block "
          "calls.")


def load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def best_table(out: str, common: list[str], limit: str, scenes: str, workers: int,
               mode: str) -> None:
    """The real sweep (a resumable ``chomp-jax sweep`` folder) and its best 10 rows."""
    log_path = os.path.join(out, "sweep_scale.log")
    with open(log_path, "a") as log:
        print(f"load before: {load()}", file=log, flush=True)
        main_dir = os.path.join(out, "main")
        meta = sweep(mode, main_dir, [*common, "--set", f"problems.limit={limit}"],
                     workers, log)
        print(f"load after: {load()}", file=log, flush=True)
    with open(os.path.join(main_dir, "sweep.csv")) as fh:
        rows = sorted(csv.DictReader(fh), key=lambda r: int(r["rank"]))
    print(f"## Best 10 of {meta['num_combinations']} combinations on "
          f"{meta['num_problems']} problems ({scenes}), CHOMP, {meta['engine']} engine\n")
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
    print(f"\nLoad (1/5/15 min) now: {load()}; log: {log_path}.\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="runs/sweep_scale")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--scenes", default="box,bookshelf_small,table_pick")
    ap.add_argument("--limit", type=int, default=None, help="problems per scene (all)")
    ap.add_argument("--grid-size", default="4,4,2",
                    help="values of step_size, obstacle_weight, clearance taken (first n)")
    ap.add_argument("--throughput-limit", type=int, default=None,
                    help="problems per scene of the throughput run (default: --limit)")
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--widths", default="",
                    help="also the queue at these lane counts (e.g. 1,4): queue@W modes")
    ap.add_argument("--rounds", type=int, default=2, help="timed rounds of the throughput run")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--worker-engine", default="loop", choices=("queue", "vmap", "loop"),
                    help="engine of the local and ray workers")
    ap.add_argument("--chunk-size", type=int, default=16, help="lanes (sweep.chunk_size)")
    ap.add_argument("--config", default=CONFIG,
                    help="the throughput run's sweep config (e.g. configs/sweep_point2d.yaml: "
                         "its own problems and grid; then no best-10 sweep runs)")
    ap.add_argument("--throughput-only", action="store_true",
                    help="skip the best-10 sweep")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY=VALUE",
                    help="config override of the best-10 sweep and the throughput run "
                         "(repeatable), e.g. timing.enabled=false for a robot without a "
                         "limits file")
    ap.add_argument("--no-throughput", action="store_true",
                    help="only the best-10 sweep")
    ap.add_argument("--main-mode", default="loop", choices=MODES,
                    help="engine (queue, vmap, loop) or executor (local, ray: --workers, "
                         "loop engine) of the best-10 sweep")
    args = ap.parse_args()

    sizes = [int(x) for x in args.grid_size.split(",")]
    grid = {k: v[:n] for (k, v), n in zip(GRID.items(), sizes, strict=True)}
    tlimit = args.throughput_limit if args.throughput_limit is not None else args.limit
    sets = [f"sweep.chunk_size={args.chunk_size}", *args.overrides]
    if args.config == CONFIG:
        os.makedirs(args.out, exist_ok=True)
        folder = problem_folder(os.path.abspath(args.out), args.robot, args.scenes.split(","))
        sets += [f"problems.path={folder}", *(f"sweep.grid.{k}={v}" for k, v in grid.items())]
        if not args.throughput_only:
            common = [x for s in sets for x in ("--set", s)]
            best_table(args.out, common, "null" if args.limit is None else str(args.limit),
                       args.scenes, args.workers, args.main_mode)
    if args.no_throughput:
        return
    print(f"load before the throughput run: {load()}", flush=True)
    throughput(args.config, sets, tlimit, [m for m in args.modes.split(",") if m],
               args.rounds, args.chunk_size, args.workers, args.worker_engine,
               [int(w) for w in args.widths.split(",") if w])
    print(f"\nLoad (1/5/15 min) after: {load()}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
