"""Batched inverse kinematics in JAX: many seeds per pose, limits, world and self collision.

Method: **projected Levenberg–Marquardt with a null-space collision step**, on the library's
own kinematics (``chomp_jax.robots.frames.link_pose``, differentiated by ``jax.jacfwd``).

* Residual r(q) ∈ R¹² (metres): the tool-point position error (3) and the rotation-matrix
  error ``L (R(q) − R_goal) / √2`` (9), with L = position / orientation tolerance (m/rad).
  ``‖R − R_g‖_F / √2 = 2 sin(θ/2)`` is smooth everywhere (no log map, no quaternion sign,
  no singularity at θ = 0), and ≈ θ near the goal, so Gauss–Newton converges
  quadratically there and L weighs the two errors as the tolerances do.
* LM step ``Δ = −(JᵀJ + λI)⁻¹ Jᵀr`` (damped least squares: robust at singular
  configurations and for redundant arms), capped per joint, projected onto the joint
  limits with an active set (joints at a limit that the step pushes outward are frozen and
  the step is solved again on the others, then clipped); accepted when the pose cost
  ½‖r‖² decreases (λ shrinks) or else rejected (λ grows): the classic Marquardt schedule,
  per seed, in a fixed-length ``lax.scan`` (no host loop, vmappable). Each iteration
  evaluates the kinematics once (a rejected candidate falls back on the carried values).
* Random restarts (``restarts``): bounded LM from a uniform seed often ends in a
  constrained local minimum at the joint limits; at evenly spaced iterations every seed
  that is not within the tolerances, or is in contact, restarts from a fresh random
  configuration, so a seed slot gets several tries within the same fixed budget.
* Collisions (``collision=True``): CHOMP's obstacle potential of the sphere model
  (world spheres and capped self pairs, ``chomp_jax.costs``) with clearance ε; its gradient
  is projected onto the damped null space of the pose task, ``N = I − (JᵀJ + λI)⁻¹JᵀJ``,
  and added as a capped step. A redundant arm (Panda: one redundant joint; Baxter: the other
  arm) thereby moves away from obstacles without pulling the hand off the goal, which a
  weighted penalty would do. Once the pose is near the goal a collision step is accepted
  while the pose stays within a tenth of the tolerances; the last ``polish`` iterations are
  pose-only, so the returned pose error is at Gauss–Newton precision.
* Seeds: uniform within the limits (±π for unlimited joints), optionally the problem's start
  and user configurations first. Different seeds land on different IK branches; the result
  keeps up to ``num_solutions`` valid ones that differ by more than ``min_separation``
  (max-joint distance), ordered by joint distance to the start (or by clearance).

Validity of a returned solution is judged after the optimization, not by its cost: pose
error within both tolerances (forward kinematics), every joint within its limits, and the
sphere model's world and self distances ≥ 0 (``chomp_jax.costs.trajectory_clearance``, the
same model and threshold as the solver's fine check).
"""

from __future__ import annotations

import enum
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.costs import obstacle_potential, sphere_world_distances, trajectory_clearance
from chomp_jax.geometry.build import empty_world
from chomp_jax.goals.kinds import pose_goals
from chomp_jax.goals.pose import PoseGoal, errors_within, pose_errors
from chomp_jax.problems.problem import Problem
from chomp_jax.robots.base import Robot
from chomp_jax.robots.frames import link_pose, quat_to_mat

__all__ = ["IKResult", "IKStatus", "ik", "ik_status_name"]


class IKStatus(enum.IntEnum):
    """Per-solution outcome of ``ik`` (worst reason first when several apply)."""

    SUCCESS = 0
    NOT_REACHED = 1
    JOINT_LIMITS = 2
    IN_COLLISION = 3
    DUPLICATE = 4
    NONFINITE = 5

    @property
    def label(self) -> str:
        """Lower-case name (``"not_reached"``)."""
        return self.name.lower()


def ik_status_name(code: int) -> str:
    """Name of an ``IKStatus`` code."""
    return IKStatus(int(code)).label


