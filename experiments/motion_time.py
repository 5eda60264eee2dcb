"""What drives the motion time of chomp_jax's trajectories; what polishing gains (issues 14, 19).

On the first ``--limit`` problems of each easy MotionBenchMaker Panda scene (box,
bookshelf_small, table_pick), every variant below plans every problem, interleaved (problem
1: A, B, C, ...; problem 2: A, B, C, ...), with one stepped solve (``chomp_jax.solve_stepper``,
one jitted block per call) per variant and problem, run with ``polish_blocks = max(--polish)``.
The solve loop is deterministic, so the ``Result`` that ``solve(..., polish_blocks=k)``
returns is ``finish`` of the state after the block where a run with ``k`` stops (the first
valid block + k, or earlier when the budget is spent or every seed converged): one run per
variant gives every ``k`` of ``--polish``.

Variants (``--variants``): the CHOMP defaults; ``derivative_weights`` (velocity,
acceleration[, jerk] terms of K) (1, 1), (0, 1, 1), (0, 0.3, 1); a smaller ``clearance``;
a smaller ``obstacle_weight``; T = 16 and 24 waypoints.

Metrics of each returned trajectory (the natural C² spline through its waypoints, the curve
``solve`` validates):

* valid: MuJoCo C (``check_trajectory_mujoco`` on ``densify_path(..., "spline")`` at
  0.005 rad, experiments/verify_mbm.py's test) and the end points; its smallest robot-world
  distance is the clearance (mm, measured to 100 mm);
* motion time: ``chomp_jax.time_parameterize`` (float64, 10 ms) under the URDF velocity and
  ``configs/limits/panda.yaml`` acceleration and jerk limits ("Panda limits"), and toppra under
  the URDF velocities and 15 rad/s² on every joint ("issue protocol", the figure Drake's
  1.20 s is quoted in);
* path length L (rad, joint-space L2 along the spline), the velocity-limited time
  T_v = ∫ max_j |q_j'(s)| / v_j ds (the motion time if accelerations were free), and the
  acceleration share 1 − T_v / motion time (the time spent on curvature, starting and
  stopping); the spline's bending ∫‖q''(s)‖² ds (s ∈ [0, 1]).
* time to valid: wall time of the stepped solve up to the block where it stops (host
  dispatch per block included, so slightly above ``solve``'s own time).

Prints one table (variant x k), the Spearman rank correlations of the motion time with L,
T_v and the bending over all valid trajectories, and writes ``--out`` (JSON, every row).

    python experiments/motion_time.py [--limit 20] [--polish 0 2 5 10]
        [--variants defaults jerk clear05 ...] [--out runs/motion_time.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from scipy.interpolate import CubicSpline
from scipy.stats import spearmanr

import chomp_jax as cj
from chomp_jax import runtime
from chomp_jax.collision.check import check_trajectory_mujoco, densify_path
from chomp_jax.data import mbm_root
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.mujoco_robot import load_robot
from chomp_jax.solver.solve import schedule_blocks

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing_mbm import ISSUE_ACC, toppra_duration  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENES = ("box", "bookshelf_small", "table_pick")

VARIANTS = {
    # label: (num_waypoints, Chomp keyword overrides)
    "defaults": (32, {}),
    "w=(1,1)": (32, {"derivative_weights": (1.0, 1.0)}),
    "w=(0,1,1)": (32, {"derivative_weights": (0.0, 1.0, 1.0)}),
    "w=(0,0.3,1)": (32, {"derivative_weights": (0.0, 0.3, 1.0)}),
    "clearance=0.05": (32, {"clearance": 0.05}),
    "obstacle_weight=300": (32, {"obstacle_weight": 300.0}),
    "w=(0,1,1) clearance=0.05": (32, {"derivative_weights": (0.0, 1.0, 1.0),
                                      "clearance": 0.05}),
    "polish_clearance_scale=1": (32, {"polish_clearance_scale": 1.0}),
    "polish_clearance_scale=0.25": (32, {"polish_clearance_scale": 0.25}),
    "T=16": (16, {}),
    "T=24": (24, {}),
}


JUDGED = ("valid", "clearance", "motion_s", "issue_s", "length", "t_vel", "bend")
"""Row keys that depend on the trajectory only."""


def loadavg() -> float:
    return float(Path("/proc/loadavg").read_text().split()[0])


class Stepped:
    """Jitted stepper functions of one static configuration (one compile each)."""

    def __init__(self, num_waypoints: int, polish: int, num_seeds: int):
        st = cj.solve_stepper(num_waypoints=num_waypoints, num_seeds=num_seeds,
                              polish_blocks=polish)
        self.init = runtime.cpu_jit(st.init)
        self.advance = runtime.cpu_jit(st.advance)
        self.running = runtime.cpu_jit(st.running)
        self.finish = runtime.cpu_jit(st.finish)
        self.schedule = schedule_blocks()  # the stepper's default check_every

    def run(self, problem, planner, key, ks: list[int]) -> dict[int, tuple]:
        """``{k: (Result, seconds)}``: what ``solve(polish_blocks=k)`` returns, and its time."""
        t0 = time.perf_counter()
        state = jax.block_until_ready(self.init(problem, planner, key))
        states, times = [state], [time.perf_counter() - t0]
        while bool(self.running(problem, planner, key, state)):
            state = jax.block_until_ready(self.advance(problem, planner, key, state))
            states.append(state)
            times.append(time.perf_counter() - t0)
        out = {}
        for k in ks:
            stop = len(states) - 1
            for b, s in enumerate(states[1:], 1):
                first = int(s.first_block)
                since_restart = int(s.block) - int(s.restart_block)
                global_polish = (bool(s.global_seeded)
                                 and since_restart < self.schedule.global_polish)
                if first >= 0 and int(s.block) - first >= k and not global_polish:
                    stop = b
                    break
            t1 = time.perf_counter()
            res = jax.device_get(self.finish(problem, planner, key, states[stop]))
            out[k] = (res, times[stop] + time.perf_counter() - t1)
        return out


def spline_metrics(traj: np.ndarray, vel: np.ndarray) -> dict[str, float]:
    s = np.linspace(0.0, 1.0, len(traj))
    sp = CubicSpline(s, traj, bc_type="natural")
    u = np.linspace(0.0, 1.0, 4001)
    d1, d2 = sp(u, 1), sp(u, 2)
    du = u[1] - u[0]
    speed = np.linalg.norm(d1, axis=1)
    return {
        "length": float(np.trapezoid(speed, dx=du)),
        "t_vel": float(np.trapezoid(np.max(np.abs(d1) / vel, axis=1), dx=du)),
        "bend": float(np.trapezoid(np.sum(d2 ** 2, axis=1), dx=du)),
    }


def make_timer(limits):
    with jax.enable_x64(True):
        lim = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), limits)
        fn = jax.jit(lambda w: cj.time_parameterize(w, lim, 0.01, max_duration=20.0))

    def timer(traj: np.ndarray) -> float:
        with jax.enable_x64(True):
            tr = jax.device_get(fn(jnp.asarray(traj, jnp.float64)))
        return float(tr.duration) if bool(tr.ok) else float("nan")

    return timer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=int, default=20, help="problems per scene")
    ap.add_argument("--scenes", nargs="*", default=list(SCENES))
    ap.add_argument("--polish", nargs="*", type=int, default=[0, 2, 5, 10])
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--num-seeds", type=int, default=16)
    ap.add_argument("--out", type=Path, default=Path("runs/motion_time.json"))
    ap.add_argument("--table", type=Path, default=None,
                    help="only print the table of the rows of an earlier run's .jsonl")
    args = ap.parse_args()
    if args.table is not None:
        rows = [json.loads(line) for line in args.table.read_text().splitlines()]
        done = {}
        for r in rows:
            done.setdefault(r["problem"], set()).add((r["variant"], r["k"]))
        most = max(len(v) for v in done.values())
        full = {p for p, v in done.items() if len(v) == most}  # problems every variant ran
        rows = [r for r in rows if r["problem"] in full]
        print(table(rows, list(dict.fromkeys(r["variant"] for r in rows)),
                    sorted({r["k"] for r in rows}), len(full)))
        return
    runtime.enable_persistent_cache()
    ks = sorted(set(args.polish))
    robot, model = load_robot(mbm_root() / "panda")
    limits = cj.load_limits(mbm_root() / "panda" / "panda.urdf",
                            ROOT / "configs" / "limits" / "panda.yaml",
                            joint_names=robot.joint_names)
    vel = np.asarray(limits.velocity, np.float64)
    timer = make_timer(limits)
    probs = []
    for scene in args.scenes:
        probs += load_scene_folder(mbm_root() / "panda" / scene, robot, limit=args.limit)
    ps = runtime.ProblemSet.from_problems(probs)
    keys = runtime.problem_keys(0, len(ps))
    ps64 = {}  # the judge's float64 problems (host arrays)
    with jax.enable_x64(True):
        for scene in args.scenes:
            for p in load_scene_folder(mbm_root() / "panda" / scene, robot, limit=args.limit,
                                       dtype=np.float64):
                ps64[p.name] = jax.tree.map(np.asarray, (p.world, p.start, p.goal))
    steppers: dict[int, Stepped] = {}
    planners = {}
    for v in args.variants:
        num_t, kw = VARIANTS[v]
        if num_t not in steppers:
            steppers[num_t] = Stepped(num_t, max(ks), args.num_seeds)
        planners[v] = cj.Chomp(**kw)
    for v in args.variants:  # compile (and run once) every configuration, untimed
        steppers[VARIANTS[v][0]].run(ps.take(0), planners[v], keys[0], ks)
    load0 = loadavg()
    print(f"{len(ps)} problems x {len(args.variants)} variants, polish {ks}; load {load0}",
          flush=True)
    rows = []
    args.out.parent.mkdir(parents=True, exist_ok=True)
    stream = args.out.with_suffix(".jsonl").open("w")  # rows as they come
    t_start = time.perf_counter()
    for i in range(len(ps)):
        problem = ps.take(i)
        world64, start64, goal64 = ps64[ps.names[i]]
        for v in args.variants:
            num_t, _ = VARIANTS[v]
            out = steppers[num_t].run(problem, planners[v], keys[i], ks)
            judged: dict[bytes, dict] = {}  # the same trajectory at several k: judged once
            for k, (res, secs) in out.items():
                row = {"problem": ps.names[i], "variant": v, "k": k, "time_s": secs,
                       "success": bool(res.success),
                       "polished_blocks": int(res.polished_blocks),
                       "cost": float(res.cost), "first_valid_cost": float(res.first_valid_cost)}
                traj = np.asarray(res.trajectory, np.float64)
                if row["success"] and traj.tobytes() in judged:
                    row.update(judged[traj.tobytes()])
                elif row["success"]:
                    dense = densify_path(traj, 0.005, "spline")
                    chk = check_trajectory_mujoco(model, world64, dense)
                    ends = (np.allclose(traj[0], start64, atol=1e-5)
                            and np.allclose(traj[-1], goal64, atol=1e-5))
                    row.update(valid=bool(chk["valid"]) and ends,
                               clearance=float(chk["world_min"]),
                               motion_s=timer(traj),
                               issue_s=toppra_duration(traj, vel, np.full_like(vel, ISSUE_ACC)),
                               **spline_metrics(traj, vel))
                    judged[traj.tobytes()] = {k: row[k] for k in JUDGED}
                rows.append(row)
                stream.write(json.dumps(row) + "\n")
                stream.flush()
        if (i + 1) % 10 == 0:
            print(f"  {i + 1}/{len(ps)} problems, {time.perf_counter() - t_start:.0f} s, "
                  f"load {loadavg()}", flush=True)
    load1 = loadavg()
    args.out.write_text(json.dumps({"load": [load0, load1], "rows": rows}, indent=0))
    print(table(rows, args.variants, ks, len(ps)))
    print(f"\nload {load0} -> {load1}; {time.perf_counter() - t_start:.0f} s; wrote {args.out}")


def _med(xs):
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(np.median(xs)) if xs else float("nan")


def table(rows: list[dict], variants: list[str], ks: list[int], n: int) -> str:
    out = ["| variant | polish blocks k | solved | valid (MuJoCo C) | median motion, Panda "
           "limits (s) | median motion, issue protocol (s) | mean issue protocol (s) | "
           "median L (rad) | median T_v (s) | median acceleration share | median bending | "
           "median clearance (mm) | median / p95 time to valid (s) | median blocks polished |",
           "|" + "---|" * 14]
    for v in variants:
        for k in ks:
            sel = [r for r in rows if r["variant"] == v and r["k"] == k]
            ok = [r for r in sel if r["success"]]
            good = [r for r in ok if r["valid"]]
            t = [r["time_s"] for r in sel]
            share = [1 - r["t_vel"] / r["motion_s"] for r in good]
            out.append(
                f"| {v} | {k} | {len(ok)}/{len(sel)} | {len(good)} | "
                f"{_med([r['motion_s'] for r in good]):.3f} | "
                f"{_med([r['issue_s'] for r in good]):.3f} | "
                f"{np.mean([r['issue_s'] for r in good]):.3f} | "
                f"{_med([r['length'] for r in good]):.2f} | "
                f"{_med([r['t_vel'] for r in good]):.3f} | {_med(share):.2f} | "
                f"{_med([r['bend'] for r in good]):.1f} | "
                f"{1e3 * _med([r['clearance'] for r in good]):.1f} | "
                f"{_med(t):.2f} / {np.percentile(t, 95):.2f} | "
                f"{_med([r['polished_blocks'] for r in ok]):.0f} |")
    good = [r for r in rows if r.get("valid")]
    m = np.array([r["motion_s"] for r in good])
    lines = ["", f"Spearman rank correlation with the motion time (Panda limits), "
             f"{len(good)} valid trajectories:"]
    for name in ("length", "t_vel", "bend"):
        rho = spearmanr(m, [r[name] for r in good]).statistic
        lines.append(f"  {name}: {rho:.2f}")
    return "\n".join(out + lines)


if __name__ == "__main__":
    main()
