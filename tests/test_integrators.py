"""The plant integrators converge at the order they promise; ROS2 on the stiff wrist."""

import numpy as np
import pytest

from uvms.model import kernels, load, paper_uvms
from uvms.sim.simulator import INTEGRATORS, _reference_advance

ROS2 = INTEGRATORS["ros2_implicit_damping"]


def _run(p, method, h, seconds=0.4):
    zeta = np.array([0.0, 0.0, 0.0, 0.2, 0.3, -0.4, 0.9, 0.2, 0.0])
    xi = np.array([0.3, -0.2, 0.1, 0.4, 0.5, -0.6, 0.8, 1.0, 2.0])
    tau = np.array([30.0, -20.0, 10.0, 5.0, 1.0, 2.0, -1.0, 0.3, 0.01])
    d = np.zeros((3, 9))
    for _ in range(int(round(seconds / h))):
        assert kernels.advance(method, zeta, xi, tau, d, h, 1, p.packed, 1e9) == 0
    return np.concatenate([zeta, xi])


@pytest.mark.parametrize(("name", "order", "hs"), [
    ("semi_implicit_euler", 1, (4e-3, 2e-3, 1e-3)),
    ("rk4", 4, (2e-3, 1e-3, 5e-4)),
    ("ros2_implicit_damping", 2, (4e-3, 2e-3, 1e-3)),
])  # fmt: skip
def test_convergence_order(name, order, hs):
    p = paper_uvms()
    method = INTEGRATORS[name]
    truth = _run(p, 1, 1.25e-4)
    errs = [np.linalg.norm(_run(p, method, h) - truth) for h in hs]
    ratios = [errs[i] / errs[i + 1] for i in range(len(errs) - 1)]
    observed = np.log2(ratios)
    assert np.all(np.abs(observed - order) < 0.35), (errs, observed)


def test_substeps_equal_smaller_steps():
    p = paper_uvms()
    z1, x1 = np.zeros(9), np.full(9, 0.1)
    z2, x2 = z1.copy(), x1.copy()
    tau = np.ones(9)
    d = np.zeros((5, 9))
    kernels.advance(1, z1, x1, tau, d, 1e-3, 2, p.packed, 1e9)
    for _ in range(2):
        kernels.advance(1, z2, x2, tau, d[:3], 1e-3, 1, p.packed, 1e9)
    np.testing.assert_array_equal(z1, z2)
    np.testing.assert_array_equal(x1, x2)


# --- the stiff Alpha 5 wrist (issue 19) ------------------------------------


def _still_water_rov():
    """BlueROV2 + Alpha 5 in still water without weight or buoyancy, no joint stops:
    M ξ̇ + C(ξ)ξ + D(ξ)ξ = τ, linear damping D_l on the vehicle, D_j on the joints."""
    return load("bluerov2-heavy-alpha5", restoring=False, arm={"position_limits": False})


def _linear_damping(p):
    """D = diag(D_l (vehicle, body frame), D_j): the damping of the linearised plant."""
    D = np.diag(np.asarray(p.tree.joint_damp, float))
    D[:6, :6] = np.asarray(p.tree.veh_lin_damp, float).reshape(6, 6)
    np.testing.assert_array_equal(D, D.T)
    return D


def _ready():
    z = np.zeros(10)
    z[6:] = [np.pi, 0.8, 1.0, np.pi]
    return z


def _linear_exact(M, D, z0, x0, tau, t):
    """Exact (ζ(t), ξ(t)) of M ζ̈ + D ζ̇ = τ (constant M and D), by the modes of the
    pencil (D, M): with L Lᵀ = M, L⁻¹ D L⁻ᵀ = Q Λ Qᵀ, Φ = L⁻ᵀ Q, ξ = Φ η and
    η̇_i = −λ_i η_i + u_i (u = Φᵀ τ): η_i = η*_i + (η_i(0) − η*_i) e^{−λ_i t}, or
    η_i(0) + u_i t where λ_i = 0 (undamped sway, roll, yaw)."""
    L = np.linalg.cholesky(M)
    Li = np.linalg.inv(L)
    lam, Q = np.linalg.eigh(Li @ D @ Li.T)
    Phi = Li.T @ Q
    u, eta0 = Phi.T @ tau, np.linalg.solve(Phi, x0)
    eta, ieta = np.empty(10), np.empty(10)
    for i in range(10):
        if lam[i] < 1e-9:
            eta[i], ieta[i] = eta0[i] + u[i] * t, eta0[i] * t + 0.5 * u[i] * t * t
        else:
            e, star = np.exp(-lam[i] * t), u[i] / lam[i]
            eta[i] = star + (eta0[i] - star) * e
            ieta[i] = star * t + (eta0[i] - star) * (1 - e) / lam[i]
    return z0 + Phi @ ieta, Phi @ eta


