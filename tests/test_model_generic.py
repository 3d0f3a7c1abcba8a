"""Any UVMS: random URDF trees on 4- and 6-DOF vehicles, against Pinocchio and Fossen.

The rigid dynamics are checked against Pinocchio's crba/nle on an
independently written URDF (vehicle as the root link, free-flyer root
joint); the 6-DOF hydrodynamics against Fossen's closed forms (Fossen,
*Handbook of Marine Craft Hydrodynamics and Motion Control*, 2011: C_A(ν)
Eq. 6.43-style block form, g(η) Eq. 4.6), written out here.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uvms.errors import ConfigError, PhysicsError
from uvms.model import kernels
from uvms.model.build import Options, rpy_matrix
from uvms.model.plant import from_spec
from uvms.model.spec import ModelFile


def S(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _fmt(v):
    return " ".join(repr(float(x)) for x in v)


def _inertia_xml(mass, com, rpy, inertia):
    i = np.asarray(inertia, float).tolist()
    mass = float(mass)
    return (
        f'<inertial><origin xyz="{_fmt(com)}" rpy="{_fmt(rpy)}"/><mass value="{mass!r}"/>'
        f'<inertia ixx="{i[0][0]!r}" ixy="{i[0][1]!r}" ixz="{i[0][2]!r}" iyy="{i[1][1]!r}" '
        f'iyz="{i[1][2]!r}" izz="{i[2][2]!r}"/></inertial>'
    )


def random_arm(rng, n_links):
    """(links xml, joints xml, movable joint names) of a random tree rooted at 'arm_root'."""
    links = ['<link name="arm_root"/>']
    joints = []
    names = ["arm_root"]
    movable = []
    for k in range(n_links):
        A = rng.normal(size=(3, 3)) * 0.1
        S = A @ A.T + 1e-3 * np.eye(3)  # second moments of a mass distribution, m^2 kg
        inertia = np.trace(S) * np.eye(3) - S  # its inertia: a physical rigid body
        mass = float(rng.uniform(0.1, 3.0))
        links.append(
            f'<link name="l{k}">'
            + _inertia_xml(mass, rng.normal(0, 0.1, 3), rng.uniform(-1, 1, 3), inertia)
            + f'<collision><origin xyz="{_fmt(rng.normal(0, 0.05, 3))}" '
            f'rpy="{_fmt(rng.uniform(-1, 1, 3))}"/><geometry><cylinder radius="0.03" '
            'length="0.2"/></geometry></collision></link>'
        )
        parent = names[int(rng.integers(0, len(names)))]
        kind = ["revolute", "continuous", "prismatic", "fixed"][int(rng.integers(0, 4))]
        if k == 0 and kind == "fixed":
            kind = "revolute"
        if rng.random() < 0.4:
            axis = np.zeros(3)
            axis[int(rng.integers(0, 3))] = rng.choice([-1.0, 1.0])
        else:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
        lim = '<limit effort="5" lower="-2" upper="2" velocity="1"/>'
        joints.append(
            f'<joint name="j{k}" type="{kind}"><parent link="{parent}"/><child link="l{k}"/>'
            f'<origin xyz="{_fmt(rng.normal(0, 0.2, 3))}" '
            f'rpy="{_fmt(rng.uniform(-np.pi, np.pi, 3))}"/>'
            f'<axis xyz="{_fmt(axis)}"/>{lim if kind in ("revolute", "prismatic") else ""}</joint>'
        )
        names.append(f"l{k}")
        if kind != "fixed":
            movable.append(f"j{k}")
    return links, joints, movable


def random_vehicle(rng, dofs):
    A = rng.normal(size=(3, 3))
    inertia = A @ A.T + 0.5 * np.eye(3)
    B = rng.normal(size=(6, 6))
    ma = B @ B.T + np.eye(6)
    C = rng.normal(size=(6, 6))
    dl = C @ C.T + np.eye(6)
    return {
        "dofs": dofs,
        "mass": float(rng.uniform(5, 50)),
        "inertia": inertia.tolist(),
        "r_g": rng.normal(0, 0.05, 3).tolist(),
        "r_b": rng.normal(0, 0.05, 3).tolist(),
        "buoyancy": float(rng.uniform(50, 500)),
        "added_mass": ma.tolist(),
        "linear_damping": dl.tolist(),
        "quadratic_damping": rng.uniform(0, 20, 6).tolist(),
    }


def build(rng, dofs, n_links, options=None, arm_extra=None):
    options = options or Options()
    links, joints, movable = random_arm(rng, n_links)
    xml = '<robot name="arm">' + "".join(links) + "".join(joints) + "</robot>"
    veh = random_vehicle(rng, dofs)
    mount_xyz = rng.normal(0, 0.3, 3).tolist()
    mount_rpy = rng.uniform(-np.pi, np.pi, 3).tolist()
    arm = {"urdf": "arm.urdf", "mount_xyz": mount_xyz, "mount_rpy": mount_rpy,
           "joint_damping": {"default": 0.7}, **(arm_extra or {})}  # fmt: skip
    spec = ModelFile.model_validate({"name": "rand", "vehicle": veh, "arm": arm})
    plant = from_spec(spec, options, urdf_text=xml, source="rand.toml")
    # the same robot written as one URDF: vehicle root link + fixed mount + arm
    whole = (
        '<robot name="whole"><link name="vehicle">'
        + _inertia_xml(veh["mass"], veh["r_g"], (0, 0, 0), np.array(veh["inertia"]))
        + "</link>"
        + "".join(links)
        + '<joint name="mount" type="fixed"><parent link="vehicle"/><child link="arm_root"/>'
        f'<origin xyz="{_fmt(mount_xyz)}" rpy="{_fmt(mount_rpy)}"/></joint>'
        + "".join(joints)
        + "</robot>"
    )
    ref = pin.buildModelFromXML(whole, pin.JointModelFreeFlyer())
    ref.gravity = pin.Motion.Zero()
    return plant, ref, movable


def euler_quat(phi, theta, psi):
    R = rpy_matrix((phi, theta, psi))
    return pin.Quaternion(R).coeffs()


def pin_state(plant, ref, movable, zeta, xi):
    """(q, v) of the free-flyer reference model and the ξ index of each ref v entry."""
    nvv = 6 if plant.vehicle_dofs == "6dof" else 4
    q = pin.neutral(ref)
    v = np.zeros(ref.nv)
    if nvv == 6:
        q[:3], q[3:7] = zeta[:3], euler_quat(*zeta[3:6])
        v[:6] = xi[:6]
    else:
        q[:3], q[3:7] = zeta[:3], euler_quat(0.0, 0.0, zeta[3])
        v[[0, 1, 2, 5]] = xi[:4]
    cols = {}
    for k, name in enumerate(plant.dof_names[nvv:]):
        jm = ref.joints[ref.getJointId(name)]
        if jm.nq == 2:
            q[jm.idx_q : jm.idx_q + 2] = [math.cos(zeta[nvv + k]), math.sin(zeta[nvv + k])]
        else:
            q[jm.idx_q] = zeta[nvv + k]
        v[jm.idx_v] = xi[nvv + k]
        cols[nvv + k] = jm.idx_v
    return q, v, cols


def random_state(rng, plant, scale=0.5):
    n = plant.dof
    zeta = rng.uniform(-1.0, 1.0, n)
    xi = rng.normal(0, scale, n)
    return zeta, xi


cases = st.tuples(st.integers(0, 2**31), st.sampled_from(["4dof", "6dof"]), st.integers(1, 5))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases)
def test_rigid_dynamics_equal_pinocchio_on_random_trees(case):
    seed, dofs, n_links = case
    rng = np.random.default_rng(seed)
    plant, ref, movable = build(rng, dofs, n_links, Options(hydrodynamics=False))
    assert plant.dof == (6 if dofs == "6dof" else 4) + len(movable)
    assert set(plant.dof_names[-len(movable) or len(plant.dof_names) :]) == set(movable)
    data = ref.createData()
    for _ in range(3):
        zeta, xi = random_state(rng, plant)
        q, v, cols = pin_state(plant, ref, movable, zeta, xi)
        m_ref = pin.crba(ref, data, q)
        m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T
        b_ref = pin.nle(ref, data, q, v)
        idx = ([0, 1, 2, 3, 4, 5] if dofs == "6dof" else [0, 1, 2, 5]) + [
            cols[i] for i in sorted(cols)
        ]
        M_exp, f_exp = m_ref[np.ix_(idx, idx)], -b_ref[idx]
        M, f = plant.mass_and_force_fast(zeta, xi)
        scale_m = np.abs(M_exp).max()
        np.testing.assert_allclose(M, M_exp, rtol=1e-10, atol=1e-10 * scale_m)
        scale_f = max(np.abs(f_exp).max(), 1e-300)
        np.testing.assert_allclose(f, f_exp, rtol=1e-10, atol=1e-10 * scale_f)
        # and the Pinocchio-based reference path agrees too
        M2 = plant.mass_matrix(zeta)
        np.testing.assert_allclose(M2, M_exp, rtol=1e-10, atol=1e-10 * scale_m)
        # end effector = the last URDF link's origin, as Pinocchio places it
        pin.framesForwardKinematics(ref, data, q)
        R, p = plant.body_poses(zeta)
        for b, name in enumerate(plant.body_names[1:], start=1):
            jid = ref.getJointId(name)
            np.testing.assert_allclose(p[b], data.oMi[jid].translation, atol=1e-12)
            np.testing.assert_allclose(R[b], data.oMi[jid].rotation, atol=1e-12)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.tuples(st.integers(0, 2**31), st.sampled_from(["4dof", "6dof"]), st.integers(2, 5)))
def test_locked_joints_equal_pinocchios_reduced_model(case):
    seed, dofs, n_links = case
    rng = np.random.default_rng(seed)
    _, _, movable = build(np.random.default_rng(seed), dofs, n_links)
    if len(movable) < 2:
        return
    lock = movable[int(rng.integers(0, len(movable)))]
    at = float(rng.uniform(-1, 1))
    plant, ref, _ = build(np.random.default_rng(seed), dofs, n_links, Options(hydrodynamics=False),
                          arm_extra={"lock": [lock], "lock_positions": {lock: at}})  # fmt: skip
    assert (
        lock not in plant.dof_names and plant.dof == (6 if dofs == "6dof" else 4) + len(movable) - 1
    )
    q_ref = pin.neutral(ref)
    jm = ref.joints[ref.getJointId(lock)]
    if jm.nq == 2:
        q_ref[jm.idx_q : jm.idx_q + 2] = [math.cos(at), math.sin(at)]
    else:
        q_ref[jm.idx_q] = at
    red = pin.buildReducedModel(ref, [ref.getJointId(lock)], q_ref)
    red.gravity = pin.Motion.Zero()
    data = red.createData()
    zeta, xi = random_state(rng, plant)
    q, v, cols = pin_state(plant, red, [m for m in movable if m != lock], zeta, xi)
    idx = ([0, 1, 2, 3, 4, 5] if dofs == "6dof" else [0, 1, 2, 5]) + [cols[i] for i in sorted(cols)]
    m_ref = pin.crba(red, data, q)
    m_ref = (np.triu(m_ref) + np.triu(m_ref, 1).T)[np.ix_(idx, idx)]
    b_ref = -pin.nle(red, data, q, v)[idx]
    M, f = plant.mass_and_force_fast(zeta, xi)
    np.testing.assert_allclose(M, m_ref, rtol=1e-10, atol=1e-10 * np.abs(m_ref).max())
    np.testing.assert_allclose(f, b_ref, rtol=1e-10, atol=1e-10 * max(np.abs(b_ref).max(), 1e-300))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases)
def test_compiled_equals_reference_with_hydrodynamics(case):
    seed, dofs, n_links = case
    rng = np.random.default_rng(seed)
    opts = Options(current=tuple(rng.normal(0, 0.3, 3)))
    extra = {"armature": {"default": 0.01}}
    plant, _, _ = build(rng, dofs, n_links, opts, arm_extra=extra)
    for _ in range(3):
        zeta, xi = random_state(rng, plant)
        tau = rng.normal(0, 10, plant.dof)
        ref = plant.forward_dynamics(zeta, xi, tau)
        fast = plant.forward_dynamics_fast(zeta, xi, tau)
        np.testing.assert_allclose(fast, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def _mf_solve(plant, zeta, xi, tau):
    """ξ̇ through the Jacobian path: M and f of ``mass_and_bias``, then a dense solve."""
    M, f = plant.mass_and_force_fast(zeta, xi)
    return np.linalg.solve(M, f + tau)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases)
def test_aba_equals_the_mass_matrix_solve_on_random_trees(case):
    """The plant steps' articulated-body pass = M⁻¹(τ + f) of Σ JᵀIJ, water and current on."""
    seed, dofs, n_links = case
    rng = np.random.default_rng(seed)
    opts = Options(current=tuple(rng.normal(0, 0.3, 3)))
    plant, _, _ = build(rng, dofs, n_links, opts, arm_extra={"armature": {"default": 0.01}})
    for _ in range(3):
        zeta, xi = random_state(rng, plant)
        tau = rng.normal(0, 10, plant.dof)
        exp = _mf_solve(plant, zeta, xi, tau)
        got = plant.forward_dynamics_fast(zeta, xi, tau)
        np.testing.assert_allclose(got, exp, rtol=1e-12, atol=1e-12 * np.abs(exp).max())


