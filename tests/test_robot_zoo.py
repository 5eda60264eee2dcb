"""Robots the project has never seen: a generated 7-DOF arm on a prismatic torso.

The robot (written here as a spherized URDF and an SRDF, the files a user brings) has a
prismatic lift, a continuous shoulder yaw, revolute joints with ±2π ranges and a continuous
wrist roll, 14 collision spheres and an SRDF ``disable_collisions`` entry. The test loads
it (limits and unlimited joints against the URDF text, as ``chomp-jax robot`` reports
them), plans a few problems around a box whose straight line is in collision, one of them
past ±π on the continuous joints, and confirms every success with MuJoCo C
(``check_trajectory_mujoco`` on the motion between the waypoints, sampled 0.005 rad apart).
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from chomp_jax import Chomp, runtime, solve
from chomp_jax.app.robot_info import robot_report
from chomp_jax.collision.check import check_trajectory_mujoco, densify_path
from chomp_jax.geometry import make_world
from chomp_jax.problems.problem import Problem
from chomp_jax.robots.mujoco_robot import load_robot

TWO_PI = 6.283185
INERTIAL = ('<inertial><mass value="1"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" '
            'ixz="0" iyz="0"/></inertial>')

# (name, type, parent, child, origin xyz, axis, limits or None)
JOINTS = [
    ("lift", "prismatic", "base", "torso", (0, 0, 0.3), (0, 0, 1), (0.0, 0.4)),
    ("shoulder_yaw", "continuous", "torso", "shoulder", (0, 0, 0.3), (0, 0, 1), None),
    ("shoulder_pitch", "revolute", "shoulder", "upper_arm", (0, 0, 0.1), (0, 1, 0),
     (-TWO_PI, TWO_PI)),
    ("elbow", "revolute", "upper_arm", "forearm", (0.4, 0, 0), (0, 1, 0), (-2.6, 2.6)),
    ("wrist_yaw", "revolute", "forearm", "wrist", (0.35, 0, 0), (1, 0, 0), (-TWO_PI, TWO_PI)),
    ("wrist_pitch", "revolute", "wrist", "hand", (0.05, 0, 0), (0, 1, 0), (-2.0, 2.0)),
    ("wrist_roll", "continuous", "hand", "tool", (0.08, 0, 0), (1, 0, 0), None),
]
# Collision spheres per link: (x, y, z, radius) in the link frame.
SPHERES = {
    "base": [(0, 0, 0.15, 0.12)],
    "torso": [(0, 0, 0.1, 0.1), (0, 0, 0.25, 0.08)],
    "upper_arm": [(0.1, 0, 0, 0.06), (0.2, 0, 0, 0.06), (0.3, 0, 0, 0.06)],
    "forearm": [(0.1, 0, 0, 0.05), (0.2, 0, 0, 0.05), (0.3, 0, 0, 0.05)],
    "wrist": [(0.03, 0, 0, 0.045)],
    "hand": [(0.04, 0, 0, 0.04)],
    "tool": [(0.04, 0, 0, 0.035), (0.09, 0.03, 0, 0.02), (0.09, -0.03, 0, 0.02)],
}
SRDF = """<?xml version="1.0"?>
<robot name="zoo7">
  <group name="arm"><chain base_link="base" tip_link="tool"/></group>
  <disable_collisions link1="torso" link2="upper_arm" reason="Never"/>
  <disable_collisions link1="forearm" link2="hand" reason="Adjacent"/>
