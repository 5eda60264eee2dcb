"""Build, pad and stack ``World`` pytrees from plain Python descriptions.

Obstacles are given as dicts or small tuples (all lengths in metres, poses in the world
frame); orientations are either a 3x3 rotation matrix (``rot``, columns = local axes) or a
unit quaternion (``quat``) in MoveIt / ROS order ``(x, y, z, w)``; no orientation means the
identity.

  * sphere: ``{"center", "radius"}`` or ``(center, radius)``.
  * box: ``{"center", "half", "rot" | "quat"}`` or ``(center, half[, rot_or_quat])``;
    ``"size"`` (full side lengths) may replace ``"half"``.
  * cylinder: ``{"center", "radius", "half_height", "rot" | "quat"}`` or
    ``(center, radius, half_height[, rot_or_quat])``; axis along local z.
  * capsule: ``{"center", "radius", "half_length", "rot" | "quat"}`` or
    ``(center, radius, half_length[, rot_or_quat])``, or ``{"p0", "p1", "radius"}`` with
    the two end points of the core segment.
  * plane: ``{"point", "normal"}`` or ``(point, normal)``: the solid is the half-space below
    the plane, ``normal`` (normalised here) points out of it.

Validation happens here, on concrete values (these helpers are not meant to be traced):
bad shapes, non-finite numbers, negative sizes or non-rotation matrices raise ``ValueError``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.geometry.world import Boxes, Capsules, Cylinders, Planes, Spheres, World

__all__ = [
    "KINDS",
    "WorldCounts",
    "empty_world",
    "make_world",
    "pad_world",
    "pad_worlds",
    "quat_to_rot",
    "stack_worlds",
    "world_counts",
]

#: Obstacle groups in the order ``obstacle_distances`` concatenates them.
KINDS = ("spheres", "boxes", "cylinders", "capsules", "planes")


class WorldCounts(NamedTuple):
    """Padded number of obstacles of each kind in a world."""

    spheres: int = 0
    boxes: int = 0
    cylinders: int = 0
    capsules: int = 0
    planes: int = 0


def quat_to_rot(q: jax.Array) -> jax.Array:
    """Rotation matrix of a quaternion in (x, y, z, w) order (MoveIt / ROS convention).

    Args:
      q: (..., 4) quaternions ``(x, y, z, w)``; normalised here (must be non-zero).

    Returns:
      (..., 3, 3) rotation matrices whose columns are the rotated x, y, z axes.

    """
    q = jnp.asarray(q)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quaternion must have shape (..., 4), order (x, y, z, w); got {q.shape}")
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


# ---------------------------------------------------------------------------------------
# Parsing and validation (NumPy, concrete values)


def _vec(value: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape}; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite; got {arr.tolist()}")
    return arr


def _scalar(value: Any, what: str, positive: bool = False) -> float:
    arr = _vec(value, (), what)
    if arr < 0 or (positive and arr == 0):
        raise ValueError(f"{what} must be {'> 0' if positive else '>= 0'}; got {float(arr)}")
    return float(arr)


def _rotation(value: Any, what: str) -> np.ndarray:
    """Return the rotation of a 3x3 matrix or (x, y, z, w) quaternion; None: identity."""
    if value is None:
        return np.eye(3)
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == (4,):
        q = _vec(arr, (4,), what)
        if np.linalg.norm(q) < 1e-9:
            raise ValueError(f"{what}: quaternion must be non-zero; got {q.tolist()}")
        return np.asarray(quat_to_rot(jnp.asarray(q)), dtype=np.float64)
    rot = _vec(arr, (3, 3), what + " (3x3 rotation or (x, y, z, w) quaternion)")
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
        raise ValueError(f"{what} must be a proper rotation matrix (orthonormal, det +1)")
    return rot


def _get(spec: Mapping[str, Any], key: str, kind: str, index: int) -> Any:
    if key not in spec:
        raise ValueError(f"{kind}[{index}] is missing {key!r}; got keys {sorted(spec)}")
    return spec[key]


def _orientation(spec: Mapping[str, Any], what: str) -> np.ndarray:
    if "rot" in spec and "quat" in spec:
        raise ValueError(f"{what}: give either 'rot' or 'quat', not both")
    return _rotation(spec.get("rot", spec.get("quat")), what)


_ALLOWED = {
    "spheres": {"center", "radius"},
    "boxes": {"center", "half", "size", "rot", "quat"},
    "cylinders": {"center", "radius", "half_height", "rot", "quat"},
    "capsules": {"center", "radius", "half_length", "rot", "quat", "p0", "p1"},
    "planes": {"point", "normal"},
}


def _as_dict(spec: Any, keys: Sequence[str], kind: str, index: int) -> Mapping[str, Any]:
    """Accept a dict, or a tuple of the given keys (the last ones optional)."""
    if isinstance(spec, Mapping):
        unknown = set(spec) - _ALLOWED[kind]
        if unknown:
            # Catch typos such as "halfs" instead of silently using a default.
            raise ValueError(
                f"{kind}[{index}]: unknown keys {sorted(unknown)}; allowed {sorted(_ALLOWED[kind])}"
            )
        return spec
    if not isinstance(spec, Sequence) or isinstance(spec, str):
        raise ValueError(f"{kind}[{index}] must be a dict or a tuple; got {type(spec).__name__}")
    required = [k for k in keys if not k.endswith("?")]
    names = [k.rstrip("?") for k in keys]
    if not len(required) <= len(spec) <= len(names):
        raise ValueError(
            f"{kind}[{index}] as a tuple must be ({', '.join(keys)}); got {len(spec)} items"
        )
    return dict(zip(names, spec, strict=False))


def _parse_sphere(spec: Any, i: int) -> tuple[np.ndarray, float]:
    d = _as_dict(spec, ("center", "radius"), "spheres", i)
    w = f"spheres[{i}]"
    return (
        _vec(_get(d, "center", "spheres", i), (3,), w + ".center"),
        _scalar(_get(d, "radius", "spheres", i), w + ".radius"),
    )


def _parse_box(spec: Any, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = _as_dict(spec, ("center", "half", "rot?"), "boxes", i)
    w = f"boxes[{i}]"
    if "half" in d and "size" in d:
        raise ValueError(f"{w}: give either 'half' or 'size', not both")
    if "size" in d:
        half = 0.5 * _vec(d["size"], (3,), w + ".size")
    else:
        half = _vec(_get(d, "half", "boxes", i), (3,), w + ".half")
    if np.any(half < 0):
        raise ValueError(f"{w}: half side lengths must be >= 0; got {half.tolist()}")
    center = _vec(_get(d, "center", "boxes", i), (3,), w + ".center")
    return center, _orientation(d, w + ".rot"), half


def _parse_axial(spec: Any, i: int, kind: str, length: str) -> tuple[np.ndarray, ...]:
    """Cylinder or capsule: centre, rotation, radius and the half length along local z."""
    w = f"{kind}[{i}]"
    if isinstance(spec, Mapping) and kind == "capsules" and ("p0" in spec or "p1" in spec):
        _as_dict(spec, (), kind, i)  # key check
        if set(spec) - {"p0", "p1", "radius"}:
            raise ValueError(f"{w}: with 'p0'/'p1' give only 'p0', 'p1' and 'radius'")
        p0 = _vec(_get(spec, "p0", kind, i), (3,), w + ".p0")
        p1 = _vec(_get(spec, "p1", kind, i), (3,), w + ".p1")
        radius = _scalar(_get(spec, "radius", kind, i), w + ".radius")
        axis = p1 - p0
        half = 0.5 * float(np.linalg.norm(axis))
        return 0.5 * (p0 + p1), _rot_with_z(axis), np.float64(radius), np.float64(half)
    d = _as_dict(spec, ("center", "radius", length, "rot?"), kind, i)
    center = _vec(_get(d, "center", kind, i), (3,), w + ".center")
    radius = _scalar(_get(d, "radius", kind, i), w + ".radius")
    half = _scalar(_get(d, length, kind, i), f"{w}.{length}")
    return center, _orientation(d, w + ".rot"), np.float64(radius), np.float64(half)


def _rot_with_z(axis: np.ndarray) -> np.ndarray:
    """Return the smallest rotation taking local z to ``axis``; identity for a zero axis."""
    norm = np.linalg.norm(axis)
    if norm < 1e-12:
        return np.eye(3)
    z = axis / norm
    cos = z[2]
    if cos < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])  # half turn about x
    v = np.cross([0.0, 0.0, 1.0], z)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    # Rodrigues' formula with sin/(1 - cos) folded into 1 / (1 + cos).
    return np.eye(3) + vx + vx @ vx / (1.0 + cos)


def _parse_plane(spec: Any, i: int) -> tuple[np.ndarray, np.ndarray]:
    d = _as_dict(spec, ("point", "normal"), "planes", i)
    w = f"planes[{i}]"
    point = _vec(_get(d, "point", "planes", i), (3,), w + ".point")
    normal = _vec(_get(d, "normal", "planes", i), (3,), w + ".normal")
    norm = np.linalg.norm(normal)
    if norm < 1e-9:
        raise ValueError(f"{w}.normal must be non-zero")
    return point, normal / norm


def _default_dtype(dtype: Any) -> Any:
    # float64 only when x64 is enabled, float32 otherwise (jnp's default float).
    return jnp.result_type(float) if dtype is None else jnp.dtype(dtype)


def _stack(items: list[np.ndarray], shape: tuple[int, ...], dtype: Any) -> jax.Array:
    if not items:
        return jnp.zeros((0,) + shape, dtype)
    return jnp.asarray(np.stack(items), dtype)


def make_world(
    spheres: Sequence[Any] = (),
    boxes: Sequence[Any] = (),
    cylinders: Sequence[Any] = (),
    capsules: Sequence[Any] = (),
    planes: Sequence[Any] = (),
    dtype: Any = None,
) -> World:
    """Build a ``World`` from Python descriptions of its obstacles (see the module doc).

    Args:
      spheres: sphere specs.
      boxes: box specs.
      cylinders: cylinder specs.
      capsules: capsule specs.
      planes: plane specs.
      dtype: floating dtype of the arrays; default: JAX's default float (float64 when x64
        is enabled).

    Returns:
      A ``World`` whose group counts equal the numbers of specs, all masks True.

    Raises:
      ValueError: for a malformed spec (shape, non-finite value, negative size, bad
        rotation, zero normal).

    """
    dtype = _default_dtype(dtype)
    sph = [_parse_sphere(s, i) for i, s in enumerate(spheres)]
    box = [_parse_box(s, i) for i, s in enumerate(boxes)]
    cyl = [_parse_axial(s, i, "cylinders", "half_height") for i, s in enumerate(cylinders)]
    cap = [_parse_axial(s, i, "capsules", "half_length") for i, s in enumerate(capsules)]
    pla = [_parse_plane(s, i) for i, s in enumerate(planes)]

    def col(items: list[tuple], k: int, shape: tuple[int, ...]) -> jax.Array:
        return _stack([np.asarray(it[k]) for it in items], shape, dtype)

    def mask(items: list) -> jax.Array:
        return jnp.ones((len(items),), bool)

    return World(
        spheres=Spheres(center=col(sph, 0, (3,)), radius=col(sph, 1, ()), mask=mask(sph)),
        boxes=Boxes(
            center=col(box, 0, (3,)), rot=col(box, 1, (3, 3)), half=col(box, 2, (3,)),
            mask=mask(box),
        ),
        cylinders=Cylinders(
            center=col(cyl, 0, (3,)), rot=col(cyl, 1, (3, 3)), radius=col(cyl, 2, ()),
            half_height=col(cyl, 3, ()), mask=mask(cyl),
        ),
        capsules=Capsules(
            center=col(cap, 0, (3,)), rot=col(cap, 1, (3, 3)), radius=col(cap, 2, ()),
            half_length=col(cap, 3, ()), mask=mask(cap),
        ),
        planes=Planes(point=col(pla, 0, (3,)), normal=col(pla, 1, (3,)), mask=mask(pla)),
    )


def empty_world(dtype: Any = None) -> World:
    """Return a world without obstacles (every group has count 0).

    Args:
      dtype: floating dtype; default JAX's default float.

    Returns:
      An empty ``World``.

    """
    return make_world(dtype=dtype)


def world_counts(world: World) -> WorldCounts:
    """Return the padded obstacle count of each group of a world.

    Args:
      world: an unbatched world.

    Returns:
      ``WorldCounts`` with the (static) group sizes, padding included.

    """
    return WorldCounts(*(int(getattr(world, k).mask.shape[-1]) for k in KINDS))


def _as_counts(counts: WorldCounts | Mapping[str, int] | Sequence[int]) -> WorldCounts:
    if isinstance(counts, Mapping):
        unknown = set(counts) - set(KINDS)
        if unknown:
            raise ValueError(f"unknown obstacle kinds {sorted(unknown)}; expected {KINDS}")
        return WorldCounts(**{k: int(v) for k, v in counts.items()})
    counts = tuple(int(c) for c in counts)
    if len(counts) != len(KINDS):
        raise ValueError(f"counts must have {len(KINDS)} entries {KINDS}; got {len(counts)}")
    return WorldCounts(*counts)


# Values given to padding entries: a unit shape at the origin with an identity pose.
_PAD = {"center": 0.0, "point": 0.0, "radius": 1.0, "half": 1.0, "half_height": 1.0,
        "half_length": 1.0}


def _pad_group(group: Any, count: int, kind: str) -> Any:
    n = group.mask.shape[0]
    if count < n:
        raise ValueError(f"cannot pad {kind} from {n} down to {count} obstacles")
    extra = count - n
    if extra == 0:
        return group
    fields = {}
    for name in type(group).__dataclass_fields__:
        arr = getattr(group, name)
        if name == "mask":
            pad = jnp.zeros((extra,), bool)
        elif name == "rot":
            pad = jnp.broadcast_to(jnp.eye(3, dtype=arr.dtype), (extra, 3, 3))
        elif name == "normal":
            pad = jnp.broadcast_to(jnp.asarray([0.0, 0.0, 1.0], arr.dtype), (extra, 3))
        else:
            pad = jnp.full((extra,) + arr.shape[1:], _PAD[name], arr.dtype)
        fields[name] = jnp.concatenate([arr, pad], axis=0)
    return type(group)(**fields)


def pad_world(world: World, counts: WorldCounts | Mapping[str, int] | Sequence[int]) -> World:
    """Pad every obstacle group of a world to the given counts with masked entries.

    Args:
      world: an unbatched world.
      counts: target count per kind: a ``WorldCounts``, a 5-sequence in ``KINDS`` order, or
        a mapping from kind name to count (missing kinds keep their current count).

    Returns:
      The padded world (padding: masked unit shapes at the origin).

    Raises:
      ValueError: if a target count is smaller than the world's current count.

    """
    current = world_counts(world)
    if isinstance(counts, Mapping):
        merged = current._asdict()
        merged.update(counts)
        counts = merged
    target = _as_counts(counts)
    return World(**{k: _pad_group(getattr(world, k), getattr(target, k), k) for k in KINDS})


def pad_worlds(worlds: Sequence[World]) -> list[World]:
    """Pad worlds to their common maximum count of each obstacle kind.

    Padded worlds have one shape, so they share one compiled function without being stacked
    (``stack_worlds`` stacks them).

    Args:
      worlds: unbatched worlds (may be empty).

    Returns:
      The worlds, each padded with ``pad_world`` to the per-kind maximum over all of them.

    """
    worlds = list(worlds)
    if not worlds:
        return []
    counts = [world_counts(w) for w in worlds]
    target = WorldCounts(*(max(c[i] for c in counts) for i in range(len(KINDS))))
    return [pad_world(w, target) for w in worlds]


def stack_worlds(worlds: Sequence[World]) -> World:
    """Pad worlds to their common maximum counts and stack them along a new leading axis.

    Args:
      worlds: non-empty sequence of unbatched worlds of one dtype.

    Returns:
      A batched ``World`` whose leaves have a leading axis of size ``len(worlds)``; use
      ``jax.vmap`` (``in_axes=0`` for the world) to evaluate distances per world.

    """
    worlds = list(worlds)
    if not worlds:
        raise ValueError("stack_worlds needs at least one world")
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *pad_worlds(worlds))
