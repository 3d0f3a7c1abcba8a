"""uvms.studies.tuning: the cost, the pool search, the gain files, the held-out runs, the report."""

import json
import math

import numpy as np
import pytest

from uvms.analysis.effort import generalized_limits
from uvms.model.params import DOF_NAMES
from uvms.scenarios.loader import builtin_text, load_scenario, parse_toml, validate
from uvms.sim.result import SimResult
from uvms.studies.tuning import (
    ERROR_UNIT,
    TuneResult,
    coupling_groups,
    evaluate,
    held_out_setup,
    model_error_overrides,
    run_cost,
    search_spaces,
    slew_unit,
    tune,
    tuned_scenario_text,
)
from uvms.studies.tuning_report import write_report


def _result(error, tau, T=1e-3, success=True):
    N, n = error.shape
    z = np.zeros((N, n))
    ref = np.zeros((N, 3, n))
    ref[:, 0] = error  # e = ζ_d − ζ with ζ = 0
    return SimResult(
        t=np.arange(N) * T, zeta=z, xi=z, zeta_meas=z, xi_meas=z, ref=ref, tau_cmd=tau,
        tau_applied=tau, channels={}, dof_names=DOF_NAMES, dof_units=("m",) * 3 + ("rad",) * 6,
        T=T, success=success, message="completed" if success else "diverged", final_zeta=z[-1],
        final_xi=z[-1], wall_s=0.0,
    )  # fmt: skip


def test_slew_unit_is_the_actuator_range_in_a_tenth_of_a_second():
    lo, hi = generalized_limits()
    assert np.allclose(slew_unit(1e-3), 0.01 * (hi - lo))  # the limit-case sets' 1 % per sample
    assert np.allclose(slew_unit(1e-4), 0.001 * (hi - lo))


def test_run_cost_by_hand():
    N, T = 101, 1e-3
    err = np.zeros((N, 9))
    err[:, 2] = 0.02  # 2 cm on z: 2 sensor accuracies
    err[:, 5] = math.radians(0.06)  # 2 encoder steps on q2
    tau = np.zeros((N, 9))
    tau[::2, 3] = 1.0  # ψ command alternating 0, 1 N·m: |Δτ| = 1 every sample
    tau[:, 0] = np.arange(N)  # x ramps, but x is not controlled
    ctrl = [False, False] + [True] * 7
    J, parts = run_cost(_result(err, tau, T), 0.0, T, ctrl)
    unit = slew_unit(T)
    expect = np.zeros(9)
    expect[2] = 2.0
    expect[5] = 2.0
    expect[3] = 1.0 / unit[3]
    assert np.allclose(J, expect)
    assert parts["rms"][0] == 0.0 and parts["slew_rms"][0] == 0.0
    # the steady window drops the first samples
    err2 = err.copy()
    err2[:10, 2] = 1.0
    J2, _ = run_cost(_result(err2, tau, T), 10 * T, T, ctrl)
    assert J2[2] == pytest.approx(2.0)
    J3, p3 = run_cost(_result(err, tau, T, success=False), 0.0, T, ctrl)
    assert np.all(np.isinf(J3)) and p3 == {}


def test_coupling_groups_never_pair_coupled_dofs(plant):
    M = plant.mass_matrix(np.zeros(9))
    d = np.sqrt(np.diag(M))
    C = np.abs(M) / np.outer(d, d)
    groups = coupling_groups(M)
    assert sorted(i for g in groups for i in g) == list(range(9))
    for g in groups:
        for i in g:
            for j in g:
                assert i == j or C[i, j] <= 0.05


def test_pool_spaces_contain_the_pool_experiments_own_dtde_gains():
    """The pool experiment's published DTDE gains lie strictly inside the DTDE box."""
    sc = load_scenario("pool-experiment")
    from uvms.actuation.motors import paper_joint_drives
    from uvms.scenarios.loader import build

    setup = build(sc)
    m = setup.plant.diagonal_inertia(setup.reference.sample([0.0])[0, 0])
    m = m / np.concatenate([np.ones(4), paper_joint_drives().stall_torque_per_volt])
    c, sp = sc.controller, search_spaces(pool=True)["dtde"]
    for i in range(2, 9):
        th = (c.Mbar_prime[i] * c.T / m[i], c.K_P[i], c.K_D[i])
        assert all(lo < x < hi for x, lo, hi in zip(th, sp.lo, sp.hi, strict=True)), (i, th)
    assert set(search_spaces(pool=True)) == set(search_spaces())  # the same laws


@pytest.fixture(scope="module")
def short_tuning(tmp_path_factory):
    text = builtin_text("pool-tuning").replace("duration = 4.0", "duration = 0.4")
    text = text.replace('kind = "waypoints"', 'kind = "waypoints"\ntruncate = true', 1)
    assert "duration = 0.4" in text and "truncate = true" in text
    path = tmp_path_factory.mktemp("tune") / "short.toml"
    path.write_text(text)
    res = tune("tdc", scenario=str(path), budget=6, n_global=3, rounds=1, conditions=(None,),
               spaces=search_spaces(pool=True))  # fmt: skip
    return path, res


def test_tune_on_the_pool_scenario(short_tuning):
    path, res = short_tuning
    assert len(res.history) == 7  # the budget plus the final re-run
    assert res.table["controlled"] == [False, False] + [True] * 7
    assert np.all(np.isfinite(res.J_final[2:])) and np.all(res.J_final[:2] == 0)
    # force-like parameters are normalised per volt on the drives
    from uvms.actuation.motors import paper_joint_drives
    from uvms.scenarios.loader import build

    setup = build(load_scenario(str(path)))
    m = setup.plant.diagonal_inertia(setup.reference.sample([0.0])[0, 0])
    assert np.allclose(res.m[4:], m[4:] / paper_joint_drives().stall_torque_per_volt)
    assert np.allclose(res.m[:4], m[:4])
    s = res.summary()
    assert len(s["on_bound"]) == 9 and s["controller"]["kind"] == "tdc"


