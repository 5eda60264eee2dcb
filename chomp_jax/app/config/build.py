"""Building the config dataclasses from a raw (YAML-loaded, overridden) mapping.

The fixed sections are built by walking the schema's dataclass fields; the planner sections
against the planner classes (``param_specs``); the sweep against the swept planner's traced
fields; ``problems.options`` and ``solve_options`` against the signatures of the problem
factory and of ``solve``. Every value goes through ``checker.check``.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
import typing
from collections.abc import Mapping
from dataclasses import MISSING
from typing import Any, Literal

from chomp_jax.app.config.checker import check, check_like, describe, join, unknown_key
from chomp_jax.app.config.paths import check_paths, resolve_path
from chomp_jax.app.config.registry import (
    ParamSpec,
    backends,
    build_planner,
    param_specs,
    problem_factories,
    solve_option_defaults,
    yaml_scalar,
)
from chomp_jax.app.config.schema import (
    SWEEP_SOLVE_KEYS,
    Config,
    ConfigError,
    PlannerConfig,
    SweepConfig,
    default_planners,
)


@dataclasses.dataclass(frozen=True)
class Context:
    """Where values come from.

    Attributes:
      file: the config file, or None.
      base_dir: the folder that paths in the file are relative to.
      overridden: canonical keys set with ``--set`` (their paths are relative to the working
        directory).

    """

    file: str | None
    base_dir: str
    overridden: frozenset[str]

    def path(self, key: str, value: str) -> str:
        """Resolve the path ``value`` given for ``key``."""
        base = os.getcwd() if key in self.overridden else self.base_dir
        return resolve_path(value, base_dir=base, key=key, file=self.file)


def build_config(raw: Mapping[str, Any], ctx: Context, registry: Mapping[str, type]) -> Config:
    """Check a raw mapping and build the ``Config``, every default filled in.

    Args:
      raw: the raw mapping (overrides applied).
      ctx: where its values come from.
      registry: planner classes by name.

    Raises:
      ConfigError: on an unknown key, a wrong type, a bad value or a missing path.

    """
    file = ctx.file
    kwargs = _build(Config, raw, "", ctx)
    planners_raw = raw.get("planners", default_planners())
    if not isinstance(planners_raw, list) or not planners_raw:
        raise ConfigError(f"expected a non-empty list of planners, got "
                          f"{describe(planners_raw)}", key="planners", file=file)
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
    check_paths(cfg, file)
    return cfg


def _build(cls: type, raw: Any, prefix: str, ctx: Context) -> Any:
    """Build a schema dataclass (the top-level ``Config``: its keyword arguments)."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"expected a mapping, got {describe(raw)}", key=prefix or None,
                          file=ctx.file)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if not f.metadata.get("internal")}
    for name in raw:
        if name not in fields:
            unknown_key(join(prefix, str(name)), str(name), list(fields), ctx.file,
                        f"'{prefix}'" if prefix else "the config")
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        key = join(prefix, name)
        if cls is Config and name in ("planners", "sweep"):
            continue  # built against the planner classes in build_config
        if name not in raw:
            if f.default is MISSING and f.default_factory is MISSING:
                raise ConfigError("missing required key", key=key, file=ctx.file)
            continue
        tp = hints[name]
        if dataclasses.is_dataclass(tp):
            value = _build(tp, raw[name], key, ctx)
        else:
            value = check(raw[name], tp, key, ctx.file)
        if f.metadata.get("path") and value is not None:
            value = ctx.path(key, value)
        minimum = f.metadata.get("minimum")
        if minimum is not None and value is not None and value < minimum:
            raise ConfigError(f"must be >= {minimum}, got {value}", key=key, file=ctx.file)
        if f.metadata.get("positive") and value is not None and not value > 0:
            raise ConfigError(f"must be > 0, got {value}", key=key, file=ctx.file)
        kwargs[name] = value
    return kwargs if cls is Config else cls(**kwargs)


