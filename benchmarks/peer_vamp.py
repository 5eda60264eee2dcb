"""Peer benchmark: VAMP's RRT-Connect (SIMD, CPU) on the project's MotionBenchMaker Panda problems.

VAMP (Kavraki Lab, Apache-2.0) is a sampling-based planner, not part of chomp_jax and never a
dependency of it: install its wheel into the benchmark environment only,

    pip install ../shared/peers/vamp_planner-0.6.4-cp311-cp311-linux_x86_64.whl

Problems come from the project's own loader (``chomp_jax.problems.mbm.load_scene_folder``,
float64, data root ``chomp_jax.data.mbm_root()``, i.e. ``$CHOMP_JAX_DATA``), never from the
problem files bundled with VAMP. VAMP's environment is built from the same ``World`` the
project plans in:

* boxes -> ``vamp.Cuboid`` (centre, Euler XYZ from the rotation matrix, half extents; the
  cuboid's axes are read back and must equal the rotation's columns);
* spheres -> ``vamp.Sphere``; capsules -> VAMP capsules (centre, Euler XYZ, radius, length;
  the end points are read back and checked);
* cylinders: VAMP has no true cylinder. ``--cylinder vamp`` (default) does what VAMP's own MBM
  loader (``vamp.problem_dict_to_vamp``) does: a circumscribing cuboid (half extents ``r, r,
  h/2``) in the ``box`` scene, elsewhere a capsule of the cylinder's radius whose core segment
  is the cylinder's whole axis (it sticks out by ``r`` past each cap). Both contain the
  cylinder, so VAMP plans against something larger than our checker tests (conservative).
  ``--cylinder capsule`` / ``cuboid`` force one treatment everywhere.
* planes: VAMP has none (MotionBenchMaker has none either); a world with planes is refused.

Per problem: ``vamp.panda.rrtc`` then ``vamp.panda.simplify`` with the settings of VAMP's own
``scripts/evaluate_mbm.py`` for the Panda (``vamp.configure_robot_and_planner_with_kwargs``:
``RRTCSettings`` with range 1.0 and 10^6 iterations/samples, default ``SimplifySettings``),
the Halton sampler reset before every run. Plan and simplify are timed separately with
``time.perf_counter`` over ``--repeats`` runs (the Halton sequence is reset each time, so the
runs are identical and the repeats only measure timing noise; repeats stop early once a problem
has used ``--repeat-budget`` seconds); the median is reported. VAMP's own ``nanoseconds`` are
kept too.

Every path VAMP returns (simplified, and the raw RRT-Connect path) is checked independently with
``chomp_jax.collision.check.check_trajectory_mujoco`` (MuJoCo C, the project's sphere model)
after splitting every straight segment so that no joint moves more than ``--resolution`` rad
between checked configurations; its end points must be the request's start and goal. A
problem counts as solved only if VAMP reports success and the simplified path passes.

    python benchmarks/peer_vamp.py                         # cage, table_under_pick: all
    python benchmarks/peer_vamp.py box bookshelf_small table_pick --limit 20

Prints one Markdown table (one row per scene) and merges per-problem rows into
``benchmarks/peer_vamp_results.json`` (scenes of earlier runs are kept, rerun ones replaced).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from chomp_jax.collision.check import check_trajectory_mujoco, densify_path  # noqa: E402
from chomp_jax.data import mbm_root  # noqa: E402
from chomp_jax.geometry.world import World  # noqa: E402
from chomp_jax.problems.mbm import load_scene_folder  # noqa: E402
from chomp_jax.robots.mujoco_robot import load_robot  # noqa: E402

try:
    import vamp
except ImportError:  # pragma: no cover - benchmark-only peer
    sys.exit(
        "VAMP is not installed: pip install "
        "../shared/peers/vamp_planner-0.6.4-cp311-cp311-linux_x86_64.whl (benchmarks only)"
    )

HARD = ("cage", "table_under_pick")
EASY = ("box", "bookshelf_small", "table_pick")
OUT = Path(__file__).resolve().parent / "peer_vamp_results.json"


def loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:  # pragma: no cover - not Linux
        return "n/a"


# --------------------------------------------------------------------------- environment


def euler_xyz(rot: np.ndarray) -> np.ndarray:
    """Angles (a, b, c) with ``rot = Rz(c) @ Ry(b) @ Rx(a)`` (VAMP's ``euler_xyz`` order)."""
    r = np.asarray(rot, dtype=np.float64)
    b = -np.arcsin(np.clip(r[2, 0], -1.0, 1.0))
    if abs(r[2, 0]) < 1.0 - 1e-9:
        a = np.arctan2(r[2, 1], r[2, 2])
        c = np.arctan2(r[1, 0], r[0, 0])
    else:  # gimbal lock (b = -/+ pi/2): only a -/+ c is defined; put it all in a
        c = 0.0
        a = np.arctan2(-r[1, 2], r[1, 1])
    return np.array([a, b, c])


def cuboid(center: np.ndarray, rot: np.ndarray, half: np.ndarray) -> Any:
    """A ``vamp.Cuboid``; its axes are read back and must equal ``rot``'s columns."""
    c = vamp.Cuboid(
        [float(x) for x in center], [float(x) for x in euler_xyz(rot)], [float(x) for x in half]
    )
    axes = np.array([[getattr(c, f"axis_{i}_{a}") for a in "xyz"] for i in (1, 2, 3)]).T
    if not np.allclose(axes, rot, atol=1e-5):
        raise AssertionError(f"VAMP cuboid axes {axes} differ from the rotation {rot}")
    return c


def capsule(center: np.ndarray, rot: np.ndarray, half_length: float, radius: float) -> Any:
    """A VAMP capsule along ``rot``'s z axis; its end points are read back and checked.

    Built from centre, Euler XYZ, radius and core-segment length, as VAMP's own loader does
    (the end-point constructor of ``vamp.Cylinder`` crashes in this 0.6.4 build).
    """
    center, axis = np.asarray(center, np.float64), np.asarray(rot, np.float64)[:, 2]
    c = vamp.Cylinder([float(x) for x in center], [float(x) for x in euler_xyz(rot)],
                      float(radius), float(2.0 * half_length))
    ends = np.array([[c.x1, c.y1, c.z1], [c.x2, c.y2, c.z2]])
    want = np.array([center + half_length * axis, center - half_length * axis])
    if not np.allclose(ends, want, atol=1e-5):
        raise AssertionError(f"VAMP capsule end points {ends} differ from {want}")
    return c


def vamp_environment(world: World, cylinder: str) -> tuple[Any, dict[str, int]]:
    """VAMP environment of a ``World``'s real (unmasked) obstacles.

    Args:
      world: one unbatched world.
      cylinder: ``"capsule"`` or ``"cuboid"`` (circumscribing) for the world's cylinders.

    Returns:
      ``(environment, counts)``: counts of VAMP cuboids, capsules and spheres added.

    """
    env = vamp.Environment()
    counts = {"cuboids": 0, "capsules": 0, "spheres": 0}
    g = world.spheres
    for i in np.flatnonzero(np.asarray(g.mask)):
        env.add_sphere(vamp.Sphere([float(x) for x in np.asarray(g.center[i])],
                                   float(g.radius[i])))
        counts["spheres"] += 1
    g = world.boxes
    for i in np.flatnonzero(np.asarray(g.mask)):
        env.add_cuboid(cuboid(np.asarray(g.center[i]), np.asarray(g.rot[i]),
                              np.asarray(g.half[i])))
        counts["cuboids"] += 1
    g = world.cylinders
    for i in np.flatnonzero(np.asarray(g.mask)):
        center, rot = np.asarray(g.center[i]), np.asarray(g.rot[i])
        r, hh = float(g.radius[i]), float(g.half_height[i])
        if cylinder == "cuboid":
            env.add_cuboid(cuboid(center, rot, np.array([r, r, hh])))
            counts["cuboids"] += 1
        else:
            env.add_capsule(capsule(center, rot, hh, r))
            counts["capsules"] += 1
    g = world.capsules
    for i in np.flatnonzero(np.asarray(g.mask)):
        env.add_capsule(capsule(np.asarray(g.center[i]), np.asarray(g.rot[i]),
                                float(g.half_length[i]), float(g.radius[i])))
        counts["capsules"] += 1
    if np.asarray(world.planes.mask).any():
        raise ValueError("VAMP has no half-spaces: worlds with planes are not supported")
    return env, counts


# --------------------------------------------------------------------------- checking


def check_path(model: Any, problem: Any, path: np.ndarray, resolution: float,
               env: Any) -> dict[str, Any]:
    """Independent MuJoCo-C check of a waypoint path (end points, collisions, limits).

    Also asks VAMP's own ``validate`` about the same densified configurations, which tells a
    configuration VAMP's motion check stepped over (VAMP rejects it too) from a difference of
    collision models (VAMP accepts it).
    """
    start, goal = np.asarray(problem.start), np.asarray(problem.goal)
    ends_ok = bool(np.allclose(path[0], start, atol=1e-5)
                   and np.allclose(path[-1], goal, atol=1e-5))
    dense = densify_path(path, resolution)
    chk = check_trajectory_mujoco(model, problem.world, dense)
    worst = None
    contacts = chk["world_contacts"] + chk["self_contacts"]
    if contacts:
        c = min(contacts, key=lambda c: c["distance"])
        worst = {
            "what": f"{c['link']} vs {c['obstacle']}" if "obstacle" in c
            else f"{c['links'][0]} vs {c['links'][1]} (self)",
            "distance": round(float(c["distance"]), 6),
            "at": round(float(c["step"]) / max(1, len(dense) - 1), 4),
            "steps": len({c["step"] for c in contacts}),
        }
    vamp_bad = [t for t, q in enumerate(dense.astype(np.float32))
                if not vamp.panda.validate(q, env)]
    out = {
        "valid": bool(chk["valid"] and ends_ok),
        "penetration": round(max(0.0, -chk["world_min"], -chk["self_min"]), 6),
        "endpoints_ok": ends_ok,
        "limits_ok": chk["limits_ok"],
        "world_min": round(chk["world_min"], 6),
        "self_min": round(chk["self_min"], 6),
        "checked_configs": len(dense),
        "vamp_rejects_dense": len(vamp_bad),
    }
    if worst is not None:
        out["worst_contact"] = worst
    return out


def path_length(path: np.ndarray) -> float:
    """Joint-space length: sum of the Euclidean norms of the segments (rad)."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


# --------------------------------------------------------------------------- running


def run_problem(problem: Any, model: Any, env: Any, settings: tuple[Any, Any], sampler: Any,
                args: argparse.Namespace) -> dict[str, Any]:
    plan_settings, simp_settings = settings
    start = [float(x) for x in np.asarray(problem.start)]
    goal = [float(x) for x in np.asarray(problem.goal)]
    plan_ms, simp_ms, plan_ns, simp_ns, iters = [], [], [], [], []
    first = None
    spent = 0.0
    for rep in range(args.repeats):
        sampler.reset()
        t0 = time.perf_counter()
        res = vamp.panda.rrtc(start, goal, env, plan_settings, sampler)
        t1 = time.perf_counter()
        simple = None
        if res.solved:
            simple = vamp.panda.simplify(res.path, env, simp_settings, sampler)
        t2 = time.perf_counter()
        plan_ms.append(1e3 * (t1 - t0))
        plan_ns.append(int(res.nanoseconds))
        iters.append((int(res.iterations), len(simple.path) if simple is not None else 0))
        if simple is not None:
            simp_ms.append(1e3 * (t2 - t1))
            simp_ns.append(int(simple.nanoseconds))
        if rep == 0:
            first = (res, simple)
        spent += t2 - t0
        if spent > args.repeat_budget:
            break
    res, simple = first
    row: dict[str, Any] = {
        "problem": problem.name,
        "vamp_solved": bool(res.solved),
        "iterations": int(res.iterations),
        "repeats": len(plan_ms),
        "same_each_run": len(set(iters)) == 1,
        "plan_ms": round(float(np.median(plan_ms)), 4),
        "plan_ms_min": round(min(plan_ms), 4),
        "plan_ms_max": round(max(plan_ms), 4),
        "plan_vamp_ms": round(1e-6 * float(np.median(plan_ns)), 4),
    }
    if not res.solved:
        row["valid"] = False
        return row
    raw = np.asarray(res.path.numpy(), dtype=np.float64)
    path = np.asarray(simple.path.numpy(), dtype=np.float64)
    row.update(
        simplify_ms=round(float(np.median(simp_ms)), 4),
        simplify_vamp_ms=round(1e-6 * float(np.median(simp_ns)), 4),
        simplify_solved=bool(simple.solved),
        raw_waypoints=len(raw),
        waypoints=len(path),
        raw_length=round(path_length(raw), 5),
        length=round(path_length(path), 5),
    )
    chk = check_path(model, problem, path, args.resolution, env)
    row["check"] = chk
    if not args.no_raw_check:
        raw_chk = check_path(model, problem, raw, args.resolution, env)
        row["check_raw"] = {k: raw_chk[k] for k in (
            "valid", "penetration", "world_min", "worst_contact", "vamp_rejects_dense")
            if k in raw_chk}
    row["valid"] = bool(simple.solved and chk["valid"])
    return row


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    solved = [r for r in rows if r["vamp_solved"]]
    plan = np.array([r["plan_ms"] for r in rows])
    out = {
        "problems": len(rows),
        "vamp_success": len(solved),
        "valid": sum(r["valid"] for r in rows),
        "raw_valid": sum(bool(r.get("check_raw", {}).get("valid")) for r in solved),
        "valid_within_1mm": sum(
            bool(r["vamp_solved"] and r["check"]["endpoints_ok"] and r["check"]["limits_ok"]
                 and r["check"]["penetration"] <= 1e-3) for r in solved),
        "rejected_vamp_agrees": sum(
            bool(not r["valid"] and r["check"]["vamp_rejects_dense"]) for r in solved),
        "plan_ms_median": float(np.median(plan)) if len(plan) else None,
        "plan_ms_p95": float(np.percentile(plan, 95)) if len(plan) else None,
        "plan_vamp_ms_median": (float(np.median([r["plan_vamp_ms"] for r in rows]))
                                if rows else None),
        "simplify_ms_median": (float(np.median([r["simplify_ms"] for r in solved]))
                               if solved else None),
        "length_median": float(np.median([r["length"] for r in solved])) if solved else None,
    }
    return {k: round(v, 4) if isinstance(v, float) else v for k, v in out.items()}


def dump(results: dict[str, Any]) -> str:
    """JSON with one line per problem row (small, diffable)."""
    lines = ["{", f' "meta": {json.dumps(results["meta"])},', ' "scenes": {']
    scenes = list(results["scenes"].items())
    for k, (scene, entry) in enumerate(scenes):
        head = {key: v for key, v in entry.items() if key != "rows"}
        lines.append(f"  {json.dumps(scene)}: {json.dumps(head)[:-1]}, \"rows\": [")
        rows = [f"   {json.dumps(r, separators=(',', ':'))}" for r in entry["rows"]]
        lines.append(",\n".join(rows))
        lines.append("  ]}" + ("," if k < len(scenes) - 1 else ""))
    lines += [" }", "}"]
    return "\n".join(lines) + "\n"


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:  # pragma: no cover - not Linux
        pass
    return platform.processor() or platform.machine()


def table(summaries: dict[str, dict[str, Any]]) -> str:
    lines = [
        "| scene | problems | VAMP success | valid (our check) | valid within 1 mm | "
        "plan median / p95 (ms) | plan median, VAMP's timer (ms) | simplify median (ms) | "
        "path length median (rad) |",
        "|" + "---|" * 9,
    ]

    def f(x: float | None, nd: int) -> str:
        return "–" if x is None else f"{x:.{nd}f}"

    for scene, s in summaries.items():
        lines.append(
            f"| {scene} | {s['problems']} | {s['vamp_success']} | {s['valid']} | "
            f"{s['valid_within_1mm']} | {f(s['plan_ms_median'], 2)} / {f(s['plan_ms_p95'], 2)} | "
            f"{f(s['plan_vamp_ms_median'], 2)} | {f(s['simplify_ms_median'], 2)} | "
            f"{f(s['length_median'], 2)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", metavar="SCENE",
                        help=f"Panda scenes among {' '.join((*HARD, *EASY))} "
                             f"(default: {' '.join(HARD)})")
    parser.add_argument("--limit", type=int, default=None, help="first N problems per scene")
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per problem")
    parser.add_argument("--repeat-budget", type=float, default=2.0,
                        help="stop repeating a problem once its runs took this many seconds")
    parser.add_argument("--cylinder", choices=("vamp", "capsule", "cuboid"), default="vamp",
                        help="cylinders as VAMP's MBM loader does (cuboid in box, else "
                             "capsule), or one treatment everywhere")
    parser.add_argument("--resolution", type=float, default=0.005,
                        help="max joint step (rad) between checked configurations")
    parser.add_argument("--no-raw-check", action="store_true",
                        help="check only the simplified path, not the raw RRT-Connect path")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    args.scenes = args.scenes or list(HARD)
    if unknown := sorted(set(args.scenes) - {*HARD, *EASY}):
        parser.error(f"unknown scenes {unknown}; choose from {' '.join((*HARD, *EASY))}")

    panda = mbm_root() / "panda"
    robot, model = load_robot(panda)
    if tuple(robot.joint_names) != tuple(vamp.panda.joint_names()):
        raise RuntimeError(f"joint order {robot.joint_names} != VAMP's {vamp.panda.joint_names()}")
    _, _, plan_settings, simp_settings = vamp.configure_robot_and_planner_with_kwargs(
        "panda", "rrtc")
    sampler = vamp.panda.halton()
    load_start = loadavg()
    started = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    print(f"VAMP {getattr(vamp, '__version__', '0.6.4')}; load average {load_start}",
          file=sys.stderr)

    results = json.loads(args.out.read_text()) if args.out.is_file() else {}
    results.setdefault("scenes", {})
    summaries = {}
    for scene in args.scenes:
        problems = load_scene_folder(panda / scene, robot, limit=args.limit, dtype=np.float64)
        cyl = args.cylinder
        if cyl == "vamp":
            cyl = "cuboid" if scene == "box" else "capsule"
        rows = []
        for prob in problems:
            env, counts = vamp_environment(prob.world, cyl)
            row = run_problem(prob, model, env, (plan_settings, simp_settings), sampler, args)
            row["vamp_obstacles"] = counts
            rows.append(row)
            chk = row.get("check", {})
            print(f"{prob.name}: solved={row['vamp_solved']} valid={row['valid']} "
                  f"plan={row['plan_ms']:.2f} ms simplify={row.get('simplify_ms', 0):.2f} ms "
                  f"len={row.get('length', float('nan')):.2f} world_min="
                  f"{chk.get('world_min', float('nan')):.4f} "
                  f"raw_valid={row.get('check_raw', {}).get('valid')}", file=sys.stderr)
        summaries[scene] = summarize(rows)
        results["scenes"][scene] = {
            "summary": summaries[scene],
            "cylinder": cyl,
            "limit": args.limit,
            "date": started,
            "loadavg_start": load_start,
            "loadavg_end": loadavg(),
            "rows": rows,
        }
    results["meta"] = {
        "planner": "vamp.panda.rrtc + vamp.panda.simplify (halton sampler, reset per run)",
        "vamp_version": "0.6.4",
        "rrtc_settings": {k: getattr(plan_settings, k) for k in (
            "range", "max_iterations", "max_samples", "dynamic_domain", "balance",
            "tree_ratio", "radius", "min_radius", "alpha", "start_tree_first")},
        "simplify_operations": [str(op) for op in simp_settings.operations],
        "check": f"check_trajectory_mujoco, segments split to <= {args.resolution} rad per joint",
        "machine": f"{cpu_name()}, {os.cpu_count()} cores",
        "note": "plan_ms: median over repeats of perf_counter around rrtc, all problems; "
                "simplify_ms and length over VAMP-solved problems; valid = VAMP solved and the "
                "simplified path passes check_trajectory_mujoco with the request's end points",
    }
    args.out.write_text(dump(results))
    print(f"\nload average {load_start} (start) / {loadavg()} (end); {started}")
    print(table(summaries))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
