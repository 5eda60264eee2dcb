"""The ``chomp-jax`` command: run a config, sweep hyperparameters, print the schema.

Commands:
  * ``chomp-jax run CONFIG [--set k=v ...] [--out DIR]``: solve every problem with every
    planner of the config and write ``results.jsonl``, ``summary.md``, ``metadata.json`` and
    PNG plots into DIR; print the summary table.
  * ``chomp-jax sweep CONFIG [--set k=v ...] [--out DIR]``: solve the config's hyperparameter
    grid as one compiled, vmapped call over the combinations (chunked; the last chunk is
    padded so it does not recompile) and write ``sweep.csv``, ``sweep.md``, ``sweep.jsonl``,
    ``metadata.json`` and, for a 2-D grid, ``sweep_heatmap.png``.
  * ``chomp-jax schema``: print every config key with its default (Markdown).

A config error (unknown key, wrong type, missing file) exits with status 2 before anything
is compiled. The batch axis (problems x seeds, or combinations) is sharded over every JAX
device (``chomp_jax.runtime.parallel``).

The functions ``build_problems``, ``solve_batched`` and ``solve_sweep`` are the library side
of the commands; ``experiments/`` scripts call them directly.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from chomp_jax.app.config import (
    Config,
    ConfigError,
    PlannerConfig,
    build_planner,
    config_to_dict,
    default_robot_path,
    dump_config,
    load_config,
    scene_folders,
    schema_doc,
)

EXIT_CONFIG = 2
"""Exit status of a config (or input validation) error."""


# ----------------------------------------------------------------------------------------------
# Problems.


@dataclass(frozen=True)
class ProblemSet:
    """Problems of one robot, stacked on the host.

    Attributes:
      names: N problem ids.
      stacked: ``Problem`` whose world/start/goal leaves are NumPy arrays with a leading
        axis N (robot shared, static name ``"batch"`` so every slice hits one compile).

    """

    names: tuple[str, ...]
    stacked: Any

    def __len__(self) -> int:
        return len(self.names)

    @property
    def robot(self) -> Any:
        """The shared robot."""
        return self.stacked.robot

    def take(self, idx: Any) -> Any:
        """Return the problems at host indices ``idx`` (NumPy int array), still stacked."""
        import jax

        s = self.stacked
        return dataclasses.replace(s, world=jax.tree.map(lambda x: x[idx], s.world),
                                   start=s.start[idx], goal=s.goal[idx])

    def world(self, i: int) -> Any:
        """Return the (unbatched) world of problem i."""
        import jax

        return jax.tree.map(lambda x: x[i], self.stacked.world)

    def is_2d(self) -> bool:
        """Whether these are 2-D point problems (drawn over their obstacles)."""
        return self.robot.name == "point2d"


def build_problems(cfg: Config) -> ProblemSet:
    """Build (or load) the config's problems and stack them on the host.

    Args:
      cfg: the validated config.

    Returns:
      The ``ProblemSet``.

    """
    import jax
    import numpy as np

    from chomp_jax.problems import builtin
    from chomp_jax.problems.problem import stack_problems

    kind = cfg.problems.kind
    if kind == "seed_point2d":
        problems = [builtin.seed_point2d(**cfg.problems.options)]
    elif kind == "planar_arm":
        problems = [builtin.planar_arm_problem(**cfg.problems.options)]
    elif kind == "mbm":
        from chomp_jax.problems.mbm import load_scene_folder
        from chomp_jax.robots.mujoco_robot import load_robot

        robot_path = cfg.robot.path or default_robot_path(cfg.problems.path)
        loaded = load_robot(robot_path)
        robot = loaded[0] if isinstance(loaded, tuple) else loaded
        problems = []
        for folder in scene_folders(cfg.problems.path):
            problems += list(load_scene_folder(folder, robot, limit=cfg.problems.limit))
    else:  # pragma: no cover - the config loader rejects other kinds
        raise ValueError(kind)
    names = tuple(p.name for p in problems)
    stacked = dataclasses.replace(stack_problems(problems), name="batch")
    host = lambda x: np.asarray(x)  # noqa: E731
    stacked = dataclasses.replace(stacked, world=jax.tree.map(host, stacked.world),
                                  start=host(stacked.start), goal=host(stacked.goal))
    return ProblemSet(names, stacked)


def problem_keys(seed: int, n: int) -> Any:
    """PRNG keys of problems 0..n-1: ``fold_in(PRNGKey(seed), i)``, as a host (n, 2) array.

    A problem's key depends only on the seed and its index, not on the batch layout.
    """
    import jax
    import jax.numpy as jnp
    import numpy as np

    root = jax.random.PRNGKey(seed)
    return np.asarray(jax.vmap(lambda i: jax.random.fold_in(root, i))(jnp.arange(n)))


# ----------------------------------------------------------------------------------------------
# Compiled batched solves.


def solve_kwargs(cfg: Config) -> dict[str, Any]:
    """Return the static keyword options of ``solve`` from the config."""
    return {"num_waypoints": cfg.num_waypoints, "num_seeds": cfg.num_seeds,
            "backend": cfg.backend, **cfg.solve_options}


def _jit(fn: Callable[..., Any], mjx: bool) -> Any:
    import jax

    from chomp_jax import _xla

    return jax.jit(fn, compiler_options=_xla.compiler_options(mjx=mjx))


def batched_solve_fn(opts: dict[str, Any]) -> Callable[..., Any]:
    """``f(problems, planner, keys) -> Result`` vmapped over problems and keys (not jitted)."""
    import jax

    from chomp_jax.problems.problem import problem_axes
    from chomp_jax.solver import solve

    def one(problem: Any, planner: Any, key: Any) -> Any:
        return solve(problem, planner, key, **opts)

    def fn(problems: Any, planner: Any, keys: Any) -> Any:
        return jax.vmap(one, in_axes=(problem_axes(problems), None, 0))(problems, planner, keys)

    return fn


def sweep_solve_fn(opts: dict[str, Any]) -> Callable[..., Any]:
    """``f(problems, planners, keys) -> Result`` with a leading combination axis on planners.

    The outputs have shape (C, N, ...): C combinations by N problems.
    """
    import jax

    inner = batched_solve_fn(opts)

    def fn(problems: Any, planners: Any, keys: Any) -> Any:
        return jax.vmap(lambda pl: inner(problems, pl, keys))(planners)

    return fn


def _float_dtype() -> Any:
    import jax.numpy as jnp

    return jnp.result_type(float)


def stack_planners(planners: Sequence[Any]) -> Any:
    """Stack planner pytrees (same class and static fields) along a new leading axis (host)."""
    import jax
    import numpy as np

    def stack(*xs: Any) -> Any:
        arr = np.asarray([np.asarray(x) for x in xs])
        return arr.astype(_float_dtype()) if arr.dtype.kind == "f" else arr

    return jax.tree.map(stack, *planners)


def planner_arrays(planner: Any) -> Any:
    """Cast a planner's float leaves to host arrays of the default float dtype."""
    import jax
    import numpy as np

    def cast(x: Any) -> Any:
        arr = np.asarray(x)
        return arr.astype(_float_dtype()) if arr.dtype.kind == "f" else arr

    return jax.tree.map(cast, planner)


