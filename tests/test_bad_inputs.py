"""A catalogue of bad inputs: each is one line naming the file and key/object, exit 2.

Every case runs ``chomp-jax run`` in-process on a one-problem folder of the tiny robot
(``tiny_mbm``), the seed config or a small config file, with one thing broken, and checks
the exit status, that the message names the file (and key, object or field), that no
traceback is printed, that nothing was compiled and that no output folder was made. The
validation gaps of the Python API (``jit_solve``, ``stack_problems``) follow.
"""

import os
import re
import shutil
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import tiny_mbm
from conftest import CompileCounter

import chomp_jax as cj
from chomp_jax.app import cli
from chomp_jax.geometry.world import Spheres
from chomp_jax.problems.builtin import planar_arm_problem, seed_point2d
from chomp_jax.solver.validate import (
    ENDPOINT_LIMIT_TOLERANCE,
    validate_inputs,
    validate_problem,
)

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
SEED_CONFIG = os.path.join(ROOT, "configs", "seed_point2d.yaml")


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    root = tmp_path_factory.mktemp("pristine")
    tiny_mbm.write_setup(root, 1)
    return root


def _sub(path, old, new):
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new))


SCENE = "scenes/tiny/scene0001.yaml"
REQUEST = "scenes/tiny/request0001.yaml"
URDF = "robot/slider2d_spherized.urdf"

# case: (file that breaks, edit, fragments the message must hold besides the file)
DATA_CASES = {
    "goal_abc": (REQUEST, lambda p: _sub(p, "position: 1.0", 'position: "abc"'),
                 ["goal_constraints[0].joint_constraints[0].position", "'abc'"]),
    "start_nan": (REQUEST, lambda p: _sub(p, "[-1.0,", "[.nan,"),
                  ["start_state.joint_state.position[0]", "finite"]),
    "start_lacks_joint": (REQUEST, lambda p: _sub(p, "[x, y, finger]", "[x, z, finger]"),
                          ["start_state", "lacks robot joint(s) ['y']"]),
    "goal_lacks_joint": (REQUEST, lambda p: _sub(p, "joint_name: y", "joint_name: z"),
                         ["goal_constraints", "['y']"]),
    "joint_outside_limits": (REQUEST, lambda p: _sub(p, "[-1.0,", "[-2.5,"),
                             ["joint 'x'", "outside the joint limits"]),
    "request_missing": (REQUEST, lambda p: p.unlink(), ["missing", "scene0001.yaml"]),
    "scene_nan_position": (SCENE, lambda p: _sub(p, "[0.0, ", "[.nan, "),
                           ["collision object 'ball'", "position", "finite"]),
    "negative_box_size": (SCENE, lambda p: _sub(
        p, "type: sphere\n          dimensions: [0.3]",
        "type: box\n          dimensions: [-0.1, 0.2, 0.2]"),
        ["collision object 'ball'", "dimensions", ">= 0"]),
    "negative_sphere_radius": (SCENE, lambda p: _sub(p, "[0.3]", "[-0.3]"),
                               ["collision object 'ball'", ">= 0"]),
    "unknown_primitive": (SCENE, lambda p: _sub(p, "type: sphere", "type: cone"),
                          ["collision object 'ball'", "unsupported primitive type 'cone'"]),
    "scene_not_yaml": (SCENE, lambda p: p.write_text("world: [unclosed\n"),
                       ["not valid YAML"]),
    "no_urdf": ("robot", lambda p: (p / "slider2d_spherized.urdf").unlink(),
                ["no robot URDF", "*_spherized.urdf"]),
    "mesh_urdf": (URDF, lambda p: _sub(
        p, '<sphere radius="0.05"/>',
        '<mesh filename="package://meshes/collision/link0.obj"/>'),
        ["link 'tool'", "mesh", "spherized URDF"]),
    "truncated_urdf": (URDF, lambda p: p.write_text(p.read_text()[:400]),
                       ["not a valid URDF"]),
    "urdf_without_collision": (URDF, lambda p: p.write_text(re.sub(
        r"<collision>.*?</collision>", "", p.read_text(), flags=re.S)),
        ["no collision spheres", "spherized URDF"]),
}


