"""Candidate defaults against the current ones, interleaved problem by problem.

Each variant is a name and a JSON object of overrides: ``"module.CONSTANT": value`` entries
patch a module-level constant of the library while that variant's solve is traced (so the
compiled function keeps it), ``"solve.<option>": value`` entries are keyword options of
``solve``, ``"chomp.<field>": value`` fields of ``Chomp`` and ``"rrt.<option>": value``
keyword options of the global stage's ``rrt_connect``, ``"robot.<field>": value`` fields of
the loaded ``Robot`` (e.g. ``{"robot.self_blocks": []}``: the self-collision cost in the
dense Gram form) and ``"reference.world_distance": true`` the world distance with the
minimum over obstacles differentiated by plain autodiff (the layout before
``geometry.world_distance`` differentiated only the nearest obstacle). Every variant solves every
problem with CHOMP's defaults otherwise (T = 32, 8 seeds, as the mbm configs), the calls
interleaved problem by problem so that machine load weighs on all alike, and every success
is confirmed by MuJoCo C (``check_trajectory_mujoco`` on the spline through the waypoints,
sampled at most 0.005 rad per joint apart). Prints one row per variant and scene: solved /
feasible, confirmed, infeasible reported, median and p95 time over feasible problems, how
often the global stage ran, and the compile time.

    python experiments/ab_defaults.py --robot baxter --limit 10 bookshelf_tall_medium \
        --variant fine_edges '{"chomp_jax.solver.solve.GLOBAL_RESOLUTION_FACTOR": 2}'
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import json
import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax import Chomp, runtime, solve
from chomp_jax.collision.check import check_trajectory_mujoco, densify_path
from chomp_jax.data import mbm_root
from chomp_jax.geometry.distance import FAR, obstacle_distances
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.mujoco_robot import load_robot
from chomp_jax.solver.status import Status

RES = 0.005


@contextlib.contextmanager
def patched(overrides: dict):
    """Module constants set to the overrides' values inside the block."""
    saved = []
    rrt = {k[4:]: v for k, v in overrides.items() if k.startswith("rrt.")}
    if rrt:
        mod = importlib.import_module("chomp_jax.solver.solve")
        saved.append((mod, "rrt_connect", mod.rrt_connect))
        mod.rrt_connect = partial(mod.rrt_connect, **rrt)
    if overrides.get("reference.world_distance"):
        mod = importlib.import_module("chomp_jax.collision.spheres")
        saved.append((mod, "world_distance", mod.world_distance))
        mod.world_distance = world_distance_min_autodiff
    for name, value in overrides.items():
        if name.startswith(("solve.", "chomp.", "rrt.", "robot.", "reference.")):
            continue
        mod_name, attr = name.rsplit(".", 1)
        mod = importlib.import_module(mod_name)
        saved.append((mod, attr, getattr(mod, attr)))
        setattr(mod, attr, value)
    try:
        yield
    finally:
        for mod, attr, value in reversed(saved):
            setattr(mod, attr, value)


def world_distance_min_autodiff(world, centers, radii):
    """``geometry.world_distance`` with autodiff through every sphere-obstacle pair."""
    d = obstacle_distances(world, centers, radii)
    return jnp.min(d, axis=-1) if d.shape[-1] else jnp.full(d.shape[:-1], FAR, d.dtype)


