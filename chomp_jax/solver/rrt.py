"""Global seeding: a batched bidirectional RRT (RRT-Connect style), shortcut, in JAX.

Local optimizers started near the straight line rarely find the one corridor that leads
into a cage. This stage finds a collision-free path, which CHOMP or STOMP then smooth and
push away from obstacles. It follows RRT-Connect (Kuffner and LaValle, ICRA 2000): two trees
grow from start and goal toward random samples and toward each other; a path is found when a
straight segment joins them. Every shape is fixed, so it is one jitted, vmappable function:

* each iteration extends the smaller tree (as RRT-Connect swaps its trees) twice toward
  ``batch`` targets at once (uniform samples within
  the joint limits; with probability ``bias`` a node of the other tree; with probability
  ``local_fraction`` a perturbed node of the tree itself): every target
  pulls its nearest tree node by at most ``step`` (largest joint move); the new node is
  kept as far as the segment is free at the check resolution (``extend_prefix``);
* then, for the ``num_connect`` closest pairs of (new node, other tree's node), the other
  tree's node steps toward the new one by at most ``connect_span``, as far as the segment
  is free (RRT-Connect's CONNECT, ``connect_grow``); a step that reaches it joins the trees.
  These connections are checked in the next iteration, in the same collision call as its
  extensions: one call per iteration (each call site of the distances is its own code in
  the compiled program), the connections one iteration late;
* optionally both trees start from the free ends of a guide path (``guide``: a trajectory
  the optimizer could not clear), so the search only bridges its blocked stretch;
* the loop stops at the first free connection or after ``max_iterations``;
* the path (start … joint … goal) is shortcut (``num_shortcuts`` random pairs of its
  points whose segment is free replace the points between them) and resampled by arclength
  into the solve's waypoints.

Collisions use the fine check's model (``costs.trajectory_clearance``: world and self, the
exact sphere distances), so a found path is valid at ``resolution`` on its own.

Each MotionBenchMaker problem has its own world, so trees are grown per problem and nothing
is reused across problems.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from chomp_jax.costs import trajectory_clearance


class GlobalPath(NamedTuple):
    """Outcome of ``rrt_connect``.

    Attributes:
      found: () bool, a path whose every segment passed the check at the resolution.
      path: (P, dof) path points from start to goal (repeated points are zero-length
        segments); shortcut when ``found``.
      iterations: () int32 iterations run.
      nodes: (2,) int32 nodes of the start and goal trees.
    """

    found: jax.Array
    path: jax.Array
    iterations: jax.Array
    nodes: jax.Array


class _Connect(NamedTuple):
    """The connections of one iteration's new nodes, checked in the next iteration."""

    tree: jax.Array  # () int32: the tree of the new nodes
    pos: jax.Array  # (K,) int32: their slots in it (capacity: unusable)
    x: jax.Array  # (K, dof) the new nodes
    near: jax.Array  # (K,) int32: the other tree's nearest node to each
    a: jax.Array  # (K, dof) that node
    gap: jax.Array  # (K,) largest joint distance between the two
    usable: jax.Array  # (K,) bool


class _Trees(NamedTuple):
    nodes: jax.Array  # (2, C, dof)
    parent: jax.Array  # (2, C) int32
    count: jax.Array  # (2,) int32
    found: jax.Array  # () bool
    link: jax.Array  # (2,) int32: joined nodes of tree 0 and tree 1
    it: jax.Array  # () int32
    key: jax.Array
    connect: _Connect  # the previous iteration's connections


MARGIN_RAMP = 0.5
"""Max-joint distance (rad or m) from an endpoint over which ``_free``'s margin ramps up."""


def _free(problem: Any, q: jax.Array, margin: Any = 0.0, ramp: float = MARGIN_RAMP
          ) -> jax.Array:
    """(M,) configurations whose self distances are >= 0 and world distances >= a margin.

    The world margin required at q is ``margin`` · clip(d / ramp, 0, 1), d the max-joint
    distance from q to the nearer endpoint: full away from the endpoints, none at them (a
    start or goal may lie closer than ``margin`` to an obstacle).
    """
    world_min, self_min = trajectory_clearance(problem, q)
    d = jnp.minimum(jnp.max(jnp.abs(q - problem.start), axis=-1),
                    jnp.max(jnp.abs(q - problem.goal), axis=-1))
    need = margin * jnp.clip(d / ramp, 0.0, 1.0)
    return (world_min >= need) & (self_min >= 0.0)


