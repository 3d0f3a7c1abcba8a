"""`uvms compare`: controller resolution, the metrics, the JSON, and the command end to end."""

import dataclasses
import json

import numpy as np
import pytest

from uvms.analysis.effort import controller_metrics, generalized_limits
from uvms.analysis.noise import ScaledPoolSensing
from uvms.cli import main
from uvms.errors import ConfigError
from uvms.scenarios.loader import load_scenario
from uvms.sim.result import SimResult
from uvms.studies.compare import run_comparison
from uvms.studies.controllers import resolve_controllers

SHORT = [
    "simulation.duration=5.0",
    "trajectory.truncate=true",
]  # paper-sim's steady window starts at 4 s


def test_resolve_paper_tuned_and_model_error_rows():
    sc = load_scenario("paper-sim", ["controller.T=0.002"])
    toks = ["dtde", "dtde-tuned", "tdc", "tdc-robust", "ctc+30", "ctc-15"]
    rows = resolve_controllers(toks, sc)
    assert [r.config.kind for r in rows] == ["dtde", "dtde", "tdc", "tdc", "ctc", "ctc"]
    assert all(r.config.T == 0.002 for r in rows)  # the scenario's sample time
    assert list(rows[0].config.Mbar_prime) == [6, 6, 6, 6, 2, 2, 1, 0.8, 0.06]
    assert rows[1].config.Mbar_prime != rows[0].config.Mbar_prime
    # perfect sensing: the clean gain set; noise (or -robust): the robust one
    assert rows[2].source.startswith("tuned-tdc-clean") and rows[3].source.startswith("tuned-tdc ")
    assert rows[2].config.Mbar != rows[3].config.Mbar
    noisy = resolve_controllers(["tdc"], sc, noisy=True)[0]
    assert noisy.config == rows[3].config
    assert rows[4].config.model_error.added_mass == pytest.approx(1.3)
    assert rows[5].config.model_error.link_mass == pytest.approx(0.85)
    with pytest.raises(ConfigError, match="unknown controller 'lqr'"):
        resolve_controllers(["dtde", "lqr"], sc)
    with pytest.raises(ConfigError, match="twice"):
        resolve_controllers(["tdc", "tdc"], sc)


def _fake_result(tau_cmd, tau_app, n=9):
    N = len(tau_cmd)
    t = np.arange(N) * 0.1
    z = np.zeros((N, n))
    ref = np.zeros((N, 3, n))
    ref[:, 0, 2] = 0.01 * np.arange(N)  # z error ramps
    return SimResult(
        t=t, zeta=z, xi=z, zeta_meas=z, xi_meas=z, ref=ref, tau_cmd=np.asarray(tau_cmd, float),
        tau_applied=np.asarray(tau_app, float), channels={}, dof_names=tuple("abcdefghi"),
        dof_units=("m",) * 3 + ("rad",) * 6, T=0.1, success=True, message="completed",
        final_zeta=z[-1], final_xi=z[-1], wall_s=0.0,
    )  # fmt: skip


def test_metrics_by_hand(plant):
    cmd = np.zeros((5, 9))
    cmd[:, 0] = [0.0, 1.0, -1.0, 70.0, 0.0]  # X above the pool's 60 N once
    app = cmd.copy()
    app[3, 0] = 60.0  # an actuator clipped it
    m = controller_metrics(plant, _fake_result(cmd, app), steady_from=0.0)
    assert m["effort_tv_dof"][0] == pytest.approx(1 + 2 + 61 + 60)
    assert m["effort_tv"] == pytest.approx(124.0)
    assert m["effort_rms_dof"][0] == pytest.approx(np.sqrt((1 + 1 + 3600) / 5))
    assert m["saturated_frac"] == pytest.approx(0.2) and m["saturated_frac_dof"][0] == 0.2
    assert m["over_limit_frac"] == pytest.approx(0.2)
    assert m["rms"][2] == pytest.approx(np.sqrt(np.mean((0.01 * np.arange(5)) ** 2)))
    assert m["max"][2] == pytest.approx(0.04)
    # the window: only t >= 0.25 s counts
    m = controller_metrics(plant, _fake_result(cmd, app), steady_from=0.25)
    assert m["effort_tv_dof"][0] == pytest.approx(60.0)
    # with the pool chain, saturation is read from its channels
    res = _fake_result(cmd, cmd)
    deficit = np.zeros((5, 4))
    deficit[1, 3] = 2.0  # yaw moment not produced
    volts = np.zeros((5, 5))
    volts[2:, 1] = 5.0  # q2's drive clamped
    res = dataclasses.replace(res, channels={"wrench_deficit": deficit, "volts": volts})
    m = controller_metrics(plant, res, steady_from=0.0, volt_limit=5.0)
    assert m["saturated_frac_dof"][3] == pytest.approx(0.2)
    assert m["saturated_frac_dof"][5] == pytest.approx(0.6)
    assert m["saturated_frac"] == pytest.approx(0.8)
    lo, hi = generalized_limits()
    np.testing.assert_allclose(hi[:4], [60, 20, 60, 44.4], rtol=1e-3)
    np.testing.assert_allclose(lo[:4], [-20, -20, -20, -14.8], rtol=1e-3)