def robot_variant(robot, overrides: dict):
    """The robot with the variant's ``robot.<field>`` overrides (lists become tuples)."""
    fields = {k[6:]: tuple(v) if isinstance(v, list) else v
              for k, v in overrides.items() if k.startswith("robot.")}
    return dataclasses.replace(robot, **fields) if fields else robot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--robot", default="baxter", help="robot folder under motionbenchmaker/")
    ap.add_argument("--limit", type=int, default=10)
    ap.add_argument("--first", type=int, default=0, help="skip this many problems per scene")
    ap.add_argument(
        "--variant",
        nargs=2,
        action="append",
        default=[],
        metavar=("NAME", "JSON"),
        help="a variant: name and overrides",
    )
    ap.add_argument("--only", nargs="*", default=None, metavar="NNNN",
                    help="only these problem numbers (within --first/--limit)")
    ap.add_argument("--no-base", action="store_true", help="leave out the current defaults")
    ap.add_argument("--out", default=None, help="JSON file with per-problem rows")
    args = ap.parse_args()
    runtime.enable_persistent_cache()  # a variant compiled before loads from disk
    variants = ([] if args.no_base else [("base", {})]) + [
        (n, json.loads(v)) for n, v in args.variant
    ]
    robot, _ = load_robot(mbm_root() / args.robot)
    rows = []
    fns = {}
    for name, ov in variants:
        opts = {k[6:]: v for k, v in ov.items() if k.startswith("solve.")}
        fns[name] = runtime.cpu_jit(
            partial(solve, **{"num_waypoints": 32, "num_seeds": 8, **opts})
        )
    planners = {
        name: dataclasses.replace(
            Chomp(), **{k[6:]: v for k, v in ov.items() if k.startswith("chomp.")}
        )
        for name, ov in variants
    }
    robots = {name: robot_variant(robot, ov) for name, ov in variants}
    compile_s = {}
    for scene in args.scenes:
        probs = load_scene_folder(
            mbm_root() / args.robot / scene, robot, limit=args.first + args.limit
        )[args.first :]
        ps = runtime.ProblemSet.from_problems(probs)
        keys = runtime.problem_keys(0, args.first + len(ps))[args.first :]
        for name, ov in variants:
            if name not in compile_s:
                with patched(ov):
                    t0 = time.perf_counter()
                    prob0 = dataclasses.replace(ps.take(0), robot=robots[name])
                    jax.block_until_ready(fns[name](prob0, planners[name], keys[0]))
                    compile_s[name] = time.perf_counter() - t0
        for i, pname in enumerate(ps.names):
            if args.only is not None and pname.split("/")[-1] not in args.only:
                continue
            prob = ps.take(i)
            for name, ov in variants:
                # Patched around every call: a scene with other obstacle counts traces again.
                with patched(ov):
                    t0 = time.perf_counter()
                    res = jax.block_until_ready(fns[name](
                        dataclasses.replace(prob, robot=robots[name]), planners[name], keys[i]))
                    dt = time.perf_counter() - t0
                ok = bool(res.success)
                traj = np.asarray(res.trajectory, np.float64)
                confirmed = ok and bool(
                    check_trajectory_mujoco(robot, ps.world(i), densify_path(traj, RES, "spline"))[
                        "valid"
                    ]
                )
                row = {
                    "scene": scene,
                    "problem": pname,
                    "variant": name,
                    "success": ok,
                    "confirmed": confirmed,
                    "time_s": round(dt, 3),
                    "status": Status(int(res.status)).name.lower(),
                    "iterations": int(res.iterations),
                    "global_seeded": bool(res.global_seeded),
                    "seed_index": int(res.seed_index),
                }
                rows.append(row)
                print(json.dumps(row), flush=True)
    print(f"compile (s): {json.dumps({k: round(v, 1) for k, v in compile_s.items()})}")
    print(
        "| scene | variant | solved / feasible | confirmed | infeasible reported "
        "| median (s) | p95 (s) | global stage ran |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for scene in args.scenes:
        for name, _ in variants:
            rs = [r for r in rows if r["scene"] == scene and r["variant"] == name]
            inf = [r for r in rs if r["status"] == "infeasible_endpoints"]
            feas = [r for r in rs if r["status"] != "infeasible_endpoints"]
            t = np.array([r["time_s"] for r in feas]) if feas else np.array([np.nan])
            print(
                f"| {scene} | {name} | {sum(r['success'] for r in feas)} / {len(feas)} "
                f"| {sum(r['confirmed'] for r in feas)} | {len(inf)} "
                f"| {np.median(t):.2f} | {np.percentile(t, 95):.2f} "
                f"| {sum(r['global_seeded'] for r in feas)} |"
            )
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
