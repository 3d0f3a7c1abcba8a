"""Baseline controllers: one shared conformance check, and each law against known physics."""

import copy

import numpy as np
import pytest
from _helpers import random_state

from uvms.control.base import Actuation
from uvms.control.ctc import CTC, model_with_error
from uvms.control.pid import PID
from uvms.control.smc import SMC
from uvms.control.tdc import TDC
from uvms.control.tde import TDE
from uvms.errors import ConfigError
from uvms.framework import catalog
from uvms.scenarios.loader import build, load_scenario, run_setup, validate
from uvms.scenarios.schema import controller_kinds
from uvms.stability.linear import closed_loop_matrix
from uvms.stability.loop import Loop
from uvms.stability.plant import zoh_plant
from uvms.stability.response import simulate_linear

ONES = [1.0] * 9
TABLES = {
    "dtde": dict(Mbar_prime=[6, 6, 6, 6, 2, 2, 1, 0.8, 0.06], K_P=[0.4] * 9, K_D=[2.0] * 9),
    "tdc": dict(Mbar=[30, 30, 30, 10, 0.01, 0.01, 0.01, 0.005, 1e-5], K_P=[25.0] * 9,
                K_D=[10.0] * 9),
    "tde": dict(Mbar=[30, 30, 30, 10, 0.01, 0.01, 0.01, 0.005, 1e-5], K_P=[25.0] * 9,
                K_D=[10.0] * 9, accel_cutoff_hz=[20.0] * 9),
    "pid": dict(K_p=[2000, 2000, 2000, 500, 20, 20, 20, 5, 0.1],
                K_i=[500, 500, 500, 100, 5, 5, 5, 1, 0.02],
                K_d=[800, 800, 800, 200, 5, 5, 5, 1, 0.01]),
    "ctc": dict(K_P=[25.0] * 9, K_D=[10.0] * 9),
    "smc": dict(Lambda=[5.0] * 9, K=[100, 100, 100, 30, 1, 1, 1, 0.3, 0.01],
                rho=[5, 5, 5, 2, 0.1, 0.1, 0.1, 0.05, 0.001], c=[10.0] * 9),
}  # fmt: skip


@pytest.fixture(scope="module")
def paper():
    return build(load_scenario("paper-sim"))


def make(kind, setup, **extra):
    table = dict(kind=kind, T=1e-3, **TABLES[kind], **extra)
    cfg = controller_kinds()[kind][0].model_validate(table)
    return controller_kinds()[kind][1](cfg, setup.plant, setup.reference)


def _inputs(rng, n_steps):
    out = []
    for _ in range(n_steps):
        zeta, xi = random_state(rng, 0.5)
        ref = rng.normal(0.0, 0.5, (3, 9))
        tau_prev = rng.normal(0.0, 5.0, 9)
        out.append((zeta, xi, ref, tau_prev))
    return out


def _run(ctl, state, inputs):
    return np.array([ctl.step(state, *x) for x in inputs])


@pytest.mark.parametrize("kind", catalog.kinds("controller"))
def test_conformance(kind, paper):
    """Shape, finiteness, reset reproducibility, no hidden or shared state."""
    assert kind in TABLES, f"give TABLES example gains for the catalogued kind {kind!r}"
    ctl = make(kind, paper)
    assert ctl.n == 9 and ctl.T == 1e-3
    rng = np.random.default_rng(1)
    inputs = _inputs(rng, 25)
    frozen = copy.deepcopy(inputs)
    params = {k: copy.deepcopy(v) for k, v in vars(ctl).items() if isinstance(v, np.ndarray)}
    z0, x0 = random_state(rng)

    s1 = ctl.reset(z0, x0)
    first = _run(ctl, s1, inputs)
    assert first.shape == (25, 9) and first.dtype == float
    assert np.all(np.isfinite(first)), f"{kind} gave non-finite output on valid input"
    tau_a = ctl.step(s1, *inputs[0])
    tau_b = ctl.step(s1, *inputs[0])
    assert tau_a is not tau_b and not np.shares_memory(tau_a, tau_b)
    # inputs untouched
    for got, want in zip(inputs, frozen, strict=True):
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)
    # reset gives the same run again
    np.testing.assert_array_equal(_run(ctl, ctl.reset(z0, x0), inputs), first)
    # two runs interleaved on one object do not see each other
    sa, sb = ctl.reset(z0, x0), ctl.reset(z0, x0)
    other = _inputs(np.random.default_rng(2), 25)
    outs_a = []
    for xa, xb in zip(inputs, other, strict=True):
        outs_a.append(ctl.step(sa, *xa))
        ctl.step(sb, *xb)
    np.testing.assert_array_equal(np.array(outs_a), first)
    # a second instance agrees, and parameters did not change
    np.testing.assert_array_equal(_run(make(kind, paper), ctl.reset(z0, x0), inputs), first)
    for k, v in params.items():
        np.testing.assert_array_equal(getattr(ctl, k), v)


