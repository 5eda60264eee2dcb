"""Collision backends vs each other and vs MuJoCo C ``mj_geomDistance``; the MuJoCo-C checker.

Compile time dominates (MJX graphs are large), so each backend is compiled once as
``vmap(value_and_grad)`` over a batch of (configuration, weights, world) and reused for
values, gradients, finite differences and vmap-over-problems.
"""

import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from conftest import SHARED_MBM
from scipy.spatial.transform import Rotation

from chomp_jax.collision import BACKENDS, get_backend
from chomp_jax.collision.check import check_trajectory_mujoco
from chomp_jax.geometry.build import make_world, pad_world, world_counts
from chomp_jax.problems.mbm import load_problem, load_scene, scene_primitives

PANDA = os.path.join(SHARED_MBM, "panda")
pytestmark = pytest.mark.skipif(not os.path.isdir(PANDA), reason="MotionBenchMaker data missing")

MARGIN = 0.1
B = 28  # batch size of every compiled call
DOF = 7
H = 1e-6  # finite-difference step (rad)
DISTMAX = 0.5


# --------------------------------------------------------------------------------------
# Independent reference: MuJoCo C model with the obstacles added through MjSpec.


def _extra_prims():
    """A sphere, a capsule and a tilted plane inside the Panda's reach (world A)."""
    return dict(
        spheres=[{"center": [0.0, -0.5, 0.5], "radius": 0.1}],
        capsules=[{"center": [-0.4, 0.0, 0.6], "radius": 0.05, "half_length": 0.2,
                   "quat": Rotation.from_euler("x", 40, degrees=True).as_quat()}],
        planes=[{"point": [-0.45, 0.0, 0.0], "normal": [1.0, 0.1, 0.2]}],
    )


def _reference_model(urdf, scene_yaml, extra):
    """MuJoCo C model: robot + the scene's primitives (+ extra), built from the raw specs."""
    spec = mujoco.MjSpec.from_file(urdf)
    spec.compiler.fusestatic = False
    body = spec.worldbody.add_body(name="obstacles")
    kinds = []

    def wxyz(rot):
        x, y, z, w = Rotation.from_matrix(rot).as_quat()
        return [w, x, y, z]

    prims = scene_primitives(scene_yaml)
    for b in prims["boxes"]:
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=b["half"], pos=b["center"],
                      quat=wxyz(b["rot"]))
        kinds.append("box")
    for c in prims["cylinders"]:
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[c["radius"], c["half_height"], 0],
                      pos=c["center"], quat=wxyz(c["rot"]))
        kinds.append("cylinder")
    for s in extra.get("spheres", []):
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[s["radius"], 0, 0], pos=s["center"])
        kinds.append("sphere")
    for c in extra.get("capsules", []):
        x, y, z, w = c["quat"]
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[c["radius"], c["half_length"], 0],
                      pos=c["center"], quat=[w, x, y, z])
        kinds.append("capsule")
    for p in extra.get("planes", []):
        n = np.asarray(p["normal"], float) / np.linalg.norm(p["normal"])
        rot = Rotation.align_vectors([n], [[0, 0, 1]])[0].as_matrix()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], pos=p["point"],
                      quat=wxyz(rot))
        kinds.append("plane")
    m = spec.compile()
    obst = np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("obstacles").id])
    robot_geoms = np.setdiff1d(np.arange(m.ngeom), obst)
    return m, robot_geoms, obst, np.array(kinds)


def _reference_distances(ref, qs):
    """Per config and robot sphere: min distance over obstacles (capped at DISTMAX) + kind."""
    m, spheres, obst, kinds = ref
    d = mujoco.MjData(m)
    out = np.full((len(qs), len(spheres)), DISTMAX)
    kind = np.full((len(qs), len(spheres)), "", dtype=object)
    rbound = np.where(kinds == "plane", np.inf, m.geom_rbound[obst])
    for t, q in enumerate(qs):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        # bounding-sphere lower bound: pairs farther than DISTMAX need no call
        gap = (np.linalg.norm(d.geom_xpos[spheres][:, None] - d.geom_xpos[obst][None], axis=-1)
               - m.geom_size[spheres, :1] - rbound[None])
        for s, j in zip(*np.nonzero(gap < DISTMAX), strict=True):
            g, o = spheres[s], obst[j]
            if True:
                dist = mujoco.mj_geomDistance(m, d, int(g), int(o), DISTMAX, None)
                if dist < out[t, s]:
                    out[t, s], kind[t, s] = dist, kinds[j]
    return out, kind


