"""``chomp-jax sweep``: hyperparameter combinations x a problem set, on any executor.

Every combination solves every problem of the config. The (combination, problem) items of
one static combination (``num_waypoints``, ``num_seeds``, the planner's integer static
fields) share one compiled engine (``runtime.queue.Engine`` of ``sweep.engine``);
items go to the workers in tasks (``runtime.executors``: in this process, local processes or
Ray actors), each worker keeps its engines across tasks, and the driver appends every
finished task's records to ``sweep_items.jsonl`` (one line per item) at once. ``--resume``
skips the items recorded there by the same config (the executor settings may differ), so a
killed driver continues from what was written.

Files: ``sweep.csv`` (one row per combination: validated success rate, median and p95
time to a valid trajectory, median path length, median motion time when timed, median cost
and iterations, rank, Pareto front), ``sweep.jsonl`` (one object per combination with the
same statistics per scene), ``sweep.md`` (the ranked table), ``sweep_pareto.png``
(success vs time, the front marked), ``sweep_heatmap.png`` (2-D grids), ``sweep_items.jsonl``,
``metadata.json``, ``config.yaml``.

Searches (``sweep.search``): ``grid`` (the combinations of ``sweep.grid``), ``random`` and
``tpe`` over ``sweep.space`` (``runtime.search``); TPE runs rounds of ``sweep.batch``
combinations, each told its objective (success first, time second) before the next round.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import sys
import time
from collections.abc import Mapping, Sequence
from functools import partial
from typing import Any

import jax
import numpy as np

from chomp_jax import runtime
from chomp_jax.app import plots, report
from chomp_jax.app.commands import (
    _validate_config,
    build_problems,
    json_safe,
    solve_kwargs,
    timing_spec,
)
from chomp_jax.app.config import (
    Config,
    ConfigError,
    build_planner,
    config_to_dict,
    default_robot_path,
    dump_config,
)
from chomp_jax.app.config.registry import param_specs, planner_classes
from chomp_jax.app.config.schema import SWEEP_SOLVE_KEYS
from chomp_jax.app.inputs import robot_files
from chomp_jax.app.output import (
    SWEEP_FILES,
    OutputError,
    RunInterrupted,
    check_out_dir,
    create_out_dir,
    remove_files,
    signals_interrupt,
)
from chomp_jax.runtime import executors, search
from chomp_jax.runtime.queue import Engine
from chomp_jax.solver import STATUS_NAMES
from chomp_jax.timing import status_name as timing_status_name

ITEMS_FILE = "sweep_items.jsonl"
"""The streamed per-item records of a sweep (what ``--resume`` reads)."""

RUN_KEYS = ("executor", "workers", "address", "task_size", "max_retries")
"""``sweep`` keys that change where a sweep runs, not what it computes (not hashed)."""


def combo_key(params: Mapping[str, Any]) -> str:
    """The identity of a combination: its values as canonical JSON."""
    return json.dumps({k: params[k] for k in sorted(params)}, sort_keys=True)


def sweep_hash(cfg: Config, timing: Any = None) -> str:
    """A short hash of the resolved config without ``out`` and the executor keys."""
    d = config_to_dict(cfg)
    d.pop("out", None)
    for k in RUN_KEYS:
        d["sweep"].pop(k, None)
    if timing is not None:
        d["timing_spec"] = dataclasses.asdict(timing)
    text = json.dumps(d, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def split_static(cfg: Config, params: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split a combination into its static part (one compile each) and its traced part."""
    pc = cfg.planner(cfg.sweep.planner)
    specs = param_specs(planner_classes()[pc.name])
    static = {k: v for k, v in params.items()
              if k in SWEEP_SOLVE_KEYS or (k in specs and specs[k].static)}
    return static, {k: v for k, v in params.items() if k not in static}


def _planner(cfg: Config, params: Mapping[str, Any]) -> Any:
    pc = cfg.planner(cfg.sweep.planner)
    planner_params = {k: v for k, v in params.items() if k not in SWEEP_SOLVE_KEYS}
    return dataclasses.replace(pc, params={**pc.params, **planner_params})


