"""Link frames of every robot kind as pure, jittable, differentiable functions of q.

Robots from ``load_robot`` (URDF/MJCF through MuJoCo), the built-in point robots
(``point_robot``: one link ``"point"`` at (x, y, 0) or (x, y, z), world-aligned) and planar
arms (``planar_arm``: links ``"link1"`` … ``"linkN"``, each frame at its joint with its x
axis along the link and z the world z axis, and ``"tip"``, the end of the last link with
that link's orientation) answer the same ``link_pose`` / ``link_poses`` / ``link_names``.

For MuJoCo robots: ``chomp_jax.robots.chain`` places the collision spheres and folds every
body without a configuration joint away; a pose goal, a tool point or a user cost needs the
frame of a named link instead. This module reads the same compiled ``MjModel`` (from
``robot_model_of(robot).mj_model``) once per robot into host-side constants
(``LinkTree``) and composes, at trace time, only the bodies on the path from the world to
the requested link, exactly as MuJoCo's ``mj_kinematics`` does:

* body frame: ``x = x_parent + R_parent p_b``, ``R = R_parent R_b``;
* hinge joint (angle ``q_i − qpos0``, axis ``a`` and anchor ``c`` in the body frame):
  ``R ← R · Rot(a, angle)``, the anchor stays put;
* slide joint: ``x ← x + R a (q_i − qpos0)``;
* joints outside the configuration sit at ``qpos0``, i.e. the identity.

Everything is ``jnp`` on ``q`` (the model enters as constants), so ``link_pose`` is
``jax.jit``-, ``jax.vmap``- and ``jax.jacfwd``/``jax.grad``-able. Values agree with MuJoCo C
``xpos``/``xmat`` (``tests/test_frames.py``).

Quaternions here are MuJoCo's (w, x, y, z), scalar first, unit norm, for a rotation that
maps link-frame vectors to world-frame vectors.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from chomp_jax.numerics import safe_norm
from chomp_jax.robots.base import Robot
from chomp_jax.robots.chain import JOINT_TYPES, LEVI_CIVITA
from chomp_jax.robots.planar import PlanarArmParams
from chomp_jax.robots.point import POINT_LINK, is_point_robot
from chomp_jax.robots.robot_model import RobotModel, robot_model_of

__all__ = [
    "LinkTree",
    "link_names",
    "link_pose",
    "link_poses",
    "link_tree",
    "mat_to_quat",
    "quat_to_mat",
    "rotation_angle",
]


@dataclasses.dataclass(frozen=True, eq=False)
class LinkTree:
    """Host-side constants of a robot's kinematic tree, every body of the MuJoCo model.

    Attributes:
      names: (B,) body names, MuJoCo body order (``names[0]`` is ``"world"``).
      parent: (B,) parent body index of each body (``parent[0] == 0``).
      body_pos: (B, 3) body offset in the parent frame.
      body_rot: (B, 3, 3) rotation of that offset.
      joints: per body, a tuple of ``(is_hinge, index in q, axis (3,), anchor (3,), qpos0)``
        for each configuration joint of the body, in MuJoCo order.
    """

    names: tuple[str, ...]
    parent: tuple[int, ...]
    body_pos: np.ndarray
    body_rot: np.ndarray
    joints: tuple[tuple[tuple[bool, int, np.ndarray, np.ndarray, float], ...], ...]

    def index(self, link: str) -> int:
        """Body index of a link name.

        Args:
          link: body (link) name.

        Raises:
          KeyError: no body of that name; the message lists the names.
        """
        try:
            return self.names.index(link)
        except ValueError:
            raise KeyError(f"no link {link!r}; links: {list(self.names[1:])}") from None

    def path(self, body: int) -> tuple[int, ...]:
        """Bodies from the first below the world down to ``body`` (empty for the world)."""
        out = []
        while body != 0:
            out.append(body)
            body = self.parent[body]
        return tuple(reversed(out))


@functools.lru_cache(maxsize=32)
def _tree_of(host: RobotModel) -> LinkTree:
    m = host.mj_model
    adr_to_q = {int(a): i for i, a in enumerate(host.qpos_adr)}
    rots = np.zeros((m.nbody, 9))
    for b in range(m.nbody):
        mujoco.mju_quat2Mat(rots[b], m.body_quat[b])
    joints = []
    for b in range(m.nbody):
        js = []
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            jt = int(m.jnt_type[j])
            if jt not in JOINT_TYPES:
                raise ValueError(f"link frames support hinge/slide joints, joint {j} has "
                                 f"type {jt}")
            adr = int(m.jnt_qposadr[j])
            qi = adr_to_q.get(adr, -1)
            if qi >= 0:  # joints outside the configuration stay at qpos0: the identity
                js.append((jt == int(mujoco.mjtJoint.mjJNT_HINGE), qi,
                           np.array(m.jnt_axis[j], np.float64), np.array(m.jnt_pos[j], np.float64),
                           float(m.qpos0[adr])))
        joints.append(tuple(js))
    return LinkTree(
        names=tuple(m.body(b).name for b in range(m.nbody)),
        parent=tuple(int(p) for p in m.body_parentid),
        body_pos=np.array(m.body_pos, np.float64),
        body_rot=rots.reshape(-1, 3, 3),
        joints=tuple(joints),
    )


def link_tree(robot: Robot | RobotModel) -> LinkTree:
    """The ``LinkTree`` of a robot from ``load_robot`` (cached per robot files).

    Args:
      robot: a ``Robot`` from ``chomp_jax.robots.mujoco_robot.load_robot`` or its
        ``RobotModel``.

    Raises:
      TypeError: the robot was not loaded through MuJoCo.
    """
    host = robot if isinstance(robot, RobotModel) else robot_model_of(robot)
    return _tree_of(host)


def _builtin_kind(robot: Robot | RobotModel) -> str | None:
    """``"point"`` or ``"planar"`` for the built-in robots, None for MuJoCo robots."""
    if isinstance(robot, RobotModel):
        return None
    if is_point_robot(robot):
        return "point"
    if isinstance(robot.params, PlanarArmParams):
        return "planar"
    return None


def link_names(robot: Robot | RobotModel) -> tuple[str, ...]:
    """Names of every link of the robot, world excluded, in body order.

    MuJoCo robots: their bodies; a point robot: ``("point",)``; a planar arm of n links:
    ``("link1", …, "linkn", "tip")``.
    """
    kind = _builtin_kind(robot)
    if kind == "point":
        return (POINT_LINK,)
    if kind == "planar":
        return tuple(f"link{i + 1}" for i in range(robot.dof)) + ("tip",)
    return link_tree(robot).names[1:]


def _link_index(robot: Robot, link: str) -> int:
    """Index of a built-in robot's link in ``link_names``; KeyError listing the names."""
    names = link_names(robot)
    if link not in names:
        raise KeyError(f"no link {link!r}; links: {list(names)}")
    return names.index(link)