def _cover(dist, kind, kinds, n=14):
    """Indices of n configurations: first one per (kind, penetrating / near miss), then more."""
    chosen = []
    for k in kinds:
        for cond in (dist < 0, (dist > 0) & (dist < MARGIN - 0.02)):
            rows = np.flatnonzero(np.any((kind == k) & cond, axis=1))
            hits = [i for i in rows if i not in chosen]
            assert hits, f"no configuration in the pool reaches a {k}"
            chosen.append(hits[0])
    rest = [i for i in range(len(dist)) if i not in chosen]
    return np.array(chosen + rest[: n - len(chosen)])


# --------------------------------------------------------------------------------------
# Fixtures


@pytest.fixture(scope="module")
def setup():
    from chomp_jax.robots.mujoco_robot import load_robot

    robot, model = load_robot(PANDA)
    urdf = str(model.urdf_path)
    scene_a = os.path.join(PANDA, "box", "scene0001.yaml")
    scene_b = os.path.join(PANDA, "bookshelf_small", "scene0001.yaml")
    # World A: the box scene's boxes (its cylinder sits inside the box, out of reach, and is
    # left out so that the MJX backend is compared where it is exact) + sphere, capsule,
    # plane. World B: the real bookshelf scene (boxes and cylinders).
    prims_a = scene_primitives(scene_a)
    extra = _extra_prims()
    world_a = make_world(
        boxes=[{k: b[k] for k in ("center", "rot", "half")} for b in prims_a["boxes"]], **extra
    )
    world_b = load_scene(scene_b)
    counts = {k: max(a, b) for k, a, b in zip(
        world_counts(world_a)._fields, world_counts(world_a), world_counts(world_b), strict=True)}
    counts["boxes"] += 1  # one padded slot in each world
    world_a, world_b = pad_world(world_a, counts), pad_world(world_b, counts)
    ref_a = _reference_model(urdf, scene_a, extra)
    ref_a = (ref_a[0], ref_a[1], ref_a[2][ref_a[3] != "cylinder"], ref_a[3][ref_a[3] != "cylinder"])
    ref_b = _reference_model(urdf, scene_b, {})
    assert len(ref_a[1]) == robot.num_spheres
    # Pick configurations with spheres near or inside obstacles of every kind.
    rng = np.random.default_rng(0)
    pool = rng.uniform(robot.lower, robot.upper, size=(1300, DOF))
    qa, qb = pool[:300], pool[300:]
    da, ka = _reference_distances(ref_a, qa)
    db, kb = _reference_distances(ref_b, qb)
    ia = _cover(da, ka, ("box", "sphere", "capsule", "plane"))
    ib = _cover(db, kb, ("cylinder", "box"))
    qs = np.concatenate([qa[ia], qb[ib]])
    ref = np.concatenate([da[ia], db[ib]])
    kind = np.concatenate([ka[ia], kb[ib]])
    worlds = [world_a] * 14 + [world_b] * 14
    batched_world = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *worlds)
    w = rng.normal(size=(B, robot.num_spheres)) * ((ref > -0.05) & (ref < MARGIN - 0.02))
    return dict(robot=robot, model=model, qs=qs, ref=ref, kind=kind, world=batched_world,
                wts=w, world_a=world_a, world_b=world_b, ref_b=ref_b)


