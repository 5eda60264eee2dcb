"""The runtime: problem sets, batched and swept solving, sharding, compile cache.

Everything the CLI, experiments and benchmarks need to run many solves; nothing here
parses configs or writes reports (that is ``chomp_jax.app``).
"""

from chomp_jax._xla import compiler_options, cpu_jit
from chomp_jax.runtime.analysis import arm_centers, waypoint_clearance
from chomp_jax.runtime.batched import (
    BatchedResult,
    Chunk,
    batched_solve_fn,
    num_calls,
    planner_arrays,
    solve_batched,
    solve_sweep,
    stack_planners,
    sweep_solve_fn,
)
from chomp_jax.runtime.cache import enable_persistent_cache
from chomp_jax.runtime.parallel import device_mesh
from chomp_jax.runtime.problem_set import ProblemSet, problem_keys

__all__ = [
    "BatchedResult",
    "Chunk",
    "ProblemSet",
    "arm_centers",
    "batched_solve_fn",
    "compiler_options",
    "cpu_jit",
    "device_mesh",
    "enable_persistent_cache",
    "num_calls",
    "planner_arrays",
    "problem_keys",
    "solve_batched",
    "solve_sweep",
    "stack_planners",
    "sweep_solve_fn",
    "waypoint_clearance",
]
