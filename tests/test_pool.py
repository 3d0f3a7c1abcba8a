"""The pool experiment in simulation: actuation chain, anti-windup, bounded run."""

import numpy as np
import pytest

from uvms.scenarios.loader import build, load_scenario, run_setup

D = np.pi / 180


@pytest.fixture(scope="module")
def short_pool():
    setup = build(load_scenario("pool-experiment"))
    return setup, run_setup(setup, duration=3.0)


def test_short_pool_run_is_bounded_and_within_limits(short_pool):
    setup, r = short_pool
    assert r.success, r.message
    e = r.error
    assert np.abs(e[:, 2]).max() < 0.05  # depth, m
    assert np.abs(e[:, 3:]).max() < 5 * D  # yaw and joints
    thrust, volts = r.channels["thrust"], r.channels["volts"]
    assert thrust.shape == (r.steps, 6) and volts.shape == (r.steps, 5)
    assert thrust.min() >= -10.0 - 1e-9 and thrust.max() <= 30.0 + 1e-9
    assert np.abs(volts).max() <= 5.0 + 1e-12
    # x and y are not measured: the controller never saw them
    assert np.all(np.isnan(r.zeta_meas[:, :2])) and np.all(np.isnan(r.xi_meas[:, :2]))
    # the plant received what the thrusters made: B f, and k_V·V on the joints
    act = setup.actuation
    np.testing.assert_allclose(r.tau_applied[:, :4], thrust @ act.allocator.B.T, atol=1e-9)
    np.testing.assert_allclose(
        r.tau_applied[:, 4:], volts * act.drives.stall_torque_per_volt, atol=1e-12
    )


def test_pool_drives_add_back_emf_damping_and_rotor_inertia():
    setup = build(load_scenario("pool-experiment"))
    drives = setup.actuation.drives
    arm = setup.plant.params.arm
    np.testing.assert_allclose(
        arm.joint_damping, np.add([0.2] * 4 + [0.01], drives.back_emf_damping)
    )
    np.testing.assert_allclose(arm.armature, drives.reflected_inertia)


def _step_run(anti_windup: bool):
    # a 30° step on q2 at 0.5 s, far beyond what ±5 V can follow
    over = [
        "sensing.kind='perfect'",
        "trajectory.segments=[{dofs=['q2'], start=0.5, end=0.52, to=[10.0]}]",
        f"actuation.anti_windup={str(anti_windup).lower()}",
        "analysis.steady_from=0.0",
    ]
    setup = build(load_scenario("pool-experiment", over))
    r = run_setup(setup, duration=3.0)
    assert r.success
    q2, q2d = r.zeta[:, 5], r.zeta_d[:, 5]
    saturated = np.mean(np.abs(r.channels["volts"][:, 1]) >= 5.0 - 1e-9)
    return max(0.0, (q2 - q2d[-1]).max()), saturated


def test_anti_windup_reduces_overshoot_after_saturating_step():
    over_aw, sat_aw = _step_run(True)
    over_wu, sat_wu = _step_run(False)
    assert sat_aw > 0.005 and sat_wu > 0.005  # the step does saturate the drive
    # winding up overshoots the 30° step by degrees; feeding back the applied
    # command follows the designed error dynamics (rate K_P/(1+K_D)) without
    assert over_wu > 2 * D, over_wu / D
    assert over_aw < 0.1 * over_wu, (over_aw / D, over_wu / D)


@pytest.mark.parametrize("variant", [
    [],
    ["actuation.filter_cutoff_hz=300", "actuation.thruster_deadband=0.5"],
    ["actuation.thruster_time_constant=0.05", "actuation.anti_windup=false"],
    ["actuation.failure={thruster=3, at=0.0}"],
])  # fmt: skip
def test_compiled_actuation_matches_reference_path(variant):
    setup = build(load_scenario("pool-experiment", variant))
    act = setup.actuation
    rng = np.random.default_rng(0)
    s_fast, s_ref = act.reset(), act.reset()
    for k in range(300):
        tau = rng.normal(0, 20, 9)
        tau[:2] = 0.0
        t = k * 1e-4
        fast = act.apply(s_fast, tau, t)
        ref = act.apply_reference(s_ref, tau, t)
        np.testing.assert_allclose(fast[0], ref[0], atol=1e-12)
        np.testing.assert_allclose(fast[1], ref[1], atol=1e-12)
        for a, b in zip(fast[2], ref[2], strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)


@pytest.mark.parametrize("variant", [[], ["sensing.dropout_rate=0.05"]])
def test_compiled_sensing_matches_reference_path(variant):
    fast = build(load_scenario("pool-experiment", variant))
    slow = build(load_scenario("pool-experiment", variant))
    slow.sensing.compiled = False
    assert fast.sensing.compiled
    a = run_setup(fast, duration=0.6)  # crosses noise-block refills (4096 samples)
    b = run_setup(slow, duration=0.6)
    np.testing.assert_array_equal(a.zeta_meas, b.zeta_meas)
    np.testing.assert_array_equal(a.xi_meas, b.xi_meas)
    np.testing.assert_array_equal(a.zeta, b.zeta)
