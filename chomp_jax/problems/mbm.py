"""MotionBenchMaker problems: MoveIt planning-scene and motion-plan-request YAML files.

A scene file (``sceneNNNN.yaml``) holds ``world.collision_objects``; each object has
``primitives`` (``box``: ``dimensions`` = full side lengths; ``cylinder``: ``[height,
radius]``; ``sphere``: ``[radius]``) with one pose each in ``primitive_poses`` (position,
orientation as quaternion x, y, z, w), optionally relative to an object-level ``pose``.
A request file (``requestNNNN.yaml``) holds ``start_state.joint_state`` (names and
positions; joints the robot lacks, e.g. fingers, are ignored) and
``goal_constraints[0].joint_constraints`` (one position per joint name).

Not used: the scene's ``allowed_collision_matrix`` (self-collision pairs come from the
robot's SRDF), planner settings, tolerances of the joint constraints.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np
import yaml

from chomp_jax.geometry.build import make_world, pad_worlds, quat_to_rot
from chomp_jax.geometry.world import World
from chomp_jax.problems.problem import Problem
from chomp_jax.robots.base import Robot

__all__ = [
    "load_problem",
    "load_request",
    "load_scene",
    "load_scene_folder",
    "pad_problems",
    "scene_primitives",
]


def _load_yaml(path: str | Path) -> Mapping[str, Any]:
    with open(path) as f:
        data = yaml.safe_load(f)
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}: expected a YAML mapping")
    return data


def _pose(pose: Mapping[str, Any] | None, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Return (position (3,), rotation (3, 3)) of a MoveIt pose; None is the identity."""
    if pose is None:
        return np.zeros(3), np.eye(3)
    pos = np.asarray(pose.get("position", [0.0, 0.0, 0.0]), dtype=np.float64)
    quat = np.asarray(pose.get("orientation", [0.0, 0.0, 0.0, 1.0]), dtype=np.float64)
    if pos.shape != (3,) or quat.shape != (4,):
        raise ValueError(f"{what}: position must have 3 and orientation 4 (x, y, z, w) values")
    if np.linalg.norm(quat) < 1e-9:
        raise ValueError(f"{what}: zero quaternion")
    return pos, np.asarray(quat_to_rot(quat), dtype=np.float64)


def scene_primitives(scene: Mapping[str, Any] | str | Path) -> dict[str, list[dict[str, Any]]]:
    """Obstacles of a MoveIt planning scene as ``make_world`` specs.

    Args:
      scene: the parsed scene mapping, or a path to the YAML file.

    Returns:
      ``{"spheres": [...], "boxes": [...], "cylinders": [...]}``: lists of dicts in the
      world frame (``center``, ``rot`` and ``half`` / ``radius`` / ``half_height``), each
      also carrying ``"id"`` (the collision object's id) for reports.

    Raises:
      ValueError: for an unsupported primitive type, meshes or planes, or mismatched
        primitive and pose lists.

    """
    where = str(scene) if not isinstance(scene, Mapping) else "scene"
    if not isinstance(scene, Mapping):
        scene = _load_yaml(scene)
    objects = (scene.get("world") or {}).get("collision_objects") or []
    out: dict[str, list[dict[str, Any]]] = {"spheres": [], "boxes": [], "cylinders": []}
    for k, obj in enumerate(objects):
        oid = str(obj.get("id", f"object{k}"))
        what = f"{where}: collision object {oid!r}"
        if obj.get("operation", 0) not in (0, "ADD", "add"):
            raise ValueError(f"{what}: only ADD operations are supported")
        if obj.get("meshes") or obj.get("planes"):
            raise ValueError(f"{what}: meshes and planes are not supported")
        prims = obj.get("primitives") or []
        poses = obj.get("primitive_poses") or []
        if len(prims) != len(poses):
            raise ValueError(f"{what}: {len(prims)} primitives but {len(poses)} poses")
        obj_pos, obj_rot = _pose(obj.get("pose"), what + " pose")
        for j, (prim, pose) in enumerate(zip(prims, poses, strict=True)):
            pos, rot = _pose(pose, f"{what} primitive {j}")
            center = obj_pos + obj_rot @ pos
            rot = obj_rot @ rot
            kind = str(prim.get("type", "")).lower()
            dims = [float(x) for x in prim.get("dimensions", [])]
            if kind == "box" and len(dims) == 3:
                out["boxes"].append(
                    {"center": center, "rot": rot, "half": 0.5 * np.asarray(dims), "id": oid}
                )
            elif kind == "cylinder" and len(dims) == 2:
                height, radius = dims
                out["cylinders"].append(
                    {"center": center, "rot": rot, "radius": radius,
                     "half_height": 0.5 * height, "id": oid}
                )
            elif kind == "sphere" and len(dims) == 1:
                out["spheres"].append({"center": center, "radius": dims[0], "id": oid})
            else:
                raise ValueError(f"{what}: unsupported primitive {kind!r} with {dims}")
    return out


