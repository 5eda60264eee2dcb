"""See a run: a 3-D viewer page and filmstrip PNGs of every arm run (``chomp-jax view``).

``write_run_views`` is what ``chomp-jax run`` calls for an arm (every robot but the 2-D
point): it computes each solved trajectory's frames (``motion``), writes the viewer
(``page``: one self-contained ``view.html``, no network needed), renders the filmstrips
(``filmstrip``: ``filmstrip_<problem>.png`` by MuJoCo's offscreen renderer in a child
process), adds the robot's visual meshes to the viewer when its folder has them
(``meshes``; files that cannot be read are skipped and named) and appends a "Motion"
section to ``summary.md`` that shows them (or says why they are missing).
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from chomp_jax.app.view.filmstrip import problem_spec, write_filmstrips
from chomp_jax.app.view.meshes import RobotMeshes, describe, robot_meshes
from chomp_jax.app.view.motion import Motion, run_motions, tip_links
from chomp_jax.app.view.page import PAGE, read_manifest, write_view
from chomp_jax.robots.robot_model import robot_model_of

__all__ = [
    "FILMSTRIP_PREFIX",
    "MAX_FILMSTRIPS",
    "PAGE",
    "Motion",
    "RobotMeshes",
    "read_manifest",
    "robot_meshes",
    "run_motions",
    "tip_links",
    "write_run_views",
    "write_view",
]

FILMSTRIP_PREFIX = "filmstrip_"
"""Filmstrips are ``filmstrip_<problem>.png`` files of the run folder (the problem id with
characters other than letters, digits, ``.``, ``-`` and ``_`` as ``_``)."""

MAX_FILMSTRIPS = 24
"""Most filmstrips a run renders (problems with a failed planner first, then in run order):
rendering without a GPU is software OpenGL, so a run of hundreds of problems would spend
longer on pictures than on planning; the viewer shows every problem."""

FILMSTRIPS_ENV = "CHOMP_JAX_FILMSTRIPS"
"""Environment variable: ``0`` switches the filmstrips of runs off (``write_run_views``)."""

SHOWN_IN_SUMMARY = 6
"""Filmstrips embedded in ``summary.md``; the others are listed as links."""


def _slug(problem: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", problem).strip("_") or "problem"


def _near(planners: Sequence[Any]) -> float:
    """The highlighting threshold: the smallest obstacle clearance ε of the planners."""
    eps = [
        float(p.clearance)
        for p in planners
        if np.ndim(getattr(p, "clearance", None)) == 0 and getattr(p, "clearance", None) is not None
    ]
    return min(eps) if eps else 0.0


def write_run_views(
    out_dir: str,
    problems: Any,
    records: Sequence[Mapping[str, Any]],
    tables: Mapping[str, np.ndarray] | None,
    labels: Sequence[str],
    planners: Sequence[Any] = (),
    title: str = "",
    filmstrips: bool | None = None,
    summary: bool = True,
    motions: Sequence[Motion] | None = None,
) -> list[str]:
    """Write ``view.html``, the filmstrips and the "Motion" section of ``summary.md``.

    Args:
      out_dir: the run folder (``summary.md`` already written).
      problems: the run's ``runtime.ProblemSet``.
      records: the run's records (those with a trajectory are shown).
      tables: ``trajectories.npz`` tables (``"<label>/<problem>"``), or None when untimed.
      labels: planner labels in run order.
      planners: the planner objects (their smallest ``clearance`` is the initial "near"
        threshold of the highlighting; none: 0, only penetration is highlighted).
      title: the page title.
      filmstrips: render the filmstrips; None: unless the environment variable
        ``CHOMP_JAX_FILMSTRIPS`` is ``0`` (a test suite's switch: the viewer is still
        written, and ``summary.md`` says the filmstrips were switched off).
      summary: append the "Motion" section to ``summary.md``.
      motions: the records' ``run_motions``, if already computed.

    Returns:
      The written file names: ``view.html`` and the filmstrips.
    """
    switched_off = None
    if filmstrips is None:
        filmstrips = os.environ.get(FILMSTRIPS_ENV, "1") != "0"
        switched_off = f"switched off ({FILMSTRIPS_ENV}=0)"
    if motions is None:
        motions = run_motions(problems, records, tables or {})
    near = _near(planners)
    index = {name: i for i, name in enumerate(problems.names)}
    worlds = {m.problem: problems.world(index[m.problem]) for m in motions}
    meshes = robot_meshes(problems.robot)
    write_view(
        os.path.join(out_dir, PAGE),
        motions,
        worlds,
        np.asarray(problems.robot.radii),
        labels,
        near,
        title or f"chomp-jax run: {out_dir}",
        meshes=meshes,
        host=None if meshes is None else robot_model_of(problems.robot),
    )
    out = [PAGE]
    by_problem: dict[str, list[Motion]] = {}
    for m in motions:
        by_problem.setdefault(m.problem, []).append(m)
    failed = [p for p, g in by_problem.items() if not all(m.success for m in g)]
    chosen = (failed + [p for p in by_problem if p not in failed])[:MAX_FILMSTRIPS]
    chosen = [p for p in by_problem if p in set(chosen)]  # run order
    names: dict[str, str] = {}
    for p in chosen:
        name = f"{FILMSTRIP_PREFIX}{_slug(p)}.png"
        if name in names.values():
            name = f"{FILMSTRIP_PREFIX}{_slug(p)}-{index[p]}.png"
        names[p] = name
    reason = None
    if filmstrips:
        for old in os.listdir(out_dir):  # an earlier run's filmstrips (--overwrite)
            if old.startswith(FILMSTRIP_PREFIX) and old.endswith(".png"):
                os.remove(os.path.join(out_dir, old))
    if filmstrips and chosen:
        specs = [
            problem_spec(by_problem[p], worlds[p], labels, problems.robot.radii, near)
            for p in chosen
        ]
        reason = write_filmstrips(specs, [os.path.join(out_dir, names[p]) for p in chosen])
        if reason is None:
            out += [names[p] for p in chosen]
    if summary:
        if not filmstrips:
            reason = switched_off or "not rendered (filmstrips=False)"
        _append_summary(
            os.path.join(out_dir, "summary.md"),
            chosen if reason is None else [],
            names,
            len(by_problem),
            near,
            reason,
            [] if meshes is None else describe(meshes),
        )
    return out


def _append_summary(
    path: str,
    shown: Sequence[str],
    names: Mapping[str, str],
    total: int,
    near: float,
    reason: str | None,
    mesh_lines: Sequence[str] = (),
) -> None:
    lines = [
        "",
        "## Motion",
        "",
        f"- 3-D viewer: open `{PAGE}` in a browser (one file, works from disk, no "
        "network), or run `chomp-jax view <this folder>`: every problem, planners "
        "toggled, animated with a time slider.",
        "- Filmstrips: key frames evenly spaced in time (start and end included), one row "
        "per planner; collision spheres in the planner's colour, red where one penetrates "
        f"an obstacle or the robot, orange where it is nearer than {near:g} to an "
        "obstacle (the planners' smallest clearance).",
    ]
    lines += list(mesh_lines)
    if reason is not None:
        lines.append(f"- No filmstrips: {reason}.")
    elif len(shown) < total:
        lines.append(
            f"- Filmstrips of {len(shown)} of the {total} problems (those with a "
            f"failed planner first); the viewer shows all {total}."
        )
    lines.append("")
    for p in shown[:SHOWN_IN_SUMMARY]:
        lines += [f"![{p}]({names[p]})", ""]
    rest = shown[SHOWN_IN_SUMMARY:]
    if rest:
        lines += ["More: " + ", ".join(f"[{p}]({names[p]})" for p in rest), ""]
    with open(path, "a", encoding="utf-8") as fh:
        fh.write("\n".join(lines))
