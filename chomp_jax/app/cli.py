"""The ``chomp-jax`` command line: argument parsing and dispatch to ``app.commands``.

Commands:
  * ``chomp-jax run CONFIG [--set k=v ...] [--out DIR]``: solve every problem with every
    planner of the config and write ``results.jsonl``, ``summary.md``, ``metadata.json`` and
    PNG plots into DIR; print the summary table.
  * ``chomp-jax sweep CONFIG [--set k=v ...] [--out DIR]``: solve every problem with every
    hyperparameter combination of the config's sweep (``app.sweep``: one compile per static
    combination, on the executor of ``sweep.executor``) and write ``sweep.csv``,
    ``sweep.md``, ``sweep.jsonl``, ``sweep_items.jsonl``, ``metadata.json``,
    ``sweep_pareto.png`` and, for a 2-D grid, ``sweep_heatmap.png``.
  * ``chomp-jax schema``: print every config key with its default (Markdown).
  * ``chomp-jax robot FOLDER [--scene DIR ...] [--out PNG] [--json]``: print what was loaded
    for a robot folder or URDF (joints, limits, spheres, self pairs checked and skipped,
    warnings; ``app.robot_info``) and write a picture of its sphere model.
  * ``chomp-jax view RUN_DIR [--problem ID] [--serve [--host H] [--port P]]
    [--screenshot PNG [--at F]]``: open the run's 3-D viewer (``view.html``, written by
    every arm run; built from the run's files if missing) in the browser, serve the run
    folder on 127.0.0.1, or save a picture of it (``app.view_command``).
  * ``chomp-jax export RUN_DIR --format moveit|csv|npz [--out DIR]``: write every timed
    trajectory of ``RUN_DIR/trajectories.npz`` (a run with ``timing.enabled``) as a MoveIt
    ``RobotTrajectory`` YAML, a CSV or an npz file (``app.trajectories.export_run``).

Options of ``run`` and ``sweep``: ``--overwrite`` (replace the results of an earlier run in
``--out``; only the files the command writes are removed), ``--resume``
(continue an interrupted run or sweep, skipping what was recorded with the same config),
``--executor inprocess|local|ray``, ``--workers N``, ``--address ADDR`` (``sweep`` only:
where its tasks run, overriding ``sweep.executor`` / ``workers`` / ``address``),
``--debug`` (show the Python traceback of an input error).

A bad input is one line on stderr naming the file, the key or object and what is wrong, with
exit status 2, before anything is compiled: a config error (unknown key, wrong type, missing
file), a bad robot folder or URDF, an output folder that is not empty (without ``--resume``
or ``--overwrite``) or not writable. In a multi-problem run a bad scene or request file
only ends that problem (status ``invalid_input`` in ``results.jsonl`` and ``summary.md``);
the run exits 2 only when no problem could be planned. SIGINT / SIGTERM keep the results
streamed so far and exit with 128 + the signal number. The batch axis (problems x seeds, or
combinations) is sharded over every JAX device (``chomp_jax.runtime.parallel``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from collections.abc import Sequence

import jax

from chomp_jax.app.config import ConfigError, load_config, schema_doc
from chomp_jax.app.output import OutputError
from chomp_jax.data import InputError
from chomp_jax.runtime import enable_persistent_cache

EXIT_CONFIG = 2
"""Exit status of a config, data-file, output-folder or input validation error."""

EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C before anything was written (128 + SIGINT)."""

