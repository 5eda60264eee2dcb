"""MotionBenchMaker Panda problems with pose goals: IK, then planning to the IK solutions.

Every request's joint goal becomes a hand pose goal (forward kinematics of ``--link`` at the
joint goal, tolerance ``--position-tolerance`` m / ``--orientation-tolerance`` rad); the
planner never sees the joint goal. Per problem it runs, each jitted once:

* ``chomp_jax.ik`` alone (timed: "IK time"),
* ``chomp_jax.solve`` on the problem with the pose goal (IK, then the IK solutions as
  joint-goal solves: ``--strategy`` sequential, the default, or batch; 16 seeds and default
  seeding as ``configs/mbm_panda.yaml``; timed: "total"),
* the request's joint-goal ``chomp_jax.solve`` (the baseline: same planner and options)
  unless ``--no-baseline``, right after the pose solve of the same problem, so both see the
  same machine load,

and confirms every success independently: MuJoCo C ``mj_kinematics`` of the last waypoint
for the pose, ``check_trajectory_mujoco`` on the trajectory densified to 0.005 rad for
collisions and limits (the natural spline through the waypoints, the curve ``solve``
checks). Prints one row per scene (times are medians over the problems after
the first, whose call compiles; the compile column is the first call of the three functions,
once for all scenes).

    python experiments/pose_goals.py --limit 10

``--random-poses N`` instead times IK alone on N reachable poses of the robot without
obstacles (forward kinematics of uniform random configurations that MuJoCo C finds free of
self collision), all in one vmapped call, with and without the collision terms, and
confirms each solution by MuJoCo C (pose, limits, self collision):

    python experiments/pose_goals.py --random-poses 200
    python experiments/pose_goals.py --random-poses 100 --robot baxter --link left_gripper
"""

from __future__ import annotations

import argparse
import functools
import time

import jax
import mujoco
import numpy as np

import chomp_jax as cj
from chomp_jax.collision.check import check_trajectory_mujoco, densify_path
from chomp_jax.data import mbm_root
from chomp_jax.geometry.build import empty_world
from chomp_jax.problems.mbm import load_scene_folder, pad_problems
from chomp_jax.robots.mujoco_robot import load_robot

SCENES = ("box", "bookshelf_small", "table_pick")


def mujoco_pose_error(model, link, q, position, quat_wxyz):
    """Position / orientation error of ``link`` at ``q`` by MuJoCo C forward kinematics."""
    data = mujoco.MjData(model.mj_model)
    data.qpos[:] = model.qpos(np.asarray(q, np.float64))
    mujoco.mj_kinematics(model.mj_model, data)
    body = model.mj_model.body(link).id
    goal_rot = np.zeros(9)
    mujoco.mju_quat2Mat(goal_rot, np.asarray(quat_wxyz, np.float64))
    rel = goal_rot.reshape(3, 3).T @ data.xmat[body].reshape(3, 3)
    angle = float(np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)))
    return float(np.linalg.norm(data.xpos[body] - np.asarray(position))), angle


