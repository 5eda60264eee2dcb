"""Link frames (chomp_jax.robots.frames) against MuJoCo C forward kinematics and Jacobians."""

import dataclasses
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from conftest import SHARED_MBM

import chomp_jax as cj
from chomp_jax.robots import frames
from chomp_jax.robots.mujoco_robot import load_robot

pytestmark = pytest.mark.skipif(not os.path.isdir(SHARED_MBM),
                                reason="MotionBenchMaker data missing")


@pytest.fixture(scope="module", params=["panda", "baxter"])
def loaded(request):
    return load_robot(os.path.join(SHARED_MBM, request.param))


def mujoco_fk(host, q):
    d = mujoco.MjData(host.mj_model)
    d.qpos[:] = host.qpos(np.asarray(q, np.float64))
    mujoco.mj_kinematics(host.mj_model, d)
    return d


def random_q(host, n, seed):
    return np.random.default_rng(seed).uniform(host.lower, host.upper, (n, host.dof))


def test_every_link_matches_mujoco_c(loaded):
    robot, host = loaded
    qs = random_q(host, 6, 0)
    pos, rot = jax.jit(lambda q: cj.link_poses(robot, q))(jnp.asarray(qs))
    assert pos.shape == (6, host.mj_model.nbody, 3)
    assert frames.link_tree(robot).names == tuple(host.mj_model.body(b).name
                                                  for b in range(host.mj_model.nbody))
    for i, q in enumerate(qs):
        d = mujoco_fk(host, q)
        np.testing.assert_allclose(pos[i], d.xpos, atol=1e-9)
        np.testing.assert_allclose(np.asarray(rot[i]).reshape(-1, 9), d.xmat, atol=1e-9)


def test_link_pose_with_offset_matches_mujoco_c_and_batches(loaded):
    robot, host = loaded
    link = frames.link_names(robot)[-2]  # a leaf of the tree (a finger, a gripper)
    body = host.mj_model.body(link).id
    offset = np.array([0.03, -0.02, 0.1])
    qs = random_q(host, 5, 1)
    fn = jax.jit(lambda q: cj.link_pose(robot, link, q, offset))
    xb, rb = fn(jnp.asarray(qs))  # (5, 3), (5, 3, 3)
    for i, q in enumerate(qs):
        d = mujoco_fk(host, q)
        want = d.xpos[body] + d.xmat[body].reshape(3, 3) @ offset
        np.testing.assert_allclose(xb[i], want, atol=1e-9)
        x1, r1 = fn(jnp.asarray(q))
        np.testing.assert_allclose(x1, xb[i], atol=1e-12)
        np.testing.assert_allclose(r1, rb[i], atol=1e-12)


def test_jacobian_matches_mujoco_c(loaded):
    robot, host = loaded
    m = host.mj_model
    link = frames.link_names(robot)[-2]
    body = m.body(link).id
    offset = np.array([0.0, 0.05, 0.02])
    dof_adr = [int(m.jnt_dofadr[list(m.jnt_qposadr).index(a)]) for a in host.qpos_adr]
    for q in random_q(host, 3, 2):
        jp = jax.jacfwd(lambda x: cj.link_pose(robot, link, x, offset)[0])(jnp.asarray(q))
        jr_mat = jax.jacfwd(lambda x: cj.link_pose(robot, link, x)[1])(jnp.asarray(q))
        _, rot = cj.link_pose(robot, link, jnp.asarray(q))
        # Angular velocity per joint: vee(dR/dq_i R^T).
        w = jnp.einsum("ijk,lj->ilk", jr_mat, rot)  # (3, 3, dof)
        jw = jnp.stack([w[2, 1], w[0, 2], w[1, 0]])
        d = mujoco_fk(host, q)
        mujoco.mj_comPos(m, d)
        point = d.xpos[body] + d.xmat[body].reshape(3, 3) @ offset
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jacp, jacr, point, body)
        np.testing.assert_allclose(jp, jacp[:, dof_adr], atol=1e-9)
        np.testing.assert_allclose(jw, jacr[:, dof_adr], atol=1e-9)


def test_quaternions_follow_mujoco_convention():
    rng = np.random.default_rng(3)
    quats = rng.normal(size=(50, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    # Include the branches of Shepperd's method: near-identity and near-π rotations.
    quats[:4] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [1e-3, 0, 0.6, 0.8]]
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    mats = np.asarray(frames.quat_to_mat(jnp.asarray(quats)))
    for qq, mat in zip(quats, mats, strict=True):
        want = np.zeros(9)
        mujoco.mju_quat2Mat(want, qq)  # MuJoCo: (w, x, y, z)
        np.testing.assert_allclose(mat.reshape(9), want, atol=1e-12)
    back = np.asarray(frames.mat_to_quat(jnp.asarray(mats)))
    sign = np.sign(quats[:, :1]) + (quats[:, :1] == 0)
    np.testing.assert_allclose(back, quats * sign, atol=1e-9)
    assert np.all(back[:, 0] >= 0)
    # Angles between frames agree with the trace formula, and are exact for tiny angles.
    a, b = mats[:25], mats[25:]
    rel = np.einsum("nji,njk->nik", a, b)
    want = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
    np.testing.assert_allclose(frames.rotation_angle(a, b), want, atol=1e-7)
    tiny = np.asarray(frames.quat_to_mat(jnp.asarray([np.cos(5e-9), np.sin(5e-9), 0, 0])))
    assert frames.rotation_angle(tiny, np.eye(3)) == pytest.approx(1e-8, rel=1e-6)


def test_unknown_link_and_robot_kinds():
    robot, _ = load_robot(os.path.join(SHARED_MBM, "panda"))
    with pytest.raises(KeyError, match="panda_hand"):
        cj.link_pose(robot, "no_such_link", jnp.zeros(7))
    # Point robots and planar arms have frames of their own (tests/test_cost_terms.py); a
    # robot of another kind (here a point robot with its own fk) has none.
    with pytest.raises(KeyError, match="'link1', 'link2', 'link3', 'tip'"):
        cj.link_pose(cj.planar_arm(), "link", jnp.zeros(3))
    other = dataclasses.replace(cj.point_robot(2), fk=lambda params, q: q[None])
    with pytest.raises(TypeError, match="load_robot"):
        cj.link_pose(other, "point", jnp.zeros(2))