INPUT_ERRORS = (ConfigError, InputError, OutputError)
"""Errors of user input: one line on stderr, exit status ``EXIT_CONFIG``."""


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``chomp-jax``."""
    parser = argparse.ArgumentParser(
        prog="chomp-jax", description="Batched CHOMP/STOMP trajectory optimization in JAX.")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, text in (("run", "solve every problem with every planner of CONFIG"),
                       ("sweep", "solve every problem of CONFIG with every combination of "
                                 "its sweep")):
        p = sub.add_parser(name, help=text, description=text)
        p.add_argument("config", help="YAML config file (see `chomp-jax schema`)")
        p.add_argument("--set", dest="overrides", action="append", default=[],
                       metavar="KEY=VALUE",
                       help="override a config key, e.g. --set planners.chomp.step_size=0.2 "
                            "(value parsed as YAML, type-checked); repeatable")
        p.add_argument("--out", default=None, metavar="DIR",
                       help="output folder (overrides the config's `out`); an existing "
                            "folder must be empty unless --resume or --overwrite is given")
        group = p.add_mutually_exclusive_group()
        group.add_argument("--resume", action="store_true",
                           help="continue the run recorded in --out: problems (sweep: "
                                "combination, problem items) already recorded with the same "
                                "config are skipped")
        if name == "sweep":
            p.add_argument("--executor", choices=("inprocess", "local", "ray"), default=None,
                           help="where the sweep's tasks run (overrides sweep.executor)")
            p.add_argument("--workers", type=int, default=None, metavar="N",
                           help="worker processes or Ray actors (overrides sweep.workers)")
            p.add_argument("--address", default=None,
                           help="Ray cluster address (overrides sweep.address)")
        group.add_argument("--overwrite", action="store_true",
                           help="replace the results of an earlier run in --out (removes "
                                "only the files this command writes)")
        p.add_argument("--debug", action="store_true",
                       help="show the Python traceback of an input error")
    sub.add_parser("schema", help="print every config key and its default (Markdown)")
    text = "print what was loaded for a robot folder (or URDF) and draw its sphere model"
    p = sub.add_parser("robot", help=text, description=text)
    p.add_argument("path", metavar="FOLDER", help="robot folder or URDF file")
    p.add_argument("--scene", action="append", default=[], metavar="DIR",
                   help="check the requestNNNN.yaml of a scene folder against the joints "
                        "and limits; repeatable")
    p.add_argument("--out", default=None, metavar="PNG",
                   help="picture file (default robot_<name>.png in the current folder)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--clearance", type=float, default=None,
                   help="warn about self pairs never farther than this (default: CHOMP's "
                        "default clearance, 0.1)")
    p.add_argument("--samples", type=int, default=None,
                   help="configurations sampled for the self-pair distances (default "
                        "1000, chomp_jax.robots.robot_model.SELF_SAMPLES)")
    p.add_argument("--debug", action="store_true",
                   help="show the Python traceback of an input error")
    text = "write the timed trajectories of a run (timing.enabled) for a robot"
    p = sub.add_parser("export", help=text, description=text)
    p.add_argument("run_dir", metavar="RUN_DIR", help="folder of a `chomp-jax run` with timing")
    p.add_argument("--format", required=True, choices=("moveit", "csv", "npz"),
                   help="moveit: RobotTrajectory YAML; csv: time, q, qd, qdd per row; npz")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default RUN_DIR/export/FORMAT); one file per "
                        "trajectory, OUT/<planner label>/<problem>.<suffix>")
    p.add_argument("--debug", action="store_true",
                   help="show the Python traceback of an input error")
    text = "open the 3-D viewer of a run (robot, scene, animated trajectories)"
    p = sub.add_parser("view", help=text, description=text)
    p.add_argument("run_dir", metavar="RUN_DIR", help="folder of a `chomp-jax run` of an arm")
    p.add_argument("--problem", default=None, metavar="ID",
                   help="problem to show first, e.g. box/0001 (default: the first)")
    p.add_argument("--serve", action="store_true",
                   help="serve the run folder over HTTP instead of opening the file")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on with --serve (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="port with --serve (0: any free)")
    p.add_argument("--no-open", dest="open_browser", action="store_false",
                   help="only print the address, do not start a browser")
    p.add_argument("--rebuild", action="store_true",
                   help="write view.html again from the run's files (config.yaml, results.jsonl)")
    p.add_argument("--at", type=float, default=None, metavar="FRACTION",
                   help="show the motion at this fraction of its duration (0 to 1)")
    p.add_argument("--screenshot", default=None, metavar="PNG",
                   help="save a picture of the page (headless Chromium) instead of opening it")
    p.add_argument("--debug", action="store_true",
                   help="show the Python traceback of an input error")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``chomp-jax`` console script.

    Args:
      argv: arguments without the program name (default: ``sys.argv[1:]``).

    Returns:
      The exit status: 0 on success, 2 on a config or input error (or when no problem
      could be planned), 128 + signal number when interrupted.

    """
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    if args.command == "schema":
        print(schema_doc())
        return 0
    if args.command == "robot":
        return _robot(args)
    if args.command == "export":
        return _export(args)
    if args.command == "view":
        return _view(args)
    debug = args.debug
    try:
        cfg = load_config(args.config, args.overrides)
        if args.out is not None:
            cfg = dataclasses.replace(cfg, out=args.out)
        if args.command == "sweep":
            cfg = _sweep_flags(cfg, args)
    except ConfigError as e:
        if debug:
            raise
        print(f"chomp-jax: error: {e}", file=sys.stderr)
        return EXIT_CONFIG
    # The commands load robots through MuJoCo (whose import prints to stdout): only once the
    # config is known to be valid, so that a config error answers at once and alone.
    from chomp_jax.app import commands, sweep

    # Before anything compiles: JAX decides at a process's first compilation whether to use it.
    enable_persistent_cache()
    command = commands.run_command if args.command == "run" else sweep.sweep_command
    mode = "resume" if getattr(args, "resume", False) else \
        "overwrite" if args.overwrite else "new"
    try:
        with jax.enable_x64(cfg.x64):
            return command(cfg, ["chomp-jax", *argv], mode=mode)
    except INPUT_ERRORS as e:
        if debug:
            raise
        print(f"chomp-jax: error: {e}", file=sys.stderr)
        return EXIT_CONFIG
    except KeyboardInterrupt:
        if debug:
            raise
        print("chomp-jax: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _sweep_flags(cfg, args: argparse.Namespace):
    """The config with ``--executor`` / ``--workers`` / ``--address`` applied, checked."""
    given = {"executor": args.executor, "workers": args.workers, "address": args.address}
    given = {k: v for k, v in given.items() if v is not None}
    if given.get("workers", 1) < 1:
        raise ConfigError(f"--workers must be >= 1, got {given['workers']}",
                          key="sweep.workers", file=cfg.source)
    cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, **given))
    if cfg.sweep.search == "grid" and not cfg.sweep.combinations()[1]:
        raise ConfigError("`chomp-jax sweep` needs a non-empty sweep.grid",
                          key="sweep.grid", file=cfg.source)
    return cfg


