"""The commands behind ``chomp-jax run`` and ``chomp-jax sweep``: config -> runtime -> files.

``build_problems`` turns a config's problem section into a ``runtime.ProblemSet``;
``run_command`` and ``sweep_command`` solve through ``chomp_jax.runtime`` and write the
results files, the Markdown summary, metadata and plots (``report``, ``plots``).
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from chomp_jax import _xla, runtime
from chomp_jax.app import plots, report
from chomp_jax.app.config import (
    Config,
    ConfigError,
    PlannerConfig,
    build_planner,
    config_to_dict,
    default_robot_path,
    dump_config,
    problem_factories,
    scene_folders,
)
from chomp_jax.app.progress import Progress
from chomp_jax.collision import get_backend
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.mujoco_robot import load_robot
from chomp_jax.solver import STATUS_NAMES, validate_inputs
from chomp_jax.solver.solve import SEEDING


def build_problems(cfg: Config) -> runtime.ProblemSet:
    """Build (or load) the config's problems and stack them on the host.

    Args:
      cfg: the validated config.

    Returns:
      The ``ProblemSet``: the built-in problem of ``problems.kind`` (with
      ``problems.options``), or every MotionBenchMaker problem under ``problems.path``.
    """
    kind = cfg.problems.kind
    if kind == "mbm":
        loaded = load_robot(cfg.robot.path or default_robot_path(cfg.problems.path))
        robot = loaded[0] if isinstance(loaded, tuple) else loaded
        problems = []
        for folder in scene_folders(cfg.problems.path):
            problems += list(load_scene_folder(folder, robot, limit=cfg.problems.limit))
    else:
        problems = [problem_factories()[kind](**cfg.problems.options)]
    return runtime.ProblemSet.from_problems(problems)


def solve_kwargs(cfg: Config) -> dict[str, Any]:
    """Return the static keyword options of ``solve`` from the config."""
    return {"num_waypoints": cfg.num_waypoints, "num_seeds": cfg.num_seeds,
            "backend": cfg.backend, **cfg.solve_options}


def uses_mjx(problems: runtime.ProblemSet, opts: dict[str, Any]) -> bool:
    """Whether the solves run MJX kinematics (compile with ``_xla``'s MJX options)."""
    return _xla.uses_mjx(problems.stacked, get_backend(opts["backend"]).name)


def _validate(problems: runtime.ProblemSet, planner: Any, pc: PlannerConfig,
              cfg: Config) -> None:
    """Raise ``ConfigError`` for input the core rejects (before anything is compiled)."""
    seeding = cfg.solve_options.get("seeding", "local")
    if seeding not in SEEDING:
        raise ConfigError(f"must be one of {', '.join(map(repr, SEEDING))}; got {seeding!r}",
                          key="solve_options.seeding", file=cfg.source)
    try:
        validate_inputs(problems.stacked, planner, cfg.num_waypoints, cfg.num_seeds)
    except (TypeError, ValueError) as e:
        raise ConfigError(str(e), key=f"planners.{pc.label}", file=cfg.source) from None


def _out_dir(cfg: Config) -> str:
    os.makedirs(cfg.out, exist_ok=True)
    return cfg.out


def _is_2d(problems: runtime.ProblemSet) -> bool:
    """2-D point problems are drawn over their obstacles."""
    return problems.robot.name == "point2d"


def run_command(cfg: Config, argv: Sequence[str]) -> int:
    """``chomp-jax run``: solve, write the results files and plots, print the summary.

    Args:
      cfg: the validated config.
      argv: the command line (recorded in ``metadata.json``).

    Returns:
      The exit status.

    """
    t_start = time.perf_counter()
    problems = build_problems(cfg)
    built = [(pc, build_planner(pc)) for pc in cfg.planners]
    for pc, planner in built:
        _validate(problems, planner, pc, cfg)
    mesh = runtime.device_mesh()
    keys = runtime.problem_keys(cfg.seed, len(problems))
    opts = solve_kwargs(cfg)
    n = len(problems)
    calls = runtime.num_calls(n, cfg.batch_size, mesh)
    records: list[dict[str, Any]] = []
    timings: dict[str, Any] = {}
    compile_total = 0.0
    names = STATUS_NAMES
    with Progress(calls * len(built), "solving") as bar:
        for pc, planner in built:
            bar.update(0, label=pc.label)
            out = runtime.solve_batched(problems, planner, keys, opts,
                                        batch_size=cfg.batch_size, mesh=mesh, progress=bar,
                                        warmup=cfg.warmup)
            compile_total += out.compile_time_s
            world_d, self_d = runtime.waypoint_clearance(problems, out.result.trajectory,
                                                         mjx=uses_mjx(problems, opts))
            has_self = problems.robot.self_pairs.shape[0] > 0
            records += report.result_records(
                out.result, problems.names, planner=pc.name, label=pc.label,
                joint_names=problems.robot.joint_names, solve_time_s=out.solve_time_s,
                status_names=names,
                extra={"batch_size": [out.call_size] * n,
                       "waypoint_clearance": list(np.minimum(world_d, self_d)),
                       "waypoint_world_distance": list(world_d),
                       "waypoint_self_distance": list(self_d) if has_self else [None] * n})
            timings[pc.label] = {"compile_time_s": out.compile_time_s,
                                 "call_times_s": out.call_times_s,
                                 "problems_per_call": out.call_size,
                                 "solve_time_total_s": float(np.sum(out.call_times_s))}
    out_dir = _out_dir(cfg)
    report.write_jsonl(os.path.join(out_dir, "results.jsonl"), records)
    rows = report.summarize(records)
    notes = [
        f"config: `{cfg.source}`; {n} problem(s) x {len(built)} planner(s); "
        f"{cfg.num_seeds} seeds; T = {cfg.num_waypoints}; backend `{cfg.backend}`; "
        f"seed {cfg.seed}; {mesh.size} device(s).",
        "Times are wall times after compilation; with several problems per compiled call, "
        "each problem is charged its call's time divided by the problems in the call.",
        "Costs are each planner's own objective (not comparable across planners or weights); "
        "length is the joint-space path length, ∫‖q''‖² the integrated squared "
        "acceleration (time 0..1), both planner-independent.",
        f"Compile time (all planners): {compile_total:.2f} s.",
    ]
    with open(os.path.join(out_dir, "summary.md"), "w", encoding="utf-8") as fh:
        fh.write(report.summary_markdown(rows, title=f"chomp-jax run: {cfg.source}",
                                         notes=notes))
    pngs = [plots.plot_convergence(records, os.path.join(out_dir, "convergence.png"))]
    if _is_2d(problems):
        worlds = {name: problems.world(i) for i, name in enumerate(problems.names)}
        pngs.append(plots.plot_trajectories_2d(records, worlds,
                                               os.path.join(out_dir, "trajectories.png")))
    else:
        pngs.append(plots.plot_clearance(records, os.path.join(out_dir, "clearance.png")))
    if problems.robot.name.startswith("planar"):
        worlds = {name: problems.world(i) for i, name in enumerate(problems.names)}
        pngs.append(plots.plot_arm_2d(records, worlds, runtime.arm_centers(problems, records),
                                      os.path.join(out_dir, "arm.png")))
    with open(os.path.join(out_dir, "config.yaml"), "w", encoding="utf-8") as fh:
        fh.write(dump_config(cfg))
    wall = time.perf_counter() - t_start
    meta = report.run_metadata(
        config_to_dict(cfg), command=argv, compile_time_s=compile_total, wall_time_s=wall,
        extra={"config_file": cfg.source, "x64": cfg.x64, "num_problems": n,
               "num_devices": mesh.size, "planners": timings,
               "files": sorted(os.listdir(out_dir))})
    report.write_json(os.path.join(out_dir, "metadata.json"), meta)
    print(report.format_table(rows))
    print(f"\nwrote {out_dir}/: results.jsonl summary.md metadata.json config.yaml "
          + " ".join(os.path.basename(p) for p in pngs))
    return 0


def sweep_command(cfg: Config, argv: Sequence[str]) -> int:
    """``chomp-jax sweep``: the grid as one compiled vmapped call; table, CSV, heatmap.

    Args:
      cfg: the validated config (with a non-empty ``sweep.grid``).
      argv: the command line (recorded in ``metadata.json``).

    Returns:
      The exit status.

    """
    t_start = time.perf_counter()
    sw = cfg.sweep
    keys_swept, combos = sw.combinations()
    if not combos:
        raise ConfigError("the sweep grid is empty", key="sweep.grid", file=cfg.source)
    pc = cfg.planner(sw.planner)
    pcs = [dataclasses.replace(pc, params={**pc.params, **combo}) for combo in combos]
    planners = [build_planner(p) for p in pcs]
    problems = build_problems(cfg)
    for p, planner in zip(pcs, planners, strict=True):
        _validate(problems, planner, p, cfg)
    mesh = runtime.device_mesh()
    keys = runtime.problem_keys(cfg.seed, len(problems))
    calls = runtime.num_calls(len(combos), sw.chunk_size, mesh)
    with Progress(calls, f"sweep {pc.label}") as bar:
        out = runtime.solve_sweep(problems, planners, keys, solve_kwargs(cfg),
                                  chunk_size=sw.chunk_size, mesh=mesh, progress=bar,
                                  warmup=cfg.warmup)
    size = out.call_size
    res = out.result
    stats = [report.sweep_stats(res.success[i], res.cost[i], res.iterations[i])
             for i in range(len(combos))]
    out_dir = _out_dir(cfg)
    report.write_sweep_csv(os.path.join(out_dir, "sweep.csv"), keys_swept, combos, stats)
    names = STATUS_NAMES
    rows_jsonl = []
    for i, combo in enumerate(combos):
        for j, name in enumerate(problems.names):
            rows_jsonl.append({
                **combo, "problem": name, "planner": pc.name, "label": pc.label,
                "success": bool(res.success[i, j]), "status": names[int(res.status[i, j])],
                "iterations": int(res.iterations[i, j]),
                "cost": report._float(res.cost[i, j]),
                "min_distance": report._float(res.min_distance[i, j]),
                "seed_index": int(res.seed_index[i, j])})
    report.write_jsonl(os.path.join(out_dir, "sweep.jsonl"), rows_jsonl)
    rows, cols = report.sweep_rows(keys_swept, combos, stats)
    table_md = report.format_table(rows, cols, markdown=True)
    shape = sw.shape()
    notes = [
        f"{len(combos)} combinations of planner `{pc.label}` x {len(problems)} problem(s) x "
        f"{cfg.num_seeds} seeds, in {len(out.call_times_s)} compiled call(s) of {size} "
        f"combinations ({mesh.size} device(s)).",
        f"Compile {out.compile_time_s:.2f} s; solve {sum(out.call_times_s):.3f} s in total "
        f"({1e3 * sum(out.call_times_s) / len(combos):.3g} ms per combination).",
    ]
    with open(os.path.join(out_dir, "sweep.md"), "w", encoding="utf-8") as fh:
        fh.write(f"# chomp-jax sweep: {cfg.source}\n\n{table_md}\n\n"
                 + "".join(f"- {x}\n" for x in notes))
    pngs = []
    if shape is not None and len(shape) == 2:
        pngs.append(plots.plot_heatmap(
            keys_swept, [sw.grid[k] for k in keys_swept], stats,
            os.path.join(out_dir, "sweep_heatmap.png"),
            title=f"{pc.label} on {cfg.problems.kind} ({len(problems)} problem(s))"))
    with open(os.path.join(out_dir, "config.yaml"), "w", encoding="utf-8") as fh:
        fh.write(dump_config(cfg))
    wall = time.perf_counter() - t_start
    meta = report.run_metadata(
        config_to_dict(cfg), command=argv, compile_time_s=out.compile_time_s,
        wall_time_s=wall,
        extra={"config_file": cfg.source, "x64": cfg.x64, "num_problems": len(problems),
               "num_combinations": len(combos), "combinations_per_call": size,
               "call_times_s": out.call_times_s,
               "solve_time_total_s": float(np.sum(out.call_times_s)),
               "num_devices": mesh.size, "files": sorted(os.listdir(out_dir))})
    report.write_json(os.path.join(out_dir, "metadata.json"), meta)
    print(report.format_table(rows, cols))
    print("\n" + "\n".join(notes))
    print(f"\nwrote {out_dir}/: sweep.csv sweep.md sweep.jsonl metadata.json config.yaml "
          + " ".join(os.path.basename(p) for p in pngs))
    return 0
