"""The run viewer: one self-contained ``view.html`` per run folder, no network needed.

``write_view`` writes the page (``static/index.html``) with, inlined:

* the viewer script (``static/viewer.js``: a small WebGL 1 renderer of spheres, boxes,
  cylinders, capsules, planes, lines and triangle meshes, written for this package: no
  library, no CDN);
* the run's manifest (``<script id="chomp-manifest" type="application/json">``: robot
  sphere radii, planner labels, problems, the default camera and highlighting threshold);
* per problem, one ``<script>`` block with its obstacles and, per planner, the frames of its
  motion (``motion.Motion``): frame times, sphere centres as int16 on a per-motion grid
  (origin + value · scale), each sphere's distance ``highlight_distance`` as int16 in units
  of ``DIST_UNIT``, and the tip paths; the page decodes a problem when it is selected;
* for a robot with visual meshes (``meshes``), their geometry (``window.chompViewMeshes``)
  and, per motion, the poses of the links that carry them; the manifest's ``robot.meshes``
  lists the links, the triangle counts and the skipped files. A robot without visual
  meshes gets none of these.

One file, so it opens from disk (``file://``), from any static server or as a mail
attachment alike.
"""

from __future__ import annotations

import base64
import json
import math
import os
from collections.abc import Mapping, Sequence
from importlib import resources
from typing import Any

import numpy as np

from chomp_jax.app.view import meshes as mesh_io
from chomp_jax.app.view.motion import Motion
from chomp_jax.collision.check import world_geoms

DIST_UNIT = 1e-4
"""Resolution of the distances stored for highlighting (world units, metres for arms)."""

_GRID = 32000
"""Half-range of the int16 grid of sphere centres."""

PAGE = "view.html"
"""The viewer's file in a run folder."""

_MANIFEST_TAG = '<script id="chomp-manifest" type="application/json">'


def read_manifest(path: str) -> dict[str, Any]:
    """The manifest inlined in a ``view.html`` (problems, labels, robot, camera)."""
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    start = text.index(_MANIFEST_TAG) + len(_MANIFEST_TAG)
    return json.loads(text[start : text.index("</script>", start)])


def _script_json(obj: Any) -> str:
    """JSON that is safe inside a ``<script>`` element."""
    return json.dumps(obj, separators=(",", ":")).replace("</", "<\\/")


def _b64_int16(values: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(values, dtype="<i2").tobytes()).decode("ascii")


def _round(x: Any, digits: int = 4) -> Any:
    return np.round(np.asarray(x, np.float64), digits).tolist()


def scene_items(world: Any) -> list[dict[str, Any]]:
    """The obstacles of one world for the page and the filmstrips.

    Args:
      world: an unbatched ``World``.

    Returns:
      Dicts with ``kind`` (``"spheres"``, ``"boxes"``, ``"cylinders"``, ``"capsules"``,
      ``"planes"``), ``pos`` (3,), ``quat`` (w, x, y, z) and ``size`` (MuJoCo's geom size:
      radius; half sides; radius and half height; radius and half length; for a plane the
      local z axis is its normal).
    """
    out = []
    for g in world_geoms(world):
        out.append(
            {
                "kind": g["name"].rsplit("_", 1)[0],
                "pos": _round(g["pos"]),
                "quat": _round(g["quat"], 6),
                "size": _round(g["size"]),
            }
        )
    return out


def highlight_distance(m: Motion) -> np.ndarray:
    """(F, S) the distance a sphere is coloured by: to the world, or to itself if negative.

    A sphere is drawn as colliding when it penetrates an obstacle or a sphere it is checked
    against for self-collision, and as near only when it is near an obstacle (neighbouring
    links are always near each other, so self distances would mark them all the time).
    """
    return np.where(m.self_ < 0, np.minimum(m.world, m.self_), m.world)


def encode_motion(m: Motion, poses: dict[str, Any] | None = None) -> dict[str, Any]:
    """One motion as the page reads it (see the module docstring).

    Args:
      m: the motion.
      poses: its link poses (``meshes.encode_poses``), merged in when given.
    """
    c = np.asarray(m.centers, np.float64)
    lo, hi = c.reshape(-1, 3).min(0), c.reshape(-1, 3).max(0)
    origin = (lo + hi) / 2
    scale = max(float(np.max(hi - lo)) / (2 * _GRID), 1e-9)
    grid = np.round((c - origin) / scale).astype(np.int16)
    lim = 32767 * DIST_UNIT
    d = np.clip(highlight_distance(m), -lim, lim) / DIST_UNIT
    return {
        "label": m.label,
        "status": m.status,
        "success": m.success,
        "min_distance": None if math.isnan(m.min_distance) else round(m.min_distance, 5),
        "timed": m.timed,
        "time": _round(m.time, 4),
        "origin": origin.tolist(),
        "scale": scale,
        "centers": _b64_int16(grid),
        "dist": _b64_int16(np.round(d)),
        "tips": [_round(m.tips[:, k].reshape(-1), 4) for k in range(m.tips.shape[1])],
        **(poses or {}),
    }


