"""Time of the forward kinematics and of the checks' self-pair minimum, per robot.

For each robot folder under ``motionbenchmaker/`` it prints, in µs per configuration
(median of ``--repeats`` calls of one jitted, vmapped function over random configurations
within the limits, float32):

* the sphere centres (``Robot.sphere_centers``), value alone and value with the gradient
  of a random linear function of them (``--fk-configs``, default 256: the configurations
  of one CHOMP iteration of 8 seeds), with their StableHLO line counts;
* the smallest self-pair distance of each configuration in four layouts: the merged
  rectangles the checks use (``Robot.self_min_distance``, ``geometry.pair_cost.block_layout``),
  the robot's blocks one by one (``Robot.self_distances``), one gather of every pair, and
  all S × S distances from the Gram matrix, masked to the pairs (``--check-configs``,
  default 1,056: one fine-check chunk with the waypoints), with each layout's StableHLO
  line count.

Run it with ``PYTHONPATH`` set to another checkout to time that code's kinematics on the
same machine (the before / after pairs in ``benchmarks/README.md``).

    python experiments/kernel_layouts.py --robot panda --robot baxter
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax import runtime
from chomp_jax.data import mbm_root
from chomp_jax.robots.mujoco_robot import load_robot


def per_config_us(fn, x, repeats: int) -> float:
    """Median time of ``fn(x)`` over ``repeats`` calls after a warm-up, µs per row of x."""
    jax.block_until_ready(fn(x))
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(x))
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)) * 1e6 / x.shape[0]


def gram_distances(x: jax.Array, r: jax.Array) -> jax.Array:
    """(S, S) sphere distances from the Gram matrix (``geometry.pair_cost``'s dense layout)."""
    sq = jnp.sum(x * x, axis=-1)
    d2 = sq[:, None] + sq[None, :] - 2.0 * (x @ x.T)
    return jnp.sqrt(jnp.maximum(d2, 1e-12)) - r[:, None] - r[None, :]


def self_min_layouts(robot) -> dict:
    """The per-configuration self minimum in four layouts (same values).

    The gather is ``Robot.self_distances`` of the same robot without blocks (its fallback
    layout); the dense one the Gram-matrix distances of ``geometry.pair_cost``.
    """
    i, j = np.asarray(robot.self_pairs).T
    mask = np.zeros((robot.num_spheres,) * 2, bool)
    mask[i, j] = True
    unblocked = dataclasses.replace(robot, self_blocks=())

    def merged(c):
        return robot.self_min_distance(c)

    def blocks(c):
        return jnp.min(robot.self_distances(c), axis=-1)

    def gather(c):
        return jnp.min(unblocked.self_distances(c), axis=-1)

    def dense(c):
        d = jax.vmap(lambda x: gram_distances(x, robot.radii))(c)
        return jnp.min(jnp.where(mask, d, jnp.inf), axis=(-1, -2))

    return {"merged rectangles (the checks')": merged, "blocks": blocks, "gather": gather,
            "dense (Gram)": dense}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", action="append", help="robot folder (repeatable; default "
                    "panda and baxter)")
    ap.add_argument("--fk-configs", type=int, default=256)
    ap.add_argument("--check-configs", type=int, default=1056)
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args(argv)
    rows = []
    for name in args.robot or ["panda", "baxter"]:
        robot, _ = load_robot(mbm_root() / name)
        rng = np.random.default_rng(0)
        qs = jnp.asarray(rng.uniform(robot.lower, robot.upper,
                                     (max(args.fk_configs, args.check_configs), robot.dof)),
                         jnp.float32)
        w = jnp.asarray(rng.normal(size=(robot.num_spheres, 3)), jnp.float32)
        fk = runtime.cpu_jit(jax.vmap(robot.sphere_centers))
        fk_vg = runtime.cpu_jit(jax.vmap(jax.value_and_grad(
            lambda q, robot=robot, w=w: jnp.sum(robot.sphere_centers(q) * w))))
        q_fk = qs[:args.fk_configs]
        for kernel, fn in (("sphere centres, value", fk),
                           ("sphere centres, value and gradient", fk_vg)):
            rows.append((name, kernel, per_config_us(fn, q_fk, args.repeats),
                         f"{fn.lower(q_fk).as_text().count(chr(10)):,}"))
        x = fk(qs[:args.check_configs])
        ref = None
        for layout, fn in self_min_layouts(robot).items():
            jitted = runtime.cpu_jit(fn)
            got = np.asarray(jitted(x))
            ref = got if ref is None else ref
            if not np.allclose(got, ref, atol=1e-5):
                raise SystemExit(f"{name}: layout {layout!r} disagrees with the first")
            rows.append((name, f"self minimum, {layout}", per_config_us(jitted, x, args.repeats),
                         f"{jitted.lower(x).as_text().count(chr(10)):,}"))
    print(f"µs per configuration (kinematics over {args.fk_configs}, self minimum over "
          f"{args.check_configs} configurations)\n")
    print("| robot | kernel | µs / configuration | StableHLO lines |")
    print("|---|---|---|---|")
    for name, kernel, us, lines in rows:
        print(f"| {name} | {kernel} | {us:.3f} | {lines or '—'} |")


if __name__ == "__main__":
    main()
