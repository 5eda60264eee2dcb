import csv
import json
import os
import subprocess
import sys

import jax
import numpy as np
import pytest
from conftest import CompileCounter

from chomp_jax import runtime
from chomp_jax.app import cli, commands
from chomp_jax.app.config import load_config
from chomp_jax.app.report import RESULT_KEYS, SWEEP_STAT_COLUMNS, read_jsonl

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
SEED_CONFIG = os.path.join(ROOT, "configs", "seed_point2d.yaml")
# Small and fast: few iterations, a coarse final check.
FAST = [
    "planners.chomp.num_iterations=20",
    "planners.stomp.num_iterations=20",
    "planners.stomp.num_rollouts=8",
    "num_seeds=2",
    "solve_options.check_points=256",
]


def _set_args(overrides):
    out = []
    for o in overrides:
        out += ["--set", o]
    return out


def test_compile_counter_sees_compiles():
    with CompileCounter() as counter:
        jax.jit(lambda x: x * 3.0 + 1.0)(np.arange(7.0)).block_until_ready()
    assert counter.count >= 1


@pytest.mark.parametrize("setup,args,fragment", [
    ("missing", [], "config file not found"),
    ("yaml", ["--set", "num_seed=3"], "'num_seed'"),
    ("yaml", ["--set", "planners.chomp.stepsize=0.1"], "'planners.chomp.stepsize'"),
    ("yaml", ["--set", "num_seeds=four"], "'num_seeds'"),
    ("yaml", ["--set", "planners.stomp.num_rollouts=2.5"], "'planners.stomp.num_rollouts'"),
    ("bad_key_file", [], "'planners.0.stepsize'"),
    ("bad_type_file", [], "'num_waypoints'"),
    ("bad_path_file", [], "'problems.path'"),
])
@pytest.mark.parametrize("command", ["run", "sweep"])
def test_errors_exit_before_compiling(tmp_path, capsys, setup, args, fragment, command):
    if setup == "missing":
        path = str(tmp_path / "missing.yaml")
    elif setup == "yaml":
        path = SEED_CONFIG
    else:
        text = {
            "bad_key_file": "planners: [{name: chomp, stepsize: 0.1}]\n",
            "bad_type_file": "num_waypoints: many\n",
            "bad_path_file": "problems: {kind: mbm, path: does/not/exist}\n",
        }[setup]
        path = str(tmp_path / "c.yaml")
        with open(path, "w") as fh:
            fh.write(text)
    if command == "sweep" and setup == "yaml":
        args = [*args, "--set", "sweep.grid.step_size=[0.1, 0.2]"]
    out_dir = tmp_path / "out"
    with CompileCounter() as counter:
        code = cli.main([command, path, "--out", str(out_dir), *args])
    err = capsys.readouterr().err
    assert code == cli.EXIT_CONFIG != 0
    assert fragment in err, err
    assert path in err or os.path.abspath(path) in err, err
    assert counter.count == 0, "compiled before reporting the config error"
    assert not out_dir.exists()


def test_sweep_without_grid_is_an_error(tmp_path, capsys):
    with CompileCounter() as counter:
        code = cli.main(["sweep", SEED_CONFIG, "--out", str(tmp_path / "o")])
    assert code == cli.EXIT_CONFIG
    assert "'sweep.grid'" in capsys.readouterr().err
    assert counter.count == 0


