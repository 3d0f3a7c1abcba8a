"""The built-in ``bluerov2-alpha5`` scenario: ``[sensing] kind = "rov"`` wiring and short runs.

The limits come from the model (``bluerov2-heavy-alpha5``: T200 thrust limits at 16 V,
the Alpha 5's 9 N·m joint efforts), not from this file.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from uvms.errors import ConfigError
from uvms.scenarios.loader import build, load_scenario, run_setup
from uvms.sensing.rov import RovSensing

SHORT = ["simulation.duration=6.0", "analysis.steady_from=1.0", "trajectory.truncate=true"]


#: bluerov2-alpha5 flies von Benzon's vehicle as published (no trim foam, no added damping)
VB_ONLY = {"trim_foam": {"volume": 0.0}, "linear_damping_fill": [0.0] * 6}


def _setup(overrides=()):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # K_P = 0 on y, φ, ψ is the documented choice
        return build(load_scenario("bluerov2-alpha5", list(overrides)))


@pytest.fixture(scope="module")
def short_run():
    setup = _setup(SHORT)
    return setup, run_setup(setup)


def test_scenario_uses_the_model_its_thrusters_and_rov_sensing():
    setup = _setup(SHORT)
    assert setup.plant.vehicle_dofs == "6dof" and setup.plant.dof == 10
    assert isinstance(setup.sensing, RovSensing)
    assert setup.sensing.n == 10 and setup.sensing.nv == 6
    assert setup.actuation.allocator.n_thrusters == 8


def test_short_run_is_bounded_and_within_the_t200_and_joint_limits(short_run):
    setup, res = short_run
    assert res.success, res.message
    f_min, f_max = setup.plant.thrust_limits()
    # the model's own numbers: T200 at 16 V, 5.25 kgf forward, 4.07 kgf reverse
    np.testing.assert_allclose(f_max, 5.25 * 9.80665, rtol=1e-3)
    np.testing.assert_allclose(f_min, -4.07 * 9.80665, rtol=1e-3)
    thrust = res.channels["thrust"]
    assert thrust.shape == (res.steps + 1, 8) or thrust.shape[1] == 8
    assert np.all(thrust >= f_min - 1e-9) and np.all(thrust <= f_max + 1e-9)
    # the allocation realised the commanded wrench (no thruster at a limit)
    assert np.max(np.abs(res.channels["wrench_deficit"])) < 1e-6
    nv = 6
    lim = setup.plant.torque_limits()
    assert np.all(np.abs(res.tau_applied[:, nv:]) <= lim + 1e-12)
    # bounded: the start-up in the current and under the arm's wet weight stays small
    err = res.zeta_d - res.zeta
    assert np.max(np.abs(err[:, :3])) < 0.15  # m
    assert np.max(np.abs(err[:, 3:6])) < np.radians(10.0)
    assert np.max(np.abs(err[:, nv:])) < np.radians(3.0)
    assert np.max(np.abs(res.xi[:, :3])) < 0.2  # m/s
    assert np.all(np.isfinite(res.zeta)) and np.all(np.isfinite(res.xi))


def test_the_controller_sees_the_sensors_not_the_truth(short_run):
    setup, res = short_run
    # x, y are dead-reckoned, joints quantised to 0.1°: measured differs from the true state
    d = np.abs(res.zeta_meas - res.zeta)
    assert np.max(d[:, 0]) > 0 and np.max(d[:, 6:]) > 0
    step = setup.scenario.sensing.encoders.resolution
    assert step == pytest.approx(np.radians(0.1), rel=1e-4)
    q = res.zeta_meas[:, 6:] / step
    np.testing.assert_allclose(q, np.round(q), atol=1e-6)


def test_uvms_run_writes_metrics_figures_and_parquet(tmp_path):
    pytest.importorskip("pyarrow")
    from uvms.runs.run import run_scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_scenario(
            "bluerov2-alpha5", tmp_path / "r",
            ["simulation.duration=1.0", "analysis.steady_from=0.5", "trajectory.truncate=true"],
        )  # fmt: skip
    out = tmp_path / "r"
    for f in ("metrics.json", "trajectory.parquet", "trajectory.npz", "tracking.png",
              "errors.png", "effort.png", "ee_error.png", "manifest.json"):  # fmt: skip
        assert (out / f).is_file(), f
    m = json.loads((out / "metrics.json").read_text())
    assert m["dof_names"][:6] == ["x", "y", "z", "phi", "theta", "psi"]
    assert len(m["rms"]) == 10 and m["success"]
    import pyarrow.parquet as pq

    cols = pq.read_schema(out / "trajectory.parquet").names
    assert {"axis_b_rad", "theta_rad", "q_rad_per_s", "daxis_b_rad_per_s", "thrust_T8_N",
            "wrench_deficit_M_N_m", "tau_cmd_axis_b_N_m"} <= set(cols)  # fmt: skip


def test_rov_sensing_table_is_validated_with_a_hint():
    with pytest.raises(ConfigError, match=r"sensing\.dvl_gian.*dvl_gain"):
        load_scenario("bluerov2-alpha5", ["sensing.dvl_gian=0.5"])
    with pytest.raises(ConfigError, match=r"sensing\.dvl_gain"):
        load_scenario("bluerov2-alpha5", ["sensing.dvl_gain=1.5"])
    with pytest.raises(ConfigError, match=r"sensing\.noise_scale"):
        load_scenario("bluerov2-alpha5", ["sensing.noise_scale=true"])


def test_a_wrong_sigma_length_is_a_config_error_naming_the_sensor():
    sc = load_scenario("bluerov2-alpha5", ["sensing.attitude.sigma=[0.01, 0.01]"])
    with pytest.raises(ConfigError, match=r"sensing: attitude\.sigma"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            build(sc)


def test_rov_sensing_on_the_paper_plant_is_four_dof():
    over = ["sensing.kind='rov'", "simulation.duration=0.05", "analysis.steady_from=0",
            "trajectory.truncate=true", "disturbance.kind='none'"]  # fmt: skip
    setup = build(load_scenario("paper-sim", over))
    assert isinstance(setup.sensing, RovSensing)
    assert (setup.sensing.n, setup.sensing.vehicle_dofs) == (9, "4dof")
    res = run_setup(setup)
    assert res.success


# --- the tdc and pid gain sets (uvms/scenarios/gains/bluerov2-alpha5-{tdc,pid}.toml) -------

READY = np.radians([180.0, 45.84, 0.0, 180.0])
REACH = np.radians([180.0, 139.57, 113.63, 180.0])
#: d per DOF as in the dtde design: D_l + 2 d_q |v_r| (surge in the 0.2 m/s current)
D_DESIGN = np.array([13.7 + 2 * 141 * 0.2, 0, 33.0, 0, 0.8, 0, 0.1, 0.1, 0.1, 0.1])
T = 0.01


def _gains(kind):
    from uvms.studies.controllers import _own_gain_file

    path = _own_gain_file(f"bluerov2-alpha5-{kind}")
    assert path is not None, "gain file not shipped"
    sc = load_scenario(path)
    assert sc.controller.kind == kind and sc.controller.T == T
    return sc.controller


@pytest.fixture(scope="module")
def mass_matrices():
    from uvms.model import load

    plant = load("bluerov2-heavy-alpha5", current=(-0.2, 0.0, 0.0), vehicle=VB_ONLY)
    return [plant.mass_matrix(np.r_[0, 0, 2.0, 0, 0, 0, q]) for q in (READY, REACH)]


def _bandwidths(joints):
    return np.array([2, 2, 2, 3, 6, 3] + [joints] * 4, dtype=float)


def _pid_rho(M, K_p, K_i, K_d):
    """Spectral radius of the coupled sampled loop: exact ZOH plant, the PID of uvms.control.pid
    (I(k) = I(k-1) + T K_i e(k), τ = K_p e + I(k) + K_d ė, true state), state [x, v, I(k-1)]."""
    from uvms.stability.plant import coupled_zoh_plant

    n = len(K_p)
    Phi, Gam = coupled_zoh_plant(M, D_DESIGN, T)
    K = np.hstack([-np.diag(K_p + T * K_i), -np.diag(K_d), np.eye(n)])
    A = np.zeros((3 * n, 3 * n))
    A[: 2 * n, : 2 * n] = Phi
    A[: 2 * n] += Gam @ K
    A[2 * n :, :n] = -T * np.diag(K_i)
    A[2 * n :, 2 * n :] = np.eye(n)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def test_tdc_gains_follow_the_documented_rule_and_are_stable(mass_matrices):
    from uvms.stability.coupled import coupled_spectral_radius
    from uvms.stability.gains import LawGains

    c = _gains("tdc")
    m = np.minimum(*(np.diag(M) for M in mass_matrices))
    # c = 1/4: half the coupled estimator bound ρ(I − M⁻¹M̄) < 1, i.e. c < 2/λ_max(M⁻¹ diag m)
    lam = max(np.max(np.linalg.eigvals(np.linalg.solve(M, np.diag(m))).real)
              for M in mass_matrices)  # fmt: skip
    assert 0.25 < 0.5 * (2 / lam) < 0.3
    np.testing.assert_allclose(c.Mbar, 0.25 * m, rtol=1e-3)
    w = _bandwidths(20.0)
    np.testing.assert_allclose(c.K_P, w**2, rtol=1e-3)
    np.testing.assert_allclose(c.K_D, 2 * w, rtol=1e-3)
    Mbar, K_P, K_D = (np.array(v) for v in (c.Mbar, c.K_P, c.K_D))
    for M in mass_matrices:
        tde_error = np.eye(10) - np.linalg.solve(M, np.diag(Mbar))
        assert np.max(np.abs(np.linalg.eigvals(tde_error))) < 1
        for s in (1.0, 1.5, 2.0):
            rho = coupled_spectral_radius(LawGains("tdc", T, Mbar, K_P, K_D), s * M, D_DESIGN)
            assert rho < 1.0, (s, rho)
    # and the next bandwidth up (30 rad/s on the joints) is not, over 1-2x M: why 20 was chosen
    w30 = _bandwidths(30.0)
    g30 = LawGains("tdc", T, Mbar, K_P=w30**2, K_D=2 * w30)
    rho30 = [coupled_spectral_radius(g30, s * M, D_DESIGN)
             for M in mass_matrices for s in (1.0, 1.5, 2.0)]  # fmt: skip
    assert max(rho30) > 1.0


def test_pid_gains_follow_the_documented_rule_and_are_stable(mass_matrices):
    c = _gains("pid")
    m = np.minimum(*(np.diag(M) for M in mass_matrices))
    w = _bandwidths(15.0)
    np.testing.assert_allclose(c.K_p, 3 * m * w**2, rtol=1e-3)
    np.testing.assert_allclose(c.K_i, m * w**3, rtol=1e-3)
    np.testing.assert_allclose(c.K_d, 3 * m * w, rtol=1e-3)
    K = [np.array(v) for v in (c.K_p, c.K_i, c.K_d)]
    for M in mass_matrices:
        for s in (1.0, 1.5, 2.0):
            assert _pid_rho(s * M, *K) < 1.0, s
    w = _bandwidths(20.0)  # the next bandwidth up is unstable at the reach pose
    assert _pid_rho(mass_matrices[1], 3 * m * w**2, m * w**3, 3 * m * w) > 1.0


def test_compare_resolves_this_robots_gain_sets():
    from uvms.studies.controllers import resolve_controllers

    sc = load_scenario("bluerov2-alpha5")
    rows = resolve_controllers(["dtde", "tdc", "pid", "bluerov2-alpha5-tdc"], sc)
    assert [r.config.kind for r in rows] == ["dtde", "tdc", "pid", "tdc"]
    assert "bluerov2-alpha5-tdc" in rows[1].source and "bluerov2-alpha5-pid" in rows[2].source
    assert rows[1].config == rows[3].config
    assert rows[0].config == sc.controller
    with pytest.raises(ConfigError, match="one gain per DOF.*ships gains for: dtde, tdc, pid"):
        resolve_controllers(["ctc"], sc)


def test_compare_runs_on_the_10_dof_plant(tmp_path):
    from uvms.studies.compare import format_table, run_comparison, write_comparison

    comp = run_comparison("bluerov2-alpha5", ["dtde", "tdc", "pid"], workers=1,
                          overrides=["simulation.duration=2.0", "analysis.steady_from=1.0",
                                     "trajectory.truncate=true"])  # fmt: skip
    assert [r["controller"] for r in comp.rows] == ["dtde", "tdc", "pid"]
    for r in comp.rows:
        assert r["success"], r["message"]
        assert len(r["rms"]) == len(r["saturated_frac_dof"]) == 10
        assert np.all(np.isfinite(r["rms"])) and r["saturated_frac"] == 0.0
    table = format_table(comp)
    assert "axis_b" in table and "theta" in table
    paths = write_comparison(comp, tmp_path)
    names = {p.name for p in paths}
    assert names >= {"comparison.json", "errors_overlay.png", "effort_overlay.png"}
