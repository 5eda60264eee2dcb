"""Batched and swept solving: compiled once, called in chunks, sharded over devices.

``solve_batched`` solves N problems with one planner; ``solve_sweep`` solves them with C
planner combinations (a hyperparameter grid). Both compile one executable on the first
chunk, pad the last chunk by repeating its last member so it reuses that executable, shard
the batch axis over every JAX device (``runtime.parallel``) and return host arrays with the
wall time of every call.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from chomp_jax import _xla
from chomp_jax.collision import get_backend
from chomp_jax.problems.problem import problem_axes
from chomp_jax.runtime import parallel
from chomp_jax.runtime.problem_set import ProblemSet
from chomp_jax.solver import solve


def batched_solve_fn(opts: dict[str, Any]) -> Callable[..., Any]:
    """``f(problems, planner, keys) -> Result`` vmapped over problems and keys (not jitted).

    A batch of one problem is solved unbatched (and given its leading axis back): under
    ``jax.vmap`` a ``lax.cond`` with a per-member predicate runs both branches, so the
    global seeding stage of ``seeding="auto"`` would run in every block.

    Args:
      opts: static keyword options of ``solve``.
    """

    def one(problem: Any, planner: Any, key: Any) -> Any:
        return solve(problem, planner, key, **opts)

    def fn(problems: Any, planner: Any, keys: Any) -> Any:
        if keys.shape[0] == 1:
            single = replace(problems, world=jax.tree.map(lambda x: x[0], problems.world),
                             start=problems.start[0],
                             goal=jax.tree.map(lambda x: x[0], problems.goal))
            return jax.tree.map(lambda x: x[None], one(single, planner, keys[0]))
        return jax.vmap(one, in_axes=(problem_axes(problems), None, 0))(problems, planner, keys)

    return fn


def sweep_solve_fn(opts: dict[str, Any]) -> Callable[..., Any]:
    """``f(problems, planners, keys) -> Result`` with a leading combination axis on planners.

    The outputs have shape (C, N, ...): C combinations by N problems.
    """
    inner = batched_solve_fn(opts)

    def fn(problems: Any, planners: Any, keys: Any) -> Any:
        return jax.vmap(lambda pl: inner(problems, pl, keys))(planners)

    return fn


def _host_float(x: Any) -> np.ndarray:
    arr = np.asarray(x)
    return arr.astype(jnp.result_type(float)) if arr.dtype.kind == "f" else arr


def stack_planners(planners: Sequence[Any]) -> Any:
    """Stack planner pytrees (same class and static fields) along a new leading axis (host)."""
    return jax.tree.map(lambda *xs: _host_float([np.asarray(x) for x in xs]), *planners)


def planner_arrays(planner: Any) -> Any:
    """Cast a planner's float leaves to host arrays of the default float dtype."""
    return jax.tree.map(_host_float, planner)


@dataclass
class BatchedResult:
    """Host results of a batched solve.

    Attributes:
      result: ``Result`` of NumPy arrays with a leading axis N (or (C, N) for a sweep).
      solve_time_s: (N,) per-problem wall time: the wall time of its compiled call divided by
        the real members of that call (or (C,) per combination for a sweep).
      call_times_s: wall time of every compiled call.
      compile_time_s: lowering + compilation time.
      call_size: members per compiled call (after padding).
      num_devices: devices the outputs of a call were spread over.
    """

    result: Any
    solve_time_s: Any
    call_times_s: list[float]
    compile_time_s: float
    call_size: int
    num_devices: int = 1


def _num_devices(tree: Any) -> int:
    leaf = jax.tree.leaves(tree)[0]
    sharding = getattr(leaf, "sharding", None)
    return len(sharding.device_set) if sharding is not None else 1


def _concat(parts: Sequence[Any], axis: int = 0) -> Any:
    return jax.tree.map(lambda *xs: np.concatenate(xs, axis=axis), *parts)


def _place_problems(chunk: Any, mesh: Any, batched: bool) -> Any:
    put = parallel.shard_leading if batched else parallel.replicate
    return replace(chunk, robot=parallel.replicate(chunk.robot, mesh),
                   world=put(chunk.world, mesh), start=put(chunk.start, mesh),
                   goal=put(chunk.goal, mesh))


@dataclass
class Chunk:
    """One finished compiled call, handed to ``on_chunk`` as soon as it returns.

    Attributes:
      start: index of its first item (problem, or combination for a sweep).
      result: ``Result`` of host arrays for its ``real`` items (padding dropped).
      call_time_s: wall time of the call.
      call_size: items per call (padding included).
    """

    start: int
    result: Any
    call_time_s: float
    call_size: int

    @property
    def real(self) -> int:
        """Number of items of the chunk (not padding)."""
        return int(np.shape(jax.tree.leaves(self.result)[0])[0])


def _run_chunks(fn: Any, args: Callable[[int], tuple[Any, Any, Any, int]], total: int,
                size: int, progress: Any, warmup: bool,
                on_chunk: Callable[[Chunk], None] | None = None) -> BatchedResult:
    """Compile ``fn`` once on the first chunk, then time every chunk of ``size`` items.

    Args:
      fn: jitted ``f(problems, planner, keys)``.
      args: ``args(start) -> (problems, planner, keys, real)`` for the chunk at ``start``
        (``real`` items of it are not padding).
      total: number of items.
      size: items per chunk.
      progress: optional object with ``update(n)``; advanced by one per chunk.
      warmup: run the first chunk once, untimed, before timing.
      on_chunk: optional ``f(Chunk)`` called after every call (results streamed out).

    Returns:
      ``BatchedResult`` over the ``total`` items.
    """
    first = args(0)
    t0 = time.perf_counter()
    compiled = fn.lower(*first[:3]).compile()
    compile_time = time.perf_counter() - t0
    if warmup:
        jax.block_until_ready(compiled(*first[:3]))
    parts, times, per, spread = [], [], np.zeros(total), 1
    for start in range(0, total, size):
        a, b, k, real = first if start == 0 else args(start)
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(a, b, k))
        dt = time.perf_counter() - t0
        times.append(dt)
        per[start:start + real] = dt / real
        spread = max(spread, _num_devices(out))
        parts.append(jax.tree.map(lambda x, r=real: np.asarray(x)[:r], out))
        if on_chunk is not None:
            on_chunk(Chunk(start, parts[-1], dt, size))
        if progress is not None:
            progress.update(1)
    return BatchedResult(_concat(parts), per, times, compile_time, size, spread)


