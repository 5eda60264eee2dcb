"""``seeding="auto"`` (the default) against ``seeding="local"`` on MotionBenchMaker scenes.

For every problem of the given scenes, both settings solve it with CHOMP's defaults (T = 32,
8 seeds, as ``configs/mbm_panda.yaml``), one compiled function each, the two calls
interleaved problem by problem so that machine load weighs on both alike. Every success of
either is confirmed independently by MuJoCo C (``check_trajectory_mujoco`` on the spline
through the waypoints that solve checks, sampled at most 0.005 rad per joint apart). Prints
one table row per scene and setting: solved,
confirmed, median and p95 time per problem after compilation, the share of problems that ran
the global stage, compile time, and the smoothness ∫‖q''‖² of the solved trajectories
(finite differences on s ∈ [0, 1]).

    python experiments/seeding_compare.py --robot panda box bookshelf_small bookshelf_tall
    python experiments/seeding_compare.py --robot baxter --limit 20 bookshelf_small_baxter
"""

from __future__ import annotations

import argparse
import json
import time
from functools import partial

import jax
import numpy as np

from chomp_jax import Chomp, runtime, solve
from chomp_jax.collision.check import check_trajectory_mujoco, densify_path
from chomp_jax.data import mbm_root
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.mujoco_robot import load_robot

RES = 0.005
SETTINGS = ("local", "auto")


def smoothness(traj: np.ndarray) -> float:
    """∫‖q''‖² ds of the waypoints on s ∈ [0, 1] (second differences)."""
    h = 1.0 / (traj.shape[0] - 1)
    acc = np.diff(traj, 2, axis=0) / h**2
    return float(np.sum(acc**2) * h)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--robot", default="panda", help="robot folder under motionbenchmaker/")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--num-seeds", type=int, default=8)
    ap.add_argument("--out", default=None, help="JSON file with per-problem rows")
    args = ap.parse_args()
    robot, _ = load_robot(mbm_root() / args.robot)
    planner = Chomp()
    rows, table = [], []
    for scene in args.scenes:
        ps = runtime.ProblemSet.from_problems(
            load_scene_folder(mbm_root() / args.robot / scene, robot, limit=args.limit))
        keys = runtime.problem_keys(0, len(ps))
        fns, compile_s = {}, {}
        for setting in SETTINGS:
            fn = runtime.cpu_jit(partial(solve, num_waypoints=32, num_seeds=args.num_seeds,
                                         seeding=setting))
            t0 = time.perf_counter()
            jax.block_until_ready(fn(ps.take(0), planner, keys[0]))
            compile_s[setting] = time.perf_counter() - t0
            fns[setting] = fn
        for i, name in enumerate(ps.names):
            prob = ps.take(i)
            for setting in SETTINGS:
                t0 = time.perf_counter()
                res = jax.block_until_ready(fns[setting](prob, planner, keys[i]))
                dt = time.perf_counter() - t0
                traj = np.asarray(res.trajectory, np.float64)
                ok = bool(res.success)
                confirmed = ok and bool(check_trajectory_mujoco(
                    robot, ps.world(i), densify_path(traj, RES, "spline"))["valid"])
                rows.append({"scene": scene, "problem": name, "seeding": setting,
                             "success": ok, "confirmed": confirmed, "time_s": dt,
                             "status": int(res.status), "iterations": int(res.iterations),
                             "global_seeded": bool(res.global_seeded),
                             "fallback": int(res.seed_index) < 0,
                             "smoothness": smoothness(traj)})
        for setting in SETTINGS:
            r = [x for x in rows if x["scene"] == scene and x["seeding"] == setting]
            t = np.array([x["time_s"] for x in r])
            sm = [x["smoothness"] for x in r if x["success"]]
            table.append(
                f"| {scene} | {setting} | {len(r)} | {sum(x['success'] for x in r)} | "
                f"{sum(x['confirmed'] for x in r)} | {np.median(t):.3f} | "
                f"{np.percentile(t, 95):.3f} | {sum(x['global_seeded'] for x in r)} | "
                f"{sum(x['fallback'] and x['success'] for x in r)} | "
                f"{np.median(sm) if sm else float('nan'):.0f} | {compile_s[setting]:.1f} |")
        print(table[-2] + "\n" + table[-1], flush=True)
    print("\n| scene | seeding | n | solved | confirmed | median s | p95 s | global stage ran |"
          " fallbacks | median ∫‖q''‖² | compile s |\n" + "|---" * 11 + "|")
    print("\n".join(table))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