@pytest.mark.parametrize("name", ["paper-uvms", "bluerov2-heavy-alpha5"])
def test_aba_equals_the_mass_matrix_solve_on_the_built_in_models(name):
    from uvms.model import load

    plant = load(name)
    rng = np.random.default_rng(7)
    for _ in range(20):
        zeta, xi = random_state(rng, plant, scale=1.0)
        tau = rng.normal(0, 50, plant.dof)
        exp = _mf_solve(plant, zeta, xi, tau)
        got = plant.forward_dynamics_fast(zeta, xi, tau)
        np.testing.assert_allclose(got, exp, rtol=1e-12, atol=1e-12 * np.abs(exp).max())


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.tuples(st.integers(0, 2**31), st.integers(1, 5)))
def test_aba_equals_pinocchios_aba_on_random_6dof_trees(case):
    """Rigid 6-DOF vehicle (a free-flyer root in Pinocchio): ξ̇ = pin.aba, body-frame ν."""
    seed, n_links = case
    rng = np.random.default_rng(seed)
    plant, ref, movable = build(rng, "6dof", n_links, Options(hydrodynamics=False))
    data = ref.createData()
    for _ in range(3):
        zeta, xi = random_state(rng, plant)
        tau = rng.normal(0, 10, plant.dof)
        q, v, cols = pin_state(plant, ref, movable, zeta, xi)
        idx = [0, 1, 2, 3, 4, 5] + [cols[i] for i in sorted(cols)]
        tau_ref = np.zeros(ref.nv)
        tau_ref[idx] = tau
        exp = pin.aba(ref, data, q, v, tau_ref)[idx]
        got = plant.forward_dynamics_fast(zeta, xi, tau)
        np.testing.assert_allclose(got, exp, rtol=1e-9, atol=1e-9 * np.abs(exp).max())


