"""DTDE (Eqs. 6-11) on a known discrete plant, and Eq. (22) checks."""

import warnings

import numpy as np
import pytest

from uvms.control.dtde import DTDE, check_eq22
from uvms.errors import ShapeError, StabilityConditionError


def _one_dof(mbar_p, kp, kd, T, i=2):
    g = np.zeros(9)
    mp, p, d = g.copy(), g.copy(), g.copy()
    mp[i], p[i], d[i] = mbar_p, kp, kd
    ctrl = np.zeros(9, bool)
    ctrl[i] = True
    return DTDE(T, mp, p, d, controlled=ctrl)


def test_hhat_equals_h_of_previous_step_and_eq11_by_hand():
    """Plant M(ξ(k+1) − ξ(k)) + T h(k) = T τ(k) with h = d ξ + w (Eq. 5, exact)."""
    T, M, dmp, mbar_p, kp, kd = 0.01, 50.0, 8.0, 400.0, 0.5, 2.0
    mbar = mbar_p * T
    ctl = _one_dof(mbar_p, kp, kd, T)
    rng = np.random.default_rng(0)
    xs, vs = [0.0], [0.0]
    taus, H = [0.0], []  # τ(−1) = 0
    hand = []
    zd = lambda k: 0.1 * np.sin(0.3 * k)  # noqa: E731
    zdd = lambda k: 0.03 * np.cos(0.3 * k) / T  # noqa: E731
    for k in range(30):
        zeta = np.zeros(9)
        xi = np.zeros(9)
        zeta[2], xi[2] = xs[k], vs[k]
        ref = np.zeros((3, 9))
        ref[0, 2], ref[1, 2] = zd(k), zdd(k)
        tau = ctl.step(None, zeta, xi, ref, np.eye(9)[2] * taus[-1])[2]
        # Eq. (11) by hand, 1 DOF (J = 1)
        e, edot = zd(k) - xs[k], zdd(k) - vs[k]
        hand.append(mbar_p * (zdd(k) + kd * edot + kp * e) + taus[-1] - mbar_p * vs[k])
        taus.append(tau)
        w = rng.normal(0, 3)
        v_next = vs[k] + T * (tau - dmp * vs[k] - w) / M
        # Eq. (7): H(k) = M(ξ(k+1) − ξ(k)) − M̄ ξ(k+1) + ∫h
        H.append(M * (v_next - vs[k]) - mbar * v_next + T * (dmp * vs[k] + w))
        # Eq. (6) holds by construction of H
        assert mbar * v_next + H[-1] == pytest.approx(T * tau, rel=1e-12, abs=1e-12)
        vs.append(v_next)
        xs.append(xs[k] + T * v_next)
        if k >= 1:
            # Eq. (8) inverted: Ĥ(k) = T τ(k) − M̄ u(k); Eq. (10): Ĥ(k) = H(k − 1)
            u = zdd(k) + kd * edot + kp * e
            h_hat = T * tau - mbar * u
            assert h_hat == pytest.approx(H[k - 1], rel=1e-10, abs=1e-12)
    np.testing.assert_allclose(taus[1:], hand, rtol=1e-13)


def test_vehicle_rotation_uses_predicted_heading():
    T = 1e-3
    mp = np.full(9, 5.0)
    ctl = DTDE(T, mp, np.full(9, 0.5), np.full(9, 1.0))
    zeta = np.array([0.1, 0.2, 0.0, 0.8, 0, 0, 0, 0, 0])
    xi = np.array([0.3, -0.1, 0.0, 2.0, 0, 0, 0, 0, 0])
    ref = np.zeros((3, 9))
    ref[1, :2] = [0.4, 0.2]
    tau = ctl.step(None, zeta, xi, ref, np.zeros(9))
    psi, psi1 = zeta[3], zeta[3] + T * xi[3]
    rot = lambda a: np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])  # noqa: E731
    zdot = rot(psi) @ xi[:2]
    w = ref[1, :2] + 1.0 * (ref[1, :2] - zdot) + 0.5 * (ref[0, :2] - zeta[:2])
    expected = 5.0 * rot(psi1).T @ w - 5.0 * xi[:2]
    np.testing.assert_allclose(tau[:2], expected, rtol=1e-12)


def test_eq22_warns_and_strict_raises():
    m = np.array([300.0, 300, 300, 100, 2, 2, 1, 0.1, 2e-5])
    mp = np.array([6, 6, 6, 6, 2, 2, 1, 0.8, 0.06])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        DTDE(1e-3, mp, np.ones(9), np.ones(9), plant_mass_diag=m)
    assert len(w) == 1 and "q5" not in str(w[0].message) and "DOF 8" in str(w[0].message)
    with pytest.raises(StabilityConditionError, match="DOF 8"):
        DTDE(1e-3, mp, np.ones(9), np.ones(9), plant_mass_diag=m, strict=True)
    assert check_eq22(np.array([0.0, 1.0, 3.0]), np.array([1.0, 1.0, 1.0])) == [
        "DOF 0: M̄ = 0 is outside (0, 2·M_ii) = (0, 2)",
        "DOF 2: M̄ = 3 is outside (0, 2·M_ii) = (0, 2)",
    ]


def test_bad_gain_shape_is_named():
    with pytest.raises(ShapeError, match="K_P must have 9 entries"):
        DTDE(1e-3, np.ones(9), np.ones(8), np.ones(9))
    with pytest.raises(ValueError, match="T must be"):
        DTDE(0.0, np.ones(9), np.ones(9), np.ones(9))