@pytest.mark.parametrize("kind", sorted(TABLES))
def test_uncontrolled_dofs_get_zero_even_if_unmeasured(kind, paper):
    mask = [False, False] + [True] * 7
    ctl = make(kind, paper, controlled=mask)
    zeta, xi = random_state(np.random.default_rng(3), 0.3)
    zeta[:2] = np.nan
    xi[:2] = np.nan
    st = ctl.reset(np.nan_to_num(zeta), np.nan_to_num(xi))
    tau = ctl.step(st, zeta, xi, np.zeros((3, 9)), np.zeros(9))
    assert np.all(tau[:2] == 0) and np.all(np.isfinite(tau))


# ----------------------------------------------------------------------------- TDC and TDE


def _one_dof_loop(ctl, m, d, T, s0, n_steps, ref=None, i=2):
    """Drive the 9-DOF controller on DOF i of an exact-ZOH linear plant m v̇ + d v = τ."""
    Phi, Gam = zoh_plant(m, d, T)
    x, v = s0[0], s0[1]
    xi0 = np.zeros(9)
    xi0[i] = s0[3] if len(s0) > 3 else v
    state = ctl.reset(np.zeros(9), xi0)
    tau_prev = np.zeros(9)
    tau_prev[i] = s0[2]
    xs = [x]
    for k in range(n_steps):
        zeta, xi = np.zeros(9), np.zeros(9)
        zeta[i], xi[i] = x, v
        r = np.zeros((3, 9))
        if ref is not None:
            r[:, i] = ref[k]
        tau_prev = ctl.step(state, zeta, xi, r, tau_prev)
        x, v = Phi[0] @ (x, v) + Gam[0] * tau_prev[i], Phi[1] @ (x, v) + Gam[1] * tau_prev[i]
        xs.append(x)
    return np.array(xs)


def _only(i, value, n=9):
    a = np.zeros(n)
    a[i] = value
    return a


def test_tdc_matches_its_analytic_discrete_closed_loop():
    """TDC on m v̇ + d v = τ (exact ZOH): x(k) = [V Λ^k V⁻¹ s(0)]_x, s = [x, v, τ(k−1), v(k−1)]."""
    m, d, T, Mbar, kp, kd = 40.0, 6.0, 0.01, 25.0, 16.0, 8.0
    mask = np.arange(9) == 2
    ctl = TDC(T, _only(2, Mbar), _only(2, kp), _only(2, kd), controlled=mask)
    A = closed_loop_matrix(Loop("tdc", m, d, Mbar=Mbar, K_P=kp, K_D=kd, T=T))
    lam, V = np.linalg.eig(A)
    assert np.max(np.abs(lam)) < 1  # a stable loop, so the test is about the transient
    s0 = np.array([0.2, -0.5, 3.0, 0.4])
    n = 200
    coef = np.linalg.solve(V, s0)
    analytic = np.array([(V @ (lam**k * coef)).real[0] for k in range(n + 1)])
    got = _one_dof_loop(ctl, m, d, T, s0, n)
    np.testing.assert_allclose(got, analytic, rtol=0, atol=1e-12)
    # and the tracking recursion of the independent linear simulator
    t = np.arange(n) * T
    ref = np.stack([np.sin(3 * t), 3 * np.cos(3 * t), -9 * np.sin(3 * t)], axis=1)
    loop = Loop("tdc", m, d, Mbar=Mbar, K_P=kp, K_D=kd, T=T)
    lin = simulate_linear(loop, x0=0.0, v0=0.0, n_steps=n, ref=ref)
    got = _one_dof_loop(ctl, m, d, T, np.zeros(4), n, ref=ref)
    np.testing.assert_allclose(got, lin.x, rtol=0, atol=1e-12)


