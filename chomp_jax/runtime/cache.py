"""JAX's persistent compilation cache for the ``chomp-jax`` command line.

Most of the wall time of a short Panda run goes to compiling; with the cache, a second run
of the same config loads the compiled executables from disk instead, and what remains is
tracing and lowering, which JAX does not cache (figures: ``benchmarks/README.md``, "Design
figures quoted from the code"). The cached executable is the one XLA compiled, so results
are unchanged (tested).

Only the command line turns it on, at its start (JAX decides whether to use the cache at the
first compilation of a process). Library users enable it themselves with
``jax.config.update("jax_compilation_cache_dir", path)``.

Where: ``$CHOMP_JAX_CACHE_DIR`` if set (the empty string turns the cache off), else
``$XDG_CACHE_HOME/chomp_jax/xla`` (default ``~/.cache/chomp_jax/xla``), in a subfolder named
after this CPU's model and feature flags: XLA:CPU compiles for the host's instruction set, and
a home folder shared by machines of different CPUs must not hand one machine's code to
another. A cache directory the user already gave JAX (``JAX_COMPILATION_CACHE_DIR`` or
``jax.config``) is left as it is.
"""

from __future__ import annotations

import hashlib
import os
import platform
from collections.abc import Mapping
from pathlib import Path

ENV_VAR = "CHOMP_JAX_CACHE_DIR"


def host_fingerprint() -> str:
    """A short hash of the CPU's architecture, model and feature flags."""
    parts = [platform.machine(), platform.processor()]
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                key = line.split(":", 1)[0].strip()
                if key in ("model name", "flags", "Features", "CPU implementer", "CPU part"):
                    parts.append(line.strip())
                if key == "" and len(parts) > 2:
                    break  # the first processor's block is enough
    except OSError:
        pass
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


def cache_dir(env: Mapping[str, str] | None = None) -> Path | None:
    """The folder the command line caches compiled executables in, or None (off).

    Args:
      env: environment variables (default ``os.environ``).

    Returns:
      ``<base>/<host fingerprint>`` with base from ``$CHOMP_JAX_CACHE_DIR`` or the XDG cache
      folder; None when ``$CHOMP_JAX_CACHE_DIR`` is set to the empty string.
    """
    env = os.environ if env is None else env
    if ENV_VAR in env:
        base = env[ENV_VAR].strip()
        if not base:
            return None
        root = Path(base).expanduser()
    else:
        xdg = env.get("XDG_CACHE_HOME", "").strip()
        root = (Path(xdg) if xdg else Path.home() / ".cache") / "chomp_jax" / "xla"
    return root / host_fingerprint()


def enable_persistent_cache(env: Mapping[str, str] | None = None) -> str | None:
    """Point JAX's persistent compilation cache at ``cache_dir()`` unless one is set.

    Args:
      env: environment variables (default ``os.environ``).

    Returns:
      The cache folder in use (the user's own if one was set), or None if the cache is off.
    """
    import jax

    env = os.environ if env is None else env
    current = jax.config.jax_compilation_cache_dir
    if current:
        return str(current)
    path = cache_dir(env)
    if path is None:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # a read-only home: run without the cache rather than fail
    jax.config.update("jax_compilation_cache_dir", str(path))
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in env:
        # JAX skips compilations under 1 s by default; a run's small jitted helpers add up
        # (and on a fast machine even the solve may compile in under a second).
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return str(path)