# --- 6-DOF vehicle against Fossen's closed forms ---------------------------------------


def vehicle_only(rng, **over):
    veh = random_vehicle(rng, "6dof")
    veh.update(over)
    return veh


def _plant(veh, options=None):
    options = options or Options()
    return from_spec(ModelFile.model_validate({"name": "v", "vehicle": veh}), options)


def fossen_CA(MA, nu):
    A11, A12, A21, A22 = MA[:3, :3], MA[:3, 3:], MA[3:, :3], MA[3:, 3:]
    n1, n2 = nu[:3], nu[3:]
    a = A11 @ n1 + A12 @ n2
    b = A21 @ n1 + A22 @ n2
    C = np.zeros((6, 6))
    C[:3, 3:] = -S(a)
    C[3:, :3] = -S(a)
    C[3:, 3:] = -S(b)
    return C


def fossen_g(W, B, rg, rb, phi, theta):
    xg, yg, zg = rg
    xb, yb, zb = rb
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return np.array(
        [
            (W - B) * st,
            -(W - B) * ct * sf,
            -(W - B) * ct * cf,
            -(yg * W - yb * B) * ct * cf + (zg * W - zb * B) * ct * sf,
            (zg * W - zb * B) * st + (xg * W - xb * B) * ct * cf,
            -(xg * W - xb * B) * ct * sf - (yg * W - yb * B) * st,
        ]
    )


