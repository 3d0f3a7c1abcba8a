"""Forward kinematics over many states at once (numpy): the end effector of a whole log.

:meth:`UVMS.end_effector_position` evaluates one state through the compiled
kinematics pass (:func:`uvms.model.kernels.kinematics`), which also builds
twists, velocity products and Jacobians for the dynamics. A run's log needs
only the positions, for every logged row (20,000 rows of ``paper-sim``, twice:
ζ and ζ_d), and one Python call per row cost about 40 µs, seconds per run.
Here the same recursion runs once per body over all rows as array operations:

.. math::

    R_0 = R_v(ζ),\\quad p_0 = [x, y, z]ᵀ

    R_b = R_{p(b)} E_b(q_b),\\quad p_b = p_{p(b)} + R_{p(b)} r_b(q_b)

    p_{ee} = p_{b_{ee}} + R_{b_{ee}}\\, o_{ee}

with the vehicle rotation R_v = R_z(ψ) (4-DOF) or R_z(ψ) R_y(θ) R_x(φ) (6-DOF,
ZYX, NED), and per joint, from its placement (R_plc, p_plc) in the parent
frame at q = 0 and its unit axis a in its own frame: revolute
E = R_plc Rot(a, q), r = p_plc (Rodrigues); prismatic E = R_plc,
r = p_plc + R_plc a q. Positions in m, angles in rad. Only the bodies on the
path from the vehicle to the end-effector body are visited.
Each rotation is held as its nine entries, (N,) arrays each, so every product
is elementwise: no per-row 3×3 products and no BLAS call (whose threads only
contend on a shared machine). ``tests/test_fk.py`` holds it to
:meth:`UVMS.end_effector_position` at every logged step.
"""

from __future__ import annotations

import numpy as np


def vehicle_rotations(vtype: int, zetas: np.ndarray) -> list[list[np.ndarray]]:
    """World-from-vehicle rotations of the rows of ``zetas`` (N, n): ``R[a][c]`` (N,) each."""
    if vtype == 6:
        cf, sf = np.cos(zetas[:, 3]), np.sin(zetas[:, 3])
        ct, st = np.cos(zetas[:, 4]), np.sin(zetas[:, 4])
        cp, sp = np.cos(zetas[:, 5]), np.sin(zetas[:, 5])
        return [
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ]
    cp, sp = np.cos(zetas[:, 3]), np.sin(zetas[:, 3])
    zero, one = np.zeros_like(cp), np.ones_like(cp)
    return [[cp, -sp, zero], [sp, cp, zero], [zero, zero, one]]


def axis_rotations(axis, q: np.ndarray) -> list[list[np.ndarray]]:
    """Rotations about the unit ``axis`` (3,) by the angles ``q`` (N,), rad (Rodrigues)."""
    c, s = np.cos(q), np.sin(q)
    t = 1.0 - c
    x, y, z = (float(v) for v in axis)
    return [
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ]


def _rotate(R, v) -> list[np.ndarray]:
    """R v for the rotations R (entries (N,)) and one vector v (3,) or v[c] (N,) each."""
    return [R[a][0] * v[0] + R[a][1] * v[1] + R[a][2] * v[2] for a in range(3)]


def _compose(R, E) -> list[list[np.ndarray]]:
    """R E, entry by entry (either factor may be a constant 3×3 matrix)."""
    return [[R[a][0] * E[0][c] + R[a][1] * E[1][c] + R[a][2] * E[2][c] for c in range(3)]
            for a in range(3)]  # fmt: skip


def chain_to(tree, body: int) -> list[int]:
    """The bodies from the vehicle (0) to ``body``, parents first."""
    path = [int(body)]
    while path[-1] != 0:
        path.append(int(tree.parent[path[-1]]))
    return path[::-1]


def end_effector_positions(tree, zetas: np.ndarray) -> np.ndarray:
    """End-effector positions (N, 3) in the inertial NED frame, m, of the rows of ``zetas``.

    ``tree`` is the plant's :class:`uvms.model.build.Tree`; ``zetas`` (N, n)
    generalized positions (validated by the caller).
    """
    R = vehicle_rotations(tree.vtype, zetas)
    p = [np.array(zetas[:, a], dtype=float) for a in range(3)]
    for b in chain_to(tree, tree.ee_body)[1:]:
        plc_R = np.asarray(tree.plc_R[b], dtype=float)
        axis = np.asarray(tree.axis[b], dtype=float)
        q = zetas[:, int(tree.dof[b])]
        step = _rotate(R, np.asarray(tree.plc_p[b], dtype=float))  # R_p p_plc
        R = _compose(R, plc_R)  # R_p R_plc
        if int(tree.jtype[b]) == 1:  # revolute: E = R_plc Rot(a, q), r = p_plc
            R = _compose(R, axis_rotations(axis, q))
        else:  # prismatic: E = R_plc, r = p_plc + R_plc a q
            slide = _rotate(R, axis)
            step = [step[a] + slide[a] * q for a in range(3)]
        p = [p[a] + step[a] for a in range(3)]
    off = _rotate(R, np.asarray(tree.ee_offset, dtype=float))
    return np.stack([p[a] + off[a] for a in range(3)], axis=1)
