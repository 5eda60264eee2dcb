"""A work queue of (planner, problem) items solved in fixed-width batches.

``solve_items`` solves M items, each a (planner combination, problem) pair, with one of
three engines that give the same per-item results (each item uses its problem's own key,
so an item equals ``chomp_jax.solve(problem, planner, key)``):

- ``"queue"``: a jitted, vmapped batch of ``width`` lanes stepped one block at a time
  (``chomp_jax.solve_stepper``). After every block the lanes whose member stopped are
  refilled with the next items (a ``where`` of freshly initialised states into those
  lanes), so the batch never waits for its slowest member. Stopped states are gathered on
  the host and finished ``width`` at a time.
- ``"vmap"``: one compiled, vmapped ``solve`` over ``width`` items per call; a call runs
  until its slowest member stops (no refilling).
- ``"loop"``: a Python loop over one compiled, unbatched ``solve``.

Every engine compiles its functions once (the last batch is padded with repeats of its last
item). Per-item wall time (``ItemsResult.time_s``):

- ``"queue"``: the item's share of every compiled call it took part in: each block call's
  wall time divided by ``width`` for every block the item spent in a lane, plus its share
  of the init and finish calls of its batch (so the item times add up to the engine's
  wall time, apart from host bookkeeping and the idle lanes of the last blocks).
- ``"vmap"``: the wall time of its call divided by the real items of the call.
- ``"loop"``: the wall time of its own call.

Goal sets and pose goals (several solves per problem, ``chomp_jax.solver.goal_set``) are
not steppable: ``"queue"`` falls back to ``"vmap"`` for them (``ItemsResult.engine``).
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
from chomp_jax.goals.kinds import goal_kind
from chomp_jax.problems.problem import problem_axes
from chomp_jax.runtime.batched import planner_arrays, stack_planners
from chomp_jax.runtime.problem_set import ProblemSet
from chomp_jax.solver import solve
from chomp_jax.solver.solve import solve_stepper

ENGINES = ("queue", "vmap", "loop")
"""Values of ``solve_items(..., engine=...)``."""

_GOAL_SET_OPTIONS = ("num_goals", "goal_strategy", "ik_options")


@dataclass
class ItemsResult:
    """Host results of ``solve_items``, in item order.

    Attributes:
      result: ``Result`` of NumPy arrays with a leading axis M.
      time_s: (M,) per-item wall time (how it is charged: the module docstring).
      blocks: (M,) blocks each item ran (``"queue"``); its iterations rounded up to whole
        blocks of ``check_every`` for the other engines.
      compile_time_s: lowering + compilation time of the engine's functions.
      wall_time_s: wall time of the solving after compilation.
      calls: compiled calls made (block calls for ``"queue"``).
      engine: the engine that ran (``"vmap"`` where ``"queue"`` cannot step the goals).
      width: lanes (items per compiled call; 1 for ``"loop"``).
    """

    result: Any
    time_s: np.ndarray
    blocks: np.ndarray
    compile_time_s: float
    wall_time_s: float
    calls: int
    engine: str
    width: int


def _needs_mjx(problems: ProblemSet, opts: dict[str, Any]) -> bool:
    return _xla.uses_mjx(problems.stacked, get_backend(opts.get("backend", "spheres")).name)


def _tree_take(tree: Any, idx: np.ndarray) -> Any:
    return jax.tree.map(lambda x: np.asarray(x)[idx], tree)


def _lanes(problems: ProblemSet, planners: Any, keys: np.ndarray, items: np.ndarray,
           which: np.ndarray) -> tuple[Any, Any, Any]:
    """The stacked (problem, planner, key) inputs of the items ``which`` (host arrays)."""
    sel = items[which]
    return (problems.take(sel[:, 1]), _tree_take(planners, sel[:, 0]),
            np.asarray(keys)[sel[:, 1]])


def _padded(which: np.ndarray, width: int) -> np.ndarray:
    return np.concatenate([which, np.repeat(which[-1:], width - which.size)])


def _assign(result: dict[str, Any], part: Any, dest: np.ndarray, n: int) -> None:
    """Write ``part``'s first ``len(dest)`` members at item positions ``dest``."""
    flat = jax.tree_util.tree_flatten_with_path(part)[0]
    for path, leaf in flat:
        arr = np.asarray(leaf)
        key = jax.tree_util.keystr(path)
        if key not in result:
            result[key] = np.zeros((n, *arr.shape[1:]), arr.dtype)
        result[key][dest] = arr[:dest.size]


def _unflatten(template: Any, result: dict[str, Any]) -> Any:
    paths, treedef = jax.tree_util.tree_flatten_with_path(template)
    return jax.tree_util.tree_unflatten(
        treedef, [result[jax.tree_util.keystr(p)] for p, _ in paths])


