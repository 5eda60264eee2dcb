"""The motion of a run, frame by frame, on the host: what the viewer and filmstrips draw.

A solved trajectory is shown at ``frames``: its timed samples (``trajectories.npz``),
resampled uniformly in time to at most ``MAX_FRAMES``, when the run timed it; else its
waypoints at the path parameter s = i / (T − 1). At every frame this module computes, with
the library's own kinematics and distances (one jitted function per robot, frames padded
to ``MAX_FRAMES`` so every trajectory of a run shares one compile):

* the collision sphere centres (``Robot.sphere_centers``);
* each sphere's signed distance to the world (``geometry.world_distance``) and to the
  spheres it is checked against for self-collision (``Robot.self_distances``);
* the positions of the robot's tip links (``tip_links``), whose paths the viewer draws.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax import _xla
from chomp_jax.geometry.distance import world_distance
from chomp_jax.robots.frames import link_names, link_pose, link_tree

MAX_FRAMES = 61
"""Most frames kept of one trajectory (the viewer interpolates linearly between them)."""

FAR = 1e3
"""Distance reported for a sphere with no obstacle or no self-collision partner."""


@dataclasses.dataclass(frozen=True)
class Motion:
    """One trajectory of a run at its display frames.

    Attributes:
      problem: problem id.
      label: planner label.
      status: status name of the result.
      success: whether the fine check passed.
      min_distance: the result's smallest signed distance (world or self).
      timed: True if ``time`` is in seconds (a timed trajectory), False if it is the path
        parameter in [0, 1].
      time: (F,) frame times.
      q: (F, dof) configurations.
      centers: (F, S, 3) sphere centres.
      world: (F, S) signed distance of each sphere to the world.
      self_: (F, S) smallest signed distance of each sphere to its self-collision partners
        (``FAR`` for a sphere without any).
      tips: (F, K, 3) positions of the tip links.
    """

    problem: str
    label: str
    status: str
    success: bool
    min_distance: float
    timed: bool
    time: np.ndarray
    q: np.ndarray
    centers: np.ndarray
    world: np.ndarray
    self_: np.ndarray
    tips: np.ndarray


def tip_links(robot: Any) -> tuple[str, ...]:
    """The tip links of a robot: the end of each chain of configuration joints.

    For a robot from ``load_robot``: every body moved by a configuration joint that has no
    such joint below it, followed down through bodies with exactly one child (the fixed
    flange and hand of an arm), stopping before a branch (fingers) or at a leaf. Several
    arms give several tips. A point robot: ``("point",)``; a planar arm: ``("tip",)``.

    Args:
      robot: a ``Robot``.

    Returns:
      Link names for ``chomp_jax.link_pose``.
    """
    try:
        tree = link_tree(robot)
    except TypeError:  # a built-in robot: its last link is the point or the arm's tip
        return (link_names(robot)[-1],)
    n = len(tree.names)
    children: list[list[int]] = [[] for _ in range(n)]
    for b in range(1, n):
        children[tree.parent[b]].append(b)
    moved_below = [False] * n
    for b in range(n - 1, 0, -1):  # MuJoCo orders bodies parents first
        if tree.joints[b] or any(moved_below[c] for c in children[b]):
            moved_below[b] = True
    tips = []
    for b in range(1, n):
        if tree.joints[b] and not any(moved_below[c] for c in children[b]):
            while len(children[b]) == 1:
                b = children[b][0]
            tips.append(tree.names[b])
    return tuple(tips)


def _frame_fn(robot: Any, tips_: tuple[str, ...], mjx: bool) -> Any:
    """Jitted (world, q (F, dof)) -> centres, world and self distances, tips (one robot)."""
    pairs = np.asarray(robot.self_pairs, dtype=np.int64).reshape(-1, 2)

    def fn(world: Any, q: jax.Array) -> tuple[jax.Array, ...]:
        centers = robot.sphere_centers(q)
        world_d = world_distance(world, centers, robot.radii)
        self_d = jnp.full(world_d.shape, FAR, world_d.dtype)
        if pairs.shape[0]:
            d = robot.self_distances(centers)
            self_d = self_d.at[:, pairs[:, 0]].min(d).at[:, pairs[:, 1]].min(d)
        tips = jnp.stack([link_pose(robot, t, q)[0] for t in tips_], axis=1)
        return centers, world_d, self_d, tips

    return _xla.cpu_jit(fn, mjx=mjx)


def frame_configurations(
    record: Mapping[str, Any], table: np.ndarray | None, dof: int, max_frames: int = MAX_FRAMES
) -> tuple[bool, np.ndarray, np.ndarray]:
    """Frame times and configurations of one result.

    Args:
      record: a ``results.jsonl`` record with ``trajectory`` (T, dof).
      table: its ``trajectories.npz`` table (L, 1 + 4·dof), or None when not timed.
      dof: number of joints.
      max_frames: most frames kept.

    Returns:
      ``(timed, time (F,), q (F, dof))``: timed samples resampled uniformly in time (linear
      interpolation of the positions between samples), or the waypoints at the path
      parameter.
    """
    if table is not None and len(table) >= 2:
        t = np.asarray(table[:, 0], np.float64)
        pos = np.asarray(table[:, 1 : 1 + dof], np.float64)
        n = min(len(t), max_frames)
        times = np.linspace(t[0], t[-1], n)
        q = np.stack([np.interp(times, t, pos[:, j]) for j in range(dof)], axis=1)
        return True, times, q
    q = np.asarray(record["trajectory"], np.float64)
    if len(q) > max_frames:
        q = q[np.unique(np.linspace(0, len(q) - 1, max_frames).round().astype(int))]
    return False, np.linspace(0.0, 1.0, len(q)), q


def run_motions(
    problems: Any,
    records: Sequence[Mapping[str, Any]],
    tables: Mapping[str, np.ndarray] | None = None,
    max_frames: int = MAX_FRAMES,
) -> list[Motion]:
    """The motions of a run's solved results, in record order.

    Args:
      problems: the run's ``runtime.ProblemSet``.
      records: ``results.jsonl`` records with a ``trajectory`` (others are skipped).
      tables: ``trajectories.npz`` tables keyed ``"<label>/<problem>"`` (may be empty).
      max_frames: most frames per trajectory.

    Returns:
      One ``Motion`` per record with a trajectory of a problem in ``problems``.
    """
    robot = problems.robot
    tips = tip_links(robot)
    fn = _frame_fn(robot, tips, _xla.uses_mjx(problems.stacked))
    index = {name: i for i, name in enumerate(problems.names)}
    tables = tables or {}
    dtype = np.asarray(problems.stacked.start).dtype
    out = []
    for r in records:
        if r.get("trajectory") is None or r["problem"] not in index:
            continue
        label = r.get("label", r["planner"])
        timed, times, q = frame_configurations(
            r, tables.get(f"{label}/{r['problem']}"), robot.dof, max_frames
        )
        f = len(q)
        padded = np.concatenate([q, np.repeat(q[-1:], max_frames - f, axis=0)]).astype(dtype)
        centers, world_d, self_d, tip = (
            np.asarray(a)[:f] for a in fn(problems.world(index[r["problem"]]), padded)
        )
        md = r.get("min_distance")
        out.append(
            Motion(
                problem=r["problem"],
                label=label,
                status=str(r.get("status")),
                success=bool(r.get("success")),
                min_distance=float("nan") if md is None else float(md),
                timed=timed,
                time=times,
                q=q,
                centers=centers,
                world=world_d,
                self_=self_d,
                tips=tip,
            )
        )
    return out
