"""Pure-JAX forward kinematics of a MuJoCo kinematic tree (hinge and slide joints).

``mjx.kinematics`` handles every MuJoCo feature and is the reference here; for the costs of
a trajectory optimizer only body poses of hinge/slide trees are needed. This module reads
the same compiled ``MjModel`` (body offsets, joint axes and anchors, geom offsets), evaluates
every joint's transform in one batched expression and composes the bodies down the tree
(one ``lax.scan`` over the moving bodies, two 3x3 products per body). The traced program is
that short instead of MuJoCo's general pipeline, and does not grow with the number of bodies,
so it compiles in a fraction of the time — which matters because a solve holds several
kinematics calls (cost, gradient, checks, search); figures in ``benchmarks/README.md``
("Design figures quoted from the code", "Joints in one batched expression", "Kinematics in a
loop, pair blocks merged"). Values agree with MuJoCo C ``mj_kinematics`` to 1e-12
(tests/test_chain_fk.py).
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
    """Traced offsets of a kinematic tree folded onto its moving bodies, plus its structure.

    Bodies whose joints are all outside the configuration (fixed links, unmoved joints at
    ``qpos0``) are folded at load into constant offsets, so the traced program composes one
    transform per *moving* body (M of them) and places all S spheres in one matrix product.

    Attributes:
      body_pos: (M, 3) offset of each moving body from its parent frame (the nearest moving
        ancestor, or the world), before its joints.
      body_rot: (M, 3, 3) rotation of that offset.
      jnt_axis: (njnt, 3) joint axes in the body frame.
      jnt_anchor: (njnt, 3) joint anchors in the body frame.
      jnt_ref: (njnt,) joint reference positions (qpos0).
      geom_pos: (S, 3) sphere centres in the frame of their nearest moving ancestor-or-self.
      parent: static (M,) parent frame of each moving body: 0 the world, k + 1 moving body k.
      body_joints: static per moving body, tuple of (joint id, is_hinge, index in q).
      geom_body: static (S,) frame of each sphere (0 the world, k + 1 moving body k).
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


LEVI_CIVITA = np.zeros((3, 3, 3))
LEVI_CIVITA[0, 1, 2] = LEVI_CIVITA[1, 2, 0] = LEVI_CIVITA[2, 0, 1] = 1.0
LEVI_CIVITA[0, 2, 1] = LEVI_CIVITA[2, 1, 0] = LEVI_CIVITA[1, 0, 2] = -1.0
"""(3, 3, 3) Levi-Civita symbol ε_ijk: the cross-product matrix of a is [a]×_ij = −ε_ijk a_k."""


