"""The ``chomp-jax`` command line: argument parsing and dispatch to ``app.commands``.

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
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence

import jax

from chomp_jax.app.config import ConfigError, load_config, schema_doc
from chomp_jax.runtime import enable_persistent_cache

EXIT_CONFIG = 2
"""Exit status of a config (or input validation) error."""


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
    # The commands load robots through MuJoCo (whose import prints to stdout): only once the
    # config is known to be valid, so that a config error answers at once and alone.
    from chomp_jax.app import commands

    # Before anything compiles: JAX decides at a process's first compilation whether to use it.
    enable_persistent_cache()
    command = commands.run_command if args.command == "run" else commands.sweep_command
    try:
        with jax.enable_x64(cfg.x64):
            return command(cfg, ["chomp-jax", *argv])
    except ConfigError as e:
        print(f"chomp-jax: error: {e}", file=sys.stderr)
        return EXIT_CONFIG


if __name__ == "__main__":
    sys.exit(main())
