"""``chomp-jax robot FOLDER``: what was loaded for a robot, what looks wrong, and a picture.

``robot_report`` loads a robot folder (or URDF file) with ``app.inputs.load_robot_files``
(a missing URDF, a mesh-collision URDF or one without collision spheres is a one-line
``InputError``) and describes it as a JSON-able dict:

* joints in configuration order with their URDF type (``revolute``, ``continuous``,
  ``prismatic``), limits (``None`` where unlimited) and ``qpos0``;
* links (every body of the model), their spheres (count, radius range) and rigid group;
* self pairs: the link pairs the loader checks (with their sphere pairs and the smallest
  and largest surface distance over ``num_samples`` sampled configurations,
  ``robots.robot_model.self_pair_ranges``) and the pairs it skips with the reason
  (``robots.pairs``: same rigid group, adjacent, SRDF ``disable_collisions``); pairs whose
  sampled distance never changes (``robots.pairs.constant_pairs``: still checked);
* warnings: links without spheres that carry visual geometry or a moving child joint;
  sphere pairs inside the clearance (or in contact) at every sampled configuration and
  their cost caps (``self_pair_caps``); the ``qpos0`` configuration outside the limits or
  in self-collision; SRDF entries naming links the URDF lacks; limits that are a rounded
  whole number of degrees, tighter than it by more than ``ENDPOINT_LIMIT_TOLERANCE``; with
  scene folders, requests whose start or goal lie outside the limits by more than
  ``ENDPOINT_LIMIT_TOLERANCE``, lack a robot joint or cannot be read (joints a request
  names that the robot lacks, e.g. fingers, are listed as ignored).

``format_report`` renders it as text; ``plot_spheres`` draws the sphere model at ``qpos0``
and three sampled configurations into a PNG (matplotlib, Agg backend).
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import xml.etree.ElementTree as ET
from collections import Counter, defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from chomp_jax.app.inputs import load_robot_files
from chomp_jax.app.output import OutputError
from chomp_jax.data import InputError
from chomp_jax.planners import Chomp
from chomp_jax.problems.mbm import load_request
from chomp_jax.robots import pairs as pair_rules
from chomp_jax.robots.base import ENDPOINT_LIMIT_TOLERANCE
from chomp_jax.robots.robot_model import (
    SELF_SAMPLES,
    RobotModel,
    sample_configurations,
    self_pair_caps,
    self_pair_ranges,
)

__all__ = ["DEFAULT_CLEARANCE", "PICTURE_CONFIGS", "format_report", "picture_configs",
           "plot_spheres", "robot_command", "robot_report", "sphere_positions"]

DEFAULT_CLEARANCE = float(Chomp().clearance)
"""Clearance of the "always within the clearance" warning: CHOMP's default ε."""

PICTURE_CONFIGS = 3
"""Sampled configurations drawn besides ``qpos0``."""

ROUNDING_WINDOW = 1e-3
"""A limit within this many radians of a whole number of degrees (but not on it) counts as
a rounding of that angle."""


def _num(x: float) -> float | None:
    """A JSON number, or None for ±inf / NaN."""
    x = float(x)
    return x if math.isfinite(x) else None


