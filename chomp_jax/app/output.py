"""The output folder of a command, and interruption by SIGINT / SIGTERM.

A command names the files it may write (``RUN_FILES``, ``SWEEP_FILES``). Its folder is
checked before anything is loaded or compiled (``check_out_dir``: a folder that exists and
is not empty is refused unless the run resumes or overwrites; a path that cannot become a
writable folder is refused), then created and probed with a test file before compiling
(``create_out_dir``). ``--overwrite`` removes only the files of the command's list
(``remove_files``), never other files of the folder. ``signals_interrupt`` turns SIGINT
and SIGTERM into ``RunInterrupted`` so that a run can write what it has before it exits.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator, Sequence

RUN_FILES = ("results.jsonl", "summary.md", "metadata.json", "config.yaml",
             "convergence.png", "trajectories.png", "clearance.png", "arm.png",
             "trajectories.npz", "timing.png", "view.html")
"""Every file ``chomp-jax run`` may write into its folder."""

SWEEP_FILES = ("sweep.csv", "sweep.md", "sweep.jsonl", "sweep_items.jsonl", "metadata.json",
               "config.yaml", "sweep_heatmap.png", "sweep_pareto.png")
"""Every file ``chomp-jax sweep`` may write into its folder."""

MODES = ("new", "resume", "overwrite")
"""How a command treats an existing folder: refuse it unless empty, resume or overwrite."""

_PROBE = ".chomp_jax_write_test"


class OutputError(ValueError):
    """An output folder that cannot be used (one line: folder and reason)."""


def _listing(entries: Sequence[str], limit: int = 4) -> str:
    shown = ", ".join(sorted(entries)[:limit])
    return shown + (f", ... ({len(entries)} entries)" if len(entries) > limit else "")


def check_out_dir(path: str, mode: str = "new") -> None:
    """Check an output folder before anything is loaded or compiled; create nothing.

    Args:
      path: the folder.
      mode: ``"new"`` (an existing folder must be empty), ``"resume"`` or ``"overwrite"``.

    Raises:
      OutputError: the path is a file, or lies under one; the folder is not empty (mode
        ``"new"``); the folder, or the nearest existing folder above it, is not writable.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if os.path.exists(path) and not os.path.isdir(path):
        raise OutputError(f"output folder {path}: exists and is not a folder")
    if os.path.isdir(path):
        entries = os.listdir(path)
        if entries and mode == "new":
            raise OutputError(
                f"output folder {path} is not empty ({_listing(entries)}): pass --resume to "
                "continue the run recorded there, --overwrite to replace its results, or "
                "another --out")
        existing = path
    else:
        existing = os.path.dirname(os.path.abspath(path))
        while not os.path.exists(existing):
            existing = os.path.dirname(existing)
        if not os.path.isdir(existing):
            raise OutputError(f"output folder {path}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"output folder {path}: {existing} is not writable")


def create_out_dir(path: str) -> None:
    """Create the folder (and its parents) and probe that a file can be written in it.

    Raises:
      OutputError: the folder cannot be created, or a file cannot be written in it.
    """
    try:
        os.makedirs(path, exist_ok=True)
        probe = os.path.join(path, _PROBE)
        with open(probe, "w", encoding="utf-8") as fh:
            fh.write("ok\n")
        os.remove(probe)
    except OSError as e:
        raise OutputError(f"output folder {path}: cannot write there "
                          f"({e.strerror or e})") from None


def remove_files(path: str, names: Sequence[str]) -> list[str]:
    """Remove the named files of a command from its folder (``--overwrite``).

    Args:
      path: the folder.
      names: file names (other files of the folder are kept).

    Returns:
      The names that were removed.
    """
    removed = []
    for name in names:
        p = os.path.join(path, name)
        if os.path.isfile(p) or os.path.islink(p):
            os.remove(p)
            removed.append(name)
    return removed


class RunInterrupted(BaseException):  # noqa: N818 (like KeyboardInterrupt)
    """Raised in the main thread on SIGINT or SIGTERM while ``signals_interrupt`` is active.

    A ``BaseException`` (like ``KeyboardInterrupt``) so that no ``except Exception`` swallows
    it.

    Attributes:
      signum: the signal number.
    """

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)

    @property
    def name(self) -> str:
        """The signal's name (``"SIGINT"``)."""
        return signal.Signals(self.signum).name

    @property
    def exit_status(self) -> int:
        """The conventional exit status of a process ended by the signal (128 + signum)."""
        return 128 + self.signum


class SignalGuard:
    """What ``signals_interrupt`` yields: whether a signal raises now, and what arrived.

    Attributes:
      armed: while True, the first SIGINT / SIGTERM raises ``RunInterrupted``; set it to
        False before writing the final files, so that a signal then only is recorded.
      received: the first signal number received, or None.
    """

    def __init__(self) -> None:
        self.armed = True
        self.received: int | None = None

    def exit_status(self) -> int | None:
        """128 + the received signal's number, or None when none arrived."""
        return None if self.received is None else 128 + self.received


@contextlib.contextmanager
def signals_interrupt() -> Iterator[SignalGuard]:
    """Raise ``RunInterrupted`` on the first SIGINT or SIGTERM while the guard is armed.

    Later signals (and any signal once the guard is disarmed) are recorded, not raised, so
    the partial results can be written. Outside the main thread (where handlers cannot be
    set) nothing changes.

    Yields:
      The ``SignalGuard``.
    """
    guard = SignalGuard()
    if threading.current_thread() is not threading.main_thread():
        yield guard
        return

    def handler(signum: int, frame: object) -> None:
        if guard.received is not None or not guard.armed:
            if guard.received is None:
                guard.received = signum
            return
        guard.received = signum
        raise RunInterrupted(signum)

    sigs = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, handler) for s in sigs}
    try:
        yield guard
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
