"""Scenario-level stability report: plant extraction, paper conditions, JSON, validation."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from uvms.cli import main
from uvms.errors import ConfigError
from uvms.scenarios.loader import build, load_scenario, validate
from uvms.stability import validation as sv
from uvms.stability.coupled import coupled_closed_loop_matrix, coupled_spectral_radius
from uvms.stability.gains import LAWS, LawGains, law_gains
from uvms.stability.linear import closed_loop_matrix
from uvms.stability.loop import Loop
from uvms.stability.maps import plot_maps
from uvms.stability.paper import eq14_roots
from uvms.stability.plant import dof_damping, linearise_plant
from uvms.stability.scenario import analyse_scenario

X, Q2 = 0, 5


def _report(overrides=None, **kw):
    kw.setdefault("samples", 5)
    return analyse_scenario("paper-sim", overrides, **kw)


@pytest.fixture(scope="module")
def report():
    return _report()


@pytest.fixture(scope="module")
def setup():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build(load_scenario("paper-sim"))


# ---------------------------------------------------------------- per-DOF plant extraction


def test_inertia_is_the_plants_diagonal_inertia(report, setup):
    lin = report.plant
    ref = setup.reference.sample(lin.t)
    np.testing.assert_allclose(lin.M_ii, setup.plant.diagonal_inertia(ref[0, 0]), rtol=1e-12)
    for j in range(lin.t.size):
        np.testing.assert_allclose(
            lin.M_ii_traj[j], setup.plant.diagonal_inertia(ref[j, 0]), rtol=1e-12
        )
    # The arm unfolds, so the shoulder inertia grows several-fold over the reference.
    q2 = report.dof("q2")
    assert q2.M_ii == pytest.approx(q2.M_ii_min) and q2.M_ii_max > 3.0 * q2.M_ii_min
    # Rigid plus added mass: surge is 220 kg + 122.2 kg + the arm.
    assert 342.2 < report.dof("x").M_ii < 360.0


def test_damping_extraction_matches_parameters_and_force_derivative(setup):
    plant = setup.plant
    z0 = setup.reference.sample([0.0])[0, 0]
    d_lin, d_quad = dof_damping(plant, z0)
    p = plant.params
    np.testing.assert_allclose(d_lin[:4], p.vehicle.linear_damping, rtol=1e-9)
    np.testing.assert_allclose(d_lin[4:], p.arm.joint_damping, rtol=1e-7, atol=1e-9)
    # Vehicle quadratic drag plus strip drag on the links it carries.
    assert np.all(d_quad[:4] >= np.asarray(p.vehicle.quadratic_damping) - 1e-9)
    assert np.all(d_quad >= -1e-9)
    # d_lin + 2 d_q |v| is the derivative of the damping force at speed v.
    for i in (X, 3, Q2, 6):
        for v in (0.05, 0.3):
            h = 1e-5
            xi_p, xi_m = np.zeros(9), np.zeros(9)
            xi_p[i], xi_m[i] = v + h, v - h

            def odd(xi):
                return 0.5 * (plant.generalized_forces(z0, xi) - plant.generalized_forces(z0, -xi))

            deriv = -(odd(xi_p)[i] - odd(xi_m)[i]) / (2 * h)
            assert deriv == pytest.approx(d_lin[i] + 2 * d_quad[i] * v, rel=1e-6)


def test_bare_plant_has_no_damping():
    rep = _report(["plant.hydrodynamics=false"], samples=2, margins=False)
    assert all(d.d_linear == pytest.approx(0.0, abs=1e-9) for d in rep.dofs)
    # A PI loop on a pure inertia is never stable.
    assert all(d.laws["dtde"].rho > 1.0 for d in rep.dofs)


def test_speed_linearises_the_quadratic_damping(setup):
    lin = linearise_plant(setup.plant, setup.reference, duration=20.0, samples=2, speed=0.2)
    np.testing.assert_allclose(lin.d, lin.d_linear + 0.4 * lin.d_quadratic)
    peak = linearise_plant(setup.plant, setup.reference, duration=16.0, samples=17,
                              speed="peak")  # fmt: skip
    # Heave has no heading mixing: its peak reference speed is the quintic's 1.875·0.5 m / 12 s.
    assert peak.speed[2] == pytest.approx(1.875 * 0.5 / 12.0, rel=1e-3)
    # Along the reference, the damping is linearised at each instant's reference speed.
    assert np.all(peak.d_traj[:, 2] >= peak.d_linear[2] - 1e-9)
    mid = int(np.argmin(np.abs(peak.t - 8.0)))  # the heave move's midpoint: peak speed
    d_lin, d_quad = dof_damping(setup.plant, setup.reference.sample([8.0])[0, 0])
    assert peak.d_traj[mid, 2] == pytest.approx(d_lin[2] + 2 * d_quad[2] * peak.speed[2], rel=1e-6)
    with pytest.raises(ConfigError, match="speed"):
        linearise_plant(setup.plant, setup.reference, duration=20.0, speed="fast")


# ---------------------------------------------------------------- the paper's conditions


def test_eq22_flags_exactly_the_dofs_outside(report):
    assert all(d.eq22_ok and d.eq22_ok_trajectory for d in report.dofs)
    M = report.plant.M_ii
    Mp = [6, 6, 6, 6, 2, 2, 1, 0.8, 0.06]
    Mp[Q2] = 2.5 * M[Q2] / 1e-3  # M̄ = 2.5 M_ii
    Mp[3] = 0.0  # ψ: M̄ = 0, on the bound (a negative M̄ is now a schema error)
    Mp[X] = 1.999 * M[X] / 1e-3  # just inside at ζ_d(0); M_xx shrinks as the arm unfolds
    rep = _report([f"controller.Mbar_prime={[float(v) for v in Mp]}"], samples=9, margins=False)
    flags = {d.name: (d.eq22_ok, d.eq22_ok_trajectory) for d in rep.dofs}
    assert flags.pop("q2") == (False, False)
    assert flags.pop("psi") == (False, False)
    assert flags.pop("x") == (True, False)
    assert all(v == (True, True) for v in flags.values())


def test_eq14_roots_as_published(report):
    x = report.dof("x")
    np.testing.assert_allclose(x.eq14_roots, eq14_roots(0.4, 3.0, 1e-3), rtol=1e-14)
    assert not x.eq14_ok and abs(x.eq14_roots[0]) == pytest.approx(3.0, rel=1e-3)
    assert report.dof("q2").eq14_ok  # K_D = 0.05 < 1


# ---------------------------------------------------------------- the exact loop


def test_paper_gains_are_stable_but_slow(report):
    for d in report.dofs:
        for law in LAWS:
            assert d.laws[law].rho < 1.0, (d.name, law)
        assert d.laws["dtde"].d_needed == pytest.approx(d.pi.d_needed, rel=1e-6)
    x = report.dof("x").laws["dtde"]
    # Surge: 1 − ρ ≈ 2.9e-5 per sample, a 35 s time constant; K_P may grow 1.57×.
    assert 30.0 < -1.0 / x.rate < 40.0
    assert x.margins.K_P[1] == pytest.approx(4.0 * 55.0 / (report.dof("x").M_ii * 0.4), rel=1e-4)
    assert all(c < 1.0 for c in report.coupled_rho.values())


def test_tdc_is_dtde_plus_acceleration_feedback():
    sc = load_scenario("paper-sim")
    g = law_gains(sc.controller)
    T = 1e-3
    np.testing.assert_allclose(g["tdc"].K_P, np.asarray(sc.controller.K_P) / T)
    np.testing.assert_allclose(g["tdc"].K_D, (1.0 + np.asarray(sc.controller.K_D)) / T)
    np.testing.assert_allclose(g["tdc"].Mbar, g["dtde"].Mbar)
    # With the mapped gains the two laws' control rows differ only by the
    # acceleration feedback M̄(v(k) − v(k−1))/T.
    a = closed_loop_matrix(g["dtde"].loop(Q2, m=3.0, d=1.0))
    b = closed_loop_matrix(g["tdc"].loop(Q2, m=3.0, d=1.0))
    Mbar = g["dtde"].Mbar[Q2]
    np.testing.assert_allclose(b[2, :3], a[2, :] - [0, Mbar / T, 0], rtol=1e-12)
    assert b[2, 3] == pytest.approx(Mbar / T)
    # A tdc scenario maps back to the same dtde gains.
    data = sc.model_dump(mode="json")
    data["controller"] = {"kind": "tdc", "T": T, "Mbar": g["tdc"].Mbar.tolist(),
                          "K_P": g["tdc"].K_P.tolist(), "K_D": g["tdc"].K_D.tolist()}  # fmt: skip
    back = law_gains(validate(data).controller)
    np.testing.assert_allclose(back["dtde"].K_P, sc.controller.K_P, rtol=1e-12)
    np.testing.assert_allclose(back["dtde"].K_D, sc.controller.K_D, rtol=1e-12, atol=1e-12)


def test_published_law_is_a_pi_loop(report):
    x = report.dof("x").pi
    assert (x.Kp_eq, x.Ki_eq) == (pytest.approx(24000.0), pytest.approx(2400.0))
    assert x.pole_error < 1e-4
    wn, zeta = x.oscillatory
    assert 8.0 < wn < 8.6 and 0.0 < zeta < 0.01  # lightly damped surge oscillation
    # Eq. (13)'s intended error dynamics (poles −0.1 and −4000 1/s) are nothing like it.
    np.testing.assert_allclose(np.sort(x.poles_eq13.real), [-4000.0, -0.1], rtol=1e-3)


def test_coupled_loop_reduces_to_per_dof_when_decoupled():
    m, d = np.array([3.0, 0.5, 200.0]), np.array([1.0, 0.2, 40.0])
    Mb, KP, KD = np.array([0.01, 0.7, 100.0]), np.array([0.4, 30, 2.0]), np.array([3, 0.05, 1.0])
    for law, kw in [("dtde", {}), ("tdc", {}), ("tde", {"f_c": [30.0, 50.0, math.inf]})]:
        gains = LawGains(law, 1e-3, Mbar=Mb, K_P=KP, K_D=KD, **kw)
        ev = np.linalg.eigvals(coupled_closed_loop_matrix(gains, m, d))
        ref = []
        for i in range(3):
            k = {"f_c": kw["f_c"][i]} if kw else {}
            A = closed_loop_matrix(
                Loop(law, m[i], d[i], Mbar=Mb[i], K_P=KP[i], K_D=KD[i], T=1e-3, **k)
            )
            ref += list(np.linalg.eigvals(A))
        np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(np.array(ref)), atol=1e-12)


def test_coupled_flip_uses_the_effective_inertia(report):
    # With the other DOFs' M̄ ≪ M, DOF i flips at M̄(1 + K_D) ≈ 4 / (M⁻¹)_ii, not 4 M_ii.
    M, T = report.plant.M, 1e-3
    g = report.gains["dtde"]
    m_eff = 1.0 / np.linalg.inv(M)[Q2, Q2]
    assert m_eff < 0.7 * M[Q2, Q2]

    def rho(r):
        Mbar = np.array(g.Mbar)
        Mbar[Q2] = r * m_eff
        return coupled_spectral_radius(replace(g, Mbar=Mbar, T=T), M, report.plant.d_linear)

    lim = 4.0 / (1.0 + g.K_D[Q2])
    assert rho(0.97 * lim) < 1.0 < rho(1.03 * lim)


# ---------------------------------------------------------------- stability.json and the CLI


def test_cli_writes_stability_json(tmp_path, capsys):
    out = tmp_path / "st"
    assert main(["stability", "paper-sim", "--out", str(out), "--samples", "3", "--no-figures",
                 "--quiet"]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert "Eq22" in printed and "rho dtde" in printed and "d needed" in printed
    text = (out / "stability.json").read_text()

    def no_nan(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    data = json.loads(text, parse_constant=no_nan)
    assert [d["name"] for d in data["dofs"]] == ["x", "y", "z", "psi", "q1", "q2", "q3", "q4", "q5"]
    for d in data["dofs"]:
        for key in ("name", "M_ii", "Mbar_ii", "eq22_ok", "eq14_roots", "spectral_radius"):
            assert key in d, key
        assert set(d["spectral_radius"]) == {"dtde", "tdc", "tde"}
        assert isinstance(d["eq22_ok"], bool) and len(d["eq14_roots"]) == 2
        assert d["Mbar_ii"] == pytest.approx(d["Mbar_prime_ii"] * 1e-3)
    assert data["validation"]["points"] == 0 and data["validation"]["list"] == []


@pytest.mark.parametrize(("args", "needle"), [
    (["--dof", "q9"], "--dof 'q9'"),
    (["--speed", "fast"], "--speed"),
    (["--laws", "pid"], "--laws"),
    (["--duration", "-1"], "--duration"),
    (["--set", "controller.K_P=[1]"], "exactly 9 entries"),
])  # fmt: skip
def test_cli_bad_arguments_exit_2(args, needle, tmp_path, capsys):
    code = main(["stability", "paper-sim", "--out", str(tmp_path), "--samples", "2",
                 "--no-figures", "--quiet", *args])  # fmt: skip
    assert code == 2
    assert needle in capsys.readouterr().err


def test_maps_are_written(report, tmp_path):
    paths = plot_maps(report, "q2", tmp_path, laws=["dtde"], resolution=0.1, dpi=40)
    assert [p.name for p in paths] == [
        "stability-dtde-q2-mbar-T.png",
        "stability-dtde-q2-gains.png",
    ]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)


# ---------------------------------------------------------------- validation


class _Run:
    def __init__(self, xi, success=True, T=1e-3):
        self.xi, self.success, self.T = xi, success, T


def test_classify_criterion():
    t = np.arange(20000) * 1e-3
    col = np.zeros((t.size, 9))
    for sigma, expect in ((-0.05, "bounded"), (0.05, "divergent")):
        col[:, 0] = 1e-3 * np.exp(sigma * t) * np.cos(8.0 * t)
        outcome, growth, rate = sv.classify(_Run(col.copy()), 0, 1e-3)
        assert outcome == expect
        assert rate == pytest.approx(sigma, rel=0.1)
    # A run the simulator stopped is divergent whatever its envelope.
    assert sv.classify(_Run(col[:50] * 0.0, success=False), 0, 1e-3)[0] == "divergent"


def test_tiny_validation_agrees_with_prediction(report):
    pts = sv.validation_points(report, "x", laws=["dtde"], families=["damping", "mbar_T"],
                               T_factors=(1.0,))  # fmt: skip
    by_d = {round(p.d / report.dof("x").laws["dtde"].d_needed, 3): p for p in pts
            if p.family == "damping"}  # fmt: skip
    flip = [p for p in pts if p.family == "mbar_T" and 1.0 < p.ratio < 2.0]
    chosen = [by_d[0.5], by_d[2.0], flip[0]]  # both sides of d_needed; inside Eq. (22), unstable
    assert [p.predicted_stable for p in chosen] == [False, True, False]
    assert chosen[2].eq22_ok and chosen[2].eq14_ok is False
    val = sv.run_validation(report, chosen, duration=30.0, integrator="semi_implicit_euler")
    assert val.points == 3 and val.agree == 3, val.summary()
    assert [r.outcome for r in val.runs] == ["divergent", "bounded", "divergent"]
    # The measured growth rate matches ln(ρ)/T where the run completes.
    for r in val.runs[:2]:
        assert r.rate == pytest.approx(r.point.rate, rel=0.25)
    d = val.to_dict()
    assert (d["points"], d["agree"], len(d["list"])) == (3, 3, 3)
    assert d["list"][0]["simulated"] == "divergent" and d["list"][0]["predicted"] == "unstable"


def test_validation_points_straddle_every_boundary(report):
    pts = sv.validation_points(report, "x")
    dt = [p for p in pts if p.law == "dtde"]
    assert len(dt) >= 20 and len(pts) >= 30
    for family in ("mbar_T", "gains", "damping"):
        fam = [p.predicted_stable for p in pts if p.family == family and p.law == "dtde"]
        assert any(fam) and not all(fam), family
    # Eq. (22): both sides, and an exactly-unstable point inside it.
    assert {p.eq22_ok for p in dt} == {True, False}
    assert any(p.eq22_ok and not p.predicted_stable and p.family == "mbar_T" for p in dt)
    # Eq. (14): both sides, each with stable and unstable exact predictions.
    for ok in (True, False):
        side = {p.predicted_stable for p in dt if p.eq14_ok is ok}
        assert side == {True, False}, ok
    # Every point predicted near a boundary grows or decays fast enough to classify in 60 s.
    assert all(abs(p.rate) * 52.5 > 1.0 for p in pts)
