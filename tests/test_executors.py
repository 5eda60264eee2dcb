"""Sweeps on local processes and a local Ray cluster equal the in-process sweep, also when a
worker is killed mid-sweep (its tasks run again)."""

import os
import signal

import pytest
from test_sweep import CONFIG, FAST, csv_rows, same_results

from chomp_jax.app import sweep as sweep_mod
from chomp_jax.app.config import load_config
from chomp_jax.app.report import read_jsonl
from chomp_jax.runtime import executors

# Four combinations, one item per task: several tasks in flight on each worker.
GRID = [*FAST, "sweep.grid.step_size=[0.1, 0.3]", "sweep.grid.obstacle_weight=[1.0, 100.0]",
        "sweep.task_size=1", "sweep.chunk_size=1", "sweep.workers=2"]


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    # The workers share one persistent compilation cache (a fresh worker after a kill
    # loads what the others compiled); the test process itself keeps the suite's "off".
    return str(tmp_path_factory.mktemp("xla_cache"))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("inprocess")
    cfg = load_config(CONFIG, [*GRID, f"out={out}"])
    assert sweep_mod.sweep_command(cfg, ["test"]) == 0
    return csv_rows(out / "sweep.csv")


def _kill_after_first_result(monkeypatch, kill):
    """Make the sweep's executor kill one worker once the first task has come back."""
    made = []
    original = executors.make_executor

    def make(*args, **kwargs):
        ex = original(*args, **kwargs)
        run = ex.run

        def run_and_kill(tasks, on_result):
            def first(task_id, result):
                on_result(task_id, result)
                if not made[1:]:
                    made.append(kill(ex))
            run(tasks, first)

        ex.run = run_and_kill
        made.append(ex)
        return ex

    monkeypatch.setattr(sweep_mod.executors, "make_executor", make)
    return made


def _check(out, reference, made):
    items = read_jsonl(out / "sweep_items.jsonl")
    assert len(items) == 4  # no result lost
    assert len({(str(r["params"]), r["problem"]) for r in items}) == 4
    same_results(csv_rows(out / "sweep.csv"), reference)
    assert made[0].retries >= 1  # the killed worker's tasks ran again
    meta = (out / "metadata.json").read_text()
    assert '"task_retries": ' in meta and '"task_retries": 0' not in meta


def test_local_processes_survive_a_killed_worker(tmp_path, monkeypatch, reference, cache_dir):
    monkeypatch.setenv("CHOMP_JAX_CACHE_DIR", cache_dir)

    def kill(ex):
        pid = ex.pids()[0]
        os.kill(pid, signal.SIGKILL)
        return pid

    made = _kill_after_first_result(monkeypatch, kill)
    out = tmp_path / "local"
    cfg = load_config(CONFIG, [*GRID, f"out={out}", "sweep.executor=local"])
    assert sweep_mod.sweep_command(cfg, ["test"]) == 0
    _check(out, reference, made)


def test_ray_cluster_survives_a_killed_actor(tmp_path, monkeypatch, reference, cache_dir):
    ray = pytest.importorskip("ray", reason="ray cannot be imported (pip install "
                                            "'chomp_jax[ray]')")
    monkeypatch.setenv("CHOMP_JAX_CACHE_DIR", cache_dir)

    def kill(ex):
        ray.kill(ex.actors[0])
        return "actor 0"

    made = _kill_after_first_result(monkeypatch, kill)
    out = tmp_path / "ray"
    # A local cluster of 2 CPUs (ray.init(num_cpus=2)), started and shut down by the sweep.
    cfg = load_config(CONFIG, [*GRID, f"out={out}", "sweep.executor=ray"])
    assert sweep_mod.sweep_command(cfg, ["test"]) == 0
    assert not ray.is_initialized()
    _check(out, reference, made)
