"""CHOMP: covariant gradient descent on smoothness + obstacle cost (Zucker et al. 2013)."""

from __future__ import annotations

from typing import Any, ClassVar, Literal, NamedTuple

import jax
import jax.numpy as jnp
import optax

from chomp_jax._pytree import pytree_dataclass, static_field
from chomp_jax.planners.base import PlanContext, Planner
from chomp_jax.planners.metric import smooth_limit_correction
from chomp_jax.planners.optax_transform import covariant_preconditioner, scale_to_max_abs
from chomp_jax.smoothness import smoothness_cost_direct
from chomp_jax.trajectory import with_endpoints


@pytree_dataclass
class Chomp(Planner):
    """CHOMP: hyperparameters and the planner protocol (``chomp_jax.planners.base``).

    Float fields are traced (sweepable by vmap); the others are static.

    Attributes:
      step_size: α in q ← q − α K⁻¹∇U; α = 1 solves the smoothness term in one step.
      obstacle_weight: λ, weight of the obstacle and self-collision costs.
      smoothness_weight: weight of the smoothness cost.
      clearance: ε of the obstacle potential (world units: metres for arms).
      joint_limit_weight: weight of the quadratic joint-limit penalty.
      max_update: largest change of any joint at any waypoint in one step; the whole
        update is scaled down (never clipped elementwise), so it stays smooth.
      tol: relative change of the cost below which a seed counts as converged.
      seed_noise: scale (rad) of the random seeds (via points and smooth perturbations).
      momentum: momentum of the ``"optax"`` variant (the default; unused by
        ``"covariant"``).
      polish_clearance_scale: the clearance ε of the obstacle potential while
        ``solve(..., polish_blocks=k)`` polishes a valid trajectory, as a fraction of
        ``clearance`` (the fine check still requires no collision): polishing pulls the
        trajectory shorter and straighter, closer to the obstacles it has already cleared.
      derivative_weights: weights of velocity, acceleration (and jerk) in K; the length
        (static) is the bandwidth of K. Default (0, 1): the classic acceleration-only
        CHOMP metric. (0, 1, 1) adds jerk: the spline through the waypoints (the curve
        that is checked and timed) bends less and times faster, but the stiffer metric
        leaves collisions less often on its own, so the global stage runs more
        (``benchmarks/README.md`` compares them).
      num_iterations: static iteration budget.
      variant: static, ``"optax"`` (default: the covariant preconditioner chained with
        optax momentum, see ``chomp_optax_chain``) or ``"covariant"`` (plain CHOMP, no
        momentum). On the MotionBenchMaker scenes the momentum's steps leave collision in
        fewer iterations on an arm with many joints, and solved more problems
        (``benchmarks/README.md``, "Momentum by default").
    """

    step_size: float = 0.3
    obstacle_weight: float = 1000.0
    smoothness_weight: float = 1.0
    clearance: float = 0.1
    joint_limit_weight: float = 100.0
    max_update: float = 0.1
    tol: float = 1e-5
    seed_noise: float = 0.5
    momentum: float = 0.5
    polish_clearance_scale: float = 0.5
    derivative_weights: tuple = (0.0, 1.0)
    num_iterations: int = static_field(default=200)
    variant: Literal["covariant", "optax"] = static_field(default="optax")

    name: ClassVar[str] = "chomp"
    needs_gradient: ClassVar[bool] = True
    positive_fields: ClassVar[tuple[str, ...]] = (
        "step_size", "obstacle_weight", "smoothness_weight", "clearance", "max_update")
    nonnegative_fields: ClassVar[tuple[str, ...]] = (
        "joint_limit_weight", "tol", "seed_noise", "momentum", "polish_clearance_scale")

    def init(self, ctx: PlanContext, q0: jax.Array) -> ChompState:
        """Initial state for interior waypoints q0 (n, dof); its cost comes with the first step."""
        # Plain CHOMP keeps no optimizer state: an unused (n, dof) momentum buffer would be
        # copied through every jitted step.
        opt_state = (chomp_optax_chain(self, ctx.metric.chol).init(q0)
                     if self.variant == "optax" else ())
        return ChompState(q0, opt_state, jnp.asarray(jnp.inf, q0.dtype))

    def objective(self, ctx: PlanContext, q: jax.Array) -> jax.Array:
        """U(q) = w_s Φ_smooth + Σ_t state costs, for interior waypoints q (n, dof)."""
        problem = ctx.problem
        traj = with_endpoints(q, problem.start, problem.goal)
        state = ctx.state_cost(traj)
        # ½Σ w_d‖A_d q̃‖² from the differences themselves: equal to ½qᵀKq + bᵀq + c, with the
        # same gradient Kq + b, but without the float32 cancellation of its large terms.
        smooth = smoothness_cost_direct(traj, jnp.asarray(self.derivative_weights))
        return self.smoothness_weight * smooth + jnp.sum(state)

    def step(self, ctx: PlanContext, state: ChompState, key: jax.Array
             ) -> tuple[ChompState, jax.Array]:
        """One CHOMP iteration: q ← q − α K⁻¹∇U(q), capped, then smooth joint-limit correction.

        Args:
          ctx: problem, metric and state cost.
          state: ``ChompState``.
          key: unused (CHOMP is deterministic).

        Returns:
          (new state, U(state.q)): the cost of the iterate the gradient was taken at.
        """
        del key
        metric = ctx.metric
        cost, grad = jax.value_and_grad(lambda q: self.objective(ctx, q))(state.q)
        if self.variant == "optax":
            updates, opt_state = chomp_optax_chain(self, metric.chol).update(
                grad, state.opt_state)
        elif self.variant == "covariant":
            # Plain CHOMP: one preconditioned step, capped (as a whole) at max_update.
            step = covariant_preconditioner(metric.chol).update(grad, None)[0] * self.step_size
            updates = -scale_to_max_abs(self.max_update).update(step, None)[0]
            opt_state = state.opt_state
        else:
            raise ValueError(f"Chomp.variant must be 'covariant' or 'optax', "
                             f"got {self.variant!r}")
        # The spline through the waypoints (the checked curve) is kept inside the limits too.
        q = smooth_limit_correction(
            state.q + updates, metric.kinv, ctx.problem.robot.lower, ctx.problem.robot.upper,
            start=ctx.problem.start, goal=ctx.problem.goal)
        return ChompState(q, opt_state, cost), cost


class ChompState(NamedTuple):
    """Per-seed CHOMP state.

    Attributes:
      q: (n, dof) interior waypoints.
      opt_state: optax state of the ``"optax"`` variant (``()`` for ``"covariant"``).
      cost: () U at the previous iterate (the value that came with its gradient), so that
        one iteration evaluates the costs once.
    """

    q: jax.Array
    opt_state: Any
    cost: jax.Array


def chomp_optax_chain(cfg: Chomp, chol: jax.Array) -> optax.GradientTransformation:
    """The CHOMP update as an optax chain (used by ``variant="optax"``).

    covariant preconditioning (K⁻¹) → momentum → cap at ``max_update`` → scale by −α.

    Args:
      cfg: hyperparameters (may be traced inside jit).
      chol: banded Cholesky factor of K.

    Returns:
      An ``optax.GradientTransformation`` on (n, dof) gradients.
    """
    return optax.chain(
        covariant_preconditioner(chol),
        optax.trace(decay=cfg.momentum),
        optax.scale(cfg.step_size),
        scale_to_max_abs(cfg.max_update),
        optax.scale(-1.0),
    )
