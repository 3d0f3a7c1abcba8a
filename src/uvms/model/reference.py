"""Reference dynamics: Pinocchio for the rigid body, numpy for the water.

This is the slow, readable path. Pinocchio computes the rigid-body mass
matrix (CRBA), the rigid Coriolis/centripetal terms (RNEA with zero
acceleration), every body's twist, spatial bias acceleration J̇ξ and Jacobian.
The hydrodynamic terms are added on top body by body, exactly as written in
:mod:`uvms.model.kernels`; the compiled path is tested against this one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .build import V_PERM, ChainArrays, skew


def crf(V: np.ndarray) -> np.ndarray:
    """6×6 force cross-product matrix V ×* for V = [v; ω] (Pinocchio order)."""
    v, w = V[:3], V[3:]
    out = np.zeros((6, 6))
    out[:3, :3] = skew(w)
    out[3:, 3:] = skew(w)
    out[3:, :3] = skew(v)
    return out


def to_pinocchio(zeta: np.ndarray, xi: np.ndarray | None = None):
    """(q, v) in Pinocchio's ordering from (ζ, ξ)."""
    q = np.array(
        [zeta[0], zeta[1], np.cos(zeta[3]), np.sin(zeta[3]), zeta[2], *zeta[4:9]], dtype=float
    )
    if xi is None:
        return q
    return q, np.asarray(xi, dtype=float)[V_PERM]


def _from_pin_matrix(m_pin: np.ndarray) -> np.ndarray:
    out = np.empty_like(m_pin)
    out[np.ix_(V_PERM, V_PERM)] = m_pin
    return out


def _from_pin_vector(v_pin: np.ndarray) -> np.ndarray:
    out = np.empty_like(v_pin)
    out[V_PERM] = v_pin
    return out


@dataclass(frozen=True)
class BodyState:
    """Per-body kinematics from Pinocchio, in body frames, ξ-ordered Jacobians."""

    R: np.ndarray  # (6, 3, 3)
    pos: np.ndarray  # (6, 3)
    V: np.ndarray  # (6, 6)
    C: np.ndarray  # (6, 6) J̇ξ
    J: np.ndarray  # (6, 6, 9)


def body_states(model, data, frame_ids, zeta, xi) -> BodyState:
    """Twists, bias accelerations, Jacobians and poses of the six bodies."""
    import pinocchio as pin

    q, v = to_pinocchio(zeta, xi)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    n = len(frame_ids)
    R = np.empty((n, 3, 3))
    pos = np.empty((n, 3))
    V = np.empty((n, 6))
    C = np.empty((n, 6))
    J = np.empty((n, 6, 9))
    local = pin.ReferenceFrame.LOCAL
    for b, fid in enumerate(frame_ids):
        R[b] = data.oMf[fid].rotation
        pos[b] = data.oMf[fid].translation
        V[b] = pin.getFrameVelocity(model, data, fid, local).vector
        C[b] = pin.getFrameAcceleration(model, data, fid, local).vector
        jp = pin.getFrameJacobian(model, data, fid, local)
        J[b][:, V_PERM] = jp
    return BodyState(R, pos, V, C, J)


def mass_and_force(model, data, frame_ids, ch: ChainArrays, zeta, xi):
    """M(ζ) (9×9) and f = −(b + D + g) (9,) in ξ order, the reference way."""
    import pinocchio as pin

    q, v = to_pinocchio(zeta, xi)
    m_rb = pin.crba(model, data, q)
    m_rb = np.triu(m_rb) + np.triu(m_rb, 1).T
    nle = pin.nle(model, data, q, v)  # gravity is zero in the model: C(ξ)ξ only
    M = _from_pin_matrix(m_rb)
    M[4:, 4:] += np.diag(ch.armature)
    f = -_from_pin_vector(nle)
    bs = body_states(model, data, frame_ids, zeta, xi)
    for b in range(6):
        Jb = bs.J[b]
        Ia = ch.inertia_a[b]
        vc = bs.R[b].T @ ch.current
        Vr = bs.V[b] - np.concatenate([vc, np.zeros(3)])
        acc = bs.C[b] + np.concatenate([np.cross(bs.V[b][3:], vc), np.zeros(3)])
        M += Jb.T @ Ia @ Jb
        wrench = Ia @ acc + crf(Vr) @ Ia @ Vr
        force = bs.R[b].T @ np.array([0.0, 0.0, -ch.net_buoyancy[b]])
        wrench -= np.concatenate([force, np.cross(ch.cg[b], force)])
        if b > 0:
            d = ch.link_dir[b - 1]
            for p, k in zip(ch.strip_pts[b - 1], ch.strip_coef[b - 1], strict=True):
                vp = Vr[:3] + np.cross(Vr[3:], p)
                vperp = vp - (vp @ d) * d
                drag = k * np.linalg.norm(vperp) * vperp
                wrench += np.concatenate([drag, np.cross(p, drag)])
        f -= Jb.T @ wrench
    c, s = np.cos(zeta[3]), np.sin(zeta[3])
    cur_body = np.array(
        [c * ch.current[0] + s * ch.current[1], -s * ch.current[0] + c * ch.current[1],
         ch.current[2], 0.0]
    )  # fmt: skip
    nu_r = np.asarray(xi[:4], dtype=float) - cur_body
    f[:4] -= (ch.veh_lin_damp + ch.veh_quad_damp * np.abs(nu_r)) * nu_r
    f[4:] -= ch.joint_damp * np.asarray(xi[4:], dtype=float)
    return M, f
