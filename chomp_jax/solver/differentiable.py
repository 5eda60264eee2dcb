"""A differentiable CHOMP solve, and a guard that makes autodiff of ``solve`` fail clearly.

``chomp_jax.solve`` is built for planning: its loop stops on a fine check and restarts
seeds, so its output is a piecewise-constant choice among local minima and not a
differentiable function of the problem (reverse mode fails on its ``lax.while_loop``;
forward mode runs but differentiates an arbitrary branch). ``solve_differentiable`` is for
research code that needs derivatives of a planned trajectory ξ*(θ) with respect to problem
data θ (obstacle poses and sizes, start, goal, robot parameters) and traced planner
hyperparameters (cost weights, clearance, smoothness weights):

* ``mode="implicit"``: the forward pass (the planner's own iterations, then damped Newton
  steps on the dense Hessian, all outside autodiff) converges to a stationary point, and
  the implicit function theorem gives the derivative there: with ∇_ξ U(ξ*, θ) = 0,
  dξ*/dθ = −H⁻¹ ∂²U/∂ξ∂θ, H = ∇²_ξ U (Krantz & Parks, *The Implicit Function Theorem*,
  2002; the pattern of ``jax.lax.custom_root`` and optimistix). Its rule is a
  ``jax.custom_jvp``, so forward mode (``jax.jvp``) and reverse mode (``jax.grad``, by
  transposition of the linear rule) both work, at the memory cost of one solve.
* ``mode="unrolled"``: a fixed number of covariant CHOMP steps followed by Newton steps in
  ``lax.scan``, differentiated by autodiff through every step: the exact derivative of the
  truncated optimizer (meaningful even before convergence), at a memory cost linear in the
  number of steps. Once the Newton steps have converged it equals the implicit derivative
  (the Jacobian of a Newton step with respect to its input vanishes at a stationary point).

``no_autodiff`` wraps a function so that ``jax.grad`` / ``jax.jvp`` of it raise a
``TypeError`` pointing to ``solve_differentiable`` instead of JAX's loop error.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.collision import CollisionBackend, get_backend
from chomp_jax.costs import sphere_world_distances
from chomp_jax.linalg import banded_matvec, cho_solve_banded
from chomp_jax.planners.base import PlanContext, Planner
from chomp_jax.planners.metric import make_metric
from chomp_jax.solver.check import MAX_CHECK_CHUNKS, Check, fine_check
from chomp_jax.trajectory import with_endpoints

MODES = ("implicit", "unrolled")
"""Differentiation modes of ``solve_differentiable``."""

NUM_HALVINGS = 12
"""Step lengths 1, 1/2, ..., 2^−(NUM_HALVINGS−1) tried by the backtracking of a Newton step."""

NOT_DIFFERENTIABLE = (
    "chomp_jax.solve is not differentiable (its loop stops on a check and restarts seeds, "
    "so its result is a discrete choice among local minima); use "
    "chomp_jax.solve_differentiable(problem, planner, init_trajectory, ...) for gradients "
    "of a planned trajectory (implicit differentiation at the optimum, or unrolled "
    "iterations), e.g. warm-started from solve(...).trajectory"
)
"""The message of the ``TypeError`` raised by autodiff of a ``no_autodiff`` function."""


def _tolerances(dtype: Any) -> tuple[float, float, float]:
    """Default (grad_rtol, pd_rtol, switch_tol) for a float dtype."""
    if jnp.finfo(dtype).bits >= 64:
        return 1e-6, 1e-9, 1e-7
    return 1e-3, 1e-5, 1e-4


class DiffResult(NamedTuple):
    """Outcome of ``solve_differentiable``: a pytree of the solution and its diagnostics.

    Every field but ``trajectory`` and ``objective`` is a diagnostic under
    ``stop_gradient``.

    Attributes:
      trajectory: (T, dof) the solution ξ*, endpoints included (``start`` and ``goal``
        themselves, so derivatives with respect to them flow into the first and last rows).
      objective: () the planner's objective U(ξ*, θ), differentiable (its derivative is the
        partial ∂U/∂θ at a stationary point, the envelope theorem).
      grad_norm: () ‖∇_ξ U(ξ*)‖ over the interior waypoints.
      rel_grad_norm: () ``grad_norm / (‖∇ smoothness‖ + ‖∇ state costs‖ + w_s‖b‖)``: the
        residual relative to the size of the terms that cancel at a stationary point (b the
        endpoint term of the smoothness metric, the smoothness gradient of a resting path).
      min_eigenvalue: () smallest eigenvalue λ_min of the dense Hessian H of U in the
        interior waypoints ((T − 2)·dof square).
      max_eigenvalue: () largest eigenvalue λ_max of H.
      switch_distance: () how close the solution is to a change of the active set of the
        piecewise costs: the smallest of |d| and |d − ε| over the world and self distances
        d at the waypoints (ε the clearance, capped per self pair as the cost does) and of
        the distances of interior waypoints to finite joint limits (+inf if none).
      check: ``Check`` of the fine check of ``trajectory`` (``chomp_jax.fine_check``).
      stationary: () ``rel_grad_norm <= grad_rtol``.
      positive_definite: () ``λ_min > pd_rtol · |λ_max|``: a strict, non-degenerate local
        minimum.
      active_set_stable: () ``switch_distance > switch_tol``.
      meaningful: () all of the above, finite, and ``check.valid`` (collision-free, within
        limits): the derivative of ``trajectory`` is the derivative of a locally unique,
        valid plan.
    """

    trajectory: jax.Array
    objective: jax.Array
    grad_norm: jax.Array
    rel_grad_norm: jax.Array
    min_eigenvalue: jax.Array
    max_eigenvalue: jax.Array
    switch_distance: jax.Array
    check: Check
    stationary: jax.Array
    positive_definite: jax.Array
    active_set_stable: jax.Array
    meaningful: jax.Array


class _Config(NamedTuple):
    """Static settings of one differentiable solve (hashable: a ``nondiff_argnums``)."""

    num_waypoints: int
    num_iterations: int
    num_newton: int
    backend: CollisionBackend


def _context(cfg: _Config, problem: Any, planner: Planner) -> PlanContext:
    metric = make_metric(cfg.num_waypoints, planner.derivative_weights, problem.start,
                         problem.goal)
    return PlanContext(problem, metric, planner.state_cost(problem, cfg.backend))


def _objective(cfg: _Config, theta: tuple[Any, Planner], x: jax.Array) -> jax.Array:
    """U of flat interior waypoints x ((T − 2)·dof,) for θ = (problem, planner)."""
    problem, planner = theta
    q = x.reshape(cfg.num_waypoints - 2, -1)
    return planner.objective(_context(cfg, problem, planner), q)


def _grad_and_hessian(fun: Callable[[jax.Array], jax.Array], x: jax.Array
                      ) -> tuple[jax.Array, jax.Array]:
    """Gradient and dense symmetric Hessian of a scalar function of a flat vector.

    Forward over reverse: one vmapped JVP of the gradient along every unit vector (the
    gradient is its primal output, so it is not traced twice).
    """
    eye = jnp.eye(x.shape[0], dtype=x.dtype)
    g, h = jax.vmap(lambda v: jax.jvp(jax.grad(fun), (x,), (v,)), out_axes=(None, 0))(eye)
    return g, 0.5 * (h + h.T)


def _newton_step(fun: Callable[[jax.Array], jax.Array], x: jax.Array, g: jax.Array,
                 h: jax.Array, pd_rtol: float) -> jax.Array:
    """One damped Newton step x − s·d from the gradient g and Hessian H at x.

    Where H is positive definite (λ_min > pd_rtol·|λ_max|), d = H⁻¹g by Cholesky: Newton's
    step, quadratically convergent near a strict minimum (Nocedal & Wright, *Numerical
    Optimization*, 2006, §3.3). Elsewhere d = V diag(1/max(|λ|, pd_rtol·|λ_max|)) Vᵀ g
    from the eigendecomposition H = V diag(λ) Vᵀ: the saddle-free Newton step (Dauphin
    et al., NeurIPS 2014), a descent direction that leaves a saddle along its negative
    curvature. s is the longest of 1, 1/2, ... that does not increase f (no step if
    none; backtracking, N&W Alg. 3.1, trying the longer steps first and stopping at the
    first accepted one), or 1 for a Newton step whose predicted decrease ½ gᵀH⁻¹g is below
    the rounding of f (there the comparison of f is noise, and the full step keeps the
    convergence quadratic to the end). Under autodiff (``mode="unrolled"``) the Newton
    step is differentiated with s fixed, a saddle-free step with d fixed as well.
    """
    hs, gs = jax.lax.stop_gradient((h, g))
    lam, vec = jnp.linalg.eigh(hs)
    top = jnp.max(jnp.abs(lam))
    pd = lam[0] > pd_rtol * top
    eye = jnp.eye(x.shape[0], dtype=x.dtype)
    # Factor I where H is not positive definite: no NaN in the unused branch's derivative.
    d_newton = jax.scipy.linalg.cho_solve(
        jax.scipy.linalg.cho_factor(jnp.where(pd, h, eye), lower=True), g)
    d_free = vec @ ((vec.T @ gs) / jnp.maximum(jnp.abs(lam), pd_rtol * top))
    d = jnp.where(pd, d_newton, d_free)
    d = jnp.where(jnp.all(jnp.isfinite(d)), d, 0.0)
    xs, ds = jax.lax.stop_gradient((x, d))
    f0 = fun(xs)
    eps = jnp.finfo(x.dtype).eps
    # Near a strict minimum the decrease a Newton step promises, ½ gᵀH⁻¹g, drops below the
    # rounding of f and a comparison of f becomes noise: take the full step there.
    unmeasurable = pd & (0.5 * jnp.vdot(gs, ds) <= 1e3 * eps * jnp.abs(f0))

    def longer_rejected(c):
        k, ok = c
        return ~ok & (k < NUM_HALVINGS)

    def try_step(c):
        k, _ = c
        f = fun(xs - jnp.asarray(0.5, x.dtype) ** k * ds)
        ok = jnp.isfinite(f) & (f <= f0 + 64 * eps * jnp.abs(f0))
        return jnp.where(ok, k, k + 1), ok

    # Backtracking (no derivative flows through it: its inputs are stop_gradient'ed).
    k, ok = jax.lax.while_loop(longer_rejected, try_step, (jnp.asarray(0), unmeasurable))
    s = jnp.where(ok, jnp.asarray(0.5, x.dtype) ** k, 0.0)
    return x - s * d


def _newton(cfg: _Config, theta: Any, x: jax.Array, pd_rtol: float, num_steps: int
            ) -> tuple[jax.Array, jax.Array, jax.Array]:
    """``num_steps`` damped Newton steps; returns x and the gradient and Hessian at x.

    One ``lax.scan`` of ``num_steps + 1`` evaluations of (∇U, H), the last without a step,
    so the Hessian is compiled once for the steps and for the end point (the flags and the
    implicit rule reuse it).
    """
    fun = functools.partial(_objective, cfg, theta)

    def body(carry, i):
        x = carry[0]
        g, h = _grad_and_hessian(fun, x)
        x_new = jnp.where(i < num_steps, _newton_step(fun, x, g, h, pd_rtol), x)
        return (x_new, g, h), None

    n = x.shape[0]
    init = (x, jnp.zeros_like(x), jnp.zeros((n, n), x.dtype))
    (x, g, h), _ = jax.lax.scan(body, init, jnp.arange(num_steps + 1))
    return x, g, h


def _unrolled_newton(cfg: _Config, theta: Any, x: jax.Array, pd_rtol: float) -> jax.Array:
    """``num_newton`` damped Newton steps for autodiff (``mode="unrolled"``)."""
    fun = functools.partial(_objective, cfg, theta)

    def body(x, _):
        return _newton_step(fun, x, *_grad_and_hessian(fun, x), pd_rtol), None

    x, _ = jax.lax.scan(body, x, None, length=cfg.num_newton)
    return x


def _planner_iterations(cfg: _Config, theta: Any, q: jax.Array, key: jax.Array
                        ) -> jax.Array:
    """``num_iterations`` of the planner's own ``step`` (not differentiated)."""
    if cfg.num_iterations == 0:
        return q
    problem, planner = theta
    ctx = _context(cfg, problem, planner)

    def body(state, k):
        return planner.step(ctx, state, k)[0], None

    state, _ = jax.lax.scan(body, planner.init(ctx, q),
                            jax.random.split(key, cfg.num_iterations))
    return state.q


