"""Controllers, scenarios and J(ζ) for any UVMS: [plant] model, n DOFs, 6-DOF vehicles."""

from __future__ import annotations

import numpy as np
import pytest

from uvms.control import kinematics as kin
from uvms.errors import ConfigError
from uvms.framework import catalog
from uvms.scenarios.loader import apply_overrides, build, builtin_text, parse_toml, run_setup
from uvms.scenarios.loader import validate as validate_scenario

ARM = """<robot name="two"><link name="base"/>
<link name="l1"><inertial><origin xyz="0 0 0.1"/><mass value="0.6"/>
<inertia ixx="0.003" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.0005"/></inertial>
<collision><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.02" length="0.2"/></geometry>
</collision></link>
<link name="l2"><inertial><origin xyz="0.1 0 0"/><mass value="0.4"/>
<inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial></link>
<link name="tip"/>
<joint name="yaw" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
<limit effort="8" lower="-3" upper="3" velocity="1"/></joint>
<joint name="pitch" type="revolute"><parent link="l1"/><child link="l2"/>
<origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit effort="5" lower="-3" upper="3" velocity="1"/>
</joint>
<joint name="tipj" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.2 0 0"/>
</joint></robot>"""

ROV = """name = "test-rov"
description = "a 6-DOF test ROV with a 2-joint arm (made-up numbers for tests)"
[vehicle]
dofs = "6dof"
mass = 12.0
inertia = [[0.3, 0, 0], [0, 0.3, 0], [0, 0, 0.4]]
r_g = [0.0, 0.0, 0.02]
r_b = [0.0, 0.0, -0.01]
buoyancy = 127.5
added_mass = [[6, 0, 0, 0, 0, 0], [0, 7, 0, 0, 0, 0], [0, 0, 18, 0, 0, 0],
              [0, 0, 0, 0.2, 0, 0], [0, 0, 0, 0, 0.15, 0], [0, 0, 0, 0, 0, 0.25]]
linear_damping = [[4, 0, 0, 0, 0, 0], [0, 6, 0, 0, 0, 0], [0, 0, 5, 0, 0, 0],
                  [0, 0, 0, 0.1, 0, 0], [0, 0, 0, 0, 0.1, 0], [0, 0, 0, 0, 0, 0.2]]
quadratic_damping = [100, 150, 130, 1, 1, 1.5]
[arm]
urdf = "two.urdf"
mount_xyz = [0.2, 0.0, 0.1]
end_effector = "tip"
joint_damping = { default = 0.2 }
"""


@pytest.fixture
def rov_file(tmp_path):
    (tmp_path / "two.urdf").write_text(ARM)
    p = tmp_path / "rov.toml"
    p.write_text(ROV)
    return str(p)


def _scenario(rov_file, controller: dict, duration=3.0):
    return {
        "name": "rov-hold",
        "plant": {"model": rov_file, "current": [0.1, 0.0, 0.0]},
        "controller": controller,
        "trajectory": {
            "angle_unit": "deg",
            "initial": [0, 0, 1.0, 0, 0, 0, 0, 20.0],
            "segments": [
                {
                    "dofs": ["x", "psi", "yaw", "pitch"],
                    "start": 0.5,
                    "end": 2.5,
                    "to": [0.3, 20.0, 30.0, 40.0],
                }  # fmt: skip
            ],
            "truncate": duration < 2.5,
        },
        "simulation": {"duration": duration},
    }


def test_jacobian_helpers_are_consistent_6dof():
    rng = np.random.default_rng(0)
    for _ in range(20):
        zeta = rng.uniform(-1.2, 1.2, 8)
        xi = rng.normal(size=8)
        w = rng.normal(size=8)
        J = np.empty((8, 8))
        for k in range(8):
            e = np.zeros(8)
            e[k] = 1.0
            kin.zeta_dot_v(6, zeta, e, J[:, k])
        out = np.empty(8)
        kin.jinv_apply(6, zeta, w, out)
        np.testing.assert_allclose(J @ out, w, atol=1e-10)
        kin.jT_apply(6, zeta, w, out)
        np.testing.assert_allclose(out, J.T @ w, atol=1e-10)
        kin.jinvT_apply(6, zeta, w, out)
        np.testing.assert_allclose(J.T @ out, w, atol=1e-10)
        # J̇ξ by central differences along ζ̇ = Jξ
        zd = J @ xi
        h = 1e-6
        Jp, Jm = np.empty((8, 8)), np.empty((8, 8))
        for k in range(8):
            e = np.zeros(8)
            e[k] = 1.0
            kin.zeta_dot_v(6, zeta + h * zd, e, Jp[:, k])
            kin.zeta_dot_v(6, zeta - h * zd, e, Jm[:, k])
        kin.jdot_xi(6, zeta, xi, out)
        np.testing.assert_allclose(out, (Jp - Jm) / (2 * h) @ xi, atol=1e-6)
        kin.jdot_xi(4, zeta, xi, out)
        zd4 = np.empty(8)
        kin.zeta_dot_v(4, zeta, xi, zd4)
        np.testing.assert_allclose(out[:2], [-xi[3] * zd4[1], xi[3] * zd4[0]], atol=1e-12)


