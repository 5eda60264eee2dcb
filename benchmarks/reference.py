"""A plain NumPy/SciPy reference of chomp_jax's CHOMP and STOMP iterations.

This is what a user would write from the lesson, done carefully: one trajectory at a time
(the caller loops over trajectories in Python), NumPy vectorised over waypoints (and over
STOMP's rollouts), ``scipy.linalg.solveh_banded`` for K⁻¹, SciPy's banded Cholesky factor
for the noise ε ~ N(0, K⁻¹), gradients written by hand (no autodiff). It is not part of the
library; ``tests/test_benchmark_reference.py`` checks that one step equals
``chomp_jax.planners.chomp.chomp_step`` / ``chomp_jax.planners.stomp.stomp_step`` to 1e-8 in
float64, and ``benchmarks/run.py`` times it against the library.

What is computed (the same iteration as the library):

* smoothness Φ = ½ Σ_d w_d ‖A_d q̃ / dt^d‖² dt over the full trajectory q̃ (endpoints fixed),
  i.e. ½ qᵀKq + bᵀq + c over the interior, K and b from ``np.diff`` finite differences;
* obstacle cost Σ_t Σ_s c(d_ts) ‖ẋ_ts‖ dt with CHOMP's potential c(d) (clearance ε) and the
  workspace speed ẋ from ``np.gradient`` (as ``jnp.gradient``), self-collision Σ_pairs c(d) dt,
  joint limits ½ Σ (violation)² dt;
* CHOMP: q ← q − α K⁻¹∇U capped as a whole at ``max_update``, then the smooth joint-limit
  correction with columns of K⁻¹ (8 passes) and a final clip;
* STOMP: ε ~ N(0, K⁻¹) scaled to ``noise_scale``, noiseless last rollout, per-timestep state
  costs, per-timestep probabilities, update M δθ (M = K⁻¹ with columns scaled to 1/n), reuse
  of the best rollouts, noise decay, the same joint-limit correction.

Robots: a point robot (2-D / 3-D; configuration = position) and a MuJoCo arm (e.g. the
Panda) whose forward kinematics is MuJoCo C ``mj_kinematics``, one configuration per call,
and whose sphere Jacobians are exact: either ``mj_jacGeom`` per sphere (``jacobian="mj_jac"``)
or, by default, the same formula vectorised over spheres from MuJoCo's joint axes and anchors
(``jacobian="axes"``: column j of sphere s is axis_j × (x_s − anchor_j) for the joints that
move s; equal to ``mj_jacGeom`` to rounding, checked by the tests). Obstacles: spheres,
oriented boxes, cylinders (exact signed distances, gradients by hand).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse

# ---------------------------------------------------------------------------------------
# Smoothness


@dataclasses.dataclass
class Metric:
    """Smoothness metric of one problem and waypoint count (built once, reused)."""

    num_waypoints: int
    weights: np.ndarray
    k: np.ndarray  # (n, n) dense K (for Kq)
    k_ab: np.ndarray  # (bw + 1, n) lower banded K (solveh_banded)
    u_ab: np.ndarray  # (bw + 1, n) upper banded Cholesky factor U = Lᵀ, K = UᵀU
    b: np.ndarray  # (n, dof)
    c: float
    kinv: np.ndarray  # (n, n) K⁻¹ (columns: the joint-limit bumps)

    @property
    def bw(self) -> int:
        return self.k_ab.shape[0] - 1

    @property
    def dt(self) -> float:
        return 1.0 / (self.num_waypoints - 1)


def smoothness_metric(num_waypoints: int, weights, start, goal) -> Metric:
    """K, b, c of Φ_smooth = ½ qᵀKq + bᵀq + c from dense finite-difference matrices."""
    weights = np.asarray(weights, dtype=np.float64)
    start, goal = np.asarray(start, np.float64), np.asarray(goal, np.float64)
    t = num_waypoints
    dt = 1.0 / (t - 1)
    ends = np.stack([start, goal])
    full = np.zeros((t, t))
    c = 0.0
    for d, w in enumerate(weights, start=1):
        a = np.diff(np.eye(t), n=d, axis=0)  # (T − d, T) forward differences
        s = w * dt ** (1 - 2 * d)
        full += s * a.T @ a
        r = a[:, [0, -1]] @ ends
        c += 0.5 * s * float(np.sum(r * r))
    k = full[1:-1, 1:-1]
    b = full[1:-1][:, [0, -1]] @ ends
    n, bw = k.shape[0], len(weights)
    k_ab = np.zeros((bw + 1, n))
    k_up = np.zeros((bw + 1, n))
    for i in range(min(bw, n - 1) + 1):
        k_ab[i, : n - i] = np.diagonal(k, -i)
        k_up[bw - i, i:] = np.diagonal(k, i)
    u_ab = scipy.linalg.cholesky_banded(k_up, lower=False)
    kinv = scipy.linalg.solveh_banded(k_ab, np.eye(n), lower=True)
    return Metric(t, weights, k, k_ab, u_ab, b, c, kinv)


def smoothness_cost(metric: Metric, q: np.ndarray) -> float:
    """½ Σ_j q_jᵀKq_j + bᵀq + c of interior waypoints q (n, dof)."""
    return 0.5 * float(np.sum(q * (metric.k @ q))) + float(np.sum(metric.b * q)) + metric.c


def smoothness_cost_direct(traj: np.ndarray, weights) -> np.ndarray:
    """Φ_smooth of full trajectories (..., T, dof) from finite differences, (...,)."""
    dt = 1.0 / (traj.shape[-2] - 1)
    total = 0.0
    for d, w in enumerate(np.asarray(weights, np.float64), start=1):
        diff = np.diff(traj, n=d, axis=-2)
        total = total + 0.5 * w * dt ** (1 - 2 * d) * np.sum(diff * diff, axis=(-2, -1))
    return total


# ---------------------------------------------------------------------------------------
# Obstacle potential and distances


def potential(d: np.ndarray, eps: float) -> np.ndarray:
    """CHOMP's c(d): −d + ε/2 (d < 0), (d − ε)²/(2ε) (0 ≤ d < ε), 0 beyond."""
    return np.where(d < 0, -d + 0.5 * eps, np.where(d < eps, 0.5 * (d - eps) ** 2 / eps, 0.0))