class IKResult(NamedTuple):
    """Solutions of ``ik`` for one pose (leading axes appear under vmap).

    Slots are ordered: the distinct valid solutions first (by the ``order`` of ``ik``), then
    the best remaining seeds (invalid or duplicates), so ``q[0]`` is the best solution
    whenever ``success``.

    Attributes:
      q: (K, dof) configurations.
      valid: (K,) bool: within tolerance, in limits, collision-free and distinct from the
        valid solutions before it.
      status: (K,) int32 ``IKStatus`` code.
      within_tolerance: (K,) bool: position and orientation errors within the tolerances.
      in_limits: (K,) bool.
      collision_free: (K,) bool: sphere-model world and self distances ≥ 0 (always True
        with ``collision=False``, which does not look at collisions).
      converged: (K,) bool: the seed stopped moving (a stationary point of the pose cost;
        also a local minimum away from the goal).
      position_error: (K,) metres, by forward kinematics of ``q`` (the largest over the
        goals when there are several).
      orientation_error: (K,) radians (likewise).
      min_distance: (K,) smallest world or self distance of the sphere model.
      seed_index: (K,) int32 seed each slot came from.
      num_valid: () int32 number of valid slots.
      success: () bool, at least one valid solution.
    """

    q: jax.Array
    valid: jax.Array
    status: jax.Array
    within_tolerance: jax.Array
    in_limits: jax.Array
    collision_free: jax.Array
    converged: jax.Array
    position_error: jax.Array
    orientation_error: jax.Array
    min_distance: jax.Array
    seed_index: jax.Array
    num_valid: jax.Array
    success: jax.Array

    def status_names(self) -> np.ndarray:
        """Status names with the shape of ``status``."""
        return np.vectorize(ik_status_name, otypes=[object])(np.asarray(self.status))


IK_OPTIONS = frozenset({
    "num_seeds", "num_iterations", "polish", "restarts", "collision", "collision_every",
    "clearance", "min_separation", "max_step", "collision_step", "include_start", "initial",
    "order"})
"""Keyword options of ``ik`` a caller may set (``num_solutions`` comes from the caller)."""

ORDERS = ("start", "clearance")
"""Values of ``ik(..., order=...)``."""

COLLISION_GAIN = 1.0
"""Gain (rad per unit potential gradient) of the null-space collision step."""


def _as_problem(problem_or_robot: Problem | Robot, dtype: Any) -> Problem:
    if isinstance(problem_or_robot, Problem):
        return problem_or_robot
    robot = problem_or_robot
    mid = jnp.where(jnp.isfinite(robot.lower) & jnp.isfinite(robot.upper),
                    0.5 * (robot.lower + robot.upper), 0.0).astype(dtype)
    return Problem(robot, empty_world(dtype), mid, mid, name="ik")


def _collision_potential(problem: Problem, q: jax.Array, clearance: jax.Array) -> jax.Array:
    """CHOMP's obstacle potential of one configuration: world spheres plus self pairs."""
    centers, dist = sphere_world_distances(problem, q[None])
    cost = jnp.sum(obstacle_potential(dist, clearance))
    robot = problem.robot
    if robot.self_pairs.shape[0]:
        cost = cost + jnp.sum(robot.self_cost(centers, clearance, obstacle_potential))
    return cost