def free_prefix(problem: Any, a: jax.Array, b: jax.Array, num_points: int,
                margin: Any = 0.0) -> jax.Array:
    """(B,) int32 leading free points of the straight segments a → b (B, dof).

    The segments are checked at t = 1/num_points … 1 (``segments_free``); the count k says
    that the part a → a + (k / num_points)(b − a) is free (``num_points``: all of it).
    """
    return free_prefixes(problem, [(a, b, num_points)], margin)[0]


def free_prefixes(problem: Any, segments: Sequence[tuple[jax.Array, jax.Array, int]],
                  margin: Any = 0.0) -> list[jax.Array]:
    """``free_prefix`` of several batches of segments (a, b, num_points) in one collision call.

    Returns:
      One (B,) int32 array of leading free points per batch.
    """
    pts = [_segment_points(a, b, n) for a, b, n in segments]
    dof = pts[0].shape[-1]
    free = _free(problem, jnp.concatenate([p.reshape(-1, dof) for p in pts]), margin)
    out, start = [], 0
    for p in pts:
        size = p.shape[0] * p.shape[1]
        f = free[start:start + size].reshape(p.shape[:2]).astype(jnp.int32)
        out.append(jnp.sum(jnp.cumprod(f, axis=1), axis=1).astype(jnp.int32))
        start += size
    return out


def _segment_points(a: jax.Array, b: jax.Array, num_points: int) -> jax.Array:
    """(B, num_points, dof) points of the segments a → b (B, dof) at t = 1/num_points … 1."""
    t = (jnp.arange(num_points, dtype=a.dtype) + 1.0) / num_points
    return a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]


def segments_free(problem: Any, a: jax.Array, b: jax.Array, num_points: int,
                  margin: Any = 0.0) -> jax.Array:
    """(B,) straight segments a → b (B, dof) free at ``num_points`` points each (end included).

    The points are at t = 1/num_points … 1, so with the start known free no joint moves
    more than ``max|b − a| / num_points`` between checked configurations. ``margin``: the
    world clearance ``_free`` asks for.
    """
    return free_prefix(problem, a, b, num_points, margin) == num_points


def _limits(problem: Any) -> tuple[jax.Array, jax.Array]:
    """Sampling box: the joint limits, ±π around the endpoints' midpoint where unlimited."""
    lo, hi = problem.robot.lower, problem.robot.upper
    mid = 0.5 * (problem.start + problem.goal)
    finite = jnp.isfinite(lo) & jnp.isfinite(hi)
    return jnp.where(finite, lo, mid - jnp.pi), jnp.where(finite, hi, mid + jnp.pi)


def _trace(parent: jax.Array, node: jax.Array, length: int) -> jax.Array:
    """(length,) node, its parent, …, the root, the root, … (the root is its own parent)."""

    def up(n, _):
        return parent[n], n

    return jax.lax.scan(up, node, None, length=length)[1]


MAX_ITERATIONS = 128
"""Default iteration budget of ``rrt_connect``."""


