"""MotionBenchMaker problems: MoveIt planning-scene and motion-plan-request YAML files.

A scene file (``sceneNNNN.yaml``) holds ``world.collision_objects``; each object has
``primitives`` (``box``: ``dimensions`` = full side lengths; ``cylinder``: ``[height,
radius]``; ``sphere``: ``[radius]``) with one pose each in ``primitive_poses`` (position,
orientation as quaternion x, y, z, w), optionally relative to an object-level ``pose``.
A request file (``requestNNNN.yaml``) holds ``start_state.joint_state`` (names and
positions; joints the robot lacks, e.g. fingers, are ignored) and
``goal_constraints[0].joint_constraints`` (one position per joint name), or a pose goal as
MoveIt writes one: ``goal_constraints[0].position_constraints`` (``link_name``,
``target_point_offset``, ``constraint_region`` with a sphere or box primitive and its pose)
and ``orientation_constraints`` (``link_name``, ``orientation`` x, y, z, w, the
``absolute_{x,y,z}_axis_tolerance``), in the planning (world) frame. A sphere region's
radius is the position tolerance, a box's smallest half side (the largest ball inside it);
the orientation tolerance is the smallest of the three axis tolerances. Both are
conservative readings of MoveIt's regions. ``goal="pose"`` turns a joint goal into the
pose of the end-effector link(s) there (forward kinematics).

Errors in the files are ``chomp_jax.data.InputError`` (a ``ValueError``) naming the file,
the object or field and what is wrong; ``scene_entries`` keeps a bad pair with its error
instead of raising, so one bad problem does not stop the others.

Not used: the scene's ``allowed_collision_matrix`` (self-collision pairs come from the
robot's SRDF), planner settings, tolerances of the joint constraints, the constraints'
``weight`` and ``header.frame_id`` (poses are read in the world frame).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np
import yaml

from chomp_jax.data import InputError
from chomp_jax.geometry.build import make_world, pad_worlds, quat_to_rot
from chomp_jax.geometry.world import World
from chomp_jax.goals.pose import PoseGoal, pose_goal_from_q
from chomp_jax.problems.problem import Problem
from chomp_jax.robots.base import Robot
from chomp_jax.robots.frames import link_names
from chomp_jax.robots.robot_model import robot_model_of
from chomp_jax.robots.srdf import end_effector_links

__all__ = [
    "GOAL_MODES",
    "default_ee_links",
    "load_problem",
    "load_request",
    "request_pose_goal",
    "load_scene",
    "load_scene_folder",
    "pad_problems",
    "scene_entries",
    "scene_primitives",
]


def _load_yaml(path: str | Path) -> Mapping[str, Any]:
    """Read a YAML mapping; every failure is an ``InputError`` naming the file."""
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror or e}", file=path) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else None
        what = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise InputError(f"not valid YAML: {what}", file=path, where=where) from None
    if not isinstance(data, Mapping):
        raise InputError(f"expected a YAML mapping, got {type(data).__name__}", file=path)
    return data


def _numbers(value: Any, n: int | None, file: Any, where: str) -> np.ndarray:
    """A list of ``n`` finite numbers (any length when ``n`` is None), or an ``InputError``."""
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Sequence):
        raise InputError(f"expected a list of numbers, got {value!r}", file=file, where=where)
    out = [_as_float(v, file, f"{where}[{i}]") for i, v in enumerate(value)]
    arr = np.asarray(out, dtype=np.float64)
    if n is not None and arr.shape != (n,):
        raise InputError(f"expected {n} numbers, got {len(out)}", file=file, where=where)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"must be finite, got {arr.tolist()}", file=file, where=where)
    return arr


def _as_float(value: Any, file: Any, where: str) -> float:
    """A number (PyYAML reads ``1e-05`` as a string: numeric strings are accepted)."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    elif isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    raise InputError(f"expected a number, got {value!r}", file=file, where=where)


def _number(value: Any, file: Any, where: str) -> float:
    """A finite number, or an ``InputError``."""
    value = _as_float(value, file, where)
    if not np.isfinite(value):
        raise InputError(f"must be finite, got {value!r}", file=file, where=where)
    return float(value)


