"""The shipped BlueROV2 Heavy + Reach Alpha 5 model files, checked against Pinocchio and the
published figures (docs/models/bluerov2-alpha5.md lists every source).

The published numbers are written out here a second time on purpose: a typo in the shipped
TOML or URDF makes these tests fail.
"""

from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

BUILTIN = resources.files("uvms") / "model" / "builtin"
MODEL_FILE = BUILTIN / "bluerov2-heavy-alpha5.toml"
URDF = BUILTIN / "alpha5" / "alpha5.urdf"
KGF = 9.80665  # N per kilogram-force

# Reach Robotics' description of the Alpha 5 (reach_robotics_sdk, alpha_5.urdf.xacro):
# joint -> (type, axis, lower, upper, effort)
REACH_JOINTS = {
    "axis_e": ("revolute", (0, 0, 1), 0.0, 6.3, 9.0),
    "axis_d": ("revolute", (0, 1, 0), 0.0, 3.8, 9.0),
    "axis_c": ("revolute", (0, 1, 0), 0.0, 3.5, 9.0),
    "axis_b": ("revolute", (0, 0, -1), 0.0, 6.2, 9.0),
    "axis_a": ("prismatic", (0, 0, 1), 0.0, 0.015, 10.0),
}
# Link masses, kg (RDML Alpha 5 description); Reach Robotics publishes 1.3 kg in air and
# a 0.4 m reach for the arm.
LINK_MASS = {"base_link": 0.341, "link_e": 0.194, "link_d": 0.429, "link_c": 0.115, "link_b": 0.200}
ALPHA5_MASS_PUBLISHED = 1.3
ALPHA5_REACH_PUBLISHED = 0.4
# von Benzon et al. 2022, Table A1, BlueROV2 Heavy.
VB = {
    "mass": 13.5,
    "inertia": (0.26, 0.23, 0.37),
    "volume": 0.0134,
    "r_b": (0.0, 0.0, -0.01),
    "added_mass": (6.36, 7.12, 18.68, 0.189, 0.135, 0.222),
    "linear": (13.7, 0.0, 33.0, 0.0, 0.8, 0.0),
    "quadratic": (141.0, 217.0, 190.0, 1.19, 0.47, 1.5),
}
# T200 at 16 V (Blue Robotics): 5.25 kgf forward, 4.1 kgf reverse.
T200_FWD, T200_REV = 5.25 * KGF, 4.07 * KGF  # Blue Robotics' 2019 data at 16 V


