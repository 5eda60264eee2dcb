"""Goal kinds of a Problem (joint set, pose) through ``solve``, the MBM loader and the CLI.

References are independent of the solver: MuJoCo C forward kinematics and collision
checks (``check_trajectory_mujoco`` on the densified spline), exact equality with the set's
goals, a Python loop over problems for ``vmap``, and hand-written MoveIt request files.
The robot is the tiny spherized slider (two prismatic joints carrying a 5 cm sphere,
``tiny_mbm``): it compiles in seconds; the Panda covers a two-link IK goal.
"""

from __future__ import annotations

import functools
import inspect
import json
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
import tiny_mbm
from conftest import SHARED_MBM

import chomp_jax as cj
from chomp_jax.app import cli
from chomp_jax.collision.check import check_trajectory_mujoco, densify_path
from chomp_jax.goals.ik import IK_OPTIONS
from chomp_jax.problems.mbm import load_problem, request_pose_goal
from chomp_jax.problems.problem import problem_axes, stack_problems
from chomp_jax.robots.mujoco_robot import load_robot
from chomp_jax.solver.validate import validate_options, validate_problem

PLANNER = cj.Chomp(obstacle_weight=1000.0, clearance=0.05, max_update=0.1, num_iterations=60)
OPTS = dict(num_waypoints=16, num_seeds=2, check_points=128, seeding="local")
POSE_OPTS = dict(num_goals=2, ik_options=(("num_seeds", 8),), **OPTS)
# One compiled pose solve shared by the tests below (the suite is compile-bound).
solve_pose = jax.jit(functools.partial(cj.solve, **POSE_OPTS))


@pytest.fixture(scope="module")
def slider(tmp_path_factory):
    root = tmp_path_factory.mktemp("goal_kinds")
    cfg = tiny_mbm.write_setup(root, 2)
    robot, model = load_robot(root / "robot")
    scenes = root / "scenes" / "tiny"
    problems = [load_problem(scenes / f"scene{i:04d}.yaml", scenes / f"request{i:04d}.yaml",
                             robot, f"tiny/{i:04d}") for i in (1, 2)]
    return root, cfg, robot, model, problems


def mujoco_tool(model, q):
    """Tool position by MuJoCo C forward kinematics."""
    data = mujoco.MjData(model.mj_model)
    data.qpos[:] = model.qpos(np.asarray(q, np.float64))
    mujoco.mj_kinematics(model.mj_model, data)
    return data.xpos[model.mj_model.body("tool").id].copy()


def valid_by_mujoco(model, world, traj):
    # The natural spline through the waypoints: the curve solve checks (curve="spline").
    dense = densify_path(np.asarray(traj, np.float64), 0.005, "spline")
    return check_trajectory_mujoco(model, world, dense)["valid"]


def with_goal(problem, goal):
    return cj.Problem(problem.robot, problem.world, problem.start, goal, name=problem.name)


def test_goal_kind_is_static_by_type(slider):
    *_, problems = slider
    p = problems[0]
    assert cj.goal_kind(p.goal) == "joint"
    assert cj.goal_kind(cj.JointGoalSet.make(np.stack([p.goal, p.goal]))) == "joint_set"
    goal = cj.PoseGoal.make("tool", [1.0, 0.0, 0.0])
    assert cj.goal_kind(goal) == "pose" and cj.goal_kind((goal, goal)) == "pose"


