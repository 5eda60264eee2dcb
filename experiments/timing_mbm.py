"""Timed trajectories of solved MotionBenchMaker Panda problems (issue 14).

Solves the Panda dev scenes with CHOMP's defaults (T = 32, 8 seeds, batch 1, as
``configs/mbm_panda.yaml``; solve validates the natural C² spline through the waypoints),
confirms each solution's spline with MuJoCo C (``densify_path(..., "spline")``, 0.005 rad),
times every spline under the Panda's
limits (URDF velocity, ``configs/limits/panda.yaml`` acceleration and jerk) with
``chomp_jax.time_parameterize`` in one vmapped call at 1 ms, and checks the samples by finite
differences at 1 kHz. toppra (PyPI) gives the time-optimal duration of the same splines under
the velocity and acceleration limits, and under the issue's protocol (URDF velocity limits and
15 rad/s² on every joint, no jerk limit). ``--study`` repeats the timing for other waypoint counts
and smoothness weights on the first ``--study-limit`` problems of each scene. ``--results``
only times the successes of a run's ``results.jsonl`` (``chomp-jax run`` with
``timing.enabled``): their motion time under the Panda's limits (the run's ``duration_s``, and
``first_valid_duration_s`` before polishing) and toppra's under the issue protocol.

    python experiments/timing_mbm.py [--scenes box bookshelf_small table_pick] [--limit N]
        [--study] [--study-limit 20] [--out runs/timing_mbm]
    python experiments/timing_mbm.py --results runs/mbm_panda/results.jsonl

Timing runs in float64 (``jax.enable_x64``); solving in the default float32.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import chomp_jax as cj
from chomp_jax import runtime
from chomp_jax.collision.check import check_trajectory_mujoco, densify_path
from chomp_jax.data import mbm_root
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.mujoco_robot import load_robot

ROOT = Path(__file__).resolve().parents[1]
SCENES = ("box", "bookshelf_small", "table_pick")
FD_TOL = 1e-6
DT = 1e-3
ISSUE_ACC = 15.0  # the issue's protocol: URDF velocity limits and 15 rad/s² on every joint


def solve_scene(robot, scene, limit, num_waypoints, weights, seed=0):
    """Solve one scene's problems with CHOMP; return the ProblemSet and host Results."""
    problems = load_scene_folder(mbm_root() / "panda" / scene, robot, limit=limit)
    ps = runtime.ProblemSet.from_problems(problems)
    planner = cj.Chomp() if weights is None else cj.Chomp(derivative_weights=tuple(weights))
    opts = {"num_waypoints": num_waypoints, "num_seeds": 8}
    out = runtime.solve_batched(ps, planner, runtime.problem_keys(seed, len(ps)), opts,
                                batch_size=1, warmup=True)
    return ps, out


def spline_valid(robot, ps, paths, idx):
    """MuJoCo C confirms the spline through each solved path (sampled at 0.005 rad)."""
    return np.array([bool(check_trajectory_mujoco(
        robot, ps.world(i), densify_path(np.asarray(w, np.float64), 0.005, "spline"))["valid"])
        for i, w in zip(idx, paths, strict=True)])


def toppra_duration(waypoints, vel, acc, gridpoints=1000):
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    path = ta.SplineInterpolator(np.linspace(0, 1, len(waypoints)), waypoints, bc_type="natural")
    cons = [constraint.JointVelocityConstraint(np.stack([-vel, vel], 1)),
            constraint.JointAccelerationConstraint(np.stack([-acc, acc], 1))]
    inst = algo.TOPPRA(cons, path, gridpoints=np.linspace(0, 1, gridpoints),
                       parametrizer="ParametrizeConstAccel")
    return float(inst.compute_trajectory().duration)


def time_paths(paths, limits, max_duration=8.0, chunk=64):
    """Time (N, T, dof) paths at 1 ms in float64, in vmapped chunks; FD check each."""
    with jax.enable_x64(True):
        lim = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), limits)
        fn = jax.jit(jax.vmap(lambda w, lm: cj.time_parameterize(w, lm, DT,
                                                                  max_duration=max_duration),
                              in_axes=(0, None)))
        rows = []
        for start in range(0, len(paths), chunk):
            part = np.asarray(paths[start:start + chunk], np.float64)
            pad = np.concatenate([part, np.repeat(part[-1:], chunk - len(part), 0)])
            tr = jax.device_get(fn(jnp.asarray(pad), lim))
            for i in range(len(part)):
                n = int(tr.length[i])
                q = tr.position[i, :n]
                fd = [np.abs(np.diff(q, k, axis=0)).max(axis=0) / DT**k for k in (1, 2, 3)]
                ratios = [f / np.asarray(x) for f, x in
                          zip(fd, (lim.velocity, lim.acceleration, lim.jerk), strict=True)]
                rows.append({
                    "duration": float(tr.duration[i]), "ok": bool(tr.ok[i]),
                    "peak_jerk": float(tr.peak_jerk[i].max()),
                    "jerk_ratio": float(tr.jerk_ratio[i].max()),
                    "time_scale": float(tr.time_scale[i]),
                    "fd_violations": [int(np.sum(r > 1 + FD_TOL)) for r in ratios],
                    "fd_max_ratio": [float(r.max()) for r in ratios],
                })
    return rows


