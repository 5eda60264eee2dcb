"""chomp_jax against the planners a user would pick instead, on the same problems, one judge.

Planners (each in its own process, ``--planners``):

* ``chomp``, ``stomp``: ``chomp_jax.solve`` with ``Chomp()`` / ``Stomp()`` defaults, T = 32,
  16 seeds, the default ``seeding="auto"``, ``curve="spline"`` and ``polish_blocks`` (its
  first valid trajectory is judged too: quality before and after polishing), one problem per call
  (``runtime.solve_batched(batch_size=1, warmup=True)``), float32; the problems of one robot
  padded together so one compile serves them all (its time is reported beside the table).
* ``vamp``: VAMP 0.6.4 RRT-Connect + its default simplification (shortcut + B-spline), the
  settings of VAMP's own ``scripts/evaluate_mbm.py`` for the Panda, its environment built
  from the project's ``World`` by ``benchmarks/peer_vamp.py`` (cylinders: VAMP's own choice,
  a circumscribing cuboid in ``box``, a capsule over the whole axis elsewhere; both contain the
  cylinder). Time = plan + simplify, median of ``--vamp-repeats`` identical runs (Halton
  sampler reset each time). Panda only: the wheel carries only ``vamp.panda``.
* ``drake``: Drake's ``KinematicTrajectoryOptimization`` (``benchmarks/peer_drake.py``), when
  PyPI ``drake`` imports.

A peer that cannot be imported is skipped with its reason printed (``pip install
'.[peers]'`` installs the PyPI ones; VAMP's wheel: ``pip install
../shared/peers/vamp_planner-0.6.4-cp311-cp311-linux_x86_64.whl``).

Problems: MotionBenchMaker dev problems from ``$CHOMP_JAX_DATA`` by the project's loader
(``chomp_jax.problems.mbm.load_scene_folder``), the first ``--limit`` of each scene; sets
``panda_easy`` (box, bookshelf_small, table_pick), ``panda_hard`` (cage, table_under_pick) and
``baxter`` (bookshelf_tall_easy / medium / hard, both arms, 14 joints).

**One judge** (this process, after the planners ran; NumPy, SciPy, MuJoCo C, toppra; no JAX
in the verdict): every returned path is reloaded against its problem in float64; its end
points must be the request's start and goal (1e-5 rad); the curve the planner validated and
executes (``curve``: the natural cubic spline through chomp_jax's waypoints, VAMP's straight
segments, Drake's B-spline sampled densely) is sampled at ≤ ``--resolution`` rad per joint
(``densify_path``) and checked by ``check_trajectory_mujoco`` (the robot's sphere model
against the scene's true boxes, cylinders and spheres, self pairs, joint limits), exactly
``experiments/verify_mbm.py``'s test. Metrics of valid paths only:

* path length: Σ of the joint-space L2 norms of the densified curve's steps (rad);
* min clearance: the smallest robot-world distance on the densified curve (m; measured up
  to 0.1 m, so 0.1 means ≥ 0.1);
* motion time (the issue's protocol, toppra 0.6, time-optimal): URDF velocity limits and
  15 rad/s² on every joint; a spline is timed as one path (1,000 grid points), straight
  segments rest to rest, one toppra call per segment (a polyline has a corner at each
  waypoint, where the velocity must vanish);
* "spline through the waypoints": the natural cubic spline through the same waypoints (what
  a user would hand a controller), judged again (``spline valid``) and timed by toppra;
* peak jerk (Panda): ``chomp_jax.time_parameterize`` of that spline under the URDF
  velocities and ``configs/limits/panda.yaml`` acceleration and jerk (float64, 10 ms), the
  largest |q⃛| of any joint (rad/s³); its motion time is reported beside it. The Baxter has no
  documented acceleration or jerk limits: no peak jerk there.

Times: each planner's own wall time per problem (``time.perf_counter``), median and p95
over all problems of a set (failures included, the time they took).

    python benchmarks/peers.py --quick        # 5 / 3 / 1 problems per easy / hard / Baxter scene
    python benchmarks/peers.py                # 20 / 10 / 2 per scene (~50 min at load 6-13)
    python benchmarks/peers.py --limit 0      # every dev problem
    python benchmarks/peers.py --planners vamp chomp --sets panda_hard --limit 5

Writes ``benchmarks/peers.json`` (``rows``: one per planner and problem set with
``planner``, ``problem_set``, ``problems``, ``success``, ``median_time_s``, ``p95_time_s``,
``median_path_length``, ``median_motion_time_s``, ``median_peak_jerk``,
``median_min_clearance`` and more; ``problems``: every per-problem verdict) and
``benchmarks/peers.md`` (the tables), and prints the tables.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
PLANNERS = ("chomp", "stomp", "vamp", "drake")
SETS = {
    "panda_easy": ("panda", ("box", "bookshelf_small", "table_pick")),
    "panda_hard": ("panda", ("cage", "table_under_pick")),
    "baxter": ("baxter", ("bookshelf_tall_easy", "bookshelf_tall_medium", "bookshelf_tall_hard")),
}
LIMITS = {
    "quick": {"panda_easy": 5, "panda_hard": 3, "baxter": 1},
    "default": {"panda_easy": 20, "panda_hard": 10, "baxter": 2},
}
ISSUE_ACC = 15.0  # the issue's protocol: URDF velocity limits and 15 rad/s² on every joint
FIRST_VALID_KEYS = ("valid", "motion_time_s", "tp_motion_time_s", "path_length", "world_min")
"""Verdict keys of chomp_jax's first valid trajectory (``first_valid``: before polishing)."""
LABELS = {
    "chomp": "chomp_jax CHOMP, defaults (T = 32, 16 seeds)",
    "stomp": "chomp_jax STOMP, defaults (T = 32, 16 seeds)",
    "vamp": "VAMP RRT-Connect + simplify (shortcut, B-spline)",
    "drake": "Drake KinematicTrajectoryOptimization (SNOPT)",
}