@dataclass
class BatchedResult:
    """Host results of a batched solve.

    Attributes:
      result: ``Result`` of NumPy arrays with a leading axis N (or (C, N) for a sweep).
      solve_time_s: (N,) per-problem wall time: the wall time of its compiled call divided by
        the real members of that call (or (C,) per combination for a sweep).
      call_times_s: wall time of every compiled call.
      compile_time_s: lowering + compilation time.
      call_size: members per compiled call (after padding).
      num_devices: devices the outputs of a call were spread over.

    """

    result: Any
    solve_time_s: Any
    call_times_s: list[float]
    compile_time_s: float
    call_size: int
    num_devices: int = 1


def _num_devices(tree: Any) -> int:
    import jax

    leaf = jax.tree.leaves(tree)[0]
    sharding = getattr(leaf, "sharding", None)
    return len(sharding.device_set) if sharding is not None else 1


def _concat(parts: Sequence[Any], axis: int = 0) -> Any:
    import jax
    import numpy as np

    return jax.tree.map(lambda *xs: np.concatenate(xs, axis=axis), *parts)


def _place_problems(chunk: Any, mesh: Any, batched: bool) -> Any:
    from chomp_jax.runtime import parallel

    put = parallel.shard_leading if batched else parallel.replicate
    return dataclasses.replace(chunk, robot=parallel.replicate(chunk.robot, mesh),
                               world=put(chunk.world, mesh), start=put(chunk.start, mesh),
                               goal=put(chunk.goal, mesh))


