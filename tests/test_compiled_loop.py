"""The compiled closed loop (uvms.sim.compiled) equals the Python loop (to 1e-12)."""

import warnings

import numpy as np
import pytest
from _helpers import LOOP_FIELDS, assert_close_to_scale

from uvms.control.base import Controller, DirectActuation
from uvms.control.dtde import DTDE
from uvms.errors import ConfigError
from uvms.scenarios.loader import build, load_scenario, run_setup
from uvms.sensing.base import PerfectSensing
from uvms.sim import compiled
from uvms.sim.simulator import simulate

FIELDS = LOOP_FIELDS


@pytest.fixture(scope="module")
def paper():
    return build(load_scenario("paper-sim"))


def _same(a, b):
    assert a.success == b.success and a.message == b.message
    assert a.completed == b.completed and a.final_t == b.final_t
    for f in FIELDS:
        assert_close_to_scale(getattr(a, f), getattr(b, f), f)
    assert_close_to_scale(a.final_zeta, b.final_zeta, "final_zeta")
    assert_close_to_scale(a.final_xi, b.final_xi, "final_xi")
    if a.full is not None or b.full is not None:
        assert_close_to_scale(a.full.zeta, b.full.zeta, "full.zeta")
        assert_close_to_scale(a.full.zeta_d, b.full.zeta_d, "full.zeta_d")


def _both(setup, **kw):
    a = run_setup(setup, loop="python", **kw)
    b = run_setup(setup, loop="compiled", **kw)
    assert a.info == b.info
    return a, b


@pytest.mark.parametrize(
    ("integrator", "substeps", "every"),
    [
        ("semi_implicit_euler", 1, 1),
        ("rk4", 1, 1),
        ("rk4", 3, 7),
        ("semi_implicit_euler", 2, 4),
        ("ros2_implicit_damping", 2, 3),
    ],
)
def test_paper_sim_equal(paper, integrator, substeps, every):
    # 5 s: crosses the Eq. (25) onset at 4 s and a chunk boundary (4096 steps)
    a, b = _both(paper, duration=5.0, integrator=integrator, substeps=substeps, log_every=every)
    assert a.success
    assert np.any(a.tau_d != 0)  # the disturbance was on
    _same(a, b)


def test_jittered_periods_equal(paper):
    def jitter(rng, n):
        return 1e-3 * (1 + 0.2 * rng.uniform(-1, 1, n))

    _same(*_both(paper, duration=1.0, integrator="rk4", period_jitter=jitter, seed=3))


def test_divergence_fault_equal():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(load_scenario("divergence"))
    a, b = _both(setup)
    assert not a.success and "DOF" in a.message and "t = " in a.message
    _same(a, b)


def test_nonfinite_fault_equal(paper):
    # a gain that overflows makes the first command non-finite: both stop with time and DOF
    c = paper.controller
    kp = np.array(c.K_P)
    kp[5] = 1e308
    bad = DTDE(c.T, c.Mbar_prime, kp, c.K_D, n=9)
    zeta0 = paper.reference.sample([0.0])[0, 0] + 10.0
    kw = dict(duration=0.1, integrator="rk4", zeta0=zeta0)
    a = simulate(paper.plant, bad, paper.reference, loop="python", **kw)
    b = simulate(paper.plant, bad, paper.reference, loop="compiled", **kw)
    assert not a.success and "non-finite" in a.message and "step 1 of" in a.message
    _same(a, b)


def test_runaway_fault_equal(paper):
    kw = dict(duration=2.0, integrator="semi_implicit_euler", divergence_limit=0.7)
    a, b = _both(paper, **kw)
    assert not a.success and "runaway" in a.message
    _same(a, b)


class _UserPD(Controller):
    """A user-written Python controller: no compiled form."""

    def __init__(self, T=1e-3, n=9):
        self.T, self.n = T, n
        self.calls = 0

    def reset(self, zeta0, xi0):
        return None

    def step(self, state, zeta, xi, ref, tau_prev):
        self.calls += 1
        return 50.0 * (ref[0] - zeta) - 20.0 * xi


