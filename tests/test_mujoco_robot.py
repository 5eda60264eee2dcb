"""Robots loaded from URDF + SRDF through MuJoCo; kinematics by MJX vs MuJoCo C."""

import os
import warnings

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from conftest import SHARED_MBM

from chomp_jax import _xla
from chomp_jax.robots.chain import ChainKinematics, with_chain_kinematics
from chomp_jax.robots.mujoco_robot import MjxKinematics, load_robot, robot_model_of
from chomp_jax.robots.point import point_robot

PANDA = os.path.join(SHARED_MBM, "panda")
needs_data = pytest.mark.skipif(not os.path.isdir(PANDA), reason="MotionBenchMaker data missing")


@pytest.fixture(scope="module")
def panda():
    """The Panda with MJX kinematics (the reference FK; chain FK is tested against it)."""
    if not os.path.isdir(PANDA):
        pytest.skip("MotionBenchMaker data missing")
    return load_robot(PANDA, kinematics="mjx")


def _mj_geom_xpos(model, q):
    m = model.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = model.qpos(q)
    mujoco.mj_kinematics(m, d)
    return d.geom_xpos[list(model.sphere_geom_ids)].copy()


@needs_data
def test_panda_joints_and_limits(panda):
    robot, model = panda
    assert robot.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    # Values from the data README (panda_spherized.urdf).
    lo = [-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671]
    hi = [2.9671, 1.8326, 2.9671, 0.0873, 2.9671, 3.8223, 2.9671]
    np.testing.assert_allclose(robot.lower, lo, atol=1e-12)
    np.testing.assert_allclose(robot.upper, hi, atol=1e-12)
    assert robot.num_spheres == 59
    assert robot_model_of(robot) is model


@needs_data
def test_panda_self_pairs(panda):
    robot, model = panda
    assert len(model.self_link_pairs) == 21
    assert robot.self_pairs.shape == (690, 2)
    # the base link is its own body (fusestatic off), and its pairs are there
    assert "panda_link0" in robot.sphere_link
    assert ("panda_link0", "panda_hand") in model.self_link_pairs
    # pairs are between distinct links, each listed once
    links = np.array(robot.sphere_link)
    sp = np.asarray(robot.self_pairs)
    assert np.all(links[sp[:, 0]] != links[sp[:, 1]])
    assert len({tuple(p) for p in sp}) == len(sp)


@needs_data
def test_panda_fk_matches_mujoco_c(panda):
    robot, model = panda
    rng = np.random.default_rng(0)
    qs = rng.uniform(robot.lower, robot.upper, size=(8, robot.dof))
    fk = _xla.cpu_jit(robot.sphere_centers, mjx=True)  # MJX kinematics: legacy emitters
    got = np.asarray(fk(jnp.asarray(qs)))  # (8, S, 3), vmapped
    for q, g in zip(qs, got, strict=True):
        np.testing.assert_allclose(g, _mj_geom_xpos(model, q), atol=1e-9, rtol=0)


_INERTIAL = (
    '<inertial><mass value="1"/>'
    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
)

URDF = """<?xml version="1.0"?>
<robot name="toy3">
  <link name="base">
    {INERTIAL}
    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="link1">
    {INERTIAL}
    <collision><origin xyz="0 0 0.1"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <link name="link2">
    {INERTIAL}
    <collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.03"/></geometry></collision>
    <collision><origin xyz="0.2 0 0"/><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <link name="link2b">
    <collision><origin xyz="0 0.05 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <link name="link3">
    {INERTIAL}
    <collision><origin xyz="0.05 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <link name="tool">
    <collision><origin xyz="0 0 0.03"/><geometry><sphere radius="0.01"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.25" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="continuous">
    <parent link="link1"/><child link="link2"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="fix2b" type="fixed">
    <parent link="link2"/><child link="link2b"/><origin xyz="0.2 0 0"/>
  </joint>
  <joint name="j3" type="prismatic">
    <parent link="link2b"/><child link="link3"/><origin xyz="0.05 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.2" effort="1" velocity="1"/>
  </joint>
  <joint name="fixtool" type="fixed">
    <parent link="link3"/><child link="tool"/><origin xyz="0.1 0 0"/>
  </joint>
</robot>
""".replace("{INERTIAL}", _INERTIAL)

SRDF = """<?xml version="1.0"?>
<robot name="toy3">
  <disable_collisions link1="tool" link2="base" reason="Never"/>
</robot>
"""


