"""Executors: run tasks on workers that keep their state (compiled functions) across tasks.

A worker is made by a picklable ``factory()`` and has ``run(payload) -> result``. An
executor makes its workers once and hands them tasks (``(task_id, payload)`` pairs),
calling ``on_result(task_id, result)`` in the driver as each task finishes, in completion
order:

- ``InProcessExecutor``: one worker in this process (no pickling).
- ``LocalExecutor``: ``workers`` processes on this machine (``multiprocessing`` "spawn":
  JAX does not survive a fork). A process that dies breaks its pool; the executor starts a
  new pool and runs the unfinished tasks again.
- ``RayExecutor``: ``workers`` Ray actors, on a running cluster (``address``) or a local
  one started here (``ray.init(num_cpus=workers)``). A task whose actor died
  (``RayActorError``) runs again on a fresh actor.

A task is retried at most ``max_retries`` times (then ``WorkerError``). Each worker enables
JAX's persistent compilation cache (``runtime.cache``) before it compiles anything, so a
fresh worker on a machine that has compiled the same functions before loads them from disk.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from collections.abc import Callable, Sequence
from typing import Any

EXECUTORS = ("inprocess", "local", "ray")
"""Names of ``make_executor``'s executors."""

IN_FLIGHT = 2
"""Tasks handed to each worker at a time (one running, one waiting: no idle gap)."""


class WorkerError(RuntimeError):
    """A task failed on every try (its worker died each time, or it raised)."""


def _start_worker(factory: Callable[[], Any]) -> Any:
    from chomp_jax.runtime.cache import enable_persistent_cache

    enable_persistent_cache()
    return factory()


class InProcessExecutor:
    """Run every task in this process on one worker (made on first use)."""

    def __init__(self, factory: Callable[[], Any], max_retries: int = 0):
        self.factory = factory
        self.worker: Any = None
        self.retries = 0

    def run(self, tasks: Sequence[tuple[Any, Any]],
            on_result: Callable[[Any, Any], None]) -> None:
        """Run the tasks in order; ``on_result`` after each."""
        if self.worker is None:
            self.worker = self.factory()
        for task_id, payload in tasks:
            on_result(task_id, self.worker.run(payload))

    def close(self) -> None:
        """Drop the worker."""
        self.worker = None

    def __enter__(self) -> InProcessExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_WORKER: Any = None


def _process_init(factory: Callable[[], Any]) -> None:
    global _WORKER  # noqa: PLW0603 - the one worker object of this worker process
    _WORKER = _start_worker(factory)


def _process_run(payload: Any) -> Any:
    return _WORKER.run(payload)


class LocalExecutor:
    """Run tasks on ``workers`` processes of this machine, each keeping its worker object.

    Args:
      factory: picklable ``factory()`` of a worker (importable in a fresh interpreter).
      workers: processes.
      max_retries: runs of a task after the first, when its process died.
    """

    def __init__(self, factory: Callable[[], Any], workers: int = 2, max_retries: int = 3):
        self.factory = factory
        self.workers = max(1, int(workers))
        self.max_retries = max_retries
        self.retries = 0
        self.pool: cf.ProcessPoolExecutor | None = None

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=self.workers,
                                      mp_context=multiprocessing.get_context("spawn"),
                                      initializer=_process_init, initargs=(self.factory,))

    def pids(self) -> list[int]:
        """Process ids of the live worker processes (tests kill one)."""
        procs = getattr(self.pool, "_processes", None) or {}
        return [p for p in procs if p is not None]

    def run(self, tasks: Sequence[tuple[Any, Any]],
            on_result: Callable[[Any, Any], None]) -> None:
        """Run the tasks; ``on_result`` as each finishes; retry those of a dead process."""
        pending = list(tasks)
        tries = {task_id: 0 for task_id, _ in pending}
        while pending:
            if self.pool is None:
                self.pool = self._new_pool()
            queue, running = list(pending), {}
            broken = False
            while (queue or running) and not broken:
                while queue and len(running) < IN_FLIGHT * self.workers:
                    task_id, payload = queue.pop(0)
                    running[self.pool.submit(_process_run, payload)] = (task_id, payload)
                done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    task_id, payload = running.pop(fut)
                    try:
                        result = fut.result()
                    except cf.process.BrokenProcessPool:
                        broken = True
                        continue
                    pending.remove((task_id, payload))
                    on_result(task_id, result)
            if broken:
                # Every task not finished (running or queued) runs again on a new pool.
                self.pool.shutdown(wait=False, cancel_futures=True)
                self.pool = None
                for task_id, _ in pending:
                    tries[task_id] += 1
                    if tries[task_id] > self.max_retries:
                        raise WorkerError(f"task {task_id!r}: its worker process died "
                                          f"{tries[task_id]} time(s)")
                self.retries += 1

    def close(self) -> None:
        """Stop the worker processes."""
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _RayWorker:
    """The body of a Ray actor: one worker object, kept across tasks."""

    def __init__(self, factory: Callable[[], Any]):
        self.worker = _start_worker(factory)

    def pid(self) -> int:
        return os.getpid()

    def run(self, payload: Any) -> Any:
        return self.worker.run(payload)


