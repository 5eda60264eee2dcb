import json
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.runtime import parallel

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))


def test_padding_helpers():
    tree = {"a": np.arange(3.0), "b": np.arange(6).reshape(3, 2)}
    padded = parallel.pad_leading(tree, 4)
    assert padded["a"].tolist() == [0.0, 1.0, 2.0, 2.0]
    assert padded["b"][-1].tolist() == [4, 5]
    assert parallel.pad_leading(tree, 3) is tree
    back = parallel.take_leading(padded, 3)
    assert back["a"].tolist() == tree["a"].tolist()
    assert parallel.padded_size(5, None) == 5


def test_single_device_is_identity():
    mesh = parallel.device_mesh(jax.devices()[:1])
    x = {"a": jnp.arange(5.0)}
    assert parallel.padded_size(5, mesh) == 5
    assert parallel.shard_leading(x, mesh) is x
    assert parallel.replicate(x, mesh) is x
    f = jax.jit(jax.vmap(lambda a, s: a * s, in_axes=(0, None)))
    out = parallel.sharded_batch_call(f, [jnp.arange(5.0)], [2.0], mesh=mesh)
    assert out.tolist() == [0.0, 2.0, 4.0, 6.0, 8.0]


SCRIPT = textwrap.dedent("""
    import dataclasses, json, sys
    import jax, numpy as np
    jax.config.update("jax_enable_x64", True)  # the config asks for x64 (as the CLI does)
    from chomp_jax import runtime
    from chomp_jax.app import commands
    from chomp_jax.runtime import parallel
    from chomp_jax.app.config import build_planner, load_config

    assert len(jax.devices()) == 2, jax.devices()
    layout = sys.argv[1]
    cfg = load_config(sys.argv[2], sys.argv[3:])
    base = commands.build_problems(cfg)
    # Three problems (the seed example with three goals): two devices need padding.
    goals = np.array([[1.0, 0.0], [1.0, 0.3], [0.9, -0.4]], base.stacked.goal.dtype)
    probs = runtime.ProblemSet(("a", "b", "c"), dataclasses.replace(
        base.take(np.zeros(3, int)), goal=goals))
    keys = runtime.problem_keys(cfg.seed, 3)
    # Sharding is what is tested; the global seeding stage (tested elsewhere) is left out
    # to halve the two subprocesses' compile time.
    opts = {**commands.solve_kwargs(cfg), "seeding": "local"}
    mesh = parallel.device_mesh() if layout == "two" else parallel.device_mesh(
        jax.devices()[:1])
    pc = cfg.planner("chomp")
    out = {}
    r = runtime.solve_batched(probs, build_planner(pc), keys, opts, mesh=mesh)
    out["run"] = {k: np.asarray(v).tolist() for k, v in r.result._asdict().items()}
    out["run_meta"] = [r.call_size, r.num_devices]
    # Sweep: 3 combinations in chunks of 2 (padded to the device count).
    planners = [build_planner(dataclasses.replace(pc, params={**pc.params, "step_size": s}))
                for s in (0.1, 0.2, 0.3)]
    r = runtime.solve_sweep(probs, planners, keys, opts, chunk_size=2, mesh=mesh)
    out["sweep"] = {k: np.asarray(v).tolist() for k, v in r.result._asdict().items()}
    out["sweep_meta"] = [r.call_size, r.num_devices]
    print(json.dumps(out))
""")


def test_sharded_equals_single_device(tmp_path):
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") +
                        " --xla_force_host_platform_device_count=2").strip()
    env["JAX_PLATFORMS"] = "cpu"
    script = tmp_path / "sharded.py"
    script.write_text(SCRIPT)
    config = os.path.join(ROOT, "configs", "seed_point2d.yaml")
    overrides = ["planners.0.num_iterations=10", "num_seeds=2",
                 "solve_options.check_points=256", "x64=true"]
    # Both layouts in parallel processes (compilation is mostly single-threaded).
    procs = {layout: subprocess.Popen(
        [sys.executable, str(script), layout, config, *overrides], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT) for layout in ("two", "one")}
    out = {}
    for layout, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=600)
        assert proc.returncode == 0, stderr[-4000:]
        out[layout] = json.loads(stdout.strip().splitlines()[-1])
    two, one = out["two"], out["one"]
    assert two["run_meta"] == [4, 2] and one["run_meta"] == [3, 1]
    assert two["sweep_meta"] == [2, 2] and one["sweep_meta"] == [2, 1]
    for part in ("run", "sweep"):
        for key in ("success", "status", "iterations", "seed_index"):
            assert two[part][key] == one[part][key], (part, key)
        for key in ("trajectory", "cost", "min_distance", "cost_history"):
            np.testing.assert_allclose(two[part][key], one[part][key], rtol=1e-9, atol=1e-12,
                                       err_msg=f"{part} {key}")
    assert np.array(two["sweep"]["trajectory"]).shape[:2] == (3, 3)
    assert np.array(two["run"]["trajectory"]).shape[0] == 3
