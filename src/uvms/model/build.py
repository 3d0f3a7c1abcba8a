"""Assemble a UVMS from a model file: Pinocchio model and flat kernel arrays.

The arm's URDF is parsed by Pinocchio (``buildModelFromXML``) and appended
to a vehicle base joint at the mount pose:

* ``"4dof"``: a planar joint (x, y, ψ; body-frame velocity) then a prismatic
  z joint, so roll and pitch are held. Pinocchio's ``v`` is
  ``[u, v, r, w, q̇…]``; :attr:`Tree.vperm` maps it to ξ = [u, v, w, r, q̇…].
* ``"6dof"``: a free-flyer; Pinocchio's ``v`` is the body twist
  [u, v, w, p, q, r] = ξ[:6] and the attitude is a quaternion, converted
  from the ZYX Euler angles of ζ.

Locked joints are removed with ``buildReducedModel`` (held at their lock
position); links joined by fixed joints are merged by Pinocchio into their
parent's body. The kernel's bodies are the vehicle (body 0) and one body
per movable arm joint, in Pinocchio's (depth-first) joint order, which is
also the order of the arm DOFs in ζ and ξ.

Spatial quantities are [linear; angular] (SNAME [X, Y, Z, K, M, N]), in
the body frame, about the body origin.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, PhysicsError
from .spec import LinkHydro, ModelFile


def skew(a: np.ndarray) -> np.ndarray:
    """S(a), with S(a) b = a × b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rpy_matrix(rpy) -> np.ndarray:
    """URDF/ZYX rotation Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def spatial_inertia(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """6×6 rigid spatial inertia [lin; ang] about the frame origin."""
    c = skew(com)
    out = np.zeros((6, 6))
    out[:3, :3] = mass * np.eye(3)
    out[:3, 3:] = -mass * c
    out[3:, :3] = mass * c
    out[3:, 3:] = inertia_com - mass * c @ c
    return out


def motion_transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """X with V_child = X V_parent, for a child frame at (R, p) in the parent."""
    X = np.zeros((6, 6))
    X[:3, :3] = R.T
    X[:3, 3:] = -R.T @ skew(p)
    X[3:, 3:] = R.T
    return X


def strip_added_inertia(origin, direction, length: float, per_length: float) -> np.ndarray:
    """Added-mass spatial inertia of a slender cylinder by strip theory.

    Each strip ds at p = origin + s·d adds the transverse added mass
    ``per_length·ds·(I − d dᵀ)``; its spatial inertia is
    ``[I, −S(p)]ᵀ A [I, −S(p)]``. The integrand is quadratic in s, so a
    3-point Gauss rule is exact.
    """
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    o = np.asarray(origin, float)
    a_t = per_length * (np.eye(3) - np.outer(d, d))
    x, w = np.polynomial.legendre.leggauss(3)
    out = np.zeros((6, 6))
    for xi, wi in zip(x, w, strict=True):
        s = 0.5 * length * (xi + 1.0)
        b = np.hstack([np.eye(3), -skew(o + s * d)])
        out += 0.5 * length * wi * b.T @ a_t @ b
    return out


@dataclass(frozen=True)
class Options:
    """Plant options that are not part of a model file.

    hydrodynamics : False gives the bare rigid body: no added mass, damping
        (hydrodynamic or joint friction), restoring forces or current.
    restoring : include weight and buoyancy g(ζ).
    current : (3,) m/s, constant ocean current, NED.
    """

    hydrodynamics: bool = True
    restoring: bool = True
    current: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Tree:
    """Flat description of the UVMS tree for the kernels (see module doc).

    nb bodies, n DOFs. Body 0 is the vehicle. Per body b ≥ 1: ``parent[b]``,
    ``jtype[b]`` (1 revolute, 2 prismatic), ``dof[b]`` its ξ index,
    ``plc_R, plc_p`` its joint frame in the parent body frame at q = 0,
    ``axis[b]`` the joint axis in its own frame; ``ncol[b]`` bounds the
    ξ columns its Jacobian can have (ancestors come first).
    """

    vtype: int
    n: int
    names: tuple[str, ...]
    units: tuple[str, ...]
    body_names: tuple[str, ...]
    parent: np.ndarray
    jtype: np.ndarray
    dof: np.ndarray
    ncol: np.ndarray
    plc_R: np.ndarray
    plc_p: np.ndarray
    axis: np.ndarray
    inertia_rb: np.ndarray
    inertia_a: np.ndarray
    weight: np.ndarray
    buoyancy: np.ndarray
    cg: np.ndarray
    cb: np.ndarray
    strip_body: np.ndarray
    strip_pts: np.ndarray
    strip_dir: np.ndarray
    strip_coef: np.ndarray
    veh_lin_damp: np.ndarray
    veh_quad_damp: np.ndarray
    joint_damp: np.ndarray
    armature: np.ndarray
    current: np.ndarray
    ee_body: int
    ee_offset: np.ndarray
    pin_joint: np.ndarray = field(repr=False)
    pin_q: tuple = field(repr=False)
    vperm: np.ndarray = field(repr=False)
    link_hydro: tuple = ()
    #: (n,) joint position stops (rad or m; ±inf: none; the vehicle DOFs have none)
    q_lower: np.ndarray | None = None
    q_upper: np.ndarray | None = None

    @property
    def nb(self) -> int:
        return len(self.parent)


def _urdf_collision_cylinders(xml: str) -> dict[str, tuple]:
    """Link name -> (radius, length, axis, origin) of its first collision cylinder."""
    out = {}
    root = ET.fromstring(xml)
    for link in root.findall("link"):
        for col in link.findall("collision"):
            cyl = col.find("geometry/cylinder")
            if cyl is None:
                continue
            o = col.find("origin")
            xyz = np.zeros(3)
            rpy = np.zeros(3)
            if o is not None:
                xyz = np.array([float(v) for v in o.get("xyz", "0 0 0").split()])
                rpy = np.array([float(v) for v in o.get("rpy", "0 0 0").split()])
            r, length = float(cyl.get("radius")), float(cyl.get("length"))
            ax = rpy_matrix(rpy)[:, 2]
            out[link.get("name")] = (r, length, ax, xyz - 0.5 * length * ax)
            break
    return out


def _read_urdf(spec: ModelFile, base_dir: Path | None, urdf_text: str | None, source: str):
    path = None
    if urdf_text is None:
        from ..io import read_input_text

        path = (base_dir or Path(".")) / spec.arm.urdf
        if not path.exists():
            raise ConfigError(
                f"{source}: arm.urdf = {spec.arm.urdf!r}: cannot read {path} (no such file); "
                "give a path relative to the model file"
            )
        urdf_text = read_input_text(path, f"{source}: arm.urdf")
    where = str(path) if path is not None else f"{source}: arm.urdf"
    try:
        ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise ConfigError(f"{where}: not valid XML ({exc}); fix the URDF") from None
    from .checks import check_urdf

    check_urdf(urdf_text, where)
    return urdf_text, where


def _base_model(vtype: str):
    import pinocchio as pin  # loads on first use: start-up time of `import uvms.model`

    model = pin.Model()
    if vtype == "4dof":
        planar = model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "vehicle_planar")
        base = model.addJoint(planar, pin.JointModelPZ(), pin.SE3.Identity(), "vehicle_heave")
    else:
        base = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "vehicle")
    return model, base


def assemble(spec: ModelFile, options: Options, *, base_dir: Path | None = None,
             urdf_text: str | None = None, source: str = "model"):  # fmt: skip
    """Build the Pinocchio model and the kernel :class:`Tree` of a model file.

    Returns
    -------
    model : pinocchio.Model, gravity zero (weight and buoyancy are explicit).
    tree : Tree
    """
    import pinocchio as pin  # loads on first use: start-up time of `import uvms.model`

    veh = spec.vehicle
    model, base = _base_model(veh.dofs)
    I_cg = np.array(veh.inertia, float)
    model.appendBodyToJoint(
        base, pin.Inertia(veh.mass, np.array(veh.r_g, float), I_cg), pin.SE3.Identity()
    )
    foam = veh.trim_foam
    if foam is not None and foam.volume > 0 and foam.density > 0:  # issue 18: trim foam's mass
        m_foam = foam.density * foam.volume  # a point mass at the foam's centre
        inertia = pin.Inertia(m_foam, np.array(foam.position, float), np.zeros((3, 3)))
        model.appendBodyToJoint(base, inertia, pin.SE3.Identity())
    vframe = model.addFrame(pin.Frame("vehicle", base, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    cyl: dict = {}
    arm = spec.arm
    if arm is not None:
        urdf_text, where = _read_urdf(spec, base_dir, urdf_text, source)
        arm_model = _parse_urdf(urdf_text, where)
        root = ET.fromstring(urdf_text)
        children = {j.find("child").get("link") for j in root.findall("joint")}
        roots = [lk.get("name") for lk in root.findall("link") if lk.get("name") not in children]
        if arm.base_link is not None and roots and arm.base_link != roots[0]:
            raise ConfigError(
                f"{where}: arm.base_link = {arm.base_link!r} is not the URDF's root link "
                f"{roots[0]!r}; give the root or drop base_link"
            )
        for j in range(1, arm_model.njoints):
            short = arm_model.joints[j].shortname()
            if arm_model.joints[j].nv != 1:
                raise ConfigError(
                    f"{where}: joint {arm_model.names[j]!r} is a {short} joint; an arm may have "
                    "only revolute, continuous, prismatic and fixed joints (a floating or planar "
                    "joint belongs to the vehicle): make it fixed or remove it"
                )
        mount = pin.SE3(rpy_matrix(arm.mount_rpy), np.array(arm.mount_xyz))
        model = pin.appendModel(model, arm_model, vframe, mount)
        cyl = _urdf_collision_cylinders(urdf_text)
        urdf_joints = [arm_model.names[j] for j in range(1, arm_model.njoints)]
        bad = sorted(set(arm.lock) - set(urdf_joints))
        if bad:
            fixed = {j.get("name") for j in root.findall("joint") if j.get("type") == "fixed"}
            why = "fixed already" if set(bad) <= fixed else "not movable joints of the URDF"
            raise ConfigError(
                f"{where}: arm.lock names {bad}, {why}; movable joints: {urdf_joints}"
            )
        if arm.lock:
            q_ref = pin.neutral(model)
            ids = []
            for name in arm.lock:
                jid = model.getJointId(name)
                ids.append(jid)
                jm = model.joints[jid]
                val = arm.lock_positions.get(name, 0.0)
                if jm.nq == 2:
                    q_ref[jm.idx_q : jm.idx_q + 2] = [math.cos(val), math.sin(val)]
                else:
                    q_ref[jm.idx_q] = val
            model = pin.buildReducedModel(model, ids, q_ref)
        from .checks import check_dof_name, check_drives

        check_drives(spec, urdf_joints, list(arm.lock), dict(arm.joint_names), where)
        for urdf_name, dof_name in arm.joint_names.items():
            check_dof_name(dof_name, f"{where}: arm.joint_names.{urdf_name}")
        unknown = sorted(set(arm.joint_names) | set(arm.joint_damping) | set(arm.armature))
        unknown = [k for k in unknown if k != "default" and k not in urdf_joints]
        if unknown:
            raise ConfigError(
                f"{where}: arm joint_names/joint_damping/armature name {unknown}, not movable "
                f"joints of the URDF; valid: {urdf_joints}"
            )
    elif spec.drives:
        raise ConfigError(
            f"{source}: [[drives]] names {[d.joint for d in spec.drives]}, but the model has no "
            "[arm]; remove the [[drives]] entries"
        )
    model.gravity = pin.Motion.Zero()
    return model, _tree(spec, options, model, base, cyl, source)


def _parse_urdf(urdf_text: str, where: str):
    """Pinocchio's model of a URDF; urdfdom's own stderr lines go into the message
    (on failure) or a warning (on success), never straight to the terminal."""
    import warnings

    import pinocchio as pin

    from .checks import captured_stderr, clean_native_message

    native: list = []
    try:
        with captured_stderr(native):
            arm_model = pin.buildModelFromXML(urdf_text)
    except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
        said = clean_native_message("".join(native))
        extra = f"; the parser said: {said}" if said else ""
        raise ConfigError(
            f"{where}: Pinocchio cannot parse the URDF ({exc}{extra}); fix it"
        ) from None
    said = clean_native_message("".join(native))
    if said:
        warnings.warn(f"{where}: the URDF parser said: {said}", stacklevel=2)
    return arm_model


def _tree(spec: ModelFile, opt: Options, model, base: int, cyl: dict, source: str) -> Tree:
    import pinocchio as pin  # loads on first use: start-up time of `import uvms.model`

    veh, arm = spec.vehicle, spec.arm
    vtype = 6 if veh.dofs == "6dof" else 4
    nvv = vtype
    g, rho = spec.gravity, spec.water_density
    hydro = opt.hydrodynamics
    restoring = hydro and opt.restoring
    joints = list(range(base, model.njoints))  # pin joint of each body
    nbody = len(joints)
    body_of = {j: b for b, j in enumerate(joints)}
    n = nvv + nbody - 1
    if vtype == 4:
        names = ["x", "y", "z", "psi"]
        units = ["m", "m", "m", "rad"]
    else:
        names = ["x", "y", "z", "phi", "theta", "psi"]
        units = ["m", "m", "m", "rad", "rad", "rad"]
    rename = arm.joint_names if arm is not None else {}
    parent = np.full(nbody, -1, dtype=np.int64)
    jtype = np.zeros(nbody, dtype=np.int64)
    dof = np.full(nbody, -1, dtype=np.int64)
    ncol = np.full(nbody, nvv, dtype=np.int64)
    plc_R = np.zeros((nbody, 3, 3))
    plc_p = np.zeros((nbody, 3))
    axis = np.zeros((nbody, 3))
    plc_R[0] = np.eye(3)
    data = model.createData()
    q0 = pin.neutral(model)
    pin.forwardKinematics(model, data, q0)
    pin_q = []
    vperm = np.empty(model.nv, dtype=np.int64)
    if vtype == 4:
        vperm[:4] = [0, 1, 3, 2]  # ξ index of pin v [u, v, r, w]
    else:
        vperm[:6] = np.arange(6)
    for b in range(1, nbody):
        jid = joints[b]
        jm = model.joints[jid]
        parent[b] = body_of[model.parents[jid]]
        dof[b] = nvv + b - 1
        if jm.idx_v - (nvv) != b - 1:
            raise PhysicsError(
                "internal: Pinocchio joint order is not depth-first"
            )  # pragma: no cover
        vperm[jm.idx_v] = dof[b]
        ncol[b] = dof[b] + 1
        S = np.array(data.joints[jid].S).reshape(6)
        if np.linalg.norm(S[3:]) > 0.5:
            jtype[b], axis[b] = 1, S[3:]
            units.append("rad")
        else:
            jtype[b], axis[b] = 2, S[:3]
            units.append("m")
        pl = model.jointPlacements[jid]
        plc_R[b], plc_p[b] = pl.rotation, pl.translation
        pin_q.append((jm.idx_q, jm.nq))
        names.append(rename.get(model.names[jid], model.names[jid]))
    if len(set(names)) != len(names):
        raise ConfigError(f"{source}: DOF names {names} are not unique; fix arm.joint_names")

    inertia_rb = np.array([model.inertias[j].matrix() for j in joints])
    mass = np.array([model.inertias[j].mass for j in joints])
    cg = np.array([model.inertias[j].lever for j in joints])
    inertia_a = np.zeros((nbody, 6, 6))
    buoy = np.zeros(nbody)
    bmom = np.zeros((nbody, 3))
    if hydro:
        inertia_a[0] = np.array(veh.added_mass, float)
    buoy[0] = spec.buoyancy()
    bmom[0] = buoy[0] * np.array(veh.r_b, float)
    foam = veh.trim_foam
    if foam is not None and foam.volume > 0:  # issue 18: the trim foam's buoyancy at its centre
        b_foam = rho * g * foam.volume
        buoy[0] += b_foam
        bmom[0] += b_foam * np.array(foam.position, float)
    strips_b, strips_p, strips_d, strips_k = [], [], [], []
    link_hydro = []
    if arm is not None:
        given = {lk.name: lk for lk in arm.links}
        frame_links = {
            f.name: f for f in model.frames if f.type == pin.FrameType.BODY and f.name != "vehicle"
        }
        bad = sorted(set(given) - set(frame_links))
        if bad:
            raise ConfigError(
                f"{source}: arm.links names {bad}, not links of the URDF; valid: "
                f"{sorted(frame_links)}"
            )
        xg, wg = np.polynomial.legendre.leggauss(arm.strips)
        for lname, fr in frame_links.items():
            if lname in given:
                lk = given[lname]
            elif lname in cyl:
                r, length, ax, org = cyl[lname]
                lk = LinkHydro(name=lname, radius=r, length=length, axis=tuple(ax),
                               origin=tuple(org))  # fmt: skip
            else:
                continue
            b = body_of.get(fr.parentJoint)
            if b is None:  # a link on the vehicle body (arm base): part of body 0
                b = 0
            Rf, pf = fr.placement.rotation, fr.placement.translation
            if b == 0 and fr.parentJoint != base:
                continue  # pragma: no cover
            d_l = np.array(lk.axis, float) / np.linalg.norm(lk.axis)
            o_l = np.array(lk.origin, float)
            d = Rf @ d_l
            o = Rf @ o_l + pf
            vol = lk.displaced_volume
            if vol is None:
                vol = math.pi * lk.radius**2 * lk.length
            cb_l = lk.center_of_buoyancy
            cb = o + 0.5 * lk.length * d if cb_l is None else Rf @ np.array(cb_l, float) + pf
            buoy[b] += rho * g * vol
            bmom[b] += rho * g * vol * cb
            link_hydro.append((lname, b, lk, o, d))  # o, d in body b's frame
            if not hydro:
                continue
            per_len = lk.added_mass_coefficient * rho * math.pi * lk.radius**2
            inertia_a[b] += strip_added_inertia(o, d, lk.length, per_len)
            for xi_, wi in zip(xg, wg, strict=True):
                k = 0.5 * rho * lk.drag_coefficient * 2.0 * lk.radius * 0.5 * lk.length * wi
                if k == 0.0:
                    continue
                strips_b.append(b)
                strips_p.append(o + 0.5 * lk.length * (xi_ + 1.0) * d)
                strips_d.append(d)
                strips_k.append(k)
    cb = np.where(buoy[:, None] > 0, bmom / np.where(buoy > 0, buoy, 1.0)[:, None], cg)
    weight = mass * g
    if not restoring:
        weight = np.zeros(nbody)
        buoy = np.zeros(nbody)
    joint_damp = np.zeros(n)
    armature = np.zeros(n)
    if arm is not None:
        for b in range(1, nbody):
            urdf_name = model.names[joints[b]]
            jd = arm.joint_damping.get(urdf_name, arm.joint_damping.get("default", 0.0))
            joint_damp[dof[b]] = jd if hydro else 0.0
            armature[dof[b]] = arm.armature.get(urdf_name, arm.armature.get("default", 0.0))
    veh_lin = np.array(veh.linear_damping, float) + np.diag(veh.linear_damping_fill)
    veh_lin = veh_lin if hydro else np.zeros((6, 6))
    veh_quad = np.array(veh.quadratic_damping, float) if hydro else np.zeros(6)
    ee_body, ee_off = 0, np.zeros(3)
    if arm is not None:
        ee_name = arm.end_effector
        if ee_name is None:
            ee_name = [f.name for f in model.frames if f.type == pin.FrameType.BODY][-1]
        if not model.existFrame(ee_name):
            raise ConfigError(
                f"{source}: arm.end_effector = {ee_name!r} is not a link or frame of the URDF"
            )
        fr = model.frames[model.getFrameId(ee_name)]
        ee_body = body_of.get(fr.parentJoint, 0)
        ee_off = np.array(fr.placement.translation)
    q_lower, q_upper = _position_limits(model, joints, dof, n, arm)
    body_names = ["vehicle"] + [model.names[j] for j in joints[1:]]
    for name, arr in (("rigid inertia", inertia_rb), ("added mass", inertia_a)):
        if not np.all(np.isfinite(arr)):
            raise PhysicsError(
                f"{source}: the plant's {name} is not finite: a mass, length, diameter or "
                "density is too large to compute with; use physical values"
            )
    return Tree(
        vtype=vtype,
        n=n,
        names=tuple(names),
        units=tuple(units),
        body_names=tuple(body_names),
        parent=parent,
        jtype=jtype,
        dof=dof,
        ncol=ncol,
        plc_R=plc_R,
        plc_p=plc_p,
        axis=axis,
        inertia_rb=inertia_rb,
        inertia_a=inertia_a,
        weight=weight,
        buoyancy=buoy,
        cg=cg,
        cb=cb,
        strip_body=np.array(strips_b, dtype=np.int64),
        strip_pts=np.array(strips_p, float).reshape(-1, 3),
        strip_dir=np.array(strips_d, float).reshape(-1, 3),
        strip_coef=np.array(strips_k, float),
        veh_lin_damp=veh_lin,
        veh_quad_damp=veh_quad,
        joint_damp=joint_damp,
        armature=armature,
        current=np.array(opt.current, float) if hydro else np.zeros(3),
        ee_body=ee_body,
        ee_offset=ee_off,
        pin_joint=np.array(joints, dtype=np.int64),
        pin_q=tuple(pin_q),
        vperm=vperm,
        link_hydro=tuple(link_hydro),
        q_lower=q_lower,
        q_upper=q_upper,
    )


def _position_limits(model, joints, dof, n: int, arm) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) position stops per DOF from the URDF limits Pinocchio read (issue 18).

    Only one-coordinate joints (revolute with limits, prismatic) have them; a
    continuous joint, a vehicle DOF or ``arm.position_limits = false`` gives ±inf.
    """
    lo = np.full(n, -np.inf)
    hi = np.full(n, np.inf)
    if arm is None or not arm.position_limits:
        return lo, hi
    lower = np.asarray(model.lowerPositionLimit, float)
    upper = np.asarray(model.upperPositionLimit, float)
    for b in range(1, len(joints)):
        jm = model.joints[int(joints[b])]
        if jm.nq != 1:
            continue
        a, c = float(lower[jm.idx_q]), float(upper[jm.idx_q])
        if abs(a) < 1e300 and abs(c) < 1e300 and a < c:
            lo[dof[b]], hi[dof[b]] = a, c
    return lo, hi