def _pose(pose: Any, file: Any, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Return (position (3,), rotation (3, 3)) of a MoveIt pose; None is the identity."""
    if pose is None:
        return np.zeros(3), np.eye(3)
    if not isinstance(pose, Mapping):
        raise InputError(f"expected a pose mapping, got {pose!r}", file=file, where=where)
    pos = _numbers(pose.get("position", [0.0, 0.0, 0.0]), 3, file, f"{where}.position")
    quat = _numbers(pose.get("orientation", [0.0, 0.0, 0.0, 1.0]), 4, file,
                    f"{where}.orientation (x, y, z, w)")
    if np.linalg.norm(quat) < 1e-9:
        raise InputError("zero quaternion", file=file, where=f"{where}.orientation")
    return pos, np.asarray(quat_to_rot(quat), dtype=np.float64)


_DIMENSIONS = {"box": (3, "[x, y, z] side lengths"), "cylinder": (2, "[height, radius]"),
               "sphere": (1, "[radius]")}


def scene_primitives(scene: Mapping[str, Any] | str | Path) -> dict[str, list[dict[str, Any]]]:
    """Obstacles of a MoveIt planning scene as ``make_world`` specs.

    Args:
      scene: the parsed scene mapping, or a path to the YAML file.

    Returns:
      ``{"spheres": [...], "boxes": [...], "cylinders": [...]}``: lists of dicts in the
      world frame (``center``, ``rot`` and ``half`` / ``radius`` / ``half_height``), each
      also carrying ``"id"`` (the collision object's id) for reports.

    Raises:
      InputError: (a ``ValueError``) naming the file, the collision object and the field:
        an unsupported primitive type, meshes or planes, mismatched primitive and pose
        lists, a non-numeric, non-finite or negative dimension or position.

    """
    file = None if isinstance(scene, Mapping) else str(scene)
    if not isinstance(scene, Mapping):
        scene = _load_yaml(scene)
    world = scene.get("world") or {}
    objects = (world.get("collision_objects") if isinstance(world, Mapping) else None) or []
    if not isinstance(objects, list):
        raise InputError("expected a list", file=file, where="world.collision_objects")
    out: dict[str, list[dict[str, Any]]] = {"spheres": [], "boxes": [], "cylinders": []}
    for k, obj in enumerate(objects):
        if not isinstance(obj, Mapping):
            raise InputError(f"expected a mapping, got {obj!r}", file=file,
                             where=f"world.collision_objects[{k}]")
        oid = str(obj.get("id", f"object{k}"))
        what = f"collision object {oid!r}"
        if obj.get("operation", 0) not in (0, "ADD", "add"):
            raise InputError("only ADD operations are supported", file=file, where=what)
        if obj.get("meshes") or obj.get("planes"):
            raise InputError("meshes and planes are not supported (primitives only)",
                             file=file, where=what)
        prims = obj.get("primitives") or []
        poses = obj.get("primitive_poses") or []
        if not isinstance(prims, list) or not isinstance(poses, list) or \
                len(prims) != len(poses):
            raise InputError(f"{len(prims)} primitives but {len(poses)} primitive_poses",
                             file=file, where=what)
        obj_pos, obj_rot = _pose(obj.get("pose"), file, f"{what} pose")
        for j, (prim, pose) in enumerate(zip(prims, poses, strict=True)):
            pos, rot = _pose(pose, file, f"{what} primitive_poses[{j}]")
            center = obj_pos + obj_rot @ pos
            rot = obj_rot @ rot
            if not isinstance(prim, Mapping):
                raise InputError(f"expected a mapping, got {prim!r}", file=file,
                                 where=f"{what} primitives[{j}]")
            kind = str(prim.get("type", "")).lower()
            if kind not in _DIMENSIONS:
                raise InputError(f"unsupported primitive type {prim.get('type')!r} "
                                 f"(supported: {', '.join(_DIMENSIONS)})", file=file,
                                 where=f"{what} primitives[{j}].type")
            n, meaning = _DIMENSIONS[kind]
            where = f"{what} primitives[{j}].dimensions"
            dims = _numbers(prim.get("dimensions", []), n, file, f"{where} {meaning}")
            if np.any(dims < 0):
                raise InputError(f"{kind} dimensions must be >= 0, got {dims.tolist()}",
                                 file=file, where=where)
            if kind == "box":
                out["boxes"].append(
                    {"center": center, "rot": rot, "half": 0.5 * dims, "id": oid}
                )
            elif kind == "cylinder":
                height, radius = dims
                out["cylinders"].append(
                    {"center": center, "rot": rot, "radius": radius,
                     "half_height": 0.5 * height, "id": oid}
                )
            else:
                out["spheres"].append({"center": center, "radius": dims[0], "id": oid})
    return out


def load_scene(path: str | Path, dtype: Any = None) -> World:
    """Load a MoveIt planning scene YAML into a ``World``.

    Args:
      path: ``sceneNNNN.yaml``.
      dtype: float dtype of the world (default JAX's default float).

    Returns:
      A ``World`` with one obstacle per primitive, unpadded (all masks True).

    Raises:
      InputError: a malformed scene (``scene_primitives``).

    """
    prims = scene_primitives(path)
    strip = lambda specs: [{k: v for k, v in s.items() if k != "id"} for s in specs]  # noqa: E731
    try:
        return make_world(
            spheres=strip(prims["spheres"]),
            boxes=strip(prims["boxes"]),
            cylinders=strip(prims["cylinders"]),
            dtype=dtype,
        )
    except ValueError as e:
        raise InputError(str(e), file=path) from None


def _joint_map(names: Any, positions: Any, file: Any, where: str) -> dict[str, float]:
    if not isinstance(names, list) or not isinstance(positions, list):
        raise InputError("expected lists 'name' and 'position'", file=file, where=where)
    if len(names) != len(positions):
        raise InputError(f"{len(names)} names but {len(positions)} positions", file=file,
                         where=where)
    return {str(n): _number(v, file, f"{where}.position[{i}] (joint {str(n)!r})")
            for i, (n, v) in enumerate(zip(names, positions, strict=True))}


def load_request(
    path: str | Path | Mapping[str, Any], joint_names: Sequence[str], *,
    file: str | Path | None = None, need_goal: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Start and goal configurations of a MoveIt motion-plan request.

    Args:
      path: ``requestNNNN.yaml`` (or its parsed mapping).
      joint_names: (dof,) the robot's joint names, in configuration order.
      file: the file a parsed mapping came from (named in errors).
      need_goal: False: the goal's joint constraints are not read (a pose goal).

    Returns:
      ``(start, goal)``: (dof,) float64 arrays in the order of ``joint_names`` (goal None
      without ``need_goal``); joints of the request that the robot lacks are ignored.

    Raises:
      InputError: (a ``ValueError``) naming the file and the field: a robot joint missing
        from the start state or the goal, a position that is not a finite number, no goal
        constraints.

    """
    file = str(file) if file is not None else None if isinstance(path, Mapping) else str(path)
    req = path if isinstance(path, Mapping) else _load_yaml(path)
    start_state = req.get("start_state") or {}
    js = (start_state.get("joint_state") if isinstance(start_state, Mapping) else None) or {}
    if not isinstance(js, Mapping):
        raise InputError("expected a mapping", file=file, where="start_state.joint_state")
    start_map = _joint_map(list(js.get("name") or []), list(js.get("position") or []), file,
                           "start_state.joint_state")
    if not need_goal:
        missing_s = [n for n in joint_names if n not in start_map]
        if missing_s:
            raise InputError(f"lacks robot joint(s) {missing_s}", file=file,
                             where="start_state.joint_state")
        return np.array([start_map[n] for n in joint_names], dtype=np.float64), None
    goals = req.get("goal_constraints") or []
    if not isinstance(goals, list) or not goals or not isinstance(goals[0], Mapping):
        raise InputError("no goal constraints", file=file, where="goal_constraints")
    goal_map: dict[str, float] = {}
    for i, c in enumerate(goals[0].get("joint_constraints") or []):
        where = f"goal_constraints[0].joint_constraints[{i}]"
        if not isinstance(c, Mapping) or "joint_name" not in c or "position" not in c:
            raise InputError("expected a mapping with 'joint_name' and 'position'",
                             file=file, where=where)
        name = str(c["joint_name"])
        goal_map[name] = _number(c["position"], file, f"{where}.position (joint {name!r})")
    missing_s = [n for n in joint_names if n not in start_map]
    missing_g = [n for n in joint_names if n not in goal_map]
    if missing_s:
        raise InputError(f"lacks robot joint(s) {missing_s}", file=file,
                         where="start_state.joint_state")
    if missing_g:
        raise InputError(f"lacks robot joint(s) {missing_g}", file=file,
                         where="goal_constraints[0].joint_constraints")
    start = np.array([start_map[n] for n in joint_names], dtype=np.float64)
    goal = np.array([goal_map[n] for n in joint_names], dtype=np.float64)
    return start, goal


GOAL_MODES = ("joint", "pose")
"""Values of ``goal`` in ``load_problem`` / ``scene_entries``."""


def _vector(value: Any, keys: str, file: Any, where: str) -> np.ndarray:
    """A vector given as a list or as a mapping with ``keys`` (MoveIt's ``{x: .., y: ..}``)."""
    if isinstance(value, Mapping):
        missing = [k for k in keys if k not in value]
        if missing:
            raise InputError(f"lacks {missing}", file=file, where=where)
        value = [value[k] for k in keys]
    return _numbers(value, len(keys), file, where)


def request_pose_goal(
    path: str | Path | Mapping[str, Any], dtype: Any = None
) -> tuple[PoseGoal, ...] | None:
    """The pose goal(s) of a request's ``position_constraints`` / ``orientation_constraints``.

    Args:
      path: ``requestNNNN.yaml`` (or its parsed mapping).
      dtype: float dtype (default JAX's default float).

    Returns:
      One ``PoseGoal`` per constrained link (file order), or None when the first goal
      constraint has neither kind.

    Raises:
      InputError: a malformed constraint (the message names the file and the field).
    """
    file = None if isinstance(path, Mapping) else str(path)
    req = path if isinstance(path, Mapping) else _load_yaml(path)
    goals = req.get("goal_constraints") or []
    if not isinstance(goals, list) or not goals or not isinstance(goals[0], Mapping):
        return None
    g0 = goals[0]
    links: dict[str, dict[str, Any]] = {}
    for i, c in enumerate(g0.get("position_constraints") or []):
        where = f"goal_constraints[0].position_constraints[{i}]"
        if not isinstance(c, Mapping) or "link_name" not in c:
            raise InputError("expected a mapping with 'link_name'", file=file, where=where)
        region = c.get("constraint_region") or {}
        prims = region.get("primitives") or [] if isinstance(region, Mapping) else []
        poses = region.get("primitive_poses") or [] if isinstance(region, Mapping) else []
        if not prims or not poses or not isinstance(prims[0], Mapping) or not isinstance(
                poses[0], Mapping):
            raise InputError("needs constraint_region.primitives[0] and primitive_poses[0]",
                             file=file, where=where)
        kind = prims[0].get("type")
        dims = _numbers(prims[0].get("dimensions"), None, file,
                        f"{where}.constraint_region.primitives[0].dimensions")
        if kind in (2, "sphere", "SPHERE") and dims.size >= 1:
            tol = float(dims[0])
        elif kind in (1, "box", "BOX") and dims.size == 3:
            tol = float(np.min(dims)) / 2.0
        else:
            raise InputError(f"region type {kind!r} with dimensions {dims.tolist()}: expected "
                             "a sphere (type 2, [radius]) or a box (type 1, [x, y, z])",
                             file=file, where=f"{where}.constraint_region.primitives[0]")
        if not tol > 0:
            raise InputError(f"position tolerance must be > 0, got {tol}", file=file,
                             where=f"{where}.constraint_region.primitives[0].dimensions")
        entry = links.setdefault(str(c["link_name"]), {})
        entry["position"] = _vector(poses[0].get("position"), "xyz", file,
                                    f"{where}.constraint_region.primitive_poses[0].position")
        entry["position_tolerance"] = tol
        off = c.get("target_point_offset")
        entry["offset"] = (None if off is None else
                           _vector(off, "xyz", file, f"{where}.target_point_offset"))
    for i, c in enumerate(g0.get("orientation_constraints") or []):
        where = f"goal_constraints[0].orientation_constraints[{i}]"
        if not isinstance(c, Mapping) or "link_name" not in c or "orientation" not in c:
            raise InputError("expected a mapping with 'link_name' and 'orientation'",
                             file=file, where=where)
        quat = _vector(c["orientation"], "xyzw", file, f"{where}.orientation")
        if np.linalg.norm(quat) < 1e-9:
            raise InputError("zero quaternion", file=file, where=f"{where}.orientation")
        tols = [_number(c.get(f"absolute_{a}_axis_tolerance", np.pi), file,
                        f"{where}.absolute_{a}_axis_tolerance") for a in "xyz"]
        if not min(tols) > 0:
            raise InputError(f"axis tolerances must be > 0, got {tols}", file=file, where=where)
        entry = links.setdefault(str(c["link_name"]), {})
        entry["quat_xyzw"] = quat
        entry["orientation_tolerance"] = min(tols)
    if not links:
        return None
    out = []
    for link, e in links.items():
        if "position" not in e:
            raise InputError(f"link {link!r} has an orientation constraint but no position "
                             "constraint", file=file, where="goal_constraints[0]")
        quat = e.get("quat_xyzw")
        out.append(PoseGoal.make(
            link, e["position"],
            None if quat is None else np.concatenate([quat[3:], quat[:3]]),
            position_tolerance=e["position_tolerance"],
            orientation_tolerance=e.get("orientation_tolerance", np.pi),
            offset=e["offset"], dtype=dtype))
    return tuple(out)


def default_ee_links(robot: Robot) -> tuple[str, ...]:
    """The end-effector links of a robot from its SRDF (``robots.srdf.end_effector_links``).

    Raises:
      ValueError: the robot has no SRDF end effector (name the links, ``robot.ee_link``).
    """
    links = end_effector_links(robot_model_of(robot).srdf_path)
    if not links:
        raise ValueError(f"robot {robot.name!r}: its SRDF names no end_effector; name the "
                         "goal link(s) (config key robot.ee_link)")
    return links


def load_problem(
    scene: str | Path, request: str | Path, robot: Robot, name: str = "problem",
    dtype: Any = None, *, goal: str = "joint", ee_links: Sequence[str] | None = None,
    position_tolerance: float = 1e-3, orientation_tolerance: float = 1e-2,
) -> Problem:
    """One MotionBenchMaker problem.

    Args:
      scene: ``sceneNNNN.yaml``.
      request: ``requestNNNN.yaml``.
      robot: the robot (its ``joint_names`` order the configuration).
      name: problem name.
      dtype: float dtype of world, start and goal (default JAX's default float).
      goal: ``"joint"``: the request's joint goal; ``"pose"``: the pose of ``ee_links``
        at the request's joint goal (a ``PoseGoal``, or a tuple for several links). A
        request with pose constraints and no joint constraints gives its own pose goal
        (``request_pose_goal``) in either mode, and in ``"pose"`` mode its pose
        constraints win over its joint constraints.
      ee_links: links of ``goal="pose"`` (default ``default_ee_links``).
      position_tolerance: metres, of the poses made by forward kinematics.
      orientation_tolerance: radians, likewise.

    Returns:
      ``Problem(robot, world, start, goal, name)`` with an unpadded world.

    Raises:
      InputError: a malformed scene or request file (the message names it), or a goal
        link the robot lacks.

    """
    if goal not in GOAL_MODES:
        raise ValueError(f"goal must be one of {GOAL_MODES}, got {goal!r}")
    world = load_scene(scene, dtype=dtype)
    dt = world.boxes.center.dtype
    req = _load_yaml(request)
    pose = request_pose_goal(req, dtype=dt)
    g0 = (req.get("goal_constraints") or [{}])[0]
    has_joint = isinstance(g0, Mapping) and bool(g0.get("joint_constraints"))
    known = link_names(robot) if goal == "pose" or pose is not None else ()
    if pose is not None and (goal == "pose" or not has_joint):
        start, _ = load_request(req, robot.joint_names, file=request, need_goal=False)
        for g in pose:
            if g.link not in known:
                raise InputError(f"link {g.link!r} is not a link of robot {robot.name!r}",
                                 file=request, where="goal_constraints[0]")
        target: Any = pose[0] if len(pose) == 1 else pose
    else:
        start, q_goal = load_request(req, robot.joint_names, file=request)
        target = jnp.asarray(q_goal, dt)
        if goal == "pose":
            links = tuple(ee_links) if ee_links else default_ee_links(robot)
            bad = [link for link in links if link not in known]
            if bad:
                raise InputError(f"goal link(s) {bad} are not links of robot {robot.name!r} "
                                 f"(robot.ee_link)", file=request)
            poses = tuple(pose_goal_from_q(robot, link, target, None, position_tolerance,
                                           orientation_tolerance) for link in links)
            target = poses[0] if len(poses) == 1 else poses
    return Problem(
        robot=robot,
        world=world,
        start=jnp.asarray(start, dt),
        goal=target,
        name=name,
    )



@dataclass(frozen=True)
class ProblemFiles:
    """One (scene, request) pair of a scene folder, loaded or not.

    Attributes:
      name: problem name ``"<folder name>/<NNNN>"``.
      scene: the scene file.
      request: the request file.
      problem: the loaded ``Problem``, or None when loading failed.
      error: the ``InputError`` of a file that could not be loaded, or None.

    """

    name: str
    scene: Path
    request: Path
    problem: Problem | None
    error: InputError | None = None


_SCENE_RE = re.compile(r"scene(\d+)\.yaml$")


def scene_entries(
    path: str | Path, robot: Robot, limit: int | None = None, dtype: Any = None,
    **goal_options: Any,
) -> list[ProblemFiles]:
    """Every (scene, request) pair of a scene folder; a bad pair is kept with its error.

    Args:
      path: folder with ``sceneNNNN.yaml`` / ``requestNNNN.yaml`` pairs.
      robot: the robot.
      limit: only the first ``limit`` pairs (by number).
      dtype: float dtype (default JAX's default float).
      **goal_options: ``goal``, ``ee_links``, ``position_tolerance``,
        ``orientation_tolerance`` of ``load_problem``.

    Returns:
      One ``ProblemFiles`` per scene file, sorted by number; a missing request file or a
      malformed file gives ``problem=None`` and the ``InputError``, so one bad problem
      does not stop the others.

    Raises:
      InputError: if the folder has no scene files.

    """
    path = Path(path)
    scenes = sorted(
        (m.group(1), p) for p in path.glob("scene*.yaml") if (m := _SCENE_RE.search(p.name))
    )
    if not scenes:
        raise InputError("no sceneNNNN.yaml files", file=path)
    if limit is not None:
        scenes = scenes[:limit]
    entries = []
    for num, scene in scenes:
        request = path / f"request{num}.yaml"
        name = f"{path.name}/{num}"
        if not request.is_file():
            err = InputError(f"missing (needed by {scene.name})", file=request)
            entries.append(ProblemFiles(name, scene, request, None, err))
            continue
        try:
            problem = load_problem(scene, request, robot, name, dtype, **goal_options)
        except InputError as e:
            entries.append(ProblemFiles(name, scene, request, None, e))
            continue
        entries.append(ProblemFiles(name, scene, request, problem))
    return entries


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
      InputError: (a ``ValueError``) if the folder has no scene files, a request file is
        missing or a file is malformed (``scene_entries`` keeps going instead).

    """
    entries = scene_entries(path, robot, limit, dtype)
    for e in entries:
        if e.error is not None:
            raise e.error
    return [e.problem for e in entries]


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
