"""The global stage's search started from a guide path (``rrt_connect(guide=...)``).

References: exact segment-to-disc distances in NumPy (independent of the library's sampled
check) and a Python loop over the guide's segments for the trees it seeds.
"""

import jax
import jax.numpy as jnp
import numpy as np

import chomp_jax as cj
from chomp_jax.problems.builtin import spheres_world
from chomp_jax.robots.point import point_robot
from chomp_jax.solver.rrt import _guided_trees, _points, rrt_connect

RES = 0.005
SPAN = 1.5  # rrt_connect's default connect_span


def disc_problem(centers, radii, start, goal):
    c = np.asarray(centers, float)
    c = np.concatenate([c, np.zeros((len(c), 1))], axis=1)
    return cj.Problem(point_robot(2, lower=-3.0, upper=3.0, dtype=jnp.float64),
                      spheres_world(c, np.asarray(radii, float), jnp.float64),
                      jnp.asarray(start, jnp.float64), jnp.asarray(goal, jnp.float64), "discs")


def np_segment_clearance(a, b, problem):
    """Exact smallest distance from the segment a-b to the discs (NumPy)."""
    c = np.asarray(problem.world.spheres.center, float)[:, :2]
    r = np.asarray(problem.world.spheres.radius, float)
    ab = b - a
    t = np.clip(np.sum((c - a) * ab, axis=-1) / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    return float((np.linalg.norm(a + t[:, None] * ab - c, axis=-1) - r).min())


def np_path_clearance(path, problem):
    path = np.asarray(path, float)
    return min(np_segment_clearance(path[i], path[i + 1], problem)
               for i in range(len(path) - 1))


def polyline(points, n):
    """n points along a polyline, evenly by arclength (corners cut only by short chords)."""
    p = np.asarray(points, float)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    s = np.linspace(0.0, cum[-1], n)
    return np.stack([np.interp(s, cum, p[:, k]) for k in range(2)], axis=1)


def test_guided_trees_hold_the_free_ends_of_the_guide():
    # The straight line from start to goal crosses a disc in its middle.
    problem = disc_problem([[0.0, 0.05]], [0.3], [-1.0, 0.0], [1.0, 0.0])
    guide = polyline([[-1.0, 0.0], [1.0, 0.0]], 32)
    free = [np_segment_clearance(guide[i], guide[i + 1], problem) > 1e-3
            for i in range(31)]
    k0 = next(i for i, f in enumerate(free) if not f)  # leading free segments
    k1 = next(i for i, f in enumerate(free[::-1]) if not f)
    assert 5 < k0 < 26 and 5 < k1 < 26
    cap = 64
    nodes = jnp.broadcast_to(jnp.stack([problem.start, problem.goal])[:, None, :], (2, cap, 2))
    seeded = jax.jit(lambda p, g, n, par: _guided_trees(p, g, n, par, _points(SPAN, 8 * RES),
                                                         SPAN, 0.0))
    nodes, parent, count = seeded(problem, jnp.asarray(guide), nodes,
                                  jnp.zeros((2, cap), jnp.int32))
    np.testing.assert_array_equal(np.asarray(count), [1 + k0, 1 + k1])
    np.testing.assert_array_equal(np.asarray(nodes[0, 1:1 + k0]), guide[1:1 + k0])
    np.testing.assert_array_equal(np.asarray(nodes[1, 1:1 + k1]), guide[::-1][1:1 + k1])
    # Each kept point's parent is its predecessor toward the tree's root.
    np.testing.assert_array_equal(np.asarray(parent[:, 1:1 + min(k0, k1)]),
                                  np.tile(np.arange(min(k0, k1)), (2, 1)))


rrt = jax.jit(lambda problem, key, budget, guide: rrt_connect(
    problem, key, 8 * RES, max_iterations=budget, guide=guide))


def ring_problem():
    """A ring of discs open toward +x around the goal (as tests/test_global_seeding.py)."""
    angles = np.deg2rad(np.arange(-180.0, 180.0, 7.5))
    angles = angles[np.abs(angles) > np.deg2rad(30.0)]
    ring = np.stack([0.6 * np.cos(angles), 0.6 * np.sin(angles)], axis=1)
    return disc_problem(ring, np.full(len(ring), 0.06), [-2.0, 0.0], [0.0, 0.0])


def test_a_free_guide_joins_the_trees_in_one_iteration():
    # The guide goes round the ring and in through the opening.
    problem = ring_problem()
    guide = polyline([[-2.0, 0.0], [-0.9, -0.9], [0.9, -0.9], [1.0, 0.0], [0.0, 0.0]], 32)
    assert np_path_clearance(guide, problem) > 0.05
    key = jax.random.key(0)
    out = rrt(problem, key, 1, jnp.asarray(guide))
    assert bool(out.found)
    path = np.asarray(out.path)
    np.testing.assert_array_equal(path[0], np.asarray(problem.start))
    np.testing.assert_array_equal(path[-1], np.asarray(problem.goal))
    assert np_path_clearance(path, problem) >= 0.0
    # A guide through the ring (the straight line) leaves one iteration no way in.
    line = jnp.asarray(polyline([[-2.0, 0.0], [0.0, 0.0]], 32))
    assert np_path_clearance(line, problem) < 0.0
    assert not bool(rrt(problem, key, 1, line).found)


def test_a_blocked_guide_is_bridged_by_a_free_path():
    # The straight line into the ring is blocked; the search from its free ends goes round.
    problem = ring_problem()
    line = jnp.asarray(polyline([[-2.0, 0.0], [0.0, 0.0]], 32))
    for seed in range(2):
        out = rrt(problem, jax.random.key(seed), 128, line)
        assert bool(out.found)
        assert np_path_clearance(np.asarray(out.path), problem) >= 0.0
        assert np.asarray(out.path)[:, 0].max() > 0.5  # through the opening
