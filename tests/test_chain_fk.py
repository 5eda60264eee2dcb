import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from conftest import SHARED_MBM

from chomp_jax import _xla
from chomp_jax.robots.mujoco_robot import load_robot

PANDA = os.path.join(SHARED_MBM, "panda")
pytestmark = pytest.mark.skipif(not os.path.isdir(PANDA), reason="MotionBenchMaker data missing")


@pytest.fixture(scope="module")
def panda():
    return load_robot(PANDA)


def test_chain_fk_matches_mujoco_c(panda):
    robot, host = panda
    m = host.mj_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    fk = jax.jit(robot.sphere_centers)
    for _ in range(20):
        q = rng.uniform(host.lower, host.upper)
        d.qpos[:] = host.qpos(q)
        mujoco.mj_kinematics(m, d)
        ref = d.geom_xpos[list(host.sphere_geom_ids)]
        np.testing.assert_allclose(np.asarray(fk(jnp.asarray(q))), ref, atol=1e-12)


def test_chain_fk_equals_mjx_kinematics_and_gradients(panda):
    robot, _ = panda
    robot_mjx, _ = load_robot(PANDA, kinematics="mjx")
    q = jnp.asarray(np.random.default_rng(1).uniform(-1.0, 0.05, (4, 7)))
    w = jnp.asarray(np.random.default_rng(2).normal(size=(robot.num_spheres, 3)))

    def both(r):
        # Jitted with the library's MJX compile options: eager MJX runs op by op (slow).
        def f(q):
            return r.sphere_centers(q), jax.grad(lambda x: jnp.sum(r.sphere_centers(x) * w))(
                q[0])
        return _xla.cpu_jit(f, mjx=True)(q)

    (c1, g1), (c2, g2) = both(robot), both(robot_mjx)
    np.testing.assert_allclose(c1, c2, atol=1e-12)
    np.testing.assert_allclose(g1, g2, atol=1e-10)


def test_unknown_kinematics_is_an_error():
    with pytest.raises(ValueError, match="kinematics"):
        load_robot(PANDA, kinematics="pinocchio")


# A tree that exercises every case of the composition: two branches from a fixed base, hinge
# anchors away from the body origin, oblique (and unnormalised: MuJoCo normalises) axes, a
# slide, bodies with two joints (slide then hinge, hinge then slide), a fixed body between
# moving ones, and a joint left out of the configuration (held at its reference).
TREE_XML = """
<mujoco>
  <compiler angle="radian"/>
  <worldbody>
    <body name="base" pos="0.1 -0.2 0.3" quat="0.9 0.1 0.3 -0.2">
      <body name="a1" pos="0 0 0.2">
        <joint name="j1" type="hinge" axis="0.3 -1 2" pos="0.05 0.02 -0.1" ref="0.4"/>
        <geom type="sphere" size="0.05" pos="0.1 0 0"/>
        <body name="fixed" pos="0.3 0 0" euler="0.3 0.2 0.1">
          <body name="a2" pos="0 0.1 0">
            <joint name="j2" type="slide" axis="1 1 0"/>
            <joint name="j3" type="hinge" axis="0 0 1" pos="0 0.1 0"/>
            <geom type="sphere" size="0.04" pos="0 0 0.2"/>
            <geom type="sphere" size="0.03" pos="0.1 -0.1 0"/>
          </body>
        </body>
      </body>
      <body name="b1" pos="0 0.3 0" euler="1 0 0.5">
        <joint name="held" type="hinge" axis="1 0 0" ref="0.2"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.1 0.1 0.1"/>
        <body name="b2" pos="0.2 0 0">
          <joint name="j4" type="hinge" axis="-1 0.5 0.2" pos="0 0 0.05"/>
          <joint name="j5" type="slide" axis="0 1 1"/>
          <geom type="sphere" size="0.05" pos="0 0.2 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_chain_fk_matches_mujoco_c_on_a_tree_with_anchors_slides_and_held_joints():
    from chomp_jax.robots.chain import chain_fk, chain_params

    m = mujoco.MjModel.from_xml_string(TREE_XML)
    d = mujoco.MjData(m)
    names = ("j1", "j2", "j3", "j4", "j5")
    adr = [int(m.joint(n).qposadr[0]) for n in names]
    geoms = list(range(m.ngeom))
    params = chain_params(m, geoms, adr, dtype=jnp.float64)
    fk = jax.jit(lambda q: chain_fk(params, q))
    rng = np.random.default_rng(3)

    def mujoco_c(q):
        d.qpos[:] = m.qpos0
        d.qpos[adr] = q
        mujoco.mj_kinematics(m, d)
        return d.geom_xpos.copy()

    for _ in range(10):
        q = rng.uniform(-2.0, 2.0, 5)
        np.testing.assert_allclose(np.asarray(fk(jnp.asarray(q))), mujoco_c(q), atol=1e-12)
        # Derivatives against central differences of MuJoCo C.
        jac = np.asarray(jax.jacfwd(fk)(jnp.asarray(q)))
        h = 1e-6
        num = np.stack([(mujoco_c(q + h * e) - mujoco_c(q - h * e)) / (2 * h)
                        for e in np.eye(5)], axis=-1)
        np.testing.assert_allclose(jac, num, atol=1e-8)
