"""The model-file schema: a UVMS described by a TOML file and a URDF.

A model file has a ``[vehicle]`` table (Fossen/SNAME notation), an optional
``[arm]`` table naming a URDF, and optional ``[[thrusters]]`` and
``[[drives]]`` arrays (see ``docs/models.md`` for every field, its unit and
its frame). The schemas are frozen pydantic models with ``extra="forbid"``:
an unknown key is an error, never ignored.

Frames: inertial NED; vehicle body frame x forward, y starboard, z down,
origin O. Spatial 6-vectors and 6×6 matrices are in SNAME order
``[X, Y, Z, K, M, N] × [u, v, w, p, q, r]``.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

# strict, as in scenarios: a TOML integer is a valid float, a string or a boolean is not
FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
PosFloat = Annotated[float, Field(strict=True, gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(strict=True, ge=0, allow_inf_nan=False)]
Three = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
Six = tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat]
Matrix3 = tuple[Three, Three, Three]
Matrix6 = tuple[Six, Six, Six, Six, Six, Six]

_ZERO6 = tuple(tuple(0.0 for _ in range(6)) for _ in range(6))
#: Rows/columns of the 6×6 vehicle matrices used by each vehicle type.
VEHICLE_AXES = {"4dof": (0, 1, 2, 5), "6dof": (0, 1, 2, 3, 4, 5)}


class Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)


def _symmetric(name: str, a: np.ndarray, tol: float = 1e-9) -> None:
    if not np.allclose(a, a.T, rtol=tol, atol=tol * max(1.0, float(np.abs(a).max()))):
        raise ValueError(f"{name} must be symmetric; make entry [i][j] equal entry [j][i]")


def _min_eig(a: np.ndarray) -> float:
    with np.errstate(all="ignore"):
        sym = 0.5 * (a + a.T)
    if not np.all(np.isfinite(sym)):
        raise ValueError("matrix entries are too large to compute with; use physical values")
    return float(np.linalg.eigvalsh(sym).min())


class Shape(Strict):
    """Drawing geometry only (no physics)."""

    box: tuple[PosFloat, PosFloat, PosFloat] | None = None


class VehicleSpec(Strict):
    """``[vehicle]``: the rigid vehicle and its hydrodynamics.

    ``inertia`` is about the CG in body axes (kg·m²); ``added_mass`` (M_A),
    ``linear_damping`` (D_l, positive = dissipative) are 6×6 about O;
    ``quadratic_damping`` is the diagonal of D_q with force d·|ν_r|·ν_r.
    Exactly one of ``buoyancy`` (N) and ``displaced_volume`` (m³).
    """

    dofs: Literal["4dof", "6dof"]
    mass: PosFloat
    inertia: Matrix3
    r_g: Three = (0.0, 0.0, 0.0)
    r_b: Three = (0.0, 0.0, 0.0)
    buoyancy: NonNegFloat | None = None
    displaced_volume: NonNegFloat | None = None
    added_mass: Matrix6 = _ZERO6
    linear_damping: Matrix6 = _ZERO6
    quadratic_damping: tuple[
        NonNegFloat, NonNegFloat, NonNegFloat, NonNegFloat, NonNegFloat, NonNegFloat
    ] = (0.0,) * 6
    shape: Shape = Shape()
    trim_foam: TrimFoamSpec | None = None
    #: issue 18: diagonal linear damping added to ``linear_damping`` for DOFs its source did not
    #: identify (N s/m, N m s; e.g. another identification's sway, roll and yaw), kept apart so
    #: that the identified matrix stays as published
    linear_damping_fill: tuple[
        NonNegFloat, NonNegFloat, NonNegFloat, NonNegFloat, NonNegFloat, NonNegFloat
    ] = (0.0,) * 6

    @field_validator("inertia")
    @classmethod
    def _inertia_pd(cls, v):
        a = np.array(v, float)
        _symmetric("vehicle.inertia", a)
        if _min_eig(a) <= 0:
            raise ValueError(
                f"vehicle.inertia must be positive definite (smallest eigenvalue "
                f"{_min_eig(a):.4g} kg m^2); give the inertia about the CG in body axes"
            )
        return v

    @model_validator(mode="after")
    def _check(self):
        if (self.buoyancy is None) == (self.displaced_volume is None):
            raise ValueError(
                "vehicle: give exactly one of 'buoyancy' (N) and 'displaced_volume' (m^3)"
            )
        axes = list(VEHICLE_AXES[self.dofs])
        ma = np.array(self.added_mass, float)
        _symmetric("vehicle.added_mass", ma)
        sub = ma[np.ix_(axes, axes)]
        if _min_eig(sub) < -1e-9 * max(1.0, float(np.abs(sub).max())):
            raise ValueError(
                f"vehicle.added_mass (M_A) must be positive semi-definite on the {self.dofs} "
                f"axes (smallest eigenvalue {_min_eig(sub):.4g}); check the signs: M_A holds "
                "-X_udot etc. as positive numbers"
            )
        dl = np.array(self.linear_damping, float)[np.ix_(axes, axes)]
        if _min_eig(dl) < -1e-9 * max(1.0, float(np.abs(dl).max())):
            raise ValueError(
                f"vehicle.linear_damping must be dissipative (symmetric part positive "
                f"semi-definite, smallest eigenvalue {_min_eig(dl):.4g}); D_l holds -X_u etc. "
                "as positive numbers"
            )
        return self


class LinkHydro(Strict):
    """``[[arm.links]]``: strip-theory cylinder of one URDF link (link frame)."""

    name: str
    radius: PosFloat
    length: PosFloat
    axis: Three = (0.0, 0.0, 1.0)
    origin: Three = (0.0, 0.0, 0.0)
    added_mass_coefficient: NonNegFloat = 1.0
    drag_coefficient: NonNegFloat = 1.2
    displaced_volume: NonNegFloat | None = None
    center_of_buoyancy: Three | None = None

    @field_validator("axis")
    @classmethod
    def _unit(cls, v):
        n = float(np.linalg.norm(v))
        if n == 0:
            raise ValueError("arm.links.axis must be a non-zero vector (it is normalised)")
        return v


class ArmSpec(Strict):
    """``[arm]``: a URDF mounted on the vehicle."""

    urdf: str
    mount_xyz: Three = (0.0, 0.0, 0.0)
    mount_rpy: Three = (0.0, 0.0, 0.0)
    base_link: str | None = None
    end_effector: str | None = None
    lock: list[str] = []
    lock_positions: dict[str, FiniteFloat] = {}
    joint_names: dict[str, str] = {}
    joint_damping: dict[str, NonNegFloat] = {}
    armature: dict[str, NonNegFloat] = {}
    #: issue 18: the URDF's joint position limits act as stops (false: the joints pass them)
    position_limits: bool = True
    strips: Annotated[int, Field(ge=1, le=16)] = 4
    links: list[LinkHydro] = []

    @model_validator(mode="after")
    def _check(self):
        bad = sorted(set(self.lock_positions) - set(self.lock))
        if bad:
            raise ValueError(
                f"arm.lock_positions names {bad}, which are not in arm.lock; add them to lock"
            )
        names = [lk.name for lk in self.links]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"arm.links lists {dup} more than once; give one entry per link")
        return self


class ThrusterDynamicsSpec(Strict):
    """``[thrusters.dynamics]``: the thrust response to the curve's thrust (issue 18).

    ``kind = "first_order"`` with ``time_constant`` (s): τ ḟ + f = f_curve.
    ``kind = "transfer_function"`` with ``num`` and ``den``, polynomial
    coefficients in s, highest power first: F(s) = num(s)/den(s) f_curve(s).
    """

    kind: Literal["first_order", "transfer_function"]
    time_constant: PosFloat | None = None
    num: list[FiniteFloat] | None = None
    den: list[FiniteFloat] | None = None

    @model_validator(mode="after")
    def _check_dynamics(self):
        return _check_thruster_dynamics(self)


def _check_thruster_dynamics(d: ThrusterDynamicsSpec) -> ThrusterDynamicsSpec:
    if d.kind == "first_order":
        if d.time_constant is None or d.num is not None or d.den is not None:
            raise ValueError(
                "thrusters.dynamics: kind = 'first_order' takes time_constant (s) only"
            )
        return d
    if d.num is None or d.den is None or d.time_constant is not None:
        raise ValueError(
            "thrusters.dynamics: kind = 'transfer_function' takes num and den (coefficients "
            "in s, highest power first) only"
        )
    den = np.trim_zeros(np.array(d.den, float), "f")
    num = np.trim_zeros(np.array(d.num, float), "f")
    if den.size < 2 or num.size == 0:
        raise ValueError(
            f"thrusters.dynamics: den = {list(d.den)} must have degree >= 1 and num = "
            f"{list(d.num)} must not be zero"
        )
    if num.size > den.size:
        raise ValueError(
            f"thrusters.dynamics: num = {list(d.num)} has a higher degree than den = "
            f"{list(d.den)}; a thruster's response must be proper"
        )
    poles = np.roots(den)
    if np.any(poles.real >= 0):
        raise ValueError(
            f"thrusters.dynamics: den = {list(d.den)} has poles {np.round(poles, 4).tolist()} "
            "not in the left half plane; a thruster's response must be stable"
        )
    gain = float(np.polyval(num, 0.0) / np.polyval(den, 0.0))
    if abs(gain - 1.0) > 1e-3:
        raise ValueError(
            f"thrusters.dynamics: the static gain num(0)/den(0) is {gain:.6g}, not 1; the "
            "curve gives the steady thrust, so scale num to a unit gain"
        )
    return d


class ThrusterSpec(Strict):
    """``[[thrusters]]``: one thruster, body frame.

    A plain thruster takes newtons within ``[f_min, f_max]``. A thruster with a
    ``curve`` (issue 18; e.g. ``"t200"``, Blue Robotics' published thrust against
    ESC pulse width and voltage) is commanded in µs within ``pwm_range``; its
    thrust limits then come from the curve at the model's ``battery_voltage``,
    ``pwm_deadband`` (µs either side of 1500) adds zero thrust around neutral, and
    ``dynamics`` lags the thrust.
    """

    name: str
    position: Three
    direction: Three
    f_min: FiniteFloat | None = None
    f_max: FiniteFloat | None = None
    time_constant: NonNegFloat = 0.0
    deadband: NonNegFloat = 0.0
    curve: str | None = None
    pwm_range: tuple[FiniteFloat, FiniteFloat] | None = None
    pwm_deadband: NonNegFloat | None = None
    dynamics: ThrusterDynamicsSpec | None = None

    @model_validator(mode="after")
    def _check_pwm(self):
        return _check_pwm_thruster(self)

    @model_validator(mode="after")
    def _check(self):
        if not any(self.direction):
            raise ValueError(f"thruster {self.name}: direction must be a non-zero vector")
        if self.curve is not None:
            return self
        if self.f_min is None or self.f_max is None:
            raise ValueError(
                f"thruster {self.name}: give f_min and f_max (N), or a curve (e.g. curve = "
                "'t200') whose limits follow from the battery voltage"
            )
        if not self.f_min < self.f_max:
            raise ValueError(
                f"thruster {self.name}: f_min = {self.f_min} N must be below f_max = {self.f_max} N"
            )
        return self


def _check_pwm_thruster(t: ThrusterSpec) -> ThrusterSpec:
    """A curve thruster's PWM keys (issue 18); plain thrusters must not use them."""
    pwm_keys = [k for k in ("pwm_range", "pwm_deadband", "dynamics") if getattr(t, k) is not None]
    if t.curve is None:
        if pwm_keys:
            raise ValueError(
                f"thruster {t.name}: {', '.join(pwm_keys)} need a curve (e.g. curve = 't200')"
            )
        return t
    from ..actuation.pwm import CURVES

    if t.curve not in CURVES:
        raise ValueError(
            f"thruster {t.name}: curve = {t.curve!r} is not known; valid: {sorted(CURVES)}"
        )
    if t.f_min is not None or t.f_max is not None:
        raise ValueError(
            f"thruster {t.name}: with curve = {t.curve!r} the limits follow from the curve at "
            "battery_voltage; remove f_min and f_max"
        )
    if t.time_constant or t.deadband:
        raise ValueError(
            f"thruster {t.name}: with a curve give the lag as [thrusters.dynamics] and the "
            "deadband as pwm_deadband (µs), not time_constant / deadband"
        )
    lo, hi = CURVES[t.curve].pwm_min, CURVES[t.curve].pwm_max
    if t.pwm_range is not None:
        a, b = t.pwm_range
        if not (lo <= a < 1500.0 < b <= hi):
            raise ValueError(
                f"thruster {t.name}: pwm_range = {list(t.pwm_range)} µs must lie within the "
                f"curve's {lo:g}..{hi:g} µs and contain the neutral 1500 µs"
            )
    if t.pwm_deadband is not None and t.pwm_deadband >= 300.0:
        raise ValueError(
            f"thruster {t.name}: pwm_deadband = {t.pwm_deadband:g} µs leaves no thrust; use "
            "well under 300 µs (the T200's own is about 30 µs)"
        )
    return t


