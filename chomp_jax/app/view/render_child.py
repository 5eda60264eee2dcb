"""Child process of ``filmstrip.write_filmstrips``: draw filmstrip PNGs with MuJoCo.

Run as a script (``python render_child.py SPEC.json``) with ``MUJOCO_GL`` set to an offscreen
platform; it imports only NumPy, Pillow (a dependency of matplotlib) and MuJoCo (not
chomp_jax, nor JAX, so it starts quickly). The spec
file holds ``specs`` (``filmstrip.problem_spec`` dicts), ``paths``, ``width`` and ``height``.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

SHADOW_SIZE = 0  # no shadow map: software OpenGL draws much faster without one
_BG = "0.97 0.97 0.98"
_TYPES = {
    "spheres": "sphere",
    "boxes": "box",
    "cylinders": "cylinder",
    "capsules": "capsule",
    "planes": "plane",
}


def _scene_xml(scene: Sequence[Mapping[str, Any]], width: int, height: int) -> str:
    geoms = []
    for g in scene:
        size = list(g["size"]) if g["kind"] != "planes" else [0, 0, 0.05]
        rgba = "0.8 0.8 0.82 1" if g["kind"] == "planes" else "0.62 0.64 0.68 1"
        geoms.append(
            f'<geom type="{_TYPES[g["kind"]]}" size="{" ".join(map(str, size))}" '
            f'pos="{" ".join(map(str, g["pos"]))}" '
            f'quat="{" ".join(map(str, g["quat"]))}" rgba="{rgba}"/>'
        )
    return (
        f'<mujoco><asset><texture type="skybox" builtin="flat" rgb1="{_BG}" rgb2="{_BG}" '
        'width="8" height="8"/></asset>'
        f'<visual><global offwidth="{width}" offheight="{height}"/>'
        f'<quality shadowsize="{SHADOW_SIZE}"/><headlight ambient="0.35 0.35 0.35" '
        'diffuse="0.5 0.5 0.5"/></visual><worldbody>'
        '<light directional="true" pos="0 0 5" dir="-0.3 -0.2 -1" diffuse="0.5 0.5 0.5"/>'
        + "".join(geoms)
        + "</worldbody></mujoco>"
    )


def _add_geoms(
    mujoco: Any, scn: Any, row: Mapping[str, Any], k: int, radii: Sequence[float], width: float
) -> None:
    """Append the tip paths (capsules) and frame ``k``'s collision spheres to a scene."""
    eye = np.eye(3).ravel()
    for tip in row["tips"]:
        for a, b in zip(tip[:-1], tip[1:], strict=True):
            if scn.ngeom >= scn.maxgeom:
                return
            g = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(
                g,
                mujoco.mjtGeom.mjGEOM_CAPSULE,
                np.zeros(3),
                np.zeros(3),
                eye,
                np.array([*row["rgb"], 1.0], np.float32),
            )
            mujoco.mjv_connector(
                g, mujoco.mjtGeom.mjGEOM_CAPSULE, width, np.asarray(a), np.asarray(b)
            )
            scn.ngeom += 1
    for p, r, rgb in zip(row["centers"][k], radii, row["colours"][k], strict=True):
        if scn.ngeom >= scn.maxgeom:
            return
        mujoco.mjv_initGeom(
            scn.geoms[scn.ngeom],
            mujoco.mjtGeom.mjGEOM_SPHERE,
            np.array([max(r, 0.004), 0, 0]),
            np.asarray(p),
            eye,
            np.array([*rgb, 1.0], np.float32),
        )
        scn.ngeom += 1


_TOP, _LEFT, _GAP = 24, 20, 4  # mosaic margins (pixels): title above, row labels left


def _render(
    specs: Sequence[Mapping[str, Any]], paths: Sequence[str], width: int, height: int
) -> None:
    """Draw every spec to its PNG (runs in the child process, ``MUJOCO_GL`` set).

    The frames are rendered by MuJoCo and tiled into one image, labelled with Pillow
    (matplotlib's own image library; no figure layout work).
    """
    import mujoco
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=13)
    bold = ImageFont.load_default(size=15)
    bg = tuple(round(float(v) * 255) for v in _BG.split())
    for spec, path in zip(specs, paths, strict=True):
        model = mujoco.MjModel.from_xml_string(_scene_xml(spec["scene"], width, height))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        c = spec["camera"]
        cam.lookat[:] = c["lookat"]
        cam.distance, cam.azimuth, cam.elevation = c["distance"], c["azimuth"], c["elevation"]
        rows = spec["rows"]
        cols = max(len(r["time"]) for r in rows)
        mosaic = np.empty(
            (_TOP + len(rows) * (height + _GAP), _LEFT + cols * (width + _GAP), 3), np.uint8
        )
        mosaic[:] = bg
        texts = []
        with mujoco.Renderer(model, height, width) as renderer:
            for i, row in enumerate(rows):
                y = _TOP + i * (height + _GAP)
                for k, t in enumerate(row["time"]):
                    renderer.update_scene(data, camera=cam)
                    _add_geoms(mujoco, renderer.scene, row, k, spec["radii"], 0.003 * c["distance"])
                    x = _LEFT + k * (width + _GAP)
                    mosaic[y : y + height, x : x + width] = renderer.render()
                    text = f"t = {t:.2f} s" if row["timed"] else f"s = {t:.2f}"
                    texts.append((x + 4, y + 3, text))
        image = Image.fromarray(mosaic)
        draw = ImageDraw.Draw(image)
        draw.text((_LEFT, 4), spec["problem"], fill=(0, 0, 0), font=bold)
        for x, y, text in texts:
            draw.text((x, y), text, fill=(40, 40, 40), font=font)
        for i, row in enumerate(rows):  # the row label, written sideways in the left margin
            label = f"{row['label']}: {row['status']}"
            box = draw.textbbox((0, 0), label, font=font)
            strip = Image.new("RGB", (box[2] + 4, _LEFT), bg)
            ImageDraw.Draw(strip).text((2, 2), label, fill=(0, 0, 0), font=font)
            strip = strip.rotate(90, expand=True)
            y = _TOP + i * (height + _GAP) + max(0, (height - strip.height) // 2)
            image.paste(strip, (0, y))
        image.save(path)


def main(argv: Sequence[str]) -> int:
    """Entry point: ``python render_child.py SPEC.json``."""
    with open(argv[0], encoding="utf-8") as fh:
        job = json.load(fh)
    _render(job["specs"], job["paths"], job["width"], job["height"])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
