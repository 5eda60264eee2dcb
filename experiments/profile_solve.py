"""Where a solve's time goes, on MotionBenchMaker scenes of any robot folder.

For the first ``--limit`` problems of each scene it solves with CHOMP's defaults (T = 32,
8 seeds, as the mbm configs) and prints, per problem, the time, status, iterations of the
returned seed, whether the global stage ran and the returned seed (−1: the global path's
waypoints). On the first problem it then times the pieces one block is made of, each jitted
on its own: one CHOMP iteration of all seeds (value and gradient of the objective, and of
its world and self-collision terms alone), the coarse waypoint clearance of every seed, one
fine check of the straight line, and the global stage at both of its budgets (from the
endpoints, unguided, at the solve's edge resolution and margin).

    python experiments/profile_solve.py --robot baxter --limit 5 bookshelf_tall_easy
"""

from __future__ import annotations

import argparse
import json
import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax import Chomp, runtime, solve
from chomp_jax.costs import obstacle_costs, self_collision_costs
from chomp_jax.data import mbm_root
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.mujoco_robot import load_robot
from chomp_jax.solver.check import fine_check, min_clearance
from chomp_jax.solver.rrt import MAX_ITERATIONS, rrt_connect
from chomp_jax.solver.seeds import make_seeds
from chomp_jax.solver.solve import (
    GLOBAL_FIRST_ITERATIONS,
    GLOBAL_MARGIN,
    GLOBAL_RESOLUTION_FACTOR,
    plan_context,
)


def timed(fn, *args, reps: int = 5) -> tuple[float, float]:
    """(compile + first call, median of ``reps`` later calls) in seconds."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t0)
    return first, float(np.median(ts))


def pieces(prob, planner, num_seeds: int, num_waypoints: int) -> dict[str, float]:
    """Median time (ms) of each piece of a block on one problem."""
    ctx = plan_context(prob, planner, num_waypoints)
    seeds = make_seeds(
        prob, ctx.metric, jax.random.PRNGKey(0), num_seeds, num_waypoints, planner.seed_noise
    )
    init = jax.vmap(lambda q: planner.init(ctx, q[1:-1]))
    states = init(seeds)
    keys = jax.random.split(jax.random.PRNGKey(1), num_seeds)
    out = {}
    step = runtime.cpu_jit(lambda s, k: jax.vmap(lambda a, b: planner.step(ctx, a, b))(s, k))
    out["chomp_iteration_all_seeds"] = timed(step, states, keys)[1]

    def term_grad(fn):
        return runtime.cpu_jit(jax.vmap(jax.grad(lambda t: jnp.sum(fn(t)))))

    world = term_grad(lambda t: obstacle_costs(prob, t, planner.clearance))
    selfc = term_grad(lambda t: self_collision_costs(prob, t, planner.clearance))
    out["world_cost_grad_all_seeds"] = timed(world, seeds)[1]
    out["self_cost_grad_all_seeds"] = timed(selfc, seeds)[1]
    coarse = runtime.cpu_jit(jax.vmap(lambda t: min_clearance(prob, t)))
    out["coarse_clearance_all_seeds"] = timed(coarse, seeds)[1]
    check = runtime.cpu_jit(lambda t: fine_check(prob, t, 0.005, 1024))
    out["fine_check_line"] = timed(check, seeds[0])[1]
    for budget in (GLOBAL_FIRST_ITERATIONS, MAX_ITERATIONS):
        rrt = runtime.cpu_jit(
            lambda k, b=budget: rrt_connect(prob, k, GLOBAL_RESOLUTION_FACTOR * 0.005,
                                            max_iterations=b, margin=GLOBAL_MARGIN)
        )
        ts, found = [], []
        jax.block_until_ready(rrt(jax.random.PRNGKey(0)))
        for r in range(5):
            t0 = time.perf_counter()
            g = jax.block_until_ready(rrt(jax.random.PRNGKey(r)))
            ts.append(time.perf_counter() - t0)
            found.append(bool(g.found))
        out[f"rrt_{budget}_iterations"] = float(np.median(ts))
        out[f"rrt_{budget}_found_of_5"] = sum(found)
    return {k: (v * 1e3 if isinstance(v, float) else v) for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--robot", default="baxter", help="robot folder under motionbenchmaker/")
    ap.add_argument("--limit", type=int, default=5)
    ap.add_argument("--num-seeds", type=int, default=8)
    ap.add_argument("--no-pieces", action="store_true")
    ap.add_argument("--out", default=None, help="JSON file with per-problem rows")
    args = ap.parse_args()
    robot, _ = load_robot(mbm_root() / args.robot)
    print(
        f"robot {robot.name}: dof {robot.dof}, spheres {robot.num_spheres}, "
        f"self pairs {robot.self_pairs.shape[0]}, blocks {len(robot.self_blocks)}"
    )
    planner = Chomp()
    fn = runtime.cpu_jit(partial(solve, num_waypoints=32, num_seeds=args.num_seeds))
    rows = []
    for scene in args.scenes:
        ps = runtime.ProblemSet.from_problems(
            load_scene_folder(mbm_root() / args.robot / scene, robot, limit=args.limit)
        )
        keys = runtime.problem_keys(0, len(ps))
        t0 = time.perf_counter()
        jax.block_until_ready(fn(ps.take(0), planner, keys[0]))
        print(f"{scene}: compile + first solve {time.perf_counter() - t0:.1f} s")
        for i, name in enumerate(ps.names):
            t0 = time.perf_counter()
            res = jax.block_until_ready(fn(ps.take(i), planner, keys[i]))
            dt = time.perf_counter() - t0
            row = {
                "problem": name,
                "time_s": round(dt, 3),
                "status": int(res.status),
                "iterations": int(res.iterations),
                "global": bool(res.global_seeded),
                "seed": int(res.seed_index),
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
        if not args.no_pieces:
            print(json.dumps(pieces(ps.take(0), planner, args.num_seeds, 32), indent=1))
    t = np.array([r["time_s"] for r in rows])
    ok = np.array([r["status"] == 0 for r in rows])
    print(
        f"solved {ok.sum()}/{len(rows)}, median {np.median(t):.2f} s, "
        f"median solved {np.median(t[ok]) if ok.any() else float('nan'):.2f} s"
    )
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