def test_pose_goal_reaches_the_pose_by_mujoco_c(slider):
    _, _, robot, model, problems = slider
    p = problems[0]
    target = np.array([1.0, -0.3, 0.0])
    goal = cj.PoseGoal.make("tool", target, position_tolerance=1e-3)  # position only
    solve = solve_pose  # the default strategy, sequential (batch: the joint-set tests)
    r = solve(with_goal(p, goal), PLANNER, jax.random.key(0))
    assert bool(r.success) and cj.status_name(int(r.status)) == "success"
    traj = np.asarray(r.trajectory)
    np.testing.assert_array_equal(traj[0], np.asarray(p.start))
    err = np.linalg.norm(mujoco_tool(model, traj[-1]) - target)
    assert err <= 1e-3 and float(r.position_error) == pytest.approx(err, abs=1e-6)
    assert 0 <= int(r.goal_index) < 2
    assert valid_by_mujoco(model, p.world, traj)
    # The same compiled solve on a pose outside the joint limits (|x| <= 2): no IK solution.
    far = cj.PoseGoal.make("tool", [3.0, 0.0, 0.0])
    r = solve(with_goal(p, far), PLANNER, jax.random.key(0))
    assert not bool(r.success) and cj.status_name(int(r.status)) == "no_ik_solution"


def test_joint_goal_set_reaches_a_free_member(slider):
    _, _, robot, model, problems = slider
    p = problems[0]
    # Members: inside the obstacle (a ball of 0.3 m at the origin), a free goal, padding.
    blocked = np.array([0.0, 0.0])
    free = np.asarray(p.goal)
    goals = cj.JointGoalSet.make(np.stack([blocked, free]), pad_to=3)
    assert np.asarray(goals.valid).tolist() == [True, True, False]
    solve = jax.jit(functools.partial(cj.solve, **OPTS))
    r = solve(with_goal(p, goals), PLANNER, jax.random.key(1))
    assert bool(r.success) and int(r.goal_index) == 1
    traj = np.asarray(r.trajectory)
    np.testing.assert_array_equal(traj[-1], free)  # exactly the member, never moved
    assert valid_by_mujoco(model, p.world, traj)
    assert r.position_error is None  # no pose: no pose error
    # Only the blocked member: never a success; the reason is the blocked goal.
    only = cj.JointGoalSet.make(blocked[None], pad_to=3)
    r = solve(with_goal(p, only), PLANNER, jax.random.key(1))
    assert not bool(r.success)
    assert cj.status_name(int(r.status)) == "infeasible_endpoints"


def test_batch_strategy_keeps_the_cheapest_success(slider):
    *_, problems = slider
    p = problems[0]
    near = np.asarray(p.goal)
    far = near + np.array([0.0, 1.2])
    goals = cj.JointGoalSet.make(np.stack([far, near]))
    solve = jax.jit(functools.partial(cj.solve, goal_strategy="batch", **OPTS))
    r = solve(with_goal(p, goals), PLANNER, jax.random.key(2))
    assert bool(r.success)
    # Reference: each member alone, with the key the batch gives it.
    single = jax.jit(functools.partial(cj.solve, **OPTS))
    keys = jax.random.split(jax.random.split(jax.random.key(2))[1], 2)
    costs = [float(single(with_goal(p, jnp.asarray(g)), PLANNER, k).cost)
             for g, k in zip(np.stack([far, near]), keys, strict=True)]
    assert int(r.goal_index) == int(np.argmin(costs))
    assert float(r.cost) == pytest.approx(min(costs), rel=1e-5)


def test_vmap_over_pose_problems_equals_a_loop(slider):
    *_, problems = slider
    goals = [cj.PoseGoal.make("tool", [1.0, y, 0.0]) for y in (-0.2, 0.25)]
    posed = [with_goal(p, g) for p, g in zip(problems, goals, strict=True)]
    stacked = stack_problems(posed)
    solve = functools.partial(cj.solve, **POSE_OPTS)
    keys = jax.random.split(jax.random.key(3), 2)
    batched = jax.jit(jax.vmap(solve, in_axes=(problem_axes(stacked), None, 0)))(
        stacked, PLANNER, keys)
    for i, p in enumerate(posed):
        r = solve_pose(p, PLANNER, keys[i])
        np.testing.assert_allclose(np.asarray(batched.trajectory[i]), np.asarray(r.trajectory),
                                   atol=1e-5)
        assert bool(batched.success[i]) == bool(r.success)
        assert int(batched.goal_index[i]) == int(r.goal_index)