def summarize(label, rows, opt, opt_nojerk=None):
    d = np.array([r["duration"] for r in rows])
    viol = np.array([r["fd_violations"] for r in rows]).reshape(-1, 3)
    ratio = d / np.array(opt) if opt is not None else None
    line = {"label": label, "timed": len(rows), "ok": sum(r["ok"] for r in rows),
            "paths_violating": int(np.sum(viol.sum(axis=1) > 0)),
            "median_s": float(np.median(d)), "mean_s": float(np.mean(d)),
            "median_peak_jerk": float(np.median([r["peak_jerk"] for r in rows])),
            "median_jerk_ratio": float(np.median([r["jerk_ratio"] for r in rows]))}
    if ratio is not None:
        line.update(toppra_median_s=float(np.median(opt)), toppra_mean_s=float(np.mean(opt)),
                    ours_over_toppra_median=float(np.median(ratio)),
                    ours_over_toppra_min=float(ratio.min()),
                    ours_over_toppra_max=float(ratio.max()))
    if opt_nojerk is not None:
        line["nojerk_over_toppra_max"] = float(np.max(opt_nojerk))
        line["nojerk_over_toppra_median"] = float(np.median(opt_nojerk))
    return line


def run(robot, limits, scenes, limit, num_waypoints, weights, label, check=True):
    per_scene = {}
    for scene in scenes:
        t0 = time.perf_counter()
        ps, out = solve_scene(robot, scene, limit, num_waypoints, weights)
        res = out.result
        idx = np.flatnonzero(np.asarray(res.success))
        paths = np.asarray(res.trajectory)[idx]
        solve_s = time.perf_counter() - t0
        valid = spline_valid(robot, ps, paths, idx) if check else np.ones(len(idx), bool)
        vel, acc = np.asarray(limits.velocity), np.asarray(limits.acceleration)
        opt = [toppra_duration(w.astype(np.float64), vel, acc) for w in paths]
        issue = [toppra_duration(w.astype(np.float64), vel, np.full_like(acc, ISSUE_ACC))
                 for w in paths]
        rows = time_paths(paths, limits)
        nojerk = time_paths(paths, limits.replace(jerk=jnp.full(7, jnp.inf)))
        nj_ratio = [r["duration"] / o for r, o in zip(nojerk, opt, strict=True)]
        line = summarize(f"{label} {scene}", rows, opt, nj_ratio)
        line.update(issue_protocol_median_s=float(np.median(issue)),
                    problems=len(ps), solved=len(idx), spline_valid=int(valid.sum()),
                    median_solve_s=float(np.median(out.solve_time_s)),
                    compile_s=float(out.compile_time_s), wall_s=time.perf_counter() - t0,
                    solve_wall_s=solve_s)
        per_scene[scene] = {"line": line, "rows": rows, "opt": opt, "nojerk": nj_ratio,
                            "issue": issue,
                            "paths": paths, "valid": valid,
                            "solve_s": np.asarray(out.solve_time_s)}
        print(json.dumps(line), flush=True)
    rows = [r for s in per_scene.values() for r in s["rows"]]
    opt = [o for s in per_scene.values() for o in s["opt"]]
    nj = [o for s in per_scene.values() for o in s["nojerk"]]
    total = summarize(f"{label} all", rows, opt, nj)
    total.update(issue_protocol_median_s=float(np.median(
                     [o for s in per_scene.values() for o in s["issue"]])),
                 median_solve_s=float(np.median(np.concatenate(
                     [s["solve_s"] for s in per_scene.values()]))),
                 problems=sum(s["line"]["problems"] for s in per_scene.values()),
                 solved=len(rows),
                 spline_valid=int(sum(s["valid"].sum() for s in per_scene.values())))
    return per_scene, total


def table(lines):
    head = ("| run | solved | spline confirmed (MuJoCo C) | 1 kHz violations | median / mean "
            "motion (s) | toppra optimum median / mean (s) | ours / toppra median [min, max] | "
            "jerk off / toppra median [max] | median peak jerk (rad/s³) | toppra, URDF v + "
            "15 rad/s² (issue protocol) median (s) | median solve (s) |")
    out = [head, "|" + "---|" * 11]
    for x in lines:
        out.append(
            f"| {x['label']} | {x['solved']} / {x['problems']} | {x['spline_valid']} | "
            f"{x['paths_violating']} | {x['median_s']:.3f} / {x['mean_s']:.3f} | "
            f"{x['toppra_median_s']:.3f} / {x['toppra_mean_s']:.3f} | "
            f"{x['ours_over_toppra_median']:.3f} [{x['ours_over_toppra_min']:.3f}, "
            f"{x['ours_over_toppra_max']:.3f}] | {x['nojerk_over_toppra_median']:.3f} "
            f"[{x['nojerk_over_toppra_max']:.3f}] | {x['median_peak_jerk']:.0f} | "
            f"{x['issue_protocol_median_s']:.3f} | {x['median_solve_s']:.3f} |")
    return "\n".join(out)


