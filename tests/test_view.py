"""The run viewer (view.html) in headless Chromium, the filmstrips, and `chomp-jax view`.

Two Panda problems of the box scene with two made-up "planners" (the straight line from start
to goal, which passes through the box, and a path bent through a random configuration) are
written as a run's view.html and filmstrips; no planner runs. The browser test drives
Debian's Chromium through Playwright (`.ci/run` installs it); it fails where Chromium is
missing, unless CHOMP_JAX_SKIP_BROWSER=1 opts out. Screenshots and the filmstrip are saved
under the test's tmp folder and, when CHOMP_JAX_TEST_ARTIFACTS names a folder, copied there.
"""

import json
import os
import shutil
import sys
import threading
import urllib.error
import urllib.request

import mujoco
import numpy as np
import pytest
from conftest import SHARED_MBM
from PIL import Image

from chomp_jax import runtime
from chomp_jax.app import cli, view
from chomp_jax.app.view import filmstrip, render_child
from chomp_jax.app.view_command import CHROMIUM_FLAGS, make_server
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.mujoco_robot import load_robot
from chomp_jax.robots.robot_model import robot_model_of

pytestmark = pytest.mark.skipif(
    not os.path.isdir(SHARED_MBM), reason="MotionBenchMaker data not found"
)

CHROMIUM = os.environ.get("CHOMP_JAX_CHROMIUM", "/usr/bin/chromium")
T = 16


def _artifact(path):
    folder = os.environ.get("CHOMP_JAX_TEST_ARTIFACTS")
    if folder:
        os.makedirs(folder, exist_ok=True)
        shutil.copy(path, folder)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    robot, _ = load_robot(os.path.join(SHARED_MBM, "panda"))
    problems = runtime.ProblemSet.from_problems(
        load_scene_folder(os.path.join(SHARED_MBM, "panda", "box"), robot, limit=2)
    )
    rng = np.random.default_rng(0)
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    records = []
    for label in ("line", "bent"):
        for i, name in enumerate(problems.names):
            a, b = np.asarray(problems.stacked.start[i]), np.asarray(problems.stacked.goal[i])
            s = np.linspace(0.0, 1.0, T)[:, None]
            q = a + s * (b - a)
            if label == "bent":
                q = q + np.sin(np.pi * s) * (
                    0.5 * (lo + hi) + 0.3 * rng.uniform(-1, 1, 7) * (hi - lo) - 0.5 * (a + b)
                )
            records.append(
                {
                    "problem": name,
                    "planner": label,
                    "label": label,
                    "trajectory": q.tolist(),
                    "success": label == "bent",
                    "status": "success" if label == "bent" else "in_collision",
                    "min_distance": -0.01,
                }
            )
    out = tmp_path_factory.mktemp("run")
    (out / "summary.md").write_text("# summary\n")
    motions = view.run_motions(problems, records)
    written = view.write_run_views(
        str(out),
        problems,
        records,
        None,
        ["line", "bent"],
        title="test view",
        motions=motions,
        filmstrips=True,
    )
    return {
        "dir": out,
        "written": written,
        "problems": problems,
        "records": records,
        "robot": robot,
        "motions": motions,
    }


