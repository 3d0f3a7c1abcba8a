"""Geometry of the UVMS and its Pinocchio model.

Arm arrangement (the paper shows it only in Fig. 1; this is our documented
choice, a common layout for a 5-DOF underwater arm):

=====  ======================  ======================  ====================
joint  axis (in its own frame)  position in parent      link i extends along
=====  ======================  ======================  ====================
q1     z (vehicle down: yaw)   mount (0.7, 0, 0.45) m  +z, 0.172 m
q2     y (shoulder pitch)      (0, 0, 0.172)           +x, 0.33 m
q3     y (elbow pitch)         (0.33, 0, 0)            +x, 0.33 m
q4     y (wrist pitch)         (0.33, 0, 0)            +x, 0.242 m
q5     x (wrist roll)          (0.242, 0, 0)           +x, 0.121 m
=====  ======================  ======================  ====================

The end effector is the tip of link 5, (0.121, 0, 0) in joint 5's frame. At
q = 0 the arm hangs 0.172 m below the mount and points straight forward.
Positive q2 pitches the arm nose-up in the body's (x, z) plane.

Pinocchio joint order is planar (x, y, ψ, body-frame velocity) → prismatic z
→ q1..q5, so Pinocchio's ``v`` is ``[u, v, r, w, q̇1..q̇5]``; :data:`V_PERM`
maps between it and the paper's ξ = [u, v, w, r, q̇1..q̇5].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PhysicsError
from .params import GRAVITY, UVMSParams

#: ξ index for each Pinocchio velocity index: v_pin = ξ[V_PERM].
V_PERM = np.array([0, 1, 3, 2, 4, 5, 6, 7, 8])

_JOINT_AXES = np.array(
    [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]
)
_LINK_DIRS = np.array(
    [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
)


@dataclass(frozen=True)
class ChainArrays:
    """Flat arrays describing the 6-body chain (vehicle + 5 links).

    Body 0 is the vehicle, body i = 1..5 is link i whose frame is joint i's
    frame. Spatial quantities are in Pinocchio's [linear; angular] order,
    expressed in the body frame, about the body-frame origin.

    Attributes
    ----------
    joint_pos : (5, 3) m, joint i's origin in its parent's frame.
    joint_axis : (5, 3) unit axis of joint i in its own frame.
    link_dir : (5, 3) unit direction along which link i extends.
    inertia_rb : (6, 6, 6) rigid spatial inertias.
    inertia_a : (6, 6, 6) added-mass spatial inertias (zero without hydrodynamics).
    strip_pts : (5, S, 3) m, strip-theory points on each link.
    strip_coef : (5, S) ½ρC_d·D·ds of each strip, kg/m (drag = coef·|v⊥|v⊥).
    veh_lin_damp, veh_quad_damp : (4,) vehicle damping on [u, v, w, r].
    joint_damp : (5,) N·m·s/rad.
    armature : (5,) kg·m², reflected drive inertia on the joint diagonal of M.
    net_buoyancy : (6,) N, buoyancy minus weight of each body, acting at its
        centre of gravity (buoyancy and weight act at one point).
    cg : (6, 3) m, centre of gravity of each body in its frame.
    ee_offset : (3,) m, end effector in link 5's frame.
    current : (3,) m/s, NED.
    """

    joint_pos: np.ndarray
    joint_axis: np.ndarray
    link_dir: np.ndarray
    inertia_rb: np.ndarray
    inertia_a: np.ndarray
    strip_pts: np.ndarray
    strip_coef: np.ndarray
    veh_lin_damp: np.ndarray
    veh_quad_damp: np.ndarray
    joint_damp: np.ndarray
    armature: np.ndarray
    net_buoyancy: np.ndarray
    cg: np.ndarray
    ee_offset: np.ndarray
    current: np.ndarray


def skew(a: np.ndarray) -> np.ndarray:
    """S(a), with S(a) b = a × b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def spatial_inertia(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """6×6 rigid spatial inertia [lin; ang] about the frame origin."""
    c = skew(com)
    out = np.zeros((6, 6))
    out[:3, :3] = mass * np.eye(3)
    out[:3, 3:] = -mass * c
    out[3:, :3] = mass * c
    out[3:, 3:] = inertia_com - mass * c @ c
    return out


def strip_added_inertia(direction: np.ndarray, length: float, per_length: float) -> np.ndarray:
    """Added-mass spatial inertia of a slender cylinder by strip theory.

    Each strip ds at p = s·direction adds the transverse added mass
    ``per_length·ds·(I − d dᵀ)``; its spatial inertia is
    ``[I, −S(p)]ᵀ A [I, −S(p)]``. The integrand is quadratic in s, so a
    3-point Gauss rule is exact.
    """
    d = direction / np.linalg.norm(direction)
    a_t = per_length * (np.eye(3) - np.outer(d, d))
    x, w = np.polynomial.legendre.leggauss(3)
    out = np.zeros((6, 6))
    for xi, wi in zip(x, w, strict=True):
        s = 0.5 * length * (xi + 1.0)
        b = np.hstack([np.eye(3), -skew(s * d)])
        out += 0.5 * length * wi * b.T @ a_t @ b
    return out


def link_inertia_com(i: int, mass: float, length: float, radius: float) -> np.ndarray:
    """Inertia of link i (a solid cylinder along its direction) about its centre, kg·m²."""
    d = _LINK_DIRS[i]
    axial = 0.5 * mass * radius**2
    trans = mass * (3 * radius**2 + length**2) / 12.0
    return trans * (np.eye(3) - np.outer(d, d)) + axial * np.outer(d, d)


def chain_arrays(p: UVMSParams) -> ChainArrays:
    """Derive the flat chain description from the parameters.

    Raises :class:`~uvms.errors.PhysicsError` if the derived inertias are not
    finite (absurdly large inputs).
    """
    with np.errstate(over="ignore", invalid="ignore"):
        return _chain_arrays(p)


def _chain_arrays(p: UVMSParams) -> ChainArrays:
    veh, arm = p.vehicle, p.arm
    lengths = np.array(arm.lengths)
    masses = np.array(arm.masses)
    radii = 0.5 * np.array(arm.diameters)
    joint_pos = np.zeros((5, 3))
    joint_pos[0] = arm.mount
    for i in range(1, 5):
        joint_pos[i] = lengths[i - 1] * _LINK_DIRS[i - 1]

    inertia_rb = np.zeros((6, 6, 6))
    inertia_a = np.zeros((6, 6, 6))
    cg = np.zeros((6, 3))
    inertia_rb[0] = spatial_inertia(veh.mass, np.zeros(3), np.diag(veh.rigid_inertia))
    rho = p.water_density
    hydro = p.hydrodynamics
    if hydro:
        ma = np.array(veh.added_mass)
        inertia_a[0] = np.diag([ma[0], ma[1], ma[2], 0.0, 0.0, ma[3]])
    for i in range(5):
        d = _LINK_DIRS[i]
        length, m, r = lengths[i], masses[i], radii[i]
        cg[i + 1] = 0.5 * length * d
        inertia_rb[i + 1] = spatial_inertia(m, cg[i + 1], link_inertia_com(i, m, length, r))
        if hydro:
            per_len = arm.added_mass_coefficient * rho * np.pi * r**2
            inertia_a[i + 1] = strip_added_inertia(d, length, per_len)

    ns = arm.strips
    x, w = np.polynomial.legendre.leggauss(ns)
    strip_pts = np.zeros((5, ns, 3))
    strip_coef = np.zeros((5, ns))
    for i in range(5):
        s = 0.5 * lengths[i] * (x + 1.0)
        strip_pts[i] = s[:, None] * _LINK_DIRS[i][None, :]
        if hydro:
            ds = 0.5 * lengths[i] * w
            strip_coef[i] = 0.5 * rho * arm.drag_coefficient * 2.0 * radii[i] * ds

    zeros4, zeros5 = np.zeros(4), np.zeros(5)
    on_restoring = hydro and p.restoring
    net_b = np.zeros(6)
    if on_restoring:
        net_b[0] = veh.net_buoyancy
        net_b[1:] = arm.net_buoyancy
    for name, arr in (("rigid inertia", inertia_rb), ("added mass", inertia_a),
                      ("drag", strip_coef)):  # fmt: skip
        if not np.all(np.isfinite(arr)):
            raise PhysicsError(
                f"the plant's {name} is not finite: a mass, length, diameter or density is "
                "too large to compute with; use physical values"
            )
    return ChainArrays(
        joint_pos=joint_pos,
        joint_axis=_JOINT_AXES.copy(),
        link_dir=_LINK_DIRS.copy(),
        inertia_rb=inertia_rb,
        inertia_a=inertia_a,
        strip_pts=strip_pts,
        strip_coef=strip_coef,
        veh_lin_damp=np.array(veh.linear_damping) if hydro else zeros4,
        veh_quad_damp=np.array(veh.quadratic_damping) if hydro else zeros4,
        joint_damp=np.array(arm.joint_damping) if hydro else zeros5,
        armature=np.array(arm.armature, dtype=float),
        net_buoyancy=net_b,
        cg=cg,
        ee_offset=lengths[4] * _LINK_DIRS[4],
        current=np.array(p.current, dtype=float) if hydro else np.zeros(3),
    )


def pinocchio_model(p: UVMSParams):
    """Build the rigid-body Pinocchio model of the UVMS.

    Gravity is set to zero: weight and buoyancy are applied together as net
    forces (see :class:`ChainArrays`), so that a neutral body feels nothing.

    Returns
    -------
    model : pinocchio.Model, nq = 10 ([x, y, cos ψ, sin ψ, z, q1..q5]), nv = 9.
    ee_frame : int, id of the end-effector frame.
    """
    import pinocchio as pin

    ch = chain_arrays(p)
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    planar = model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "vehicle_planar")
    heave = model.addJoint(planar, pin.JointModelPZ(), pin.SE3.Identity(), "vehicle_heave")
    veh_i = ch.inertia_rb[0]
    model.appendBodyToJoint(
        heave, pin.Inertia(veh_i[0, 0], np.zeros(3), veh_i[3:, 3:].copy()), pin.SE3.Identity()
    )
    model.addFrame(pin.Frame("vehicle", heave, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    parent = heave
    joint_models = [pin.JointModelRZ, pin.JointModelRY, pin.JointModelRY, pin.JointModelRY]
    joint_models.append(pin.JointModelRX)
    for i in range(5):
        placement = pin.SE3(np.eye(3), ch.joint_pos[i].copy())
        jid = model.addJoint(parent, joint_models[i](), placement, f"q{i + 1}")
        m = p.arm.masses[i]
        com = ch.cg[i + 1].copy()
        i_com = link_inertia_com(i, m, p.arm.lengths[i], 0.5 * p.arm.diameters[i])
        model.appendBodyToJoint(jid, pin.Inertia(m, com, i_com), pin.SE3.Identity())
        model.addFrame(pin.Frame(f"link{i + 1}", jid, 0, pin.SE3.Identity(), pin.FrameType.BODY))
        parent = jid
    ee = model.addFrame(
        pin.Frame(
            "end_effector",
            parent,
            0,
            pin.SE3(np.eye(3), ch.ee_offset.copy()),
            pin.FrameType.OP_FRAME,
        )
    )
    return model, ee


__all__ = ["ChainArrays", "chain_arrays", "pinocchio_model", "V_PERM", "GRAVITY"]
