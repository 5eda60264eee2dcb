"""PNG plots of runs and sweeps (matplotlib, Agg backend, no display needed).

* ``plot_convergence``: cost against iteration, one panel per planner (each planner's own
  objective: median over problems, with the 25-75 % band labelled).
* ``plot_trajectories_2d``: 2-D problems: the obstacles in the plane z = 0 and every planner's
  trajectory over them (the legend below each panel).
* ``plot_clearance``: arms: the smallest signed distance (world or self) at every waypoint.
* ``plot_heatmap``: a 2-D sweep grid: success rate and median cost per combination.
* ``plot_timing``: arms with timing: position, velocity and acceleration against time of a
  few timed trajectories, the velocity and acceleration limits dashed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg", force=False)

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

_MAX_PANELS = 6


def _save(fig: Figure, path: str) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _by_label(records: Sequence[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    out: dict[str, list[Mapping[str, Any]]] = {}
    for r in records:
        out.setdefault(r.get("label", r["planner"]), []).append(r)
    return out


def plot_convergence(records: Sequence[Mapping[str, Any]], path: str) -> str:
    """Cost vs iteration, one panel per planner (median and inter-quartile band over problems).

    Each planner's cost is its own objective (weights and terms differ between planners), so
    each has its own panel and y axis rather than one shared axis.

    Args:
      records: ``results.jsonl`` records with ``cost_history`` (num_iterations floats).
      path: the PNG file.

    Returns:
      ``path``.

    """
    groups = [(label, recs) for label, recs in _by_label(records).items()
              if any(r.get("cost_history") for r in recs)][:_MAX_PANELS]
    n = max(len(groups), 1)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False)
    for ax in axes.flat[len(groups):]:
        ax.set_visible(False)
    if not groups:
        axes[0, 0].set_visible(True)
        axes[0, 0].text(0.5, 0.5, "no cost history recorded", ha="center", va="center")
    for k, (ax, (label, recs)) in enumerate(zip(axes.flat, groups, strict=False)):
        hist = np.array([[np.nan if c is None else c for c in r["cost_history"]] for r in recs
                         if r.get("cost_history")], dtype=np.float64)
        it = np.arange(1, hist.shape[1] + 1)
        with np.errstate(all="ignore"):
            med = np.nanmedian(hist, axis=0)
            lo, hi = np.nanpercentile(hist, [25, 75], axis=0)
        color = f"C{k}"
        m = hist.shape[0]
        if m > 1:
            ax.fill_between(it, lo, hi, color=color, alpha=0.2, linewidth=0,
                            label="25–75 % of problems")
        ax.plot(it, med, color=color,
                label=f"median of {m} problems" if m > 1 else "the problem's cost")
        finite = hist[np.isfinite(hist)]
        if finite.size and np.all(finite > 0):
            ax.set_yscale("log")
        used = max((int(r.get("iterations", 0)) for r in recs), default=0)
        if used > 0:
            ax.set_xlim(0, used + 1)
        ax.set_xlabel("iteration")
        ax.set_ylabel("cost of the returned seed\n(this planner's objective)", fontsize=8)
        ax.set_title(label)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return _save(fig, path)


def _draw_world_2d(ax: Any, world: Any) -> None:
    """Draw the obstacles of a ``World`` cut by the plane z = 0 (spheres, boxes, cylinders)."""
    from matplotlib.patches import Circle, Polygon

    style = {"facecolor": "0.75", "edgecolor": "0.3", "zorder": 1}
    sph = world.spheres
    for c, r, m in zip(np.asarray(sph.center), np.asarray(sph.radius), np.asarray(sph.mask),
                       strict=True):
        if m and abs(c[2]) < r:
            ax.add_patch(Circle((c[0], c[1]), float(np.sqrt(r * r - c[2] ** 2)), **style))
    box = world.boxes
    for c, rot, h, m in zip(np.asarray(box.center), np.asarray(box.rot), np.asarray(box.half),
                            np.asarray(box.mask), strict=True):
        if m:
            corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * h[:2]
            xy = c[:2] + corners @ rot[:2, :2].T
            ax.add_patch(Polygon(xy, closed=True, **style))
    cyl = world.cylinders
    for c, rot, r, m in zip(np.asarray(cyl.center), np.asarray(cyl.rot), np.asarray(cyl.radius),
                            np.asarray(cyl.mask), strict=True):
        if m and abs(rot[2, 2]) > 0.999:
            ax.add_patch(Circle((c[0], c[1]), float(r), **style))


def plot_trajectories_2d(records: Sequence[Mapping[str, Any]], worlds: Mapping[str, Any],
                         path: str) -> str:
    """Trajectories of 2-D problems over their obstacles, one panel per problem.

    Args:
      records: ``results.jsonl`` records of 2-D problems (trajectory (T, 2)).
      worlds: ``World`` (unbatched) per problem id.
      path: the PNG file.

    Returns:
      ``path``.

    """
    problems = list(dict.fromkeys(r["problem"] for r in records))[:_MAX_PANELS]
    n = len(problems)
    fig, axes = plt.subplots(1, n, figsize=(4.8 * n, 5.0), squeeze=False)
    labels = list(_by_label(records))
    colors = {lab: f"C{i}" for i, lab in enumerate(labels)}
    for ax, name in zip(axes[0], problems, strict=True):
        _draw_world_2d(ax, worlds[name])
        for r in records:
            if r["problem"] != name:
                continue
            q = np.array(r["trajectory"], dtype=np.float64)
            lab = r.get("label", r["planner"])
            tag = "ok" if r["success"] else r["status"]
            ax.plot(q[:, 0], q[:, 1], "-o", ms=2.5, color=colors[lab], zorder=3,
                    label=f"{lab}: {tag}, min d {r['min_distance']:.3g}")
            ax.plot(q[[0, -1], 0], q[[0, -1], 1], "k*", ms=10, zorder=4)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_title(name)
        ax.grid(alpha=0.3)
        # Below the axes, where it cannot cover a path.
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), frameon=False)
    return _save(fig, path)


def plot_clearance(records: Sequence[Mapping[str, Any]], path: str) -> str:
    """Signed distances at every waypoint, per planner, for the first problems.

    Solid: smallest sphere-to-world distance; dashed: smallest self-collision pair distance.

    Args:
      records: records with ``waypoint_world_distance`` and ``waypoint_self_distance`` (T
        floats each, or None), or ``waypoint_clearance`` (their minimum).
      path: the PNG file.

    Returns:
      ``path``.

    """
    problems = list(dict.fromkeys(r["problem"] for r in records))[:_MAX_PANELS]
    n = len(problems)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.2 * rows), squeeze=False)
    labels = list(_by_label(records))
    colors = {lab: f"C{i}" for i, lab in enumerate(labels)}
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, problems, strict=False):
        for r in records:
            if r["problem"] != name:
                continue
            lab = r.get("label", r["planner"])
            tag = f"{lab}: {'ok' if r['success'] else r['status']}"
            world = r.get("waypoint_world_distance", r.get("waypoint_clearance"))
            for values, style, text in ((world, "-", tag),
                                        (r.get("waypoint_self_distance"), "--", None)):
                if values is None or all(v is None for v in values):
                    continue
                d = np.array([np.nan if v is None else v for v in values], dtype=np.float64)
                ax.plot(np.arange(d.size), d, style, color=colors[lab], label=text)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("waypoint")
        ax.set_ylabel("min distance (solid world, dashed self)", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, path)


def plot_heatmap(keys: Sequence[str], values: Sequence[Sequence[float]],
                 stats: Sequence[Mapping[str, Any]], path: str, title: str = "") -> str:
    """Heatmaps of a 2-D sweep grid: success rate and median cost.

    Args:
      keys: the two swept keys (rows, columns).
      values: the two value lists (lengths R and C).
      stats: R*C ``sweep_stats`` dicts in row-major order (first key slowest).
      path: the PNG file.
      title: figure title.

    Returns:
      ``path``.

    """
    r, c = len(values[0]), len(values[1])
    panels = [("success_rate", "success rate", "viridis"),
              ("median_cost", "median cost", "magma_r")]
    fig, axes = plt.subplots(1, 2, figsize=(5.2 * 2, 4.4))
    for ax, (col, name, cmap) in zip(axes, panels, strict=True):
        z = np.array([np.nan if s[col] is None else s[col] for s in stats],
                     dtype=np.float64).reshape(r, c)
        finite = z[np.isfinite(z)]
        if col == "success_rate":
            norm: Any = Normalize(0.0, 1.0)
        elif finite.size and finite.min() > 0 and finite.max() > 30 * finite.min():
            norm = LogNorm(finite.min(), finite.max())
        else:
            norm = None
        im = ax.imshow(z, origin="lower", cmap=cmap, aspect="auto", norm=norm)
        ax.set_xticks(range(c), [f"{v:.3g}" for v in values[1]], rotation=45)
        ax.set_yticks(range(r), [f"{v:.3g}" for v in values[0]])
        ax.set_xlabel(keys[1])
        ax.set_ylabel(keys[0])
        ax.set_title(name)
        fmt = "{:.0%}" if col == "success_rate" else "{:.3g}"
        if r * c <= 100:
            for i in range(r):
                for j in range(c):
                    if np.isfinite(z[i, j]):
                        r_, g_, b_, _ = im.cmap(im.norm(z[i, j]))
                        dark = 0.299 * r_ + 0.587 * g_ + 0.114 * b_ < 0.5
                        ax.text(j, i, fmt.format(z[i, j]), ha="center", va="center",
                                fontsize=7, color="w" if dark else "k")
        fig.colorbar(im, ax=ax)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_sweep_pareto(labels: Sequence[str], stats: Sequence[Mapping[str, Any]], path: str,
                      title: str = "") -> str:
    """Validated success rate against median time to a valid trajectory, Pareto front marked.

    One dot per combination; the front (``report.sweep_rank``) joined and labelled.
    Combinations that solved nothing have no time and are left out (counted in the
    legend).

    Args:
      labels: one short text per combination (its hyperparameter values).
      stats: one ``sweep_stats`` dict per combination, with ``pareto``.
      path: the PNG file.
      title: figure title.

    Returns:
      ``path``.
    """
    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    pts = [(float(s["median_time_s"]), float(s["success_rate"]), lab, bool(s.get("pareto")))
           for lab, s in zip(labels, stats, strict=True) if s.get("median_time_s") is not None]
    missing = len(stats) - len(pts)
    if pts:
        t = np.array([p[0] for p in pts])
        r = np.array([p[1] for p in pts])
        ax.scatter(t, 100 * r, s=18, c="0.6", label=f"{len(pts)} combinations"
                   + (f" ({missing} solved nothing, not shown)" if missing else ""))
        front = sorted((p for p in pts if p[3]), key=lambda p: p[0])
        if front:
            ft = [p[0] for p in front]
            fr = [100 * p[1] for p in front]
            ax.plot(ft, fr, "-o", color="tab:red", ms=6, label="Pareto front")
            for p in front[:12]:
                ax.annotate(p[2], (p[0], 100 * p[1]), textcoords="offset points",
                            xytext=(4, 4), fontsize=7, color="tab:red")
        if t.min() > 0 and t.max() > 10 * t.min():
            ax.set_xscale("log")
        ax.set_ylim(max(0.0, 100 * r.min() - 5), 101)
    else:
        ax.text(0.5, 0.5, "no combination solved a problem", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_xlabel("median time to a valid trajectory (s)")
    ax.set_ylabel("validated success rate (%)")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:  # nothing to label when no combination solved
        ax.legend(fontsize=8, loc="lower right")
    if title:
        ax.set_title(title, fontsize=9)
    return _save(fig, path)


def _world_extent_2d(world: Any) -> np.ndarray:
    """(2, 2) [[xmin, ymin], [xmax, ymax]] of the obstacles drawn by ``_draw_world_2d``."""
    pts = []
    sph = world.spheres
    for c, r, m in zip(np.asarray(sph.center), np.asarray(sph.radius), np.asarray(sph.mask),
                       strict=True):
        if m and abs(c[2]) < r:
            rr = float(np.sqrt(r * r - c[2] ** 2))
            pts += [c[:2] - rr, c[:2] + rr]
    box = world.boxes
    for c, rot, h, m in zip(np.asarray(box.center), np.asarray(box.rot), np.asarray(box.half),
                            np.asarray(box.mask), strict=True):
        if m:
            corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * h[:2]
            pts += list(c[:2] + corners @ rot[:2, :2].T)
    cyl = world.cylinders
    for c, rot, r, m in zip(np.asarray(cyl.center), np.asarray(cyl.rot), np.asarray(cyl.radius),
                            np.asarray(cyl.mask), strict=True):
        if m and abs(rot[2, 2]) > 0.999:
            pts += [c[:2] - r, c[:2] + r]
    if not pts:
        return np.array([[np.inf, np.inf], [-np.inf, -np.inf]])
    pts = np.asarray(pts, np.float64)
    return np.stack([pts.min(0), pts.max(0)])


def plot_arm_2d(records: Sequence[Mapping[str, Any]], worlds: Mapping[str, Any],
                centers: Mapping[tuple[str, str], Any], path: str, snapshots: int = 8) -> str:
    """Snapshots of a planar arm along its trajectory, one panel per (problem, planner).

    The snapshots' colour is the path parameter (colour bar: 0 at the start, 1 at the goal);
    the panels share limits fitted to the arm and the obstacles, and the figure's height
    follows their aspect ratio (no empty margins).

    Args:
      records: ``results.jsonl`` records.
      worlds: ``World`` (unbatched) per problem id.
      centers: (T, S, 3) sphere centres per (problem id, planner label); the spheres of one
        link are in order along it.
      path: the PNG file.
      snapshots: configurations drawn per trajectory (start and goal included).

    Returns:
      ``path``.
    """
    from matplotlib.cm import ScalarMappable

    panels = [r for r in records if (r["problem"], r.get("label", r["planner"])) in centers]
    panels = panels[:_MAX_PANELS]
    n = max(len(panels), 1)
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for r in panels:
        c = np.asarray(centers[(r["problem"], r.get("label", r["planner"]))])[..., :2]
        ext = _world_extent_2d(worlds[r["problem"]])
        lo = np.minimum(lo, np.minimum(c.reshape(-1, 2).min(0), ext[0]))
        hi = np.maximum(hi, np.maximum(c.reshape(-1, 2).max(0), ext[1]))
    if not np.all(np.isfinite(lo)):
        lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    pad = 0.05 * max(float(np.max(hi - lo)), 1e-6)
    lo, hi = lo - pad, hi + pad
    width = 4.2
    height = float(np.clip(width * (hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-9), 1.6, 6.0))
    fig, axes = plt.subplots(1, n, figsize=(width * n + 1.0, height + 0.7), squeeze=False,
                             layout="constrained")
    cmap = plt.get_cmap("viridis")
    for ax, r in zip(axes[0], panels, strict=False):
        lab = r.get("label", r["planner"])
        c = np.asarray(centers[(r["problem"], lab)])
        _draw_world_2d(ax, worlds[r["problem"]])
        idx = np.unique(np.linspace(0, c.shape[0] - 1, snapshots).round().astype(int))
        for t in idx:
            ax.plot(c[t, :, 0], c[t, :, 1], "-o", ms=2, lw=1.2,
                    color=cmap(t / max(c.shape[0] - 1, 1)), zorder=3)
        ax.plot(c[:, -1, 0], c[:, -1, 1], "k:", lw=1, zorder=2, label="tip path")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"{r['problem']} / {lab}: {'ok' if r['success'] else r['status']}",
                     fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if panels:
        fig.colorbar(ScalarMappable(Normalize(0.0, 1.0), cmap), ax=axes[0].tolist(),
                     label="path parameter (start 0, goal 1)", shrink=0.9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_timing(items: Sequence[tuple[str, Any]], joint_names: Sequence[str],
                velocity: Sequence[float], acceleration: Sequence[float], path: str) -> str:
    """Position, velocity and acceleration against time, one row per timed trajectory.

    Each joint has one colour; its velocity and acceleration limits (±) are dashed lines of
    that colour (none where a limit is unbounded).

    Args:
      items: ``(title, table)`` pairs; a table is (L, 1 + 4·dof): time, positions,
        velocities, accelerations, jerks (``trajectories.npz`` rows).
      joint_names: dof joint names (the legend).
      velocity: dof velocity limits.
      acceleration: dof acceleration limits.
      path: the PNG file.

    Returns:
      ``path``.
    """
    n = max(len(items), 1)
    dof = len(joint_names)
    fig, axes = plt.subplots(n, 3, figsize=(13.5, 2.9 * n), squeeze=False)
    panels = (("position", None), ("velocity", velocity), ("acceleration", acceleration))
    for row, (title, table) in zip(axes, items, strict=False):
        table = np.asarray(table, dtype=np.float64)
        t = table[:, 0]
        for c, (ax, (name, limits)) in enumerate(zip(row, panels, strict=True)):
            block = table[:, 1 + c * dof:1 + (c + 1) * dof]
            for j in range(dof):
                color = f"C{j % 10}"
                ax.plot(t, block[:, j], color=color, lw=1.1,
                        label=joint_names[j] if c == 0 else None)
                if limits is not None and np.isfinite(limits[j]):
                    for sign in (1.0, -1.0):
                        ax.axhline(sign * limits[j], color=color, ls="--", lw=0.7, alpha=0.7)
            ax.set_title(f"{title}: {name}", fontsize=9)
            ax.set_xlabel("time (s)")
            ax.grid(alpha=0.3)
    if items:
        axes[0, 0].legend(fontsize=6, ncol=2 if dof > 7 else 1)
    for ax in axes.flat[3 * len(items):]:
        ax.set_visible(False)
    if not items:
        axes[0, 0].set_visible(True)
        axes[0, 0].text(0.5, 0.5, "no trajectory was timed ok", ha="center", va="center")
    return _save(fig, path)