def camera_angles(motions: Sequence[Motion]) -> tuple[float, float]:
    """Default view: (azimuth, elevation) in radians of the eye as seen from the target.

    The eye looks from behind the robot's first sphere (its base, for an arm) towards the
    middle of the motion, turned 40° to the side and raised 34°: obstacles usually stand in
    front of a robot, so the arm is seen inside them rather than through their walls. A
    robot-independent choice; the page's camera can be turned freely.
    """
    if not motions:
        return -2.2, 0.45
    c = np.asarray(motions[0].centers, np.float64)
    ahead = c.reshape(-1, 3).mean(0)[:2] - c[0, 0, :2]
    if float(np.hypot(*ahead)) < 1e-6:
        return -2.2, 0.45
    return float(math.atan2(-ahead[1], -ahead[0]) + math.radians(40)), math.radians(34)


def _poses(host: Any, meshes: mesh_io.RobotMeshes | None, m: Motion) -> dict[str, Any] | None:
    if meshes is None or not meshes.links:
        return None
    return mesh_io.encode_poses(*mesh_io.body_poses(host, meshes, m.q))


def _summary(motions: Sequence[Motion]) -> str:
    return ", ".join(f"{m.label} {'ok' if m.success else m.status}" for m in motions)


def _asset(name: str) -> str:
    return resources.files("chomp_jax.app.view").joinpath("static", name).read_text("utf-8")


def write_view(
    path: str,
    motions: Sequence[Motion],
    worlds: Mapping[str, Any],
    robot_radii: Any,
    labels: Sequence[str],
    near: float,
    title: str,
    meshes: mesh_io.RobotMeshes | None = None,
    host: Any = None,
) -> str:
    """Write the viewer page.

    Args:
      path: the ``view.html`` file (replaced).
      motions: the motions to show (``motion.run_motions``), any order.
      worlds: unbatched ``World`` per problem id (every problem of ``motions``).
      robot_radii: (S,) collision sphere radii.
      labels: planner labels in run order (the planner toggles).
      near: initial "near" threshold of the highlighting (world units).
      title: the page title.
      meshes: the robot's visual meshes (``meshes.robot_meshes``), or None.
      host: the robot's ``RobotModel`` (needed with ``meshes``: the link poses).

    Returns:
      ``path``.
    """
    by_problem: dict[str, list[Motion]] = {}
    for m in motions:
        by_problem.setdefault(m.problem, []).append(m)
    order = {lab: i for i, lab in enumerate(labels)}
    entries, blocks = [], []
    for pid, group in by_problem.items():
        group = sorted(group, key=lambda m: order.get(m.label, len(order)))
        payload = {
            "id": pid,
            "scene": scene_items(worlds[pid]),
            "motions": [encode_motion(m, _poses(host, meshes, m)) for m in group],
        }
        blocks.append(
            f"<script>chompViewRaw[{_script_json(pid)}] = {_script_json(payload)};</script>\n"
        )
        entries.append({"id": pid, "summary": _summary(group)})
    az, el = camera_angles(motions)
    manifest = {
        "title": title,
        "labels": list(labels),
        "problems": entries,
        "robot": {"radii": _round(robot_radii, 5)},
        "near": float(near),
        "dist_unit": DIST_UNIT,
        "camera": {"azimuth": az, "elevation": el},
    }
    data = "<script>window.chompViewRaw = {};</script>\n"
    if meshes is not None:
        manifest["robot"]["meshes"] = {
            "links": list(meshes.links),
            "triangles": meshes.triangles,
            "source_triangles": meshes.source_triangles,
            "skipped": list(meshes.skipped),
        }
        data += (
            f"<script>window.chompViewMeshes = "
            f"{_script_json(mesh_io.encode_meshes(meshes))};</script>\n"
        )
    html = _asset("index.html")
    html = html.replace("/*MANIFEST*/", _script_json(manifest))
    html = html.replace("<!--DATA-->", data + "".join(blocks))
    html = html.replace("/*VIEWER*/", _asset("viewer.js"))
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(html)
    os.replace(tmp, path)
    return path
