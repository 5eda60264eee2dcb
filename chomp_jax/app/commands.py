"""The command behind ``chomp-jax run`` (and the helpers ``app.sweep`` shares).

``load_problems`` turns a config's problem section into a ``runtime.ProblemSet`` of the
problems that can be planned and a one-line message for each that cannot
(``build_problems``: all or an error); ``run_command`` (and ``app.sweep.sweep_command``)
solve through ``chomp_jax.runtime`` and write the results files, the Markdown summary,
metadata and plots (``report``, ``plots``) into a folder checked by ``app.output``.
``run_command`` streams ``results.jsonl`` (one append per finished compiled call), writes
the summary and metadata on SIGINT / SIGTERM too, and resumes an interrupted run. With
``timing.enabled`` (``timing_spec``) every solve times its trajectory, and the run writes
``trajectories.npz`` (``app.trajectories``) and, for arms, ``timing.png``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from chomp_jax import _xla, runtime
from chomp_jax.app import plots, report, trajectories, view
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
from chomp_jax.app.inputs import load_robot_files, robot_files
from chomp_jax.app.output import (
    RUN_FILES,
    OutputError,
    RunInterrupted,
    check_out_dir,
    create_out_dir,
    remove_files,
    signals_interrupt,
)
from chomp_jax.app.progress import Progress
from chomp_jax.collision import get_backend
from chomp_jax.data import InputError
from chomp_jax.goals.kinds import goal_kind, pose_goals
from chomp_jax.problems.mbm import default_ee_links, scene_entries
from chomp_jax.problems.problem import goal_structure
from chomp_jax.solver import STATUS_NAMES
from chomp_jax.solver.solve import SEEDING
from chomp_jax.solver.validate import validate_options, validate_planner, validate_problem
from chomp_jax.timing import TimingSpec, load_limits
from chomp_jax.timing.limits import KINDS as LIMIT_KINDS

EXIT_INPUT = 2
"""Exit status of a run in which no problem could be planned (bad input everywhere)."""


@dataclass
class LoadedProblems:
    """The problems of a config: the ones that can be planned, and why the others cannot.

    Attributes:
      names: every problem id, in config order (scene folder, then number).
      valid: the ``ProblemSet`` of the problems that can be planned (None: none).
      index: (M,) position in ``names`` of each problem of ``valid`` (its PRNG key is
        ``problem_keys(seed, len(names))[index]``, whatever fails beside it).
      failures: position in ``names`` -> one-line message (file, object or field, what is
        wrong) of each problem that cannot be planned.
      joint_names: the robot's joint names.
      urdf: the URDF the robot was loaded from (``mbm``), None for built-in problems.
    """

    names: tuple[str, ...]
    valid: runtime.ProblemSet | None
    index: np.ndarray
    failures: dict[int, str]
    joint_names: tuple[str, ...]
    urdf: str | None = None


def load_problems(cfg: Config) -> LoadedProblems:
    """Build (or load) the config's problems; a bad problem is kept aside with its message.

    For ``mbm``, every (scene, request) pair is loaded (``scene_entries``) and checked with
    ``validate_problem`` (endpoints within the joint limits, finite values, obstacle
    sizes); a malformed file or a bad value makes that problem a failure naming the file,
    and the others are planned. A robot that cannot be loaded is an error of the whole run.

    Args:
      cfg: the validated config.

    Returns:
      ``LoadedProblems``.

    Raises:
      InputError: the robot files are bad, or a scene folder has no scenes.
      ConfigError: a built-in problem fails validation.
    """
    kind = cfg.problems.kind
    entries: list[tuple[str, Any, str | None, str]] = []  # (name, problem, error, file)
    urdf = None
    if kind == "mbm":
        robot_path = cfg.robot.path or default_robot_path(cfg.problems.path)
        robot = load_robot_files(robot_path)[0]
        urdf = str(robot_files(robot_path)[0])
        ee = cfg.robot.ee_link
        ee_links = (ee,) if isinstance(ee, str) else ee
        if cfg.problems.goal == "pose" and not ee_links:
            try:
                ee_links = default_ee_links(robot)  # the SRDF, read once for every request
            except ValueError as e:
                raise ConfigError(str(e), key="robot.ee_link", file=cfg.source) from None
        goal_options = dict(
            goal=cfg.problems.goal, ee_links=ee_links,
            position_tolerance=cfg.problems.position_tolerance,
            orientation_tolerance=cfg.problems.orientation_tolerance)
        for folder in scene_folders(cfg.problems.path):
            for e in scene_entries(folder, robot, limit=cfg.problems.limit, **goal_options):
                err = None if e.error is None else str(e.error)
                entries.append((e.name, e.problem, err, str(e.request)))
    else:
        problem = problem_factories()[kind](**cfg.problems.options)
        try:
            validate_problem(problem)
        except ValueError as e:
            raise ConfigError(f"the built-in problem is invalid: {e}",
                              key="problems.options" if cfg.problems.options else
                              "problems.kind", file=cfg.source) from None
        robot = problem.robot
        entries.append((problem.name, problem, None, ""))
    valid, index, failures = [], [], {}
    shape = None  # the goal structure of the first valid problem: one per stacked run
    for i, (_name, problem, err, file) in enumerate(entries):
        if err is None:
            try:
                validate_problem(problem)
            except ValueError as e:
                err = str(InputError(str(e), file=file))
        if err is None:
            shape = goal_structure(problem.goal) if shape is None else shape
            if goal_structure(problem.goal) != shape:
                err = str(InputError(
                    f"its goal is a {goal_kind(problem.goal)} goal "
                    f"{_goal_links(problem.goal)}, unlike the run's first problem; one run "
                    "plans one kind of goal (problems.goal)", file=file))
        if err is None:
            valid.append(problem)
            index.append(i)
        else:
            failures[i] = err
    return LoadedProblems(
        names=tuple(e[0] for e in entries),
        valid=runtime.ProblemSet.from_problems(valid) if valid else None,
        index=np.asarray(index, dtype=np.int64),
        failures=failures,
        joint_names=tuple(robot.joint_names),
        urdf=urdf)


def _goal_links(goal: Any) -> str:
    """``"of links ['a', 'b']"`` for a pose goal, else ``""``."""
    if goal_kind(goal) != "pose":
        return ""
    return f"of links {[g.link for g in pose_goals(goal)]}"


def build_problems(cfg: Config) -> runtime.ProblemSet:
    """Build (or load) the config's problems and stack them on the host.

    Args:
      cfg: the validated config.

    Returns:
      The ``ProblemSet``: the built-in problem of ``problems.kind`` (with
      ``problems.options``), or every MotionBenchMaker problem under ``problems.path``.

    Raises:
      InputError: any problem cannot be loaded or is invalid (the first one is named).
    """
    loaded = load_problems(cfg)
    if loaded.failures:
        raise InputError(next(iter(loaded.failures.values())))
    return loaded.valid


def solve_kwargs(cfg: Config, timing: TimingSpec | None = None) -> dict[str, Any]:
    """Return the static keyword options of ``solve`` from the config.

    Args:
      cfg: the validated config.
      timing: the ``TimingSpec`` of ``timing_spec`` (None: the solves are not timed, and
        the options hold no ``timing`` key).
    """
    opts = {"num_waypoints": cfg.num_waypoints, "num_seeds": cfg.num_seeds,
            "backend": cfg.backend, "polish_blocks": cfg.polish_blocks, **cfg.solve_options}
    if timing is not None:
        opts["timing"] = timing
    return opts


def timing_spec(cfg: Config, joint_names: Sequence[str], urdf: str | None
                ) -> TimingSpec | None:
    """The ``TimingSpec`` of the config's ``timing`` section (None when not enabled).

    Limits, later sources winning: the URDF's ``<limit velocity=...>`` (``mbm``; built-in
    problems have no URDF), the ``timing.limits`` YAML, then the ``timing.velocity`` /
    ``acceleration`` / ``jerk`` keys (``chomp_jax.load_limits``); a limit none gives is an
    error unless ``timing.missing`` is ``unbounded``. Built before anything compiles.

    Args:
      cfg: the validated config.
      joint_names: the robot's joints, in configuration order.
      urdf: the robot's URDF, or None.

    Raises:
      ConfigError: one line naming the config key and, for a limits file, the file and its
        key (an unknown section or joint, a wrong count, a non-positive value, a missing
        limit), or ``solve_options.curve`` other than ``spline``.
    """
    t = cfg.timing
    if not t.enabled:
        return None
    if cfg.solve_options.get("curve", "spline") != "spline":
        raise ConfigError("timing follows the spline through the waypoints: it needs "
                          f"'spline', got {cfg.solve_options['curve']!r}",
                          key="solve_options.curve", file=cfg.source)
    overrides = {k: getattr(t, k) for k in LIMIT_KINDS if getattr(t, k) is not None}
    try:
        limits = load_limits(urdf, t.limits, overrides, joint_names=tuple(joint_names),
                             missing=t.missing)
    except ValueError as e:
        msg = " ".join(str(e).split())
        where, _, rest = msg.partition(": ")
        kind = rest.split(":", 1)[0].split(".", 1)[0]
        if where == "overrides":
            key, msg = f"timing.{kind}" if kind in LIMIT_KINDS else "timing", rest
        elif t.limits is not None and where == t.limits:
            key = "timing.limits"
        else:
            key = f"timing.{kind}" if kind in LIMIT_KINDS else "timing"
        msg = msg.replace("load with missing='unbounded'", "set timing.missing: unbounded")
        raise ConfigError(msg, key=key, file=cfg.source) from None
    try:
        return TimingSpec.from_limits(limits, dt=t.dt, max_duration=t.max_duration)
    except ValueError as e:
        msg = str(e)
        name = msg.split(":", 1)[0]
        key = name if name in ("timing.dt", "timing.max_duration") else "timing"
        raise ConfigError(msg.split(": ", 1)[-1], key=key, file=cfg.source) from None


def json_safe(x: Any) -> Any:
    """Plain data with non-finite floats spelled as YAML does (``.inf``, ``-.inf``, ``.nan``).

    ``metadata.json`` is strict JSON; a config may hold ``.inf`` (an unbounded limit).
    """
    if isinstance(x, float) and not math.isfinite(x):
        return ".nan" if math.isnan(x) else (".inf" if x > 0 else "-.inf")
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    return x


def uses_mjx(problems: runtime.ProblemSet, opts: dict[str, Any]) -> bool:
    """Whether the solves run MJX kinematics (compile with ``_xla``'s MJX options)."""
    return _xla.uses_mjx(problems.stacked, get_backend(opts["backend"]).name)


def _validate_config(built: Sequence[tuple[PlannerConfig, Any]], cfg: Config) -> None:
    """Raise ``ConfigError`` for planners and options the core rejects (nothing compiled)."""
    seeding = cfg.solve_options.get("seeding", "local")
    if seeding not in SEEDING:
        raise ConfigError(f"must be one of {', '.join(map(repr, SEEDING))}; got {seeding!r}",
                          key="solve_options.seeding", file=cfg.source)
    try:
        validate_options(cfg.num_waypoints, cfg.num_seeds, **cfg.solve_options)
    except ValueError as e:
        name = str(e).split()[0]
        key = f"solve_options.{name}" if name in cfg.solve_options else name
        raise ConfigError(str(e), key=key, file=cfg.source) from None
    for pc, planner in built:
        try:
            validate_planner(planner)
        except (TypeError, ValueError) as e:
            raise ConfigError(str(e), key=f"planners.{pc.label}", file=cfg.source) from None


def _is_2d(problems: runtime.ProblemSet) -> bool:
    """2-D point problems are drawn over their obstacles."""
    return problems.robot.name == "point2d"


def config_hash(cfg: Config, timing: TimingSpec | None = None) -> str:
    """A short hash of the resolved config without ``out`` (recorded in every result).

    ``--resume`` skips the results recorded with the same hash and refuses a folder holding
    results of another config. With ``timing``, the limits it resolved are hashed too (the
    limits file or the URDF may change while the config does not).
    """
    d = config_to_dict(cfg)
    d.pop("out", None)
    if timing is not None:
        d["timing_spec"] = dataclasses.asdict(timing)
    text = json.dumps(d, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, dict):
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(d, list) and d and all(isinstance(x, dict) for x in d):
        out = {}
        for i, v in enumerate(d):
            out.update(_flat(v, f"{prefix}.{i}"))
        return out
    return {prefix: d}


def _resume_records(cfg: Config, out_dir: str, digest: str, timing: bool = False
                    ) -> list[dict[str, Any]]:
    """The results recorded in ``out_dir`` by a run of the same config (for ``--resume``).

    Raises:
      OutputError: the folder holds results of another config (the differing keys are
        named when its ``config.yaml`` is readable).
    """
    path = os.path.join(out_dir, "results.jsonl")
    if not os.path.isfile(path):
        return []
    records = report.read_jsonl(path, tolerant=True)
    other = sorted({str(r.get("config_hash")) for r in records} - {digest})
    if not other:
        return records
    detail = ""
    try:
        with open(os.path.join(out_dir, "config.yaml"), encoding="utf-8") as fh:
            old = _flat(yaml.safe_load(fh))
        new = _flat(config_to_dict(cfg))
        keys = sorted(k for k in set(old) | set(new) if k != "out" and old.get(k) != new.get(k))
        if keys:
            detail = f" (keys that differ: {', '.join(keys[:6])}{', ...' if len(keys) > 6 else ''})"
        elif timing:
            detail = (" (the same keys, but the limits read from timing.limits or the robot's "
                      "URDF differ)")
    except (OSError, yaml.YAMLError):
        pass
    raise OutputError(f"--resume: {path} holds results of another config{detail}; resume "
                      "with the same config and --set options, or use --overwrite")


def _print_failures(failures: dict[int, str], names: Sequence[str], level: str,
                    limit: int = 20) -> None:
    items = sorted(failures.items())
    for i, msg in items[:limit]:
        print(f"chomp-jax: {level}: problem {names[i]}: {msg}", file=sys.stderr)
    if len(items) > limit:
        print(f"chomp-jax: {level}: ... and {len(items) - limit} more problem(s) with bad "
              "input (listed in summary.md)", file=sys.stderr)


def run_command(cfg: Config, argv: Sequence[str], mode: str = "new") -> int:
    """``chomp-jax run``: solve, stream ``results.jsonl``, write the summary and plots.

    Each finished compiled call (one problem with ``batch_size`` 1) is appended to
    ``results.jsonl`` and flushed at once. On SIGINT or SIGTERM the results so far are kept
    and ``summary.md`` and ``metadata.json`` are written, marked interrupted; ``mode
    "resume"`` then skips the problems already recorded with the same config (the final
    files are as if the run had gone in one go). A problem with bad input ends as an
    ``invalid_input`` record naming its file, and the others are planned. With
    ``timing.enabled`` the records carry ``report.TIMING_KEYS``, ``trajectories.npz`` is
    rewritten at the end of every session (``trajectories.write_trajectories``: how it stays
    complete across ``--resume``), ``summary.md`` gets a motion-time table and arm runs a
    ``timing.png`` of the first three trajectories of the file.

    Args:
      cfg: the validated config.
      argv: the command line (recorded in ``metadata.json``).
      mode: ``"new"`` (refuse a non-empty folder), ``"resume"`` or ``"overwrite"``.

    Returns:
      The exit status: 0 when the run completed (even with some problems of bad input),
      2 when no problem could be planned, 128 + signal number when interrupted.

    Raises:
      ConfigError: a planner or option the core rejects.
      InputError: bad robot files.
      OutputError: the output folder cannot be used.

    """
    t_start = time.perf_counter()
    built = [(pc, build_planner(pc)) for pc in cfg.planners]
    _validate_config(built, cfg)
    out_dir = cfg.out
    check_out_dir(out_dir, mode)

    loaded = load_problems(cfg)
    spec = timing_spec(cfg, loaded.joint_names, loaded.urdf)
    digest = config_hash(cfg, spec)
    previous = _resume_records(cfg, out_dir, digest, spec is not None) \
        if mode == "resume" else []
    names = loaded.names
    n_all = len(names)
    if loaded.valid is None:
        if n_all == 1:
            print(f"chomp-jax: error: {loaded.failures[0]}", file=sys.stderr)
        else:
            _print_failures(loaded.failures, names, "error")
            print(f"chomp-jax: error: nothing to plan: all {n_all} problems have bad input",
                  file=sys.stderr)
        return EXIT_INPUT
    _print_failures(loaded.failures, names, "warning")
    problems = loaded.valid
    position = {name: i for i, name in enumerate(names)}

    create_out_dir(out_dir)
    if mode == "overwrite":
        remove_files(out_dir, RUN_FILES)
    written: list[str] = []
    labels = [pc.label for pc, _ in built]
    traj_path = os.path.join(out_dir, trajectories.FILE)
    old_tables: dict[str, np.ndarray] = {}
    if spec is not None and previous and os.path.isfile(traj_path):
        try:
            old_tables = trajectories.read_trajectories(traj_path)[0]
        except OutputError:
            old_tables = {}
    kept: dict[tuple[str, str], dict[str, Any]] = {}
    for rec in previous:
        key = (rec.get("label"), rec.get("problem"))
        if rec.get("status") != report.INVALID_INPUT and key[0] in labels and \
                key[1] in position and position[key[1]] not in loaded.failures:
            # A trajectory whose samples never reached trajectories.npz (a killed process)
            # is solved again (deterministically), so that the file is complete.
            if spec is not None and trajectories.exported(rec) and \
                    trajectories.npz_key(*key) not in old_tables:
                continue
            kept[key] = rec
    tables = {k: old_tables[k] for k in (trajectories.npz_key(*key) for key in kept)
              if k in old_tables}
    results_path = os.path.join(out_dir, "results.jsonl")
    report.write_jsonl(results_path, list(kept.values()))
    written.append("results.jsonl")
    with open(os.path.join(out_dir, "config.yaml"), "w", encoding="utf-8") as fh:
        fh.write(dump_config(cfg))
    written.append("config.yaml")
    prev_meta = _read_json(os.path.join(out_dir, "metadata.json")) if mode == "resume" else {}
    sessions = list(prev_meta.get("sessions") or [])

    mesh = runtime.device_mesh()
    all_keys = runtime.problem_keys(cfg.seed, n_all)
    keys = all_keys[loaded.index]
    opts = solve_kwargs(cfg, spec)
    mjx = uses_mjx(problems, opts)
    has_self = problems.robot.self_pairs.shape[0] > 0
    todo = {pc.label: [j for j, name in enumerate(problems.names) if (pc.label, name) not in kept]
            for pc, _ in built}
    calls = sum(runtime.num_calls(len(t), cfg.batch_size, mesh) for t in todo.values() if t)
    new: list[dict[str, Any]] = []
    timings: dict[str, Any] = {}
    compile_total = 0.0
    interrupted: RunInterrupted | None = None

    def meta(status: str, records: Sequence[dict[str, Any]]) -> dict[str, Any]:
        wall = time.perf_counter() - t_start
        session = {"status": status, "mode": mode, "wall_time_s": wall,
                   "compile_time_s": compile_total, "results_written": len(new)}
        timing = None if spec is None else json_safe(
            {"dt": spec.dt, "max_duration": spec.max_duration,
             "joint_names": list(spec.joint_names), "velocity": list(spec.velocity),
             "acceleration": list(spec.acceleration), "jerk": list(spec.jerk),
             "unbounded": list(spec.unbounded)})
        return report.run_metadata(
            json_safe(config_to_dict(cfg)), command=argv, compile_time_s=compile_total,
            wall_time_s=wall,
            extra={"status": status, "config_file": cfg.source, "config_hash": digest,
                   "timing_limits": timing,
                   "x64": cfg.x64, "num_problems": n_all,
                   "num_invalid_problems": len(loaded.failures), "num_devices": mesh.size,
                   "planners": timings,
                   "results": {lab: sum(r.get("label") == lab for r in records)
                               for lab in labels},
                   "results_expected": n_all * len(labels),
                   "sessions": [*sessions, session],
                   "files": sorted(set(written) | {"metadata.json"})})

    report.write_json(os.path.join(out_dir, "metadata.json"),
                      meta("running", list(kept.values())))
    written.append("metadata.json")

    with signals_interrupt() as guard:
        sink = report.JsonlAppender(results_path)
        try:
            invalid = [report.invalid_record(names[i], planner=pc.name, label=pc.label,
                                             joint_names=loaded.joint_names, error=msg)
                       for pc, _ in built for i, msg in sorted(loaded.failures.items())]
            for rec in invalid:
                rec["config_hash"] = digest
            new += invalid
            sink.write(invalid)
            with Progress(calls, "solving") as bar:
                for pc, planner in built:
                    idx = np.asarray(todo[pc.label], dtype=np.int64)
                    if idx.size == 0:
                        continue
                    bar.update(0, label=pc.label)
                    sub = problems if idx.size == len(problems) else problems.subset(idx)

                    def on_chunk(chunk: runtime.Chunk, pc: PlannerConfig = pc,
                                 idx: np.ndarray = idx) -> None:
                        part = idx[chunk.start:chunk.start + chunk.real]
                        world_d, self_d = runtime.waypoint_clearance(
                            problems, chunk.result.trajectory, mjx=mjx, indices=part,
                            size=chunk.call_size)
                        m = part.size
                        recs = report.result_records(
                            chunk.result, [problems.names[j] for j in part], planner=pc.name,
                            label=pc.label, joint_names=problems.robot.joint_names,
                            solve_time_s=[chunk.call_time_s / m] * m, status_names=STATUS_NAMES,
                            extra={"batch_size": [chunk.call_size] * m,
                                   "waypoint_clearance": list(np.minimum(world_d, self_d)),
                                   "waypoint_world_distance": list(world_d),
                                   "waypoint_self_distance": (list(self_d) if has_self
                                                              else [None] * m),
                                   "config_hash": [digest] * m})
                        if spec is not None:
                            for rec, table in zip(recs, trajectories.timed_tables(
                                    chunk.result.timed), strict=True):
                                if trajectories.exported(rec):
                                    tables[trajectories.npz_key(rec["label"],
                                                                rec["problem"])] = table
                        new.extend(recs)
                        sink.write(recs)

                    out = runtime.solve_batched(sub, planner, keys[idx], opts,
                                                batch_size=cfg.batch_size, mesh=mesh,
                                                progress=bar, warmup=cfg.warmup,
                                                on_chunk=on_chunk)
                    compile_total += out.compile_time_s
                    timings[pc.label] = {"compile_time_s": out.compile_time_s,
                                         "call_times_s": out.call_times_s,
                                         "problems_per_call": out.call_size,
                                         "problems_solved": int(idx.size),
                                         "solve_time_total_s": float(np.sum(out.call_times_s))}
        except RunInterrupted as e:
            interrupted = e
        finally:
            sink.close()
        guard.armed = False  # from here on a signal waits for the files to be written

        # Every (planner, problem) in config order: as if the run had gone in one go (also
        # when interrupted, so that the file holds exactly what the summary counts).
        by_key = {**kept, **{(r["label"], r["problem"]): r for r in new}}
        records = [by_key[(lab, name)] for lab in labels for name in names
                   if (lab, name) in by_key]
        rows = report.summarize(records)
        status_order = (*STATUS_NAMES, report.INVALID_INPUT)
        notes = [
            f"config: `{cfg.source}`; {n_all} problem(s) x {len(built)} planner(s); "
            f"{cfg.num_seeds} seeds; T = {cfg.num_waypoints}; backend `{cfg.backend}`; "
            f"seed {cfg.seed}; {mesh.size} device(s).",
            "Times are wall times after compilation; with several problems per compiled call, "
            "each problem is charged its call's time divided by the problems in the call.",
            "Costs are each planner's own objective (not comparable across planners or "
            "weights); length is the joint-space path length, ∫‖q''‖² the integrated squared "
            "acceleration (time 0..1), both planner-independent.",
            f"Compile time (all planners): {compile_total:.2f} s.",
        ]
        if loaded.failures:
            notes.append(f"{len(loaded.failures)} problem(s) with bad input were not planned "
                         "(status `invalid_input`, listed below with the file and field).")
        if len(kept):
            notes.append(f"Resumed: {len(kept)} result(s) were recorded by an earlier, "
                         "interrupted run of this config.")
        banner = None
        if interrupted is not None:
            banner = (f"**Interrupted** ({interrupted.name}) with {len(records)} of "
                      f"{n_all * len(labels)} (problem, planner) results recorded. Continue "
                      f"with `chomp-jax run {cfg.source} --out {out_dir} --resume` (and the "
                      "same --set options).")
        report.write_jsonl(results_path, records)
        if spec is not None:
            ordered = {}
            for r in records:
                k = trajectories.npz_key(r["label"], r["problem"])
                if trajectories.exported(r) and k in tables:
                    ordered[k] = tables[k]
            trajectories.write_trajectories(traj_path, ordered, spec.joint_names, spec.dt)
            written.append(trajectories.FILE)
        with open(os.path.join(out_dir, "summary.md"), "w", encoding="utf-8") as fh:
            fh.write(report.summary_markdown(rows, title=f"chomp-jax run: {cfg.source}",
                                             notes=notes, records=records,
                                             status_names=status_order, banner=banner))
        written.append("summary.md")
        if interrupted is not None:
            report.write_json(os.path.join(out_dir, "metadata.json"),
                              meta("interrupted", records))
            print(f"chomp-jax: interrupted ({interrupted.name}): {len(records)} of "
                  f"{n_all * len(labels)} results recorded in {out_dir}/; continue with "
                  f"--resume", file=sys.stderr)
            return interrupted.exit_status

        solved = [r for r in records if r.get("trajectory") is not None]
        pngs = [plots.plot_convergence(solved, os.path.join(out_dir, "convergence.png"))]
        if _is_2d(problems):
            worlds = {name: problems.world(i) for i, name in enumerate(problems.names)}
            pngs.append(plots.plot_trajectories_2d(solved, worlds,
                                                   os.path.join(out_dir, "trajectories.png")))
        else:
            pngs.append(plots.plot_clearance(solved, os.path.join(out_dir, "clearance.png")))
        if problems.robot.name.startswith("planar"):
            worlds = {name: problems.world(i) for i, name in enumerate(problems.names)}
            pngs.append(plots.plot_arm_2d(solved, worlds,
                                          runtime.arm_centers(problems, solved),
                                          os.path.join(out_dir, "arm.png")))
        if spec is not None and not _is_2d(problems):
            shown = [(f"{r['problem']} / {r['label']} ({r['duration_s']:.2f} s)",
                      ordered[trajectories.npz_key(r["label"], r["problem"])])
                     for r in records
                     if trajectories.npz_key(r["label"], r["problem"]) in ordered][:3]
            pngs.append(plots.plot_timing(shown, spec.joint_names, spec.velocity,
                                          spec.acceleration,
                                          os.path.join(out_dir, "timing.png")))
        written += [os.path.basename(p) for p in pngs]
        if not _is_2d(problems):  # the 3-D viewer and filmstrips (summary.md: "Motion")
            written += view.write_run_views(out_dir, problems, solved,
                                            ordered if spec is not None else None, labels,
                                            [p for _, p in built], f"chomp-jax run: {cfg.source}")
        report.write_json(os.path.join(out_dir, "metadata.json"), meta("complete", records))
    if guard.exit_status() is not None:
        return guard.exit_status()
    print(report.format_table(rows))
    extra = f"{trajectories.FILE} " if spec is not None else ""
    print(f"\nwrote {out_dir}/: results.jsonl summary.md metadata.json config.yaml {extra}"
          + " ".join(os.path.basename(p) for p in pngs))
    return 0


def _read_json(path: str) -> dict[str, Any]:
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}