def ray_module() -> Any:
    """Import Ray, or raise ``ImportError`` with the install command."""
    try:
        import ray
    except ImportError as e:
        raise ImportError("executor 'ray' needs Ray: pip install 'chomp_jax[ray]'") from e
    return ray


class RayExecutor:
    """Run tasks on ``workers`` Ray actors (one CPU each), retrying those of dead actors.

    Args:
      factory: picklable ``factory()`` of a worker.
      workers: actors.
      address: a running cluster's address (None: start a local cluster of ``workers``
        CPUs in this process, shut down by ``close``; an already initialised Ray is used
        as it is).
      max_retries: runs of a task after the first, when its actor died.
    """

    def __init__(self, factory: Callable[[], Any], workers: int = 2,
                 address: str | None = None, max_retries: int = 3):
        self.ray = ray_module()
        self.factory = factory
        self.workers = max(1, int(workers))
        self.max_retries = max_retries
        self.retries = 0
        self._owns = False
        if not self.ray.is_initialized():
            env = {k: os.environ[k] for k in ("CHOMP_JAX_DATA", "CHOMP_JAX_CACHE_DIR",
                                              "XLA_FLAGS", "JAX_ENABLE_X64")
                   if k in os.environ}
            kwargs: dict[str, Any] = {"runtime_env": {"env_vars": env},
                                      "include_dashboard": False, "log_to_driver": False}
            if address is None:
                kwargs["num_cpus"] = self.workers
            self.ray.init(address=address, **kwargs)
            self._owns = True
        self._actor_cls = self.ray.remote(num_cpus=1)(_RayWorker)
        self.actors = [self._actor_cls.remote(factory) for _ in range(self.workers)]

    def run(self, tasks: Sequence[tuple[Any, Any]],
            on_result: Callable[[Any, Any], None]) -> None:
        """Run the tasks; ``on_result`` as each finishes; retry those of a dead actor."""
        ray = self.ray
        queue = list(tasks)
        tries = {task_id: 0 for task_id, _ in queue}
        running: dict[Any, tuple[int, Any, Any]] = {}  # ref -> (actor slot, id, payload)
        load = [0] * len(self.actors)
        while queue or running:
            for slot in range(len(self.actors)):
                while queue and load[slot] < IN_FLIGHT:
                    task_id, payload = queue.pop(0)
                    running[self.actors[slot].run.remote(payload)] = (slot, task_id, payload)
                    load[slot] += 1
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                slot, task_id, payload = running.pop(ref)
                load[slot] -= 1
                try:
                    result = ray.get(ref)
                except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError):
                    tries[task_id] += 1
                    if tries[task_id] > self.max_retries:
                        raise WorkerError(f"task {task_id!r}: its Ray actor died "
                                          f"{tries[task_id]} time(s)") from None
                    self.retries += 1
                    queue.insert(0, (task_id, payload))
                    if self.actors[slot] is not None and not self._alive(slot):
                        self.actors[slot] = self._actor_cls.remote(self.factory)
                    continue
                on_result(task_id, result)

    def _alive(self, slot: int) -> bool:
        try:
            self.ray.get(self.actors[slot].pid.remote(), timeout=60)
            return True
        except Exception:  # noqa: BLE001 - any failure: the actor is gone
            return False

    def close(self) -> None:
        """Stop the actors (and the local cluster this executor started)."""
        for a in self.actors:
            try:
                self.ray.kill(a)
            except Exception:  # noqa: BLE001 - already dead
                pass
        self.actors = []
        if self._owns:
            self.ray.shutdown()

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_executor(kind: str, factory: Callable[[], Any], *, workers: int = 2,
                  address: str | None = None, max_retries: int = 3) -> Any:
    """The executor named ``kind`` (``EXECUTORS``) over workers made by ``factory``."""
    if kind == "inprocess":
        return InProcessExecutor(factory)
    if kind == "local":
        return LocalExecutor(factory, workers, max_retries)
    if kind == "ray":
        return RayExecutor(factory, workers, address, max_retries)
    raise ValueError(f"executor must be one of {EXECUTORS}, got {kind!r}")
