"""Pure-JAX forward kinematics of a MuJoCo kinematic tree (hinge and slide joints).

``mjx.kinematics`` handles every MuJoCo feature and is the reference here; for the costs of
a trajectory optimizer only body poses of hinge/slide trees are needed. This module reads
the same compiled ``MjModel`` (body offsets, joint axes and anchors, geom offsets) and
composes the transforms body by body (a static loop over the tree at trace time). The
traced program is a short chain of 3x3 products per body instead of MuJoCo's general
pipeline, so it compiles in a fraction of the time — which matters because a solve holds
several kinematics calls (cost, gradient, checks); figures in ``benchmarks/README.md``
("Design figures quoted from the code"). Values agree with MuJoCo C ``mj_kinematics`` to
1e-12 (tests/test_chain_fk.py).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from chomp_jax._pytree import pytree_dataclass, replace, static_field
from chomp_jax.robots.base import Robot
from chomp_jax.robots.robot_model import robot_model_of

JOINT_TYPES = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
"""The MuJoCo joint types (``mjtJoint``) chain kinematics composes: hinge and slide."""


@pytree_dataclass
class ChainKinematics:
    """Traced offsets of a kinematic tree plus its static structure.

    Attributes:
      body_pos: (nbody, 3) body offsets in the parent frame.
      body_rot: (nbody, 3, 3) body rotations in the parent frame.
      jnt_axis: (njnt, 3) joint axes in the body frame.
      jnt_anchor: (njnt, 3) joint anchors in the body frame.
      jnt_ref: (njnt,) joint reference positions (qpos0).
      geom_pos: (S, 3) sphere offsets in their body frame.
      parent: static (nbody,) parent body ids.
      body_joints: static per body, tuple of (joint id, is_hinge, index in q or -1).
      geom_body: static (S,) body id of each sphere.
      host: static host-side model (``RobotModel``), for checkers and backends.
    """

    body_pos: jax.Array
    body_rot: jax.Array
    jnt_axis: jax.Array
    jnt_anchor: jax.Array
    jnt_ref: jax.Array
    geom_pos: jax.Array
    parent: tuple = static_field()
    body_joints: tuple = static_field()
    geom_body: tuple = static_field()
    host: object = static_field(default=None)


def _axis_angle(axis: jax.Array, angle: jax.Array) -> jax.Array:
    """Rotation matrix about a unit axis (Rodrigues)."""
    x, y, z = axis[0], axis[1], axis[2]
    c, s = jnp.cos(angle), jnp.sin(angle)
    t = 1.0 - c
    return jnp.array([
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ])


def chain_fk(params: ChainKinematics, q: jax.Array) -> jax.Array:
    """Sphere centres of one configuration.

    Args:
      params: ``ChainKinematics``.
      q: (dof,) joint positions.

    Returns:
      (S, 3) world positions of the collision spheres.
    """
    dtype = q.dtype
    nbody = len(params.parent)
    pos = [jnp.zeros(3, dtype)] * nbody
    rot = [jnp.eye(3, dtype=dtype)] * nbody
    for b in range(1, nbody):
        p = params.parent[b]
        x = pos[p] + rot[p] @ params.body_pos[b].astype(dtype)
        r = rot[p] @ params.body_rot[b].astype(dtype)
        for j, is_hinge, qi in params.body_joints[b]:
            value = (q[qi] if qi >= 0 else 0.0) - params.jnt_ref[j].astype(dtype)
            axis = params.jnt_axis[j].astype(dtype)
            if is_hinge:
                anchor = x + r @ params.jnt_anchor[j].astype(dtype)
                r = r @ _axis_angle(axis, value)
                x = anchor - r @ params.jnt_anchor[j].astype(dtype)
            else:
                x = x + r @ axis * value
        pos[b], rot[b] = x, r
    centers = [pos[b] + rot[b] @ params.geom_pos[i].astype(dtype)
               for i, b in enumerate(params.geom_body)]
    return jnp.stack(centers)


def chain_params(m: mujoco.MjModel, geom_ids, qpos_adr, host=None, dtype=None) -> ChainKinematics:
    """Extract ``ChainKinematics`` from a compiled MuJoCo model.

    Args:
      m: ``mujoco.MjModel`` with hinge/slide joints only (no free or ball joints).
      geom_ids: (S,) geom ids of the collision spheres.
      qpos_adr: (dof,) qpos address of each configuration joint.
      host: optional static host-side model carried along.
      dtype: float dtype of the traced offsets.

    Returns:
      ``ChainKinematics``.
    """
    dtype = dtype or jnp.result_type(float)
    rot = np.zeros((m.nbody, 3, 3))
    for b in range(m.nbody):
        mujoco.mju_quat2Mat(rot[b].reshape(9), m.body_quat[b])
    adr_to_q = {int(a): i for i, a in enumerate(qpos_adr)}
    body_joints = []
    for b in range(m.nbody):
        joints = []
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            jt = int(m.jnt_type[j])
            if jt not in JOINT_TYPES:
                raise ValueError(f"chain kinematics supports hinge/slide joints, joint {j} "
                                 f"has type {jt}")
            joints.append((j, jt == int(mujoco.mjtJoint.mjJNT_HINGE),
                           adr_to_q.get(int(m.jnt_qposadr[j]), -1)))
        body_joints.append(tuple(joints))
    gid = np.asarray(geom_ids, int)
    ref = np.array([m.qpos0[m.jnt_qposadr[j]] for j in range(m.njnt)]).reshape(-1)
    return ChainKinematics(
        body_pos=jnp.asarray(m.body_pos, dtype),
        body_rot=jnp.asarray(rot, dtype),
        jnt_axis=jnp.asarray(m.jnt_axis.reshape(-1, 3), dtype),
        jnt_anchor=jnp.asarray(m.jnt_pos.reshape(-1, 3), dtype),
        jnt_ref=jnp.asarray(ref, dtype),
        geom_pos=jnp.asarray(m.geom_pos[gid], dtype),
        parent=tuple(int(p) for p in m.body_parentid),
        body_joints=tuple(body_joints),
        geom_body=tuple(int(m.geom_bodyid[g]) for g in gid),
        host=host,
    )


def with_chain_kinematics(robot: Robot) -> Robot:
    """The same robot with ``fk`` switched from ``mjx.kinematics`` to ``chain_fk``.

    Args:
      robot: a robot from ``chomp_jax.robots.mujoco_robot.load_robot``.

    Returns:
      A ``Robot`` with identical limits, spheres and self pairs.

    Raises:
      TypeError: if ``robot`` was not loaded through MuJoCo.
    """
    host = robot_model_of(robot)
    params = chain_params(host.mj_model, host.sphere_geom_ids, host.qpos_adr, host,
                          robot.radii.dtype)
    return replace(robot, params=params, fk=chain_fk)
