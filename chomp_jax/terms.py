"""User cost terms as data: costs and constraints added to the built-in objective.

A ``CostTerm`` is a small pytree: a static function ``fn`` of (problem, configurations) or
of (problem, trajectory), a traced ``weight`` (and ``margin``, and optional traced
``params``), a static ``kind`` (``"cost"`` or ``"constraint"``), ``scope`` and ``name``.
``chomp_jax.solve(problem, planner, key, terms)`` adds the terms to the planner's built-in
state costs (obstacles, self-collision, joint limits): CHOMP differentiates the sum by
autodiff, STOMP only evaluates it, so a STOMP term may be any function (a boolean test, a
lookup); and the fine check enforces every constraint (``chomp_jax.fine_check``).

Per-configuration terms (``scope="configuration"``, the default) see a batch of
configurations q (N, dof) and return one value per configuration (N,); trajectory terms
(``scope="trajectory"``) see the whole trajectory (T, dof), endpoints included, and return
a scalar. How each kind enters the objective and the check (dt = 1/(T − 1), the Riemann
step of the built-in costs, so a weight means the same at any number of waypoints):

================  =====================================  ====================================
term              objective contribution                 fine check
================  =====================================  ====================================
cost, config.     ``weight · Σ_t f(q_t) · dt``           not checked
cost, traj.       ``weight · J(ξ)``                      not checked
constraint, cfg.  ``weight · Σ_t c(g(q_t); margin) dt``  g ≥ 0 at every checked configuration
constraint, traj  ``weight · c(g(ξ); margin)``           g(ξ) ≥ 0 on the waypoints
================  =====================================  ====================================

with c the CHOMP obstacle potential (``chomp_jax.costs.obstacle_potential``) applied to g as
if it were a signed distance with clearance ``margin``: c(g) = −g + margin/2 for g < 0,
(g − margin)²/(2 margin) for 0 ≤ g < margin, 0 beyond. This is the hinge-with-margin
choice: the penalty is C¹, zero wherever g ≥ margin, and its slope stays ``weight · dt`` all
the way into the violated region, so the optimizer is pushed to g ≥ 0 instead of settling
at a small violation (a squared hinge weight · max(0, −g)² has zero slope at g = 0: its
optimum always violates an active constraint by O(1/weight), which the check would then
reject). Constraints are what the fine check enforces; the penalty only steers the
optimizer there.

Trajectory terms enter STOMP's per-timestep costs spread evenly, J/T per waypoint (their
sum is J); per-configuration terms enter at their own waypoint.

Terms travel as the fourth positional argument of ``solve`` (a pytree beside the planner),
not on the ``Problem`` and not as a static option: their weights are traced, so
``jax.vmap(solve, in_axes=(None, None, None, axes))`` sweeps a weight in one compile
(``CostTerm.axes``), and a batch of problems shares one tuple of terms (their functions are
static, so every member of a batch has the same terms anyway); problems stay what files
describe (scenes, requests) and stacking, padding and validation of problems are untouched.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp

from chomp_jax._pytree import pytree_dataclass, static_field
from chomp_jax.costs import obstacle_potential

KINDS = ("cost", "constraint")
"""Values of ``CostTerm.kind``."""

SCOPES = ("configuration", "trajectory")
"""Values of ``CostTerm.scope``."""


@pytree_dataclass
class CostTerm:
    """One user cost or constraint (a pytree: ``weight``, ``margin``, ``params`` traced).

    Attributes:
      fn: static pure function. ``scope="configuration"``: ``fn(problem, q) -> (N,)`` for
        configurations q (N, dof); ``scope="trajectory"``: ``fn(problem, traj) -> ()`` for
        a full trajectory (T, dof), endpoints included. With ``params`` given it is called
        ``fn(problem, x, params)``. Differentiable (float output) for CHOMP; anything
        jittable for STOMP (a boolean output counts as 0/1). A function is hashed by
        identity: define it once, not in a loop, or every solve recompiles.
      weight: traced weight ≥ 0 of the term in the objective.
      kind: static, ``"cost"`` (added to the objective) or ``"constraint"`` (g ≥ 0 when
        satisfied; penalized as in the module docstring and enforced by the fine check).
      scope: static, ``"configuration"`` or ``"trajectory"``.
      name: static label (reports, error messages).
      margin: traced clearance > 0 of a constraint's penalty, in the units of g: the
        optimizer aims at g ≥ margin, the check accepts g ≥ 0 (unused by costs).
      params: optional traced pytree handed to ``fn`` (a table height, a target point), so
        it can be swept by ``jax.vmap`` without recompiling; None: ``fn`` takes two
        arguments.
    """

    fn: Callable = static_field()
    weight: Any = 1.0
    kind: str = static_field(default="cost")
    scope: str = static_field(default="configuration")
    name: str = static_field(default="")
    margin: Any = 0.01
    params: Any = None

    def __post_init__(self) -> None:
        # Static fields only: leaves may be tracers or axis specs when JAX rebuilds a term.
        label = self.label
        if not callable(self.fn):
            raise ValueError(f"CostTerm {label}: fn must be callable, got "
                             f"{type(self.fn).__name__}")
        if self.kind not in KINDS:
            raise ValueError(f"CostTerm {label}: kind must be one of {KINDS}, got "
                             f"{self.kind!r}")
        if self.scope not in SCOPES:
            raise ValueError(f"CostTerm {label}: scope must be one of {SCOPES}, got "
                             f"{self.scope!r}")
        if not isinstance(self.name, str):
            raise ValueError(f"CostTerm: name must be a string, got {self.name!r}")

    @property
    def label(self) -> str:
        """``name`` in quotes, or the function's name where no name was given."""
        return repr(self.name) if self.name else f"<{getattr(self.fn, '__name__', 'fn')}>"

    @property
    def is_constraint(self) -> bool:
        """The term is a constraint (``kind == "constraint"``)."""
        return self.kind == "constraint"

    def raw(self, problem: Any, x: jax.Array) -> jax.Array:
        """``fn`` on configurations (N, dof) or a trajectory (T, dof), output checked.

        Args:
          problem: the ``Problem``.
          x: (N, dof) configurations (``scope="configuration"``) or (T, dof) trajectory.

        Returns:
          (N,) or () values as floats (a boolean or integer output is cast).

        Raises:
          ValueError: the output has the wrong shape (at trace time, before XLA runs).
        """
        out = self.fn(problem, x) if self.params is None else self.fn(problem, x,
                                                                      self.params)
        out = jnp.asarray(out)
        want = x.shape[:1] if self.scope == "configuration" else ()
        if out.shape != want:
            what = (f"fn(problem, q) with q of shape {x.shape} must return shape {want} "
                    "(one value per configuration)" if self.scope == "configuration" else
                    f"fn(problem, traj) with traj of shape {x.shape} must return a scalar "
                    "(shape ())")
            raise ValueError(f"CostTerm {self.label}: {what}, got {out.shape}")
        if not jnp.issubdtype(out.dtype, jnp.floating):
            out = out.astype(x.dtype)
        return out

    def per_waypoint(self, problem: Any, traj: jax.Array) -> jax.Array:
        """Unweighted per-waypoint contribution (T,) of a full trajectory (T, dof).

        Costs: f(q_t)·dt, or J/T for a trajectory term; constraints: c(g(q_t); margin)·dt,
        or c(g(ξ); margin)/T. Its sum is ``value``.
        """
        num = traj.shape[0]
        if self.scope == "trajectory":
            v = self.raw(problem, traj)
            if self.is_constraint:
                v = obstacle_potential(v, self.margin)
            return jnp.full((num,), v / num, traj.dtype)
        v = self.raw(problem, traj)
        if self.is_constraint:
            v = obstacle_potential(v, self.margin)
        return v * (1.0 / (num - 1))

    def value(self, problem: Any, traj: jax.Array) -> jax.Array:
        """Unweighted value () of the term on a full trajectory (T, dof).

        ``Σ_t f(q_t) dt`` or ``J(ξ)`` for costs, the unweighted penalty for constraints:
        the term adds ``weight · value`` to the objective.
        """
        if self.scope == "trajectory":
            v = self.raw(problem, traj)
            return obstacle_potential(v, self.margin) if self.is_constraint else v
        return jnp.sum(self.per_waypoint(problem, traj))

    def axes(self, **fields: Any) -> CostTerm:
        """An ``in_axes`` spec for ``jax.vmap``: the named leaves mapped, all others None.

        Example:
          >>> sweep = dataclasses.replace(term, weight=jnp.array([1.0, 10.0, 100.0]))
          >>> jax.vmap(solve, in_axes=(None, None, None, (term.axes(weight=0),)))(
          ...     problem, planner, key, (sweep,))

        Args:
          **fields: leaf field (``weight``, ``margin``, ``params``) -> axis.

        Returns:
          A ``CostTerm`` of axes with this term's static fields.
        """
        bad = set(fields) - {"weight", "margin", "params"}
        if bad:
            raise ValueError(f"CostTerm.axes: only weight, margin and params can be "
                             f"mapped, got {sorted(bad)}")
        spec = {"weight": None, "margin": None, "params": None}
        if self.params is not None:
            spec["params"] = jax.tree_util.tree_map(lambda _: None, self.params)
        spec.update(fields)
        return dataclasses.replace(self, **spec)