def loadavg() -> list[float]:
    try:
        return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:  # pragma: no cover - not Linux
        return []


def load_set(problem_set: str, limit: int | None, dtype: Any) -> tuple[Any, Any, list]:
    """``(robot, model, [(scene, problem), ...])`` of one set, by the project's loader."""
    from chomp_jax.data import mbm_root
    from chomp_jax.problems.mbm import load_scene_folder
    from chomp_jax.robots.mujoco_robot import load_robot

    robot_name, scenes = SETS[problem_set]
    robot, model = load_robot(mbm_root() / robot_name)
    out = []
    for scene in scenes:
        probs = load_scene_folder(mbm_root() / robot_name / scene, robot, limit=limit, dtype=dtype)
        out += [(scene, p) for p in probs]
    return robot, model, out


# --------------------------------------------------------------------------- planners


def plan_chomp_jax(name: str, sets: dict[str, int | None]) -> dict[str, Any]:
    import jax

    import chomp_jax as cj
    from chomp_jax import runtime
    from chomp_jax.solver.solve import POLISH_BLOCKS

    planner = cj.Chomp() if name == "chomp" else cj.Stomp()
    opts = {"num_waypoints": 32, "num_seeds": 16}
    rows, compile_s = [], {}
    by_robot: dict[str, list] = {}
    for ps_name, limit in sets.items():
        _, _, probs = load_set(ps_name, limit, np.float32)
        by_robot.setdefault(SETS[ps_name][0], []).extend((ps_name, s, p) for s, p in probs)
    for robot_name, items in by_robot.items():
        ps = runtime.ProblemSet.from_problems([p for _, _, p in items])
        out = runtime.solve_batched(
            ps, planner, runtime.problem_keys(0, len(ps)), opts, batch_size=1, warmup=True
        )
        compile_s[robot_name] = float(out.compile_time_s)
        res = out.result
        for i, (ps_name, scene, p) in enumerate(items):
            rows.append(
                {
                    "problem_set": ps_name,
                    "scene": scene,
                    "problem": p.name,
                    "claimed": bool(res.success[i]),
                    "time_s": float(out.solve_time_s[i]),
                    "path": np.asarray(res.trajectory[i], np.float64).tolist(),
                    "curve": "spline",
                    "extra": {
                        "status": cj.status_name(int(res.status[i])),
                        "global_seeded": bool(res.global_seeded[i]),
                        "polished_blocks": int(res.polished_blocks[i]),
                    },
                }
            )
            if bool(res.success[i]) and int(res.polished_blocks[i]) > 0:
                # The first valid trajectory, before polishing: judged too.
                rows[-1]["first_valid_path"] = np.asarray(
                    res.first_valid_trajectory[i], np.float64
                ).tolist()
        print(
            f"  {name} {robot_name}: compile {compile_s[robot_name]:.1f} s, "
            f"{int(np.sum(res.success))}/{len(ps)} claimed; load {loadavg()}",
            flush=True,
        )
    return {
        "version": f"chomp_jax {cj.__version__ if hasattr(cj, '__version__') else ''}, "
        f"jax {jax.__version__}",
        "settings": f"{planner}, {opts}, seeding auto, curve spline, polish_blocks "
        f"{POLISH_BLOCKS} (solve's default)",
        "compile_s": compile_s,
        "rows": rows,
    }