@pytest.fixture(autouse=True)
def no_solving(monkeypatch):
    """Any case reaching the solve fails: every error must come before it compiles."""
    from chomp_jax import runtime

    def refuse(*args, **kwargs):
        raise AssertionError("reached the solve")

    monkeypatch.setattr(runtime, "solve_batched", refuse)
    monkeypatch.setattr(runtime, "solve_sweep", refuse)


def _run(argv, capsys):
    with CompileCounter() as counter:
        code = cli.main(argv)
    captured = capsys.readouterr()
    return code, captured.err, counter.count


def _assert_one_line_error(code, err, compiles, fragments):
    assert code == cli.EXIT_CONFIG == 2, err
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("chomp-jax: error: "), err
    for f in fragments:
        assert f in err, (f, err)
    # Loading a robot runs a few eager array ops (compiled one by one); the solve never.
    assert compiles is None or compiles == 0, "compiled before reporting the input error"


@pytest.mark.parametrize("case", list(DATA_CASES))
def test_bad_data_file(case, pristine, tmp_path, capsys):
    root = tmp_path / "copy"
    shutil.copytree(pristine, root)
    config = root / "tiny.yaml"
    _sub(config, str(pristine), str(root))
    target, edit, fragments = DATA_CASES[case]
    edit(root / target)
    out = tmp_path / "out"
    code, err, _ = _run(["run", str(config), "--out", str(out)], capsys)
    _assert_one_line_error(code, err, None, [str(root / target), *fragments])
    assert not out.exists()


@pytest.mark.parametrize("overrides,fragments", [
    (["solve_options.check_every=0"], ["'solve_options.check_every'", ">= 1"]),
    (["solve_options.check_points=0"], ["'solve_options.check_points'"]),
    (["solve_options.seeding=bogus"], ["'solve_options.seeding'"]),
    (["planners.stomp.noise_decay=5"], ["'planners.stomp'", "noise_decay", "(0, 1]"]),
    (["planners.chomp.momentum=5"], ["'planners.chomp'", "momentum", "[0, 1)"]),
    (["planners.chomp.num_iterations=10.5"], ["'planners.chomp.num_iterations'"]),
    (["planners.chomp.step_size=-1"], ["'planners.chomp'", "step_size"]),
    (["planners.chomp.obstacle_weight=0"], ["'planners.chomp'", "obstacle_weight"]),
    (["num_waypoints=2"], ["'num_waypoints'"]),
    (["num_seeds=0"], ["'num_seeds'"]),
    (["num_seed=3"], ["unknown", "'num_seed'"]),
    (["num_seeds=four"], ["'num_seeds'", "expected int"]),
    (["problems.kind=mbm", "problems.path=/does/not/exist"], ["'problems.path'"]),
])
def test_bad_config_value(overrides, fragments, tmp_path, capsys):
    argv = ["run", SEED_CONFIG, "--out", str(tmp_path / "out")]
    for o in overrides:
        argv += ["--set", o]
    code, err, compiles = _run(argv, capsys)
    _assert_one_line_error(code, err, compiles, [SEED_CONFIG, *fragments])
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("text,fragment", [
    (None, "config file not found"),
    ("num_waypoints: [unclosed\n", "not valid YAML"),
    ("planners: [{name: chomp, stepsize: 0.1}]\n", "'planners.0.stepsize'"),
    ("num_waypoints: many\n", "'num_waypoints'"),
])
def test_bad_config_file(text, fragment, tmp_path, capsys):
    path = tmp_path / "c.yaml"
    if text is not None:
        path.write_text(text)
    code, err, compiles = _run(["run", str(path), "--out", str(tmp_path / "out")], capsys)
    _assert_one_line_error(code, err, compiles, [str(path), fragment])


