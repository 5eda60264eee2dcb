"""Loading configs (file or mapping, with overrides) and writing them back as YAML."""

from __future__ import annotations

import copy
import dataclasses
import os
from collections.abc import Mapping, Sequence
from typing import Any

import yaml

from chomp_jax.app.config.build import Context, build_config
from chomp_jax.app.config.checker import describe
from chomp_jax.app.config.overrides import apply_overrides, blame_override
from chomp_jax.app.config.registry import planner_classes
from chomp_jax.app.config.schema import Config, ConfigError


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
    if not isinstance(raw, Mapping):
        raise ConfigError(f"the top level must be a mapping, got {describe(raw)}", file=file)
    raw = copy.deepcopy(dict(raw))
    given = apply_overrides(raw, overrides, file)
    if base_dir is None:
        base_dir = os.path.dirname(os.path.abspath(file)) if file else os.getcwd()
    ctx = Context(file, base_dir, frozenset(given))
    registry = planner_classes() if registry is None else registry
    try:
        return build_config(raw, ctx, registry)
    except ConfigError as e:
        blamed = blame_override(e, given)
        if blamed is e:
            raise
        raise blamed from None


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
        raise ConfigError(f"not valid YAML{yaml_error_text(e)}", file=file) from None
    return config_from_dict({} if raw is None else raw, file=file, overrides=overrides,
                            registry=registry)


def yaml_error_text(e: yaml.YAMLError) -> str:
    """One line for a PyYAML error: `` at line L, column C: what``."""
    mark = getattr(e, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    what = getattr(e, "problem", None) or str(e).splitlines()[0]
    context = getattr(e, "context", None)
    return f"{where}: {what}" + (f" ({context})" if context else "")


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
                **_plain(dataclasses.asdict(value)),
                "grid": ({k: list(v) for k, v in grid.items()} if isinstance(grid, Mapping)
                         else [dict(c) for c in grid]),
            }
        else:
            out[f.name] = _plain(dataclasses.asdict(value)
                                 if dataclasses.is_dataclass(value) else value)
    return out


def _plain(x: Any) -> Any:
    """Mappings to dicts and tuples to lists, recursively."""
    if isinstance(x, Mapping):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    return x


def dump_config(cfg: Config) -> str:
    """Render the config as YAML text (loadable by ``load_config``; paths are absolute)."""
    return yaml.safe_dump(config_to_dict(cfg), sort_keys=False)