def _run_chunks(fn: Any, args: Callable[[int], tuple[Any, Any, Any, int]], total: int,
                size: int, progress: Any, warmup: bool) -> BatchedResult:
    """Compile ``fn`` once on the first chunk, then time every chunk of ``size`` items.

    Args:
      fn: jitted ``f(problems, planner, keys)``.
      args: ``args(start) -> (problems, planner, keys, real)`` for the chunk at ``start``
        (``real`` items of it are not padding).
      total: number of items.
      size: items per chunk.
      progress: optional ``Progress``; advanced by one per chunk.
      warmup: run the first chunk once, untimed, before timing.

    Returns:
      ``BatchedResult`` over the ``total`` items.
    """
    import jax
    import numpy as np

    first = args(0)
    t0 = time.perf_counter()
    compiled = fn.lower(*first[:3]).compile()
    compile_time = time.perf_counter() - t0
    if warmup:
        jax.block_until_ready(compiled(*first[:3]))
    parts, times, per, spread = [], [], np.zeros(total), 1
    for start in range(0, total, size):
        a, b, k, real = first if start == 0 else args(start)
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(a, b, k))
        dt = time.perf_counter() - t0
        times.append(dt)
        per[start:start + real] = dt / real
        spread = max(spread, _num_devices(out))
        parts.append(jax.tree.map(lambda x, r=real: np.asarray(x)[:r], out))
        if progress is not None:
            progress.update(1)
    return BatchedResult(_concat(parts), per, times, compile_time, size, spread)


def solve_batched(problems: ProblemSet, planner: Any, keys: Any, opts: dict[str, Any], *,
                  batch_size: int = 0, mesh: Any = None, mjx: bool = False,
                  progress: Any = None, warmup: bool = False) -> BatchedResult:
    """Solve N problems with one planner in compiled calls of ``batch_size`` problems.

    The problem axis of every call is sharded over the mesh's devices; the call size is
    rounded up to a multiple of the device count and the last call is padded with repeats
    of its last problem, so every call reuses the one compiled executable.

    Args:
      problems: the ``ProblemSet`` (N problems).
      planner: ``Chomp`` / ``Stomp`` (unbatched).
      keys: (N, 2) uint32 PRNG keys, one per problem.
      opts: static ``solve`` options (``solve_kwargs``).
      batch_size: problems per call (0: all N).
      mesh: ``jax.sharding.Mesh`` (None: ``parallel.device_mesh()``).
      mjx: compile with the MJX-friendly XLA:CPU options.
      progress: optional ``Progress``; advanced by one per call.
      warmup: run the first call once, untimed, before the timed calls (the first call of
        an executable carries a one-off overhead, ~20 ms on a CPU).

    Returns:
      ``BatchedResult`` with a ``Result`` of (N, ...) host arrays.

    """
    import numpy as np

    from chomp_jax.runtime import parallel

    mesh = parallel.device_mesh() if mesh is None else mesh
    n = len(problems)
    size = parallel.padded_size(min(batch_size or n, n), mesh)
    fn = _jit(batched_solve_fn(opts), mjx)
    planner = parallel.replicate(planner_arrays(planner), mesh)

    def args(start: int) -> tuple[Any, Any, Any, int]:
        real = min(size, n - start)
        idx = np.minimum(np.arange(start, start + size), start + real - 1)
        chunk = _place_problems(problems.take(idx), mesh, batched=True)
        return chunk, planner, parallel.shard_leading(keys[idx], mesh), real

    return _run_chunks(fn, args, n, size, progress, warmup)


def solve_sweep(problems: ProblemSet, planners: Sequence[Any], keys: Any,
                opts: dict[str, Any], *, chunk_size: int = 64, mesh: Any = None,
                mjx: bool = False, progress: Any = None, warmup: bool = False
                ) -> BatchedResult:
    """Solve every problem with every planner combination: one compile for the whole grid.

    The combination axis is chunked by ``chunk_size`` (rounded up to a multiple of the device
    count and sharded over the devices); the last chunk is padded with repeats of its last
    combination. Every problem of every combination uses its own key from ``keys``, so a
    combination's results equal a single solve of that planner with the same keys.

    Args:
      problems: the ``ProblemSet`` (N problems).
      planners: C planners of one class with the same static fields.
      keys: (N, 2) PRNG keys, one per problem.
      opts: static ``solve`` options.
      chunk_size: combinations per compiled call.
      mesh: ``jax.sharding.Mesh`` (None: every device).
      mjx: compile with the MJX-friendly XLA:CPU options.
      progress: optional ``Progress``; advanced by one per call.
      warmup: run the first call once, untimed, before the timed calls.

    Returns:
      ``BatchedResult`` with a ``Result`` of (C, N, ...) host arrays; ``solve_time_s`` is
      (C,), each combination's share of its call.

    """
    import jax
    import numpy as np

    from chomp_jax.runtime import parallel

    mesh = parallel.device_mesh() if mesh is None else mesh
    c = len(planners)
    size = parallel.padded_size(min(chunk_size, c), mesh)
    fn = _jit(sweep_solve_fn(opts), mjx)
    stacked = stack_planners(planners)
    all_idx = np.arange(len(problems))
    probs = _place_problems(problems.take(all_idx), mesh, batched=False)
    keys = parallel.replicate(keys, mesh)

    def args(start: int) -> tuple[Any, Any, Any, int]:
        real = min(size, c - start)
        idx = np.minimum(np.arange(start, start + size), start + real - 1)
        pl = parallel.shard_leading(jax.tree.map(lambda x: x[idx], stacked), mesh)
        return probs, pl, keys, real

    return _run_chunks(fn, args, c, size, progress, warmup)