@pytest.mark.parametrize("h", [1e-3, 1e-2])
def test_ros2_on_the_damped_arm_matches_the_closed_form(h):
    """Tiny velocities (Coriolis, quadratic drag ∝ ξ² and the change of M(ζ) vanish): the
    plant is the linear M ζ̈ + D ζ̇ = τ, with the wrist mode at −2,500 1/s. ROS2 follows the
    exact solution at h = 1 ms and, at h = 10 ms (h·2,500 = 25, nine times RK4's stability
    limit), still gets the quasi-steady wrist velocity and every position right."""
    p = _still_water_rov()
    z0 = _ready()
    x0 = np.zeros(10)
    x0[9] = 1e-6  # rad/s on the wrist: decays in 0.4 ms
    tau = np.zeros(10)
    tau[:3] = [1e-6, -1e-6, 2e-6]  # N
    tau[6:] = [2e-8, -1e-8, 1e-8, 3e-9]  # N m
    M = p.mass_matrix(z0)
    D = _linear_damping(p)
    assert np.max(np.linalg.eigvals(np.linalg.solve(M, D)).real) > 2400.0
    z, x = z0.copy(), x0.copy()
    d = np.zeros((3, 10))
    t_end = 0.2
    for _ in range(int(round(t_end / h))):
        assert kernels.advance(ROS2, z, x, tau, d, h, 1, p.packed, 1e9) == 0
    ze, xe = _linear_exact(M, D, z0, x0, tau, t_end)
    scale_x, scale_z = np.abs(xe).max(), np.abs(ze - z0).max()
    tol = 2e-3 if h == 1e-3 else 5e-2
    assert np.abs(x - xe).max() < tol * scale_x, (x - xe) / scale_x
    assert np.abs(z - ze).max() < tol * scale_z, (z - ze) / scale_z
    assert abs(x[9] - xe[9]) < tol * abs(xe[9])  # the wrist, slaved to its damping


def test_ros2_is_stable_far_beyond_the_explicit_limit():
    """The wrist spun at 1 rad/s, h = 10 ms: ROS2 damps it (its R(z) → 0 as z → −∞: L-stable)
    and moves the wrist by the exact ∫ξ dt = ξ₀/λ; RK4 at the same h blows up."""
    p = _still_water_rov()
    z0 = _ready()
    x0 = np.zeros(10)
    x0[9] = 1.0
    tau, d = np.zeros(10), np.zeros((3, 10))
    z, x = z0.copy(), x0.copy()
    peak = []
    for _ in range(50):
        assert kernels.advance(ROS2, z, x, tau, d, 1e-2, 1, p.packed, 1e9) == 0
        peak.append(abs(x[9]))
    # one step: ROS2's R(−25) = (1 + 25(2γ − 1))/(1 + 25γ)² = 0.032; then the wrist is
    # slaved to the slow motion its spin gave the rest of the arm (micro-rad/s)
    assert 0.02 < peak[0] < 0.05 and max(peak[4:]) < 1e-5 and np.abs(x).max() < 1e-3
    M = p.mass_matrix(z0)
    ze, _ = _linear_exact(M, _linear_damping(p), z0, x0, tau, 0.5)
    assert abs((z[9] - z0[9]) - (ze[9] - z0[9])) < 0.05 * abs(ze[9] - z0[9])
    zr, xr = z0.copy(), x0.copy()
    status = kernels.advance(INTEGRATORS["rk4"], zr, xr, tau, d, 1e-2, 1, p.packed, 1e4)
    for _ in range(20):
        if status != 0:
            break
        status = kernels.advance(INTEGRATORS["rk4"], zr, xr, tau, d, 1e-2, 1, p.packed, 1e4)
    assert status in (1, 2)  # non-finite or runaway


def test_ros2_compiled_equals_the_pinocchio_twin():
    """The kernel step and the Python step on Pinocchio dynamics (:func:`_reference_advance`)
    agree, with water, gravity and the current, and with a joint resting on its stop."""
    p = load("bluerov2-heavy-alpha5", current=[-0.2, 0.0, 0.0])
    z = _ready()
    z[8] = 0.0  # axis_c on its lower stop, at rest: held within the step
    x = np.array([0.1, -0.05, 0.02, 0.03, -0.02, 0.05, 0.2, -0.3, 0.0, 0.5])
    tau = np.array([5.0, -2.0, 3.0, 0.2, -0.1, 0.3, 0.5, -0.8, -1.0, 0.01])
    d = np.zeros((5, 10))
    zc, xc = z.copy(), x.copy()
    assert kernels.advance(ROS2, zc, xc, tau, d, 5e-3, 2, p.packed, 1e9) == 0
    zp, xp = z.copy(), x.copy()
    assert _reference_advance(p, ROS2, zp, xp, tau, d, 5e-3, 2) == 0
    assert zc[8] == 0.0 and xc[8] == 0.0  # held on the stop
    np.testing.assert_allclose(zc, zp, rtol=0, atol=1e-10)
    np.testing.assert_allclose(xc, xp, rtol=0, atol=1e-8)


def test_ros2_holds_a_resting_joint_without_an_o_h_error():
    """A joint pushed onto its stop: with the joint held within the step the vehicle's and
    the other joints' motion converges at second order (h = 0.8, 0.4, 0.2 ms, inside RK4's
    stability limit of 1.1 ms, against ROS2 at 25 µs);
    RK4, which sees the stop only as one impulse per step, converges at first order."""
    p = load("bluerov2-heavy-alpha5", current=[-0.2, 0.0, 0.0])
    tau = np.zeros(10)
    tau[8] = -2.0  # N m: axis_c pressed onto its lower stop
    z0 = _ready()
    z0[8] = 0.0

    def run(method, h):
        z, x = z0.copy(), np.zeros(10)
        d = np.zeros((3, 10))
        for _ in range(int(round(0.2 / h))):
            assert kernels.advance(method, z, x, tau, d, h, 1, p.packed, 1e9) == 0
        assert z[8] == 0.0
        return np.concatenate([z, x])

    hs = (8e-4, 4e-4, 2e-4)
    truth = run(ROS2, 2.5e-5)
    for name, order in (("ros2_implicit_damping", 2), ("rk4", 1)):
        m = INTEGRATORS[name]
        errs = [np.linalg.norm(run(m, h) - truth) for h in hs]
        observed = np.log2([errs[0] / errs[1], errs[1] / errs[2]])
        assert np.all(np.abs(observed - order) < 0.4), (name, errs, observed)
