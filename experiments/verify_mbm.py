"""Confirm every claimed success of an MBM run with MuJoCo C (independent of the JAX code).

For each record of ``results.jsonl`` with ``success: true``, the problem is reloaded from its
MotionBenchMaker files in float64, the motion between the trajectory's waypoints (``--curve``:
the natural cubic spline through them that ``solve`` checks and times by default, evaluated
by SciPy, or the straight segments) is sampled so that no joint moves more than
``--resolution`` rad between configurations (``densify_path``),
and ``chomp_jax.collision.check.check_trajectory_mujoco`` tests every configuration with
MuJoCo's ``mj_kinematics`` and ``mj_geomDistance`` (robot spheres vs the scene's real boxes,
cylinders and spheres) plus sphere-pair self-collision and joint limits; the endpoints must
equal the request's start and goal.

A pose-goal run (``problems.goal: pose`` in the run's ``config.yaml``) is confirmed against
the pose instead of the joint goal: MuJoCo C ``mj_kinematics`` gives the goal links' poses at
the request's joint goal (the request's own position/orientation constraints when it has
them) and at the trajectory's last waypoint, which must agree within the run's tolerances;
the errors are printed per scene.

    python experiments/verify_mbm.py runs/mbm_panda/results.jsonl

Prints a table per scene (claimed successes, confirmed, rejected) and writes
``verify.json`` next to the results. Exits 1 if any success is rejected.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from chomp_jax.collision.check import check_trajectory_mujoco, densify_path  # noqa: E402
from chomp_jax.data import mbm_root  # noqa: E402
from chomp_jax.problems.mbm import load_problem, request_pose_goal  # noqa: E402
from chomp_jax.robots.mujoco_robot import load_robot  # noqa: E402
from chomp_jax.robots.srdf import end_effector_links  # noqa: E402


def _pose_settings(run_dir: Path, model) -> dict | None:
    """``problems.goal`` etc. of the run's config.yaml; None for a joint-goal run."""
    try:
        cfg = yaml.safe_load((run_dir / "config.yaml").read_text()) or {}
    except OSError:
        return None
    problems, robot = cfg.get("problems") or {}, cfg.get("robot") or {}
    if problems.get("goal", "joint") != "pose":
        return None
    links = robot.get("ee_link") or end_effector_links(model.srdf_path)
    return dict(links=[links] if isinstance(links, str) else list(links),
                position_tolerance=float(problems.get("position_tolerance", 1e-3)),
                orientation_tolerance=float(problems.get("orientation_tolerance", 1e-2)))


def _mujoco_poses(model, q, links, offsets):
    """World positions (of each link's offset point) and rotations by MuJoCo C."""
    data = mujoco.MjData(model.mj_model)
    data.qpos[:] = model.qpos(np.asarray(q, np.float64))
    mujoco.mj_kinematics(model.mj_model, data)
    out = []
    for link, off in zip(links, offsets, strict=True):
        b = model.mj_model.body(link).id
        rot = data.xmat[b].reshape(3, 3).copy()
        out.append((data.xpos[b] + rot @ off, rot))
    return out


def _angle(ra, rb):
    return float(np.arccos(np.clip((np.trace(ra.T @ rb) - 1.0) / 2.0, -1.0, 1.0)))


def pose_confirmed(model, settings, request, q_goal, q_last):
    """(ok, position error, orientation error): the last waypoint against the pose goal."""
    own = request_pose_goal(request, dtype=np.float64)
    if own is not None:
        links = [g.link for g in own]
        offsets = [np.asarray(g.offset) for g in own]
        targets = [(np.asarray(g.position), np.asarray(g.rotation)) for g in own]
        ptol = [float(g.position_tolerance) for g in own]
        otol = [float(g.orientation_tolerance) for g in own]
    else:
        links = settings["links"]
        offsets = [np.zeros(3)] * len(links)
        targets = _mujoco_poses(model, q_goal, links, offsets)
        ptol = [settings["position_tolerance"]] * len(links)
        otol = [settings["orientation_tolerance"]] * len(links)
    got = _mujoco_poses(model, q_last, links, offsets)
    pe = [float(np.linalg.norm(g[0] - t[0])) for g, t in zip(got, targets, strict=True)]
    oe = [_angle(g[1], t[1]) if o < np.pi else 0.0
          for g, t, o in zip(got, targets, otol, strict=True)]
    ok = all(p <= a for p, a in zip(pe, ptol, strict=True)) and all(
        o <= a for o, a in zip(oe, otol, strict=True))
    return ok, max(pe), max(oe)


