"""Experiment configs: YAML files loaded into frozen, validated dataclasses.

A config names the problems to solve, the robot, the collision backend, one or more planners
with every hyperparameter, the batch layout, the random seed, the output folder and an
optional hyperparameter sweep. ``load_config`` reads a YAML file, applies ``--set
dotted.key=value`` overrides and checks every key and type; any problem raises a
``ConfigError`` that names the key (or path) and the file. Loading never touches JAX arrays,
so a bad config fails before anything is compiled.

The planner sections follow the planner classes: their keys are the dataclass fields of the
classes in ``chomp_jax.planners.PLANNERS`` (read with ``dataclasses.fields``), traced fields
are floats and static fields keep the type of their default. ``schema_doc()`` renders the
whole schema, with defaults, as Markdown.

Paths inside a config file are relative to the file's folder; paths given with ``--set`` are
relative to the working directory. The output folder ``out`` is always relative to the
working directory.

Modules: ``schema`` (the dataclasses and ``ConfigError``), ``registry`` (the planner,
backend, problem and ``solve`` option tables the schema follows), ``checker`` (type checking
of raw YAML values), ``overrides`` (``--set``), ``paths`` (path resolution and scene
folders), ``build`` (raw mapping to dataclasses), ``load`` (files and YAML round trip) and
``doc`` (the Markdown schema).
"""

from typing import Any

from chomp_jax.app.config.doc import schema_doc
from chomp_jax.app.config.load import config_from_dict, config_to_dict, dump_config, load_config
from chomp_jax.app.config.overrides import parse_override
from chomp_jax.app.config.paths import default_robot_path, scene_folders
from chomp_jax.app.config.registry import (
    ParamSpec,
    backends,
    build_planner,
    param_specs,
    planner_classes,
    problem_factories,
    solve_option_defaults,
)
from chomp_jax.app.config.schema import (
    PROBLEM_KINDS,
    Config,
    ConfigError,
    PlannerConfig,
    ProblemsConfig,
    RobotConfig,
    SweepConfig,
    TimingConfig,
)

__all__ = [
    "PROBLEM_KINDS",
    "Config",
    "ConfigError",
    "ParamSpec",
    "PlannerConfig",
    "ProblemsConfig",
    "RobotConfig",
    "SweepConfig",
    "TimingConfig",
    "backends",
    "build_planner",
    "config_from_dict",
    "config_to_dict",
    "default_robot_path",
    "dump_config",
    "load_config",
    "param_specs",
    "parse_override",
    "planner_classes",
    "problem_factories",
    "scene_folders",
    "schema_doc",
    "solve_option_defaults",
]


def __getattr__(name: str) -> Any:
    """Module attribute ``SCHEMA_DOC``: the Markdown schema, generated on each access."""
    if name == "SCHEMA_DOC":
        return schema_doc()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
