"""The UVMS plant: Eq. (1)–(3) as pure functions of state and input.

A :class:`UVMS` is frozen once built: no method changes it, and no state is
stored in it. For a 4-DOF vehicle ``ζ = [x, y, z, ψ, q…]`` and
``ξ = [u, v, w, r, q̇…]``; for a 6-DOF vehicle ``ζ = [x, y, z, φ, θ, ψ, q…]``
(ZYX Euler angles, NED) and ``ξ = [u, v, w, p, q, r, q̇…]``. Positions in m,
angles in rad, body-frame velocities in m/s and rad/s. Generalized forces τ
are ``[X, Y, Z, (K, M,) N, τ_j…]`` in N and N·m, the vehicle's in the body
frame. See ``docs/models.md``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ConfigError, PhysicsError, ShapeError
from . import kernels, reference
from .build import Options, Tree, assemble


class UVMS:
    """An underwater vehicle-manipulator system built from a model file.

    Build one with :func:`uvms.model.load` (or :func:`uvms.model.paper_uvms`).

    Attributes
    ----------
    dof : int, n.
    dof_names, dof_units : tuple of str, length n.
    vehicle_dofs : ``"4dof"`` or ``"6dof"``.
    body_names : tuple of str, ``"vehicle"`` then one per movable arm joint.
    spec : :class:`uvms.model.spec.ModelFile`, the validated model file.
    options : :class:`uvms.model.build.Options`.
    params : the paper's :class:`~uvms.model.params.UVMSParams` for
        ``paper-uvms`` built from parameters, else None.

    Notes
    -----
    ``forward_dynamics`` and ``mass_matrix`` use the Pinocchio reference
    path; the simulator uses the compiled path (:mod:`uvms.model.kernels`)
    via :attr:`packed`, which the tests hold to the reference.
    """

    def __init__(self, pin_model, tree: Tree, spec, options: Options, *, params=None,
                 source: str = "model"):  # fmt: skip
        self._pin_model = pin_model
        self._tree = tree
        self._spec = spec
        self._options = options
        self._params = params
        self._source = source
        self.dof = tree.n
        self.dof_names = tree.names
        self.dof_units = tree.units
        self.vehicle_dofs = "6dof" if tree.vtype == 6 else "4dof"
        self.body_names = tree.body_names
        self._nvv = tree.vtype
        self._check_mass()
        packed = kernels.pack(tree)
        for a in packed:
            a.setflags(write=False)
        self._packed = packed

    def _check_mass(self) -> None:
        """Every DOF must carry inertia, else M is singular: name the joint and the fix."""
        import pinocchio as pin  # loads on first use: start-up time of `import uvms.model`

        q = pin.neutral(self._pin_model)
        m = pin.crba(self._pin_model, self._pin_model.createData(), q)
        diag = np.empty(self.dof)
        diag[self._tree.vperm] = np.diag(m)
        diag += self._tree.armature
        scale = max(1.0, float(np.max(np.abs(diag))))
        for i in range(self._nvv, self.dof):
            if not diag[i] > 1e-12 * scale:
                raise PhysicsError(
                    f"{self._source}: arm joint {self.dof_names[i]!r} moves no mass (its rigid "
                    "M_ii is 0, so M is singular); add the link's <inertial> in the URDF or "
                    f'lock it: [arm] lock = ["{self.dof_names[i]}"]'
                )

    def __setattr__(self, name, value):
        if hasattr(self, "_packed"):
            raise AttributeError("a UVMS is frozen; build a new one with uvms.model.load(...)")
        super().__setattr__(name, value)

    @property
    def params(self):
        return self._params

    @property
    def spec(self):
        return self._spec

    @property
    def options(self) -> Options:
        return self._options

    @property
    def tree(self) -> Tree:
        return self._tree

    @property
    def pinocchio_model(self):
        """The rigid-body Pinocchio model (gravity zero; a copy)."""
        return self._pin_model.copy()

    @property
    def packed(self) -> tuple:
        """Read-only parameter arrays for the compiled kernels."""
        return self._packed

    def _data(self):
        return self._pin_model.createData()

    def _state(self, name: str, value) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.shape != (self.dof,):
            raise ShapeError(f"{name} must have shape ({self.dof},), got {arr.shape}")
        return arr

    # --- dynamics -------------------------------------------------------
    def _mf(self, zeta, xi):
        return reference.mass_and_force(self._pin_model, self._data(), self._tree, zeta, xi)

    def mass_matrix(self, zeta) -> np.ndarray:
        """M(ζ), n×n, rigid plus added mass plus armature (Eq. 1), in ξ order."""
        zeta = self._state("zeta", zeta)
        return self._mf(zeta, np.zeros(self.dof))[0]

    def generalized_forces(self, zeta, xi, t: float = 0.0) -> np.ndarray:
        """−(C(ζ,ξ)ξ + D(ζ,ξ)ξ + g(ζ)), the plant's own forces besides τ, (n,)."""
        return self._mf(self._state("zeta", zeta), self._state("xi", xi))[1]

    def forward_dynamics(self, zeta, xi, tau, t: float = 0.0) -> np.ndarray:
        """ξ̇ = M⁻¹(τ − Cξ − Dξ − g), Eq. (1). ``tau`` includes any external force (−τ_d)."""
        zeta, xi, tau = self._state("zeta", zeta), self._state("xi", xi), self._state("tau", tau)
        m, f = self._mf(zeta, xi)
        return np.linalg.solve(m, f + tau)

    def forward_dynamics_fast(self, zeta, xi, tau) -> np.ndarray:
        """Compiled ξ̇ (same physics as :meth:`forward_dynamics`)."""
        out = np.empty(self.dof)
        kernels.forward_dynamics(
            self._state("zeta", zeta), self._state("xi", xi), self._state("tau", tau),
            self._packed, out,
        )  # fmt: skip
        return out

    def mass_and_force_fast(self, zeta, xi) -> tuple[np.ndarray, np.ndarray]:
        """Compiled M(ζ) and f = −(b + D + g)."""
        n = self.dof
        M, f = np.empty((n, n)), np.empty(n)
        kernels.mass_and_bias(self._state("zeta", zeta), self._state("xi", xi), self._packed, M, f)
        return M, f

    # --- kinematics -----------------------------------------------------
    def kinematics_jacobian(self, zeta) -> np.ndarray:
        """J(ζ) of Eqs. (2)–(3): ζ̇ = J ξ, n×n.

        4-DOF: the yaw rotation of (u, v). 6-DOF: Fossen's diag(R(Θ), T(Θ)),
        with T the Euler-angle rate transform. Raises
        :class:`~uvms.errors.PhysicsError` within 0.06° of θ = ±90°, where T
        is singular.
        """
        zeta = self._state("zeta", zeta)
        j = np.eye(self.dof)
        if self._nvv == 4:
            c, s = np.cos(zeta[3]), np.sin(zeta[3])
            j[:2, :2] = [[c, -s], [s, c]]
            return j
        phi, theta = zeta[3], zeta[4]
        ct = math.cos(theta)
        if abs(ct) < kernels.GIMBAL_COS:
            raise PhysicsError(
                f"pitch theta = {math.degrees(theta):.4f} deg is at +-90 deg, where the ZYX Euler "
                "angle rates are undefined (Fossen's T(Theta) is singular); keep |theta| < 89.9 deg"
            )
        R = np.empty((3, 3))
        kernels.vehicle_rotation(6, zeta, R)
        cf, sf, tt = math.cos(phi), math.sin(phi), math.tan(theta)
        j[:3, :3] = R
        j[3:6, 3:6] = [[1, sf * tt, cf * tt], [0, cf, -sf], [0, sf / ct, cf / ct]]
        return j

    def zeta_dot(self, zeta, xi) -> np.ndarray:
        """ζ̇ = J(ζ) ξ, (n,)."""
        return self.kinematics_jacobian(zeta) @ self._state("xi", xi)

    def body_poses(self, zeta) -> tuple[np.ndarray, np.ndarray]:
        """World-from-body rotation (nb, 3, 3) and origin (nb, 3) of every body, NED, m.

        Bodies are :attr:`body_names`: the vehicle (origin O), then one per
        movable arm joint (its joint frame).
        """
        zeta = self._state("zeta", zeta)
        nb_ = self._tree.nb
        R, pos = np.empty((nb_, 3, 3)), np.empty((nb_, 3))
        V, C = np.empty((nb_, 6)), np.empty((nb_, 6))
        J = np.empty((nb_, 6, self.dof))
        kernels.kinematics(zeta, np.zeros(self.dof), self._packed, R, pos, V, C, J)
        return R, pos

    def end_effector_position(self, zeta) -> np.ndarray:
        """End-effector position in the inertial (NED) frame, m, (3,)."""
        R, pos = self.body_poses(zeta)
        b = self._tree.ee_body
        return pos[b] + R[b] @ self._tree.ee_offset

    def end_effector_positions(self, zetas: np.ndarray) -> np.ndarray:
        """:meth:`end_effector_position` of every row of ``zetas`` (N, n): (N, 3), m.

        The same compiled kinematics pass and the same arithmetic per row as
        :meth:`end_effector_position`, so the values are bit-for-bit the same
        (the run records in ``tests/test_behaviour_golden.py`` hash them), with
        the work arrays allocated once rather than per row: a run's log has
        tens of thousands of rows. The loop only runs the kinematics and keeps
        the end-effector body's pose; ``pos + R @ offset`` is then one stacked
        ``matmul`` over all rows (numpy's matmul does each row as the single
        case does: 0.12 → 0.08 s CPU for 20,000 rows of ``paper-sim``).
        """
        zetas = np.asarray(zetas, dtype=float)
        if zetas.size == 0:
            return np.empty((0, 3))
        if zetas.ndim != 2 or zetas.shape[1] != self.dof:
            raise ShapeError(f"zetas must have shape (N, {self.dof}), got {zetas.shape}")
        nb_, n = self._tree.nb, self.dof
        R, pos = np.empty((nb_, 3, 3)), np.empty((nb_, 3))
        V, C, J = np.empty((nb_, 6)), np.empty((nb_, 6)), np.empty((nb_, 6, n))
        xi0, packed, kin = np.zeros(n), self._packed, kernels.kinematics
        b, off = self._tree.ee_body, self._tree.ee_offset
        R_b, p_b = np.empty((len(zetas), 3, 3)), np.empty((len(zetas), 3))
        R_ee, p_ee = R[b], pos[b]  # views: every kinematics pass refills them
        for k in range(len(zetas)):
            kin(zetas[k], xi0, packed, R, pos, V, C, J)
            R_b[k], p_b[k] = R_ee, p_ee
        return p_b + R_b @ off

    def potential_energy(self, zeta) -> float:
        """Σ_b (B_b z_CB,b − W_b z_CG,b), J (NED: z is depth, so sinking lowers it)."""
        R, pos = self.body_poses(zeta)
        t = self._tree
        z_cg = pos[:, 2] + np.einsum("bj,bj->b", R[:, 2, :], t.cg)
        z_cb = pos[:, 2] + np.einsum("bj,bj->b", R[:, 2, :], t.cb)
        return float(np.sum(t.buoyancy * z_cb - t.weight * z_cg))

    def energy(self, zeta, xi) -> float:
        """Kinetic energy ½ξᵀMξ plus the potential of weight and buoyancy, J."""
        zeta, xi = self._state("zeta", zeta), self._state("xi", xi)
        kinetic = 0.5 * xi @ self.mass_matrix(zeta) @ xi
        return float(kinetic + self.potential_energy(zeta))

    def diagonal_inertia(self, zeta) -> np.ndarray:
        """M_ii(ζ), the diagonal of the mass matrix, (n,) — for Eq. (22)."""
        return np.diag(self.mass_matrix(zeta)).copy()

    def drawing_geometry(self) -> dict:
        """The shapes to draw each body with, in its own frame (plain arrays, m).

        Keys: ``vehicle_box`` (3,) hull length, width, height centred on the
        vehicle origin (the model's ``vehicle.shape.box``); ``cylinder_body``
        (nc,) int, the body each link cylinder belongs to, with
        ``cylinder_origin`` (nc, 3), ``cylinder_axis`` (nc, 3),
        ``cylinder_length`` (nc,) and ``cylinder_radius`` (nc,) — the
        strip-theory cylinders the hydrodynamics use; ``joint_body`` (nj,) int
        and ``joint_axis`` (nj, 3), each joint in its body's frame; ``ee_body``
        and ``ee_offset`` (3,), the end effector; and, where the model has
        thrusters, ``thruster_position``/``thruster_direction`` (nt, 3) in the
        vehicle frame, ``thruster_f_min``/``thruster_f_max`` (nt,) N and
        ``thruster_names``.
        """
        t = self._tree
        cyl = [(b, o, d, lk) for _, b, lk, o, d in t.link_hydro]
        box = self._spec.vehicle.shape.box
        if box is None and self._params is not None:
            box = self._params.vehicle.size
        out = {
            "vehicle_box": np.array(box if box is not None else (0.5, 0.4, 0.3), float),
            "cylinder_body": np.array([c[0] for c in cyl], int),
            "cylinder_origin": np.array([c[1] for c in cyl], float).reshape(-1, 3),
            "cylinder_axis": np.array([c[2] for c in cyl], float).reshape(-1, 3),
            "cylinder_length": np.array([c[3].length for c in cyl], float),
            "cylinder_radius": np.array([c[3].radius for c in cyl], float),
            "joint_body": np.arange(1, t.nb),
            "joint_axis": np.array(t.axis[1:], float).reshape(-1, 3),
            "ee_body": int(t.ee_body),
            "ee_offset": np.array(t.ee_offset, float),
        }
        th = self._spec.thrusters
        if th:
            out["thruster_position"] = np.array([x.position for x in th], float)
            from .spec import unit_direction

            out["thruster_direction"] = np.array([unit_direction(x.direction) for x in th])
            out["thruster_f_min"], out["thruster_f_max"] = self.thrust_limits()
            out["thruster_names"] = tuple(x.name for x in th)
        return out

    # --- actuators ------------------------------------------------------
    @property
    def vehicle_axes(self) -> tuple[int, ...]:
        """Spatial axes [X, Y, Z, K, M, N] of the vehicle DOFs (4-DOF: X, Y, Z, N)."""
        return (0, 1, 2, 3, 4, 5) if self._nvv == 6 else (0, 1, 2, 5)

    def thruster_matrix(self) -> np.ndarray:
        """Thruster configuration matrix B (n_vehicle_dofs, n_thrusters): τ_v = B f.

        Column j is [d_j; r_j × d_j] (unit direction d, position r, body
        frame) restricted to :attr:`vehicle_axes`, Fossen's T(α) for fixed
        thrusters.
        """
        cols = []
        from .spec import unit_direction

        for t in self._spec.thrusters:
            d = unit_direction(t.direction)
            r = np.array(t.position, float)
            cols.append(np.concatenate([d, np.cross(r, d)]))
        B = np.array(cols, float).reshape(-1, 6).T
        return B[list(self.vehicle_axes)]

    def thrust_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(f_min, f_max) per thruster, N."""
        from ..actuation.pwm import thruster_limits

        return thruster_limits(self._spec)

    def wrench_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Per vehicle axis, the least and greatest generalized force the thrusters give
        on that axis alone (each thruster at whichever limit helps), N or N·m."""
        B = self.thruster_matrix()
        lo, hi = self.thrust_limits()
        a, b = B * lo, B * hi
        return np.minimum(a, b).sum(axis=1), np.maximum(a, b).sum(axis=1)

    def torque_limits(self) -> np.ndarray:
        """Joint torque (force) limits, N·m or N, one per arm DOF; inf where none is given.

        ``[[drives]] torque_limit`` if given, else the URDF's ``<limit effort>``.
        """
        eff = np.asarray(self._pin_model.effortLimit, float)
        out = np.full(self.dof - self._nvv, np.inf)
        model = self._pin_model
        drives = {d.joint: d.torque_limit for d in self._spec.drives}
        rename = self._spec.arm.joint_names if self._spec.arm is not None else {}
        for k, jid in enumerate(self._tree.pin_joint[1:].tolist()):
            name = model.names[jid]
            iv = model.joints[jid].idx_v
            e = eff[iv] if iv < len(eff) else np.inf
            if np.isfinite(e) and e > 0:
                out[k] = e
            for key in (name, rename.get(name, name)):
                if drives.get(key) is not None:
                    out[k] = drives[key]
        return out

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint position stops per DOF (rad or m), ±inf where there is none
        (vehicle DOFs, continuous joints): the URDF's ``<limit lower upper>`` (issue 18)."""
        t = self._tree
        if t.q_lower is None:
            return np.full(self.dof, -np.inf), np.full(self.dof, np.inf)
        return np.array(t.q_lower, float), np.array(t.q_upper, float)

    def apply_joint_stops(self, zeta, xi) -> bool:
        """Python twin of the kernels' joint stops (in place; True if a stop acted).

        A joint past its stop is put on it; a velocity into the stop is removed by
        the impulse of least kinetic-energy change, ξ ← ξ − M⁻¹e_j ξ_j/(M⁻¹)_jj.
        """
        lo, hi = self.position_limits()
        over, under = zeta > hi, zeta < lo
        if not (over.any() or under.any()):
            return False
        zeta[over], zeta[under] = hi[over], lo[under]
        Minv = np.linalg.inv(self.mass_matrix(zeta))
        for _ in range(4):
            into = ((zeta >= hi) & (xi > 0)) | ((zeta <= lo) & (xi < 0))
            if not into.any():
                break
            for j in np.flatnonzero(into):
                xi -= Minv[:, j] * (xi[j] / Minv[j, j])
                xi[j] = 0.0
        return True

    def generalized_limits(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lo, hi) per DOF: :meth:`wrench_limits` on the vehicle, ±:meth:`torque_limits` on
        the joints; None if the model has no thrusters."""
        if not self._spec.thrusters:
            return None
        wl, wh = self.wrench_limits()
        tl = self.torque_limits()
        return np.concatenate([wl, -tl]), np.concatenate([wh, tl])

    def check(self) -> list[str]:
        """Problems a model file cannot carry in its schema, as messages (empty: fine).

        M must be positive definite at rest; if the model has thrusters they
        must span every vehicle DOF.
        """
        msgs = []
        M = self.mass_matrix(np.zeros(self.dof))
        if np.linalg.eigvalsh(M).min() <= 0:
            msgs.append("the mass matrix at rest is not positive definite")
        return msgs

    def unactuated_dofs(self, controlled=None) -> list[str]:
        """Vehicle DOFs (of the ``controlled`` ones; all if None) the thrusters cannot
        produce independently of the other controlled ones (empty: all can; no thrusters:
        empty). The one test both ``uvms model check`` and a thruster-actuated run use:
        DOF i is producible iff B's rows of the controlled DOFs have full rank."""
        if not self._spec.thrusters:
            return []
        nvv = self._nvv
        ctrl = np.ones(nvv, bool) if controlled is None else np.asarray(controlled, bool)[:nvv]
        B = self.thruster_matrix()[ctrl]
        names = [self.dof_names[i] for i in np.flatnonzero(ctrl)]
        if not B.shape[0]:
            return []
        rank = np.linalg.matrix_rank(B)
        if rank == B.shape[0]:
            return []
        return [
            names[i]
            for i in range(len(names))
            if not np.any(B[i]) or np.linalg.matrix_rank(np.delete(B, i, axis=0)) == rank
        ]

    # --- derived models -------------------------------------------------
    def with_model_error(self, *, added_mass: float = 1.0, damping: float = 1.0,
                         link_mass: float = 1.0) -> UVMS:  # fmt: skip
        """A controller's model of this plant, with scale factors applied.

        ``added_mass`` scales every body's added mass (vehicle M_A and the
        links' strip-theory C_a); ``damping`` the vehicle's D_l and D_q, the
        links' drag and the joints' friction; ``link_mass`` the arm links'
        rigid inertias and weights (and their buoyancy with them, so neutral
        links stay neutral). Geometry, vehicle mass, current are unchanged.
        """
        import pinocchio as pin  # loads on first use: start-up time of `import uvms.model`

        for name, v in (("added_mass", added_mass), ("damping", damping),
                        ("link_mass", link_mass)):  # fmt: skip
            if not (np.isfinite(v) and v > 0):
                raise PhysicsError(f"model error factor {name} must be finite and > 0, got {v!r}")
        t = self._tree
        rb = t.inertia_rb.copy()
        rb[1:] *= link_mass
        w, b = t.weight.copy(), t.buoyancy.copy()
        w[1:] *= link_mass
        b[1:] *= link_mass
        tree = dataclasses.replace(
            t,
            inertia_rb=rb,
            inertia_a=t.inertia_a * added_mass,
            weight=w,
            buoyancy=b,
            strip_coef=t.strip_coef * damping,
            veh_lin_damp=t.veh_lin_damp * damping,
            veh_quad_damp=t.veh_quad_damp * damping,
            joint_damp=t.joint_damp * damping,
        )
        model = self._pin_model.copy()
        for jid in t.pin_joint[1:]:
            i = model.inertias[int(jid)]
            model.inertias[int(jid)] = pin.Inertia(
                link_mass * i.mass, i.lever.copy(), link_mass * i.inertia.copy()
            )
        return UVMS(model, tree, self._spec, self._options, source=self._source)


def from_spec(spec, options: Options | None = None, *, base_dir=None, urdf_text=None,
              source: str = "model", params=None) -> UVMS:  # fmt: skip
    """Build a :class:`UVMS` from a validated :class:`~uvms.model.spec.ModelFile`."""
    options = options or Options()
    if not isinstance(options, Options):
        raise ConfigError(f"options must be an Options, got {type(options).__name__}")
    model, tree = assemble(spec, options, base_dir=base_dir, urdf_text=urdf_text, source=source)
    return UVMS(model, tree, spec, options, params=params, source=source)
