"""The config schema as Markdown: every key, its type, default and meaning."""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from dataclasses import MISSING
from typing import Any

import yaml

from chomp_jax.app.config.checker import join, type_name
from chomp_jax.app.config.registry import backends, param_specs, planner_classes
from chomp_jax.app.config.schema import Config, default_planners


def _fmt_default(v: Any) -> str:
    """A default as Markdown code (``*required*`` when there is none)."""
    if v is MISSING:
        return "*required*"
    if isinstance(v, str):
        return f"`{v}`"
    return f"`{yaml.safe_dump(v, default_flow_style=True).strip().removesuffix('...').strip()}`"


def _md_cell(text: str) -> str:
    """Escape a table cell's pipes."""
    return text.replace("|", "\\|")


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(_md_cell(c) for c in cells) + " |"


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
            key = join(prefix, f.name)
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
            name = type_name(tp)
            if f.name == "planners":
                default, name = default_planners(), "list of planners"
            elif f.name == "grid":
                name = "mapping of lists, or list of mappings"
            elif f.name == "space":
                name = "mapping of ranges"
            elif f.name == "backend":
                name = " | ".join(repr(b) for b in backends())
            rows.append(_row([f"`{key}`", name, _fmt_default(default),
                              f.metadata.get("doc", "")]))

    walk(Config, "")
    parts = ["### Config keys", "", *rows, ""]
    registry = planner_classes() if registry is None else registry
    for name, cls in registry.items():
        parts += [f"### Planner `{name}` (`{cls.__module__}.{cls.__qualname__}`)", "",
                  "| key | type | static | default |", "|---|---|---|---|"]
        for spec in param_specs(cls).values():
            tp = (" | ".join(repr(c) for c in spec.choices) if spec.choices
                  else "float or list of float" if spec.vector else spec.type.__name__)
            parts.append(_row([f"`{spec.name}`", tp, "yes" if spec.static else "no",
                               _fmt_default(spec.default)]))
        parts.append("")
    parts += [
        "Static planner keys recompile when changed: a sweep compiles once per value of its "
        "integer static keys and shares that compile among the traced keys' values.",
        "Override any key with `--set dotted.key=value` (value parsed as YAML); planners are "
        "addressed by index or label: `--set planners.0.step_size=0.2`, "
        "`--set planners.stomp.num_iterations=50`.",
        "",
    ]
    return "\n".join(parts)
