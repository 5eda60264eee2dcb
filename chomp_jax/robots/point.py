"""Point robots in 2-D and 3-D: the configuration is the position."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.robots.base import Robot

POINT_LINK = "point"
"""The one link of a point robot (``chomp_jax.link_pose(robot, "point", q)``)."""


def _point_fk(params: jax.Array, q: jax.Array) -> jax.Array:
    # Embed a 2-D point in the plane z = 0 so that every world is 3-D.
    pad = jnp.zeros((3 - q.shape[-1],), q.dtype)
    return jnp.concatenate([q, pad])[None, :]


def point_robot(
    dim: int = 2,
    lower: float | np.ndarray = -np.inf,
    upper: float | np.ndarray = np.inf,
    radius: float = 0.0,
    dtype=None,
) -> Robot:
    """A point (or a ball of ``radius``) moving freely in 2-D or 3-D.

    Args:
      dim: 2 (moves in the plane z = 0) or 3.
      lower: scalar or (dim,) lower position limits (−inf: unlimited).
      upper: scalar or (dim,) upper position limits.
      radius: collision radius (0: a point).
      dtype: float dtype of the arrays (default: JAX's default float).

    Returns:
      A ``Robot`` with dof = dim and one collision sphere.
    """
    if dim not in (2, 3):
        raise ValueError(f"point_robot: dim must be 2 or 3, got {dim}")
    dtype = dtype or jnp.result_type(float)
    names = ("x", "y", "z")[:dim]
    return Robot(
        lower=jnp.broadcast_to(jnp.asarray(lower, dtype), (dim,)),
        upper=jnp.broadcast_to(jnp.asarray(upper, dtype), (dim,)),
        radii=jnp.asarray([radius], dtype),
        self_pairs=jnp.zeros((0, 2), jnp.int32),
        params=jnp.zeros((0,), dtype),
        fk=_point_fk,
        joint_names=names,
        name=f"point{dim}d",
        sphere_link=(POINT_LINK,),
    )


def is_point_robot(robot: Robot) -> bool:
    """Whether ``robot`` was made by ``point_robot``."""
    return robot.fk is _point_fk
