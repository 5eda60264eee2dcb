"""The timed trajectories of a run: ``trajectories.npz``, and ``chomp-jax export``.

With ``timing.enabled`` every returned trajectory is timed inside its solve
(``Result.timed``). The run folder's ``trajectories.npz`` holds the valid samples of the ones
a robot may execute (``exported``: the fine check passed and the timing status is ``ok``), one
array per (planner label, problem), keyed ``npz_key``; ``write_trajectories`` documents the
layout. ``export_run`` writes each of them as a MoveIt ``RobotTrajectory`` YAML, a CSV or an
npz file (``chomp_jax.timing.export``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from chomp_jax.app.output import OutputError
from chomp_jax.timing import TimedTrajectory, write_csv, write_moveit_yaml, write_npz

FILE = "trajectories.npz"
"""The file name in the run folder."""

META_KEYS = ("joint_names", "dt")
"""Keys of ``trajectories.npz`` that are not trajectories."""

FORMATS = {"moveit": ".yaml", "csv": ".csv", "npz": ".npz"}
"""``chomp-jax export --format`` values and the suffix of the files each writes."""

_COLUMNS = ("position", "velocity", "acceleration", "jerk")


def npz_key(label: str, problem: str) -> str:
    """The key of one trajectory: ``"<planner label>/<problem>"`` (``"chomp/box/0001"``)."""
    return f"{label}/{problem}"


def exported(record: Mapping[str, Any]) -> bool:
    """Whether a ``results.jsonl`` record's trajectory goes into ``trajectories.npz``.

    Only trajectories that passed the fine check (``success``) and were timed to the goal
    within the limits (``timing_status`` ``"ok"``: not truncated, finite, bounded).
    """
    return bool(record.get("success")) and record.get("timing_status") == "ok"


def timed_tables(timed: TimedTrajectory) -> list[np.ndarray]:
    """The sample tables of a batched, host ``TimedTrajectory`` (leading axis N).

    Args:
      timed: ``TimedTrajectory`` of NumPy arrays: time (N, S), position ... jerk (N, S, dof),
        length (N,).

    Returns:
      N float64 arrays (L_i, 1 + 4·dof): time, positions, velocities, accelerations and
      jerks of the L_i = ``length[i]`` valid samples.
    """
    out = []
    for i, n in enumerate(np.asarray(timed.length).reshape(-1)):
        n = int(n)
        cols = [np.asarray(timed.time[i][:n], np.float64)[:, None]]
        cols += [np.asarray(getattr(timed, c)[i][:n], np.float64) for c in _COLUMNS]
        out.append(np.concatenate(cols, axis=1))
    return out


def write_trajectories(path: str | Path, tables: Mapping[str, np.ndarray],
                       joint_names: Sequence[str], dt: float) -> Path:
    """Write ``trajectories.npz`` (through a temporary file, then renamed).

    Layout (``np.load`` reads it):

    * ``"<label>/<problem>"`` (``npz_key``): (L, 1 + 4·dof) float64, one row per valid
      sample at the control period: column 0 the time in seconds (0, dt, ..., duration),
      then the dof positions, velocities, accelerations and jerks, joints in the order of
      ``joint_names``. Row L − 1 is the goal at rest.
    * ``"joint_names"``: (dof,) str.
    * ``"dt"``: () float64, the control period in seconds.

    ``chomp-jax run`` rewrites the file at the end of every session, complete or
    interrupted, from the tables of the results it keeps from earlier sessions (read back
    from this file) and of the results it solved. A kept result whose table is missing (a
    killed process streamed its record but never rewrote this file) is solved again, and
    solves are deterministic, so after ``--resume`` the file is the one an uninterrupted run
    writes, never a re-timing of recorded waypoints.

    Args:
      path: the file.
      tables: tables by ``npz_key``, in the order to store them.
      joint_names: dof joint names.
      dt: control period in seconds.

    Returns:
      The path written.
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    arrays = {k: np.asarray(v, np.float64) for k, v in tables.items()}
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays, joint_names=np.array(list(joint_names), dtype=str),
                 dt=np.float64(dt))
    os.replace(tmp, path)
    return path