def test_user_controller_runs_in_python_loop(paper):
    c = _UserPD()
    assert compiled.compiled_forms(c, paper.actuation, paper.sensing) is None
    r = simulate(paper.plant, c, paper.reference, duration=0.2, integrator="rk4")
    assert r.success and c.calls == 200
    with pytest.raises(ConfigError, match="compiled form"):
        simulate(paper.plant, c, paper.reference, duration=0.2, loop="compiled")


def test_overridden_builtin_falls_back(paper):
    class Clipped(DTDE):
        def step(self, state, zeta, xi, ref, tau_prev):
            return np.clip(super().step(state, zeta, xi, ref, tau_prev), -1.0, 1.0)

    c0 = paper.controller
    c = Clipped(c0.T, c0.Mbar_prime, c0.K_P, c0.K_D, n=9)
    assert c.compiled_form() is None
    r = simulate(paper.plant, c, paper.reference, duration=0.1)
    assert r.success and np.abs(r.tau_cmd).max() <= 1.0


def test_overridden_new_compiled_stages_fall_back():
    # a user's subclass of a newly compiled stage runs through the Python loop, with its code
    import uvms
    from uvms.control.ctc import CTC
    from uvms.sensing.scaled import ScaledPoolSensing

    setup = build(uvms.replace(load_scenario("tuned-ctc"), {"sensing.kind": "scaled_pool"}))
    calls = []

    class MyCTC(CTC):
        def step(self, state, zeta, xi, ref, tau_prev):
            calls.append("ctrl")
            return super().step(state, zeta, xi, ref, tau_prev)

    class MySensing(ScaledPoolSensing):
        def measure(self, state, k, zeta, xi):
            calls.append("sens")
            return super().measure(state, k, zeta, xi)

    c0, s0 = setup.controller, setup.sensing
    ctrl = MyCTC(c0.T, c0.model, c0.K_P, c0.K_D, n=9)
    sens = MySensing(s0.T, s0.scale, velocity_cutoff_hz=s0.velocity_cutoff_hz)
    assert ctrl.compiled_form() is None and sens.compiled_form() is None
    for c, s in ((ctrl, s0), (c0, sens)):
        assert compiled.compiled_forms(c, DirectActuation(), s) is None
        calls.clear()
        r = simulate(setup.plant, c, setup.reference, sensing=s, duration=0.05)
        assert r.success and len(calls) == 50
    # the same stages unmodified give the same run through the compiled loop
    a = simulate(setup.plant, ctrl, setup.reference, sensing=sens, duration=0.5, seed=4)
    b = simulate(setup.plant, c0, setup.reference, sensing=s0, duration=0.5, seed=4,
                 loop="compiled")  # fmt: skip
    _same(a, b)


def test_interrupt_keeps_completed_steps(paper):
    calls = []

    def progress(k, n):
        calls.append(k)
        if len(calls) == 3:
            raise KeyboardInterrupt

    r = run_setup(paper, duration=2.0, loop="compiled", progress=progress)
    assert r.info["interrupted"] and not r.success
    assert r.completed == calls[-1] and 0 < r.completed < 2000
    # the kept state is the state after the kept steps
    ref = run_setup(paper, duration=r.completed * 1e-3, loop="python")
    assert_close_to_scale(r.final_zeta, ref.final_zeta, "final_zeta")
    assert_close_to_scale(r.zeta, ref.zeta, "zeta")


