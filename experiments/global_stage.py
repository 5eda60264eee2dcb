"""The global seeding stage alone, as a planner, on MotionBenchMaker Panda scenes.

For every problem of the given scenes: ``chomp_jax.solver.rrt.rrt_connect`` (one jitted,
compiled-once call per problem, after a warm-up call), its path checked by the library's
fine check at 0.005 rad (its straight segments, ``curve="linear"``) and confirmed
independently by MuJoCo C (``check_trajectory_mujoco``, every segment split to at most
0.005 rad per joint). Prints a
table per scene next to the VAMP RRT-Connect figures measured on the same problems
(``benchmarks/peer_vamp_results.json``, from ``benchmarks/peer_vamp.py``).

    python experiments/global_stage.py cage table_under_pick [--limit N]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

import jax
import numpy as np

from chomp_jax import fine_check, runtime
from chomp_jax.collision.check import check_trajectory_mujoco, densify_path
from chomp_jax.data import mbm_root
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.mujoco_robot import load_robot
from chomp_jax.solver.rrt import rrt_connect

ROOT = Path(__file__).resolve().parents[1]
RES = 0.005


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=["cage", "table_under_pick"])
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--out", default=None, help="JSON with per-problem rows")
    args = ap.parse_args()
    loaded = load_robot(mbm_root() / "panda")
    robot = loaded[0] if isinstance(loaded, tuple) else loaded
    peer_file = ROOT / "benchmarks" / "peer_vamp_results.json"
    peer = json.loads(peer_file.read_text())["scenes"] if peer_file.exists() else {}
    # A geometric planner's path is its straight segments: checked as such.
    fn = runtime.cpu_jit(lambda p, k: (lambda r: (
        r, fine_check(p, r.path, RES, 4096, curve="linear")))(rrt_connect(p, k, RES)))
    rows, tables = [], []
    for scene in args.scenes:
        ps = runtime.ProblemSet.from_problems(
            load_scene_folder(mbm_root() / "panda" / scene, robot, limit=args.limit))

        def one(i, ps=ps):
            s = ps.stacked
            return dataclasses.replace(s, world=jax.tree.map(lambda x: x[i], s.world),
                                       start=s.start[i], goal=s.goal[i])

        t0 = time.perf_counter()
        jax.block_until_ready(fn(one(0), jax.random.key(0)))
        compile_s = time.perf_counter() - t0
        found = valid = confirmed = 0
        times = []
        for i, name in enumerate(ps.names):
            key = jax.random.key(i)
            t0 = time.perf_counter()
            res, chk = jax.block_until_ready(fn(one(i), key))
            times.append(time.perf_counter() - t0)
            path = np.asarray(res.path, np.float64)
            mj = check_trajectory_mujoco(robot, ps.world(i), densify_path(path, RES))
            ok = bool(res.found) and bool(chk.valid)
            found += bool(res.found)
            valid += ok
            confirmed += ok and bool(mj["valid"])
            rows.append({"problem": name, "found": bool(res.found), "valid": ok,
                         "confirmed": ok and bool(mj["valid"]), "time_s": times[-1],
                         "iterations": int(res.iterations),
                         "length": float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))})
        v = peer.get(scene, {}).get("summary", {})
        tables.append(
            f"| {scene} | {len(ps)} | {found} | {valid} | {confirmed} | "
            f"{1e3 * np.median(times):.0f} | {1e3 * np.percentile(times, 95):.0f} | "
            f"{compile_s:.1f} | {v.get('valid', '-')} | {v.get('plan_ms_median', '-')} |")
    print("| scene | problems | found | valid (fine check) | confirmed (MuJoCo C) | "
          "median ms | p95 ms | first call s | VAMP valid | VAMP median ms |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(tables))
    print(f"load average: {os.getloadavg()}")
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
