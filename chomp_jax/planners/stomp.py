"""STOMP: stochastic trajectory optimization (Kalakrishnan et al. 2011).

Per iteration: K noisy rollouts θ + ε_k with ε_k ~ N(0, R⁻¹) per joint (R = K, the
smoothness metric), evaluated with ``jax.vmap``; per-timestep costs S(k, t); per-timestep
probabilities P(k, t) = exp(−h (S − min_k S)/(max_k S − min_k S)) normalised over k; the
update δθ(t) = Σ_k P(k, t) ε_k(t) smoothed by M = R⁻¹ with columns scaled so each column's
maximum is 1/n; the best rollouts of the previous iteration are reused.

The lesson's sketch multiplies white noise by K⁻¹ (covariance K⁻², far too smooth and tiny);
here ε = L⁻ᵀz is drawn from N(0, K⁻¹) exactly, from the banded factor K = LLᵀ.
STOMP never calls ``jax.grad``: the cost may be a boolean collision test.
"""

from __future__ import annotations

from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp

from chomp_jax._pytree import pytree_dataclass, static_field
from chomp_jax.linalg import cho_solve_banded, sample_banded
from chomp_jax.planners.base import PlanContext, Planner
from chomp_jax.planners.metric import smooth_limit_correction
from chomp_jax.smoothness import smoothness_per_waypoint
from chomp_jax.trajectory import with_endpoints