def _covariant_iterations(cfg: _Config, theta: Any, q: jax.Array) -> jax.Array:
    """``num_iterations`` differentiable covariant steps q ← q − cap(α K⁻¹∇U).

    As ``Chomp.step`` with ``variant="covariant"`` (α ``step_size``, the whole update scaled
    to at most ``max_update``), without the joint-limit correction (its ``while_loop`` has
    no reverse-mode derivative; the joint-limit penalty of the objective stays).
    """
    if cfg.num_iterations == 0:
        return q
    problem, planner = theta
    ctx = _context(cfg, problem, planner)
    alpha = getattr(planner, "step_size", 0.3)
    cap = getattr(planner, "max_update", 0.1)

    def body(q, _):
        g = jax.grad(lambda q: planner.objective(ctx, q))(q)
        step = alpha * cho_solve_banded(ctx.metric.chol, g)
        peak = jnp.max(jnp.abs(step))
        return q - step * jnp.minimum(1.0, cap / jnp.maximum(peak, 1e-30)), None

    q, _ = jax.lax.scan(body, q, None, length=cfg.num_iterations)
    return q


def _converge(cfg: _Config, theta: Any, q0: jax.Array, key: jax.Array, pd_rtol: float
              ) -> tuple[jax.Array, jax.Array, jax.Array]:
    q = _planner_iterations(cfg, theta, q0, key)
    return _newton(cfg, theta, q.reshape(-1), pd_rtol, cfg.num_newton)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 4))