def _iteration_blocks(result: Any, opts: dict[str, Any]) -> np.ndarray:
    every = int(opts.get("check_every", 10))
    return -(-np.asarray(result.iterations, dtype=np.int64) // every)


def _signature(tree: Any) -> str:
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    return str(treedef) + str([(np.shape(x), np.asarray(x).dtype.str) for x in leaves])


class Engine:
    """Compiled solving of (planner, problem) items, kept across calls.

    The functions compile on the first ``run`` for the shapes of its inputs (problems of a
    ``ProblemSet``, planners of one class and static fields) and are reused by every later
    ``run`` with inputs of the same shapes: a sweep worker keeps one ``Engine`` per static
    combination and solves all its tasks with it.

    Args:
      opts: static keyword options of ``solve``.
      engine: ``"queue"`` (lanes refilled), ``"vmap"`` or ``"loop"`` (module docstring).
      width: lanes of the batch (``"queue"``, ``"vmap"``): every call has this many, the
        last padded with repeats.
      mjx: compile with the MJX-friendly XLA:CPU options (None: from the first problems, as
        ``solve_batched``).

    Attributes:
      compile_time_s: lowering + compilation time so far, with one untimed warm-up call of
        every compiled function.
      compiles: how many times the engine's functions were compiled (one per input shape).
    """

    def __init__(self, opts: dict[str, Any], *, engine: str = "queue", width: int = 16,
                 mjx: bool | None = None):
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        if int(width) < 1:
            raise ValueError(f"width must be >= 1, got {width}")
        self.opts = dict(opts)
        self.engine = engine
        self.width = 1 if engine == "loop" else int(width)
        self.mjx = mjx
        self.compile_time_s = 0.0
        self.compiles = 0
        self._compiled: dict[str, Any] = {}

    def _get(self, kind: str, build: Callable[[], Any], *example: Any,
             warm: Callable[[Any], Any] | None = None) -> Any:
        key = kind + _signature(example)
        if key not in self._compiled:
            t0 = time.perf_counter()
            compiled = build()
            if warm is not None:
                # The first call of an executable carries a one-off overhead: paid here,
                # untimed, so that no item's time holds it.
                jax.block_until_ready(warm(compiled))
            self._compiled[key] = compiled
            self.compile_time_s += time.perf_counter() - t0
            self.compiles += 1
        return self._compiled[key]

    def run(self, problems: ProblemSet, planners: Sequence[Any], items: Any, keys: Any,
            on_done: Callable[[np.ndarray, Any, np.ndarray], None] | None = None
            ) -> ItemsResult:
        """Solve M items (see ``solve_items`` for the arguments)."""
        items = np.asarray(items, dtype=np.int64).reshape(-1, 2)
        m = items.shape[0]
        if m == 0:
            raise ValueError("solve_items needs at least one item")
        if items.min() < 0 or items[:, 0].max() >= len(planners) or \
                items[:, 1].max() >= len(problems):
            raise ValueError("an item's planner or problem index is out of range")
        if self.mjx is None:
            self.mjx = _needs_mjx(problems, self.opts)
        stacked = stack_planners([planner_arrays(p) for p in planners])
        engine = self.engine
        if engine == "queue" and goal_kind(problems.stacked.goal) != "joint":
            engine = "vmap"
        run = {"queue": _run_queue, "vmap": _run_vmap, "loop": _run_loop}[engine]
        before = self.compile_time_s
        out = run(self, problems, stacked, items, np.asarray(keys), self.opts,
                  self.width if engine != "loop" else 1, self.mjx, on_done)
        out.compile_time_s = self.compile_time_s - before
        return out


def solve_items(problems: ProblemSet, planners: Sequence[Any], items: Any, keys: Any,
                opts: dict[str, Any], *, engine: str = "queue", width: int = 16,
                mjx: bool | None = None,
                on_done: Callable[[np.ndarray, Any, np.ndarray], None] | None = None
                ) -> ItemsResult:
    """Solve M (planner, problem) items with one compiled engine (``Engine``, used once).

    Args:
      problems: the ``ProblemSet`` (N problems).
      planners: C planners of one class with the same static fields (the combinations).
      items: (M, 2) ints: planner index, problem index of every item.
      keys: (N, 2) PRNG keys, one per problem (``problem_keys``): item (c, j) uses
        ``keys[j]``.
      opts: static keyword options of ``solve``.
      engine: ``"queue"`` (lanes refilled), ``"vmap"`` or ``"loop"`` (module docstring).
      width: lanes of the batch (``"queue"``, ``"vmap"``); at most M are used.
      mjx: compile with the MJX-friendly XLA:CPU options (None: as ``solve_batched``).
      on_done: optional ``f(item_positions, result_part, time_s)`` called as items finish
        (``result_part`` a ``Result`` of host arrays, one member per position), so a
        caller can stream them.

    Returns:
      ``ItemsResult`` in item order.

    Raises:
      ValueError: an unknown engine, an empty item list or an index out of range.
    """
    m = np.asarray(items).reshape(-1, 2).shape[0]
    eng = Engine(opts, engine=engine, width=max(1, min(int(width), m)), mjx=mjx)
    return eng.run(problems, planners, items, keys, on_done)


def _run_loop(eng, problems, stacked, items, keys, opts, width, mjx, on_done) -> ItemsResult:
    fn = _xla.cpu_jit(lambda p, pl, k: solve(p, pl, k, **opts), mjx=mjx)
    m = items.shape[0]

    def args(i: int) -> tuple[Any, Any, Any]:
        c, j = items[i]
        p = problems.take(np.asarray([j]))
        p = replace(p, world=jax.tree.map(lambda x: x[0], p.world), start=p.start[0],
                    goal=jax.tree.map(lambda x: x[0], p.goal))
        return p, jax.tree.map(lambda x: x[c], stacked), keys[j]

    first = args(0)
    compiled = eng._get("loop", lambda: fn.lower(*first).compile(), *first,
                        warm=lambda c: c(*first))
    out: dict[str, Any] = {}
    times = np.zeros(m)
    template = None
    t_start = time.perf_counter()
    for i in range(m):
        a = args(i)
        t0 = time.perf_counter()
        res = jax.block_until_ready(compiled(*a))
        times[i] = time.perf_counter() - t0
        part = jax.tree.map(lambda x: np.asarray(x)[None], res)
        template = part
        _assign(out, part, np.asarray([i]), m)
        if on_done is not None:
            on_done(np.asarray([i]), part, times[i:i + 1])
    result = _unflatten(template, out)
    return ItemsResult(result, times, _iteration_blocks(result, opts), 0.0,
                       time.perf_counter() - t_start, m, "loop", 1)


def _run_vmap(eng, problems, stacked, items, keys, opts, width, mjx, on_done) -> ItemsResult:
    m = items.shape[0]
    first = _lanes(problems, stacked, keys, items, _padded(np.arange(min(width, m)), width))
    axes = problem_axes(first[0])
    fn = _xla.cpu_jit(jax.vmap(lambda p, pl, k: solve(p, pl, k, **opts),
                               in_axes=(axes, 0, 0)), mjx=mjx)
    compiled = eng._get("vmap", lambda: fn.lower(*first).compile(), *first,
                        warm=lambda c: c(*first))
    out: dict[str, Any] = {}
    times = np.zeros(m)
    template, calls = None, 0
    t_start = time.perf_counter()
    for start in range(0, m, width):
        which = np.arange(start, min(start + width, m))
        a = first if start == 0 else _lanes(problems, stacked, keys, items,
                                            _padded(which, width))
        t0 = time.perf_counter()
        res = jax.block_until_ready(compiled(*a))
        dt = time.perf_counter() - t0
        calls += 1
        times[which] = dt / which.size
        part = jax.tree.map(lambda x, n=which.size: np.asarray(x)[:n], res)
        template = part
        _assign(out, part, which, m)
        if on_done is not None:
            on_done(which, part, times[which])
    result = _unflatten(template, out)
    return ItemsResult(result, times, _iteration_blocks(result, opts), 0.0,
                       time.perf_counter() - t_start, calls, "vmap", width)


def _run_queue(eng, problems, stacked, items, keys, opts, width, mjx, on_done) -> ItemsResult:
    m = items.shape[0]
    stepper = solve_stepper(**{k: v for k, v in opts.items() if k not in _GOAL_SET_OPTIONS})
    first = np.arange(min(width, m))
    lane_in = _lanes(problems, stacked, keys, items, _padded(first, width))
    axes = (problem_axes(lane_in[0]), 0, 0)

    def step(p, pl, k, s):
        s = jax.vmap(stepper.advance, in_axes=(*axes, 0))(p, pl, k, s)
        return s, jax.vmap(stepper.running, in_axes=(*axes, 0))(p, pl, k, s)

    def refill(mask, fresh, s):
        return jax.tree.map(
            lambda a, b: jnp.where(mask.reshape((-1,) + (1,) * (a.ndim - 1)), a, b), fresh, s)

    init_vm = jax.vmap(stepper.init, in_axes=axes)
    init_fn = _xla.cpu_jit(init_vm, mjx=mjx)
    step_fn = _xla.cpu_jit(step, mjx=mjx)
    finish_fn = _xla.cpu_jit(jax.vmap(stepper.finish, in_axes=(*axes, 0)), mjx=mjx)
    refill_fn = _xla.cpu_jit(refill)

    def build() -> tuple[Any, Any, Any, Any]:
        state_shape = jax.eval_shape(init_vm, *lane_in)
        return (init_fn.lower(*lane_in).compile(),
                step_fn.lower(*lane_in, state_shape).compile(),
                finish_fn.lower(*lane_in, state_shape).compile(),
                refill_fn.lower(jax.ShapeDtypeStruct((width,), bool), state_shape,
                                state_shape).compile())

    def warm(fns: Any) -> Any:
        s0 = fns[0](*lane_in)
        s1, _ = fns[1](*lane_in, s0)
        return fns[2](*lane_in, s1), fns[3](np.zeros(width, bool), s0, s1)

    init_c, step_c, finish_c, refill_c = eng._get("queue", build, *lane_in, warm=warm)

    out: dict[str, Any] = {}
    times = np.zeros(m)
    blocks = np.zeros(m, dtype=np.int64)
    template = None
    calls = 0
    t_start = time.perf_counter()

    # Items initialised ahead, ``width`` at a time: host states, popped into lanes.
    ready: list[tuple[int, Any]] = []  # (item, host state of one item)
    next_item = 0

    def init_more() -> None:
        nonlocal next_item
        which = np.arange(next_item, min(next_item + width, m))
        next_item = which[-1] + 1
        t0 = time.perf_counter()
        st = jax.block_until_ready(init_c(*_lanes(problems, stacked, keys, items,
                                                  _padded(which, width))))
        times[which] += (time.perf_counter() - t0) / width
        host = jax.tree.map(np.asarray, st)
        ready.extend((int(i), jax.tree.map(lambda x, r=r: x[r], host))
                     for r, i in enumerate(which))

    stopped: list[tuple[int, Any]] = []  # (item, host state) waiting to be finished

    def finish_some(final: bool) -> None:
        nonlocal template
        while len(stopped) >= width or (final and stopped):
            batch, rest = stopped[:width], stopped[width:]
            stopped[:] = rest
            which = np.asarray([i for i, _ in batch])
            pad = _padded(np.arange(which.size), width)
            st = jax.tree.map(lambda *xs: np.stack(xs), *[batch[r][1] for r in pad])
            t0 = time.perf_counter()
            res = jax.block_until_ready(finish_c(*_lanes(problems, stacked, keys, items,
                                                         which[pad]), st))
            times[which] += (time.perf_counter() - t0) / width
            part = jax.tree.map(lambda x, n=which.size: np.asarray(x)[:n], res)
            template = part
            _assign(out, part, which, m)
            if on_done is not None:
                on_done(which, part, times[which])

    init_more()
    lane_item = np.full(width, -1, dtype=np.int64)
    take = [ready.pop(0) for _ in range(min(width, len(ready)))]
    lane_item[:len(take)] = [i for i, _ in take]
    state = jax.tree.map(lambda *xs: np.stack(xs),
                         *[take[min(r, len(take) - 1)][1] for r in range(width)])
    lane_pos = np.where(lane_item >= 0, lane_item, lane_item[0])
    lane_in = _lanes(problems, stacked, keys, items, lane_pos)
    while np.any(lane_item >= 0):
        t0 = time.perf_counter()
        state, running = step_c(*lane_in, state)
        running = np.asarray(jax.block_until_ready(running))
        dt = time.perf_counter() - t0
        calls += 1
        active = lane_item >= 0
        times[lane_item[active]] += dt / width
        blocks[lane_item[active]] += 1
        done = active & ~running
        if not np.any(done):
            continue
        host = jax.tree.map(np.asarray, state)
        lanes = np.flatnonzero(done)
        stopped.extend((int(lane_item[r]), jax.tree.map(lambda x, r=r: x[r], host))
                       for r in lanes)
        lane_item[lanes] = -1
        if next_item < m and len(ready) < lanes.size:
            init_more()
        fill = lanes[:len(ready)]
        if fill.size:
            fresh = [ready.pop(0) for _ in fill]
            lane_item[fill] = [i for i, _ in fresh]
            mask = np.zeros(width, bool)
            mask[fill] = True
            rows = np.zeros(width, dtype=np.int64)
            rows[fill] = np.arange(fill.size)
            fresh_tree = jax.tree.map(lambda *xs: np.stack(xs),
                                      *[fresh[rows[r]][1] for r in range(width)])
            state = refill_c(mask, fresh_tree, state)
            lane_pos = np.where(lane_item >= 0, lane_item, np.max(lane_item))
            lane_in = _lanes(problems, stacked, keys, items, lane_pos)
        finish_some(final=False)
    finish_some(final=True)
    result = _unflatten(template, out)
    return ItemsResult(result, times, blocks, 0.0, time.perf_counter() - t_start,
                       calls, "queue", width)
