"""Time of each cost term of one CHOMP iteration, old layouts against the library's, interleaved.

On the first problem of a MotionBenchMaker scene of any robot folder, with the seeds a
solve starts from (T = 32, 8 seeds, as the mbm configs), it jits the value and gradient
(over all seeds, ``jax.vmap``) of: the sphere centres alone (forward kinematics), the world
term (``costs.obstacle_costs``), the self-collision term (``costs.self_collision_costs``)
and the whole CHOMP objective, next to reference layouts kept here for comparison:

* ``world_min_autodiff``: the world term with the minimum over obstacles differentiated by
  autodiff through every sphere-obstacle pair (the layout before ``world_distance``
  re-evaluated only the nearest obstacle);
* ``self_dense``: the self term on the dense S × S Gram layout (``Robot.self_cost``
  without ``self_blocks``, the layout of pairs that form no few rectangles; a loaded robot
  checks whole link pairs, whose pairs ``robots.base.block_order`` puts in blocks).

``world+self`` is the two collision terms in one jitted function: more than the sum of the
two alone where their batched intermediates outgrow the cache (``Robot.self_cost`` maps over
configurations one at a time for that reason, ``SELF_MAP_ENTRIES``; ``benchmarks/README.md``).

The calls are interleaved (A, B, C, ... per repetition) so that machine load weighs on all
alike; prints the median per term in ms, and each term's values against its reference.

    python experiments/profile_terms.py --robot baxter bookshelf_tall_medium
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax import Chomp, runtime
from chomp_jax.costs import obstacle_costs, obstacle_potential, self_collision_costs
from chomp_jax.data import mbm_root
from chomp_jax.geometry.distance import obstacle_distances
from chomp_jax.numerics import safe_norm
from chomp_jax.problems.mbm import load_scene_folder
from chomp_jax.robots.mujoco_robot import load_robot
from chomp_jax.solver.seeds import make_seeds
from chomp_jax.solver.solve import plan_context


def world_min_autodiff(prob, traj, clearance):
    """The world term with ``min`` over every sphere-obstacle pair under autodiff."""
    robot = prob.robot
    dt = 1.0 / (traj.shape[0] - 1)
    centers = robot.sphere_centers(traj)
    dist = jnp.min(obstacle_distances(prob.world, centers, robot.radii), axis=-1)
    speed = safe_norm(jnp.gradient(centers, dt, axis=0), axis=-1)
    return jnp.sum(obstacle_potential(dist, clearance) * speed, axis=-1) * dt


def self_dense(prob, traj, clearance):
    """The self term on the dense Gram layout."""
    dense = replace(prob.robot, self_blocks=())
    return self_collision_costs(replace(prob, robot=dense), traj, clearance)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--robot", default="baxter", help="robot folder under motionbenchmaker/")
    ap.add_argument("--num-seeds", type=int, default=8)
    ap.add_argument("--reps", type=int, default=15)
    args = ap.parse_args()
    robot, _ = load_robot(mbm_root() / args.robot)
    prob = load_scene_folder(mbm_root() / args.robot / args.scene, robot, limit=1)[0]
    planner = Chomp()
    ctx = plan_context(prob, planner, 32)
    seeds = make_seeds(prob, ctx.metric, jax.random.PRNGKey(0), args.num_seeds, 32,
                       planner.seed_noise)
    eps = planner.clearance
    terms = {
        "fk": lambda t: jnp.sum(prob.robot.sphere_centers(t)),
        "world": lambda t: jnp.sum(obstacle_costs(prob, t, eps)),
        "world_min_autodiff": lambda t: jnp.sum(world_min_autodiff(prob, t, eps)),
        "self": lambda t: jnp.sum(self_collision_costs(prob, t, eps)),
        "self_dense": lambda t: jnp.sum(self_dense(prob, t, eps)),
        "world+self": lambda t: jnp.sum(obstacle_costs(prob, t, eps))
        + jnp.sum(self_collision_costs(prob, t, eps)),
        "objective": lambda t: planner.objective(ctx, t[1:-1]),
    }
    fns = {k: runtime.cpu_jit(jax.vmap(jax.value_and_grad(f))) for k, f in terms.items()}
    vals = {}
    for k, f in fns.items():
        vals[k] = jax.block_until_ready(f(seeds))
    times = {k: [] for k in fns}
    for _ in range(args.reps):
        for k, f in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(f(seeds))
            times[k].append(time.perf_counter() - t0)
    print(f"robot {robot.name}: dof {robot.dof}, spheres {robot.num_spheres}, "
          f"self pairs {robot.self_pairs.shape[0]}, {args.num_seeds} seeds x T = 32")
    print("| term | median (ms) | max |value - reference| | max |grad - reference| |")
    print("|---|---|---|---|")
    ref = {"world": "world_min_autodiff", "self": "self_dense"}
    for k in fns:
        dv = dg = ""
        if k in ref:
            (v0, g0), (v1, g1) = vals[ref[k]], vals[k]
            dv = f"{float(jnp.max(jnp.abs(v1 - v0))):.2e}"
            dg = f"{float(jnp.max(jnp.abs(g1 - g0))):.2e}"
        print(f"| {k} | {1e3 * np.median(times[k]):.2f} | {dv} | {dg} |")


if __name__ == "__main__":
    main()
