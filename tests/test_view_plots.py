"""The run's 2-D plots: one convergence panel per planner with the band labelled, the
trajectories legend off the paths, arm.png with a colour bar and no empty margins."""

import numpy as np
import pytest
from PIL import Image

from chomp_jax.app import plots
from chomp_jax.problems.builtin import spheres_world


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions would close, kept open for inspection."""
    kept = []
    close = plots.plt.close
    monkeypatch.setattr(plots.plt, "close", lambda fig=None: kept.append(fig))
    yield kept
    for fig in kept:
        close(fig)


def _record(label, problem, hist, q=None):
    return {
        "label": label,
        "planner": label,
        "problem": problem,
        "cost_history": hist,
        "iterations": len(hist),
        "success": True,
        "status": "success",
        "min_distance": 0.1,
        "trajectory": q,
    }


def test_convergence_one_panel_per_planner_band_labelled(figures, tmp_path):
    rng = np.random.default_rng(0)
    recs = [
        _record("chomp", f"p{i}", list(100 * np.exp(-np.arange(20) / 5) + rng.random(20)))
        for i in range(3)
    ]
    recs += [_record("stomp", f"p{i}", list(1e5 + 10 * rng.random(20))) for i in range(3)]
    plots.plot_convergence(recs, str(tmp_path / "c.png"))
    axes = [ax for ax in figures[0].axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == ["chomp", "stomp"]
    assert not axes[0].get_shared_y_axes().joined(axes[0], axes[1])
    for ax in axes:
        texts = [t.get_text() for t in ax.get_legend().get_texts()]
        assert texts == ["25–75 % of problems", "median of 3 problems"]
    lo0, hi0 = axes[0].get_ylim()
    assert hi0 < 1e3  # chomp's axis is not stretched to stomp's costs


def test_trajectories_legend_outside_the_paths(figures, tmp_path):
    s = np.linspace(0, 1, 16)[:, None]
    q = np.hstack([-1 + 2 * s, 0.6 * np.sin(np.pi * s)])
    recs = [
        _record("chomp", "disc", [1.0], q.tolist()),
        _record("stomp", "disc", [1.0], (q * [1, -1]).tolist()),
    ]
    plots.plot_trajectories_2d(
        recs, {"disc": spheres_world([[0, 0, 0]], [0.4])}, str(tmp_path / "t.png")
    )
    fig = figures[0]
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    legend = ax.get_legend().get_window_extent(renderer)
    assert not legend.overlaps(ax.get_window_extent(renderer))


def test_arm_colour_bar_and_tight_margins(figures, tmp_path):
    t = np.linspace(0, 1, 20)
    angles = np.stack([np.pi * t, 0.5 * np.pi * t], 1)  # (T, 2) joint angles, two links
    pts = []
    for a, b in angles:
        elbow = np.array([np.cos(a), np.sin(a), 0.0])
        hand = elbow + [np.cos(a + b), np.sin(a + b), 0.0]
        pts.append(
            [k / 4 * elbow for k in range(5)]
            + [elbow + k / 4 * (hand - elbow) for k in range(1, 5)]
        )
    centers = {("arm", "chomp"): np.asarray(pts)}
    path = tmp_path / "arm.png"
    plots.plot_arm_2d(
        [_record("chomp", "arm", [1.0])],
        {"arm": spheres_world([[1.5, 1.5, 0]], [0.3])},
        centers,
        str(path),
    )
    labels = [ax.get_ylabel() for ax in figures[0].axes]
    assert "path parameter (start 0, goal 1)" in labels
    img = np.asarray(Image.open(path).convert("L"))
    rows = np.flatnonzero((img < 250).any(axis=1))
    cols = np.flatnonzero((img < 250).any(axis=0))
    assert rows[0] < 0.05 * img.shape[0] and rows[-1] > 0.95 * img.shape[0]
    assert cols[0] < 0.05 * img.shape[1] and cols[-1] > 0.95 * img.shape[1]
