"""Compile time of the default MotionBenchMaker solve, per robot and XLA:CPU setting.

Each measurement runs in a fresh interpreter (XLA reads ``XLA_FLAGS`` once, when its backend
starts), lowers ``solve`` for the first problem of a robot's first scene (CHOMP's defaults,
T = 32, 8 seeds as the mbm configs or ``--num-seeds``, through ``runtime.cpu_jit`` as the
CLI compiles it) and compiles it, with the persistent compilation cache off. Settings are
interleaved, round after round, so that a machine whose speed drifts affects them alike; the
table gives the median over rounds of the tracing and lowering time, the XLA compile time
and the StableHLO op count (lines of the lowered module).

    python experiments/compile_time.py --robot panda --robot baxter --rounds 2
    python experiments/compile_time.py --robot panda --seeding local --setting suite
    python experiments/compile_time.py --robot panda --robot baxter --solve 10

With ``--solve N`` it instead measures solve time of the chosen settings (default: library
and legacy) in one interpreter per robot: every program is compiled with per-compilation
options (``runtime.cpu_jit(..., compiler_options=...)``), then the first N problems of every
scene are solved by each, the order rotating from problem to problem, so that all see the
same machine.

    python experiments/compile_time.py --robot baxter --solve 5 --setting library \
        --setting level1 --setting level2

Settings (XLA debug options: appended to the ``XLA_FLAGS`` this process found, or passed as
per-compilation options):

* ``library``: the library's own options (what a user gets);
* ``legacy``: XLA:CPU's legacy fusion emitters (``xla_cpu_use_fusion_emitters=false``);
* ``level0``, ``level1``, ``level2``: XLA's backend (LLVM) optimization level, default 3;
* ``cheap_llvm``: ``xla_llvm_disable_expensive_passes=true``;
* ``suite``: level 0 and legacy emitters, as ``tests/conftest.py`` compiles the test suite;
* ``fast_compile``, ``fast_runtime``: XLA:CPU's optimization presets
  (``xla_cpu_opt_preset``; the default preset is ``CPU_OPT_PRESET_DEFAULT``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

SETTINGS: dict[str, dict[str, bool | int | str]] = {
    "library": {},
    "legacy": {"xla_cpu_use_fusion_emitters": False},
    "level0": {"xla_backend_optimization_level": 0},
    "level1": {"xla_backend_optimization_level": 1},
    "level2": {"xla_backend_optimization_level": 2},
    "cheap_llvm": {"xla_llvm_disable_expensive_passes": True},
    "suite": {"xla_backend_optimization_level": 0, "xla_cpu_use_fusion_emitters": False},
    "fast_compile": {"xla_cpu_opt_preset": "CPU_OPT_PRESET_FAST_COMPILE"},
    "fast_runtime": {"xla_cpu_opt_preset": "CPU_OPT_PRESET_FAST_RUNTIME"},
}
"""Each setting's XLA debug options (on top of the library's own)."""


def flags(setting: str) -> str:
    """A setting as ``XLA_FLAGS`` text (``--name=value`` each)."""
    return " ".join(f"--{k}={str(v).lower() if isinstance(v, bool) else v}"
                    for k, v in SETTINGS[setting].items())

_PREAMBLE = """
import json, sys, time
from functools import partial
from pathlib import Path
import jax
import jax.numpy as jnp
from chomp_jax import Chomp, runtime, solve
from chomp_jax.data import mbm_root
from chomp_jax.problems.mbm import load_scene, load_scene_folder
from chomp_jax.problems.problem import Problem
from chomp_jax.robots.mujoco_robot import load_robot

generated = Path(sys.argv[1]).is_absolute()
folder = Path(sys.argv[1]) if generated else mbm_root() / sys.argv[1]
seeding = sys.argv[2]
num_seeds = int(sys.argv[3])
robot, _ = load_robot(folder)
scenes = sorted(p for p in (mbm_root() / "panda" if generated else folder).iterdir()
                if p.is_dir())


def first_problems(scene, limit):
    # A generated arm plans between two configurations inside its limits, in the world of
    # the Panda's first scenes (the obstacle count fixes the program, not the poses).
    if not generated:
        return load_scene_folder(scene, robot, limit=limit)
    lo = jnp.where(jnp.isfinite(robot.lower), robot.lower, -3.0)
    hi = jnp.where(jnp.isfinite(robot.upper), robot.upper, 3.0)
    world = load_scene(sorted(scene.glob("scene*.yaml"))[0])
    return [Problem(robot, world, lo + (0.3 + 0.1 * k) * (hi - lo),
                    lo + (0.6 - 0.1 * k) * (hi - lo)) for k in range(limit)]