def potential_grad(d: np.ndarray, eps: float) -> np.ndarray:
    """c'(d)."""
    return np.where(d < 0, -1.0, np.where(d < eps, (d - eps) / eps, 0.0))


def _norm_and_unit(v: np.ndarray):
    """‖v‖ over the last axis and v/‖v‖ (0 where ‖v‖ = 0), like the library's safe_norm."""
    n = np.sqrt(np.sum(v * v, axis=-1))
    unit = v / np.where(n > 0, n, 1.0)[..., None]
    return n, unit


FAR = 1e3  # distance of an empty world (as chomp_jax.geometry.FAR)


@dataclasses.dataclass
class World:
    """Real (unpadded) obstacles as NumPy arrays."""

    sphere_center: np.ndarray  # (Ns, 3)
    sphere_radius: np.ndarray  # (Ns,)
    box_center: np.ndarray  # (Nb, 3)
    box_rot: np.ndarray  # (Nb, 3, 3), columns = box axes
    box_half: np.ndarray  # (Nb, 3)
    cyl_center: np.ndarray  # (Nc, 3)
    cyl_rot: np.ndarray  # (Nc, 3, 3), third column = axis
    cyl_radius: np.ndarray  # (Nc,)
    cyl_half_height: np.ndarray  # (Nc,)


def world_from_jax(world: Any) -> World:
    """Convert a chomp_jax ``World`` (one, unbatched) to NumPy, dropping padded slots."""
    def take(group, *names):
        m = np.asarray(group.mask, bool)
        return [np.asarray(getattr(group, n), np.float64)[m] for n in names]

    if np.asarray(world.capsules.mask).any() or np.asarray(world.planes.mask).any():
        raise NotImplementedError("the reference handles spheres, boxes and cylinders")
    return World(*take(world.spheres, "center", "radius"),
                 *take(world.boxes, "center", "rot", "half"),
                 *take(world.cylinders, "center", "rot", "radius", "half_height"))