def waypoint_clearance(problems: ProblemSet, trajectories: Any, mjx: bool = False
                       ) -> tuple[Any, Any]:
    """Smallest signed distances to the world and between self pairs at every waypoint.

    Args:
      problems: N problems.
      trajectories: (N, T, dof) trajectories.
      mjx: compile with the MJX-friendly XLA:CPU options.

    Returns:
      ``(world, self)``: two (N, T) host arrays (``self`` is a large constant for robots
      without self-collision pairs).

    """
    import jax
    import numpy as np

    from chomp_jax.costs import trajectory_clearance
    from chomp_jax.problems.problem import problem_axes

    def one(problem: Any, traj: Any) -> Any:
        return trajectory_clearance(problem, traj)

    def fn(p: Any, t: Any) -> Any:
        return jax.vmap(one, in_axes=(problem_axes(p), 0))(p, t)

    stacked = problems.take(np.arange(len(problems)))
    world, self_ = _jit(fn, mjx)(stacked, trajectories)
    return np.asarray(world), np.asarray(self_)


def arm_centers(problems: ProblemSet, records: Sequence[dict[str, Any]],
                limit: int = 6) -> dict[tuple[str, str], Any]:
    """Sphere centres (T, S, 3) along the first ``limit`` records' trajectories (for plots)."""
    import jax
    import numpy as np

    robot = problems.robot
    fk = jax.jit(robot.sphere_centers)
    return {(r["problem"], r["label"]): np.asarray(fk(np.asarray(r["trajectory"])))
            for r in records[:limit]}


# ----------------------------------------------------------------------------------------------
# Commands.


def _status_names() -> tuple[str, ...]:
    from chomp_jax.solver.result import STATUS_NAMES

    return tuple(STATUS_NAMES)


def _validate(problems: ProblemSet, planner: Any, pc: PlannerConfig, cfg: Config) -> None:
    """Raise ``ConfigError`` for input the core rejects (before anything is compiled)."""
    from chomp_jax.solver import validate_inputs

    try:
        validate_inputs(problems.stacked, planner, cfg.num_waypoints, cfg.num_seeds)
    except (TypeError, ValueError) as e:
        raise ConfigError(str(e), key=f"planners.{pc.label}", file=cfg.source) from None


def _uses_mjx(cfg: Config) -> bool:
    # Config-built robots use the pure-JAX chain kinematics; only the mjx backend runs MJX.
    return cfg.backend == "mjx"


def _out_dir(cfg: Config) -> str:
    os.makedirs(cfg.out, exist_ok=True)
    return cfg.out


def _progress(total: int, label: str) -> Any:
    from chomp_jax.app.progress import Progress

    return Progress(total, label)


