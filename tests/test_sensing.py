"""Pool sensors and velocity estimation (uvms.sensing.sensors).

Noise statistics are checked on large samples against the stated accuracies
(Section V.A) under the documented interpretation; the velocity estimator
against analytic derivatives, its own noise formula and dropouts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvms.errors import ConfigError, ShapeError
from uvms.sensing.sensors import (
    DOF_NAMES,
    FilteredDifference,
    PoolSensors,
    velocity_noise_std,
    zeta_dot_to_xi,
)

T = 1e-4
N = 200_000
DEG = math.pi / 180


def _readings(sensors, truth, seed=0):
    state = sensors.reset(np.random.default_rng(seed))
    return np.array([sensors.measure(state, k, truth[k]) for k in range(len(truth))])


@pytest.fixture(scope="module")
def run():
    """N samples with true values spread over many quantisation cells."""
    rng = np.random.default_rng(42)
    truth = np.column_stack(
        [
            rng.uniform(-5, 5, N),
            rng.uniform(-5, 5, N),
            rng.uniform(0.5, 3.0, N),  # depth, m
            rng.uniform(-4, 4, N),  # ψ, rad (beyond ±π: unwrapped)
            rng.uniform(-1.5, 1.5, (N, 5)),
        ]
    )
    sensors = PoolSensors(T)
    return sensors, truth, _readings(sensors, truth)


def test_only_z_psi_and_joints_are_measured(run):
    sensors, _, y = run
    assert DOF_NAMES[2:4] == ("z", "psi")
    np.testing.assert_array_equal(sensors.measured, [False, False] + [True] * 7)
    assert np.all(np.isnan(y[:, :2])) and not np.any(np.isnan(y[:, 2:]))


@pytest.mark.parametrize(
    ("i", "accuracy"), [(2, 0.01), (3, 0.5 * DEG)], ids=["depth 1 cm", "compass 0.5°"]
)
def test_depth_and_compass_error_match_stated_accuracy(run, i, accuracy):
    _, truth, y = run
    err = y[:, i] - truth[:, i]
    # Accuracy = 2 × RMS error (coverage k = 2). The sample std of N Gaussian-like
    # errors has relative standard error 1/sqrt(2N) = 0.16 %; allow 1 % (≈ 6 SE).
    assert np.std(err) == pytest.approx(accuracy / 2, rel=0.01)
    assert abs(np.mean(err)) < 5 * (accuracy / 2) / math.sqrt(N)
    # ≈95 % of readings within the stated accuracy (binomial SE 0.05 %).
    assert np.mean(np.abs(err) <= accuracy) == pytest.approx(0.9545, abs=0.004)
    # White: lag-1 autocorrelation within 5 standard errors of zero.
    rho = np.corrcoef(err[:-1], err[1:])[0, 1]
    assert abs(rho) < 5 / math.sqrt(N)


@pytest.mark.parametrize(
    ("i", "step"),
    [(2, 1e-3), (3, 0.1 * DEG), (4, 0.03 * DEG), (8, 0.03 * DEG)],
    ids=["depth 1 mm", "compass 0.1°", "q1 0.03°", "q5 0.03°"],
)
def test_quantisation_step_is_visible(run, i, step):
    _, _, y = run
    cells = y[:, i] / step
    np.testing.assert_allclose(cells, np.round(cells), atol=1e-6)
    # Neighbouring cells are used, so the step really is `step`, not a multiple of it.
    assert np.min(np.diff(np.unique(np.round(cells)))) == 1


def test_encoder_error_is_pure_quantisation(run):
    _, truth, y = run
    step = 0.03 * DEG
    err = y[:, 4:] - truth[:, 4:]
    assert np.max(np.abs(err)) <= step / 2 + 1e-12
    assert np.std(err) == pytest.approx(step / math.sqrt(12), rel=0.01)
    # Deterministic: a second run with another seed reads the same joint angles.
    sensors = PoolSensors(T)
    y2 = _readings(sensors, truth[:1000], seed=99)
    np.testing.assert_array_equal(y2[:, 4:], y[:1000, 4:])


def test_randomness_only_from_the_generator():
    sensors = PoolSensors(T, block_size=64)  # several noise blocks
    truth = np.tile([0.0, 0.0, 1.0, 0.3, 0, 0, 0, 0, 0], (500, 1))
    a = _readings(sensors, truth, seed=7)
    b = _readings(sensors, truth, seed=7)
    c = _readings(sensors, truth, seed=8)
    np.testing.assert_array_equal(a[:, 2:], b[:, 2:])
    assert not np.array_equal(a[:, 2:4], c[:, 2:4])
    # Consecutive blocks carry fresh noise, not a repeat.
    assert not np.array_equal(a[:64, 2:4], a[64:128, 2:4])


def test_noise_scale_zero_leaves_quantisation_only():
    sensors = PoolSensors(T, noise_scale=0.0)
    z = np.array([1.0, 2.0, 1.23456, 0.123456, 0.1, 0.2, 0.3, 0.4, 0.5])
    y = sensors.measure(sensors.reset(np.random.default_rng(0)), 0, z)
    assert y[2] == pytest.approx(1.235)
    assert y[3] == pytest.approx(round(0.123456 / (0.1 * DEG)) * 0.1 * DEG)
    assert sensors.sigma[2] == 0.0
    assert PoolSensors(T, noise_scale=2.0).sigma[2] == pytest.approx(2 * PoolSensors(T).sigma[2])


def test_slow_compass_is_sampled_and_held():
    sensors = PoolSensors(T, compass_rate_hz=20.0)
    assert sensors.hold_steps[3] == 500 and sensors.hold_steps[2] == 1
    truth = np.zeros((1500, 9))
    truth[:, 3] = np.linspace(0, 1.0, 1500)  # ψ ramps; reading changes only every 500 samples
    y = _readings(sensors, truth)
    psi = y[:, 3]
    assert np.all(psi[:500] == psi[0]) and np.all(psi[500:1000] == psi[500])
    assert psi[500] != psi[0] and psi[1000] != psi[500]
    assert len(np.unique(y[:, 2])) > 1  # depth still fresh every sample


def test_nan_reading_holds_last_valid_sample():
    sensors = PoolSensors(T)
    state = sensors.reset(np.random.default_rng(0))
    z = np.array([0, 0, 1.0, 0.2, 0.1, 0.2, 0.3, 0.4, 0.5])
    y0 = sensors.measure(state, 0, z)
    bad = z.copy()
    bad[4] = np.nan
    y1 = sensors.measure(state, 1, bad)
    assert y1[4] == y0[4] and not np.isnan(y1[2:]).any()


def test_sensor_validation():
    with pytest.raises(ConfigError, match="resolution"):
        PoolSensors(T, depth_accuracy=1e-3, depth_resolution=0.01)
    with pytest.raises(ConfigError, match="Generator"):
        PoolSensors(T).reset(np.random.RandomState(0))
    with pytest.raises(ShapeError, match="zeta"):
        s = PoolSensors(T)
        s.measure(s.reset(np.random.default_rng(0)), 0, np.zeros(7))


# ----------------------------------------------------------------------------- velocity


def test_filtered_difference_recovers_derivative_with_expected_lag():
    fc = 5.0
    tau_f = 1 / (2 * math.pi * fc)
    f, A = 0.3, 0.2  # Hz, rad: a slow joint motion
    w = 2 * math.pi * f
    t = np.arange(0, 4.0, T)
    y = A * np.sin(w * t)
    est = FilteredDifference(T, cutoff_hz=fc, n=1)
    st = est.reset(v0=[A * w])
    v = np.array([est.apply(st, [yk])[0] for yk in y])
    # Steady state: the derivative delayed by τ_f, amplitude 1/sqrt(1 + (ωτ_f)²).
    late = t > 10 * tau_f
    gain = 1 / math.sqrt(1 + (w * tau_f) ** 2)
    expected = gain * A * w * np.cos(w * (t - tau_f))
    assert np.max(np.abs(v[late] - expected[late])) < 2e-3 * A * w
    # Without the lag the error would be ~ω τ_f of the amplitude, far larger.
    assert np.max(np.abs(v[late] - A * w * np.cos(w * t[late]))) > 0.05 * A * w


def test_filtered_difference_is_exact_on_ramps_with_unit_dc_gain():
    est = FilteredDifference(T, cutoff_hz=[1.0, 5.0, np.inf], n=3)
    st = est.reset()
    slope = np.array([0.05, -0.2, 1.5])
    for k in range(60_000):
        v = est.apply(st, slope * k * T + 0.3)
    np.testing.assert_allclose(v, slope, rtol=1e-9)
    # Time constant: after one τ_f the step in slope has risen to 1 − 1/e.
    est = FilteredDifference(T, cutoff_hz=2.0, n=1)
    st = est.reset()
    n_tau = round(1 / (2 * math.pi * 2.0) / T)
    for k in range(n_tau + 1):
        v = est.apply(st, [0.1 * k * T])
    assert v[0] / 0.1 == pytest.approx(1 - math.exp(-n_tau * T * 2 * math.pi * 2.0), rel=1e-9)
    assert v[0] / 0.1 == pytest.approx(1 - 1 / math.e, abs=1e-3)


def test_velocity_noise_formula_matches_simulation():
    rng = np.random.default_rng(1)
    sigma, fc = 0.005, 1.0
    est = FilteredDifference(T, cutoff_hz=fc, n=1)
    st = est.reset()
    noise = rng.normal(0, sigma, 150_000)
    v = np.array([est.apply(st, [x])[0] for x in noise])[20_000:]
    # Filter correlation time ~1/(2π f_c T) = 1600 samples: ~80 independent windows,
    # so the sample std is good to ≈ 8 %.
    assert np.std(v) == pytest.approx(velocity_noise_std(sigma, T, fc), rel=0.2)
    assert velocity_noise_std(sigma, T, fc) == pytest.approx(2 * math.pi * fc * sigma, rel=0.01)


def test_dropout_holds_estimate_and_bridges_gap():
    est = FilteredDifference(T, cutoff_hz=5.0, n=2)
    st = est.reset()
    slope = np.array([0.1, -0.3])
    for k in range(20_000):
        v = est.apply(st, slope * k * T)
    held = est.apply(st, [np.nan, (20_000) * T * slope[1]])
    assert held[0] == v[0]
    for k in range(20_001, 20_050):
        v = est.apply(st, [np.nan if k < 20_040 else slope[0] * k * T, slope[1] * k * T])
    # No spike on recovery: the difference spans the gap.
    np.testing.assert_allclose(v, slope, rtol=1e-6)


def test_pool_velocity_estimator_defaults():
    est = PoolSensors(T).velocity_estimator()
    assert est.n == 7
    np.testing.assert_array_equal(est.cutoff_hz, [3, 5, 20, 20, 20, 20, 20])


def test_zeta_dot_to_xi_inverts_eq3_jacobian():
    rng = np.random.default_rng(4)
    for _ in range(20):
        psi = rng.uniform(-4, 4)
        xi = rng.normal(size=9)
        c, s = math.cos(psi), math.sin(psi)
        J = np.eye(9)
        J[:2, :2] = [[c, -s], [s, c]]  # Eq. (3)
        np.testing.assert_allclose(zeta_dot_to_xi(J @ xi, psi), xi, atol=1e-12)
    out = zeta_dot_to_xi(np.r_[np.nan, np.nan, rng.normal(size=7)], 0.4)
    assert np.isnan(out[:2]).all() and not np.isnan(out[2:]).any()