def test_tuned_file_round_trips_and_keeps_every_table(short_tuning):
    path, res = short_tuning
    base = path.read_text()
    text = tuned_scenario_text(res, base, "-pool", "test set")
    sc = validate(parse_toml(text), "tuned")
    assert sc.name == "tuned-tdc-pool"
    for key, value in res.table.items():
        assert getattr(sc.controller, key) == value, key
    orig = load_scenario(str(path))
    # the [controller] swap must not eat the commented tables after it
    assert sc.actuation == orig.actuation and sc.sensing == orig.sensing
    assert sc.trajectory == orig.trajectory and sc.simulation == orig.simulation


def test_on_bound_flags_controlled_dofs_only():
    U = np.full((9, 2), 0.5)
    U[0, 0] = 0.0  # x: not controlled
    U[2, 0] = 0.0  # z: at the lower bound
    U[4, 1] = 0.999  # q1: at the upper bound
    r = TuneResult(
        kind="tdc", space=search_spaces(pool=True)["tdc"], m=np.ones(9), T=1e-4, U_best=U,
        J_best=np.zeros(9),
        J_final=np.zeros(9), final_ok=True, table={}, controlled=np.array([0, 0] + [1] * 7, bool),
    )  # fmt: skip
    hits = r.on_bound()
    assert hits[0] == [] and hits[2] == ["Mbar/m lower"] and hits[4] == ["omega upper"]
    assert sum(map(len, hits)) == 2


def test_model_error_draws_are_seeded_and_within_range():
    a = model_error_overrides(np.random.default_rng(5))
    b = model_error_overrides(np.random.default_rng(5))
    assert a == b
    assert a != model_error_overrides(np.random.default_rng(6))
    nominal = load_scenario("pool-experiment")
    true = load_scenario("pool-experiment", a)
    f = true.plant.vehicle.mass / nominal.plant.vehicle.mass
    assert 0.75 <= f <= 1.25 and f != 1.0
    fa = np.divide(true.plant.arm.masses, nominal.plant.arm.masses)
    assert np.all((fa >= 0.75) & (fa <= 1.25)) and len(set(fa.round(9))) == 5


def test_held_out_model_error_changes_the_plant_not_the_controllers_model():
    table = {"kind": "ctc", "T": 1e-4, "K_P": [1.0] * 9, "K_D": [2.0] * 9,
             "controlled": [False, False] + [True] * 7}  # fmt: skip
    over = ["plant.vehicle.mass=300.0", "plant.arm.masses=[1, 1, 1, 1, 1]"]
    setup, cfg, nominal = held_out_setup(table, over)
    assert setup.plant.params.vehicle.mass == 300.0
    model = setup.controller.model  # the controller's model keeps the nominal plant
    assert model.spec.vehicle.mass == nominal.plant.vehicle.mass == 220.0
    nominal_plant = held_out_setup(table, [])[0].plant
    np.testing.assert_allclose(
        model.mass_matrix(np.zeros(9)), nominal_plant.mass_matrix(np.zeros(9))
    )


def test_evaluate_and_report(tmp_path):
    conds = {"seeds": (1, 0), "model": (1, 100), "eq25": (1, 200)}
    short = ["simulation.duration=1.5", "trajectory.truncate=true"]
    ev = evaluate({"dtde (paper gains)": None}, conditions=conds, base_overrides=short)
    row = ev["rows"]["dtde (paper gains)"]
    assert [len(row["runs"][c]) for c in conds] == [1, 1, 1]
    assert row["summary"]["all"]["runs"] == 3
    seeds = [r["seed"] for c in conds for r in row["runs"][c]]
    assert seeds == [0, 100, 200]
    a = row["summary"]["all"]["cost"]
    costs = [r["cost"] for c in conds for r in row["runs"][c]]
    assert a["worst"] == max(costs) and a["mean"] == pytest.approx(np.mean(costs))
    # the disturbance run differs from the nominal one only by Eq. (25) (from 4 s: not in 1.5 s)
    assert ev["conditions"]["eq25"][0]["overrides"][0] == "disturbance.kind=sine"
    (tmp_path / "tuning-heldout.json").write_text(json.dumps(ev))
    page = write_report(tmp_path / "tuning.md", fig_dir=tmp_path).read_text()
    assert "## Held-out evaluation" in page and "| dtde (paper gains) | none |" in page


def test_error_units_are_the_sensor_accuracies():
    assert ERROR_UNIT[2] == 0.01 and ERROR_UNIT[3] == pytest.approx(math.radians(0.5))
    assert ERROR_UNIT[4] == pytest.approx(math.radians(0.03))


def test_readme_headline_table_is_the_held_out_record():
    """The README's like-for-like table is generated from tuning-heldout.json, not typed."""
    from pathlib import Path

    from uvms.studies.tuning_report import _eval_table

    root = Path(__file__).resolve().parents[1]
    ev = json.loads((root / "docs/studies/figures/tuning-heldout.json").read_text())
    readme = (root / "README.md").read_text()
    for line in _eval_table(ev):
        assert line in readme, line
    assert set(ev["rows"]) == {"dtde (paper gains)", "dtde-tuned", "tdc", "tde", "pid", "ctc",
                               "smc"}  # fmt: skip