def test_console_script_error_exit_code(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "chomp-jax")
    cmd = [exe] if os.path.exists(exe) else [sys.executable, "-m", "chomp_jax.app.cli"]
    proc = subprocess.run([*cmd, "run", SEED_CONFIG, "--set", "num_seed=1"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "num_seed" in proc.stderr and SEED_CONFIG in proc.stderr
    assert proc.stdout == ""


def test_schema_command(capsys):
    assert cli.main(["schema"]) == 0
    out = capsys.readouterr().out
    assert "`num_waypoints`" in out and "`step_size`" in out


@pytest.fixture(scope="module")
def seed_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    code = cli.main(["run", SEED_CONFIG, "--out", str(out), *_set_args(FAST)])
    assert code == 0
    return out


def test_run_writes_results_schema(seed_run):
    cfg = load_config(SEED_CONFIG, FAST)
    files = set(os.listdir(seed_run))
    assert {"results.jsonl", "summary.md", "metadata.json", "config.yaml", "convergence.png",
            "trajectories.png"} <= files
    records = read_jsonl(os.path.join(seed_run, "results.jsonl"))
    assert [(r["problem"], r["planner"]) for r in records] == [
        ("seed_point2d", "chomp"), ("seed_point2d", "stomp")]
    types = {"problem": str, "planner": str, "success": bool, "status": str,
             "joint_names": list, "trajectory": list, "iterations": int, "cost": float,
             "min_distance": float, "solve_time_s": float}
    from chomp_jax import STATUS_NAMES

    for r in records:
        assert list(r)[: len(RESULT_KEYS)] == list(RESULT_KEYS)
        for k, t in types.items():
            assert isinstance(r[k], t), (k, r[k])
        assert r["status"] in STATUS_NAMES
        assert r["success"] == (r["status"] == "success")
        assert r["joint_names"] == ["x", "y"]
        traj = np.array(r["trajectory"])
        assert traj.shape == (cfg.num_waypoints, 2)
        assert traj[0].tolist() == [-1.0, 0.0] and traj[-1].tolist() == [1.0, 0.0]
        assert 0 <= r["iterations"] <= 20
        assert len(r["cost_history"]) >= 20
        assert len(r["waypoint_clearance"]) == cfg.num_waypoints
        assert r["solve_time_s"] > 0
        assert 0 <= r["seed_index"] < cfg.num_seeds
    summary = open(os.path.join(seed_run, "summary.md")).read()
    assert "| planner | scene |" in summary and "| chomp |" in summary
    meta = json.load(open(os.path.join(seed_run, "metadata.json")))
    for k in ("config", "versions", "git", "machine", "jax_devices", "compile_time_s",
              "wall_time_s", "command"):
        assert k in meta
    assert meta["config"]["planners"][0]["num_iterations"] == 20
    assert meta["versions"]["jax"] == jax.__version__
    assert meta["compile_time_s"] > 0 and meta["wall_time_s"] >= meta["compile_time_s"]


def test_run_is_deterministic_across_processes(seed_run, tmp_path):
    # A second process solves the stochastic planner (STOMP) again; to save a compile the
    # planner list is replaced on the command line by the same STOMP entry alone.
    cfg = load_config(SEED_CONFIG, FAST)
    stomp = {"name": "stomp", **cfg.planner("stomp").params}
    out = tmp_path / "again"
    proc = subprocess.run(
        [sys.executable, "-m", "chomp_jax.app.cli", "run", SEED_CONFIG, "--out", str(out),
         *_set_args(FAST[2:]), "--set", f"planners={json.dumps([stomp])}"],
        capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "stomp" in proc.stdout and "success" in proc.stdout
    a = [r for r in read_jsonl(os.path.join(seed_run, "results.jsonl"))
         if r["planner"] == "stomp"]
    b = read_jsonl(os.path.join(out, "results.jsonl"))
    assert len(a) == len(b) == 1
    assert [r["trajectory"] for r in a] == [r["trajectory"] for r in b]
    assert [r["cost"] for r in a] == [r["cost"] for r in b]
    assert [r["cost_history"] for r in a] == [r["cost_history"] for r in b]


SWEEP = [
    "planners.chomp.num_iterations=10",
    "num_seeds=2",
    "solve_options.check_points=256",
    "sweep.grid.step_size=[0.1, 0.3]",
    "sweep.grid.obstacle_weight=[0.5, 2.0]",
    "sweep.chunk_size=3",  # 4 items in 3 lanes: one lane is refilled
    "sweep.engine=queue",
    # The sweep and its single-solve reference without the global seeding stage (a
    # planner-independent stage; the run above keeps the default, tests/test_global_seeding.py
    # tests it): half the compile time of each.
    "solve_options.seeding=local",
    # float64: the vmapped sweep then equals single solves bit for bit (in float32 they agree
    # to roundoff, which the float32 cost amplifies to ~1e-3 relative).
    "x64=true",
]


def test_sweep_csv_and_equals_single_solves(tmp_path):
    from chomp_jax.app.config import build_planner
    from chomp_jax.solver import solve

    out = tmp_path / "sweep"
    assert cli.main(["sweep", SEED_CONFIG, "--out", str(out), *_set_args(SWEEP)]) == 0
    assert {"sweep.csv", "sweep.md", "sweep.jsonl", "sweep_items.jsonl", "metadata.json",
            "sweep_heatmap.png", "sweep_pareto.png"} <= set(os.listdir(out))
    with open(out / "sweep.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["step_size", "obstacle_weight", *SWEEP_STAT_COLUMNS]
    assert [(float(r[0]), float(r[1])) for r in rows[1:]] == [
        (0.1, 0.5), (0.1, 2.0), (0.3, 0.5), (0.3, 2.0)]
    # One item per (combination, problem), in combination order; 4 items in 3 lanes: the
    # lane of the first item to stop is refilled with the fourth.
    sweep_rows = read_jsonl(out / "sweep_items.jsonl")
    assert len(sweep_rows) == 4
    assert [r["combination"] for r in sweep_rows] == [0, 1, 2, 3]
    assert len(read_jsonl(out / "sweep.jsonl")) == 4

    cfg = load_config(SEED_CONFIG, SWEEP)
    pc = cfg.planner("chomp")
    fn = jax.jit(lambda p, pl, k: solve(p, pl, k, **commands.solve_kwargs(cfg)))
    with jax.enable_x64(cfg.x64):  # as the CLI does (the test session runs in x64)
        problem = commands.build_problems(cfg).take(0)
        key = runtime.problem_keys(cfg.seed, 1)[0]
        for row, combo in zip(sweep_rows, cfg.sweep.combinations()[1], strict=True):
            planner = build_planner(type(pc)(pc.name, pc.label, {**pc.params, **combo}))
            single = fn(problem, runtime.planner_arrays(planner), key)
            assert row["success"] == bool(single.success)
            assert row["iterations"] == int(single.iterations)
            assert row["seed_index"] == int(single.seed_index)
            # vmapped and single reductions may round differently in the last bits
            assert row["cost"] == pytest.approx(float(single.cost), rel=1e-9)
            assert row["min_distance"] == pytest.approx(float(single.min_distance),
                                                        rel=1e-9, abs=1e-12)
    col = {c: i for i, c in enumerate(rows[0])}
    for r, s in zip(rows[1:], sweep_rows, strict=True):
        assert float(r[col["success_rate"]]) == float(s["success"])
        assert float(r[col["median_iterations"]]) == float(s["iterations"])
        if s["success"]:
            assert float(r[col["median_time_s"]]) == pytest.approx(s["time_s"])
            assert float(r[col["median_path_length"]]) == pytest.approx(s["path_length"])


def test_invalid_values_exit_before_solving(tmp_path, capsys):
    # Type-correct but rejected by the core's validation: still exit 2, nothing written.
    out = tmp_path / "o"
    code = cli.main(["run", SEED_CONFIG, "--out", str(out), "--set",
                     "planners.chomp.step_size=-1"])
    err = capsys.readouterr().err
    assert code == cli.EXIT_CONFIG
    assert "step_size" in err and "planners.chomp" in err and SEED_CONFIG in err
    assert not out.exists()


def test_progress_only_on_a_tty():
    import io

    from chomp_jax.app.progress import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    pipe, tty = io.StringIO(), Tty()
    with Progress(3, "x", stream=pipe) as bar:
        bar.update()
    assert pipe.getvalue() == ""
    with Progress(3, "solving", stream=tty) as bar:
        for _ in range(3):
            bar.update()
    text = tty.getvalue()
    assert "solving" in text and "3/3" in text and text.endswith("\n")


def test_summary_statistics():
    from chomp_jax.app.report import format_table, summarize, sweep_stats

    recs = [{"problem": f"box/{i}", "planner": "chomp", "label": "chomp", "scene": "box",
             "success": i % 2 == 0, "solve_time_s": float(i + 1), "cost": float(i),
             "iterations": 10 * i, "min_distance": 0.1, "path_length": 1.0,
             "acceleration_sq": 2.0} for i in range(4)]
    recs += [{**recs[0], "problem": "shelf/0", "scene": "shelf"}]
    rows = summarize(recs)
    assert [(r["scene"], r["n"]) for r in rows] == [("box", 4), ("shelf", 1), ("all", 5)]
    box = rows[0]
    assert box["success_rate"] == 0.5 and box["median_time_s"] == 2.5
    assert box["mean_time_s"] == 2.5 and box["median_iterations"] == 15
    assert abs(box["p95_time_s"] - 3.85) < 1e-12
    assert "success" in format_table(rows) and "| box |" in format_table(rows, markdown=True)
    st = sweep_stats([True, False], [1.0, float("nan")], [3, 5])
    assert st["success_rate"] == 0.5 and st["median_cost"] == 1.0
    assert st["median_iterations"] == 4.0 and st["n"] == 2 and st["median_time_s"] is None
