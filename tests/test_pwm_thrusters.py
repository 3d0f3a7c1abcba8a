"""Issue 18: T200 thrust from PWM (curve, inverse, deadband, voltage), thruster dynamics,
ArduSub's Vectored-6DOF numbering, and the PWM actuation path."""

from __future__ import annotations

import csv
from importlib import resources

import numpy as np
import pytest
from scipy import signal

from uvms.actuation.model_stage import ModelActuation
from uvms.actuation.pwm import CURVES, KGF, LinearThrustDynamics
from uvms.errors import ConfigError
from uvms.model import load

K_NUM = [6136.0, 108700.0]
K_DEN = [1.0, 89.0, 9258.0, 108700.0]


def _published():
    """The data file's rows, read with the csv module (not the curve's own parser)."""
    text = resources.files("uvms.actuation").joinpath("data/t200.csv").read_text("utf-8")
    rows = [r for r in csv.reader(ln for ln in text.splitlines() if not ln.startswith("#"))]
    return [(float(v), float(p), float(f)) for v, p, f in rows[1:]]


def test_curve_reproduces_the_published_points():
    rows = _published()
    assert len(rows) == 6 * 201
    curve = CURVES["t200"]
    for volts in (10.0, 12.0, 14.0, 16.0, 18.0, 20.0):
        pts = [(p, f) for v, p, f in rows if v == volts]
        p = np.array([x[0] for x in pts])
        f = np.array([x[1] for x in pts])
        np.testing.assert_allclose(curve(p, volts), f * KGF, rtol=0, atol=1e-12)
    # Blue Robotics' headline figures at 16 V: 5.25 kgf forward, 4.07 kgf reverse
    c16 = curve.at_voltage(16.0)
    assert c16.f_max == pytest.approx(5.25 * KGF)
    assert c16.f_min == pytest.approx(-4.07 * KGF)


def test_voltage_interpolation_is_linear_between_tables():
    curve = CURVES["t200"]
    p = np.arange(1100.0, 1901.0, 7.0)
    mid = curve(p, 15.0)
    np.testing.assert_allclose(mid, 0.5 * (curve(p, 14.0) + curve(p, 16.0)), atol=1e-12)
    assert curve.at_voltage(14.8).f_max < curve.at_voltage(16.0).f_max
    with pytest.raises(Exception, match="outside the 10..20 V"):
        curve.at_voltage(24.0)


@pytest.mark.parametrize("volts", [10.0, 14.8, 16.0, 20.0])
def test_inverse_round_trips_within_one_pwm_step(volts):
    c = CURVES["t200"].at_voltage(volts)
    step = np.abs(np.diff(c.table)).max()  # largest thrust change of one 1 µs step
    nz = c.table[c.table != 0.0]
    lo_gap = nz[nz < 0].max()
    hi_gap = nz[nz > 0].min()
    f = np.concatenate([np.linspace(c.f_min, lo_gap, 200), np.linspace(hi_gap, c.f_max, 200)])
    pwm = c.pwm(f)
    assert np.all(pwm == np.round(pwm))  # 1 µs resolution
    assert np.all(np.abs(c.thrust(pwm) - f) <= step + 1e-12)


def test_deadband_gives_zero_thrust():
    c = CURVES["t200"].at_voltage(16.0)
    assert np.all(c.thrust(np.arange(1472, 1529)) == 0.0)  # the published zero band at 16 V
    assert c.pwm(0.0)[0] == 1500.0
    wider = CURVES["t200"].at_voltage(16.0, deadband=50.0)
    assert np.all(wider.thrust(np.arange(1450, 1551)) == 0.0)
    assert wider.thrust(1560.0) > 0.0 and wider.thrust(1440.0) < 0.0


def _step_metrics(t, y):
    final = y[-1]
    rise = t[np.argmax(y >= 0.9 * final)] - t[np.argmax(y >= 0.1 * final)]
    over = max(0.0, y.max() / final - 1.0)
    out = np.flatnonzero(np.abs(y - final) > 0.02 * abs(final))
    settle = t[out[-1] + 1] if out.size else t[0]
    return rise, over, settle


def test_transfer_function_step_response_matches_scipy():
    T = 0.001
    dyn = LinearThrustDynamics(K_NUM, K_DEN, T, 1)
    st = dyn.reset()
    ours = np.array([dyn.apply(st, np.array([1.0]))[0] for _ in range(800)])
    # our values are period averages over [kT, (k+1)T]: compare with the average of scipy's
    # continuous step response over the same interval
    tt = np.linspace(0.0, 0.8, 80001)
    _, y = signal.step(signal.lti(K_NUM, K_DEN), T=tt)
    avg = np.array([np.trapezoid(y[100 * k : 100 * k + 101], tt[100 * k : 100 * k + 101]) / T
                    for k in range(800)])  # fmt: skip
    np.testing.assert_allclose(ours, avg, atol=2e-7)
    t_mid = (np.arange(800) + 0.5) * T
    r1, o1, s1 = _step_metrics(t_mid, ours)
    r2, o2, s2 = _step_metrics(tt, y)
    assert r1 == pytest.approx(r2, abs=2 * T)
    assert o1 == pytest.approx(o2, abs=1e-3)
    assert s1 == pytest.approx(s2, abs=2 * T)
    assert 0.15 < s2 < 0.25  # "settles in about 0.2 s"
    assert ours[-1] == pytest.approx(1.0, abs=1e-3)  # unit gain