def _implicit_solution(cfg: _Config, theta: Any, q0: jax.Array, key: jax.Array,
                       pd_rtol: float) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Flat interior solution x* of ∇U(x*, θ) = 0 reached from q0, with ∇U and H there.

    Only x* has a derivative (by the implicit function theorem); ∇U and H are returned for
    the flags and have zero tangents.
    """
    return _converge(cfg, theta, q0, key, pd_rtol)


def _implicit_solution_jvp(cfg, pd_rtol, primals, tangents):
    theta, q0, key = primals
    x, g, h = _converge(cfg, theta, q0, key, pd_rtol)
    # Only the leaves of θ with a tangent enter the JVP (symbolic zeros: the rest are
    # constants, so no derivative with respect to, e.g., every robot parameter is traced).
    leaves, treedef = jax.tree_util.tree_flatten(theta)
    dleaves = treedef.flatten_up_to(tangents[0])
    active = [i for i, t in enumerate(dleaves)
              if not isinstance(t, jax.custom_derivatives.SymbolicZero)]

    def grad_at_x(vals):
        full = list(leaves)
        for i, v in zip(active, vals, strict=True):
            full[i] = v
        th = jax.tree_util.tree_unflatten(treedef, full)
        return jax.grad(functools.partial(_objective, cfg, th))(x)

    # ∂²U/∂x∂θ · dθ: the tangent of the gradient at fixed x (linear in dθ, so transposable).
    if active:
        _, rhs = jax.jvp(grad_at_x, ([leaves[i] for i in active],),
                         ([dleaves[i] for i in active],))
    else:
        rhs = jnp.zeros_like(x)
    # LU, not Cholesky: the IFT needs H nonsingular only, so a saddle (reported by the
    # flags) still gets its derivative instead of NaN.
    dx = -jnp.linalg.solve(h, rhs)
    return (x, g, h), (dx, jnp.zeros_like(g), jnp.zeros_like(h))


_implicit_solution.defjvp(_implicit_solution_jvp, symbolic_zeros=True)


def _array_leaves(tree: Any, dtype: Any) -> Any:
    """Python numbers as arrays (floats of ``dtype``): ``custom_jvp`` arguments are arrays."""
    def leaf(v):
        if isinstance(v, (float, np.floating)):
            return jnp.asarray(v, dtype)
        if isinstance(v, (bool, int, np.integer, np.bool_)):
            return jnp.asarray(v)
        return v

    return jax.tree_util.tree_map(leaf, tree)


def _switch_distance(problem: Any, planner: Planner, traj: jax.Array,
                     backend: CollisionBackend) -> jax.Array:
    """Smallest distance of the solution to a switch point of the piecewise costs."""
    robot = problem.robot
    dtype = traj.dtype
    parts = [jnp.asarray(jnp.inf, dtype)]
    eps = getattr(planner, "clearance", None)
    if eps is not None:
        centers, dist = sphere_world_distances(problem, traj, backend)
        parts.append(jnp.min(jnp.minimum(jnp.abs(dist), jnp.abs(dist - eps))))
        if robot.self_pairs.shape[0] > 0:
            cap = (jnp.full(robot.self_pairs.shape[:1], jnp.inf, dtype)
                   if robot.self_cap is None else robot.self_cap.astype(dtype))
            eps_p = jnp.maximum(jnp.minimum(eps, cap), 1e-9)
            ds = robot.self_distances(centers)
            parts.append(jnp.min(jnp.minimum(jnp.abs(ds), jnp.abs(ds - eps_p))))
    inner = traj[1:-1]
    to_limit = jnp.minimum(jnp.abs(inner - robot.lower), jnp.abs(robot.upper - inner))
    parts.append(jnp.min(jnp.where(jnp.isfinite(to_limit), to_limit, jnp.inf)))
    return jnp.min(jnp.stack(parts))


def solve_differentiable(
    problem: Any,
    planner: Planner,
    init_trajectory: jax.Array,
    *,
    num_iterations: int = 100,
    num_newton: int = 8,
    mode: str = "implicit",
    key: jax.Array | None = None,
    backend: str | CollisionBackend = "spheres",
    check_resolution: float = 0.005,
    check_points: int = 1024,
    max_check_chunks: int = MAX_CHECK_CHUNKS,
    curve: str = "spline",
    grad_rtol: float | None = None,
    pd_rtol: float | None = None,
    switch_tol: float | None = None,
) -> DiffResult:
    """Optimize one trajectory from ``init_trajectory``; the result is differentiable.

    The objective is the planner's own, U(ξ, θ) = ``planner.objective`` (for ``Chomp``:
    w_s·smoothness + Σ_t state costs of obstacles, self-collision and joint limits), over
    the interior waypoints ξ ((T − 2, dof)); θ is every float leaf of ``problem`` (world
    obstacle poses and sizes, start, goal, robot parameters) and of ``planner`` (weights,
    clearance, derivative weights). Pass the θ to differentiate as traced arguments of the
    function ``jax.grad`` (or ``jax.jvp``) is applied to. It is pure and jit- and
    vmap-compatible; no Python loop runs over iterations.

    Modes (static):

    * ``"implicit"`` (default): ``num_iterations`` steps of ``planner.step`` (CHOMP's
      covariant steps with its joint-limit correction; the key drives stochastic
      planners), then ``num_newton`` damped Newton steps on the dense Hessian (quadratic
      convergence to a stationary point, so the implicit derivative, which assumes
      ∇U = 0, is accurate). None of this is differentiated; the derivative is
      dξ*/dθ = −H⁻¹ ∂²U/∂ξ∂θ at the end point, a ``jax.custom_jvp`` rule (forward and
      reverse mode). The init trajectory's interior gets no derivative.
    * ``"unrolled"``: ``num_iterations`` covariant steps q ← q − cap(α K⁻¹∇U) (CHOMP's
      update, ``step_size`` α and ``max_update`` cap, but without the joint-limit
      correction, whose loop has no reverse-mode derivative) and ``num_newton`` Newton
      steps, all differentiated by autodiff (memory grows with the number of steps,
      third derivatives of the costs through the Newton steps). The derivative is that
      of the truncated optimizer, also before convergence, and flows to the init
      trajectory's interior as well; ``num_newton=0`` is plain unrolled CHOMP. Once the
      Newton steps have converged, it equals the implicit derivative.

    Precision: use float64 (``jax_enable_x64``) where derivatives must be tight; in
    float32 the Newton steps stop at float32 stationarity and the default tolerances are
    looser.

    Why a dense Hessian and a direct solve: H has (T − 2)·dof rows (a few hundred at
    most for the problems this is meant for), so an O(n³) factorization costs less than
    forming H (n Hessian-vector products), and the dense H is needed anyway for the
    ``positive_definite`` flag and for Newton steps. CG with Hessian-vector products
    would need on the order of n products for a tight solve, because the smoothness part
    of H (w_s K, condition number growing as T² for velocity and T⁴ for acceleration
    weights) is ill-conditioned. H is block-banded (the speed-weighted obstacle cost of a
    waypoint involves its two neighbours, so it couples waypoints at most two apart) but
    is not factored as such here.

    When the derivative is meaningful (``DiffResult.meaningful``): the end point is a
    stationary point (``rel_grad_norm <= grad_rtol``), a strict local minimum (H positive
    definite: no degenerate direction), away from a switch of the piecewise costs (no
    sphere at distance 0 or ε, no waypoint on a joint limit: the set of active cost
    pieces does not change under a small change of θ), and valid by the fine check. The
    derivative is then that of this local minimum, which moves smoothly with θ. Whether a
    minimum found at θ + Δθ is in the same homotopy class (passes obstacles on the same
    side), so that a finite step along the gradient stays on this branch, is the
    caller's responsibility: keep steps small, and re-plan with ``chomp_jax.solve`` when
    ``meaningful`` turns False. The flags know the built-in costs only (``clearance``,
    joint limits).

    Args:
      problem: ``Problem`` (robot, world, start (dof,), goal (dof,)).
      planner: a ``Planner`` whose ``objective`` is twice differentiable (``Chomp``);
        float leaves may be traced.
      init_trajectory: (T, dof) initial trajectory, e.g. ``solve(...).trajectory`` (its
        first and last rows are replaced by ``problem.start`` and ``problem.goal``).
      num_iterations: static number of planner (``"implicit"``) or covariant
        (``"unrolled"``) steps before the Newton steps (0 allowed).
      num_newton: static number of damped Newton steps.
      mode: static, ``"implicit"`` or ``"unrolled"``.
      key: PRNG key of the planner's steps (``"implicit"``; CHOMP ignores it); default
        ``jax.random.key(0)``.
      backend: static collision backend of the planner's costs (``solve``'s argument).
      check_resolution: largest per-joint step of the fine check.
      check_points: static configurations per chunk of the fine check.
      max_check_chunks: static most chunks of the fine check.
      curve: static, ``"spline"`` or ``"linear"``: the curve the fine check validates.
      grad_rtol: tolerance of ``stationary``; default 1e-6 in float64, 1e-3 in float32.
      pd_rtol: tolerance of ``positive_definite`` (and the smallest relative eigenvalue a
        Newton step keeps); default 1e-9 in float64, 1e-5 in float32.
      switch_tol: tolerance of ``active_set_stable`` (world units, rad); default 1e-7 in
        float64, 1e-4 in float32.

    Returns:
      ``DiffResult``; ``trajectory`` and ``objective`` carry derivatives.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    init_trajectory = jnp.asarray(init_trajectory)
    if init_trajectory.ndim != 2 or init_trajectory.shape[0] < 3:
        raise ValueError(f"init_trajectory must be (T >= 3, dof), got {init_trajectory.shape}")
    if int(num_iterations) < 0 or int(num_newton) < 0:
        raise ValueError("num_iterations and num_newton must be >= 0, got "
                         f"{num_iterations} and {num_newton}")
    num_waypoints = init_trajectory.shape[0]
    dtype = jnp.result_type(problem.start, init_trajectory)
    if not jnp.issubdtype(dtype, jnp.inexact):
        dtype = jnp.result_type(float)
    dflt = _tolerances(dtype)
    grad_rtol = dflt[0] if grad_rtol is None else grad_rtol
    pd_rtol = dflt[1] if pd_rtol is None else float(pd_rtol)
    switch_tol = dflt[2] if switch_tol is None else switch_tol
    key = jax.random.key(0) if key is None else key
    cfg = _Config(num_waypoints, int(num_iterations), int(num_newton), get_backend(backend))
    theta = _array_leaves((problem, planner), dtype)
    q0 = init_trajectory[1:-1].astype(dtype)

    if mode == "implicit":
        x, g, h = _implicit_solution(cfg, theta, jax.lax.stop_gradient(q0), key, pd_rtol)
    else:
        x = _covariant_iterations(cfg, theta, q0).reshape(-1)
        if cfg.num_newton:
            x = _unrolled_newton(cfg, theta, x, pd_rtol)
        # The flags' gradient and Hessian outside autodiff (differentiating them through
        # the scan would compile third derivatives for nothing).
        _, g, h = _newton(cfg, *jax.lax.stop_gradient((theta, x)), pd_rtol, 0)
    q = x.reshape(num_waypoints - 2, -1)
    problem, planner = theta
    traj = with_endpoints(q, problem.start, problem.goal)
    objective = _objective(cfg, theta, x)

    # Diagnostics, without gradient. The smoothness gradient is w_s (K q + b) (the CHOMP
    # objective's smoothness term); the state costs' is the rest of ∇U.
    (problem_s, planner_s), qs, g, h = jax.lax.stop_gradient((theta, q, g, h))
    metric = make_metric(num_waypoints, planner_s.derivative_weights, problem_s.start,
                         problem_s.goal)
    w_s = getattr(planner_s, "smoothness_weight", 1.0)
    g_smooth = w_s * (banded_matvec(metric.k_ab, qs) + metric.b).reshape(-1)
    scale = (jnp.linalg.norm(g_smooth) + jnp.linalg.norm(g - g_smooth)
             + jnp.linalg.norm(w_s * metric.b))
    grad_norm = jnp.linalg.norm(g)
    rel = grad_norm / jnp.maximum(scale, jnp.finfo(dtype).tiny)
    lam = jnp.linalg.eigvalsh(h)
    traj_s = jax.lax.stop_gradient(traj)
    switch = _switch_distance(problem_s, planner_s, traj_s, cfg.backend)
    check = fine_check(problem_s, traj_s, check_resolution, check_points, max_check_chunks,
                       curve)
    stationary = rel <= grad_rtol
    pd = lam[0] > pd_rtol * jnp.abs(lam[-1])
    stable = switch > switch_tol
    finite = jnp.all(jnp.isfinite(traj_s)) & jnp.isfinite(objective) & jnp.all(
        jnp.isfinite(lam))
    meaningful = stationary & pd & stable & check.valid & jax.lax.stop_gradient(finite)
    return DiffResult(traj, objective, grad_norm, rel, lam[0], lam[-1], switch, check,
                      stationary, pd, stable, meaningful)


