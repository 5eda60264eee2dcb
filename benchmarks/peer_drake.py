"""Peer: Drake's ``KinematicTrajectoryOptimization`` (SNOPT) on the project's MBM problems.

Used by ``benchmarks/peers.py`` (planner ``drake``, its own process); Drake (PyPI ``drake``,
the ``peers`` extra) is never a dependency of chomp_jax.

Model, built per problem from the project's own data (no Drake-specific robot files):

* the robot: the URDF the project loaded (``RobotModel.urdf_path``, e.g.
  ``panda_spherized.urdf`` from ``$CHOMP_JAX_DATA``; its ``<visual>`` meshes, absent from
  the data, stripped), i.e. the same collision spheres the judge uses, its root link welded
  to the world, movable joints outside the planned ones fixed at zero (where the project
  holds them); self-collision only between the link pairs the project checks
  (``RobotModel.self_pairs``: every other pair of bodies filtered). Drake orders its
  positions by its own joint indices: configurations are mapped by joint name;
* obstacles: the ``World``'s real boxes, cylinders, spheres (and capsules) as anchored Drake
  shapes of the same size and pose. Drake has true cylinders: no approximation.

Program (Drake's trajectory-optimization tutorial, with the robot's URDF limits): a cubic
B-spline (``DRAKE_CONTROL_POINTS`` control points, order 4) in s ∈ [0, 1] with a free duration, path
length + duration costs, position and URDF velocity bounds, duration in [0.5, 5] s, start
and goal positions and zero end velocities; then
``MinimumDistanceLowerBoundConstraint`` (bound ``DRAKE_MIN_DISTANCE``, or half the start's or
goal's own clearance where smaller; influence +1 cm)
at ``DRAKE_COLLISION_SAMPLES`` values of s. Attempt 1 is seeded by the straight line
(first without the collision constraints, then with them, from that solution); while time
(``--drake-time-limit`` per problem, also given to SNOPT as its "Time limit", which counts
CPU seconds) is left and no attempt succeeded, further attempts are seeded through a
random collision-free via configuration (Drake's own distance query;
``numpy.random.default_rng(problem index)``). The result is the first attempt SNOPT reports
solved; its B-spline sampled at 64 uniform values of s goes to the judge as a spline.
Time: program set-up and solves (``time.perf_counter``); the plant and scene building is
reported separately (``build_s``).
"""

from __future__ import annotations

import importlib.metadata
import logging
import re
import time
from typing import Any

import numpy as np

DRAKE_MIN_DISTANCE = 0.01
DRAKE_COLLISION_SAMPLES = 40
DRAKE_CONTROL_POINTS = 12
OUTPUT_SAMPLES = 64


MOVABLE = ("revolute", "continuous", "prismatic")


def _urdf_text(path: Any, joint_names: Any) -> tuple[str, str]:
    """The URDF without ``<visual>``, joints not in ``joint_names`` fixed; its root link."""
    import xml.etree.ElementTree as ET

    text = re.sub(r"<visual>.*?</visual>", "", open(path, encoding="utf-8").read(), flags=re.S)
    root = ET.fromstring(text)
    keep = set(joint_names)
    for joint in root.findall("joint"):
        if joint.get("type") in MOVABLE and joint.get("name") not in keep:
            joint.set("type", "fixed")
    children = {j.find("child").get("link") for j in root.findall("joint")}
    (base,) = [link.get("name") for link in root.findall("link")
               if link.get("name") not in children]
    return ET.tostring(root, encoding="unicode"), base