def test_6dof_added_mass_coriolis_and_damping_equal_fossen():
    rng = np.random.default_rng(11)
    zero6 = [[0.0] * 6 for _ in range(6)]
    for _ in range(10):
        veh = vehicle_only(rng)
        MA = np.array(veh["added_mass"])
        Dl = np.array(veh["linear_damping"])
        Dq = np.array(veh["quadratic_damping"])
        bare = _plant(veh, Options(hydrodynamics=False))
        only_ma = _plant({**veh, "linear_damping": zero6, "quadratic_damping": [0.0] * 6},
                         Options(restoring=False))  # fmt: skip
        only_d = _plant({**veh, "added_mass": zero6}, Options(restoring=False))
        zeta = np.concatenate([rng.normal(0, 1, 3), rng.uniform(-1.2, 1.2, 3)])
        nu = rng.normal(0, 1, 6)
        assert np.all(np.abs(nu) > 1e-3)  # every component excited
        f0 = bare.generalized_forces(zeta, nu)
        ca = only_ma.generalized_forces(zeta, nu) - f0
        np.testing.assert_allclose(ca, -fossen_CA(MA, nu) @ nu, rtol=1e-10, atol=1e-9)
        d = only_d.generalized_forces(zeta, nu) - f0
        np.testing.assert_allclose(d, -(Dl @ nu + Dq * np.abs(nu) * nu), rtol=1e-10, atol=1e-9)
        M_diff = only_ma.mass_matrix(zeta) - bare.mass_matrix(zeta)
        np.testing.assert_allclose(M_diff, MA, atol=1e-10)
        for p in (only_ma, only_d):
            M, f = p.mass_and_force_fast(zeta, nu)
            np.testing.assert_allclose(f, p.generalized_forces(zeta, nu), rtol=1e-10, atol=1e-9)


