"""Compiled (numba) dynamics of any UVMS tree: the fast path.

The same physics as :mod:`uvms.model.reference` (Pinocchio plus explicit
hydrodynamics), written as one recursive pass over the bodies (vehicle =
body 0, then one body per movable arm joint, parents first), for a 4- or
6-DOF vehicle and any number of joints. ``tests/test_model_generic.py``
holds it to Pinocchio and to the reference path.

Per body i with body-frame twist V_i = [v; ω] = J_i ξ and velocity-product
acceleration c_i = J̇_i ξ, the generalized equations are

.. math::

    M(ζ) = Σ_i J_iᵀ (I_RB,i + I_A,i) J_i + diag(armature)

    b(ζ, ξ) = Σ_i J_iᵀ [ I_RB,i c_i + V_i ×* I_RB,i V_i
                        + I_A,i (c_i + [ω_i × v_c,i; 0]) + V_r,i ×* I_A,i V_r,i
                        − w_g,i − w_b,i + w_strip,i ]

with V_r,i = V_i − [v_c,i; 0] the twist relative to the current v_c,i (in
body i's frame), i.e. Fossen's M_A ν̇_r + C_A(ν_r) ν_r for a constant
irrotational current; w_g, w_b the weight at the CG and the buoyancy at the
CB, w_strip the strip-theory drag on the links. With the vehicle damping
D(ν_r)ν_r = D_l ν_r + D_q |ν_r| ν_r and joint damping,

    M(ζ) ξ̇ = τ + τ_ext − b − D(ζ, ξ)            (Eq. 1, g inside b)

:func:`_mass_and_bias` forms M and f this way (the model-based controllers,
the joint stops, ``UVMS.mass_and_force_fast``); the plant steps solve the same
equation without Jacobians or M by the articulated-body algorithm
(:func:`_aba`), with the bracketed wrench of each body (:func:`_wrenches`)
as its bias. The parameter tuple ``P`` is produced by :func:`pack`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# Fast-math without the no-NaN/no-Inf assumptions, so non-finite states are still caught.
_FM = {"contract", "arcp", "nsz", "reassoc"}
#: |cos θ| below which the ZYX Euler angles of a 6-DOF vehicle are declared singular.
GIMBAL_COS = 1e-3


_INT_FIELDS = ("parent", "jtype", "dof", "ncol", "strip_body")
_FLOAT_FIELDS = (
    "plc_R", "plc_p", "axis", "inertia_rb", "inertia_a", "inertia_tot", "weight", "buoyancy",
    "cg", "cb", "strip_pts", "strip_dir", "strip_coef", "veh_lin_damp", "veh_quad_damp",
    "joint_damp", "armature", "current", "ee_offset", "inertia_chol", "q_lower", "q_upper",
)  # fmt: skip
_HEAD = 5  # vtype, n, nb, ee_body, n_strips


def _inertia_factors(inertia):
    """Per body the upper-triangular U with I = Uᵀ U (packed row-wise, 21 numbers), or NaN.

    M = Σ Jᵀ I J = Σ (U J)ᵀ (U J) costs 21 rather than 36 multiply-adds per
    Jacobian column; a body whose I is not positive definite (NaN row) takes
    the dense product instead.
    """
    out = np.full((len(inertia), 21), np.nan)
    iu = np.triu_indices(6)
    for b, mat in enumerate(inertia):
        sym = 0.5 * (mat + mat.T)
        try:
            low = np.linalg.cholesky(sym)
        except np.linalg.LinAlgError:
            continue
        if np.allclose(sym, mat, rtol=0, atol=1e-12 * max(1.0, np.abs(mat).max())):
            out[b] = low.T[iu]
    return out


def pack(tree) -> tuple:
    """``(ibuf, fbuf)``: every kernel parameter in one int64 and one float64 array.

    Two flat buffers rather than a tuple of ~25 arrays: numba unboxes each
    array argument on every call from Python (~0.15 µs each), which would be
    a large part of a control step. ``ibuf`` starts with [vtype, n, nb,
    ee_body, n_strips], then the offsets of each field (ints into ``ibuf``,
    floats into ``fbuf``), then the int fields. The kernels index the buffers directly.
    """
    ints = [np.asarray(getattr(tree, k), dtype=np.int64).ravel() for k in _INT_FIELDS]
    # joint type + 10 where the joint frame is not rotated from its parent's (skips a 3x3 product)
    ident = np.all(np.asarray(tree.plc_R) == np.eye(3), axis=(1, 2))
    ints[1] = ints[1] + 10 * ident
    vals = {k: getattr(tree, k, None) for k in _FLOAT_FIELDS}
    vals["inertia_tot"] = tree.inertia_rb + tree.inertia_a
    vals["inertia_chol"] = _inertia_factors(vals["inertia_tot"])
    for key, inf in (("q_lower", -np.inf), ("q_upper", np.inf)):  # joint stops (issue 18)
        if vals[key] is None:
            vals[key] = np.full(tree.n, inf)
    floats = [np.asarray(vals[k], dtype=np.float64).ravel() for k in _FLOAT_FIELDS]
    n_off = len(ints) + len(floats)
    ioff, pos = [], _HEAD + n_off
    for a in ints:
        ioff.append(pos)
        pos += a.size
    foff, fpos = [], 0
    for a in floats:
        foff.append(fpos)
        fpos += a.size
    head = [tree.vtype, tree.n, tree.nb, tree.ee_body, len(tree.strip_coef)]
    ibuf = np.concatenate([np.array(head + ioff + foff, dtype=np.int64), *ints])
    fbuf = np.ascontiguousarray(np.concatenate(floats), dtype=np.float64)
    return ibuf, fbuf


@nb.njit(cache=True)
def make_work(n, nbody):
    """The kernels' work arrays for n DOFs and ``nbody`` bodies, allocated once per call chain.

    (R, pos, V, C, J, 3×3 pair, six 3-vectors, IJ, W, V_r, three 6-vectors,
    M, L, fourteen n-vectors, Jᵀ scratch, and for :func:`_aba` XE, IA, UA;
    entries are only ever appended, so the indices stay). The step functions unpack them once
    per step and pass them on as separate arrays, so a dynamics evaluation
    allocates nothing and makes no array views: each view costs two atomic
    reference-count updates, which were the largest single item in the
    profile (perf: ~16 % of the samples of an RK4 loop) before this change.
    """
    return (
        np.empty((nbody, 3, 3)), np.empty((nbody, 3)), np.empty((nbody, 6)),
        np.empty((nbody, 6)), np.zeros((nbody, 6, n)), np.empty((2, 3, 3)), np.empty((6, 3)),
        np.empty((n, 6)), np.empty((nbody, 6)), np.empty((nbody, 6)), np.empty((3, 6)),
        np.empty((n, n)), np.zeros((n, n)), np.empty((14, n)), np.empty((n, 6)),
        np.empty((nbody, 4, 3)), np.empty((nbody + 1, 6, 6)), np.empty((nbody, 3, 6)),
    )  # fmt: skip


@nb.njit(cache=True, fastmath=_FM)
def _cx(A, i, oa, B, j, ob, O, k):
    """O[k, :3] = A[i, oa:oa+3] × B[j, ob:ob+3] on 2-D arrays, without views.

    A view costs two atomic reference-count updates; at ~70 views per
    dynamics evaluation those were the largest single cost in the profile.
    """
    a0, a1, a2 = A[i, oa], A[i, oa + 1], A[i, oa + 2]
    b0, b1, b2 = B[j, ob], B[j, ob + 1], B[j, ob + 2]
    O[k, 0] = a1 * b2 - a2 * b1
    O[k, 1] = a2 * b0 - a0 * b2
    O[k, 2] = a0 * b1 - a1 * b0


@nb.njit(cache=True, fastmath=_FM)
def _crf2(A, i, H, hi, O, oi):
    """O[oi] = V ×* h for the twist V = A[i] = [v; ω] and momentum h = H[hi], without views."""
    v0, v1, v2 = A[i, 0], A[i, 1], A[i, 2]
    w0, w1, w2 = A[i, 3], A[i, 4], A[i, 5]
    h0, h1, h2, h3, h4, h5 = H[hi, 0], H[hi, 1], H[hi, 2], H[hi, 3], H[hi, 4], H[hi, 5]
    O[oi, 0] = w1 * h2 - w2 * h1
    O[oi, 1] = w2 * h0 - w0 * h2
    O[oi, 2] = w0 * h1 - w1 * h0
    O[oi, 3] = w1 * h5 - w2 * h4 + v1 * h2 - v2 * h1
    O[oi, 4] = w2 * h3 - w0 * h5 + v2 * h0 - v0 * h2
    O[oi, 5] = w0 * h4 - w1 * h3 + v0 * h1 - v1 * h0


@nb.njit(cache=True, fastmath=_FM)
def _axis_rot2(A, ia, q, out, k):
    """out[k] = rotation about the unit axis A[ia] by q (Rodrigues), without views."""
    c = math.cos(q)
    s = math.sin(q)
    x, y, z = A[ia, 0], A[ia, 1], A[ia, 2]
    t = 1.0 - c
    out[k, 0, 0] = c + x * x * t
    out[k, 0, 1] = x * y * t - z * s
    out[k, 0, 2] = x * z * t + y * s
    out[k, 1, 0] = y * x * t + z * s
    out[k, 1, 1] = c + y * y * t
    out[k, 1, 2] = y * z * t - x * s
    out[k, 2, 0] = z * x * t - y * s
    out[k, 2, 1] = z * y * t + x * s
    out[k, 2, 2] = c + z * z * t


@nb.njit(cache=True, fastmath=_FM)
def vehicle_rotation(vtype, zeta, R):
    """World-from-body rotation of the vehicle: Rz(ψ) (4-DOF) or Rz(ψ)Ry(θ)Rx(φ)."""
    if vtype == 6:
        cf, sf = math.cos(zeta[3]), math.sin(zeta[3])
        ct, st = math.cos(zeta[4]), math.sin(zeta[4])
        cp, sp = math.cos(zeta[5]), math.sin(zeta[5])
        R[0, 0] = cp * ct
        R[0, 1] = cp * st * sf - sp * cf
        R[0, 2] = cp * st * cf + sp * sf
        R[1, 0] = sp * ct
        R[1, 1] = sp * st * sf + cp * cf
        R[1, 2] = sp * st * cf - cp * sf
        R[2, 0] = -st
        R[2, 1] = ct * sf
        R[2, 2] = ct * cf
    else:
        cp, sp = math.cos(zeta[3]), math.sin(zeta[3])
        R[:, :] = 0.0
        R[0, 0] = cp
        R[0, 1] = -sp
        R[1, 0] = sp
        R[1, 1] = cp
        R[2, 2] = 1.0


@nb.njit(cache=True, fastmath=_FM)
def kinematics(zeta, xi, P, R, pos, V, C, J):
    """Poses, twists, velocity-product accelerations and Jacobians of all bodies.

    Outputs (filled in place): R (nb,3,3) world-from-body rotations; pos
    (nb,3) body origins in NED, m; V (nb,6) body twists [v; ω]; C (nb,6) J̇ξ
    in the body frame; J (nb,6,n) body Jacobians (columns ≥ ncol[b] unset).
    """
    w = make_work(zeta.shape[0], P[0][2])
    _kinematics(zeta, xi, P[0], P[1], R, pos, V, C, J, w[5], w[6])


# The inner kernels index the two flat buffers directly (offsets from the ibuf header):
# views would cost a reference count each, and a step takes only a few microseconds.
_IO = _HEAD  # int field offsets start here: parent, jtype, dof, ncol, strip_body
_FO = _HEAD + len(_INT_FIELDS)  # float field offsets, in _FLOAT_FIELDS order


@nb.njit(cache=True, fastmath=_FM)
def _root_kin(vtype, zeta, xi, R, pos, V, C):
    """Body 0 (the vehicle): R, position, twist [v; ω] = S₀ ξ_v and c₀ = 0."""
    vehicle_rotation(vtype, zeta, R[0])
    for a in range(3):
        pos[0, a] = zeta[a]
    V[0, :] = 0.0
    C[0, :] = 0.0
    if vtype == 6:
        for a in range(6):
            V[0, a] = xi[a]
    else:
        V[0, 0] = xi[0]
        V[0, 1] = xi[1]
        V[0, 2] = xi[2]
        V[0, 5] = xi[3]


@nb.njit(cache=True, fastmath=_FM, inline="always")
def _body_kin(b, zeta, xi, ib, fb, R, pos, V, C, E, ie, E2, v3):
    """Pose, twist and c_b = J̇_b ξ of body b ≥ 1 from its parent's.

    Also leaves the joint's parent-from-child rotation in ``E[ie, :3]``, its
    offset r (parent frame, m) in ``v3[0]`` and its unit axis (child frame)
    in ``v3[1]``. ``E2[1]`` is scratch (so ``E`` may be ``E2`` with ie = 0).
    """
    o_par, o_jt, o_dof = ib[_IO], ib[_IO + 1], ib[_IO + 2]
    o_R, o_p, o_ax = ib[_FO], ib[_FO + 1], ib[_FO + 2]
    p = ib[o_par + b]
    k = ib[o_dof + b]
    jtb = ib[o_jt + b]
    jt = jtb % 10
    q = zeta[k]
    qd = xi[k]
    for a in range(3):
        v3[1, a] = fb[o_ax + 3 * b + a]
    rb = o_R + 9 * b
    # parent-from-child rotation E and offset r
    if jtb == 11:
        _axis_rot2(v3, 1, q, E, ie)
        for a in range(3):
            v3[0, a] = fb[o_p + 3 * b + a]
    elif jt == 1:
        _axis_rot2(v3, 1, q, E2, 1)
        for a in range(3):
            for c in range(3):
                s = 0.0
                for d in range(3):
                    s += fb[rb + 3 * a + d] * E2[1, d, c]
                E[ie, a, c] = s
            v3[0, a] = fb[o_p + 3 * b + a]
    else:
        for a in range(3):
            s = 0.0
            for c in range(3):
                E[ie, a, c] = fb[rb + 3 * a + c]
                s += E[ie, a, c] * v3[1, c]
            v3[0, a] = fb[o_p + 3 * b + a] + s * q
    for a in range(3):
        s = 0.0
        for c in range(3):
            s += R[p, a, c] * v3[0, c]
        pos[b, a] = pos[p, a] + s
        for c in range(3):
            s2 = 0.0
            for d in range(3):
                s2 += R[p, a, d] * E[ie, d, c]
            R[b, a, c] = s2
    # twist: v_b = Eᵀ (v_p + ω_p × r) + [axis q̇ if prismatic], ω_b = Eᵀ ω_p + [axis q̇]
    _cx(V, p, 3, v3, 0, 0, v3, 2)
    for a in range(3):
        v3[4, a] = V[p, a] + v3[2, a]
    for a in range(3):
        sv = 0.0
        sw = 0.0
        for c in range(3):
            sv += E[ie, c, a] * v3[4, c]
            sw += E[ie, c, a] * V[p, 3 + c]
        V[b, a] = sv
        V[b, 3 + a] = sw
    # bias: c_b = X c_p + V_b ×m (s q̇)
    _cx(C, p, 3, v3, 0, 0, v3, 2)
    for a in range(3):
        v3[4, a] = C[p, a] + v3[2, a]
    for a in range(3):
        sv = 0.0
        sw = 0.0
        for c in range(3):
            sv += E[ie, c, a] * v3[4, c]
            sw += E[ie, c, a] * C[p, 3 + c]
        C[b, a] = sv
        C[b, 3 + a] = sw
    if jt == 1:
        # V ×m [0; a] = [v × a; ω × a] (V before adding the joint's own rate)
        _cx(V, b, 0, v3, 1, 0, v3, 2)
        _cx(V, b, 3, v3, 1, 0, v3, 3)
        for a in range(3):
            C[b, a] += v3[2, a] * qd
            C[b, 3 + a] += v3[3, a] * qd
            V[b, 3 + a] += v3[1, a] * qd
    else:
        # V ×m [a; 0] = [ω × a; 0]
        _cx(V, b, 3, v3, 1, 0, v3, 2)
        for a in range(3):
            C[b, a] += v3[2, a] * qd
            V[b, a] += v3[1, a] * qd


@nb.njit(cache=True, fastmath=_FM)
def _kinematics(zeta, xi, ib, fb, R, pos, V, C, J, E2, v3):
    vtype = ib[0]
    nbody = ib[2]
    o_par, o_jt, o_dof, o_nc = ib[_IO], ib[_IO + 1], ib[_IO + 2], ib[_IO + 3]
    _root_kin(vtype, zeta, xi, R, pos, V, C)
    J[0, :, :vtype] = 0.0
    if vtype == 6:
        for a in range(6):
            J[0, a, a] = 1.0
    else:
        J[0, 0, 0] = 1.0
        J[0, 1, 1] = 1.0
        J[0, 2, 2] = 1.0
        J[0, 5, 3] = 1.0
    for b in range(1, nbody):
        _body_kin(b, zeta, xi, ib, fb, R, pos, V, C, E2, 0, E2, v3)
        p = ib[o_par + b]
        k = ib[o_dof + b]
        jt = ib[o_jt + b] % 10
        # Jacobian columns: X J_p, then the joint's own column
        npc = ib[o_nc + p]
        for col in range(ib[o_nc + b]):
            if col < npc:
                for a in range(3):
                    v3[4, a] = J[p, a, col]
                    v3[5, a] = J[p, 3 + a, col]
                _cx(v3, 5, 0, v3, 0, 0, v3, 2)
                for a in range(3):
                    sv = 0.0
                    sw = 0.0
                    for c in range(3):
                        sv += E2[0, c, a] * (v3[4, c] + v3[2, c])
                        sw += E2[0, c, a] * v3[5, c]
                    J[b, a, col] = sv
                    J[b, 3 + a, col] = sw
            else:
                for a in range(6):
                    J[b, a, col] = 0.0
        if jt == 1:
            for a in range(3):
                J[b, a, k] = 0.0
                J[b, 3 + a, k] = v3[1, a]
        else:
            for a in range(3):
                J[b, a, k] = v3[1, a]
                J[b, 3 + a, k] = 0.0


@nb.njit(cache=True, fastmath=_FM)
def mass_and_bias(zeta, xi, P, M, f):
    """M(ζ) (n×n) and f = −(b + D + g) (n,), the generalized force besides τ.

    ``P`` is :func:`pack`'s ``(ibuf, fbuf)``.
    """
    w = make_work(zeta.shape[0], P[0][2])
    _mass_and_bias(zeta, xi, P[0], P[1], M, f, w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7],
                   w[14], w[8], w[9], w[10])  # fmt: skip


@nb.njit(cache=True, fastmath=_FM)
def _mass_and_bias(zeta, xi, ib, fb, M, f, R, pos, V, C, J, E2, v3, IJ, JT, W, Vr, v6):
    n = ib[1]
    nbody = ib[2]
    o_nc = ib[_IO + 3]
    o_it = ib[_FO + 5]
    o_ic = ib[_FO + 19]
    o_arm = ib[_FO + 16]
    _kinematics(zeta, xi, ib, fb, R, pos, V, C, J, E2, v3)
    M[:, :] = 0.0
    f[:] = 0.0
    for b in range(nbody):
        nc = ib[o_nc + b]
        it = o_it + 36 * b
        # mass matrix: Jᵀ (Irb + Ia) J (upper triangle), on Jᵀ so the inner loops are contiguous
        for col in range(nc):
            for c in range(6):
                JT[col, c] = J[b, c, col]
        uo = o_ic + 21 * b
        if fb[uo] == fb[uo]:  # I = Uᵀ U: M += (U J)ᵀ (U J)
            for col in range(nc):
                e = uo
                for a in range(6):
                    s = 0.0
                    for c in range(a, 6):
                        s += fb[e] * JT[col, c]
                        e += 1
                    IJ[col, a] = s
            for r_ in range(nc):
                for col in range(r_, nc):
                    s = 0.0
                    for a in range(6):
                        s += IJ[r_, a] * IJ[col, a]
                    M[r_, col] += s
        else:
            for col in range(nc):
                for a in range(6):
                    s = 0.0
                    for c in range(6):
                        s += fb[it + 6 * a + c] * JT[col, c]
                    IJ[col, a] = s
            for r_ in range(nc):
                for col in range(r_, nc):
                    s = 0.0
                    for a in range(6):
                        s += JT[r_, a] * IJ[col, a]
                    M[r_, col] += s
    _wrenches(ib, fb, R, V, C, W, Vr, v3, v6)
    for b in range(nbody):
        for col in range(ib[o_nc + b]):
            s = 0.0
            for a in range(6):
                s += J[b, a, col] * W[b, a]
            f[col] -= s
    for r_ in range(n):
        for col in range(r_):
            M[r_, col] = M[col, r_]
    for j in range(n):
        M[j, j] += fb[o_arm + j]
    _damping(xi, ib, fb, Vr, f)


@nb.njit(cache=True, fastmath=_FM)
def _wrenches(ib, fb, R, V, C, W, Vr, v3, v6):
    """Each body's wrench [f; n] (body frame) besides I_tot J_b ξ̇, into W (nb, 6).

    W_b = I_RB c + V ×* I_RB V + I_A (c + [ω × v_c; 0]) + V_r ×* I_A V_r
    − w_g − w_b + w_strip, with the twists V_r relative to the current left
    in ``Vr`` (see the module docstring); computed as I_tot c + I_A [ω × v_c; 0]
    + ..., and in still water (v_c = 0, V_r = V) with V ×* I_tot V for the two
    velocity products. ``v3`` is scratch.
    """
    nbody = ib[2]
    ns = ib[4]
    o_sb = ib[_IO + 4]
    o_irb, o_ia, o_it = ib[_FO + 3], ib[_FO + 4], ib[_FO + 5]
    o_w, o_b, o_cg, o_cb = ib[_FO + 6], ib[_FO + 7], ib[_FO + 8], ib[_FO + 9]
    o_sp, o_sd, o_sk = ib[_FO + 10], ib[_FO + 11], ib[_FO + 12]
    o_cur = ib[_FO + 17]
    vc0, vc1, vc2 = fb[o_cur], fb[o_cur + 1], fb[o_cur + 2]
    still = vc0 == 0.0 and vc1 == 0.0 and vc2 == 0.0
    for b in range(nbody):
        irb = o_irb + 36 * b
        ia = o_ia + 36 * b
        it = o_it + 36 * b
        # the current in body b's frame, and V_r = V − [v_c; 0]
        c0 = R[b, 0, 0] * vc0 + R[b, 1, 0] * vc1 + R[b, 2, 0] * vc2
        c1 = R[b, 0, 1] * vc0 + R[b, 1, 1] * vc1 + R[b, 2, 1] * vc2
        c2 = R[b, 0, 2] * vc0 + R[b, 1, 2] * vc1 + R[b, 2, 2] * vc2
        w0, w1, w2 = V[b, 3], V[b, 4], V[b, 5]
        Vr[b, 0] = V[b, 0] - c0
        Vr[b, 1] = V[b, 1] - c1
        Vr[b, 2] = V[b, 2] - c2
        Vr[b, 3] = w0
        Vr[b, 4] = w1
        Vr[b, 5] = w2
        # I_tot c + I_A [ω × v_c; 0]
        e0 = w1 * c2 - w2 * c1
        e1 = w2 * c0 - w0 * c2
        e2 = w0 * c1 - w1 * c0
        for a in range(6):
            s = fb[ia + 6 * a] * e0 + fb[ia + 6 * a + 1] * e1 + fb[ia + 6 * a + 2] * e2
            for c in range(6):
                s += fb[it + 6 * a + c] * C[b, c]
            W[b, a] = s
        if still:  # V ×* I_tot V
            for a in range(6):
                s = 0.0
                for c in range(6):
                    s += fb[it + 6 * a + c] * V[b, c]
                v6[0, a] = s
            _crf2(V, b, v6, 0, v6, 1)
            for a in range(6):
                W[b, a] += v6[1, a]
        else:  # V ×* I_RB V + V_r ×* I_A V_r
            for a in range(6):
                s = 0.0
                s2 = 0.0
                for c in range(6):
                    s += fb[irb + 6 * a + c] * V[b, c]
                    s2 += fb[ia + 6 * a + c] * Vr[b, c]
                v6[0, a] = s
                v6[2, a] = s2
            _crf2(V, b, v6, 0, v6, 1)
            for a in range(6):
                W[b, a] += v6[1, a]
            _crf2(Vr, b, v6, 2, v6, 1)
            for a in range(6):
                W[b, a] += v6[1, a]
        # restoring: weight +W ẑ (NED) at the CG, buoyancy −B ẑ at the CB, each through
        # the scratch rows of v3 as before (a neutral body at rest gets exactly 0)
        wb = fb[o_w + b]
        bb = fb[o_b + b]
        if wb != 0.0 or bb != 0.0:
            for a in range(3):
                v3[1, a] = R[b, 2, a] * wb
                v3[3, a] = fb[o_cg + 3 * b + a]
            _cx(v3, 3, 0, v3, 1, 0, v3, 2)
            for a in range(3):
                W[b, a] -= v3[1, a]
                W[b, 3 + a] -= v3[2, a]
            for a in range(3):
                v3[1, a] = -R[b, 2, a] * bb
                v3[3, a] = fb[o_cb + 3 * b + a]
            _cx(v3, 3, 0, v3, 1, 0, v3, 2)
            for a in range(3):
                W[b, a] -= v3[1, a]
                W[b, 3 + a] -= v3[2, a]
    # strip-theory drag: quadratic in the transverse velocity relative to the water
    for s_ in range(ns):
        b = ib[o_sb + s_]
        k = fb[o_sk + s_]
        p0, p1, p2 = fb[o_sp + 3 * s_], fb[o_sp + 3 * s_ + 1], fb[o_sp + 3 * s_ + 2]
        w0, w1, w2 = Vr[b, 3], Vr[b, 4], Vr[b, 5]
        u0 = Vr[b, 0] + (w1 * p2 - w2 * p1)
        u1 = Vr[b, 1] + (w2 * p0 - w0 * p2)
        u2 = Vr[b, 2] + (w0 * p1 - w1 * p0)
        d0, d1, d2 = fb[o_sd + 3 * s_], fb[o_sd + 3 * s_ + 1], fb[o_sd + 3 * s_ + 2]
        vd = u0 * d0 + u1 * d1 + u2 * d2
        u0 -= vd * d0
        u1 -= vd * d1
        u2 -= vd * d2
        km = k * math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        f0, f1, f2 = km * u0, km * u1, km * u2
        W[b, 0] += f0
        W[b, 1] += f1
        W[b, 2] += f2
        W[b, 3] += p1 * f2 - p2 * f1
        W[b, 4] += p2 * f0 - p0 * f2
        W[b, 5] += p0 * f1 - p1 * f0


@nb.njit(cache=True, fastmath=_FM)
def _damping(xi, ib, fb, Vr, f):
    """f −= D_l ν_r + D_q |ν_r| ν_r on the vehicle DOFs (ν_r = Vr[0]) and the joint damping."""
    vtype = ib[0]
    n = ib[1]
    o_dl, o_dq, o_jd = ib[_FO + 13], ib[_FO + 14], ib[_FO + 15]
    # vehicle damping on the body velocity relative to the current
    nv = vtype
    for i in range(nv):
        ai = i if (vtype == 6 or i < 3) else 5
        s = fb[o_dq + ai] * abs(Vr[0, ai]) * Vr[0, ai]
        for j in range(nv):
            aj = j if (vtype == 6 or j < 3) else 5
            s += fb[o_dl + 6 * ai + aj] * Vr[0, aj]
        f[i] -= s
    for j in range(nv, n):
        f[j] -= fb[o_jd + j] * xi[j]


@nb.njit(cache=True, fastmath=_FM)
def _chol_solve(M, rhs, out, L, y, d):
    """Solve M x = rhs for symmetric positive-definite M by Cholesky.

    L (n×n), y and d (n,) are scratch; d holds 1/L_ii (one division per row).
    """
    _chol_solve_n(M, rhs, out, L, y, d, M.shape[0])


@nb.njit(cache=True, fastmath=_FM)
def _chol_solve_n(M, rhs, out, L, y, d, n):
    """:func:`_chol_solve` on the leading n×n block of M (and the first n entries)."""
    for i in range(n):
        for j in range(i + 1):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(s) if s > 0.0 else math.nan
                d[i] = 1.0 / L[i, i]
            else:
                L[i, j] = s * d[j]
    for i in range(n):
        s = rhs[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s * d[i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s * d[i]


@nb.njit(cache=True, fastmath=_FM, inline="always")
def _inertia_to_parent(XE, b, IA, p, sc):
    """IA[p] += X_bᵀ IA[b] X_b: body b's 6×6 inertia expressed at its parent's frame.

    X_b = [[Eᵀ, −Eᵀ r̂], [0, Eᵀ]] maps parent twists [v; ω] to body b's, with
    E = XE[b, :3] (parent-from-child rotation) and r = XE[b, 3] (body b's
    origin in the parent frame, m). With the blocks A, B, C of
    diag(E, E) I diag(E, E)ᵀ: A' = A, B' = B − A r̂, C' = C + r̂ B' − Bᵀ r̂.
    Any 6×6 matrix (the added mass too); ``IA[sc]`` is scratch.
    """
    r0, r1, r2 = XE[b, 3, 0], XE[b, 3, 1], XE[b, 3, 2]
    for blk in range(3):
        ro = 0 if blk < 2 else 3
        co = 0 if blk == 0 else 3
        for a in range(3):  # T = E · block, in IA[sc, 3:, :3]
            for c in range(3):
                s = 0.0
                for d in range(3):
                    s += XE[b, a, d] * IA[b, ro + d, co + c]
                IA[sc, 3 + a, c] = s
        for a in range(3):  # block' = T Eᵀ
            for c in range(3):
                s = 0.0
                for d in range(3):
                    s += IA[sc, 3 + a, d] * XE[b, c, d]
                IA[sc, ro + a, co + c] = s
    for a in range(3):
        a0, a1, a2 = IA[sc, a, 0], IA[sc, a, 1], IA[sc, a, 2]
        # B'[a, :] = B[a, :] − A[a, :] × r, kept transposed in IA[sc, 3:, :3]
        IA[sc, 3, a] = IA[sc, a, 3] - (a1 * r2 - a2 * r1)
        IA[sc, 4, a] = IA[sc, a, 4] - (a2 * r0 - a0 * r2)
        IA[sc, 5, a] = IA[sc, a, 5] - (a0 * r1 - a1 * r0)
        for c in range(3):
            IA[p, a, c] += IA[sc, a, c]
    for c in range(3):
        x0, x1, x2 = IA[sc, 3 + c, 0], IA[sc, 3 + c, 1], IA[sc, 3 + c, 2]  # B'[:, c]
        rx0 = r1 * x2 - r2 * x1
        rx1 = r2 * x0 - r0 * x2
        rx2 = r0 * x1 - r1 * x0
        for a in range(3):
            IA[p, a, 3 + c] += IA[sc, 3 + c, a]
            IA[p, 3 + c, a] += IA[sc, 3 + c, a]
        # C'[:, c] = C[:, c] + r × B'[:, c] − (B[:, i] × r)[c] for each row i
        for i in range(3):
            y0, y1, y2 = IA[sc, 0, 3 + i], IA[sc, 1, 3 + i], IA[sc, 2, 3 + i]  # B[:, i]
            if c == 0:
                bxr = y1 * r2 - y2 * r1
            elif c == 1:
                bxr = y2 * r0 - y0 * r2
            else:
                bxr = y0 * r1 - y1 * r0
            rxi = rx0 if i == 0 else (rx1 if i == 1 else rx2)
            IA[p, 3 + i, 3 + c] += IA[sc, 3 + i, 3 + c] + rxi - bxr


@nb.njit(cache=True, fastmath=_FM)
def _aba(zeta, xi, tau, ib, fb, out, f, R, pos, V, C, E2, v3, W, Vr, v6, XE, IA, UA, M, L, y, d):
    """ξ̇ of Eq. (1) by the articulated-body algorithm, without Jacobians or M.

    The same physics as :func:`_mass_and_bias` plus a solve: each body's
    spatial inertia is I_RB + I_A (vehicle added mass, the links' strip-theory
    added mass) and its wrench besides I J_b ξ̇ is W_b of :func:`_wrenches`,
    so with Â_b = J_b ξ̇ (the acceleration less c_b = J̇_b ξ) the recursion
    has no velocity-product term (Featherstone 2008, Table 7.1, c = 0, p^A
    starting at W_b). The vehicle is the root "joint" with the constant
    body-frame motion subspace S₀ (columns u, v, w, r, or all six): its
    nv×nv articulated system S₀ᵀ I^A_0 S₀ + diag(armature) is solved by
    Cholesky. Joint armature adds to D_i, damping to u_i. Work arrays:
    XE (nb, 4, 3) joint transforms, IA (nb + 1, 6, 6) articulated inertias
    (the last one scratch), UA (nb, 3, 6) U_i, Â_i and [1/D_i, u_i].
    """
    vtype = ib[0]
    n = ib[1]
    nbody = ib[2]
    o_par, o_jt, o_dof = ib[_IO], ib[_IO + 1], ib[_IO + 2]
    o_ax, o_it, o_arm = ib[_FO + 2], ib[_FO + 5], ib[_FO + 16]
    _root_kin(vtype, zeta, xi, R, pos, V, C)
    for b in range(1, nbody):
        _body_kin(b, zeta, xi, ib, fb, R, pos, V, C, XE, b, E2, v3)
        for a in range(3):
            XE[b, 3, a] = v3[0, a]
    _wrenches(ib, fb, R, V, C, W, Vr, v3, v6)
    for i in range(n):
        f[i] = tau[i]
    _damping(xi, ib, fb, Vr, f)
    for b in range(nbody):
        it = o_it + 36 * b
        for a in range(6):
            for c in range(6):
                IA[b, a, c] = fb[it + 6 * a + c]
    for b in range(nbody - 1, 0, -1):
        p = ib[o_par + b]
        k = ib[o_dof + b]
        s0 = 3 if ib[o_jt + b] % 10 == 1 else 0  # S = [0; axis] revolute, [axis; 0] prismatic
        x0, x1, x2 = fb[o_ax + 3 * b], fb[o_ax + 3 * b + 1], fb[o_ax + 3 * b + 2]
        for a in range(6):
            UA[b, 0, a] = IA[b, a, s0] * x0 + IA[b, a, s0 + 1] * x1 + IA[b, a, s0 + 2] * x2
        dd = x0 * UA[b, 0, s0] + x1 * UA[b, 0, s0 + 1] + x2 * UA[b, 0, s0 + 2] + fb[o_arm + k]
        dinv = 1.0 / dd
        u = f[k] - (x0 * W[b, s0] + x1 * W[b, s0 + 1] + x2 * W[b, s0 + 2])
        UA[b, 2, 0] = dinv
        UA[b, 2, 1] = u
        ud = u * dinv
        for a in range(6):  # I^a = I^A − U Uᵀ/D, p^a = p^A + U u/D, in place
            g = UA[b, 0, a] * dinv
            for c in range(6):
                IA[b, a, c] -= g * UA[b, 0, c]
            W[b, a] += UA[b, 0, a] * ud
        _inertia_to_parent(XE, b, IA, p, nbody)
        # p^A_p += X_bᵀ p^a: f_p = E f, n_p = E n + r × f_p
        for a in range(3):
            sf = 0.0
            sn = 0.0
            for c in range(3):
                sf += XE[b, a, c] * W[b, c]
                sn += XE[b, a, c] * W[b, 3 + c]
            v3[2, a] = sf
            v3[3, a] = sn
        r0, r1, r2 = XE[b, 3, 0], XE[b, 3, 1], XE[b, 3, 2]
        f0, f1, f2 = v3[2, 0], v3[2, 1], v3[2, 2]
        W[p, 0] += f0
        W[p, 1] += f1
        W[p, 2] += f2
        W[p, 3] += v3[3, 0] + (r1 * f2 - r2 * f1)
        W[p, 4] += v3[3, 1] + (r2 * f0 - r0 * f2)
        W[p, 5] += v3[3, 2] + (r0 * f1 - r1 * f0)
    # the vehicle: (S₀ᵀ I^A_0 S₀ + diag(armature)) ν̇ = τ_v − S₀ᵀ p^A_0
    nv = vtype
    for i in range(nv):
        ai = i if (vtype == 6 or i < 3) else 5
        for j in range(nv):
            aj = j if (vtype == 6 or j < 3) else 5
            M[i, j] = IA[0, ai, aj]
        M[i, i] += fb[o_arm + i]
        f[i] -= W[0, ai]
    _chol_solve_n(M, f, out, L, y, d, nv)
    for a in range(6):
        UA[0, 1, a] = 0.0
    for i in range(nv):
        UA[0, 1, i if (vtype == 6 or i < 3) else 5] = out[i]
    # outwards: Â_b = X_b Â_p + S q̈, q̈ = (u − Uᵀ X_b Â_p)/D
    for b in range(1, nbody):
        p = ib[o_par + b]
        k = ib[o_dof + b]
        s0 = 3 if ib[o_jt + b] % 10 == 1 else 0
        r0, r1, r2 = XE[b, 3, 0], XE[b, 3, 1], XE[b, 3, 2]
        w0, w1, w2 = UA[p, 1, 3], UA[p, 1, 4], UA[p, 1, 5]
        v3[4, 0] = UA[p, 1, 0] + (w1 * r2 - w2 * r1)  # v_p + ω_p × r
        v3[4, 1] = UA[p, 1, 1] + (w2 * r0 - w0 * r2)
        v3[4, 2] = UA[p, 1, 2] + (w0 * r1 - w1 * r0)
        s = 0.0
        for a in range(3):
            sv = 0.0
            sw = 0.0
            for c in range(3):
                sv += XE[b, c, a] * v3[4, c]
                sw += XE[b, c, a] * UA[p, 1, 3 + c]
            UA[b, 1, a] = sv
            UA[b, 1, 3 + a] = sw
        for a in range(6):
            s += UA[b, 0, a] * UA[b, 1, a]
        qdd = UA[b, 2, 0] * (UA[b, 2, 1] - s)
        out[k] = qdd
        for a in range(3):
            UA[b, 1, s0 + a] += fb[o_ax + 3 * b + a] * qdd


@nb.njit(cache=True, fastmath=_FM)
def forward_dynamics(zeta, xi, tau, P, out):
    """ξ̇ from Eq. (1): M(ζ) ξ̇ = τ − b − D − g. ``tau`` includes the external force (−τ_d).

    By the articulated-body algorithm (:func:`_aba`), as the plant steps use it;
    :func:`_forward_dynamics` is the same solve through M and Cholesky.
    """
    w = make_work(zeta.shape[0], P[0][2])
    vn = w[13]
    _aba(
        zeta, xi, tau, P[0], P[1], out, vn[0], w[0], w[1], w[2], w[3], w[5], w[6], w[8], w[9],
        w[10], w[15], w[16], w[17], w[11], w[12], vn[1], vn[13],
    )  # fmt: skip


@nb.njit(cache=True, fastmath=_FM)
def _forward_dynamics(
    zeta, xi, tau, ib, fb, out, M, f, L, y, d, R, pos, V, C, J, E2, v3, IJ, JT, W, Vr, v6
):
    n = zeta.shape[0]
    _mass_and_bias(zeta, xi, ib, fb, M, f, R, pos, V, C, J, E2, v3, IJ, JT, W, Vr, v6)
    for i in range(n):
        f[i] += tau[i]
    _chol_solve(M, f, out, L, y, d)


@nb.njit(cache=True, fastmath=_FM)
def zeta_dot(zeta, xi, out):
    """ζ̇ = J(ζ) ξ for a 4-DOF vehicle (x, y, z, ψ) plus joints, Eqs. (2)–(3)."""
    cp = math.cos(zeta[3])
    sp = math.sin(zeta[3])
    out[0] = cp * xi[0] - sp * xi[1]
    out[1] = sp * xi[0] + cp * xi[1]
    for i in range(2, zeta.shape[0]):
        out[i] = xi[i]


@nb.njit(cache=True, fastmath=_FM)
def zeta_dot_6(zeta, xi, out):
    """ζ̇ = J(η) ξ for a 6-DOF vehicle (Fossen): ṗ = R ν₁, Θ̇ = T(Θ) ν₂, q̇ = q̇.

    T(Θ) = [[1, sφ tθ, cφ tθ], [0, cφ, −sφ], [0, sφ/cθ, cφ/cθ]] is singular at
    θ = ±90°; callers check |cos θ| (see :data:`GIMBAL_COS`).
    """
    R = np.empty((3, 3))
    vehicle_rotation(6, zeta, R)
    for a in range(3):
        out[a] = R[a, 0] * xi[0] + R[a, 1] * xi[1] + R[a, 2] * xi[2]
    cf, sf = math.cos(zeta[3]), math.sin(zeta[3])
    ct = math.cos(zeta[4])
    tt = math.tan(zeta[4])
    p, q, r = xi[3], xi[4], xi[5]
    out[3] = p + sf * tt * q + cf * tt * r
    out[4] = cf * q - sf * r
    out[5] = (sf * q + cf * r) / ct
    for i in range(6, zeta.shape[0]):
        out[i] = xi[i]


@nb.njit(cache=True, fastmath=_FM)
def zeta_dot_v(vtype, zeta, xi, out):
    """ζ̇ = J(ζ) ξ for either vehicle type (4 or 6)."""
    if vtype == 6:
        zeta_dot_6(zeta, xi, out)
    else:
        zeta_dot(zeta, xi, out)


@nb.njit(cache=True, fastmath=_FM)
def step_rk4(zeta, xi, tau, dist3, h, P):
    """One classical RK4 step of (ζ, ξ), in place (see :func:`_step_rk4`)."""
    return _step_rk4(zeta, xi, tau, dist3, h, P[0], P[1], make_work(zeta.shape[0], P[0][2]))


@nb.njit(cache=True, fastmath=_FM)
def _step_rk4(zeta, xi, tau, dist3, h, ib, fb, w):
    """One classical RK4 step of (ζ, ξ), in place.

    ``dist3`` (3, n) is the external generalized force at t, t + h/2, t + h.
    Returns False if the new state is not finite.
    """
    vt = ib[0]
    n = zeta.shape[0]
    R, pos, V, C, E2, v3 = w[0], w[1], w[2], w[3], w[5], w[6]
    W, Vr, v6, M, L, vn = w[8], w[9], w[10], w[11], w[12], w[13]
    f, y, d = vn[0], vn[1], vn[13]
    XE, IA, UA = w[15], w[16], w[17]
    k1z, k1x, k2z, k2x, k3z, k3x = vn[2], vn[3], vn[4], vn[5], vn[6], vn[7]
    k4z, k4x, zt, xt, ft = vn[8], vn[9], vn[10], vn[11], vn[12]
    for i in range(n):
        ft[i] = tau[i] + dist3[0, i]
    zeta_dot_v(vt, zeta, xi, k1z)
    _aba(zeta, xi, ft, ib, fb, k1x, f, R, pos, V, C, E2, v3, W, Vr, v6, XE, IA, UA, M, L, y, d)
    for i in range(n):
        zt[i] = zeta[i] + 0.5 * h * k1z[i]
        xt[i] = xi[i] + 0.5 * h * k1x[i]
        ft[i] = tau[i] + dist3[1, i]
    zeta_dot_v(vt, zt, xt, k2z)
    _aba(zt, xt, ft, ib, fb, k2x, f, R, pos, V, C, E2, v3, W, Vr, v6, XE, IA, UA, M, L, y, d)
    for i in range(n):
        zt[i] = zeta[i] + 0.5 * h * k2z[i]
        xt[i] = xi[i] + 0.5 * h * k2x[i]
    zeta_dot_v(vt, zt, xt, k3z)
    _aba(zt, xt, ft, ib, fb, k3x, f, R, pos, V, C, E2, v3, W, Vr, v6, XE, IA, UA, M, L, y, d)
    for i in range(n):
        zt[i] = zeta[i] + h * k3z[i]
        xt[i] = xi[i] + h * k3x[i]
        ft[i] = tau[i] + dist3[2, i]
    zeta_dot_v(vt, zt, xt, k4z)
    _aba(zt, xt, ft, ib, fb, k4x, f, R, pos, V, C, E2, v3, W, Vr, v6, XE, IA, UA, M, L, y, d)
    ok = True
    for i in range(n):
        zeta[i] += h / 6.0 * (k1z[i] + 2.0 * k2z[i] + 2.0 * k3z[i] + k4z[i])
        xi[i] += h / 6.0 * (k1x[i] + 2.0 * k2x[i] + 2.0 * k3x[i] + k4x[i])
        if not (math.isfinite(zeta[i]) and math.isfinite(xi[i])):
            ok = False
    return ok


@nb.njit(cache=True, fastmath=_FM)
def step_semi_implicit_euler(zeta, xi, tau, dist3, h, P):
    """One semi-implicit Euler step, in place (see :func:`_step_semi_implicit_euler`)."""
    w = make_work(zeta.shape[0], P[0][2])
    return _step_semi_implicit_euler(zeta, xi, tau, dist3, h, P[0], P[1], w)


@nb.njit(cache=True, fastmath=_FM)
def _step_semi_implicit_euler(zeta, xi, tau, dist3, h, ib, fb, w):
    """One semi-implicit (symplectic) Euler step, in place.

    ξ ← ξ + h ξ̇(ζ, ξ, t);  ζ ← ζ + h J(ζ) ξ_new. First order.
    Returns False if the new state is not finite.
    """
    n = zeta.shape[0]
    R, pos, V, C, E2, v3 = w[0], w[1], w[2], w[3], w[5], w[6]
    W, Vr, v6, M, L, vn = w[8], w[9], w[10], w[11], w[12], w[13]
    f, y, d = vn[0], vn[1], vn[13]
    XE, IA, UA = w[15], w[16], w[17]
    a, zd, ft = vn[2], vn[3], vn[4]
    for i in range(n):
        ft[i] = tau[i] + dist3[0, i]
    _aba(zeta, xi, ft, ib, fb, a, f, R, pos, V, C, E2, v3, W, Vr, v6, XE, IA, UA, M, L, y, d)
    for i in range(n):
        xi[i] += h * a[i]
    zeta_dot_v(ib[0], zeta, xi, zd)
    ok = True
    for i in range(n):
        zeta[i] += h * zd[i]
        if not (math.isfinite(zeta[i]) and math.isfinite(xi[i])):
            ok = False
    return ok


#: ROS2's γ = 1 + 1/√2: the L-stable choice (R(z) → 0 as z → −∞).
ROS2_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)


@nb.njit(cache=True, fastmath=_FM)
def step_ros2_implicit_damping(zeta, xi, tau, dist3, h, P):
    """One ROS2 step with the joint damping implicit, in place (:func:`_step_ros2_damping`)."""
    n = zeta.shape[0]
    w = make_work(n, P[0][2])
    return _step_ros2_damping(zeta, xi, tau, dist3, h, P[0], P[1], w, np.empty((n, n)))


@nb.njit(cache=True, fastmath=_FM)
def _ros2_matrix(Mn, ib, fb, gh, Wm):
    """W = M(ζ_n) + γh·D_j (n×n, kg·m² or kg): the ROS2 iteration matrix in mass form."""
    n = Mn.shape[0]
    o_jd = ib[_FO + 15]
    for i in range(n):
        for j in range(n):
            Wm[i, j] = Mn[i, j]
    for j in range(ib[0], n):
        Wm[j, j] += gh * fb[o_jd + j]


@nb.njit(cache=True, fastmath=_FM)
def _step_ros2_damping(zeta, xi, tau, dist3, h, ib, fb, w, Mn):
    """One step of ROS2 (a 2-stage Rosenbrock-W method) with the linear joint damping implicit.

    State y = (ζ, ξ), ẏ = F(t, y) = (J(ζ) ξ, M(ζ)⁻¹ (τ + τ_ext(t) − b − D ξ)),
    Eq. (1). ROS2 (Verwer, Spee, Blom, Hundsdorfer 1999) with γ = 1 + 1/√2:

    .. math::

        (I − γ h A) k_1 = F(t_n, y_n)
        (I − γ h A) k_2 = F(t_n + h, y_n + h k_1) − 2 k_1
        y_{n+1} = y_n + (3/2) h k_1 + (1/2) h k_2

    It is second order for *any* matrix A (a W-method), and L-stable when A
    is the Jacobian of the stiff linear part. Here A keeps the two exact
    linear terms that make the Alpha 5 wrist stiff, frozen at ζ_n:

    .. math::

        A = [[0, J(ζ_n)], [0, −M(ζ_n)⁻¹ D_j]],   D_j = diag(joint damping)

    (∂ζ̇/∂ξ = J and the joint-damping part of ∂ξ̇/∂ξ; the mass matrix M
    includes the armature). With r = (r_ζ, r_ξ) the right-hand side of a
    stage, the linear system splits into one solve in mass form and one
    product:

    .. math::

        (M(ζ_n) + γ h D_j) k_ξ = M(ζ_n) r_ξ,      k_ζ = r_ζ + γ h J(ζ_n) k_ξ

    (stage 1: M(ζ_n) r_ξ = τ + τ_ext(t_n) + f(ζ_n, ξ_n), f = −(b + D ξ)).
    Two dynamics evaluations per step against RK4's four, and no stability
    limit from the damping: a joint mode −d/m ≪ −1/h decays instead of
    blowing up (RK4 needs h < 2.79 m/d).

    Resting contact: a joint j that starts the step on its stop with ξ_j = 0
    (where :func:`_joint_stops` leaves it) and whose stage-1 acceleration
    points into the stop is held for the step: in every solve row and column
    j become e_j, so k_j = 0 and the free DOFs F obey W_FF k_F = rhs_F (the
    stop's reaction force only enters row j). Without this the stop acts as
    one impulse per step and the other DOFs move, for the whole step, as if
    the joint were free: an O(h) error whatever the integrator's order.
    :func:`_joint_stops` still handles impacts after the step. ``Mn`` is an
    n×n scratch array. Returns False if the new state is not finite.
    """
    vt = ib[0]
    n = zeta.shape[0]
    R, pos, V, C, J, E2, v3 = w[0], w[1], w[2], w[3], w[4], w[5], w[6]
    IJ, W, Vr, v6, M, L, vn, JT = w[7], w[8], w[9], w[10], w[11], w[12], w[13], w[14]
    f, y, d = vn[0], vn[1], vn[13]
    k1z, k1x, k2z, k2x, zt, xt, ft = vn[2], vn[3], vn[4], vn[5], vn[6], vn[7], vn[8]
    rr, jz, lock = vn[9], vn[10], vn[11]
    gh = ROS2_GAMMA * h
    # stage 1: M_n, f_n at y_n; (M_n + γhD) k1ξ = τ + f_n
    _mass_and_bias(zeta, xi, ib, fb, M, f, R, pos, V, C, J, E2, v3, IJ, JT, W, Vr, v6)
    for i in range(n):
        for j in range(n):
            Mn[i, j] = M[i, j]
        rr[i] = tau[i] + dist3[0, i] + f[i]
    _ros2_matrix(Mn, ib, fb, gh, M)
    _chol_solve(M, rr, k1x, L, y, d)
    # resting contact: a joint on its stop, at rest, pushed into it, is held there this step
    nlock = _ros2_locks(zeta, xi, k1x, ib, fb, lock)
    if nlock > 0:
        _ros2_matrix(Mn, ib, fb, gh, M)
        _lock_rows(M, rr, lock)
        _chol_solve(M, rr, k1x, L, y, d)
    # k1ζ = J_n ξ_n + γh J_n k1ξ
    zeta_dot_v(vt, zeta, xi, k1z)
    zeta_dot_v(vt, zeta, k1x, jz)
    for i in range(n):
        k1z[i] += gh * jz[i]
        zt[i] = zeta[i] + h * k1z[i]
        xt[i] = xi[i] + h * k1x[i]
        ft[i] = tau[i] + dist3[2, i]
    # stage 2: r = F(t + h, y_n + h k1) − 2 k1, F with the same joints held
    _mass_and_bias(zt, xt, ib, fb, M, f, R, pos, V, C, J, E2, v3, IJ, JT, W, Vr, v6)
    for i in range(n):
        f[i] += ft[i]
    if nlock > 0:
        _lock_rows(M, f, lock)
    _chol_solve(M, f, k2x, L, y, d)
    for i in range(n):
        k2x[i] -= 2.0 * k1x[i]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += Mn[i, j] * k2x[j]
        rr[i] = s
    _ros2_matrix(Mn, ib, fb, gh, M)
    if nlock > 0:
        _lock_rows(M, rr, lock)
    _chol_solve(M, rr, k2x, L, y, d)
    zeta_dot_v(vt, zt, xt, k2z)
    zeta_dot_v(vt, zeta, k2x, jz)
    ok = True
    for i in range(n):
        k2z[i] += gh * jz[i] - 2.0 * k1z[i]
        zeta[i] += h * (1.5 * k1z[i] + 0.5 * k2z[i])
        xi[i] += h * (1.5 * k1x[i] + 0.5 * k2x[i])
        if not (math.isfinite(zeta[i]) and math.isfinite(xi[i])):
            ok = False
    return ok


@nb.njit(cache=True)
def _ros2_locks(zeta, xi, acc, ib, fb, lock) -> int:
    """Mark (lock[j] = 1) the joints resting on a stop that ``acc`` pushes into; their count.

    Resting: ζ_j exactly on its stop (where :func:`_joint_stops` puts it) with
    ξ_j = 0 (what its impulse leaves). Not fast-math: the ±inf of no stop.
    """
    o_lo, o_hi = ib[_FO + 20], ib[_FO + 21]
    k = 0
    for j in range(zeta.shape[0]):
        lock[j] = 0.0
        if xi[j] != 0.0:
            continue
        if (zeta[j] <= fb[o_lo + j] and acc[j] < 0.0) or (zeta[j] >= fb[o_hi + j] and acc[j] > 0.0):
            lock[j] = 1.0
            k += 1
    return k


@nb.njit(cache=True, fastmath=_FM)
def _lock_rows(A, rhs, lock):
    """Hold the locked DOFs: row and column j of A become e_j, rhs_j = 0, so the solve of
    A k = rhs gives k_j = 0 and the free DOFs A_FF k_F = rhs_F (the constraint force
    e_j λ only enters row j)."""
    n = A.shape[0]
    for j in range(n):
        if lock[j] != 0.0:
            for i in range(n):
                A[i, j] = 0.0
                A[j, i] = 0.0
            A[j, j] = 1.0
            rhs[j] = 0.0


@nb.njit(cache=True)
def _has_stops(ib, fb, n) -> bool:
    o_lo, o_hi = ib[_FO + 20], ib[_FO + 21]
    for j in range(n):
        if math.isfinite(fb[o_lo + j]) or math.isfinite(fb[o_hi + j]):
            return True
    return False


@nb.njit(cache=True)
def _joint_stops(zeta, xi, ib, fb, w) -> None:
    """Joint position stops (issue 18): an exact clamp with the impulse accounted.

    A joint j past its stop is put back on it, and if it moves further into
    the stop its velocity is removed by the impulse that does so with the
    least change of kinetic energy: ξ ← ξ − M⁻¹e_j ξ_j / (M⁻¹)_jj, the
    M-orthogonal projection onto ξ_j = 0 (a perfectly inelastic stop; the
    kinetic energy ½ξᵀMξ never increases). The rest of the system (vehicle,
    other joints) receives the reaction through M⁻¹e_j. Several joints at
    their stops are projected in turn, a few sweeps. Not compiled with
    fast-math: the comparisons with ±inf (no stop) must hold.
    """
    n = zeta.shape[0]
    o_lo, o_hi = ib[_FO + 20], ib[_FO + 21]
    hit = False
    for j in range(n):
        lo, hi = fb[o_lo + j], fb[o_hi + j]
        if zeta[j] > hi:
            zeta[j] = hi
            hit = hit or xi[j] > 0.0
        elif zeta[j] < lo:
            zeta[j] = lo
            hit = hit or xi[j] < 0.0
    if not hit:
        return
    R, pos, V, C, J, E2, v3 = w[0], w[1], w[2], w[3], w[4], w[5], w[6]
    IJ, W, Vr, v6, M, L, vn, JT = w[7], w[8], w[9], w[10], w[11], w[12], w[13], w[14]
    f, y, d, e, u = vn[0], vn[1], vn[13], vn[2], vn[3]
    _mass_and_bias(zeta, xi, ib, fb, M, f, R, pos, V, C, J, E2, v3, IJ, JT, W, Vr, v6)
    for _sweep in range(4):
        moved = False
        for j in range(n):
            lo, hi = fb[o_lo + j], fb[o_hi + j]
            into = (zeta[j] >= hi and xi[j] > 0.0) or (zeta[j] <= lo and xi[j] < 0.0)
            if not into:
                continue
            for i in range(n):
                e[i] = 0.0
            e[j] = 1.0
            _chol_solve(M, e, u, L, y, d)  # u = M⁻¹ e_j
            s = xi[j] / u[j]
            for i in range(n):
                xi[i] -= s * u[i]
            xi[j] = 0.0
            moved = True
        if not moved:
            break


@nb.njit(cache=True, fastmath=_FM)
def advance(method, zeta, xi, tau, dist, h, substeps, P, limit):
    """Advance ``substeps`` plant steps of size h under a held τ, in place.

    ``dist`` (2·substeps + 1, n) samples the external force every h/2.
    ``method`` 0 = semi-implicit Euler, 1 = RK4, 2 = ROS2 with the joint damping
    implicit (:func:`_step_ros2_damping`). Returns 0 if fine, 1 on a
    non-finite state, 2 if any |ζ_i| or |ξ_i| exceeds ``limit`` (runaway),
    3 if a 6-DOF vehicle's pitch reached ±90° (|cos θ| < GIMBAL_COS), where
    the ZYX Euler angles are singular.
    """
    ib, fb = P[0], P[1]
    return advance_w(method, zeta, xi, tau, dist, h, substeps, ib, fb, limit,
                     make_work(zeta.shape[0], ib[2]))  # fmt: skip


@nb.njit(cache=True, fastmath=_FM)
def advance_w(method, zeta, xi, tau, dist, h, substeps, ib, fb, limit, w):
    """:func:`advance` with the work arrays ``w`` of :func:`make_work` (no allocation)."""
    six = ib[0] == 6
    n = zeta.shape[0]
    has_stops = _has_stops(ib, fb, n)
    Mn = np.empty((n, n) if method == 2 else (0, 0))
    for s in range(substeps):
        d3 = dist[2 * s : 2 * s + 3]
        if method == 1:
            ok = _step_rk4(zeta, xi, tau, d3, h, ib, fb, w)
        elif method == 2:
            ok = _step_ros2_damping(zeta, xi, tau, d3, h, ib, fb, w, Mn)
        else:
            ok = _step_semi_implicit_euler(zeta, xi, tau, d3, h, ib, fb, w)
        if not ok:
            return 1
        if has_stops:
            _joint_stops(zeta, xi, ib, fb, w)
        if six and abs(math.cos(zeta[4])) < GIMBAL_COS:
            return 3
    for i in range(zeta.shape[0]):
        if abs(zeta[i]) > limit or abs(xi[i]) > limit:
            return 2
    return 0
