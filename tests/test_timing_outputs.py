"""Timed runs in the app layer: records, trajectories.npz, timing.png, summary, export, resume.

One module-scoped set of runs of a tiny MBM-style problem folder (a two-slide robot from a
spherized URDF, ``tiny_mbm``: velocity limits 1 m/s from the URDF, acceleration from a
limits file beside the config, jerk from a config key with one joint unbounded), in
subprocesses sharing the suite's persistent compilation cache (only the first run compiles):

* ``reference``: an uninterrupted run;
* ``interrupted``: the same config, each streamed result followed by a pause (patched into
  the subprocess only), SIGINT after two results, then ``--resume``;
* ``killed``: the reference folder with ``trajectories.npz`` cut back to its first array
  (a process killed after streaming the other records), then ``--resume``.

The checks are independent of the timing code: finite differences of the exported
positions, the goal and start of the recorded waypoints, the limits as written.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import tiny_mbm
from conftest import SLOW_CLI

from chomp_jax import runtime
from chomp_jax.app import cli, report, trajectories
from chomp_jax.app.report import read_jsonl
from chomp_jax.timing import read_csv, read_moveit_yaml

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
N_PROBLEMS = 5
DT = 0.01
VELOCITY = [1.0, 1.0]  # the URDF's <limit velocity=...>
ACCELERATION = [2.0, 3.0]  # limits.yaml
JERK = [20.0, np.inf]  # config keys
TIMING = """timing:
  enabled: true
  limits: limits.yaml
  jerk: {x: 20.0, y: .inf}
  max_duration: 5.0
