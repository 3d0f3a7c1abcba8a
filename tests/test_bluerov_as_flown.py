"""Issue 18: the BlueROV2 as flown: trim foam, sway/roll/yaw damping, every DOF controlled,
the bluerov2-alpha5-pwm scenario, the Python-loop fallback and the stability labels."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from uvms.actuation.pwm import CURVES
from uvms.model import load
from uvms.scenarios.loader import build, load_scenario, run_setup
from uvms.stability.coupled import coupled_spectral_radius
from uvms.stability.gains import LawGains
from uvms.stability.linear import spectral_radius
from uvms.stability.loop import Loop

READY = np.radians([180.0, 45.84, 0.0, 180.0])
REACH = np.radians([180.0, 139.57, 113.63, 180.0])
UNTRIMMED = {"trim_foam": {"volume": 0.0}}


def _rest(q):
    return np.r_[0.0, 0.0, 2.0, 0.0, 0.0, 0.0, q]


def test_trim_foam_makes_the_uvms_slightly_positive():
    trimmed = load("bluerov2-heavy-alpha5")
    bare = load("bluerov2-heavy-alpha5", vehicle=UNTRIMMED)
    net = trimmed.tree.weight.sum() - trimmed.tree.buoyancy.sum()
    net0 = bare.tree.weight.sum() - bare.tree.buoyancy.sum()
    assert net0 == pytest.approx(7.733, abs=1e-3)  # as modelled: 7.7 N heavy
    assert -3.0 < net < -1.0  # trimmed: about 2 N buoyant (negative W - B)
    foam = trimmed.spec.vehicle.trim_foam
    rho, g = trimmed.spec.water_density, trimmed.spec.gravity
    # Archimedes by hand: the foam lifts (rho_w - rho_foam) g V
    assert net0 - net == pytest.approx((rho - foam.density) * g * foam.volume, rel=1e-9)
    # its mass is on the vehicle: M's surge entry grows by rho_foam V
    dm = trimmed.mass_matrix(_rest(READY))[0, 0] - bare.mass_matrix(_rest(READY))[0, 0]
    assert dm == pytest.approx(foam.density * foam.volume, rel=1e-9)
    # and it takes most of the arm's nose-down moment at the ready pose
    hold = -trimmed.generalized_forces(_rest(READY), np.zeros(10))
    hold0 = -bare.generalized_forces(_rest(READY), np.zeros(10))
    assert abs(hold[4]) < 0.2 * abs(hold0[4])


def test_sway_roll_yaw_damping_is_wu_and_overridable():
    plant = load("bluerov2-heavy-alpha5")
    d = np.diag(plant.tree.veh_lin_damp)
    np.testing.assert_allclose(d, [13.7, 6.22, 33.0, 0.07, 0.8, 0.07])  # [VB] + [W]
    np.testing.assert_array_equal(
        plant.spec.vehicle.linear_damping_fill, [0, 6.22, 0, 0.07, 0, 0.07]
    )
    vb = load("bluerov2-heavy-alpha5", vehicle={"linear_damping_fill": [0.0] * 6})
    np.testing.assert_allclose(np.diag(vb.tree.veh_lin_damp), [13.7, 0, 33.0, 0, 0.8, 0])


def test_bluerov2_alpha5_keeps_the_published_model():
    s = build(load_scenario("bluerov2-alpha5"))
    np.testing.assert_allclose(np.diag(s.plant.tree.veh_lin_damp), [13.7, 0, 33.0, 0, 0.8, 0])
    assert s.plant.tree.weight.sum() - s.plant.tree.buoyancy.sum() == pytest.approx(7.733, abs=1e-3)
    assert s.actuation.thruster_model == "ideal" and "pwm" not in s.actuation.channels


def _pwm_setup(over=()):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no K_P = 0 (or any other) warning
        return build(load_scenario("bluerov2-alpha5-pwm", list(over)))


def test_pwm_scenario_controls_every_dof_with_a_stable_coupled_loop():
    s = _pwm_setup()
    c = s.scenario.controller
    assert all(c.controlled) and np.all(np.array(c.K_P) > 0)
    T = c.T
    Mp, KP, KD = (np.array(getattr(c, k)) for k in ("Mbar_prime", "K_P", "K_D"))
    plant = s.plant
    D = plant.tree.veh_lin_damp
    d = np.r_[np.diag(D)[:6], plant.tree.joint_damp[6:]]
    d[0] += 2 * 141.0 * 0.2  # surge: quadratic drag linearised at the 0.2 m/s current
    worst = 0.0
    for t in np.linspace(0.0, 40.0, 41):  # every second of the reference
        q = s.reference.sample(np.array([t]))[0, 0]
        M = plant.mass_matrix(q)
        rho = coupled_spectral_radius(LawGains("dtde", T, Mp * T, KP, KD), M, d)
        worst = max(worst, rho)
        assert rho < 1.0, (t, rho)
    # The issue asks rho <= 0.999. For Eq. (11) the product of one DOF's three closed-loop
    # poles is exp(-d T / m) whatever the gains, so rho >= exp(-d T / (3 m)): with Wu's
    # damping that bound is above 0.999 on sway, roll and yaw (docs/models/bluerov2-alpha5.md).
    m = np.diag(plant.mass_matrix(_rest(REACH)))
    bound = np.exp(-d * T / (3 * m))
    assert np.all(bound[[1, 3, 5]] > 0.999)
    for i in (1, 3, 5):
        for mp, kp, kd in ((Mp[i], KP[i], 1.0), (10 * Mp[i], 3 * KP[i], 5.0), (0.1, 0.5, 0.0)):
            r = spectral_radius(Loop("dtde", m[i], d[i], Mbar_prime=mp, K_P=kp, K_D=kd, T=T))
            assert r >= bound[i] - 1e-12
    assert worst < 0.9998  # vehicle linear damping only (the arm's strip drag adds more)


def test_pwm_scenario_holds_station_within_the_t200_limits_at_14p8_v():
    s = _pwm_setup(["simulation.duration=12.0", "trajectory.truncate=true"])
    assert s.plant.spec.battery_voltage == 14.8
    res = run_setup(s)
    assert res.success, res.message
    c = CURVES["t200"].at_voltage(14.8)
    lo, hi = s.plant.thrust_limits()
    np.testing.assert_allclose(hi, c.f_max)
    np.testing.assert_allclose(lo, c.f_min)
    thrust, pwm = res.channels["thrust"], res.channels["pwm"]
    assert np.all(thrust >= lo - 1e-9) and np.all(thrust <= hi + 1e-9)
    assert np.all((pwm >= 1100) & (pwm <= 1900)) and np.all(pwm == np.round(pwm))
    k = res.t >= 5.0
    err = res.zeta_d[k] - res.zeta[k]
    assert np.abs(err[:, :3]).max() < 0.03  # m
    assert np.degrees(np.abs(err[:, 3:6]).max()) < 5.0
    assert np.degrees(np.abs(err[:, 6:]).max()) < 2.0


def test_pwm_actuation_runs_in_the_compiled_loop():
    # ACT_MODEL and SENS_ROV: loop="auto" picks the compiled loop, equal to the Python loop
    from _helpers import assert_close_to_scale

    from uvms.sim.simulator import simulate

    over = ["simulation.duration=0.5", "trajectory.truncate=true", "analysis.steady_from=0.0"]
    s = _pwm_setup(over)
    kw = dict(s.sim_kwargs)
    args = (s.plant, s.controller, s.reference)
    stages = dict(disturbance=s.disturbance, actuation=s.actuation, sensing=s.sensing)
    auto = simulate(*args, **kw, **stages, loop="auto")
    s2 = _pwm_setup(over)
    stages2 = dict(disturbance=s2.disturbance, actuation=s2.actuation, sensing=s2.sensing)
    py = simulate(s2.plant, s2.controller, s2.reference, **kw, **stages2, loop="python")
    assert_close_to_scale(auto.zeta, py.zeta, "zeta")
    np.testing.assert_array_equal(auto.channels["pwm"], py.channels["pwm"])
    s3 = _pwm_setup(over)
    stages3 = dict(disturbance=s3.disturbance, actuation=s3.actuation, sensing=s3.sensing)
    co = simulate(s3.plant, s3.controller, s3.reference, **kw, **stages3, loop="compiled")
    np.testing.assert_array_equal(co.zeta, auto.zeta)  # auto was the compiled loop


def test_stability_summary_uses_the_model_dof_names():
    from uvms.stability.scenario import analyse
    from uvms.stability.summary import format_summary

    s = build(load_scenario("bluerov2-alpha5-pwm"))
    text = format_summary(analyse(s))
    assert "kg·m² (phi, theta, psi, axis_e, axis_d, axis_c, axis_b)" in text
    assert not re.search(r"\bq[1-5]\b", text)  # none of the paper's joint labels


def test_pwm_scenario_gains_follow_the_documented_rule():
    """bluerov2-alpha5's rule (docs/models/bluerov2-alpha5.md, "Gains") with Wu's damping."""
    c = load_scenario("bluerov2-alpha5-pwm").controller
    plant = load("bluerov2-heavy-alpha5")
    wn = np.array([2, 2, 2, 3, 6, 3, 30, 30, 30, 30.0])
    d = np.array([13.7 + 2 * 141 * 0.2, 6.22, 33.0, 0.07, 0.8, 0.07, 0.1, 0.1, 0.1, 0.1])
    ms = [np.diag(plant.mass_matrix(_rest(q))) for q in (READY, REACH)]
    KD = np.array(c.K_D)
    np.testing.assert_allclose(c.Mbar_prime, np.minimum(*ms) * wn**2 * c.T / (1 + KD), rtol=2e-3)
    KP = (1 + KD) * np.minimum(0.5 * d / np.maximum(*ms), 0.5 * wn)
    np.testing.assert_allclose(c.K_P, KP, rtol=2e-3)
