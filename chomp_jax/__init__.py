"""chomp_jax: batched CHOMP and STOMP trajectory optimization in JAX.

The public API is flat; see the README for a tour.
"""

# Must run before JAX creates its CPU backend: sets the XLA:CPU options of chomp_jax._xla.
from chomp_jax import _xla  # noqa: F401, I001
from chomp_jax.goals.ik import IKResult, IKStatus, ik
from chomp_jax.goals.kinds import GOAL_KINDS, JointGoalSet, goal_kind
from chomp_jax.goals.plan import PosePlanResult, PoseStatus, plan_to_pose
from chomp_jax.goals.pose import PoseGoal, pose_error, pose_goal_from_q
from chomp_jax.planners.chomp import Chomp, chomp_optax_chain
from chomp_jax.planners.grid import hyper_grid
from chomp_jax.planners.base import PlanContext, Planner
from chomp_jax.planners.optax_transform import covariant_preconditioner, scale_to_max_abs
from chomp_jax.planners.stomp import Stomp
from chomp_jax.problems.problem import Problem, problem_axes, stack_problems
from chomp_jax.robots.base import ENDPOINT_LIMIT_TOLERANCE, Robot
from chomp_jax.robots.frames import link_names, link_pose, link_poses
from chomp_jax.robots.planar import planar_arm
from chomp_jax.robots.point import point_robot
from chomp_jax.terms import CostTerm
from chomp_jax.solver import (
    STATUS_NAMES,
    Check,
    DiffResult,
    Result,
    Status,
    Stepper,
    fine_check,
    jit_solve,
    make_seeds,
    no_autodiff,
    plan_context,
    solve,
    solve_differentiable,
    solve_stepper,
    status_message,
    status_name,
    validate_inputs,
    validate_terms,
)
from chomp_jax.timing import (
    JointLimits,
    TimedTrajectory,
    TimingSpec,
    load_limits,
    spline_points,
    time_parameterize,
)

__all__ = [
    "ENDPOINT_LIMIT_TOLERANCE",
    "GOAL_KINDS",
    "STATUS_NAMES",
    "Check",
    "Chomp",
    "CostTerm",
    "DiffResult",
    "IKResult",
    "IKStatus",
    "JointGoalSet",
    "JointLimits",
    "PlanContext",
    "Planner",
    "PoseGoal",
    "PosePlanResult",
    "PoseStatus",
    "Problem",
    "Result",
    "Robot",
    "Status",
    "Stepper",
    "Stomp",
    "TimedTrajectory",
    "TimingSpec",
    "chomp_optax_chain",
    "covariant_preconditioner",
    "fine_check",
    "hyper_grid",
    "goal_kind",
    "ik",
    "jit_solve",
    "link_names",
    "link_pose",
    "link_poses",
    "load_limits",
    "make_seeds",
    "no_autodiff",
    "plan_context",
    "plan_to_pose",
    "planar_arm",
    "point_robot",
    "pose_error",
    "pose_goal_from_q",
    "problem_axes",
    "scale_to_max_abs",
    "solve",
    "solve_differentiable",
    "solve_stepper",
    "spline_points",
    "stack_problems",
    "status_message",
    "status_name",
    "time_parameterize",
    "validate_inputs",
    "validate_terms",
]