def build(robot_model: Any, world: Any) -> dict[str, Any]:
    """A Drake plant of the spherized robot and the world's obstacles (module docstring).

    ``index``: Drake's position index of each of the project's joints (``to_drake``,
    ``from_drake``).
    """
    from pydrake.geometry import (
        Box,
        Capsule,
        CollisionFilterDeclaration,
        Cylinder,
        GeometrySet,
        Sphere,
    )
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.plant import CoulombFriction
    from pydrake.planning import RobotDiagramBuilder

    logging.getLogger("drake").setLevel(logging.ERROR)  # URDF tags Drake ignores
    builder = RobotDiagramBuilder(time_step=0.0)
    plant = builder.plant()
    text, base = _urdf_text(robot_model.urdf_path, robot_model.joint_names)
    builder.parser().AddModelsFromString(text, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(base))
    friction = CoulombFriction(0.9, 0.8)

    def add(name: str, rot: Any, pos: Any, shape: Any) -> None:
        pose = RigidTransform(
            RotationMatrix(np.asarray(rot, np.float64)), np.asarray(pos, np.float64)
        )
        plant.RegisterCollisionGeometry(plant.world_body(), pose, shape, name, friction)

    eye = np.eye(3)
    g = world.spheres
    for i in np.flatnonzero(np.asarray(g.mask)):
        add(f"sphere_{i}", eye, g.center[i], Sphere(float(g.radius[i])))
    g = world.boxes
    for i in np.flatnonzero(np.asarray(g.mask)):
        h = 2.0 * np.asarray(g.half[i], np.float64)
        add(f"box_{i}", g.rot[i], g.center[i], Box(*[float(x) for x in h]))
    g = world.cylinders
    for i in np.flatnonzero(np.asarray(g.mask)):
        add(
            f"cylinder_{i}",
            g.rot[i],
            g.center[i],
            Cylinder(float(g.radius[i]), 2.0 * float(g.half_height[i])),
        )
    g = world.capsules
    for i in np.flatnonzero(np.asarray(g.mask)):
        add(
            f"capsule_{i}",
            g.rot[i],
            g.center[i],
            Capsule(float(g.radius[i]), 2.0 * float(g.half_length[i])),
        )
    if np.asarray(world.planes.mask).any():
        raise ValueError("planes are not set up for Drake here")
    plant.Finalize()
    sg = builder.scene_graph()
    links = sorted(set(robot_model.sphere_link))
    sl = robot_model.sphere_link
    checked = {frozenset((sl[i], sl[j])) for i, j in np.asarray(robot_model.self_pairs)}
    decl = CollisionFilterDeclaration()
    for a in range(len(links)):
        for b in range(a + 1, len(links)):
            if frozenset((links[a], links[b])) not in checked:
                ga = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(links[a]))
                gb = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(links[b]))
                decl.ExcludeBetween(GeometrySet(ga), GeometrySet(gb))
    for link in links:  # spheres of one link never collide with each other
        geoms = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(link))
        decl.ExcludeWithin(GeometrySet(geoms))
    sg.collision_filter_manager().Apply(decl)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    index = np.array([plant.GetJointByName(n).position_start() for n in robot_model.joint_names])
    if plant.num_positions() != len(index) or len(set(index)) != len(index):
        raise ValueError(f"Drake's plant has {plant.num_positions()} positions, the project "
                         f"plans {len(index)} joints")
    return {
        "diagram": diagram,
        "plant": plant,
        "context": context,
        "plant_context": plant.GetMyMutableContextFromRoot(context),
        "index": index,
    }


def to_drake(model: dict[str, Any], q: np.ndarray) -> np.ndarray:
    """A configuration (or a (..., dof) stack) in the project's joint order, in Drake's."""
    q = np.asarray(q, np.float64)
    out = np.empty_like(q)
    out[..., model["index"]] = q
    return out


def from_drake(model: dict[str, Any], x: np.ndarray) -> np.ndarray:
    """Drake's positions (or a (..., dof) stack) in the project's joint order."""
    return np.asarray(x, np.float64)[..., model["index"]]


def distances(model: dict[str, Any], q: np.ndarray, within: float = 0.5) -> tuple[float, float]:
    """Drake's smallest signed distances at q: ``(robot-world, robot-robot)`` (m).

    Over the unfiltered pairs closer than ``within`` (``within`` when there is none).
    """
    plant, pc = model["plant"], model["plant_context"]
    plant.SetPositions(pc, q)
    qo = plant.get_geometry_query_input_port().Eval(pc)
    inspector = qo.inspector()
    world = inspector.world_frame_id()
    out = [within, within]
    for p in qo.ComputeSignedDistancePairwiseClosestPoints(within):
        fixed = world in (inspector.GetFrameId(p.id_A), inspector.GetFrameId(p.id_B))
        k = 0 if fixed else 1
        out[k] = min(out[k], p.distance)
    return out[0], out[1]


def min_distance(model: dict[str, Any], q: np.ndarray) -> float:
    """Drake's smallest signed distance over the unfiltered pairs at q (m)."""
    return min(distances(model, q))