def sphere_positions(model: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sphere centres and body positions at one configuration (MuJoCo C kinematics).

    Args:
      model: the robot.
      q: (dof,) configuration.

    Returns:
      ``(centers, body_pos)``: (S, 3) sphere centres and (nbody, 3) body origins.
    """
    import mujoco

    data = mujoco.MjData(model.mj_model)
    data.qpos[:] = model.qpos(np.asarray(q, dtype=np.float64))
    mujoco.mj_kinematics(model.mj_model, data)
    return data.geom_xpos[list(model.sphere_geom_ids)].copy(), data.xpos.copy()


def _self_distances(model: RobotModel, q: np.ndarray) -> np.ndarray:
    x, _ = sphere_positions(model, q)
    i, j = model.self_pairs[:, 0], model.self_pairs[:, 1]
    r = model.sphere_radius
    return np.linalg.norm(x[i] - x[j], axis=1) - r[i] - r[j]


def _urdf_facts(urdf: Path) -> tuple[dict[str, str], dict[str, list[str]], dict[str, list]]:
    """URDF joint types, visual geometry kinds per link, and child joints per link."""
    root = ET.parse(urdf).getroot()
    joint_type = {j.get("name"): j.get("type") for j in root.findall("joint")}
    visuals = {}
    for link in root.findall("link"):
        kinds = []
        for v in link.findall("visual"):
            for g in v.find("geometry") if v.find("geometry") is not None else []:
                kinds.append(f"{g.tag} {g.get('filename')}" if g.get("filename") else g.tag)
        visuals[link.get("name")] = kinds
    children = defaultdict(list)
    for j in root.findall("joint"):
        parent = j.find("parent")
        if parent is not None:
            children[parent.get("link")].append((j.get("name"), j.get("type")))
    return joint_type, visuals, dict(children)


def _warn(warnings: list, kind: str, message: str, **details: Any) -> None:
    warnings.append({"kind": kind, "message": message, **details})


def _joints(model: RobotModel, joint_type: dict[str, str], warnings: list) -> list[dict]:
    import mujoco

    m = model.mj_model
    q0 = m.qpos0[list(model.qpos_adr)]
    out = []
    for k, name in enumerate(model.joint_names):
        jid = m.joint(name).id
        slide = int(m.jnt_type[jid]) == int(mujoco.mjtJoint.mjJNT_SLIDE)
        kind = joint_type.get(name) or ("prismatic" if slide else "revolute")
        lo, hi = float(model.lower[k]), float(model.upper[k])
        out.append({"name": name, "type": kind, "lower": _num(lo), "upper": _num(hi),
                    "limited": bool(np.isfinite(lo) and np.isfinite(hi)),
                    "qpos0": float(q0[k])})
        if slide:
            continue
        for side, v in (("lower", lo), ("upper", hi)):
            if not math.isfinite(v) or v == 0.0:
                continue
            deg = round(math.degrees(v))
            exact = math.radians(deg)
            gap = v - exact
            if deg == 0 or gap == 0.0 or abs(gap) > ROUNDING_WINDOW:
                continue
            inward = gap > 0 if side == "lower" else gap < 0
            if inward and abs(gap) > ENDPOINT_LIMIT_TOLERANCE:
                _warn(warnings, "rounded_limit",
                      f"joint {name!r} {side} limit {v:.6g} may be {deg}° rounded inward "
                      f"(by {abs(gap):.2g} rad, more than ENDPOINT_LIMIT_TOLERANCE "
                      f"{ENDPOINT_LIMIT_TOLERANCE:g}): a request at exactly {deg}° would be "
                      f"refused", joint=name, side=side, limit=v, degrees=deg, gap=gap)
    return out


def _links(model: RobotModel, visuals: dict, children: dict, warnings: list) -> list[dict]:
    m = model.mj_model
    group, _ = pair_rules.rigid_groups(m)
    count = Counter(model.sphere_link)
    radii = defaultdict(list)
    for link, r in zip(model.sphere_link, model.sphere_radius, strict=True):
        radii[link].append(float(r))
    out = []
    for b in range(1, m.nbody):
        name = m.body(b).name
        rs = radii.get(name, [])
        out.append({"name": name, "spheres": count.get(name, 0),
                    "radius_min": min(rs) if rs else None,
                    "radius_max": max(rs) if rs else None, "group": int(group[b])})
        if rs:
            continue
        moving = [j for j, t in children.get(name, []) if t != "fixed"]
        vis = visuals.get(name, [])
        if moving or vis:
            why = []
            if vis:
                why.append(f"carries visual geometry ({', '.join(vis)})")
            if moving:
                why.append(f"is the parent of moving joint(s) {', '.join(moving)}")
            _warn(warnings, "link_without_spheres",
                  f"link {name!r} has no collision spheres but {' and '.join(why)}: check "
                  f"that the sphere cover is complete", link=name, visuals=vis,
                  moving_children=moving)
    return out


def _link_pair_rows(model: RobotModel, dmin: np.ndarray, dmax: np.ndarray,
                    clearance: float) -> dict[tuple[str, str], dict]:
    """Per checked link pair: sphere pairs, distance range, constant / close / contact."""
    link = model.sphere_link
    caps = self_pair_caps(dmax)
    const = pair_rules.constant_pairs(dmin, dmax)
    index = defaultdict(list)
    for k, (i, j) in enumerate(model.self_pairs):
        index[(link[i], link[j])].append(k)
    rows = {}
    for a, b in model.self_link_pairs:
        ks = np.array(index.get((a, b), index.get((b, a), [])), dtype=int)
        if ks.size == 0:
            rows[(a, b)] = {"links": [a, b], "sphere_pairs": 0}
            continue
        rows[(a, b)] = {
            "links": [a, b], "sphere_pairs": int(ks.size),
            "min_distance": float(dmin[ks].min()), "max_distance": float(dmax[ks].max()),
            "constant": int(const[ks].sum()),
            "within_clearance": int((dmax[ks] < clearance).sum()),
            "in_contact": int((dmax[ks] < 0).sum()),
            "min_cap": float(caps[ks].min()),
            "closest_max_distance": float(dmax[ks].min()),
        }
    return rows


def _self_pairs(model: RobotModel, clearance: float, num_samples: int, seed: int,
                warnings: list) -> dict:
    m = model.mj_model
    links = list(dict.fromkeys(model.sphere_link))
    disabled = pair_rules.srdf_disabled(model.srdf_path)
    classified = pair_rules.classify_link_pairs(m, links, disabled)
    checked = {frozenset((a, b)) for a, b in model.self_link_pairs}
    mine = {frozenset((a, b)) for a, b, r in classified if r is None}
    if mine != checked:
        _warn(warnings, "pair_classification",
              f"robots.pairs classifies {len(mine ^ checked)} link pair(s) differently from "
              f"the loader; the loader's checked pairs are reported")
    skipped = [{"links": [a, b], "reason": r,
                **({"srdf_reason": disabled[frozenset((a, b))]} if r == pair_rules.SRDF
                   else {})}
               for a, b, r in classified if r is not None and frozenset((a, b)) not in checked]

    dmin, dmax = self_pair_ranges(model, num_samples, seed)
    rows = _link_pair_rows(model, dmin, dmax, clearance)
    const = pair_rules.constant_pairs(dmin, dmax)
    for (a, b), row in rows.items():
        n = row["sphere_pairs"]
        if not n:
            continue
        if row["in_contact"]:
            _warn(warnings, "always_in_contact",
                  f"{a} – {b}: {row['in_contact']} of {n} sphere pairs in contact at every "
                  f"one of {num_samples} sampled configurations (min {row['min_distance']:.4f}"
                  f"): the fine check rejects every trajectory; fix the spheres or disable "
                  f"the pair in the SRDF", links=[a, b], pairs=row["in_contact"])
        elif row["within_clearance"]:
            _warn(warnings, "always_within_clearance",
                  f"{a} – {b}: {row['within_clearance']} of {n} sphere pairs never farther "
                  f"than the clearance {clearance:g} (largest distance of the closest "
                  f"{row['closest_max_distance']:.4f}, {row['constant']} constant); the "
                  f"self cost caps their clearance at half the largest sampled distance "
                  f"(smallest cap {row['min_cap']:.4f})", links=[a, b],
                  pairs=row["within_clearance"])
    srdf_unknown = []
    entries = 0
    if model.srdf_path is not None:
        entries = sum(1 for _ in ET.parse(model.srdf_path).getroot().iter("disable_collisions"))
        bodies = {m.body(b).name for b in range(1, m.nbody)}
        srdf_unknown = sorted(pair for pair in map(sorted, disabled)
                              if any(x not in bodies for x in pair))
        if srdf_unknown:
            names = sorted({x for pair in srdf_unknown for x in pair if x not in bodies})
            _warn(warnings, "srdf_unknown_links",
                  f"{len(srdf_unknown)} SRDF disable_collisions pairs name links the URDF "
                  f"lacks ({', '.join(names)}): they have no effect", pairs=srdf_unknown,
                  links=names)
    reasons = Counter(s["reason"] for s in skipped)
    const_links = [list(k) for k, r in rows.items()
                   if r["sphere_pairs"] and r["constant"] == r["sphere_pairs"]]
    return {
        "links_with_spheres": len(links),
        "candidate_link_pairs": len(classified),
        "checked_link_pairs": len(model.self_link_pairs),
        "checked_sphere_pairs": int(model.self_pairs.shape[0]),
        "skipped_link_pairs": len(skipped),
        "skipped_by_reason": {r: reasons.get(r, 0) for r in
                              (pair_rules.SAME_GROUP, pair_rules.ADJACENT, pair_rules.SRDF)},
        "srdf_entries": entries,
        "srdf_pairs": len(disabled),
        "srdf_reasons": dict(Counter(disabled.values())),
        "constant_sphere_pairs": int(const.sum()),
        "constant_link_pairs": const_links,
        "within_clearance_sphere_pairs": int((dmax < clearance).sum()),
        "in_contact_sphere_pairs": int((dmax < 0).sum()),
        "capped_sphere_pairs": int((self_pair_caps(dmax) < clearance).sum()),
        "checked": list(rows.values()),
        "skipped": skipped,
    }


def _qpos0(model: RobotModel, warnings: list) -> dict:
    q0 = np.asarray(model.mj_model.qpos0[list(model.qpos_adr)], dtype=np.float64)
    outside = [n for n, x, lo, hi in zip(model.joint_names, q0, model.lower, model.upper,
                                         strict=True) if x < lo or x > hi]
    if outside:
        _warn(warnings, "qpos0_outside_limits",
              f"the default configuration qpos0 is outside the limits of {outside}",
              joints=outside)
    d = _self_distances(model, q0) if model.self_pairs.shape[0] else np.zeros(0)
    bad = np.flatnonzero(d < 0)
    contacts = sorted({(model.sphere_link[model.self_pairs[k, 0]],
                        model.sphere_link[model.self_pairs[k, 1]]) for k in bad})
    if bad.size:
        _warn(warnings, "qpos0_in_collision",
              f"the default configuration qpos0 is in self-collision: {bad.size} sphere pairs "
              f"(deepest {d.min():.4f}) of {', '.join(f'{a} – {b}' for a, b in contacts)}",
              pairs=int(bad.size), depth=float(d.min()), links=[list(c) for c in contacts])
    return {"q": q0.tolist(), "min_self_distance": _num(d.min()) if d.size else None,
            "self_contacts": int(bad.size), "outside_limits": outside}


def _request_files(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise InputError("no such scene folder", file=folder)
    files = sorted(folder.glob("request*.yaml"))
    if not files:
        raise InputError("no requestNNNN.yaml files in the scene folder", file=folder)
    return files


def _scene(folder: Path, model: RobotModel, warnings: list) -> dict:
    names = list(model.joint_names)
    lo, hi = model.lower, model.upper
    outside, bad, ignored = [], [], Counter()
    within_tol = 0
    files = _request_files(folder)
    for path in files:
        try:
            with open(path, encoding="utf-8") as f:
                req = yaml.safe_load(f)
            if not isinstance(req, dict):
                raise InputError("not a YAML mapping", file=path)
            js = (req.get("start_state") or {}).get("joint_state") or {}
            named = list(js.get("name") or [])
            named += [c.get("joint_name") for c in
                      ((req.get("goal_constraints") or [{}])[0].get("joint_constraints") or [])
                      if isinstance(c, dict)]
            ignored.update({str(n) for n in named if n not in names})
            start, goal = load_request(req, names)
        except (InputError, yaml.YAMLError, OSError, AttributeError, TypeError,
                IndexError) as e:
            msg = str(e).splitlines()[0] if str(e) else type(e).__name__
            bad.append({"request": path.name, "error": msg})
            _warn(warnings, "request_unusable", f"{folder.name}/{path.name}: {msg}",
                  request=str(path))
            continue
        for which, x in (("start", start), ("goal", goal)):
            excess = np.maximum(lo - x, x - hi)
            within_tol += int(np.any((excess > 0) & (excess <= ENDPOINT_LIMIT_TOLERANCE)))
            for k in np.flatnonzero(excess > ENDPOINT_LIMIT_TOLERANCE):
                row = {"request": path.name, "which": which, "joint": names[k],
                       "value": float(x[k]), "lower": _num(lo[k]), "upper": _num(hi[k]),
                       "excess": float(excess[k])}
                outside.append(row)
                _warn(warnings, "request_outside_limits",
                      f"{folder.name}/{path.name}: {which} {names[k]} = {x[k]:.6g} is "
                      f"{excess[k]:.3g} outside [{lo[k]:.6g}, {hi[k]:.6g}] (more than "
                      f"ENDPOINT_LIMIT_TOLERANCE {ENDPOINT_LIMIT_TOLERANCE:g})", **row)
    return {"folder": str(folder), "requests": len(files), "outside_limits": outside,
            "unusable": bad, "within_tolerance": within_tol,
            "ignored_joints": sorted(ignored)}


def robot_report(path: str | Path, scenes: Sequence[str | Path] = (),
                 clearance: float = DEFAULT_CLEARANCE, num_samples: int = SELF_SAMPLES,
                 seed: int = 0) -> tuple[dict, RobotModel]:
    """Describe a robot folder (or URDF file) and what looks wrong in it.

    Args:
      path: robot folder or URDF file (as ``chomp-jax run`` accepts).
      scenes: MotionBenchMaker scene folders whose ``requestNNNN.yaml`` are checked
        against the robot's joints and limits.
      clearance: distance below which a self pair that never gets farther is reported.
      num_samples: configurations sampled for the self-pair distance ranges.
      seed: sampling seed.

    Returns:
      ``(report, model)``: the JSON-able report (see the module doc; ``warnings`` is a
      list of ``{"kind", "message", ...}``) and the loaded ``RobotModel``.

    Raises:
      InputError: a bad robot folder or URDF (no URDF, mesh collision geometry, no
        spheres), or a scene folder without request files.
    """
    # MuJoCo's import prints to stdout; keep stdout for the report (e.g. --json).
    with contextlib.redirect_stdout(sys.stderr):
        _, model = load_robot_files(path)
    warnings: list = []
    joint_type, visuals, children = _urdf_facts(model.urdf_path)
    joints = _joints(model, joint_type, warnings)
    links = _links(model, visuals, children, warnings)
    self_pairs = _self_pairs(model, clearance, num_samples, seed, warnings)
    qpos0 = _qpos0(model, warnings)
    scene_reports = [_scene(Path(s), model, warnings) for s in scenes]
    r = model.sphere_radius
    report = {
        "robot": model.name,
        "urdf": str(model.urdf_path),
        "srdf": None if model.srdf_path is None else str(model.srdf_path),
        "dof": model.dof,
        "urdf_joints": dict(Counter(joint_type.values())),
        "joints": joints,
        "links": links,
        "spheres": int(r.size),
        "radius_min": float(r.min()),
        "radius_max": float(r.max()),
        "sampling": {"samples": num_samples, "seed": seed, "clearance": clearance,
                     "constant_tolerance": pair_rules.CONSTANT_TOLERANCE},
        "self_pairs": self_pairs,
        "qpos0": qpos0,
        "scenes": scene_reports,
        "warnings": warnings,
    }
    return report, model


def _limits(j: dict) -> str:
    lo = "-inf" if j["lower"] is None else f"{j['lower']:.6g}"
    hi = "+inf" if j["upper"] is None else f"{j['upper']:.6g}"
    return f"[{lo}, {hi}]"


def format_report(report: dict) -> str:
    """Render a ``robot_report`` as text (summary lines first, then the details)."""
    sp, js = report["self_pairs"], report["joints"]
    types = Counter(j["type"] for j in js)
    unlimited = [j["name"] for j in js if not j["limited"]]
    fixed = report["urdf_joints"].get("fixed", 0)
    with_spheres = sum(1 for lk in report["links"] if lk["spheres"])
    by = sp["skipped_by_reason"]
    smp = report["sampling"]
    lines = [
        f"robot {report['robot']}: {report['urdf']}"
        + (f" + {Path(report['srdf']).name}" if report["srdf"] else " (no SRDF)"),
        f"joints: {report['dof']} ({', '.join(f'{n} {t}' for t, n in sorted(types.items()))};"
        f" {len(unlimited)} unlimited{': ' + ', '.join(unlimited) if unlimited else ''});"
        f" {fixed} fixed URDF joints",
        f"links: {len(report['links'])}, {with_spheres} with spheres; spheres: "
        f"{report['spheres']} (radius {report['radius_min']:.4g}–{report['radius_max']:.4g})",
        f"self pairs: {sp['checked_link_pairs']} of {sp['candidate_link_pairs']} link pairs "
        f"checked ({sp['checked_sphere_pairs']} sphere pairs); skipped "
        f"{sp['skipped_link_pairs']}: {by['same rigid group']} same rigid group, "
        f"{by['adjacent']} adjacent, {by['srdf']} SRDF disable_collisions "
        f"(of {sp['srdf_entries']} SRDF entries, {sp['srdf_pairs']} distinct pairs)",
        f"sampled {smp['samples']} configurations (seed {smp['seed']}): "
        f"{sp['constant_sphere_pairs']} sphere pairs at constant distance "
        f"({len(sp['constant_link_pairs'])} link pairs wholly), "
        f"{sp['within_clearance_sphere_pairs']} always within clearance {smp['clearance']:g}, "
        f"{sp['in_contact_sphere_pairs']} always in contact",
        f"qpos0: {report['qpos0']['self_contacts']} sphere pairs in self-collision, "
        f"{len(report['qpos0']['outside_limits'])} joints outside the limits",
    ]
    for sc in report["scenes"]:
        lines.append(
            f"scene {Path(sc['folder']).name}: {sc['requests']} requests, "
            f"{len({r['request'] for r in sc['outside_limits']})} with start/goal outside the "
            f"limits, {len(sc['unusable'])} unusable, {sc['within_tolerance']} endpoints "
            f"outside by <= {ENDPOINT_LIMIT_TOLERANCE:g} (accepted); ignored joints: "
            f"{', '.join(sc['ignored_joints']) or 'none'}")
    lines.append(f"warnings: {len(report['warnings'])}")
    if report.get("picture"):
        lines.append(f"picture: {report['picture']}")

    lines += ["", "joints (type, limits, qpos0):"]
    for j in js:
        lines.append(f"  {j['name']:<24} {j['type']:<10} {_limits(j):<26} {j['qpos0']:.4g}")
    lines += ["", "links (spheres, radius range, rigid group):"]
    for lk in report["links"]:
        rad = (f"{lk['radius_min']:.4g}–{lk['radius_max']:.4g}" if lk["spheres"] else "-")
        lines.append(f"  {lk['name']:<28} {lk['spheres']:>3}  {rad:<14} group {lk['group']}")
    lines += ["", "checked link pairs (sphere pairs; sampled min..max distance):"]
    by_first = defaultdict(list)
    for row in sp["checked"]:
        a, b = row["links"]
        rng = (f"{row['min_distance']:.3f}..{row['max_distance']:.3f}"
               if row["sphere_pairs"] else "-")
        by_first[a].append(f"{b}[{row['sphere_pairs']}] {rng}")
    for a, items in by_first.items():
        lines.append(f"  {a}: " + "; ".join(items))
    lines += ["", "skipped link pairs:"]
    for reason in (pair_rules.SAME_GROUP, pair_rules.ADJACENT, pair_rules.SRDF):
        items = [f"{s['links'][0]} – {s['links'][1]}"
                 + (f" ({s['srdf_reason']})" if s.get("srdf_reason") else "")
                 for s in sp["skipped"] if s["reason"] == reason]
        lines.append(f"  {reason} ({len(items)}): " + ("; ".join(items) or "none"))
    const = [f"{a} – {b}" for a, b in sp["constant_link_pairs"]]
    lines.append(f"  {pair_rules.CONSTANT}, still checked ({len(const)}): "
                 + ("; ".join(const) or "none"))
    lines += ["", "warnings:"]
    lines += [f"  [{w['kind']}] {w['message']}" for w in report["warnings"]] or ["  none"]
    return "\n".join(lines)


def plot_spheres(model: RobotModel, configs: np.ndarray, titles: Sequence[str],
                 path: str | Path) -> Path:
    """Draw the sphere model at a few configurations into a PNG (one 3-D panel each).

    Spheres are drawn as coarse surfaces, one colour per link; grey lines join the body
    origins (the kinematic tree); red lines join the centres of self pairs in contact.

    Args:
      model: the robot.
      configs: (N, dof) configurations.
      titles: N panel titles.
      path: PNG file to write.

    Returns:
      The path written.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    links = list(dict.fromkeys(model.sphere_link))
    cmap = plt.get_cmap("tab20")
    colour = {lk: cmap(k % 20) for k, lk in enumerate(links)}
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 10), np.linspace(0, np.pi, 6))
    unit = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    parents = model.mj_model.body_parentid
    n = len(configs)
    cols = 2 if n > 1 else 1
    rows = -(-n // cols)
    fig = plt.figure(figsize=(6 * cols, 5.5 * rows))
    for k, (q, title) in enumerate(zip(configs, titles, strict=True)):
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        x, body = sphere_positions(model, q)
        for b in range(1, len(body)):
            p = int(parents[b])
            ax.plot(*zip(body[p], body[b], strict=True), color="0.4", lw=1)
        for c, r, lk in zip(x, model.sphere_radius, model.sphere_link, strict=True):
            s = c[:, None, None] + r * unit
            ax.plot_surface(s[0], s[1], s[2], color=colour[lk], alpha=0.45, linewidth=0,
                            shade=True)
        d = _self_distances(model, q) if model.self_pairs.shape[0] else np.zeros(0)
        for kk in np.flatnonzero(d < 0):
            i, j = model.self_pairs[kk]
            ax.plot(*zip(x[i], x[j], strict=True), color="red", lw=2)
        lo = (x - model.sphere_radius[:, None]).min(0)
        hi = (x + model.sphere_radius[:, None]).max(0)
        mid, half = (lo + hi) / 2, (hi - lo).max() / 2
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
        ax.set_box_aspect((1, 1, 1))
        contacts = int((d < 0).sum())
        ax.set_title(f"{title}\nmin self distance {d.min():.3f}, {contacts} pairs in contact"
                     if d.size else title, fontsize=9)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
    handles = [plt.Line2D([], [], marker="o", ls="", color=colour[lk], label=lk)
               for lk in links]
    fig.legend(handles=handles, loc="lower center", ncol=min(6, len(links)), fontsize=7)
    fig.suptitle(f"{model.name}: {len(model.sphere_radius)} spheres on {len(links)} links")
    fig.tight_layout(rect=(0, 0.08, 1, 0.97))
    path = Path(path)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def picture_configs(model: RobotModel, seed: int = 0) -> tuple[np.ndarray, list[str]]:
    """``qpos0`` and ``PICTURE_CONFIGS`` sampled configurations, with panel titles."""
    q0 = model.mj_model.qpos0[list(model.qpos_adr)]
    sampled = sample_configurations(model, PICTURE_CONFIGS, seed + 1)
    titles = ["qpos0"] + [f"sample {k + 1} (seed {seed + 1})" for k in range(PICTURE_CONFIGS)]
    return np.vstack([q0[None], sampled]), titles


def robot_command(path: str | Path, scenes: Sequence[str | Path] = (),
                  out: str | Path | None = None, as_json: bool = False,
                  clearance: float = DEFAULT_CLEARANCE, num_samples: int = SELF_SAMPLES,
                  seed: int = 0) -> int:
    """``chomp-jax robot``: print the report (text or JSON) and write the picture.

    Args:
      path: robot folder or URDF file.
      scenes: scene folders whose requests are checked.
      out: PNG file of the picture (default ``robot_<name>.png`` in the current folder).
      as_json: print the report as JSON instead of text.
      clearance: see ``robot_report``.
      num_samples: see ``robot_report``.
      seed: see ``robot_report``.

    Returns:
      0 (warnings do not change the exit status).

    Raises:
      InputError: a bad robot folder, URDF or scene folder.
      OutputError: the picture cannot be written.
    """
    report, model = robot_report(path, scenes, clearance, num_samples, seed)
    target = Path(out) if out is not None else Path(f"robot_{model.name}.png")
    configs, titles = picture_configs(model, seed)
    try:
        plot_spheres(model, configs, titles, target)
    except OSError as e:
        raise OutputError(f"{target}: cannot write the picture: {e.strerror or e}") from None
    report["picture"] = str(target)
    print(json.dumps(report, indent=1) if as_json else format_report(report))
    return 0