def test_noise_stage_is_seeded_and_scaled():
    s = ScaledPoolSensing(1e-3, 2.0)
    zeta = np.linspace(0.1, 0.9, 9)
    xi = np.ones(9)

    def readings(seed):
        st = s.reset(np.random.default_rng(seed), 3000)
        return np.array([s.measure(st, k, zeta, xi)[0] for k in range(3000)])

    a, b, c = readings(0), readings(0), readings(1)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    err = (a - zeta).std(axis=0)
    assert err[2] == pytest.approx(2 * 0.005, rel=0.1)  # depth: 2 x (1 cm / 2)
    assert err[0] == pytest.approx(2 * 0.005, rel=0.1)  # x: the depth sensor's model
    assert err[3] == pytest.approx(2 * np.radians(0.25), rel=0.1)
    # the velocity is estimated from positions, never the true ξ (here 1 while ζ is fixed)
    st = ScaledPoolSensing(1e-3, 0.0).reset(np.random.default_rng(0), 10)
    zm, xm = ScaledPoolSensing(1e-3, 0.0).measure(st, 0, zeta, xi)
    np.testing.assert_array_equal(zm, zeta)
    assert np.all(xm == 0.0)


def test_seeds_give_spread_only_with_noise():
    quiet = run_comparison("paper-sim", ["pid"], seeds=2, overrides=SHORT)
    row = quiet.rows[0]
    assert row["seeds"] == [0, 1] and row["ee_rms_m_std"] == 0.0
    noisy = run_comparison("paper-sim", ["pid"], seeds=2, noise=1.0, overrides=SHORT)
    assert noisy.rows[0]["ee_rms_m_std"] > 0
    assert noisy.rows[0]["ee_rms_m"] > row["ee_rms_m"]


def test_uvms_compare_writes_comparison_json(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main([
        "compare", "paper-sim", "--controllers", "dtde,tdc,pid,ctc", "--out", str(out),
        "--quiet", "--set", SHORT[0], "--set", SHORT[1],
    ])  # fmt: skip
    text = capsys.readouterr().out
    assert rc == 0, text
    data = json.loads((out / "comparison.json").read_text())
    rows = data["results"]
    assert [r["controller"] for r in rows] == ["dtde", "tdc", "pid", "ctc"]
    for r in rows:
        for key in ("ee_rms_m", "ee_max_m", "effort_rms", "effort_tv"):
            assert np.isfinite(r[key]) and r[key] > 0, (r["controller"], key)
        for key in ("rms", "max", "effort_rms_dof", "effort_tv_dof"):
            assert len(r[key]) == 9 and np.all(np.isfinite(r[key]))
    for name in ("errors_overlay.png", "effort_overlay.png", "ee_error_overlay.png"):
        assert (out / name).stat().st_size > 10_000
    assert "tdc" in text and "e_p RMS" in text


def test_uvms_compare_bad_controller_is_exit_2(capsys):
    assert main(["compare", "paper-sim", "--controllers", "dtde,nope", "--quiet"]) == 2
    assert "unknown controller 'nope'" in capsys.readouterr().err