def test_6dof_restoring_equals_fossen_at_random_attitudes():
    rng = np.random.default_rng(12)
    zero6 = [[0.0] * 6 for _ in range(6)]
    for _ in range(20):
        veh = vehicle_only(rng, added_mass=zero6, linear_damping=zero6,
                           quadratic_damping=[0.0] * 6)  # fmt: skip
        wet = _plant(veh)
        bare = _plant(veh, Options(hydrodynamics=False))
        zeta = np.concatenate([rng.normal(0, 1, 3), rng.uniform(-np.pi, np.pi, 3)])
        zeta[4] = rng.uniform(-1.4, 1.4)
        g = -(
            wet.generalized_forces(zeta, np.zeros(6)) - bare.generalized_forces(zeta, np.zeros(6))
        )
        W = veh["mass"] * 9.81
        exp = fossen_g(W, veh["buoyancy"], veh["r_g"], veh["r_b"], zeta[3], zeta[4])
        np.testing.assert_allclose(g, exp, rtol=1e-10, atol=1e-9)


def test_6dof_roll_and_pitch_are_passively_stable_with_cg_below_cb():
    rng = np.random.default_rng(13)
    veh = vehicle_only(rng, r_g=[0.0, 0.0, 0.02], r_b=[0.0, 0.0, -0.01])
    veh["buoyancy"] = veh["mass"] * 9.81
    p = _plant(veh)
    zeta, xi = np.array([0, 0, 0, 0.4, -0.3, 0.2]), np.zeros(6)
    tau, d = np.zeros(6), np.zeros((3, 6))
    for _ in range(30000):  # 30 s
        assert kernels.advance(1, zeta, xi, tau, d, 1e-3, 1, p.packed, 1e6) == 0
    assert abs(zeta[3]) < 0.02 and abs(zeta[4]) < 0.02


