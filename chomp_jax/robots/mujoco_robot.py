"""Robots loaded from a sphere-covered URDF (+ SRDF) through MuJoCo.

``load_robot(folder)`` returns a ``Robot`` (the traced pytree every cost and optimizer sees;
kinematics by ``chomp_jax.robots.chain`` or by MJX) and a ``RobotModel`` (host-side, from
``chomp_jax.robots.robot_model``: the ``mujoco.MjModel``, geom ids, link names) that the
MJX collision backend and the MuJoCo-C checker need. Imports go one way: this module uses
``chain`` and ``robot_model``, neither of which imports it.

Everything robot-specific comes from the files:

* joints: every non-fixed joint of the URDF, in MuJoCo's body order; limits from the URDF
  (unlimited joints, e.g. ``continuous``, get ``-inf``/``+inf``);
* collision spheres: every collision geom of every link (all must be spheres);
* self-collision pairs: links joined by fixed joints form one rigid group; pairs inside a
  group, pairs of links in two groups joined by one joint, and the SRDF's
  ``disable_collisions`` pairs are never checked; every other pair of links is checked,
  with all of their sphere pairs.

MuJoCo's URDF import fuses links on fixed joints into their parent by default
(``compiler.fusestatic``); the Panda's base link then lands in the world body and its
self pairs disappear. The loader therefore turns ``fusestatic`` off on the spec.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from chomp_jax._pytree import pytree_dataclass, static_field
from chomp_jax.robots.base import Robot, block_order
from chomp_jax.robots.chain import JOINT_TYPES, with_chain_kinematics
from chomp_jax.robots.pairs import classify_link_pairs, rigid_groups, srdf_disabled
from chomp_jax.robots.robot_model import (
    RobotModel,
    robot_model_of,
    robot_spec,
    self_pair_caps,
    self_pair_ranges,
)

__all__ = [
    "MjxKinematics",
    "RobotModel",
    "load_robot",
    "mjx_kinematics",
    "mjx_sphere_fk",
    "robot_model_of",
    "robot_spec",
]


@pytree_dataclass
class MjxKinematics:
    """The ``params`` of a MuJoCo-loaded ``Robot``.

    Attributes:
      model: the robot's ``mjx.Model`` (traced leaves).
      qpos_adr: static (dof,) qpos address of each joint.
      geom_ids: static (S,) geom id of each collision sphere.
      host: static ``RobotModel`` (hashable by content).

    """

    model: mjx.Model
    qpos_adr: tuple[int, ...] = static_field()
    geom_ids: tuple[int, ...] = static_field()
    host: RobotModel = static_field()


def mjx_sphere_fk(params: MjxKinematics, q: jax.Array) -> jax.Array:
    """Sphere centres by MJX forward kinematics.

    Args:
      params: ``MjxKinematics``.
      q: (dof,) configuration.

    Returns:
      (S, 3) world positions of the collision spheres (``geom_xpos`` of the sphere geoms).

    """
    return mjx_kinematics(params.model, params.qpos_adr, q).geom_xpos[np.asarray(params.geom_ids)]


def mjx_kinematics(model: mjx.Model, qpos_adr: tuple[int, ...], q: jax.Array) -> mjx.Data:
    """Run ``mjx.kinematics`` for one configuration.

    Args:
      model: an ``mjx.Model`` (the robot's, or one with world geoms added).
      qpos_adr: static (dof,) qpos addresses of the configuration's joints.
      q: (dof,) configuration.

    Returns:
      The ``mjx.Data`` after kinematics (body and geom poses filled in).

    """
    qpos = jnp.asarray(model.qpos0).astype(q.dtype).at[np.asarray(qpos_adr)].set(q)
    d = mjx.make_data(model).replace(qpos=qpos)
    return mjx.kinematics(model, d)


def _find_one(folder: Path, patterns: tuple[str, ...], what: str) -> Path | None:
    for pattern in patterns:
        found = sorted(folder.glob(pattern))
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            raise ValueError(f"several {what} files match {pattern!r} in {folder}: {found}")
    return None


def load_robot(
    folder: str | Path,
    urdf: str | Path | None = None,
    srdf: str | Path | None = None,
    kinematics: str = "chain",
) -> tuple[Robot, RobotModel]:
    """Load a sphere-covered robot from a folder with a URDF and an SRDF.

    Args:
      folder: folder holding ``*_spherized.urdf`` (or a single ``*.urdf``) and optionally
        one ``*.srdf``.
      urdf: explicit URDF path (overrides the search).
      srdf: explicit SRDF path (overrides the search).
      kinematics: ``"chain"`` (default: pure-JAX composition of the MuJoCo model's body
        transforms, ``chomp_jax.robots.chain``; same values, a much shorter compile) or
        ``"mjx"`` (``mjx.kinematics``). Loading changes no process-wide setting: jitted
        code that runs MJX kinematics on the CPU wants the legacy XLA fusion emitters, which
        ``chomp_jax._xla.cpu_jit(fn, mjx=True)`` passes per compilation (``jit_solve`` and
        the command line do this); ``chomp_jax._xla.install_mjx()``, called before JAX
        starts, is the explicit process-wide opt-in.

    Returns:
      ``(robot, robot_model)``: the traced ``Robot`` (``fk`` per ``kinematics``) and the
      host-side ``RobotModel``.

    Raises:
      FileNotFoundError: no URDF in the folder.
      ValueError: ambiguous files, a collision geom that is not a sphere, or a joint that
        is neither a hinge nor a slide.

    """
    folder = Path(folder)
    urdf_path = Path(urdf) if urdf else _find_one(folder, ("*_spherized.urdf", "*.urdf"), "URDF")
    if urdf_path is None:
        raise FileNotFoundError(f"no *_spherized.urdf or *.urdf in {folder}")
    srdf_path = Path(srdf) if srdf else _find_one(folder, ("*.srdf",), "SRDF")

    if kinematics not in ("chain", "mjx"):
        raise ValueError(f"kinematics must be 'chain' or 'mjx', got {kinematics!r}")
    spec = robot_spec(urdf_path)
    m = spec.compile()
    name = spec.modelname or urdf_path.stem

    # joints
    joint_names, qpos_adr, lower, upper = [], [], [], []
    for j in range(m.njnt):
        if int(m.jnt_type[j]) not in JOINT_TYPES:
            raise ValueError(f"joint {m.joint(j).name!r}: only hinge/slide joints are supported")
        joint_names.append(m.joint(j).name)
        qpos_adr.append(int(m.jnt_qposadr[j]))
        if m.jnt_limited[j]:
            lo, hi = m.jnt_range[j]
        else:
            lo, hi = -np.inf, np.inf
        lower.append(lo)
        upper.append(hi)

    # collision spheres
    geom_ids, radii, sphere_link = [], [], []
    for g in range(m.ngeom):
        if not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        body = m.body(int(m.geom_bodyid[g])).name
        if int(m.geom_type[g]) != int(mujoco.mjtGeom.mjGEOM_SPHERE):
            raise ValueError(
                f"collision geom {g} of link {body!r} is not a sphere; use a spherized URDF"
            )
        geom_ids.append(g)
        radii.append(float(m.geom_size[g, 0]))
        sphere_link.append(body)

    # self-collision pairs
    group, _ = rigid_groups(m)
    links = list(dict.fromkeys(sphere_link))  # links with spheres, in body order
    link_pairs = [(a, b) for a, b, reason in
                  classify_link_pairs(m, links, srdf_disabled(srdf_path)) if reason is None]
    spheres_of = {lk: [i for i, s in enumerate(sphere_link) if s == lk] for lk in links}
    pairs = [
        (i, j) for a, b in link_pairs for i in spheres_of[a] for j in spheres_of[b]
    ]
    # In the order of few index rectangles, so the self-collision cost runs block by block.
    self_pairs, self_blocks = block_order(np.array(pairs, dtype=np.int32).reshape(-1, 2),
                                          len(radii))
    groups = {}
    for b in range(1, m.nbody):
        groups.setdefault(int(group[b]), []).append(m.body(b).name)

    text = urdf_path.read_bytes() + b"\0" + (srdf_path.read_bytes() if srdf_path else b"")
    host = RobotModel(
        name=name,
        urdf_path=urdf_path,
        srdf_path=srdf_path,
        mj_model=m,
        joint_names=tuple(joint_names),
        qpos_adr=tuple(qpos_adr),
        lower=np.array(lower, dtype=np.float64),
        upper=np.array(upper, dtype=np.float64),
        sphere_geom_ids=tuple(geom_ids),
        sphere_radius=np.array(radii, dtype=np.float64),
        sphere_link=tuple(sphere_link),
        link_groups=tuple(tuple(v) for v in groups.values()),
        self_link_pairs=tuple(link_pairs),
        self_pairs=self_pairs,
        key=hashlib.sha256(text).hexdigest(),
    )
    params = MjxKinematics(
        model=mjx.put_model(m, impl="jax"),
        qpos_adr=host.qpos_adr,
        geom_ids=host.sphere_geom_ids,
        host=host,
    )
    robot = Robot(
        lower=jnp.asarray(host.lower),
        upper=jnp.asarray(host.upper),
        radii=jnp.asarray(host.sphere_radius),
        self_pairs=jnp.asarray(self_pairs),
        params=params,
        fk=mjx_sphere_fk,
        joint_names=host.joint_names,
        name=name,
        sphere_link=host.sphere_link,
        self_blocks=self_blocks,
        self_cap=jnp.asarray(self_pair_caps(self_pair_ranges(host)[1])),
    )
    if kinematics == "chain":
        robot = with_chain_kinematics(robot)
    return robot, host

