"""A work queue of (planner, problem) items solved in fixed-width batches.

``solve_items`` solves M items, each a (planner combination, problem) pair, with one of
three engines that give the same per-item results (each item uses its problem's own key,
so an item equals ``chomp_jax.solve(problem, planner, key)``):

- ``"queue"``: a jitted, vmapped batch of ``width`` lanes stepped one block at a time
  (``chomp_jax.solve_stepper``). After every block the lanes whose member stopped are
  refilled with the next items (a ``where`` of freshly initialised states into those
  lanes), so the batch never waits for its slowest member. The global stage of
  ``seeding="auto"`` runs inside the block call on the lanes that need it only,
  ``global_lanes`` at a time (``_block_step``), not on every lane as a vmapped
  ``advance`` would. Lane inputs and states stay on the device: stopped lanes are copied
  into a buffer finished ``width`` at a time, and refilled from a batch of ``width`` items
  initialised ahead (copies by index, ``_move``).
- ``"vmap"``: one compiled, vmapped ``solve`` over ``width`` items per call; a call runs
  until its slowest member stops (no refilling).
- ``"loop"``: a Python loop over one compiled, unbatched ``solve``.

The queue saves the lane-blocks a vmapped batch spends waiting for its slowest member, but a
lane-block is only cheaper than an unbatched block where a block is small (per-call overhead
dominates, as on the 2-D examples). On a CPU, a block of a large problem (an arm with many
seeds and spheres) is already vectorised over its seeds, and a vmapped lane-block can cost
more than an unbatched block: there ``"loop"`` and ``"queue"`` at ``width=1`` (unbatched
blocks) are faster than wide batches.
``experiments/sweep_scale.py --widths`` measures the wall per block call at each width.

Every engine compiles its functions once (the last batch is padded with repeats of its last
item). Per-item wall time (``ItemsResult.time_s``):

- ``"queue"``: the item's share of every compiled call it took part in: each block call's
  wall time divided by ``width`` for every block the item spent in a lane, plus its share
  of the init and finish calls of its batch and of the copies into and out of its lane
  (so the item times add up to the engine's wall time, apart from host bookkeeping and the
  idle lanes of the last blocks).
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
from chomp_jax.solver.solve import CHECK_EVERY, solve_stepper

ENGINES = ("queue", "vmap", "loop")
"""Values of ``solve_items(..., engine=...)``."""

GLOBAL_LANES = 1
"""Default lanes of the ``"queue"`` engine's global stage: the lanes that need it in a block
run it this many at a time (``_block_step``). One: a vmapped global search runs until its
slowest member stops, so a group wider than one costs its slowest lane's search for every
member, and a lane that does not need the stage but fills a group costs a full search."""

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
    every = int(opts.get("check_every", CHECK_EVERY))
    return -(-np.asarray(result.iterations, dtype=np.int64) // every)


def _where_lanes(mask: jax.Array, a: Any, b: Any) -> Any:
    """Per lane, leaves of ``a`` where ``mask`` (W,) holds, else of ``b``."""
    return jax.tree.map(
        lambda x, y: jnp.where(mask.reshape((-1,) + (1,) * (x.ndim - 1)), x, y), a, b)


def _take_lanes(tree: Any, axes: Any, idx: jax.Array) -> Any:
    """Lanes ``idx`` of a vmapped argument (leaves of axis None are shared, kept whole)."""
    return jax.tree.map(lambda a, x: x if a is None else jax.tree.map(lambda y: y[idx], x),
                        axes, tree, is_leaf=lambda a: a is None)


def _block_step(stepper: Any, axes: tuple[Any, Any, Any], global_lanes: int) -> Callable:
    """One block of every running lane, the global stage on the lanes that need it only.

    ``step(problems, planners, keys, state, active) -> (state, running)`` over W lanes
    equals ``vmap(stepper.advance)`` followed by ``vmap(stepper.running)`` on the lanes
    where ``active`` (W,) holds (the others are left as they are), but
    where ``vmap(advance)`` would run the global stage (``Stepper.global_stage``: the
    global search, its path's fine check, the new seeds) for all W lanes whenever one lane
    needs it (a batched ``while_loop``'s body runs for every member), here it runs on
    ``global_lanes`` lanes at a time, gathered from those whose ``need`` holds, in a
    ``while_loop`` that ends when none is left: its cost is that of the lanes that need it.
    """
    vm = {name: jax.vmap(getattr(stepper, name), in_axes=(*axes, 0))
          for name in ("running", "begin", "end")}
    glob = jax.vmap(stepper.global_stage, in_axes=(*axes, 0))

    def step(p, pl, k, s, active):
        run = vm["running"](p, pl, k, s) & active
        begun, need = vm["begin"](p, pl, k, s)
        need = need & run

        def one_group(carry):
            s1, left = carry
            # The first ``global_lanes`` lanes that still need the stage (stable: lanes in
            # order; when fewer are left, lanes that do not need it fill the group and are
            # kept as they are).
            idx = jnp.argsort(~left, stable=True)[:global_lanes]
            sel = left[idx]
            sub = jax.tree.map(lambda x: x[idx], s1)
            out = glob(_take_lanes(p, axes[0], idx), _take_lanes(pl, axes[1], idx),
                       _take_lanes(k, axes[2], idx), sub)
            out = _where_lanes(sel, out, sub)
            s1 = jax.tree.map(lambda x, y: x.at[idx].set(y), s1, out)
            return s1, left.at[idx].set(False)

        begun, _ = jax.lax.while_loop(lambda c: jnp.any(c[1]), one_group, (begun, need))
        s = _where_lanes(run, vm["end"](p, pl, k, begun), s)
        return s, vm["running"](p, pl, k, s)

    return step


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
      global_lanes: ``"queue"``: lanes of the global stage, which runs on the lanes that
        need it only, this many at a time (``GLOBAL_LANES``).

    Attributes:
      compile_time_s: lowering + compilation time so far, with one untimed warm-up call of
        every compiled function.
      compiles: how many times the engine's functions were compiled (one per input shape).
    """

    def __init__(self, opts: dict[str, Any], *, engine: str = "queue", width: int = 16,
                 mjx: bool | None = None, global_lanes: int = GLOBAL_LANES):
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        if int(width) < 1:
            raise ValueError(f"width must be >= 1, got {width}")
        if int(global_lanes) < 1:
            raise ValueError(f"global_lanes must be >= 1, got {global_lanes}")
        self.global_lanes = int(global_lanes)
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
                mjx: bool | None = None, global_lanes: int = GLOBAL_LANES,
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
      global_lanes: ``"queue"``: lanes of its global stage (``Engine``).
      on_done: optional ``f(item_positions, result_part, time_s)`` called as items finish
        (``result_part`` a ``Result`` of host arrays, one member per position), so a
        caller can stream them.

    Returns:
      ``ItemsResult`` in item order.

    Raises:
      ValueError: an unknown engine, an empty item list or an index out of range.
    """
    m = np.asarray(items).reshape(-1, 2).shape[0]
    eng = Engine(opts, engine=engine, width=max(1, min(int(width), m)), mjx=mjx,
                 global_lanes=global_lanes)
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


def _move(dst: Any, src: Any, dst_idx: jax.Array, src_idx: jax.Array, axes: Any) -> Any:
    """``dst`` with its lanes ``dst_idx`` set to the lanes ``src_idx`` of ``src``.

    Batched leaves only (leaves of axis None are shared and kept); a ``dst_idx`` out of
    range is dropped.
    """
    def one(a, d, s):
        if a is None:
            return d
        return jax.tree.map(lambda x, y: x.at[dst_idx].set(y[src_idx], mode="drop"), d, s)

    return jax.tree.map(one, axes, dst, src, is_leaf=lambda a: a is None)


def _run_queue(eng, problems, stacked, items, keys, opts, width, mjx, on_done) -> ItemsResult:
    m = items.shape[0]
    stepper = solve_stepper(**{k: v for k, v in opts.items() if k not in _GOAL_SET_OPTIONS})
    host_in = _lanes(problems, stacked, keys, items, _padded(np.arange(min(width, m)), width))
    axes = (problem_axes(host_in[0]), 0, 0)
    block = _block_step(stepper, axes, min(eng.global_lanes, width))
    init_vm = jax.vmap(stepper.init, in_axes=axes)

    # Every lane's inputs (problem, planner, key) and state stay on the device: lanes are
    # refilled from a batch initialised ahead, and stopped lanes are collected into a
    # buffer finished ``width`` at a time, by index (an index of ``width`` is dropped).
    def init(p, pl, k):
        return (p, pl, k), init_vm(p, pl, k)

    def step(lane_in, s, active):
        return block(*lane_in, s, active)

    def move(dst_in, dst, src_in, src, dst_idx, src_idx):
        return (_move(dst_in, src_in, dst_idx, src_idx, axes),
                _move(dst, src, dst_idx, src_idx, 0))

    def finish(lane_in, s):
        return jax.vmap(stepper.finish, in_axes=(*axes, 0))(*lane_in, s)

    fns = [_xla.cpu_jit(f, mjx=mjx) for f in (init, step, move, finish)]
    index = jax.ShapeDtypeStruct((width,), np.int32)

    def build() -> tuple[Any, ...]:
        lane_in, state = jax.eval_shape(init, *host_in)
        return (fns[0].lower(*host_in).compile(),
                fns[1].lower(lane_in, state, jax.ShapeDtypeStruct((width,), bool)).compile(),
                fns[2].lower(lane_in, state, lane_in, state, index, index).compile(),
                fns[3].lower(lane_in, state).compile())

    def warm(c: Any) -> Any:
        lane_in, s0 = c[0](*host_in)
        s1, _ = c[1](lane_in, s0, np.ones(width, bool))
        idx = np.arange(width, dtype=np.int32)
        return c[2](lane_in, s0, lane_in, s1, idx, idx), c[3](lane_in, s1)

    init_c, step_c, move_c, finish_c = eng._get("queue", build, *host_in, warm=warm)

    out: dict[str, Any] = {}
    times = np.zeros(m)
    blocks = np.zeros(m, dtype=np.int64)
    template = None
    calls = 0
    t_start = time.perf_counter()

    def timed(fn, *args):
        t0 = time.perf_counter()
        res = jax.block_until_ready(fn(*args))
        return res, time.perf_counter() - t0

    def indices(dst: np.ndarray, src: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = np.full(width, width, np.int32)
        s = np.zeros(width, np.int32)
        d[:dst.size], s[:src.size] = dst, src
        return d, s

    # The batch initialised ahead: its items (rows) and how many are used.
    ready = {"items": np.zeros(0, np.int64), "used": 0, "in": None, "state": None}
    next_item = 0

    def init_more() -> None:
        nonlocal next_item
        which = np.arange(next_item, min(next_item + width, m))
        next_item = int(which[-1]) + 1
        (ready["in"], ready["state"]), dt = timed(
            init_c, *_lanes(problems, stacked, keys, items, _padded(which, width)))
        times[which] += dt / width
        ready["items"], ready["used"] = which, 0

    init_more()
    lane_in, state = ready["in"], ready["state"]
    lane_item = np.full(width, -1, dtype=np.int64)
    lane_item[:ready["items"].size] = ready["items"]
    ready["used"] = ready["items"].size
    # The buffer of stopped lanes: its items (slots) and their inputs and states.
    buf = {"items": [], "in": lane_in, "state": state}

    def flush() -> None:
        nonlocal template
        which = np.asarray(buf["items"], dtype=np.int64)
        res, dt = timed(finish_c, buf["in"], buf["state"])
        times[which] += dt / width
        part = jax.tree.map(lambda x, n=which.size: np.asarray(x)[:n], res)
        template = part
        _assign(out, part, which, m)
        buf["items"] = []
        if on_done is not None:
            on_done(which, part, times[which])

    while np.any(lane_item >= 0):
        active = lane_item >= 0
        (state, running), dt = timed(step_c, lane_in, state, active)
        running = np.asarray(running)
        calls += 1
        times[lane_item[active]] += dt / width
        blocks[lane_item[active]] += 1
        done = np.flatnonzero(active & ~running)
        rest = done
        while rest.size:  # into the buffer, finished whenever it is full
            part, rest = rest[:width - len(buf["items"])], rest[width - len(buf["items"]):]
            d, s = indices(len(buf["items"]) + np.arange(part.size), part)
            (buf["in"], buf["state"]), dt = timed(move_c, buf["in"], buf["state"], lane_in,
                                                  state, d, s)
            times[lane_item[part]] += dt / part.size
            buf["items"].extend(lane_item[part].tolist())
            if len(buf["items"]) == width:
                flush()
        lane_item[done] = -1
        free = done
        while free.size and (ready["used"] < ready["items"].size or next_item < m):
            if ready["used"] == ready["items"].size:
                init_more()
            n = min(free.size, ready["items"].size - ready["used"])
            rows = ready["used"] + np.arange(n)
            d, s = indices(free[:n], rows)
            (lane_in, state), dt = timed(move_c, lane_in, state, ready["in"],
                                         ready["state"], d, s)
            lane_item[free[:n]] = ready["items"][rows]
            times[ready["items"][rows]] += dt / n
            ready["used"] += n
            free = free[n:]
    if buf["items"]:
        flush()
    result = _unflatten(template, out)
    return ItemsResult(result, times, blocks, 0.0, time.perf_counter() - t_start,
                       calls, "queue", width)