"""
"""What both workers start with: the robot folder (a name under ``motionbenchmaker/`` or an
absolute path of a generated arm), seeding and seed count (argv 1-3), scenes, problems."""

_WORKER = _PREAMBLE + """
problem = first_problems(scenes[0], 1)[0]
fn = runtime.cpu_jit(partial(solve, num_waypoints=32, num_seeds=num_seeds, seeding=seeding))
t0 = time.perf_counter()
low = fn.lower(problem, Chomp(), jax.random.key(0))
t1 = time.perf_counter()
low.compile()
t2 = time.perf_counter()
print(json.dumps({"scene": scenes[0].name, "lower_s": t1 - t0, "compile_s": t2 - t1,
                  "dof": int(robot.dof), "spheres": int(robot.num_spheres),
                  "pairs": int(robot.self_pairs.shape[0]),
                  "ops": low.as_text().count("\\n")}))
"""


_SOLVE_WORKER = _PREAMBLE + """
limit = int(sys.argv[4])
opts = json.loads(sys.argv[5])
problems = [p for scene in scenes for p in first_problems(scene, limit)]
ps = runtime.ProblemSet.from_problems(problems)
keys = runtime.problem_keys(0, len(ps))
planner = Chomp()
fns, compile_s = {}, {}
for k, o in opts.items():
    fn = runtime.cpu_jit(partial(solve, num_waypoints=32, num_seeds=num_seeds, seeding=seeding),
                         compiler_options=o)
    t0 = time.perf_counter()
    fns[k] = fn.lower(ps.take(0), planner, keys[0]).compile()
    compile_s[k] = time.perf_counter() - t0
times = {k: [] for k in opts}
ok = {k: [] for k in opts}
for i in range(len(ps)):
    order = list(opts)[i % len(opts):] + list(opts)[:i % len(opts)]
    for k in order:
        t0 = time.perf_counter()
        r = jax.block_until_ready(fns[k](ps.take(i), planner, keys[i]))
        times[k].append(time.perf_counter() - t0)
        ok[k].append(bool(r.success))