def run_command(cfg: Config, argv: Sequence[str]) -> int:
    """``chomp-jax run``: solve, write the results files and plots, print the summary.

    Args:
      cfg: the validated config.
      argv: the command line (recorded in ``metadata.json``).

    Returns:
      The exit status.

    """
    import numpy as np

    from chomp_jax.app import plots, report
    from chomp_jax.runtime import parallel

    t_start = time.perf_counter()
    problems = build_problems(cfg)
    built = [(pc, build_planner(pc)) for pc in cfg.planners]
    for pc, planner in built:
        _validate(problems, planner, pc, cfg)
    mesh = parallel.device_mesh()
    keys = problem_keys(cfg.seed, len(problems))
    opts = solve_kwargs(cfg)
    mjx = _uses_mjx(cfg)
    n = len(problems)
    calls = math.ceil(n / parallel.padded_size(min(cfg.batch_size or n, n), mesh))
    records: list[dict[str, Any]] = []
    timings: dict[str, Any] = {}
    compile_total = 0.0
    names = _status_names()
    with _progress(calls * len(built), "solving") as bar:
        for pc, planner in built:
            bar.update(0, label=pc.label)
            out = solve_batched(problems, planner, keys, opts, batch_size=cfg.batch_size,
                                mesh=mesh, mjx=mjx, progress=bar, warmup=cfg.warmup)
            compile_total += out.compile_time_s
            world_d, self_d = waypoint_clearance(problems, out.result.trajectory, mjx)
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
    if problems.is_2d():
        worlds = {name: problems.world(i) for i, name in enumerate(problems.names)}
        pngs.append(plots.plot_trajectories_2d(records, worlds,
                                               os.path.join(out_dir, "trajectories.png")))
    else:
        pngs.append(plots.plot_clearance(records, os.path.join(out_dir, "clearance.png")))
    if problems.robot.name.startswith("planar"):
        worlds = {name: problems.world(i) for i, name in enumerate(problems.names)}
        pngs.append(plots.plot_arm_2d(records, worlds, arm_centers(problems, records),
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
    import numpy as np

    from chomp_jax.app import plots, report
    from chomp_jax.runtime import parallel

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
    mesh = parallel.device_mesh()
    keys = problem_keys(cfg.seed, len(problems))
    size = parallel.padded_size(min(sw.chunk_size, len(combos)), mesh)
    calls = math.ceil(len(combos) / size)
    with _progress(calls, f"sweep {pc.label}") as bar:
        out = solve_sweep(problems, planners, keys, solve_kwargs(cfg),
                          chunk_size=sw.chunk_size, mesh=mesh, mjx=_uses_mjx(cfg),
                          progress=bar, warmup=cfg.warmup)
    res = out.result
    stats = [report.sweep_stats(res.success[i], res.cost[i], res.iterations[i])
             for i in range(len(combos))]
    out_dir = _out_dir(cfg)
    report.write_sweep_csv(os.path.join(out_dir, "sweep.csv"), keys_swept, combos, stats)
    names = _status_names()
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


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``chomp-jax``."""
    parser = argparse.ArgumentParser(
        prog="chomp-jax", description="Batched CHOMP/STOMP trajectory optimization in JAX.")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, text in (("run", "solve every problem with every planner of CONFIG"),
                       ("sweep", "solve CONFIG's hyperparameter grid in one compiled call")):
        p = sub.add_parser(name, help=text, description=text)
        p.add_argument("config", help="YAML config file (see `chomp-jax schema`)")
        p.add_argument("--set", dest="overrides", action="append", default=[],
                       metavar="KEY=VALUE",
                       help="override a config key, e.g. --set planners.chomp.step_size=0.2 "
                            "(value parsed as YAML, type-checked); repeatable")
        p.add_argument("--out", default=None, metavar="DIR",
                       help="output folder (overrides the config's `out`)")
    sub.add_parser("schema", help="print every config key and its default (Markdown)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``chomp-jax`` console script.

    Args:
      argv: arguments without the program name (default: ``sys.argv[1:]``).

    Returns:
      The exit status: 0 on success, 2 on a config or input error.

    """
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    if args.command == "schema":
        print(schema_doc())
        return 0
    try:
        cfg = load_config(args.config, args.overrides)
        if args.out is not None:
            cfg = dataclasses.replace(cfg, out=args.out)
        if args.command == "sweep" and not cfg.sweep.combinations()[1]:
            raise ConfigError("`chomp-jax sweep` needs a non-empty sweep.grid",
                              key="sweep.grid", file=cfg.source)
    except ConfigError as e:
        print(f"chomp-jax: error: {e}", file=sys.stderr)
        return EXIT_CONFIG
    import jax

    from chomp_jax.runtime.cache import enable_persistent_cache

    # Before anything compiles: JAX decides at a process's first compilation whether to use it.
    enable_persistent_cache()
    command = run_command if args.command == "run" else sweep_command
    try:
        with jax.enable_x64(cfg.x64):
            return command(cfg, ["chomp-jax", *argv])
    except ConfigError as e:
        print(f"chomp-jax: error: {e}", file=sys.stderr)
        return EXIT_CONFIG


if __name__ == "__main__":
    sys.exit(main())