def _options(cfg: Config, static: Mapping[str, Any], spec: Any) -> dict[str, Any]:
    opts = solve_kwargs(cfg, spec)
    opts.update({k: int(v) for k, v in static.items() if k in SWEEP_SOLVE_KEYS})
    return opts


def _timing(cfg: Config, problems: runtime.ProblemSet) -> Any:
    """The config's ``TimingSpec`` (None unless ``timing.enabled``)."""
    urdf = None
    if cfg.problems.kind == "mbm":
        urdf = str(robot_files(cfg.robot.path or default_robot_path(cfg.problems.path))[0])
    return timing_spec(cfg, tuple(problems.robot.joint_names), urdf)


class SweepWorker:
    """Solves sweep tasks; keeps one compiled ``Engine`` per (static combination, width).

    Made once per worker (process, Ray actor, or the driver for ``inprocess``) from the
    config: it loads the problems itself.

    Args:
      cfg: the validated config.
      problems: its problems, when already loaded (the ``inprocess`` driver).
    """

    def __init__(self, cfg: Config, problems: runtime.ProblemSet | None = None):
        self.cfg = cfg
        with jax.enable_x64(cfg.x64):
            self.problems = build_problems(cfg) if problems is None else problems
            self.keys = runtime.problem_keys(cfg.seed, len(self.problems))
        self.spec = _timing(cfg, self.problems)
        self.engines: dict[str, Engine] = {}

    def run(self, payload: Mapping[str, Any]) -> dict[str, Any]:
        """Solve a task; return its records (one per item) and timings.

        Args:
          payload: ``{"static", "width", "combos": [(index, params)], "items": [(combo
            position, problem index)]}`` (``sweep_tasks``).
        """
        cfg = self.cfg
        with jax.enable_x64(cfg.x64):
            static = payload["static"]
            key = combo_key(static) + f"|{payload['width']}"
            if key not in self.engines:
                self.engines[key] = Engine(_options(cfg, static, self.spec),
                                           engine=cfg.sweep.engine, width=payload["width"])
            engine = self.engines[key]
            compiles = engine.compiles
            combos = payload["combos"]
            planners = [build_planner(_planner(cfg, params)) for _, params in combos]
            items = np.asarray(payload["items"], dtype=np.int64).reshape(-1, 2)
            t0 = time.perf_counter()
            out = engine.run(self.problems, planners, items, self.keys)
            wall = time.perf_counter() - t0
        res = out.result
        traj = np.asarray(res.trajectory)
        timed = res.timed
        records = []
        for i, (c, j) in enumerate(items):
            index, params = combos[c]
            name = self.problems.names[j]
            rec = {
                "combination": int(index), "params": dict(params), "problem": name,
                "scene": report.scene_of(name), "success": bool(res.success[i]),
                "status": STATUS_NAMES[int(res.status[i])],
                "iterations": int(res.iterations[i]), "blocks": int(out.blocks[i]),
                "cost": report._float(res.cost[i]),
                "min_distance": report._float(res.min_distance[i]),
                "seed_index": int(res.seed_index[i]), "time_s": float(out.time_s[i]),
                "path_length": report.path_metrics(traj[i])["path_length"],
                "duration_s": None, "timing_status": None,
            }
            if timed is not None:
                rec["duration_s"] = report._float(np.asarray(timed.duration)[i])
                rec["timing_status"] = timing_status_name(int(np.asarray(timed.status)[i]))
            records.append(rec)
        return {"records": records, "compile_time_s": out.compile_time_s,
                "compiles": engine.compiles - compiles,
                "wall_time_s": wall, "solve_time_s": out.wall_time_s, "calls": out.calls,
                "engine": out.engine, "width": out.width, "pid": os.getpid()}


def _combinations(cfg: Config) -> tuple[tuple[str, ...], list[dict[str, Any]]]:
    """The swept keys and the combinations of a grid or random search (not TPE)."""
    sw = cfg.sweep
    if sw.search == "grid":
        return sw.combinations()
    return tuple(sw.space), search.random_combinations(sw.space, sw.trials, cfg.seed)


