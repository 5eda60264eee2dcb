"""`chomp-jax robot FOLDER`: the report against independent counts, the picture, exit codes.

The Panda's numbers are checked against counts made here from its URDF and SRDF XML (joint
limits, spheres per link, rigid groups by fixed joints, adjacency, disable_collisions) and
MuJoCo C distances computed here; a tiny synthetic robot (a continuous, two revolute and a
prismatic joint) has a hand-derived answer for every field (constant and always-touching
sphere pairs, qpos0 in collision and outside a limit, links without spheres, SRDF reasons,
requests outside the limits).
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from chomp_jax.app import cli
from chomp_jax.app.robot_info import robot_report
from chomp_jax.data import mbm_root
from chomp_jax.robots.robot_model import sample_configurations

PANDA = mbm_root() / "panda"


def run_cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(["robot", *map(str, args)])
    return rc, out.getvalue(), err.getvalue()


# --------------------------------------------------------------------------- the Panda

@pytest.fixture(scope="module")
def panda(tmp_path_factory):
    png = tmp_path_factory.mktemp("panda") / "panda.png"
    rc, out, err = run_cli(PANDA, "--json", "--out", png, "--scene", PANDA / "box")
    assert rc == 0, err
    return json.loads(out), png


def urdf_facts(urdf: Path):
    """Joints, spheres per link, rigid groups and adjacency, from the XML alone."""
    root = ET.parse(urdf).getroot()
    joints = root.findall("joint")
    radii = {lk.get("name"): [float(c.find("geometry/sphere").get("radius"))
                              for c in lk.findall("collision")] for lk in root.findall("link")}
    group = {name: name for name in radii}

    def find(x):
        while group[x] != x:
            x = group[x]
        return x

    for j in joints:
        if j.get("type") == "fixed":
            group[find(j.find("child").get("link"))] = find(j.find("parent").get("link"))
    adjacent = {frozenset((find(j.find("parent").get("link")), find(j.find("child").get("link"))))
                for j in joints if j.get("type") != "fixed"}
    return joints, radii, find, adjacent


def test_panda_joints_match_the_urdf(panda):
    report, _ = panda
    joints, _, _, _ = urdf_facts(PANDA / "panda_spherized.urdf")
    moving = [j for j in joints if j.get("type") != "fixed"]
    assert [j["name"] for j in report["joints"]] == [j.get("name") for j in moving]
    for got, j in zip(report["joints"], moving, strict=True):
        assert got["type"] == j.get("type") == "revolute"
        assert got["lower"] == float(j.find("limit").get("lower"))
        assert got["upper"] == float(j.find("limit").get("upper"))
        assert got["limited"]
    assert report["urdf_joints"] == {"revolute": 7, "fixed": len(joints) - 7}
    # The README's known limits.
    j4 = report["joints"][3]
    assert (j4["lower"], j4["upper"]) == (-3.1416, 0.0873)


def test_panda_spheres_per_link_match_the_urdf(panda):
    report, _ = panda
    _, radii, _, _ = urdf_facts(PANDA / "panda_spherized.urdf")
    got = {lk["name"]: lk for lk in report["links"]}
    assert set(got) == set(radii)
    for name, rs in radii.items():
        assert got[name]["spheres"] == len(rs)
        if rs:
            assert (got[name]["radius_min"], got[name]["radius_max"]) == (min(rs), max(rs))
    assert report["spheres"] == sum(map(len, radii.values())) == 59


def test_panda_self_pairs_match_an_independent_classification(panda):
    report, _ = panda
    _, radii, find, adjacent = urdf_facts(PANDA / "panda_spherized.urdf")
    srdf = ET.parse(PANDA / "panda.srdf").getroot().findall(".//disable_collisions")
    disabled = {frozenset((e.get("link1"), e.get("link2"))) for e in srdf}
    links = [name for name, rs in radii.items() if rs]
    expect = {}
    for a, b in itertools.combinations(links, 2):
        ga, gb = find(a), find(b)
        expect[frozenset((a, b))] = ("same rigid group" if ga == gb else
                                     "adjacent" if frozenset((ga, gb)) in adjacent else
                                     "srdf" if frozenset((a, b)) in disabled else None)
    sp = report["self_pairs"]
    got = {frozenset(s["links"]): s["reason"] for s in sp["skipped"]}
    got.update({frozenset(c["links"]): None for c in sp["checked"]})
    assert got == expect
    checked = [p for p, r in expect.items() if r is None]
    assert sp["checked_link_pairs"] == len(checked) == 21
    assert sp["checked_sphere_pairs"] == sum(
        len(radii[a]) * len(radii[b]) for a, b in map(tuple, checked))
    for reason in ("same rigid group", "adjacent", "srdf"):
        assert sp["skipped_by_reason"][reason] == sum(r == reason for r in expect.values())
    assert sp["srdf_entries"] == len(srdf) == 34
    assert sp["candidate_link_pairs"] == len(links) * (len(links) - 1) // 2


def panda_model():
    from chomp_jax.app.inputs import load_robot_files

    with contextlib.redirect_stdout(io.StringIO()):
        return load_robot_files(PANDA)[1]


def test_panda_sampled_distances_match_mujoco(panda):
    report, _ = panda
    model = panda_model()
    m, data = model.mj_model, mujoco.MjData(model.mj_model)
    i, j = model.self_pairs.T
    rad = model.sphere_radius
    lo = np.full(len(i), np.inf)
    hi = np.full(len(i), -np.inf)
    for q in sample_configurations(model, 1000, 0):
        data.qpos[list(model.qpos_adr)] = q
        mujoco.mj_forward(m, data)  # not mj_kinematics: a different MuJoCo entry point
        x = data.geom_xpos[list(model.sphere_geom_ids)]
        d = np.linalg.norm(x[i] - x[j], axis=1) - rad[i] - rad[j]
        lo, hi = np.minimum(lo, d), np.maximum(hi, d)
    sp = report["self_pairs"]
    assert sp["within_clearance_sphere_pairs"] == int((hi < 0.1).sum()) == 12
    assert sp["in_contact_sphere_pairs"] == int((hi < 0).sum()) == 0
    assert sp["constant_sphere_pairs"] == int((hi - lo <= 1e-6).sum()) == 2
    link = np.array(model.sphere_link)
    close = defaultdict(int)
    for k in np.flatnonzero(hi < 0.1):
        close[frozenset((link[i[k]], link[j[k]]))] += 1
    warned = {frozenset(w["links"]): w["pairs"] for w in report["warnings"]
              if w["kind"] == "always_within_clearance"}
    assert warned == close
    rows = {frozenset(r["links"]): r for r in sp["checked"]}
    for pair, r in rows.items():
        ks = [k for k in range(len(i)) if frozenset((link[i[k]], link[j[k]])) == pair]
        assert r["min_distance"] == pytest.approx(lo[ks].min(), abs=1e-9)
        assert r["max_distance"] == pytest.approx(hi[ks].max(), abs=1e-9)


def test_panda_qpos0_collision_and_scene(panda):
    report, png = panda
    model = panda_model()
    data = mujoco.MjData(model.mj_model)
    mujoco.mj_forward(model.mj_model, data)  # qpos0: every joint 0
    x, r = data.geom_xpos[list(model.sphere_geom_ids)], model.sphere_radius
    i, j = model.self_pairs.T
    touching = np.linalg.norm(x[i] - x[j], axis=1) - r[i] - r[j] < 0
    assert report["qpos0"]["self_contacts"] == int(touching.sum()) > 0
    (w,) = [w for w in report["warnings"] if w["kind"] == "qpos0_in_collision"]
    assert {frozenset(p) for p in w["links"]} == {
        frozenset((model.sphere_link[a], model.sphere_link[b])) for a, b in
        model.self_pairs[touching]}
    (scene,) = report["scenes"]
    requests = sorted((PANDA / "box").glob("request*.yaml"))
    assert scene["requests"] == len(requests) == 100
    names = set()
    for f in requests[:5]:
        names |= set(yaml.safe_load(f.read_text())["start_state"]["joint_state"]["name"])
    assert scene["ignored_joints"] == sorted(names - {j["name"] for j in report["joints"]})
    assert scene["outside_limits"] == [] and scene["unusable"] == []
    assert report["picture"] == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_text_report_summary_lines(tmp_path):
    rc, out, err = run_cli(PANDA, "--out", tmp_path / "p.png", "--samples", "50")
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("robot panda: ")
    assert lines[1].startswith("joints: 7 (7 revolute; 0 unlimited)")
    assert "spheres: 59" in lines[2]
    assert lines[3].startswith("self pairs: 21 of 55 link pairs checked (690 sphere pairs)")
    assert "sampled 50 configurations" in out
    assert "[qpos0_in_collision]" in out


# --------------------------------------------------------------------------- a tiny robot

INERTIAL = ('<inertial><mass value="1"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>')


def sphere(xyz: str, r: float) -> str:
    return (f'<collision><origin xyz="{xyz}"/><geometry><sphere radius="{r}"/></geometry>'
            f'</collision>')


def link(name: str, *parts: str) -> str:
    return f'<link name="{name}">{INERTIAL}{"".join(parts)}</link>'


def joint(name: str, kind: str, parent: str, child: str, axis: str = "0 0 1",
          limit: str = "") -> str:
    lim = f'<limit lower="{limit.split()[0]}" upper="{limit.split()[1]}" effort="1" ' \
          f'velocity="1"/>' if limit else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><axis xyz="{axis}"/>{lim}</joint>')


def tiny_urdf(collision_base: str | None = None) -> str:
    """base -j1 continuous z-> link1 -j2 revolute z-> link2 -j3 revolute z-> link3
    -j4 prismatic x [0.05, 0.3]-> link4 -fixed-> tip -fixed-> marker; deco fixed to base.

    Sphere A (base, r 0.1) at the origin; B (link1) at (0.5, 0, 0.2); C (link3) at
    (0, 0, 0.2) r 0.05 and C2 at (0, 0, 0.12) r 0.05, both on the common z axis of j1-j3:
    A-C is 0.05 and A-C2 -0.03 at every configuration. E (link4) at (s, 0, 0.1) r 0.05
    touches A at s = 0.05 (the lower limit; qpos0 s = 0 is outside it); F (tip) at
    (s, 0, 0.4) r 0.02.
    """
    base = collision_base or sphere("0 0 0", 0.1)
    parts = [
        link("base", base),
        link("deco", '<visual><geometry><mesh filename="deco.stl"/></geometry></visual>'),
        link("link1", sphere("0.5 0 0.2", 0.05)),
        link("link2"),
        link("link3", sphere("0 0 0.2", 0.05), sphere("0 0 0.12", 0.05)),
        link("link4", sphere("0 0 0.1", 0.05)),
        link("tip", sphere("0 0 0.4", 0.02)),
        link("marker"),
        joint("deco_joint", "fixed", "base", "deco"),
        joint("j1", "continuous", "base", "link1"),
        joint("j2", "revolute", "link1", "link2", limit="-1 1"),
        joint("j3", "revolute", "link2", "link3", limit="-1 1"),
        joint("j4", "prismatic", "link3", "link4", axis="1 0 0", limit="0.05 0.3"),
        joint("tip_joint", "fixed", "link4", "tip"),
        joint("marker_joint", "fixed", "tip", "marker"),
    ]
    return f'<robot name="tiny">{"".join(parts)}</robot>'


SRDF = """<robot name="tiny">
  <disable_collisions link1="base" link2="link1" reason="Adjacent"/>
  <disable_collisions link1="link1" link2="link3" reason="Never"/>
  <disable_collisions link1="ghost" link2="base" reason="Never"/>