# --------------------------------------------------------------------------------------
# The autodiff guard


@jax.custom_jvp
def _refuse_derivatives(x: jax.Array) -> jax.Array:
    return x


@_refuse_derivatives.defjvp
def _refuse_derivatives_jvp(primals, tangents):
    raise TypeError(NOT_DIFFERENTIABLE)


def _guard_leaf(v: Any) -> Any:
    if isinstance(v, jax.core.Tracer) and jnp.issubdtype(v.dtype, jnp.inexact):
        return _refuse_derivatives(v)
    return v


def guard_inputs(tree: Any) -> Any:
    """Identity on a pytree whose forward- or reverse-mode derivative raises ``TypeError``.

    Every traced float leaf passes through an identity whose ``jax.custom_jvp`` rule raises
    ``TypeError(NOT_DIFFERENTIABLE)``, so ``jax.grad``, ``jax.jvp``, ``jax.vjp`` and
    ``jax.linearize`` of a function of these leaves fail at trace time with that message;
    evaluation, ``jax.jit`` and ``jax.vmap`` are unaffected (the identity compiles away).

    Args:
      tree: any pytree (non-array leaves and concrete arrays are returned as they are).

    Returns:
      ``tree`` unchanged in value.
    """
    return jax.tree_util.tree_map(_guard_leaf, tree)


def no_autodiff(fn: Callable) -> Callable:
    """Wrap ``fn`` so that differentiating it raises a clear ``TypeError``.

    The arguments (positional and keyword) pass through ``guard_inputs`` before ``fn``
    sees them, so the error comes before JAX would reach a loop it cannot differentiate.

    Args:
      fn: a function of pytrees (e.g. ``chomp_jax.solve``).

    Returns:
      A function with the same signature, values and docstring.
    """

    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        args, kwargs = guard_inputs((args, kwargs))
        return fn(*args, **kwargs)

    return wrapped
