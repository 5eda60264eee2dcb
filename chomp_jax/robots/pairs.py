"""Which self-collision link pairs a MuJoCo-loaded robot checks, and why the others are skipped.

The classification of ``chomp_jax.robots.mujoco_robot.load_robot``, as public functions of
the compiled ``mujoco.MjModel`` (fusestatic off) and the SRDF, so that a report can say for
every pair of links with spheres whether it is checked and, if not, why:

* ``SAME_GROUP``: both links in one rigid group (joined by fixed joints only);
* ``ADJACENT``: the links' rigid groups are joined by one (moving) joint;
* ``SRDF``: the SRDF lists the pair in ``disable_collisions``;

and a fourth, measured rather than declared (``constant_pairs``): ``CONSTANT``, a checked
pair whose distance is the same at every sampled configuration (e.g. two spheres on one
joint axis), which no motion can change. The loader does not skip ``CONSTANT`` pairs (the
fine check keeps every pair); the optimizer's cost may.
"""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "ADJACENT",
    "CONSTANT",
    "CONSTANT_TOLERANCE",
    "SAME_GROUP",
    "SRDF",
    "classify_link_pairs",
    "constant_pairs",
    "rigid_groups",
    "srdf_disabled",
]

SAME_GROUP = "same rigid group"
"""Skip reason: both links are joined by fixed joints only."""

ADJACENT = "adjacent"
"""Skip reason: the links' rigid groups are joined by one moving joint."""

SRDF = "srdf"
"""Skip reason: the SRDF's ``disable_collisions`` lists the pair."""

CONSTANT = "constant distance"
"""A pair whose sampled distance never changes (measured, see ``constant_pairs``)."""

CONSTANT_TOLERANCE = 1e-6
"""Largest spread (max − min, metres or model units) of a pair's sampled distances that
still counts as constant: far below any sphere size, far above round-off (~1e-12)."""


def rigid_groups(m: Any) -> tuple[np.ndarray, set[frozenset[int]]]:
    """Union bodies joined by fixed joints; return the group of each body and jointed groups.

    Args:
      m: a compiled ``mujoco.MjModel`` (static bodies not fused).

    Returns:
      ``(group, jointed)``: (nbody,) group id of each body (the id of one of its bodies;
      the world body is its own group and children of the world are not joined to it),
      and the set of ``frozenset({group_a, group_b})`` joined by a moving joint.
    """
    parent = list(range(m.nbody))

    def find(b: int) -> int:
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        return b

    for b in range(1, m.nbody):
        p = int(m.body_parentid[b])
        if p != 0 and m.body_jntnum[b] == 0:
            parent[find(b)] = find(p)
    group = np.array([find(b) for b in range(m.nbody)])
    jointed = set()
    for b in range(1, m.nbody):
        p = int(m.body_parentid[b])
        if p != 0 and m.body_jntnum[b] > 0:
            jointed.add(frozenset((int(group[b]), int(group[p]))))
    return group, jointed


def srdf_disabled(srdf_path: str | Path | None) -> dict[frozenset[str], str]:
    """The SRDF's ``disable_collisions`` pairs with their ``reason`` attribute.

    Args:
      srdf_path: the SRDF file, or None (no pairs).

    Returns:
      ``{frozenset({link1, link2}): reason}`` (``""`` where the entry gives none; the
      last entry of a repeated pair wins).
    """
    if srdf_path is None:
        return {}
    root = ET.parse(srdf_path).getroot()
    return {frozenset((e.get("link1"), e.get("link2"))): e.get("reason") or ""
            for e in root.iter("disable_collisions")}


def classify_link_pairs(
    m: Any, links: Sequence[str], disabled: dict[frozenset[str], str] | set[frozenset[str]],
) -> list[tuple[str, str, str | None]]:
    """Classify every pair of links as the loader does.

    Args:
      m: the compiled ``mujoco.MjModel``.
      links: link (body) names with spheres, in body order.
      disabled: the SRDF pairs (``srdf_disabled``; a set of pairs works too).

    Returns:
      One ``(link_a, link_b, reason)`` per pair of ``links`` in
      ``itertools.combinations`` order; ``reason`` is None for a checked pair, else the
      first of ``SAME_GROUP``, ``ADJACENT``, ``SRDF`` that applies.
    """
    group, jointed = rigid_groups(m)
    body_of = {m.body(b).name: b for b in range(1, m.nbody)}
    out = []
    for a, b in itertools.combinations(links, 2):
        ga, gb = int(group[body_of[a]]), int(group[body_of[b]])
        if ga == gb:
            reason = SAME_GROUP
        elif frozenset((ga, gb)) in jointed:
            reason = ADJACENT
        elif frozenset((a, b)) in disabled:
            reason = SRDF
        else:
            reason = None
        out.append((a, b, reason))
    return out


def constant_pairs(dmin: np.ndarray, dmax: np.ndarray,
                   tol: float = CONSTANT_TOLERANCE) -> np.ndarray:
    """Which pairs keep the same distance at every sampled configuration.

    Args:
      dmin: (P,) smallest sampled distance of each pair
        (``chomp_jax.robots.robot_model.self_pair_ranges``).
      dmax: (P,) largest sampled distance.
      tol: largest spread that counts as constant (``CONSTANT_TOLERANCE``).

    Returns:
      (P,) bool: ``dmax - dmin <= tol``.
    """
    return np.asarray(dmax, dtype=np.float64) - np.asarray(dmin, dtype=np.float64) <= tol
