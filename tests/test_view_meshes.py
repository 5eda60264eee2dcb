"""The robot's visual meshes in the run viewer (view.html), and files that cannot be read.

A tiny robot is written to tmp: a slide (x) carrying a link that turns about a tilted hinge,
with two visual meshes written here as binary STL files (a box on the carriage, by a
relative path, and a stretched, rotated tetrahedron on the tool, by ``package://``). Two
made-up motions are written as a run's viewer; nothing is planned. The page's meshes are
checked against the STL files transformed by scipy's URDF roll-pitch-yaw and the library's
``link_poses``, and in headless Chromium (Debian's chromium through Playwright, as
``tests/test_view.py``; CHOMP_JAX_SKIP_BROWSER=1 opts out) switching the meshes off changes
the picture. A robot whose URDF names a missing file and a COLLADA file gets its page, with
the two files named as skipped.
"""

import base64
import json
import os
import struct

import numpy as np
import pytest
import tiny_mbm
from PIL import Image
from scipy.spatial.transform import Rotation

from chomp_jax import runtime
from chomp_jax.app import view
from chomp_jax.app.view import meshes
from chomp_jax.app.view_command import CHROMIUM_FLAGS
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.frames import link_poses, link_tree
from chomp_jax.robots.mujoco_robot import load_robot

CHROMIUM = os.environ.get("CHOMP_JAX_CHROMIUM", "/usr/bin/chromium")
T = 12
INERTIAL = (
    '<inertial><mass value="0.1"/>'
    '<inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>'
)
TOOL_ORIGIN = ([0.05, 0.02, 0.01], [0.3, 0.2, 0.1])
TOOL_SCALE = [1.5, 1.0, 1.0]
URDF = f"""<?xml version="1.0"?>
<robot name="meshbot">
  <link name="base"/>
  <link name="carriage">{INERTIAL}
    <visual><geometry><mesh filename="meshes/box.stl"/></geometry></visual>
    {{extra}}
    <collision><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="tool">{INERTIAL}
    <visual><origin xyz="0.05 0.02 0.01" rpy="0.3 0.2 0.1"/>
      <geometry><mesh filename="package://meshbot/meshes/tet.stl" scale="1.5 1 1"/></geometry>
    </visual>
    <collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <joint name="x" type="prismatic">
    <parent link="base"/><child link="carriage"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name="yaw" type="revolute">
    <origin xyz="0 0 0.15" rpy="0.4 0 0"/>
    <parent link="carriage"/><child link="tool"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
</robot>
"""
REQUEST = """start_state:
  joint_state:
    name: [x, yaw]
    position: [-0.6, -1.0]
goal_constraints:
  - joint_constraints:
      - joint_name: x
        position: 0.6
      - joint_name: yaw
        position: 1.5
"""
BOX_V = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.05, 0.05) for z in (-0.04, 0.04)])
BOX_F = np.array(
    [
        [0, 1, 3],
        [0, 3, 2],
        [4, 6, 7],
        [4, 7, 5],
        [0, 4, 5],
        [0, 5, 1],
        [2, 3, 7],
        [2, 7, 6],
        [0, 2, 6],
        [0, 6, 4],
        [1, 5, 7],
        [1, 7, 3],
    ]
)
TET_V = np.array([[0.0, 0.0, 0.0], [0.12, 0.0, 0.0], [0.0, 0.08, 0.0], [0.0, 0.0, 0.06]]) + 0.03
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def write_stl(path, v, f):
    """A binary STL file (80-byte header, count, per triangle normal, 3 vertices, 2 bytes)."""
    with open(path, "wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", len(f)))
        for tri in f:
            fh.write(struct.pack("<3f", 0, 0, 0))
            for i in tri:
                fh.write(struct.pack("<3f", *v[i]))
            fh.write(b"\0\0")


