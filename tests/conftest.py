import os
import shutil
import tempfile

import pytest

# One persistent compilation cache per suite run, in a fresh temporary folder shared by the
# xdist workers, the CLI subprocesses and Ray actors (through ``$CHOMP_JAX_CACHE_DIR``, which
# they inherit; this process enables it below with the command line's own
# ``enable_persistent_cache``): a program compiled by one test file loads from disk in the
# others. Runs stay hermetic (the folder starts empty and is removed at the end); a test that
# studies the cache points the command line at its own folder (tests/test_cache.py).
SUITE_CACHE_VAR = "CHOMP_JAX_SUITE_CACHE"
_OWN_SUITE_CACHE = SUITE_CACHE_VAR not in os.environ
if _OWN_SUITE_CACHE:
    os.environ[SUITE_CACHE_VAR] = tempfile.mkdtemp(prefix="chomp_jax_suite_cache_")
SUITE_CACHE = os.environ[SUITE_CACHE_VAR]
os.environ["CHOMP_JAX_CACHE_DIR"] = SUITE_CACHE
os.environ.pop("JAX_COMPILATION_CACHE_DIR", None)
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0.2"
# The suite is compile-bound (small problems, many compiled solves): XLA's backend
# optimization level 0 and the legacy fusion emitters compile faster and run these small
# sizes about as fast (benchmarks/README.md, "The test suite's compile settings"). The
# library's own defaults are untouched (benchmarks and experiments compile at the default).
os.environ["XLA_FLAGS"] = " ".join(
    [os.environ.get("XLA_FLAGS", ""), "--xla_backend_optimization_level=0",
     "--xla_cpu_use_fusion_emitters=false"]).strip()

# Run filmstrips (MuJoCo offscreen renders, seconds per run) are off in the many tiny runs
# of the CLI tests; tests/test_view.py renders and checks them explicitly.
os.environ.setdefault("CHOMP_JAX_FILMSTRIPS", "0")

import jax  # noqa: E402

# References are float64 (SciPy, finite differences); the library works in both precisions.
jax.config.update("jax_enable_x64", True)

from chomp_jax.runtime import enable_persistent_cache  # noqa: E402

enable_persistent_cache()  # before this process's first compile

# The shared MotionBenchMaker data, through the data-root option ($CHOMP_JAX_DATA, default
# ../shared/data beside the repository); tests that need it skip where it is missing.
SHARED_MBM = os.path.join(
    os.environ.get("CHOMP_JAX_DATA")
    or os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data"),
    "motionbenchmaker",
)


HEAVY_FIRST = (
    "test_readme.py", "test_solve.py", "test_differentiable.py", "test_cli.py",
    "test_goal_kinds.py", "test_stepper.py", "test_timing_outputs.py", "test_global_seeding.py",
    "test_parallel.py", "test_executors.py", "test_cost_terms.py", "test_runs_resume.py",
    "test_polish.py", "test_keep_local.py", "test_queue.py",
)
"""Test files that take longest, started first: with ``--no-loadscope-reorder`` (pyproject's
addopts) xdist hands files to its workers in this order (longest processing time first), so
that no slow file starts last and runs alone at the end of the suite."""


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: file order kept


def pytest_unconfigure(config):
    if _OWN_SUITE_CACHE and not hasattr(config, "workerinput"):
        shutil.rmtree(SUITE_CACHE, ignore_errors=True)


class CompileCounter:
    """Counts the executables XLA built while active: backend compilations and loads from
    the suite's persistent compilation cache (a program another test file compiled first),
    so that "compiled once" and "no recompile" mean the same with or without the cache."""

    EVENT = "/jax/core/compile/backend_compile_duration"
    CACHE_HIT = "/jax/compilation_cache/cache_hits"

    def __init__(self):
        self.count = 0

    def __call__(self, event, duration, **kwargs):
        if event == self.EVENT:
            self.count += 1

    def hit(self, event, **kwargs):
        if event == self.CACHE_HIT:
            self.count += 1

    def __enter__(self):
        jax.monitoring.register_event_duration_secs_listener(self)
        jax.monitoring.register_event_listener(self.hit)
        return self

    def __exit__(self, *exc):
        jax.monitoring.unregister_event_duration_listener(self)
        jax.monitoring.unregister_event_listener(self.hit)


def slow_test(why: str):
    """Skip unless ``CHOMP_JAX_SLOW_TESTS=1``: a test over the CI suite's time budget."""
    return pytest.mark.skipif(os.environ.get("CHOMP_JAX_SLOW_TESTS") != "1",
                              reason=f"{why}: run with CHOMP_JAX_SLOW_TESTS=1")


def slow_cli(pause: float = 0.4) -> str:
    """``python -c slow_cli(pause) run ...``: the CLI with every results append slowed down."""
    return (
        "import sys, time\n"
        "from chomp_jax.app import report\n"
        "write = report.JsonlAppender.write\n"
        "def slow(self, recs):\n"
        "    write(self, recs)\n"
        f"    time.sleep({pause})\n"
        "report.JsonlAppender.write = slow\n"
        "from chomp_jax.app.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )


SLOW_CLI = slow_cli()
"""``python -c SLOW_CLI run ...``: the CLI with every results.jsonl append slowed down, so a
test can interrupt a run between problems."""