def test_tdc_diverges_where_the_analytic_loop_does():
    m, d, T, kp, kd = 40.0, 0.0, 0.01, 16.0, 8.0
    bound = 2 * m / (1 + kd * T / 2)  # tdc on a pure mass (uvms.stability.linear)
    for Mbar, grows in ((0.97 * bound, False), (1.03 * bound, True)):
        ctl = TDC(T, _only(2, Mbar), _only(2, kp), _only(2, kd), controlled=np.arange(9) == 2)
        x = _one_dof_loop(ctl, m, d, T, np.array([0.1, 0.0, 0.0, 0.0]), 600)
        assert (abs(x[-1]) > 1.0) == grows


def test_tde_matches_its_analytic_closed_loop_and_reduces_to_tdc():
    m, d, T, Mbar, kp, kd, fc = 40.0, 6.0, 0.01, 25.0, 16.0, 8.0, 4.0
    mask = np.arange(9) == 2
    ctl = TDE(T, _only(2, Mbar), _only(2, kp), _only(2, kd), fc, controlled=mask)
    A = closed_loop_matrix(Loop("tde", m, d, Mbar=Mbar, K_P=kp, K_D=kd, T=T, f_c=fc))
    s = np.array([0.2, -0.5, 0.0, -0.5, 0.0])  # â(−1) = 0, v(−1) = v(0)
    got = _one_dof_loop(ctl, m, d, T, s[:4], 150)
    want = [s[0]]
    for _ in range(150):
        s = A @ s
        want.append(s[0])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    raw = TDE(T, _only(2, Mbar), _only(2, kp), _only(2, kd), np.inf, controlled=mask)
    tdc = TDC(T, _only(2, Mbar), _only(2, kp), _only(2, kd), controlled=mask)
    s0 = np.array([0.2, -0.5, 1.0, -0.5])
    np.testing.assert_array_equal(
        _one_dof_loop(raw, m, d, T, s0, 50), _one_dof_loop(tdc, m, d, T, s0, 50)
    )


def test_desired_acceleration_includes_the_rotation_rate_term():
    """ζ̈ = J ξ̇ + J̇ ξ: with e = ė = 0 and ζ̈_d = 0, TDC asks for ξ̇ = −J⁻¹J̇ξ (circle)."""
    T = 1e-3
    ctl = TDC(T, np.ones(9), np.zeros(9), np.zeros(9))
    psi, r, u = 0.7, 0.5, 2.0
    zeta = np.zeros(9)
    zeta[3] = psi
    xi = np.zeros(9)
    xi[0], xi[3] = u, r
    ref = np.zeros((3, 9))
    ref[1, 0], ref[1, 1] = u * np.cos(psi), u * np.sin(psi)  # ė = 0
    state = ctl.reset(zeta, xi)
    tau = ctl.step(state, zeta, xi, ref, np.zeros(9))
    # −J⁻¹ J̇ ξ = −r·[−v, u] in the body frame = [0, −r u]
    np.testing.assert_allclose(tau[:2], [0.0, -r * u], atol=1e-12)


# ----------------------------------------------------------------------------- CTC and SMC


def _ctc_run(T, *, factor=1.0, duration=8.0):
    sc = load_scenario("paper-sim", [f"controller.T={T}"])
    d = sc.model_dump()
    d["controller"] = dict(
        kind="ctc",
        T=T,
        K_P=[400.0] * 9,
        K_D=[40.0] * 9,
        model_error=dict(added_mass=factor, damping=factor, link_mass=factor),
    )
    d["disturbance"] = dict(kind="none")
    r = run_setup(build(validate(d)), duration=duration)
    assert r.success, r.message
    return np.abs(r.error).max()


def test_ctc_with_a_perfect_model_tracks_to_the_hold_error():
    """No disturbance, exact model: the only error is the O(T) of holding τ over a sample."""
    e1 = _ctc_run(1e-3)
    e2 = _ctc_run(5e-4)
    assert e1 < 2e-5  # m / rad, on moves of metres and tens of degrees
    assert e2 / e1 == pytest.approx(0.5, abs=0.03)  # first order in T: discretisation only
    assert _ctc_run(1e-3, factor=1.3) > 30 * e1  # a 30 % model error is not hidden