def write_run(root, extra=""):
    """Robot folder ``root/meshbot`` and a one-problem run folder; returns the run dict."""
    robot_dir = root / "meshbot"
    (robot_dir / "meshes").mkdir(parents=True)
    (robot_dir / "meshbot.urdf").write_text(URDF.replace("{extra}", extra))
    write_stl(robot_dir / "meshes" / "box.stl", BOX_V, BOX_F)
    write_stl(robot_dir / "meshes" / "tet.stl", TET_V, TET_F)
    scenes = root / "scenes" / "tiny"
    scenes.mkdir(parents=True)
    (scenes / "scene0001.yaml").write_text(tiny_mbm.SCENE.format(x=0.0, y=0.6))
    (scenes / "request0001.yaml").write_text(REQUEST)
    robot, host = load_robot(robot_dir)
    problems = runtime.ProblemSet.from_problems(load_scene_folder(scenes, robot))
    a, b = np.asarray(problems.stacked.start[0]), np.asarray(problems.stacked.goal[0])
    q = a + np.linspace(0.0, 1.0, T)[:, None] * (b - a)
    records = [
        {
            "problem": problems.names[0],
            "planner": "line",
            "label": "line",
            "trajectory": q.tolist(),
            "success": True,
            "status": "success",
            "min_distance": 0.1,
        }
    ]
    out = root / "run"
    out.mkdir()
    (out / "summary.md").write_text("# summary\n")
    motions = view.run_motions(problems, records)
    view.write_run_views(
        str(out),
        problems,
        records,
        None,
        ["line"],
        title="meshes",
        filmstrips=False,
        motions=motions,
    )
    return {"dir": out, "robot": robot, "host": host, "motions": motions, "q": q}


def page_data(path):
    text = path.read_text()
    tag = "window.chompViewMeshes = "
    start = text.index(tag) + len(tag)
    mesh_data = json.loads(text[start : text.index(";</script>", start)])
    tag = 'chompViewRaw["tiny/0001"] = '
    start = text.index(tag) + len(tag)
    return mesh_data, json.loads(text[start : text.index(";</script>", start)])


def _b64(s, dtype):
    return np.frombuffer(base64.b64decode(s), dtype)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return write_run(tmp_path_factory.mktemp("meshes"))


