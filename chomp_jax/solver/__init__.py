"""The solve: seeds, the planner-agnostic loop, the fine check, statuses and validation."""

from chomp_jax.solver.check import Check, fine_check
from chomp_jax.solver.differentiable import DiffResult, no_autodiff, solve_differentiable
from chomp_jax.solver.result import Result
from chomp_jax.solver.seeds import make_seeds
from chomp_jax.solver.solve import (
    Loop,
    LoopState,
    Stepper,
    build_loop,
    jit_solve,
    plan_context,
    solve,
    solve_stepper,
)
from chomp_jax.solver.status import STATUS_NAMES, Status, status_message, status_name
from chomp_jax.solver.validate import validate_inputs, validate_terms

__all__ = [
    "STATUS_NAMES",
    "Check",
    "DiffResult",
    "Loop",
    "LoopState",
    "Result",
    "Status",
    "Stepper",
    "build_loop",
    "fine_check",
    "jit_solve",
    "make_seeds",
    "no_autodiff",
    "plan_context",
    "solve",
    "solve_differentiable",
    "solve_stepper",
    "status_message",
    "status_name",
    "validate_inputs",
    "validate_terms",
]