def plan_vamp(sets: dict[str, int | None], repeats: int) -> dict[str, Any]:
    try:
        import vamp
    except ImportError as e:
        return {
            "skipped": f"vamp not importable ({e}); pip install "
            "../shared/peers/vamp_planner-0.6.4-cp311-cp311-linux_x86_64.whl"
        }
    sys.path.insert(0, str(HERE))
    from peer_vamp import vamp_environment

    rows, skipped_sets = [], {}
    _, _, plan_settings, simp_settings = vamp.configure_robot_and_planner_with_kwargs(
        "panda", "rrtc"
    )
    sampler = vamp.panda.halton()
    for ps_name, limit in sets.items():
        robot_name = SETS[ps_name][0]
        if not hasattr(vamp, robot_name):
            skipped_sets[ps_name] = (
                f"this VAMP build has no {robot_name} model (it carries only vamp.panda)"
            )
            continue
        robot, _, probs = load_set(ps_name, limit, np.float64)
        if tuple(robot.joint_names) != tuple(vamp.panda.joint_names()):
            raise RuntimeError(f"joint order {robot.joint_names} != VAMP's")
        for scene, p in probs:
            env, _ = vamp_environment(p.world, "cuboid" if scene == "box" else "capsule")
            start = [float(x) for x in np.asarray(p.start)]
            goal = [float(x) for x in np.asarray(p.goal)]
            times, result = [], None
            for _ in range(repeats):
                sampler.reset()
                t0 = time.perf_counter()
                res = vamp.panda.rrtc(start, goal, env, plan_settings, sampler)
                simple = (
                    vamp.panda.simplify(res.path, env, simp_settings, sampler)
                    if res.solved
                    else None
                )
                times.append(time.perf_counter() - t0)
                result = result or (res, simple)
            res, simple = result
            path = (
                np.asarray(simple.path.numpy(), np.float64).tolist() if simple is not None else None
            )
            rows.append(
                {
                    "problem_set": ps_name,
                    "scene": scene,
                    "problem": p.name,
                    "claimed": bool(res.solved),
                    "time_s": float(np.median(times)),
                    "path": path,
                    "curve": "linear",
                    "extra": {"time_s_max": max(times)},
                }
            )
    return {
        "version": "vamp_planner 0.6.4",
        "settings": "rrtc (evaluate_mbm.py Panda settings) + simplify (defaults), halton",
        "rows": rows,
        "skipped_sets": skipped_sets,
    }


def plan_drake(sets: dict[str, int | None], args: argparse.Namespace) -> dict[str, Any]:
    try:
        import pydrake  # noqa: F401
    except ImportError as e:
        return {"skipped": f"drake not importable ({e}); pip install '.[peers]'"}
    sys.path.insert(0, str(HERE))
    from peer_drake import plan_set

    return plan_set(sets, args, load_set)