def axis_angle_terms(axis: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The angle-independent parts of Rodrigues' formula for unit axes.

    R(θ) = cos θ I + sin θ [a]× + (1 − cos θ) a aᵀ. Assembling R from these two matrices
    takes a few operations per joint; a 3 x 3 matrix built entry by entry took tens, and
    the traced program of a solve holds many kinematics calls (cost, gradient, checks,
    search), so that made most of its operations and of its compile time.

    Args:
      axis: (J, 3) unit axes.

    Returns:
      ``([a]×, a aᵀ)``, each (J, 3, 3).
    """
    skew = -jnp.einsum("ijk,nk->nij", jnp.asarray(LEVI_CIVITA, axis.dtype), axis)
    return skew, axis[:, :, None] * axis[:, None, :]


def _matmul(a: jax.Array, b: jax.Array) -> jax.Array:
    """Batched 3 x 3 products (..., 3, 3) @ (..., 3, 3), as broadcast products and sums.

    Not ``dot_general``: batched dots of these tiny matrices under nested ``jax.vmap`` (a
    vmap over robots, say) failed XLA:CPU's HLO verifier on the dot's shape.
    """
    return jnp.sum(a[..., :, :, None] * b[..., None, :, :], axis=-2)


def _matvec(a: jax.Array, v: jax.Array) -> jax.Array:
    """Batched (..., 3, 3) @ (..., 3), elementwise (see ``_matmul``)."""
    return jnp.sum(a * v[..., None, :], axis=-1)


def _joint_terms(params: ChainKinematics, jid: np.ndarray, hinge: np.ndarray, dtype) -> tuple:
    """The configuration-independent parts of one joint per body, on its body's offset.

    For the offset (O_R, O_p) of a body and its joint j with unit axis a and anchor c, the
    body's local transform at joint displacement θ is

      rotation  O_R R(θ) = Σ_i k_i(θ) P_i,                 P = (O_R, O_R [a]×, O_R a aᵀ),
      position  O_p + O_R (c − R(θ) c) + θ s = v + Σ_i k_i(θ) w_i + θ s,

    with k = (cos θ, sin θ, 1 − cos θ), v = O_p + O_R c and w_i = −P_i c for a hinge
    (Rodrigues' formula about the axis through the anchor), and k = (1, 0, 0), v = O_p,
    w = 0, s = O_R a for a slide (s = 0 for a hinge). Only the scalars k and θ depend on the
    configuration, so a configuration's local transforms are a few elementwise products.

    Args:
      params: ``ChainKinematics``.
      jid: (M,) the joint of each moving body.
      hinge: (M,) bool, whether that joint is a hinge (else a slide).
      dtype: float dtype.

    Returns:
      ``(P, w, v, s)``: (3, M, 3, 3), (3, M, 3), (M, 3), (M, 3).
    """
    axes = params.jnt_axis.astype(dtype)[jid]
    anchors = params.jnt_anchor.astype(dtype)[jid]
    skew, outer = axis_angle_terms(axes)
    o_rot = params.body_rot.astype(dtype)
    o_pos = params.body_pos.astype(dtype)
    prods = jnp.stack([o_rot, _matmul(o_rot, skew), _matmul(o_rot, outer)])  # (3, M, 3, 3)
    w = jnp.where(hinge[None, :, None], -_matvec(prods, anchors[None]), 0.0)
    v = o_pos + jnp.where(hinge[:, None], _matvec(o_rot, anchors), 0.0)
    s = jnp.where(hinge[:, None], 0.0, _matvec(o_rot, axes))
    return prods, w, v, s


def chain_fk(params: ChainKinematics, q: jax.Array) -> jax.Array:
    """Sphere centres of one configuration.

    Each moving body's local transform (its offset, then its joints) is evaluated for all
    bodies at once: for the first joint of every body as an elementwise combination of
    configuration-independent terms (``_joint_terms``), further joints of a body (rare:
    a URDF gives one per link) by batched products. The tree is then composed body by
    body with two 3 x 3 products each, in a ``lax.scan`` (parents come first). Assembling
    Rodrigues' matrix per joint and body made a program several times longer, and a solve
    holds one per collision call site.

    Args:
      params: ``ChainKinematics``.
      q: (dof,) joint positions.

    Returns:
      (S, 3) world positions of the collision spheres.
    """
    dtype = q.dtype
    num_bodies = len(params.parent)
    eye = jnp.eye(3, dtype=dtype)
    if num_bodies:
        firsts = [b[0] for b in params.body_joints]
        jid = np.asarray([j for j, _, _ in firsts], dtype=np.int32)
        qid = np.asarray([qi for _, _, qi in firsts], dtype=np.int32)
        hinge = np.asarray([h for _, h, _ in firsts], dtype=bool)
        theta = q[qid] - params.jnt_ref.astype(dtype)[jid]  # (M,) joint displacements
        cos, sin = jnp.cos(theta), jnp.sin(theta)
        k = jnp.stack([jnp.where(hinge, cos, 1.0), jnp.where(hinge, sin, 0.0),
                       jnp.where(hinge, 1.0 - cos, 0.0)])  # (3, M)
        prods, w, v, s = _joint_terms(params, jid, hinge, dtype)
        local_rot = jnp.sum(k[:, :, None, None] * prods, axis=0)
        local_pos = v + jnp.sum(k[:, :, None] * w, axis=0) + theta[:, None] * s
        for b, more in enumerate(params.body_joints):
            for j, is_hinge, qi in more[1:]:
                value = q[qi] - params.jnt_ref.astype(dtype)[j]
                axis = params.jnt_axis.astype(dtype)[j]
                if is_hinge:
                    anchor = params.jnt_anchor.astype(dtype)[j]
                    skew, outer = axis_angle_terms(axis[None])
                    r = jnp.cos(value) * eye + jnp.sin(value) * skew[0] \
                        + (1.0 - jnp.cos(value)) * outer[0]
                    t = anchor - r @ anchor
                else:
                    r, t = eye, axis * value
                local_pos = local_pos.at[b].add(local_rot[b] @ t)
                local_rot = local_rot.at[b].set(local_rot[b] @ r)
    # Frames (0 the world, b + 1 moving body b), composed down the tree in one ``lax.scan``
    # over the moving bodies (parents first): two 3 x 3 products per body. The loop body is
    # compiled once however many bodies the robot has; unrolled, every body added its own
    # kernels at every collision call site of a solve (its forward pass and its transpose),
    # which made most of the kinematics' share of the compile of an arm with many joints.
    rot = jnp.zeros((num_bodies + 1, 3, 3), dtype).at[0].set(eye)
    pos = jnp.zeros((num_bodies + 1, 3), dtype)
    if num_bodies:
        def compose(frames, body):
            rot, pos = frames
            b, p, local_r, local_p = body
            parent_rot = rot[p]
            rot = jax.lax.dynamic_update_index_in_dim(rot, _matmul(parent_rot, local_r), b + 1, 0)
            pos = jax.lax.dynamic_update_index_in_dim(
                pos, pos[p] + _matvec(parent_rot, local_p), b + 1, 0)
            return (rot, pos), None

        order = (jnp.arange(num_bodies, dtype=jnp.int32),
                 jnp.asarray(params.parent, dtype=jnp.int32), local_rot, local_pos)
        (rot, pos), _ = jax.lax.scan(compose, (rot, pos), order)
    # The spheres in one matrix product: x_s = R_f g_s + p_f is linear in the frames'
    # entries, so (S, 3) = [R_f (row-major), p_f]_f (12 F) @ placement (12 F, 3 S). Under
    # ``jax.vmap`` the configurations become the rows of one GEMM whose output is contiguous
    # per configuration; the per-sphere gather and batched 3 x 3 product it replaces left the
    # centres sphere-major, and every pairwise cost that read them (S x S self pairs, S x
    # obstacles) re-read them with strides (benchmarks/README.md, "Self pairs in blocks,
    # sphere centres in one product").
    frames = jnp.concatenate([rot.reshape(-1, 9), pos], axis=1).reshape(-1)
    return (frames @ sphere_placement(params.geom_pos.astype(dtype), params.geom_body,
                                      num_bodies + 1)).reshape(-1, 3)


def sphere_placement(geom_pos: jax.Array, geom_body: tuple, num_frames: int) -> jax.Array:
    """The (12 F, 3 S) matrix that maps frames to sphere centres (see ``chain_fk``).

    Args:
      geom_pos: (S, 3) sphere centres in their frames.
      geom_body: static (S,) frame index of each sphere.
      num_frames: F, the frames (world first) whose rotation (9, row-major) and position
        (3) are stacked in that order.

    Returns:
      M with (frames @ M)[3 s + i] = Σ_j R_f[i, j] g_s[j] + p_f[i], f = geom_body[s].
    """
    frame = np.asarray(geom_body, dtype=np.int64)
    s = np.arange(len(frame))
    i, j = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")  # entry R[i, j]
    rows = np.concatenate([(frame[:, None, None] * 12 + 3 * i + j).reshape(-1),
                           (frame[:, None] * 12 + 9 + np.arange(3)).reshape(-1)])
    cols = np.concatenate([np.broadcast_to(3 * s[:, None, None] + i, (len(s), 3, 3)).reshape(-1),
                           (3 * s[:, None] + np.arange(3)).reshape(-1)])
    vals = jnp.concatenate([jnp.broadcast_to(geom_pos[:, None, :], (len(s), 3, 3)).reshape(-1),
                            jnp.ones(3 * len(s), geom_pos.dtype)])
    return jnp.zeros((12 * num_frames, 3 * len(s)), geom_pos.dtype).at[rows, cols].set(vals)


def chain_params(m: mujoco.MjModel, geom_ids, qpos_adr, host=None, dtype=None) -> ChainKinematics:
    """Extract ``ChainKinematics`` from a compiled MuJoCo model.

    A body is *moving* if one of its joints is a configuration joint; every other body's
    transform (its offset, and its non-configuration joints at ``qpos0``, where MuJoCo
    places them) is composed in float64 into the offsets of the moving bodies and spheres
    below it.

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
    adr_to_q = {int(a): i for i, a in enumerate(qpos_adr)}
    frame_of = np.zeros(m.nbody, int)  # frame (0 world, k + 1 moving body k) of each body
    rel_pos = np.zeros((m.nbody, 3))  # body frame relative to frame_of[b]
    rel_rot = np.tile(np.eye(3), (m.nbody, 1, 1))
    parent, body_joints, off_pos, off_rot = [], [], [], []
    for b in range(1, m.nbody):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.body_quat[b])
        rot = rot.reshape(3, 3)
        p = int(m.body_parentid[b])
        # The body's offset, expressed in its parent's frame.
        pos_f = rel_pos[p] + rel_rot[p] @ m.body_pos[b]
        rot_f = rel_rot[p] @ rot
        joints = []
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            jt = int(m.jnt_type[j])
            if jt not in JOINT_TYPES:
                raise ValueError(f"chain kinematics supports hinge/slide joints, joint {j} "
                                 f"has type {jt}")
            qi = adr_to_q.get(int(m.jnt_qposadr[j]), -1)
            if qi >= 0:
                joints.append((j, jt == int(mujoco.mjtJoint.mjJNT_HINGE), qi))
            elif joints:
                raise ValueError(f"body {m.body(b).name!r}: a joint outside the configuration "
                                 f"(joint {j}) follows a configuration joint")
            # A joint outside the configuration sits at qpos0 = its reference: identity.
        if joints:
            parent.append(int(frame_of[p]))
            body_joints.append(tuple(joints))
            off_pos.append(pos_f)
            off_rot.append(rot_f)
            frame_of[b] = len(parent)
        else:
            frame_of[b] = frame_of[p]
            rel_pos[b], rel_rot[b] = pos_f, rot_f
    gid = np.asarray(geom_ids, int)
    gbody = m.geom_bodyid[gid]
    geom_pos = np.stack([rel_pos[b] + rel_rot[b] @ m.geom_pos[g]
                         for g, b in zip(gid, gbody, strict=True)]) if len(gid) else \
        np.zeros((0, 3))
    ref = np.array([m.qpos0[m.jnt_qposadr[j]] for j in range(m.njnt)]).reshape(-1)
    return ChainKinematics(
        body_pos=jnp.asarray(np.reshape(off_pos, (-1, 3)), dtype),
        body_rot=jnp.asarray(np.reshape(off_rot, (-1, 3, 3)), dtype),
        jnt_axis=jnp.asarray(m.jnt_axis.reshape(-1, 3), dtype),
        jnt_anchor=jnp.asarray(m.jnt_pos.reshape(-1, 3), dtype),
        jnt_ref=jnp.asarray(ref, dtype),
        geom_pos=jnp.asarray(geom_pos, dtype),
        parent=tuple(parent),
        body_joints=tuple(body_joints),
        geom_body=tuple(int(frame_of[b]) for b in gbody),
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
