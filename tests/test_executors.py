"""Sweeps on local processes and a local Ray cluster equal the in-process sweep, also when a
worker is killed mid-sweep (its tasks run again); a killed driver resumes; TPE rounds.

The in-process reference runs as a ``chomp-jax sweep`` process that fills the suite's
persistent compilation cache (conftest.py); every later process (workers, actors, drivers)
loads its executables from there instead of compiling again.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import slow_cli
from test_sweep import CONFIG, FAST, csv_rows, same_results

from chomp_jax.app import sweep as sweep_mod
from chomp_jax.app.config import load_config
from chomp_jax.app.report import read_jsonl
from chomp_jax.runtime import executors

# Four combinations, one item per task: several tasks in flight on each worker. The loop
# engine (one compiled solve: the least to trace and compile in every process); the engines
# themselves are tested in test_queue.py and test_cli.py.
GRID = [*FAST, "sweep.grid.step_size=[0.1, 0.3]", "sweep.grid.obstacle_weight=[1.0, 100.0]",
        "sweep.task_size=1", "sweep.chunk_size=1", "sweep.workers=2", "sweep.engine=loop"]


# A driver that writes slowly (one second after each streamed task), to be killed mid-sweep.
SLOW_CLI = slow_cli(1.0)


def _sets(overrides):
    return [a for o in overrides for a in ("--set", o)]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("inprocess") / "sweep"
    subprocess.run([sys.executable, "-m", "chomp_jax.app.cli", "sweep", CONFIG, "--out",
                    str(out), *_sets(GRID)], check=True, capture_output=True)
    return csv_rows(out / "sweep.csv")


def _wrap_executor_run(monkeypatch, wrap):
    """Patch the sweep's executor factory so that each executor's ``run`` becomes
    ``wrap(ex, run, made)``; ``made`` holds the executor, then what the kill returned."""
    made = []
    original = executors.make_executor

    def make(*args, **kwargs):
        ex = original(*args, **kwargs)
        ex.run = wrap(ex, ex.run, made)
        made.append(ex)
        return ex

    monkeypatch.setattr(sweep_mod.executors, "make_executor", make)
    return made


def _kill_after_first_result(monkeypatch, kill):
    """Make the sweep's executor kill one worker once the first task has come back."""
    def wrap(ex, run, made):
        def run_and_kill(tasks, on_result):
            def first(task_id, result):
                on_result(task_id, result)
                if not made[1:]:
                    made.append(kill(ex))
            run(tasks, first)
        return run_and_kill

    return _wrap_executor_run(monkeypatch, wrap)


def _check(out, reference, made):
    items = read_jsonl(out / "sweep_items.jsonl")
    assert len(items) == 4  # no result lost
    assert len({(str(r["params"]), r["problem"]) for r in items}) == 4
    same_results(csv_rows(out / "sweep.csv"), reference)
    assert made[0].retries >= 1  # the killed worker's tasks ran again
    meta = (out / "metadata.json").read_text()
    assert '"task_retries": ' in meta and '"task_retries": 0' not in meta


def test_local_processes_survive_a_killed_worker(tmp_path, monkeypatch, reference):
    def kill(ex):
        pid = ex.pids()[0]
        os.kill(pid, signal.SIGKILL)
        return pid

    made = _kill_after_first_result(monkeypatch, kill)
    out = tmp_path / "local"
    cfg = load_config(CONFIG, [*GRID, f"out={out}", "sweep.executor=local"])
    assert sweep_mod.sweep_command(cfg, ["test"]) == 0
    _check(out, reference, made)


def _kill_before_the_tasks(monkeypatch, kill):
    """Make the sweep's executor kill one worker after it started and before its tasks run.

    A Ray actor that has returned one result may already have finished its other task
    (IN_FLIGHT tasks are handed to it at once, and a task of the test's size takes
    milliseconds), so a kill after the first result need not leave it any work to lose.
    Killed before its tasks, the actor holds unfinished tasks whatever the timing.
    """
    def wrap(ex, run, made):
        def kill_and_run(tasks, on_result):
            made.append(kill(ex))
            run(tasks, on_result)
        return kill_and_run

    return _wrap_executor_run(monkeypatch, wrap)


def test_ray_cluster_survives_a_killed_actor(tmp_path, monkeypatch, reference):
    ray = pytest.importorskip("ray", reason="ray cannot be imported (pip install "
                                            "'chomp_jax[ray]')")

    def kill(ex):
        ray.kill(ex.actors[0])
        return "actor 0"

    made = _kill_before_the_tasks(monkeypatch, kill)
    out = tmp_path / "ray"
    # A local cluster of 2 CPUs (ray.init(num_cpus=2)), started and shut down by the sweep.
    cfg = load_config(CONFIG, [*GRID, f"out={out}", "sweep.executor=ray"])
    assert sweep_mod.sweep_command(cfg, ["test"]) == 0
    assert not ray.is_initialized()
    _check(out, reference, made)


def test_killed_driver_resumes(tmp_path, reference):
    out = tmp_path / "killed"
    args = ["sweep", CONFIG, "--out", str(out), *_sets(GRID)]
    proc = subprocess.Popen([sys.executable, "-c", SLOW_CLI, *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    items = out / "sweep_items.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if items.exists() and items.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)  # no handler runs: only the streamed lines remain
    proc.wait()
    written = read_jsonl(items)
    assert 1 <= len(written) < 4 and not (out / "sweep.csv").exists()
    subprocess.run([sys.executable, "-m", "chomp_jax.app.cli", *args, "--resume"],
                   check=True, capture_output=True)
    resumed = read_jsonl(items)
    assert len(resumed) == 4
    assert resumed[0]["time_s"] == written[0]["time_s"]  # kept, not solved again
    same_results(csv_rows(out / "sweep.csv"), reference)


def test_tpe_rounds_share_one_compile(tmp_path):
    pytest.importorskip("optuna", reason="optuna cannot be imported (pip install "
                                         "'chomp_jax[search]')")
    out = tmp_path / "tpe"
    subprocess.run([sys.executable, "-m", "chomp_jax.app.cli", "sweep", CONFIG, "--out",
                    str(out), *_sets([*FAST, "sweep.grid=null", "sweep.search=tpe",
                                      "sweep.space.step_size=[0.05, 0.5]", "sweep.trials=3",
                                      "sweep.batch=2", "sweep.chunk_size=1",
                                      "sweep.engine=loop"])],
                   check=True, capture_output=True)
    rows = csv_rows(out / "sweep.csv")
    assert len(rows) == 3 and all(0.05 <= float(r["step_size"]) <= 0.5 for r in rows)
    assert len({r["step_size"] for r in rows}) == 3
    meta = json.loads((out / "metadata.json").read_text())
    # Two rounds (2 + 1 combinations, a task each) on one engine, built once.
    assert meta["compiles"] == 1 and meta["tasks"] == 2