def worker(args: argparse.Namespace) -> int:
    sets = json.loads(args.worker_sets)
    if args.worker in ("vamp", "drake"):  # peers get the float64 problems the judge uses
        import jax

        jax.config.update("jax_enable_x64", True)
    t0, load0 = time.perf_counter(), loadavg()
    if args.worker in ("chomp", "stomp"):
        out = plan_chomp_jax(args.worker, sets)
    elif args.worker == "vamp":
        out = plan_vamp(sets, args.vamp_repeats)
    else:
        out = plan_drake(sets, args)
    out.update(
        planner=args.worker, load_start=load0, load_end=loadavg(), wall_s=time.perf_counter() - t0
    )
    Path(args.raw).write_text(json.dumps(out))
    return 0


# --------------------------------------------------------------------------- judge


def toppra_duration(
    path: np.ndarray, vel: np.ndarray, acc: np.ndarray, gridpoints: int = 1000
) -> float:
    """Time-optimal duration (s) of the natural cubic spline through ``path`` (uniform knots)."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    s = np.linspace(0.0, 1.0, len(path))
    curve = ta.SplineInterpolator(s, path, bc_type="natural")
    cons = [
        constraint.JointVelocityConstraint(np.stack([-vel, vel], 1)),
        constraint.JointAccelerationConstraint(np.stack([-acc, acc], 1)),
    ]
    inst = algo.TOPPRA(
        cons,
        curve,
        gridpoints=np.linspace(0.0, 1.0, gridpoints),
        parametrizer="ParametrizeConstAccel",
    )
    traj = inst.compute_trajectory()
    return float("nan") if traj is None else float(traj.duration)


def polyline_duration(path: np.ndarray, vel: np.ndarray, acc: np.ndarray) -> float:
    """Rest-to-rest toppra time of every straight segment, summed (s)."""
    total = 0.0
    for a, b in zip(path[:-1], path[1:], strict=True):
        if np.max(np.abs(b - a)) < 1e-9:
            continue
        total += toppra_duration(np.stack([a, b]), vel, acc, gridpoints=100)
    return total


class Judge:
    """The one check every planner's output goes through (module docstring)."""

    def __init__(self, resolution: float):
        import chomp_jax as cj
        from chomp_jax.data import mbm_root

        self.resolution = resolution
        self.problems: dict[str, dict[str, Any]] = {}
        self.models: dict[str, Any] = {}
        self.vel: dict[str, np.ndarray] = {}
        self.limits: dict[str, Any] = {}
        for robot_name in ("panda", "baxter"):
            from chomp_jax.robots.mujoco_robot import load_robot

            robot, model = load_robot(mbm_root() / robot_name)
            self.models[robot_name] = model
            lim = cj.load_limits(
                mbm_root() / robot_name / f"{robot_name}.urdf",
                ROOT / "configs" / "limits" / f"{robot_name}.yaml"
                if robot_name == "panda"
                else None,
                joint_names=robot.joint_names,
                missing="error" if robot_name == "panda" else "unbounded",
            )
            self.vel[robot_name] = np.asarray(lim.velocity, np.float64)
            self.limits[robot_name] = lim if robot_name == "panda" else None
        self._tp: dict[int, Any] = {}

    def problem(self, ps_name: str, limit: int | None, name: str) -> Any:
        if ps_name not in self.problems:
            _, _, probs = load_set(ps_name, limit, np.float64)
            self.problems[ps_name] = {p.name: p for _, p in probs}
        return self.problems[ps_name][name]

    def check(self, robot_name: str, prob: Any, path: np.ndarray, curve: str) -> dict[str, Any]:
        from chomp_jax.collision.check import check_trajectory_mujoco, densify_path

        dense = densify_path(path, self.resolution, curve)
        chk = check_trajectory_mujoco(self.models[robot_name], prob.world, dense)
        return {
            "valid": bool(chk["valid"]),
            "world_min": float(chk["world_min"]),
            "self_min": float(chk["self_min"]),
            "limits_ok": bool(chk["limits_ok"]),
            "length": float(np.linalg.norm(np.diff(dense, axis=0), axis=1).sum()),
            "checked": len(dense),
        }

    def peak_jerk(self, path: np.ndarray) -> tuple[float, float]:
        """``(duration, peak jerk)`` of chomp_jax's ``time_parameterize`` (Panda limits)."""
        import jax
        import jax.numpy as jnp

        import chomp_jax as cj

        with jax.enable_x64(True):
            n = len(path)
            if n not in self._tp:
                lim = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), self.limits["panda"])
                self._tp[n] = (
                    jax.jit(lambda w, lm: cj.time_parameterize(w, lm, 0.01, max_duration=30.0)),
                    lim,
                )
            fn, lim = self._tp[n]
            tr = jax.device_get(fn(jnp.asarray(path, jnp.float64), lim))
            if not bool(tr.ok):
                return float("nan"), float("nan")
            return float(tr.duration), float(np.max(tr.peak_jerk))

    def judge(self, row: dict[str, Any], limit: int | None) -> dict[str, Any]:
        ps_name = row["problem_set"]
        robot_name = SETS[ps_name][0]
        out = {k: row[k] for k in ("problem_set", "scene", "problem", "claimed", "time_s")}
        out["valid"] = False
        if not row["claimed"] or row["path"] is None:
            return out
        prob = self.problem(ps_name, limit, row["problem"])
        path = np.asarray(row["path"], np.float64)
        ends = bool(
            np.allclose(path[0], np.asarray(prob.start), atol=1e-5)
            and np.allclose(path[-1], np.asarray(prob.goal), atol=1e-5)
        )
        chk = self.check(robot_name, prob, path, row["curve"])
        out.update(
            endpoints_ok=ends,
            valid=bool(ends and chk["valid"]),
            curve=row["curve"],
            waypoints=len(path),
            world_min=chk["world_min"],
            self_min=chk["self_min"],
            path_length=chk["length"],
        )
        vel = self.vel[robot_name]
        acc = np.full_like(vel, ISSUE_ACC)
        if row["curve"] == "spline":
            spline = {k: chk[k] for k in ("valid", "world_min")}
            out["motion_time_s"] = toppra_duration(path, vel, acc)
            out["spline_motion_time_s"] = out["motion_time_s"]
        else:
            spline = self.check(robot_name, prob, path, "spline") if len(path) > 2 else chk
            out["motion_time_s"] = polyline_duration(path, vel, acc)
            out["spline_motion_time_s"] = toppra_duration(path, vel, acc)
        out["spline_valid"] = bool(ends and spline["valid"])
        if self.limits[robot_name] is not None:
            out["tp_motion_time_s"], out["peak_jerk"] = self.peak_jerk(path)
        out["polished_blocks"] = row.get("extra", {}).get("polished_blocks", 0)
        if out["valid"] and "first_valid_path" in row:
            # chomp_jax's first valid trajectory before polishing, judged the same way.
            again = {k: v for k, v in row.items() if k != "first_valid_path"}
            first = self.judge({**again, "path": row["first_valid_path"], "extra": {}}, limit)
            out["first_valid"] = {k: first.get(k) for k in FIRST_VALID_KEYS}
        elif out["valid"] and row["curve"] == "spline":
            out["first_valid"] = {k: out.get(k) for k in FIRST_VALID_KEYS}
        return out


