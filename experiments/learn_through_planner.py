"""Learning through the planner: fit CHOMP cost weights to demonstrated trajectories.

A few 2-D point-robot problems (a ball of radius 0.1 passing discs) are planned with a
"true" CHOMP obstacle weight and clearance; these plans are the demonstrations. Starting
from wrong values, a gradient method (optax L-BFGS with its line search, or
``--optimizer adam``, on the logarithms of both parameters) minimizes the mean squared
distance between the waypoints planned with the current parameters and the
demonstrations. Each loss evaluation re-plans every problem (one
``jax.vmap`` of ``chomp_jax.solve_differentiable``) and its gradient comes through the
planner: by the implicit function theorem at each optimum (``--mode implicit``, default)
or by differentiating the unrolled iterations (``--mode unrolled``). All in float64.

Writes ``loss.png`` (the loss curve and both parameters against the step), ``table.md``
and ``history.json`` to ``--out`` (default ``runs/learn_through_planner``) and prints the
table. ``meaningful`` counts the plans whose derivative is that of a valid, strict,
stationary local minimum (``DiffResult.meaningful``) at the first and last step.

    python experiments/learn_through_planner.py
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import optax  # noqa: E402

import chomp_jax as cj  # noqa: E402
from chomp_jax.problems.builtin import spheres_world  # noqa: E402
from chomp_jax.trajectory import straight_line  # noqa: E402

NUM_WAYPOINTS = 16
TRUE = {"obstacle_weight": 30.0, "clearance": 0.25}
INITIAL = {"obstacle_weight": 3.0, "clearance": 0.1}

# (disc centre, disc radius, start, goal): each path passes its disc on one side.
SCENES = [
    ((0.0, -0.15, 0.0), 0.5, (-1.5, 0.25), (1.5, 0.35)),
    ((0.1, 0.2, 0.0), 0.4, (-1.5, -0.3), (1.5, -0.2)),
    ((-0.2, 0.0, 0.0), 0.45, (-1.4, 0.6), (1.3, 0.4)),
    ((0.0, 0.0, 0.0), 0.35, (-1.2, -1.0), (1.2, 0.3)),
]


def problems() -> cj.Problem:
    """The scenes as one stacked ``Problem`` (a leading axis of len(SCENES))."""
    robot = cj.point_robot(2, radius=0.1)
    return cj.stack_problems([
        cj.Problem(robot, spheres_world([list(c)], [r]), jnp.asarray(s, jnp.float64),
                   jnp.asarray(g, jnp.float64), f"scene{i}")
        for i, (c, r, s, g) in enumerate(SCENES)])


def make_plan(mode: str, num_iterations: int, num_newton: int):
    """params (log weight, log clearance) ↦ stacked ``DiffResult`` of every scene."""
    batch = problems()
    axes = cj.problem_axes(batch)
    base = cj.Chomp()

    def plan_one(problem, planner):
        init = straight_line(problem.start, problem.goal, NUM_WAYPOINTS)
        return cj.solve_differentiable(problem, planner, init, mode=mode,
                                       num_iterations=num_iterations, num_newton=num_newton,
                                       check_points=256)

    def plan(params):
        planner = dataclasses.replace(base, obstacle_weight=jnp.exp(params["obstacle_weight"]),
                                      clearance=jnp.exp(params["clearance"]))
        return jax.vmap(plan_one, in_axes=(axes, None))(batch, planner)

    return plan


def log_params(values: dict) -> dict:
    return {k: jnp.log(jnp.asarray(v, jnp.float64)) for k, v in values.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("implicit", "unrolled"), default="implicit")
    parser.add_argument("--optimizer", choices=("lbfgs", "adam"), default="lbfgs")
    parser.add_argument("--steps", type=int, default=25)
    parser.add_argument("--learning-rate", type=float, default=0.1, help="Adam's")
    parser.add_argument("--num-iterations", type=int, default=40)
    parser.add_argument("--num-newton", type=int, default=6)
    parser.add_argument("--out", type=Path, default=Path("runs/learn_through_planner"))
    args = parser.parse_args()

    plan = make_plan(args.mode, args.num_iterations, args.num_newton)
    demos = jax.jit(plan)(log_params(TRUE))
    assert bool(jnp.all(demos.meaningful)), "a demonstration is not a valid strict minimum"
    targets = demos.trajectory

    def loss(params):
        res = plan(params)
        return jnp.mean(jnp.sum((res.trajectory - targets) ** 2, axis=-1)), res

    value_and_grad = jax.jit(jax.value_and_grad(loss, has_aux=True))
    if args.optimizer == "lbfgs":
        opt = optax.lbfgs()  # with its zoom line search (Wolfe conditions) on the loss
    else:
        opt = optax.adam(args.learning_rate)
    params = log_params(INITIAL)
    state = opt.init(params)

    @jax.jit
    def update(params, state, value, grads):
        updates, state = opt.update(grads, state, params, value=value, grad=grads,
                                    value_fn=lambda p: loss(p)[0])
        return optax.apply_updates(params, updates), state

    history = []
    t0 = time.perf_counter()
    for step in range(args.steps + 1):
        (value, res), grads = value_and_grad(params)
        history.append(dict(step=step, loss=float(value),
                            meaningful=int(jnp.sum(res.meaningful)),
                            **{k: float(jnp.exp(v)) for k, v in params.items()}))
        if step < args.steps:
            params, state = update(params, state, value, grads)
    seconds = time.perf_counter() - t0

    first, last = history[0], history[-1]
    opt_name = "L-BFGS" if args.optimizer == "lbfgs" else "Adam"
    rows = [("obstacle weight", "obstacle_weight"), ("clearance", "clearance")]
    lines = [
        f"{args.mode} differentiation, {args.steps} {opt_name} steps, {len(SCENES)} scenes, "
        f"T = {NUM_WAYPOINTS}:",
        "",
        "| | true | initial | fitted | relative error |",
        "|---|---|---|---|---|",
        *[f"| {label} | {TRUE[k]:.6g} | {first[k]:.6g} | {last[k]:.6g} | "
          f"{abs(last[k] - TRUE[k]) / TRUE[k]:.1e} |" for label, k in rows],
        f"| loss (mean squared waypoint error) | 0 | {first['loss']:.3e} | {last['loss']:.3e} "
        "| |",
        f"| meaningful plans (of {len(SCENES)}) | | {first['meaningful']} | "
        f"{last['meaningful']} | |",
    ]
    table = "\n".join(lines)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.md").write_text(table + "\n")
    (args.out / "history.json").write_text(json.dumps(
        dict(mode=args.mode, true=TRUE, initial=INITIAL, seconds=seconds, history=history),
        indent=1))
    plot(history, args.out / "loss.png", f"{opt_name} step")
    print(table)
    print(f"\n{args.steps} steps (compile included) in {seconds:.1f} s; wrote "
          f"{args.out / 'loss.png'}, table.md, history.json")


def plot(history: list[dict], path: Path, xlabel: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [h["step"] for h in history]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    axes[0].semilogy(steps, [max(h["loss"], 1e-300) for h in history])
    axes[0].set(xlabel=xlabel, ylabel="loss", title="mean squared waypoint error")
    for ax, key, label in ((axes[1], "obstacle_weight", "obstacle weight"),
                           (axes[2], "clearance", "clearance")):
        ax.plot(steps, [h[key] for h in history], label="fitted")
        ax.axhline(TRUE[key], color="k", ls="--", label="true")
        ax.set(xlabel=xlabel, title=label)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