@pytest.fixture(scope="module")
def model_file():
    with MODEL_FILE.open("rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="module")
def arm():
    with resources.as_file(URDF) as path:
        return pin.buildModelFromUrdf(str(path))


@pytest.fixture(scope="module")
def urdf_xml():
    return ET.fromstring(URDF.read_text())


# --- Reach Alpha 5 URDF against Pinocchio ---------------------------------------------


def test_alpha5_joints_match_reach(arm, urdf_xml):
    names = [arm.names[i] for i in range(1, arm.njoints)]
    assert names == ["axis_e", "axis_d", "axis_c", "axis_b", "axis_a"]
    assert arm.nq == arm.nv == 5
    xml_joints = {j.get("name"): j for j in urdf_xml.iter("joint")}
    for i, name in enumerate(names):
        kind, axis, lo, hi, effort = REACH_JOINTS[name]
        j = xml_joints[name]
        assert j.get("type") == kind
        ax = np.array([float(v) for v in j.find("axis").get("xyz").split()])
        np.testing.assert_allclose(ax, axis)
        # Pinocchio's view of the same joint: its limits and its motion subspace
        assert arm.lowerPositionLimit[i] == pytest.approx(lo)
        assert arm.upperPositionLimit[i] == pytest.approx(hi)
        assert arm.effortLimit[i] == pytest.approx(effort)
        S = arm.joints[i + 1].shortname()
        assert ("P" in S) == (kind == "prismatic")


def test_alpha5_total_mass_matches_published(arm):
    total = sum(arm.inertias[i].mass for i in range(arm.njoints))
    assert total == pytest.approx(sum(LINK_MASS.values()), rel=1e-12)
    assert total == pytest.approx(ALPHA5_MASS_PUBLISHED, rel=0.05)
    by_link = {arm.frames[f].name: arm.frames[f] for f in range(arm.nframes)}
    assert set(LINK_MASS) <= set(by_link)


def test_alpha5_inertias_are_the_stated_cylinders(urdf_xml):
    """Every link's inertia is that of a solid cylinder of its mass and collision geometry."""
    for link in urdf_xml.iter("link"):
        name = link.get("name")
        inertial = link.find("inertial")
        if inertial is None:
            assert name in ("push_rod", "ee_link")
            continue
        m = float(inertial.find("mass").get("value"))
        assert m == pytest.approx(LINK_MASS[name])
        cyl = link.find("collision/geometry/cylinder")
        r, L = float(cyl.get("radius")), float(cyl.get("length"))
        assert r == pytest.approx(0.020)
        com = inertial.find("origin").get("xyz")
        assert com == link.find("collision/origin").get("xyz")  # CoM at the cylinder centre
        I = inertial.find("inertia")
        ixx, iyy, izz = (float(I.get(k)) for k in ("ixx", "iyy", "izz"))
        assert ixx == pytest.approx(m * (3 * r * r + L * L) / 12, rel=1e-3)
        assert iyy == pytest.approx(ixx)
        assert izz == pytest.approx(m * r * r / 2, rel=1e-3)
        assert ixx + iyy >= izz and iyy + izz >= ixx  # physically realisable


def _reach(arm, n=4000, seed=0):
    d = arm.createData()
    fid = arm.getFrameId("ee_link")
    rng = np.random.default_rng(seed)
    best = 0.0
    for q in rng.uniform(arm.lowerPositionLimit, arm.upperPositionLimit, (n, arm.nq)):
        pin.framesForwardKinematics(arm, d, q)
        best = max(best, float(np.linalg.norm(d.oMf[fid].translation - d.oMi[1].translation)))
    return best


def test_alpha5_reach_matches_published(arm):
    # chain length from joint E: offsets of the published kinematics plus the fingertip
    links = [
        np.hypot(0.02, 0.033),
        np.hypot(0.04, 0.1453),
        np.hypot(0.02, 0.033),
        0.19665,
    ]
    reach = _reach(arm)
    assert reach <= sum(links) + 1e-9
    assert reach == pytest.approx(ALPHA5_REACH_PUBLISHED, rel=0.1)


def test_alpha5_gravity_torque_is_within_the_drives(arm):
    """Held straight out horizontally in air, the shoulder needs less than its 9 N m."""
    d = arm.createData()
    worst = 0.0
    rng = np.random.default_rng(1)
    for q in rng.uniform(arm.lowerPositionLimit, arm.upperPositionLimit, (2000, arm.nq)):
        tau = pin.computeGeneralizedGravity(arm, d, q)
        worst = max(worst, float(np.abs(tau[:4]).max()))
    # closed-form upper bound: every moving mass at the full reach
    bound = 9.81 * sum(m for k, m in LINK_MASS.items() if k != "base_link") * 0.42
    assert 0.5 < worst <= bound
    assert worst < 9.0


# --- model file: vehicle, arm section, drives ----------------------------------------


def test_vehicle_matches_von_benzon(model_file):
    v = model_file["vehicle"]
    assert v["dofs"] == "6dof"
    assert v["mass"] == VB["mass"]
    np.testing.assert_array_equal(np.diag(v["inertia"]), VB["inertia"])
    assert np.count_nonzero(np.array(v["inertia"]) - np.diag(VB["inertia"])) == 0
    assert v["displaced_volume"] == VB["volume"]
    assert tuple(v["r_b"]) == VB["r_b"]
    for key, ref in (("added_mass", VB["added_mass"]), ("linear_damping", VB["linear"])):
        a = np.array(v[key])
        assert a.shape == (6, 6)
        np.testing.assert_array_equal(a, np.diag(ref))
    assert tuple(v["quadratic_damping"]) == VB["quadratic"]


def test_vehicle_is_slightly_heavy_and_bottom_heavy(model_file):
    v = model_file["vehicle"]
    g, rho = model_file["gravity"], model_file["water_density"]
    W, B = v["mass"] * g, rho * g * v["displaced_volume"]
    assert 0.0 < W - B < 2.0  # von Benzon's Heavy is within 1 N of neutral
    zg, zb = v["r_g"][2], v["r_b"][2]
    assert zg - zb > 0  # CB above CG: roll and pitch are passively stable
    # metacentric restoring stiffness B (z_g - z_b), N m/rad
    assert B * (zg - zb) == pytest.approx(1.316, rel=1e-3)


def test_arm_section_is_consistent_with_the_urdf(model_file, arm, urdf_xml):
    a = model_file["arm"]
    assert a["urdf"] == "alpha5/alpha5.urdf"
    frames = {arm.frames[f].name for f in range(arm.nframes)}
    assert a["end_effector"] in frames and a["base_link"] in frames
    joints = set(REACH_JOINTS)
    assert set(a["lock"]) <= joints and set(a["lock_positions"]) <= set(a["lock"])
    collision = {
        lk.get("name"): lk.find("collision/geometry/cylinder")
        for lk in urdf_xml.iter("link")
        if lk.find("collision") is not None
    }
    for lk in a["links"]:
        cyl = collision[lk["name"]]
        assert lk["radius"] == pytest.approx(float(cyl.get("radius")))
        assert lk["length"] == pytest.approx(float(cyl.get("length")))
    for drv in model_file["drives"]:
        i = arm.getJointId(drv["joint"]) - 1
        assert drv["torque_limit"] == pytest.approx(arm.effortLimit[i])
    assert {d["joint"] for d in model_file["drives"]} == joints - set(a["lock"])
    # the mount turns the arm's z (its line of reach) to the vehicle's x (forward)
    R = pin.rpy.rpyToMatrix(np.array(a["mount_rpy"]))
    np.testing.assert_allclose(R @ [0, 0, 1], [1, 0, 0], atol=1e-12)


# --- thrusters ------------------------------------------------------------------------


def thruster_matrix(thrusters):
    B = np.zeros((6, len(thrusters)))
    for j, t in enumerate(thrusters):
        r, e = np.array(t["position"]), np.array(t["direction"])
        B[:3, j] = e
        B[3:, j] = np.cross(r, e)
    return B


def pure_wrench_limit(B, lo, hi, axis, sign):
    """Largest s with B f = s·sign·e_axis and lo <= f <= hi (a linear programme)."""
    from scipy.optimize import linprog

    n = B.shape[1]
    e = np.zeros(6)
    e[axis] = sign
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_eq = np.hstack([B, -e[:, None]])
    res = linprog(c, A_eq=A_eq, b_eq=np.zeros(6), bounds=[*zip(lo, hi, strict=True), (0, None)])
    assert res.status == 0, res.message
    return res.x[-1]


def test_thrusters_are_t200_at_16v(model_file):
    ts = model_file["thrusters"]
    assert len(ts) == 8
    assert model_file["battery_voltage"] == 16.0
    lo, hi = _t200_limits()
    for t, f_lo, f_hi in zip(ts, lo, hi, strict=True):
        assert t["curve"] == "t200"  # limits from Blue Robotics' curve at the battery voltage
        assert f_hi == pytest.approx(T200_FWD, abs=0.01)
        assert f_lo == pytest.approx(-T200_REV, abs=0.01)
        assert np.linalg.norm(t["direction"]) == pytest.approx(1.0)


def _t200_limits():
    from uvms.model import load

    return load("bluerov2-heavy-alpha5").thrust_limits()


def test_thruster_matrix_rank_and_wrench_limits(model_file):
    ts = model_file["thrusters"]
    B = thruster_matrix(ts)
    assert np.linalg.matrix_rank(B) == 6
    lo, hi = _t200_limits()
    c45 = math.sqrt(0.5)
    fwd, rev = hi[0], -lo[0]  # the datasheet values, checked in test_thrusters_are_t200_at_16v
    # closed forms for the Heavy layout: four horizontal thrusters at 45 deg, two of them
    # forward and two in reverse for any pure horizontal force; four vertical ones.
    horiz = c45 * 2 * (fwd + rev)
    arm_n = c45 * (0.156 + 0.111)  # yaw moment arm of a horizontal thruster, m
    expect = {
        (0, +1): horiz,
        (0, -1): horiz,
        (1, +1): horiz,
        (1, -1): horiz,
        (2, +1): 4 * fwd,  # down (ArduSub: positive thrust of T5..T8 is +z)
        (2, -1): 4 * rev,  # up
        (5, +1): arm_n * 2 * (fwd + rev),
        (5, -1): arm_n * 2 * (fwd + rev),
    }
    for (axis, sign), ref in expect.items():
        got = pure_wrench_limit(B, lo, hi, axis, sign)
        assert got == pytest.approx(ref, rel=1e-6), (axis, sign)
    for axis in (3, 4):  # roll and pitch: from the vertical thrusters' lever arms
        for sign in (+1, -1):
            got = pure_wrench_limit(B, lo, hi, axis, sign)
            assert 10.0 < got < 2 * 0.218 * (fwd + rev) * 2


def test_vertical_thrust_holds_the_arm_in_water(model_file):
    """Net weight in water of vehicle + arm is a small fraction of the heave capacity."""
    rho, g = model_file["water_density"], model_file["gravity"]
    v = model_file["vehicle"]
    links = model_file["arm"]["links"]
    arm_volume = sum(math.pi * lk["radius"] ** 2 * lk["length"] for lk in links)
    net = (v["mass"] + sum(LINK_MASS.values())) * g - rho * g * (v["displaced_volume"] + arm_volume)
    assert 0 < net < 0.1 * 4 * T200_FWD


# --- through the generic loader (issue 9, helper i9) -----------------------------------


def _load():
    try:
        from uvms.model import load
    except ImportError:
        pytest.skip("needs uvms.model.load (issue 9's generic model layer), not on this branch")
    return load


def test_loaded_model_matches_pinocchio_and_the_file(model_file, arm):
    load = _load()
    plant = load("bluerov2-heavy-alpha5", hydrodynamics=False)
    assert plant.vehicle_dofs == "6dof"
    assert plant.dof == 6 + 4
    assert list(plant.dof_names[6:]) == ["axis_e", "axis_d", "axis_c", "axis_b"]
    q = np.array([math.pi, 0.8, 0.0, math.pi])
    zeta = np.concatenate([np.zeros(6), q])
    M = plant.mass_matrix(zeta)
    foam = model_file["vehicle"]["trim_foam"]  # issue 18: the trim foam's mass is on the vehicle
    m_total = VB["mass"] + sum(LINK_MASS.values()) + foam["volume"] * foam["density"]
    np.testing.assert_allclose(np.diag(M)[:3], m_total, rtol=1e-9)
    # end effector: the arm's own Pinocchio FK through the mount
    d = arm.createData()
    pin.framesForwardKinematics(arm, d, np.append(q, 0.0))
    a = model_file["arm"]
    R = pin.rpy.rpyToMatrix(np.array(a["mount_rpy"]))
    p_ref = np.array(a["mount_xyz"]) + R @ d.oMf[arm.getFrameId("ee_link")].translation
    np.testing.assert_allclose(plant.end_effector_position(zeta), p_ref, atol=1e-9)


# --- the bluerov2-alpha5 scenario's gains (docs/models/bluerov2-alpha5.md, "Gains") -------

DOCS = Path(__file__).resolve().parents[1] / "docs" / "models"
SCENARIO_DOC = DOCS / "bluerov2-alpha5.scenario.toml"
SCENARIO_BUILTIN = resources.files("uvms") / "scenarios" / "builtin" / "bluerov2-alpha5.toml"
# the design: closed-loop stiffness wn per DOF, K_D = 1, linear(ised) damping d per DOF
WN = np.array([2, 2, 2, 3, 6, 3, 30, 30, 30, 30.0])
D_DESIGN = np.array([13.7 + 2 * 141 * 0.2, 0, 33.0, 0, 0.8, 0, 0.1, 0.1, 0.1, 0.1])
READY = np.radians([180.0, 45.84, 0.0, 180.0])
REACH = np.radians([180.0, 139.57, 113.63, 180.0])


@pytest.fixture(scope="module")
def scenario():
    for src in (SCENARIO_BUILTIN, SCENARIO_DOC):
        if src.is_file():
            with src.open("rb") as f:
                return tomllib.load(f)
    pytest.skip("bluerov2-alpha5 scenario file not found (source checkout needed)")


def _rigid_mass_diag(model_file, q_arm):
    """M_ii of vehicle + arm from Pinocchio alone (vehicle M_A added, arm added mass not)."""
    with resources.as_file(URDF) as path:
        arm = pin.buildModelFromUrdf(str(path))
    arm = pin.buildReducedModel(arm, [arm.getJointId("axis_a")], pin.neutral(arm))
    v, a = model_file["vehicle"], model_file["arm"]
    veh = pin.Model()
    j = veh.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "vehicle")
    veh.appendBodyToJoint(
        j, pin.Inertia(v["mass"], np.zeros(3), np.array(v["inertia"])), pin.SE3.Identity()
    )
    mount = pin.SE3(pin.rpy.rpyToMatrix(np.array(a["mount_rpy"])), np.array(a["mount_xyz"]))
    f = veh.addFrame(pin.Frame("mount", j, 0, mount, pin.FrameType.OP_FRAME))
    full = pin.appendModel(veh, arm, f, pin.SE3.Identity())
    q = np.r_[np.zeros(6), 1.0, q_arm]
    M = pin.crba(full, full.createData(), q)
    m = np.diag(np.triu(M) + np.triu(M, 1).T).copy()
    m[:6] += np.diag(np.array(v["added_mass"]))
    return m


