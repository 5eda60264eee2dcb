"""What the config schema reads from the rest of the package, each from its one table.

* planner classes: ``chomp_jax.planners.PLANNERS``; a planner section's keys are the dataclass
  fields of its class (``param_specs``);
* collision backends: ``chomp_jax.collision.BACKENDS``;
* problem factories: ``chomp_jax.problems.builtin.FACTORIES`` (``problems.kind`` is one of
  them or ``mbm``; ``problems.options`` are a factory's keyword arguments);
* ``solve_options``: the keyword-only options of ``chomp_jax.solver.solve`` and their defaults.
"""

from __future__ import annotations

import dataclasses
import inspect
import typing
from collections.abc import Callable, Mapping
from dataclasses import MISSING, dataclass
from typing import Any, Literal

import numpy as np

from chomp_jax.app.config.schema import PlannerConfig
from chomp_jax.collision import BACKENDS
from chomp_jax.planners import PLANNERS
from chomp_jax.problems.builtin import FACTORIES
from chomp_jax.solver import solve

TOP_LEVEL_SOLVE_OPTIONS = ("num_waypoints", "num_seeds", "backend", "polish_blocks")
"""Keyword options of ``solve`` that are top-level config keys, not ``solve_options``."""


def planner_classes() -> dict[str, type]:
    """Return the planner classes a config may name (``chomp_jax.planners.PLANNERS``)."""
    return PLANNERS


def backends() -> tuple[str, ...]:
    """Return the collision backends accepted by ``solve`` (``chomp_jax.collision.BACKENDS``)."""
    return BACKENDS


def problem_factories() -> dict[str, Callable[..., Any]]:
    """Return the built-in problem factories behind ``problems.kind`` (all kinds but ``mbm``)."""
    return FACTORIES


def solve_option_defaults() -> dict[str, Any]:
    """Return the configurable keyword options of ``chomp_jax.solve`` and their defaults.

    Keyword options with a YAML-able default, except the ones that are top-level keys
    (``TOP_LEVEL_SOLVE_OPTIONS``) and ``cost_fn`` (a function).
    """
    out = {}
    for name, p in inspect.signature(solve).parameters.items():
        if p.kind != p.KEYWORD_ONLY or name in TOP_LEVEL_SOLVE_OPTIONS:
            continue
        if p.default is not inspect.Parameter.empty and yaml_scalar(p.default) and \
                p.default is not None:
            out[name] = p.default
    return out


def yaml_scalar(x: Any) -> bool:
    """Whether ``x`` is a YAML scalar: a bool, int, float, str or None."""
    return isinstance(x, bool | int | float | str) or x is None


def _to_python(x: Any) -> Any:
    """Array-likes (numpy/JAX scalars or vectors) to plain Python floats / lists."""
    if yaml_scalar(x):
        return x
    if isinstance(x, tuple | list):
        return [_to_python(v) for v in x]
    try:
        arr = np.asarray(x)
    except Exception:  # noqa: BLE001 - not an array: leave as is
        return x
    if arr.dtype.kind in "fiub":
        return arr.item() if arr.ndim == 0 else arr.tolist()
    return x


@dataclass(frozen=True)
class ParamSpec:
    """How one planner hyperparameter is configured.

    Attributes:
      name: field name.
      type: expected Python type (``float`` for traced fields).
      static: whether the field is static (pytree metadata: changing it recompiles).
      default: the class default, or ``MISSING``.
      choices: allowed values (from a ``Literal`` annotation), or None.
      vector: a traced field whose default is a sequence (a value per joint).

    """

    name: str
    type: type
    static: bool
    default: Any
    choices: tuple[Any, ...] | None = None
    vector: bool = False


def param_specs(cls: type) -> dict[str, ParamSpec]:
    """Describe the configurable hyperparameters of a planner class.

    Traced fields are floats (or per-joint float lists when their default is a sequence);
    static fields keep the type of their annotation or their default. Fields whose default is
    not a YAML value (callables, objects) are not configurable and are left out.

    Args:
      cls: a planner dataclass (``chomp_jax.Chomp``, ``chomp_jax.Stomp``).

    Returns:
      ``{field name: ParamSpec}`` in field order.

    """
    try:
        hints = typing.get_type_hints(cls)
    except Exception:  # noqa: BLE001 - unresolvable annotations: fall back on defaults
        hints = {}
    specs: dict[str, ParamSpec] = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.default is not MISSING:
            default = _to_python(f.default)
        elif f.default_factory is not MISSING:
            default = _to_python(f.default_factory())
        else:
            default = MISSING
        static = bool(f.metadata.get("static", False))
        hint = hints.get(f.name, f.type)
        choices = None
        if typing.get_origin(hint) is Literal:
            choices = typing.get_args(hint)
            tp: type = type(choices[0])
        elif not static:
            tp = float
        elif hint in (bool, int, float, str):
            tp = hint
        elif default is not MISSING and yaml_scalar(default) and default is not None:
            tp = type(default)
        else:
            continue
        if default is not MISSING and not (yaml_scalar(default) or isinstance(default, list)):
            continue
        vector = (not static) and isinstance(default, list)
        specs[f.name] = ParamSpec(f.name, tp, static, default, choices, vector)
    return specs


def build_planner(pc: PlannerConfig, registry: Mapping[str, type] | None = None) -> Any:
    """Instantiate the planner of a ``PlannerConfig``.

    Args:
      pc: the planner config.
      registry: planner classes by name (default: ``planner_classes()``).

    Returns:
      The planner pytree (``chomp_jax.Chomp`` / ``chomp_jax.Stomp``) with Python float leaves.

    """
    registry = planner_classes() if registry is None else registry
    specs = param_specs(registry[pc.name])
    kwargs = {k: (tuple(v) if specs[k].vector else v) for k, v in pc.params.items()}
    return registry[pc.name](**kwargs)
