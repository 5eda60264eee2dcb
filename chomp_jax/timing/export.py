"""Timed trajectories in the formats robots listen to: MoveIt ``RobotTrajectory`` YAML, CSV.

Host-side helpers (NumPy, PyYAML) over one unbatched ``TimedTrajectory``; only the valid
samples (``length``) are written. ``read_moveit_yaml`` and ``read_csv`` read the files back.

MoveIt's ``moveit_msgs/RobotTrajectory`` as YAML::

    joint_trajectory:
      header: {frame_id: ''}
      joint_names: [j1, j2, ...]
      points:
        - positions: [...]
          velocities: [...]
          accelerations: [...]
          time_from_start: {sec: 0, nanosec: 10000000}
    multi_dof_joint_trajectory: {joint_names: [], points: []}

CSV: a header ``time,q_<joint>...,qd_<joint>...,qdd_<joint>...`` and one row per sample.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from chomp_jax.timing.parameterize import TimedTrajectory, valid_samples


def _names(traj: TimedTrajectory, joint_names: Sequence[str] | None) -> list[str]:
    dof = np.shape(traj.position)[-1]
    names = list(joint_names) if joint_names else [f"joint{i + 1}" for i in range(dof)]
    if len(names) != dof:
        raise ValueError(f"joint_names: {len(names)} names for {dof} joints")
    return names


def moveit_trajectory(traj: TimedTrajectory, joint_names: Sequence[str] | None = None
                      ) -> dict[str, Any]:
    """A MoveIt ``RobotTrajectory`` message as a plain dict (module docstring: layout).

    Args:
      traj: one unbatched ``TimedTrajectory``.
      joint_names: dof names (None: ``joint1`` ...).

    Returns:
      The message dict; ``time_from_start`` as integer ``sec`` and ``nanosec``.
    """
    names = _names(traj, joint_names)
    d = valid_samples(traj)
    points = []
    for t, q, qd, qdd in zip(d["time"], d["position"], d["velocity"], d["acceleration"],
                             strict=True):
        ns = int(round(float(t) * 1e9))
        points.append({
            "positions": [float(x) for x in q],
            "velocities": [float(x) for x in qd],
            "accelerations": [float(x) for x in qdd],
            "effort": [],
            "time_from_start": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000},
        })
    return {"joint_trajectory": {"header": {"frame_id": ""}, "joint_names": names,
                                 "points": points},
            "multi_dof_joint_trajectory": {"joint_names": [], "points": []}}


def write_moveit_yaml(path: str | Path, traj: TimedTrajectory,
                      joint_names: Sequence[str] | None = None) -> Path:
    """Write ``moveit_trajectory`` as YAML (floats in full precision).

    Args:
      path: output file.
      traj: one unbatched ``TimedTrajectory``.
      joint_names: dof names.

    Returns:
      The path written.
    """
    path = Path(path)
    path.write_text(yaml.safe_dump(moveit_trajectory(traj, joint_names), sort_keys=False,
                                   default_flow_style=None, width=1 << 16))
    return path


def read_moveit_yaml(path: str | Path) -> dict[str, np.ndarray | list[str]]:
    """Read a ``write_moveit_yaml`` file back.

    Args:
      path: the YAML file.

    Returns:
      ``{"joint_names", "time" (L,), "position", "velocity", "acceleration" (L, dof)}``.
    """
    msg = yaml.safe_load(Path(path).read_text())["joint_trajectory"]
    pts = msg["points"]
    return {
        "joint_names": list(msg["joint_names"]),
        "time": np.array([p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"]
                          for p in pts]),
        "position": np.array([p["positions"] for p in pts]),
        "velocity": np.array([p["velocities"] for p in pts]),
        "acceleration": np.array([p["accelerations"] for p in pts]),
    }


def write_csv(path: str | Path, traj: TimedTrajectory,
              joint_names: Sequence[str] | None = None) -> Path:
    """Write time, q, q̇, q̈ per row (module docstring: header).

    Args:
      path: output file.
      traj: one unbatched ``TimedTrajectory``.
      joint_names: dof names.

    Returns:
      The path written.
    """
    names = _names(traj, joint_names)
    d = valid_samples(traj)
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time"] + [f"{p}_{n}" for p in ("q", "qd", "qdd") for n in names])
        table = np.concatenate([d["time"][:, None], d["position"], d["velocity"],
                                d["acceleration"]], axis=1)
        w.writerows([[repr(float(x)) for x in row] for row in table])
    return path


def read_csv(path: str | Path) -> dict[str, np.ndarray | list[str]]:
    """Read a ``write_csv`` file back.

    Args:
      path: the CSV file.

    Returns:
      ``{"joint_names", "time" (L,), "position", "velocity", "acceleration" (L, dof)}``.
    """
    with Path(path).open(newline="") as f:
        rows = list(csv.reader(f))
    head, data = rows[0], np.array(rows[1:], dtype=np.float64).reshape(-1, len(rows[0]))
    dof = (len(head) - 1) // 3
    return {"joint_names": [h.removeprefix("q_") for h in head[1:1 + dof]],
            "time": data[:, 0], "position": data[:, 1:1 + dof],
            "velocity": data[:, 1 + dof:1 + 2 * dof],
            "acceleration": data[:, 1 + 2 * dof:1 + 3 * dof]}


def write_npz(path: str | Path, traj: TimedTrajectory,
              joint_names: Sequence[str] | None = None) -> Path:
    """Write the valid samples (time first) and the joint names to an ``.npz``.

    Args:
      path: output file.
      traj: one unbatched ``TimedTrajectory``.
      joint_names: dof names.

    Returns:
      The path written.
    """
    names = _names(traj, joint_names)
    path = Path(path)
    d = valid_samples(traj)
    np.savez(path, time=d["time"], position=d["position"], velocity=d["velocity"],
             acceleration=d["acceleration"], jerk=d["jerk"], joint_names=np.array(names))
    return path
