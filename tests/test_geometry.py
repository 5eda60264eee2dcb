"""Analytic signed distances against brute-force references and MuJoCo's mj_geomDistance."""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from conftest import slow_test
from scipy.spatial.transform import Rotation

from chomp_jax.geometry import (
    FAR,
    KINDS,
    WorldCounts,
    empty_world,
    make_world,
    obstacle_distances,
    pad_world,
    quat_to_rot,
    sdf_box,
    sdf_capsule,
    sdf_cylinder,
    sdf_plane,
    sdf_sphere,
    stack_worlds,
    world_counts,
    world_distance,
)

# Jitted once per shape: op-by-op dispatch of the eager path dominates the test time otherwise.
obstacle_distances_j = jax.jit(obstacle_distances)
world_distance_j = jax.jit(world_distance)

# ---------------------------------------------------------------------------------------
# Independent NumPy references


def ref_box(x, c, rot, half):
    """Projection onto the box (outside) / distance to the nearest face (inside)."""
    p = rot.T @ (x - c)
    if np.all(np.abs(p) <= half):
        return -np.min(half - np.abs(p))
    return np.linalg.norm(p - np.clip(p, -half, half))


def ref_cylinder(x, c, rot, r, hh):
    p = rot.T @ (x - c)
    rho = np.hypot(p[0], p[1])
    if rho <= r and abs(p[2]) <= hh:
        return -min(r - rho, hh - abs(p[2]))
    # Project onto the solid: radial part clipped to r, axial part clipped to hh.
    scale = min(1.0, r / rho) if rho > 0 else 1.0
    proj = np.array([p[0] * scale, p[1] * scale, np.clip(p[2], -hh, hh)])
    return np.linalg.norm(p - proj)


def ref_capsule(x, c, rot, r, hl):
    """Closed form: distance to the nearest point of the core segment, minus the radius."""
    a = rot[:, 2]
    t = np.clip((x - c) @ a, -hl, hl)
    return np.linalg.norm(x - (c + t * a)) - r


def ref_capsule_sampled(x, c, rot, r, hl, m=4001):
    """Distance to a densely sampled core segment, minus the radius."""
    t = np.linspace(-hl, hl, m)
    seg = c[None] + t[:, None] * rot[:, 2][None]
    return np.min(np.linalg.norm(seg - x[None], axis=1)) - r


def box_surface_samples(c, rot, half, k=61):
    u = np.linspace(-1.0, 1.0, k)
    a, b = np.meshgrid(u, u, indexing="ij")
    a, b = a.ravel(), b.ravel()
    pts = []
    for axis in range(3):
        o1, o2 = [i for i in range(3) if i != axis]
        for sign in (-1.0, 1.0):
            p = np.zeros((a.size, 3))
            p[:, axis] = sign * half[axis]
            p[:, o1] = a * half[o1]
            p[:, o2] = b * half[o2]
            pts.append(p)
    p = np.concatenate(pts)
    spacing = 2.0 * np.max(half) / (k - 1)
    return c + p @ rot.T, spacing


