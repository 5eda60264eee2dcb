"""experiments/compare_runs.py on tiny synthetic runs: each kind of difference is detected."""

from __future__ import annotations

import copy
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "compare_runs.py"


def _load_script():
    spec = importlib.util.spec_from_file_location("compare_runs", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up here
    spec.loader.exec_module(module)
    return module


compare_runs = _load_script()


def _record(problem, label, status="success", shift=0.0):
    return {
        "problem": problem,
        "planner": label.split("-")[0],
        "label": label,
        "status": status,
        "success": status == "success",
        "trajectory": [[0.0 + shift, 1.0], [0.5, 1.5], [1.0, 2.0]],
        "cost": 2.5,
        "iterations": 10,
        "min_distance": 0.1,
        "seed_index": 3,
    }


BASE = [_record(p, lab) for p in ("s/0001", "s/0002") for lab in ("chomp", "stomp")]


def _write(folder: Path, records) -> Path:
    folder.mkdir(parents=True)
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    return folder


def _run(*args):
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True
    )
    return proc.returncode, proc.stdout


def _variant(change):
    records = copy.deepcopy(BASE)
    change(records)
    return records


def _status(rs):
    rs[1]["status"] = "collision"


def _traj(rs):
    rs[2]["trajectory"][1][0] += 1e-3


def _missing(rs):
    del rs[3]


@pytest.fixture
def before(tmp_path):
    return _write(tmp_path / "before" / "s", BASE)


def test_equal_runs_pass(tmp_path, before):
    after = _write(tmp_path / "after" / "s", BASE)
    rc, out = _run(before, after / "results.jsonl")
    assert rc == 0, out
    assert "### chomp" in out and "### stomp" in out and "equivalent" in out
    comp = compare_runs.compare_runs(
        compare_runs.load_results(before), compare_runs.load_results(after)
    )
    assert comp.ok(1e-6) and len(comp.diffs) == 4


@pytest.mark.parametrize("change", [_status, _traj, _missing], ids=["status", "traj", "missing"])
def test_each_difference_fails(tmp_path, before, change):
    after = _write(tmp_path / "after" / "s", _variant(change))
    rc, out = _run(before, after)
    assert rc == 1, out
    assert "DIFFERENT" in out
    comp = compare_runs.compare_runs(
        compare_runs.load_results(before), compare_runs.load_results(after)
    )
    assert not comp.ok(1e-6)
    if change is _status:
        (bad,) = [d for d in comp.diffs if not d.same_status]
        assert bad.key == ("s/0001", "stomp") and bad.status_b == "collision"
        assert "s/0001: success→collision" in out
    if change is _traj:
        (bad,) = [d for d in comp.diffs if not d.matches(1e-6)]
        assert bad.key == ("s/0002", "chomp") and bad.trajectory == pytest.approx(1e-3)
        assert comp.ok(1e-2)  # within a looser tolerance
        assert _run(before, after, "--tol", "1e-2")[0] == 0
    if change is _missing:
        assert comp.only_a == [("s/0002", "stomp")] and comp.only_b == []
        assert "only in A: s/0002 [stomp]" in out


def test_several_pairs_fail_if_any_differs(tmp_path, before):
    same = _write(tmp_path / "after" / "s", BASE)
    other_a = _write(tmp_path / "before" / "t", BASE)
    other_b = _write(tmp_path / "after" / "t", _variant(_traj))
    assert _run(before, same, other_a, other_a)[0] == 0
    rc, out = _run(before, same, other_a, other_b)
    assert rc == 1 and "| s |" in out and "| t |" in out
    assert _run(before)[0] == 2  # an unpaired argument is a usage error


def test_helpers():
    assert compare_runs.trajectory_difference(None, None) == 0.0
    assert compare_runs.trajectory_difference([[0.0]], [[0.0, 1.0]]) == float("inf")
    assert compare_runs.trajectory_difference([[float("nan")]], [[float("nan")]]) == 0.0
    assert compare_runs.relative_difference(2.0, 1.0) == 0.5
    assert compare_runs.relative_difference(None, 1.0) == float("inf")
