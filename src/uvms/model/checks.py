"""Checks of a model's URDF and model file that Pinocchio and the schema do not make.

Pinocchio's URDF parser (urdfdom) turns a NaN, infinite or non-numeric
``<mass>`` into a massless link, accepts an inertia tensor that no rigid body
has, a zero joint axis, and prints its own errors on the C++ ``stderr``.
Every check here raises :class:`uvms.errors.PhysicsError` (a physically
impossible value) or :class:`uvms.errors.ConfigError` naming the URDF
element, the value and the fix, before Pinocchio sees the file.

Bounds (SI units): a link's mass is at most :data:`MAX_LINK_MASS` kg and its
principal moments at most :data:`MAX_LINK_INERTIA` kg·m²; a collision
cylinder's radius and length at most :data:`MAX_CYLINDER` m.
"""

from __future__ import annotations

import contextlib
import difflib
import math
import os
import re
import tempfile
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import ConfigError, PhysicsError

#: kg: a manipulator link (the heaviest work-class arms weigh a few hundred kg in all)
MAX_LINK_MASS = 1e4
#: kg·m²
MAX_LINK_INERTIA = 1e4
#: m: radius and length of a link's collision cylinder
MAX_CYLINDER = 100.0

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _number(text, where: str, what: str) -> float:
    """``text`` as a finite float, else a :class:`ConfigError` naming ``where``/``what``."""
    if text is None:
        raise ConfigError(f"{where}: {what} is missing; give a number")
    try:
        x = float(text)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: {what} = {text!r} is not a number") from None
    if not math.isfinite(x):
        raise PhysicsError(f"{where}: {what} = {text!r} is not finite; give a finite number")
    return x


def _vector(text, where: str, what: str, default: str = "0 0 0") -> np.ndarray:
    parts = (default if text is None else text).split()
    if len(parts) != 3:
        raise ConfigError(
            f"{where}: {what} = {text!r} must be three numbers separated by spaces (x y z)"
        )
    return np.array([_number(p, where, what) for p in parts])


def check_urdf(urdf_text: str, where: str) -> None:
    """Refuse a URDF whose inertial values, joint axes or collision cylinders are impossible.

    Per ``<link><inertial>``: the mass is a finite number in [0, MAX_LINK_MASS] kg
    (0 only for a massless helper link), the six inertia entries are finite, the
    tensor is positive definite when the mass is positive (all zero when it is 0),
    and its principal moments satisfy the triangle inequality I1 + I2 >= I3 (a rigid
    body's moments do). Per ``<joint>``: a movable joint's ``<axis>`` is a non-zero
    finite 3-vector. Per ``<collision><geometry><cylinder>``: radius and length are
    finite, positive and at most MAX_CYLINDER m, and ``<origin>`` has three numbers.
    """
    root = ET.fromstring(urdf_text)
    for link in root.findall("link"):
        name = link.get("name")
        iner = link.find("inertial")
        if iner is not None:
            _check_inertial(iner, f"{where}: link {name!r}")
        for col in link.findall("collision"):
            cyl = col.find("geometry/cylinder")
            if cyl is None:
                continue
            at = f"{where}: link {name!r} <collision><cylinder>"
            for key in ("radius", "length"):
                v = _number(cyl.get(key), at, key)
                if not 0 < v <= MAX_CYLINDER:
                    raise PhysicsError(
                        f"{at}: {key} = {cyl.get(key)!r} m must be > 0 and at most "
                        f"{MAX_CYLINDER:g} m"
                    )
            o = col.find("origin")
            if o is not None:
                _vector(o.get("xyz"), at, "origin xyz")
                _vector(o.get("rpy"), at, "origin rpy")
    for joint in root.findall("joint"):
        if joint.get("type") in ("fixed", "floating", "planar"):
            continue
        ax = joint.find("axis")
        at = f"{where}: joint {joint.get('name')!r}"
        if ax is not None:
            a = _vector(ax.get("xyz"), at, "<axis> xyz", "1 0 0")
            if not np.any(a):
                raise PhysicsError(
                    f"{at}: <axis xyz={ax.get('xyz')!r}> is the zero vector; give the "
                    "direction the joint turns (or slides) about, e.g. '0 0 1'"
                )