def _build_planner(raw: Any, key: str, registry: Mapping[str, type], ctx: Context
                   ) -> PlannerConfig:
    """Build one planner section: class defaults filled in, the planner built once."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"expected a mapping {{name: ..., ...}}, got {describe(raw)}",
                          key=key, file=ctx.file)
    if "name" not in raw:
        raise ConfigError(f"missing required key 'name' ({' | '.join(registry)})",
                          key=f"{key}.name", file=ctx.file)
    name = raw["name"]
    if name not in registry:
        raise ConfigError(f"unknown planner {name!r} (known: {', '.join(registry)})",
                          key=f"{key}.name", file=ctx.file)
    label = check(raw.get("label", name), str, f"{key}.label", ctx.file)
    specs = param_specs(registry[name])
    params: dict[str, Any] = {}
    for k, v in raw.items():
        if k in ("name", "label"):
            continue
        if k not in specs:
            unknown_key(f"{key}.{k}", str(k), list(specs), ctx.file, f"planner '{name}'")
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
    """Check one hyperparameter value against its spec."""
    if spec.choices is not None:
        return check(value, Literal[spec.choices], key, file)
    if spec.vector:
        if isinstance(value, list | tuple):
            return [check(v, float, f"{key}.{i}", file) for i, v in enumerate(value)]
        return check(value, float, key, file)
    return check(value, spec.type, key, file)


def _build_sweep(raw: Any, planners: tuple[PlannerConfig, ...], registry: Mapping[str, type],
                 ctx: Context) -> SweepConfig:
    """Build the sweep section: the grid against the swept planner's fields, the rest typed.

    Grid keys: traced scalar hyperparameters (floats), integer static ones (ints: one
    compile per value) and ``SWEEP_SOLVE_KEYS``; space keys: traced ones only.
    """
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise ConfigError(f"expected a mapping, got {describe(raw)}", key="sweep",
                          file=ctx.file)
    rest = {k: v for k, v in raw.items() if k not in ("grid", "space")}
    base = _build(SweepConfig, rest, "sweep", ctx)
    label = base.planner
    labels = [p.label for p in planners]
    if label is not None and label not in labels:
        raise ConfigError(f"no planner labelled {label!r} (planners: {', '.join(labels)})",
                          key="sweep.planner", file=ctx.file)
    pc = planners[labels.index(label)] if label is not None else planners[0]
    specs = param_specs(registry[pc.name])

    def check_name(name: str, key: str, static_ok: bool = True) -> None:
        if name in SWEEP_SOLVE_KEYS and static_ok:
            return
        if name not in specs:
            known = list(specs) + (list(SWEEP_SOLVE_KEYS) if static_ok else [])
            unknown_key(key, name, known, ctx.file, f"planner '{pc.name}'")
        spec = specs[name]
        if spec.static and not (static_ok and spec.type is int and spec.choices is None):
            what = ("only traced (float) hyperparameters have a range" if not static_ok
                    else "only integer static hyperparameters can be swept (one compile "
                    "per value); run one config per value instead")
            raise ConfigError(f"'{name}' is static: {what}", key=key, file=ctx.file)

    def check_value(name: str, v: Any, key: str) -> Any:
        if name in SWEEP_SOLVE_KEYS or specs[name].static:
            return check(v, int, key, ctx.file)
        if specs[name].vector and isinstance(v, list | tuple):
            raise ConfigError("per-joint vectors cannot be swept; give scalars", key=key,
                              file=ctx.file)
        return check(v, float, key, ctx.file)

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
                                  f"{describe(vals)}", key=key, file=ctx.file)
            grid[str(name)] = tuple(check_value(str(name), v, f"{key}.{i}")
                                    for i, v in enumerate(vals))
    elif isinstance(grid_raw, list | tuple):
        combos = []
        for i, combo in enumerate(grid_raw):
            key = f"sweep.grid.{i}"
            if not isinstance(combo, Mapping) or not combo:
                raise ConfigError(f"expected a mapping {{hyperparameter: value}}, got "
                                  f"{describe(combo)}", key=key, file=ctx.file)
            for k in combo:
                check_name(str(k), f"{key}.{k}")
            combos.append({str(k): check_value(str(k), v, f"{key}.{k}")
                           for k, v in combo.items()})
        grid = tuple(combos)
    else:
        raise ConfigError(f"expected a mapping of lists or a list of mappings, got "
                          f"{describe(grid_raw)}", key="sweep.grid", file=ctx.file)

    space_raw = raw.get("space") or {}
    if not isinstance(space_raw, Mapping):
        raise ConfigError(f"expected a mapping hyperparameter -> [low, high], got "
                          f"{describe(space_raw)}", key="sweep.space", file=ctx.file)
    space: dict[str, Any] = {}
    for name, rng in space_raw.items():
        key = f"sweep.space.{name}"
        check_name(str(name), key, static_ok=False)
        log = False
        if isinstance(rng, Mapping):
            for k in rng:
                if k not in ("low", "high", "log"):
                    unknown_key(f"{key}.{k}", str(k), ["low", "high", "log"], ctx.file,
                                f"'{key}'")
            if "low" not in rng or "high" not in rng:
                raise ConfigError("needs 'low' and 'high'", key=key, file=ctx.file)
            low, high = rng["low"], rng["high"]
            log = check(rng.get("log", False), bool, f"{key}.log", ctx.file)
        elif isinstance(rng, list | tuple) and len(rng) == 2:
            low, high = rng
        else:
            raise ConfigError(f"expected [low, high] or {{low, high, log}}, got "
                              f"{describe(rng)}", key=key, file=ctx.file)
        low = check(low, float, f"{key}.low", ctx.file)
        high = check(high, float, f"{key}.high", ctx.file)
        if not low < high:
            raise ConfigError(f"needs low < high, got [{low}, {high}]", key=key,
                              file=ctx.file)
        if log and not low > 0:
            raise ConfigError(f"a log range needs low > 0, got {low}", key=key,
                              file=ctx.file)
        space[str(name)] = {"low": low, "high": high, "log": bool(log)}
    if base.search == "grid" and space:
        raise ConfigError("a range is used by sweep.search 'random' or 'tpe'; the grid "
                          "search sweeps sweep.grid", key="sweep.space", file=ctx.file)
    if base.search != "grid":
        if grid:
            raise ConfigError(f"sweep.search {base.search!r} draws its combinations from "
                              "sweep.space; leave sweep.grid empty", key="sweep.grid",
                              file=ctx.file)
        if not space:
            raise ConfigError(f"sweep.search {base.search!r} needs ranges in sweep.space",
                              key="sweep.space", file=ctx.file)
    return dataclasses.replace(base, grid=grid, space=space)


def _check_options(kind: str, options: dict[str, Any], file: str | None) -> None:
    """Check ``problems.options`` against the signature of the kind's problem factory."""
    if kind == "mbm":
        if options:
            raise ConfigError("kind 'mbm' takes no options", key="problems.options", file=file)
        return
    sig = inspect.signature(problem_factories()[kind])
    names = [n for n, p in sig.parameters.items()
             if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and n != "dtype"]
    for k, v in options.items():
        key = f"problems.options.{k}"
        if k not in names:
            unknown_key(key, k, names, file, f"the options of '{kind}'")
        default = sig.parameters[k].default
        if default is not inspect.Parameter.empty and yaml_scalar(default) and \
                default is not None:
            check_like(v, default, key, file)


def _resolve_solve_options(options: dict[str, Any], file: str | None) -> dict[str, Any]:
    """Check ``solve_options`` against ``solve``'s signature; return all, defaults filled in."""
    defaults = solve_option_defaults()
    out = dict(defaults)
    for k, v in options.items():
        key = f"solve_options.{k}"
        if k not in defaults:
            unknown_key(key, k, list(defaults), file, "'solve_options'")
        out[k] = check_like(v, defaults[k], key, file)
    return out