def test_scenario_gains_are_stable_for_the_plant_and_twice_its_inertia(scenario, model_file):
    from uvms.stability.linear import spectral_radius
    from uvms.stability.loop import Loop

    c = scenario["controller"]
    T = c["T"]
    Mp, KP, KD = (np.array(c[k]) for k in ("Mbar_prime", "K_P", "K_D"))
    assert Mp.shape == KP.shape == KD.shape == (10,)
    for q in (READY, REACH):
        m0 = _rigid_mass_diag(model_file, q)
        assert np.all(Mp * T < 2 * m0)  # Eq. (22)
        for scale in (1.0, 1.5, 2.0):  # the arm's added mass and model error raise m_ii
            for i in range(10):
                loop = Loop(
                    "dtde", scale * m0[i], D_DESIGN[i], Mbar_prime=Mp[i], K_P=KP[i], K_D=KD[i], T=T
                )
                rho = spectral_radius(loop)
                if KP[i] > 0:
                    assert rho < 1.0, (i, scale, rho)
                else:  # no integral where there is no damping: neutral, never growing
                    assert rho <= 1.0 + 1e-12, (i, scale, rho)
    # where the plant has no linear damping, K_P > 0 would be unstable (the exact bound)
    assert list(np.flatnonzero(KP == 0)) == list(np.flatnonzero(D_DESIGN == 0))


