"""The three kinds of goal a ``Problem`` can carry, told apart by type (a static kind).

* **joint**: an array (dof,), the configuration to reach (the classic problem);
* **joint_set**: a ``JointGoalSet``, K configurations of which any one will do (padded
  slots marked invalid, so goal sets of different sizes share one compiled solve);
* **pose**: a ``chomp_jax.PoseGoal`` (one link) or a tuple of them (several links at
  once, e.g. both hands of a two-arm robot), reached within their tolerances.

The kind is a function of the pytree structure, so it is static under ``jax.jit`` and
``jax.vmap``: every problem of one batch has the same kind.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax._pytree import pytree_dataclass
from chomp_jax.goals.pose import PoseGoal

__all__ = ["GOAL_KINDS", "JointGoalSet", "goal_kind", "pose_goals"]

GOAL_KINDS = ("joint", "joint_set", "pose")
"""Names returned by ``goal_kind``."""


@pytree_dataclass
class JointGoalSet:
    """K goal configurations, any one of which the planner may reach (a pytree).

    Attributes:
      q: (K, dof) goal configurations.
      valid: (K,) bool; False marks a padding slot that is never planned to.
    """

    q: jax.Array
    valid: jax.Array

    @classmethod
    def make(cls, q: Any, valid: Any = None, pad_to: int | None = None) -> JointGoalSet:
        """Build a goal set, optionally padded to ``pad_to`` slots.

        Args:
          q: (K, dof) configurations (K ≥ 1).
          valid: optional (K,) bool (default all True).
          pad_to: static slot count ≥ K; padded slots repeat the first goal, marked invalid.

        Raises:
          ValueError: ``q`` is not (K, dof) with K ≥ 1, or ``pad_to`` < K.
        """
        q = np.asarray(q)
        if q.ndim != 2 or q.shape[0] < 1:
            raise ValueError(f"JointGoalSet needs q of shape (K >= 1, dof), got {q.shape}")
        valid = np.ones(q.shape[0], bool) if valid is None else np.asarray(valid, bool)
        if valid.shape != q.shape[:1]:
            raise ValueError(f"JointGoalSet: valid has shape {valid.shape}, q {q.shape}")
        if pad_to is not None:
            if pad_to < q.shape[0]:
                raise ValueError(f"JointGoalSet: pad_to={pad_to} < {q.shape[0]} goals")
            extra = pad_to - q.shape[0]
            q = np.concatenate([q, np.repeat(q[:1], extra, 0)], 0)
            valid = np.concatenate([valid, np.zeros(extra, bool)])
        return cls(q=jnp.asarray(q), valid=jnp.asarray(valid))


def pose_goals(goal: Any) -> tuple[PoseGoal, ...]:
    """The pose goal(s) as a tuple (one ``PoseGoal`` becomes a 1-tuple).

    Raises:
      TypeError: ``goal`` is not a ``PoseGoal`` or a non-empty tuple of them.
    """
    if isinstance(goal, PoseGoal):
        return (goal,)
    if isinstance(goal, (tuple, list)) and goal and all(isinstance(g, PoseGoal) for g in goal):
        return tuple(goal)
    raise TypeError(f"expected a PoseGoal or a tuple of PoseGoals, got {type(goal).__name__}")


def goal_kind(goal: Any) -> str:
    """``"joint"``, ``"joint_set"`` or ``"pose"``: the kind of a ``Problem.goal``.

    Args:
      goal: an array-like (joint), a ``JointGoalSet`` or a ``PoseGoal`` / tuple of them.
    """
    if isinstance(goal, JointGoalSet):
        return "joint_set"
    if isinstance(goal, PoseGoal) or (isinstance(goal, (tuple, list)) and goal
                                      and all(isinstance(g, PoseGoal) for g in goal)):
        return "pose"
    return "joint"
