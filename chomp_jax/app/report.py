"""Results files of a run or a sweep, and the tables printed to stdout.

Files: ``results.jsonl``, ``summary.md``, ``metadata.json``, ``sweep.csv``.

``results.jsonl`` holds one JSON object per solved (problem, planner). The keys of
``RESULT_KEYS`` are a contract other tools read (see the core issue); more keys may follow.
Non-finite floats are written as ``null`` so every line is strict JSON.
"""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata
from typing import Any

import jax
import numpy as np

from chomp_jax.timing import status_name

RESULT_KEYS = (
    "problem",
    "planner",
    "success",
    "status",
    "joint_names",
    "trajectory",
    "iterations",
    "cost",
    "min_distance",
    "solve_time_s",
)
"""Keys every ``results.jsonl`` line has (more follow, see ``result_records``)."""

SWEEP_STAT_COLUMNS = ("n", "success_rate", "median_time_s", "p95_time_s",
                      "median_path_length", "median_duration_s", "median_cost",
                      "median_iterations", "rank", "pareto")
"""Columns of ``sweep.csv`` after one column per swept key (``sweep_stats``, then the rank
by success rate and median time, and whether the combination is on the Pareto front)."""


def _float(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _floats(a: Any) -> Any:
    """Nested lists of Python floats (None for non-finite) from an array."""
    arr = np.asarray(a, dtype=np.float64)
    out = arr.tolist()
    if np.all(np.isfinite(arr)):
        return out

    def fix(v: Any) -> Any:
        if isinstance(v, list):
            return [fix(w) for w in v]
        return v if math.isfinite(v) else None

    return fix(out)


def path_metrics(trajectory: Any) -> dict[str, float | None]:
    """Planner-independent length and smoothness of a joint-space trajectory.

    With T waypoints at times t_k = k / (T - 1) (dt = 1 / (T - 1)):
    ``path_length`` = sum_k |q_{k+1} - q_k| (joint-space arclength) and
    ``acceleration_sq`` = sum_k |q_{k+1} - 2 q_k + q_{k-1}|^2 / dt^4 * dt, the integral of the
    squared acceleration (the smoothness functional of CHOMP's default metric).

    Args:
      trajectory: (T, dof) waypoints, endpoints included.

    Returns:
      ``{"path_length": ..., "acceleration_sq": ...}`` (None when not finite).
    """
    q = np.asarray(trajectory, dtype=np.float64)
    dt = 1.0 / (q.shape[0] - 1)
    length = float(np.sum(np.linalg.norm(np.diff(q, axis=0), axis=-1)))
    acc = float(np.sum(np.diff(q, 2, axis=0) ** 2) / dt**3) if q.shape[0] > 2 else 0.0
    return {"path_length": length if math.isfinite(length) else None,
            "acceleration_sq": acc if math.isfinite(acc) else None}


def scene_of(problem_name: str) -> str:
    """Scene of a problem id: the part before the last ``/`` (``"box/0001"`` -> ``"box"``)."""
    return problem_name.rsplit("/", 1)[0] if "/" in problem_name else problem_name


def result_records(result: Any, problem_names: Sequence[str], *, planner: str, label: str,
                   joint_names: Sequence[str], solve_time_s: Sequence[float],
                   status_names: Sequence[str], extra: Mapping[str, Sequence[Any]] | None = None,
                   ) -> list[dict[str, Any]]:
    """One ``results.jsonl`` record per problem from a batched ``Result``.

    Args:
      result: a ``Result`` whose fields have a leading batch axis N (host or device arrays):
        trajectory (N, T, dof), success (N,), status (N,), iterations (N,), cost (N,),
        cost_history (N, I), min_distance (N,), seed_index (N,) and optionally
        check_spacing (N,), seeds_success (N, num_seeds).
      problem_names: N problem ids.
      planner: planner class name (``"chomp"`` / ``"stomp"``).
      label: the planner's label in the config.
      joint_names: dof joint names.
      solve_time_s: N wall times of the solve after compilation (per problem).
      status_names: status name per status code.
      extra: more per-problem columns (N values each), e.g. ``waypoint_clearance``.

    Returns:
      N dicts with the ``RESULT_KEYS`` first, then ``label``, ``scene``, ``seed_index``,
      ``cost_history``, the ``TIMING_KEYS`` when ``result.timed`` is a ``TimedTrajectory``
      (``solve(..., timing=...)``), and the rest.

    """
    timed = getattr(result, "timed", None)
    fields = {k: np.asarray(v) for k, v in result._asdict().items()
              if k != "timed" and v is not None}
    n = len(problem_names)
    records = []
    for i in range(n):
        rec: dict[str, Any] = {
            "problem": problem_names[i],
            "planner": planner,
            "success": bool(fields["success"][i]),
            "status": status_names[int(fields["status"][i])],
            "joint_names": list(joint_names),
            "trajectory": _floats(fields["trajectory"][i]),
            "iterations": int(fields["iterations"][i]),
            "cost": _float(fields["cost"][i]),
            "min_distance": _float(fields["min_distance"][i]),
            "solve_time_s": float(solve_time_s[i]),
            "label": label,
            "scene": scene_of(problem_names[i]),
            "status_code": int(fields["status"][i]),
            "seed_index": int(fields["seed_index"][i]),
            **path_metrics(fields["trajectory"][i]),
        }
        if "check_spacing" in fields:
            rec["check_spacing"] = _float(fields["check_spacing"][i])
        if "seeds_success" in fields:
            rec["seeds_success"] = [bool(s) for s in fields["seeds_success"][i]]
        if "global_seeded" in fields:
            rec["global_seeded"] = bool(fields["global_seeded"][i])
        for k in POLISH_KEYS:
            if k in fields:
                v = fields[k][i]
                rec[k] = int(v) if k == "polished_blocks" else _float(v)
        if "first_valid_duration" in fields:
            rec["first_valid_duration_s"] = _float(fields["first_valid_duration"][i])
        for k in GOAL_KEYS:
            if k in fields:
                v = fields[k][i]
                rec[k] = int(v) if k == "goal_index" else _float(v)
        rec["cost_history"] = _floats(fields["cost_history"][i])
        if timed is not None:
            rec.update(timing_fields(timed, i))
        for k, vals in (extra or {}).items():
            v = vals[i]
            rec[k] = _floats(v) if np.ndim(v) else v
        records.append(rec)
    return records


POLISH_KEYS = ("first_valid_cost", "polished_blocks")
"""Keys of a record from ``solve(..., polish_blocks=...)``: the planner's objective of the
first valid trajectory (NaN -> null: none; ``cost`` is that of the returned one) and the
blocks optimized after it; a timed run adds ``first_valid_duration_s``, the motion time of
that first valid trajectory (``duration_s`` is the returned one's)."""

GOAL_KEYS = ("goal_index", "position_error", "orientation_error")
"""Keys of a record whose goal is a goal set (``goal_index``) or a pose (all three): which
goal (IK slot) the trajectory ends at, and the final link pose's errors (m, rad) by forward
kinematics (the largest over the goal's links)."""

TIMING_KEYS = ("duration_s", "timing_status", "time_scale", "peak_velocity_ratio",
               "peak_acceleration_ratio", "peak_jerk_ratio")
"""Keys of a record of a timed run (``timing.enabled``): the motion time in seconds, the
timing status (``chomp_jax.timing.STATUS_NAMES``), the uniform time stretch after the
time-optimal stage, and per joint the peak |q̇|, |q̈|, |q⃛| over its limit (0: unbounded)."""


def timing_fields(timed: Any, i: int) -> dict[str, Any]:
    """The ``TIMING_KEYS`` of member ``i`` of a batched ``TimedTrajectory`` (host arrays)."""
    return {
        "duration_s": _float(np.asarray(timed.duration)[i]),
        "timing_status": status_name(int(np.asarray(timed.status)[i])),
        "time_scale": _float(np.asarray(timed.time_scale)[i]),
        "peak_velocity_ratio": _floats(np.asarray(timed.velocity_ratio)[i]),
        "peak_acceleration_ratio": _floats(np.asarray(timed.acceleration_ratio)[i]),
        "peak_jerk_ratio": _floats(np.asarray(timed.jerk_ratio)[i]),
    }


INVALID_INPUT = "invalid_input"
"""Status of a problem whose files or values are bad (it was not solved; see ``error``)."""


def invalid_record(problem: str, *, planner: str, label: str, joint_names: Sequence[str],
                   error: str) -> dict[str, Any]:
    """The ``results.jsonl`` record of a problem that could not be planned (bad input).

    Args:
      problem: problem id.
      planner: planner class name.
      label: the planner's label.
      joint_names: the robot's joint names.
      error: the one-line message naming the file, object or field and what is wrong.

    Returns:
      A record with every ``RESULT_KEYS`` key (``status`` ``"invalid_input"``, no
      trajectory), ``label``, ``scene`` and ``error``.
    """
    return {"problem": problem, "planner": planner, "success": False,
            "status": INVALID_INPUT, "joint_names": list(joint_names), "trajectory": None,
            "iterations": None, "cost": None, "min_distance": None, "solve_time_s": None,
            "label": label, "scene": scene_of(problem), "status_code": None,
            "error": error}


def write_jsonl(path: str, records: Iterable[Mapping[str, Any]]) -> None:
    """Write one strict-JSON object per line (through a temporary file, then renamed)."""
    tmp = f"{path}.tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        for rec in records:
            fh.write(json.dumps(rec, allow_nan=False) + "\n")
    os.replace(tmp, path)


class JsonlAppender:
    """Appends records to a ``.jsonl`` file, each line flushed to disk once written.

    Args:
      path: the file (created if missing; existing lines are kept).

    """

    def __init__(self, path: str):
        self.path = path
        self._fh = open(path, "a", encoding="utf-8")  # noqa: SIM115 (closed by close())

    def write(self, records: Iterable[Mapping[str, Any]]) -> None:
        """Append records (one write call), then flush and sync them to disk."""
        self._fh.write("".join(json.dumps(rec, allow_nan=False) + "\n" for rec in records))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        """Close the file."""
        self._fh.close()

    def __enter__(self) -> JsonlAppender:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_jsonl(path: str, *, tolerant: bool = False) -> list[dict[str, Any]]:
    """Read a ``results.jsonl`` file.

    Args:
      path: the file.
      tolerant: skip lines that are not JSON objects (a line cut off by a killed process)
        instead of raising.

    Returns:
      The records, in file order.
    """
    out = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                if tolerant:
                    continue
                raise
            if isinstance(rec, dict):
                out.append(rec)
            elif not tolerant:
                raise ValueError(f"{path}: a line is not a JSON object")
    return out


def _median(xs: Sequence[float | None]) -> float | None:
    vals = [x for x in xs if x is not None]
    return float(np.median(vals)) if vals else None


def summarize(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Aggregate records per (planner label, scene), plus an ``all`` row per planner.

    Args:
      records: ``results.jsonl`` records.

    Returns:
      Rows with ``planner``, ``scene``, ``n``, ``success_rate``, ``median_time_s``,
      ``mean_time_s``, ``p95_time_s``, ``median_cost``, ``median_iterations``,
      ``median_min_distance``, ``median_path_length``, ``median_acceleration_sq``, in
      first-seen order.

    """
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for rec in records:
        groups.setdefault((rec.get("label", rec["planner"]), rec.get("scene", "")), []).append(rec)
    labels = list(dict.fromkeys(k[0] for k in groups))
    rows = []
    for label in labels:
        keys = [k for k in groups if k[0] == label]
        scenes = [(k[1], groups[k]) for k in keys]
        if len(scenes) > 1:
            scenes.append(("all", [r for k in keys for r in groups[k]]))
        for scene, recs in scenes:
            times = np.array([r["solve_time_s"] for r in recs if r["solve_time_s"] is not None],
                             dtype=np.float64)
            rows.append({
                "planner": label,
                "scene": scene,
                "n": len(recs),
                "success_rate": float(np.mean([r["success"] for r in recs])),
                "median_time_s": float(np.median(times)) if times.size else None,
                "mean_time_s": float(np.mean(times)) if times.size else None,
                "p95_time_s": float(np.percentile(times, 95)) if times.size else None,
                "median_cost": _median([r["cost"] for r in recs]),
                "median_iterations": _median([r["iterations"] for r in recs]),
                "median_min_distance": _median([r["min_distance"] for r in recs]),
                "median_path_length": _median([r.get("path_length") for r in recs]),
                "median_acceleration_sq": _median([r.get("acceleration_sq") for r in recs]),
            })
    return rows


def _by_label_and_scene(records: Sequence[Mapping[str, Any]]
                        ) -> list[tuple[str, str, list[Mapping[str, Any]]]]:
    """``(planner label, scene, records)`` groups, in first-seen order.

    A label with more than one scene gets an ``all`` group after its scenes.
    """
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for rec in records:
        key = (rec.get("label", rec["planner"]), rec.get("scene", ""))
        groups.setdefault(key, []).append(rec)
    out = []
    for label in dict.fromkeys(k[0] for k in groups):
        keys = [k for k in groups if k[0] == label]
        out += [(label, k[1], groups[k]) for k in keys]
        if len(keys) > 1:
            out.append((label, "all", [r for k in keys for r in groups[k]]))
    return out


def timing_summary(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Motion times per (planner label, scene), plus an ``all`` row per planner.

    Over the records of a timed run (those with ``timing_status``): ``timed`` counts them,
    ``timing_ok`` those timed with status ``ok``; the medians are over the successful ones
    with status ``ok`` (the trajectories ``trajectories.npz`` holds): the motion time
    ``duration_s``, the motion time of the first valid trajectory before polishing
    (``first_valid_duration_s``), the blocks polished, and the peak jerk ratio (largest
    of ``peak_jerk_ratio`` over the joints; 0 where the jerk is unbounded).

    Args:
      records: ``results.jsonl`` records.

    Returns:
      Rows with ``planner``, ``scene``, ``n``, ``timed``, ``timing_ok``, ``executable``,
      ``median_motion_time_s``, ``median_first_valid_motion_time_s``,
      ``median_polished_blocks``, ``median_peak_jerk_ratio``; empty when no record is timed.
    """
    if not any("timing_status" in r for r in records):
        return []
    rows = []
    for label, scene, recs in _by_label_and_scene(records):
        timed = [r for r in recs if "timing_status" in r]
        good = [r for r in timed if r["success"] and r["timing_status"] == "ok"]
        jerk = [max(r["peak_jerk_ratio"]) for r in good
                if r.get("peak_jerk_ratio") and None not in r["peak_jerk_ratio"]]
        rows.append({
            "planner": label, "scene": scene, "n": len(recs), "timed": len(timed),
            "timing_ok": sum(r["timing_status"] == "ok" for r in timed),
            "executable": len(good),
            "median_motion_time_s": _median([r.get("duration_s") for r in good]),
            "median_first_valid_motion_time_s": _median(
                [r.get("first_valid_duration_s") for r in good]),
            "median_polished_blocks": _median([r.get("polished_blocks") for r in good]),
            "median_peak_jerk_ratio": _median(jerk),
        })
    return rows


def pose_summary(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Pose-goal errors per (planner label, scene), plus an ``all`` row per planner.

    Over the records with a ``position_error`` (pose goals): ``solved`` counts the
    successes; the medians and maxima are over the successes.

    Args:
      records: ``results.jsonl`` records.

    Returns:
      Rows with ``planner``, ``scene``, ``n``, ``solved``, ``median_position_error``,
      ``max_position_error``, ``median_orientation_error``, ``max_orientation_error``;
      empty when no record has a pose goal.
    """
    if not any(r.get("position_error") is not None for r in records):
        return []
    rows = []
    for label, scene, recs in _by_label_and_scene(records):
        good = [r for r in recs if r["success"] and r.get("position_error") is not None]
        pe = [r["position_error"] for r in good]
        oe = [r["orientation_error"] for r in good]
        rows.append({
            "planner": label, "scene": scene, "n": len(recs), "solved": len(good),
            "median_position_error": _median(pe), "max_position_error": max(pe, default=None),
            "median_orientation_error": _median(oe),
            "max_orientation_error": max(oe, default=None),
        })
    return rows


POSE_COLUMNS = (
    ("planner", "planner", "{}"),
    ("scene", "scene", "{}"),
    ("n", "n", "{}"),
    ("solved", "solved", "{}"),
    ("median_position_error", "median position error (m)", "{:.3g}"),
    ("max_position_error", "max position error (m)", "{:.3g}"),
    ("median_orientation_error", "median orientation error (rad)", "{:.3g}"),
    ("max_orientation_error", "max orientation error (rad)", "{:.3g}"),
)
"""Columns of the pose-goal table of ``summary.md`` (``pose_summary`` rows)."""

TIMING_COLUMNS = (
    ("planner", "planner", "{}"),
    ("scene", "scene", "{}"),
    ("n", "n", "{}"),
    ("timed", "timed", "{}"),
    ("timing_ok", "timing ok", "{}"),
    ("executable", "success and timing ok", "{}"),
    ("median_motion_time_s", "median motion time (s)", "{:.3f}"),
    ("median_first_valid_motion_time_s", "median motion time at first valid (s)", "{:.3f}"),
    ("median_polished_blocks", "median blocks polished", "{:.0f}"),
    ("median_peak_jerk_ratio", "median peak jerk / limit", "{:.3f}"),
)
"""Columns of the motion-time table of ``summary.md`` (``timing_summary`` rows)."""


_SUMMARY_COLUMNS = (
    ("planner", "planner", "{}"),
    ("scene", "scene", "{}"),
    ("n", "n", "{}"),
    ("success_rate", "success", "{:.0%}"),
    ("median_time_s", "median time (ms)", "ms"),
    ("mean_time_s", "mean time (ms)", "ms"),
    ("p95_time_s", "p95 time (ms)", "ms"),
    ("median_cost", "median cost", "{:.4g}"),
    ("median_iterations", "median iters", "{:g}"),
    ("median_min_distance", "median min dist", "{:.4g}"),
    ("median_path_length", "median length", "{:.4g}"),
    ("median_acceleration_sq", "median ∫‖q''‖²", "{:.4g}"),
)


def _cell(value: Any, fmt: str) -> str:
    if value is None:
        return "-"
    if fmt == "ms":
        return f"{1e3 * value:.3g}"
    return fmt.format(value)


def format_table(rows: Sequence[Mapping[str, Any]],
                 columns: Sequence[tuple[str, str, str]] | None = None,
                 markdown: bool = False) -> str:
    """Render rows as an aligned plain-text (or Markdown) table.

    Args:
      rows: dicts.
      columns: ``(key, header, format)`` triples; format is a ``str.format`` pattern or
        ``"ms"`` (seconds shown as milliseconds). Default: the summary columns.
      markdown: a Markdown pipe table instead of aligned text.

    Returns:
      The table text (no trailing newline).

    """
    columns = _SUMMARY_COLUMNS if columns is None else columns
    header = [h for _, h, _ in columns]
    body = [[_cell(r.get(k), f) for k, _, f in columns] for r in rows]
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(row) + " |" for row in body]
        return "\n".join(lines)
    widths = [max(len(c) for c in col) for col in zip(header, *body, strict=True)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*row) for row in body]
    return "\n".join(lines)


def status_breakdown(records: Sequence[Mapping[str, Any]],
                     status_names: Sequence[str] = ()) -> tuple[list[dict[str, Any]], list[str]]:
    """Count the statuses per (planner label, scene), plus an ``all`` row per planner.

    Args:
      records: ``results.jsonl`` records.
      status_names: statuses in the order of their columns (``success`` first); statuses
        not in it follow in first-seen order. Only statuses that occur get a column.

    Returns:
      ``(rows, statuses)``: rows with ``planner``, ``scene``, ``n`` and one count per
      status, and the status columns in order.
    """
    seen = list(dict.fromkeys(r["status"] for r in records))
    order = [s for s in status_names if s in seen] + [s for s in seen if s not in status_names]
    rows = []
    for label, scene, recs in _by_label_and_scene(records):
        row: dict[str, Any] = {"planner": label, "scene": scene, "n": len(recs)}
        for st in order:
            row[st] = sum(r["status"] == st for r in recs)
        rows.append(row)
    return rows, order


MAX_FAILED_LISTED = 200
"""At most this many failed (problem, planner) results are listed in ``summary.md``."""


def failed_lines(records: Sequence[Mapping[str, Any]],
                 limit: int = MAX_FAILED_LISTED) -> list[str]:
    """Markdown list items of the failed records: planner, problem, status and any error."""
    failed = [r for r in records if not r["success"]]
    lines = []
    for r in failed[:limit]:
        text = f"- `{r.get('label', r['planner'])}` `{r['problem']}`: {r['status']}"
        if r.get("error"):
            text += f" ({r['error']})"
        lines.append(text)
    if len(failed) > limit:
        lines.append(f"- ... and {len(failed) - limit} more (see `results.jsonl`)")
    return lines


def summary_markdown(rows: Sequence[Mapping[str, Any]], *, title: str,
                     notes: Sequence[str] = (),
                     records: Sequence[Mapping[str, Any]] | None = None,
                     status_names: Sequence[str] = (),
                     banner: str | None = None) -> str:
    """Render the ``summary.md`` text.

    Args:
      rows: ``summarize`` rows.
      title: the title.
      notes: list items after the table.
      records: the records; when given, a status breakdown per planner and scene and the
        list of failed problems with their status follow.
      status_names: status column order of the breakdown (``status_breakdown``).
      banner: a paragraph under the title (e.g. that the run was interrupted).

    Returns:
      The Markdown text; with timed records (``timing_summary``) a section
      ``## Motion time`` follows the notes, with pose goals (``pose_summary``) a section
      ``## Pose goals``.
    """
    parts = [f"# {title}", ""]
    if banner:
        parts += [banner, ""]
    parts += [format_table(rows, markdown=True), ""]
    parts += [f"- {n}" for n in notes]
    timing_rows = timing_summary(records) if records is not None else []
    if timing_rows:
        parts += ["", "## Motion time", "", format_table(timing_rows, TIMING_COLUMNS,
                                                         markdown=True), "",
                  "- Medians over the results that passed the fine check and were timed "
                  "`ok` (the trajectories of `trajectories.npz`); peak jerk / limit is the "
                  "largest joint's (0: jerk unbounded)."]
    pose_rows = pose_summary(records) if records is not None else []
    if pose_rows:
        parts += ["", "## Pose goals", "", format_table(pose_rows, POSE_COLUMNS,
                                                        markdown=True), "",
                  "- Errors of the returned trajectory's last waypoint by forward kinematics "
                  "(the largest over the goal's links), over the successes."]
    if records is not None:
        counts, statuses = status_breakdown(records, status_names)
        cols = [("planner", "planner", "{}"), ("scene", "scene", "{}"), ("n", "n", "{}")]
        cols += [(st, st, "{}") for st in statuses]
        parts += ["", "## Statuses", "", format_table(counts, cols, markdown=True), ""]
        failed = failed_lines(records)
        parts += ["## Failed problems", ""]
        parts += failed if failed else ["None."]
    return "\n".join(parts) + "\n"


# ----------------------------------------------------------------------------------------------
# Sweeps.


def _quantile(xs: Sequence[float], q: float) -> float | None:
    return float(np.quantile(np.asarray(xs, dtype=np.float64), q)) if len(xs) else None


def sweep_stats(success: Any, cost: Any, iterations: Any, time_s: Any = None,
                path_length: Any = None, duration_s: Any = None) -> dict[str, float | None]:
    """Statistics of one hyperparameter combination over its problems.

    Times, path lengths and motion times are taken over the problems it solved (a valid
    trajectory); cost and iterations over every problem.

    Args:
      success: (N,) bool per problem (validated: the fine check passed).
      cost: (N,) final cost per problem.
      iterations: (N,) iterations per problem.
      time_s: (N,) wall time per problem (None: no time columns).
      path_length: (N,) joint-space path length per problem (None entries allowed).
      duration_s: (N,) motion time of the timed trajectory (None entries: not timed).

    Returns:
      ``n``, ``success_rate``, ``median_time_s``, ``p95_time_s``, ``median_path_length``,
      ``median_duration_s``, ``median_cost`` (over finite costs), ``median_iterations``;
      None where no value exists.
    """
    ok = np.asarray(success, dtype=bool).reshape(-1)
    cost = np.asarray(cost, dtype=np.float64)
    finite = cost[np.isfinite(cost)]

    def solved(xs: Any) -> list[float]:
        if xs is None:
            return []
        return [float(x) for x, s in zip(xs, ok, strict=True)
                if s and x is not None and math.isfinite(float(x))]

    times = solved(time_s)
    return {
        "n": int(ok.size),
        "success_rate": float(np.mean(ok)) if ok.size else 0.0,
        "median_time_s": _quantile(times, 0.5),
        "p95_time_s": _quantile(times, 0.95),
        "median_path_length": _quantile(solved(path_length), 0.5),
        "median_duration_s": _quantile(solved(duration_s), 0.5),
        "median_cost": float(np.median(finite)) if finite.size else None,
        "median_iterations": float(np.median(np.asarray(iterations, dtype=np.float64))),
    }


def sweep_rank(stats: Sequence[Mapping[str, Any]]) -> tuple[list[int], list[bool]]:
    """Rank combinations (1 = best) and mark the Pareto front of success vs time.

    The order: higher ``success_rate`` first, then lower ``median_time_s`` (none: last),
    then lower ``median_path_length``. A combination is on the front when no other has a
    success rate at least as high and a median time at least as low, one of them strictly
    (combinations that solved nothing are never on it).

    Returns:
      ``(rank, pareto)``, one entry per combination, in the input order.
    """
    inf = float("inf")

    def t(s: Mapping[str, Any]) -> float:
        return inf if s.get("median_time_s") is None else float(s["median_time_s"])

    def key(i: int) -> tuple[float, float, float]:
        s = stats[i]
        length = s.get("median_path_length")
        return (-float(s["success_rate"]), t(s), inf if length is None else float(length))

    order = sorted(range(len(stats)), key=key)
    rank = [0] * len(stats)
    for r, i in enumerate(order):
        rank[i] = r + 1
    pareto = []
    for s in stats:
        if s["success_rate"] <= 0 or t(s) == inf:
            pareto.append(False)
            continue
        dominated = any(
            o["success_rate"] >= s["success_rate"] and t(o) <= t(s)
            and (o["success_rate"] > s["success_rate"] or t(o) < t(s)) for o in stats)
        pareto.append(not dominated)
    return rank, pareto


def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


def write_sweep_csv(path: str, keys: Sequence[str], combos: Sequence[Mapping[str, Any]],
                    stats: Sequence[Mapping[str, Any]]) -> None:
    """Write ``sweep.csv``: a column per swept key, then ``SWEEP_STAT_COLUMNS``.

    Args:
      path: the CSV file.
      keys: swept hyperparameter names.
      combos: one mapping per combination (values of ``keys``; missing ones are blank).
      stats: one dict per combination: ``sweep_stats`` plus ``rank`` and ``pareto``.

    """
    with open(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*keys, *SWEEP_STAT_COLUMNS])
        for combo, st in zip(combos, stats, strict=True):
            w.writerow([*(_csv_value(combo.get(k)) for k in keys),
                        *(_csv_value(st.get(c)) for c in SWEEP_STAT_COLUMNS)])


def sweep_rows(keys: Sequence[str], combos: Sequence[Mapping[str, Any]],
               stats: Sequence[Mapping[str, Any]], *, ranked: bool = False,
               timed: bool = False) -> tuple[list[dict[str, Any]], list[Any]]:
    """Rows and column spec for ``format_table`` of a sweep (best first when ``ranked``)."""
    rows = [{**c, **s, "front": "*" if s.get("pareto") else ""}
            for c, s in zip(combos, stats, strict=True)]
    if ranked:
        rows.sort(key=lambda r: r["rank"])
    cols: list[Any] = [("rank", "rank", "{:d}")] if ranked else []
    cols += [(k, k, "{:.4g}") for k in keys]
    cols += [("success_rate", "success", "{:.1%}"),
             ("median_time_s", "median time (s)", "{:.3g}"),
             ("p95_time_s", "p95 time (s)", "{:.3g}"),
             ("median_path_length", "median length (rad)", "{:.3g}")]
    if timed:
        cols.append(("median_duration_s", "median motion (s)", "{:.3g}"))
    cols += [("median_iterations", "median iters", "{:g}"), ("front", "Pareto", "{}")]
    return rows, cols


# ----------------------------------------------------------------------------------------------
# Metadata.


def package_versions() -> dict[str, str | None]:
    """Versions of Python and the packages a run depends on."""
    out: dict[str, str | None] = {"python": sys.version.split()[0]}
    for name in ("chomp_jax", "jax", "jaxlib", "numpy", "optax", "mujoco", "mujoco-mjx",
                 "pyyaml", "matplotlib"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit(path: str | None = None) -> dict[str, Any] | None:
    """Return the git commit of the project checkout (and whether it is dirty), if any.

    Args:
      path: a folder inside the checkout (default: this package's folder).

    Returns:
      ``{"commit": sha, "dirty": bool}`` or None outside a git checkout.

    """
    path = os.path.dirname(os.path.abspath(__file__)) if path is None else path
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=path, capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                cwd=path, capture_output=True, text=True, timeout=10,
                                check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": sha, "dirty": bool(status.strip())}


def machine_info() -> dict[str, Any]:
    """Host name, OS, CPU architecture and CPU count."""
    return {
        "hostname": platform.node(),
        "system": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "cpu_count": os.cpu_count(),
    }


def device_info() -> list[dict[str, Any]]:
    """List the JAX devices: id, platform and kind."""
    return [{"id": d.id, "platform": d.platform, "kind": getattr(d, "device_kind", None)}
            for d in jax.devices()]


def run_metadata(config: Mapping[str, Any], *, command: Sequence[str], compile_time_s: float,
                 wall_time_s: float, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Build the ``metadata.json`` object of a run or sweep.

    Args:
      config: the resolved config as a plain mapping (``config_to_dict``).
      command: the command line.
      compile_time_s: total time spent compiling.
      wall_time_s: wall time of the whole command.
      extra: more entries (per-planner timings, config file, ...).

    Returns:
      A JSON-able dict.

    """
    return {
        "command": list(command),
        "config": dict(config),
        "versions": package_versions(),
        "git": git_commit(),
        "machine": machine_info(),
        "jax_backend": jax.default_backend(),
        "jax_devices": device_info(),
        "x64": bool(jax.config.jax_enable_x64),
        "compile_time_s": compile_time_s,
        "wall_time_s": wall_time_s,
        # A warm persistent cache shortens compile_time_s; say whether one was in use.
        "compilation_cache_dir": jax.config.jax_compilation_cache_dir or None,
        **(extra or {}),
    }


def write_json(path: str, obj: Any) -> None:
    """Write an indented JSON file."""
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=2, allow_nan=False, default=str)
        fh.write("\n")
