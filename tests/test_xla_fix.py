"""The library's XLA:CPU settings: YNNPACK fusions off at import; legacy emitters for MJX."""

import os
import subprocess
import sys

import jax
import numpy as np
import pytest
from conftest import SHARED_MBM

from chomp_jax import _xla

PANDA = os.path.join(SHARED_MBM, "panda")
needs_data = pytest.mark.skipif(not os.path.isdir(PANDA), reason="MotionBenchMaker data missing")


_SCRIPT = """
import os, time, jax, numpy as np
import chomp_jax
from chomp_jax import _xla
from chomp_jax.robots.mujoco_robot import load_robot
flags = lambda: os.environ.get("XLA_FLAGS", "")
if not os.environ.get(_xla.OPT_OUT_ENV):
    assert _xla.YNN_FLAG in flags(), "import chomp_jax sets YNN off"
    assert _xla.FLAG not in flags(), "emitters only for MJX"
if {opt_in}:
    assert _xla.install_mjx(), "the explicit opt-in works before JAX starts"
    assert _xla.FLAG in flags()
robot, _ = load_robot({panda!r}, kinematics='mjx')
if not {opt_in}:
    assert _xla.FLAG not in flags(), "load_robot changes no process-wide flag"
fk = (_xla.cpu_jit(robot.sphere_centers, mjx=True) if {use_cpu_jit}
      else jax.jit(robot.sphere_centers))
q = np.zeros(robot.dof) + 0.1
fk(q).block_until_ready()
best = np.inf
for i in range(1, 8):
    t0 = time.perf_counter()
    fk(q + 1e-3 * i).block_until_ready()
    best = min(best, time.perf_counter() - t0)
print(best)
"""


@needs_data
@pytest.mark.parametrize(
    "use_cpu_jit, opt_in, opt_out",
    [(False, True, False), (True, False, False), (True, False, True)],
    ids=["install_mjx-then-plain-jit", "cpu_jit-after-load_robot", "cpu_jit-without-XLA_FLAGS"],
)
def test_mjx_kinematics_fast(use_cpu_jit, opt_in, opt_out):
    """Jitted Panda kinematics, best of 7 after compile, < 10 ms (guards a ~100-1,000x loss).

    Run in a fresh interpreter so that XLA_FLAGS is read anew: either a user opts in with
    ``install_mjx()`` before JAX starts and compiles with a plain ``jax.jit``, or the
    library's ``cpu_jit(..., mjx=True)`` applies the option per compilation — after a
    ``load_robot(kinematics="mjx")`` that left ``XLA_FLAGS`` alone, and with the flags
    switched off altogether (``CHOMP_JAX_NO_XLA_FIX=1``).
    """
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", _xla.OPT_OUT_ENV)}
    env["JAX_PLATFORMS"] = "cpu"
    if opt_out:
        env[_xla.OPT_OUT_ENV] = "1"
    code = _SCRIPT.format(panda=PANDA, use_cpu_jit=use_cpu_jit, opt_in=opt_in)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert float(out.stdout.strip().splitlines()[-1]) < 10e-3


def test_compiler_options_cpu_only():
    assert _xla.ynn_option_supported()  # the pinned jaxlib range has the option
    assert _xla.compiler_options("cpu") == {"xla_cpu_experimental_ynn_fusion_type": ""}
    assert _xla.compiler_options("cpu", mjx=True) == {
        "xla_cpu_experimental_ynn_fusion_type": "", "xla_cpu_use_fusion_emitters": False}
    assert _xla.compiler_options("gpu") is None
    assert _xla.compiler_options("gpu", mjx=True) is None


def test_uses_mjx():
    from chomp_jax.problems.builtin import seed_point2d

    problem = seed_point2d()
    assert not _xla.uses_mjx(problem)
    assert _xla.uses_mjx(problem, backend="mjx")


@needs_data
def test_uses_mjx_panda():
    from chomp_jax.robots.mujoco_robot import load_robot

    class P:
        pass

    for kin, expect in (("chain", False), ("mjx", True)):
        p = P()
        p.robot = load_robot(PANDA, kinematics=kin)[0]
        assert _xla.uses_mjx(p) is expect


@pytest.mark.parametrize("install, option", [("install", _xla.YNN_OPTION),
                                             ("install_mjx", _xla.OPTION)])
def test_install_respects_user_and_initialised_backend(monkeypatch, install, option):
    install = getattr(_xla, install)
    jax.devices()  # initialise the backend first (XLA reads XLA_FLAGS only then)
    monkeypatch.setenv("XLA_FLAGS", f"--{option}=true")
    assert install()  # the user's own setting wins and is left alone
    assert os.environ["XLA_FLAGS"] == f"--{option}=true"
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    assert not install()  # backend initialised: too late to set the flag
    with pytest.warns(UserWarning, match="cpu_jit"):
        assert not install(warn=True)
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_enable_fast_math=false"
    monkeypatch.setenv(_xla.OPT_OUT_ENV, "1")
    assert not install()


def test_import_installs_only_the_ynn_flag():
    """In a fresh interpreter, ``import chomp_jax`` appends exactly the YNNPACK flag."""
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", _xla.OPT_OUT_ENV)}
    env["XLA_FLAGS"] = "--xla_cpu_enable_fast_math=false"
    code = "import os, chomp_jax, jax; jax.devices(); print(os.environ['XLA_FLAGS'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == (
        "--xla_cpu_enable_fast_math=false --xla_cpu_experimental_ynn_fusion_type=")


def test_cpu_jit_merges_options_and_matches_jit():
    f = lambda x: jax.numpy.sin(x) * 2  # noqa: E731
    g = _xla.cpu_jit(f, compiler_options={"xla_cpu_enable_fast_math": False})
    x = np.linspace(0, 1, 5)
    np.testing.assert_array_equal(g(x), jax.jit(f)(x))
    assert g.lower(x) is not None
