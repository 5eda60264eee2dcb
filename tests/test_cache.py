"""The command line's persistent compilation cache: where it lives, that it is used, and that
it changes no result."""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import pytest

from chomp_jax.app.report import read_jsonl
from chomp_jax.runtime.cache import cache_dir, enable_persistent_cache, host_fingerprint

ROOT = Path(__file__).resolve().parents[1]
SEED_CONFIG = ROOT / "configs" / "seed_point2d.yaml"
# Any compiled program shows the cache at work: CHOMP alone, without the global seeding stage
# (tests/test_global_seeding.py), compiles fastest.
CHOMP_ONLY = ["--set", "num_seeds=2", "--set", "solve_options.check_points=256",
              "--set", "solve_options.seeding=local",
              "--set", 'planners=[{"name": "chomp", "num_iterations": 20}]']


def test_cache_dir_from_environment(tmp_path):
    fp = host_fingerprint()
    assert len(fp) == 16 and int(fp, 16) >= 0 and fp == host_fingerprint()
    assert cache_dir({"CHOMP_JAX_CACHE_DIR": str(tmp_path)}) == tmp_path / fp
    assert cache_dir({"CHOMP_JAX_CACHE_DIR": ""}) is None
    assert cache_dir({"CHOMP_JAX_CACHE_DIR": "  "}) is None
    assert cache_dir({"XDG_CACHE_HOME": str(tmp_path)}) == tmp_path / "chomp_jax" / "xla" / fp
    assert cache_dir({}) == Path.home() / ".cache" / "chomp_jax" / "xla" / fp


def test_a_cache_the_user_set_is_kept(tmp_path):
    before = jax.config.jax_compilation_cache_dir
    try:
        jax.config.update("jax_compilation_cache_dir", str(tmp_path / "mine"))
        got = enable_persistent_cache({"CHOMP_JAX_CACHE_DIR": str(tmp_path / "ours")})
        assert got == str(tmp_path / "mine")
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "mine")
        assert not (tmp_path / "ours").exists()
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


def _run(out, env):
    proc = subprocess.run(
        [sys.executable, "-m", "chomp_jax.app.cli", "run", str(SEED_CONFIG), "--out", str(out),
         *CHOMP_ONLY], capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stderr
    return read_jsonl(os.path.join(out, "results.jsonl")), json.load(
        open(os.path.join(out, "metadata.json")))


@pytest.mark.parametrize("disabled", [False, True])
def test_second_run_loads_from_the_cache_with_the_same_results(tmp_path, disabled):
    env = dict(os.environ, CHOMP_JAX_CACHE_DIR="" if disabled else str(tmp_path / "cache"))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    first, meta1 = _run(tmp_path / "a", env)
    folder = tmp_path / "cache" / host_fingerprint()
    if disabled:
        assert meta1["compilation_cache_dir"] is None
        assert not (tmp_path / "cache").exists()
        return
    assert meta1["compilation_cache_dir"] == str(folder)
    entries = sorted(p.name for p in folder.iterdir())
    assert entries, "the first run cached nothing"
    second, meta2 = _run(tmp_path / "b", env)
    # Every compilation of the second run was found under the first run's keys: no new entry.
    assert sorted(p.name for p in folder.iterdir()) == entries
    assert [r["trajectory"] for r in first] == [r["trajectory"] for r in second]
    assert [r["cost_history"] for r in first] == [r["cost_history"] for r in second]
