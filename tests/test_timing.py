"""chomp_jax.timing: limits loading, the spline through the waypoints, time parameterization.

References are independent of the code under test: SciPy's CubicSpline for the spline,
finite differences of the sampled positions at 1 kHz for the limits, toppra (PyPI) for the
time-optimal duration under velocity and acceleration limits.
"""

import functools
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import SHARED_MBM
from scipy.interpolate import CubicSpline as SciSpline
from scipy.spatial import cKDTree

from chomp_jax.timing import (
    STATUS_NAMES,
    JointLimits,
    fit_spline,
    joint_limits,
    load_limits,
    spline_derivatives,
    spline_eval,
    spline_points,
    time_parameterize,
    urdf_velocity_limits,
    valid_samples,
)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PANDA_YAML = os.path.join(ROOT, "configs", "limits", "panda.yaml")
PANDA_URDF = os.path.join(SHARED_MBM, "panda", "panda.urdf")
needs_panda = pytest.mark.skipif(not os.path.isfile(PANDA_URDF), reason="Panda URDF missing")
JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
V_URDF = [2.3925] * 4 + [2.871] * 3
A_PANDA = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
J_PANDA = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]
LIMITS = joint_limits(V_URDF, A_PANDA, J_PANDA, JOINTS)  # the Panda's, without the files
TP = jax.jit(time_parameterize, static_argnames=("dt", "num_samples", "max_duration", "grid"))
FD_TOL = 1e-6  # relative: finite differences at 1 kHz may exceed a limit by at most this

# A real Panda result: chomp_jax.solve(problem, Chomp(), key(0), num_waypoints=32,
# num_seeds=4) on MotionBenchMaker panda/box problem 0001 (status success), 6 decimals.
PANDA_BOX_0001 = np.array([
    [0.000000, -0.785000, 0.000000, -2.356000, 0.000000, 1.571000, 0.785000],
    [0.011572, -0.698408, 0.000799, -2.395883, -0.015900, 1.596171, 0.813204],
    [0.023278, -0.611619, 0.001774, -2.433253, -0.031726, 1.621689, 0.840712],
    [0.035225, -0.524569, 0.003062, -2.465868, -0.047406, 1.647824, 0.866877],
    [0.047490, -0.437379, 0.004763, -2.492000, -0.062881, 1.674762, 0.891092],
    [0.060127, -0.350176, 0.006945, -2.510620, -0.078117, 1.702599, 0.912797],
    [0.073164, -0.263094, 0.009648, -2.521228, -0.093100, 1.731370, 0.931473],
    [0.086604, -0.176255, 0.012884, -2.523662, -0.107827, 1.761073, 0.946641],
    [0.100435, -0.089756, 0.016649, -2.517962, -0.122294, 1.791679, 0.957865],
    [0.114633, -0.003666, 0.020927, -2.504307, -0.136500, 1.823141, 0.964751],
    [0.129169, 0.081976, 0.025699, -2.482964, -0.150443, 1.855400, 0.966942],
    [0.144013, 0.167147, 0.030942, -2.454247, -0.164124, 1.888393, 0.964127],
    [0.159134, 0.251838, 0.036636, -2.418497, -0.177542, 1.922050, 0.956035],
    [0.174504, 0.336042, 0.042758, -2.376062, -0.190696, 1.956303, 0.942440],
    [0.190092, 0.419749, 0.049287, -2.327283, -0.203585, 1.991090, 0.923161],
    [0.205864, 0.502946, 0.056196, -2.272494, -0.216205, 2.026351, 0.898069],
    [0.221784, 0.585617, 0.063458, -2.212030, -0.228554, 2.062030, 0.867082],
    [0.237819, 0.667757, 0.071046, -2.146236, -0.240630, 2.098068, 0.830169],
    [0.253936, 0.749365, 0.078931, -2.075468, -0.252430, 2.134405, 0.787354],
    [0.270100, 0.830444, 0.087087, -2.000086, -0.263951, 2.170980, 0.738717],
    [0.286280, 0.911000, 0.095486, -1.920454, -0.275189, 2.207731, 0.684396],
    [0.302441, 0.991040, 0.104099, -1.836937, -0.286143, 2.244597, 0.624588],
    [0.318550, 1.070571, 0.112899, -1.749901, -0.296808, 2.281513, 0.559554],
    [0.334574, 1.149603, 0.121857, -1.659713, -0.307183, 2.318419, 0.489612],
    [0.350477, 1.228143, 0.130946, -1.566741, -0.317263, 2.355252, 0.415144],
    [0.366227, 1.306198, 0.140137, -1.471350, -0.327046, 2.391948, 0.336591],
    [0.381790, 1.383780, 0.149401, -1.373908, -0.336529, 2.428447, 0.254445],
    [0.397113, 1.460898, 0.158694, -1.274780, -0.345712, 2.464688, 0.169252],
    [0.412110, 1.537547, 0.167938, -1.174309, -0.354601, 2.500624, 0.081599],
    [0.426626, 1.613647, 0.177008, -1.072767, -0.363218, 2.536248, -0.007896],
    [0.440461, 1.688910, 0.185763, -0.970271, -0.371609, 2.571628, -0.098595],
    [0.453445, 1.762800, 0.194126, -0.866785, -0.379852, 2.606928, -0.189861],
])