def _builtin_poses(robot: Robot, kind: str, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Poses (..., L, 3), (..., L, 3, 3) of every link of a point robot or planar arm."""
    dtype = q.dtype
    if kind == "point":
        pad = jnp.zeros(q.shape[:-1] + (3 - q.shape[-1],), dtype)
        pos = jnp.concatenate([q, pad], axis=-1)[..., None, :]
        rot = jnp.broadcast_to(jnp.eye(3, dtype=dtype), q.shape[:-1] + (1, 3, 3))
        return pos, rot
    params = robot.params
    angles = jnp.cumsum(q, axis=-1)  # (..., n) absolute link angles
    c, s = jnp.cos(angles), jnp.sin(angles)
    steps = params.lengths.astype(dtype) * jnp.stack([c, s], axis=-1).swapaxes(-1, -2)
    tips = params.base.astype(dtype)[..., None] + jnp.cumsum(steps, axis=-1)  # (..., 2, n)
    roots = jnp.concatenate(
        [jnp.broadcast_to(params.base.astype(dtype), q.shape[:-1] + (2,))[..., None],
         tips[..., :-1]], axis=-1)
    xy = jnp.concatenate([roots, tips[..., -1:]], axis=-1).swapaxes(-1, -2)  # (..., n+1, 2)
    pos = jnp.concatenate([xy, jnp.zeros(xy.shape[:-1] + (1,), dtype)], axis=-1)
    ang = jnp.concatenate([angles, angles[..., -1:]], axis=-1)  # the tip: the last link's
    ca, sa = jnp.cos(ang), jnp.sin(ang)
    zero, one = jnp.zeros_like(ca), jnp.ones_like(ca)
    rot = jnp.stack([jnp.stack([ca, -sa, zero], -1), jnp.stack([sa, ca, zero], -1),
                     jnp.stack([zero, zero, one], -1)], axis=-2)
    return pos, rot


def _axis_angle(axis: np.ndarray, angle: jax.Array) -> jax.Array:
    """(3, 3) rotation about a constant unit axis by a traced angle (Rodrigues).

    Assembled from constant matrices in a few operations (as ``chain.axis_angle_terms``).
    """
    a = np.asarray(axis, float)
    skew, outer = -np.einsum("ijk,k->ij", LEVI_CIVITA, a), np.outer(a, a)
    c, s = jnp.cos(angle), jnp.sin(angle)
    return c * np.eye(3) + s * skew + (1.0 - c) * outer


def _compose(tree: LinkTree, bodies: tuple[int, ...], q: jax.Array):
    """World poses of ``bodies`` (a set closed under parents, in body order); one q."""
    dtype = q.dtype
    pos = {0: jnp.zeros(3, dtype)}
    rot = {0: jnp.eye(3, dtype=dtype)}
    for b in bodies:
        p = tree.parent[b]
        x = pos[p] + rot[p] @ jnp.asarray(tree.body_pos[b], dtype)
        r = rot[p] @ jnp.asarray(tree.body_rot[b], dtype)
        for is_hinge, qi, axis, anchor, ref in tree.joints[b]:
            value = q[qi] - ref
            if is_hinge:
                c = x + r @ jnp.asarray(anchor, dtype)
                r = r @ _axis_angle(axis, value).astype(dtype)
                x = c - r @ jnp.asarray(anchor, dtype)
            else:
                x = x + (r @ jnp.asarray(axis, dtype)) * value
        pos[b], rot[b] = x, r
    return pos, rot


def _batched(fn, q: jax.Array, core: int = 1):
    """Apply a one-configuration function over the leading axes of ``q``."""
    lead = q.shape[:-core]
    flat = q.reshape((-1,) + q.shape[len(lead):])
    out = jax.vmap(fn)(flat)
    return jax.tree_util.tree_map(lambda a: a.reshape(lead + a.shape[1:]), out)


def link_pose(robot: Robot | RobotModel, link: str, q: jax.Array,
              offset: jax.Array | None = None) -> tuple[jax.Array, jax.Array]:
    """World pose of one link (or of a point fixed on it) as a function of q.

    For MuJoCo robots only the bodies from the world down to ``link`` are composed. Pure in
    ``q`` (and ``offset``, and a built-in robot's traced parameters): jit it with ``link``
    static; vmap, jacfwd and grad go through.

    Args:
      robot: a ``Robot`` from ``load_robot`` (or its ``RobotModel``), a ``point_robot`` or
        a ``planar_arm`` (see the module docstring for their links).
      link: static link name (``link_names``), e.g. ``"panda_hand"``, ``"tip"``.
      q: (..., dof) configurations.
      offset: optional (3,) or (..., 3) point in the link frame (a tool point); the
        returned position is ``x + R @ offset``. Default: the link origin.

    Returns:
      position: (..., 3) world position of the link origin (or the offset point).
      rotation: (..., 3, 3) world rotation of the link frame (columns: the link axes).

    Raises:
      KeyError: unknown link.
      TypeError: the robot is none of the kinds above.
    """
    kind = _builtin_kind(robot)
    if kind is not None:
        i = _link_index(robot, link)
        q = jnp.asarray(q)
        if not jnp.issubdtype(q.dtype, jnp.floating):
            q = q.astype(jnp.result_type(float))
        pos, rot = _builtin_poses(robot, kind, q)
        x, r = pos[..., i, :], rot[..., i, :, :]
        if offset is not None:
            x = x + jnp.einsum("...ij,...j->...i", r, jnp.asarray(offset, x.dtype))
        return x, r
    tree = link_tree(robot)
    body = tree.index(link)
    bodies = tree.path(body)
    q = jnp.asarray(q)
    if not jnp.issubdtype(q.dtype, jnp.floating):
        q = q.astype(jnp.result_type(float))

    def one(qq):
        pos, rot = _compose(tree, bodies, qq)
        return pos[body], rot[body]

    x, r = _batched(one, q) if q.ndim > 1 else one(q)
    if offset is not None:
        x = x + jnp.einsum("...ij,...j->...i", r, jnp.asarray(offset, x.dtype))
    return x, r


def link_poses(robot: Robot | RobotModel, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    """World poses of every body of the model (the world included, index 0).

    Args:
      robot: a ``Robot`` from ``load_robot`` (or its ``RobotModel``), a ``point_robot`` or
        a ``planar_arm``.
      q: (..., dof) configurations.

    Returns:
      positions: (..., B, 3) body origins, rows in ``LinkTree.names`` order (MuJoCo's
        ``xpos``); for the built-in robots the world, then ``link_names(robot)``.
      rotations: (..., B, 3, 3) body rotations (MuJoCo's ``xmat`` reshaped).
    """
    kind = _builtin_kind(robot)
    if kind is not None:
        q = jnp.asarray(q)
        if not jnp.issubdtype(q.dtype, jnp.floating):
            q = q.astype(jnp.result_type(float))
        pos, rot = _builtin_poses(robot, kind, q)
        lead = q.shape[:-1]
        world_x = jnp.zeros(lead + (1, 3), pos.dtype)
        world_r = jnp.broadcast_to(jnp.eye(3, dtype=pos.dtype), lead + (1, 3, 3))
        return (jnp.concatenate([world_x, pos], axis=-2),
                jnp.concatenate([world_r, rot], axis=-3))
    tree = link_tree(robot)
    bodies = tuple(range(1, len(tree.names)))
    q = jnp.asarray(q)
    if not jnp.issubdtype(q.dtype, jnp.floating):
        q = q.astype(jnp.result_type(float))

    def one(qq):
        pos, rot = _compose(tree, bodies, qq)
        return (jnp.stack([pos[b] for b in range(len(tree.names))]),
                jnp.stack([rot[b] for b in range(len(tree.names))]))

    return _batched(one, q) if q.ndim > 1 else one(q)


def quat_to_mat(quat: jax.Array) -> jax.Array:
    """Rotation matrices of quaternions (w, x, y, z); the quaternion is normalized first.

    Args:
      quat: (..., 4) quaternions, scalar first.

    Returns:
      (..., 3, 3) rotation matrices.
    """
    quat = jnp.asarray(quat)
    quat = quat / jnp.linalg.norm(quat, axis=-1, keepdims=True)
    w, x, y, z = (quat[..., i] for i in range(4))
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def mat_to_quat(rot: jax.Array) -> jax.Array:
    """Unit quaternions (w, x, y, z), w ≥ 0, of rotation matrices (Shepperd's method).

    Args:
      rot: (..., 3, 3) rotation matrices.

    Returns:
      (..., 4) quaternions, scalar first.
    """
    rot = jnp.asarray(rot)
    m = [[rot[..., i, j] for j in range(3)] for i in range(3)]
    tr = m[0][0] + m[1][1] + m[2][2]
    # Four candidate forms, each accurate where its largest component is large.
    cands = jnp.stack([
        jnp.stack([1 + tr, m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]], -1),
        jnp.stack([m[2][1] - m[1][2], 1 + m[0][0] - m[1][1] - m[2][2], m[0][1] + m[1][0],
                   m[0][2] + m[2][0]], -1),
        jnp.stack([m[0][2] - m[2][0], m[0][1] + m[1][0], 1 - m[0][0] + m[1][1] - m[2][2],
                   m[1][2] + m[2][1]], -1),
        jnp.stack([m[1][0] - m[0][1], m[0][2] + m[2][0], m[1][2] + m[2][1],
                   1 - m[0][0] - m[1][1] + m[2][2]], -1),
    ], axis=-2)  # (..., 4, 4)
    diag = jnp.stack([tr, m[0][0], m[1][1], m[2][2]], -1)
    k = jnp.argmax(diag, axis=-1)
    quat = jnp.take_along_axis(cands, k[..., None, None], axis=-2)[..., 0, :]
    quat = quat / jnp.linalg.norm(quat, axis=-1, keepdims=True)
    return jnp.where(quat[..., :1] < 0, -quat, quat)


def rotation_angle(rot_a: jax.Array, rot_b: jax.Array) -> jax.Array:
    """Angle (rad, in [0, π]) of the rotation between two frames, ``∠(R_aᵀ R_b)``.

    Computed from the chord ``‖R_a − R_b‖_F = 2√2 sin(θ/2)``, accurate for small angles
    (where ``arccos`` of the trace is not).

    Args:
      rot_a: (..., 3, 3) rotations.
      rot_b: (..., 3, 3) rotations.

    Returns:
      (...,) angles.
    """
    diff = jnp.asarray(rot_a) - jnp.asarray(rot_b)
    chord = safe_norm(diff.reshape(diff.shape[:-2] + (9,)), axis=-1)
    return 2.0 * jnp.arcsin(jnp.clip(chord / (2.0 * np.sqrt(2.0)), 0.0, 1.0))
