"""``TimingSpec``: the static description of how ``solve`` times its result.

``solve(..., timing=TimingSpec.from_limits(limits, dt=0.01))`` ends with
``time_parameterize`` of the returned trajectory inside the same compiled call, so
``Result.timed`` holds the timed samples. The spec is hashable (limits as tuples of
floats), so it is a static option of ``jax.jit`` like ``num_waypoints``; research code that
wants traced limits calls ``chomp_jax.time_parameterize`` directly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax.timing.limits import JointLimits
from chomp_jax.timing.parameterize import TimedTrajectory, time_parameterize


def _floats(name: str, values: Sequence[float]) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not out:
        raise ValueError(f"timing.{name}: expected one value per joint, got none")
    bad = [v for v in out if math.isnan(v) or v <= 0]
    if bad:
        raise ValueError(f"timing.{name}: limits must be positive (inf: unbounded), got {bad[0]}")
    return out


@dataclass(frozen=True)
class TimingSpec:
    """Limits and sampling of the time parameterization ``solve`` appends (static, hashable).

    Attributes:
      velocity: per-joint velocity limits (``inf``: unbounded).
      acceleration: per-joint acceleration limits.
      jerk: per-joint jerk limits (``inf``: no jerk limit).
      dt: control period in seconds (default 0.01; 0.001 works).
      max_duration: seconds of samples kept; a longer motion is timed, truncated and marked
        ``too_long`` (``TimedTrajectory.status``).
      grid: TOPP grid intervals per spline segment (``time_parameterize``).
      margin: verified peaks are scaled to at most (1 − margin) of each limit.
      joint_names: joint names for exports (may be empty).
      unbounded: ``"kind:joint"`` limits that no source gave (``JointLimits.unbounded``).
    """

    velocity: tuple[float, ...]
    acceleration: tuple[float, ...]
    jerk: tuple[float, ...]
    dt: float = 0.01
    max_duration: float = 10.0
    grid: int = 32
    margin: float = 1e-3
    joint_names: tuple[str, ...] = field(default=())
    unbounded: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        for name in ("velocity", "acceleration", "jerk"):
            object.__setattr__(self, name, _floats(name, getattr(self, name)))
        dof = len(self.velocity)
        if len(self.acceleration) != dof or len(self.jerk) != dof:
            raise ValueError(f"timing: velocity, acceleration and jerk need the same number of "
                             f"joints, got {dof}, {len(self.acceleration)}, {len(self.jerk)}")
        if self.joint_names and len(self.joint_names) != dof:
            raise ValueError(f"timing.joint_names: {len(self.joint_names)} names for "
                             f"{dof} joints")
        if not (isinstance(self.dt, int | float) and 0 < self.dt < math.inf):
            raise ValueError(f"timing.dt: expected a positive number of seconds, got {self.dt!r}")
        if not (isinstance(self.max_duration, int | float)
                and self.dt <= self.max_duration < math.inf):
            raise ValueError(f"timing.max_duration: expected a number of seconds >= dt, got "
                             f"{self.max_duration!r}")
        if not (isinstance(self.grid, int) and self.grid >= 1):
            raise ValueError(f"timing.grid: expected an integer >= 1, got {self.grid!r}")
        if not (isinstance(self.margin, int | float) and 0 <= self.margin < 1):
            raise ValueError(f"timing.margin: expected a number in [0, 1), got {self.margin!r}")

    @classmethod
    def from_limits(cls, limits: JointLimits, **options: Any) -> TimingSpec:
        """A spec from concrete ``JointLimits`` (names and unbounded entries kept).

        Args:
          limits: ``JointLimits`` of concrete arrays.
          **options: ``dt``, ``max_duration``, ``grid``, ``margin``.
        """
        return cls(velocity=tuple(np.asarray(limits.velocity, float).tolist()),
                   acceleration=tuple(np.asarray(limits.acceleration, float).tolist()),
                   jerk=tuple(np.asarray(limits.jerk, float).tolist()),
                   joint_names=tuple(limits.joint_names), unbounded=tuple(limits.unbounded),
                   **options)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.velocity)

    @property
    def num_samples(self) -> int:
        """Samples per timed trajectory, round(max_duration / dt) + 1."""
        return int(round(self.max_duration / self.dt)) + 1

    def limits(self, dtype: Any = None) -> JointLimits:
        """The limits as a ``JointLimits`` of arrays of ``dtype`` (default float dtype)."""
        dtype = jnp.result_type(float) if dtype is None else dtype
        arr = [jnp.asarray(np.asarray(v), dtype)
               for v in (self.velocity, self.acceleration, self.jerk)]
        return JointLimits(*arr, joint_names=self.joint_names, unbounded=self.unbounded)

    def apply(self, trajectory: jax.Array) -> TimedTrajectory:
        """``time_parameterize`` one (T, dof) trajectory under this spec (traceable)."""
        return time_parameterize(trajectory, self.limits(trajectory.dtype), self.dt,
                                 num_samples=self.num_samples, grid=self.grid,
                                 margin=self.margin)