# --------------------------------------------------------------------------- tables


def _med(xs: list[float]) -> float | None:
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(np.median(xs)) if xs else None


def _p95(xs: list[float]) -> float | None:
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(np.percentile(xs, 95)) if xs else None


def summarize(
    planner: str, ps_name: str, verdicts: list[dict[str, Any]], raw: dict[str, Any]
) -> dict[str, Any]:
    valid = [v for v in verdicts if v["valid"]]
    times = [v["time_s"] for v in verdicts]
    row = {
        "planner": planner,
        "label": LABELS[planner],
        "problem_set": ps_name,
        "problems": len(verdicts),
        "claimed": sum(v["claimed"] for v in verdicts),
        "success": len(valid),
        "median_time_s": _med(times),
        "p95_time_s": _p95(times),
        "median_time_valid_s": _med([v["time_s"] for v in valid]),
        "median_path_length": _med([v["path_length"] for v in valid]),
        "median_motion_time_s": _med([v["motion_time_s"] for v in valid]),
        "median_min_clearance": _med([v["world_min"] for v in valid]),
        "spline_valid": sum(v.get("spline_valid", False) for v in verdicts),
        "median_spline_motion_time_s": _med(
            [v["spline_motion_time_s"] for v in verdicts if v.get("spline_valid")]
        ),
        "median_peak_jerk": _med([v.get("peak_jerk") for v in verdicts if v.get("spline_valid")]),
        "median_tp_motion_time_s": _med(
            [v.get("tp_motion_time_s") for v in verdicts if v.get("spline_valid")]
        ),
        "compile_s": raw.get("compile_s", {}).get(SETS[ps_name][0]),
        **first_valid_summary(valid),
        "load_start": raw.get("load_start"),
        "load_end": raw.get("load_end"),
    }
    return row


