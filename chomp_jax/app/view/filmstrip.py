"""Filmstrips: a few key frames of each problem's motions side by side, as one PNG.

Drawn without a display by MuJoCo's offscreen renderer (``mujoco.Renderer``) through EGL or
OSMesa. The OpenGL platform is chosen when ``mujoco`` is first imported (``MUJOCO_GL``), and
a run has imported it long before, so the drawing runs in a child process
(``render_child.py SPEC.json``, run as a script: it imports only NumPy, Pillow and
MuJoCo) with ``MUJOCO_GL`` set, trying ``egl``,
then ``osmesa``. A failing or crashing renderer never stops a run: ``write_filmstrips``
returns why the pictures are missing instead.

One row per planner, one column per key frame (evenly spaced in time, start and end
included); the obstacles are MuJoCo geoms, the robot's collision spheres are added to the
scene in the planner's colour (red: penetrating an obstacle or itself; orange: nearer than
``near`` to an obstacle; ``page.highlight_distance``), and
the tip paths are thin capsules.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from chomp_jax.app.view.motion import Motion
from chomp_jax.app.view.page import camera_angles, highlight_distance, scene_items

BACKENDS = ("egl", "osmesa")
"""``MUJOCO_GL`` values tried in order."""

PALETTE = (
    (0.16, 0.42, 0.78),
    (0.20, 0.63, 0.25),
    (0.58, 0.33, 0.75),
    (0.10, 0.65, 0.70),
    (0.55, 0.45, 0.25),
    (0.85, 0.45, 0.70),
)
"""Planner colours (the viewer's)."""

NEAR_RGB = (1.0, 0.62, 0.05)
HIT_RGB = (0.9, 0.05, 0.05)
_FOVY = 45.0  # MuJoCo's default free-camera field of view (degrees)
_CHILD = os.path.join(os.path.dirname(os.path.abspath(__file__)), "render_child.py")


def problem_spec(
    motions: Sequence[Motion],
    world: Any,
    labels: Sequence[str],
    radii: Any,
    near: float,
    frames: int = 5,
) -> dict[str, Any]:
    """What the child process draws for one problem (JSON-able).

    Args:
      motions: the problem's motions (one per planner).
      world: its unbatched ``World``.
      labels: all planner labels of the run (for the colours).
      radii: (S,) sphere radii.
      near: distance below which a sphere is drawn orange.
      frames: key frames per row.

    Returns:
      A dict: scene items, camera, and per motion the key frames' sphere centres, per-sphere
      colours, frame times and the tip paths.
    """
    rows = []
    allc = np.concatenate([np.asarray(m.centers, np.float64).reshape(-1, 3) for m in motions])
    lo, hi = allc.min(0), allc.max(0)
    radius = max(0.3, 0.5 * float(np.linalg.norm(hi - lo)))
    for m in motions:
        f = len(m.time)
        idx = np.unique(np.linspace(0, f - 1, frames).round().astype(int))
        base = (
            PALETTE[list(labels).index(m.label) % len(PALETTE)] if m.label in labels else PALETTE[0]
        )
        d = highlight_distance(m)
        colours = np.where(
            (d < 0)[..., None], HIT_RGB, np.where((d < near)[..., None], NEAR_RGB, base)
        )
        rows.append(
            {
                "label": m.label,
                "status": "ok" if m.success else m.status,
                "timed": m.timed,
                "time": [float(m.time[i]) for i in idx],
                "centers": np.asarray(m.centers)[idx].tolist(),
                "colours": colours[idx].tolist(),
                "tips": np.swapaxes(np.asarray(m.tips), 0, 1).tolist(),  # (K, F, 3)
                "rgb": list(base),
            }
        )
    az, el = camera_angles(motions)
    return {
        "problem": motions[0].problem,
        "scene": scene_items(world),
        "rows": rows,
        "radii": np.asarray(radii, np.float64).tolist(),
        "camera": {
            "lookat": ((lo + hi) / 2).tolist(),
            "distance": radius / math.sin(math.radians(_FOVY / 2)) * 1.05,
            "azimuth": math.degrees(az) + 180.0,
            "elevation": -math.degrees(el),
        },
    }


def write_filmstrips(
    specs: Sequence[Mapping[str, Any]],
    paths: Sequence[str],
    width: int = 320,
    height: int = 320,
    timeout: float = 600.0,
) -> str | None:
    """Render filmstrips in a child process, trying each OpenGL platform of ``BACKENDS``.

    Args:
      specs: ``problem_spec`` dicts.
      paths: one PNG path per spec.
      width: pixel width of one frame.
      height: pixel height of one frame.
      timeout: seconds allowed to each try.

    Returns:
      None when every PNG was written; else one line saying why they are missing.
    """
    if not specs:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        spec_file = os.path.join(tmp, "filmstrips.json")
        with open(spec_file, "w", encoding="utf-8") as fh:
            json.dump(
                {
                    "specs": list(specs),
                    "paths": [os.path.abspath(p) for p in paths],
                    "width": width,
                    "height": height,
                },
                fh,
            )
        reasons = []
        for backend in BACKENDS:
            env = dict(os.environ, MUJOCO_GL=backend)
            env.pop("PYOPENGL_PLATFORM", None)
            try:
                out = subprocess.run(
                    [sys.executable, _CHILD, spec_file],
                    env=env,
                    capture_output=True,
                    text=True,
                    timeout=timeout,
                )
            except subprocess.TimeoutExpired:
                reasons.append(f"{backend}: timed out after {timeout:.0f} s")
                continue
            if out.returncode == 0:
                return None
            last = (out.stderr.strip().splitlines() or [f"exit status {out.returncode}"])[-1]
            reasons.append(f"{backend}: {last}")
    return "no offscreen OpenGL renderer worked (" + "; ".join(reasons) + ")"
