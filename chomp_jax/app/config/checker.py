"""Type checking of raw YAML values against the schema's annotations.

``check`` accepts a value for an annotation or raises a ``ConfigError`` naming the key and
the file. Its coercion rules: ints are accepted for floats, strings that spell a number are
accepted for floats (PyYAML reads ``1e-3`` as a string), bools are never numbers, NaN is
rejected and lists become tuples. ``unknown_key`` raises the "unknown key; did you mean ..."
error.
"""

from __future__ import annotations

import difflib
import math
import re
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, Literal, NoReturn

from chomp_jax.app.config.schema import ConfigError

_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def type_name(tp: Any) -> str:
    """Name an annotation as a config reader would: ``int | null``, ``list of float``."""
    if tp is type(None):
        return "null"
    if isinstance(tp, type):
        return tp.__name__
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return " | ".join(type_name(a) for a in args)
    if origin is Literal:
        return " | ".join(repr(a) for a in args)
    if origin is tuple:
        return f"list of {type_name(args[0])}"
    if origin is dict:
        return "mapping"
    return str(tp)


def describe(value: Any) -> str:
    """Show a raw value with its YAML type, e.g. ``'four' (str)``."""
    return f"{value!r} ({'null' if value is None else type(value).__name__})"


def join(prefix: str, name: str) -> str:
    """Join a dotted key prefix (possibly empty) and a name."""
    return f"{prefix}.{name}" if prefix else name


def check(value: Any, tp: Any, key: str, file: str | None) -> Any:
    """Check (and lightly coerce) one raw YAML value against a type annotation.

    Args:
      value: the raw value.
      tp: the annotation: ``Any``, ``bool``, ``int``, ``float``, ``str``, a union, a
        ``Literal``, ``tuple[X, ...]`` or ``dict[str, X]``.
      key: dotted key of the value (for the error message).
      file: the config file (for the error message).

    Returns:
      The value, with ints and number strings as floats for ``float`` and lists as tuples.

    Raises:
      ConfigError: the value does not fit ``tp``.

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
                return check(value, a, key, file)
            except ConfigError:
                pass
        raise ConfigError(f"expected {type_name(tp)}, got {describe(value)}", key=key,
                          file=file)
    if origin is Literal:
        if value not in args or isinstance(value, bool) != isinstance(args[0], bool):
            raise ConfigError(f"must be one of {', '.join(map(repr, args))}; got {value!r}",
                              key=key, file=file)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"expected bool, got {describe(value)}", key=key, file=file)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"expected int, got {describe(value)}", key=key, file=file)
        return value
    if tp is float:
        if isinstance(value, str) and _NUMBER.match(value.strip()):
            value = float(value)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"expected float, got {describe(value)}", key=key, file=file)
        if math.isnan(value):
            raise ConfigError("NaN is not a valid value", key=key, file=file)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"expected str, got {describe(value)}", key=key, file=file)
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"expected a list, got {describe(value)}", key=key, file=file)
        return tuple(check(v, args[0], f"{key}.{i}", file) for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"expected a mapping, got {describe(value)}", key=key, file=file)
        for k in value:
            if not isinstance(k, str):
                raise ConfigError(f"keys must be strings, got {k!r}", key=key, file=file)
        return {k: check(v, args[1], f"{key}.{k}", file) for k, v in value.items()}
    raise TypeError(f"unsupported annotation {tp!r} for {key}")


def check_like(value: Any, default: Any, key: str, file: str | None) -> Any:
    """Check a value against the type of a default (a float default accepts ints)."""
    return check(value, float if isinstance(default, float) else type(default), key, file)


def unknown_key(key: str, name: str, known: Sequence[str], file: str | None,
                what: str) -> NoReturn:
    """Raise the error for an unknown key, with the closest known name if there is one.

    Args:
      key: dotted key of the unknown entry.
      name: the unknown name (the last part of ``key``).
      known: the names allowed there.
      file: the config file.
      what: where the key was looked up, e.g. ``"the config"``, ``"planner 'chomp'"``.

    Raises:
      ConfigError: always.

    """
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    raise ConfigError(f"unknown key in {what}{hint} (known: {', '.join(known)})",
                      key=key, file=file)
