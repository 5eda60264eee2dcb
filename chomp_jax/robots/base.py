"""The robot contract shared by every kinematic model.

A robot is a pytree: joint limits and collision spheres are traced arrays, the forward
kinematics function and joint names are static. Every robot, from a 2-D point to a Panda
loaded through MuJoCo, is seen by the costs and optimizers only through ``sphere_centers``:
the world positions of its collision spheres (points are spheres of radius 0).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax._pytree import pytree_dataclass, static_field
from chomp_jax.geometry.pair_cost import block_min_distance, block_pair_cost, dense_pair_cost
from chomp_jax.numerics import safe_norm

ENDPOINT_LIMIT_TOLERANCE = 1e-4
"""How far (rad, or m for a prismatic joint) a start or goal may lie outside a joint limit.

URDF limits are often roundings (±3.14159 for ±π) while requests put a joint exactly at ±π,
and MoveIt accepts start states within a bounds tolerance. Endpoints within this tolerance
of the limits are accepted; interior waypoints must stay inside the limits
(``chomp_jax.solver.check.fine_check``; the MuJoCo-C checker
``chomp_jax.collision.check.check_trajectory_mujoco`` accepts every configuration within
``limits_with_endpoints``). Robot-independent.
"""


@pytree_dataclass
class Robot:
    """A kinematic chain covered by collision spheres.

    Attributes:
      lower: (dof,) lower joint limits; ``-inf`` for an unlimited joint.
      upper: (dof,) upper joint limits; ``+inf`` for an unlimited joint.
      radii: (S,) collision sphere radii (0 for a point).
      self_pairs: (P, 2) int32 indices of sphere pairs checked for self-collision (P may be 0).
      params: pytree of traced kinematic parameters handed to ``fk`` (link lengths, an
        ``mjx.Model``, ...).
      fk: static function ``fk(params, q) -> (S, 3)`` sphere centres in the world frame for
        one configuration ``q`` of shape (dof,).
      joint_names: static tuple of dof joint names.
      name: static robot name.
      sphere_link: static tuple of S link names, one per sphere (for reports).
      self_blocks: static ``((a0, a1, b0, b1), ...)``: ``self_pairs`` is, in order, the
        row-major enumeration of the sphere-index rectangles [a0, a1) x [b0, b1) (all sphere
        pairs of a checked link pair; see ``pair_blocks``). When given, self distances are
        computed block by block from contiguous slices (no gather, whose gradient is a
        scatter-add, so the value and gradient are cheaper). Empty: the checks gather the
        pairs and the self-collision cost evaluates all S × S distances densely.
      self_cap: (P,) largest clearance the self-collision cost asks of each pair, or None
        (no cap). ``mujoco_robot.load_robot`` caps a pair at half the largest distance it
        reaches over sampled configurations (``robot_model.self_pair_caps``), so pairs that
        no motion can separate (spheres on one joint axis) do not fight the optimizer;
        the fine check ignores the cap.
    """

    lower: jax.Array
    upper: jax.Array
    radii: jax.Array
    self_pairs: jax.Array
    params: Any
    fk: Callable[[Any, jax.Array], jax.Array] = static_field()
    joint_names: tuple[str, ...] = static_field()
    name: str = static_field(default="robot")
    sphere_link: tuple[str, ...] = static_field(default=())
    self_blocks: tuple[tuple[int, int, int, int], ...] = static_field(default=())
    self_cap: Any = None

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def num_spheres(self) -> int:
        """Number of collision spheres S."""
        return self.radii.shape[0]

    def sphere_centers(self, q: jax.Array) -> jax.Array:
        """World positions of the collision spheres.

        Args:
          q: (..., dof) configurations; leading axes are vmapped.

        Returns:
          (..., S, 3) sphere centres.
        """
        fn = lambda x: self.fk(self.params, x)  # noqa: E731
        for _ in range(q.ndim - 1):
            fn = jax.vmap(fn)
        return fn(q)

    def _blocks_tile_pairs(self) -> bool:
        """Whether ``self_blocks`` enumerate exactly the ``self_pairs`` (static)."""
        return bool(self.self_blocks) and sum(
            (a1 - a0) * (b1 - b0) for a0, a1, b0, b1 in self.self_blocks
        ) == self.self_pairs.shape[0]

    def self_distances(self, centers: jax.Array) -> jax.Array:
        """Signed distances between the checked self-collision sphere pairs.

        Args:
          centers: (..., S, 3) sphere centres from ``sphere_centers``.

        Returns:
          (..., P) surface-to-surface distances (negative when penetrating).
        """
        if self._blocks_tile_pairs():
            parts = []
            for a0, a1, b0, b1 in self.self_blocks:
                diff = centers[..., a0:a1, None, :] - centers[..., None, b0:b1, :]
                d = (safe_norm(diff, axis=-1) - self.radii[a0:a1, None]
                     - self.radii[None, b0:b1])
                parts.append(d.reshape(d.shape[:-2] + (-1,)))
            return jnp.concatenate(parts, axis=-1)
        i, j = self.self_pairs[:, 0], self.self_pairs[:, 1]
        diff = centers[..., i, :] - centers[..., j, :]
        dist = safe_norm(diff, axis=-1)
        return dist - self.radii[i] - self.radii[j]


    def self_min_distance(self, centers: jax.Array) -> jax.Array:
        """Smallest signed distance over the checked self pairs, per configuration.

        ``jnp.min(self_distances(centers), axis=-1)``, evaluated on the merged rectangles of
        ``self_blocks`` (``geometry.pair_cost.block_layout``) where the robot has blocks: a
        few rectangles per call site of a solve instead of one slice per block.

        Args:
          centers: (..., S, 3) sphere centres.

        Returns:
          (...,) the minimum (the robot must have at least one pair).
        """
        if self._blocks_tile_pairs():
            return block_min_distance(centers, self.radii, self.self_blocks, safe_norm)
        return jnp.min(self.self_distances(centers), axis=-1)

    def self_cost(self, centers: jax.Array, clearance: jax.Array,
                  potential: Callable[[jax.Array, jax.Array], jax.Array]) -> jax.Array:
        """Sum of ``potential(d, ε_p)`` over the self pairs, ε_p = min(clearance, cap_p).

        With ``self_blocks`` the pairs are evaluated on contiguous slices, blocks merged into
        a few rectangles (``geometry.pair_cost.block_pair_cost``); otherwise all S × S
        sphere distances are computed from the Gram matrix of the centres and masked to the
        pairs (``geometry.pair_cost.dense_pair_cost``). Both compute the value and its
        derivatives in one pass (a ``jax.custom_jvp``), differentiable to any order.

        Args:
          centers: (..., S, 3) sphere centres.
          clearance: ε (traced).
          potential: ``c(d, eps)`` elementwise (``chomp_jax.costs.obstacle_potential``).

        Returns:
          (...,) summed costs.
        """
        num_pairs = self.self_pairs.shape[0]
        dtype = centers.dtype
        if num_pairs == 0:
            return jnp.zeros(centers.shape[:-2], dtype)
        cap = (jnp.full((num_pairs,), jnp.inf, dtype) if self.self_cap is None
               else self.self_cap.astype(dtype))
        eps = jnp.maximum(jnp.minimum(clearance, cap), 1e-9).astype(dtype)
        radii = self.radii.astype(dtype)
        if self.self_blocks:
            blocks = self.self_blocks

            def one(x):
                return block_pair_cost(x, radii, eps, blocks, potential)
            entries = num_pairs
        else:
            s = self.num_spheres
            i, j = self.self_pairs[:, 0], self.self_pairs[:, 1]
            sym = jnp.zeros((s, s), dtype).at[i, j].set(1.0).at[j, i].set(1.0)
            eps_m = jnp.ones((s, s), dtype).at[i, j].set(eps).at[j, i].set(eps)

            def one(x):
                return dense_pair_cost(x, radii, eps_m, sym, potential)
            entries = s * s
        return _mapped(one, centers, entries)


SELF_MAP_ENTRIES = 4096
"""Pair entries per configuration (per layout: P pairs, or S × S) above which
``Robot.self_cost`` runs one configuration per step on the CPU (``lax.map``, times whatever
an outer ``jax.vmap`` adds): the arrays of a step stay in a core's cache instead of
streaming (configurations × S × S)-sized intermediates through memory. Smaller layouts
vectorise over the whole batch, where the map would cost compile time for no gain
(``benchmarks/README.md`` has the figures). A robot-independent choice: 16 KiB of float32
per array and configuration."""


def _mapped(fn: Callable[[jax.Array], jax.Array], centers: jax.Array,
            entries: int) -> jax.Array:
    """``fn`` (one configuration (S, 3) -> ()) over the leading axes of ``centers`` (..., S, 3).

    On the CPU, with more than ``SELF_MAP_ENTRIES`` entries per configuration, one
    configuration per ``lax.map`` step; otherwise (or on an accelerator, whose many cores
    want one wide batch) a plain ``jax.vmap``.
    """
    if centers.ndim == 2:
        return fn(centers)
    lead = centers.shape[:-2]
    flat = centers.reshape((-1,) + centers.shape[-2:])
    if jax.default_backend() != "cpu" or entries <= SELF_MAP_ENTRIES:
        return jax.vmap(fn)(flat).reshape(lead)
    return jax.lax.map(fn, flat).reshape(lead)


MAX_SELF_BLOCKS = 32
"""Most link-pair blocks ``pair_blocks`` returns; more small blocks compile and run slower
than the gather (checks) and the dense Gram-matrix cost."""


def _too_scattered(num_blocks: int, num_pairs: int) -> bool:
    """Whether ``num_blocks`` rectangles are too many for ``num_pairs`` pairs.

    More than ``MAX_SELF_BLOCKS`` or than a quarter of the pairs: many tiny blocks would
    compile and run slower than the dense layout (``pair_blocks``, ``block_order``).
    """
    return num_blocks > min(MAX_SELF_BLOCKS, max(1, num_pairs // 4))


def pair_blocks(pairs: Any) -> tuple[tuple[int, int, int, int], ...]:
    """Split sphere pairs into row-major rectangles of contiguous indices, if they are.

    Args:
      pairs: (P, 2) integer sphere-index pairs (host array).

    Returns:
      ``((a0, a1, b0, b1), ...)`` such that enumerating ``i in range(a0, a1)``,
      ``j in range(b0, b1)`` block after block reproduces ``pairs`` in order; ``()`` if the
      pairs are not of that form or there are none (then the gather path is used).
    """
    p = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    blocks, s = [], 0
    while s < len(p):
        i0, j0 = int(p[s, 0]), int(p[s, 1])
        nb = 1
        while s + nb < len(p) and p[s + nb, 0] == i0 and p[s + nb, 1] == j0 + nb:
            nb += 1
        na = 1
        while s + (na + 1) * nb <= len(p):
            row = p[s + na * nb: s + (na + 1) * nb]
            if not (np.all(row[:, 0] == i0 + na) and np.array_equal(row[:, 1],
                                                                    np.arange(j0, j0 + nb))):
                break
            if s + (na + 1) * nb < len(p) and p[s + (na + 1) * nb, 0] == i0 + na:
                break  # that row continues past j0 + nb: not part of this rectangle
            na += 1
        blocks.append((i0, i0 + na, j0, j0 + nb))
        s += na * nb
    if _too_scattered(len(blocks), len(p)):
        return ()
    return tuple(blocks)


def block_order(pairs: Any, num_spheres: int) -> tuple[np.ndarray, tuple]:
    """Reorder sphere pairs so that they enumerate few index rectangles (``self_blocks``).

    A loaded robot checks all sphere pairs of each checked link pair, and a link's spheres
    are contiguous, so its pair set is a union of rectangles; only the order of the list
    hides them. Each pair is put as (i, j) with i < j (a distance is symmetric); rows with
    the same set of partners form a group, each group's partners split into runs of
    consecutive indices, and groups of consecutive rows with the same run are merged into
    one rectangle. The rectangles tile the pairs exactly (no masked entries).

    Args:
      pairs: (P, 2) integer sphere-index pairs (host array; no pair twice, no i = j).
      num_spheres: S.

    Returns:
      (ordered (P, 2) int32 pairs, blocks): the pairs enumerated block after block as
      ``pair_blocks`` describes; blocks ``()`` and the pairs unchanged when there are none,
      too many rectangles (as in ``pair_blocks``), a repeated pair or a pair of one sphere.
    """
    p = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    same = (p.astype(np.int32).reshape(-1, 2), ())
    if len(p) == 0 or np.any(p[:, 0] == p[:, 1]):
        return same
    lo, hi = np.minimum(p[:, 0], p[:, 1]), np.maximum(p[:, 0], p[:, 1])
    upper = np.zeros((num_spheres, num_spheres), bool)
    upper[lo, hi] = True
    if upper.sum() != len(p):
        return same  # a pair given twice
    blocks: list[list[int]] = []
    open_blocks: dict[tuple[int, int], list[int]] = {}  # run -> block ending at this row
    for row in range(num_spheres):
        cols = np.flatnonzero(upper[row])
        runs = np.split(cols, np.flatnonzero(np.diff(cols) != 1) + 1) if len(cols) else []
        nxt = {}
        for run in runs:
            key = (int(run[0]), int(run[-1]) + 1)
            block = open_blocks.get(key)
            if block is None:
                block = [row, row + 1, *key]
                blocks.append(block)
            else:
                block[1] = row + 1
            nxt[key] = block
        open_blocks = nxt
    if _too_scattered(len(blocks), len(p)):
        return same
    ordered = np.array([(i, j) for a0, a1, b0, b1 in blocks
                        for i in range(a0, a1) for j in range(b0, b1)], np.int32)
    return ordered, tuple(tuple(b) for b in blocks)


def limits_with_endpoints(lower: Any, upper: Any, start: Any, goal: Any,
                          tol: float = ENDPOINT_LIMIT_TOLERANCE) -> tuple[Any, Any]:
    """Joint limits widened to contain start and goal where they lie within ``tol`` outside.

    Every configuration on a straight segment between in-limit waypoints and an endpoint
    lies in this box. Works on NumPy and JAX arrays alike.

    Args:
      lower: (dof,) lower joint limits.
      upper: (dof,) upper joint limits.
      start: (..., dof) first configuration.
      goal: (..., dof) last configuration.
      tol: largest accepted excess.

    Returns:
      (lower, upper) widened by at most ``tol``.
    """
    xp = jnp if isinstance(lower, jax.Array) else np
    lo = xp.minimum(lower, xp.maximum(xp.minimum(start, goal), lower - tol))
    hi = xp.maximum(upper, xp.minimum(xp.maximum(start, goal), upper + tol))
    return lo, hi
