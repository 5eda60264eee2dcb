"""Experiment configs: YAML files loaded into frozen, validated dataclasses.

A config names the problems to solve, the robot, the collision backend, one or more planners
with every hyperparameter, the batch layout, the random seed, the output folder and an
optional hyperparameter sweep. ``load_config`` reads a YAML file, applies ``--set
dotted.key=value`` overrides and checks every key and type; any problem raises a
``ConfigError`` that names the key (or path) and the file. Loading never touches JAX arrays,
so a bad config fails before anything is compiled.

The planner sections follow the planner classes: their keys are the dataclass fields of
``chomp_jax.Chomp`` / ``chomp_jax.Stomp`` (read with ``dataclasses.fields``), traced fields are
floats and static fields keep the type of their default. ``schema_doc()`` renders the whole
schema, with defaults, as Markdown.

Paths inside a config file are relative to the file's folder; paths given with ``--set`` are
relative to the working directory. The output folder ``out`` is always relative to the
working directory.
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
import itertools
import math
import os
import re
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import MISSING, dataclass, field
from typing import Any, Literal

import yaml

PROBLEM_KINDS = ("seed_point2d", "planar_arm", "mbm")
DEFAULT_BACKENDS = ("spheres", "mjx")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


class ConfigError(ValueError):
    """An invalid config: names the offending key (or path) and the file.

    Attributes:
      message: what is wrong.
      key: dotted key of the offending entry, or None.
      file: the config file, or None.

    """

    def __init__(self, message: str, *, key: str | None = None, file: str | None = None):
        self.message = message
        self.key = key
        self.file = file
        where = file if file else "<config>"
        text = f"{where}: {message}" if key is None else f"{where}: key '{key}': {message}"
        super().__init__(text)


def _field(default: Any = MISSING, doc: str = "", **meta: Any) -> Any:
    """Make a dataclass field carrying its documentation (and checks) in its metadata."""
    metadata = {"doc": doc, **meta}
    if isinstance(default, dict | list):
        value = default
        return field(default_factory=lambda: type(value)(value), metadata=metadata)
    return field(default=default, metadata=metadata)


@dataclass(frozen=True)
class ProblemsConfig:
    """Which problems to solve."""

    kind: Literal["seed_point2d", "planar_arm", "mbm"] = _field(
        "seed_point2d",
        "Problem set: `seed_point2d` (the lesson's 2-D example), `planar_arm` (built-in planar "
        "arm problem) or `mbm` (MotionBenchMaker scenes for a URDF robot).",
    )
    path: str | None = _field(
        None,
        "`mbm`: a scene folder (with `sceneNNNN.yaml`/`requestNNNN.yaml`) or a folder of scene "
        "folders (every one is loaded). Relative to the config file.",
        path=True,
    )
    limit: int | None = _field(
        None, "`mbm`: at most this many problems per scene (null: all).", minimum=1
    )
    options: dict[str, Any] = _field(
        {},
        "Keyword arguments of the built-in problem factory (`chomp_jax.problems.builtin`), "
        "checked against its signature.",
    )


@dataclass(frozen=True)
class RobotConfig:
    """The robot for problem sets that load one from files."""

    path: str | None = _field(
        None,
        "`mbm`: robot folder (or URDF file); null: the folder that holds the scene folders. "
        "Relative to the config file.",
        path=True,
    )


@dataclass(frozen=True)
class PlannerConfig:
    """One planner: its class name, a label and every hyperparameter.

    Attributes:
      name: planner class key (``"chomp"`` or ``"stomp"``).
      label: unique label used in results, plots and summaries (default: ``name``).
      params: every hyperparameter of the planner class (defaults filled in), by field name.

    """

    name: str
    label: str
    params: dict[str, Any]


@dataclass(frozen=True)
class SweepConfig:
    """A hyperparameter grid (or list of combinations) solved in one compiled vmapped call."""

    planner: str | None = _field(
        None, "Label of the planner to sweep (null: the first planner)."
    )
    grid: dict[str, tuple[Any, ...]] | tuple[dict[str, Any], ...] = _field(
        {},
        "Either a mapping `hyperparameter: [values]` (the Cartesian product, first key "
        "slowest) or a list of mappings `{hyperparameter: value}` (explicit combinations). "
        "Only traced (float) hyperparameters can be swept in one compile.",
    )
    chunk_size: int = _field(
        64,
        "Combinations per compiled call; the last chunk is padded so it does not recompile.",
        minimum=1,
    )

    def combinations(self) -> tuple[tuple[str, ...], list[dict[str, Any]]]:
        """Return the swept keys and the list of combinations, in order.

        Returns:
          ``(keys, combos)``: the swept hyperparameter names and one dict per combination.

        """
        if isinstance(self.grid, Mapping):
            if not self.grid:
                return (), []
            keys = tuple(self.grid)
            combos = [dict(zip(keys, vals, strict=True))
                      for vals in itertools.product(*self.grid.values())]
            return keys, combos
        keys: list[str] = []
        for combo in self.grid:
            keys.extend(k for k in combo if k not in keys)
        return tuple(keys), [dict(c) for c in self.grid]

    def shape(self) -> tuple[int, ...] | None:
        """Return the grid shape for a Cartesian grid, None for an explicit list."""
        if isinstance(self.grid, Mapping):
            return tuple(len(v) for v in self.grid.values())
        return None


def _default_planners() -> tuple[dict[str, Any], ...]:
    return ({"name": "chomp"},)


@dataclass(frozen=True)
class Config:
    """A whole experiment."""

    problems: ProblemsConfig = _field(ProblemsConfig(), "Problem set.")
    robot: RobotConfig = _field(RobotConfig(), "Robot files.")
    backend: str = _field(
        "spheres", "Collision backend handed to `solve` (`spheres` or `mjx`).", choices=True
    )
    planners: tuple[PlannerConfig, ...] = _field(
        (),
        "List of planners, each `{name: chomp|stomp, label: ..., <hyperparameter>: value}`; "
        "hyperparameters not given take the planner class defaults (tables below).",
    )
    num_waypoints: int = _field(32, "Waypoints T per trajectory, start and goal included.",
                                minimum=3)
    num_seeds: int = _field(4, "Initial trajectories per problem; the best valid one wins.",
                            minimum=1)
    batch_size: int = _field(
        1,
        "Problems per compiled (vmapped) call, rounded up to a multiple of the JAX device "
        "count (the batch is sharded over the devices); 0: all in one call. The last batch "
        "is padded. "
        "With 1, `solve_time_s` is each problem's own time and every problem stops as soon "
        "as it is solved; a vmapped batch runs until its slowest member stops (worth it on "
        "accelerators, not on a CPU).",
        minimum=0,
    )
    seed: int = _field(0, "Random seed; problem i gets key `fold_in(key(seed), i)`.")
    out: str = _field("runs/out", "Output folder (relative to the working directory).")
    x64: bool = _field(False, "Solve in float64 (`jax_enable_x64` for the run only).")
    warmup: bool = _field(
        True,
        "Run the first compiled call once, untimed, before timing (its one-off overhead is "
        "~20 ms on a CPU); turn off when one call is long.",
    )
    solve_options: dict[str, Any] = _field(
        {},
        "Other keyword options of `chomp_jax.solve` (e.g. `check_resolution`, `check_points`, "
        "`check_every`), checked against its signature; the resolved config lists them all.",
    )
    sweep: SweepConfig = _field(SweepConfig(), "Hyperparameter sweep (`chomp-jax sweep`).")
    source: str | None = _field(None, "The config file (filled in by the loader).",
                                internal=True)

    def planner(self, label: str | None = None) -> PlannerConfig:
        """Return the planner with this label (None: the first)."""
        if label is None:
            return self.planners[0]
        for p in self.planners:
            if p.label == label:
                return p
        raise KeyError(label)


# ----------------------------------------------------------------------------------------------
# Planner classes: the schema of the planner sections follows their dataclass fields.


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


def planner_classes() -> dict[str, type]:
    """Return the planner classes a config may name: ``{"chomp": Chomp, "stomp": Stomp}``."""
    from chomp_jax.planners.chomp import Chomp
    from chomp_jax.planners.stomp import Stomp

    return {"chomp": Chomp, "stomp": Stomp}


def _yaml_scalar(x: Any) -> bool:
    return isinstance(x, bool | int | float | str) or x is None


def _to_python(x: Any) -> Any:
    """Array-likes (numpy/JAX scalars or vectors) to plain Python floats / lists."""
    if _yaml_scalar(x):
        return x
    if isinstance(x, tuple | list):
        return [_to_python(v) for v in x]
    try:
        import numpy as np

        arr = np.asarray(x)
    except Exception:  # noqa: BLE001 - not an array: leave as is
        return x
    if arr.dtype.kind in "fiub":
        return arr.item() if arr.ndim == 0 else arr.tolist()
    return x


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
        elif default is not MISSING and _yaml_scalar(default) and default is not None:
            tp = type(default)
        else:
            continue
        if default is not MISSING and not (_yaml_scalar(default) or isinstance(default, list)):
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


# ----------------------------------------------------------------------------------------------
# Type checking of raw YAML values.


def _type_name(tp: Any) -> str:
    if tp is type(None):
        return "null"
    if isinstance(tp, type):
        return tp.__name__
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return " | ".join(_type_name(a) for a in args)
    if origin is Literal:
        return " | ".join(repr(a) for a in args)
    if origin is tuple:
        return f"list of {_type_name(args[0])}"
    if origin is dict:
        return "mapping"
    return str(tp)


def _describe(value: Any) -> str:
    return f"{value!r} ({'null' if value is None else type(value).__name__})"


def _check(value: Any, tp: Any, key: str, file: str | None) -> Any:
    """Check (and lightly coerce) one raw YAML value against a type annotation.

    Ints are accepted for floats; strings that spell a number (PyYAML reads ``1e-3`` as a
    string) are accepted for floats; bools are never numbers.
    """
    if tp is Any:
        return value
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _check(value, a, key, file)
            except ConfigError:
                pass
        raise ConfigError(f"expected {_type_name(tp)}, got {_describe(value)}", key=key,
                          file=file)
    if origin is Literal:
        if value not in args or isinstance(value, bool) != isinstance(args[0], bool):
            raise ConfigError(f"must be one of {', '.join(map(repr, args))}; got {value!r}",
                              key=key, file=file)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"expected bool, got {_describe(value)}", key=key, file=file)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"expected int, got {_describe(value)}", key=key, file=file)
        return value
    if tp is float:
        if isinstance(value, str) and _NUMBER.match(value.strip()):
            value = float(value)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"expected float, got {_describe(value)}", key=key, file=file)
        if math.isnan(value):
            raise ConfigError("NaN is not a valid value", key=key, file=file)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"expected str, got {_describe(value)}", key=key, file=file)
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"expected a list, got {_describe(value)}", key=key, file=file)
        return tuple(_check(v, args[0], f"{key}.{i}", file) for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"expected a mapping, got {_describe(value)}", key=key, file=file)
        for k in value:
            if not isinstance(k, str):
                raise ConfigError(f"keys must be strings, got {k!r}", key=key, file=file)
        return {k: _check(v, args[1], f"{key}.{k}", file) for k, v in value.items()}
    raise TypeError(f"unsupported annotation {tp!r} for {key}")


def _unknown(key: str, name: str, known: Sequence[str], file: str | None, what: str) -> None:
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    raise ConfigError(f"unknown key in {what}{hint} (known: {', '.join(known)})",
                      key=key, file=file)


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


# ----------------------------------------------------------------------------------------------
# Overrides.


def parse_override(text: str) -> tuple[str, Any]:
    """Split one ``dotted.key=value`` override; the value is parsed as YAML.

    Args:
      text: e.g. ``"planners.chomp.step_size=0.1"`` or ``"sweep.grid.step_size=[0.1, 0.2]"``.

    Returns:
      ``(dotted key, parsed value)``.

    """
    if "=" not in text:
        raise ConfigError(f"--set expects dotted.key=value, got {text!r}", key=text)
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set expects dotted.key=value, got {text!r}", key=key or text)
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as e:
        raise ConfigError(f"value {raw!r} is not valid YAML: {e}", key=key) from None
    return key, value


def _apply_override(raw: dict[str, Any], key: str, value: Any, file: str | None) -> str:
    """Set ``raw[dotted key] = value``; list entries are addressed by index or label/name.

    Returns:
      The canonical dotted key (list entries by index), as used in error messages.

    """
    parts = key.split(".")
    canonical = list(parts)
    node: Any = raw
    for depth, part in enumerate(parts[:-1]):
        here = ".".join(parts[: depth + 1])
        if isinstance(node, list):
            i = _list_index(node, part, here, file)
            canonical[depth] = str(i)
            node = node[i]
        elif isinstance(node, dict):
            if node.get(part) is None:
                node[part] = {}
            node = node[part]
        else:
            raise ConfigError(f"cannot set a sub-key of the non-mapping value {node!r}",
                              key=here, file=file)
        if not isinstance(node, dict | list):
            raise ConfigError(f"cannot set a sub-key of the non-mapping value {node!r}",
                              key=here, file=file)
    last = parts[-1]
    if isinstance(node, list):
        i = _list_index(node, last, key, file)
        canonical[-1] = str(i)
        node[i] = value
    else:
        node[last] = value
    return ".".join(canonical)


def _list_index(node: list[Any], part: str, key: str, file: str | None) -> int:
    if re.fullmatch(r"-?\d+", part):
        i = int(part)
        if not -len(node) <= i < len(node):
            raise ConfigError(f"index {i} out of range (list of {len(node)})", key=key,
                              file=file)
        return i
    matches = [i for i, item in enumerate(node)
               if isinstance(item, dict) and part in (item.get("label"), item.get("name"))]
    labelled = [i for i in matches if node[i].get("label") == part]
    matches = labelled or matches
    if len(matches) != 1:
        what = "no" if not matches else "several"
        raise ConfigError(f"{what} list entries with label or name {part!r}", key=key,
                          file=file)
    return matches[0]


# ----------------------------------------------------------------------------------------------
# Building the dataclasses.


class _Ctx:
    """Where values come from: the file, its folder and the keys set on the command line."""

    def __init__(self, file: str | None, base_dir: str, overridden: set[str]):
        self.file = file
        self.base_dir = base_dir
        self.overridden = overridden

    def path(self, key: str, value: str) -> str:
        if value.startswith("data:"):
            try:
                from chomp_jax.data import data_root

                root = str(data_root())
            except FileNotFoundError as e:
                raise ConfigError(str(e), key=key, file=self.file) from None
            return os.path.normpath(os.path.join(root, value[len("data:"):].lstrip("/")))
        if os.path.isabs(value):
            return os.path.normpath(value)
        base = os.getcwd() if key in self.overridden else self.base_dir
        return os.path.normpath(os.path.join(base, os.path.expanduser(value)))


def _build(cls: type, raw: Any, prefix: str, ctx: _Ctx) -> Any:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"expected a mapping, got {_describe(raw)}", key=prefix or None,
                          file=ctx.file)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if not f.metadata.get("internal")}
    for name in raw:
        if name not in fields:
            _unknown(_join(prefix, str(name)), str(name), list(fields), ctx.file,
                     f"'{prefix}'" if prefix else "the config")
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        key = _join(prefix, name)
        if cls is Config and name in ("planners", "sweep"):
            continue  # built against the planner classes in config_from_dict
        if name not in raw:
            if f.default is MISSING and f.default_factory is MISSING:
                raise ConfigError("missing required key", key=key, file=ctx.file)
            continue
        tp = hints[name]
        if dataclasses.is_dataclass(tp):
            value = _build(tp, raw[name], key, ctx)
        else:
            value = _check(raw[name], tp, key, ctx.file)
        if f.metadata.get("path") and value is not None:
            value = ctx.path(key, value)
        minimum = f.metadata.get("minimum")
        if minimum is not None and value is not None and value < minimum:
            raise ConfigError(f"must be >= {minimum}, got {value}", key=key, file=ctx.file)
        kwargs[name] = value
    return kwargs if cls is Config else cls(**kwargs)


def _build_planner(raw: Any, key: str, registry: Mapping[str, type], ctx: _Ctx
                   ) -> PlannerConfig:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"expected a mapping {{name: ..., ...}}, got {_describe(raw)}",
                          key=key, file=ctx.file)
    if "name" not in raw:
        raise ConfigError(f"missing required key 'name' ({' | '.join(registry)})",
                          key=f"{key}.name", file=ctx.file)
    name = raw["name"]
    if name not in registry:
        raise ConfigError(f"unknown planner {name!r} (known: {', '.join(registry)})",
                          key=f"{key}.name", file=ctx.file)
    label = _check(raw.get("label", name), str, f"{key}.label", ctx.file)
    specs = param_specs(registry[name])
    params: dict[str, Any] = {}
    for k, v in raw.items():
        if k in ("name", "label"):
            continue
        if k not in specs:
            _unknown(f"{key}.{k}", str(k), list(specs), ctx.file, f"planner '{name}'")
        params[k] = _check_param(v, specs[k], f"{key}.{k}", ctx.file)
    for k, spec in specs.items():
        if k not in params and spec.default is MISSING:
            raise ConfigError("missing required hyperparameter", key=f"{key}.{k}",
                              file=ctx.file)
    params = {k: params.get(k, spec.default) for k, spec in specs.items()}
    pc = PlannerConfig(name=name, label=label, params=params)
    try:
        build_planner(pc, registry)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"invalid hyperparameters: {e}", key=key, file=ctx.file) from None
    return pc


def _check_param(value: Any, spec: ParamSpec, key: str, file: str | None) -> Any:
    if spec.choices is not None:
        return _check(value, Literal[spec.choices], key, file)
    if spec.vector:
        if isinstance(value, list | tuple):
            return [_check(v, float, f"{key}.{i}", file) for i, v in enumerate(value)]
        return _check(value, float, key, file)
    return _check(value, spec.type, key, file)


def _build_sweep(raw: Any, planners: tuple[PlannerConfig, ...], registry: Mapping[str, type],
                 ctx: _Ctx) -> SweepConfig:
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise ConfigError(f"expected a mapping, got {_describe(raw)}", key="sweep",
                          file=ctx.file)
    known = [f.name for f in dataclasses.fields(SweepConfig)]
    for k in raw:
        if k not in known:
            _unknown(f"sweep.{k}", str(k), known, ctx.file, "'sweep'")
    label = _check(raw.get("planner"), str | None, "sweep.planner", ctx.file)
    chunk = _check(raw.get("chunk_size", 64), int, "sweep.chunk_size", ctx.file)
    if chunk < 1:
        raise ConfigError(f"must be >= 1, got {chunk}", key="sweep.chunk_size", file=ctx.file)
    labels = [p.label for p in planners]
    if label is not None and label not in labels:
        raise ConfigError(f"no planner labelled {label!r} (planners: {', '.join(labels)})",
                          key="sweep.planner", file=ctx.file)
    pc = planners[labels.index(label)] if label is not None else planners[0]
    specs = param_specs(registry[pc.name])

    def check_name(name: str, key: str) -> None:
        if name not in specs:
            _unknown(key, name, list(specs), ctx.file, f"planner '{pc.name}'")
        if specs[name].static:
            raise ConfigError(
                f"'{name}' is static (changing it recompiles) and cannot be swept in one "
                "compiled call; run one config per value instead", key=key, file=ctx.file)

    def check_value(name: str, v: Any, key: str) -> Any:
        if specs[name].vector and isinstance(v, list | tuple):
            raise ConfigError("per-joint vectors cannot be swept; give scalars", key=key,
                              file=ctx.file)
        return _check(v, float, key, ctx.file)

    grid_raw = raw.get("grid", {})
    grid: dict[str, tuple[Any, ...]] | tuple[dict[str, Any], ...]
    if grid_raw is None:
        grid = {}
    elif isinstance(grid_raw, Mapping):
        grid = {}
        for name, vals in grid_raw.items():
            key = f"sweep.grid.{name}"
            check_name(str(name), key)
            if not isinstance(vals, list | tuple) or not vals:
                raise ConfigError(f"expected a non-empty list of values, got "
                                  f"{_describe(vals)}", key=key, file=ctx.file)
            grid[str(name)] = tuple(check_value(str(name), v, f"{key}.{i}")
                                    for i, v in enumerate(vals))
    elif isinstance(grid_raw, list | tuple):
        combos = []
        for i, combo in enumerate(grid_raw):
            key = f"sweep.grid.{i}"
            if not isinstance(combo, Mapping) or not combo:
                raise ConfigError(f"expected a mapping {{hyperparameter: value}}, got "
                                  f"{_describe(combo)}", key=key, file=ctx.file)
            for k in combo:
                check_name(str(k), f"{key}.{k}")
            combos.append({str(k): check_value(str(k), v, f"{key}.{k}")
                           for k, v in combo.items()})
        grid = tuple(combos)
    else:
        raise ConfigError(f"expected a mapping of lists or a list of mappings, got "
                          f"{_describe(grid_raw)}", key="sweep.grid", file=ctx.file)
    return SweepConfig(planner=label, grid=grid, chunk_size=chunk)


def backends() -> tuple[str, ...]:
    """Collision backends accepted by ``solve`` (read from ``chomp_jax.solve`` if it says)."""
    try:
        from chomp_jax import solve as solve_mod

        names = getattr(solve_mod, "BACKENDS", None)
        if names:
            return tuple(names)
    except Exception:  # noqa: BLE001 - core not importable: the documented defaults
        pass
    return DEFAULT_BACKENDS


def problem_factories() -> dict[str, Callable[..., Any]]:
    """Return the built-in problem factories behind ``problems.kind`` (other than ``mbm``)."""
    from chomp_jax.problems import builtin

    return {"seed_point2d": builtin.seed_point2d, "planar_arm": builtin.planar_arm_problem}


def _check_options(kind: str, options: dict[str, Any], file: str | None) -> None:
    if kind == "mbm":
        if options:
            raise ConfigError("kind 'mbm' takes no options", key="problems.options", file=file)
        return
    try:
        factory = problem_factories().get(kind)
    except ImportError:
        return
    if factory is None:
        return
    sig = inspect.signature(factory)
    names = [n for n, p in sig.parameters.items()
             if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and n != "dtype"]
    for k, v in options.items():
        key = f"problems.options.{k}"
        if k not in names:
            _unknown(key, k, names, file, f"the options of '{kind}'")
        default = sig.parameters[k].default
        if default is not inspect.Parameter.empty and _yaml_scalar(default) and \
                default is not None:
            _check(v, float if isinstance(default, float) else type(default), key, file)


_TOP_LEVEL_SOLVE_OPTIONS = ("num_waypoints", "num_seeds", "backend")


def solve_option_defaults() -> dict[str, Any]:
    """Return the configurable keyword options of ``chomp_jax.solve`` and their defaults.

    Keyword options with a YAML-able default, except the ones that are top-level keys
    (``num_waypoints``, ``num_seeds``, ``backend``) and ``cost_fn`` (a function).
    """
    from chomp_jax.solver import solve

    out = {}
    for name, p in inspect.signature(solve).parameters.items():
        if p.kind != p.KEYWORD_ONLY or name in _TOP_LEVEL_SOLVE_OPTIONS:
            continue
        if p.default is not inspect.Parameter.empty and _yaml_scalar(p.default) and \
                p.default is not None:
            out[name] = p.default
    return out


def _resolve_solve_options(options: dict[str, Any], file: str | None) -> dict[str, Any]:
    defaults = solve_option_defaults()
    out = dict(defaults)
    for k, v in options.items():
        key = f"solve_options.{k}"
        if k not in defaults:
            _unknown(key, k, list(defaults), file, "'solve_options'")
        d = defaults[k]
        out[k] = _check(v, float if isinstance(d, float) else type(d), key, file)
    return out


def config_from_dict(raw: Mapping[str, Any], *, file: str | None = None,
                     base_dir: str | None = None, overrides: Sequence[str] = (),
                     registry: Mapping[str, type] | None = None) -> Config:
    """Validate a raw (YAML-loaded) mapping into a ``Config``.

    Args:
      raw: the mapping read from YAML.
      file: the file it came from (for error messages and ``Config.source``).
      base_dir: folder that relative paths in ``raw`` are relative to (default: the file's
        folder, or the working directory).
      overrides: ``dotted.key=value`` strings applied before validation.
      registry: planner classes by name (default: ``planner_classes()``).

    Returns:
      The frozen, fully resolved ``Config`` (every default filled in).

    Raises:
      ConfigError: on an unknown key, a wrong type, a bad value or a missing path.

    """
    import copy

    if not isinstance(raw, Mapping):
        raise ConfigError(f"the top level must be a mapping, got {_describe(raw)}", file=file)
    raw = copy.deepcopy(dict(raw))
    given: dict[str, str] = {}  # canonical key -> key as typed after --set
    for text in overrides:
        try:
            key, value = parse_override(text)
            given[_apply_override(raw, key, value, file)] = key
        except ConfigError as e:
            msg = e.message if e.message.startswith("--set") else f"--set: {e.message}"
            raise ConfigError(msg, key=e.key, file=file) from None
    if base_dir is None:
        base_dir = os.path.dirname(os.path.abspath(file)) if file else os.getcwd()
    ctx = _Ctx(file, base_dir, set(given))
    registry = planner_classes() if registry is None else registry
    try:
        return _from_raw(raw, ctx, registry)
    except ConfigError as e:
        for canon, typed in given.items():
            if e.key is not None and (e.key == canon or e.key.startswith(canon + ".")):
                raise ConfigError(f"{e.message} (given with --set)",
                                  key=typed + e.key[len(canon):], file=file) from None
        raise


def _from_raw(raw: dict[str, Any], ctx: _Ctx, registry: Mapping[str, type]) -> Config:
    file = ctx.file

    kwargs = _build(Config, raw, "", ctx)
    planners_raw = raw.get("planners", list(_default_planners()))
    if not isinstance(planners_raw, list) or not planners_raw:
        raise ConfigError(f"expected a non-empty list of planners, got "
                          f"{_describe(planners_raw)}", key="planners", file=file)
    planners = tuple(_build_planner(p, f"planners.{i}", registry, ctx)
                     for i, p in enumerate(planners_raw))
    labels = [p.label for p in planners]
    dupes = sorted({x for x in labels if labels.count(x) > 1})
    if dupes:
        raise ConfigError(f"planner labels must be unique; repeated: {', '.join(dupes)} "
                          "(give each a 'label')", key="planners", file=file)
    kwargs["planners"] = planners
    kwargs["sweep"] = _build_sweep(raw.get("sweep"), planners, registry, ctx)
    kwargs["source"] = os.path.abspath(file) if file else None
    cfg = Config(**kwargs)

    valid_backends = backends()
    if cfg.backend not in valid_backends:
        raise ConfigError(f"must be one of {', '.join(map(repr, valid_backends))}; got "
                          f"{cfg.backend!r}", key="backend", file=file)
    _check_options(cfg.problems.kind, cfg.problems.options, file)
    cfg = dataclasses.replace(cfg, solve_options=_resolve_solve_options(cfg.solve_options,
                                                                        file))
    _check_paths(cfg, file)
    return cfg


def default_robot_path(scene_path: str) -> str:
    """Return the robot folder next to MotionBenchMaker scenes (holding the scene folders).

    Args:
      scene_path: a scene folder or a folder of scene folders.

    """
    return scene_path if scene_folders(scene_path) != [scene_path] else \
        os.path.dirname(os.path.normpath(scene_path))


def scene_folders(path: str) -> list[str]:
    """List the scene folders under ``path``: itself if it holds requests, else sub-folders."""
    def has_requests(p: str) -> bool:
        return any(re.fullmatch(r"scene\d+\.yaml", n) for n in os.listdir(p))

    if has_requests(path):
        return [path]
    return sorted(os.path.join(path, n) for n in os.listdir(path)
                  if os.path.isdir(os.path.join(path, n)) and
                  has_requests(os.path.join(path, n)))


def _check_paths(cfg: Config, file: str | None) -> None:
    if cfg.problems.kind != "mbm":
        return
    path = cfg.problems.path
    if path is None:
        raise ConfigError("kind 'mbm' needs a scene folder", key="problems.path", file=file)
    if not os.path.isdir(path):
        raise ConfigError(f"no such folder: {path}", key="problems.path", file=file)
    if not scene_folders(path):
        raise ConfigError(f"no sceneNNNN.yaml files in {path} or its sub-folders",
                          key="problems.path", file=file)
    robot = cfg.robot.path or default_robot_path(path)
    if not os.path.exists(robot):
        raise ConfigError(f"no such robot folder or file: {robot}", key="robot.path",
                          file=file)


def load_config(path: str | os.PathLike[str], overrides: Sequence[str] = (), *,
                registry: Mapping[str, type] | None = None) -> Config:
    """Read, override and validate a YAML config file.

    Args:
      path: the YAML file.
      overrides: ``dotted.key=value`` strings (``--set``); the value is parsed as YAML and
        type-checked like the file's own values. List entries (``planners``) are addressed by
        index or by label/name: ``planners.chomp.step_size=0.2``.
      registry: planner classes by name (default: ``planner_classes()``).

    Returns:
      The validated ``Config``.

    Raises:
      ConfigError: the file is missing or not YAML, or any key/type/path is invalid.

    """
    file = os.fspath(path)
    if not os.path.isfile(file):
        raise ConfigError(f"config file not found: {file}", file=file)
    try:
        with open(file, encoding="utf-8") as fh:
            raw = yaml.safe_load(fh)
    except yaml.YAMLError as e:
        raise ConfigError(f"not valid YAML: {e}", file=file) from None
    return config_from_dict({} if raw is None else raw, file=file, overrides=overrides,
                            registry=registry)


def config_to_dict(cfg: Config) -> dict[str, Any]:
    """Return the YAML-able mapping of a config (``config_from_dict`` of it gives ``cfg`` back).

    Args:
      cfg: a validated config.

    Returns:
      Plain dicts, lists and scalars; planners flattened to ``{name, label, **params}``.

    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if f.name == "source":
            continue
        if f.name == "planners":
            out[f.name] = [{"name": p.name, "label": p.label, **_plain(p.params)}
                           for p in value]
        elif f.name == "sweep":
            grid = value.grid
            out[f.name] = {
                "planner": value.planner,
                "grid": ({k: list(v) for k, v in grid.items()} if isinstance(grid, Mapping)
                         else [dict(c) for c in grid]),
                "chunk_size": value.chunk_size,
            }
        else:
            out[f.name] = _plain(dataclasses.asdict(value)
                                 if dataclasses.is_dataclass(value) else value)
    return out