def _compiled(backend, robot):
    """Value, aux and gradient per row, as a sequential loop (``lax.map``).

    ``lax.map`` compiles the single-configuration gradient once; a vmapped gradient through
    MJX takes ~3x longer to compile. ``vmap`` is checked separately against this loop.
    """

    def f(q, w, world):
        d = backend(robot, world, q)
        return jnp.sum(w * d), d

    vg = jax.value_and_grad(f, has_aux=True)
    return jax.jit(lambda qs, ws, worlds: jax.lax.map(lambda a: vg(*a), (qs, ws, worlds)))


def _run(name, setup):
    backend = get_backend(name, **({"margin": MARGIN} if name == "mjx" else {}))
    robot = setup["robot"]
    fn = _compiled(backend, robot)
    (_, dist), grad = fn(
        jnp.asarray(setup["qs"]), jnp.asarray(setup["wts"]), setup["world"]
    )
    # central differences: rows 0 and 14 (one per world), 2*dof perturbations each
    bases = [0, 14]
    eye = np.eye(DOF) * H
    q_fd = np.concatenate([np.concatenate([setup["qs"][i] + eye, setup["qs"][i] - eye])
                           for i in bases])
    w_fd = np.repeat(setup["wts"][bases], 2 * DOF, axis=0)
    world_fd = jax.tree_util.tree_map(lambda x: jnp.repeat(x[jnp.array(bases)], 2 * DOF, 0),
                                      setup["world"])
    (f_fd, _), _ = fn(jnp.asarray(q_fd), jnp.asarray(w_fd), world_fd)
    f_fd = np.asarray(f_fd).reshape(len(bases), 2, DOF)
    fd = (f_fd[:, 0] - f_fd[:, 1]) / (2 * H)
    # vmapped over configurations and worlds (problems) at once
    vmapped = jax.jit(jax.vmap(lambda q, world: backend(robot, world, q)))
    dist_vmap = vmapped(jnp.asarray(setup["qs"]), setup["world"])
    return dict(name=name, backend=backend, dist=np.asarray(dist), grad=np.asarray(grad),
                fd=fd, fd_rows=bases, dist_vmap=np.asarray(dist_vmap))


@pytest.fixture(scope="module")
def runs(setup):
    """Lazily computed results per backend name (each backend compiled once)."""
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = _run(name, setup)
        return cache[name]

    return get


@pytest.fixture(params=BACKENDS)
def results(request, runs):
    return runs(request.param)


# --------------------------------------------------------------------------------------
# Tests


def test_selected_configurations_cover_every_kind(setup):
    ref, kind = setup["ref"], setup["kind"]
    a = slice(0, 14)
    for k in ("box", "sphere", "capsule", "plane"):
        sel = kind[a] == k
        assert np.any(sel & (ref[a] < 0)), f"no penetration of a {k}"
        assert np.any(sel & (ref[a] > 0) & (ref[a] < MARGIN)), f"no near miss of a {k}"
    b = slice(14, 28)
    assert np.any((kind[b] == "cylinder") & (ref[b] < 0))
    assert np.any((kind[b] == "cylinder") & (ref[b] > 0) & (ref[b] < MARGIN))


def test_distances_match_mujoco_c(setup, results):
    ref, dist, kind = setup["ref"], results["dist"], setup["kind"]
    if results["name"] == "spheres":
        close = ref < DISTMAX  # beyond DISTMAX the reference is capped
        np.testing.assert_allclose(dist[close], ref[close], atol=1e-8, rtol=0)
        assert np.all(dist[~close] >= DISTMAX - 1e-12)
    else:  # mjx: exact within its margin, clipped beyond; world A only (no cylinders)
        a = slice(0, 14)
        band = ref[a] < MARGIN
        np.testing.assert_allclose(dist[a][band], ref[a][band], atol=1e-5, rtol=0)
        np.testing.assert_array_equal(dist[a][~band], MARGIN)
        assert set(kind[a][band]) >= {"box", "sphere", "capsule", "plane"}


def test_backends_agree(runs):
    a = slice(0, 14)  # world A, where the mjx backend is exact within its margin
    np.testing.assert_allclose(runs("mjx")["dist"][a], np.minimum(runs("spheres")["dist"][a],
                               MARGIN), atol=1e-5, rtol=0)