def test_6dof_euler_rates_move_the_rotation_by_the_body_rate():
    """Ṙ = R S(ω) with Θ̇ = T(Θ) ω: Fossen's J(η) is consistent with the rotation."""
    rng = np.random.default_rng(14)
    p = _plant(vehicle_only(rng))
    for _ in range(10):
        zeta = np.concatenate([rng.normal(0, 1, 3), rng.uniform(-1.3, 1.3, 3)])
        nu = rng.normal(0, 1, 6)
        zd = p.zeta_dot(zeta, nu)
        h = 1e-6
        R0 = rpy_matrix(zeta[3:6])
        Rdot = (rpy_matrix(zeta[3:6] + h * zd[3:6]) - rpy_matrix(zeta[3:6] - h * zd[3:6])) / (2 * h)
        np.testing.assert_allclose(Rdot, R0 @ S(nu[3:]), atol=1e-7)
        np.testing.assert_allclose(zd[:3], R0 @ nu[:3], atol=1e-12)
        out = np.empty(6)
        kernels.zeta_dot_6(zeta, nu, out)
        np.testing.assert_allclose(out, zd, atol=1e-12)


def test_6dof_gimbal_lock_is_an_error_not_a_nan():
    rng = np.random.default_rng(15)
    p = _plant(vehicle_only(rng))
    with pytest.raises(PhysicsError, match="90 deg"):
        p.kinematics_jacobian([0, 0, 0, 0.1, math.pi / 2 - 1e-5, 0.0])
    zeta = np.array([0, 0, 0, 0.0, math.pi / 2 - 2e-3, 0.0])
    xi = np.array([0, 0, 0, 0, 1.0, 0])  # pitching up through 90 deg
    status = kernels.advance(1, zeta, xi, np.zeros(6), np.zeros((21, 6)), 1e-3, 10, p.packed, 1e6)
    assert status == 3


# --- energy -------------------------------------------------------------------------------


def _energy_run(plant, zeta, xi, seconds, h):
    tau, d = np.zeros(plant.dof), np.zeros((101, plant.dof))
    es = [plant.energy(zeta, xi)]
    for _ in range(int(round(seconds / h / 50))):
        assert kernels.advance(1, zeta, xi, tau, d, h, 50, plant.packed, 1e6) == 0
        es.append(plant.energy(zeta, xi))
    return np.array(es)


@pytest.mark.parametrize("dofs", ["4dof", "6dof"])
def test_energy_conserved_without_damping_and_dissipated_with_it(dofs):
    rng = np.random.default_rng(21 if dofs == "4dof" else 22)
    for _ in range(3):
        seed = int(rng.integers(0, 2**31))
        # no damping anywhere: added mass (vehicle + strip theory), restoring with r_g != r_b
        r = np.random.default_rng(seed)
        plant, _, _ = build(r, dofs, 3)
        t = plant.tree
        import dataclasses

        from uvms.model.plant import UVMS

        free_tree = dataclasses.replace(
            t, veh_lin_damp=t.veh_lin_damp * 0, veh_quad_damp=t.veh_quad_damp * 0,
            strip_coef=t.strip_coef * 0, joint_damp=t.joint_damp * 0,
            q_lower=None, q_upper=None,  # joint stops dissipate (tests/test_joint_stops.py)
        )  # fmt: skip
        free = UVMS(plant._pin_model, free_tree, plant.spec, plant.options)
        assert np.any(free.tree.inertia_a != 0) and np.any(free.tree.buoyancy != 0)
        zeta, xi = random_state(r, plant, 0.3)
        e = _energy_run(free, zeta.copy(), xi.copy(), 2.0, 5e-4)
        scale = np.abs(e).max() + 0.5 * xi @ free.mass_matrix(zeta) @ xi
        assert np.abs(e - e[0]).max() < 1e-6 * scale
        e = _energy_run(plant, zeta.copy(), xi.copy(), 2.0, 5e-4)
        assert np.all(np.diff(e) <= 1e-9 * scale)
        assert e[-1] < e[0]


