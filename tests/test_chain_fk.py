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