class TrimFoamSpec(Strict):
    """``[vehicle.trim_foam]``: buoyancy foam fixed to the vehicle (issue 18).

    ``volume`` m³ of foam of ``density`` kg/m³ centred at ``position`` (body
    frame, m): it adds its weight ρ_foam V g at ``position`` and its buoyancy
    ρ_water V g there too. ``volume = 0`` is the untrimmed vehicle.
    """

    volume: NonNegFloat = 0.0
    density: NonNegFloat = 0.0
    position: Three = (0.0, 0.0, 0.0)


class DriveSpec(Strict):
    """``[[drives]]``: the drive of one arm joint."""

    joint: str
    torque_limit: PosFloat | None = None


class ModelFile(Strict):
    """A whole model file."""

    name: str
    description: str = ""
    water_density: PosFloat = 1000.0
    gravity: PosFloat = 9.81
    vehicle: VehicleSpec
    arm: ArmSpec | None = None
    thrusters: list[ThrusterSpec] = []
    drives: list[DriveSpec] = []
    #: V, the thrusters' supply (issue 18): a ``curve`` thruster's thrust depends on it
    battery_voltage: PosFloat | None = None

    @model_validator(mode="after")
    def _battery(self):
        curves = [t for t in self.thrusters if t.curve is not None]
        if not curves:
            return self
        if self.battery_voltage is None:
            raise ValueError(
                f"thrusters {[t.name for t in curves]} have a curve: give battery_voltage (V)"
            )
        from ..actuation.pwm import CURVES

        for t in curves:
            c = CURVES[t.curve]
            if not c.v_min <= self.battery_voltage <= c.v_max:
                raise ValueError(
                    f"battery_voltage = {self.battery_voltage:g} V is outside the "
                    f"{c.v_min:g}..{c.v_max:g} V of curve {t.curve!r}'s published data; "
                    "the thrust there is unknown"
                )
        return self

    @model_validator(mode="after")
    def _unique(self):
        for what, names in (
            ("thrusters", [t.name for t in self.thrusters]),
            ("drives", [d.joint for d in self.drives]),
        ):
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"{what}: {dup} appear more than once; names must be unique")
        return self

    @model_validator(mode="after")
    def _bounds(self):
        _physical_bounds(self)
        return self

    def buoyancy(self) -> float:
        """Vehicle buoyancy, N."""
        v = self.vehicle
        if v.buoyancy is not None:
            return float(v.buoyancy)
        return float(self.water_density * self.gravity * v.displaced_volume)