def test_first_order_lag_matches_closed_form():
    tau, T = 0.05, 0.01
    dyn = LinearThrustDynamics([1.0], [tau, 1.0], T, 2)
    st = dyn.reset()
    u = np.array([3.0, -2.0])
    out = np.array([dyn.apply(st, u) for _ in range(30)])
    k = np.arange(30)
    # average of u (1 − e^{−t/τ}) over [kT, (k+1)T]
    exact = (
        u[None, :] * (1.0 - tau / T * (np.exp(-k * T / tau) - np.exp(-(k + 1) * T / tau)))[:, None]
    )
    np.testing.assert_allclose(out, exact, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dyn.output(st), u * (1 - np.exp(-30 * T / tau)), rtol=1e-12)


#: ArduSub AP_Motors6DOF.cpp, SUB_FRAME_VECTORED_6DOF: (roll, pitch, yaw, throttle, forward,
#: lateral) factor of motors 1..8; ArduPilot's SITL (SIM_Submarine.h) turns motor output into
#: body force (forward, lateral, −throttle) and moment (roll, pitch, yaw).
ARDUSUB_VECTORED_6DOF = [
    (0, 0, 1, 0, -1, 1),
    (0, 0, -1, 0, -1, -1),
    (0, 0, -1, 0, 1, 1),
    (0, 0, 1, 0, 1, -1),
    (1, -1, 0, -1, 0, 0),
    (-1, -1, 0, -1, 0, 0),
    (1, 1, 0, -1, 0, 0),
    (-1, 1, 0, -1, 0, 0),
]


def test_thruster_matrix_signs_follow_ardusub_motor_factors():
    plant = load("bluerov2-heavy-alpha5")
    B = plant.thruster_matrix()  # rows X, Y, Z, K, M, N
    assert [t.name for t in plant.spec.thrusters] == [f"T{i}" for i in range(1, 9)]
    for j, (roll, pitch, yaw, thr, fwd, lat) in enumerate(ARDUSUB_VECTORED_6DOF):
        expect = {0: fwd, 1: lat, 2: -thr, 3: roll, 4: pitch, 5: yaw}
        for row, sign in expect.items():
            if sign != 0:
                assert np.sign(B[row, j]) == sign, (j + 1, row)
        # each motor's force is along ArduSub's axes (the moments it does not list are the
        # small lever arms of the real geometry)
        for r in (0, 1) if j < 4 else (2,):
            assert abs(B[r, j]) > 0.5


def test_pwm_actuation_path_and_ideal_mode():
    plant = load("bluerov2-heavy-alpha5")
    T = 0.01
    pwm_act = ModelActuation(plant, T)
    ideal = ModelActuation(plant, T, thruster_model="ideal")
    assert pwm_act.channels == {"thrust": 8, "pwm": 8, "wrench_deficit": 6}
    assert "pwm" not in ideal.channels
    tau = np.zeros(plant.dof)
    tau[2] = 20.0  # 20 N down
    sp, si = pwm_act.reset(), ideal.reset()
    for _ in range(100):
        app_p, _, (f_p, pwm, _) = pwm_act.apply(sp, tau, 0.0)
        app_i, _, (f_i, _) = ideal.apply(si, tau, 0.0)
    assert np.all(pwm[4:] > 1500) and np.all(pwm[4:] == np.round(pwm[4:]))
    assert np.all(np.abs(pwm[:4] - 1500) <= 40)  # horizontals near neutral
    # after 1 s the lag has settled: the curve at the commanded PWM, within one µs step
    c = pwm_act.curves[4]
    np.testing.assert_allclose(f_p[4:], c.thrust(pwm[4:]), rtol=1e-6)
    assert app_p[2] == pytest.approx(20.0, abs=0.2)
    assert app_i[2] == pytest.approx(20.0, abs=1e-6)
    # first period: the lag holds the thrust back
    s0 = pwm_act.reset()
    app0, _, (f0, _, _) = pwm_act.apply(s0, tau, 0.0)
    assert 0.0 < app0[2] < 0.2 * 20.0


def test_battery_voltage_override_changes_limits():
    lo16, hi16 = load("bluerov2-heavy-alpha5").thrust_limits()
    lo, hi = load("bluerov2-heavy-alpha5", battery_voltage=14.8).thrust_limits()
    c = CURVES["t200"].at_voltage(14.8)
    np.testing.assert_allclose(hi, c.f_max)
    np.testing.assert_allclose(lo, c.f_min)
    assert np.all(hi < hi16) and np.all(lo > lo16)
    with pytest.raises(ConfigError, match="battery_voltage = 30"):
        load("bluerov2-heavy-alpha5", battery_voltage=30.0)


def test_curve_thruster_rejects_newton_keys():
    from uvms.model.spec import ThrusterSpec

    with pytest.raises(Exception, match="remove f_min and f_max"):
        ThrusterSpec(name="A", position=(0, 0, 0), direction=(1, 0, 0), curve="t200",
                     f_min=-1.0, f_max=1.0)  # fmt: skip
    with pytest.raises(Exception, match="not known"):
        ThrusterSpec(name="A", position=(0, 0, 0), direction=(1, 0, 0), curve="t9000")
    with pytest.raises(Exception, match="static gain"):
        tf = {"kind": "transfer_function", "num": [2.0], "den": [1.0, 1.0]}
        ThrusterSpec(name="A", position=(0, 0, 0), direction=(1, 0, 0), curve="t200", dynamics=tf)
    with pytest.raises(Exception, match="need a curve"):
        ThrusterSpec(name="A", position=(0, 0, 0), direction=(1, 0, 0), f_min=-1.0, f_max=1.0,
                     pwm_deadband=20.0)  # fmt: skip
