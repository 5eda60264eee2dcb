"""Finite-difference smoothness: the banded metric K and the endpoint term b.

A trajectory has T waypoints q̃ = [q_0, q_1 … q_{T-2}, q_{T-1}] with fixed endpoints; the
optimizer moves the n = T − 2 interior waypoints q. With dt = 1/(T − 1) and the forward
difference operator A_d of order d (rows of binomial coefficients),

    Φ_smooth(q̃) = ½ Σ_d w_d ‖A_d q̃ / dt^d‖² dt = ½ qᵀKq + bᵀq + c,

so K = Σ_d w_d dt^{1−2d} A_d,intᵀ A_d,int is banded with bandwidth max d, and b collects the
fixed endpoints. The dt scaling makes Φ_smooth a Riemann sum of ∫‖ξ^{(d)}‖², independent of T.

The lesson's sketch differs in two ways that matter: its gradient Kq drops the endpoint term
b (so the optimum is not the straight line), and its "tridiagonal" K for acceleration is in
fact pentadiagonal (bandwidth 2); both are right here.
"""

from __future__ import annotations

from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.linalg import banded_matvec


def difference_coefficients(order: int) -> np.ndarray:
    """Forward-difference stencil of the given order: (order + 1,) binomial coefficients.

    Args:
      order: 1 (velocity), 2 (acceleration), 3 (jerk), ...

    Returns:
      c with (A_d x)_i = Σ_k c_k x_{i+k}.
    """
    c = np.array([1.0])
    for _ in range(order):
        c = np.convolve(c, [-1.0, 1.0])
    return c


def difference_matrix(num_waypoints: int, order: int) -> np.ndarray:
    """Dense (T − d, T) finite-difference matrix A_d (reference and tests only)."""
    c = difference_coefficients(order)
    a = np.zeros((num_waypoints - order, num_waypoints))
    for i in range(num_waypoints - order):
        a[i, i : i + order + 1] = c
    return a


@lru_cache(maxsize=64)
def _unit_terms(num_waypoints: int, order: int, bandwidth: int) -> tuple[np.ndarray, np.ndarray]:
    """Banded interior block and endpoint coupling of A_dᵀA_d (unscaled), built on the host.

    Returns:
      ab: (bandwidth + 1, n) lower banded storage of (A_dᵀA_d)[1:-1, 1:-1].
      ends: (n, 2) columns of A_dᵀA_d coupling interior rows to q_0 and q_{T-1}.
    """
    n = num_waypoints - 2
    ab = np.zeros((bandwidth + 1, n))
    ends = np.zeros((n, 2))
    if num_waypoints - order <= 0:
        return ab, ends
    a = difference_matrix(num_waypoints, order)
    ata = a.T @ a  # (T, T), host-side, static structure only: T is small and this runs once.
    inner = ata[1:-1, 1:-1]
    for off in range(min(bandwidth, n - 1) + 1):
        ab[off, : n - off] = np.diagonal(inner, -off)
    ends[:, 0] = ata[1:-1, 0]
    ends[:, 1] = ata[1:-1, -1]
    return ab, ends


def smoothness_metric(
    num_waypoints: int, weights: jax.Array, start: jax.Array, goal: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Banded K, endpoint term b and constant c of the smoothness cost.

    Args:
      num_waypoints: T (static), including both endpoints; T ≥ 3.
      weights: (D,) traced weights w_1 … w_D of the velocity, acceleration, (jerk) terms;
        the bandwidth of K is D (static from the shape).
      start: (dof,) fixed first waypoint.
      goal: (dof,) fixed last waypoint.

    Returns:
      k_ab: (D + 1, T − 2) K in lower banded storage (``ab[i, j] = K[j + i, j]``).
      b: (T − 2, dof) linear term, so that ∇Φ_smooth = K q + b.
      c: () constant, so that Φ_smooth = ½ Σ_j q_jᵀ K q_j + Σ b⊙q + c.
    """
    weights = jnp.asarray(weights)
    num_orders = weights.shape[0]
    dt = 1.0 / (num_waypoints - 1)
    dtype = jnp.result_type(weights, start)
    ends = jnp.stack([start, goal]).astype(dtype)  # (2, dof)
    k_ab = 0.0
    b = 0.0
    c = 0.0
    for d in range(1, num_orders + 1):
        unit_ab, unit_ends = _unit_terms(num_waypoints, d, num_orders)
        s = weights[d - 1] * dt ** (1 - 2 * d)
        k_ab = k_ab + s * jnp.asarray(unit_ab, dtype)
        b = b + s * (jnp.asarray(unit_ends, dtype) @ ends)
        a = difference_matrix(num_waypoints, d)
        r = jnp.asarray(a[:, [0, -1]], dtype) @ ends  # A_d applied to the endpoints alone
        c = c + 0.5 * s * jnp.sum(r * r)
    return k_ab, b, c


def smoothness_cost(q: jax.Array, k_ab: jax.Array, b: jax.Array, c: jax.Array) -> jax.Array:
    """Φ_smooth of interior waypoints q (n, dof) given the terms of ``smoothness_metric``."""
    return 0.5 * jnp.sum(q * banded_matvec(k_ab, q)) + jnp.sum(b * q) + c


def finite_differences(traj: jax.Array, order: int) -> jax.Array:
    """Unscaled forward differences A_d q̃ of a full trajectory (T, dof): (T − d, dof)."""
    num_waypoints = traj.shape[0]
    coef = difference_coefficients(order)
    # Python floats (weakly typed): a float32 trajectory stays float32 under x64.
    return sum(float(coef[k]) * traj[k : num_waypoints - order + k] for k in range(order + 1))


def smoothness_cost_direct(traj: jax.Array, weights: jax.Array) -> jax.Array:
    """Φ_smooth computed from finite differences of a full trajectory (T, dof).

    Independent of K and b: equal to ½qᵀKq + bᵀq + c with the same gradient Kq + b, without
    the float32 cancellation of that form's large terms. CHOMP's objective uses it.
    """
    num_waypoints = traj.shape[0]
    dt = 1.0 / (num_waypoints - 1)
    total = 0.0
    for d in range(1, weights.shape[0] + 1):
        diff = finite_differences(traj, d)
        total = total + 0.5 * weights[d - 1] * dt ** (1 - 2 * d) * jnp.sum(diff * diff)
    return total


def smoothness_per_waypoint(traj: jax.Array, weights: jax.Array) -> jax.Array:
    """Φ_smooth of a full trajectory (T, dof) split over its T waypoints, (T,).

    Row i of A_d spans waypoints i … i + d; its term is charged to waypoint i + d // 2, so
    the (T,) terms sum to ``smoothness_cost_direct``. STOMP's per-timestep control cost.
    """
    num_waypoints = traj.shape[0]
    dt = 1.0 / (num_waypoints - 1)
    total = jnp.zeros((num_waypoints,), traj.dtype)
    for d in range(1, weights.shape[0] + 1):
        diff = finite_differences(traj, d)
        rows = 0.5 * weights[d - 1] * dt ** (1 - 2 * d) * jnp.sum(diff * diff, axis=-1)
        lead = d // 2
        total = total + jnp.pad(rows, (lead, d - lead))
    return total