def test_page_data_decodes_to_the_kinematics_of_mujoco(run):
    """The page's int16 sphere grid and tip paths against MuJoCo C's forward kinematics."""
    motions = run["motions"]
    page = run["dir"] / view.PAGE
    manifest = view.read_manifest(str(page))
    assert [p["id"] for p in manifest["problems"]] == list(run["problems"].names)
    text = page.read_text()
    # the shared Panda folder has none of its URDF's mesh files: the spheres-only page
    assert set(manifest["robot"]) == {"radii"} and "window.chompViewMeshes = " not in text
    start = text.index('chompViewRaw["box/0001"] = ') + len('chompViewRaw["box/0001"] = ')
    data = json.loads(text[start : text.index(";</script>", start)])
    host = robot_model_of(run["robot"])
    m, d = host.mj_model, mujoco.MjData(host.mj_model)
    hand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, view.tip_links(run["robot"])[0])
    assert view.tip_links(run["robot"]) == ("panda_hand",)
    for enc in data["motions"]:
        mo = next(x for x in motions if x.problem == data["id"] and x.label == enc["label"])
        grid = np.frombuffer(__import__("base64").b64decode(enc["centers"]), "<i2")
        xyz = np.asarray(enc["origin"]) + grid.reshape(T, -1, 3) * enc["scale"]
        np.testing.assert_allclose(xyz, mo.centers, atol=enc["scale"])
        tips = np.asarray(enc["tips"][0]).reshape(T, 3)
        for t in range(T):
            d.qpos[:] = host.qpos(mo.q[t])
            mujoco.mj_kinematics(m, d)
            np.testing.assert_allclose(tips[t], d.xpos[hand], atol=2e-4)
    line = next(x for x in motions if x.label == "line" and x.problem == data["id"])
    assert line.world.min() < 0  # the straight line goes through the box: spheres shown red


def test_filmstrip_shows_the_arm_moving(run):
    """Key frames of the filmstrip: the arm's (saturated) pixels move from start to goal."""
    png = run["dir"] / "filmstrip_box_0001.png"
    assert str(png.relative_to(run["dir"])) in run["written"]
    _artifact(png)
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    w = h = 320
    frames = [
        img[render_child._TOP + row * (h + render_child._GAP) :][
            :h, render_child._LEFT + k * (w + render_child._GAP) :
        ][:, :w]
        for row in range(2)
        for k in range(5)
    ]
    assert img.shape == (
        render_child._TOP + 2 * (h + render_child._GAP),
        render_child._LEFT + 5 * (w + render_child._GAP),
        3,
    )
    masks = [f.max(-1) - f.min(-1) > 80 for f in frames]  # robot colours; obstacles are grey
    for mask in masks:
        assert mask.sum() > 500
    for row in range(2):
        first, last = masks[5 * row], masks[5 * row + 4]
        assert (first & last).sum() / (first | last).sum() < 0.6
    red = [((f[..., 0] > 180) & (f[..., 1] < 60) & (f[..., 2] < 60)).sum() for f in frames]
    assert max(red[:5]) > 50  # the straight line (row 1) penetrates the box somewhere
    summary = (run["dir"] / "summary.md").read_text()
    assert "## Motion" in summary and "(filmstrip_box_0001.png)" in summary


def test_no_renderer_is_a_message_not_a_failure(run, monkeypatch, tmp_path):
    monkeypatch.setattr(filmstrip, "BACKENDS", ("no_such_platform",))
    motions = [m for m in run["motions"] if m.problem == "box/0001"]
    spec = filmstrip.problem_spec(
        motions, run["problems"].world(0), ["line", "bent"], run["robot"].radii, 0.0
    )
    reason = filmstrip.write_filmstrips([spec], [str(tmp_path / "f.png")])
    assert reason.startswith("no offscreen OpenGL renderer worked (no_such_platform:")
    assert "MUJOCO_GL" in reason and not (tmp_path / "f.png").exists()
    (tmp_path / "summary.md").write_text("# s\n")
    view._append_summary(str(tmp_path / "summary.md"), [], {}, 1, 0.0, reason)
    assert f"No filmstrips: {reason}." in (tmp_path / "summary.md").read_text()


