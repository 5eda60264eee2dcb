"""Timed trajectories: joint limits, the spline through the waypoints, time parameterization.

``load_limits`` reads velocity limits from a URDF and acceleration/jerk limits from a YAML
file; ``spline_points`` samples the C² spline through a planner's waypoints (the curve the
fine check validates); ``time_parameterize`` times that curve under the limits at a control
period (TOPP + FIR jerk filter + verified time scaling), jitted and vmappable;
``TimingSpec`` is the static form ``solve(..., timing=...)`` takes to time its result;
``write_moveit_yaml`` / ``write_csv`` / ``write_npz`` export one timed trajectory.
"""

from chomp_jax.timing.export import (
    moveit_trajectory,
    read_csv,
    read_moveit_yaml,
    write_csv,
    write_moveit_yaml,
    write_npz,
)
from chomp_jax.timing.limits import JointLimits, joint_limits, load_limits, urdf_velocity_limits
from chomp_jax.timing.parameterize import (
    STATUS_NAMES,
    TimedTrajectory,
    path_grid,
    status_name,
    time_parameterize,
    valid_samples,
)
from chomp_jax.timing.spec import TimingSpec
from chomp_jax.timing.spline import (
    CubicSpline,
    fit_spline,
    spline_derivatives,
    spline_eval,
    spline_points,
)

__all__ = [
    "STATUS_NAMES",
    "CubicSpline",
    "JointLimits",
    "TimedTrajectory",
    "TimingSpec",
    "fit_spline",
    "joint_limits",
    "load_limits",
    "moveit_trajectory",
    "path_grid",
    "read_csv",
    "read_moveit_yaml",
    "spline_derivatives",
    "spline_eval",
    "spline_points",
    "status_name",
    "time_parameterize",
    "urdf_velocity_limits",
    "valid_samples",
    "write_csv",
    "write_moveit_yaml",
    "write_npz",
]