# --- physical bounds (issue 20): values that pass the types but no vehicle has -------

#: kg/m³: fresh water 1000, sea water about 1025, the densest natural brines about 1230
WATER_DENSITY_RANGE = (900.0, 1300.0)
#: m/s²: Earth 9.78-9.83; the range admits other bodies' oceans (Europa 1.3)
GRAVITY_RANGE = (1.0, 30.0)
#: kg: the heaviest vehicle a model file may describe (work-class ROVs weigh about 5 t)
MAX_VEHICLE_MASS = 1e5
#: the vehicle's buoyancy is within these factors of its own weight
BUOYANCY_RATIO = (0.05, 20.0)
#: an added-mass entry is at most this factor times the vehicle's mass (kg, kg m, kg m²)
ADDED_MASS_RATIO = 100.0


def unit_direction(d) -> np.ndarray:
    """``d / |d|``; entries so large that |d| overflows are scaled by max |d_i| first."""
    a = np.asarray(d, float)
    n = np.linalg.norm(a)
    if not np.isfinite(n):
        a = a / np.abs(a).max()
        n = np.linalg.norm(a)
    return a / n


def _physical_bounds(m: ModelFile) -> None:
    """Refuse values a model file's types admit but no UVMS has (names the key and range)."""
    lo, hi = WATER_DENSITY_RANGE
    if not lo <= m.water_density <= hi:
        raise ValueError(
            f"water_density = {m.water_density:g} kg/m^3 is outside {lo:g}..{hi:g} (fresh water "
            "1000, sea water about 1025)"
        )
    lo, hi = GRAVITY_RANGE
    if not lo <= m.gravity <= hi:
        raise ValueError(f"gravity = {m.gravity:g} m/s^2 is outside {lo:g}..{hi:g} (Earth 9.81)")
    v = m.vehicle
    if v.mass > MAX_VEHICLE_MASS:
        raise ValueError(
            f"vehicle.mass = {v.mass:g} kg is over {MAX_VEHICLE_MASS:g} kg; give the mass in kg"
        )
    weight = v.mass * m.gravity
    b = m.buoyancy()
    lo, hi = BUOYANCY_RATIO
    if not lo * weight <= b <= hi * weight:
        key = "buoyancy" if v.buoyancy is not None else "displaced_volume"
        val = v.buoyancy if v.buoyancy is not None else v.displaced_volume
        raise ValueError(
            f"vehicle.{key} = {val:g} gives a buoyancy of {b:.4g} N against the vehicle's weight "
            f"{weight:.4g} N; it must lie within {lo:g}..{hi:g} times the weight (a UVMS is "
            "near neutral): check the unit (N, m^3)"
        )
    ma = np.abs(np.array(v.added_mass, float))
    if ma.max() > ADDED_MASS_RATIO * v.mass:
        i, j = np.unravel_index(int(np.argmax(ma)), ma.shape)
        raise ValueError(
            f"vehicle.added_mass[{i}][{j}] = {v.added_mass[i][j]:g} is over {ADDED_MASS_RATIO:g} "
            f"times the vehicle's mass ({v.mass:g} kg); give M_A in kg, kg m, kg m^2"
        )