def as_terms(terms: Any) -> tuple[CostTerm, ...]:
    """``terms`` as a tuple of ``CostTerm`` (None, one term or a sequence of terms).

    Raises:
      ValueError: an element is not a ``CostTerm``.
    """
    if terms is None:
        return ()
    if isinstance(terms, CostTerm):
        return (terms,)
    if not isinstance(terms, Sequence) or isinstance(terms, str):
        raise ValueError(f"terms must be a CostTerm or a sequence of CostTerm, got "
                         f"{type(terms).__name__}")
    for i, t in enumerate(terms):
        if not isinstance(t, CostTerm):
            raise ValueError(f"terms[{i}] must be a chomp_jax.CostTerm, got "
                             f"{type(t).__name__}")
    return tuple(terms)


def check_scalar_leaves(terms: Sequence[CostTerm]) -> None:
    """Raise ``ValueError`` where a term's weight or margin is not a scalar (trace time)."""
    for i, t in enumerate(terms):
        for field in ("weight", "margin"):
            if jnp.ndim(getattr(t, field)) != 0:
                raise ValueError(
                    f"terms[{i}] {t.label}: {field} must be a scalar inside solve, got shape "
                    f"{jnp.shape(getattr(t, field))} (sweep it with jax.vmap and "
                    f"term.axes({field}=0))")


