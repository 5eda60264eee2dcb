"""The robot's visual meshes for the viewer: read from the URDF, loaded by MuJoCo, capped.

The planner's robot model keeps no visual geometry (``robot_spec`` discards it); the
viewer reads it from the URDF itself, for display only:

* every ``<link><visual>`` whose geometry is a ``<mesh filename=… scale=…>``, with its
  ``<origin xyz rpy>`` (visual primitives are not drawn; the collision spheres are);
* the file name is resolved as ROS does without a workspace: ``package://PKG/REST`` is
  ``REST`` below the URDF's folder, below an ancestor folder named ``PKG``, or below
  ``PKG`` inside an ancestor folder; ``file://PATH`` is ``PATH``; any other name is
  relative to the URDF's folder;
* each file is loaded by MuJoCo's own mesh reader (STL and OBJ; one small model per file,
  so one bad file costs only itself) and its vertices brought back from MuJoCo's inertial
  mesh frame (``mesh_pos``, ``mesh_quat``) into the link frame;
* a robot folder that holds none of the files its URDF names has no visual meshes (the
  viewer shows its spheres as for any robot); otherwise a file that is missing, unreadable
  or of a format MuJoCo does not read (e.g. COLLADA ``.dae``) is skipped and named in
  ``RobotMeshes.skipped`` (the page and ``summary.md`` say so); it never fails a run;
* the triangles of a robot are capped at ``MAX_TRIANGLES`` by vertex clustering (vertices
  merged on a grid; Rossignac & Borrel, "Multi-resolution 3D approximations for rendering
  complex scenes", 1993), small meshes kept whole and the larger ones sharing the rest
  (``share_budget``), so the page stays small.

Per frame the viewer places each mesh at its link's world pose (``body_poses``: MuJoCo C's
``mj_kinematics`` on the robot's own model, the same frames ``chomp_jax.link_poses`` gives).
"""

from __future__ import annotations

import base64
import dataclasses
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from chomp_jax.robots.robot_model import RobotModel, robot_model_of

MAX_TRIANGLES = 20000
"""Most triangles of a robot's visual meshes in the page (more are merged away): a
robot-independent size budget. At most 21845, so that every mesh indexes its vertices with
16 bits (WebGL 1)."""

_GRID = 32000
"""Half-range of the int16 grids of vertices and body positions."""

_READABLE = (".stl", ".obj")
"""Mesh formats MuJoCo's mesh reader loads."""


@dataclasses.dataclass(frozen=True)
class MeshPart:
    """One visual mesh in its link's frame.

    Attributes:
      link: index into ``RobotMeshes.links``.
      file: the mesh file as resolved.
      vertices: (V, 3) vertex positions in the link frame (visual origin and scale applied).
      faces: (T, 3) vertex indices of the triangles (counter-clockwise seen from outside).
    """

    link: int
    file: str
    vertices: np.ndarray
    faces: np.ndarray


@dataclasses.dataclass(frozen=True)
class RobotMeshes:
    """The visual meshes of a robot.

    Attributes:
      links: names of the links (MuJoCo bodies) that carry a drawn mesh.
      body_ids: (L,) their body ids in the robot's ``mj_model``.
      parts: the drawn meshes.
      source_triangles: triangles of the drawn meshes as read.
      skipped: one ``"FILE (reason)"`` per visual mesh that is not drawn.
    """

    links: tuple[str, ...]
    body_ids: tuple[int, ...]
    parts: tuple[MeshPart, ...]
    source_triangles: int
    skipped: tuple[str, ...]

    @property
    def triangles(self) -> int:
        """Triangles drawn (after the cap)."""
        return int(sum(len(p.faces) for p in self.parts))


