"""Every ```python block of the README runs, and what it claims holds.

Each block is executed on its own (blocks are self-contained); blocks that read the shared
MotionBenchMaker data (``mbm_root``) skip where it is missing. Blocks with a known
distinctive line get extra checks (``CHECKS``); a new block runs without any.
"""

import os
import pathlib
import re

import mujoco
import numpy as np
import pytest
from conftest import SHARED_MBM

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def check_first_block(ns):
    # The validating jit, a batch of problems, a hyperparameter grid.
    assert bool(ns["result"].success)
    assert ns["batch"].success.shape == (3,)
    assert ns["sweep"].success.shape == (4,)
    assert len(ns["combos"]) == 4


def check_terms_2d(ns):
    import chomp_jax as cj

    result, swept, problem = ns["result"], ns["swept"], ns["problem"]
    assert bool(result.success)
    traj = np.asarray(result.trajectory)
    assert np.all(traj[:, 1] <= 1e-12)  # the constraint y <= 0 at the waypoints ...
    assert float(result.constraint_min[0]) >= 0.0  # ... and along the checked spline
    assert np.all(np.asarray(swept.success))
    values = np.asarray(swept.term_values[:, 1])
    # The largest weight keeps the path furthest from the bump. Smaller ones need not rank
    # in order: a solve ends at its first valid (then polished) trajectory, not at the
    # objective's minimum.
    assert values[2] < 0.5 * min(values[0], values[1])
    # Each member of the sweep equals its own solve.
    import dataclasses

    import jax

    for i, w in enumerate((0.0, 10.0, 100.0)):
        one = ns["solve"](problem, cj.Chomp(), jax.random.key(0),
                          (ns["terms"][0], dataclasses.replace(ns["terms"][1], weight=w)))
        np.testing.assert_allclose(swept.trajectory[i], one.trajectory, atol=1e-9)


def check_panda_load(ns):
    assert len(ns["problems"]) == 5
    assert ns["robot"].dof == 7


def check_panda_terms(ns):
    # The hand's pose along the returned waypoints from MuJoCo C (mj_kinematics), not from
    # chomp_jax's frames: above the table height, nearly upright, away from the point.
    import chomp_jax as cj
    from chomp_jax.robots.robot_model import robot_model_of

    result, robot = ns["result"], ns["robot"]
    assert bool(result.success), cj.status_name(result.status)
    assert float(result.constraint_min[0]) >= 0.0
    host = robot_model_of(robot)
    data = mujoco.MjData(host.mj_model)
    body = host.mj_model.body("panda_hand").id
    pos, zz = [], []
    for q in np.asarray(result.trajectory):
        data.qpos[:] = host.qpos(q)
        mujoco.mj_kinematics(host.mj_model, data)
        pos.append(data.xpos[body].copy())
        zz.append(data.xmat[body][8])
    pos, zz = np.asarray(pos), np.asarray(zz)
    assert pos[:, 2].min() >= -0.3
    assert np.linalg.norm(pos - [0.4, -0.1, 0.2], axis=-1).min() > 0.1
    # The same solve without the terms (measured once) tilts the hand by Σ(1 + z·z)dt =
    # 0.105 and passes through the point (0.4, -0.1, 0.2) (its 6th waypoint is within
    # 1 cm of it): the terms halve the first and keep the hand > 10 cm from the point.
    np.testing.assert_allclose(result.term_values[1], np.sum(1.0 + zz) / 15, rtol=1e-6)
    assert float(result.term_values[1]) < 0.05
    assert np.isfinite(float(result.cost))


def check_gradient(ns):
    # The implicit gradient against central finite differences of re-solves: the values of
    # the block's own compiled grad_fn (the same function `highest`; no further compile).
    def highest(a, b):
        (value, _), _ = ns["grad_fn"](a, b)
        return float(value)

    grads = ns["grads"]
    assert bool(ns["meaningful"])
    for i, (x, h) in enumerate(((0.0, 1e-2), (1000.0, 10.0))):
        args = [0.0, 1000.0]
        plus, minus = list(args), list(args)
        plus[i], minus[i] = x + h, x - h
        fd = (highest(*plus) - highest(*minus)) / (2 * h)
        assert float(grads[i]) == pytest.approx(fd, rel=2e-3, abs=1e-7), (i, grads[i], fd)
    assert float(grads[0]) > 0.5  # moving the disc up lifts the path


def check_timed(ns):
    timed, spec = ns["result"].timed, ns["spec"]
    n = int(timed.length)
    assert bool(ns["result"].success) and bool(timed.ok)
    assert float(timed.duration) == pytest.approx((n - 1) * spec.dt)
    v = np.diff(np.asarray(timed.position)[:n], axis=0) / spec.dt
    assert np.all(np.abs(v) <= np.asarray(spec.velocity) * (1 + 1e-3))


def check_pose_goal(ns):
    from chomp_jax.collision.check import check_trajectory_mujoco, densify_path
    from chomp_jax.robots.mujoco_robot import load_robot

    r, goal = ns["posed"], ns["goal"]
    assert bool(r.success) and ns["cj"].status_name(int(r.status)) == "success"
    _, model = load_robot(os.path.join(SHARED_MBM, "panda"))
    traj = np.asarray(r.trajectory, np.float64)
    data = mujoco.MjData(model.mj_model)
    data.qpos[:] = model.qpos(traj[-1])
    mujoco.mj_kinematics(model.mj_model, data)
    body = model.mj_model.body("panda_hand").id
    err = np.linalg.norm(data.xpos[body] - np.asarray(goal.position, np.float64))
    assert err <= 1e-3 and float(r.position_error) == pytest.approx(err, abs=1e-5)
    dense = densify_path(traj, 0.005, "spline")
    assert check_trajectory_mujoco(model, ns["problem"].world, dense)["valid"]


CHECKS = {
    "posed = solve(problem": check_pose_goal,
    "cj.solve_differentiable(p, cj.Chomp(obstacle_weight": check_gradient,
    "spec = cj.TimingSpec.from_limits(": check_timed,
    "solve = cj.jit_solve(num_waypoints=32, num_seeds=4)\nresult = solve(problem, cj.Chomp(), "
    "jax.random.key(0))\n": check_first_block,
    "swept = jax.vmap(solve": check_terms_2d,
    "problems = pad_problems(load_scene_folder(": check_panda_load,
    'cj.CostTerm(tilt, weight=': check_panda_terms,
}
"""Distinctive code of a block -> its checks."""


@pytest.mark.parametrize("index", range(len(python_blocks())))
def test_readme_python_block_runs(index, capsys):
    code = python_blocks()[index]
    if "mbm_root" in code and not os.path.isdir(os.path.join(SHARED_MBM, "panda")):
        pytest.skip("MotionBenchMaker data not available")
    namespace = {}
    exec(compile(code, f"{README}[python block {index}]", "exec"), namespace)  # noqa: S102
    for marker, check in CHECKS.items():
        if marker in code:
            check(namespace)


def test_readme_checks_find_their_blocks():
    """Every check of CHECKS matches exactly one block (a renamed line would skip it)."""
    blocks = python_blocks()
    for marker in CHECKS:
        assert sum(marker in b for b in blocks) == 1, marker


def test_readme_config_tables_are_the_generated_schema():
    """The README ends with `chomp-jax schema`'s tables (one heading level down)."""
    from chomp_jax.app.config import schema_doc

    text = README.read_text()
    tail = text[text.index("#### Config keys"):]
    assert tail.strip() == schema_doc().replace("### ", "#### ").strip()
