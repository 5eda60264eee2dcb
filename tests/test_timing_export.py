"""chomp_jax.timing.export: MoveIt YAML, CSV and npz files read back equal the trajectory."""

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from chomp_jax.timing import (
    joint_limits,
    read_csv,
    read_moveit_yaml,
    time_parameterize,
    valid_samples,
    write_csv,
    write_moveit_yaml,
    write_npz,
)

NAMES = ("a", "b", "c")
# One compiled call (op-by-op dispatch of the TOPP loops costs far more than a compile).
TP = jax.jit(time_parameterize, static_argnames=("dt", "max_duration"))


def timed():
    s = np.linspace(0, 1, 8)[:, None]
    wp = (1 - s) * np.array([0.0, 1.0, -0.5]) + s * np.array([1.0, -0.5, 0.5])
    wp = wp + 0.2 * np.sin(np.pi * s)
    lim = joint_limits([1.0, 1.5, 2.0], [5.0, 4.0, 3.0], [100.0, 100.0, 100.0], NAMES)
    tr = TP(jnp.asarray(wp), lim, dt=0.01, max_duration=5.0)
    assert bool(tr.ok) and 10 < int(tr.length) < 500
    return tr


def test_moveit_csv_npz_read_back(tmp_path):
    tr = timed()
    ref = valid_samples(tr)
    msg = read_moveit_yaml(write_moveit_yaml(tmp_path / "t.yaml", tr, NAMES))
    raw = yaml.safe_load((tmp_path / "t.yaml").read_text())
    first = raw["joint_trajectory"]["points"][1]
    assert set(first) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
    assert first["time_from_start"] == {"sec": 0, "nanosec": 10_000_000}
    last = raw["joint_trajectory"]["points"][-1]["time_from_start"]
    assert last["sec"] + 1e-9 * last["nanosec"] == float(tr.duration)
    got_csv = read_csv(write_csv(tmp_path / "t.csv", tr, NAMES))
    for got in (msg, got_csv):
        assert got["joint_names"] == list(NAMES)
        np.testing.assert_allclose(got["time"], ref["time"], atol=1e-9)
        for key in ("position", "velocity", "acceleration"):
            np.testing.assert_allclose(got[key], ref[key], rtol=0, atol=1e-12)
    with np.load(write_npz(tmp_path / "t.npz", tr, NAMES)) as z:
        assert list(z.files)[0] == "time"
        assert list(z["joint_names"]) == list(NAMES)
        for key in ("time", "position", "velocity", "acceleration", "jerk"):
            np.testing.assert_array_equal(z[key], ref[key])
    # Starts at rest at the start, ends at rest at the goal.
    np.testing.assert_array_equal(msg["velocity"][[0, -1]], 0.0)
    assert msg["position"].shape == (int(tr.length), 3)