def test_bad_goals_are_one_line_errors(slider):
    *_, problems = slider
    p = problems[0]
    with pytest.raises(ValueError, match="'hand' is not a link of robot"):
        validate_problem(with_goal(p, cj.PoseGoal.make("hand", [1.0, 0.0, 0.0])))
    none = cj.JointGoalSet(q=jnp.stack([p.goal]), valid=jnp.array([False]))
    with pytest.raises(ValueError, match="no valid goal"):
        validate_problem(with_goal(p, none))
    with pytest.raises(ValueError, match="differ in kind"):
        stack_problems([p, with_goal(problems[1], cj.PoseGoal.make("tool", [1.0, 0.0, 0.0]))])
    with pytest.raises(ValueError, match="goal_strategy must be one of"):
        validate_options(goal_strategy="greedy")
    with pytest.raises(ValueError, match=r"ik_options: unknown option\(s\) \['seeds'\]"):
        validate_options(ik_options=dict(seeds=4))
    # The accepted IK options are exactly ik's keyword options but the one solve sets.
    params = set(inspect.signature(cj.ik).parameters) - {"problem", "goal", "key"}
    assert IK_OPTIONS == params - {"num_solutions"}


POSE_REQUEST = """start_state:
  joint_state: {name: [x, y], position: [-1.0, 0.1]}
goal_constraints:
  - position_constraints:
      - link_name: tool
        target_point_offset: {x: 0.0, y: 0.0, z: 0.0}
        constraint_region:
          primitives: [{type: 1, dimensions: [0.004, 0.002, 0.006]}]
          primitive_poses: [{position: {x: 1.0, y: -0.2, z: 0.0},
                             orientation: {x: 0, y: 0, z: 0, w: 1}}]
    orientation_constraints:
      - link_name: tool
        orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
        absolute_x_axis_tolerance: 0.05
        absolute_y_axis_tolerance: 0.02
        absolute_z_axis_tolerance: 0.1
"""


def test_moveit_pose_constraints_are_read_as_a_pose_goal(slider, tmp_path):
    root, _, robot, _, _ = slider
    req = tmp_path / "request0001.yaml"
    req.write_text(POSE_REQUEST)
    (goal,) = request_pose_goal(req)
    assert goal.link == "tool"
    np.testing.assert_allclose(goal.position, [1.0, -0.2, 0.0])
    assert float(goal.position_tolerance) == pytest.approx(0.001)  # smallest half side
    assert float(goal.orientation_tolerance) == pytest.approx(0.02)  # smallest axis
    np.testing.assert_allclose(goal.orientation, [1.0, 0.0, 0.0, 0.0])  # (w, x, y, z)
    p = load_problem(root / "scenes" / "tiny" / "scene0001.yaml", req, robot)
    assert cj.goal_kind(p.goal) == "pose"
    np.testing.assert_allclose(p.start, [-1.0, 0.1])
    bad = tmp_path / "request0002.yaml"
    bad.write_text(POSE_REQUEST.replace("type: 1,", "type: 3,"))
    with pytest.raises(ValueError, match=r"request0002.yaml.*position_constraints\[0\]"):
        request_pose_goal(bad)