def resolve_mesh_file(filename: str, urdf_dir: Path) -> Path:
    """The file a URDF ``<mesh filename>`` names (see the module docstring).

    Args:
      filename: the attribute as written.
      urdf_dir: the URDF's folder.

    Returns:
      The first existing candidate, else the first candidate (which does not exist).
    """
    if filename.startswith("file://"):
        return Path(filename[len("file://") :])
    if not filename.startswith("package://"):
        p = Path(filename)
        return p if p.is_absolute() else urdf_dir / p
    pkg, _, rest = filename[len("package://") :].partition("/")
    candidates = [urdf_dir / rest]
    for a in (urdf_dir, *urdf_dir.parents):
        if a.name == pkg:
            candidates.append(a / rest)
        candidates.append(a / pkg / rest)
    return next((c for c in candidates if c.is_file()), candidates[0])


def _floats(text: str | None, n: int, default: float) -> np.ndarray:
    if not text:
        return np.full(n, default)
    vals = [float(x) for x in text.split()]
    return np.asarray(vals if len(vals) == n else [vals[0]] * n, np.float64)


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) as a rotation matrix ``Rz Ry Rx``."""
    r, p, y = rpy
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(q, np.float64))
    return mat.reshape(3, 3)


def read_mesh(path: Path, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A mesh file's vertices (scaled, in the file's frame) and triangles, by MuJoCo.

    Raises:
      ValueError: the file is missing, unreadable or of a format MuJoCo does not read.
    """
    if path.suffix.lower() not in _READABLE:
        raise ValueError(f"MuJoCo reads {'/'.join(_READABLE)} meshes, not {path.suffix or 'this'}")
    if not path.is_file():
        raise ValueError("file not found")
    spec = mujoco.MjSpec()
    mesh = spec.add_mesh(name="m", file=str(path.resolve()), scale=list(scale))
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # open meshes too
    try:
        m = spec.compile()
    except ValueError as e:
        raise ValueError(str(e).splitlines()[0].removeprefix("Error: ")) from None
    v = np.asarray(m.mesh_vert, np.float64)
    # MuJoCo stores the vertices in the mesh's inertial frame; back to the file's frame.
    v = v @ _quat_matrix(m.mesh_quat[0]).T + m.mesh_pos[0]
    return v, np.asarray(m.mesh_face, np.int64)


def cluster_vertices(
    vertices: np.ndarray, faces: np.ndarray, max_faces: int
) -> tuple[np.ndarray, np.ndarray]:
    """Decimate a mesh to at most ``max_faces`` triangles by vertex clustering.

    Vertices are merged per cell of a cubic grid (each cell's mean), collapsed and repeated
    triangles dropped; the cell is the smallest (bisected on a log scale) that meets the
    budget (or the first found within 5 % of it). A mesh within the budget is returned
    unchanged.

    Args:
      vertices: (V, 3) positions.
      faces: (T, 3) indices.
      max_faces: triangle budget (≥ 1).

    Returns:
      ``(vertices (V', 3), faces (T', 3))`` with ``T' <= max_faces``.
    """
    if len(faces) <= max_faces:
        return vertices, faces
    lo = vertices.min(0)
    diag = float(np.linalg.norm(vertices.max(0) - lo)) or 1.0

    def cluster(h: float) -> tuple[np.ndarray, np.ndarray]:
        cells = np.floor((vertices - lo) / h).astype(np.int64)
        n = cells.max(0) + 1  # at most 1e6 + 1 per axis: the key fits in int64
        key = (cells[:, 0] * n[1] + cells[:, 1]) * n[2] + cells[:, 2]
        _, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
        inv = inv.reshape(-1)
        v = np.zeros((len(counts), 3))
        np.add.at(v, inv, vertices)
        v /= counts[:, None]
        f = inv[faces]
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
        _, keep = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
        return v, f[np.sort(keep)]

    a, b = math.log(diag * 1e-6), math.log(diag)
    best = cluster(diag)
    for _ in range(24):
        mid = 0.5 * (a + b)
        v, f = cluster(math.exp(mid))
        if len(f) <= max_faces:
            best, b = (v, f), mid
            if len(f) >= 0.95 * max_faces:
                break
        else:
            a = mid
    return best