@pytest.mark.parametrize("name", ["tuned-tdc", "tuned-tde", "tuned-pid", "tuned-dtde"])
def test_other_controllers_equal(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(load_scenario(name))
    assert compiled.compiled_forms(setup.controller, DirectActuation(), PerfectSensing())
    # 5 s: the controller state is carried over a chunk boundary (4096 steps)
    a, b = _both(setup, duration=5.0, integrator="rk4")
    assert a.success
    _same(a, b)


@pytest.mark.parametrize("name", ["tuned-smc", "tuned-ctc"])
def test_model_based_controllers_equal(name):
    # CTC and SMC evaluate M̂(ζ), f̂(ζ, ξ) of their own (scaled) model in the compiled loop
    import uvms

    changes = {"controller.model_error.added_mass": 1.3, "controller.model_error.damping": 0.7}
    setup = build(uvms.replace(load_scenario(name), changes))
    assert setup.controller.model.packed[1] is not setup.plant.packed[1]
    assert not np.array_equal(setup.controller.model.packed[1], setup.plant.packed[1])
    assert compiled.compiled_forms(setup.controller, DirectActuation(), PerfectSensing())
    a, b = _both(setup, duration=5.0, integrator="rk4")
    assert a.success
    _same(a, b)


@pytest.mark.parametrize("name", ["tuned-smc-pool", "tuned-ctc-pool"])
def test_model_based_controllers_pool_chain_equal(name):
    # the pool chain: noisy sensing, volts on the joints (input_gain), thrusters
    setup = build(load_scenario(name))
    assert compiled.compiled_forms(setup.controller, setup.actuation, setup.sensing)
    a, b = _both(setup, duration=0.5)
    assert a.success
    _same(a, b)
    _channelsassert_close_to_scale(a, b)


def _channelsassert_close_to_scale(a, b):
    assert a.channels.keys() == b.channels.keys()
    for key in a.channels:
        assert_close_to_scale(a.channels[key], b.channels[key], key)


@pytest.mark.parametrize(
    ("name", "duration"),
    # 0.9 s = 9000 steps at 0.1 ms: two sensor noise blocks (4096) and two loop chunks
    [("pool-experiment", 0.9), ("sensor-dropout", 0.9), ("timing-jitter", 0.5),
     ("thruster-failure", None)],
)  # fmt: skip
def test_pool_chain_equal(name, duration):
    setup = build(load_scenario(name))
    assert compiled.compiled_forms(setup.controller, setup.actuation, setup.sensing)
    kw = {} if duration is None else {"duration": duration}
    if name == "thruster-failure":  # run until just past the failure
        kw["duration"] = setup.actuation._t_fail + 0.3
    a, b = _both(setup, **kw)
    assert a.success
    _same(a, b)
    _channelsassert_close_to_scale(a, b)
    if name == "sensor-dropout":
        assert a.info["dropouts"] > 0
    if name == "thruster-failure":
        assert np.any(a.channels["thrust"][-1] == 0.0)


@pytest.mark.parametrize(
    "changes",
    [
        {"actuation.filter_cutoff_hz": 30.0, "actuation.thruster_time_constant": 0.05,
         "actuation.thruster_deadband": 0.5},
        {"actuation.anti_windup": False},
    ],
)  # fmt: skip
def test_pool_chain_options_equal(changes):
    import uvms

    setup = build(uvms.replace(load_scenario("pool-experiment"), changes))
    assert compiled.compiled_forms(setup.controller, setup.actuation, setup.sensing)
    a, b = _both(setup, duration=0.5)
    assert a.success
    _same(a, b)
    _channelsassert_close_to_scale(a, b)


@pytest.mark.parametrize(
    "changes",
    [
        # a 10 Hz depth sensor and a 25 Hz compass: held readings between fresh ones
        {"sensing.depth_rate_hz": 10.0, "sensing.compass_rate_hz": 25.0},
        # ... with dropouts: a dropped fresh reading is replaced, the next one is fresh
        {"sensing.depth_rate_hz": 100.0, "sensing.dropout_rate": 0.05},
    ],
)
def test_held_sensor_readings_equal(changes):
    import uvms

    setup = build(uvms.replace(load_scenario("pool-experiment"), changes))
    assert np.any(setup.sensing.sensors.hold_steps > 1)
    assert compiled.compiled_forms(setup.controller, setup.actuation, setup.sensing)
    # 0.9 s = 9000 steps: two noise blocks and two loop chunks
    a, b = _both(setup, duration=0.9)
    assert a.success
    _same(a, b)
    _channelsassert_close_to_scale(a, b)
    # the depth reading is held: it changes only on fresh samples (every hold_steps, or
    # the sample after a dropped fresh one)
    hz = int(setup.sensing.sensors.hold_steps[2])
    changed = np.flatnonzero(np.diff(a.zeta_meas[:, 2]) != 0) + 1
    assert changed.size > 0
    if setup.sensing.dropout_rate == 0:
        assert np.all(changed % hz == 0)
    else:
        assert np.all(np.isin(changed % hz, [0, 1]))


@pytest.mark.parametrize(
    ("scale", "controller"), [(1.0, "tuned-dtde"), (2.0, "tuned-ctc"), (0.0, "tuned-tdc")]
)
def test_scaled_pool_sensing_equal(scale, controller):
    # the scaled pool sensors on nine DOFs: x, y fix, pool noise, ξ = Jᵀ(ψ_meas) ζ̇
    import uvms

    sc = uvms.replace(load_scenario(controller), {"sensing.kind": "scaled_pool",
                                                  "sensing.noise_scale": scale})  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(sc)
    assert type(setup.sensing).__name__ == "ScaledPoolSensing"
    assert compiled.compiled_forms(setup.controller, DirectActuation(), setup.sensing)
    # 5 s at 1 ms: two noise blocks (4096 samples) and two loop chunks
    a, b = _both(setup, duration=5.0, integrator="rk4")
    assert a.success
    _same(a, b)
    if scale > 0:  # the controller saw noisy, quantised x, y
        assert np.any(a.zeta_meas[:, 0] != a.zeta[:, 0])
    else:
        assert_close_to_scale(a.zeta_meas, a.zeta, "exact positions at scale 0")
    assert np.all(np.isfinite(a.xi_meas))


@pytest.mark.parametrize(
    ("name", "changes"),
    [("pool-experiment", {}),
     ("pool-experiment", {"actuation.thruster_time_constant": 0.05,
                          "actuation.thruster_deadband": 0.5, "actuation.anti_windup": False}),
     ("thruster-failure", {})],
)  # fmt: skip
def test_bounded_lsq_allocator_equal(name, changes):
    import uvms
    from uvms.actuation.thrusters import BoundedLSQAllocator

    setup = build(
        uvms.replace(load_scenario(name), {"actuation.allocator": "bounded_lsq", **changes})
    )
    assert isinstance(setup.actuation.allocator, BoundedLSQAllocator)
    assert compiled.compiled_forms(setup.controller, setup.actuation, setup.sensing)
    kw = {"duration": 0.9}
    if name == "thruster-failure":  # run until just past the failure
        kw["duration"] = setup.actuation._t_fail + 0.3
    a, b = _both(setup, **kw)
    assert a.success
    _same(a, b)
    _channelsassert_close_to_scale(a, b)
    if name == "thruster-failure":
        assert np.any(a.channels["thrust"][-1] == 0.0)


@pytest.mark.parametrize(
    ("name", "changes"),
    [("paper-sim", {}), ("pool-experiment", {}), ("tuned-ctc", {}), ("tuned-smc", {}),
     ("pool-experiment", {"sensing.depth_rate_hz": 10.0}),
     ("tuned-tdc", {"sensing.kind": "scaled_pool"}), ("bluerov2-alpha5-pwm", {}),
     ("bluerov2-alpha5", {"actuation.allocator": "pinv"})],
)  # fmt: skip
def test_auto_picks_the_compiled_loop(name, changes, monkeypatch):
    import uvms

    setup = build(uvms.replace(load_scenario(name), changes))
    calls = []
    real = compiled.run_steps

    def counting(*args):
        calls.append(args[0])
        return real(*args)

    monkeypatch.setattr(compiled, "run_steps", counting)
    assert run_setup(setup, duration=0.01).success
    assert calls  # the built-in stages ran compiled
    calls.clear()
    assert run_setup(setup, duration=0.01, loop="python").success
    assert not calls
