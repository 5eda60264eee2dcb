"""Joint velocity, acceleration and jerk limits: a pytree, and a loader from URDF + YAML.

The URDF is the source of velocity limits (``<limit velocity=...>`` of each named joint); a
small YAML file (schema below, example ``configs/limits/panda.yaml``) gives acceleration and
jerk limits; ``overrides`` replace either. A limit that no source gives is an error unless
``missing="unbounded"`` is asked for, in which case it is ``+inf`` and listed in
``JointLimits.unbounded``: never a silent guess.

YAML schema (every section optional; values in rad/s, rad/s², rad/s³, or m/... for a
prismatic joint; ``.inf`` states "unbounded" explicitly)::

    velocity:      # overrides the URDF
      joint_a: 2.0
    acceleration:  # a mapping joint name -> value,
      joint_a: 15.0
      joint_b: 7.5
    jerk: [7500.0, 3750.0]   # or a list in the loader's joint order, or one number for all
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from chomp_jax._pytree import pytree_dataclass, static_field

KINDS = ("velocity", "acceleration", "jerk")
MISSING = ("error", "unbounded")


@pytree_dataclass
class JointLimits:
    """Symmetric per-joint limits |q̇| ≤ velocity, |q̈| ≤ acceleration, |q⃛| ≤ jerk.

    A pytree: the three arrays are traced leaves (so limits can be vmapped or swept), the
    names are static. ``+inf`` means unbounded, stated explicitly.

    Attributes:
      velocity: (dof,) velocity limits, > 0 (``+inf``: unbounded).
      acceleration: (dof,) acceleration limits, > 0 (``+inf``: unbounded).
      jerk: (dof,) jerk limits, > 0 (``+inf``: unbounded).
      joint_names: static tuple of dof joint names (may be empty for anonymous limits).
      unbounded: static tuple of ``"kind:joint"`` entries that no source gave and that were
        set to ``+inf`` because ``missing="unbounded"`` was asked for (empty otherwise).
    """

    velocity: jax.Array
    acceleration: jax.Array
    jerk: jax.Array
    joint_names: tuple[str, ...] = static_field(default=())
    unbounded: tuple[str, ...] = static_field(default=())

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(np.shape(self.velocity)[-1])

    def replace(self, **changes: Any) -> JointLimits:
        """A copy with some fields replaced (e.g. ``limits.replace(jerk=jnp.inf * ...)``)."""
        import dataclasses

        return dataclasses.replace(self, **changes)


def joint_limits(
    velocity: Any, acceleration: Any, jerk: Any = math.inf, joint_names: Sequence[str] = ()
) -> JointLimits:
    """Limits from values (scalars broadcast to every joint).

    Args:
      velocity: (dof,) or scalar velocity limits.
      acceleration: (dof,) or scalar acceleration limits.
      jerk: (dof,) or scalar jerk limits; ``inf`` (default): unbounded.
      joint_names: optional dof joint names.

    Returns:
      A ``JointLimits`` of float arrays (the default float dtype).

    Raises:
      ValueError: a limit is not positive, NaN, or the shapes disagree.
    """
    arrs = [np.asarray(x, dtype=np.float64) for x in (velocity, acceleration, jerk)]
    dof = len(joint_names) or next((a.shape[0] for a in arrs if a.ndim == 1), 1)
    out = []
    for kind, a in zip(KINDS, arrs, strict=True):
        if a.ndim > 1 or (a.ndim == 1 and a.shape[0] != dof):
            raise ValueError(f"{kind}: expected {dof} values, got shape {a.shape}")
        if np.any(np.isnan(a)) or np.any(a <= 0):
            raise ValueError(f"{kind}: limits must be positive (inf: unbounded), got {a}")
        out.append(jnp.asarray(np.broadcast_to(a, (dof,)), dtype=jnp.result_type(float)))
    if joint_names and len(joint_names) != dof:
        raise ValueError(f"joint_names: {len(joint_names)} names for {dof} joints")
    return JointLimits(*out, joint_names=tuple(joint_names))


def urdf_velocity_limits(urdf_path: str | Path) -> dict[str, float]:
    """Velocity limits of every joint of a URDF that has ``<limit velocity=...>``.

    Args:
      urdf_path: a URDF file.

    Returns:
      ``{joint name: velocity}`` in document order (fixed joints and joints without a
      ``velocity`` attribute are left out).

    Raises:
      ValueError: the file is not XML, or a velocity attribute is not a positive number.
    """
    path = Path(urdf_path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise ValueError(f"{path}: cannot read URDF ({_one_line(e)})") from None
    out = {}
    for joint in root.iter("joint"):
        name, limit = joint.get("name"), joint.find("limit")
        if joint.get("type") == "fixed" or limit is None or limit.get("velocity") is None:
            continue
        v = _positive(limit.get("velocity"))
        if not v > 0:
            raise ValueError(f"{path}: joint {name!r}: <limit velocity=...> must be > 0, "
                             f"got {limit.get('velocity')!r}")
        out[name] = v
    return out


def _positive(value: Any) -> float:
    """``float(value)``, NaN where it is not a number (callers require > 0)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _section(
    value: Any, kind: str, names: Sequence[str], where: str, others: set[str]
) -> dict[str, float]:
    """One kind's limits from a mapping, a list in joint order or a single number.

    A mapping may name joints in ``others`` (the robot's, not selected): they are skipped.
    """
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in names and k not in others]
        if unknown:
            raise ValueError(f"{where}: {kind}: unknown joint {unknown[0]!r} "
                             f"(joints: {', '.join(names)})")
        items = {k: v for k, v in value.items() if k in names}
    elif isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != len(names):
            raise ValueError(f"{where}: {kind}: {len(value)} values for {len(names)} joints "
                             f"({', '.join(names)})")
        items = dict(zip(names, value, strict=True))
    else:
        items = dict.fromkeys(names, value)
    out = {}
    for name, v in items.items():
        f = _positive(v)
        if not f > 0:
            raise ValueError(f"{where}: {kind}.{name}: limit must be a positive number "
                             f"(.inf: unbounded), got {v!r}")
        out[name] = f
    return out