def _check_combinations(cfg: Config, combos: Sequence[Mapping[str, Any]]) -> None:
    """Build and validate every combination's planner and options (nothing compiled)."""
    seen = set()
    for params in combos:
        static, _ = split_static(cfg, params)
        pc = _planner(cfg, params)
        sub = dataclasses.replace(cfg, num_waypoints=int(static.get("num_waypoints",
                                                                    cfg.num_waypoints)),
                                  num_seeds=int(static.get("num_seeds", cfg.num_seeds)))
        key = combo_key(params)
        if key in seen:
            continue
        seen.add(key)
        try:
            _validate_config([(pc, build_planner(pc))], sub)
        except ConfigError as e:
            raise ConfigError(f"combination {dict(params)}: {e.message}", key=e.key,
                              file=e.file) from None


def _space_corners(space: Mapping[str, Mapping[str, Any]]) -> list[dict[str, float]]:
    return [{k: float(r["low"]) for k, r in space.items()},
            {k: float(r["high"]) for k, r in space.items()}]


def sweep_tasks(cfg: Config, combos: Sequence[tuple[int, Mapping[str, Any]]], todo: set,
                names: Sequence[str], start_id: int = 0, group_combos: int | None = None
                ) -> list[tuple[int, dict[str, Any]]]:
    """The tasks of ``combos`` ((index, params) pairs) for the items in ``todo``.

    Items are grouped by static combination (one engine each) and cut into chunks of
    ``sweep.task_size``. The lanes of a group's engine: ``sweep.chunk_size``, at most its
    items (``group_combos`` combinations per group when given: a TPE round's batch, so
    that every round runs on the same engine).
    """
    groups: dict[str, list[tuple[int, Mapping[str, Any]]]] = {}
    statics: dict[str, dict[str, Any]] = {}
    for index, params in combos:
        static, _ = split_static(cfg, params)
        k = combo_key(static)
        groups.setdefault(k, []).append((index, params))
        statics[k] = static
    sw = cfg.sweep
    tasks = []
    for k, members in groups.items():
        width = max(1, min(sw.chunk_size, (group_combos or len(members)) * len(names)))
        items = [(pos, j) for pos, (index, params) in enumerate(members)
                 for j in range(len(names)) if (combo_key(params), names[j]) in todo]
        size = sw.task_size or 4 * width
        if not sw.task_size and sw.executor != "inprocess":
            # At least 4 tasks per worker: the workers stay evenly loaded to the end.
            size = min(size, max(1, -(-len(items) // (4 * sw.workers))))
        for s in range(0, len(items), size):
            part = items[s:s + size]
            used = sorted({pos for pos, _ in part})
            remap = {pos: i for i, pos in enumerate(used)}
            tasks.append((start_id + len(tasks), {
                "static": statics[k], "width": width,
                "combos": [(members[p][0], dict(members[p][1])) for p in used],
                "items": [(remap[pos], j) for pos, j in part]}))
    return tasks


def _aggregate(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    return report.sweep_stats([r["success"] for r in records],
                              [np.nan if r["cost"] is None else r["cost"] for r in records],
                              [r["iterations"] for r in records],
                              [r["time_s"] for r in records],
                              [r["path_length"] for r in records],
                              [r["duration_s"] for r in records])


def _read_items(path: str, digest: str) -> tuple[dict[tuple[str, str], dict[str, Any]], int]:
    """Records of ``sweep_items.jsonl`` by (combination key, problem).

    Returns:
      ``(records, other)``: the records of this config, and how many were of another.
    """
    if not os.path.isfile(path):
        return {}, 0
    kept, other = {}, 0
    for r in report.read_jsonl(path, tolerant=True):
        if r.get("config_hash") != digest:
            other += 1
            continue
        kept[(combo_key(r["params"]), r["problem"])] = r
    return kept, other


def sweep_command(cfg: Config, argv: Sequence[str], mode: str = "new") -> int:
    """``chomp-jax sweep``: every combination on every problem; CSV, JSONL, table, plots.

    Args:
      cfg: the validated config (``sweep.grid`` non-empty, or a ``sweep.space`` search).
      argv: the command line (recorded in ``metadata.json``).
      mode: ``"new"`` (refuse a non-empty output folder), ``"resume"`` or ``"overwrite"``.

    Returns:
      The exit status (128 + signal number when interrupted).

    Raises:
      ConfigError: a planner or option the core rejects, or an executor or search whose
        package is missing.
      InputError: a bad robot, scene or request file (a sweep needs every problem).
      OutputError: the output folder cannot be used, or holds another config's sweep.
    """
    t_start = time.perf_counter()
    sw = cfg.sweep
    pc = cfg.planner(sw.planner)
    if sw.search == "tpe":
        keys_swept: tuple[str, ...] = tuple(sw.space)
        combos: list[dict[str, Any]] = []
        _check_combinations(cfg, _space_corners(sw.space))
        try:
            tpe = search.TpeSearch(sw.space, cfg.seed)
        except ImportError as e:
            raise ConfigError(str(e), key="sweep.search", file=cfg.source) from None
    else:
        keys_swept, combos = _combinations(cfg)
        if not combos:
            raise ConfigError("the sweep grid is empty", key="sweep.grid", file=cfg.source)
        _check_combinations(cfg, combos)
    if sw.executor == "ray":
        try:
            executors.ray_module()
        except ImportError as e:
            raise ConfigError(str(e), key="sweep.executor", file=cfg.source) from None
    check_out_dir(cfg.out, mode)
    problems = build_problems(cfg)
    names = problems.names
    spec = _timing(cfg, problems)
    worker = SweepWorker(cfg, problems) if sw.executor == "inprocess" else None
    digest = sweep_hash(cfg, spec)
    out_dir = cfg.out
    items_path = os.path.join(out_dir, ITEMS_FILE)
    kept, other = _read_items(items_path, digest) if mode == "resume" else ({}, 0)
    if other and mode == "resume":
        raise OutputError(f"--resume: {items_path} holds results of another config; resume "
                          "with the same config and --set options, or use --overwrite")
    create_out_dir(out_dir)
    if mode == "overwrite":
        remove_files(out_dir, SWEEP_FILES)
    with open(os.path.join(out_dir, "config.yaml"), "w", encoding="utf-8") as fh:
        fh.write(dump_config(cfg))
    report.write_jsonl(items_path, list(kept.values()))
    records: dict[tuple[str, str], dict[str, Any]] = dict(kept)
    stats_run = {"compile_time_s": 0.0, "compiles": 0, "solve_wall_s": 0.0, "tasks": 0,
                 "items": 0,
                 "workers": set(), "engine": sw.engine, "width": None}
    interrupted: RunInterrupted | None = None
    all_combos: list[dict[str, Any]] = list(combos)

    def on_result(task_id: int, result: Mapping[str, Any]) -> None:
        recs = [{**r, "config_hash": digest} for r in result["records"]]
        sink.write(recs)
        for r in recs:
            records[(combo_key(r["params"]), r["problem"])] = r
        stats_run["compile_time_s"] += result["compile_time_s"]
        stats_run["compiles"] += result["compiles"]
        stats_run["tasks"] += 1
        stats_run["items"] += len(recs)
        stats_run["workers"].add(result["pid"])
        stats_run["engine"] = result["engine"]
        stats_run["width"] = result["width"]
        print(f"chomp-jax sweep: {len(records)} item(s) recorded", file=sys.stderr,
              end="\r" if sys.stderr.isatty() else "\n")

    factory = partial(SweepWorker, cfg)
    if worker is not None:
        ex: Any = executors.InProcessExecutor(lambda: worker)
    else:
        ex = executors.make_executor(sw.executor, factory, workers=sw.workers,
                                     address=sw.address, max_retries=sw.max_retries)
    t_solve = time.perf_counter()
    with signals_interrupt() as guard:
        sink = report.JsonlAppender(items_path)
        try:
            with ex:
                if sw.search == "tpe":
                    rounds = -(-sw.trials // sw.batch)
                    next_id = 0
                    for r in range(rounds):
                        n = min(sw.batch, sw.trials - r * sw.batch)
                        asked = tpe.ask(n)
                        _check_combinations(cfg, asked)
                        start = len(all_combos)
                        all_combos.extend(asked)
                        batch = list(enumerate(asked, start))
                        todo = {(combo_key(p), nm) for _, p in batch for nm in names} - \
                            set(records)
                        tasks = sweep_tasks(cfg, batch, todo, names, next_id, sw.batch)
                        next_id += len(tasks)
                        ex.run(tasks, on_result)
                        values = []
                        for _, p in batch:
                            st = _aggregate([records[(combo_key(p), nm)] for nm in names])
                            values.append(search.objective(st["success_rate"],
                                                           st["median_time_s"], len(names)))
                        tpe.tell(values)
                else:
                    todo = {(combo_key(p), nm) for p in combos for nm in names} - set(records)
                    ex.run(sweep_tasks(cfg, list(enumerate(combos)), todo, names), on_result)
        except RunInterrupted as e:
            interrupted = e
        finally:
            sink.close()
        guard.armed = False
    solve_wall = time.perf_counter() - t_solve
    stats_run["solve_wall_s"] = solve_wall
    retries = getattr(ex, "retries", 0)

    n_expected = len(all_combos) * len(names)
    ordered = [records[(combo_key(p), nm)] for p in all_combos for nm in names
               if (combo_key(p), nm) in records]
    report.write_jsonl(items_path, ordered)
    if interrupted is not None:
        meta = _metadata(cfg, argv, digest, t_start, stats_run, retries, len(all_combos),
                         len(names), len(ordered), "interrupted", [])
        report.write_json(os.path.join(out_dir, "metadata.json"), meta)
        print(f"chomp-jax: interrupted ({interrupted.name}): {len(ordered)} of {n_expected} "
              f"(combination, problem) items recorded in {out_dir}/; continue with --resume",
              file=sys.stderr)
        return interrupted.exit_status

    stats = []
    per_scene = []
    scenes = sorted({report.scene_of(nm) for nm in names})
    for p in all_combos:
        recs = [records[(combo_key(p), nm)] for nm in names]
        stats.append(_aggregate(recs))
        per_scene.append({sc: _aggregate([r for r in recs if r["scene"] == sc])
                          for sc in scenes})
    rank, pareto = report.sweep_rank(stats)
    for st, rk, pa in zip(stats, rank, pareto, strict=True):
        st["rank"], st["pareto"] = rk, pa
    report.write_sweep_csv(os.path.join(out_dir, "sweep.csv"), keys_swept, all_combos, stats)
    report.write_jsonl(os.path.join(out_dir, "sweep.jsonl"), [
        {"combination": i, "params": p, **st, "scenes": sc}
        for i, (p, st, sc) in enumerate(zip(all_combos, stats, per_scene, strict=True))])
    timed = spec is not None
    rows, cols = report.sweep_rows(keys_swept, all_combos, stats, ranked=True, timed=timed)
    shown = rows[:50]
    table_md = report.format_table(shown, cols, markdown=True)
    n_items = len(ordered)
    new_items = stats_run["items"]
    throughput = new_items / solve_wall if solve_wall > 0 and new_items else None
    notes = [
        f"{len(all_combos)} combination(s) of planner `{pc.label}` ({sw.search} search) x "
        f"{len(names)} problem(s) = {n_items} items; {cfg.num_seeds} seeds, "
        f"T = {cfg.num_waypoints} unless swept.",
        f"Engine `{stats_run['engine']}` ({stats_run['width'] or sw.chunk_size} lanes), "
        f"executor `{sw.executor}`"
        + (f" ({sw.workers} workers, {len(stats_run['workers'])} used, {retries} "
           "retried round(s))" if sw.executor != "inprocess" else "") + ".",
        f"This session solved {new_items} item(s) in {solve_wall:.2f} s wall"
        + (f" ({throughput:.3g} problem·combinations/s, compiles included)"
           if throughput else "")
        + f"; compile {stats_run['compile_time_s']:.2f} s summed over the workers.",
        "Time per item: " + _time_note(stats_run["engine"]) + " Median and p95 times, path "
        "lengths (joint space, rad) and motion times are over the solved problems; success "
        "is the fine check's verdict.",
        "Ranked by success rate, then median time; `*`: on the Pareto front of success vs "
        "median time."
        + (f" Best 50 of {len(rows)} shown; all in sweep.csv." if len(rows) > 50 else ""),
    ]
    if kept:
        notes.append(f"Resumed: {len(kept)} item(s) were recorded by an earlier session.")
    with open(os.path.join(out_dir, "sweep.md"), "w", encoding="utf-8") as fh:
        fh.write(f"# chomp-jax sweep: {cfg.source}\n\n{table_md}\n\n"
                 + "".join(f"- {x}\n" for x in notes))
        if len(scenes) > 1:
            fh.write("\n## Success rate per scene (best 10)\n\n")
            best = sorted(range(len(all_combos)), key=lambda i: rank[i])[:10]
            fh.write("| rank | " + " | ".join(keys_swept) + " | " + " | ".join(scenes)
                     + " |\n|" + "---|" * (1 + len(keys_swept) + len(scenes)) + "\n")
            for i in best:
                vals = [f"{all_combos[i].get(k, ''):.4g}" for k in keys_swept]
                sc = [f"{per_scene[i][s]['success_rate']:.0%}" for s in scenes]
                fh.write(f"| {rank[i]} | " + " | ".join(vals + sc) + " |\n")
    labels = [", ".join(f"{k}={p[k]:.3g}" for k in keys_swept if k in p) for p in all_combos]
    title = f"{pc.label} on {cfg.problems.kind} ({len(names)} problem(s))"
    pngs = [plots.plot_sweep_pareto(labels, stats, os.path.join(out_dir, "sweep_pareto.png"),
                                    title=title)]
    shape = sw.shape() if sw.search == "grid" else None
    if shape is not None and len(shape) == 2:
        pngs.append(plots.plot_heatmap(keys_swept, [sw.grid[k] for k in keys_swept], stats,
                                       os.path.join(out_dir, "sweep_heatmap.png"),
                                       title=title))
    files = ["sweep.csv", "sweep.jsonl", "sweep.md", ITEMS_FILE, "config.yaml",
             "metadata.json", *(os.path.basename(p) for p in pngs)]
    meta = _metadata(cfg, argv, digest, t_start, stats_run, retries, len(all_combos),
                     len(names), n_items, "complete", files)
    meta["throughput_items_per_s"] = throughput
    report.write_json(os.path.join(out_dir, "metadata.json"), meta)
    if guard.exit_status() is not None:
        return guard.exit_status()
    print(report.format_table(rows[:20], cols))
    print("\n" + "\n".join(notes))
    print(f"\nwrote {out_dir}/: " + " ".join(files))
    return 0


def _time_note(engine: str) -> str:
    return {
        "queue": "its share of the compiled batch calls it took part in (each block call's "
                 "wall time / lanes, for every block it spent in a lane, plus its share of "
                 "its init and finish calls).",
        "vmap": "its call's wall time / the items of the call (a call runs until its "
                "slowest item stops).",
        "loop": "the wall time of its own compiled solve.",
    }.get(engine, "")


def _metadata(cfg: Config, argv: Sequence[str], digest: str, t_start: float,
              stats_run: Mapping[str, Any], retries: int, n_combos: int, n_problems: int,
              n_items: int, status: str, files: Sequence[str]) -> dict[str, Any]:
    return report.run_metadata(
        json_safe(config_to_dict(cfg)), command=argv,
        compile_time_s=stats_run["compile_time_s"],
        wall_time_s=time.perf_counter() - t_start,
        extra={"status": status, "config_file": cfg.source, "config_hash": digest,
               "x64": cfg.x64, "num_problems": n_problems, "num_combinations": n_combos,
               "items_recorded": n_items, "items_expected": n_combos * n_problems,
               "items_solved_this_session": stats_run["items"],
               "solve_wall_time_s": stats_run["solve_wall_s"],
               "compiles": stats_run["compiles"],
               "tasks": stats_run["tasks"], "engine": stats_run["engine"],
               "lanes": stats_run["width"], "executor": cfg.sweep.executor,
               "workers": cfg.sweep.workers, "worker_pids": sorted(stats_run["workers"]),
               "task_retries": retries, "files": sorted(set(files) | {"metadata.json"})})