def test_scenario_gains_follow_the_documented_rule(scenario):
    load = _load()
    # the scenario flies von Benzon's model as published: no trim foam (issue 18)
    plant = load("bluerov2-heavy-alpha5", vehicle={"trim_foam": {"volume": 0.0}})
    c = scenario["controller"]
    T, KD = c["T"], np.array(c["K_D"])
    ms = [np.diag(plant.mass_matrix(np.r_[0, 0, 2.0, 0, 0, 0, q])) for q in (READY, REACH)]
    m_design, m_max = np.minimum(*ms), np.maximum(*ms)
    np.testing.assert_allclose(c["Mbar_prime"], m_design * WN**2 * T / (1 + KD), rtol=2e-3)
    KP = (1 + KD) * np.minimum(0.5 * D_DESIGN / m_max, 0.5 * WN)
    np.testing.assert_allclose(c["K_P"], KP, rtol=2e-3, atol=1e-9)


def test_scenario_reach_pose_is_0p25_m_further_ahead(scenario, model_file, arm):
    seg = scenario["trajectory"]["segments"][0]
    q = np.radians(scenario["trajectory"]["initial"][6:])
    q1 = q.copy()
    for name, val in zip(seg["dofs"], seg["to"], strict=True):
        q1[["axis_e", "axis_d", "axis_c", "axis_b"].index(name)] = np.radians(val)
    d = arm.createData()
    fid = arm.getFrameId("ee_link")
    R = pin.rpy.rpyToMatrix(np.array(model_file["arm"]["mount_rpy"]))
    p = []
    for qa in (q, q1):
        pin.framesForwardKinematics(arm, d, np.append(qa, 0.0))
        p.append(R @ d.oMf[fid].translation)
    np.testing.assert_allclose(p[1] - p[0], [0.25, 0.0, 0.0], atol=1e-3)