def test_gradients_match_finite_differences(setup, results):
    rows = results["fd_rows"] if results["name"] == "spheres" else results["fd_rows"][:1]
    for k, i in enumerate(rows):
        assert np.count_nonzero(setup["wts"][i]) >= 3  # several spheres contribute
        np.testing.assert_allclose(results["grad"][i], results["fd"][k], rtol=1e-5, atol=1e-6)


def test_vmap_equals_loop(results):
    # rows 0-13 use world A, 14-27 world B: vmap over configurations and problems
    np.testing.assert_allclose(results["dist_vmap"], results["dist"], atol=1e-12, rtol=0)


def test_unknown_backend():
    with pytest.raises(ValueError, match="unknown collision backend"):
        get_backend("bullet")


# --------------------------------------------------------------------------------------
# The MuJoCo-C checker


@pytest.fixture(scope="module")
def box1(setup):
    return load_problem(os.path.join(PANDA, "box", "scene0001.yaml"),
                        os.path.join(PANDA, "box", "request0001.yaml"), setup["robot"])


def test_checker_flags_straight_line(setup, box1):
    line = np.linspace(np.asarray(box1.start), np.asarray(box1.goal), 40)
    res = check_trajectory_mujoco(setup["model"], box1.world, line)
    assert not res["valid"] and not res["world_ok"]
    assert res["world_min"] < -0.01
    assert res["world_contacts"] and all(c["distance"] < 0 for c in res["world_contacts"])
    assert res["world_min_per_step"][0] > 0 and res["world_min_per_step"][-1] > 0


def test_checker_passes_free_configuration(setup, box1):
    res = check_trajectory_mujoco(setup["robot"], box1.world, np.asarray(box1.start))
    assert res["valid"] and res["world_min"] > 0 and res["self_min"] > 0
    assert res["world_contacts"] == [] and res["self_contacts"] == []


def test_checker_world_and_self_distances(setup):
    """Checker vs brute-force MuJoCo C (world) and vs ``Robot.self_distances`` (self)."""
    robot, model = setup["robot"], setup["model"]
    rows = slice(14, 28)
    res = check_trajectory_mujoco(model, setup["world_b"], setup["qs"][rows], distmax=0.1)
    np.testing.assert_allclose(res["world_min_per_step"],
                               np.minimum(setup["ref"][rows].min(1), 0.1), atol=1e-12)
    m, spheres, _, _ = setup["ref_b"]
    d = mujoco.MjData(m)
    centers = []
    for q in setup["qs"][rows]:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        centers.append(d.geom_xpos[spheres].copy())
    self_ref = np.asarray(robot.self_distances(jnp.asarray(centers))).min(1)
    assert np.any(self_ref < 0) and np.any(self_ref > 0)
    np.testing.assert_allclose(res["self_min_per_step"], self_ref, atol=1e-9)
    assert res["self_ok"] == bool(np.all(self_ref >= 0))


def test_checker_infeasible_goal_table_pick_41(setup):
    folder = os.path.join(PANDA, "table_pick")
    p = load_problem(os.path.join(folder, "scene0041.yaml"),
                     os.path.join(folder, "request0041.yaml"), setup["robot"])
    res = check_trajectory_mujoco(setup["model"], p.world, np.asarray(p.goal))
    assert not res["valid"] and res["world_min"] < 0


def test_densify_path_meets_the_resolution_and_keeps_the_waypoints():
    from chomp_jax.collision.check import densify_path

    traj = np.array([[0.0, 0.0], [0.1, -0.02], [0.1, -0.02], [0.0, 0.3]])
    dense = densify_path(traj, 0.005)
    assert np.max(np.abs(np.diff(dense, axis=0))) <= 0.005 + 1e-15
    for w in traj:
        assert np.min(np.max(np.abs(dense - w), axis=1)) == 0.0
    assert len(dense) == 1 + 20 + 1 + 64  # 0.1 / 0.005, one zero-length step, 0.32 / 0.005