def rrt_connect(problem: Any, key: jax.Array, resolution: Any, *, capacity: int = 1024,
                batch: int = 16, step: float = 0.5, bias: float = 0.2,
                local_fraction: float = 0.3,
                connect_span: float = 1.5, num_connect: int = 4,
                max_iterations: int | jax.Array = MAX_ITERATIONS,
                max_depth: int = 48, num_shortcuts: int = 32,
                margin: Any = 0.0, extend_prefix: bool = True,
                connect_grow: bool = True, min_points: int = 1,
                guide: jax.Array | None = None, use_guide: Any = True) -> GlobalPath:
    """A collision-free path from start to goal by a batched bidirectional RRT.

    Args:
      problem: ``Problem`` (unbatched; ``jax.vmap`` over problems).
      key: PRNG key.
      resolution: static largest per-joint step between checked configurations.
      capacity: static nodes per tree.
      batch: static half the targets of one iteration (the smaller tree extends toward
        ``2 * batch`` targets).
      step: static largest joint move of one extension (rad or world units).
      bias: static probability that a target is a node of the other tree.
      local_fraction: static probability that a target is a random node of the tree itself,
        perturbed by N(0, (2 step)²) per joint.
      connect_span: static largest joint move of a connecting segment.
      num_connect: static connecting segments checked per iteration.
      max_iterations: iteration budget (a Python int or a traced () integer).
      max_depth: static longest branch (nodes) traced from a tree's root.
      num_shortcuts: static shortcut attempts on the found path.
      margin: world clearance (m) every node, edge and shortcut keeps, tapered to none at
        the endpoints over 0.5 rad (or m) of joint motion (``_free``); 0: collision-free
        only. A margin leaves room for the spline through the path's waypoints, which
        rounds its corners.
      extend_prefix: static; an extension whose segment is blocked keeps its free part
        (at least ``min_points`` of its checked points) instead of being dropped, so a
        tree rooted close to an obstacle grows by short steps.
      connect_grow: static; the connecting segments (from the other tree's nearest nodes
        toward the ``num_connect`` new nodes closest to it, at most ``connect_span`` long)
        add their free parts to the other tree (RRT-Connect's CONNECT) instead of only
        testing whether the trees can be joined.
      min_points: static fewest free check points a kept partial extension spans.
      guide: optional (T, dof) path from start to goal (a trajectory the optimizer could
        not clear): the start tree begins with its points up to its first blocked segment
        and the goal tree with its points back to its last one (``_guided_trees``), so the
        search only has to bridge the blocked part. The longest traced branch grows by T.
      use_guide: () bool, may be traced: False searches from the endpoints alone, as
        without ``guide`` (one compiled search serves both).

    Returns:
      ``GlobalPath`` with ``2 * max_depth`` path points.
    """
    dof = problem.start.shape[0]
    dtype = problem.start.dtype
    lo, hi = _limits(problem)
    # Static point counts: no joint moves more than ``resolution`` between checks.
    n_ext = _points(step, resolution)
    n_con = _points(connect_span, resolution)
    roots = jnp.stack([problem.start, problem.goal])
    nodes0 = jnp.broadcast_to(roots[:, None, :], (2, capacity, dof)).astype(dtype)
    parent0 = jnp.zeros((2, capacity), jnp.int32)
    count0 = jnp.ones((2,), jnp.int32)
    if guide is not None:
        nodes0, parent0, guided = _guided_trees(problem, guide, nodes0, parent0, n_con,
                                                connect_span, margin)
        count0 = jnp.where(use_guide, guided, count0).astype(jnp.int32)
        max_depth = max_depth + guide.shape[0]
    slot = jnp.arange(capacity)

    def nearest(tree_nodes, count, x):
        d = jnp.sum((x[:, None, :] - tree_nodes[None]) ** 2, axis=-1)  # (B, C)
        return jnp.argmin(jnp.where(slot[None] < count, d, jnp.inf), axis=1)

    # The first iteration's connection: the start tree's last node (the start, or the end of
    # a guide's free stretch) toward the goal tree's nearest node; the other slots unused.
    tip = count0[0] - 1
    first = jnp.arange(num_connect) == 0
    x0 = jnp.broadcast_to(nodes0[0, tip], (num_connect, dof))
    near0 = nearest(nodes0[1], count0[1], x0).astype(jnp.int32)
    a0 = nodes0[1][near0]
    connect0 = _Connect(jnp.zeros((), jnp.int32),
                        jnp.where(first, tip, capacity).astype(jnp.int32), x0, near0, a0,
                        jnp.max(jnp.abs(a0 - x0), axis=-1), first)
    state0 = _Trees(nodes0, parent0, count0, jnp.asarray(False), jnp.zeros((2,), jnp.int32),
                    jnp.asarray(0), key, connect0)

    num_targets = 2 * batch

    def propose(tree_nodes, count, other_nodes, other_count, k):
        # The tree's extensions: each of the targets pulls its nearest node by ``step``.
        k_u, k_b, k_o, k_s, k_n = jax.random.split(k, 5)
        uniform = lo + jax.random.uniform(k_u, (num_targets, dof), dtype) * (hi - lo)
        other = other_nodes[jax.random.randint(k_o, (num_targets,), 0, other_count)]
        # Local exploration: a random node of this tree moved by up to ~2 steps per joint;
        # it grows a tree along a narrow passage, where far uniform targets are blocked.
        own = tree_nodes[jax.random.randint(k_s, (num_targets,), 0, count)]
        local = jnp.clip(own + 2.0 * step * jax.random.normal(k_n, (num_targets, dof), dtype),
                         lo, hi)
        u = jax.random.uniform(k_b, (num_targets, 1))
        target = jnp.where(u < bias, other, jnp.where(u < bias + local_fraction, local,
                                                       uniform))
        near = nearest(tree_nodes, count, target)
        base = tree_nodes[near]
        delta = target - base
        span = jnp.max(jnp.abs(delta), axis=-1)
        new = base + delta * jnp.minimum(1.0, step / jnp.maximum(span, 1e-12))[:, None]
        return near, base, new, span

    def append(tree_nodes, parent, count, ok, x, par):
        # Nodes x (N, dof) where ok, with parents par, after the tree's ``count`` nodes.
        rank = jnp.cumsum(ok) - 1
        pos = jnp.where(ok & (count + rank < capacity), count + rank, capacity)
        tree_nodes = tree_nodes.at[pos].set(x, mode="drop")
        parent = parent.at[pos].set(par.astype(jnp.int32), mode="drop")
        added = jnp.minimum(count + jnp.sum(ok), capacity).astype(jnp.int32)
        return tree_nodes, parent, added, pos

    def one_iteration(s: _Trees) -> _Trees:
        # The smaller tree grows (as RRT-Connect swaps its trees), by two batches at once: a
        # tree rooted in a narrow passage (a goal inside a cage) gets the samples it needs.
        t = jnp.argmin(s.count)
        key, k_ext = jax.random.split(s.key, 3)[:2]
        near, base, new, span = propose(s.nodes[t], s.count[t], s.nodes[1 - t],
                                        s.count[1 - t], k_ext)
        # RRT-Connect's CONNECT for the previous iteration's new nodes: the other tree's
        # nearest nodes step toward them, by at most connect_span, as far as the segment is
        # free; a step that reaches its new node joins the trees, the others (with
        # ``connect_grow``) become nodes of the other tree. One collision call checks these
        # and this iteration's extensions.
        c = s.connect
        end = c.a + (c.x - c.a) * jnp.minimum(
            1.0, connect_span / jnp.maximum(c.gap, 1e-12))[:, None]
        k_new, k_con = free_prefixes(problem, [(base, new, n_ext), (c.a, end, n_con)], margin)
        free = (k_con == n_con) & (c.gap <= connect_span) & c.usable
        o = 1 - c.tree
        nodes, parent, count = s.nodes, s.parent, s.count
        if connect_grow:
            grow = ~free & c.usable & (k_con >= min_points) & (c.gap > 1e-9)
            grown = c.a + (k_con.astype(dtype) / n_con)[:, None] * (end - c.a)
            o_nodes, o_parent, o_count, _ = append(nodes[o], parent[o], count[o], grow,
                                                   grown, c.near)
            nodes, parent, count = (nodes.at[o].set(o_nodes), parent.at[o].set(o_parent),
                                    count.at[o].set(o_count))
        hit = jnp.any(free)
        best = jnp.argmax(free)
        own, oth = c.pos[best], c.near[best]
        link = jnp.where(c.tree == 0, jnp.stack([own, oth]), jnp.stack([oth, own]))
        # This iteration's extensions, as far as each segment is free (``extend_prefix``:
        # RRT-Connect's "extend until blocked", so that a tree rooted close to an obstacle,
        # a goal inside a shelf, still grows by short steps where every full step
        # collides), after the connections' nodes when both grow the same tree.
        if extend_prefix:
            new = base + (k_new.astype(dtype) / n_ext)[:, None] * (new - base)
            ok = (k_new >= min_points) & (span > 1e-9)
        else:
            ok = (k_new == n_ext) & (span > 1e-9)
        t_nodes, t_parent, t_count, pos = append(nodes[t], parent[t], count[t], ok, new, near)
        nodes, parent, count = (nodes.at[t].set(t_nodes), parent.at[t].set(t_parent),
                                count.at[t].set(t_count))
        # The connections of the new nodes, checked next iteration: the ``num_connect``
        # closest to the other tree.
        other_nodes, other_count = nodes[1 - t], count[1 - t]
        other_near = nearest(other_nodes, other_count, new)
        other_x = other_nodes[other_near]
        gap = jnp.max(jnp.abs(other_x - new), axis=-1)
        usable = pos < capacity
        if not connect_grow:
            usable = usable & (gap <= connect_span)
        _, pick = jax.lax.top_k(jnp.where(usable, -gap, -jnp.inf), num_connect)
        connect = _Connect(t.astype(jnp.int32), pos[pick].astype(jnp.int32), new[pick],
                           other_near[pick].astype(jnp.int32), other_x[pick], gap[pick],
                           usable[pick])
        return _Trees(nodes, parent, count, hit, jnp.where(hit, link, s.link).astype(jnp.int32),
                      s.it + 1, key, connect)

    s = jax.lax.while_loop(lambda s: ~s.found & (s.it < max_iterations), one_iteration,
                           state0)
    branch0 = _trace(s.parent[0], s.link[0], max_depth)  # a, …, start, start, …
    branch1 = _trace(s.parent[1], s.link[1], max_depth)  # b, …, goal, goal, …
    reaches = (branch0[-1] == 0) & (branch1[-1] == 0)
    path = jnp.concatenate([s.nodes[0][branch0[::-1]], s.nodes[1][branch1]], axis=0)
    found = s.found & reaches
    path = jnp.where(found, shortcut(problem, path, jax.random.fold_in(key, 1), resolution,
                                     num_shortcuts, n_con, margin), path)
    return GlobalPath(found, path, s.it, s.count)


