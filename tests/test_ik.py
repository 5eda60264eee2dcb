"""Batched IK and planning to a pose, checked by MuJoCo C (forward kinematics, collisions)."""

import functools
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from conftest import SHARED_MBM

import chomp_jax as cj
from chomp_jax.collision.check import check_trajectory_mujoco
from chomp_jax.problems.mbm import load_scene_folder, pad_problems
from chomp_jax.robots.mujoco_robot import load_robot

PANDA = os.path.join(SHARED_MBM, "panda")
pytestmark = pytest.mark.skipif(not os.path.isdir(PANDA), reason="MotionBenchMaker data missing")

LINK = "panda_hand"
OPTS = dict(num_seeds=16, num_solutions=3)
UNREACHABLE = 4  # index of the unreachable goal in the batch
OFFSET = 3  # index of the goal with a tool offset
IK_ONE = jax.jit(functools.partial(cj.ik, **OPTS))  # one compile for every unbatched call


@pytest.fixture(scope="module")
def panda():
    robot, model = load_robot(PANDA)
    problems = pad_problems(load_scene_folder(os.path.join(PANDA, "box"), robot, limit=2))
    return robot, model, problems


def mujoco_pose(model, q, offset=None):
    offset = np.zeros(3) if offset is None else offset
    d = mujoco.MjData(model.mj_model)
    d.qpos[:] = model.qpos(np.asarray(q, np.float64))
    mujoco.mj_kinematics(model.mj_model, d)
    body = model.mj_model.body(LINK).id
    rot = d.xmat[body].reshape(3, 3)
    return d.xpos[body] + rot @ offset, rot


def mujoco_errors(model, goal, q):
    """Position / orientation error of q against one (unbatched) goal, by MuJoCo C."""
    x, rot = mujoco_pose(model, q, np.asarray(goal.offset))
    want = np.zeros(9)
    mujoco.mju_quat2Mat(want, np.asarray(goal.orientation, np.float64))
    rel = want.reshape(3, 3).T @ rot
    angle = np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1))
    return np.linalg.norm(x - np.asarray(goal.position)), angle


def take(tree, i):
    return jax.tree.map(lambda a: a[i], tree)


@pytest.fixture(scope="module")
def batch(panda):
    """Five goals in the box scene: 4 reachable (FK of valid configurations; the last with a
    tool offset) and one 3 m away; IK vmapped over them in one call."""
    robot, model, problems = panda
    world = problems[0].world
    rng = np.random.default_rng(0)
    qs = []
    while len(qs) < 4:  # valid configurations per MuJoCo C: reachable, collision-free poses
        q = rng.uniform(model.lower, model.upper)
        if check_trajectory_mujoco(model, world, q)["valid"]:
            qs.append(q)
    offsets = np.zeros((5, 3))
    offsets[OFFSET] = [0.0, 0.02, 0.1]
    goals = cj.pose_goal_from_q(robot, LINK, jnp.asarray(np.stack(qs + [qs[0]])), offsets)
    goals = cj.PoseGoal.make(LINK, goals.position.at[UNREACHABLE].set(jnp.array([3.0, 0, 0.5])),
                             goals.orientation, offset=goals.offset)
    fn = jax.jit(jax.vmap(functools.partial(cj.ik, **OPTS), in_axes=(None, 0, None)))
    return goals, fn(problems[0], goals, jax.random.key(0))


def test_solutions_reach_the_pose_in_limits_and_collision_free_by_mujoco_c(panda, batch):
    robot, model, problems = panda
    goals, res = batch
    reachable = [i for i in range(5) if i != UNREACHABLE]
    assert np.all(np.asarray(res.success)[reachable])
    pos_errs, ori_errs = [], []
    for i in reachable:
        goal, sol = take(goals, i), take(res, i)
        valid = np.flatnonzero(np.asarray(sol.valid))
        assert int(sol.num_valid) == len(valid) >= 1
        assert np.all(np.asarray(sol.status)[valid] == cj.IKStatus.SUCCESS)
        for k in valid:
            q = np.asarray(sol.q[k])
            pe, oe = mujoco_errors(model, goal, q)
            assert pe <= float(goal.position_tolerance) and oe <= float(goal.orientation_tolerance)
            assert pe == pytest.approx(float(sol.position_error[k]), abs=1e-9)
            assert check_trajectory_mujoco(model, problems[0].world, q)["valid"]  # limits too
            pos_errs.append(pe)
            ori_errs.append(oe)
        # Distinct: valid solutions differ by more than min_separation (0.1 rad).
        for a in valid:
            for b in valid[valid > a]:
                assert np.max(np.abs(np.asarray(sol.q[a] - sol.q[b]))) > 0.1
    assert np.median(pos_errs) < 1e-4 and np.median(ori_errs) < 1e-3


def test_collision_flags_agree_with_mujoco_c(panda, batch):
    _, model, problems = panda
    goals, res = batch
    q = np.asarray(res.q).reshape(-1, 7)
    free = np.asarray(res.collision_free).reshape(-1)
    margin = np.abs(np.asarray(res.min_distance).reshape(-1)) > 1e-6
    assert free.any() and not free.all()  # both answers are checked (the far goal collides)
    for qq, f, m in zip(q, free, margin, strict=True):
        check = check_trajectory_mujoco(model, problems[0].world, qq)
        if m:
            assert f == (check["world_ok"] and check["self_ok"])


def test_unreachable_pose_is_never_a_success(batch):
    goals, res = batch
    sol = take(res, UNREACHABLE)
    assert not bool(sol.success) and int(sol.num_valid) == 0
    assert not np.any(np.asarray(sol.valid))
    assert np.all(np.asarray(sol.status) == cj.IKStatus.NOT_REACHED)
    assert np.all(np.asarray(sol.position_error) > 1.0)  # the arm reaches about 0.9 m


def test_vmap_over_poses_equals_a_loop(panda, batch):
    _, _, problems = panda
    goals, res = batch
    for i in (0, OFFSET, UNREACHABLE):
        single = IK_ONE(problems[0], take(goals, i), jax.random.key(0))
        for a, b in zip(single, take(res, i), strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-9)


def test_pose_goal_conventions(panda):
    robot, model, _ = panda
    q = np.asarray(jnp.asarray(model.lower + model.upper) / 2)
    goal = cj.pose_goal_from_q(robot, LINK, q)
    x, rot = mujoco_pose(model, q)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(9))
    np.testing.assert_allclose(goal.position, x, atol=1e-12)
    np.testing.assert_allclose(goal.orientation, quat * np.sign(quat[0]), atol=1e-12)  # wxyz
    ros = cj.PoseGoal.from_xyzw(LINK, x, np.r_[quat[1:], quat[:1]])
    np.testing.assert_allclose(ros.orientation, goal.orientation, atol=1e-12)
    pe, oe = cj.pose_error(robot, goal, jnp.asarray(q))
    assert float(pe) < 1e-12 and float(oe) < 1e-7
    leaves, tree = jax.tree_util.tree_flatten(goal)
    assert len(leaves) == 5 and LINK in str(tree)  # the link is static metadata