def test_plant_model_key_reproduces_the_legacy_paper_plant():
    legacy = parse_toml(builtin_text("paper-sim"))
    data = apply_overrides(
        legacy, ["simulation.duration=0.5", "trajectory.truncate=true", "analysis.steady_from=0.0"]
    )
    viamodel = dict(data)
    viamodel["plant"] = {"model": "paper-uvms"}
    a = run_setup(build(validate_scenario(data)))
    b = run_setup(build(validate_scenario(viamodel)))
    np.testing.assert_allclose(b.zeta, a.zeta, rtol=0, atol=1e-12)
    # overrides go to the model file's own keys
    heavy = dict(viamodel)
    heavy["plant"] = {"model": "paper-uvms", "vehicle": {"mass": 240.0}}
    plant = build(validate_scenario(heavy)).plant
    assert plant.spec.vehicle.mass == 240.0
    bad = dict(viamodel)
    bad["plant"] = {"model": "paper-uvms", "vehicle": {"mas": 240.0}}
    with pytest.raises(ConfigError, match="vehicle.mas"):
        validate_scenario(bad)


_N8 = 8
#: gains for the 8-DOF ROV of this file, per catalogued controller kind
ROV_GAINS_8 = {
    "dtde": {"Mbar_prime": [5.0] * 6 + [0.5, 0.5], "K_P": [0.4] * _N8, "K_D": [2.0] * _N8},
    "tdc": {"Mbar": [10, 10, 20, 0.3, 0.3, 0.4, 0.005, 0.005], "K_P": [4.0] * _N8,
            "K_D": [4.0] * _N8},
    "tde": {"Mbar": [10, 10, 20, 0.3, 0.3, 0.4, 0.005, 0.005], "K_P": [4.0] * _N8,
            "K_D": [4.0] * _N8, "accel_cutoff_hz": [50.0] * _N8},
    "pid": {"K_p": [200, 200, 200, 10, 10, 10, 5, 5], "K_i": [50, 50, 50, 5, 5, 5, 5, 5],
            "K_d": [60, 60, 60, 2, 2, 2, 0.2, 0.2]},
    "ctc": {"K_P": [4.0] * _N8, "K_D": [4.0] * _N8},
    "smc": {"Lambda": [2.0] * _N8, "K": [20, 20, 40, 1, 1, 1, 0.02, 0.02],
            "rho": [1.0] * _N8, "c": [10.0] * _N8},
}  # fmt: skip


@pytest.mark.parametrize("kind", catalog.kinds("controller"))
def test_every_controller_runs_a_6dof_rov_with_an_arm(rov_file, kind):
    n = _N8
    T = 0.002
    assert kind in ROV_GAINS_8, f"give ROV_GAINS_8 gains for the catalogued kind {kind!r}"
    gains = ROV_GAINS_8[kind]
    sc = validate_scenario(_scenario(rov_file, {"kind": kind, "T": T, **gains}))
    setup = build(sc)
    assert setup.plant.dof == n and setup.plant.vehicle_dofs == "6dof"
    r = run_setup(setup)
    assert r.success, r.message
    err = r.ref[:, 0] - r.zeta
    # bounded, and the final pose is near the goal
    assert np.abs(err).max() < 0.5
    assert np.abs(err[-1]).max() < 0.1, (kind, err[-1])


def test_dofs_are_the_models_in_scenarios(rov_file):
    data = _scenario(rov_file, {"kind": "dtde", "T": 0.002, "Mbar_prime": [1.0] * 9,
                                "K_P": [0.4] * 8, "K_D": [2.0] * 8})  # fmt: skip
    with pytest.raises(ConfigError, match="exactly 8 entries"):
        validate_scenario(data)
    data["controller"]["Mbar_prime"] = [1.0] * 8
    data["trajectory"]["segments"][0]["dofs"][0] = "q1"
    with pytest.raises(ConfigError, match=r"unknown DOF name\(s\) \['q1'\]"):
        validate_scenario(data)


def _scenario_file(rov_file, tmp_path):
    f = tmp_path / "scen.toml"
    f.write_text(
        f'name = "rov"\n[plant]\nmodel = "{rov_file}"\n'
        '[controller]\nkind = "dtde"\nT = 0.002\nMbar_prime = [5, 5, 5, 5, 5, 5, 0.5, 0.5]\n'
        "K_P = [0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4]\nK_D = [2, 2, 2, 2, 2, 2, 2, 2]\n"
        "[trajectory]\ninitial = [0, 0, 1, 0, 0, 0, 0, 20]\n"
        '[[trajectory.segments]]\ndofs = ["yaw"]\nstart = 0.1\nend = 0.9\nto = [10.0]\n'
        "[simulation]\nduration = 1.0\n[analysis]\nsteady_from = 0.5\n"
    )
    return f


def test_compare_runs_on_a_model_plant_and_names_gain_mismatches(rov_file, tmp_path):
    from uvms.studies.compare import run_comparison

    f = _scenario_file(rov_file, tmp_path)
    comp = run_comparison(str(f), ["dtde"])
    assert comp.rows[0]["success"]
    with pytest.raises(ConfigError, match="'tdc'.*exactly 8 entries"):
        run_comparison(str(f), ["dtde", "tdc"])


