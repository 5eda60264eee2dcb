"""User data files read by the commands, checked so that a bad one is a one-line error.

``load_robot_files`` loads a robot folder (or URDF file) through
``chomp_jax.robots.mujoco_robot.load_robot`` after checking the files itself: a folder
without a URDF, a URDF that is not valid XML (e.g. truncated), a URDF whose collision
geometry is not made of spheres (meshes: not a spherized URDF) or that has no collision
spheres at all, and an SRDF that is not valid XML are each a ``chomp_jax.data.InputError``
naming the file, the link and what the loader expects. Errors the loader raises itself are
turned into the same one-line error.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from chomp_jax.data import InputError

URDF_PATTERNS = ("*_spherized.urdf", "*.urdf")
"""How a robot folder's URDF is found (the first pattern with exactly one match wins)."""

SPHERIZED_HINT = (
    "chomp_jax needs a spherized URDF: every <collision> of a link a "
    "<geometry><sphere radius=\"...\"/></geometry> (as MotionBenchMaker's *_spherized.urdf)")
"""What the loader expects of a URDF's collision geometry (part of its error messages)."""


def _find(folder: Path, patterns: tuple[str, ...], what: str) -> Path | None:
    for pattern in patterns:
        found = sorted(folder.glob(pattern))
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            raise InputError(f"several {what} files match {pattern!r}: "
                             f"{', '.join(p.name for p in found)}", file=folder)
    return None


def robot_files(path: str | Path) -> tuple[Path, Path | None]:
    """Return ``(urdf, srdf or None)`` of a robot folder, or of a URDF file (SRDF beside it).

    Raises:
      InputError: no such folder or file, no URDF in the folder, or several candidates.
    """
    path = Path(path)
    if path.is_file():
        folder, urdf = path.parent, path
    elif path.is_dir():
        folder, urdf = path, _find(path, URDF_PATTERNS, "URDF")
        if urdf is None:
            raise InputError("no robot URDF in the folder (expected one *_spherized.urdf or "
                             "one *.urdf, with an optional *.srdf)", file=path)
    else:
        raise InputError("no such robot folder or URDF file", file=path)
    return urdf, _find(folder, ("*.srdf",), "SRDF")


def _parse_xml(path: Path, what: str) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise InputError(f"not a valid {what} (XML error: {e}; truncated?)", file=path) from None
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror or e}", file=path) from None


def check_urdf(urdf: Path) -> int:
    """Check that a URDF is XML with only sphere collision geometry; return the sphere count.

    Raises:
      InputError: not XML, no ``<robot>`` root, a link whose collision geometry is a mesh,
        box, cylinder or anything but a sphere, or no collision sphere at all.
    """
    root = _parse_xml(urdf, "URDF")
    if root.tag != "robot":
        raise InputError(f"not a URDF: the root element is <{root.tag}>, expected <robot>",
                         file=urdf)
    spheres = 0
    for link in root.iter("link"):
        for col in link.findall("collision"):
            geometry = col.find("geometry")
            kinds = [g.tag for g in geometry] if geometry is not None else []
            for g in geometry if geometry is not None else []:
                if g.tag == "sphere":
                    spheres += 1
                    continue
                detail = f" {g.get('filename')!r}" if g.get("filename") else ""
                raise InputError(f"collision geometry is a {g.tag}{detail}; {SPHERIZED_HINT}",
                                 file=urdf, where=f"link {link.get('name')!r}")
            if not kinds:
                raise InputError(f"<collision> without geometry; {SPHERIZED_HINT}", file=urdf,
                                 where=f"link {link.get('name')!r}")
    if spheres == 0:
        raise InputError(f"no collision spheres in any link; {SPHERIZED_HINT}", file=urdf)
    return spheres


def load_robot_files(path: str | Path) -> tuple[Any, Any]:
    """Load a robot folder (or URDF file) with one-line errors for bad files.

    Args:
      path: robot folder (``*_spherized.urdf`` or one ``*.urdf``, optional ``*.srdf``) or a
        URDF file.

    Returns:
      ``(robot, robot_model)`` of ``chomp_jax.robots.mujoco_robot.load_robot``.

    Raises:
      InputError: (a ``ValueError``) naming the file and what is wrong (see the module doc).
    """
    urdf, srdf = robot_files(path)
    check_urdf(urdf)
    if srdf is not None:
        _parse_xml(srdf, "SRDF")
    # MuJoCo's import prints to stdout: import it only once the files look right.
    from chomp_jax.robots.mujoco_robot import load_robot

    try:
        loaded = load_robot(urdf.parent, urdf=urdf, srdf=srdf)
    except (ValueError, OSError, ET.ParseError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise InputError(f"cannot load the robot: {first}", file=urdf) from None
    robot = loaded[0] if isinstance(loaded, tuple) else loaded
    if int(robot.radii.shape[0]) == 0:
        raise InputError(f"the loaded robot has no collision spheres; {SPHERIZED_HINT}",
                         file=urdf)
    return loaded
