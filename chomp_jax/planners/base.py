"""The planner protocol: what CHOMP, STOMP and future planners implement.

A planner is a frozen pytree dataclass of hyperparameters (``chomp_jax._pytree``): float
fields are traced (``jax.vmap`` sweeps them in one compile), fields made with
``static_field`` (iteration budget, rollout count, variant) are static. It implements three
pure functions on a per-seed state, in the manner of optax's ``init``/``update`` and
optimistix's ``init``/``step``:

* ``init(ctx, q0) -> state``: the state for interior waypoints q0 (n, dof);
* ``step(ctx, state, key) -> (state, cost)``: one iteration; ``cost`` is the objective of
  an iterate of this step (CHOMP: the one the gradient was taken at; STOMP: the new mean);
* ``objective(ctx, q) -> ()``: the planner's own total cost of interior waypoints q.

Every state has the fields ``q`` ((n, dof) interior waypoints) and ``cost`` (() the cost
returned with them); the solve loop (``chomp_jax.solver``) reads nothing else. The loop
vmaps ``init`` and ``step`` over seeds, checks the seeds at fine resolution between blocks
of steps and restarts stalled ones; planners never decide success.

``PlanContext`` carries what a step needs besides its state: the problem, the factored
smoothness metric and the per-waypoint state cost (obstacle, self-collision and joint-limit
terms by default, or a user's cost function, plus the user's ``CostTerm`` s, which
``chomp_jax.solver.plan_context`` adds; a planner needs no code of its own for them).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, ClassVar

import jax
import numpy as np

from chomp_jax.collision import CollisionBackend
from chomp_jax.costs import collision_state_costs
from chomp_jax.planners.metric import Metric

StateCost = Callable[[jax.Array], jax.Array]
"""Per-waypoint state cost ``f(traj (T, dof)) -> (T,)`` of one full trajectory."""


@dataclasses.dataclass(frozen=True)
class PlanContext:
    """What every planner step sees besides its own state (built inside the traced solve).

    Attributes:
      problem: the ``Problem`` (robot, world, start, goal).
      metric: the factored smoothness metric of the problem (``make_metric``).
      state_cost: per-waypoint state cost of a full trajectory (``StateCost``).
    """

    problem: Any
    metric: Metric
    state_cost: StateCost


class Planner:
    """Base class of planners; subclasses are ``pytree_dataclass`` es.

    Subclasses define the hyperparameter fields (at least ``obstacle_weight``,
    ``clearance``, ``joint_limit_weight``, ``tol``, ``seed_noise``, ``derivative_weights``
    and a static ``num_iterations``), ``name`` and the three protocol methods.

    Attributes:
      name: the planner's config name (``chomp_jax.planners.PLANNERS``).
      needs_gradient: the planner differentiates the state cost, so a user cost must be
        differentiable.
      positive_fields: float fields that must be positive and finite.
      nonnegative_fields: float fields that must be >= 0 and finite.
    """

    name: ClassVar[str] = ""
    needs_gradient: ClassVar[bool] = False
    positive_fields: ClassVar[tuple[str, ...]] = ()
    nonnegative_fields: ClassVar[tuple[str, ...]] = ()

    def init(self, ctx: PlanContext, q0: jax.Array) -> Any:
        """Initial state for interior waypoints q0 (n, dof)."""
        raise NotImplementedError

    def step(self, ctx: PlanContext, state: Any, key: jax.Array) -> tuple[Any, jax.Array]:
        """One iteration: (new state, cost)."""
        raise NotImplementedError

    def objective(self, ctx: PlanContext, q: jax.Array) -> jax.Array:
        """The planner's total cost of interior waypoints q (n, dof)."""
        raise NotImplementedError

    def state_cost(self, problem: Any, backend: CollisionBackend) -> StateCost:
        """The default per-waypoint state cost: obstacle, self-collision, joint limits.

        Args:
          problem: the ``Problem``.
          backend: the static collision backend.

        Returns:
          ``f(traj (T, dof)) -> (T,)`` weighted by this planner's ``obstacle_weight``,
          ``clearance`` and ``joint_limit_weight``.
        """
        return lambda traj: collision_state_costs(
            problem, traj, self.obstacle_weight, self.clearance, self.joint_limit_weight,
            backend)

    def validate(self) -> None:
        """Raise ``ValueError`` for hyperparameters out of range (concrete values only).

        Checks ``positive_fields`` > 0, ``nonnegative_fields`` >= 0 (all finite), the
        derivative weights (non-negative, velocity or acceleration positive: a jerk-only K
        is singular with fixed endpoints) and ``num_iterations >= 1``. Subclasses add
        their own checks.
        """
        cls = type(self).__name__
        for name in self.positive_fields:
            v = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(f"{cls}.{name} must be positive and finite, got {v}")
        for name in self.nonnegative_fields:
            v = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"{cls}.{name} must be >= 0, got {v}")
        w = np.asarray(self.derivative_weights, dtype=float)
        if w.ndim < 1 or w.shape[0] < 1 or np.any(w < 0) or not np.all(np.isfinite(w)):
            raise ValueError(f"derivative_weights must be non-negative, got {w}")
        if not np.all(np.any(w[:2] > 0, axis=0)):
            raise ValueError("derivative_weights: the velocity or acceleration weight must be "
                             f"positive (a jerk-only K is singular with fixed endpoints), got {w}")
        if int(self.num_iterations) < 1:
            raise ValueError(f"num_iterations must be >= 1, got {self.num_iterations}")