def random_paths(n, seed=0, num_waypoints=32, amplitude=0.6):
    """Smooth random joint paths: a straight line plus a few sine bumps per joint."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, num_waypoints)[None, :, None]
    start, goal = rng.uniform(-1.5, 1.5, (2, n, 1, 7))
    out = (1 - s) * start + s * goal
    for k in (1, 2, 3):
        out = out + amplitude / k * rng.normal(size=(n, 1, 7)) * np.sin(k * np.pi * s)
    return out


def fd_ratios(q, limits, dt):
    """Peak |finite difference| / limit of velocity, acceleration and jerk, per joint."""
    d = [np.diff(q, k, axis=0) / dt**k for k in (1, 2, 3)]
    lims = [np.asarray(x) for x in (limits.velocity, limits.acceleration, limits.jerk)]
    return [np.abs(x).max(axis=0) / lim for x, lim in zip(d, lims, strict=True)]


def toppra_duration(waypoints, limits, gridpoints=2000):
    """toppra's time-optimal duration of the natural spline (uniform knots) under v and a."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    vel, acc = np.asarray(limits.velocity), np.asarray(limits.acceleration)
    path = ta.SplineInterpolator(np.linspace(0, 1, len(waypoints)), np.asarray(waypoints),
                                 bc_type="natural")
    cons = [constraint.JointVelocityConstraint(np.stack([-vel, vel], 1)),
            constraint.JointAccelerationConstraint(np.stack([-acc, acc], 1))]
    inst = algo.TOPPRA(cons, path, gridpoints=np.linspace(0, 1, gridpoints),
                       parametrizer="ParametrizeConstAccel")
    return float(inst.compute_trajectory().duration)


@functools.cache
def timed_batch(dt, jerk=True, seed=0, n=6):
    lim = LIMITS if jerk else LIMITS.replace(jerk=jnp.full(7, jnp.inf))
    paths = random_paths(n, seed)
    fn = jax.jit(jax.vmap(lambda w: time_parameterize(w, lim, dt)))
    return paths, jax.device_get(fn(jnp.asarray(paths)))