def terms_per_waypoint(terms: Sequence[CostTerm], problem: Any, traj: jax.Array) -> jax.Array:
    """Weighted per-waypoint sum (T,) of the terms on a full trajectory (T, dof)."""
    total = jnp.zeros(traj.shape[:1], traj.dtype)
    for t in terms:
        total = total + t.weight * t.per_waypoint(problem, traj)
    return total


def term_values(terms: Sequence[CostTerm], problem: Any, traj: jax.Array) -> jax.Array:
    """Unweighted values (num_terms,) of the terms on a full trajectory (``CostTerm.value``)."""
    if not terms:
        return jnp.zeros((0,), traj.dtype)
    return jnp.stack([t.value(problem, traj).astype(traj.dtype) for t in terms])


def with_terms(state_cost: Callable[[jax.Array], jax.Array], terms: Sequence[CostTerm],
               problem: Any) -> Callable[[jax.Array], jax.Array]:
    """A per-waypoint state cost ``f(traj (T, dof)) -> (T,)`` plus the terms' contributions.

    Args:
      state_cost: the built-in (or a user's ``cost_fn``) per-waypoint state cost.
      terms: ``CostTerm`` s.
      problem: the ``Problem`` handed to the terms' functions.

    Returns:
      ``state_cost`` itself when there are no terms, else ``traj ->
      state_cost(traj) + Σ_i weight_i · per_waypoint_i(traj)``.
    """
    if not terms:
        return state_cost
    return lambda traj: state_cost(traj) + terms_per_waypoint(terms, problem, traj)


def configuration_minima(terms: Sequence[CostTerm], problem: Any, q: jax.Array) -> jax.Array:
    """Smallest g (num_terms,) of each per-configuration constraint over configurations q.

    Args:
      terms: ``CostTerm`` s.
      problem: the ``Problem``.
      q: (N, dof) checked configurations.

    Returns:
      (num_terms,) the minimum over q of each per-configuration constraint, +inf for the
      other terms (costs, trajectory constraints).
    """
    out = [jnp.min(t.raw(problem, q)).astype(q.dtype)
           if t.is_constraint and t.scope == "configuration"
           else jnp.full((), jnp.inf, q.dtype) for t in terms]
    return jnp.stack(out) if out else jnp.zeros((0,), q.dtype)


def trajectory_constraints(terms: Sequence[CostTerm], problem: Any,
                           traj: jax.Array) -> jax.Array:
    """Each trajectory constraint's g (num_terms,) on the waypoints (T, dof); +inf else."""
    out = [t.raw(problem, traj).astype(traj.dtype)
           if t.is_constraint and t.scope == "trajectory"
           else jnp.full((), jnp.inf, traj.dtype) for t in terms]
    return jnp.stack(out) if out else jnp.zeros((0,), traj.dtype)


def constraint_mask(terms: Sequence[CostTerm]) -> tuple[bool, ...]:
    """Static flags (num_terms,): which terms are constraints."""
    return tuple(t.is_constraint for t in terms)


def waypoint_constraint_min(terms: Sequence[CostTerm], problem: Any,
                            traj: jax.Array) -> jax.Array:
    """Smallest g () of every constraint on the waypoints of a trajectory (+inf if none).

    A coarse ranking of seeds (the solve fine-checks the most promising one).
    """
    if not any(constraint_mask(terms)):
        return jnp.full((), jnp.inf, traj.dtype)
    both = jnp.minimum(configuration_minima(terms, problem, traj),
                       trajectory_constraints(terms, problem, traj))
    return jnp.min(both)


def check_differentiable(terms: Sequence[CostTerm], problem: Any, traj: Any,
                         planner_name: str) -> None:
    """Raise ``ValueError`` where a term returns a non-float for a gradient-based planner.

    Args:
      terms: ``CostTerm`` s.
      problem: the ``Problem`` (traced or concrete).
      traj: a (T, dof) array or ``jax.ShapeDtypeStruct`` of a trajectory.
      planner_name: the planner's class name, for the message.
    """
    for i, t in enumerate(terms):
        x = jax.ShapeDtypeStruct(traj.shape, traj.dtype)
        args = (x,) if t.params is None else (x, t.params)
        out = jax.eval_shape(lambda *a, t=t: t.fn(problem, *a), *args)
        dtype = getattr(out, "dtype", None)
        if dtype is not None and not jnp.issubdtype(dtype, jnp.floating):
            raise ValueError(
                f"terms[{i}] {t.label}: fn returns {dtype}, but {planner_name} differentiates "
                "its terms (return a float, smooth where it matters; a non-differentiable "
                "term suits Stomp)")