def from_results(path: Path, robot, limits) -> None:
    """Time the successful trajectories of a run's ``results.jsonl`` (``--results``)."""
    recs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    vel, acc = np.asarray(limits.velocity), np.asarray(limits.acceleration)
    lines = []
    for label in sorted({r["label"] for r in recs}):
        by_scene: dict[str, list] = {}
        for r in recs:
            if r["label"] == label:
                by_scene.setdefault(r["scene"], []).append(r)
        for scene, rs in [*by_scene.items(), ("all", [r for v in by_scene.values() for r in v])]:
            good = [r for r in rs if r["success"]]
            paths = np.array([r["trajectory"] for r in good], np.float64)
            issue = [toppra_duration(w, vel, np.full_like(acc, ISSUE_ACC)) for w in paths]
            ours = [r.get("duration_s") for r in good]
            first = [r.get("first_valid_duration_s") for r in good]
            line = {"label": label, "scene": scene, "problems": len(rs), "solved": len(good),
                    "median_motion_s": _median(ours),
                    "median_first_valid_motion_s": _median(first),
                    "issue_protocol_median_s": _median(issue),
                    "median_polished_blocks": _median([r.get("polished_blocks")
                                                       for r in good]),
                    "median_solve_s": _median([r["solve_time_s"] for r in rs]),
                    "p95_solve_s": float(np.percentile([r["solve_time_s"] for r in rs], 95))}
            lines.append(line)
            print(json.dumps(line), flush=True)
    head = ("| planner | scene | solved | median motion, Panda limits: first valid → returned "
            "(s) | issue protocol median (s) | median blocks polished | median / p95 solve (s) |")
    out = [head, "|" + "---|" * 7]
    for x in lines:
        out.append(f"| {x['label']} | {x['scene']} | {x['solved']} / {x['problems']} | "
                   f"{x['median_first_valid_motion_s']:.3f} → {x['median_motion_s']:.3f} | "
                   f"{x['issue_protocol_median_s']:.3f} | {x['median_polished_blocks']:.0f} | "
                   f"{x['median_solve_s']:.3f} / {x['p95_solve_s']:.3f} |")
    print("\n".join(out))


def _median(xs):
    xs = [x for x in xs if x is not None]
    return float(np.median(xs)) if xs else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=None,
                    help="only time the successes of this run's results.jsonl (a timed run: "
                    "its duration_s and first_valid_duration_s, and toppra's issue protocol)")
    ap.add_argument("--scenes", nargs="*", default=list(SCENES))
    ap.add_argument("--limit", type=int, default=None, help="problems per scene (all: None)")
    ap.add_argument("--study", action="store_true",
                    help="also vary waypoint count and smoothness weights")
    ap.add_argument("--study-limit", type=int, default=20)
    ap.add_argument("--no-main", action="store_true", help="only the --study runs")
    ap.add_argument("--out", default="runs/timing_mbm")
    args = ap.parse_args()
    runtime.enable_persistent_cache()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    robot = load_robot(mbm_root() / "panda")[0]
    limits = cj.load_limits(mbm_root() / "panda" / "panda.urdf",
                            ROOT / "configs" / "limits" / "panda.yaml",
                            joint_names=robot.joint_names)
    if args.results is not None:
        from_results(args.results, robot, limits)
        return
    lines = []
    if not args.no_main:
        per_scene, total = run(robot, limits, args.scenes, args.limit, 32, None,
                               f"defaults (T=32 w={list(cj.Chomp().derivative_weights)})")
        lines += [s["line"] for s in per_scene.values()] + [total]
        np.savez(out / "paths.npz", **{s: v["paths"] for s, v in per_scene.items()})
        print(table(lines), flush=True)
    if args.study:
        # derivative_weights = (velocity, acceleration[, jerk]) weights in K; None: default.
        variants = [(32, None), (32, (0.0, 1.0)), (16, (0.0, 1.0)), (64, (0.0, 1.0)),
                    (32, (1.0, 0.0)), (32, (1.0, 1.0)),
                    (32, (0.0, 1.0, 1.0)), (32, (0.0, 0.0, 1.0)), (16, (0.0, 1.0, 1.0)),
                    (24, (0.0, 1.0, 1.0))]
        study = []
        for num_t, weights in variants:
            label = f"T={num_t} w={list(weights or cj.Chomp().derivative_weights)}"
            _, total = run(robot, limits, SCENES, args.study_limit, num_t, weights, label)
            study.append(total)
            print(json.dumps(total), flush=True)
        lines += study
        print(table(study), flush=True)
    (out / "timing_mbm.json").write_text(json.dumps(lines, indent=1))
    print(table(lines))


if __name__ == "__main__":
    main()
