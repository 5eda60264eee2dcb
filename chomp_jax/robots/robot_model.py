"""The host-side description of a robot loaded through MuJoCo (no JAX, no kinematics).

``RobotModel`` holds what the MuJoCo-C checker and the MJX collision backend need (the
compiled ``mujoco.MjModel``, geom ids, link names, self pairs); ``robot_model_of`` finds it
in a traced ``Robot``. Both kinematics of ``chomp_jax.robots.mujoco_robot.load_robot``
(``chomp_jax.robots.chain`` and MJX) carry it as the static ``host`` field of their
parameters, so this module sits below both and imports neither.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np

from chomp_jax.robots.base import Robot

__all__ = ["RobotModel", "robot_model_of", "robot_spec", "sample_configurations",
           "self_pair_caps", "self_pair_ranges"]


def robot_spec(urdf_path: str | Path) -> mujoco.MjSpec:
    """Parse a URDF into a ``mujoco.MjSpec`` with static-body fusing turned off.

    Args:
      urdf_path: path to the URDF file.

    Returns:
      A fresh spec (compile it, or add world geoms to it first).

    """
    spec = mujoco.MjSpec.from_file(str(urdf_path))
    spec.compiler.fusestatic = False
    spec.compiler.discardvisual = True
    return spec


@dataclasses.dataclass(frozen=True, eq=False)
class RobotModel:
    """Host-side description of a robot loaded through MuJoCo.

    Hashable and comparable by the content of its files, so it may sit in a static pytree
    field (two loads of the same files share compiled functions).

    Attributes:
      name: robot name (URDF ``<robot name>``).
      urdf_path: the URDF file.
      srdf_path: the SRDF file, or None.
      mj_model: the compiled ``mujoco.MjModel`` (fusestatic off).
      joint_names: (dof,) joint names in configuration order.
      qpos_adr: (dof,) address of each joint in ``qpos``.
      lower: (dof,) lower limits (``-inf`` if unlimited).
      upper: (dof,) upper limits (``+inf`` if unlimited).
      sphere_geom_ids: (S,) MuJoCo geom id of each collision sphere.
      sphere_radius: (S,) sphere radii.
      sphere_link: (S,) link (body) name of each sphere.
      link_groups: rigid groups of link names (links joined by fixed joints).
      self_link_pairs: checked link pairs, each ``(link_a, link_b)``.
      self_pairs: (P, 2) checked sphere pairs (indices into the S spheres).
      key: content hash of the URDF and SRDF text.

    """

    name: str
    urdf_path: Path
    srdf_path: Path | None
    mj_model: mujoco.MjModel
    joint_names: tuple[str, ...]
    qpos_adr: tuple[int, ...]
    lower: np.ndarray
    upper: np.ndarray
    sphere_geom_ids: tuple[int, ...]
    sphere_radius: np.ndarray
    sphere_link: tuple[str, ...]
    link_groups: tuple[tuple[str, ...], ...]
    self_link_pairs: tuple[tuple[str, str], ...]
    self_pairs: np.ndarray
    key: str

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RobotModel) and other.key == self.key

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    def spec(self) -> mujoco.MjSpec:
        """Parse a fresh ``MjSpec`` of the robot (the one ``mj_model`` came from)."""
        return robot_spec(self.urdf_path)

    def qpos(self, q: np.ndarray) -> np.ndarray:
        """Full MuJoCo ``qpos`` for a configuration.

        Args:
          q: (dof,) configuration.

        Returns:
          (nq,) qpos: ``qpos0`` with the robot joints set.

        """
        qpos = np.array(self.mj_model.qpos0, dtype=np.float64)
        qpos[list(self.qpos_adr)] = q
        return qpos


def robot_model_of(robot: Robot) -> RobotModel:
    """Return the host-side ``RobotModel`` of a robot made by ``load_robot``.

    Args:
      robot: a robot whose ``params`` carry a ``RobotModel`` as ``host`` (MJX or chain
        kinematics from ``load_robot``).

    Returns:
      The ``RobotModel``.

    Raises:
      TypeError: if ``robot`` was not loaded through MuJoCo.

    """
    host = getattr(robot.params, "host", None)
    if not isinstance(host, RobotModel):
        raise TypeError(f"robot {robot.name!r} was not loaded by load_robot (no MuJoCo model)")
    return host


SELF_SAMPLES = 1000
"""Configurations sampled (uniformly within the joint limits, ±π for unlimited joints, a
fixed seed) to measure how far each self pair can get (``self_pair_ranges``)."""


def sample_configurations(model: RobotModel, num: int, seed: int = 0) -> np.ndarray:
    """(num, dof) configurations uniform within the limits (±π where a joint is unlimited)."""
    lo = np.where(np.isfinite(model.lower), model.lower, -np.pi)
    hi = np.where(np.isfinite(model.upper), model.upper, np.pi)
    return lo + np.random.default_rng(seed).random((num, model.dof)) * (hi - lo)


def self_pair_ranges(model: RobotModel, num_samples: int = SELF_SAMPLES,
                     seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest distance of every checked self pair over sampled configurations.

    MuJoCo C (``mj_kinematics``) places the spheres of ``num_samples`` configurations from
    ``sample_configurations``, as MoveIt's setup assistant samples to find link pairs that
    are always or never in contact.

    Args:
      model: the robot.
      num_samples: configurations sampled.
      seed: sampling seed.

    Returns:
      dmin, dmax: (P,) surface distances of ``model.self_pairs`` (negative: penetrating).
    """
    pairs = model.self_pairs
    if pairs.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    data = mujoco.MjData(model.mj_model)
    ids = list(model.sphere_geom_ids)
    rad = model.sphere_radius
    i, j = pairs[:, 0], pairs[:, 1]
    dmin = np.full(pairs.shape[0], np.inf)
    dmax = np.full(pairs.shape[0], -np.inf)
    for q in sample_configurations(model, num_samples, seed):
        data.qpos[:] = model.qpos(q)
        mujoco.mj_kinematics(model.mj_model, data)
        x = data.geom_xpos[ids]
        d = np.linalg.norm(x[i] - x[j], axis=1) - rad[i] - rad[j]
        np.minimum(dmin, d, out=dmin)
        np.maximum(dmax, d, out=dmax)
    return dmin, dmax


def self_pair_caps(dmax: np.ndarray) -> np.ndarray:
    """(P,) clearance caps of the self-collision cost: half the largest sampled distance.

    A pair that can get D apart is asked to keep at most D/2 (a pair that never separates,
    D ≤ 0, keeps only the penetration penalty): the cost stops fighting what no motion can
    change, and still repels every real contact; the fine check keeps every pair.
    """
    return np.maximum(0.5 * np.asarray(dmax, dtype=np.float64), 0.0)