@pytree_dataclass
class Stomp(Planner):
    """STOMP: hyperparameters and the planner protocol (``chomp_jax.planners.base``).

    Float fields are traced (sweepable by vmap); the others are static. STOMP never
    differentiates its state cost, so ``solve(..., cost_fn=...)`` may hand it any cost.

    Attributes:
      noise_scale: largest marginal standard deviation (rad) of the exploration noise.
      noise_decay: factor applied to the noise scale after every iteration.
      temperature: h, sharpness of the per-timestep soft-min.
      obstacle_weight: weight of the obstacle and self-collision costs.
      smoothness_weight: weight of the control (smoothness) cost in the total cost Q(θ).
      clearance: ε of the obstacle potential.
      joint_limit_weight: weight of the joint-limit penalty.
      tol: relative change of the cost below which a seed counts as converged.
      seed_noise: scale (rad) of the random seeds.
      polish_clearance_scale: the clearance ε of the obstacle potential while
        ``solve(..., polish_blocks=k)`` polishes a valid trajectory, as a fraction of
        ``clearance`` (the fine check still requires no collision): polishing pulls the
        trajectory shorter and straighter, closer to the obstacles it has already cleared.
      derivative_weights: weights of velocity, acceleration (, jerk) in R = K.
      num_iterations: static iteration budget.
      num_rollouts: static number of rollouts per iteration (reused ones included).
      num_reuse: static number of best rollouts carried to the next iteration.
    """

    noise_scale: float = 0.3
    noise_decay: float = 0.99
    temperature: float = 10.0
    obstacle_weight: float = 1000.0
    smoothness_weight: float = 1.0
    clearance: float = 0.1
    joint_limit_weight: float = 100.0
    tol: float = 1e-5
    seed_noise: float = 0.5
    polish_clearance_scale: float = 0.5
    derivative_weights: tuple = (0.0, 1.0)
    num_iterations: int = static_field(default=200)
    num_rollouts: int = static_field(default=16)
    num_reuse: int = static_field(default=4)

    name: ClassVar[str] = "stomp"
    positive_fields: ClassVar[tuple[str, ...]] = (
        "obstacle_weight", "smoothness_weight", "clearance", "noise_scale", "temperature",
        "noise_decay")
    nonnegative_fields: ClassVar[tuple[str, ...]] = ("joint_limit_weight", "tol", "seed_noise",
                                                     "polish_clearance_scale")

    def validate(self) -> None:
        """``Planner.validate`` plus ``0 <= num_reuse < num_rollouts``."""
        if not 0 <= self.num_reuse < self.num_rollouts:
            raise ValueError(f"Stomp.num_reuse must be in [0, num_rollouts), got "
                             f"{self.num_reuse} with num_rollouts={self.num_rollouts}")
        super().validate()

    def total_cost(self, traj: jax.Array, state_costs: jax.Array) -> jax.Array:
        """Q of a full trajectory (T, dof) given its per-waypoint state costs (T,)."""
        control = smoothness_per_waypoint(traj, jnp.asarray(self.derivative_weights))
        return jnp.sum(state_costs) + self.smoothness_weight * jnp.sum(control)

    def objective(self, ctx: PlanContext, q: jax.Array) -> jax.Array:
        """Σ_t state cost + smoothness over all timesteps, for interior waypoints q (n, dof)."""
        traj = with_endpoints(q, ctx.problem.start, ctx.problem.goal)
        return self.total_cost(traj, ctx.state_cost(traj))

    def init(self, ctx: PlanContext, q0: jax.Array) -> StompState:
        """Initial state for interior waypoints q0 (n, dof)."""
        n = q0.shape[0]
        # R⁻¹ is needed once, for the column maxima of the smoothing matrix M and the
        # marginal variances; it comes from n banded solves (O(n² bw)), never from a dense
        # inverse.
        rinv = ctx.metric.kinv
        col_scale = 1.0 / (n * jnp.max(rinv, axis=0))
        noise_norm = 1.0 / jnp.sqrt(jnp.max(jnp.diagonal(rinv)))
        # Reuse slots start as copies of the seed with infinite cost: never preferred.
        reuse_q = jnp.broadcast_to(q0, (self.num_reuse,) + q0.shape)
        reuse_cost = jnp.full((self.num_reuse, n), jnp.inf, q0.dtype)
        return StompState(
            q0, jnp.asarray(self.noise_scale, q0.dtype), reuse_q, reuse_cost,
            jnp.asarray(jnp.inf, q0.dtype), col_scale, noise_norm,
        )

    def step(self, ctx: PlanContext, state: StompState, key: jax.Array
             ) -> tuple[StompState, jax.Array]:
        """One STOMP iteration.

        Args:
          ctx: problem, metric (R = K) and the per-waypoint state cost (need not be
            differentiable).
          state: ``StompState``.
          key: PRNG key for this iteration's noise.

        Returns:
          (new state, total cost of the new mean).
        """
        problem, metric = ctx.problem, ctx.metric
        n, dof = state.q.shape
        num_new = self.num_rollouts - self.num_reuse
        z = sample_banded(metric.chol, key, (num_new,), num_cols=dof)  # (K', n, dof) ~ N(0, R⁻¹)
        # The last rollout is noiseless: its cost is the cost of the mean, for free.
        eps_new = (z * (state.scale * state.noise_norm)).at[-1].set(0.0)
        roll_new = state.q + eps_new
        trajs = jax.vmap(lambda q: with_endpoints(q, problem.start, problem.goal))(roll_new)
        full_new = jax.vmap(ctx.state_cost)(trajs)  # (K', T), endpoints included
        # S(k, t) per interior timestep. As in the STOMP paper (Kalakrishnan et al. 2011,
        # Table 1) the probabilities use state costs only; the control cost ½θᵀRθ enters
        # through the noise N(0, R⁻¹), the smoothing matrix M and the total cost Q(θ) that
        # tracks progress.
        cost_new = full_new[:, 1:-1]
        # Q of the mean from the noiseless rollout's state costs (not a second evaluation).
        mean_cost = self.total_cost(trajs[-1], full_new[-1])
        rollouts = jnp.concatenate([state.reuse_q, roll_new], axis=0)  # (K, n, dof)
        costs = jnp.concatenate([state.reuse_cost, cost_new], axis=0)  # (K, n)
        eps = rollouts - state.q

        finite = jnp.isfinite(costs)
        big = jnp.where(finite, costs, -jnp.inf)
        lo = jnp.min(jnp.where(finite, costs, jnp.inf), axis=0)
        hi = jnp.max(big, axis=0)
        spread = hi - lo
        # Equal costs at a timestep (e.g. a boolean cost that is 0 everywhere) give equal
        # probabilities instead of 0/0; unused reuse slots (infinite cost) get none.
        norm = jnp.where(spread > 1e-12,
                         (costs - lo) / jnp.where(spread > 1e-12, spread, 1.0), 0.0)
        # exp(−h·norm) normalised over rollouts: norm ∈ [0, 1] is 0 at each timestep's best
        # finite rollout, so the logits' maximum is already 0 and softmax's max-shift (one
        # more reduction) would change nothing.
        weights = jnp.where(finite, jnp.exp(-self.temperature * norm), 0.0)
        prob = weights / jnp.sum(weights, axis=0)  # (K, n)
        delta = jnp.sum(prob[:, :, None] * eps, axis=0)  # (n, dof)
        update = cho_solve_banded(metric.chol, delta * state.col_scale[:, None])  # M δθ
        q = smooth_limit_correction(  # the checked spline through the waypoints too
            state.q + update, metric.kinv, problem.robot.lower, problem.robot.upper,
            start=problem.start, goal=problem.goal)

        # The num_reuse cheapest rollouts, ties to the lower index (as a stable argsort;
        # NaN last), by lax.top_k rather than a full sort.
        total = jnp.sum(costs, axis=1)
        _, keep = jax.lax.top_k(-jnp.where(jnp.isnan(total), jnp.inf, total), self.num_reuse)
        new = StompState(
            q,
            state.scale * self.noise_decay,
            rollouts[keep],
            costs[keep],
            mean_cost,
            state.col_scale,
            state.noise_norm,
        )
        return new, mean_cost


class StompState(NamedTuple):
    """Per-seed STOMP state.

    Attributes:
      q: (n, dof) mean interior waypoints.
      scale: () current noise scale.
      reuse_q: (R, n, dof) best rollouts of the last iteration.
      reuse_cost: (R, n) their per-timestep costs.
      cost: () total cost of the previous mean (from the noiseless rollout).
      col_scale: (n,) 1 / (n · max of column t of R⁻¹): the smoothing matrix M = R⁻¹ diag.
      noise_norm: () 1 / sqrt(max diag R⁻¹): normalises noise to ``noise_scale``.
    """

    q: jax.Array
    scale: jax.Array
    reuse_q: jax.Array
    reuse_cost: jax.Array
    cost: jax.Array
    col_scale: jax.Array
    noise_norm: jax.Array
