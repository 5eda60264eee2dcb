"""The fused sphere-pair cost kernels against plain autodiff, NumPy and finite differences.

``geometry.pair_cost`` computes Σ_p c(d_p, ε_p) and its derivatives in one pass behind a
``jax.custom_jvp``; the reference here is the gather formula over the pair list written out
in NumPy (values) and differentiated by ordinary JAX autodiff (first and second derivatives,
forward and reverse), plus central finite differences of the NumPy value.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from chomp_jax.costs import obstacle_potential
from chomp_jax.geometry.pair_cost import (
    MERGE_SLACK,
    block_layout,
    block_min_distance,
    block_pair_cost,
    dense_pair_cost,
)
from chomp_jax.numerics import safe_norm
from chomp_jax.robots.base import pair_blocks

S = 14
BLOCKS = ((0, 3, 5, 9), (0, 3, 12, 14), (3, 5, 9, 12), (7, 8, 0, 2), (9, 11, 11, 13))
MERGED = ((0, 3, 5, 14), (3, 4, 5, 13), (9, 11, 11, 13))
"""Blocks that ``block_layout`` merges: the first two into one rectangle with an entry that
is not a pair, (3, 13); the last stays alone."""


def _enumerate(blocks):
    return np.array([(i, j) for a0, a1, b0, b1 in blocks
                     for i in range(a0, a1) for j in range(b0, b1)])


def _scattered(rng):
    """Unique unordered pairs i != j in random order (no rectangle structure)."""
    iu, ju = np.triu_indices(S, 1)
    keep = rng.permutation(len(iu))[:40]
    pairs = np.stack([iu[keep], ju[keep]], 1)
    flip = rng.random(len(pairs)) < 0.5
    pairs[flip] = pairs[flip][:, ::-1]
    return pairs


def _np_cost(x, r, pairs, eps):
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.linalg.norm(x[i] - x[j], axis=-1) - r[i] - r[j]
    c = np.where(d < 0, -d + 0.5 * eps, np.where(d < eps, 0.5 * (d - eps) ** 2 / eps, 0.0))
    return float(np.sum(c))


def _ref_cost(x, r, eps, pairs):
    """The gather formula, differentiated by plain autodiff (an independent layout)."""
    i, j = pairs[:, 0], pairs[:, 1]
    diff = x[i] - x[j]
    d = jnp.sqrt(jnp.sum(diff * diff, -1)) - r[i] - r[j]
    return jnp.sum(obstacle_potential(d, eps))


def _kernel(layout, pairs):
    """(x, r, eps) -> cost through the kernel under test, eps given per pair."""
    if layout in ("blocks", "merged"):
        blocks = BLOCKS if layout == "blocks" else MERGED
        return lambda x, r, eps: block_pair_cost(x, r, eps, blocks, obstacle_potential)
    i, j = pairs[:, 0], pairs[:, 1]
    sym = jnp.zeros((S, S)).at[i, j].set(1.0).at[j, i].set(1.0)

    def cost(x, r, eps):
        eps_m = jnp.ones((S, S), eps.dtype).at[i, j].set(eps).at[j, i].set(eps)
        return dense_pair_cost(x, r, eps_m, sym, obstacle_potential)
    return cost


def _inputs(seed, pairs):
    rng = np.random.default_rng(seed)
    # Spheres in a 0.3 m cube with radii 4-10 cm: pairs penetrate, sit in the band and are far.
    x = rng.uniform(0.0, 0.3, (S, 3))
    r = rng.uniform(0.04, 0.1, S)
    eps = rng.uniform(0.05, 0.2, len(pairs))
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=-1) - r[pairs[:, 0]] - r[pairs[:, 1]]
    assert np.any(d < 0) and np.any((d > 0) & (d < eps)) and np.any(d > eps)
    return jnp.asarray(x), jnp.asarray(r), jnp.asarray(eps)


def _layouts():
    return [("blocks", _enumerate(BLOCKS)), ("merged", _enumerate(MERGED)),
            ("dense", _scattered(np.random.default_rng(7)))]


@pytest.mark.parametrize("layout,pairs", _layouts())
def test_value_and_gradients_match_reference(layout, pairs):
    assert (layout != "dense") == bool(pair_blocks(pairs))
    kernel = jax.jit(jax.value_and_grad(_kernel(layout, pairs), argnums=(0, 1, 2)))
    ref = jax.jit(jax.value_and_grad(lambda x, r, e: _ref_cost(x, r, e, pairs),
                                     argnums=(0, 1, 2)))
    for seed in range(3):
        x, r, eps = _inputs(seed, pairs)
        (v, g), (v_ref, g_ref) = kernel(x, r, eps), ref(x, r, eps)
        assert float(v) == pytest.approx(_np_cost(np.asarray(x), np.asarray(r), pairs,
                                                  np.asarray(eps)), rel=1e-12)
        assert float(v) == pytest.approx(float(v_ref), rel=1e-12)
        for a, b in zip(g, g_ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
        assert float(jnp.max(jnp.abs(g[0]))) > 0.1  # active pairs pull on the centres


@pytest.mark.parametrize("layout,pairs", _layouts())
def test_gradient_matches_finite_differences(layout, pairs):
    x, r, eps = _inputs(3, pairs)
    g = jax.jit(jax.grad(_kernel(layout, pairs)))(x, r, eps)
    x0, r0, e0 = (np.asarray(a) for a in (x, r, eps))
    h = 1e-6
    fd = np.zeros_like(x0)
    for idx in np.ndindex(*x0.shape):
        xp, xm = x0.copy(), x0.copy()
        xp[idx] += h
        xm[idx] -= h
        fd[idx] = (_np_cost(xp, r0, pairs, e0) - _np_cost(xm, r0, pairs, e0)) / (2 * h)
    np.testing.assert_allclose(np.asarray(g), fd, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("layout,pairs", _layouts())
def test_forward_mode_and_hessian_vector_products(layout, pairs):
    x, r, eps = _inputs(4, pairs)
    kernel = _kernel(layout, pairs)

    def ref(xx, rr, ee):
        return _ref_cost(xx, rr, ee, pairs)

    rng = np.random.default_rng(5)
    tangents = (jnp.asarray(rng.normal(size=x.shape)), jnp.asarray(rng.normal(size=r.shape)),
                jnp.asarray(rng.normal(size=eps.shape)))
    _, t = jax.jit(lambda *p: jax.jvp(kernel, p, tangents))(x, r, eps)
    _, t_ref = jax.jit(lambda *p: jax.jvp(ref, p, tangents))(x, r, eps)
    assert float(t) == pytest.approx(float(t_ref), rel=1e-10)

    def hvp(f):
        return jax.jit(lambda xx: jax.jvp(jax.grad(lambda y: f(y, r, eps)), (xx,),
                                          (tangents[0],))[1])
    np.testing.assert_allclose(hvp(kernel)(x), hvp(ref)(x), rtol=1e-9, atol=1e-10)
    assert float(jnp.max(jnp.abs(hvp(kernel)(x)))) > 1.0  # curvature inside the band


def test_block_layout_merges_blocks_and_keeps_each_pair_once():
    rects = block_layout(MERGED)
    assert [(r.a0, r.a1, r.b0, r.b1) for r in rects] == [(0, 4, 5, 14), (9, 11, 11, 13)]
    merged, alone = rects
    assert alone.pair is None and alone.offset == 35
    assert np.argwhere(merged.pair < 0).tolist() == [[3, 8]]  # the entry (3, 13)
    # Each pair is one entry of one rectangle, at its own row and column.
    pairs = _enumerate(MERGED)
    seen = np.zeros(len(pairs), int)
    for r in rects:
        idx = (np.arange(r.offset, r.offset + (r.a1 - r.a0) * (r.b1 - r.b0)).reshape(
            r.a1 - r.a0, r.b1 - r.b0) if r.pair is None else r.pair)
        for (a, b), p in np.ndenumerate(idx):
            if p >= 0:
                seen[p] += 1
                assert tuple(pairs[p]) == (r.a0 + a, r.b0 + b)
    assert np.all(seen == 1)
    entries = sum((r.a1 - r.a0) * (r.b1 - r.b0) for r in rects)
    assert entries <= (1 + MERGE_SLACK) * len(pairs)
    # No slack: nothing that adds an entry merges.
    assert len(block_layout(MERGED, slack=0.0)) == 3
    assert len(block_layout(BLOCKS)) == len(BLOCKS)


@pytest.mark.parametrize("blocks", [BLOCKS, MERGED])
def test_block_min_distance_is_the_minimum_over_the_pairs(blocks):
    pairs = _enumerate(blocks)
    rng = np.random.default_rng(11)
    xs = rng.uniform(0.0, 0.3, (6, S, 3))
    r = rng.uniform(0.04, 0.1, S)
    i, j = pairs[:, 0], pairs[:, 1]
    # The entry that is not a pair, (3, 13), lies closer than every pair: a wrong mask
    # would show.
    xs[:, 13] = xs[:, 3]
    ref = np.min(np.linalg.norm(xs[:, i] - xs[:, j], axis=-1) - r[i] - r[j], axis=-1)
    got = jax.jit(lambda x: block_min_distance(x, jnp.asarray(r), blocks, safe_norm))(
        jnp.asarray(xs))
    np.testing.assert_allclose(np.asarray(got), ref, rtol=1e-12)


def test_vmapped_kernel_equals_per_configuration_calls():
    pairs = _enumerate(BLOCKS)
    kernel = _kernel("blocks", pairs)
    xs = jnp.stack([_inputs(s, pairs)[0] for s in range(4)])
    _, r, eps = _inputs(0, pairs)
    batched = jax.jit(jax.vmap(jax.grad(kernel), in_axes=(0, None, None)))(xs, r, eps)
    single = jax.jit(jax.grad(kernel))
    for k in range(4):
        np.testing.assert_allclose(batched[k], single(xs[k], r, eps), rtol=1e-12)


def test_coincident_centres_give_finite_gradients():
    pairs = np.array([[0, 1], [1, 2]])
    x = jnp.zeros((S, 3))
    r = jnp.full((S,), 0.05)
    i, j = pairs[:, 0], pairs[:, 1]
    sym = jnp.zeros((S, S)).at[i, j].set(1.0).at[j, i].set(1.0)
    eps_m = jnp.full((S, S), 0.1)
    g = jax.jit(jax.grad(dense_pair_cost), static_argnums=4)(x, r, eps_m, sym,
                                                             obstacle_potential)
    b = jax.jit(jax.grad(block_pair_cost), static_argnums=(3, 4))(
        x, r, jnp.full((2,), 0.1), ((0, 2, 1, 2),), obstacle_potential)
    assert np.all(np.isfinite(g)) and np.all(np.isfinite(b))


@pytest.mark.parametrize("name", ["panda", "baxter"])
@pytest.mark.parametrize("layout", ["blocks", "dense"])
def test_robot_self_cost_vmapped_and_mapped_matches_the_gather_reference(name, layout):
    # A loaded robot's pairs come in block order (robots.base.block_order): Robot.self_cost
    # vmaps them block by block. Without the blocks the dense S x S layout runs, and on the
    # Baxter (75 x 75 entries, over SELF_MAP_ENTRIES) it maps (lax.map) over configurations
    # one at a time. Every layout must equal plain autodiff of the gather formula in value
    # and gradient.
    import dataclasses
    import os

    from conftest import SHARED_MBM

    from chomp_jax.robots.base import SELF_MAP_ENTRIES
    from chomp_jax.robots.mujoco_robot import load_robot

    folder = os.path.join(SHARED_MBM, name)
    if not os.path.isdir(folder):
        pytest.skip("MotionBenchMaker data missing")
    robot, _ = load_robot(folder)
    assert robot.self_blocks  # every link pair is checked whole: a few rectangles
    if layout == "dense":
        robot = dataclasses.replace(robot, self_blocks=())
    entries = robot.self_pairs.shape[0] if robot.self_blocks else robot.num_spheres ** 2
    assert (entries > SELF_MAP_ENTRIES) == (name == "baxter" and layout == "dense")
    q = jax.random.uniform(jax.random.key(2), (3, 15, robot.dof), minval=robot.lower,
                           maxval=robot.upper)
    centers = jax.jit(robot.sphere_centers)(q)
    gather = dataclasses.replace(robot, self_blocks=())
    pairs = np.asarray(robot.self_pairs)

    def ref(c):
        return jax.vmap(jax.vmap(lambda x: _ref_cost(x, gather.radii, jnp.minimum(
            0.1, gather.self_cap), pairs)))(c)

    got = jax.jit(lambda c: robot.self_cost(c, 0.1, obstacle_potential))(centers)
    np.testing.assert_allclose(np.asarray(got), np.asarray(jax.jit(ref)(centers)), rtol=1e-9,
                               atol=1e-9)
    assert np.sum(np.asarray(got) > 0) > 10
    g = jax.jit(jax.grad(lambda c: jnp.sum(robot.self_cost(c, 0.1, obstacle_potential))))(
        centers)
    g_ref = jax.jit(jax.grad(lambda c: jnp.sum(ref(c))))(centers)
    np.testing.assert_allclose(np.asarray(g), np.asarray(g_ref), rtol=1e-7, atol=1e-7)
    # The checks' minimum over the pairs (merged rectangles with the blocks).
    np.testing.assert_allclose(np.asarray(jax.jit(robot.self_min_distance)(centers)),
                               np.min(np.asarray(gather.self_distances(centers)), axis=-1),
                               rtol=1e-12)


def _link_pairs(rng, sizes, keep):
    """All sphere pairs of a random subset of link pairs (links of ``sizes`` contiguous
    spheres), shuffled, with random orientation: what a loader produces before ordering."""
    starts = np.concatenate([[0], np.cumsum(sizes)])
    links = [(a, b) for a in range(len(sizes)) for b in range(a + 1, len(sizes))
             if rng.random() < keep]
    pairs = np.array([(i, j) for a, b in links for i in range(starts[a], starts[a + 1])
                      for j in range(starts[b], starts[b + 1])])
    pairs = pairs[rng.permutation(len(pairs))]
    flip = rng.random(len(pairs)) < 0.5
    pairs[flip] = pairs[flip][:, ::-1]
    return pairs, int(starts[-1])


@pytest.mark.parametrize("seed", range(4))
def test_block_order_enumerates_the_same_pairs_as_rectangles(seed):
    from chomp_jax.robots.base import MAX_SELF_BLOCKS, block_order

    rng = np.random.default_rng(seed)
    pairs, num_spheres = _link_pairs(rng, rng.integers(1, 5, size=8), keep=0.6)
    ordered, blocks = block_order(pairs, num_spheres)
    assert 0 < len(blocks) <= MAX_SELF_BLOCKS
    # The ordered list is the row-major enumeration of the blocks ...
    np.testing.assert_array_equal(ordered, _enumerate(blocks))
    # ... of the same unordered pairs, each once, as (i, j) with i < j.
    assert np.all(ordered[:, 0] < ordered[:, 1])
    assert ({tuple(sorted(p)) for p in pairs.tolist()} == {tuple(p) for p in ordered.tolist()})
    assert len(ordered) == len(pairs)
    # Fewer rectangles than link pairs: groups of rows with the same partners merge.
    assert len(blocks) < len({(a, b) for a, b in ordered.tolist()})


def test_block_order_leaves_scattered_repeated_and_degenerate_pairs_alone():
    from chomp_jax.robots.base import block_order

    scattered = _scattered(np.random.default_rng(7))
    for pairs in (scattered, np.concatenate([scattered[:5], scattered[:1]]),
                  np.array([[0, 1], [2, 2]]), np.zeros((0, 2), int)):
        ordered, blocks = block_order(pairs, S)
        assert blocks == ()
        np.testing.assert_array_equal(ordered, pairs.reshape(-1, 2))
