"""Cross-checks of the exact per-DOF sampled-data analysis (uvms.stability.linear)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from uvms.errors import ConfigError, PhysicsError, ShapeError
from uvms.stability.linear import (
    closed_loop_matrix,
    control_rows,
    dtde_jury,
    spectral_radius,
    step_rows,
)
from uvms.stability.loop import Loop, linear_laws, state_names
from uvms.stability.maps import gain_map, plot_stability_maps, spectral_radius_map
from uvms.stability.margins import margin, min_damping
from uvms.stability.paper import eq14_roots, eq22_ok, equivalent_pi_gains, pi_damping_bound
from uvms.stability.plant import zoh_plant
from uvms.stability.response import simulate_linear

# The paper's Section IV gains and the illustrative per-DOF inertia/damping.
T_PAPER = 1e-3
KP_PAPER = 0.1 * np.array([4, 4, 4, 8, 4, 8, 8, 4, 4], float)
KD_PAPER = np.array([3, 3, 3, 2, 2, 0.05, 0.05, 0.05, 0.05])
MP_PAPER = np.array([6, 6, 6, 6, 2, 2, 1, 0.8, 0.06])
M_ILL = np.array([342, 440, 489, 110, 2.0, 1.5, 0.6, 0.05, 0.0002])
D_ILL = np.array([55, 196, 166, 31, 0.5, 0.5, 0.5, 0.1, 0.01])
DOFS = ("x", "y", "z", "psi", "q1", "q2", "q3", "q4", "q5")


def log_uniform(lo, hi):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e)


loop_params = st.fixed_dictionaries(
    {
        "law": st.sampled_from(linear_laws()),
        "m": log_uniform(1e-4, 1e3),
        "d_over_m": st.one_of(st.just(0.0), log_uniform(1e-3, 1e2)),
        "T": log_uniform(1e-4, 1e-1),
        "ratio": log_uniform(1e-6, 3.0),
        "K_P": log_uniform(1e-2, 1e2),
        "K_D": log_uniform(1e-2, 1e1),
        "f_c": log_uniform(1.0, 1e3),
        "s0": st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),
    }
)


def _kw(p):
    return {"f_c": p["f_c"]} if p["law"] == "tde" else {}


# ---------------------------------------------------------------- A_cl vs time simulation


@settings(max_examples=80, deadline=None)
@given(loop_params)
def test_closed_loop_matrix_reproduces_simulation(p):
    m, d, T = p["m"], p["d_over_m"] * p["m"], p["T"]
    common = dict(Mbar=p["ratio"] * m, K_P=p["K_P"], K_D=p["K_D"], T=T, **_kw(p))
    x0, v0, tp, vp, ap = p["s0"]
    n = 200
    loop = Loop(p["law"], m, d, **common)
    res = simulate_linear(loop, x0=x0, v0=v0, n_steps=n, tau_prev0=tp * m, v_prev0=vp, a_hat0=ap)
    A = closed_loop_matrix(loop)
    assert A.shape == (len(state_names(p["law"])),) * 2
    assert res.state_names == state_names(p["law"])
    s = res.states[0].copy()
    rec = np.empty_like(res.states)
    rec[0] = s
    for k in range(n):
        s = A @ s
        rec[k + 1] = s
    scale = np.max(np.abs(res.states), axis=0)
    assume(np.all(np.isfinite(scale)) and np.all(scale > 0))
    rel = np.max(np.abs(rec - res.states) / scale)
    assert rel < 1e-9, rel
    # The recorded τ(k−1) column is the command the simulation applied.
    np.testing.assert_allclose(res.states[1:, 2], res.tau, rtol=0, atol=0)


@settings(max_examples=80, deadline=None)
@given(loop_params)
def test_closed_form_rows_match_the_controllers_scalar_step(p):
    # The closed forms of A_cl's control rows against the law as each controller's
    # SPEC.linear.scalar_step writes it (stepped once from each unit state).
    m, d, T = p["m"], p["d_over_m"] * p["m"], p["T"]
    loop = Loop(p["law"], m, d, Mbar=p["ratio"] * m, K_P=p["K_P"], K_D=p["K_D"], T=T, **_kw(p))
    closed, stepped = control_rows(loop), step_rows(loop)
    assert closed.shape == stepped.shape == (len(loop.state_names) - 2, len(loop.state_names))
    scale = np.max(np.abs(closed), axis=1, keepdims=True)
    np.testing.assert_allclose(stepped / scale, closed / scale, rtol=0, atol=1e-12)


def test_mbar_and_mbar_prime_are_the_same_loop():
    a = closed_loop_matrix(Loop("dtde", 2.0, 0.5, Mbar_prime=2.0, K_P=0.4, K_D=2.0, T=1e-3))
    b = closed_loop_matrix(Loop("dtde", 2.0, 0.5, Mbar=2.0e-3, K_P=0.4, K_D=2.0, T=1e-3))
    np.testing.assert_allclose(a, b, rtol=1e-15)


def test_tde_without_filter_is_tdc():
    kw = dict(Mbar=3.0, K_P=25.0, K_D=10.0, T=2e-3)
    tdc_loop, tde_loop = Loop("tdc", 2.0, 1.0, **kw), Loop("tde", 2.0, 1.0, f_c=math.inf, **kw)
    tdc = simulate_linear(tdc_loop, x0=0.3, v0=-0.2, n_steps=400)
    tde = simulate_linear(tde_loop, x0=0.3, v0=-0.2, n_steps=400)
    np.testing.assert_allclose(tde.states[:, :4], tdc.states, rtol=1e-12, atol=1e-15)
    # The filter adds one state with eigenvalue α = 0.
    ev_tdc = np.linalg.eigvals(closed_loop_matrix(tdc_loop))
    ev_tdc = np.sort_complex(np.append(ev_tdc, 0.0))
    ev_tde = np.linalg.eigvals(closed_loop_matrix(tde_loop))
    ev_tde = np.sort_complex(ev_tde)
    np.testing.assert_allclose(ev_tde, ev_tdc, atol=1e-10)


# ---------------------------------------------------------------- plant discretisation


def _rk4(m, d, tau, x, v, T, n=2000):
    def f(s):
        return np.array([s[1], (tau - d * s[1]) / m])

    s, h = np.array([x, v], float), T / n
    for _ in range(n):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


@pytest.mark.parametrize(
    "m, d, T",
    [(342.0, 55.0, 1e-3), (1.0, 0.0, 0.1), (2e-4, 0.01, 1e-3), (0.05, 0.1, 0.05), (3.0, 30.0, 0.5)],
)
def test_zoh_matches_rk4(m, d, T):
    Phi, Gam = zoh_plant(m, d, T)
    for x, v, tau in [(0.0, 0.0, 1.0), (0.7, -1.3, 0.0), (-0.2, 0.4, -2.5)]:
        ref = _rk4(m, d, tau, x, v, T)
        got = Phi @ [x, v] + Gam * tau
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-13 * (1 + abs(tau) * T / m))


def test_zoh_pure_mass_closed_form():
    Phi, Gam = zoh_plant(4.0, 0.0, 0.1)
    np.testing.assert_allclose(Phi, [[1.0, 0.1], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(Gam, [0.1**2 / 8.0, 0.1 / 4.0], rtol=1e-14)


# ---------------------------------------------------------------- tdc: the 0 < M̄ < 2m bound


@pytest.mark.parametrize("m, K_P, K_D, T", [(5.0, 0.25, 1.0, 1e-3), (300.0, 1.0, 2.0, 1e-3)])
def test_tdc_pure_mass_crosses_at_two_m(m, K_P, K_D, T):
    def f(r):
        return spectral_radius(Loop("tdc", m, 0.0, Mbar=r * m, K_P=K_P, K_D=K_D, T=T)) - 1.0

    r_c = brentq(f, 1.5, 2.5, xtol=1e-12)
    assert abs(r_c - 2.0) < 0.01 * 2.0
    # At z = −1 the ZOH position response vanishes, so K_P drops out of the
    # flip condition: the exact crossing for a pure mass is 2 / (1 + K_D T / 2).
    assert r_c == pytest.approx(2.0 / (1.0 + 0.5 * K_D * T), rel=1e-9)
    ev = np.linalg.eigvals(
        closed_loop_matrix(Loop("tdc", m, 0.0, Mbar=1.001 * r_c * m, K_P=K_P, K_D=K_D, T=T))
    )
    lead = ev[np.argmax(np.abs(ev))]
    assert lead.real < -1.0 and abs(lead.imag) < 1e-9
    mg = margin(Loop("tdc", m, 0.0, Mbar=m, K_P=K_P, K_D=K_D, T=T))
    assert mg.Mbar[1] == pytest.approx(r_c, rel=1e-5)


# ---------------------------------------------------------------- the paper's conditions


def test_eq22_ok_flags_exactly_outside_open_interval():
    rng = np.random.default_rng(22)
    M = 10.0 ** rng.uniform(-4, 3, size=(7, 1))
    r = np.array([-1.0, 0.0, 1e-9, 0.5, 1.0, 1.999, 2.0, 2.001, 5.0])
    ok = eq22_ok(r * M, M)
    assert ok.shape == (7, r.size)
    expected = np.broadcast_to((r > 0.0) & (r < 2.0), ok.shape)
    np.testing.assert_array_equal(ok, expected)
    inner = (r != 0.0) & (r != 2.0)
    np.testing.assert_array_equal(ok[:, inner], (np.abs(1.0 - r * M / M) < 1.0)[:, inner])


def test_eq22_ok_rejects_bad_input():
    with pytest.raises(PhysicsError):
        eq22_ok([1.0], [0.0])
    with pytest.raises(ShapeError):
        eq22_ok(np.ones(3), np.ones(4))


def test_eq14_roots_at_paper_gains():
    roots = eq14_roots(0.4, 3.0, 1e-3)
    assert roots.shape == (2,)
    # z² + 2z − 2.9996 = 0  ⇒  z = −1 ± √3.9996
    assert roots[0] == pytest.approx(-2.99989999749975, abs=1e-12)
    assert roots[1] == pytest.approx(0.99989999749975, abs=1e-12)
    assert np.sum(roots) == pytest.approx(-2.0)
    assert np.prod(roots) == pytest.approx(1e-3 * 0.4 - 3.0)
    # Eq. (14) taken literally is unstable; the exact loop at the same gains is not.
    rho = spectral_radius(Loop("dtde", 342.0, 55.0, Mbar_prime=6.0, K_P=0.4, K_D=3.0, T=1e-3))
    assert rho < 1.0 < abs(roots[0])


def test_eq14_roots_vectorised_and_complex():
    K_P = np.array([[0.4], [4e3]])
    K_D = np.array([3.0, 0.05, 1.0])
    roots = eq14_roots(K_P, K_D, 1e-3)
    assert roots.shape == (2, 3, 2)
    for i in range(2):
        for j in range(3):
            z = roots[i, j]
            np.testing.assert_allclose(
                z**2 + (K_D[j] - 1) * z + (1e-3 * K_P[i, 0] - K_D[j]), 0, atol=1e-12
            )
    assert np.all(np.abs(roots[..., 0]) >= np.abs(roots[..., 1]))


# ---------------------------------------------------------------- the PI equivalent of Eq. (11)


def test_equivalent_pi_poles_match_discrete_eigenvalues():
    m, d, Kp, Ki, K_D = 3.0, 4.0, 50.0, 20.0, 0.5
    cont = np.sort_complex(np.roots([m, d, Kp, Ki]))
    errs = []
    for T in (1e-3, 1e-4):
        Mp = Kp * T / (1.0 + K_D)
        K_P = Ki * T / Mp
        kp_eq, ki_eq = equivalent_pi_gains(Mp, K_P, K_D, T)
        assert (kp_eq, ki_eq) == (pytest.approx(Kp), pytest.approx(Ki))
        A = closed_loop_matrix(Loop("dtde", m, d, Mbar_prime=Mp, K_P=K_P, K_D=K_D, T=T))
        s = np.sort_complex(np.log(np.linalg.eigvals(A).astype(complex)) / T)
        errs.append(np.max(np.abs(s - cont)) / np.max(np.abs(cont)))
    assert errs[1] < 1e-7
    assert errs[0] / errs[1] > 50.0  # the approximation error shrinks at least like T²


@settings(max_examples=150, deadline=None)
@given(loop_params)
def test_dtde_jury_matches_closed_loop(p):
    m, d, T = p["m"], p["d_over_m"] * p["m"], p["T"]
    kw = dict(Mbar=p["ratio"] * m, K_P=p["K_P"], K_D=p["K_D"], T=T)
    loop = Loop("dtde", m, d, **kw)
    A = closed_loop_matrix(loop)
    jury = dtde_jury(loop)
    np.testing.assert_allclose(jury.coeffs, np.poly(A), rtol=1e-7, atol=1e-9)
    rho = np.max(np.abs(np.linalg.eigvals(A)))
    assume(abs(rho - 1.0) > 1e-9)
    assert jury.stable == (rho < 1.0)


@pytest.mark.parametrize("i", range(9), ids=DOFS)
def test_min_damping_is_the_pi_bound_for_paper_gains(i):
    kw = dict(Mbar_prime=MP_PAPER[i], K_P=KP_PAPER[i], K_D=KD_PAPER[i], T=T_PAPER)
    loop = Loop("dtde", M_ILL[i], 0.0, **kw)
    d_min = min_damping(loop)
    assert d_min == pytest.approx(pi_damping_bound(M_ILL[i], KP_PAPER[i], KD_PAPER[i]), rel=1e-7)
    assert spectral_radius(loop) > 1.0
    assert spectral_radius(replace(loop, d=1.001 * d_min)) < 1.0
    assert spectral_radius(replace(loop, d=0.999 * d_min)) > 1.0


# ---------------------------------------------------------------- margins and maps


def test_margin_dtde_vehicle_x():
    kw = dict(Mbar_prime=6.0, K_P=0.4, K_D=3.0, T=1e-3)
    mg = margin(Loop("dtde", 342.0, 55.0, **kw))
    assert mg.rho < 1.0
    # d > m K_P/(1 + K_D) ⇒ K_P may grow by (1 + K_D) d/(m K_P), K_D shrink to m K_P/d − 1.
    assert mg.K_P[1] == pytest.approx(4.0 * 55.0 / (342.0 * 0.4), rel=1e-5)
    assert mg.K_D[0] == pytest.approx(3.0 / (342.0 * 0.4 / 55.0 - 1.0), rel=1e-5)
    assert mg.K_P[0] == math.inf
    jury_flip = brentq(
        lambda g: (
            dtde_jury(Loop("dtde", 342.0, 55.0, **{**kw, "Mbar_prime": 6.0 * g})).minus_p_at_minus_1
        ),
        1e3,
        1e6,
    )
    assert mg.Mbar[1] == pytest.approx(jury_flip, rel=1e-5)


def test_margin_of_unstable_loop_is_nan():
    mg = margin(Loop("dtde", 1.5, 0.5, Mbar_prime=2.0, K_P=0.8, K_D=0.05, T=1e-3))
    assert mg.rho > 1.0
    assert all(math.isnan(f) for f in (*mg.Mbar, *mg.K_P, *mg.K_D))


def test_maps_index_order_and_values():
    ratios, Ts = np.array([1e-4, 0.5, 1.0, 3.0]), np.array([1e-3, 1e-2])
    # The map replaces the loop's M̄ and T by the grid's.
    tdc = Loop("tdc", 2.0, 1.0, Mbar=7.0, K_P=25.0, K_D=10.0, T=5.0)
    rmap = spectral_radius_map(tdc, ratios, Ts)
    assert rmap.shape == (4, 2)
    assert rmap[2, 1] == spectral_radius(replace(tdc, Mbar=2.0, T=1e-2))
    assert rmap[3, 0] > 1.0 > rmap[1, 0]
    K_Ps, K_Ds = np.array([0.1, 1.0, 10.0]), np.array([0.05, 3.0])
    gmap = gain_map(Loop("dtde", 342.0, 55.0, Mbar_prime=6.0, K_P=9.0, K_D=9.0, T=1e-3), K_Ps, K_Ds)
    assert gmap.shape == (3, 2)
    assert gmap[0, 1] == spectral_radius(
        Loop("dtde", 342.0, 55.0, Mbar_prime=6.0, K_P=0.1, K_D=3.0, T=1e-3)
    )
    assert gmap[2, 0] > 1.0 > gmap[0, 0]


def test_plot_stability_maps_writes_pngs(tmp_path):
    paths = plot_stability_maps(
        Loop("dtde", 342.0, 55.0, Mbar_prime=6.0, K_P=0.4, K_D=3.0, T=1e-3),
        out_dir=tmp_path / "maps",
        name="x",
        ratios=np.logspace(-6, 1, 12),
        Ts=np.logspace(-4, -2, 8),
        K_Ps=np.logspace(-2, 1, 10),
        K_Ds=np.logspace(-2, 1, 10),
    )
    assert len(paths) == 2
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------- time responses


@pytest.mark.parametrize(
    "law, kw",
    [
        # PI equivalent: s³ + 4 s² + 20 s + 10 (m = 1, d = 4), stable by Routh–Hurwitz.
        ("dtde", dict(Mbar_prime=0.02, K_P=0.5, K_D=0.0)),
        ("tdc", dict(Mbar=1.0, K_P=25.0, K_D=10.0)),
        ("tde", dict(Mbar=1.0, K_P=25.0, K_D=10.0, f_c=50.0)),
    ],
)
def test_constant_disturbance_is_rejected(law, kw):
    w = 3.0
    res = simulate_linear(Loop(law, 1.0, 4.0, T=1e-3, **kw), x0=0.1, v0=0.0, n_steps=40000, w=w)
    assert abs(res.x[-1]) < 1e-6
    assert res.tau[-1] == pytest.approx(-w, abs=1e-5)


def test_tracking_reference_is_followed():
    n, T = 6000, 1e-3
    t = np.arange(n) * T
    ref = np.stack([np.sin(t), np.cos(t), -np.sin(t)], axis=1)
    loop = Loop("tdc", 2.0, 1.0, Mbar=2.0, K_P=400.0, K_D=40.0, T=T)
    res = simulate_linear(loop, x0=0.0, v0=1.0, n_steps=n, ref=ref)
    assert np.max(np.abs(res.x[n // 2 : n] - ref[n // 2 :, 0])) < 1e-2


# ---------------------------------------------------------------- input checks


def test_bad_inputs_are_named():
    base = dict(K_P=1.0, K_D=1.0, T=1e-3)
    with pytest.raises(ConfigError, match="law"):
        Loop("pid", 1.0, 0.0, Mbar=1.0, **base)
    with pytest.raises(ConfigError, match="exactly one"):
        Loop("dtde", 1.0, 0.0, Mbar=1.0, Mbar_prime=1.0, **base)
    with pytest.raises(ConfigError, match="exactly one"):
        Loop("dtde", 1.0, 0.0, **base)
    with pytest.raises(ConfigError, match="f_c"):
        Loop("tde", 1.0, 0.0, Mbar=1.0, **base)
    with pytest.raises(ConfigError, match="fc"):
        Loop("tde", 1.0, 0.0, Mbar=1.0, fc=10.0, **base)
    with pytest.raises(ConfigError, match="f_c"):
        Loop("tdc", 1.0, 0.0, Mbar=1.0, f_c=10.0, **base)
    with pytest.raises(PhysicsError, match="m must be > 0"):
        Loop("tdc", -1.0, 0.0, Mbar=1.0, **base)
    with pytest.raises(PhysicsError, match="d must be >= 0"):
        replace(Loop("tdc", 1.0, 0.0, Mbar=1.0, **base), d=-0.1)
    with pytest.raises(ShapeError, match="w"):
        simulate_linear(
            Loop("tdc", 1.0, 0.0, Mbar=1.0, **base), x0=0, v0=0, n_steps=5, w=np.ones(4)
        )
    with pytest.raises(ConfigError, match="dtde"):
        dtde_jury(Loop("tdc", 1.0, 0.0, Mbar=1.0, **base))
