"""The Problem pytree: one robot, one world, a start and a goal."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.geometry.build import stack_worlds
from chomp_jax.geometry.world import World
from chomp_jax.robots.base import Robot


@dataclasses.dataclass(frozen=True)
class Problem:
    """A planning problem (a pytree).

    Attributes:
      robot: the ``Robot`` (shared, never batched, by ``stack_problems``).
      world: the ``World`` of obstacles.
      start: (dof,) start configuration.
      goal: the goal: a (dof,) configuration, a ``chomp_jax.JointGoalSet`` (any of K
        configurations) or a pose goal (``chomp_jax.PoseGoal`` or a tuple of them, one per
        link); the kind is static (``chomp_jax.goals.kinds.goal_kind``).
      name: identifier (e.g. ``"box/0001"``). It is deliberately not part of the pytree
        structure, so problems that differ only by name share one compiled solve; it does
        not survive a trip through ``jax.jit`` or ``vmap`` (it comes back as "").
    """

    robot: Robot
    world: World
    start: jax.Array
    goal: jax.Array
    name: str = "problem"


jax.tree_util.register_pytree_with_keys(
    Problem,
    lambda p: (
        (
            (jax.tree_util.GetAttrKey("robot"), p.robot),
            (jax.tree_util.GetAttrKey("world"), p.world),
            (jax.tree_util.GetAttrKey("start"), p.start),
            (jax.tree_util.GetAttrKey("goal"), p.goal),
        ),
        None,
    ),
    lambda _, children: Problem(*children, name=""),
    flatten_func=lambda p: ((p.robot, p.world, p.start, p.goal), None),
)


def goal_structure(goal: object) -> object:
    """The static structure of a goal (kind, links, set size): equal for stackable goals."""
    leaves, tree = jax.tree_util.tree_flatten(goal)
    return tree, tuple(np.shape(x) for x in leaves)


def same_robot(a: Robot, b: Robot) -> bool:
    """Whether two robots are the same: one object, or equal structure and equal leaves.

    Args:
      a: a robot.
      b: another robot.
    """
    if a is b:
        return True
    leaves_a, tree_a = jax.tree_util.tree_flatten(a)
    leaves_b, tree_b = jax.tree_util.tree_flatten(b)
    if tree_a != tree_b:
        return False
    return all(np.shape(x) == np.shape(y) and np.array_equal(np.asarray(x), np.asarray(y))
               for x, y in zip(leaves_a, leaves_b, strict=True))


def stack_problems(problems: list[Problem]) -> Problem:
    """Pad worlds to common obstacle counts and stack worlds, starts and goals.

    Args:
      problems: problems of one robot.

    Returns:
      A ``Problem`` whose world/start/goal leaves carry a leading axis of len(problems) and
      whose robot is the (shared) robot of the first problem; vmap it with
      ``problem_axes(stacked)``.

    Raises:
      ValueError: no problems, or problems of different robots (``same_robot``).
    """
    if not problems:
        raise ValueError("stack_problems: no problems")
    robot = problems[0].robot
    for i, p in enumerate(problems[1:], start=1):
        if not same_robot(p.robot, robot):
            raise ValueError(
                f"stack_problems: problem {i} ({p.name!r}) has robot {p.robot.name!r} with "
                f"joints {list(p.robot.joint_names)}, problem 0 ({problems[0].name!r}) has "
                f"{robot.name!r} with joints {list(robot.joint_names)}; a stack shares one "
                "robot")
    kinds = {goal_structure(p.goal) for p in problems}
    if len(kinds) > 1:
        raise ValueError("stack_problems: the problems' goals differ in kind or structure "
                         "(joint, joint set, pose goal of which links); a stack shares one")
    world = stack_worlds([p.world for p in problems])
    return Problem(
        robot=robot,
        world=world,
        start=jnp.stack([p.start for p in problems]),
        goal=jax.tree_util.tree_map(lambda *g: jnp.stack(g), *[p.goal for p in problems]),
        name="|".join(p.name for p in problems),
    )


def problem_axes(problem: Problem) -> Problem:
    """``in_axes`` for ``jax.vmap`` over a stacked problem: robot shared, the rest batched."""
    robot_axes = jax.tree_util.tree_map(lambda _: None, problem.robot)
    world_axes = jax.tree_util.tree_map(lambda _: 0, problem.world)
    goal_axes = jax.tree_util.tree_map(lambda _: 0, problem.goal)
    return Problem(robot=robot_axes, world=world_axes, start=0, goal=goal_axes)