def test_cli_run_with_pose_goals(slider, tmp_path, capsys):
    _, cfg, *_ = slider
    out = tmp_path / "run"
    # The slider's folder has no SRDF, so no end effector: a one-line config error.
    code = cli.main(["run", str(cfg), "--set", "problems.goal=pose", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "robot.ee_link" in err and len(err.strip().splitlines()) == 1
    code = cli.main(["run", str(cfg), "--set", "problems.goal=pose", "--set",
                     "robot.ee_link=tool", "--set", "problems.position_tolerance=0.002",
                     "--set", "solve_options.seeding=local", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    records = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(records) == 2
    for rec in records:
        assert rec["success"] and rec["position_error"] <= 0.002
        assert rec["goal_index"] >= 0 and "orientation_error" in rec
    summary = (out / "summary.md").read_text()
    assert "## Pose goals" in summary and "median position error" in summary


@pytest.mark.skipif(not os.path.isdir(os.path.join(SHARED_MBM, "panda")),
                    reason="MotionBenchMaker data missing")
def test_two_link_ik_on_the_panda_by_mujoco_c():
    robot, model = load_robot(os.path.join(SHARED_MBM, "panda"))
    q = np.array([0.3, -0.4, 0.2, -2.0, 0.1, 1.8, 0.6])
    goals = tuple(cj.pose_goal_from_q(robot, link, jnp.asarray(q, jnp.float32))
                  for link in ("panda_hand", "panda_link4"))
    sol = jax.jit(functools.partial(cj.ik, num_seeds=16, num_solutions=2, collision=False))(
        robot, goals, jax.random.key(0))
    assert bool(sol.success)
    data = mujoco.MjData(model.mj_model)
    for k in np.flatnonzero(np.asarray(sol.valid)):
        for g in goals:
            data.qpos[:] = model.qpos(np.asarray(sol.q[k], np.float64))
            mujoco.mj_kinematics(model.mj_model, data)
            b = model.mj_model.body(g.link).id
            assert np.linalg.norm(data.xpos[b] - np.asarray(g.position)) <= 1e-3
            rot = np.asarray(g.rotation, np.float64)
            cos = (np.trace(rot.T @ data.xmat[b].reshape(3, 3)) - 1.0) / 2.0
            assert np.arccos(np.clip(cos, -1, 1)) <= 1e-2


def test_plan_to_pose_keeps_the_ik_result_and_slot_outcomes(slider):
    """``plan_to_pose`` (sequential): the chosen slot, each slot's outcome, the IK result.

    (IK over stacked problems under ``vmap`` is covered by the vmap test above, whose pose
    solve runs the IK per problem.)
    """
    _, _, robot, model, problems = slider
    p = problems[1]
    target = np.array([1.0, 0.3, 0.0])
    goal = cj.PoseGoal.make("tool", target, position_tolerance=1e-3)
    plan = jax.jit(functools.partial(cj.plan_to_pose, num_goals=2, strategy="sequential",
                                     ik_options=dict(num_seeds=8), **OPTS))
    out = plan(p, goal, PLANNER, jax.random.key(4))
    assert bool(out.success) and int(out.status) == cj.PoseStatus.SUCCESS
    assert int(out.goal_index) == 0  # valid IK slots come first
    # Two prismatic joints: one IK solution; the second slot is a duplicate, never planned.
    assert np.asarray(out.ik.valid).tolist() == [True, False] and int(out.ik.num_valid) == 1
    assert np.asarray(out.goal_success).tolist() == [True, False]
    assert np.isinf(float(out.goal_cost[1]))
    traj = np.asarray(out.result.trajectory)
    np.testing.assert_allclose(traj[-1], np.asarray(out.ik.q[0]), atol=0)
    err = np.linalg.norm(mujoco_tool(model, traj[-1]) - target)
    assert err <= 1e-3 and float(out.position_error) == pytest.approx(err, abs=1e-6)
    assert valid_by_mujoco(model, p.world, traj)
    far = cj.PoseGoal.make("tool", [3.0, 0.0, 0.0])
    out = plan(p, far, PLANNER, jax.random.key(4))
    assert not bool(out.success) and int(out.status) == cj.PoseStatus.NO_IK_SOLUTION
    assert not np.any(np.asarray(out.goal_success))
    with pytest.raises(ValueError, match="strategy"):
        cj.plan_to_pose(p, goal, PLANNER, jax.random.key(0), strategy="greedy")