def _needs_mjx(problems: ProblemSet, opts: dict[str, Any], mjx: bool | None) -> bool:
    if mjx is not None:
        return mjx
    return _xla.uses_mjx(problems.stacked, get_backend(opts.get("backend", "spheres")).name)


def num_calls(n: int, batch_size: int, mesh: Any = None) -> int:
    """Compiled calls ``solve_batched`` makes for ``n`` items in chunks of ``batch_size``."""
    mesh = parallel.device_mesh() if mesh is None else mesh
    size = parallel.padded_size(min(batch_size or n, n), mesh)
    return -(-n // size)


def solve_batched(problems: ProblemSet, planner: Any, keys: Any, opts: dict[str, Any], *,
                  batch_size: int = 0, mesh: Any = None, mjx: bool | None = None,
                  progress: Any = None, warmup: bool = False,
                  on_chunk: Callable[[Chunk], None] | None = None) -> BatchedResult:
    """Solve N problems with one planner in compiled calls of ``batch_size`` problems.

    The problem axis of every call is sharded over the mesh's devices; the call size is
    rounded up to a multiple of the device count and the last call is padded with repeats
    of its last problem, so every call reuses the one compiled executable.

    Args:
      problems: the ``ProblemSet`` (N problems).
      planner: a planner (unbatched).
      keys: (N, 2) uint32 PRNG keys, one per problem (``problem_keys``).
      opts: static keyword options of ``solve``.
      batch_size: problems per call (0: all N).
      mesh: ``jax.sharding.Mesh`` (None: ``parallel.device_mesh()``).
      mjx: compile with the MJX-friendly XLA:CPU options (None: when the robot or the
        backend runs MJX, ``chomp_jax._xla.uses_mjx``).
      progress: optional object with ``update(n)``; advanced by one per call.
      warmup: run the first call once, untimed, before the timed calls (the first call of
        an executable carries a one-off overhead).
      on_chunk: optional ``f(Chunk)`` called with the host results of every call as soon
        as it returns (``Chunk.start`` indexes ``problems``), so a caller can stream them.

    Returns:
      ``BatchedResult`` with a ``Result`` of (N, ...) host arrays.
    """
    mesh = parallel.device_mesh() if mesh is None else mesh
    n = len(problems)
    size = parallel.padded_size(min(batch_size or n, n), mesh)
    fn = _xla.cpu_jit(batched_solve_fn(opts), mjx=_needs_mjx(problems, opts, mjx))
    planner = parallel.replicate(planner_arrays(planner), mesh)

    def args(start: int) -> tuple[Any, Any, Any, int]:
        real = min(size, n - start)
        idx = np.minimum(np.arange(start, start + size), start + real - 1)
        chunk = _place_problems(problems.take(idx), mesh, batched=True)
        return chunk, planner, parallel.shard_leading(keys[idx], mesh), real

    return _run_chunks(fn, args, n, size, progress, warmup, on_chunk)


def solve_sweep(problems: ProblemSet, planners: Sequence[Any], keys: Any,
                opts: dict[str, Any], *, chunk_size: int = 64, mesh: Any = None,
                mjx: bool | None = None, progress: Any = None, warmup: bool = False
                ) -> BatchedResult:
    """Solve every problem with every planner combination: one compile for the whole grid.

    The combination axis is chunked by ``chunk_size`` (rounded up to a multiple of the device
    count and sharded over the devices); the last chunk is padded with repeats of its last
    combination. Every problem of every combination uses its own key from ``keys``, so a
    combination's results equal a single solve of that planner with the same keys.

    Args:
      problems: the ``ProblemSet`` (N problems).
      planners: C planners of one class with the same static fields.
      keys: (N, 2) PRNG keys, one per problem.
      opts: static keyword options of ``solve``.
      chunk_size: combinations per compiled call.
      mesh: ``jax.sharding.Mesh`` (None: every device).
      mjx: as in ``solve_batched``.
      progress: optional object with ``update(n)``; advanced by one per call.
      warmup: run the first call once, untimed, before the timed calls.

    Returns:
      ``BatchedResult`` with a ``Result`` of (C, N, ...) host arrays; ``solve_time_s`` is
      (C,), each combination's share of its call.
    """
    mesh = parallel.device_mesh() if mesh is None else mesh
    c = len(planners)
    size = parallel.padded_size(min(chunk_size, c), mesh)
    fn = _xla.cpu_jit(sweep_solve_fn(opts), mjx=_needs_mjx(problems, opts, mjx))
    stacked = stack_planners(planners)
    probs = _place_problems(problems.take(np.arange(len(problems))), mesh, batched=False)
    keys = parallel.replicate(keys, mesh)

    def args(start: int) -> tuple[Any, Any, Any, int]:
        real = min(size, c - start)
        idx = np.minimum(np.arange(start, start + size), start + real - 1)
        pl = parallel.shard_leading(jax.tree.map(lambda x: x[idx], stacked), mesh)
        return probs, pl, keys, real

    return _run_chunks(fn, args, c, size, progress, warmup)