def _guided_trees(problem: Any, guide: jax.Array, nodes: jax.Array, parent: jax.Array,
                  num_points: int, connect_span: float, margin: Any
                  ) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Both trees started with the free ends of a guide path (T, dof) from start to goal.

    The start tree holds the guide's points up to its first blocked segment, the goal tree
    its points back from the goal to its last blocked one, each a chain (a point's parent
    is its predecessor toward the root); segments longer than ``connect_span`` (max joint)
    count as blocked, so every kept segment was checked at ``connect_span / num_points``.
    Slots past a tree's count hold guide points that the search overwrites.
    """
    inner = guide[1:-1].astype(nodes.dtype)
    n_in = inner.shape[0]
    if n_in + 1 > nodes.shape[1]:
        raise ValueError(f"guide of {guide.shape[0]} points does not fit a tree of "
                         f"{nodes.shape[1]} nodes")
    a, b = guide[:-1], guide[1:]
    span = jnp.max(jnp.abs(b - a), axis=-1)
    # Each segment at t = 1/num_points, …, 1, and the guide's first point: every point of
    # every segment, both ends included, is checked once, in one collision call (each call
    # site of the distances is its own code in the compiled program).
    pts = _segment_points(a, b, num_points)
    free = _free(problem, jnp.concatenate([guide[:1], pts.reshape(-1, pts.shape[-1])]),
                 margin)
    ok = jnp.all(free[1:].reshape(pts.shape[:2]), axis=1) & (span <= connect_span)
    ok = ok.at[0].set(ok[0] & free[0])
    # Leading free segments from the start, trailing ones from the goal (interior points
    # only: the far root belongs to the other tree).
    k0 = jnp.sum(jnp.cumprod(ok[:-1].astype(jnp.int32)))
    k1 = jnp.sum(jnp.cumprod(ok[::-1][:-1].astype(jnp.int32)))
    chain = jnp.arange(n_in, dtype=jnp.int32)  # slot i + 1's parent is slot i
    nodes = nodes.at[0, 1:1 + n_in].set(inner).at[1, 1:1 + n_in].set(inner[::-1])
    parent = parent.at[:, 1:1 + n_in].set(jnp.stack([chain, chain]))
    count = (1 + jnp.stack([k0, k1])).astype(jnp.int32)
    return nodes, parent, count


def _points(span: float, resolution: Any) -> int:
    """Static check points for a segment of largest joint move ``span`` at ``resolution``."""
    return max(1, math.ceil(float(span) / float(resolution) - 1e-9))


def shortcut(problem: Any, path: jax.Array, key: jax.Array, resolution: Any,
             num_shortcuts: int, num_points: int, margin: Any = 0.0) -> jax.Array:
    """Random shortcuts of a free path (P, dof); the shape stays fixed.

    Each attempt picks two points i < j; when their straight segment is free (checked at
    ``num_points`` points, so only segments of largest joint move at most
    ``num_points * resolution`` are tried) the points between them move onto it.
    """
    p = path.shape[0]
    idx = jnp.arange(p)

    def attempt(pts, k):
        ka, kb = jax.random.split(k)
        i = jax.random.randint(ka, (), 0, p - 2)
        j = jax.random.randint(kb, (), i + 2, p)
        span = jnp.max(jnp.abs(pts[j] - pts[i]))
        ok = (span <= num_points * resolution) & segments_free(
            problem, pts[i][None], pts[j][None], num_points, margin)[0]
        t = ((idx - i) / (j - i)).astype(pts.dtype)[:, None]
        inside = ok & (idx > i) & (idx < j)
        return jnp.where(inside[:, None], pts[i] + t * (pts[j] - pts[i]), pts), None

    return jax.lax.scan(attempt, path, jax.random.split(key, num_shortcuts))[0]


def _corners(path: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """L2 segment lengths (P-1,), cumulative arclength (P,) and corner mask (P,) of a path.

    A corner is an interior point whose incoming and outgoing directions differ
    (zero-length segments skipped: the direction before a point is that of the last real
    segment); of repeated points only the last copy counts.
    """
    d = jnp.diff(path, axis=0)
    seg = jnp.sqrt(jnp.sum(d * d, axis=-1))
    cum = jnp.concatenate([jnp.zeros((1,), seg.dtype), jnp.cumsum(seg)])
    unit = d / jnp.maximum(seg, 1e-12)[:, None]
    real = seg > 1e-9

    def last_dir(prev, x):
        u_, r = x
        cur = jnp.where(r, u_, prev)
        return cur, cur

    _, before = jax.lax.scan(last_dir, unit[0], (unit, real))  # direction into point j + 1
    _, after = jax.lax.scan(last_dir, unit[-1], (unit[::-1], real[::-1]))
    after = after[::-1]  # direction out of point j
    cos = jnp.sum(before[:-1] * after[1:], axis=-1)  # at interior points 1 … P − 2
    corner = jnp.concatenate([jnp.zeros(1, bool), cos < 1.0 - 1e-6, jnp.zeros(1, bool)])
    corner = corner & jnp.concatenate([real, jnp.zeros(1, bool)])  # last copy of a point
    return seg, cum, corner


def resample_path(path: jax.Array, num_waypoints: int) -> jax.Array:
    """(T, dof) waypoints along a piecewise-linear path, its corners kept.

    Waypoints are evenly spaced by L2 arclength, except that the waypoint nearest to each
    corner of the path (a point where its direction changes) moves onto that corner, when
    the corner lies within half a spacing. With at most one corner per spacing the
    waypoints' polyline is the path itself, so a path that is free at the check resolution
    gives waypoints that are too (the spline through them rounds the corners: a margin in
    ``rrt_connect`` leaves it room).

    Args:
      path: (P, dof) path points (repeated points are zero-length segments).
      num_waypoints: static T; the first and last waypoints are ``path[0]`` and ``path[-1]``.
    """
    seg, cum, corner = _corners(path)
    total = cum[-1]
    u = jnp.linspace(0.0, 1.0, num_waypoints, dtype=path.dtype) * total
    idx = jnp.clip(jnp.searchsorted(cum, u, side="right") - 1, 0, path.shape[0] - 2)
    seg_len = seg[idx]
    frac = jnp.where(seg_len > 0, (u - cum[idx]) / jnp.where(seg_len > 0, seg_len, 1.0), 0.0)
    out = path[idx] + frac[:, None] * (path[idx + 1] - path[idx])
    gap = jnp.abs(u[:, None] - cum[None, :])  # (T, P)
    gap = jnp.where(corner[None, :], gap, jnp.inf)
    near = jnp.argmin(gap, axis=1)
    snap = jnp.min(gap, axis=1) <= 0.5 * total / (num_waypoints - 1)
    out = jnp.where(snap[:, None], path[near], out)
    return out.at[0].set(path[0]).at[-1].set(path[-1])
