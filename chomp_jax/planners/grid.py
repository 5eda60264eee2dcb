"""Hyperparameter grids: a planner whose float fields carry a leading axis, plus its axes."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp


def grid_combinations(values: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """The Cartesian product of ``{name: values}`` as dicts, first name slowest."""
    names = list(values)
    return [dict(zip(names, c, strict=True))
            for c in itertools.product(*(list(values[n]) for n in names))]


def hyper_grid(planner: Any, **values) -> tuple[Any, Any, list[dict[str, float]]]:
    """The Cartesian product of hyperparameter values as one batched planner.

    Args:
      planner: a ``Chomp`` or ``Stomp``; fields not named keep their value (unbatched).
      **values: field name -> sequence of values (traced float fields only).

    Returns:
      batched: the planner with each named field of shape (G,), G = Π len(values).
      axes: ``in_axes`` for ``jax.vmap``: 0 on the named fields, None elsewhere.
      combos: the G combinations, in order, as dicts.

    Example:
      >>> grid, axes, combos = hyper_grid(Chomp(), step_size=[0.1, 0.3],
      ...                                 obstacle_weight=[100.0, 300.0])
      >>> results = jax.vmap(solve, in_axes=(None, axes, None))(problem, grid, key)
    """
    fields = {f.name: f for f in dataclasses.fields(planner)}
    for name in values:
        if name not in fields:
            raise ValueError(f"{type(planner).__name__} has no hyperparameter {name!r}; "
                             f"known: {sorted(fields)}")
        if fields[name].metadata.get("static", False):
            raise ValueError(f"{type(planner).__name__}.{name} is static (it changes shapes or "
                             "control flow): sweep it with separate calls, not a vmap")
    names = list(values)
    combos = grid_combinations(values)
    batched = dataclasses.replace(
        planner, **{n: jnp.asarray([c[n] for c in combos]) for n in names})
    axes = jax.tree_util.tree_map(lambda _: None, planner)
    axes = dataclasses.replace(axes, **{n: 0 for n in names})
    return batched, axes, combos