# --- bad input -----------------------------------------------------------------------------


def _spec(arm=None, **veh):
    v = {"dofs": "6dof", "mass": 10.0, "inertia": np.eye(3).tolist(), "buoyancy": 98.1, **veh}
    d = {"name": "bad", "vehicle": v}
    if arm is not None:
        d["arm"] = arm
    return d


def test_bad_vehicle_inputs_are_named():
    from uvms.model.files import parse

    with pytest.raises(ConfigError, match="inertia must be positive definite"):
        parse(_spec(inertia=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]), "bad.toml")
    with pytest.raises(ConfigError, match="added_mass"):
        parse(_spec(added_mass=(-np.eye(6)).tolist()), "bad.toml")
    with pytest.raises(ConfigError, match="exactly one"):
        parse(_spec(displaced_volume=0.01), "bad.toml")
    with pytest.raises(ConfigError, match="bad.toml: vehicle.mss"):
        parse(_spec(mss=3), "bad.toml")


def test_massless_movable_joint_is_named_with_lock_as_the_fix():
    xml = (
        '<robot name="a"><link name="r"/><link name="rod"/>'
        '<link name="tip"><inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" '
        'iyy="0" iyz="0" izz="0"/></inertial></link>'
        '<joint name="push" type="prismatic"><parent link="r"/><child link="rod"/>'
        '<axis xyz="1 0 0"/><limit effort="1" lower="0" upper="1" velocity="1"/></joint>'
        '<joint name="t" type="fixed"><parent link="rod"/><child link="tip"/></joint></robot>'
    )
    spec = ModelFile.model_validate(_spec(arm={"urdf": "a.urdf"}))
    with pytest.raises(PhysicsError, match=r"'push' moves no mass.*lock = \[\"push\"\]"):
        from_spec(spec, urdf_text=xml, source="a.toml")
    locked = ModelFile.model_validate(_spec(arm={"urdf": "a.urdf", "lock": ["push"]}))
    assert from_spec(locked, urdf_text=xml).dof == 6


def test_bad_urdf_files_are_named(tmp_path):
    from uvms.model import load

    model = tmp_path / "m.toml"
    model.write_text(
        'name = "m"\n[vehicle]\ndofs = "4dof"\nmass = 10.0\n'
        "inertia = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\nbuoyancy = 98.1\n"
        '[arm]\nurdf = "arm.urdf"\n'
    )
    with pytest.raises(ConfigError, match=r"m.toml: arm.urdf = 'arm.urdf': cannot read"):
        load(model)
    (tmp_path / "arm.urdf").write_text("<robot name='a'><link name='x'></robot>")
    with pytest.raises(ConfigError, match=r"arm.urdf: not valid XML"):
        load(model)
    (tmp_path / "arm.urdf").write_text(
        "<robot name='a'><link name='x'/><joint name='j' type='revolute'><parent link='x'/>"
        "<child link='nowhere'/></joint></robot>"
    )
    with pytest.raises(ConfigError, match=r"arm.urdf: Pinocchio cannot parse"):
        load(model)


def test_floating_joint_in_arm_is_rejected():
    xml = (
        '<robot name="a"><link name="r"/><link name="b"><inertial><mass value="1"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
        '<joint name="float" type="floating"><parent link="r"/><child link="b"/></joint></robot>'
    )
    spec = ModelFile.model_validate(_spec(arm={"urdf": "a.urdf"}))
    with pytest.raises(ConfigError, match="'float'.*floating or planar"):
        from_spec(spec, urdf_text=xml, source="a.toml")