def random_poses(args, robot, model) -> int:
    """IK on random reachable poses in one vmapped call, with and without collisions."""
    world = empty_world()
    rng = np.random.default_rng(0)
    qs = []
    while len(qs) < args.random_poses:
        q = rng.uniform(model.lower, model.upper)
        if check_trajectory_mujoco(model, world, q)["valid"]:
            qs.append(q)
    goals = cj.pose_goal_from_q(robot, args.link, jax.numpy.asarray(np.stack(qs)), None,
                                args.position_tolerance, args.orientation_tolerance)
    problem = cj.Problem(robot, empty_world(), jax.numpy.asarray(qs[0]),
                         jax.numpy.asarray(qs[0]))
    print(f"IK, {args.random_poses} random reachable poses of {args.link} ({model.name}), "
          f"{args.ik_seeds} seeds each, one vmapped call; {jax.numpy.result_type(float)}")
    print("| collision terms | success | confirmed (MuJoCo C) | median pos. err (mm) | "
          "median ori. err (mrad) | median valid solutions | time (s) | compile (s) |")
    print("|---" * 8 + "|")
    for collision in (False, True):
        fn = jax.jit(jax.vmap(functools.partial(
            cj.ik, num_seeds=args.ik_seeds, num_solutions=args.num_goals,
            include_start=False, collision=collision), in_axes=(None, 0, None)))
        t = time.perf_counter()
        jax.block_until_ready(fn(problem, goals, jax.random.key(1)))
        first = time.perf_counter() - t
        t = time.perf_counter()
        res = jax.block_until_ready(fn(problem, goals, jax.random.key(0)))
        elapsed = time.perf_counter() - t
        ok = np.asarray(res.success)
        confirmed = 0
        for i in np.flatnonzero(ok):
            q = np.asarray(res.q[i, 0], np.float64)
            goal_i = jax.tree.map(lambda a, i=i: a[i], goals)
            pe, oe = mujoco_pose_error(model, args.link, q, goal_i.position, goal_i.orientation)
            check = check_trajectory_mujoco(model, world, q)
            confirmed += (pe <= args.position_tolerance and oe <= args.orientation_tolerance
                          and check["limits_ok"] and (check["self_ok"] or not collision))
        pe = np.asarray(res.position_error[:, 0])[ok]
        oe = np.asarray(res.orientation_error[:, 0])[ok]
        print(f"| {'on' if collision else 'off'} | {ok.sum()} / {ok.size} | {confirmed} | "
              f"{np.median(pe) * 1e3:.2g} | {np.median(oe) * 1e3:.2g} | "
              f"{np.median(np.asarray(res.num_valid)):.0f} | {elapsed:.2f} | "
              f"{first - elapsed:.1f} |", flush=True)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, default=10, help="problems per scene")
    parser.add_argument("--scenes", nargs="+", default=list(SCENES))
    parser.add_argument("--link", default="panda_hand")
    parser.add_argument("--position-tolerance", type=float, default=1e-3)
    parser.add_argument("--orientation-tolerance", type=float, default=1e-2)
    parser.add_argument("--num-goals", type=int, default=4, help="IK solutions planned to")
    parser.add_argument("--seeds-per-goal", type=int, default=16, help="solve seeds per goal")
    parser.add_argument("--ik-seeds", type=int, default=32)
    parser.add_argument("--strategy", default="sequential", choices=("sequential", "batch"))
    parser.add_argument("--seeding", default=None,
                        help="seeding of the solves (default: solve's, auto)")
    parser.add_argument("--no-baseline", action="store_true")
    parser.add_argument("--random-poses", type=int, default=0,
                        help="time IK alone on this many random reachable poses")
    parser.add_argument("--robot", default="panda", help="robot folder (--random-poses)")
    args = parser.parse_args(argv)

    robot, model = load_robot(mbm_root() / args.robot)
    if args.random_poses:
        return random_poses(args, robot, model)
    planner = cj.Chomp(obstacle_weight=1000.0, clearance=0.1, max_update=0.1,
                       num_iterations=200)
    ik_options = dict(num_seeds=args.ik_seeds, num_solutions=args.num_goals)
    ik_fn = jax.jit(functools.partial(cj.ik, **ik_options))
    seeding = {} if args.seeding is None else dict(seeding=args.seeding)
    plan_fn = jax.jit(functools.partial(
        cj.solve, num_goals=args.num_goals, ik_options=(("num_seeds", args.ik_seeds),),
        num_waypoints=32, num_seeds=args.seeds_per_goal, goal_strategy=args.strategy,
        **seeding))
    joint_fn = cj.jit_solve(num_waypoints=32, num_seeds=args.seeds_per_goal, **seeding)

    print(f"pose goals on {args.link}, tolerance {args.position_tolerance * 1e3:g} mm / "
          f"{args.orientation_tolerance:g} rad; {args.num_goals} IK goals x "
          f"{args.seeds_per_goal} seeds, strategy {args.strategy}, seeding "
          f"{args.seeding or 'auto'}; "
          f"{jax.devices()[0].platform}, {jax.numpy.result_type(float)}")
    header = ("| scene | problems | IK valid | pose success | confirmed (MuJoCo C) | "
              "median pos. err (mm) | median ori. err (mrad) | median IK (s) | "
              "median total (s) | joint-goal success | median joint-goal (s) | "
              "pose / joint median | compile (s) |")
    print(header)
    print("|---" * 13 + "|")
    # One padding for every scene: one compilation of each function for all of them.
    loaded = pad_problems([p for scene in args.scenes for p in load_scene_folder(
        mbm_root() / "panda" / scene, robot, limit=args.limit)])
    compile_s = 0.0
    for scene in args.scenes:
        problems = [p for p in loaded if p.name.split("/")[0] == scene]
        rows = []
        for i, p in enumerate(problems):
            goal = cj.pose_goal_from_q(robot, args.link, p.goal, None,
                                       args.position_tolerance, args.orientation_tolerance)
            key = jax.random.key(i)
            t = time.perf_counter()
            sol = jax.block_until_ready(ik_fn(p, goal, key))
            t_ik = time.perf_counter() - t
            t = time.perf_counter()
            posed = cj.Problem(p.robot, p.world, p.start, goal, name=p.name)
            out = jax.block_until_ready(plan_fn(posed, planner, key))
            t_plan = time.perf_counter() - t
            t_joint, joint_ok = np.nan, False
            if not args.no_baseline:
                t = time.perf_counter()
                res = jax.block_until_ready(joint_fn(p, planner, key))
                t_joint, joint_ok = time.perf_counter() - t, bool(res.success)
            if i == 0 and scene == args.scenes[0]:
                compile_s = t_ik + t_plan + (0.0 if args.no_baseline else t_joint)
            confirmed = False
            if bool(out.success):
                traj = np.asarray(out.trajectory, np.float64)
                pe, oe = mujoco_pose_error(model, args.link, traj[-1], goal.position,
                                           goal.orientation)
                check = check_trajectory_mujoco(model, jax.tree.map(np.asarray, p.world),
                                                densify_path(traj, 0.005, "spline"))
                confirmed = (pe <= args.position_tolerance and
                             oe <= args.orientation_tolerance and bool(check["valid"]))
            rows.append(dict(ik=bool(sol.success), ok=bool(out.success), confirmed=confirmed,
                             pe=float(out.position_error), oe=float(out.orientation_error),
                             t_ik=t_ik, t_plan=t_plan, t_joint=t_joint, joint_ok=joint_ok))
        later = (rows[1:] if scene == args.scenes[0] else rows) or rows
        ok = [r for r in rows if r["ok"]]
        med = lambda key, rs=later: float(np.median([r[key] for r in rs]))  # noqa: E731
        pe = np.median([r["pe"] for r in ok]) * 1e3 if ok else np.nan
        oe = np.median([r["oe"] for r in ok]) * 1e3 if ok else np.nan
        n = len(rows)
        print(f"| {scene} | {n} | {sum(r['ik'] for r in rows)} | {len(ok)} | "
              f"{sum(r['confirmed'] for r in rows)} | {pe:.2g} | {oe:.2g} | "
              f"{med('t_ik'):.3f} | {med('t_plan'):.3f} | "
              f"{'-' if args.no_baseline else sum(r['joint_ok'] for r in rows)} | "
              f"{med('t_joint'):.3f} | {med('t_plan') / med('t_joint'):.2f} | "
              f"{f'{compile_s:.1f}' if scene == args.scenes[0] else '-'} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
