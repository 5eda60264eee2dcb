"""The pose goal of one link: an immutable pytree, and its error by forward kinematics.

Conventions: positions in metres in the world frame; orientations as unit quaternions
**(w, x, y, z)**, scalar first (MuJoCo's order; MoveIt / ROS messages and the scene files
use (x, y, z, w): convert with ``PoseGoal.from_xyzw``), for the rotation that maps
link-frame vectors to world-frame vectors. The orientation error is the angle of the
relative rotation ``R_goalᵀ R`` in [0, π].
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from chomp_jax._pytree import pytree_dataclass, static_field
from chomp_jax.robots.frames import link_pose, mat_to_quat, quat_to_mat, rotation_angle

__all__ = ["PoseGoal", "pose_error", "pose_goal_from_q", "pose_errors", "pose_within"]

POSITION_TOLERANCE = 1e-3
"""Default position tolerance of a ``PoseGoal`` (m)."""

ORIENTATION_TOLERANCE = 1e-2
"""Default orientation tolerance of a ``PoseGoal`` (rad)."""


@pytree_dataclass
class PoseGoal:
    """A link pose to reach, with tolerances (a pytree; ``link`` is static).

    Give every traced field a leading axis (``jax.tree.map`` of ``jnp.stack``) to vmap over
    poses; ``link`` must then be the same for all of them.

    Attributes:
      link: static link (MuJoCo body) name, e.g. ``"panda_hand"``.
      position: (3,) world position of the tool point.
      orientation: (4,) unit quaternion (w, x, y, z) of the link frame in the world.
      position_tolerance: () largest distance (m) of the tool point from ``position``.
      orientation_tolerance: () largest rotation angle (rad) between the link frame and
        ``orientation``.
      offset: (3,) tool point in the link frame (zeros: the link origin).
    """

    position: jax.Array
    orientation: jax.Array
    position_tolerance: jax.Array
    orientation_tolerance: jax.Array
    offset: jax.Array
    link: str = static_field(default="")

    @classmethod
    def make(cls, link: str, position: Any, orientation: Any = None,
             position_tolerance: Any = POSITION_TOLERANCE,
             orientation_tolerance: Any = ORIENTATION_TOLERANCE, offset: Any = None,
             dtype: Any = None) -> PoseGoal:
        """Build a goal from array-likes.

        Args:
          link: link name.
          position: (..., 3) world position.
          orientation: (..., 4) quaternion (w, x, y, z); None: the identity, with an
            orientation tolerance of π (position only).
          position_tolerance: metres.
          orientation_tolerance: radians.
          offset: (3,) tool point in the link frame; default the origin.
          dtype: float dtype (default JAX's default float).

        Returns:
          ``PoseGoal``.
        """
        dtype = dtype or jnp.result_type(float)
        position = jnp.asarray(position, dtype)
        lead = position.shape[:-1]
        if orientation is None:
            orientation = jnp.broadcast_to(jnp.asarray([1.0, 0.0, 0.0, 0.0], dtype),
                                           lead + (4,))
            orientation_tolerance = jnp.pi
        orientation = jnp.asarray(orientation, dtype)
        orientation = orientation / jnp.linalg.norm(orientation, axis=-1, keepdims=True)
        offset = jnp.zeros(lead + (3,), dtype) if offset is None else jnp.broadcast_to(
            jnp.asarray(offset, dtype), lead + (3,))
        return cls(
            position=position,
            orientation=orientation,
            position_tolerance=jnp.broadcast_to(jnp.asarray(position_tolerance, dtype), lead),
            orientation_tolerance=jnp.broadcast_to(
                jnp.asarray(orientation_tolerance, dtype), lead),
            offset=offset,
            link=link,
        )

    @classmethod
    def from_xyzw(cls, link: str, position: Any, quat_xyzw: Any, **kwargs: Any) -> PoseGoal:
        """``make`` from a ROS / MoveIt quaternion (x, y, z, w).

        Args:
          link: link name.
          position: (..., 3) world position.
          quat_xyzw: (..., 4) quaternion (x, y, z, w).
          **kwargs: further arguments of ``make``.
        """
        q = jnp.asarray(quat_xyzw)
        return cls.make(link, position, jnp.concatenate([q[..., 3:], q[..., :3]], -1), **kwargs)

    @property
    def rotation(self) -> jax.Array:
        """(..., 3, 3) goal rotation matrix."""
        return quat_to_mat(self.orientation)


def pose_goal_from_q(robot: Any, link: str, q: Any, offset: Any = None,
                     position_tolerance: Any = POSITION_TOLERANCE,
                     orientation_tolerance: Any = ORIENTATION_TOLERANCE) -> PoseGoal:
    """The pose goal a configuration reaches: forward kinematics of ``link`` at ``q``.

    Args:
      robot: a ``Robot`` from ``load_robot``.
      link: link name.
      q: (..., dof) configurations (leading axes give a batch of goals).
      offset: (3,) tool point in the link frame; default the origin.
      position_tolerance: metres.
      orientation_tolerance: radians.

    Returns:
      ``PoseGoal`` with leading axes of ``q``.
    """
    q = jnp.asarray(q)
    x, r = link_pose(robot, link, q, offset)
    return PoseGoal.make(link, x, mat_to_quat(r), position_tolerance, orientation_tolerance,
                         offset, dtype=x.dtype)


def pose_error(robot: Any, goal: PoseGoal, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Position and orientation error of configurations against a pose goal.

    Args:
      robot: a ``Robot`` from ``load_robot``.
      goal: ``PoseGoal`` (unbatched, or with leading axes matching ``q``'s).
      q: (..., dof) configurations.

    Returns:
      position_error: (...,) distance (m) of the tool point from the goal position.
      orientation_error: (...,) angle (rad) between the link frame and the goal frame.
    """
    x, r = link_pose(robot, goal.link, q, goal.offset)
    dp = x - goal.position
    return (jnp.sqrt(jnp.sum(dp * dp, axis=-1)), rotation_angle(r, goal.rotation))


def _as_tuple(goal: Any) -> tuple[PoseGoal, ...]:
    return (goal,) if isinstance(goal, PoseGoal) else tuple(goal)


def pose_errors(robot: Any, goal: Any, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Per-link errors of configurations against one or several pose goals.

    Args:
      robot: a ``Robot`` from ``load_robot``.
      goal: a ``PoseGoal`` or a tuple of them (one per link).
      q: (..., dof) configurations.

    Returns:
      position_error: (..., G) metres, one column per goal.
      orientation_error: (..., G) radians.
    """
    errs = [pose_error(robot, g, q) for g in _as_tuple(goal)]
    return (jnp.stack([e[0] for e in errs], -1), jnp.stack([e[1] for e in errs], -1))


def pose_within(robot: Any, goal: Any, q: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Whether configurations reach every pose goal within its tolerances.

    Args:
      robot: a ``Robot`` from ``load_robot``.
      goal: a ``PoseGoal`` or a tuple of them.
      q: (..., dof) configurations.

    Returns:
      within: (...,) bool, every goal within both of its tolerances.
      position_error: (...,) largest position error over the goals (m).
      orientation_error: (...,) largest orientation error over the goals (rad).
    """
    goals = _as_tuple(goal)
    pe, oe = pose_errors(robot, goals, q)
    return errors_within(goals, pe, oe)


def errors_within(goal: Any, pe: jax.Array, oe: jax.Array
                  ) -> tuple[jax.Array, jax.Array, jax.Array]:
    """``pose_within`` from per-goal errors (..., G) already computed by ``pose_errors``."""
    goals = _as_tuple(goal)
    ptol = jnp.stack([jnp.asarray(g.position_tolerance) for g in goals], -1)
    otol = jnp.stack([jnp.asarray(g.orientation_tolerance) for g in goals], -1)
    within = jnp.all((pe <= ptol) & (oe <= otol), axis=-1)
    return within, jnp.max(pe, -1), jnp.max(oe, -1)