def _robot(args: argparse.Namespace) -> int:
    """Run ``chomp-jax robot``; an input or output error is one line, exit 2."""
    try:
        if (args.samples is not None and args.samples < 1) or \
                (args.clearance is not None and not args.clearance > 0):
            raise InputError("--samples must be >= 1 and --clearance > 0")
        from chomp_jax.app.robot_info import robot_command

        given = {"clearance": args.clearance, "num_samples": args.samples}
        return robot_command(args.path, args.scene, args.out, args.json,
                             **{k: v for k, v in given.items() if v is not None})
    except INPUT_ERRORS as e:
        if args.debug:
            raise
        print(f"chomp-jax: error: {e}", file=sys.stderr)
        return EXIT_CONFIG


def _export(args: argparse.Namespace) -> int:
    """Run ``chomp-jax export``; a run without ``trajectories.npz`` is one line, exit 2."""
    from chomp_jax.app.trajectories import export_run

    try:
        files = export_run(args.run_dir, args.format, args.out)
    except INPUT_ERRORS as e:
        if args.debug:
            raise
        print(f"chomp-jax: error: {e}", file=sys.stderr)
        return EXIT_CONFIG
    folder = args.out if args.out is not None else os.path.join(args.run_dir, "export",
                                                                   args.format)
    print(f"wrote {len(files)} {args.format} trajector{'y' if len(files) == 1 else 'ies'} "
          f"under {folder}/")
    return 0


def _view(args: argparse.Namespace) -> int:
    """Run ``chomp-jax view``; a folder that is not an arm run is one line, exit 2."""
    from chomp_jax.app.view_command import view_command

    try:
        return view_command(args.run_dir, args.problem, serve=args.serve, host=args.host,
                            port=args.port, open_browser=args.open_browser, force=args.rebuild,
                            png=args.screenshot, at=args.at)
    except INPUT_ERRORS as e:
        if args.debug:
            raise
        print(f"chomp-jax: error: {e}", file=sys.stderr)
        return EXIT_CONFIG


if __name__ == "__main__":
    sys.exit(main())