def solve_problem(
    model: dict[str, Any],
    start: np.ndarray,
    goal: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    vel: np.ndarray,
    time_limit: float,
    rng: np.random.Generator,
) -> dict[str, Any]:
    from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint
    from pydrake.planning import KinematicTrajectoryOptimization
    from pydrake.solvers import SnoptSolver, SolverOptions

    plant, pc = model["plant"], model["plant_context"]
    n = plant.num_positions()
    solver = SnoptSolver()
    # The bound: DRAKE_MIN_DISTANCE, or half the start's / goal's own clearance where that is
    # smaller (a fixed end point closer than the bound makes the program infeasible).
    bound = min(
        DRAKE_MIN_DISTANCE, 0.5 * min_distance(model, start), 0.5 * min_distance(model, goal)
    )
    collision = MinimumDistanceLowerBoundConstraint(plant, max(bound, 1e-4), pc, None, 0.01)
    t0 = time.perf_counter()

    def run(prog: Any) -> Any:
        options = SolverOptions()
        left = max(0.5, time_limit - (time.perf_counter() - t0))
        options.SetOption(solver.solver_id(), "Time limit", float(left))
        return solver.Solve(prog, None, options)

    def program(seed_path: np.ndarray | None, with_collision: bool, guess: Any = None):
        trajopt = KinematicTrajectoryOptimization(n, DRAKE_CONTROL_POINTS, 4)
        prog = trajopt.get_mutable_prog()
        trajopt.AddDurationCost(1.0)
        trajopt.AddPathLengthCost(1.0)
        trajopt.AddPositionBounds(lower, upper)
        trajopt.AddVelocityBounds(-vel, vel)
        trajopt.AddDurationConstraint(0.5, 5.0)
        trajopt.AddPathPositionConstraint(start, start, 0.0)
        trajopt.AddPathPositionConstraint(goal, goal, 1.0)
        trajopt.AddPathVelocityConstraint(np.zeros(n), np.zeros(n), 0.0)
        trajopt.AddPathVelocityConstraint(np.zeros(n), np.zeros(n), 1.0)
        if with_collision:
            for s in np.linspace(0.0, 1.0, DRAKE_COLLISION_SAMPLES):
                trajopt.AddPathPositionConstraint(collision, float(s))
        if guess is not None:
            trajopt.SetInitialGuess(guess)
        elif seed_path is not None:  # control points along a piecewise-linear seed
            s = np.linspace(0.0, 1.0, DRAKE_CONTROL_POINTS)
            knots = np.linspace(0.0, 1.0, len(seed_path))
            cps = np.stack([np.interp(s, knots, seed_path[:, j]) for j in range(n)])
            prog.SetInitialGuess(trajopt.control_points(), cps)
            prog.SetInitialGuess(trajopt.duration(), 2.0)
        return trajopt, prog

    attempts = []
    seeds = [np.stack([start, goal])]
    out: dict[str, Any] = {"claimed": False, "path": None}
    k = 0
    while time.perf_counter() - t0 < time_limit:
        if k >= len(seeds):  # a random collision-free via configuration
            for _ in range(200):
                via = rng.uniform(lower, upper)
                if min_distance(model, via) > bound:
                    break
            seeds.append(np.stack([start, via, goal]))
        trajopt, prog = program(seeds[k], False)
        free = run(prog)
        trajopt2, prog2 = program(None, True, trajopt.ReconstructTrajectory(free))
        res = run(prog2)
        attempts.append(bool(res.is_success()))
        k += 1
        if res.is_success():
            traj = trajopt2.ReconstructTrajectory(res)
            ts = np.linspace(traj.start_time(), traj.end_time(), OUTPUT_SAMPLES)
            path = np.stack([traj.value(t).ravel() for t in ts])
            path[0], path[-1] = start, goal  # constrained equal; remove solver round-off
            out.update(
                claimed=True,
                path=path.tolist(),
                drake_duration_s=float(traj.end_time() - traj.start_time()),
            )
            break
    out.update(time_s=time.perf_counter() - t0, attempts=attempts)
    return out


def plan_set(sets: dict[str, int | None], args: Any, load_set: Any) -> dict[str, Any]:
    """Plan every problem of the sets (``peers.py``'s worker protocol and loader)."""
    logging.getLogger("drake").setLevel(logging.ERROR)  # URDF tags Drake ignores
    from chomp_jax.timing import load_limits

    rows, skipped_sets = [], {}
    for ps_name, limit in sets.items():
        robot, model, probs = load_set(ps_name, limit, np.float64)
        lim = load_limits(model.urdf_path, joint_names=robot.joint_names, missing="unbounded")
        vel = np.asarray(lim.velocity, np.float64)
        lower, upper = np.asarray(model.lower, np.float64), np.asarray(model.upper, np.float64)
        for idx, (scene, p) in enumerate(probs):
            t0 = time.perf_counter()
            dm = build(model, p.world)
            build_s = time.perf_counter() - t0
            start, goal = np.asarray(p.start, np.float64), np.asarray(p.goal, np.float64)
            lo = np.minimum(lower, np.minimum(start, goal))
            hi = np.maximum(upper, np.maximum(start, goal))
            d = [to_drake(dm, v) for v in (start, goal, lo, hi, vel)]
            r = solve_problem(
                dm, *d, args.drake_time_limit, np.random.default_rng(idx)
            )
            if r["path"] is not None:
                r["path"] = from_drake(dm, r["path"]).tolist()
            rows.append(
                {
                    "problem_set": ps_name,
                    "scene": scene,
                    "problem": p.name,
                    "claimed": r["claimed"],
                    "time_s": r["time_s"],
                    "path": r["path"],
                    "curve": "spline",
                    "extra": {
                        "attempts": r["attempts"],
                        "build_s": build_s,
                        "drake_duration_s": r.get("drake_duration_s"),
                        "start_min_distance": min_distance(dm, d[0]),
                    },
                }
            )
            print(
                f"  drake {p.name}: claimed={r['claimed']} {r['time_s']:.2f} s "
                f"attempts={r['attempts']}",
                flush=True,
            )
    return {
        "version": f"drake {importlib.metadata.version('drake')}",
        "settings": f"KinematicTrajectoryOptimization, {DRAKE_CONTROL_POINTS} control points, "
        f"order 4, min distance {DRAKE_MIN_DISTANCE} m at "
        f"{DRAKE_COLLISION_SAMPLES} samples, SNOPT; time limit "
        f"{args.drake_time_limit} s per problem",
        "rows": rows,
        "skipped_sets": skipped_sets,
    }