def cylinder_surface_samples(c, rot, r, hh, k=181):
    th = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
    z = np.linspace(-hh, hh, k // 2)
    tt, zz = np.meshgrid(th, z, indexing="ij")
    side = np.stack([r * np.cos(tt.ravel()), r * np.sin(tt.ravel()), zz.ravel()], 1)
    rr, t2 = np.meshgrid(np.linspace(0.0, r, k // 2), th, indexing="ij")
    disk = np.stack([rr.ravel() * np.cos(t2.ravel()), rr.ravel() * np.sin(t2.ravel())], 1)
    caps = [np.concatenate([disk, np.full((disk.shape[0], 1), s * hh)], 1) for s in (-1, 1)]
    p = np.concatenate([side] + caps)
    spacing = max(2 * np.pi * r / k, 2 * hh / (k // 2 - 1), r / (k // 2 - 1))
    return c + p @ rot.T, spacing


def random_rot(rng):
    return Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()


# ---------------------------------------------------------------------------------------
# Primitives against brute force


def test_box_matches_projection_and_surface_sampling():
    rng = np.random.default_rng(0)
    f = jax.jit(sdf_box)
    n_in = n_out = 0
    for _ in range(6):
        c, rot, half = rng.normal(size=3) * 0.3, random_rot(rng), rng.uniform(0.1, 0.5, 3)
        surf, spacing = box_surface_samples(c, rot, half)
        xs = c + rng.normal(size=(40, 3)) * 0.5
        got = np.asarray(jax.vmap(f, (0, None, None, None))(xs, c, rot, half))
        ref = np.array([ref_box(x, c, rot, half) for x in xs])
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
        # Brute force: |sdf| is the distance to the surface (sampled: an upper bound that is
        # tight to the grid spacing), the sign says inside.
        brute = np.min(np.linalg.norm(xs[:, None] - surf[None], axis=-1), axis=1)
        inside = np.all(np.abs((xs - c) @ rot) < half, axis=1)
        assert np.all(np.abs(got) <= brute + 1e-12)
        assert np.all(brute - np.abs(got) <= spacing)
        np.testing.assert_array_equal(got < 0, inside)
        n_in, n_out = n_in + inside.sum(), n_out + (~inside).sum()
    assert n_in >= 20 and n_out >= 20


def test_cylinder_matches_projection_and_surface_sampling():
    rng = np.random.default_rng(1)
    f = jax.jit(jax.vmap(sdf_cylinder, (0, None, None, None, None)))
    n_in = n_out = 0
    for _ in range(6):
        c, rot = rng.normal(size=3) * 0.3, random_rot(rng)
        r, hh = rng.uniform(0.1, 0.4), rng.uniform(0.1, 0.5)
        surf, spacing = cylinder_surface_samples(c, rot, r, hh)
        xs = c + rng.normal(size=(40, 3)) * 0.4
        got = np.asarray(f(xs, c, rot, r, hh))
        ref = np.array([ref_cylinder(x, c, rot, r, hh) for x in xs])
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
        brute = np.min(np.linalg.norm(xs[:, None] - surf[None], axis=-1), axis=1)
        p = (xs - c) @ rot
        inside = (np.hypot(p[:, 0], p[:, 1]) < r) & (np.abs(p[:, 2]) < hh)
        assert np.all(np.abs(got) <= brute + 1e-12)
        assert np.all(brute - np.abs(got) <= spacing)
        np.testing.assert_array_equal(got < 0, inside)
        n_in, n_out = n_in + inside.sum(), n_out + (~inside).sum()
    assert n_in >= 20 and n_out >= 20


def test_capsule_sphere_plane_match_brute_force():
    rng = np.random.default_rng(2)
    cap = jax.jit(jax.vmap(sdf_capsule, (0, None, None, None, None)))
    sph = jax.jit(jax.vmap(sdf_sphere, (0, None, None)))
    pla = jax.jit(jax.vmap(sdf_plane, (0, None, None)))
    n_in = n_out = 0
    for _ in range(5):
        c, rot = rng.normal(size=3) * 0.3, random_rot(rng)
        r, hl = rng.uniform(0.1, 0.3), rng.uniform(0.05, 0.5)
        xs = c + rng.normal(size=(30, 3)) * 0.3
        got = np.asarray(cap(xs, c, rot, r, hl))
        ref = np.array([ref_capsule_sampled(x, c, rot, r, hl) for x in xs])
        # Sampled segment: error <= (spacing / 2)² / (2 · distance), well below 1e-6 here.
        np.testing.assert_allclose(got, ref, atol=1e-6)
        assert np.all(got <= ref + 1e-12)
        closed = [ref_capsule(x, c, rot, r, hl) for x in xs]
        np.testing.assert_allclose(got, closed, atol=1e-12)
        n_in, n_out = n_in + (got < 0).sum(), n_out + (got > 0).sum()

        # Sphere: Fibonacci samples of the surface bound the distance.
        k = 20000
        i = np.arange(k) + 0.5
        phi, th = np.arccos(1 - 2 * i / k), np.pi * (1 + 5**0.5) * i
        unit = np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], 1)
        surf = c + r * unit
        got = np.asarray(sph(xs, c, r))
        brute = np.min(np.linalg.norm(xs[:, None] - surf[None], axis=-1), axis=1)
        assert np.all(np.abs(got) <= brute + 1e-12) and np.all(brute - np.abs(got) < 0.01 * r)
        np.testing.assert_array_equal(got < 0, np.linalg.norm(xs - c, axis=1) < r)

        # Plane: distance to the foot of the perpendicular, below = negative.
        n = rot[:, 2]
        got = np.asarray(pla(xs, c, n))
        foot = xs - np.outer((xs - c) @ n, n)
        np.testing.assert_allclose(np.abs(got), np.linalg.norm(xs - foot, axis=1), atol=1e-12)
        np.testing.assert_array_equal(got < 0, (xs - c) @ n < 0)
    assert n_in >= 10 and n_out >= 10


# ---------------------------------------------------------------------------------------
# MuJoCo C reference

MJ_XML = """
<mujoco>
  <worldbody>
    <geom name="probe" type="sphere" size="{probe}"/>
    <geom name="sphere" type="sphere" size="0.3"/>
    <geom name="box" type="box" size="0.2 0.3 0.4"/>
    <geom name="cylinder" type="cylinder" size="0.25 0.35"/>
    <geom name="capsule" type="capsule" size="0.15 0.3"/>
    <geom name="plane" type="plane" size="1 1 0.1"/>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("probe", [0.02, 0.12])
def test_sphere_vs_primitives_match_mujoco(probe):
    """mj_geomDistance of a sphere against each primitive, apart and penetrating.

    MuJoCo 4.0.1 answers sphere-cylinder (as the other pairs here) with an exact analytic
    result: it matches the exact cylinder distance to ~1e-15, penetration included.
    """
    model = mujoco.MjModel.from_xml_string(MJ_XML.format(probe=probe))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(int(probe * 100))
    n_poses, n_points = 8, 25
    fromto = np.zeros(6)
    all_d = []
    for _ in range(n_poses):
        c = rng.normal(size=3) * 0.2
        quat_xyzw = rng.normal(size=4)
        quat_xyzw /= np.linalg.norm(quat_xyzw)
        xmat = np.zeros(9)
        mujoco.mju_quat2Mat(xmat, quat_xyzw[[3, 0, 1, 2]])  # MuJoCo is (w, x, y, z)
        rot = xmat.reshape(3, 3)
        world = make_world(
            spheres=[(c, 0.3)],
            boxes=[dict(center=c, half=[0.2, 0.3, 0.4], quat=quat_xyzw)],
            cylinders=[dict(center=c, radius=0.25, half_height=0.35, quat=quat_xyzw)],
            capsules=[dict(center=c, radius=0.15, half_length=0.3, quat=quat_xyzw)],
            planes=[dict(point=c, normal=rot[:, 2])],
        )
        xs = c + rng.normal(size=(n_points, 3)) * 0.35
        got = np.asarray(obstacle_distances_j(world, xs[:, None, :], jnp.asarray([probe])))[:, 0]
        ref = np.zeros_like(got)
        for gi in range(1, 6):
            data.geom_xpos[gi] = c
            data.geom_xmat[gi] = xmat
        for k, x in enumerate(xs):
            data.geom_xpos[0] = x
            data.geom_xmat[0] = np.eye(3).ravel()
            for gi in range(1, 6):
                ref[k, gi - 1] = mujoco.mj_geomDistance(model, data, gi, 0, 10.0, fromto)
        np.testing.assert_allclose(got, ref, atol=1e-5, rtol=0)
        all_d.append(got)
    all_d = np.concatenate(all_d)
    # Both regimes are exercised for every primitive.
    assert np.all((all_d < 0).sum(0) >= 10) and np.all((all_d > 0).sum(0) >= 10)


# ---------------------------------------------------------------------------------------
# Gradients


def _prims():
    rng = np.random.default_rng(3)
    c, rot = rng.normal(size=3) * 0.2, random_rot(rng)
    half = np.array([0.2, 0.3, 0.4])
    return {
        "sphere": (lambda x: sdf_sphere(x, c, 0.3), c),
        "box": (lambda x: sdf_box(x, c, rot, half), c),
        "cylinder": (lambda x: sdf_cylinder(x, c, rot, 0.25, 0.35), c),
        "capsule": (lambda x: sdf_capsule(x, c, rot, 0.15, 0.3), c),
        "plane": (lambda x: sdf_plane(x, c, rot[:, 2]), c),
    }


@pytest.mark.parametrize("kind", ["sphere", "box", "cylinder", "capsule", "plane"])
def test_gradient_matches_finite_differences_and_is_unit(kind):
    f, c = _prims()[kind]
    f_v = jax.jit(jax.vmap(f))
    g_v = jax.jit(jax.vmap(jax.grad(f)))
    rng = np.random.default_rng(4)
    xs = c + rng.normal(size=(60, 3)) * 0.4
    h = 1e-6
    grads = np.asarray(g_v(jnp.asarray(xs)))
    fd = np.zeros_like(grads)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        fd[:, i] = (np.asarray(f_v(jnp.asarray(xs + e))) - np.asarray(f_v(jnp.asarray(xs - e))))
        fd[:, i] /= 2 * h
    # Random points are almost surely away from the kinks; drop the rare exception where the
    # two FD probes straddle one (the FD then disagrees with both one-sided gradients).
    ok = np.abs(np.linalg.norm(fd, axis=1) - 1.0) < 1e-4
    assert ok.mean() > 0.95
    np.testing.assert_allclose(grads[ok], fd[ok], atol=1e-6)
    # Exact signed distance functions satisfy the eikonal equation |∇d| = 1.
    np.testing.assert_allclose(np.linalg.norm(grads, axis=1), 1.0, atol=1e-12)


def test_gradient_finite_at_singular_points():
    rng = np.random.default_rng(5)
    c, rot = rng.normal(size=3) * 0.2, random_rot(rng)
    h = np.array([0.2, 0.3, 0.4])
    r, hh = 0.25, 0.35
    local_box = [
        [0, 0, 0], [h[0], 0, 0], [-h[0], 0, 0], [0, h[1], 0], [h[0], h[1], 0], h, -h,
        [0.1, 0.2, 0.0], [0.1, 0.0, 0.0], [1.0, 0, 0], [1.0, 1.0, 0], [0, 0, 5.0],
        [h[0] + 0.1, h[1] + 0.1, h[2] + 0.1],
    ]
    local_axial = [
        [0, 0, 0], [0, 0, hh], [0, 0, -hh], [0, 0, 1.0], [r, 0, hh], [r, 0, 0], [0, 0, 0.3],
        [0.0, 0.0, 0.2], [0, r, -hh - 1.0], [1e-9, 0, 0],
    ]
    xb = c + np.asarray(local_box, float) @ rot.T
    xa = c + np.asarray(local_axial, float) @ rot.T
    cases = [
        (lambda x: sdf_box(x, c, rot, h), xb, [ref_box(x, c, rot, h) for x in xb]),
        (
            lambda x: sdf_cylinder(x, c, rot, r, hh),
            xa,
            [ref_cylinder(x, c, rot, r, hh) for x in xa],
        ),
        (lambda x: sdf_capsule(x, c, rot, r, hh), xa, [ref_capsule(x, c, rot, r, hh) for x in xa]),
        (lambda x: sdf_sphere(x, c, 0.3), c[None], [-0.3]),
    ]
    for f, xs, ref in cases:

        @jax.jit
        def evaluate(xs, f=f):
            # Second order through the kinks stays finite too (Hessians are used by some costs).
            return (
                jax.vmap(f)(xs),
                jax.vmap(jax.grad(f))(xs),
                jax.vmap(jax.jacfwd(f))(xs),
                jax.vmap(jax.hessian(f))(xs),
            )

        value, grad, jac, hess = (np.asarray(v) for v in evaluate(jnp.asarray(xs)))
        np.testing.assert_allclose(value, ref, atol=1e-12)
        assert np.all(np.isfinite(grad)) and np.all(np.isfinite(jac)) and np.all(np.isfinite(hess))
        np.testing.assert_allclose(grad, jac, atol=1e-12)


# ---------------------------------------------------------------------------------------
# World distances


def mixed_world(rng, dtype=None):
    def pose():
        return rng.normal(size=3) * 0.5, rng.normal(size=4)

    c1, q1 = pose()
    c2, q2 = pose()
    c3, q3 = pose()
    c4, q4 = pose()
    return make_world(
        spheres=[(rng.normal(size=3) * 0.5, 0.2), dict(center=[0.5, 0.5, 0.5], radius=0.1)],
        boxes=[dict(center=c1, half=[0.1, 0.2, 0.3], quat=q1), (c2, [0.3, 0.1, 0.1], q2)],
        cylinders=[dict(center=c3, radius=0.1, half_height=0.3, quat=q3)],
        capsules=[(c4, 0.1, 0.2, q4), dict(p0=[-1, 0, 0], p1=[-1, 0, 1], radius=0.05)],
        planes=[dict(point=[0, 0, -1.0], normal=[0, 0, 2.0])],
        dtype=dtype,
    )


def ref_world(world, x, radius):
    """Per-obstacle reference distances, in KINDS order, from the NumPy references."""
    w = jax.tree_util.tree_map(np.asarray, world)
    out = []
    for i in range(w.spheres.mask.size):
        out.append(np.linalg.norm(x - w.spheres.center[i]) - w.spheres.radius[i])
    for i in range(w.boxes.mask.size):
        out.append(ref_box(x, w.boxes.center[i], w.boxes.rot[i], w.boxes.half[i]))
    cy = w.cylinders
    for i in range(cy.mask.size):
        out.append(ref_cylinder(x, cy.center[i], cy.rot[i], cy.radius[i], cy.half_height[i]))
    ca = w.capsules
    for i in range(ca.mask.size):
        out.append(ref_capsule(x, ca.center[i], ca.rot[i], ca.radius[i], ca.half_length[i]))
    for i in range(w.planes.mask.size):
        out.append((x - w.planes.point[i]) @ w.planes.normal[i])
    return np.asarray(out) - radius


def test_obstacle_distances_order_and_values():
    rng = np.random.default_rng(6)
    world = mixed_world(rng)
    assert world_counts(world) == WorldCounts(2, 2, 1, 2, 1)
    centers = rng.normal(size=(4, 5, 3)) * 0.6  # (B, S, 3)
    radii = rng.uniform(0.0, 0.1, 5)
    d = np.asarray(obstacle_distances_j(world, centers, radii))
    assert d.shape == (4, 5, 8)
    for b in range(4):
        for s in range(5):
            ref = ref_world(world, centers[b, s], radii[s])
            np.testing.assert_allclose(d[b, s], ref, atol=1e-12)
    wd = np.asarray(world_distance_j(world, centers, radii))
    np.testing.assert_allclose(wd, d.min(-1), rtol=0, atol=1e-14)
    # Leading batch axes are optional and equivalent to vmap.
    vm = jax.jit(jax.vmap(world_distance, (None, 0, None)))(world, centers, radii)
    np.testing.assert_allclose(np.asarray(vm), wd, atol=1e-14)
    np.testing.assert_allclose(np.asarray(world_distance_j(world, centers[0], radii)), wd[0])


def test_world_gradient_matches_finite_differences():
    rng = np.random.default_rng(7)
    world = mixed_world(rng)
    centers = rng.normal(size=(6, 3)) * 0.6
    radii = rng.uniform(0.0, 0.1, 6)

    def cost(c):
        d = obstacle_distances(world, c, radii)
        return jnp.sum(jnp.sin(3.0 * d))  # every obstacle contributes

    grad = np.asarray(jax.jit(jax.grad(cost))(jnp.asarray(centers)))
    f = jax.jit(cost)
    h = 1e-6
    fd = np.zeros_like(centers)
    for s in range(6):
        for i in range(3):
            e = np.zeros_like(centers)
            e[s, i] = h
            fd[s, i] = (f(jnp.asarray(centers + e)) - f(jnp.asarray(centers - e))) / (2 * h)
    np.testing.assert_allclose(grad, fd, atol=1e-6)


@slow_test("second derivatives through every padded layout: about a minute on 2 cores, over "
           "the CI suite's budget")
def test_world_distance_derivatives_are_the_nearest_obstacles():
    # world_distance differentiates only each sphere's nearest obstacle (custom JVP): its
    # first and second derivatives, in the centres, radii and obstacle parameters, must
    # equal those of min over all obstacles by plain autodiff (no ties at random points),
    # and the gradient must match central differences of the minimum (NumPy references).
    rng = np.random.default_rng(17)
    base = mixed_world(rng)
    world = pad_world(base, WorldCounts(3, 3, 2, 3, 2))  # padding included
    centers = jnp.asarray(rng.normal(size=(2, 6, 3)) * 0.6)
    radii = jnp.asarray(rng.uniform(0.0, 0.1, 6))
    w = jnp.asarray(rng.normal(size=(2, 6)))

    def fast(c, r, wd):
        return jnp.sum(w[: c.shape[0], : c.shape[1]] * jnp.sin(3.0 * world_distance(wd, c, r)))

    def plain(c, r, wd):
        d = jnp.min(obstacle_distances(wd, c, r), axis=-1)
        return jnp.sum(w[: c.shape[0], : c.shape[1]] * jnp.sin(3.0 * d))

    g_fast = jax.jit(jax.grad(fast, argnums=(0, 1, 2), allow_int=True))(centers, radii, world)
    g_plain = jax.jit(jax.grad(plain, argnums=(0, 1, 2), allow_int=True))(centers, radii, world)
    for a, b in zip(jax.tree_util.tree_leaves(g_fast), jax.tree_util.tree_leaves(g_plain),
                    strict=True):
        if jnp.issubdtype(a.dtype, jnp.floating):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-12)
    assert np.abs(np.asarray(g_fast[0])).max() > 0.1
    h_fast = jax.jit(jax.hessian(fast))(centers[:1, :3], radii[:3], world)
    h_plain = jax.jit(jax.hessian(plain))(centers[:1, :3], radii[:3], world)
    np.testing.assert_allclose(np.asarray(h_fast), np.asarray(h_plain), atol=1e-10)
    # Central differences of the NumPy reference minimum.
    c0 = np.asarray(centers[0])

    def ref(c):
        return sum(np.sin(3.0 * ref_world(base, c[s], float(radii[s])).min()) * float(w[0, s])
                   for s in range(6))

    fd = np.zeros_like(c0)
    for s in range(6):
        for i in range(3):
            e = np.zeros_like(c0)
            e[s, i] = 1e-6
            fd[s, i] = (ref(c0 + e) - ref(c0 - e)) / 2e-6
    np.testing.assert_allclose(np.asarray(g_fast[0][0]), fd, atol=1e-6)


def test_padding_is_far_and_finite_even_with_nan_parameters():
    rng = np.random.default_rng(8)
    world = mixed_world(rng)
    padded = pad_world(world, WorldCounts(3, 4, 2, 3, 2))
    assert world_counts(padded) == WorldCounts(3, 4, 2, 3, 2)

    # Poison every padded entry: masked obstacles must not leak NaN into values or gradients.
    def poison(group):
        m = group.mask
        fields = {}
        for name in type(group).__dataclass_fields__:
            arr = getattr(group, name)
            if name != "mask":
                sel = m.reshape(m.shape + (1,) * (arr.ndim - 1))
                arr = jnp.where(sel, arr, jnp.nan)
            fields[name] = arr
        return type(group)(**fields)

    padded = jax.jit(
        lambda w: dataclasses.replace(w, **{k: poison(getattr(w, k)) for k in KINDS})
    )(padded)
    assert np.isnan(np.asarray(padded.boxes.rot)).any()
    centers = jnp.asarray(rng.normal(size=(3, 4, 3)) * 0.6)
    radii = jnp.asarray(rng.uniform(0.0, 0.1, 4))
    d = np.asarray(obstacle_distances_j(padded, centers, radii))
    assert d.shape == (3, 4, 14)
    assert np.all(np.isfinite(d))
    mask = np.concatenate([np.asarray(getattr(padded, k).mask) for k in KINDS])
    assert np.all(d[..., ~mask] == FAR)
    ref = np.asarray(obstacle_distances_j(world, centers, radii))
    np.testing.assert_allclose(d[..., mask], ref, atol=1e-14)

    def cost(c, w):
        return jnp.sum(jnp.sin(obstacle_distances(w, c, radii)))

    grads = jax.jit(jax.grad(cost, argnums=(0, 1), allow_int=True))
    g_pad, gw = grads(centers, padded)
    g_ref, _ = grads(centers, world)
    assert np.all(np.isfinite(np.asarray(g_pad)))
    np.testing.assert_allclose(np.asarray(g_pad), np.asarray(g_ref), atol=1e-12)
    # Gradients with respect to the world parameters are finite too (zero on padding).
    for leaf in jax.tree_util.tree_leaves(gw):
        if jnp.issubdtype(leaf.dtype, jnp.floating):
            assert np.all(np.isfinite(np.asarray(leaf)))


def test_empty_and_padding_only_worlds_are_far():
    centers = jnp.zeros((2, 3, 3))
    radii = jnp.full((3,), 0.1)
    empty = empty_world()
    assert world_counts(empty) == WorldCounts()
    assert obstacle_distances_j(empty, centers, radii).shape == (2, 3, 0)
    np.testing.assert_array_equal(np.asarray(world_distance_j(empty, centers, radii)), FAR)
    only_pad = pad_world(empty, {"boxes": 2, "planes": 1})
    assert world_counts(only_pad) == WorldCounts(0, 2, 0, 0, 1)
    np.testing.assert_array_equal(np.asarray(world_distance_j(only_pad, centers, radii)), FAR)
    g = jax.jit(jax.grad(lambda c: jnp.sum(world_distance(only_pad, c, radii))))(centers)
    np.testing.assert_array_equal(np.asarray(g), 0.0)


def test_stack_worlds_and_vmap_over_worlds():
    rng = np.random.default_rng(9)
    w1 = mixed_world(rng)
    w2 = make_world(boxes=[dict(center=[0, 0, 0], half=[0.1, 0.1, 0.1])] * 3)
    w3 = empty_world()
    batch = stack_worlds([w1, w2, w3])
    assert batch.boxes.center.shape == (3, 3, 3)
    assert batch.boxes.rot.shape == (3, 3, 3, 3)
    assert batch.spheres.radius.shape == (3, 2)
    assert batch.capsules.mask.shape == (3, 2)
    assert batch.planes.normal.shape == (3, 1, 3)
    np.testing.assert_array_equal(np.asarray(batch.boxes.mask), [[1, 1, 0], [1, 1, 1], [0, 0, 0]])
    centers = jnp.asarray(rng.normal(size=(3, 7, 5, 3)))  # (worlds, configs, S, 3)
    radii = jnp.asarray(rng.uniform(0.0, 0.1, 5))
    got = jax.jit(jax.vmap(world_distance, (0, 0, None)))(batch, centers, radii)
    for i, w in enumerate([w1, w2, w3]):
        ref = world_distance_j(w, centers[i], radii)
        np.testing.assert_allclose(np.asarray(got[i]), np.asarray(ref), atol=1e-14)


def test_float32():
    rng = np.random.default_rng(10)
    w64 = mixed_world(rng)
    w32 = jax.tree_util.tree_map(
        lambda a: a.astype(jnp.float32) if jnp.issubdtype(a.dtype, jnp.floating) else a, w64
    )
    assert make_world(boxes=[([0, 0, 0], [1, 1, 1])], dtype=jnp.float32).boxes.rot.dtype == (
        jnp.float32
    )
    centers = rng.normal(size=(16, 4, 3)) * 0.6
    radii = rng.uniform(0.0, 0.1, 4)
    c32, r32 = jnp.asarray(centers, jnp.float32), jnp.asarray(radii, jnp.float32)
    d32 = obstacle_distances_j(w32, c32, r32)
    assert d32.dtype == jnp.float32
    d64 = obstacle_distances_j(w64, centers, radii)
    np.testing.assert_allclose(np.asarray(d32), np.asarray(d64), atol=1e-5)
    g = jax.jit(jax.grad(lambda c: jnp.sum(world_distance(w32, c, r32))))(c32)
    assert g.dtype == jnp.float32 and np.all(np.isfinite(np.asarray(g)))


# ---------------------------------------------------------------------------------------
# Building worlds


def test_quat_to_rot_matches_scipy_xyzw():
    rng = np.random.default_rng(11)
    q = rng.normal(size=(20, 4))
    got = np.asarray(quat_to_rot(jnp.asarray(q)))
    ref = Rotation.from_quat(q).as_matrix()  # SciPy's default order is (x, y, z, w)
    np.testing.assert_allclose(got, ref, atol=1e-12)
    np.testing.assert_allclose(np.asarray(quat_to_rot(jnp.asarray([0.0, 0, 0, 2]))), np.eye(3))


def test_make_world_formats_are_equivalent():
    q = np.array([0.1, -0.3, 0.2, 0.9])
    rot = Rotation.from_quat(q).as_matrix()
    a = make_world(
        boxes=[dict(center=[1, 2, 3], half=[0.1, 0.2, 0.3], quat=q)],
        cylinders=[dict(center=[0, 0, 1], radius=0.2, half_height=0.5, rot=rot)],
        capsules=[dict(p0=[0, 0, 0], p1=[0, 0, 2], radius=0.1)],
    )
    b = make_world(
        boxes=[([1, 2, 3], [0.1, 0.2, 0.3], rot)],
        cylinders=[([0, 0, 1], 0.2, 0.5, q)],
        capsules=[([0, 0, 1], 0.1, 1.0)],
    )
    c = make_world(boxes=[dict(center=[1, 2, 3], size=[0.2, 0.4, 0.6], rot=rot)])
    for la, lb in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_allclose(np.asarray(la), np.asarray(lb), atol=1e-12)
    np.testing.assert_allclose(np.asarray(c.boxes.half), np.asarray(a.boxes.half))
    # A capsule from end points: its segment ends are the given points.
    cap = make_world(capsules=[dict(p0=[1, 0, 0], p1=[1, 1, 1], radius=0.1)]).capsules
    axis = np.asarray(cap.rot[0])[:, 2] * float(cap.half_length[0])
    ends = np.asarray(cap.center[0])[None] + np.outer([-1, 1], axis)
    np.testing.assert_allclose(ends, [[1, 0, 0], [1, 1, 1]], atol=1e-12)
    pl = make_world(planes=[([0, 0, 0], [0, 0, 5])]).planes
    np.testing.assert_allclose(np.asarray(pl.normal), [[0, 0, 1]])


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(spheres=[([0, 0], 0.1)]),
        dict(spheres=[([0, 0, np.nan], 0.1)]),
        dict(spheres=[([0, 0, 0], -0.1)]),
        dict(spheres=[dict(center=[0, 0, 0])]),
        dict(boxes=[([0, 0, 0], [0.1, 0.1])]),
        dict(boxes=[([0, 0, 0], [0.1, -0.1, 0.1])]),
        dict(boxes=[([0, 0, 0], [0.1, 0.1, 0.1], np.ones((3, 3)))]),
        dict(boxes=[([0, 0, 0], [0.1, 0.1, 0.1], np.diag([1.0, 1.0, -1.0]))]),
        dict(boxes=[([0, 0, 0], [0.1, 0.1, 0.1], [0, 0, 0, 0])]),
        dict(boxes=[dict(center=[0, 0, 0], half=[1, 1, 1], rot=np.eye(3), quat=[0, 0, 0, 1])]),
        dict(cylinders=[([0, 0, 0], 0.1)]),
        dict(capsules=[([0, 0, 0], 0.1, np.inf)]),
        dict(planes=[([0, 0, 0], [0, 0, 0])]),
        dict(planes=["plane"]),
        dict(boxes=[dict(center=[0, 0, 0], halfs=[1, 1, 1])]),
        dict(capsules=[dict(p0=[0, 0, 0], p1=[0, 0, 1], radius=0.1, half_length=0.5)]),
    ],
)
def test_make_world_rejects_bad_input(kwargs):
    with pytest.raises(ValueError):
        make_world(**kwargs)


def test_pad_world_errors_and_mapping():
    w = make_world(boxes=[([0, 0, 0], [1, 1, 1])] * 2)
    with pytest.raises(ValueError):
        pad_world(w, {"boxes": 1})
    with pytest.raises(ValueError):
        pad_world(w, {"cones": 1})
    with pytest.raises(ValueError):
        pad_world(w, (1, 2, 3))
    with pytest.raises(ValueError):
        stack_worlds([])
    p = pad_world(w, (0, 5, 0, 0, 1))
    assert world_counts(p) == WorldCounts(0, 5, 0, 0, 1)
    np.testing.assert_array_equal(np.asarray(p.boxes.mask), [1, 1, 0, 0, 0])
    np.testing.assert_allclose(np.asarray(p.boxes.rot[4]), np.eye(3))


def test_world_distance_centre_derivatives_cover_every_primitive():
    # The centres-and-radii derivatives of world_distance (the nearest obstacle's alone)
    # must equal plain autodiff of the minimum over obstacle_distances (first and second
    # order) at points nearest to every kind of obstacle, inside and outside.
    from chomp_jax.geometry.distance import _GROUPS as GROUPS

    rng = np.random.default_rng(23)
    base = mixed_world(rng)
    world = pad_world(base, WorldCounts(3, 3, 2, 3, 2))  # padding included
    anchors = np.concatenate([
        np.asarray(base.spheres.center), np.asarray(base.boxes.center),
        np.asarray(base.cylinders.center), np.asarray(base.capsules.center),
        np.array([[0.0, 0.0, -1.0]])])
    centers = anchors[rng.integers(0, len(anchors), 120)] + rng.normal(size=(120, 3)) * 0.15
    centers = jnp.asarray(centers.reshape(2, 60, 3))
    radii = jnp.asarray(rng.uniform(0.0, 0.05, 60))
    w = jnp.asarray(rng.normal(size=(2, 60)))

    def fast(c, r):
        return jnp.sum(w * jnp.sin(3.0 * world_distance(world, c, r)))

    def plain(c, r):
        return jnp.sum(w * jnp.sin(3.0 * jnp.min(obstacle_distances(world, c, r), axis=-1)))

    d_all = np.asarray(obstacle_distances(world, centers, radii))
    kinds = np.repeat(np.arange(len(GROUPS)), [getattr(world, k).mask.shape[0] for k in GROUPS])
    nearest_kind = kinds[d_all.argmin(-1)]
    assert set(nearest_kind.ravel()) == set(range(len(GROUPS)))  # every kind is nearest
    assert np.sum(d_all.min(-1) < 0) > 10  # and some spheres penetrate
    np.testing.assert_allclose(np.asarray(world_distance(world, centers, radii)),
                               d_all.min(-1), atol=1e-12)
    g_fast = jax.jit(jax.grad(fast, argnums=(0, 1)))(centers, radii)
    g_plain = jax.jit(jax.grad(plain, argnums=(0, 1)))(centers, radii)
    for a, b in zip(g_fast, g_plain, strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-10)
    v = jnp.asarray(rng.normal(size=centers.shape))

    def hvp(f):
        return jax.jit(lambda c: jax.jvp(jax.grad(lambda x: f(x, radii)), (c,), (v,))[1])

    np.testing.assert_allclose(np.asarray(hvp(fast)(centers)), np.asarray(hvp(plain)(centers)),
                               atol=1e-8)
    # Forward mode in the radii alone.
    t_fast = jax.jvp(lambda r: world_distance(world, centers, r), (radii,), (w[0],))[1]
    np.testing.assert_allclose(np.asarray(t_fast), -np.broadcast_to(np.asarray(w[0]), (2, 60)),
                               atol=0)