print(json.dumps({"compile_s": compile_s, "times": times, "ok": ok}))
"""


GENERATED = "generated"
"""``--robot`` value of an arm written for the measurement (``generated_arm``)."""


def generated_arm(folder: str, num_links: int = 8, spheres_per_link: int = 13) -> str:
    """Write a spherized URDF and an SRDF of an arm no dataset has; return the folder.

    A prismatic lift, then revolute joints that alternate pitch and yaw axes (±2π on the
    yaw joints), links 0.25 m long with ``spheres_per_link`` spheres each along them, and a
    base link: what issue 12's 8-joint arm with 111 spheres looks like to the loader. The
    SRDF names the chain; adjacent links are skipped by the loader, every other link pair
    is checked.
    """
    os.makedirs(folder, exist_ok=True)
    inertial = ('<inertial><mass value="1"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" '
                'ixy="0" ixz="0" iyz="0"/></inertial>')
    lines = ['<?xml version="1.0"?>', '<robot name="gen">']
    names = ["base"] + [f"link{k}" for k in range(1, num_links + 1)]
    for k, name in enumerate(names):
        count = 7 if k == 0 else spheres_per_link
        geoms = "".join(
            f'<collision><origin xyz="0 0 {0.25 * (i + 0.5) / count:.4f}"/><geometry>'
            f'<sphere radius="{0.06 - 0.003 * min(k, 8):.3f}"/></geometry></collision>'
            for i in range(count))
        lines.append(f'  <link name="{name}">{inertial if k else ""}{geoms}</link>')
    for k in range(1, num_links + 1):
        if k == 1:
            kind, axis, limit = "prismatic", "0 0 1", 'lower="0" upper="0.4"'
        else:
            yaw = k % 2 == 0
            kind, axis = "revolute", "0 0 1" if yaw else "0 1 0"
            limit = 'lower="-6.2832" upper="6.2832"' if yaw else 'lower="-2.5" upper="2.5"'
        lines.append(
            f'  <joint name="j{k}" type="{kind}"><parent link="{names[k - 1]}"/>'
            f'<child link="{names[k]}"/><origin xyz="0 0 {0.25 if k > 1 else 0.3}"/>'
            f'<axis xyz="{axis}"/><limit {limit} effort="10" velocity="1"/></joint>')
    lines.append("</robot>")
    with open(os.path.join(folder, "gen_spherized.urdf"), "w") as f:
        f.write("\n".join(lines))
    with open(os.path.join(folder, "gen.srdf"), "w") as f:
        f.write('<?xml version="1.0"?>\n<robot name="gen"><group name="arm">'
                f'<chain base_link="base" tip_link="{names[-1]}"/></group></robot>\n')
    return folder


def _label(robot: str) -> str:
    return GENERATED if os.path.isabs(robot) else robot


def run_worker(code: str, args: list[str], xla_flags: str = "") -> dict:
    """Run a worker in a fresh interpreter (cache off, ``XLA_FLAGS`` += ``xla_flags``); its
    JSON."""
    env = dict(os.environ, CHOMP_JAX_CACHE_DIR="")
    env["XLA_FLAGS"] = " ".join([os.environ.get("XLA_FLAGS", ""), xla_flags]).strip()
    out = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True,
                         text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"worker failed ({' '.join(args)}, {xla_flags!r}):\n"
                         f"{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def solve_table(robots: list[str], seeding: str, num_seeds: int, limit: int,
                settings: list[str]) -> None:
    """Print the interleaved solve-time table of ``--solve``."""
    print(f"seeding={seeding!r}, {num_seeds} seeds, the first {limit} problems of every "
          "scene, interleaved\n")
    print("| robot | setting | lower + compile (s) | solved | median solve (s) | p95 (s) "
          "| total (s) |")
    print("|---|---|---|---|---|---|---|")
    opts = json.dumps({k: SETTINGS[k] for k in settings})
    for robot in robots:
        got = run_worker(_SOLVE_WORKER, [robot, seeding, str(num_seeds), str(limit), opts])
        for k, ts in got["times"].items():
            ts = np.asarray(ts)
            print(f"| {_label(robot)} | {k} | {got['compile_s'][k]:.1f} | "
                  f"{sum(got['ok'][k])} / {len(ts)} | {np.median(ts):.3f} | "
                  f"{np.percentile(ts, 95):.3f} | {ts.sum():.2f} |")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", action="append", help="robot folder under motionbenchmaker/ "
                    f"or {GENERATED!r}, an 8-joint arm of 111 spheres written for the "
                    "measurement (repeatable; default panda)")
    ap.add_argument("--setting", action="append", choices=sorted(SETTINGS),
                    help="XLA setting (repeatable; default: all)")
    ap.add_argument("--seeding", default="auto", help="solve's seeding (default auto)")
    ap.add_argument("--num-seeds", type=int, default=8, help="solve's seeds (default 8, "
                    "as the mbm configs)")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--solve", type=int, default=0, metavar="N",
                    help="time solves instead: the settings (default library and legacy), "
                    "interleaved, on the first N problems of every scene")
    args = ap.parse_args(argv)
    robots = args.robot or ["panda"]
    if GENERATED in robots:
        folder = generated_arm(tempfile.mkdtemp(prefix="chomp_jax_generated_"))
        robots = [folder if r == GENERATED else r for r in robots]
    if args.solve:
        solve_table(robots, args.seeding, args.num_seeds, args.solve,
                    args.setting or ["library", "legacy"])
        return
    settings = args.setting or list(SETTINGS)
    rows: dict[tuple[str, str], list[dict]] = {}
    for r in range(args.rounds):
        for robot in robots:
            for name in settings:
                got = run_worker(_WORKER, [robot, args.seeding, str(args.num_seeds)],
                                 flags(name))
                rows.setdefault((robot, name), []).append(got)
                print(f"round {r + 1}: {_label(robot)} {name}: lower {got['lower_s']:.1f} s, "
                      f"compile {got['compile_s']:.1f} s", file=sys.stderr, flush=True)
    print(f"seeding={args.seeding!r}, {args.num_seeds} seeds, median of {args.rounds} "
          "round(s)\n")
    print("| robot | joints / spheres / self pairs | scene | setting | XLA_FLAGS added "
          "| lower (s) | compile (s) | StableHLO ops |")
    print("|---|---|---|---|---|---|---|---|")
    for (robot, name), got in rows.items():
        med = {k: float(np.median([g[k] for g in got])) for k in ("lower_s", "compile_s")}
        size = f"{got[0]['dof']} / {got[0]['spheres']} / {got[0]['pairs']:,}"
        print(f"| {_label(robot)} | {size} | {got[0]['scene']} | {name} | `{flags(name) or '—'}` | "
              f"{med['lower_s']:.1f} | {med['compile_s']:.1f} | {got[0]['ops']:,} |")


if __name__ == "__main__":
    main()