def _check_inertial(iner, at: str) -> None:
    m_el = iner.find("mass")
    mass = 0.0 if m_el is None else _number(m_el.get("value"), at, "<mass value>")
    if mass < 0:
        raise PhysicsError(f"{at}: <mass value={m_el.get('value')!r}> kg is negative; a mass "
                           "is >= 0")  # fmt: skip
    if mass > MAX_LINK_MASS:
        raise PhysicsError(
            f"{at}: <mass value={m_el.get('value')!r}> kg is over {MAX_LINK_MASS:g} kg, not a "
            "manipulator link; give the mass in kg"
        )
    o = iner.find("origin")
    if o is not None:
        _vector(o.get("xyz"), at, "<inertial><origin> xyz")
        _vector(o.get("rpy"), at, "<inertial><origin> rpy")
    i_el = iner.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    vals = {k: 0.0 for k in keys}
    if i_el is not None:
        vals = {k: _number(i_el.get(k, "0"), at, f"<inertia {k}>") for k in keys}
    tensor = np.array([[vals["ixx"], vals["ixy"], vals["ixz"]],
                       [vals["ixy"], vals["iyy"], vals["iyz"]],
                       [vals["ixz"], vals["iyz"], vals["izz"]]])  # fmt: skip
    shown = ", ".join(f"{k}={vals[k]:g}" for k in keys)
    if mass == 0:
        if np.any(tensor):
            raise PhysicsError(f"{at}: mass 0 with a non-zero inertia ({shown}); give the "
                               "link's mass, or zero inertia for a massless link")  # fmt: skip
        return
    if np.abs(tensor).max() > MAX_LINK_INERTIA:
        raise PhysicsError(f"{at}: <inertia> ({shown}) has an entry over {MAX_LINK_INERTIA:g} "
                           "kg m^2, not a manipulator link; give kg m^2")  # fmt: skip
    eig = np.linalg.eigvalsh(tensor)
    if eig[0] <= 0:
        raise PhysicsError(
            f"{at}: <inertia> ({shown}) is not positive definite (smallest principal moment "
            f"{eig[0]:.4g} kg m^2); no rigid body has it: check the products of inertia"
        )
    tol = 1e-9 * eig[2]
    if eig[0] + eig[1] < eig[2] - tol:
        raise PhysicsError(
            f"{at}: <inertia> ({shown}) breaks the triangle inequality (principal moments "
            f"{eig[0]:.4g} + {eig[1]:.4g} < {eig[2]:.4g} kg m^2); no rigid body has it"
        )


@contextlib.contextmanager
def captured_stderr(out: list):
    """Capture what C/C++ code writes to file descriptor 2 (urdfdom's ``Error:`` lines)
    into ``out`` (one string), instead of the terminal."""
    import sys

    with contextlib.suppress(Exception):
        sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 (embedded interpreters): nothing to capture
        yield
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace"))


def clean_native_message(text: str) -> str:
    """urdfdom's lines without the build paths (``at line 123 in /project/...``)."""
    lines = []
    for line in text.splitlines():
        line = re.sub(r"\s*at line \d+ in \S+", "", line).strip()
        if line and line not in lines:
            lines.append(line)
    return "; ".join(lines)


def check_drives(spec, movable: list[str], locked: list[str], rename: dict, where: str) -> None:
    """Every ``[[drives]]`` entry names a movable, unlocked arm joint (URDF name or its
    ``arm.joint_names`` name); else :class:`ConfigError` with the nearest valid name."""
    valid = [j for j in movable if j not in locked]
    valid_all = valid + [rename[j] for j in valid if j in rename]
    renamed_locked = locked + [rename[j] for j in locked if j in rename]
    for d in spec.drives:
        if d.joint in valid_all:
            continue
        if d.joint in renamed_locked:
            raise ConfigError(
                f"{where}: [[drives]] joint = {d.joint!r} is locked (arm.lock), so it has no "
                "drive; remove the [[drives]] entry or unlock the joint"
            )
        close = difflib.get_close_matches(d.joint, valid_all, n=1, cutoff=0.5)
        close = close or [v for v in valid_all if v.lower() == d.joint.lower()]
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ConfigError(
            f"{where}: [[drives]] joint = {d.joint!r} is not a movable joint of the arm; "
            f"valid: {valid_all}.{hint}"
        )


def check_dof_name(name: str, where: str) -> None:
    """A DOF name (``arm.joint_names`` value) becomes column names (``NAME_rad``): it must be
    a non-empty identifier."""
    if not isinstance(name, str) or not _IDENT.fullmatch(name):
        raise ConfigError(
            f"{where}: DOF name {name!r} is not an identifier (letters, digits and '_', not "
            "starting with a digit); it names trajectory columns such as NAME_rad"
        )
