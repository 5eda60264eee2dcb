"""``--set dotted.key=value`` overrides, applied to the raw mapping before it is checked.

A value is parsed as YAML and then checked like the file's own values. List entries
(``planners``) are addressed by index or by label/name: ``planners.chomp.step_size=0.2``. An
error in an overridden value names the key as typed and ends in "(given with --set)".
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import yaml

from chomp_jax.app.config.schema import ConfigError


def parse_override(text: str) -> tuple[str, Any]:
    """Split one ``dotted.key=value`` override; the value is parsed as YAML.

    Args:
      text: e.g. ``"planners.chomp.step_size=0.1"`` or ``"sweep.grid.step_size=[0.1, 0.2]"``.

    Returns:
      ``(dotted key, parsed value)``.

    Raises:
      ConfigError: ``text`` is not ``dotted.key=value`` or the value is not valid YAML.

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


def apply_overrides(raw: dict[str, Any], overrides: Sequence[str],
                    file: str | None) -> dict[str, str]:
    """Apply ``dotted.key=value`` strings to a raw config mapping, in place.

    Args:
      raw: the raw (YAML-loaded) mapping; changed in place.
      overrides: the ``--set`` strings, applied in order.
      file: the config file (for error messages).

    Returns:
      ``{canonical key: key as typed}`` of every override; the canonical key addresses list
      entries by index (as errors found later name them).

    Raises:
      ConfigError: a malformed override or a key that cannot be set (message starts with
        ``--set``).

    """
    given: dict[str, str] = {}
    for text in overrides:
        try:
            key, value = parse_override(text)
            given[_apply_override(raw, key, value, file)] = key
        except ConfigError as e:
            msg = e.message if e.message.startswith("--set") else f"--set: {e.message}"
            raise ConfigError(msg, key=e.key, file=file) from None
    return given


def blame_override(error: ConfigError, given: dict[str, str]) -> ConfigError:
    """Return ``error`` reworded for the override that set its key, or ``error`` itself.

    Args:
      error: an error found while checking the overridden mapping.
      given: the result of ``apply_overrides``.

    Returns:
      For a key at or below an overridden one: the error with the key as typed on the command
      line and " (given with --set)" added; else ``error``.

    """
    for canon, typed in given.items():
        if error.key is not None and (error.key == canon or error.key.startswith(canon + ".")):
            return ConfigError(f"{error.message} (given with --set)",
                               key=typed + error.key[len(canon):], file=error.file)
    return error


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
    """Find the list entry addressed by ``part``: an index, else a unique label or name."""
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
