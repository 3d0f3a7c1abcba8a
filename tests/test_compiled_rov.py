"""The compiled ROV sensing (SENS_ROV) and model-file actuation (ACT_MODEL) equal the
Python loop (to 1e-12 of each array's scale) on the BlueROV2 scenarios and their variants."""

import re
import warnings

import numpy as np
import pytest
from _helpers import LOOP_FIELDS, assert_close_to_scale

import uvms
from uvms.actuation.model_stage import ModelActuation
from uvms.control.base import DirectActuation
from uvms.model import files as model_files
from uvms.scenarios.loader import build, load_scenario, run_setup
from uvms.sensing import rov
from uvms.sensing.rov import RovSensing
from uvms.sim import compiled
from uvms.sim.simulator import simulate


def _build(name, changes=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # K_P = 0 on sway, roll, yaw of bluerov2-alpha5
        return build(uvms.replace(load_scenario(name), changes or {}))


def _both(setup, **kw):
    act = setup.actuation or DirectActuation()
    forms = compiled.compiled_forms(setup.controller, act, setup.sensing)
    assert forms is not None
    assert compiled.Form(*forms[2]).code == compiled.SENS_ROV
    a = run_setup(setup, loop="python", **kw)
    b = run_setup(setup, loop="compiled", **kw)
    assert a.info == b.info
    assert a.success == b.success and a.message == b.message
    assert a.completed == b.completed and a.final_t == b.final_t
    for f in LOOP_FIELDS:
        assert_close_to_scale(getattr(a, f), getattr(b, f), f)
    assert_close_to_scale(a.final_zeta, b.final_zeta, "final_zeta")
    assert_close_to_scale(a.final_xi, b.final_xi, "final_xi")
    assert a.channels.keys() == b.channels.keys()
    for key in a.channels:
        assert_close_to_scale(a.channels[key], b.channels[key], key)
    return a, b


@pytest.mark.parametrize("name", ["bluerov2-alpha5", "bluerov2-alpha5-pwm"])
def test_bluerov2_scenarios_equal(name):
    setup = _build(name)
    assert isinstance(setup.sensing, RovSensing) and isinstance(setup.actuation, ModelActuation)
    a, _ = _both(setup, duration=1.5)
    assert a.success
    # the DVL (8 Hz) and depth (25 Hz) readings are held between updates; the noise is on
    assert np.any(a.zeta_meas[:, 2] != a.zeta[:, 2])
    assert np.any(np.diff(a.xi_meas[:, 0]) != 0)
    if name.endswith("pwm"):
        p = a.channels["pwm"]
        assert np.all(p == np.round(p)) and np.all((p >= 1100) & (p <= 1900))
        assert np.any(p != 1500)
    else:
        assert "pwm" not in a.channels


@pytest.mark.parametrize(
    "changes",
    [{"sensing.dvl_aiding": "hold"},
     {"sensing.noise_scale": 0.0},
     # white depth without an output step; Gauss–Markov gyro; a proportional encoder error
     {"sensing.depth": {"rate_hz": 40.0, "sigma": 0.003},
      "sensing.gyro": {"rate_hz": 60.0, "sigma": 0.001, "corr_time": 2.0},
      "sensing.encoders": {"rate_hz": 100.0, "sigma": 1e-3, "resolution": 1e-3,
                           "proportional": 0.01}},
     {"actuation.allocator": "pinv"},
     {"actuation.anti_windup": False},
     {"actuation.allocator": "pinv", "actuation.thruster_model": "ideal"}],
)  # fmt: skip
def test_bluerov2_stage_options_equal(changes):
    a, _ = _both(_build("bluerov2-alpha5-pwm", changes), duration=1.0, seed=7)
    assert a.success


def test_noise_refills_equal(monkeypatch):
    # a noise block of 50 normals (about 3 samples): many refills inside one run, and one
    # that falls inside a sample's draws; the stream is the Python loop's
    monkeypatch.setattr(rov, "NOISE_BLOCK", 50)
    a, _ = _both(_build("bluerov2-alpha5-pwm"), duration=0.6, seed=3, log_every=3)
    assert a.success


def test_four_dof_vehicle_equal():
    # the ROV sensors on the paper's 4-DOF vehicle (heading only, 5 joints)
    setup = _build("paper-sim", {"sensing": {"kind": "rov"}})
    assert setup.sensing.nv == 4
    a, _ = _both(setup, duration=0.3)
    assert a.success


def _variant_model(tmp_path):
    """The BlueROV2 model with mixed thrusters: first-order and transfer-function
    dynamics, none, a PWM deadband, a narrower PWM range and one plain thruster."""
    text = model_files.resolve("bluerov2-heavy-alpha5").read_text()
    urdf = model_files.resolve("bluerov2-heavy-alpha5").parent / "alpha5" / "alpha5.urdf"
    text = text.replace('urdf = "alpha5/alpha5.urdf"', f'urdf = "{urdf}"')
    blocks = re.split(r"(?m)^(?=\[\[thrusters\]\])", text)
    head, thr = blocks[0], blocks[1:]
    assert len(thr) == 8
    first = 'dynamics = { kind = "first_order", time_constant = 0.05 }'
    thr[0] = re.sub(r"(?m)^dynamics = .*$", first, thr[0])
    thr[1] = re.sub(r"(?m)^dynamics = .*$", first + "\npwm_deadband = 40.0", thr[1])
    thr[2] = re.sub(r"(?m)^dynamics = .*$", "", thr[2])
    thr[3] = thr[3].replace("pwm_range = [1100.0, 1900.0]", "pwm_range = [1200.0, 1800.0]")
    thr[7] = re.sub(r"(?m)^(curve|pwm_range|dynamics) = .*$", "", thr[7], count=3)
    plain = 'name = "T8"\nf_min = -30.0\nf_max = 40.0\ntime_constant = 0.1\ndeadband = 0.5'
    thr[7] = thr[7].replace('name = "T8"', plain)
    path = tmp_path / "variant.toml"
    path.write_text(head + "".join(thr))
    return path


def test_mixed_thrusters_equal(tmp_path):
    path = _variant_model(tmp_path)
    setup = _build("bluerov2-alpha5-pwm", {"plant.model": str(path)})
    act = setup.actuation
    assert act.pwm_mode and act.curves[7] is None and len(act.lag_groups) == 2
    a, _ = _both(setup, duration=1.0)
    assert a.success
    assert np.all(np.isnan(a.channels["pwm"][:, 7]))  # the plain thruster has no pulse width
    p = a.channels["pwm"][:, 3]
    assert np.all((p >= 1200) & (p <= 1800))


def test_user_subclasses_run_in_python_loop():
    setup = _build("bluerov2-alpha5-pwm")
    calls = []

    class MySensing(RovSensing):
        def measure(self, state, k, zeta, xi):
            calls.append("sens")
            return super().measure(state, k, zeta, xi)

    class MyActuation(ModelActuation):
        def apply(self, state, tau_cmd, t):
            calls.append("act")
            return super().apply(state, tau_cmd, t)

    class MyCurves(ModelActuation):  # overrides only the PWM chain
        def pwm_command(self, f_cmd):
            calls.append("pwm")
            return super().pwm_command(f_cmd)

    s0, a0 = setup.sensing, setup.actuation
    sens = MySensing(s0.T, s0.n, s0.vehicle_dofs, sensors=s0.specs)
    act = MyActuation(setup.plant, s0.T, allocator="bounded_lsq")
    curves = MyCurves(setup.plant, s0.T, allocator="bounded_lsq")
    assert sens.compiled_form() is None and act.compiled_form() is None
    assert curves.compiled_form() is None
    for s, a in ((sens, a0), (s0, act), (s0, curves)):
        assert compiled.compiled_forms(setup.controller, a, s) is None
        calls.clear()
        r = simulate(setup.plant, setup.controller, setup.reference, sensing=s, actuation=a,
                     duration=0.05, integrator="rk4", substeps=20, seed=1)  # fmt: skip
        assert r.success and len(calls) == 5
    # the unmodified stages give the same run through the compiled loop
    kw = dict(duration=0.5, integrator="rk4", substeps=20, seed=1)
    a = simulate(setup.plant, setup.controller, setup.reference, sensing=sens, actuation=act,
                 **kw)  # fmt: skip
    b = simulate(setup.plant, setup.controller, setup.reference, sensing=s0, actuation=a0,
                 loop="compiled", **kw)  # fmt: skip
    for f in LOOP_FIELDS:
        assert_close_to_scale(getattr(a, f), getattr(b, f), f)
    for key in a.channels:
        assert_close_to_scale(a.channels[key], b.channels[key], key)


def test_compiled_state_written_back():
    # after a compiled run the stages' states are those the Python loop leaves
    setup = _build("bluerov2-alpha5-pwm")
    out = {}
    for loop in ("python", "compiled"):
        s, a = setup.sensing, setup.actuation
        rng = np.random.default_rng(5)
        n_steps = 40
        ss, sa = s.reset(rng, n_steps), a.reset()
        if loop == "python":
            zeta, xi = np.full(10, 0.1), np.full(10, 0.01)
            tau = np.zeros(10)
            for k in range(n_steps):
                s.measure(ss, k, zeta + 1e-3 * k, xi)
                a.apply(sa, tau + 0.5 * np.sin(k), k * s.T)
        else:
            arr = s.compiled_arrays(ss)
            am = a.compiled_arrays(sa)
            zeta, xi = np.full(10, 0.1), np.full(10, 0.01)
            tau_app, fb = np.empty(10), np.empty(10)
            from uvms.actuation.model_stage import model_apply
            from uvms.sensing.rov import rov_measure

            for k in range(n_steps):
                assert rov_measure(k, zeta + 1e-3 * k, xi, arr)
                model_apply(np.zeros(10) + 0.5 * np.sin(k), am, tau_app, fb)
            s.compiled_done(ss, arr)
            a.compiled_done(sa, am)
        out[loop] = (s.n_updates(ss), ss.v_est.copy(), ss.pos_xy.copy(), ss.qd_est.copy(),
                     ss.zeta.copy(), ss.xi.copy(), sa.thrust.copy(),
                     [x.copy() for x in sa.lag])  # fmt: skip
    p, c = out["python"], out["compiled"]
    assert p[0] == c[0]
    for x, y in zip(p[1:6], c[1:6], strict=True):
        assert_close_to_scale(x, y, "sensing state")
    assert_close_to_scale(p[6], c[6], "thrust state")
    for x, y in zip(p[7], c[7], strict=True):
        assert_close_to_scale(x, y, "lag state")