def ik(
    problem: Problem | Robot,
    goal: PoseGoal | tuple[PoseGoal, ...],
    key: jax.Array,
    *,
    num_seeds: int = 32,
    num_solutions: int = 4,
    num_iterations: int = 100,
    polish: int = 10,
    restarts: int = 2,
    collision: bool = True,
    collision_every: int = 1,
    clearance: float = 0.02,
    min_separation: float = 0.1,
    max_step: float = 0.5,
    collision_step: float = 0.1,
    include_start: bool = True,
    initial: jax.Array | None = None,
    order: str = "start",
) -> IKResult:
    """Inverse kinematics of one pose goal from many seeds in one batch.

    Pure: ``jax.jit`` it (keyword options static) and ``jax.vmap`` it over goals (a
    ``PoseGoal`` with leading axes), keys, or problems (``chomp_jax.problem_axes``).

    Args:
      problem: a ``Problem`` (robot, world; its ``start`` is the first seed with
        ``include_start`` and the reference of ``order="start"``), or a ``Robot`` from
        ``load_robot`` alone (no obstacles; self collision still counts).
      goal: ``PoseGoal`` (unbatched), or a tuple of them, one per link, all to be reached
        at once (e.g. both hands of a two-arm robot): the residual stacks 12 rows per
        goal, and a solution must meet every goal's tolerances.
      key: PRNG key of the random seeds.
      num_seeds: static number of seeds N.
      num_solutions: static number of returned slots K ≤ N.
      num_iterations: static LM iterations per seed.
      polish: static final iterations without the collision step.
      restarts: static number of restart points, spread evenly over the iterations before
        ``polish``: there, every seed that is not within the tolerances (by its residual) or
        whose collision potential shows a contact restarts from a fresh uniform random
        configuration (as TRAC-IK's random restarts).
      collision: static; False ignores obstacles and self collision entirely (pose and
        limits only; ``collision_free`` then reads True).
      collision_every: static; the collision potential and its gradient (the costly part
        of an iteration) are evaluated every this many iterations (and at each restart
        point); the iterations between take pose-only steps.
      clearance: ε of the collision potential (m): distances below it are pushed away.
      min_separation: two valid solutions closer than this (max-joint distance, rad) are
        duplicates.
      max_step: largest per-joint LM step (rad).
      collision_step: largest per-joint collision step (rad).
      include_start: static; seed 0 is the problem's start.
      initial: optional (M, dof) seeds used before the random ones (after the start).
      order: static; valid solutions sorted by joint distance to the start (``"start"``,
        best for planning from it) or by decreasing clearance (``"clearance"``).

    Returns:
      ``IKResult`` with K slots.

    Raises:
      ValueError: bad static options (sizes, ``order``) or a goal with leading axes.
    """
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS}, got {order!r}")
    if not 1 <= num_solutions <= num_seeds:
        raise ValueError(f"need 1 <= num_solutions <= num_seeds, got {num_solutions}, "
                         f"{num_seeds}")
    if not 0 <= polish <= num_iterations or num_iterations < 1:
        raise ValueError(f"need num_iterations >= 1 and 0 <= polish <= num_iterations, got "
                         f"{num_iterations}, {polish}")
    goals = pose_goals(goal)
    for g in goals:
        if jnp.ndim(g.position) != 1:
            raise ValueError(f"ik takes one goal (position (3,)); vmap it over a batch, got "
                             f"position of shape {jnp.shape(g.position)}")
    dtype = goals[0].position.dtype
    problem = _as_problem(problem, dtype)
    robot = problem.robot
    dof = robot.dof
    lo = robot.lower.astype(dtype)
    hi = robot.upper.astype(dtype)
    lo_s = jnp.where(jnp.isfinite(lo), lo, -jnp.pi)
    hi_s = jnp.where(jnp.isfinite(hi), hi, jnp.pi)

    # Seeds: [start], [initial], uniform random.
    fixed = []
    if include_start:
        fixed.append(problem.start.astype(dtype)[None])
    if initial is not None:
        fixed.append(jnp.asarray(initial, dtype).reshape(-1, dof))
    fixed = jnp.concatenate(fixed, 0)[:num_seeds] if fixed else jnp.zeros((0, dof), dtype)
    key, k_restart = jax.random.split(key)
    rand = lo_s + jax.random.uniform(key, (num_seeds - fixed.shape[0], dof), dtype) * (hi_s - lo_s)
    seeds = jnp.clip(jnp.concatenate([fixed, rand], 0), lo, hi)

    rot_goals = [quat_to_mat(g.orientation) for g in goals]
    weights = [g.position_tolerance / g.orientation_tolerance for g in goals]  # L (m/rad)
    eps = jnp.asarray(clearance, dtype)
    inv_sqrt2 = 1.0 / np.sqrt(2.0)
    # Pose cost a collision step may keep: that of a tenth of the tightest tolerance.
    floor = 0.5 * (0.1 * jnp.min(jnp.stack([g.position_tolerance for g in goals]))) ** 2
    num_res = 12 * len(goals)

    def residual(q):
        parts = []
        for g, rot_goal, weight in zip(goals, rot_goals, weights, strict=True):
            x, r = link_pose(robot, g.link, q, g.offset)
            parts += [x - g.position, (weight * inv_sqrt2) * (r - rot_goal).reshape(9)]
        res = jnp.concatenate(parts).astype(dtype)  # the goal's dtype (x64 robots too)
        return res, res

    def evaluate(q):
        """Residual (12,) and its Jacobian (12, dof) at q."""
        jac, r = jax.jacfwd(residual, has_aux=True)(q)
        return r, jac

    collision_value_grad = jax.vmap(
        lambda q: jax.value_and_grad(_collision_potential, argnums=1)(problem, q, eps))

    eye = jnp.eye(dof, dtype=dtype)

    def propose(q, r, jac, grad, lam, it):
        """The next candidate: capped LM step plus the null-space collision step.

        Joints at a limit that the unconstrained step would push further out are frozen
        (their Jacobian columns removed) and the step is solved again on the others: a
        projected LM with an active set, which keeps seeds from stalling at the limits.
        """
        jtj = jac.T @ jac
        free0 = jnp.linalg.solve(jtj + lam * eye, jac.T @ r)
        blocked = ((q <= lo) & (free0 > 0)) | ((q >= hi) & (free0 < 0))
        jac_m = jnp.where(blocked[None, :], 0.0, jac)
        jtj = jac_m.T @ jac_m
        grad_m = jnp.where(blocked, 0.0, grad)
        rhs = jnp.stack([jac_m.T @ r, jtj @ grad_m], axis=1)  # one factorization, two solves
        sol = jnp.linalg.solve(jtj + lam * eye, rhs)
        dq = -sol[:, 0]
        dq = dq * jnp.minimum(1.0, max_step / (jnp.max(jnp.abs(dq)) + 1e-30))
        if collision:
            dc = -COLLISION_GAIN * (grad_m - sol[:, 1])  # damped null-space projection
            dc = dc * jnp.minimum(1.0, collision_step / (jnp.max(jnp.abs(dc)) + 1e-30))
            dq = dq + jnp.where(it < num_iterations - polish, dc, 0.0)
        return jnp.clip(q + dq, lo, hi)

    # Iterations at which seeds that are neither near the pose nor free restart at random,
    # and those that evaluate the collision potential (every `collision_every`-th before
    # the polish, and every restart point, whose test needs it).
    budget = num_iterations - polish
    table = np.full(num_iterations + 1, -1, np.int32)
    for k in range(restarts):
        table[1 + (k + 1) * budget // (restarts + 1)] = k
    its = np.arange(num_iterations + 1)
    need = ((its >= 1) & (its <= budget) & (its % collision_every == 1 % collision_every)
            ) | (table >= 0)
    restart_at, need = jnp.asarray(table), jnp.asarray(need)
    def near_goal(r):
        """Every goal within its tolerances, judged on the residual (12 rows a goal)."""
        ok = jnp.ones((), bool)
        for i, (g, weight) in enumerate(zip(goals, weights, strict=True)):
            ri = r[12 * i:12 * (i + 1)]
            ok &= ((jnp.linalg.norm(ri[:3]) <= g.position_tolerance)
                   & (jnp.linalg.norm(ri[3:]) <= weight * g.orientation_tolerance))
        return ok

    def step(carry, it, pot_c, grad_c):
        # The candidate is evaluated once; a rejected one falls back on the carried
        # evaluation of the current iterate, so each iteration runs the kinematics once.
        q, r, jac, grad, pot, cost, lam, cand, q_mark, fresh = carry
        r_c, jac_c = evaluate(cand)
        cost_c = 0.5 * jnp.dot(r_c, r_c)
        accept = jnp.isfinite(cost_c) & ((cost_c < cost) | (cost_c <= floor))
        pick = lambda a, b: jnp.where(accept, a, b)  # noqa: E731
        q, r, jac, grad, pot, cost = (pick(cand, q), pick(r_c, r), pick(jac_c, jac),
                                      pick(grad_c, grad), pick(pot_c, pot),
                                      pick(cost_c, cost))
        # The first iteration only evaluates the seed (the carried cost is +inf).
        lam = jnp.where(it == 0, lam, jnp.clip(jnp.where(accept, lam * 0.3, lam * 4.0),
                                                 1e-10, 1e8))
        q_mark = jnp.where(it == num_iterations - 4, q, q_mark)
        cand = propose(q, r, jac, grad, lam, it)
        if restarts:
            near = near_goal(r)
            k = restart_at[it]
            again = (k >= 0) & ~(near & (pot < 0.5 * eps))
            cand = jnp.where(again, fresh[jnp.maximum(k, 0)], cand)
            cost = jnp.where(again, jnp.inf, cost)
            lam = jnp.where(again, 1e-3, lam)
        return q, r, jac, grad, pot, cost, lam, cand, q_mark, fresh

    def body(carry, it):
        # Seeds are vmapped inside the loop, so whether this iteration evaluates the
        # collision potential is one unbatched lax.cond (also under an outer vmap).
        cand = carry[7]
        zeros = (jnp.zeros(num_seeds, dtype), jnp.zeros_like(cand))
        if collision:
            pot_c, grad_c = jax.lax.cond(need[it], collision_value_grad, lambda c: zeros, cand)
        else:
            pot_c, grad_c = zeros
        return jax.vmap(step, in_axes=(0, None, 0, 0))(carry, it, pot_c, grad_c), None

    def run(q0, fresh):
        n = (num_seeds,)
        carry0 = (q0, jnp.zeros(n + (num_res,), dtype), jnp.zeros(n + (num_res, dof), dtype),
                  jnp.zeros_like(q0), jnp.zeros(n, dtype), jnp.full(n, jnp.inf, dtype),
                  jnp.full(n, 1e-3, dtype), q0, q0, fresh)
        # One extra iteration: the first evaluates the seed.
        (q, *_, q_mark, _), _ = jax.lax.scan(body, carry0, jnp.arange(num_iterations + 1))
        return q, jnp.max(jnp.abs(q - q_mark), axis=-1) < 1e-6

    fresh = lo_s + jax.random.uniform(k_restart, (num_seeds, max(restarts, 1), dof),
                                      dtype) * (hi_s - lo_s)
    qs, converged = run(seeds, jnp.clip(fresh, lo, hi))  # (N, dof), (N,)

    # Judge every seed by forward kinematics and the sphere model, not by its cost.
    pe_all, oe_all = pose_errors(robot, goals, qs)  # (N, G)
    within, pos_err, ori_err = errors_within(goals, pe_all, oe_all)
    in_limits = jnp.all((qs >= lo) & (qs <= hi), axis=-1)
    world_min, self_min = trajectory_clearance(problem, qs)
    min_d = jnp.minimum(world_min, self_min)
    free = (min_d >= 0.0) if collision else jnp.ones(num_seeds, bool)
    finite = jnp.all(jnp.isfinite(qs), -1) & jnp.isfinite(pos_err) & jnp.isfinite(ori_err)
    good = within & in_limits & free & finite

    # Order: good seeds first (by the chosen key), then the rest by normalized pose error.
    if order == "start":
        pref = jnp.max(jnp.abs(qs - problem.start.astype(dtype)), axis=-1)
    else:
        pref = -min_d
    err = jnp.sum(pe_all / jnp.stack([g.position_tolerance for g in goals])
                  + oe_all / jnp.stack([g.orientation_tolerance for g in goals]), -1)
    score = jnp.where(good, pref, jnp.inf)
    rank = jnp.lexsort((jnp.where(good, 0.0, jnp.nan_to_num(err, nan=jnp.inf)), score,
                        (~good).astype(jnp.int32)))
    sorted_q = qs[rank]

    def pick(carry, i):
        kept, count = carry  # (K, dof), ()
        q = sorted_q[i]
        gap = jnp.max(jnp.abs(kept - q), axis=-1)
        slot = jnp.arange(num_solutions) < count
        far = jnp.all(jnp.where(slot, gap > min_separation, True))
        take = good[rank[i]] & far & (count < num_solutions)
        kept = jnp.where(take & (jnp.arange(num_solutions) == count)[:, None], q, kept)
        return (kept, count + take.astype(jnp.int32)), take

    (_, count), taken = jax.lax.scan(
        pick, (jnp.zeros((num_solutions, dof), dtype), jnp.zeros((), jnp.int32)),
        jnp.arange(num_seeds))
    slots = rank[jnp.argsort((~taken).astype(jnp.int32), stable=True)][:num_solutions]
    distinct = jnp.arange(num_solutions) < count
    valid = good[slots] & distinct
    status = jnp.select(
        [~finite[slots], ~within[slots], ~in_limits[slots], ~free[slots], ~distinct],
        [IKStatus.NONFINITE, IKStatus.NOT_REACHED, IKStatus.JOINT_LIMITS, IKStatus.IN_COLLISION,
         IKStatus.DUPLICATE], IKStatus.SUCCESS).astype(jnp.int32)
    return IKResult(
        q=qs[slots],
        valid=valid,
        status=status,
        within_tolerance=within[slots],
        in_limits=in_limits[slots],
        collision_free=free[slots],
        converged=converged[slots],
        position_error=pos_err[slots],
        orientation_error=ori_err[slots],
        min_distance=min_d[slots],
        seed_index=slots.astype(jnp.int32),
        num_valid=count,
        success=count > 0,
    )
