"""MJX collision backend: MuJoCo MJX's own collision pipeline on robot and world geoms.

For a robot with S collision spheres and padded obstacle counts (``WorldCounts``) a MuJoCo
model is built once on the host: one mocap body carrying S sphere geoms (the robot) and
one carrying a geom per obstacle slot (sphere, box, cylinder, capsule, plane).
``contype``/``conaffinity`` make only robot-world pairs collide (robot 1/0, world 0/1;
being on two mocap bodies, the two sets also have distinct weld ids). At call time the
robot's own forward kinematics (``robot.sphere_centers``: MJX kinematics for a robot from
``load_robot``) gives the sphere positions, the traced ``World`` gives the obstacle poses,
both written into ``mjx.Data.geom_xpos``/``geom_xmat``; sphere radii and obstacle sizes
are written into ``mjx.Model.geom_size``; padded slots are moved ``geometry.FAR`` away.
Then ``mjx.collision`` runs and each robot sphere's distance is the minimum over its
contacts. The world is a traced argument: ``jax.vmap`` over problems needs no model
rebuild, and any ``Robot`` works (no MuJoCo model of the robot is needed).

Accuracy (checked in tests against MuJoCo C ``mj_geomDistance``):

* MJX's sphere-box function only measures penetration and reports a constant 1.0 when a
  face separates the two. The backend therefore inflates every robot radius by
  ``margin`` and adds ``margin`` back, which makes distances exact (to ~1e-8 m in float64,
  ~4e-7 m in float32) inside the band ``d < margin``. Beyond it the result is **clipped
  to ``margin``** for every kind (with zero gradient), so use a margin at least as large
  as the clearance of the costs.
* Spheres, capsules and planes use analytic MJX functions: exact in the band.
* Cylinders use MJX's iterative SDF solver (10 gradient steps): errors of 1-2 cm were
  measured on MotionBenchMaker scenes, mostly *over*-estimating clearance. Do not rely on
  this backend for cylinders; the ``"spheres"`` backend is exact for them.
* Gradients are ``jax.grad`` through the robot's kinematics and MJX collision.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from chomp_jax.collision.base import CollisionBackend
from chomp_jax.collision.mujoco_geoms import MJ_GEOM_TYPES
from chomp_jax.geometry.build import KINDS, WorldCounts, world_counts
from chomp_jax.geometry.distance import FAR
from chomp_jax.geometry.world import World
from chomp_jax.numerics import safe_norm
from chomp_jax.robots.base import Robot

DEFAULT_MARGIN = 0.1
"""Default distance band (m) inside which the MJX backend is exact."""


@dataclasses.dataclass(frozen=True, eq=False)
class MjxWorldModel:
    """Host-side MuJoCo model of S robot spheres and the obstacle slots of ``counts``.

    Attributes:
      model: the ``mjx.Model``.
      mj_model: the same as a ``mujoco.MjModel``.
      robot_geoms: (S,) geom id of each robot sphere.
      world_geoms: per kind (``KINDS``), the geom ids of its slots.
      sphere_of_geom: (ngeom,) robot sphere index of each geom, -1 for world geoms.
      counts: the obstacle counts the model was built for.
    """

    model: mjx.Model
    mj_model: mujoco.MjModel
    robot_geoms: np.ndarray
    world_geoms: dict[str, np.ndarray]
    sphere_of_geom: np.ndarray
    counts: WorldCounts


@functools.lru_cache(maxsize=32)
def build_world_model(num_spheres: int, counts: WorldCounts) -> MjxWorldModel:
    """Build the MuJoCo model for S robot spheres and padded obstacle counts.

    Memoised on ``(num_spheres, counts)``: the model depends on nothing else, so every
    trace of every problem with these sizes shares one host-side model.

    Args:
      num_spheres: number S of robot collision spheres.
      counts: number of slots per obstacle kind.

    Returns:
      ``MjxWorldModel``.
    """
    spec = mujoco.MjSpec()
    spec.modelname = "chomp_jax_collision"
    # Two mocap bodies: distinct weld ids, so MuJoCo's same-body filter keeps their pairs.
    robot = spec.worldbody.add_body(name="robot_spheres", mocap=True)
    for i in range(num_spheres):
        robot.add_geom(name=f"robot_{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                       size=[0.1, 0.0, 0.0], contype=1, conaffinity=0)
    body = spec.worldbody.add_body(name="world_obstacles", mocap=True)
    for kind in KINDS:
        for i in range(getattr(counts, kind)):
            body.add_geom(
                name=f"{kind}_{i}", type=MJ_GEOM_TYPES[kind], size=[0.1, 0.1, 0.1],
                pos=[FAR, FAR, FAR], contype=0, conaffinity=1,
            )
    m = spec.compile()
    robot_geoms = np.array([m.geom(f"robot_{i}").id for i in range(num_spheres)], np.int64)
    world_geoms = {
        k: np.array([m.geom(f"{k}_{i}").id for i in range(getattr(counts, k))], dtype=np.int64)
        for k in KINDS
    }
    sphere_of_geom = np.full(m.ngeom, -1, dtype=np.int32)
    sphere_of_geom[robot_geoms] = np.arange(num_spheres, dtype=np.int32)
    # Concrete arrays even when first built inside a trace: the model is memoised, and a
    # traced put_model would leak its tracers into later traces.
    with jax.ensure_compile_time_eval():
        model = mjx.put_model(m, impl="jax")
    return MjxWorldModel(
        model=model,
        mj_model=m,
        robot_geoms=robot_geoms,
        world_geoms=world_geoms,
        sphere_of_geom=sphere_of_geom,
        counts=counts,
    )


def _frame_z(normal: jax.Array) -> jax.Array:
    """Rotations (N, 3, 3) whose third column is the unit ``normal`` (N, 3)."""
    n = normal / safe_norm(normal, axis=-1, keepdims=True)
    ex = jnp.broadcast_to(jnp.asarray([1.0, 0.0, 0.0], n.dtype), n.shape)
    ey = jnp.broadcast_to(jnp.asarray([0.0, 1.0, 0.0], n.dtype), n.shape)
    helper = jnp.where(jnp.abs(n[:, :1]) < 0.9, ex, ey)
    x = jnp.cross(helper, n)
    x = x / safe_norm(x, axis=-1, keepdims=True)
    y = jnp.cross(n, x)
    return jnp.stack([x, y, n], axis=-1)


def _slots(world: World, dtype: Any) -> dict[str, tuple[jax.Array, jax.Array, jax.Array]]:
    """Per kind: (center (N, 3), rot (N, 3, 3), size (N, 3)), padded slots moved far away."""
    far = jnp.asarray([FAR, FAR, FAR], dtype)
    out = {}

    def place(mask, center, rot, size):
        m1 = mask[:, None]
        center = jnp.where(m1, center.astype(dtype), far)
        eye = jnp.broadcast_to(jnp.eye(3, dtype=dtype), rot.shape)
        rot = jnp.where(mask[:, None, None], rot.astype(dtype), eye)
        size = jnp.where(m1, size.astype(dtype), jnp.asarray(0.1, dtype))
        return center, rot, size

    zeros = lambda n: jnp.zeros((n,), dtype)  # noqa: E731
    s = world.spheres
    n = s.mask.shape[0]
    out["spheres"] = place(
        s.mask, s.center, jnp.broadcast_to(jnp.eye(3, dtype=dtype), (n, 3, 3)),
        jnp.stack([s.radius, zeros(n), zeros(n)], axis=-1),
    )
    b = world.boxes
    out["boxes"] = place(b.mask, b.center, b.rot, b.half)
    c = world.cylinders
    n = c.mask.shape[0]
    out["cylinders"] = place(
        c.mask, c.center, c.rot, jnp.stack([c.radius, c.half_height, zeros(n)], axis=-1)
    )
    c = world.capsules
    n = c.mask.shape[0]
    out["capsules"] = place(
        c.mask, c.center, c.rot, jnp.stack([c.radius, c.half_length, zeros(n)], axis=-1)
    )
    p = world.planes
    n = p.mask.shape[0]
    normal = jnp.where(p.mask[:, None], p.normal.astype(dtype), jnp.asarray([0.0, 0.0, 1.0], dtype))
    # a padded plane becomes the half-space z < -FAR
    point = jnp.where(p.mask[:, None], p.point.astype(dtype), jnp.asarray([0.0, 0.0, -FAR], dtype))
    out["planes"] = (point, _frame_z(normal), jnp.zeros((n, 3), dtype))
    return out


def mjx_distances(
    wm: MjxWorldModel, centers: jax.Array, radii: jax.Array, world: World,
    margin: float = DEFAULT_MARGIN,
) -> jax.Array:
    """Robot-sphere to world distances through ``mjx.collision``.

    Args:
      wm: the model for S spheres and the world's counts (``build_world_model``).
      centers: (S, 3) robot sphere centres.
      radii: (S,) robot sphere radii.
      world: one world with counts ``wm.counts``.
      margin: static distance band (m); see the module doc.

    Returns:
      (S,) signed distances, exact for ``d < margin`` (except cylinders), ``margin`` beyond.
    """
    if world_counts(world) != wm.counts:
        raise ValueError(f"world counts {world_counts(world)} != model counts {wm.counts}")
    num = len(wm.robot_geoms)
    if centers.shape != (num, 3) or radii.shape != (num,):
        raise ValueError(f"expected ({num}, 3) centres and ({num},) radii")
    mx = wm.model
    dtype = mx.geom_size.dtype
    size = mx.geom_size.at[wm.robot_geoms, 0].set(radii.astype(dtype) + margin)
    xpos = jnp.zeros((mx.ngeom, 3), dtype).at[wm.robot_geoms].set(centers.astype(dtype))
    xmat = jnp.broadcast_to(jnp.eye(3, dtype=dtype), (mx.ngeom, 3, 3))
    slots = _slots(world, dtype)
    for kind in KINDS:
        ids = wm.world_geoms[kind]
        if ids.size:
            xpos = xpos.at[ids].set(slots[kind][0])
            xmat = xmat.at[ids].set(slots[kind][1])
            if kind != "planes":
                size = size.at[ids].set(slots[kind][2])
    mx = mx.replace(geom_size=size)
    d = mjx.make_data(mx).replace(geom_xpos=xpos, geom_xmat=xmat)
    d = mjx.collision(mx, d)
    contact = d._impl.contact  # MJX keeps contacts in its JAX implementation data
    if contact.dist is None or contact.dist.shape[0] == 0:
        return jnp.full((num,), margin, dtype)
    lut = jnp.asarray(wm.sphere_of_geom)
    s1, s2 = lut[contact.geom1], lut[contact.geom2]
    sphere = jnp.where(s1 >= 0, s1, s2)
    per_sphere = jax.ops.segment_min(contact.dist + margin, sphere, num_segments=num)
    return jnp.minimum(per_sphere, margin)


def distances(
    robot: Robot, world: World, q: jax.Array, margin: float = DEFAULT_MARGIN
) -> jax.Array:
    """Signed distance of each robot sphere to the world at ``q`` (dof,), by MJX collision."""
    return MjxBackend(margin).distances(robot, world, q)


@dataclasses.dataclass(frozen=True)
class MjxBackend(CollisionBackend):
    """The ``"mjx"`` backend: MuJoCo MJX's collision pipeline (see the module doc).

    Attributes:
      margin: distance band (m) in which distances are exact; clipped to it beyond.
    """

    margin: float = DEFAULT_MARGIN
    name: ClassVar[str] = "mjx"

    def sphere_distances(self, world: World, centers: jax.Array, radii: jax.Array) -> jax.Array:
        """See ``CollisionBackend.sphere_distances``; exact for ``d < margin``."""
        wm = build_world_model(radii.shape[0], world_counts(world))
        fn = lambda c: mjx_distances(wm, c, radii, world, self.margin)  # noqa: E731
        for _ in range(centers.ndim - 2):
            fn = jax.vmap(fn)
        return fn(centers)
