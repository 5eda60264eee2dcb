"""Behaviour-equivalence check of two ``chomp-jax run`` outputs (e.g. before/after a refactor).

    python experiments/compare_runs.py A B [A2 B2 ...] [--tol 1e-6]

Each A/B is a ``results.jsonl`` file or a run folder holding one. Records are matched by
(problem, label); for every planner label a Markdown table shows, per pair of runs, how many
records agree on status, the largest trajectory and relative cost differences, and whether
iterations and the chosen seed agree. Exit status 0 when every record matches (same status,
trajectory within ``--tol``, no record present in one run only), 1 otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

Key = tuple[str, str]  # (problem, label)


def results_path(path: str | Path) -> Path:
    """The ``results.jsonl`` named by ``path``.

    Args:
        path: A results file, or a run folder that contains ``results.jsonl``.

    Returns:
        The path of the results file.
    """
    path = Path(path)
    return path / "results.jsonl" if path.is_dir() else path


def load_results(path: str | Path) -> dict[Key, dict[str, Any]]:
    """Read a run's records, keyed by (problem, label).

    Args:
        path: A results file or a run folder (see `results_path`).

    Returns:
        One record per (problem, label); ``label`` falls back to ``planner`` when absent.

    Raises:
        ValueError: If two records share a (problem, label).
    """
    records: dict[Key, dict[str, Any]] = {}
    file = results_path(path)
    for n, line in enumerate(file.read_text().splitlines(), 1):
        if not line.strip():
            continue
        rec = json.loads(line)
        key = (str(rec["problem"]), str(rec.get("label", rec.get("planner"))))
        if key in records:
            raise ValueError(f"{file}:{n}: duplicate record for {key}")
        records[key] = rec
    return records


def trajectory_difference(a: Any, b: Any) -> float:
    """Largest absolute element-wise difference of two trajectories.

    Args:
        a: A trajectory (nested lists of T x dof floats) or None.
        b: The other trajectory, same convention.

    Returns:
        0 when both are missing, ``inf`` when one is missing or the shapes differ, NaN-aware
        otherwise (a NaN on one side only counts as ``inf``).
    """
    if a is None or b is None:
        return 0.0 if a is None and b is None else math.inf
    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if xa.shape != xb.shape:
        return math.inf
    if xa.size == 0:
        return 0.0
    nan_a, nan_b = np.isnan(xa), np.isnan(xb)
    if np.any(nan_a != nan_b):
        return math.inf
    diff = np.abs(np.where(nan_a, 0.0, xa) - np.where(nan_b, 0.0, xb))
    return float(np.nan_to_num(diff, nan=math.inf).max())


def relative_difference(a: Any, b: Any) -> float:
    """``|a - b| / max(|a|, |b|)`` for two scalars (0 when equal, NaNs and None included).

    Args:
        a: A number or None.
        b: A number or None.

    Returns:
        The relative difference; ``inf`` when only one side is missing or NaN.
    """
    if a is None or b is None:
        return 0.0 if a is None and b is None else math.inf
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return 0.0 if math.isnan(a) and math.isnan(b) else math.inf
    if a == b:
        return 0.0
    return abs(a - b) / max(abs(a), abs(b))


@dataclasses.dataclass(frozen=True)
class RecordDiff:
    """How one (problem, label) record differs between two runs."""

    key: Key
    status_a: Any
    status_b: Any
    trajectory: float  # max |Δ trajectory|
    cost: float  # relative |Δ cost|
    same_iterations: bool
    same_seed_index: bool

    @property
    def same_status(self) -> bool:
        """Whether both runs report the same status."""
        return self.status_a == self.status_b

    def matches(self, tol: float) -> bool:
        """Same status and trajectories within ``tol``."""
        return self.same_status and self.trajectory <= tol


def compare_records(key: Key, a: Mapping[str, Any], b: Mapping[str, Any]) -> RecordDiff:
    """Compare one record of run A with its counterpart in run B.

    Args:
        key: The records' (problem, label).
        a: The record from run A.
        b: The record from run B.

    Returns:
        The differences, see `RecordDiff`.
    """
    return RecordDiff(
        key=key,
        status_a=a.get("status", a.get("success")),
        status_b=b.get("status", b.get("success")),
        trajectory=trajectory_difference(a.get("trajectory"), b.get("trajectory")),
        cost=relative_difference(a.get("cost"), b.get("cost")),
        same_iterations=a.get("iterations") == b.get("iterations"),
        same_seed_index=a.get("seed_index") == b.get("seed_index"),
    )


@dataclasses.dataclass
class Comparison:
    """All record differences of one pair of runs, plus the records present in one run only."""

    name: str
    diffs: list[RecordDiff]
    only_a: list[Key]
    only_b: list[Key]

    def ok(self, tol: float) -> bool:
        """Whether every record matches and none is missing on either side."""
        return not self.only_a and not self.only_b and all(d.matches(tol) for d in self.diffs)


def compare_runs(
    a: Mapping[Key, Mapping[str, Any]], b: Mapping[Key, Mapping[str, Any]], name: str = ""
) -> Comparison:
    """Match two runs' records by (problem, label) and compare each pair.

    Args:
        a: Run A's records (see `load_results`).
        b: Run B's records.
        name: A name for the pair, used in the report.

    Returns:
        The comparison of the pair.
    """
    common = sorted(set(a) & set(b))
    return Comparison(
        name=name,
        diffs=[compare_records(k, a[k], b[k]) for k in common],
        only_a=sorted(set(a) - set(b)),
        only_b=sorted(set(b) - set(a)),
    )


def _fmt(x: float | None) -> str:
    return "-" if x is None else ("inf" if math.isinf(x) else f"{x:.3g}")


def label_row(name: str, diffs: Sequence[RecordDiff], tol: float) -> list[str]:
    """One table row summarising the record differences of one label in one pair of runs.

    Args:
        name: The pair's name (first column).
        diffs: That label's record differences.
        tol: Trajectory tolerance.

    Returns:
        The row's cells.
    """
    n = len(diffs)
    changed = [f"{d.key[0]}: {d.status_a}→{d.status_b}" for d in diffs if not d.same_status]
    return [
        name,
        str(n),
        f"{n - len(changed)}/{n}",
        ", ".join(changed) or "-",
        _fmt(max((d.trajectory for d in diffs), default=None)),
        str(sum(d.trajectory > tol for d in diffs)),
        _fmt(max((d.cost for d in diffs), default=None)),
        f"{sum(d.same_iterations for d in diffs)}/{n}",
        f"{sum(d.same_seed_index for d in diffs)}/{n}",
    ]


def markdown_report(comparisons: Iterable[Comparison], tol: float) -> str:
    """The Markdown report: one table per planner label, one row per pair of runs.

    Args:
        comparisons: The compared pairs.
        tol: Trajectory tolerance.

    Returns:
        The report's text.
    """
    comparisons = list(comparisons)
    labels = sorted({d.key[1] for c in comparisons for d in c.diffs})
    head = [
        "runs",
        "records",
        "same status",
        "status differs",
        "max abs Δ traj",
        f"traj > {tol:g}",
        "max rel Δ cost",
        "same iterations",
        "same seed_index",
    ]
    out = []
    for label in labels:
        out += [f"### {label}", "", "| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
        for c in comparisons:
            diffs = [d for d in c.diffs if d.key[1] == label]
            if diffs:
                out.append("| " + " | ".join(label_row(c.name, diffs, tol)) + " |")
        out.append("")
    for c in comparisons:
        for side, keys in (("A", c.only_a), ("B", c.only_b)):
            if keys:
                listed = ", ".join(f"{p} [{lab}]" for p, lab in keys)
                out.append(f"- {c.name}: {len(keys)} record(s) only in {side}: {listed}")
    verdict = all(c.ok(tol) for c in comparisons)
    out.append(f"\n**{'equivalent' if verdict else 'DIFFERENT'}** (trajectory tol {tol:g})")
    return "\n".join(out)


def pair_name(a: str | Path, b: str | Path) -> str:
    """A short name for a pair of runs: the run folders' names (``before/box`` -> ``box``)."""
    na, nb = (results_path(p).resolve().parent.name for p in (a, b))
    return na if na == nb else f"{na} vs {nb}"


def main(argv: Sequence[str] | None = None) -> int:
    """Compare pairs of runs given on the command line; print the report.

    Args:
        argv: ``A B [A2 B2 ...] [--tol TOL]``; defaults to ``sys.argv[1:]``.

    Returns:
        0 when every pair is equivalent, 1 otherwise.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="results.jsonl files or run folders, in pairs")
    parser.add_argument("--tol", type=float, default=1e-6, help="max |Δ trajectory| allowed")
    args = parser.parse_args(argv)
    if len(args.runs) % 2:
        parser.error("runs come in pairs: A B [A2 B2 ...]")
    pairs = list(zip(args.runs[::2], args.runs[1::2], strict=True))
    comparisons = [
        compare_runs(load_results(a), load_results(b), pair_name(a, b)) for a, b in pairs
    ]
    print(markdown_report(comparisons, args.tol))
    return 0 if all(c.ok(args.tol) for c in comparisons) else 1


if __name__ == "__main__":
    sys.exit(main())