def load_scene(path: str | Path, dtype: Any = None) -> World:
    """Load a MoveIt planning scene YAML into a ``World``.

    Args:
      path: ``sceneNNNN.yaml``.
      dtype: float dtype of the world (default JAX's default float).

    Returns:
      A ``World`` with one obstacle per primitive, unpadded (all masks True).

    """
    prims = scene_primitives(path)
    strip = lambda specs: [{k: v for k, v in s.items() if k != "id"} for s in specs]  # noqa: E731
    return make_world(
        spheres=strip(prims["spheres"]),
        boxes=strip(prims["boxes"]),
        cylinders=strip(prims["cylinders"]),
        dtype=dtype,
    )


def load_request(
    path: str | Path | Mapping[str, Any], joint_names: Sequence[str]
) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal configurations of a MoveIt motion-plan request.

    Args:
      path: ``requestNNNN.yaml`` (or its parsed mapping).
      joint_names: (dof,) the robot's joint names, in configuration order.

    Returns:
      ``(start, goal)``: (dof,) float64 arrays in the order of ``joint_names``; joints of
      the request that the robot lacks are ignored.

    Raises:
      ValueError: if a robot joint is missing from the start state or the goal.

    """
    req = path if isinstance(path, Mapping) else _load_yaml(path)
    js = (req.get("start_state") or {}).get("joint_state") or {}
    names, positions = list(js.get("name") or []), list(js.get("position") or [])
    if len(names) != len(positions):
        raise ValueError(f"{path}: start_state has {len(names)} names, {len(positions)} values")
    start_map = dict(zip(names, map(float, positions), strict=True))
    goals = req.get("goal_constraints") or []
    if not goals:
        raise ValueError(f"{path}: no goal_constraints")
    goal_map = {
        c["joint_name"]: float(c["position"]) for c in goals[0].get("joint_constraints") or []
    }
    missing_s = [n for n in joint_names if n not in start_map]
    missing_g = [n for n in joint_names if n not in goal_map]
    if missing_s or missing_g:
        raise ValueError(f"{path}: start lacks {missing_s}, goal lacks {missing_g}")
    start = np.array([start_map[n] for n in joint_names], dtype=np.float64)
    goal = np.array([goal_map[n] for n in joint_names], dtype=np.float64)
    return start, goal


def load_problem(
    scene: str | Path, request: str | Path, robot: Robot, name: str = "problem",
    dtype: Any = None,
) -> Problem:
    """One MotionBenchMaker problem.

    Args:
      scene: ``sceneNNNN.yaml``.
      request: ``requestNNNN.yaml``.
      robot: the robot (its ``joint_names`` order the configuration).
      name: problem name.
      dtype: float dtype of world, start and goal (default JAX's default float).

    Returns:
      ``Problem(robot, world, start, goal, name)`` with an unpadded world.

    """
    world = load_scene(scene, dtype=dtype)
    start, goal = load_request(request, robot.joint_names)
    dt = world.boxes.center.dtype
    return Problem(
        robot=robot,
        world=world,
        start=jnp.asarray(start, dt),
        goal=jnp.asarray(goal, dt),
        name=name,
    )


_SCENE_RE = re.compile(r"scene(\d+)\.yaml$")


def load_scene_folder(
    path: str | Path, robot: Robot, limit: int | None = None, dtype: Any = None
) -> list[Problem]:
    """All problems of one MotionBenchMaker scene folder.

    Args:
      path: folder with ``sceneNNNN.yaml`` / ``requestNNNN.yaml`` pairs (e.g.
        ``mbm_root() / "panda" / "box"``).
      robot: the robot.
      limit: load only the first ``limit`` problems (by number).
      dtype: float dtype (default JAX's default float).

    Returns:
      Problems sorted by number, named ``"<folder name>/<NNNN>"``, worlds unpadded (use
      ``pad_problems`` or ``stack_problems`` to batch them).

    Raises:
      FileNotFoundError: if the folder has no scene files or a request file is missing.

    """
    path = Path(path)
    scenes = sorted(
        (m.group(1), p) for p in path.glob("scene*.yaml") if (m := _SCENE_RE.search(p.name))
    )
    if not scenes:
        raise FileNotFoundError(f"no sceneNNNN.yaml files in {path}")
    if limit is not None:
        scenes = scenes[:limit]
    problems = []
    for num, scene in scenes:
        request = path / f"request{num}.yaml"
        if not request.is_file():
            raise FileNotFoundError(f"{request} is missing (scene {scene.name})")
        problems.append(load_problem(scene, request, robot, f"{path.name}/{num}", dtype))
    return problems


def pad_problems(problems: Sequence[Problem]) -> list[Problem]:
    """Pad the worlds of problems of one robot to common obstacle counts.

    Padded problems share one compiled solve per problem (same shapes) without being
    stacked; ``chomp_jax.problems.problem.stack_problems`` stacks them for ``vmap``.

    Args:
      problems: problems of one robot.

    Returns:
      The problems with each world padded to the maximum count of each obstacle kind
      (``chomp_jax.geometry.build.pad_worlds``).

    """
    problems = list(problems)
    worlds = pad_worlds([p.world for p in problems])
    return [
        Problem(robot=p.robot, world=w, start=p.start, goal=p.goal, name=p.name)
        for p, w in zip(problems, worlds, strict=True)
    ]