def load_limits(
    urdf_path: str | Path | None,
    yaml_path: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    joint_names: Sequence[str] | None = None,
    missing: str = "error",
) -> JointLimits:
    """Joint limits from a URDF (velocity), a YAML file (acceleration, jerk) and overrides.

    Later sources win: URDF velocity, then the YAML's sections, then ``overrides``.

    Args:
      urdf_path: URDF whose ``<limit velocity=...>`` gives velocity limits (None: none).
      yaml_path: YAML file of the module docstring's schema (None: none).
      overrides: ``{kind: mapping | list | number}`` with kind in velocity, acceleration,
        jerk, same forms as the YAML sections (e.g. ``{"jerk": float("inf")}`` turns the
        jerk limit off).
      joint_names: the dof joints, in order (e.g. ``robot.joint_names``); None: every
        non-fixed URDF joint with a velocity limit, in document order.
      missing: ``"error"``: a limit no source gives raises; ``"unbounded"``: it is
        ``+inf`` and listed in ``JointLimits.unbounded``.

    Returns:
      A ``JointLimits`` with the named joints in order.

    Raises:
      ValueError: one line naming the file and key (unreadable file, unknown section or
        joint, wrong count, non-positive value, a missing limit with ``missing="error"``).
    """
    if missing not in MISSING:
        raise ValueError(f"missing: expected one of {MISSING}, got {missing!r}")
    urdf_vel = urdf_velocity_limits(urdf_path) if urdf_path is not None else {}
    if joint_names is None:
        if not urdf_vel:
            raise ValueError(f"{urdf_path}: no joint names given and no URDF joint with a "
                             "velocity limit")
        joint_names = tuple(urdf_vel)
    names = tuple(joint_names)
    known: set[str] = set()
    if urdf_path is not None:
        known = {j.get("name") for j in ET.parse(urdf_path).getroot().iter("joint")}
        absent = [n for n in names if n not in known]
        if absent:
            raise ValueError(f"{urdf_path}: no joint named {absent[0]!r}")
    values: dict[str, dict[str, float]] = {k: {} for k in KINDS}
    sources: dict[str, dict[str, str]] = {k: {} for k in KINDS}
    for n in names:
        if n in urdf_vel:
            values["velocity"][n] = urdf_vel[n]
            sources["velocity"][n] = str(urdf_path)

    layers: list[tuple[str, Mapping[str, Any]]] = []
    if yaml_path is not None:
        try:
            data = yaml.safe_load(Path(yaml_path).read_text())
        except (OSError, yaml.YAMLError) as e:
            raise ValueError(f"{yaml_path}: cannot read limits YAML ({_one_line(e)})") from None
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ValueError(f"{yaml_path}: expected a mapping of {', '.join(KINDS)}")
        layers.append((str(yaml_path), data))
    if overrides:
        layers.append(("overrides", overrides))
    for where, layer in layers:
        for kind, value in layer.items():
            if kind not in KINDS:
                raise ValueError(f"{where}: unknown key {kind!r} (expected {', '.join(KINDS)})")
            for n, v in _section(value, kind, names, where, known).items():
                values[kind][n] = v
                sources[kind][n] = where

    out, unbounded = {}, []
    for kind in KINDS:
        row = []
        for n in names:
            if n not in values[kind]:
                if missing == "error":
                    first, second = (urdf_path, yaml_path) if kind == "velocity" else (
                        yaml_path, urdf_path)
                    where = first if first is not None else second
                    where = where if where is not None else "overrides"
                    raise ValueError(f"{where}: {kind}.{n}: no {kind} limit for joint {n!r} "
                                     "(give one, or load with missing='unbounded')")
                unbounded.append(f"{kind}:{n}")
                row.append(math.inf)
            else:
                row.append(values[kind][n])
        out[kind] = jnp.asarray(np.asarray(row), dtype=jnp.result_type(float))
    return JointLimits(**out, joint_names=names, unbounded=tuple(unbounded))


def _one_line(error: Exception) -> str:
    """An exception's message on one line."""
    return " ".join(str(error).split())
