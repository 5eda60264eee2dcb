"""Compile time of the default MotionBenchMaker solve, per robot and XLA:CPU setting.

Each measurement runs in a fresh interpreter (XLA reads ``XLA_FLAGS`` once, when its backend
starts), lowers ``solve`` for the first problem of a robot's first scene (CHOMP's defaults,
T = 32, 16 seeds, as the mbm configs, through ``runtime.cpu_jit`` as the CLI compiles it)
and compiles it, with the persistent compilation cache off. Settings are interleaved, round
after round, so that a machine whose speed drifts affects them alike; the table gives the
median over rounds of the tracing and lowering time, the XLA compile time and the StableHLO
op count (lines of the lowered module).

    python experiments/compile_time.py --robot panda --robot baxter --rounds 2
    python experiments/compile_time.py --robot panda --seeding local --setting suite

Settings (appended to the ``XLA_FLAGS`` this process found):

* ``library``: the library's own options (what a user gets);
* ``legacy``: XLA:CPU's legacy fusion emitters (``--xla_cpu_use_fusion_emitters=false``);
* ``level0``: XLA's backend optimization level 0;
* ``suite``: both, as ``tests/conftest.py`` compiles the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np

SETTINGS = {
    "library": "",
    "legacy": "--xla_cpu_use_fusion_emitters=false",
    "level0": "--xla_backend_optimization_level=0",
    "suite": "--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=false",
}

_WORKER = """
import json, sys, time
from functools import partial
import jax
from chomp_jax import Chomp, runtime, solve
from chomp_jax.data import mbm_root
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.mujoco_robot import load_robot

name, seeding = sys.argv[1], sys.argv[2]
folder = mbm_root() / name
robot, _ = load_robot(folder)
scene = sorted(p for p in folder.iterdir() if p.is_dir())[0]
problem = load_scene_folder(scene, robot, limit=1)[0]
fn = runtime.cpu_jit(partial(solve, num_waypoints=32, num_seeds=16, seeding=seeding))
t0 = time.perf_counter()
low = fn.lower(problem, Chomp(), jax.random.key(0))
t1 = time.perf_counter()
low.compile()
t2 = time.perf_counter()
print(json.dumps({"scene": scene.name, "lower_s": t1 - t0, "compile_s": t2 - t1,
                  "ops": low.as_text().count("\\n")}))
"""


def measure(robot: str, seeding: str, flags: str) -> dict:
    """One fresh-interpreter lower and compile under ``XLA_FLAGS`` += ``flags``."""
    env = dict(os.environ, CHOMP_JAX_CACHE_DIR="")
    env["XLA_FLAGS"] = " ".join([os.environ.get("XLA_FLAGS", ""), flags]).strip()
    out = subprocess.run([sys.executable, "-c", _WORKER, robot, seeding], env=env,
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"worker failed ({robot}, {flags!r}):\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", action="append", help="robot folder under motionbenchmaker/ "
                    "(repeatable; default panda)")
    ap.add_argument("--setting", action="append", choices=sorted(SETTINGS),
                    help="XLA setting (repeatable; default: all)")
    ap.add_argument("--seeding", default="auto", help="solve's seeding (default auto)")
    ap.add_argument("--rounds", type=int, default=1)
    args = ap.parse_args(argv)
    robots = args.robot or ["panda"]
    settings = args.setting or list(SETTINGS)
    rows: dict[tuple[str, str], list[dict]] = {}
    for r in range(args.rounds):
        for robot in robots:
            for name in settings:
                got = measure(robot, args.seeding, SETTINGS[name])
                rows.setdefault((robot, name), []).append(got)
                print(f"round {r + 1}: {robot} {name}: lower {got['lower_s']:.1f} s, "
                      f"compile {got['compile_s']:.1f} s", file=sys.stderr, flush=True)
    print(f"seeding={args.seeding!r}, median of {args.rounds} round(s)\n")
    print("| robot | scene | setting | XLA_FLAGS added | lower (s) | compile (s) | StableHLO ops |")
    print("|---|---|---|---|---|---|---|")
    for (robot, name), got in rows.items():
        med = {k: float(np.median([g[k] for g in got])) for k in ("lower_s", "compile_s")}
        print(f"| {robot} | {got[0]['scene']} | {name} | `{SETTINGS[name] or '—'}` | "
              f"{med['lower_s']:.1f} | {med['compile_s']:.1f} | {got[0]['ops']:,} |")


if __name__ == "__main__":
    main()