def test_model_with_error_scales_a_copy():
    """M(ζ) is affine in each factor: M_RB + s·M_A, and linear in the link masses."""
    plant = build(load_scenario("paper-sim")).plant
    z = np.random.default_rng(5).uniform(-1, 1, 9)
    m1 = plant.mass_matrix(z)

    def mass(**kw):
        return model_with_error(plant, **kw).mass_matrix(z)

    for key in ("added_mass", "link_mass"):
        np.testing.assert_allclose(
            mass(**{key: 1.3}) - m1, 0.6 * (m1 - mass(**{key: 0.5})), rtol=0, atol=1e-9
        )
    assert np.abs(mass(added_mass=1.3) - m1).max() > 10.0  # kg: the vehicle's added mass moved
    assert plant.params == build(load_scenario("paper-sim")).plant.params  # plant untouched
    light = model_with_error(plant, link_mass=0.7, damping=1.2)
    # the bare arm's total rigid mass is the surge entry minus the vehicle's 220 kg
    bare_arm = plant.tree.inertia_rb[1:, 0, 0].sum()
    assert light.tree.inertia_rb[1:, 0, 0].sum() == pytest.approx(0.7 * bare_arm)
    assert bare_arm == pytest.approx(sum(plant.params.arm.masses))
    np.testing.assert_allclose(light.tree.veh_lin_damp, 1.2 * plant.tree.veh_lin_damp)
    np.testing.assert_allclose(light.tree.joint_damp, 1.2 * plant.tree.joint_damp)
    with pytest.raises(ValueError, match="link_mass"):
        model_with_error(plant, link_mass=0.0)


def test_smc_without_switching_is_ctc_on_its_reference_acceleration(paper):
    model = paper.plant
    lam = np.linspace(1.0, 3.0, 9)
    smc = SMC(1e-3, model, lam, np.zeros(9), np.zeros(9), np.ones(9))
    ctc = CTC(1e-3, model, np.zeros(9), lam)
    for zeta, xi, ref, tau_prev in _inputs(np.random.default_rng(4), 5):
        np.testing.assert_allclose(
            smc.step(None, zeta, xi, ref, tau_prev), ctc.step(None, zeta, xi, ref, tau_prev),
            rtol=1e-12, atol=1e-9,
        )  # fmt: skip


# ----------------------------------------------------------------------------- PID


class _Clamp(Actuation):
    def __init__(self, limit):
        self.limit = limit

    def reset(self):
        return None

    def apply(self, state, tau_cmd, t):
        tau = np.clip(tau_cmd, -self.limit, self.limit)
        return tau, tau, ()


def test_pid_back_calculation_limits_windup():
    """A step the clamped actuator cannot follow quickly: back-calculation cuts the overshoot."""
    sc = load_scenario("paper-sim")
    d = sc.model_dump()
    d["disturbance"] = dict(kind="none")
    d["trajectory"] = dict(initial=[0.0] * 9, segments=[dict(dofs=["z"], start=0.5, end=1.0,
                                                             to=[1.0])])  # fmt: skip
    kp, ki, kd = np.zeros(9), np.zeros(9), np.zeros(9)
    kp[2], ki[2], kd[2] = 4000.0, 4000.0, 1500.0
    mask = np.arange(9) == 2
    over = {}
    for name, tt in (("back-calculation", None), ("none", np.inf)):
        setup = build(validate(d))
        pid = PID(1e-3, kp, ki, kd, tracking_time=tt, controlled=mask)
        import dataclasses

        setup = dataclasses.replace(setup, controller=pid, actuation=_Clamp(60.0))
        r = run_setup(setup, duration=12.0)
        assert r.success
        over[name] = r.zeta[:, 2].max() - 1.0
    assert over["none"] > 2 * over["back-calculation"] > 0


def test_bad_gains_are_named():
    with pytest.raises(ValueError, match="K_i must be >= 0"):
        PID(1e-3, ONES, [-1.0] * 9, ONES)
    with pytest.raises(ValueError, match="accel_cutoff_hz"):
        TDE(1e-3, ONES, ONES, ONES, 0.0)
    with pytest.raises(ConfigError, match="9 entries"):
        bad = dict(kind="tdc", T=1e-3, Mbar=[1.0], K_P=ONES, K_D=ONES)
        validate({**load_scenario("paper-sim").model_dump(), "controller": bad})