</robot>"""


@pytest.fixture
def tiny(tmp_path):
    folder = tmp_path / "tiny"
    folder.mkdir()
    (folder / "tiny.urdf").write_text(tiny_urdf())
    (folder / "tiny.srdf").write_text(SRDF)
    return folder


def request(start: dict, goal: dict) -> str:
    return yaml.safe_dump({
        "start_state": {"joint_state": {"name": list(start), "position": list(start.values())}},
        "goal_constraints": [{"joint_constraints": [
            {"joint_name": n, "position": v} for n, v in goal.items()]}]})


def test_tiny_robot_report(tiny, tmp_path):
    scene = tmp_path / "scene"
    scene.mkdir()
    ok = {"j1": 3.0, "j2": 0.0, "j3": 0.5, "j4": 0.1}
    (scene / "request0001.yaml").write_text(request({**ok, "finger": 0.0}, ok))
    (scene / "request0002.yaml").write_text(
        request({**ok, "j4": 0.5}, {**ok, "j2": 1.0 + 5e-5}))  # start 0.2 out; goal in tol
    (scene / "request0003.yaml").write_text(
        request(ok, {k: v for k, v in ok.items() if k != "j3"}))  # goal lacks j3
    report, _ = robot_report(tiny, [scene], num_samples=300)

    js = {j["name"]: j for j in report["joints"]}
    assert [j["name"] for j in report["joints"]] == ["j1", "j2", "j3", "j4"]
    assert js["j1"]["type"] == "continuous" and not js["j1"]["limited"]
    assert js["j1"]["lower"] is None and js["j1"]["upper"] is None
    assert js["j4"]["type"] == "prismatic" and (js["j4"]["lower"], js["j4"]["upper"]) == (
        0.05, 0.3)
    assert (js["j2"]["lower"], js["j2"]["upper"]) == (-1.0, 1.0)
    assert report["urdf_joints"] == {"fixed": 3, "continuous": 1, "revolute": 2,
                                     "prismatic": 1}
    spheres = {lk["name"]: lk["spheres"] for lk in report["links"]}
    assert spheres == {"base": 1, "deco": 0, "link1": 1, "link2": 0, "link3": 2, "link4": 1,
                       "tip": 1, "marker": 0}

    sp = report["self_pairs"]
    skipped = {frozenset(s["links"]): s["reason"] for s in sp["skipped"]}
    assert skipped == {frozenset(("base", "link1")): "adjacent",
                       frozenset(("link1", "link3")): "srdf",
                       frozenset(("link3", "link4")): "adjacent",
                       frozenset(("link3", "tip")): "adjacent",
                       frozenset(("link4", "tip")): "same rigid group"}
    assert {frozenset(c["links"]) for c in sp["checked"]} == {
        frozenset(p) for p in [("base", "link3"), ("base", "link4"), ("base", "tip"),
                               ("link1", "link4"), ("link1", "tip")]}
    assert sp["checked_sphere_pairs"] == 6
    assert sp["srdf_entries"] == 3
    assert sp["constant_sphere_pairs"] == 2  # A-C, A-C2
    assert sp["constant_link_pairs"] == [["base", "link3"]]
    row = next(c for c in sp["checked"] if set(c["links"]) == {"base", "link3"})
    assert row["min_distance"] == pytest.approx(-0.03, abs=1e-9)
    assert row["max_distance"] == pytest.approx(0.05, abs=1e-9)
    assert sp["in_contact_sphere_pairs"] == 1 and sp["within_clearance_sphere_pairs"] == 2

    kinds = defaultdict(list)
    for w in report["warnings"]:
        kinds[w["kind"]].append(w)
    assert [w["link"] for w in kinds["link_without_spheres"]] == ["deco", "link2"]
    assert kinds["link_without_spheres"][1]["moving_children"] == ["j3"]
    assert [w["links"] for w in kinds["always_in_contact"]] == [["base", "link3"]]
    assert kinds["srdf_unknown_links"][0]["links"] == ["ghost"]
    assert kinds["qpos0_outside_limits"][0]["joints"] == ["j4"]
    # qpos0 (s = 0): A-C2 always, A-E at s = 0 (0.1 - 0.15).
    assert report["qpos0"]["self_contacts"] == 2
    assert kinds["qpos0_in_collision"][0]["depth"] == pytest.approx(-0.05, abs=1e-9)

    (sc,) = report["scenes"]
    assert sc["requests"] == 3 and sc["ignored_joints"] == ["finger"]
    assert [(r["request"], r["which"], r["joint"]) for r in sc["outside_limits"]] == [
        ("request0002.yaml", "start", "j4")]
    assert sc["outside_limits"][0]["excess"] == pytest.approx(0.2)
    assert sc["within_tolerance"] == 1
    assert [u["request"] for u in sc["unusable"]] == ["request0003.yaml"]
    assert "j3" in sc["unusable"][0]["error"]


def test_default_picture_name_in_the_current_folder(tiny, tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    rc, out, err = run_cli(tiny, "--samples", "20")
    assert rc == 0, err
    png = work / "robot_tiny.png"
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 5_000
    assert "joints: 4 (1 continuous, 1 prismatic, 2 revolute; 1 unlimited: j1)" in out


@pytest.mark.parametrize("case", ["missing", "no_urdf", "mesh", "no_spheres", "bad_scene",
                                  "bad_out"])
def test_errors_are_one_line_exit_2(case, tiny, tmp_path):
    args = [tmp_path / "nowhere"]
    if case == "no_urdf":
        (tmp_path / "empty").mkdir()
        args = [tmp_path / "empty"]
    elif case in ("mesh", "no_spheres"):
        geom = ('<collision><geometry><mesh filename="base.stl"/></geometry></collision>'
                if case == "mesh" else "")
        urdf = tmp_path / "robot.urdf"
        urdf.write_text(_strip_spheres(tiny_urdf(collision_base=geom)))
        args = [urdf]
    elif case == "bad_scene":
        (tmp_path / "scene").mkdir()
        args = [tiny, "--scene", tmp_path / "scene"]
    elif case == "bad_out":
        args = [tiny, "--samples", "5", "--out", tmp_path / "no" / "such" / "dir.png"]
    rc, out, err = run_cli(*args)
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len([x for x in lines if x.startswith("chomp-jax: error:")]) == 1
    assert "Traceback" not in err
    msg = lines[-1]
    expected = {"missing": "no such robot folder", "no_urdf": "no robot URDF",
                "mesh": "collision geometry is a mesh", "no_spheres": "no collision spheres",
                "bad_scene": "no requestNNNN.yaml", "bad_out": "cannot write the picture"}
    assert expected[case] in msg


def _strip_spheres(urdf: str) -> str:
    """Remove every sphere but the base's own collision (a mesh, or nothing)."""
    root = ET.fromstring(urdf)
    for lk in root.findall("link"):
        for c in lk.findall("collision"):
            if c.find("geometry/sphere") is not None:
                lk.remove(c)
    return ET.tostring(root, encoding="unicode")
