"""Section III.D stages (uvms.control.stages).

The filter is checked against the continuous solution of 1/(τs+1) and its
frequency response; the compensator against Eq. (23) as a property; the
saturation as a projection.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uvms.control.stages import FirstOrderFilter, Saturation, SignCompensator
from uvms.errors import ConfigError, PhysicsError, ShapeError

T = 1e-4
K_W_POOL = 0.1 * np.array([5, 5, 1, 1, 1, 1, 1.0])  # Section V.A

vec7 = st.lists(
    st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False), min_size=7, max_size=7
).map(np.array)


def test_filter_step_response_equals_continuous_solution():
    fc = np.array([0.5, 2.0, 10.0])
    filt = FirstOrderFilter(T, fc, 3)
    tau = 1 / (2 * np.pi * fc)
    np.testing.assert_allclose(filt.time_constant, tau)
    state = filt.reset()
    for k in range(1, 30_001):
        y = filt.apply(state, np.ones(3))
        if k % 3000 == 0:
            np.testing.assert_allclose(y, 1 - np.exp(-k * T / tau), rtol=1e-10, atol=1e-13)
    # DC gain 1; the 0.5 Hz channel reaches 1 − e^{−3π} ≈ 0.99992 after 3 s.
    np.testing.assert_allclose(y, 1.0, atol=1e-4)


def test_filter_gain_at_cutoff_is_minus_3_db():
    fc = 20.0
    filt = FirstOrderFilter(T, fc, 1)
    state = filt.reset()
    t = np.arange(0, 0.5, T)
    y = np.array([filt.apply(state, [math.sin(2 * math.pi * fc * tk)])[0] for tk in t])
    amp = np.max(np.abs(y[t > 0.3]))
    assert amp == pytest.approx(1 / math.sqrt(2), rel=5e-3)


def test_filter_state_lives_outside_the_object():
    filt = FirstOrderFilter(T, 5.0, 2)
    s1, s2 = filt.reset(), filt.reset(y0=[1.0, -1.0])
    filt.apply(s1, [1.0, 1.0])
    np.testing.assert_array_equal(s2, [1.0, -1.0])
    np.testing.assert_array_equal(filt.reset(), [0.0, 0.0])
    # Infinite cutoff passes through.
    np.testing.assert_array_equal(FirstOrderFilter(T, np.inf, 2).apply(s1, [3.0, 4.0]), [3.0, 4.0])


@settings(max_examples=100, deadline=None)
@given(vec7)
def test_sign_compensator_is_eq23(x):
    comp = SignCompensator(K_W_POOL)
    y = comp.apply(comp.reset(), x)
    nz = x != 0
    # τ = τ_fdtd + K_w sgn(τ_fdtd): same sign, magnitude raised by K_w, zero stays zero.
    assert np.all(np.sign(y) == np.sign(x))
    np.testing.assert_allclose(np.abs(y[nz]), np.abs(x[nz]) + K_W_POOL[nz], rtol=1e-15)
    assert np.all(y[~nz] == 0.0)


def test_sign_compensator_scalar_gain():
    comp = SignCompensator(0.5, n=3)
    np.testing.assert_array_equal(comp.apply(None, [-2.0, 0.0, 1.0]), [-2.5, 0.0, 1.5])


@settings(max_examples=100, deadline=None)
@given(vec7, st.floats(0.0, 50.0), st.floats(0.0, 50.0))
def test_saturation_is_a_projection(x, a, b):
    sat = Saturation(np.full(7, -a), np.full(7, b))
    y = sat.apply(sat.reset(), x)
    assert np.all(y >= -a) and np.all(y <= b)
    inside = (x >= -a) & (x <= b)
    assert np.all(y[inside] == x[inside])
    np.testing.assert_array_equal(sat.apply(None, y), y)


def test_saturation_symmetric_drive_limit():
    sat = Saturation.symmetric(5.0, n=5)  # ±5 V drive inputs, Section V.A
    np.testing.assert_array_equal(sat.apply(None, [-7, -5, 0, 4.9, 12]), [-5, -5, 0, 4.9, 5])


def test_stage_validation():
    with pytest.raises(PhysicsError, match="cutoff_hz"):
        FirstOrderFilter(T, 0.0, 3)
    with pytest.raises(PhysicsError, match="T must be"):
        FirstOrderFilter(0.0, 1.0, 3)
    with pytest.raises(ShapeError, match="cutoff_hz"):
        FirstOrderFilter(T, [1.0, 2.0], 3)
    with pytest.raises(ShapeError, match="input"):
        FirstOrderFilter(T, 1.0, 3).apply(np.zeros(3), np.zeros(4))
    with pytest.raises(ConfigError, match="K_w"):
        SignCompensator([0.1, -0.1])
    with pytest.raises(ShapeError, match="needs n"):
        SignCompensator(0.1)
    with pytest.raises(ConfigError, match="lower <= upper"):
        Saturation([1.0, 0.0], [0.0, 1.0])
    with pytest.raises(ShapeError, match="same length"):
        Saturation([0.0, 0.0], [1.0, 1.0, 1.0])