def test_page_meshes_follow_the_links(run):
    """Triangles as in the STL files; vertices at frame t = the STL's, through the URDF
    origin (scipy) and the link pose (library ``link_poses``), within the int16 grids."""
    page = run["dir"] / view.PAGE
    manifest = view.read_manifest(str(page))
    info = manifest["robot"]["meshes"]
    assert info["links"] == ["carriage", "tool"] and info["skipped"] == []
    assert info["triangles"] == info["source_triangles"] == len(BOX_F) + len(TET_F)
    mesh_data, problem = page_data(page)
    motion = problem["motions"][0]
    F, L = T, 2
    pos = (
        motion["body_origin"]
        + _b64(motion["body_pos"], "<i2").reshape(F, L, 3) * motion["body_scale"]
    )
    quat = _b64(motion["body_quat"], "<i2").reshape(F, L, 4) / 32767
    bx, br = (np.asarray(a) for a in link_poses(run["robot"], run["q"]))
    names = link_tree(run["robot"]).names  # the rows of link_poses
    rpy = Rotation.from_euler("xyz", TOOL_ORIGIN[1]).as_matrix()  # URDF: fixed x, y, z
    expected = {
        0: (BOX_V, BOX_F),
        1: (TET_V * TOOL_SCALE @ rpy.T + TOOL_ORIGIN[0], TET_F),
    }
    for part in mesh_data["parts"]:
        link = part["link"]
        ev, ef = expected[link]
        v = part["origin"] + _b64(part["vertices"], "<i2").reshape(-1, 3) * part["scale"]
        f = _b64(part["faces"], "<u2").reshape(-1, 3)
        assert len(f) == len(ef) and len(v) == len(ev)
        b = names.index(info["links"][link])
        for t in (0, T // 2, T - 1):
            rot = Rotation.from_quat(quat[t, link], scalar_first=True).as_matrix()
            np.testing.assert_allclose(rot, br[t, b], atol=1e-4)
            np.testing.assert_allclose(pos[t, link], bx[t, b], atol=1e-4)
            world = v @ rot.T + pos[t, link]
            want = ev @ br[t, b].T + bx[t, b]
            dist = np.linalg.norm(world[:, None] - want[None], axis=-1)
            match = dist.argmin(1)
            assert np.all(dist.min(1) < 2e-4) and len(set(match)) == len(ev)
        # the same triangles, same winding (a cyclic rotation of each STL triangle)
        got = {tuple(np.roll(tri, -int(np.argmin(tri)))) for tri in match[f]}
        assert got == {tuple(np.roll(tri, -int(np.argmin(tri)))) for tri in ef}
    summary = (run["dir"] / "summary.md").read_text()
    assert "- Visual meshes: 2 file(s) on 2 link(s), 16 triangles drawn" in summary
    assert "skipped" not in summary


def test_missing_and_unreadable_meshes_are_named_and_skipped(tmp_path):
    extra = (
        '<visual><geometry><mesh filename="meshes/gone.stl"/></geometry></visual>'
        '<visual><geometry><mesh filename="package://meshbot/meshes/arm.dae"/></geometry></visual>'
    )
    r = write_run(tmp_path, extra)
    info = view.read_manifest(str(r["dir"] / view.PAGE))["robot"]["meshes"]
    assert info["triangles"] == len(BOX_F) + len(TET_F)
    assert [s.split(" ")[0] for s in info["skipped"]] == [
        "meshes/gone.stl",
        "package://meshbot/meshes/arm.dae",
    ]
    assert "file not found" in info["skipped"][0] and ".dae" in info["skipped"][1]
    lines = [ln for ln in (r["dir"] / "summary.md").read_text().splitlines() if "skipped" in ln]
    assert len(lines) == 1 and "meshes/gone.stl" in lines[0] and "arm.dae" in lines[0]


def test_cap_and_robots_without_meshes(run, tmp_path):
    """The triangle cap holds; a URDF without visual meshes adds nothing to the page."""
    capped = meshes.robot_meshes(run["robot"], max_triangles=8)
    assert 0 < capped.triangles <= 8 and capped.source_triangles == 16
    # small meshes keep all their triangles, the large ones share the rest
    assert meshes.share_budget([12, 200000, 4, 90000], 20000) == [12, 9992, 4, 9992]
    robot, _ = load_robot(tiny_mbm.write_robot(tmp_path / "plain"))
    assert meshes.robot_meshes(robot) is None
    # a folder without any of its URDF's mesh files (the shared benchmark robots)
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "r.urdf").write_text(
        tiny_mbm.URDF.replace(
            "<collision>",
            '<visual><geometry><mesh filename="package://r/a.stl"/></geometry></visual><collision>',
            1,
        )
    )
    robot, _ = load_robot(bare)
    assert meshes.robot_meshes(robot) is None
    # an icosphere-like dense mesh: clustering meets the budget and keeps its extent
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(3000, 3))
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    from scipy.spatial import ConvexHull

    hull = ConvexHull(pts)
    v, f = meshes.cluster_vertices(pts, hull.simplices, 500)
    assert 100 < len(f) <= 500
    np.testing.assert_allclose(np.linalg.norm(v, axis=1).max(), 1.0, atol=0.05)


@pytest.mark.skipif(
    os.environ.get("CHOMP_JAX_SKIP_BROWSER") == "1", reason="CHOMP_JAX_SKIP_BROWSER=1"
)
def test_mesh_toggle_in_headless_chromium(run, tmp_path):
    from playwright.sync_api import sync_playwright

    assert os.path.isfile(CHROMIUM), f"{CHROMIUM} not found (or CHOMP_JAX_SKIP_BROWSER=1)"
    errors = []
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM,
            args=list(CHROMIUM_FLAGS),
        )
        try:
            pg = browser.new_context(
                viewport={"width": 800, "height": 500}, offline=True
            ).new_page()
            pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            pg.on("pageerror", lambda e: errors.append(str(e)))
            pg.goto((run["dir"] / view.PAGE).as_uri())
            pg.wait_for_function("window.chompView && window.chompView.ready", timeout=20000)
            pg.evaluate("window.chompView.setTime(0.5)")
            shots = []
            for name in ("with", "without"):
                path = tmp_path / f"meshes_{name}.png"
                pg.locator("#view").screenshot(path=str(path))
                shots.append(np.asarray(Image.open(path).convert("RGB")).astype(int))
                if name == "with":
                    assert pg.evaluate("window.chompView.state.meshes") is True
                    pg.locator("#meshes").uncheck()
            assert pg.evaluate("window.chompView.state.meshes") is False
        finally:
            browser.close()
    assert not errors, f"console errors: {errors}"
    changed = np.abs(shots[0] - shots[1]).sum(-1) > 30
    assert changed.mean() > 0.005, "switching the visual meshes off did not change the picture"
