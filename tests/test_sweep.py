"""``chomp-jax sweep``: static combinations compile once, ranks, searches (2-D point).

Resuming, TPE rounds and the executors: ``tests/test_executors.py``.
"""

import csv
import json
import math
import os

import numpy as np
import pytest

from chomp_jax.app import sweep as sweep_mod
from chomp_jax.app.config import load_config
from chomp_jax.app.output import RunInterrupted
from chomp_jax.app.report import read_jsonl, sweep_rank
from chomp_jax.runtime import search
from chomp_jax.runtime.queue import Engine

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
CONFIG = os.path.join(ROOT, "configs", "seed_point2d.yaml")
FAST = ["planners.chomp.num_iterations=20", "num_seeds=2", "num_waypoints=16",
        "solve_options.check_points=256", "solve_options.seeding=local",
        "solve_options.restarts=false", "solve_options.curve=linear", "x64=true"]
# Two static values (num_iterations) x two traced ones, one item per task.
STATIC = [*FAST, "sweep.grid.num_iterations=[10, 20]", "sweep.grid.step_size=[0.1, 0.3]",
          "sweep.task_size=1", "sweep.chunk_size=2"]
TIME_COLUMNS = ("median_time_s", "p95_time_s", "rank", "pareto")


def csv_rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def same_results(a, b):
    """Every column but the times (and the rank and front, which follow from times)."""
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        for k in ra:
            if k in TIME_COLUMNS:
                continue
            if ra[k] in ("", "true", "false") or rb[k] in ("", "true", "false"):
                assert ra[k] == rb[k], k
            else:
                assert float(ra[k]) == pytest.approx(float(rb[k]), rel=1e-9, abs=1e-12), k


class CountingEngine(Engine):
    made = []

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.runs = []
        CountingEngine.made.append(self)

    def run(self, problems, planners, items, keys, on_done=None):
        self.runs.append(len(planners))
        return super().run(problems, planners, items, keys, on_done)


@pytest.fixture(scope="module")
def static_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("static")
    cfg = load_config(CONFIG, [*STATIC, f"out={out}"])
    made = []

    class Counting(CountingEngine):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            made.append(self)

    mp = pytest.MonkeyPatch()
    mp.setattr(sweep_mod, "Engine", Counting)
    try:
        assert sweep_mod.sweep_command(cfg, ["test"]) == 0
    finally:
        mp.undo()
    return out, made


def test_static_combinations_compile_once(static_sweep):
    out, made = static_sweep
    # One engine per static value, each compiled once and used by both traced values
    # (two tasks of one item each: the compiled functions are kept across tasks).
    assert len(made) == 2
    assert [e.compiles for e in made] == [1, 1]
    assert [len(e.runs) for e in made] == [2, 2]
    assert sorted(e.opts["num_waypoints"] for e in made) == [16, 16]
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["compiles"] == 2 and meta["tasks"] == 4
    rows = csv_rows(out / "sweep.csv")
    assert [(r["num_iterations"], r["step_size"]) for r in rows] == [
        ("10", "0.1"), ("10", "0.3"), ("20", "0.1"), ("20", "0.3")]
    items = read_jsonl(out / "sweep_items.jsonl")
    for it in items:
        assert it["iterations"] <= it["params"]["num_iterations"]
    # The ranks and the front follow the statistics (report.sweep_rank on the CSV values).
    stats = [{"success_rate": float(r["success_rate"]),
              "median_time_s": float(r["median_time_s"]) if r["median_time_s"] else None,
              "median_path_length": (float(r["median_path_length"])
                                     if r["median_path_length"] else None)} for r in rows]
    rank, pareto = sweep_rank(stats)
    assert [int(r["rank"]) for r in rows] == rank
    assert [r["pareto"] == "true" for r in rows] == pareto
    assert (out / "sweep_pareto.png").stat().st_size > 0
    per_combo = read_jsonl(out / "sweep.jsonl")
    assert [set(c["scenes"]) for c in per_combo] == [{"seed_point2d"}] * 4


def test_interrupt_writes_metadata(tmp_path, monkeypatch):
    # SIGINT/SIGTERM (RunInterrupted) keep what was streamed and mark the folder.
    out = tmp_path / "int"
    cfg = load_config(CONFIG, [*STATIC, f"out={out}"])

    def interrupted(self, tasks, on_result):
        raise RunInterrupted(15)

    monkeypatch.setattr(sweep_mod.executors.InProcessExecutor, "run", interrupted)
    assert sweep_mod.sweep_command(cfg, ["test"]) == 128 + 15
    meta = (out / "metadata.json").read_text()
    assert '"interrupted"' in meta


def test_random_combinations_and_objective():
    space = {"step_size": {"low": 0.01, "high": 1.0, "log": True},
             "obstacle_weight": {"low": 10.0, "high": 20.0, "log": False}}
    a = search.random_combinations(space, 50, seed=1)
    b = search.random_combinations(space, 3, seed=1)
    assert a[:3] == b  # a prefix does not depend on the count
    steps = np.array([c["step_size"] for c in a])
    assert steps.min() >= 0.01 and steps.max() <= 1.0
    # Log-uniform: about half the draws below the geometric midpoint 0.1.
    assert 0.3 < np.mean(steps < 0.1) < 0.7
    assert all(10.0 <= c["obstacle_weight"] <= 20.0 for c in a)
    # Success first: one more solved problem beats any time; time breaks ties.
    n = 10
    assert search.objective(0.9, 100.0, n) < search.objective(0.8, 0.001, n)
    assert search.objective(0.8, 0.1, n) < search.objective(0.8, 0.2, n)
    assert search.objective(0.8, None, n) > search.objective(0.8, 1e9, n)
    assert math.isclose(search.objective(1.0, 0.0, n), 0.0)