def test_bad_output_folder(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    for out, fragment in ((tmp_path / "afile" / "sub", "is a file"),
                          (tmp_path / "afile", "not a folder")):
        code, err, compiles = _run(["run", SEED_CONFIG, "--out", str(out)], capsys)
        _assert_one_line_error(code, err, compiles, [str(out), fragment])
    if os.path.isdir("/proc"):
        # Found when the folder is made, after the problems are built (the solve never runs).
        code, err, _ = _run(["run", SEED_CONFIG, "--out", "/proc/chomp_x"], capsys)
        _assert_one_line_error(code, err, None, ["/proc/chomp_x", "cannot write"])


def test_debug_shows_the_traceback(pristine, tmp_path):
    with pytest.raises(ValueError, match="num_seeds"):
        cli.main(["run", SEED_CONFIG, "--out", str(tmp_path / "o"), "--set", "num_seeds=0",
                  "--debug"])


def test_console_script_prints_no_traceback(pristine, tmp_path):
    root = tmp_path / "copy"
    shutil.copytree(pristine, root)
    _sub(root / "tiny.yaml", str(pristine), str(root))
    _sub(root / REQUEST, "position: 1.0", 'position: "abc"')
    proc = subprocess.run([sys.executable, "-m", "chomp_jax.app.cli", "run",
                           str(root / "tiny.yaml"), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=300, cwd=ROOT,
                          env=dict(os.environ, CHOMP_JAX_CACHE_DIR=""))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and str(root / REQUEST) in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


# ----------------------------------------------------------------------------------------------
# The Python API: validation before tracing.


def _solve():
    return cj.jit_solve(num_waypoints=8, num_seeds=1)


@pytest.mark.parametrize("make,fragment", [
    (lambda p: (p.__class__(p.robot, p.world, p.start[None], p.goal, p.name), cj.Chomp()),
     "problem.start must have shape (2,)"),
    (lambda p: (p.__class__(p.robot, p.world, p.start.at[0].set(jnp.nan), p.goal),
                cj.Chomp()), "problem.start contains NaN"),
    (lambda p: (p.__class__(p.robot, p.world.__class__(
        spheres=Spheres(p.world.spheres.center, -p.world.spheres.radius, p.world.spheres.mask),
        boxes=p.world.boxes, cylinders=p.world.cylinders, capsules=p.world.capsules,
        planes=p.world.planes), p.start, p.goal), cj.Chomp()),
     "spheres.radius[0] must be >= 0"),
    (lambda p: (p, cj.Stomp(noise_decay=5.0)), "noise_decay must be in (0, 1]"),
    (lambda p: (p, cj.Chomp(momentum=5.0)), "momentum must be in [0, 1)"),
    (lambda p: (p, cj.Chomp(num_iterations=10.5)), "num_iterations must be an integer"),
])
def test_jit_solve_rejects_before_tracing(make, fragment):
    problem, planner = make(seed_point2d())
    solve, key = _solve(), jax.random.key(0)
    with CompileCounter() as counter, pytest.raises(ValueError) as info:
        solve(problem, planner, key)
    assert fragment in str(info.value)
    assert counter.count == 0


def test_check_every_zero_is_rejected():
    with pytest.raises(ValueError, match="check_every must be an integer >= 1"):
        validate_inputs(seed_point2d(), cj.Chomp(), 8, 1, check_every=0)


def test_stack_problems_of_two_robots_is_an_error():
    with pytest.raises(ValueError, match="a stack shares one robot"):
        cj.stack_problems([seed_point2d(), planar_arm_problem()])
    assert cj.stack_problems([seed_point2d(), seed_point2d()]).start.shape == (2, 2)


def test_endpoints_within_the_tolerance_of_the_limits_are_accepted():
    p = planar_arm_problem()
    hi = float(np.asarray(p.robot.upper)[0])
    ok = p.__class__(p.robot, p.world, p.start.at[0].set(hi + 0.5 * ENDPOINT_LIMIT_TOLERANCE),
                     p.goal)
    validate_problem(ok)
    bad = p.__class__(p.robot, p.world, p.start.at[0].set(hi + 2 * ENDPOINT_LIMIT_TOLERANCE),
                      p.goal)
    with pytest.raises(ValueError, match="outside the joint limits"):
        validate_problem(bad)
