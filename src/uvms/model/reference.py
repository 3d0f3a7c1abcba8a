"""Reference dynamics: Pinocchio for the rigid body, numpy for the water.

This is the slow, readable path. Pinocchio computes the rigid-body mass
matrix (CRBA), the rigid Coriolis/centripetal terms (``nle`` with gravity
zero), every body's twist, spatial bias acceleration J̇ξ and Jacobian. The
hydrodynamic and restoring terms are added on top body by body, exactly as
written in :mod:`uvms.model.kernels`; the compiled path is tested against
this one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .build import Tree, skew


def crf(V: np.ndarray) -> np.ndarray:
    """6×6 force cross-product matrix V ×* for V = [v; ω] (Pinocchio order)."""
    v, w = V[:3], V[3:]
    out = np.zeros((6, 6))
    out[:3, :3] = skew(w)
    out[3:, 3:] = skew(w)
    out[3:, :3] = skew(v)
    return out


def euler_to_quat(phi: float, theta: float, psi: float) -> np.ndarray:
    """Quaternion [x, y, z, w] of Rz(ψ) Ry(θ) Rx(φ)."""
    cf, sf = np.cos(phi / 2), np.sin(phi / 2)
    ct, st = np.cos(theta / 2), np.sin(theta / 2)
    cp, sp = np.cos(psi / 2), np.sin(psi / 2)
    return np.array(
        [
            sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp,
            cf * ct * cp + sf * st * sp,
        ]
    )


def to_pinocchio(tree: Tree, nq: int, zeta, xi=None):
    """(q, v) in Pinocchio's ordering from (ζ, ξ)."""
    zeta = np.asarray(zeta, dtype=float)
    q = np.empty(nq)
    if tree.vtype == 4:
        q[:5] = [zeta[0], zeta[1], np.cos(zeta[3]), np.sin(zeta[3]), zeta[2]]
        nvv = 4
    else:
        q[:3] = zeta[:3]
        q[3:7] = euler_to_quat(*zeta[3:6])
        nvv = 6
    for k, (iq, n) in enumerate(tree.pin_q):
        a = zeta[nvv + k]
        if n == 2:
            q[iq : iq + 2] = [np.cos(a), np.sin(a)]
        else:
            q[iq] = a
    if xi is None:
        return q
    return q, np.asarray(xi, dtype=float)[tree.vperm]


@dataclass(frozen=True)
class BodyState:
    """Per-body kinematics from Pinocchio, in body frames, ξ-ordered Jacobians."""

    R: np.ndarray  # (nb, 3, 3)
    pos: np.ndarray  # (nb, 3)
    V: np.ndarray  # (nb, 6)
    C: np.ndarray  # (nb, 6) J̇ξ
    J: np.ndarray  # (nb, 6, n)


def body_states(model, data, tree: Tree, zeta, xi) -> BodyState:
    """Twists, bias accelerations, Jacobians and poses of all bodies."""
    import pinocchio as pin  # loads on first use: start-up time of `import uvms.model`

    q, v = to_pinocchio(tree, model.nq, zeta, xi)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    nbody = tree.nb
    R = np.empty((nbody, 3, 3))
    pos = np.empty((nbody, 3))
    V = np.empty((nbody, 6))
    C = np.empty((nbody, 6))
    J = np.empty((nbody, 6, tree.n))
    local = pin.ReferenceFrame.LOCAL
    for b, jid in enumerate(tree.pin_joint.tolist()):
        R[b] = data.oMi[jid].rotation
        pos[b] = data.oMi[jid].translation
        V[b] = data.v[jid].vector
        C[b] = data.a[jid].vector
        J[b][:, tree.vperm] = pin.getJointJacobian(model, data, jid, local)
    return BodyState(R, pos, V, C, J)


def mass_and_force(model, data, tree: Tree, zeta, xi):
    """M(ζ) (n×n) and f = −(b + D + g) (n,) in ξ order, the reference way."""
    import pinocchio as pin  # loads on first use: start-up time of `import uvms.model`

    q, v = to_pinocchio(tree, model.nq, zeta, xi)
    m_rb = pin.crba(model, data, q)
    m_rb = np.triu(m_rb) + np.triu(m_rb, 1).T
    nle = pin.nle(model, data, q, v)  # gravity is zero in the model: C(ξ)ξ only
    n = tree.n
    M = np.empty((n, n))
    M[np.ix_(tree.vperm, tree.vperm)] = m_rb
    M += np.diag(tree.armature)
    f = np.empty(n)
    f[tree.vperm] = -nle
    bs = body_states(model, data, tree, zeta, xi)
    Vr_all = np.empty((tree.nb, 6))
    wrenches = np.zeros((tree.nb, 6))
    e3 = np.array([0.0, 0.0, 1.0])
    for b in range(tree.nb):
        Jb = bs.J[b]
        Ia = tree.inertia_a[b]
        vc = bs.R[b].T @ tree.current
        Vr = bs.V[b] - np.concatenate([vc, np.zeros(3)])
        Vr_all[b] = Vr
        acc = bs.C[b] + np.concatenate([np.cross(bs.V[b][3:], vc), np.zeros(3)])
        M += Jb.T @ Ia @ Jb
        wrench = Ia @ acc + crf(Vr) @ Ia @ Vr
        fw = bs.R[b].T @ (tree.weight[b] * e3)
        fb = bs.R[b].T @ (-tree.buoyancy[b] * e3)
        wrench -= np.concatenate([fw, np.cross(tree.cg[b], fw)])
        wrench -= np.concatenate([fb, np.cross(tree.cb[b], fb)])
        wrenches[b] = wrench
    for b, p, d, k in zip(tree.strip_body, tree.strip_pts, tree.strip_dir, tree.strip_coef,
                          strict=True):  # fmt: skip
        Vr = Vr_all[b]
        vp = Vr[:3] + np.cross(Vr[3:], p)
        vperp = vp - (vp @ d) * d
        drag = k * np.linalg.norm(vperp) * vperp
        wrenches[b] += np.concatenate([drag, np.cross(p, drag)])
    for b in range(tree.nb):
        f -= bs.J[b].T @ wrenches[b]
    axes = [0, 1, 2, 3, 4, 5] if tree.vtype == 6 else [0, 1, 2, 5]
    nu_r = Vr_all[0][axes]
    D = tree.veh_lin_damp[np.ix_(axes, axes)]
    f[: len(axes)] -= D @ nu_r + tree.veh_quad_damp[axes] * np.abs(nu_r) * nu_r
    nvv = len(axes)
    f[nvv:] -= tree.joint_damp[nvv:] * np.asarray(xi, dtype=float)[nvv:]
    return M, f