THRUSTERS = "".join(
    f'[[thrusters]]\nname = "T{k}"\nposition = {list(map(float, p))}\n'
    f"direction = {list(map(float, d))}\nf_min = -20.0\nf_max = 25.0\ntime_constant = 0.05\n"
    for k, (p, d) in enumerate(
        [((0.2, 0.1, 0), (1, 1, 0)), ((0.2, -0.1, 0), (1, -1, 0)), ((-0.2, 0.1, 0), (-1, 1, 0)),
         ((-0.2, -0.1, 0), (-1, -1, 0)), ((0.1, 0.15, 0.05), (0, 0, 1)),
         ((0.1, -0.15, 0.05), (0, 0, 1)), ((-0.1, 0.15, 0.05), (0, 0, 1)),
         ((-0.1, -0.15, 0.05), (0, 0, 1))]
    )
) + '[[drives]]\njoint = "pitch"\ntorque_limit = 1.5\n'  # fmt: skip


def test_thruster_actuation_from_the_model_keeps_every_thrust_in_its_limits(tmp_path):
    (tmp_path / "two.urdf").write_text(ARM)
    f = tmp_path / "rov.toml"
    f.write_text(ROV + THRUSTERS)
    data = _scenario(str(f), {"kind": "dtde", "T": 0.002, "Mbar_prime": [5.0] * 6 + [0.5, 0.5],
                              "K_P": [0.4] * 8, "K_D": [2.0] * 8})  # fmt: skip
    data["plant"]["current"] = [0.3, 0.0, 0.0]
    data["actuation"] = {"kind": "thrusters", "allocator": "bounded_lsq"}
    setup = build(validate_scenario(data))
    r = run_setup(setup)
    assert r.success, r.message
    thrust = r.channels["thrust"]
    assert thrust.shape == (r.steps, 8)
    assert thrust.min() >= -20.0 - 1e-9 and thrust.max() <= 25.0 + 1e-9
    assert np.abs(r.tau_applied[:, 7]).max() <= 1.5 + 1e-12  # pitch drive limit
    B = setup.plant.thruster_matrix()
    np.testing.assert_allclose(r.tau_applied[:, :6], thrust @ B.T, atol=1e-9)
    err = r.ref[:, 0] - r.zeta
    assert np.abs(err[-1]).max() < 0.1


def test_stability_analysis_runs_on_a_model_plant(rov_file, tmp_path):
    import json

    from uvms.cli import main

    f = _scenario_file(rov_file, tmp_path)
    out = tmp_path / "st"
    args = ["stability", str(f), "--dof", "yaw", "--out", str(out), "--no-figures", "--quiet"]
    assert main(args) == 0
    rep = json.loads((out / "stability.json").read_text())
    text = json.dumps(rep)
    assert all(name in text for name in ("theta", "yaw", "pitch"))
    assert main(["stability", str(f), "--dof", "q1", "--out", str(out), "--quiet"]) == 2


def test_closed_loop_compiled_equals_reference_engine_on_a_6dof_rov(rov_file):
    from uvms.sim.simulator import simulate

    data = _scenario(rov_file, {"kind": "dtde", "T": 0.002, "Mbar_prime": [5.0] * 6 + [0.5, 0.5],
                                "K_P": [0.4] * 8, "K_D": [2.0] * 8}, duration=0.1)  # fmt: skip
    data["trajectory"]["initial"] = [0, 0, 1.0, 5.0, -8.0, 10.0, 0, 20.0]  # tilted start
    setup = build(validate_scenario(data))
    kw = dict(duration=0.1, integrator="rk4", disturbance=setup.disturbance)
    fast = simulate(setup.plant, setup.controller, setup.reference, **kw)
    ref = simulate(setup.plant, setup.controller, setup.reference, engine="reference", **kw)
    assert fast.success and ref.success
    np.testing.assert_allclose(fast.zeta, ref.zeta, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.xi, ref.xi, rtol=0, atol=1e-9)


def test_thrusters_that_cannot_produce_a_controlled_dof_are_an_error(tmp_path):
    (tmp_path / "two.urdf").write_text(ARM)
    f = tmp_path / "rov.toml"
    # no vertical thrusters: heave, roll and pitch cannot be produced
    f.write_text(ROV + THRUSTERS.split('[[thrusters]]\nname = "T4"')[0])
    data = _scenario(str(f), {"kind": "dtde", "T": 0.002, "Mbar_prime": [5.0] * 6 + [0.5, 0.5],
                              "K_P": [0.4] * 8, "K_D": [2.0] * 8})  # fmt: skip
    data["actuation"] = {"kind": "thrusters"}
    with pytest.raises(ConfigError, match=r"cannot produce controlled DOF .*controller.controlled"):
        build(validate_scenario(data))
    data["controller"]["controlled"] = [True, True, False, False, False, True, True, True]
    assert build(validate_scenario(data)).actuation.n == 8