def _plain(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    return x


def dump_config(cfg: Config) -> str:
    """Render the config as YAML text (loadable by ``load_config``; paths are absolute)."""
    return yaml.safe_dump(config_to_dict(cfg), sort_keys=False)


# ----------------------------------------------------------------------------------------------
# Documentation.


def _fmt_default(v: Any) -> str:
    if v is MISSING:
        return "*required*"
    if isinstance(v, str):
        return f"`{v}`"
    return f"`{yaml.safe_dump(v, default_flow_style=True).strip().removesuffix('...').strip()}`"


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def schema_doc(registry: Mapping[str, type] | None = None) -> str:
    """Render the config schema as Markdown: every key, its type, default and meaning.

    Args:
      registry: planner classes by name (default: ``planner_classes()``); their hyperparameter
        tables are generated from the dataclass fields.

    Returns:
      Markdown text with one table for the config and one per planner.

    """
    rows = ["| key | type | default | meaning |", "|---|---|---|---|"]

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if f.metadata.get("internal"):
                continue
            key = _join(prefix, f.name)
            tp = hints[f.name]
            if dataclasses.is_dataclass(tp):
                walk(tp, key)
                continue
            if f.default is not MISSING:
                default = f.default
            elif f.default_factory is not MISSING:
                default = f.default_factory()
            else:
                default = MISSING
            if f.name == "planners":
                default = list(_default_planners())
            name = "list of planners" if f.name == "planners" else _type_name(tp)
            if f.name == "grid":
                name = "mapping of lists, or list of mappings"
            if f.name == "backend":
                name = " | ".join(repr(b) for b in DEFAULT_BACKENDS)
            doc = f.metadata.get("doc", "")
            cells = [f"`{key}`", name, _fmt_default(default), doc]
            rows.append("| " + " | ".join(_md_cell(c) for c in cells) + " |")

    walk(Config, "")
    parts = ["### Config keys", "", *rows, ""]
    try:
        registry = planner_classes() if registry is None else registry
    except Exception:  # noqa: BLE001 - core not importable: document the fixed part only
        registry = {}
    for name, cls in registry.items():
        parts += [f"### Planner `{name}` (`{cls.__module__}.{cls.__qualname__}`)", "",
                  "| key | type | static | default |", "|---|---|---|---|"]
        for spec in param_specs(cls).values():
            tp = (" | ".join(repr(c) for c in spec.choices) if spec.choices
                  else "float or list of float" if spec.vector else spec.type.__name__)
            cells = [f"`{spec.name}`", tp, "yes" if spec.static else "no",
                     _fmt_default(spec.default)]
            parts.append("| " + " | ".join(_md_cell(c) for c in cells) + " |")
        parts.append("")
    parts += [
        "Static planner keys recompile when changed and cannot be swept; traced keys can.",
        "Override any key with `--set dotted.key=value` (value parsed as YAML); planners are "
        "addressed by index or label: `--set planners.0.step_size=0.2`, "
        "`--set planners.stomp.num_iterations=50`.",
        "",
    ]
    return "\n".join(parts)


def __getattr__(name: str) -> Any:
    """Module attribute ``SCHEMA_DOC``: the Markdown schema, generated on first access."""
    if name == "SCHEMA_DOC":
        return schema_doc()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