def first_valid_summary(valid: list[dict[str, Any]]) -> dict[str, Any]:
    """Medians over chomp_jax's valid results of their first valid trajectory (before
    ``polish_blocks`` of polishing; the returned one where nothing was polished)."""
    firsts = [v["first_valid"] for v in valid if "first_valid" in v]
    if not firsts:
        return {}
    return {
        "first_valid_judged_valid": sum(bool(f["valid"]) for f in firsts),
        "median_first_valid_motion_time_s": _med([f["motion_time_s"] for f in firsts]),
        "median_first_valid_tp_motion_time_s": _med([f.get("tp_motion_time_s") for f in firsts]),
        "median_first_valid_path_length": _med([f["path_length"] for f in firsts]),
        "median_first_valid_min_clearance": _med([f["world_min"] for f in firsts]),
        "median_polished_blocks": _med([v.get("polished_blocks", 0) for v in valid]),
    }


def _f(x: Any, fmt: str) -> str:
    return "–" if x is None else format(x, fmt)


def _time(x: float | None) -> str:
    if x is None:
        return "–"
    return f"{1e3 * x:.2f} ms" if x < 0.1 else f"{x:.2f} s"


def tables(rows: list[dict[str, Any]], skipped: dict[str, str]) -> str:
    out = []
    for ps_name in SETS:
        sel = [r for r in rows if r["problem_set"] == ps_name]
        if not sel and not any(k.endswith(ps_name) for k in skipped):
            continue
        n = sel[0]["problems"] if sel else 0
        out.append(f"\n### {ps_name} ({', '.join(SETS[ps_name][1])}), {n} problems\n")
        out.append(
            "| planner | valid (judged) / claimed | median / p95 time | median path "
            "length (rad) | median min clearance (mm) | median motion time, validated "
            "curve (s) | spline through waypoints: valid, median motion time (s) | "
            "median peak jerk (rad/s³), chomp_jax timing: motion time (s) | compile (s) "
            "| load |"
        )
        out.append("|" + "---|" * 10)
        for r in sel:
            clear = r["median_min_clearance"]
            out.append(
                f"| {r['label']} | {r['success']}/{r['problems']} ({r['claimed']}) | "
                f"{_time(r['median_time_s'])} / {_time(r['p95_time_s'])} | "
                f"{_f(r['median_path_length'], '.2f')} | "
                f"{_f(None if clear is None else 1e3 * clear, '.1f')} | "
                f"{_f(r['median_motion_time_s'], '.2f')} | {r['spline_valid']}, "
                f"{_f(r['median_spline_motion_time_s'], '.2f')} | "
                f"{_f(r['median_peak_jerk'], '.0f')}, {_f(r['median_tp_motion_time_s'], '.2f')} | "
                f"{_f(r['compile_s'], '.1f')} | {r['load_start'][0] if r['load_start'] else '–'}"
                f" → {r['load_end'][0] if r['load_end'] else '–'} |"
            )
        polished = [r for r in sel if "median_first_valid_motion_time_s" in r]
        if polished:
            out.append(
                "\nchomp_jax before and after polishing (`polish_blocks`; the first valid "
                "trajectory of each valid result, judged the same way):\n"
            )
            out.append(
                "| planner | median blocks polished | first valid: judged valid | median "
                "motion time, first valid → returned (s) | chomp_jax timing (s) | median path "
                "length (rad) | median min clearance (mm) |"
            )
            out.append("|" + "---|" * 7)
            for r in polished:
                c0, c1 = r["median_first_valid_min_clearance"], r["median_min_clearance"]
                out.append(
                    f"| {r['label']} | {_f(r['median_polished_blocks'], '.0f')} | "
                    f"{r['first_valid_judged_valid']}/{r['success']} | "
                    f"{_f(r['median_first_valid_motion_time_s'], '.2f')} → "
                    f"{_f(r['median_motion_time_s'], '.2f')} | "
                    f"{_f(r['median_first_valid_tp_motion_time_s'], '.2f')} → "
                    f"{_f(r['median_tp_motion_time_s'], '.2f')} | "
                    f"{_f(r['median_first_valid_path_length'], '.2f')} → "
                    f"{_f(r['median_path_length'], '.2f')} | "
                    f"{_f(None if c0 is None else 1e3 * c0, '.1f')} → "
                    f"{_f(None if c1 is None else 1e3 * c1, '.1f')} |"
                )
        for key, why in skipped.items():
            if key.endswith(ps_name) or "/" not in key:
                out.append(f"\n{key.split('/')[0]}: skipped: {why}")
    return "\n".join(out)