def unbatch(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


# --- limits ------------------------------------------------------------------------------


@needs_panda
def test_urdf_velocity_limits_are_read_per_joint():
    vel = urdf_velocity_limits(PANDA_URDF)
    assert tuple(vel) == JOINTS  # revolute joints with a velocity, document order
    np.testing.assert_array_equal(list(vel.values()), V_URDF)


@needs_panda
def test_load_limits_panda_urdf_and_yaml():
    lim = load_limits(PANDA_URDF, PANDA_YAML, joint_names=JOINTS)
    assert isinstance(lim, JointLimits) and lim.joint_names == JOINTS and lim.unbounded == ()
    np.testing.assert_array_equal(lim.velocity, V_URDF)
    np.testing.assert_array_equal(lim.acceleration, A_PANDA)
    np.testing.assert_array_equal(lim.jerk, J_PANDA)
    # Default joint names: the URDF's; overrides win, as a mapping, a list or a number.
    lim2 = load_limits(PANDA_URDF, PANDA_YAML, overrides={
        "velocity": {"panda_joint5": 2.61}, "acceleration": [1, 2, 3, 4, 5, 6, 7],
        "jerk": float("inf")})
    assert lim2.joint_names == JOINTS
    np.testing.assert_array_equal(lim2.velocity, V_URDF[:4] + [2.61] + V_URDF[5:])
    np.testing.assert_array_equal(lim2.acceleration, np.arange(1, 8))
    assert np.all(np.isinf(lim2.jerk))
    # A subset, in the caller's order.
    lim3 = load_limits(PANDA_URDF, PANDA_YAML, joint_names=("panda_joint7", "panda_joint2"))
    np.testing.assert_array_equal(lim3.acceleration, [20.0, 7.5])
    # A pytree: jit sees the arrays, not the names.
    assert len(jax.tree.leaves(lim)) == 3


@needs_panda
def test_load_limits_missing_is_an_error_or_explicitly_unbounded(tmp_path):
    partial = tmp_path / "partial.yaml"
    partial.write_text("acceleration: 10.0\n")
    with pytest.raises(ValueError, match=r"partial\.yaml: jerk\.panda_joint1: no jerk limit"):
        load_limits(PANDA_URDF, partial)
    lim = load_limits(PANDA_URDF, partial, missing="unbounded")
    assert np.all(np.isinf(lim.jerk)) and np.all(np.asarray(lim.acceleration) == 10.0)
    assert lim.unbounded == tuple(f"jerk:{j}" for j in JOINTS)
    with pytest.raises(ValueError, match=r"panda\.urdf: acceleration\.panda_joint1"):
        load_limits(PANDA_URDF)  # no YAML: no acceleration anywhere


@needs_panda
@pytest.mark.parametrize(("text", "pattern"), [
    ("acceleration:\n  panda_joint9: 1.0\n", r"bad\.yaml: acceleration: unknown joint 'panda_j"),
    ("jerk: [1, 2, 3]\n", r"bad\.yaml: jerk: 3 values for 7 joints"),
    ("acceleration:\n  panda_joint2: -1\n", r"bad\.yaml: acceleration\.panda_joint2: .*positive"),
    ("acceleration:\n  panda_joint2: fast\n", r"bad\.yaml: acceleration\.panda_joint2"),
    ("accel: 1.0\n", r"bad\.yaml: unknown key 'accel'"),
    ("[1, 2]\n", r"bad\.yaml: expected a mapping"),
    ("a: [1\n", r"bad\.yaml: cannot read limits YAML"),
])
def test_load_limits_errors_name_file_and_key(tmp_path, text, pattern):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(ValueError, match=pattern) as info:
        load_limits(PANDA_URDF, bad)
    assert "\n" not in str(info.value)


@needs_panda
def test_load_limits_bad_urdf_and_joint(tmp_path):
    with pytest.raises(ValueError, match="no joint named 'elbow'"):
        load_limits(PANDA_URDF, PANDA_YAML, joint_names=("elbow",))
    with pytest.raises(ValueError, match="cannot read URDF"):
        load_limits(tmp_path / "nope.urdf", PANDA_YAML)
    bad = tmp_path / "robot.urdf"
    bad.write_text('<robot><joint name="j" type="revolute"><limit velocity="-1"/></joint></robot>')
    with pytest.raises(ValueError, match=r"robot\.urdf: joint 'j': <limit velocity"):
        load_limits(bad)
    with pytest.raises(ValueError, match="missing"):
        load_limits(PANDA_URDF, PANDA_YAML, missing="guess")


def test_joint_limits_checks_values():
    with pytest.raises(ValueError, match="acceleration: limits must be positive"):
        joint_limits(1.0, [1.0, 0.0])
    with pytest.raises(ValueError, match="jerk: expected 2 values"):
        joint_limits([1.0, 1.0], 1.0, [1.0, 1.0, 1.0])
    lim = joint_limits([1.0, 2.0], 3.0)
    np.testing.assert_array_equal(lim.acceleration, [3.0, 3.0])
    assert np.all(np.isinf(lim.jerk))


# --- spline ------------------------------------------------------------------------------


@pytest.mark.parametrize(("knots", "bc"), [("uniform", "natural"), ("chord", "natural"),
                                           ("uniform", "clamped")])
def test_spline_matches_scipy_and_passes_through_waypoints(knots, bc):
    wp = random_paths(1, seed=3, num_waypoints=12)[0]
    sp = fit_spline(jnp.asarray(wp), knots=knots, bc=bc)
    np.testing.assert_allclose(spline_eval(sp, sp.knots), wp, atol=1e-12)
    ref = SciSpline(np.asarray(sp.knots), wp, bc_type="natural" if bc == "natural" else "clamped")
    if knots == "uniform":
        np.testing.assert_allclose(sp.knots, np.linspace(0, 1, 12), atol=1e-15)
    else:
        chord = np.linalg.norm(np.diff(wp, axis=0), axis=1)
        np.testing.assert_allclose(sp.knots, np.r_[0, np.cumsum(chord)] / chord.sum(), atol=1e-12)
    s = np.linspace(0, 1, 1001)
    derivs = np.asarray(spline_derivatives(sp, jnp.asarray(s)))
    for k in range(3):
        np.testing.assert_allclose(derivs[k], ref(s, k), atol=1e-9 * 10**k)
        np.testing.assert_allclose(spline_eval(sp, jnp.asarray(s), k), derivs[k], atol=1e-12)
    if bc == "natural":
        np.testing.assert_allclose(derivs[2][[0, -1]], 0.0, atol=1e-9)
    else:
        np.testing.assert_allclose(derivs[1][[0, -1]], 0.0, atol=1e-9)


def test_spline_points_uniform_and_arclength():
    # Jitted (static sizes and spacing): op by op, the arclength inversion costs more.
    points = jax.jit(spline_points, static_argnums=1, static_argnames="spacing")
    wp = random_paths(3, seed=4)
    pts, s = jax.jit(jax.vmap(lambda w: spline_points(w, 31 * 8 + 1)))(jnp.asarray(wp))
    assert pts.shape == (3, 249, 7) and s.shape == (3, 249)
    np.testing.assert_allclose(pts[:, ::8], wp, atol=1e-12)  # every waypoint is a sample
    ref = SciSpline(np.linspace(0, 1, 32), wp[1], bc_type="natural")
    np.testing.assert_allclose(pts[1], ref(np.asarray(s[1])), atol=1e-10)

    pts_a, s_a = map(np.asarray, points(jnp.asarray(wp[0]), 400, spacing="arclength"))
    np.testing.assert_allclose(pts_a, SciSpline(np.linspace(0, 1, 32), wp[0],
                                                bc_type="natural")(s_a), atol=1e-10)
    np.testing.assert_allclose(pts_a[[0, -1]], wp[0][[0, -1]], atol=1e-12)
    assert np.all(np.diff(s_a) > 0)
    step = np.abs(np.diff(pts_a, axis=0)).max(axis=1)  # the fine check's measure
    assert step.max() < 1.05 * step.mean() and step.min() > 0.9 * step.mean()
    # The uniform-in-s samples are much less even on the same path.
    step_u = np.abs(np.diff(np.asarray(points(jnp.asarray(wp[0]), 400)[0]),
                            axis=0)).max(axis=1)
    assert step_u.max() / step_u.mean() > step.max() / step.mean()


# --- time parameterization ---------------------------------------------------------------


@pytest.mark.parametrize("jerk", [True, False])
def test_limits_hold_at_1khz_on_random_paths(jerk):
    dt = 1e-3
    paths, batch = timed_batch(dt, jerk)
    lim = LIMITS if jerk else LIMITS.replace(jerk=jnp.full(7, jnp.inf))
    assert np.all(batch.ok), [STATUS_NAMES[c] for c in batch.status]
    for i, wp in enumerate(paths):
        tr = valid_samples(unbatch(batch, i))
        q = tr["position"]
        rv, ra, rj = fd_ratios(q, lim, dt)
        assert rv.max() <= 1 + FD_TOL and ra.max() <= 1 + FD_TOL
        if jerk:
            assert rj.max() <= 1 + FD_TOL
        assert max(rv.max(), ra.max()) > 0.97  # and it is fast: some limit is reached
        # The reported peaks agree with the samples and respect the limits.
        assert np.all(batch.velocity_ratio[i] <= 1) and np.all(batch.acceleration_ratio[i] <= 1)
        assert np.all(batch.jerk_ratio[i] <= 1)
        np.testing.assert_allclose(rv, batch.velocity_ratio[i], atol=2e-3)
        # Endpoints: start and goal, at rest (zero acceleration too when jerk is limited).
        np.testing.assert_allclose(q[0], wp[0], atol=1e-12)
        np.testing.assert_allclose(q[-1], wp[-1], atol=1e-12)
        np.testing.assert_array_equal(tr["velocity"][[0, -1]], 0.0)
        if jerk:
            np.testing.assert_allclose(tr["acceleration"][[0, -1]], 0.0, atol=1e-9)
        # Samples are on the natural spline through the waypoints (SciPy's).
        dense = SciSpline(np.linspace(0, 1, 32), wp, bc_type="natural")(np.linspace(0, 1, 200001))
        dist, _ = cKDTree(dense).query(q)
        assert dist.max() < 5e-5
        # The returned derivatives are those of the positions (central differences).
        np.testing.assert_allclose((q[2:] - q[:-2]) / (2 * dt), tr["velocity"][1:-1],
                                   atol=1e-2 * np.asarray(lim.velocity).max())
        n = int(batch.length[i])
        assert batch.duration[i] == pytest.approx((n - 1) * dt)
        np.testing.assert_allclose(tr["time"], np.arange(n) * dt, atol=1e-12)
        pad = unbatch(batch, i)
        assert np.abs(pad.position[n:] - wp[-1]).max() < 1e-12
        assert np.all(pad.velocity[n:] == 0) and np.all(pad.jerk[n:] == 0)


def test_against_toppra_time_optimal_duration():
    dt = 1e-3
    paths, with_jerk = timed_batch(dt, True)
    _, without = timed_batch(dt, False)
    for i, wp in enumerate(paths):
        opt = toppra_duration(wp, LIMITS)
        ours, ours_j = float(without.duration[i]), float(with_jerk.duration[i])
        assert ours >= opt * (1 - 2e-3), (i, ours, opt)  # never faster than the optimum
        assert ours <= 1.10 * opt, (i, ours, opt)  # with jerk off, at most 10 % slower
        assert ours_j >= ours - dt
    ratio = without.duration / np.array([toppra_duration(w, LIMITS) for w in paths])
    assert np.median(ratio) < 1.03


def test_real_panda_path_limits_at_1khz_and_toppra():
    dt = 1e-3
    tr = TP(jnp.asarray(PANDA_BOX_0001), LIMITS, dt)
    assert bool(tr.ok)
    q = valid_samples(tr)["position"]
    rv, ra, rj = fd_ratios(q, LIMITS, dt)
    assert max(rv.max(), ra.max(), rj.max()) <= 1 + FD_TOL
    opt = toppra_duration(PANDA_BOX_0001, LIMITS)
    nojerk = TP(jnp.asarray(PANDA_BOX_0001), LIMITS.replace(jerk=jnp.full(7, jnp.inf)), dt)
    assert opt * (1 - 2e-3) <= float(nojerk.duration) <= 1.10 * opt
    assert float(tr.duration) >= opt * (1 - 2e-3)
    # 10 ms control period: same motion, duration rounded up to a whole period.
    tr10 = TP(jnp.asarray(PANDA_BOX_0001), LIMITS, 0.01)
    assert float(tr.duration) - 1e-9 <= float(tr10.duration) <= float(tr.duration) + 0.01 + 1e-9
    assert int(tr10.length) == round(float(tr10.duration) / 0.01) + 1


def test_tight_jerk_limit_binds_and_holds():
    wp = jnp.asarray(random_paths(1, seed=7)[0])
    tight = LIMITS.replace(jerk=jnp.full(7, 60.0))
    tr = TP(wp, tight, 1e-3)
    loose = TP(wp, LIMITS, 1e-3)
    assert bool(tr.ok) and float(tr.duration) > float(loose.duration)
    rv, ra, rj = fd_ratios(valid_samples(tr)["position"], tight, 1e-3)
    assert max(rv.max(), ra.max(), rj.max()) <= 1 + FD_TOL
    assert rj.max() > 0.9  # the jerk limit is what binds


def test_vmap_equals_per_path():
    paths, batch = timed_batch(1e-3, True)
    for i in (0, 3):
        one = jax.device_get(TP(jnp.asarray(paths[i]), LIMITS, 1e-3))
        for name, a, b in zip(one._fields, one, unbatch(batch, i), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=name)


def test_status_codes_and_errors():
    wp = jnp.asarray(random_paths(1, seed=1)[0])
    short = TP(wp, LIMITS, 0.01, num_samples=20)
    assert STATUS_NAMES[int(short.status)] == "too_long" and not bool(short.ok)
    assert short.position.shape == (20, 7) and int(short.length) == 20
    nan = TP(wp.at[3, 2].set(jnp.nan), LIMITS, 0.01)
    assert STATUS_NAMES[int(nan.status)] == "nonfinite"
    free = joint_limits(jnp.inf, jnp.inf)
    free = free.replace(velocity=jnp.full(7, jnp.inf), acceleration=jnp.full(7, jnp.inf),
                        jerk=jnp.full(7, jnp.inf))
    assert STATUS_NAMES[int(TP(wp, free, 0.01).status)] == "unbounded"
    # One joint unbounded is fine when the others limit the path.
    one_free = LIMITS.replace(velocity=LIMITS.velocity.at[0].set(jnp.inf),
                              acceleration=LIMITS.acceleration.at[0].set(jnp.inf))
    tr = TP(wp, one_free, 0.01)
    assert bool(tr.ok) and float(tr.velocity_ratio[0]) == 0.0
    # Standing still takes no time beyond the jerk filter.
    still = TP(jnp.zeros((32, 7)) + 0.3, LIMITS, 0.01)
    assert bool(still.ok) and float(still.duration) <= 0.01
    with pytest.raises(ValueError, match="limits.velocity: must be positive"):
        time_parameterize(wp, LIMITS.replace(velocity=-LIMITS.velocity), 0.01)
    with pytest.raises(ValueError, match="limits: 2 joints"):
        time_parameterize(wp, joint_limits([1.0, 1.0], 1.0), 0.01)
    with pytest.raises(ValueError, match="dt"):
        time_parameterize(wp, LIMITS, 0.0)


def test_float32_path_is_timed():
    wp = jnp.asarray(random_paths(1, seed=2)[0], jnp.float32)
    lim32 = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), LIMITS)
    tr = jax.jit(lambda w: time_parameterize(w, lim32, 0.01))(wp)
    ref = TP(jnp.asarray(wp, jnp.float64), LIMITS, 0.01)
    assert tr.position.dtype == jnp.float32 and bool(tr.ok)
    assert abs(float(tr.duration) - float(ref.duration)) <= 0.0100001
    assert np.all(np.asarray(tr.velocity_ratio) <= 1 + 1e-4)