@pytest.fixture
def toy_folder(tmp_path):
    (tmp_path / "toy3_spherized.urdf").write_text(URDF)
    (tmp_path / "toy3.srdf").write_text(SRDF)
    return tmp_path


def test_synthetic_robot_loads(toy_folder):
    robot, model = load_robot(toy_folder)
    assert robot.name == "toy3"
    assert robot.joint_names == ("j1", "j2", "j3")
    np.testing.assert_array_equal(robot.lower, [-1.5, -np.inf, 0.0])
    np.testing.assert_array_equal(robot.upper, [1.25, np.inf, 0.2])
    assert robot.sphere_link == ("base", "link1", "link2", "link2", "link2b", "link3", "tool")
    np.testing.assert_allclose(robot.radii, [0.05, 0.04, 0.03, 0.03, 0.02, 0.02, 0.01])
    # Rigid groups {base} {link1} {link2, link2b} {link3, tool}; jointed neighbours skipped;
    # SRDF disables base-tool. Left: base-link2 (x2 spheres), base-link2b, base-link3,
    # link1-link3, link1-tool.
    expected_links = {
        ("base", "link2"), ("base", "link2b"), ("base", "link3"), ("link1", "link3"),
        ("link1", "tool"),
    }
    assert set(model.self_link_pairs) == expected_links
    expected_spheres = {(0, 2), (0, 3), (0, 4), (0, 5), (1, 5), (1, 6)}
    assert {tuple(map(int, p)) for p in np.asarray(robot.self_pairs)} == expected_spheres


@pytest.mark.parametrize("kinematics", ["mjx", "chain"])
def test_synthetic_robot_fk(toy_folder, kinematics):
    robot, model = load_robot(toy_folder, kinematics=kinematics)
    assert isinstance(robot.params, {"mjx": MjxKinematics, "chain": ChainKinematics}[kinematics])
    assert robot_model_of(robot) is model
    rng = np.random.default_rng(2)
    qs = rng.uniform([-1.5, -6.0, 0.0], [1.25, 6.0, 0.2], size=(4, 3))
    qs = np.concatenate([qs, [[0.0, 0.0, 0.0], [0.0, 0.0, 0.1]]])
    fk = _xla.cpu_jit(robot.sphere_centers, mjx=kinematics == "mjx")
    got = np.asarray(fk(jnp.asarray(qs)))
    for q, g in zip(qs, got, strict=True):
        np.testing.assert_allclose(g, _mj_geom_xpos(model, q), atol=1e-9, rtol=0)
    # hand-computed: q = 0 -> tool sphere at base + (0.2+0.05+0.1, 0, 0.1+0.2+0.03)
    c0, c1 = got[-2], got[-1]
    np.testing.assert_allclose(c0[-1], [0.35, 0.0, 0.33], atol=1e-12)
    # prismatic joint moves the tool along x
    np.testing.assert_allclose(c1[-1] - c0[-1], [0.1, 0.0, 0.0], atol=1e-12)


def test_load_robot_leaves_xla_flags_alone(toy_folder, monkeypatch):
    """``load_robot(kinematics="mjx")`` changes no process-wide state.

    Even where ``XLA_FLAGS`` could still take effect (backend not yet created, simulated),
    loading leaves it as it was and warns about nothing: the legacy emitters MJX wants are
    passed per compilation (``cpu_jit(..., mjx=True)``) or opted into with ``install_mjx``.
    """
    monkeypatch.setattr(_xla, "_backends_initialized", lambda: False)
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    monkeypatch.delenv(_xla.OPT_OUT_ENV, raising=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        robot, _ = load_robot(toy_folder, kinematics="mjx")
    assert isinstance(robot.params, MjxKinematics)
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_enable_fast_math=false"


def test_load_robot_rejects_unknown_kinematics(toy_folder):
    with pytest.raises(ValueError, match="kinematics must be 'chain' or 'mjx'"):
        load_robot(toy_folder, kinematics="pinocchio")


def test_robot_model_of_needs_a_mujoco_robot():
    robot = point_robot()
    with pytest.raises(TypeError, match="not loaded by load_robot"):
        robot_model_of(robot)
    with pytest.raises(TypeError, match="not loaded by load_robot"):
        with_chain_kinematics(robot)


def test_missing_urdf_raises(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_robot(tmp_path)
