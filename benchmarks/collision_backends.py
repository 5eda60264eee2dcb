"""Collision backends: value + gradient time for a batch of Panda configurations.

Usage:
  python -u benchmarks/collision_backends.py [--n 1024] [--scene box/scene0001.yaml]
      [--x64] [--repeats 7] [--margin 0.1] [--kinematics chain mjx]
      [--flag | --flag-only] [--flag-n 64]

Prints, per backend and robot kinematics (``load_robot(kinematics=...)``), compile time and
the best / median wall time of ``jit(vmap(value_and_grad(q -> sum(min(d(q), margin)))))``
over ``n`` random configurations (and of the forward pass alone), plus the accuracy of the
mjx backend against the spheres backend (which matches MuJoCo C to ~1e-15 m, see
tests/test_collision_backends.py).

With ``--flag``, also times kernels compiled with and without the XLA:CPU fusion emitters
(``xla_cpu_use_fusion_emitters``) on ``flag-n`` configurations, plus two non-MJX kernels
(a batched matmul and a ``lax.scan``), to show what the work-around in ``chomp_jax._xla``
costs and saves.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))


def _timeit(fn, *args, repeats):
    import jax

    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return compile_s, min(times), statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1024)
    parser.add_argument("--scene", default="box/scene0001.yaml")
    parser.add_argument("--x64", action="store_true")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--margin", type=float, default=0.1)
    parser.add_argument("--kinematics", nargs="+", default=["chain", "mjx"])
    parser.add_argument("--flag", action="store_true", help="also measure the XLA flag")
    parser.add_argument("--flag-n", type=int, default=64)
    parser.add_argument("--flag-only", action="store_true", help="only the XLA flag table")
    args = parser.parse_args()

    import jax

    if args.x64:
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    from chomp_jax.collision import get_backend
    from chomp_jax.data import mbm_root
    from chomp_jax.problems.mbm import load_scene
    from chomp_jax.robots.mujoco_robot import load_robot

    robots = {k: load_robot(mbm_root() / "panda", kinematics=k)[0] for k in args.kinematics}
    robot = robots[args.kinematics[0]]
    world = load_scene(mbm_root() / "panda" / args.scene)
    rng = np.random.default_rng(0)
    qs = jnp.asarray(rng.uniform(robot.lower, robot.upper, size=(args.n, robot.dof)),
                     dtype=world.boxes.center.dtype)
    margin = args.margin
    print(f"# {args.n} Panda configurations vs {args.scene} "
          f"({int(world.boxes.mask.sum())} boxes, {int(world.cylinders.mask.sum())} cylinders), "
          f"{qs.dtype}, device {jax.devices()[0].device_kind}, {os.cpu_count()} CPUs, "
          f"XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}")

    def value_grad(backend, robot):
        def f(q):
            return jnp.sum(jnp.minimum(backend(robot, world, q), margin))

        return jax.vmap(jax.value_and_grad(f))

    def forward(backend, robot):
        return jax.vmap(lambda q: backend(robot, world, q))

    if args.flag_only:
        rob = load_robot(mbm_root() / "panda", kinematics="mjx")[0]
        _flag_table(jax, jnp, value_grad, forward, get_backend, rob, qs[: args.flag_n], margin,
                    args.repeats)
        return
    print("| backend | kinematics | v+g compile s | v+g best ms | v+g median ms "
          "| fwd compile s | fwd best ms | fwd median ms |")
    print("|---|---|---|---|---|---|---|---|")
    dists = {}
    from chomp_jax.runtime import cpu_jit

    for name in ("spheres", "mjx"):
        backend = get_backend(name, **({"margin": margin} if name == "mjx" else {}))
        for kin, rob in robots.items():
            # As jit_solve and the CLI compile them: the library's XLA:CPU options, with the
            # legacy fusion emitters where MJX kinematics runs (chomp_jax._xla).
            mjx = name == "mjx" or kin == "mjx"
            vg = cpu_jit(value_grad(backend, rob), mjx=mjx)
            c, best, med = _timeit(vg, qs, repeats=args.repeats)
            fwd = cpu_jit(forward(backend, rob), mjx=mjx)
            cf, bestf, medf = _timeit(fwd, qs, repeats=args.repeats)
            dists[name] = np.asarray(fwd(qs))
            print(f"| {name} | {kin} | {c:.1f} | {best * 1e3:.1f} | {med * 1e3:.1f} | {cf:.1f} "
                  f"| {bestf * 1e3:.1f} | {medf * 1e3:.1f} |", flush=True)
    ref = np.minimum(dists["spheres"], margin)
    band = dists["spheres"] < margin
    err = np.abs(dists["mjx"] - ref)
    print(f"\nmjx vs spheres (clipped at margin {margin}): max |diff| {err.max():.2e} m over "
          f"{band.sum()} sphere distances inside the band ({(dists['spheres'] < 0).sum()} "
          f"penetrating), {err[~band].max() if (~band).any() else 0:.2e} m outside")

    if args.flag:
        rob = load_robot(mbm_root() / "panda", kinematics="mjx")[0]
        _flag_table(jax, jnp, value_grad, forward, get_backend, rob, qs[: args.flag_n], margin,
                    args.repeats)


def _best_interleaved(fns, arg, repeats):
    """Best wall time of each compiled fn, runs interleaved so that machine load hits all."""
    import jax

    for fn in fns:
        jax.block_until_ready(fn(arg))
    best = [float("inf")] * len(fns)
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            jax.block_until_ready(fn(arg))
            best[i] = min(best[i], time.perf_counter() - t0)
    return best


def _flag_table(jax, jnp, value_grad, forward, get_backend, robot, qs, margin, repeats):
    """Time each kernel compiled with and without the legacy XLA:CPU fusion emitters."""
    from chomp_jax.linalg.banded import cho_solve_banded, cholesky_banded
    from chomp_jax.robots.chain import with_chain_kinematics

    chain = with_chain_kinematics(robot)
    key = jax.random.PRNGKey(0)
    a = jax.random.normal(key, (64, 256, 256), qs.dtype)
    x = jax.random.normal(key, (1024, 64), qs.dtype)
    w = jax.random.normal(key, (64, 64), qs.dtype) / 8
    n_wp, bw = 48, 3
    ab = jnp.zeros((bw + 1, n_wp), qs.dtype).at[0].set(6.0).at[1].set(-4.0).at[2].set(1.0)
    rhs = jax.random.normal(key, (256, n_wp, 7), qs.dtype)

    def scan_fn(x):
        def body(h, _):
            h = jnp.tanh(h @ w) + 0.1 * h
            return h, jnp.sum(h)

        return jax.lax.scan(body, x, None, length=200)

    def banded(r):  # CHOMP's covariant step: factor K once, two triangular solves per rhs
        lb = cholesky_banded(ab)
        return jax.vmap(lambda b: cho_solve_banded(lb, b))(r)

    spheres, mjx_b = get_backend("spheres"), get_backend("mjx", margin=margin)
    n = qs.shape[0]
    kernels = [
        ("batched matmul 64x256^3", lambda a: a @ a, a),
        ("lax.scan 200 steps (1024x64 tanh MLP)", scan_fn, x),
        ("banded Cholesky + 256 cho_solves (48x7, bw 3)", banded, rhs),
        (f"chain fk + spheres fwd, {n} configs", forward(spheres, chain), qs),
        (f"chain fk + spheres value+grad, {n} configs", value_grad(spheres, chain), qs),
        (f"MJX fk + spheres fwd, {n} configs", forward(spheres, robot), qs),
        (f"MJX fk + spheres value+grad, {n} configs", value_grad(spheres, robot), qs),
        (f"chain fk + mjx fwd, {n} configs", forward(mjx_b, chain), qs),
        (f"chain fk + mjx value+grad, {n} configs", value_grad(mjx_b, chain), qs),
        ("MJX fk, 1 config", robot.sphere_centers, qs[0]),
        ("chain fk, 1 config", chain.sphere_centers, qs[0]),
    ]
    print("\n| kernel | emitters ON best ms | emitters OFF (chomp_jax) best ms | OFF/ON |")
    print("|---|---|---|---|")
    for name, fn, arg in kernels:
        fns = [jax.jit(fn, compiler_options={"xla_cpu_use_fusion_emitters": on})
               for on in (True, False)]
        on_s, off_s = _best_interleaved(fns, arg, repeats)
        print(f"| {name} | {on_s * 1e3:.2f} | {off_s * 1e3:.2f} | {off_s / on_s:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