def _run_curve(metadata: Path) -> str:
    """The ``curve`` solve option a run used (its metadata), ``"spline"`` if none is recorded."""
    try:
        meta = json.loads(metadata.read_text())
    except (OSError, ValueError):
        return "spline"
    found = [v for k, v in _flat_items(meta) if k.endswith("curve") and isinstance(v, str)]
    return found[0] if found else "spline"


def _flat_items(d, prefix=""):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _flat_items(v, f"{prefix}{k}.")
    else:
        yield prefix.rstrip("."), d


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--robot", type=Path, default=None,
                        help="robot folder (default: <data root>/motionbenchmaker/panda)")
    parser.add_argument("--scenes", type=Path, default=None,
                        help="folder holding the scene folders (default: the robot folder)")
    parser.add_argument("--resolution", type=float, default=0.005)
    parser.add_argument("--curve", choices=("spline", "linear"), default=None,
                        help="the motion between waypoints to confirm (default: the run's "
                             "solve.curve from metadata.json, else spline, solve's default)")
    args = parser.parse_args(argv)
    robot_dir = args.robot or (mbm_root() / "panda")
    scenes_dir = args.scenes or robot_dir
    robot, model = load_robot(robot_dir)
    records = [json.loads(line) for line in args.results.read_text().splitlines() if line]
    curve = args.curve or _run_curve(args.results.parent / "metadata.json")
    pose = _pose_settings(args.results.parent, model)
    print(f"confirming the {curve} curve through each trajectory's waypoints"
          + ("" if pose is None else f"; pose goals of {pose['links']} by MuJoCo C"))
    pose_errors: dict[str, list[tuple[float, float]]] = {}
    per_scene: dict[str, dict[str, int]] = {}
    rejected = []
    for rec in records:
        scene, num = rec["problem"].split("/")
        row = per_scene.setdefault(f"{rec['planner']} {scene}", dict(n=0, claimed=0, confirmed=0))
        row["n"] += 1
        if not rec["success"]:
            continue
        row["claimed"] += 1
        prob = load_problem(scenes_dir / scene / f"scene{num}.yaml",
                            scenes_dir / scene / f"request{num}.yaml", robot, rec["problem"],
                            dtype=np.float64)
        traj = np.asarray(rec["trajectory"], np.float64)
        request = scenes_dir / scene / f"request{num}.yaml"
        if pose is None:
            ends_ok = (np.allclose(traj[0], np.asarray(prob.start), atol=1e-6)
                       and np.allclose(traj[-1], np.asarray(prob.goal), atol=1e-6))
        else:
            reached, pe, oe = pose_confirmed(model, pose, request, prob.goal, traj[-1])
            pose_errors.setdefault(f"{rec['planner']} {scene}", []).append((pe, oe))
            ends_ok = np.allclose(traj[0], np.asarray(prob.start), atol=1e-6) and reached
        dense = densify_path(traj, args.resolution, curve)
        check = check_trajectory_mujoco(model, prob.world, dense)
        if check["valid"] and ends_ok:
            row["confirmed"] += 1
        else:
            rejected.append(dict(problem=rec["problem"], planner=rec["planner"],
                                 endpoints_ok=bool(ends_ok), world_min=check["world_min"],
                                 self_min=check["self_min"], limits_ok=check["limits_ok"]))
    print(f"{'planner scene':28s} {'n':>4s} {'claimed':>8s} {'confirmed':>10s} {'rejected':>9s}")
    for key, row in sorted(per_scene.items()):
        print(f"{key:28s} {row['n']:4d} {row['claimed']:8d} {row['confirmed']:10d} "
              f"{row['claimed'] - row['confirmed']:9d}")
    for key, errs in sorted(pose_errors.items()):
        pe, oe = np.asarray(errs).T
        print(f"{key:28s} pose error by MuJoCo C: position median {np.median(pe):.3g} m, max "
              f"{pe.max():.3g} m; orientation median {np.median(oe):.3g} rad, max "
              f"{oe.max():.3g} rad")
    for r in rejected:
        print("REJECTED", r)
    out = args.results.parent / "verify.json"
    out.write_text(json.dumps(dict(per_scene=per_scene, rejected=rejected,
                                   pose_errors=pose_errors), indent=2))
    print(f"wrote {out}")
    return 1 if rejected else 0


if __name__ == "__main__":
    sys.exit(main())
