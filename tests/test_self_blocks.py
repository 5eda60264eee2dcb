"""Self-collision by link-pair blocks equals the gather over ``self_pairs``."""

import dataclasses
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import SHARED_MBM

from chomp_jax.robots.base import pair_blocks

PANDA = os.path.join(SHARED_MBM, "panda")


def _enumerate(blocks):
    return [(i, j) for a0, a1, b0, b1 in blocks for i in range(a0, a1) for j in range(b0, b1)]


def test_pair_blocks_reproduce_pairs_in_order():
    pairs = _enumerate([(0, 3, 5, 9), (0, 3, 12, 13), (3, 5, 9, 12), (7, 8, 0, 2)])
    blocks = pair_blocks(np.array(pairs))
    assert _enumerate(blocks) == pairs
    assert len(blocks) == 4
    assert pair_blocks(np.zeros((0, 2), int)) == ()


def test_pair_blocks_rejects_or_reproduces_scattered_pairs():
    rng = np.random.default_rng(0)
    for _ in range(50):
        pairs = rng.integers(0, 30, size=(int(rng.integers(1, 40)), 2))
        blocks = pair_blocks(pairs)
        if blocks:
            assert _enumerate(blocks) == [tuple(p) for p in pairs.tolist()]
    # Pairs with no rectangle structure give the gather path.
    assert pair_blocks(np.array([[0, 5], [2, 9], [4, 1], [7, 3], [8, 8]])) == ()


@pytest.mark.skipif(not os.path.isdir(PANDA), reason="MotionBenchMaker data missing")
@pytest.mark.parametrize("name,link_pairs", [("panda", 21), ("baxter", 344)])
def test_robot_blocks_equal_gather_values_and_gradients(name, link_pairs):
    from chomp_jax.robots.mujoco_robot import load_robot

    robot, _ = load_robot(os.path.join(SHARED_MBM, name))
    # Far fewer blocks than checked link pairs (block_order merges links with the same
    # partners), in the loader's pair order.
    assert 1 < len(robot.self_blocks) <= link_pairs // 4
    assert _enumerate(robot.self_blocks) == [tuple(p) for p in np.asarray(robot.self_pairs)]
    gather = dataclasses.replace(robot, self_blocks=())
    q = jax.random.uniform(jax.random.key(0), (8, robot.dof), minval=robot.lower,
                           maxval=robot.upper)

    def total(r, x):
        d = r.self_distances(r.sphere_centers(x))
        return jnp.sum(jnp.minimum(d, 0.05) ** 2), d

    # Jitted: op-by-op dispatch of the blocks' loop over link pairs costs more than a compile.
    value_and_grad = jax.jit(jax.value_and_grad(total, argnums=1, has_aux=True))
    (v1, d1), g1 = value_and_grad(robot, q)
    (v2, d2), g2 = value_and_grad(gather, q)
    np.testing.assert_allclose(d1, d2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(g1, g2, rtol=1e-10, atol=1e-12)
    assert np.any(np.asarray(d1) < 0.05)  # the comparison covers active pairs


def _np_self_cost(centers, radii, pairs, eps):
    """Σ_p c(d_p, ε_p) in NumPy (CHOMP's potential), per configuration."""
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.linalg.norm(centers[:, i] - centers[:, j], axis=-1) - radii[i] - radii[j]
    c = np.where(d < 0, -d + 0.5 * eps, np.where(d < eps, 0.5 * (d - eps) ** 2 / eps, 0.0))
    return c.sum(axis=-1)


@pytest.mark.skipif(not os.path.isdir(PANDA), reason="MotionBenchMaker data missing")
@pytest.mark.parametrize("name", ["panda", "baxter"])
def test_self_cost_blocks_and_dense_match_numpy_with_caps(name):
    from chomp_jax.costs import obstacle_potential
    from chomp_jax.robots.mujoco_robot import load_robot
    from chomp_jax.robots.robot_model import self_pair_caps, self_pair_ranges

    robot, host = load_robot(os.path.join(SHARED_MBM, name))
    # Both robots check whole link pairs: the loader orders them into a few link blocks.
    assert robot.self_blocks
    dense = dataclasses.replace(robot, self_blocks=())  # the Gram layout of scattered pairs
    caps = self_pair_caps(self_pair_ranges(host)[1])
    np.testing.assert_allclose(np.asarray(robot.self_cap), caps, rtol=1e-6)
    q = jax.random.uniform(jax.random.key(1), (6, robot.dof), minval=robot.lower,
                           maxval=robot.upper)
    centers = np.asarray(jax.jit(robot.sphere_centers)(q), np.float64)
    ref = _np_self_cost(centers, np.asarray(robot.radii, np.float64),
                        np.asarray(robot.self_pairs), np.minimum(0.1, caps))
    for layout in (robot, dense):
        got = jax.jit(lambda x, r=layout: r.self_cost(r.sphere_centers(x), 0.1,
                                                      obstacle_potential))(q)
        np.testing.assert_allclose(np.asarray(got), ref, rtol=2e-4, atol=1e-4)
    assert np.sum(ref > 0) >= 3  # random configurations bring pairs inside the clearance
    # The gradient of the dense path equals the gather path's (autodiff of NumPy's formula);
    # the blocks' gradient: test_robot_blocks_equal_gather_values_and_gradients.
    gather = dense

    def ref_cost(r, x):
        d = r.self_distances(r.sphere_centers(x))
        return jnp.sum(obstacle_potential(d, jnp.minimum(0.1, r.self_cap)))

    def path_cost(r, x):
        return jnp.sum(r.self_cost(r.sphere_centers(x), 0.1, obstacle_potential))

    g_ref = jax.jit(jax.grad(ref_cost, argnums=1))(gather, q)
    g = jax.jit(jax.grad(path_cost, argnums=1))(dense, q)
    np.testing.assert_allclose(np.asarray(g), np.asarray(g_ref), rtol=2e-3, atol=2e-3)


@pytest.mark.skipif(not os.path.isdir(PANDA), reason="MotionBenchMaker data missing")
def test_self_pair_ranges_match_the_jax_kinematics():
    from chomp_jax.robots.mujoco_robot import load_robot
    from chomp_jax.robots.robot_model import sample_configurations, self_pair_ranges

    robot, host = load_robot(PANDA)
    dmin, dmax = self_pair_ranges(host, num_samples=50, seed=3)
    q = sample_configurations(host, 50, seed=3)
    distances = jax.jit(lambda x: robot.self_distances(robot.sphere_centers(x)))
    d = np.asarray(distances(jnp.asarray(q, jnp.float32)))
    np.testing.assert_allclose(dmin, d.min(0), atol=1e-5)
    np.testing.assert_allclose(dmax, d.max(0), atol=1e-5)
    assert np.all((q >= host.lower) & (q <= host.upper))