def read_trajectories(path: str | Path) -> tuple[dict[str, np.ndarray], list[str], float]:
    """Read ``trajectories.npz``.

    Args:
      path: the file.

    Returns:
      ``(tables by key, joint_names, dt)``.

    Raises:
      OutputError: the file is missing or not an npz of this layout.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            tables = {k: z[k] for k in z.files if k not in META_KEYS}
            names = [str(n) for n in z["joint_names"]]
            dt = float(z["dt"])
    except (OSError, ValueError, KeyError) as e:
        raise OutputError(f"{path}: not a trajectories file of chomp-jax run "
                          f"({' '.join(str(e).split()) or type(e).__name__})") from None
    dof = len(names)
    for k, t in tables.items():
        if t.ndim != 2 or t.shape[1] != 1 + 4 * dof:
            raise OutputError(f"{path}: array {k!r} has shape {t.shape}, expected "
                              f"(L, {1 + 4 * dof}) for {dof} joints")
    return tables, names, dt


def table_timed(table: np.ndarray) -> TimedTrajectory:
    """An unbatched ``TimedTrajectory`` of one table's samples (for the exporters).

    Only the sample arrays and ``length`` are filled (the exporters read nothing else); the
    duration is the last time.
    """
    dof = (table.shape[1] - 1) // 4
    cols = [table[:, 1 + i * dof:1 + (i + 1) * dof] for i in range(4)]
    n = table.shape[0]
    return TimedTrajectory(time=table[:, 0], position=cols[0], velocity=cols[1],
                           acceleration=cols[2], jerk=cols[3], length=np.int32(n),
                           duration=table[-1, 0], peak_velocity=None, peak_acceleration=None,
                           peak_jerk=None, velocity_ratio=None, acceleration_ratio=None,
                           jerk_ratio=None, time_scale=None, status=np.int32(0), ok=True)


def export_run(run_dir: str | Path, fmt: str, out: str | Path | None = None) -> list[Path]:
    """``chomp-jax export``: one file per trajectory of ``RUN_DIR/trajectories.npz``.

    The file of key ``"<label>/<problem>"`` is ``OUT/<label>/<problem><suffix>`` (problem
    ids of scenes hold a ``/``: ``OUT/chomp/box/0001.yaml``), written by
    ``chomp_jax.timing.export``: ``moveit`` a ``RobotTrajectory`` YAML
    (``write_moveit_yaml``), ``csv`` time, q, q̇, q̈ per row (``write_csv``), ``npz`` time,
    position, velocity, acceleration, jerk and joint names (``write_npz``).

    Args:
      run_dir: a ``chomp-jax run`` folder.
      fmt: a key of ``FORMATS``.
      out: the output folder (default ``RUN_DIR/export/<fmt>``).

    Returns:
      The files written, in the order of the npz.

    Raises:
      OutputError: no ``trajectories.npz`` in ``run_dir`` (a run without timing), a file
        of another layout, or an output folder that cannot be written.
    """
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    run_dir = Path(run_dir)
    src = run_dir / FILE
    if not src.is_file():
        raise OutputError(f"{run_dir}: no {FILE} (the run was not timed: run with "
                          "timing.enabled: true)")
    tables, names, _ = read_trajectories(src)
    out = run_dir / "export" / fmt if out is None else Path(out)
    writer = {"moveit": write_moveit_yaml, "csv": write_csv, "npz": write_npz}[fmt]
    written = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        for key, table in tables.items():
            target = out / (key + FORMATS[fmt])
            target.parent.mkdir(parents=True, exist_ok=True)
            written.append(writer(target, table_timed(table), names))
    except OSError as e:
        raise OutputError(f"export folder {out}: cannot write there "
                          f"({e.strerror or e})") from None
    return written