def test_view_command_prints_the_page_and_checks_the_problem(run, capsys):
    assert cli.main(["view", str(run["dir"]), "--no-open", "--problem", "box/0002"]) == 0
    url = capsys.readouterr().out.strip()
    assert url.startswith("file://") and url.endswith("/view.html#box%2F0002")
    assert cli.main(["view", str(run["dir"]), "--no-open", "--problem", "box/9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "box/9" in err[0] and "box/0001" in err[0]


@pytest.mark.skipif(
    os.environ.get("CHOMP_JAX_SKIP_BROWSER") == "1", reason="CHOMP_JAX_SKIP_BROWSER=1"
)
def test_view_screenshot(run, tmp_path, capsys):
    """`chomp-jax view --screenshot`: headless Chromium's picture of the page, halfway."""
    png = tmp_path / "view.png"
    assert (
        cli.main(
            [
                "view",
                str(run["dir"]),
                "--problem",
                "box/0001",
                "--at",
                "0.5",
                "--screenshot",
                str(png),
            ]
        )
        == 0
    )
    _artifact(png)
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    canvas = img[:, 320:]  # right of the side panel
    coloured = (canvas.max(-1) - canvas.min(-1)) > 80  # the arm's spheres; obstacles are grey
    assert coloured.mean() > 0.005


def test_server_serves_only_the_run_folder(run, tmp_path):
    (run["dir"].parent / "secret.txt").write_text("no")
    server = make_server(str(run["dir"]), "127.0.0.1", 0)
    assert server.server_address[0] == "127.0.0.1"
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{server.server_address[1]}"
    try:
        with urllib.request.urlopen(base + "/view.html") as r:
            assert r.status == 200 and b"chompViewRaw" in r.read()
        for bad in ("/../secret.txt", "/%2e%2e/secret.txt", "/"):
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(base + bad)
            assert e.value.code == 404
    finally:
        server.shutdown()
        server.server_close()


def _canvas(pg, path):
    pg.locator("#view").screenshot(path=str(path))
    _artifact(path)
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


@pytest.mark.skipif(
    os.environ.get("CHOMP_JAX_SKIP_BROWSER") == "1", reason="CHOMP_JAX_SKIP_BROWSER=1"
)
def test_page_in_headless_chromium(run, tmp_path):
    """Open view/index.html from file:// with the network off: scene drawn, slider animates."""
    from playwright.sync_api import sync_playwright

    assert os.path.isfile(CHROMIUM), (
        f"{CHROMIUM} not found: install Debian's chromium (.ci/run does), or set "
        "CHOMP_JAX_SKIP_BROWSER=1 to skip this test"
    )
    url = (run["dir"] / view.PAGE).as_uri()
    errors, remote = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM,
            args=list(CHROMIUM_FLAGS),
        )
        try:
            context = browser.new_context(viewport={"width": 900, "height": 600}, offline=True)

            def route(r):
                if r.request.url.startswith("file://"):
                    r.continue_()
                else:
                    remote.append(r.request.url)
                    r.abort()

            context.route("**/*", route)
            pg = context.new_page()
            pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            pg.on("pageerror", lambda e: errors.append(str(e)))
            pg.goto(url)
            pg.wait_for_function("window.chompView && window.chompView.ready", timeout=20000)
            start = _canvas(pg, tmp_path / "view_start.png")
            bg = np.array([round(0.97 * 255), round(0.97 * 255), round(0.98 * 255)])
            drawn = np.abs(start - bg).sum(-1) > 30
            assert drawn.mean() > 0.05, "the canvas is (almost) empty"
            # A real key press on the time slider: End moves it to the end of the motion.
            pg.locator("#slider").focus()
            pg.keyboard.press("End")
            assert pg.evaluate("window.chompView.state.time") == pytest.approx(1.0)
            end = _canvas(pg, tmp_path / "view_end.png")
            changed = np.abs(end - start).sum(-1) > 30
            assert changed.mean() > 0.01, "moving the slider did not change the picture"
            # Halfway the planners part: hiding one removes its spheres. Then the other
            # problem.
            pg.evaluate("window.chompView.setTime(0.5)")
            both = _canvas(pg, tmp_path / "view_middle.png")
            pg.locator("input[data-label='bent']").uncheck()
            hidden = _canvas(pg, tmp_path / "view_hidden.png")
            assert (np.abs(hidden - both).sum(-1) > 30).mean() > 0.01
            pg.locator("#problem").select_option("box/0002")
            pg.wait_for_function(
                "window.chompView.ready && window.chompView.problem === 'box/0002'", timeout=20000
            )
            assert "box%2F0002" in pg.url
            assert "line: in_collision" in pg.locator("#info").inner_text()
        finally:
            browser.close()
    assert not errors, f"console errors: {errors}"
    assert not remote, f"the page asked the network for {remote}"


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-n", "0"]))
