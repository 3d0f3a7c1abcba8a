"""Thrusters, thrust allocation and joint drives (uvms.actuation).

Cross-checks: the pool geometry against the published Eq. (26); the compiled
bounded allocator against scipy's bounded least squares and against the
clipped pseudo-inverse it must never lose to; the motor constants against the
datasheets' own stall torque and no-load speed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from uvms.actuation.motors import (
    DCMotor,
    Gearhead,
    JointDrive,
    amax22_110121,
    paper_joint_drives,
    re25_118752,
)
from uvms.actuation.thrusters import (
    BoundedLSQAllocator,
    PseudoInverseAllocator,
    Thruster,
    ThrusterDynamics,
    compare_allocators,
    configuration_matrix,
    pool_vehicle_thrusters,
    wrench_loss,
)
from uvms.errors import ConfigError, PhysicsError, ShapeError

# Eq. (26), B1⁺ as printed: rows T1..T6, columns x, y, z, ψ.
EQ26_B1_PINV = np.array(
    [
        [0.5, 0, 0, 0],
        [0.5, 0, 0, 0],
        [0, -0.5, 0, 0.6757],
        [0, 0.5, 0, 0.6757],
        [0, 0, 0.5, 0],
        [0, 0, 0.5, 0],
    ]
)

THR = pool_vehicle_thrusters()
B = configuration_matrix(THR)
PINV = PseudoInverseAllocator(THR)
BLSQ = BoundedLSQAllocator(THR)
LO = np.full(6, -10.0)
HI = np.full(6, 30.0)

wrenches = st.lists(
    st.floats(-200.0, 200.0, allow_nan=False, allow_infinity=False), min_size=4, max_size=4
).map(np.array)
failures = st.one_of(st.none(), st.integers(0, 5))


def _mask(j):
    m = np.zeros(6, dtype=bool)
    if j is not None:
        m[j] = True
    return m


def _scipy_residual(Bm, tau, lo, hi, failed=None):
    keep = np.ones(Bm.shape[1], dtype=bool) if failed is None else ~failed
    r = lsq_linear(Bm[:, keep], tau, bounds=(lo[keep], hi[keep]), method="bvls", tol=1e-13)
    return np.linalg.norm(Bm[:, keep] @ r.x - tau)


# ----------------------------------------------------------------------------- geometry


def test_pool_layout_reproduces_eq26_to_4_decimals():
    np.testing.assert_allclose(np.linalg.pinv(B), EQ26_B1_PINV, atol=5e-5, rtol=0)
    np.testing.assert_allclose(PINV.B_pinv, EQ26_B1_PINV, atol=5e-5, rtol=0)


def test_pool_layout_fits_inside_the_table1_hull():
    # Table 1: L × H × W = 1.7 × 0.9 × 1.1 m; body frame x fwd, y stbd, z down.
    half = np.array([1.7, 1.1, 0.9]) / 2
    for t in THR:
        assert np.all(np.abs(t.position) <= half), t
    assert [t.f_max for t in THR] == [30.0] * 6 and [t.f_min for t in THR] == [-10.0] * 6


def test_yaw_row_is_lever_arm_cross_product():
    # A thruster pushing +y at x = +1 m gives +1 N·m of yaw per N (NED: nose to starboard).
    t = Thruster("t", (1.0, 0.3, 0.2), (0.0, 1.0, 0.0))
    np.testing.assert_allclose(configuration_matrix([t])[:, 0], [0, 1, 0, 1.0])
    t = Thruster("t", (0.0, 0.5, 0.0), (1.0, 0.0, 0.0))
    np.testing.assert_allclose(configuration_matrix([t])[:, 0], [1, 0, 0, -0.5])


# ----------------------------------------------------------------------------- allocation


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-10.0, 30.0), min_size=6, max_size=6).map(np.array))
def test_achievable_wrench_is_reproduced(f_true):
    tau = B @ f_true  # achievable by construction
    np.testing.assert_allclose(B @ PINV.B_pinv @ tau, tau, atol=1e-9)
    f, achieved = BLSQ.allocate(tau)
    np.testing.assert_allclose(achieved, tau, atol=1e-6)
    fp, achieved_p = PINV.allocate(tau)
    if np.all((PINV.B_pinv @ tau >= -10.0) & (PINV.B_pinv @ tau <= 30.0)):
        np.testing.assert_allclose(achieved_p, tau, atol=1e-9)
        np.testing.assert_allclose(f, fp, atol=1e-6)  # min-norm tie-break = B⁺τ


@settings(max_examples=80, deadline=None)
@given(wrenches, failures)
def test_limits_never_exceeded(tau, j):
    failed = _mask(j)
    for alloc in (PINV.with_failed(failed), BLSQ.with_failed(failed)):
        f, achieved = alloc.allocate(tau)
        assert np.all(f >= LO - 1e-12) and np.all(f <= HI + 1e-12)
        assert np.all(f[failed] == 0.0)
        np.testing.assert_allclose(achieved, B @ f, atol=1e-12)


@settings(max_examples=80, deadline=None)
@given(wrenches, failures)
def test_bounded_never_loses_more_than_clipped_pinv_and_matches_scipy(tau, j):
    failed = _mask(j)
    _, wp = PINV.with_failed(failed).allocate(tau)
    _, wb = BLSQ.with_failed(failed).allocate(tau)
    loss_p, loss_b = np.linalg.norm(tau - wp), np.linalg.norm(tau - wb)
    tol = 1e-6 * (1.0 + np.linalg.norm(tau))
    assert loss_b <= loss_p + tol
    assert abs(loss_b - _scipy_residual(B, tau, LO, HI, failed if j is not None else None)) <= tol


@settings(max_examples=60, deadline=None)
@given(
    st.integers(4, 8),
    st.integers(0, 2**31 - 1),
    st.lists(st.floats(-300.0, 300.0), min_size=4, max_size=4).map(np.array),
)
def test_bounded_matches_scipy_on_random_redundant_layouts(n, seed, tau):
    rng = np.random.default_rng(seed)
    Bm = rng.normal(size=(4, n))
    lo = -rng.uniform(0.5, 20.0, n)
    hi = rng.uniform(0.5, 40.0, n)
    alloc = BoundedLSQAllocator.from_matrix(Bm, lo, hi)
    f, w = alloc.allocate(tau)
    assert np.all(f >= lo - 1e-12) and np.all(f <= hi + 1e-12)
    ref = _scipy_residual(Bm, tau, lo, hi)
    assert abs(np.linalg.norm(w - tau) - ref) <= 1e-6 * (1.0 + np.linalg.norm(tau))


def test_min_norm_tie_break_for_identical_thrusters():
    rng = np.random.default_rng(3)
    F, _ = BLSQ.allocate_many(rng.uniform(-150, 150, (2000, 4)))
    assert np.array_equal(F[:, 0], F[:, 1]) and np.array_equal(F[:, 4], F[:, 5])
    assert BLSQ.groups == ((0, 1), (2,), (3,), (4, 5))


def test_min_norm_tie_break_on_generic_redundant_layout():
    # No identical columns: the ε tie-break must still give the min-norm B⁺τ inside the box.
    rng = np.random.default_rng(7)
    Bm = rng.normal(size=(4, 7))
    alloc = BoundedLSQAllocator.from_matrix(Bm, -50.0, 50.0)
    for _ in range(50):
        tau = rng.normal(size=4) * 5
        f, _ = alloc.allocate(tau)
        np.testing.assert_allclose(f, np.linalg.pinv(Bm) @ tau, atol=1e-4)


def test_pure_sway_saturation_known_answer():
    # Y = 40 N: T3 (pointing −y) would need −20 N but saturates at −10 N backward.
    tau = np.array([0.0, 40.0, 0.0, 0.0])
    _, wp = PINV.allocate(tau)
    np.testing.assert_allclose(wp, [0, 30, 0, 0.74 * 10], atol=1e-12)
    # Bounded: f3 = −10, f4 minimises (f4 − 30)² + a²(f4 − 10)², a = 0.74.
    a2 = 0.74**2
    f4 = (30 + a2 * 10) / (1 + a2)
    f, wb = BLSQ.allocate(tau)
    np.testing.assert_allclose(f, [0, 0, -10, f4, 0, 0], atol=1e-6)
    loss = compare_allocators(tau[None, :], {"pinv": PINV, "blsq": BLSQ})
    assert list(loss) == ["pinv", "blsq"]
    assert loss["pinv"][0] == pytest.approx(math.hypot(10, 7.4))
    assert loss["blsq"][0] < loss["pinv"][0] - 0.5


def test_failure_reallocates_with_least_squares_residual():
    # T3 failed: with no saturation, the residual is orthogonal to what the healthy
    # thrusters can produce (normal equations), for both allocators.
    failed = _mask(2)
    Bh = B * (~failed)
    rng = np.random.default_rng(11)
    for alloc in (PINV.with_failed(failed), BLSQ.with_failed(failed)):
        for _ in range(30):
            tau = rng.normal(size=4) * 3
            f, w = alloc.allocate(tau)
            assert f[2] == 0.0
            np.testing.assert_allclose(Bh.T @ (tau - w), 0.0, atol=1e-6)
    # The sway/yaw pair is now coupled: a pure yaw command cannot be met.
    _, w = BLSQ.with_failed(failed).allocate(np.array([0, 0, 0, 10.0]))
    assert np.linalg.norm(np.array([0, 0, 0, 10.0]) - w) > 1.0


def test_wrench_loss_batch_equals_single_calls():
    rng = np.random.default_rng(5)
    taus = rng.uniform(-120, 120, (200, 4))
    for alloc in (PINV, BLSQ):
        single = np.array([np.linalg.norm(t - alloc.allocate(t)[1]) for t in taus])
        np.testing.assert_allclose(wrench_loss(alloc, taus), single, atol=1e-12)
    loss = compare_allocators(taus, {"pinv": PINV, "blsq": BLSQ})
    assert np.all(loss["blsq"] <= loss["pinv"] + 1e-6)


def test_allocator_input_validation():
    with pytest.raises(ShapeError, match="tau_v"):
        BLSQ.allocate(np.zeros(3))
    with pytest.raises(ShapeError, match="failed"):
        BLSQ.with_failed(np.zeros(5, dtype=bool))
    with pytest.raises(ShapeError, match="failed"):
        PINV.with_failed(np.zeros(6))
    with pytest.raises(PhysicsError, match="f_min"):
        BoundedLSQAllocator.from_matrix(B, 1.0, 30.0)
    with pytest.raises(ConfigError, match="weights"):
        BoundedLSQAllocator(THR, weights=[1, 1, 1, -1])
    with pytest.raises(TypeError):
        BoundedLSQAllocator(THR, wieghts=[1, 1, 1, 1])
    with pytest.raises(PhysicsError, match="unit vector"):
        Thruster("bad", (0, 0, 0), (1.0, 1.0, 0.0))
    with pytest.raises(PhysicsError, match="f_min <= 0 <= f_max"):
        Thruster("bad", (0, 0, 0), (1.0, 0, 0), f_max=-1.0)
    with pytest.raises(ShapeError, match="position"):
        Thruster("bad", (0, 0), (1.0, 0, 0))


def test_all_thrusters_failed_gives_zero():
    dead = BLSQ.with_failed(np.ones(6, dtype=bool))
    f, w = dead.allocate(np.array([10.0, 1, 2, 3]))
    assert np.all(f == 0) and np.all(w == 0)


# ----------------------------------------------------------------------------- dynamics


def test_thruster_lag_matches_continuous_first_order():
    tc, T = 0.05, 1e-3
    thr = pool_vehicle_thrusters(time_constant=tc)
    dyn = ThrusterDynamics(thr, T)
    state = dyn.reset()
    cmd = np.full(6, 20.0)
    for k in range(200):
        mean = dyn.apply(state, cmd)
        t0, t1 = k * T, (k + 1) * T
        # Continuous step response 20(1 − e^{−t/τ}) and its average over the period.
        exact_end = 20.0 * (1 - math.exp(-t1 / tc))
        exact_mean = 20.0 * (1 - tc / T * (math.exp(-t0 / tc) - math.exp(-t1 / tc)))
        np.testing.assert_allclose(state, exact_end, rtol=1e-12)
        np.testing.assert_allclose(mean, exact_mean, rtol=1e-12)


def test_thruster_deadband_and_passthrough():
    dyn = ThrusterDynamics(pool_vehicle_thrusters(deadband=0.5), 1e-4)
    state = dyn.reset()
    out = dyn.apply(state, np.array([0.4, -0.4, 0.6, -0.6, 30.0, -10.0]))
    np.testing.assert_array_equal(out, [0, 0, 0.6, -0.6, 30.0, -10.0])


# ----------------------------------------------------------------------------- motors

RPM = 2 * math.pi / 60


@pytest.mark.parametrize("motor", [re25_118752(), amax22_110121()], ids=lambda m: m.name)
def test_motor_constants_reproduce_datasheet_stall_torque_and_no_load_speed(motor):
    # Independent datasheet lines: R, k_t, k_n, I_0 versus the stated operating points.
    assert motor.stall_torque() == pytest.approx(motor.stated_stall_torque, rel=0.01)
    assert motor.no_load_speed() == pytest.approx(motor.stated_no_load_speed, rel=0.03)
    # SI: k_t [N·m/A] = k_e [V·s/rad] = 1/k_n.
    assert motor.torque_constant * motor.speed_constant == pytest.approx(1.0, rel=0.005)


def test_datasheet_numbers_in_catalogue_units():
    re25, amax = re25_118752(), amax22_110121()
    assert re25.stated_stall_torque == pytest.approx(0.243)
    assert re25.stated_no_load_speed / RPM == pytest.approx(9560)
    assert amax.stated_stall_torque == pytest.approx(0.0243)
    assert amax.stated_no_load_speed / RPM == pytest.approx(10400)


def test_joint_drive_decomposition_and_limits():
    drives = paper_joint_drives()
    assert drives.n == 5
    rng = np.random.default_rng(2)
    for _ in range(20):
        u = rng.uniform(-8, 8, 5)
        qd = rng.uniform(-3, 3, 5)
        tau = drives.volts_to_torque(u, qd)
        np.testing.assert_allclose(
            tau,
            drives.stall_torque_per_volt * np.clip(u, -5, 5) - drives.back_emf_damping * qd,
            rtol=1e-12,
        )
        np.testing.assert_allclose(
            tau,
            [d.volts_to_torque(a, b) for d, a, b in zip(drives.drives, u, qd, strict=True)],
            rtol=1e-12,
        )
    for d in drives.drives:
        # Standstill at full command: the motor's stall torque at K_a·5 V through the gear.
        assert d.max_torque == pytest.approx(
            d.gear.reduction * d.gear.efficiency * d.motor.stall_torque(d.drive_gain * 5.0)
        )
        assert d.volts_to_torque(5.0, d.max_speed) == pytest.approx(0.0, abs=1e-12)
        assert d.volts_to_torque(9.0, 0.3) == d.volts_to_torque(5.0, 0.3)


def test_joint_drive_never_creates_energy():
    # Motoring quadrant: mechanical power out ≤ electrical power in.
    d = paper_joint_drives().drives[0]
    m, g = d.motor, d.gear
    for u in (1.0, 3.0, 5.0):
        for frac in (0.1, 0.5, 0.9):
            qd = frac * d.drive_gain * u / (m.back_emf_constant * g.reduction)
            v_m = d.drive_gain * u
            i = (v_m - m.back_emf_constant * g.reduction * qd) / m.terminal_resistance
            p_el = v_m * i
            p_mech = d.volts_to_torque(u, qd) * qd
            assert 0.0 < p_mech <= p_el


def test_motor_validation():
    with pytest.raises(PhysicsError, match="terminal_resistance"):
        DCMotor("m", 24.0, 0.0, 0.02, 40.0, 1e-6)
    with pytest.raises(PhysicsError, match="efficiency"):
        Gearhead("g", 10.0, 1.2)
    with pytest.raises(PhysicsError, match="drive_gain"):
        JointDrive(re25_118752(), Gearhead("g", 10.0, 0.8), drive_gain=-1.0)
    with pytest.raises(ShapeError, match="volts"):
        paper_joint_drives().volts_to_torque(np.zeros(4), np.zeros(5))