def compact(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop the vertices no triangle uses (so V ≤ 3·T)."""
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[faces]


def share_budget(sizes: list[int], total: int) -> list[int]:
    """Triangle budgets of meshes sharing ``total`` (water filling).

    Meshes smaller than an even share keep all their triangles; the rest is split evenly
    among the larger ones.

    Args:
      sizes: triangles of each mesh.
      total: the robot's budget.

    Returns:
      Per mesh, at most its size; the sum is at most ``total`` (each at least 1).
    """
    out = [0] * len(sizes)
    left = total
    for n, i in enumerate(sorted(range(len(sizes)), key=lambda i: sizes[i])):
        out[i] = max(1, min(sizes[i], left // (len(sizes) - n)))
        left -= out[i]
    return out


def _visual_meshes(urdf_path: Path) -> list[tuple[str, str, np.ndarray, np.ndarray, np.ndarray]]:
    """(link, filename, origin xyz, origin rotation, scale) of each visual mesh."""
    root = ET.parse(urdf_path).getroot()
    out = []
    for link in root.iter("link"):
        for vis in link.findall("visual"):
            mesh = vis.find("geometry/mesh")
            if mesh is None or not mesh.get("filename"):
                continue
            origin = vis.find("origin")
            xyz = _floats(None if origin is None else origin.get("xyz"), 3, 0.0)
            rpy = _floats(None if origin is None else origin.get("rpy"), 3, 0.0)
            scale = _floats(mesh.get("scale"), 3, 1.0)
            out.append(
                (link.get("name", ""), mesh.get("filename", ""), xyz, rpy_matrix(rpy), scale)
            )
    return out


def robot_meshes(robot: Any, max_triangles: int = MAX_TRIANGLES) -> RobotMeshes | None:
    """The visual meshes of a robot loaded from a URDF, for the viewer.

    Args:
      robot: a ``Robot`` from ``load_robot`` or its ``RobotModel`` (any other robot has
        none).
      max_triangles: triangle budget of the whole robot.

    Returns:
      ``RobotMeshes`` (possibly with no part, every file skipped), or None when the robot
      has no URDF, its URDF names no visual mesh, or none of the files it names exists
      (a robot folder without its meshes, such as a spherized benchmark robot: its page is
      the spheres-only page, and nothing is reported).
    """
    try:
        host = robot if isinstance(robot, RobotModel) else robot_model_of(robot)
    except TypeError:
        return None
    urdf = Path(host.urdf_path)
    if urdf.suffix.lower() != ".urdf" or not urdf.is_file():
        return None
    try:
        visuals = _visual_meshes(urdf)
    except ET.ParseError:
        return None
    if not visuals:
        return None
    paths = [resolve_mesh_file(v[1], urdf.parent) for v in visuals]
    if not any(p.is_file() for p in paths):  # a folder that ships no mesh files
        return None
    m = host.mj_model
    links: list[str] = []
    read, skipped = [], []
    for (link, filename, xyz, rot, scale), path in zip(visuals, paths, strict=True):
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, link)
        try:
            if body < 0:
                raise ValueError(f"link {link!r} is not a body of the robot model")
            v, f = read_mesh(path, scale)
        except ValueError as e:
            skipped.append(f"{filename} ({e})")
            continue
        if link not in links:
            links.append(link)
        read.append((links.index(link), str(path), v @ rot.T + xyz, f))
    total = sum(len(f) for *_, f in read)
    budgets = share_budget([len(f) for *_, f in read], max_triangles)
    parts = []
    for (k, file, v, f), budget in zip(read, budgets, strict=True):
        v, f = compact(*cluster_vertices(v, f, budget))
        if len(f):  # a tiny share may merge a small mesh away
            parts.append(MeshPart(k, file, v, f))
    ids = tuple(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, lk) for lk in links)
    return RobotMeshes(tuple(links), ids, tuple(parts), int(total), tuple(skipped))


def body_poses(
    host: RobotModel, meshes: RobotMeshes, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World poses of the mesh-carrying links at configurations ``q``.

    Args:
      host: the robot's ``RobotModel``.
      meshes: its ``RobotMeshes``.
      q: (F, dof) configurations.

    Returns:
      ``(positions (F, L, 3), quaternions (F, L, 4) w, x, y, z)``, MuJoCo C's ``xpos`` and
      ``xquat`` of ``meshes.body_ids``.
    """
    m = host.mj_model
    d = mujoco.MjData(m)
    ids = list(meshes.body_ids)
    pos, quat = [], []
    for qq in np.asarray(q, np.float64):
        d.qpos[:] = host.qpos(qq)
        mujoco.mj_kinematics(m, d)
        pos.append(d.xpos[ids].copy())
        quat.append(d.xquat[ids].copy())
    return np.asarray(pos).reshape(len(pos), len(ids), 3), np.asarray(quat).reshape(
        len(quat), len(ids), 4
    )


def _b64(values: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(values, dtype=dtype).tobytes()).decode("ascii")


def _grid(x: np.ndarray) -> tuple[list[float], float, np.ndarray]:
    """Quantize points (..., 3) to int16: ``(origin, scale, values)``, x ≈ origin + v·scale."""
    flat = np.asarray(x, np.float64).reshape(-1, 3)
    lo, hi = flat.min(0), flat.max(0)
    origin = (lo + hi) / 2
    scale = max(float(np.max(hi - lo)) / (2 * _GRID), 1e-9)
    return origin.tolist(), scale, np.round((x - origin) / scale).astype(np.int16)


def encode_meshes(meshes: RobotMeshes) -> dict[str, Any]:
    """The mesh geometry as the page reads it (``window.chompViewMeshes``).

    Each part: ``link`` (index into the pose rows), ``origin`` and ``scale`` of its int16
    vertex grid, ``vertices`` (base64 little-endian int16, V·3) and ``faces`` (base64
    little-endian uint16, T·3; the cap keeps V below 65536).
    """
    parts = []
    for p in meshes.parts:
        origin, scale, grid = _grid(p.vertices)
        parts.append(
            {
                "link": p.link,
                "origin": origin,
                "scale": scale,
                "vertices": _b64(grid, "<i2"),
                "faces": _b64(p.faces, "<u2"),
            }
        )
    return {"links": list(meshes.links), "parts": parts}


def encode_poses(pos: np.ndarray, quat: np.ndarray) -> dict[str, Any]:
    """One motion's link poses (``body_poses``) for the page.

    Returns:
      ``body_origin``, ``body_scale`` and ``body_pos`` (base64 int16, F·L·3) of the
      positions; ``body_quat`` (base64 int16, F·L·4, the unit quaternion × 32767).
    """
    origin, scale, grid = _grid(pos)
    return {
        "body_origin": origin,
        "body_scale": scale,
        "body_pos": _b64(grid, "<i2"),
        "body_quat": _b64(np.round(np.clip(quat, -1, 1) * 32767), "<i2"),
    }


def describe(meshes: RobotMeshes) -> list[str]:
    """``summary.md`` lines: what is drawn, and one line naming the skipped files."""
    files = len({p.file for p in meshes.parts})
    lines = [
        f"- Visual meshes: {files} file(s) on {len(meshes.links)} link(s), "
        f"{meshes.triangles} triangles drawn (of {meshes.source_triangles}; at most "
        f"{MAX_TRIANGLES} per robot); toggle them in the viewer."
    ]
    if meshes.skipped:
        lines.append("- Visual meshes skipped: " + "; ".join(meshes.skipped) + ".")
    return lines
