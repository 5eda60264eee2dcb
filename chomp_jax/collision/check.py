"""Independent collision checker: NumPy + MuJoCo C, no JAX in the loop.

``check_trajectory_mujoco`` adds the world's real (unmasked) obstacles as geoms to the
robot's ``MjSpec``, runs ``mj_kinematics`` per configuration and measures

* robot-world distances with ``mj_geomDistance`` for every robot sphere and obstacle
  whose bounding spheres come closer than ``distmax`` (others are at least ``distmax``
  apart and reported as ``distmax``);
* self distances of the robot's checked sphere pairs (``RobotModel.self_pairs``) in NumPy
  from MuJoCo's sphere positions and radii;
* joint limits.

It is meant to confirm results (e.g. a solved trajectory resampled finely), not to be fast.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from chomp_jax.collision.mujoco_geoms import MJ_GEOM_TYPES
from chomp_jax.geometry.build import KINDS
from chomp_jax.geometry.world import World
from chomp_jax.robots.base import Robot, limits_with_endpoints
from chomp_jax.robots.robot_model import RobotModel, robot_model_of


def _rot_to_quat(rot: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=np.float64).reshape(9))
    return quat  # (w, x, y, z), MuJoCo order


def _plane_quat(normal: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    n = np.asarray(normal, dtype=np.float64)
    mujoco.mju_quatZ2Vec(quat, n / np.linalg.norm(n))
    return quat


def densify_path(traj: Any, resolution: float, curve: str = "linear") -> np.ndarray:
    """Sample a path's curve so no joint moves more than ``resolution`` per step.

    Host-side NumPy/SciPy, for the independent checker, and independent of the JAX code:
    ``curve="linear"`` splits every straight segment uniformly; ``curve="spline"`` samples
    SciPy's natural cubic spline (``scipy.interpolate.CubicSpline``, ``bc_type="natural"``)
    through the waypoints on uniform knots s_k = k / (T − 1), the curve
    ``chomp_jax.solve``'s fine check validates and ``time_parameterize`` times; each
    segment is split uniformly in s, doubling the count until every measured step is at
    most ``resolution``.

    Args:
      traj: (T, dof) waypoints.
      resolution: largest per-joint step.
      curve: ``"linear"`` (default) or ``"spline"``.

    Returns:
      (M, dof) float64 configurations, the waypoints included, in order.
    """
    traj = np.asarray(traj, dtype=np.float64)
    if curve not in ("linear", "spline"):
        raise ValueError(f"curve: expected 'linear' or 'spline', got {curve!r}")
    out = [traj[:1]]
    if curve == "spline":
        from scipy.interpolate import CubicSpline

        knots = np.linspace(0.0, 1.0, len(traj))
        spline = CubicSpline(knots, traj, bc_type="natural")
        for k0, k1, b in zip(knots[:-1], knots[1:], traj[1:], strict=True):
            k = max(1, int(np.ceil(np.max(np.abs(b - out[-1][-1])) / resolution)))
            while True:
                pts = spline(k0 + (k1 - k0) * np.arange(1, k + 1) / k)
                pts[-1] = b  # the waypoint itself
                steps = np.abs(np.diff(np.concatenate([out[-1][-1:], pts]), axis=0))
                if np.max(steps) <= resolution:
                    break
                k *= 2
            out.append(pts)
        return np.concatenate(out)
    for a, b in zip(traj[:-1], traj[1:], strict=True):
        k = max(1, int(np.ceil(np.max(np.abs(b - a)) / resolution)))
        s = (np.arange(1, k + 1) / k)[:, None]
        out.append(a + s * (b - a))
    return np.concatenate(out)


def world_geoms(world: World) -> list[dict[str, Any]]:
    """The real (unmasked) obstacles of a world as MuJoCo geom descriptions.

    Args:
      world: one unbatched world (padding is skipped).

    Returns:
      List of dicts with ``name`` (``"<kind>_<index>"``, index into the padded group),
      ``type``, ``size``, ``pos`` and ``quat`` (w, x, y, z).
    """
    out = []
    for kind in KINDS:
        group = getattr(world, kind)
        mask = np.asarray(group.mask, dtype=bool)
        for i in np.flatnonzero(mask):
            g = {"name": f"{kind}_{i}", "type": MJ_GEOM_TYPES[kind]}
            if kind == "spheres":
                g.update(size=[float(group.radius[i]), 0, 0], pos=group.center[i],
                         quat=[1, 0, 0, 0])
            elif kind == "boxes":
                g.update(size=group.half[i], pos=group.center[i], quat=_rot_to_quat(group.rot[i]))
            elif kind == "cylinders":
                g.update(size=[float(group.radius[i]), float(group.half_height[i]), 0],
                         pos=group.center[i], quat=_rot_to_quat(group.rot[i]))
            elif kind == "capsules":
                g.update(size=[float(group.radius[i]), float(group.half_length[i]), 0],
                         pos=group.center[i], quat=_rot_to_quat(group.rot[i]))
            else:
                g.update(size=[0, 0, 1], pos=group.point[i], quat=_plane_quat(group.normal[i]))
            g["size"] = np.asarray(g["size"], dtype=np.float64)
            g["pos"] = np.asarray(g["pos"], dtype=np.float64)
            out.append(g)
    return out


def build_check_model(
    robot_model: RobotModel, world: World
) -> tuple[mujoco.MjModel, np.ndarray, list[str]]:
    """Compile the robot with the world's real obstacles added as geoms.

    Args:
      robot_model: host-side robot.
      world: one unbatched world.

    Returns:
      ``(model, obstacle_geom_ids, obstacle_names)``.
    """
    spec = robot_model.spec()
    body = spec.worldbody.add_body(name="chomp_jax_world")
    geoms = world_geoms(world)
    for g in geoms:
        body.add_geom(name=g["name"], type=g["type"], size=g["size"], pos=g["pos"],
                      quat=np.asarray(g["quat"], dtype=np.float64))
    m = spec.compile()
    ids = np.array([m.geom(g["name"]).id for g in geoms], dtype=np.int64)
    return m, ids, [g["name"] for g in geoms]


def check_trajectory_mujoco(
    robot_model: RobotModel | Robot,
    world: World,
    traj: Any,
    distmax: float = 0.1,
    tol: float = 0.0,
    limit_tol: float = 1e-9,
) -> dict[str, Any]:
    """Check configurations for world and self collisions with MuJoCo C.

    Args:
      robot_model: the host-side ``RobotModel`` (or a ``Robot`` from ``load_robot``).
      world: one unbatched world.
      traj: (T, dof) configurations (or (dof,) for one).
      distmax: distances are measured up to this value (reported as ``distmax`` beyond).
      tol: a distance below ``-tol`` counts as a collision.
      limit_tol: slack on the joint limits, which are first widened to contain the first
        and last configuration where these lie within ``ENDPOINT_LIMIT_TOLERANCE`` outside
        (``chomp_jax.robots.base.limits_with_endpoints``).

    Returns:
      dict with
        ``valid`` (bool: no world or self collision and within limits),
        ``world_ok``, ``self_ok``, ``limits_ok`` (bools),
        ``world_min``, ``self_min`` (floats, the minimum signed distances),
        ``world_min_per_step``, ``self_min_per_step`` ((T,) arrays),
        ``world_contacts``: list of ``{"step", "sphere", "link", "obstacle", "distance"}``,
        ``self_contacts``: list of ``{"step", "spheres", "links", "distance"}``,
        ``limit_violations``: list of ``{"step", "joint", "value"}``.
    """
    if isinstance(robot_model, Robot):
        robot_model = robot_model_of(robot_model)
    traj = np.atleast_2d(np.asarray(traj, dtype=np.float64))
    if traj.shape[1] != robot_model.dof:
        raise ValueError(f"traj must have shape (T, {robot_model.dof}); got {traj.shape}")
    m, obst, names = build_check_model(robot_model, world)
    d = mujoco.MjData(m)
    spheres = np.asarray(robot_model.sphere_geom_ids)
    radii = m.geom_size[spheres, 0]
    is_plane = m.geom_type[obst] == mujoco.mjtGeom.mjGEOM_PLANE
    rbound = np.where(is_plane, np.inf, m.geom_rbound[obst])
    pairs = robot_model.self_pairs
    T = traj.shape[0]
    # Start and goal may lie up to ENDPOINT_LIMIT_TOLERANCE outside the limits (rounded URDF
    # limits); every configuration must lie within the limits widened to contain them.
    lower, upper = robot_model.lower, robot_model.upper
    if T:
        lower, upper = limits_with_endpoints(lower, upper, traj[0], traj[-1])
    world_min = np.full(T, distmax)
    self_min = np.full(T, np.inf)
    world_contacts, self_contacts, limit_violations = [], [], []
    for t, q in enumerate(traj):
        d.qpos[:] = robot_model.qpos(q)
        mujoco.mj_kinematics(m, d)
        centers = d.geom_xpos[spheres]
        if len(obst):
            gap = (
                np.linalg.norm(centers[:, None, :] - d.geom_xpos[obst][None, :, :], axis=-1)
                - radii[:, None] - rbound[None, :]
            )
            for s, j in zip(*np.nonzero(gap < distmax), strict=True):
                dist = mujoco.mj_geomDistance(m, d, int(spheres[s]), int(obst[j]), distmax, None)
                world_min[t] = min(world_min[t], dist)
                if dist < -tol:
                    world_contacts.append({
                        "step": t, "sphere": int(s), "link": robot_model.sphere_link[s],
                        "obstacle": names[j], "distance": float(dist),
                    })
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            sd = np.linalg.norm(centers[i] - centers[j], axis=-1) - radii[i] - radii[j]
            self_min[t] = sd.min()
            for k in np.flatnonzero(sd < -tol):
                self_contacts.append({
                    "step": t, "spheres": (int(i[k]), int(j[k])),
                    "links": (robot_model.sphere_link[i[k]], robot_model.sphere_link[j[k]]),
                    "distance": float(sd[k]),
                })
        for k in np.flatnonzero((q < lower - limit_tol) | (q > upper + limit_tol)):
            limit_violations.append(
                {"step": t, "joint": robot_model.joint_names[k], "value": float(q[k])}
            )
    out = {
        "world_ok": not world_contacts,
        "self_ok": not self_contacts,
        "limits_ok": not limit_violations,
        "world_min": float(world_min.min()) if T else float(distmax),
        "self_min": float(self_min.min()) if T else float("inf"),
        "world_min_per_step": world_min,
        "self_min_per_step": self_min,
        "world_contacts": world_contacts,
        "self_contacts": self_contacts,
        "limit_violations": limit_violations,
    }
    out["valid"] = out["world_ok"] and out["self_ok"] and out["limits_ok"]
    return out
