"""XLA:CPU compiler settings that the library's workloads need.

Two XLA:CPU options matter here (figures: ``benchmarks/README.md``, item 1 of "What changed
in the hot path", the table "Panda solve under XLA:CPU settings", and "Design figures quoted
from the code"):

* ``xla_cpu_experimental_ynn_fusion_type`` (jaxlib >= 0.9): XLA:CPU hands reductions and
  elementwise fusions to YNNPACK. For our shapes (tiny trailing axes: 2-D/3-D coordinates,
  a handful of obstacles, 7 joints, batched by ``vmap``) the cost of those calls exceeds the
  work they do, so the CHOMP and STOMP steps and the Panda solve run faster with the empty
  list (no YNNPACK fusions). It is not free everywhere: a large float32 reduction runs slower
  without YNNPACK (a large matmul is unchanged). ``install()`` sets it process-wide at
  ``import chomp_jax``, before JAX creates its CPU backend.
* ``xla_cpu_use_fusion_emitters``: since jaxlib 0.7.1 the new fusion emitters compile the long
  chains of tiny ops of ``mjx.kinematics`` into code that runs orders of magnitude slower than
  with the legacy emitters; for everything else we run (the pure-JAX chain kinematics, the
  point robots, the default Panda solve) the legacy emitters are the slower ones. So this
  option is only applied per compilation, where MJX kinematics runs: ``cpu_jit(...,
  mjx=True)`` / ``compiler_options(mjx=True)`` pass it (``jit_solve`` and the CLI do this
  when the robot uses MJX kinematics or the ``"mjx"`` collision backend). Loading a robot
  changes no process-wide setting; ``install_mjx()`` is an explicit opt-in that a user may
  call before JAX starts, to give plain ``jax.jit`` code the legacy emitters too.

XLA reads ``XLA_FLAGS`` once, when the first backend is created; so process-wide flags are
appended only while no backend exists, never override a value the user put in ``XLA_FLAGS``,
and are skipped entirely with ``CHOMP_JAX_NO_XLA_FIX=1``. ``cpu_jit`` applies the same options
per compilation, so the library's own entry points get them in any case.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from typing import Any

import jax

YNN_OPTION = "xla_cpu_experimental_ynn_fusion_type"
"""XLA option: which fusions XLA:CPU hands to YNNPACK (empty: none)."""

YNN_FLAG = f"--{YNN_OPTION}="
"""The command-line form appended to ``XLA_FLAGS`` at import."""

OPTION = "xla_cpu_use_fusion_emitters"
"""XLA option: the new XLA:CPU fusion emitters (off for MJX kinematics)."""

FLAG = f"--{OPTION}=false"
"""The command-line form appended to ``XLA_FLAGS`` by ``install_mjx``."""

OPT_OUT_ENV = "CHOMP_JAX_NO_XLA_FIX"
"""Set this environment variable to ``1`` to leave ``XLA_FLAGS`` alone."""


def _backends_initialized() -> bool:
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge.backends_are_initialized())
    except (ImportError, AttributeError):  # pragma: no cover - private API moved
        return True  # be conservative: do not touch XLA_FLAGS


def ynn_option_supported() -> bool:
    """Whether the installed jaxlib knows the YNNPACK option (an unknown flag aborts XLA)."""
    try:
        import jaxlib

        major, minor = (int(p) for p in jaxlib.__version__.split(".")[:2])
    except (ImportError, ValueError):  # pragma: no cover - unusual install
        return False
    return (major, minor) >= (0, 9)


def flag_in_xla_flags(option: str = OPTION) -> bool:
    """Whether ``XLA_FLAGS`` already mentions ``option`` (any value)."""
    return option in os.environ.get("XLA_FLAGS", "")


def _append_flag(option: str, flag: str, warn: bool, consequence: str) -> bool:
    if os.environ.get(OPT_OUT_ENV, "") not in ("", "0"):
        return False
    if flag_in_xla_flags(option):
        return True
    if _backends_initialized():
        if warn:
            warnings.warn(
                f"JAX was initialised before chomp_jax could set XLA_FLAGS={flag!r}: "
                f"{consequence} unless compiled with chomp_jax._xla.cpu_jit (or set "
                "XLA_FLAGS before JAX starts).",
                stacklevel=4,
            )
        return False
    flags = os.environ.get("XLA_FLAGS", "")
    os.environ["XLA_FLAGS"] = f"{flags} {flag}".strip()
    return True


def install(warn: bool = False) -> bool:
    """Append the YNNPACK flag to ``XLA_FLAGS`` if it can still take effect.

    Args:
      warn: emit a ``UserWarning`` if it comes too late (backend already initialised).

    Returns:
      True if the option is (now) in ``XLA_FLAGS`` (set by the user or by this call) while
      no backend existed; False if it was not installed (too late, opted out, or a jaxlib
      without the option) — ``cpu_jit`` still applies it per compilation.

    """
    if not ynn_option_supported():
        return False
    return _append_flag(YNN_OPTION, YNN_FLAG, warn,
                        "jitted plans with small arrays will run ~2x slower on the CPU")


def install_mjx(warn: bool = False) -> bool:
    """Append the legacy-emitter flag (fast MJX kinematics) to ``XLA_FLAGS`` if possible.

    An explicit, process-wide opt-in: the library never calls it (``load_robot`` does not;
    its own entry points compile MJX code with ``cpu_jit(..., mjx=True)``). Call it before
    JAX starts (before the first computation or ``jax.devices()``) so that plain
    ``jax.jit`` code running MJX kinematics gets the legacy emitters; every other jitted
    function of the process gets them too, and most of those run slower with them.

    Args:
      warn: emit a ``UserWarning`` if it comes too late (backend already initialised).

    Returns:
      As ``install``.

    """
    return _append_flag(OPTION, FLAG, warn,
                        "jitted MJX kinematics will run ~100x slower on the CPU")


def compiler_options(backend: str | None = None, mjx: bool = False) -> dict[str, Any] | None:
    """Return the per-compilation XLA options of the library (None off the CPU).

    Args:
      backend: platform name (``"cpu"``, ``"gpu"``, ...); defaults to
        ``jax.default_backend()`` (which initialises the backends).
      mjx: the computation runs MJX kinematics: add the legacy fusion emitters.

    Returns:
      On the CPU ``{"xla_cpu_experimental_ynn_fusion_type": ""}`` (where jaxlib has it),
      plus ``{"xla_cpu_use_fusion_emitters": False}`` with ``mjx``; None elsewhere or if
      there is nothing to set.

    """
    backend = jax.default_backend() if backend is None else backend
    if backend != "cpu":
        return None
    opts: dict[str, Any] = {}
    if ynn_option_supported():
        opts[YNN_OPTION] = ""
    if mjx:
        opts[OPTION] = False
    return opts or None


def uses_mjx(problem: Any, backend: str = "spheres") -> bool:
    """Whether a solve of ``problem`` runs MJX kinematics (needs ``compiler_options(mjx=True)``).

    Args:
      problem: a ``Problem`` (or anything with ``.robot.params``).
      backend: the collision backend name.

    Returns:
      True for the ``"mjx"`` backend or a robot loaded with ``kinematics="mjx"``.

    """
    if backend == "mjx":
        return True
    params = getattr(getattr(problem, "robot", None), "params", None)
    return type(params).__name__ == "MjxKinematics"


def cpu_jit(fn: Callable[..., Any], mjx: bool = False, **jit_kwargs: Any) -> Callable[..., Any]:
    """``jax.jit`` with the library's XLA:CPU options (``compiler_options``) on the CPU.

    The backend is resolved lazily, at the first call, so ``cpu_jit`` may be used at module
    import time without initialising JAX's backends.

    Args:
      fn: function to jit.
      mjx: also compile with the legacy fusion emitters (``fn`` runs MJX kinematics).
      **jit_kwargs: forwarded to ``jax.jit``; a user-given ``compiler_options`` dict is
        merged (the user's entries win).

    Returns:
      A callable with the same signature as ``jax.jit(fn, ...)``; the underlying jitted
      function (with ``.lower`` etc.) is available as ``.jitted`` after the first call or
      via ``.get()``.

    """
    return _LazyJit(fn, mjx, jit_kwargs)


class _LazyJit:
    """Defers ``jax.jit`` until the backend is known (see ``cpu_jit``)."""

    def __init__(self, fn: Callable[..., Any], mjx: bool, jit_kwargs: dict[str, Any]):
        self._fn = fn
        self._mjx = mjx
        self._kwargs = jit_kwargs
        self.jitted: Any = None
        self.__wrapped__ = fn
        self.__doc__ = getattr(fn, "__doc__", None)
        self.__name__ = getattr(fn, "__name__", "cpu_jit")

    def get(self) -> Any:
        """Return the jitted function (created on first use)."""
        if self.jitted is None:
            kwargs = dict(self._kwargs)
            backend = kwargs.get("backend")
            opts = dict(compiler_options(backend, mjx=self._mjx) or {})
            opts.update(kwargs.pop("compiler_options", None) or {})
            self.jitted = jax.jit(self._fn, compiler_options=opts or None, **kwargs)
        return self.jitted

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.get()(*args, **kwargs)

    def lower(self, *args: Any, **kwargs: Any) -> Any:
        """``jax.jit(...).lower``."""
        return self.get().lower(*args, **kwargs)


install()
