"""Runs that lose nothing: streamed results, SIGINT, --resume, --overwrite, used folders.

One module-scoped set of runs of a tiny MBM-style problem folder (a two-slide point robot
from a spherized URDF, ``tiny_mbm``) with two bad problems among good ones, in subprocesses
sharing the suite's persistent compilation cache (only the first run compiles):

* ``reference``: an uninterrupted run;
* ``interrupted``: the same config with ``--overwrite`` into a folder holding an earlier
  run's files and a user's file, each streamed result followed by a pause (patched into the
  subprocess only), killed by SIGINT after two results; then ``--resume``.
"""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import tiny_mbm
from conftest import SLOW_CLI

from chomp_jax.app import cli
from chomp_jax.app.output import RunInterrupted, SignalGuard, signals_interrupt
from chomp_jax.app.report import read_jsonl

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
N_PROBLEMS = 6

# Runs the CLI with a pause after every streamed write, so SIGINT lands mid-run.


def _snapshot(folder):
    out = {}
    for name in sorted(os.listdir(folder)):
        p = os.path.join(folder, name)
        with open(p, "rb") as fh:
            out[name] = (os.stat(p).st_mtime_ns, hashlib.sha256(fh.read()).hexdigest())
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny")
    config = tiny_mbm.write_setup(root, N_PROBLEMS)
    scenes = root / "scenes" / "tiny"
    # Two bad problems: a goal that is not a number, a start really outside the limits.
    bad = (scenes / "request0002.yaml").read_text().replace("position: 1.0", 'position: "abc"')
    (scenes / "request0002.yaml").write_text(bad)
    req5 = (scenes / "request0005.yaml").read_text()
    (scenes / "request0005.yaml").write_text(req5.replace("[-1.0,", "[-2.5,"))
    ref = root / "reference"
    proc = subprocess.run([sys.executable, "-m", "chomp_jax.app.cli", "run", str(config),
                           "--out", str(ref)], capture_output=True, text=True, timeout=300,
                          cwd=ROOT)
    assert proc.returncode == 0, proc.stderr

    # A folder holding an earlier run's files (one this run does not write) and a user file.
    out = root / "interrupted"
    out.mkdir()
    (out / "trajectories.png").write_bytes(b"stale")
    (out / "results.jsonl").write_text('{"stale": true}\n')
    (out / "notes.txt").write_text("mine")
    p = subprocess.Popen([sys.executable, "-c", SLOW_CLI, "run", str(config), "--out", str(out),
                          "--overwrite"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, cwd=ROOT)
    results = out / "results.jsonl"
    deadline = time.time() + 240
    # Two invalid records are written first, then one line per solved problem.
    while time.time() < deadline and p.poll() is None:
        if results.exists() and "stale" not in results.read_text() and \
                len(results.read_text().splitlines()) >= 4:
            break
        time.sleep(0.02)
    p.send_signal(signal.SIGINT)
    _, err_int = p.communicate(timeout=120)
    partial = read_jsonl(str(results))
    files_int = sorted(os.listdir(out))
    meta_int = json.loads((out / "metadata.json").read_text())
    summary_int = (out / "summary.md").read_text()
    proc = subprocess.run([sys.executable, "-m", "chomp_jax.app.cli", "run", str(config),
                           "--out", str(out), "--resume"], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    return {"config": config, "ref": ref, "out": out, "code_int": p.returncode,
            "err_int": err_int, "partial": partial, "files_int": files_int,
            "meta_int": meta_int, "summary_int": summary_int, "resume": proc}


def test_sigint_keeps_streamed_results_and_marks_the_run_interrupted(runs):
    assert runs["code_int"] == 128 + signal.SIGINT, runs["err_int"]
    assert "Traceback" not in runs["err_int"]
    assert "interrupted (SIGINT)" in runs["err_int"] and "--resume" in runs["err_int"]
    solved = [r for r in runs["partial"] if r["status"] != "invalid_input"]
    assert 2 <= len(solved) < N_PROBLEMS - 2, "SIGINT should land mid-run"
    assert runs["meta_int"]["status"] == "interrupted"
    assert runs["meta_int"]["results"]["chomp"] == len(runs["partial"])
    assert "**Interrupted** (SIGINT)" in runs["summary_int"]
    # --overwrite removed the earlier run's files, kept the user's, and lists only its own.
    assert "trajectories.png" not in runs["files_int"] and "notes.txt" in runs["files_int"]
    assert "notes.txt" not in runs["meta_int"]["files"]


def test_resume_completes_the_run_as_if_in_one_go(runs):
    proc = runs["resume"]
    assert proc.returncode == 0, proc.stderr
    ref = read_jsonl(str(runs["ref"] / "results.jsonl"))
    got = read_jsonl(str(runs["out"] / "results.jsonl"))
    timing = {"solve_time_s"}
    strip = lambda recs: [{k: v for k, v in r.items() if k not in timing} for r in recs]  # noqa: E731
    assert [r["problem"] for r in got] == [f"tiny/{i:04d}" for i in range(1, N_PROBLEMS + 1)]
    assert strip(got) == strip(ref)
    # Resuming skipped what the interrupted run had solved.
    meta = json.loads((runs["out"] / "metadata.json").read_text())
    n_partial = sum(r["status"] != "invalid_input" for r in runs["partial"])
    assert meta["status"] == "complete"
    assert meta["planners"]["chomp"]["problems_solved"] == N_PROBLEMS - 2 - n_partial
    assert [s["status"] for s in meta["sessions"]] == ["interrupted", "complete"]
    assert sorted(meta["files"]) == sorted(json.loads(
        (runs["ref"] / "metadata.json").read_text())["files"])
    assert "notes.txt" in os.listdir(runs["out"])


def test_bad_problems_end_as_statuses_and_the_others_run(runs):
    recs = {r["problem"]: r for r in read_jsonl(str(runs["ref"] / "results.jsonl"))}
    assert recs["tiny/0002"]["status"] == "invalid_input"
    err2 = recs["tiny/0002"]["error"]
    assert "request0002.yaml" in err2 and "goal_constraints[0]" in err2 and "'abc'" in err2
    err5 = recs["tiny/0005"]["error"]
    assert "request0005.yaml" in err5 and "joint 'x'" in err5 and "outside the joint limits" in err5
    assert all(recs[f"tiny/{i:04d}"]["success"] for i in (1, 3, 4, 6))
    summary = (runs["ref"] / "summary.md").read_text()
    assert "## Statuses" in summary and "invalid_input" in summary
    assert "`tiny/0002`: invalid_input (" in summary and "request0002.yaml" in summary


def test_a_second_run_into_a_used_folder_exits_2_and_changes_nothing(runs, capsys):
    before = _snapshot(runs["ref"])
    code = cli.main(["run", str(runs["config"]), "--out", str(runs["ref"])])
    err = capsys.readouterr().err
    assert code == 2
    assert str(runs["ref"]) in err and "--resume" in err and "--overwrite" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert _snapshot(runs["ref"]) == before


def test_resume_refuses_results_of_another_config(runs, capsys):
    before = _snapshot(runs["ref"])
    code = cli.main(["run", str(runs["config"]), "--out", str(runs["ref"]), "--resume",
                     "--set", "num_seeds=3"])
    err = capsys.readouterr().err
    assert code == 2 and "another config" in err and "num_seeds" in err
    assert _snapshot(runs["ref"]) == before


def test_sigterm_raises_run_interrupted_once():
    with signals_interrupt() as guard:
        assert isinstance(guard, SignalGuard)
        with pytest.raises(RunInterrupted) as info:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)
        assert info.value.exit_status == 128 + signal.SIGTERM
        os.kill(os.getpid(), signal.SIGTERM)  # a repeat is recorded, not raised
        time.sleep(0.05)
    assert guard.exit_status() == 128 + signal.SIGTERM