# --------------------------------------------------------------------------- main


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:  # pragma: no cover
        pass
    return f"{cpu}, {os.cpu_count()} cores"


def write(out: Path, meta: dict[str, Any], rows: list, verdicts: list, skipped: dict) -> str:
    """Write ``out`` (JSON) and its ``.md`` tables; return the tables."""
    order = {p: i for i, p in enumerate(PLANNERS)}
    rows = sorted(rows, key=lambda r: (list(SETS).index(r["problem_set"]), order[r["planner"]]))
    md = tables(rows, skipped)
    out.write_text(
        json.dumps({"meta": meta, "rows": rows, "problems": verdicts}, indent=1, default=float)
    )
    runs = meta["runs"] if "runs" in meta else [meta]
    head = "\n".join(
        f"`{m['command']}`, {m['date']}, {m['machine']}, {m['device']}, load at end {m['load_end']}"
        for m in runs
    )
    out.with_suffix(".md").write_text(f"{head}\n{md}\n")
    return md


def merge(paths: list[Path], out: Path) -> int:
    """Combine earlier outputs (later files win per planner and set) into ``out``."""
    rows: dict[tuple[str, str], dict] = {}
    verdicts: dict[tuple[str, str], list] = {}
    skipped, runs = {}, []
    for path in paths:
        d = json.loads(path.read_text())
        runs += d["meta"].get("runs", [d["meta"]])
        skipped.update(d["meta"].get("skipped", {}))
        for r in d["rows"]:
            key = (r["planner"], r["problem_set"])
            rows[key] = r
            verdicts[key] = [v for v in d["problems"] if (v["planner"], v["problem_set"]) == key]
    meta = {"runs": runs, "skipped": skipped}
    md = write(out, meta, list(rows.values()), [v for vs in verdicts.values() for v in vs], skipped)
    print(md)
    print(f"\nwrote {out} and {out.with_suffix('.md')}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planners", nargs="*", default=list(PLANNERS), choices=PLANNERS)
    ap.add_argument("--sets", nargs="*", default=list(SETS), choices=list(SETS))
    ap.add_argument(
        "--quick", action="store_true", help="5 / 3 / 1 problems per easy / hard / Baxter scene"
    )
    ap.add_argument(
        "--limit",
        type=int,
        default=None,
        help="problems per scene for every set (0: all; default 20 / 10 / 2 for "
        "easy / hard / Baxter scenes)",
    )
    ap.add_argument(
        "--resolution",
        type=float,
        default=0.005,
        help="largest per-joint step (rad) between judged configurations",
    )
    ap.add_argument("--vamp-repeats", type=int, default=5)
    ap.add_argument(
        "--drake-time-limit",
        type=float,
        default=10.0,
        help="seconds per Drake problem, all attempts (SNOPT counts CPU time)",
    )
    ap.add_argument("--out", type=Path, default=HERE / "peers.json")
    ap.add_argument("--worker", choices=PLANNERS, help=argparse.SUPPRESS)
    ap.add_argument("--worker-sets", help=argparse.SUPPRESS)
    ap.add_argument("--raw", help=argparse.SUPPRESS)
    ap.add_argument(
        "--merge",
        nargs="+",
        type=Path,
        metavar="JSON",
        help="only combine earlier outputs into --out (a later file's planner and set replace "
        "an earlier one's)",
    )
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args)
    if args.merge:
        return merge(args.merge, args.out)

    limits = LIMITS["quick" if args.quick else "default"]
    sets = {s: (None if args.limit == 0 else args.limit or limits[s]) for s in args.sets}
    started = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    t_start = time.perf_counter()
    print(f"peers: {args.planners} on {sets}; load {loadavg()}", flush=True)
    raws: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.planners:
            raw_path = Path(tmp) / f"{name}.json"
            cmd = [
                sys.executable,
                str(Path(__file__).resolve()),
                "--worker",
                name,
                "--worker-sets",
                json.dumps(sets),
                "--raw",
                str(raw_path),
                "--vamp-repeats",
                str(args.vamp_repeats),
                "--drake-time-limit",
                str(args.drake_time_limit),
            ]
            t0 = time.perf_counter()
            print(f"[{name}] planning in its own process; load {loadavg()}", flush=True)
            proc = subprocess.run(cmd, cwd=ROOT)
            if proc.returncode != 0 or not raw_path.is_file():
                raws[name] = {"skipped": f"worker exited with status {proc.returncode}"}
            else:
                raws[name] = json.loads(raw_path.read_text())
            print(
                f"[{name}] done in {time.perf_counter() - t0:.0f} s"
                + (f": SKIPPED: {raws[name]['skipped']}" if "skipped" in raws[name] else ""),
                flush=True,
            )

    import jax

    jax.config.update("jax_enable_x64", True)  # the judge loads problems in float64
    judge = Judge(args.resolution)
    rows, verdicts, skipped = [], [], {}
    for name, raw in raws.items():
        if "skipped" in raw:
            skipped[name] = raw["skipped"]
            continue
        for ps_name, why in raw.get("skipped_sets", {}).items():
            skipped[f"{name}/{ps_name}"] = why
        t0 = time.perf_counter()
        for ps_name in sets:
            vs = [
                dict(planner=name, **judge.judge(r, sets[ps_name]))
                for r in raw["rows"]
                if r["problem_set"] == ps_name
            ]
            if vs:
                verdicts += vs
                rows.append(summarize(name, ps_name, vs, raw))
        print(f"[{name}] judged in {time.perf_counter() - t0:.0f} s; load {loadavg()}", flush=True)
    for key, why in skipped.items():
        print(f"SKIPPED {key}: {why}")
    meta = {
        "command": "python benchmarks/peers.py "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "date": started,
        "wall_s": round(time.perf_counter() - t_start, 1),
        "machine": machine(),
        "device": f"{jax.devices()[0].platform}: {jax.devices()[0].device_kind}",
        "load_end": loadavg(),
        "limits_per_scene": sets,
        "resolution": args.resolution,
        "judge": "check_trajectory_mujoco on densify_path(curve, resolution) + end points "
        "(experiments/verify_mbm.py's test); toppra URDF v + 15 rad/s²",
        "planners": {
            k: {
                kk: v.get(kk)
                for kk in ("version", "settings", "compile_s", "load_start", "load_end", "wall_s")
            }
            for k, v in raws.items()
            if "skipped" not in v
        },
        "skipped": skipped,
    }
    md = write(args.out, meta, rows, verdicts, skipped)
    print(md)
    print(f"\nwrote {args.out} and {args.out.with_suffix('.md')}; {meta['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