</robot>
"""


def urdf_text() -> str:
    links = ["base", "torso", "shoulder", "upper_arm", "forearm", "wrist", "hand", "tool"]
    out = ['<?xml version="1.0"?>', '<robot name="zoo7">']
    for name in links:
        geoms = "".join(
            f'<collision><origin xyz="{x} {y} {z}"/><geometry><sphere radius="{r}"/>'
            f"</geometry></collision>" for x, y, z, r in SPHERES.get(name, []))
        out.append(f'  <link name="{name}">{INERTIAL if name != "base" else ""}{geoms}</link>')
    for name, kind, parent, child, xyz, axis, lim in JOINTS:
        limit = (f'<limit lower="{lim[0]}" upper="{lim[1]}" effort="10" velocity="1"/>'
                 if lim else '<limit effort="10" velocity="1"/>')
        out.append(
            f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{" ".join(map(str, xyz))}"/>'
            f'<axis xyz="{" ".join(map(str, axis))}"/>{limit}</joint>')
    out.append("</robot>")
    return "\n".join(out)


@pytest.fixture(scope="module")
def zoo(tmp_path_factory):
    folder = tmp_path_factory.mktemp("zoo7")
    (folder / "zoo7_spherized.urdf").write_text(urdf_text())
    (folder / "zoo7.srdf").write_text(SRDF)
    return folder


def test_loads_limits_and_unlimited_joints(zoo):
    robot, host = load_robot(zoo)
    names = [j[0] for j in JOINTS]
    assert robot.joint_names == tuple(names)
    assert robot.num_spheres == sum(len(v) for v in SPHERES.values())
    for i, (*_, lim) in enumerate(JOINTS):
        if lim is None:
            assert host.lower[i] == -np.inf and host.upper[i] == np.inf
        else:
            np.testing.assert_allclose([host.lower[i], host.upper[i]], lim, rtol=1e-7)
    # The SRDF's entries and the adjacent links are never checked; other pairs are.
    checked = {frozenset(p) for p in host.self_link_pairs}
    assert frozenset(("torso", "upper_arm")) not in checked
    assert frozenset(("forearm", "hand")) not in checked
    assert frozenset(("upper_arm", "forearm")) not in checked  # adjacent
    assert frozenset(("base", "forearm")) in checked
    assert frozenset(("torso", "tool")) in checked
    report, _ = robot_report(zoo, num_samples=200)
    by_name = {j["name"]: j for j in report["joints"]}
    assert [n for n in names if not by_name[n]["limited"]] == ["shoulder_yaw", "wrist_roll"]
    assert by_name["lift"]["type"] == "prismatic"
    assert by_name["shoulder_yaw"]["type"] == "continuous"


def test_plans_around_a_box_confirmed_by_mujoco(zoo):
    robot, host = load_robot(zoo)
    # The arm reaches forward at the height of a box that stands between the start (arm
    # along +x) and the goals (arm along +y, -y, or round past +π on both continuous
    # joints): the straight line in joint space sweeps the arm through the box.
    world = make_world(boxes=[{"center": [0.45, 0.45, 0.75], "half": [0.08, 0.08, 0.12]}],
                       dtype=jnp.float32)
    start = np.array([0.1, 0.0, 0.0, 0.3, 0.0, 0.2, 0.0])
    goals = [
        np.array([0.1, 0.5 * math.pi, 0.0, 0.3, 1.0, 0.2, 0.5]),
        np.array([0.2, 0.5 * math.pi + 0.2, -0.3, 0.5, -2.0 * math.pi + 0.5, 0.0, 4.0]),
        np.array([0.1, 1.05 * math.pi, 0.1, 0.2, 0.0, -0.3, -3.6]),
    ]
    # Small static options keep the compile short: local seeds only (no global stage),
    # straight segments checked (the spline check is tested on the Panda and the slider).
    fn = runtime.cpu_jit(partial(solve, num_waypoints=16, num_seeds=4, seeding="local",
                                 check_points=256, curve="linear"))
    planner = Chomp(num_iterations=100)
    straight_hits = 0
    for k, goal in enumerate(goals):
        prob = Problem(robot, world, jnp.asarray(start, jnp.float32),
                       jnp.asarray(goal, jnp.float32))
        line = np.linspace(start, goal, 64)
        straight_hits += not check_trajectory_mujoco(host, world, line)["world_ok"]
        res = jax.block_until_ready(fn(prob, planner, jax.random.PRNGKey(k)))
        assert bool(res.success), f"goal {k}: status {int(res.status)}"
        traj = np.asarray(res.trajectory, np.float64)
        np.testing.assert_allclose(traj[0], start, atol=1e-6)
        np.testing.assert_allclose(traj[-1], goal, atol=1e-6)
        verdict = check_trajectory_mujoco(host, world, densify_path(traj, 0.005, "linear"))
        assert verdict["valid"], (k, verdict["world_min"], verdict["self_min"])
    assert straight_hits >= 2  # the box is really in the way