"""
LIMITS = "acceleration: [2.0, 3.0]\n"



def _run(args, **kw):
    return subprocess.run([sys.executable, "-m", "chomp_jax.app.cli", *args],
                          capture_output=True, text=True, timeout=300, cwd=ROOT, **kw)


def _npz(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("timed")
    config = tiny_mbm.write_setup(root, N_PROBLEMS)
    config.write_text(config.read_text() + TIMING)
    (root / "limits.yaml").write_text(LIMITS)
    ref = root / "reference"
    proc = _run(["run", str(config), "--out", str(ref)])
    assert proc.returncode == 0, proc.stderr

    out = root / "interrupted"
    p = subprocess.Popen([sys.executable, "-c", SLOW_CLI, "run", str(config), "--out",
                          str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=ROOT)
    results = out / "results.jsonl"
    deadline = time.time() + 240
    while time.time() < deadline and p.poll() is None:
        if results.exists() and len(results.read_text().splitlines()) >= 2:
            break
        time.sleep(0.02)
    p.send_signal(signal.SIGINT)
    _, err_int = p.communicate(timeout=120)
    partial = read_jsonl(str(results))
    npz_int = _npz(out / trajectories.FILE)
    resumed = _run(["run", str(config), "--out", str(out), "--resume"])

    killed = root / "killed"
    shutil.copytree(ref, killed)
    tables, names, dt = trajectories.read_trajectories(ref / trajectories.FILE)
    first = next(iter(tables))
    trajectories.write_trajectories(killed / trajectories.FILE, {first: tables[first]},
                                    names, dt)
    killed_resume = _run(["run", str(config), "--out", str(killed), "--resume"])
    return {"root": root, "config": config, "ref": ref, "out": out, "killed": killed,
            "code_int": p.returncode, "err_int": err_int, "partial": partial,
            "npz_int": npz_int, "resume": resumed, "killed_resume": killed_resume}


def test_records_carry_the_timing_fields(runs):
    recs = read_jsonl(str(runs["ref"] / "results.jsonl"))
    assert len(recs) == N_PROBLEMS and all(r["success"] for r in recs)
    for r in recs:
        assert set(report.TIMING_KEYS) <= set(r)
        assert r["timing_status"] == "ok"
        assert isinstance(r["duration_s"], float) and r["duration_s"] > 0
        # A whole number of control periods.
        assert r["duration_s"] / DT == pytest.approx(round(r["duration_s"] / DT), abs=1e-3)
        assert r["time_scale"] >= 1.0
        for k in ("peak_velocity_ratio", "peak_acceleration_ratio", "peak_jerk_ratio"):
            assert len(r[k]) == 2 and all(0.0 <= v <= 1.0 for v in r[k]), (k, r[k])
        # The velocity limit is reached on the long joint (the motion is time-optimal there);
        # the unbounded jerk of joint y reads 0.
        assert r["peak_velocity_ratio"][0] > 0.9
        assert r["peak_jerk_ratio"][1] == 0.0


def test_trajectories_npz_matches_the_records(runs):
    recs = read_jsonl(str(runs["ref"] / "results.jsonl"))
    z = _npz(runs["ref"] / trajectories.FILE)
    assert list(z["joint_names"]) == ["x", "y"] and float(z["dt"]) == DT
    keys = [k for k in z if k not in trajectories.META_KEYS]
    assert keys == [f"chomp/{r['problem']}" for r in recs]
    for r in recs:
        table = z[f"chomp/{r['problem']}"]
        assert table.shape[1] == 1 + 4 * 2
        t, q, v, a = table[:, 0], table[:, 1:3], table[:, 3:5], table[:, 5:7]
        np.testing.assert_allclose(t, DT * np.arange(len(t)), rtol=1e-6, atol=1e-6)
        assert t[-1] == pytest.approx(r["duration_s"], rel=1e-6)
        waypoints = np.array(r["trajectory"])
        assert np.array_equal(q[0], waypoints[0]) and np.array_equal(q[-1], waypoints[-1])
        assert np.all(v[[0, -1]] == 0.0) and np.all(a[[0, -1]] == 0.0)
        # Central differences of the positions agree with the velocities (error of a central
        # difference: dt²/6 max|jerk| <= 4e-4 here, plus float32 rounding of q).
        fd = (q[2:] - q[:-2]) / (2 * DT)
        assert np.max(np.abs(fd - v[1:-1])) < 1e-3
        # The limits as written, at every sample; the sample peaks match the peaks the
        # records report (found on the verification grid, which samples every piece of the
        # profile at its ends and middle: between those points a peak may be higher by a
        # fraction of the 1e-3 margin the time scaling keeps below each limit).
        for col, lim, key in ((v, VELOCITY, "peak_velocity_ratio"),
                              (a, ACCELERATION, "peak_acceleration_ratio")):
            ratio = np.max(np.abs(col), axis=0) / np.array(lim)
            assert np.all(ratio <= 1.0 + 1e-6), (key, ratio)
            assert np.all(ratio <= np.array(r[key]) * (1 + 1e-3) + 1e-6), (key, ratio, r[key])
        # Second differences over h = 5 dt (a triangle-weighted mean of q'' over [t-h, t+h],
        # so at most max|q''|): the run is float32, whose positions carry ~3e-6 of noise,
        # 4 * 3e-6 / h² = 0.005 here (over h = dt it would be 0.12).
        h = 5
        fd_acc = (q[2 * h:] - 2 * q[h:-h] + q[:-2 * h]) / (h * DT) ** 2
        assert np.all(np.max(np.abs(fd_acc), axis=0) <= np.array(ACCELERATION) * 1.01)


def test_plot_summary_and_metadata(runs):
    ref = runs["ref"]
    png = (ref / "timing.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    recs = read_jsonl(str(ref / "results.jsonl"))
    median = float(np.median([r["duration_s"] for r in recs]))
    jerk = float(np.median([max(r["peak_jerk_ratio"]) for r in recs]))
    summary = (ref / "summary.md").read_text()
    assert "## Motion time" in summary
    first = float(np.median([r["first_valid_duration_s"] for r in recs]))
    polished = float(np.median([r["polished_blocks"] for r in recs]))
    row = f"| chomp | tiny | {N_PROBLEMS} | {N_PROBLEMS} | {N_PROBLEMS} | {N_PROBLEMS} | " \
          f"{median:.3f} | {first:.3f} | {polished:.0f} | {jerk:.3f} |"
    assert row in summary, summary
    meta = json.loads((ref / "metadata.json").read_text())
    assert {"trajectories.npz", "timing.png"} <= set(meta["files"])
    lim = meta["timing_limits"]
    assert lim["velocity"] == pytest.approx(VELOCITY) and lim["jerk"] == [20.0, ".inf"]
    assert lim["acceleration"] == pytest.approx(ACCELERATION)
    assert meta["config"]["timing"]["jerk"] == {"x": 20.0, "y": ".inf"}


@pytest.mark.parametrize("fmt", ["moveit", "csv", "npz"])
def test_export_reads_back(runs, fmt, tmp_path, capsys):
    out = tmp_path / fmt
    assert cli.main(["export", str(runs["ref"]), "--format", fmt, "--out", str(out)]) == 0
    assert f"wrote {N_PROBLEMS} {fmt} trajectories" in capsys.readouterr().out
    z = _npz(runs["ref"] / trajectories.FILE)
    recs = {f"chomp/{r['problem']}": r for r in read_jsonl(str(runs["ref"] / "results.jsonl"))}
    suffix = trajectories.FORMATS[fmt]
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert files == sorted(k + suffix for k in recs)
    for key, rec in recs.items():
        table = z[key]
        path = out / (key + suffix)
        if fmt == "npz":
            with np.load(path) as got:
                got = {k: got[k] for k in got.files}
            assert list(got["joint_names"]) == ["x", "y"]
            assert np.array_equal(got["jerk"], table[:, 7:9])
        else:
            got = (read_moveit_yaml if fmt == "moveit" else read_csv)(path)
            assert got["joint_names"] == ["x", "y"]
        # moveit: time_from_start in whole nanoseconds.
        np.testing.assert_allclose(got["time"], table[:, 0], rtol=0, atol=1e-9)
        assert got["time"][-1] == pytest.approx(rec["duration_s"], rel=1e-6)
        for name, cols in (("position", slice(1, 3)), ("velocity", slice(3, 5)),
                           ("acceleration", slice(5, 7))):
            assert np.array_equal(got[name], table[:, cols]), (fmt, name)
        assert got["position"][-1].tolist() == rec["trajectory"][-1]
        assert got["position"][0].tolist() == rec["trajectory"][0]


def test_export_default_folder(runs, capsys):
    run = runs["root"] / "export_default"
    shutil.copytree(runs["ref"], run)
    assert cli.main(["export", str(run), "--format", "csv"]) == 0
    assert len(list((run / "export" / "csv" / "chomp" / "tiny").glob("*.csv"))) == N_PROBLEMS
    assert str(run / "export" / "csv") in capsys.readouterr().out


def test_export_without_trajectories_is_one_line(tmp_path, capsys):
    (tmp_path / "results.jsonl").write_text("")
    code = cli.main(["export", str(tmp_path), "--format", "moveit"])
    err = capsys.readouterr().err
    assert code == cli.EXIT_CONFIG
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "trajectories.npz" in err and "timing.enabled: true" in err and str(tmp_path) in err
    assert not (tmp_path / "export").exists()


def test_interrupted_session_writes_its_trajectories(runs):
    assert runs["code_int"] == 128 + signal.SIGINT, runs["err_int"]
    keys = [k for k in runs["npz_int"] if k not in trajectories.META_KEYS]
    assert keys and keys == [f"chomp/{r['problem']}" for r in runs["partial"]
                             if trajectories.exported(r)]
    assert len(keys) < N_PROBLEMS, "SIGINT should land mid-run"


@pytest.mark.parametrize("case", ["out", "killed"])
def test_resume_keeps_trajectories_npz_complete(runs, case):
    proc = runs["resume" if case == "out" else "killed_resume"]
    assert proc.returncode == 0, proc.stderr
    ref, got = _npz(runs["ref"] / trajectories.FILE), _npz(runs[case] / trajectories.FILE)
    assert list(got) == list(ref)
    for k in ref:
        assert np.array_equal(got[k], ref[k]), k
    strip = lambda recs: [{k: v for k, v in r.items() if k != "solve_time_s"}  # noqa: E731
                          for r in recs]
    assert strip(read_jsonl(str(runs[case] / "results.jsonl"))) == \
        strip(read_jsonl(str(runs["ref"] / "results.jsonl")))
    meta = json.loads((runs[case] / "metadata.json").read_text())
    solved = meta["planners"]["chomp"]["problems_solved"]
    if case == "killed":
        # Every record whose array was lost was solved again; the kept array was not.
        assert solved == N_PROBLEMS - 1
    else:
        n_partial = sum(trajectories.exported(r) for r in runs["partial"])
        assert solved == N_PROBLEMS - n_partial
    assert (runs[case] / "timing.png").is_file()


@pytest.mark.parametrize("timing,limits,fragments", [
    ("  jerk: {x: 20.0, z: 5.0}\n", LIMITS, ["'timing.jerk'", "unknown joint 'z'"]),
    ("  jerk: -1\n", LIMITS, ["'timing.jerk'", "jerk.x", "positive"]),
    ("  jerk: 20.0\n", "acceleration: [2.0, 3.0]\njerkk: 5\n",
     ["'timing.limits'", "limits.yaml", "unknown key 'jerkk'"]),
    ("  jerk: 20.0\n", "acceleration: {x: 2.0}\n",
     ["'timing.limits'", "limits.yaml", "acceleration.y", "timing.missing: unbounded"]),
    ("  jerk: 20.0\n  limits: nowhere.yaml\n", LIMITS,
     ["'timing.limits'", "no such limits file", "nowhere.yaml"]),
    ("  jerk: 20.0\n  dt: 0\n", LIMITS, ["'timing.dt'", "must be > 0"]),
    ("  jerk: 20.0\n  max_duration: 0.001\n", LIMITS, ["'timing.max_duration'"]),
])
def test_bad_limits_exit_2_with_one_line(tmp_path, capsys, monkeypatch, timing, limits,
                                        fragments):
    # Loading the robot and the scenes runs small eager JAX ops; the solve must not start.
    def no_solve(*args, **kwargs):
        raise AssertionError("solved despite bad limits")

    monkeypatch.setattr(runtime, "solve_batched", no_solve)
    config = tiny_mbm.write_setup(tmp_path, 1)
    section = "timing:\n  enabled: true\n" + ("" if "limits:" in timing else
                                              "  limits: limits.yaml\n") + timing
    config.write_text(config.read_text() + section)
    (tmp_path / "limits.yaml").write_text(limits)
    out = tmp_path / "out"
    code = cli.main(["run", str(config), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == cli.EXIT_CONFIG, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert str(config) in err, err
    for f in fragments:
        assert f in err, (f, err)
    assert not out.exists()


def test_timing_needs_the_spline_curve(tmp_path, capsys):
    config = tiny_mbm.write_setup(tmp_path, 1)
    config.write_text(config.read_text() + TIMING)
    (tmp_path / "limits.yaml").write_text(LIMITS)
    code = cli.main(["run", str(config), "--out", str(tmp_path / "o"),
                     "--set", "solve_options.curve=linear"])
    err = capsys.readouterr().err
    assert code == cli.EXIT_CONFIG and "solve_options.curve" in err and "spline" in err


def test_only_valid_fully_timed_trajectories_are_exported_and_summarized():
    base = {"planner": "chomp", "label": "chomp", "scene": "s", "success": True,
            "timing_status": "ok", "duration_s": 1.0, "peak_jerk_ratio": [0.5, 0.25]}
    recs = [dict(base, problem="s/1"), dict(base, problem="s/2", duration_s=3.0,
                                            peak_jerk_ratio=[0.1, 0.9]),
            dict(base, problem="s/3", success=False, duration_s=9.0),
            dict(base, problem="s/4", timing_status="too_long", duration_s=10.0),
            {**{k: v for k, v in base.items() if k not in report.TIMING_KEYS},
             "problem": "s/5", "success": False, "status": "invalid_input"}]
    assert [trajectories.exported(r) for r in recs] == [True, True, False, False, False]
    (row,) = report.timing_summary(recs)
    assert (row["n"], row["timed"], row["timing_ok"], row["executable"]) == (5, 4, 3, 2)
    assert row["median_motion_time_s"] == 2.0 and row["median_peak_jerk_ratio"] == 0.7
    assert report.timing_summary([{k: v for k, v in base.items()
                                   if k not in report.TIMING_KEYS}]) == []