def _local(x: np.ndarray, center: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Points (..., 3) in every frame (N, 3), (N, 3, 3) -> (..., N, 3)."""
    return np.einsum("...i,nij->...nj", x, rot) - np.einsum("ni,nij->nj", center, rot)


def obstacle_distances(world: World, x: np.ndarray, radii: np.ndarray):
    """Signed distances of spheres (x (..., S, 3), radii (S,)) to every obstacle.

    Returns:
      d (..., S, N) and ∂d/∂x (..., S, N, 3), obstacles in the order spheres, boxes,
      cylinders.
    """
    ds, gs = [], []
    if len(world.sphere_radius):
        diff = x[..., :, None, :] - world.sphere_center  # (..., S, N, 3)
        n, unit = _norm_and_unit(diff)
        ds.append(n - world.sphere_radius)
        gs.append(unit)
    if len(world.box_half):
        p = _local(x, world.box_center, world.box_rot)  # (..., S, N, 3)
        sign = np.sign(p)
        q = np.abs(p) - world.box_half
        qpos = np.maximum(q, 0.0)
        out, unit = _norm_and_unit(qpos)
        qmax = np.max(q, axis=-1)
        d = out + np.minimum(qmax, 0.0)
        inside = (qmax < 0)[..., None] * (q == qmax[..., None])
        g_local = sign * (unit + inside)
        ds.append(d)
        gs.append(np.einsum("nij,...nj->...ni", world.box_rot, g_local))
    if len(world.cyl_radius):
        p = _local(x, world.cyl_center, world.cyl_rot)
        rho, u_xy = _norm_and_unit(p[..., :2])
        d_rad = rho - world.cyl_radius
        d_ax = np.abs(p[..., 2]) - world.cyl_half_height
        pr, pa = np.maximum(d_rad, 0.0), np.maximum(d_ax, 0.0)
        out = np.sqrt(pr * pr + pa * pa)
        safe = np.where(out > 0, out, 1.0)
        inner = np.minimum(np.maximum(d_rad, d_ax), 0.0)
        w_rad = pr / safe + ((inner < 0) & (d_rad >= d_ax))
        w_ax = pa / safe + ((inner < 0) & (d_ax > d_rad))
        g_local = np.concatenate(
            [w_rad[..., None] * u_xy, (w_ax * np.sign(p[..., 2]))[..., None]], axis=-1)
        ds.append(out + inner)
        gs.append(np.einsum("nij,...nj->...ni", world.cyl_rot, g_local))
    if not ds:
        shape = x.shape[:-1] + (0,)
        return np.zeros(shape), np.zeros(shape + (3,))
    d = np.concatenate(ds, axis=-1) - radii[:, None]
    return d, np.concatenate(gs, axis=-2)


def world_distance(world: World, x: np.ndarray, radii: np.ndarray):
    """Distance of each sphere to the nearest obstacle: d (..., S), ∂d/∂x (..., S, 3)."""
    d, g = obstacle_distances(world, x, radii)
    if d.shape[-1] == 0:
        return np.full(d.shape[:-1], FAR), np.zeros(d.shape[:-1] + (3,))
    k = np.argmin(d, axis=-1)
    dmin = np.take_along_axis(d, k[..., None], axis=-1)[..., 0]
    gmin = np.take_along_axis(g, k[..., None, None], axis=-2)[..., 0, :]
    return dmin, gmin


# ---------------------------------------------------------------------------------------
# Robots


class PointRobot:
    """A point (or ball) whose configuration is its position in 2-D (plane z = 0) or 3-D."""

    def __init__(self, dim: int, lower, upper, radius: float = 0.0):
        self.dof = dim
        self.lower = np.broadcast_to(np.asarray(lower, np.float64), (dim,)).copy()
        self.upper = np.broadcast_to(np.asarray(upper, np.float64), (dim,)).copy()
        self.radii = np.array([float(radius)])
        self.pairs = np.zeros((0, 2), int)
        self.pair_cap = np.zeros(0)
        self._jac = np.eye(3, dim)  # (3, dof)

    def kinematics(self, q: np.ndarray, jacobian: bool = True):
        """Sphere centres (..., 1, 3) and their Jacobians (..., 1, 3, dof)."""
        x = np.concatenate([q, np.zeros(q.shape[:-1] + (3 - self.dof,))], axis=-1)[..., None, :]
        if not jacobian:
            return x, None
        return x, np.broadcast_to(self._jac, q.shape[:-1] + (1, 3, self.dof))


class MujocoRobot:
    """A sphere-covered arm through MuJoCo C: ``mj_kinematics`` per configuration."""

    def __init__(self, host: Any, jacobian: str = "axes"):
        import mujoco

        self.mujoco = mujoco
        self.m = host.mj_model
        self.d = mujoco.MjData(self.m)
        self.dof = host.dof
        self.lower = np.asarray(host.lower, np.float64)
        self.upper = np.asarray(host.upper, np.float64)
        self.radii = np.asarray(host.sphere_radius, np.float64)
        self.pairs = np.asarray(host.self_pairs, int).reshape(-1, 2)
        # Per-pair clearance caps: part of the robot's cost definition, as the loader sets
        # them (half the largest distance of each pair over sampled configurations).
        from chomp_jax.robots.robot_model import self_pair_caps, self_pair_ranges

        self.pair_cap = self_pair_caps(self_pair_ranges(host)[1])
        self.geoms = np.asarray(host.sphere_geom_ids, int)
        self.qpos_adr = np.asarray(host.qpos_adr, int)
        self.qpos0 = np.array(self.m.qpos0, np.float64)
        m = self.m
        joint_of_q = [int(np.flatnonzero(m.jnt_qposadr == a)[0]) for a in self.qpos_adr]
        self.joints = np.asarray(joint_of_q, int)
        self.dof_adr = np.asarray(m.jnt_dofadr[self.joints], int)
        self.hinge = m.jnt_type[self.joints] == mujoco.mjtJoint.mjJNT_HINGE
        # moves[s, j]: joint j is on the path from the world to sphere s's body.
        moves = np.zeros((len(self.geoms), self.dof), bool)
        for s, g in enumerate(self.geoms):
            b = int(m.geom_bodyid[g])
            while b > 0:
                for j, jid in enumerate(self.joints):
                    if int(m.jnt_bodyid[jid]) == b:
                        moves[s, j] = True
                b = int(m.body_parentid[b])
        self.moves = moves
        if jacobian not in ("axes", "mj_jac"):
            raise ValueError("jacobian must be 'axes' or 'mj_jac'")
        self.jacobian = jacobian
        # Incidence of the self pairs (P, S): +1 for the first sphere, −1 for the second.
        p = len(self.pairs)
        rows = np.concatenate([np.arange(p), np.arange(p)])
        cols = np.concatenate([self.pairs[:, 0], self.pairs[:, 1]])
        vals = np.concatenate([np.ones(p), -np.ones(p)])
        self.incidence_t = scipy.sparse.csr_matrix(
            (vals, (cols, rows)), shape=(len(self.geoms), p))

    def kinematics(self, q: np.ndarray, jacobian: bool = True):
        """Sphere centres (..., S, 3) and Jacobians (..., S, 3, dof), one mj_kinematics each."""
        mj, m, d = self.mujoco, self.m, self.d
        flat = q.reshape(-1, self.dof)
        num, ns = flat.shape[0], len(self.geoms)
        x = np.empty((num, ns, 3))
        jac = np.empty((num, ns, 3, self.dof)) if jacobian else None
        qpos = self.qpos0.copy()
        jacp = np.zeros((3, m.nv))
        for k in range(num):
            qpos[self.qpos_adr] = flat[k]
            d.qpos[:] = qpos
            mj.mj_kinematics(m, d)
            x[k] = d.geom_xpos[self.geoms]
            if not jacobian:
                continue
            if self.jacobian == "mj_jac":
                mj.mj_comPos(m, d)  # mj_jac reads cdof and subtree_com
                for s, g in enumerate(self.geoms):
                    mj.mj_jacGeom(m, d, jacp, None, int(g))
                    jac[k, s] = jacp[:, self.dof_adr]
            else:
                axis = d.xaxis[self.joints]  # (dof, 3) world joint axes
                anchor = d.xanchor[self.joints]  # (dof, 3)
                lever = x[k][:, None, :] - anchor  # (S, dof, 3)
                col = np.where(self.hinge[:, None], np.cross(axis, lever), axis)
                jac[k] = np.swapaxes(col * self.moves[..., None], -1, -2)
        x = x.reshape(q.shape[:-1] + (ns, 3))
        if jacobian:
            jac = jac.reshape(q.shape[:-1] + (ns, 3, self.dof))
        return x, jac


def robot_from_jax(robot: Any, jacobian: str = "axes"):
    """The reference robot of a chomp_jax ``Robot`` (point robots or ``load_robot`` arms)."""
    host = getattr(robot.params, "host", None)
    if host is not None and hasattr(host, "mj_model"):
        return MujocoRobot(host, jacobian)
    if robot.name.startswith("point"):
        return PointRobot(robot.dof, np.asarray(robot.lower), np.asarray(robot.upper),
                          float(np.asarray(robot.radii)[0]))
    raise NotImplementedError(f"no reference kinematics for robot {robot.name!r}")


@dataclasses.dataclass
class Problem:
    """Reference problem: robot, world, start, goal (NumPy)."""

    robot: Any
    world: World
    start: np.ndarray
    goal: np.ndarray


def problem_from_jax(problem: Any, jacobian: str = "axes") -> Problem:
    """Convert a chomp_jax ``Problem`` (unbatched)."""
    return Problem(robot_from_jax(problem.robot, jacobian), world_from_jax(problem.world),
                   np.asarray(problem.start, np.float64), np.asarray(problem.goal, np.float64))


# ---------------------------------------------------------------------------------------
# State costs (per waypoint) and their gradient


def _gradient_adjoint(w: np.ndarray, dt: float, axis: int) -> np.ndarray:
    """Gᵀw for the linear map G = np.gradient(·, dt, axis) (edge_order 1)."""
    w = np.moveaxis(w, axis, 0)
    g = np.zeros_like(w)
    g[0] -= w[0] / dt
    g[1] += w[0] / dt
    g[:-2] -= w[1:-1] / (2 * dt)
    g[2:] += w[1:-1] / (2 * dt)
    g[-2] -= w[-1] / dt
    g[-1] += w[-1] / dt
    return np.moveaxis(g, 0, axis)


def state_costs(cfg: Any, problem: Problem, traj: np.ndarray, grad: bool = False):
    """Weighted obstacle + self-collision + joint-limit cost per waypoint.

    Args:
      cfg: hyperparameters with ``obstacle_weight``, ``clearance``, ``joint_limit_weight``.
      problem: reference problem.
      traj: (..., T, dof) full trajectories (endpoints included).
      grad: also return ∂(Σ_t cost_t)/∂traj.

    Returns:
      (..., T) costs, and with ``grad`` the (..., T, dof) gradient.
    """
    robot = problem.robot
    eps = float(cfg.clearance)
    w_obs, w_jl = float(cfg.obstacle_weight), float(cfg.joint_limit_weight)
    num_t = traj.shape[-2]
    dt = 1.0 / (num_t - 1)
    x, jac = robot.kinematics(traj, jacobian=grad)  # (..., T, S, 3), (..., T, S, 3, dof)

    # Obstacles, weighted by workspace speed.
    d, dd_dx = world_distance(problem.world, x, robot.radii)  # (..., T, S)
    vel = np.gradient(x, dt, axis=-3)
    speed, vhat = _norm_and_unit(vel)
    c = potential(d, eps)
    obs = np.sum(c * speed, axis=-1) * dt

    # Self collision.
    pairs = robot.pairs
    if len(pairs):
        diff = x[..., pairs[:, 0], :] - x[..., pairs[:, 1], :]  # (..., T, P, 3)
        dist, dhat = _norm_and_unit(diff)
        dp = dist - robot.radii[pairs[:, 0]] - robot.radii[pairs[:, 1]]
        eps_p = np.maximum(np.minimum(eps, robot.pair_cap), 1e-9)
        slf = np.sum(potential(dp, eps_p), axis=-1) * dt
    else:
        slf = 0.0

    # Joint limits.
    over_hi = np.maximum(traj - robot.upper, 0.0)
    over_lo = np.maximum(robot.lower - traj, 0.0)
    over = over_hi + over_lo
    jl = 0.5 * np.sum(over * over, axis=-1) * dt

    cost = w_obs * (obs + slf) + w_jl * jl
    if not grad:
        return cost

    # d/dx of Σ_t obs_t: c'(d) ∇d ‖ẋ‖ + Gᵀ(c ẋ/‖ẋ‖), times dt.
    g_x = (potential_grad(d, eps) * speed)[..., None] * dd_dx
    g_x = g_x + _gradient_adjoint(c[..., None] * vhat, dt, axis=-3)
    g_x = g_x * dt
    if len(pairs):
        g_pair = (potential_grad(dp, eps_p) * dt)[..., None] * dhat  # (..., T, P, 3)
        lead = g_pair.shape[:-2]
        p = g_pair.shape[-2]
        flat = np.moveaxis(g_pair.reshape((-1, p, 3)), 1, 0).reshape(p, -1)
        g_s = robot.incidence_t @ flat  # (S, prod(lead) * 3)
        g_s = np.moveaxis(g_s.reshape(-1, int(np.prod(lead, dtype=int)), 3), 0, 1)
        g_x = g_x + g_s.reshape(lead + (-1, 3))
    g_traj = w_obs * np.einsum("...si,...sij->...j", g_x, jac)
    g_traj = g_traj + w_jl * dt * (over_hi - over_lo)
    return cost, g_traj


def full(problem: Problem, q: np.ndarray) -> np.ndarray:
    """Interior waypoints (..., n, dof) with the endpoints attached -> (..., n + 2, dof)."""
    lead = q.shape[:-2]
    s = np.broadcast_to(problem.start, lead + (1, q.shape[-1]))
    g = np.broadcast_to(problem.goal, lead + (1, q.shape[-1]))
    return np.concatenate([s, q, g], axis=-2)


def smooth_limit_correction(q, kinv, lower, upper, num_passes: int = 8, start=None, goal=None):
    """Subtract scaled K⁻¹ bumps through the worst violation of each joint, then clip.

    With ``start`` and ``goal``, the natural spline through the waypoints (SciPy's
    ``CubicSpline``) at 1/8 … 7/8 of every segment is kept 1e-4 of the range inside too,
    by the bump K⁻¹a of the point's weights a on the interior waypoints.
    """
    from scipy.interpolate import CubicSpline

    span = np.where(np.isfinite(upper - lower), upper - lower, 0.0)
    n, dof = q.shape
    rows, offset, margin = np.eye(n), np.zeros((n, dof)), np.tile(1e-6 * span, (n, 1))
    if start is not None:
        frac = np.arange(1, 8) / 8.0
        s = (np.arange(n + 1)[:, None] + frac[None, :]).ravel() / (n + 1)
        smap = CubicSpline(np.linspace(0, 1, n + 2), np.eye(n + 2), bc_type="natural")(s)
        rows = np.concatenate([rows, smap[:, 1:-1]])
        offset = np.concatenate([offset, np.outer(smap[:, 0], start)
                                 + np.outer(smap[:, -1], goal)])
        margin = np.concatenate([margin, np.tile(1e-4 * span, (len(s), 1))])
    lo, hi = lower + margin, upper - margin
    cols = np.arange(dof)
    for _ in range(num_passes):
        p = rows @ q + offset
        viol = p - np.clip(p, lo, hi)
        if not viol.any():  # nothing violates: the remaining passes are the identity
            break
        r_star = np.argmax(np.abs(viol), axis=0)
        v = viol[r_star, cols]
        bump = kinv @ rows[r_star].T  # (n, dof): column j is K⁻¹ a_{r*_j}
        peak = np.einsum("jn,nj->j", rows[r_star], bump)
        q = q - bump * (v / peak)[None, :]
    return np.clip(q, lower, upper)


# ---------------------------------------------------------------------------------------
# CHOMP


def chomp_cost_and_grad(cfg: Any, problem: Problem, metric: Metric, q: np.ndarray):
    """U(q) = w_s Φ_smooth + Σ_t state costs and ∇U for interior waypoints q (n, dof)."""
    ws = float(cfg.smoothness_weight)
    cost_t, g = state_costs(cfg, problem, full(problem, q), grad=True)
    cost = ws * smoothness_cost(metric, q) + float(np.sum(cost_t))
    grad = ws * (metric.k @ q + metric.b) + g[1:-1]
    return cost, grad


def chomp_step(cfg: Any, problem: Problem, metric: Metric, q: np.ndarray):
    """One covariant CHOMP step; returns (new q, U(q))."""
    cost, grad = chomp_cost_and_grad(cfg, problem, metric, q)
    step = scipy.linalg.solveh_banded(metric.k_ab, grad, lower=True) * float(cfg.step_size)
    peak = np.max(np.abs(step))
    step = step * min(1.0, float(cfg.max_update) / max(peak, 1e-30))
    q = smooth_limit_correction(q - step, metric.kinv, problem.robot.lower, problem.robot.upper,
                                start=problem.start, goal=problem.goal)
    return q, cost


# ---------------------------------------------------------------------------------------
# STOMP


@dataclasses.dataclass
class StompState:
    """Per-trajectory STOMP state (as chomp_jax.planners.stomp.StompState)."""

    q: np.ndarray
    scale: float
    reuse_q: np.ndarray
    reuse_cost: np.ndarray
    cost: float
    col_scale: np.ndarray
    noise_norm: float


def stomp_init(cfg: Any, metric: Metric, q0: np.ndarray) -> StompState:
    n = q0.shape[0]
    col_scale = 1.0 / (n * np.max(metric.kinv, axis=0))
    noise_norm = 1.0 / np.sqrt(np.max(np.diagonal(metric.kinv)))
    reuse_q = np.broadcast_to(q0, (cfg.num_reuse,) + q0.shape).copy()
    reuse_cost = np.full((cfg.num_reuse, n), np.inf)
    return StompState(q0, float(cfg.noise_scale), reuse_q, reuse_cost, np.inf, col_scale,
                      noise_norm)


def sample_noise(metric: Metric, z: np.ndarray) -> np.ndarray:
    """ε = U⁻¹ z ~ N(0, K⁻¹) for standard-normal z (n, ...) -> (..., n, ...) like the library.

    ``z`` has shape (n, K', dof); the result (K', n, dof).
    """
    n = z.shape[0]
    eps = scipy.linalg.solve_banded((0, metric.bw), metric.u_ab, z.reshape(n, -1))
    return np.moveaxis(eps.reshape(z.shape), 0, 1)


def stomp_total_cost(cfg: Any, problem: Problem, traj: np.ndarray) -> float:
    """Σ_t state cost + w_s Φ_smooth of one full trajectory."""
    return float(np.sum(state_costs(cfg, problem, traj))) + float(cfg.smoothness_weight) * float(
        smoothness_cost_direct(traj, cfg.derivative_weights))


def stomp_step(cfg: Any, problem: Problem, metric: Metric, state: StompState,
               z: np.ndarray | None = None, rng: np.random.Generator | None = None):
    """One STOMP iteration; ``z`` (n, K', dof) standard normal (else drawn from ``rng``).

    Returns:
      (new state, total cost of the mean).
    """
    n, dof = state.q.shape
    num_new = cfg.num_rollouts - cfg.num_reuse
    if z is None:
        z = rng.standard_normal((n, num_new, dof))
    eps_new = sample_noise(metric, z) * (state.scale * state.noise_norm)
    eps_new[-1] = 0.0  # the last rollout is the mean
    roll_new = state.q + eps_new
    trajs = full(problem, roll_new)
    cost_all = state_costs(cfg, problem, trajs)  # (K', T), all rollouts in one call
    cost_new = cost_all[:, 1:-1]
    mean_cost = float(np.sum(cost_all[-1])) + float(cfg.smoothness_weight) * float(
        smoothness_cost_direct(trajs[-1], cfg.derivative_weights))
    rollouts = np.concatenate([state.reuse_q, roll_new], axis=0)
    costs = np.concatenate([state.reuse_cost, cost_new], axis=0)
    eps = rollouts - state.q

    finite = np.isfinite(costs)
    lo = np.min(np.where(finite, costs, np.inf), axis=0)
    hi = np.max(np.where(finite, costs, -np.inf), axis=0)
    spread = hi - lo
    with np.errstate(invalid="ignore"):
        norm = np.where(spread > 1e-12, (costs - lo) / np.where(spread > 1e-12, spread, 1.0),
                        0.0)
    logits = np.where(finite, -float(cfg.temperature) * norm, -np.inf)
    ex = np.exp(logits - np.max(logits, axis=0))
    prob = ex / np.sum(ex, axis=0)
    delta = np.sum(prob[:, :, None] * eps, axis=0)
    update = scipy.linalg.solveh_banded(metric.k_ab, delta * state.col_scale[:, None],
                                        lower=True)
    q = smooth_limit_correction(state.q + update, metric.kinv, problem.robot.lower,
                                problem.robot.upper, start=problem.start, goal=problem.goal)
    keep = np.argsort(np.sum(costs, axis=1), kind="stable")[: cfg.num_reuse]
    new = StompState(q, state.scale * float(cfg.noise_decay), rollouts[keep], costs[keep],
                     mean_cost, state.col_scale, state.noise_norm)
    return new, mean_cost


# ---------------------------------------------------------------------------------------
# Batches: a Python loop over trajectories


def chomp_batch(cfg, problem, metric, qs):
    """One CHOMP step for each trajectory of qs (B, n, dof), looped in Python."""
    out = [chomp_step(cfg, problem, metric, q) for q in qs]
    return np.stack([o[0] for o in out]), np.array([o[1] for o in out])


def stomp_batch(cfg, problem, metric, states, rng):
    """One STOMP step for each state, looped in Python."""
    return [stomp_step(cfg, problem, metric, s, rng=rng)[0] for s in states]
