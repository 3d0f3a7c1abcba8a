"""Typed, frozen scenario schemas (pydantic, ``extra="forbid"``).

A scenario file (TOML) has the tables ``[plant]``, ``[controller]``,
``[trajectory]``, ``[disturbance]``, ``[simulation]`` and ``[analysis]``,
plus optional ``[actuation]``, ``[sensing]`` and ``[output]``. Unknown keys are errors.
Controllers register their own schema by ``kind`` (see
:func:`register_controller`), so a new controller is a new file.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from contextvars import ContextVar
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    ValidationInfo,
    field_validator,
    model_validator,
)

from ..model.params import DOF_NAMES, GRAVITY, ArmParams, UVMSParams, VehicleParams
from ..sensing.sensors import POOL_VELOCITY_CUTOFF_HZ

# strict: a TOML integer is a valid float, a boolean or a string is not
FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
PosFloat = Annotated[float, Field(strict=True, gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(strict=True, ge=0, allow_inf_nan=False)]
#: a float that may be ``inf`` (e.g. "no limit"), never a boolean or a string
PosFloatOrInf = Annotated[float, Field(strict=True, gt=0)]
Fraction = Annotated[float, Field(strict=True, ge=0, lt=1, allow_inf_nan=False)]
Mask = list[StrictBool]

#: why each gain of a time-delay or model-based law must not be negative
GAIN_REASONS = {
    "K_P": "K_P multiplies the position error (1/s²); a negative K_P pushes the DOF away from "
    "its reference",
    "K_D": "K_D multiplies the velocity error (1/s); a negative K_D feeds energy into the loop",
    "Mbar_prime": "M̄′ = M̄/T estimates the inertia (kg/s, kg·m²/s, V·s/rad for volt-driven "
    "joints), which is positive; a negative M̄′ reverses every command",
    "Mbar": "M̄ estimates the inertia (kg, kg·m²), which is positive; a negative M̄ reverses "
    "every command",
}


def nonnegative_gains(*names: str):
    """A pydantic validator: each named per-DOF gain list has no negative entry.

    The message names the DOFs, the values and why the law needs the gain ≥ 0
    (:data:`GAIN_REASONS`).
    """

    def check(v, info: ValidationInfo):
        bad = [(i, x) for i, x in enumerate(v or ()) if x < 0]
        if bad:
            dof = [DOF_NAMES[i] if len(v) == len(DOF_NAMES) else str(i) for i, _ in bad]
            shown = ", ".join(f"{d} = {x:g}" for d, (_, x) in zip(dof, bad, strict=True))
            raise ValueError(
                f"negative entries ({shown}): {GAIN_REASONS[info.field_name]}; use values >= 0 "
                "(0 on DOFs that are not controlled)"
            )
        return v

    return field_validator(*names)(check)


#: m/s: above any natural water current (tidal races reach about 10 m/s)
FASTEST_WATER = 20.0
#: kg/m³, the densest element: no link can be denser
OSMIUM_DENSITY = 22_590.0


class Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)


#: (n, DOF names) of the plant the scenario being validated runs on; the loader sets it
#: from ``[plant] model`` (default: the paper's 9-DOF UVMS).
PLANT_DOFS: ContextVar[tuple[int, tuple[str, ...]]] = ContextVar(
    "uvms_plant_dofs", default=(len(DOF_NAMES), DOF_NAMES)
)


def dof_count() -> int:
    """Number of DOFs of the plant being validated (see :data:`PLANT_DOFS`)."""
    return PLANT_DOFS.get()[0]


def _length(n: int | None = None):
    """Validator: exactly ``n`` entries; None = one per DOF of the plant."""

    def check(v):
        m = dof_count() if n is None else n
        if v is not None and len(v) != m:
            raise ValueError(f"must have exactly {m} entries (one per DOF), got {len(v)}")
        return v

    return check


_V, _A, _P = VehicleParams(), ArmParams(), UVMSParams()
#: m: bounds on the paper arm's link length and diameter (sanity, not physics)
LONGEST_LINK, THICKEST_LINK = 100.0, 10.0
Four = tuple[NonNegFloat, NonNegFloat, NonNegFloat, NonNegFloat]
Five = tuple[PosFloat, PosFloat, PosFloat, PosFloat, PosFloat]
FiveNonNeg = tuple[NonNegFloat, NonNegFloat, NonNegFloat, NonNegFloat, NonNegFloat]
FiveFinite = tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat]
Three = tuple[FiniteFloat, FiniteFloat, FiniteFloat]


class VehicleConfig(Strict):
    """:class:`uvms.model.params.VehicleParams` (defaults and sources there)."""

    mass: PosFloat = _V.mass
    size: tuple[PosFloat, PosFloat, PosFloat] = _V.size
    added_mass: Four = _V.added_mass
    linear_damping: Four = _V.linear_damping
    quadratic_damping: Four = _V.quadratic_damping
    net_buoyancy: FiniteFloat = _V.net_buoyancy


class ArmConfig(Strict):
    """:class:`uvms.model.params.ArmParams` (defaults and sources there)."""

    lengths: Five = _A.lengths
    masses: Five = _A.masses
    diameters: Five = _A.diameters
    mount: Three = _A.mount
    drag_coefficient: NonNegFloat = _A.drag_coefficient
    added_mass_coefficient: NonNegFloat = _A.added_mass_coefficient
    joint_damping: FiveNonNeg = _A.joint_damping
    net_buoyancy: FiveFinite = _A.net_buoyancy
    armature: FiveNonNeg = _A.armature
    strips: Annotated[StrictInt, Field(ge=1, le=16)] = _A.strips

    @field_validator("lengths", "diameters")
    @classmethod
    def _arm_sized(cls, v, info):
        # no UVMS arm link is anywhere near this; beyond it the inertias overflow
        limit = LONGEST_LINK if info.field_name == "lengths" else THICKEST_LINK
        for i, x in enumerate(v):
            if x > limit:
                raise ValueError(
                    f"arm.{info.field_name}[{i}] = {x:g} m: a manipulator link is at most a few "
                    f"metres; use at most {limit:g} m"
                )
        return v


class PlantConfig(Strict):
    """``[plant]``: ``model = "NAME"`` or a path (see ``uvms model list``), or the paper's
    :class:`uvms.model.params.UVMSParams` keys when ``model`` is absent.

    With ``model``, ``[plant.vehicle]``, ``[plant.arm]`` etc. override the model
    file's own keys (e.g. ``plant.vehicle.mass = 14``) and are checked by the
    model-file schema when the plant is built.
    """

    model: str | None = None
    model_overrides: dict[str, Any] = {}
    hydrodynamics: StrictBool = _P.hydrodynamics
    restoring: StrictBool = _P.restoring
    #: kg/m³: fresh water 1000, sea water about 1025, the densest natural brines about 1230
    water_density: Annotated[
        float, Field(strict=True, ge=900.0, le=1300.0, allow_inf_nan=False)
    ] = _P.water_density
    current: Three = _P.current  # m/s, NED
    vehicle: VehicleConfig = VehicleConfig()
    arm: ArmConfig = ArmConfig()

    @model_validator(mode="before")
    @classmethod
    def _model_keys(cls, data):
        if isinstance(data, dict) and data.get("model") is not None:
            data = dict(data)
            keep = {"model", "model_overrides", "hydrodynamics", "restoring", "current"}
            over = dict(data.pop("model_overrides", {}) or {})
            for k in list(data):
                if k not in keep:
                    over[k] = data.pop(k)
            data["model_overrides"] = over
        return data

    @model_validator(mode="after")
    def _plausible(self):
        if self.model is not None:  # a model file's vehicle is checked by its own schema
            return self
        # Archimedes: weight + net buoyancy = ρ g V_displaced, and the hull cannot
        # displace more water than its bounding box holds
        v, rho = self.vehicle, self.water_density
        box = math.prod(v.size)  # plain floats: a huge size gives inf, not a numpy warning
        displaced = (v.mass * GRAVITY + v.net_buoyancy) / (rho * GRAVITY)
        dims = " × ".join(f"{d:g}" for d in v.size)
        if displaced < 0:
            raise ValueError(
                f"vehicle.net_buoyancy = {v.net_buoyancy:g} N is below minus the vehicle's weight "
                f"({v.mass * GRAVITY:.4g} N): the buoyancy, weight + net_buoyancy, cannot be "
                "negative"
            )
        if displaced > box * (1 + 1e-9):
            m_max = (rho * GRAVITY * box - v.net_buoyancy) / GRAVITY
            fix = (
                f"lower the mass (at most {m_max:.4g} kg here), net_buoyancy or enlarge "
                "vehicle.size"
                if m_max > 0
                else "lower net_buoyancy or enlarge vehicle.size"
            )
            raise ValueError(
                f"vehicle.mass = {v.mass:g} kg with net_buoyancy = {v.net_buoyancy:g} N means "
                f"displacing {displaced:.3g} m³ of water (Archimedes), more than its "
                f"{dims} m box holds ({box:.3g} m³): {fix}"
            )
        speed = math.hypot(*self.current)
        if speed > FASTEST_WATER:
            raise ValueError(
                f"current = {list(self.current)}: {speed:.3g} m/s is faster than any water "
                f"current (the strongest tidal races reach about 10 m/s); use at most "
                f"{FASTEST_WATER:g} m/s"
            )
        a = self.arm
        for i, (m, d, length) in enumerate(zip(a.masses, a.diameters, a.lengths, strict=True)):
            volume = math.pi * d * d / 4 * length
            density = m / volume if volume > 0 else math.inf
            if density > OSMIUM_DENSITY:
                raise ValueError(
                    f"arm.masses[{i}] = {m:g} kg in a {length:g} m × ⌀{d:g} m link is "
                    f"{density:.3g} kg/m³, denser than osmium ({OSMIUM_DENSITY:g} kg/m³), the "
                    "densest element: lower the mass or enlarge the link"
                )
        return self


# --- controllers ---------------------------------------------------------

_CONTROLLERS: dict[str, tuple[type[BaseModel], Callable[..., Any]]] = {}


def register_controller(kind: str, schema: type[BaseModel], build: Callable[..., Any]) -> None:
    """Make ``[controller] kind = "<kind>"`` valid: ``build(cfg, plant, scenario)``."""
    _CONTROLLERS[kind] = (schema, build)


def controller_kinds() -> dict[str, tuple[type[BaseModel], Callable[..., Any]]]:
    from .. import control  # noqa: F401  (registers the shipped controllers)

    return _CONTROLLERS


class DTDEConfig(Strict):
    """Eq. (11). Gains are per DOF, in ``plant.dof_names`` order."""

    kind: Literal["dtde"] = "dtde"
    T: PosFloat
    Mbar_prime: list[FiniteFloat]
    K_P: list[FiniteFloat]
    K_D: list[FiniteFloat]
    controlled: Mask | None = None
    jinv_prediction: Literal["euler", "reference", "current"] = "euler"

    _n = field_validator("Mbar_prime", "K_P", "K_D", "controlled")(_length())
    _gains = nonnegative_gains("Mbar_prime", "K_P", "K_D")


# --- trajectory, disturbance, simulation ------------------------------------


class Segment(Strict):
    """A rest-to-rest quintic move of some DOFs from ``start`` to ``end`` (s)."""

    dofs: list[str]
    start: NonNegFloat
    end: PosFloat
    to: list[FiniteFloat]

    @model_validator(mode="after")
    def _check(self):
        names = PLANT_DOFS.get()[1]
        bad = [d for d in self.dofs if d not in names]
        if bad:
            raise ValueError(f"unknown DOF name(s) {bad}; valid: {list(names)}")
        if len(self.to) != len(self.dofs):
            raise ValueError(f"'to' has {len(self.to)} entries for {len(self.dofs)} dofs")
        if self.end <= self.start:
            raise ValueError(f"end ({self.end}) must be after start ({self.start})")
        return self


class TrajectoryConfig(Strict):
    kind: Literal["waypoints"] = "waypoints"
    angle_unit: Literal["deg", "rad"] = "deg"
    initial: list[FiniteFloat]
    segments: list[Segment] = []
    #: allow segments that end after the run (a shortened run sees part of the move)
    truncate: StrictBool = False

    _n = field_validator("initial")(_length())


class DisturbanceConfig(Strict):
    kind: Literal["none", "sine"] = "none"
    gain: list[FiniteFloat] | None = None
    omega: FiniteFloat = float(np.pi / 2)
    onset: NonNegFloat = 4.0

    _n = field_validator("gain")(_length())

    @model_validator(mode="after")
    def _check(self):
        if self.kind == "sine" and self.gain is None:
            raise ValueError("kind = 'sine' needs 'gain' (one number per DOF, N / N·m)")
        return self


class SimulationConfig(Strict):
    duration: PosFloat
    integrator: Literal["rk4", "semi_implicit_euler"] = "rk4"
    substeps: Annotated[StrictInt, Field(ge=1)] = 1
    seed: Annotated[StrictInt, Field(ge=0)] = 0
    divergence_limit: PosFloat = 1e4
    #: control-period jitter: each period is T·(1 + U(−j, j)); 0 = a fixed T
    period_jitter: Fraction = 0.0


class FailureConfig(Strict):
    """One thruster stuck at zero from time ``at`` (s) on."""

    thruster: Annotated[StrictInt, Field(ge=0)]
    at: NonNegFloat


class ActuationConfig(Strict):
    """``direct``: the plant receives τ (Section IV). ``pool``: Section III.D + V.A.

    For ``pool``: vehicle commands in N / N·m go through the filter and sign
    compensator to the six thrusters (limits ``thrust_min``..``thrust_max`` N);
    joint commands are volts, clamped to ±``joint_command_limit``, into the
    Maxon drives. ``add_drive_to_plant`` adds each drive's back-EMF damping
    and reflected rotor inertia to the plant's joints.

    ``thrusters`` (with ``[plant] model``): the model file's ``[[thrusters]]``
    and ``[[drives]]`` (:class:`uvms.actuation.model_stage.ModelActuation`);
    uses ``allocator``, ``anti_windup`` and, if given, ``thrust_min``/``thrust_max``.
    """

    kind: Literal["direct", "pool", "thrusters"] = "direct"
    allocator: Literal["pinv", "bounded_lsq"] = "pinv"
    thrust_max: PosFloat = 30.0
    thrust_min: Annotated[float, Field(strict=True, lt=0, allow_inf_nan=False)] = -10.0
    thruster_time_constant: NonNegFloat = 0.0
    thruster_deadband: NonNegFloat = 0.0
    joint_command_limit: PosFloat = 5.0
    filter_cutoff_hz: Annotated[float, Field(strict=True, ge=0, allow_inf_nan=True)] = 0.0
    K_w: list[NonNegFloat] | None = None  # default: zeros
    anti_windup: StrictBool = True
    add_drive_to_plant: StrictBool = True
    failure: FailureConfig | None = None
    #: ``kind = "thrusters"`` with curve thrusters (issue 18): ``"pwm"`` commands them in µs
    #: through their curve and dynamics, ``"ideal"`` applies the allocated newtons at once
    thruster_model: Literal["pwm", "ideal"] = "pwm"

    _n = field_validator("K_w")(_length())


class SensingConfig(Strict):
    """``perfect``: the true state (Section IV). ``pool``: Section V.A sensors.

    ``pool`` measures z (1 cm), ψ (0.5°) and q1..q5 (0.03°) only; velocities
    are filtered differences of those measurements (cutoffs in Hz for
    [z, ψ, q1..q5]). ``noise_scale`` multiplies the noise (not the
    quantisation); ``dropout_rate`` is the chance a sample is missing.

    ``scaled_pool``: the same sensors on all nine DOFs (x, y get the depth
    sensor's model) with every accuracy *and* resolution multiplied by
    ``noise_scale`` (0 = exact positions), velocities always estimated
    (:class:`uvms.sensing.scaled.ScaledPoolSensing`); ``velocity_cutoff_hz``
    holds 9, 7 ([z, ψ, q1..q5], x and y take z's) or 2 (vehicle, joints)
    numbers, default 1 Hz vehicle / 5 Hz joints.

    ``rov``: depth, AHRS, gyro, DVL and joint encoders of an ROV, for any plant
    (:class:`uvms.sensing.rov.RovSensing`); its keys are those of
    :func:`uvms.sensing.rov.rov_sensing_schema`, not this table's.
    """

    kind: Literal["perfect", "pool", "scaled_pool", "rov"] = "perfect"
    depth_accuracy: PosFloat = 0.01
    compass_accuracy_deg: PosFloat = 0.5
    encoder_resolution_deg: PosFloat = 0.03
    noise_scale: NonNegFloat = 1.0
    #: None = the kind's default (pool: POOL_VELOCITY_CUTOFF_HZ; scaled_pool: 1 Hz / 5 Hz)
    velocity_cutoff_hz: list[PosFloat] | None = None
    dropout_rate: Fraction = 0.0
    #: sensor update rates, Hz (sample-and-hold); None = a fresh reading every sample
    depth_rate_hz: PosFloat | None = None
    compass_rate_hz: PosFloat | None = None

    @field_validator("velocity_cutoff_hz")
    @classmethod
    def _cutoffs(cls, v, info):
        kind = info.data.get("kind", "perfect")
        if kind == "scaled_pool":
            if v is None:
                return None
            if len(v) not in (2, 7, 9):
                raise ValueError(
                    f"with kind = 'scaled_pool' give 9, 7 ([z, psi, q1..q5]) or 2 (vehicle, "
                    f"joints) cutoffs, got {len(v)}"
                )
            return v
        if v is None:
            return list(POOL_VELOCITY_CUTOFF_HZ)
        return _length(7)(v)

    @model_validator(mode="after")
    def _scaled_pool_options(self):
        if self.kind == "rov":  # the Scenario validates such a table with the ROV schema
            raise ValueError("kind = 'rov' tables follow uvms.sensing.rov.rov_sensing_schema")
        if self.kind == "scaled_pool":
            bad = [k for k in ("dropout_rate", "depth_rate_hz", "compass_rate_hz")
                   if getattr(self, k)]  # fmt: skip
            if bad:
                raise ValueError(
                    f"kind = 'scaled_pool' has no {', '.join(bad)}; use kind = 'pool' for those"
                )
        return self


def sensing_schema(table) -> type[BaseModel]:
    """The schema of a ``[sensing]`` table: by its ``kind``, ``"rov"`` or the others."""
    if isinstance(table, dict) and table.get("kind") == "rov":
        from ..sensing.rov import rov_sensing_schema

        return rov_sensing_schema()
    return SensingConfig


class AnalysisConfig(Strict):
    steady_from: NonNegFloat = 0.0
    #: compare with the paper's Tables 2 and 3 (pool experiment)
    paper_tables: StrictBool = False


# --- [output] and run-size bounds --------------------------------------------

#: one day of simulated time; at T = 1 ms that is 8.6e7 control steps (hours of computing)
MAX_DURATION_S = 86_400.0
#: h = T/1000 resolves far faster dynamics than this plant has; more only multiplies run time
MAX_SUBSTEPS = 1000


class OutputConfig(Strict):
    """What a run writes.

    ``every``: log every N-th control step into the trajectory files (rows
    k = 0, N, 2N, ...); the metrics still use every step.
    """

    every: Annotated[int, Field(ge=1, strict=True)] = 1


def _check_run_size(sim: SimulationConfig) -> None:
    if sim.duration > MAX_DURATION_S:
        raise ValueError(
            f"simulation.duration = {sim.duration:g} s: at most {MAX_DURATION_S:g} s (one day "
            "of simulated time) per run; split a longer study into several runs"
        )
    if sim.substeps > MAX_SUBSTEPS:
        raise ValueError(
            f"simulation.substeps = {sim.substeps}: at most {MAX_SUBSTEPS} plant steps per "
            "control period (h = T/1000 already resolves this plant's fastest dynamics; "
            "more only multiplies the run time)"
        )


class Scenario(Strict):
    """A complete, runnable scenario."""

    name: str
    description: str = ""
    plant: PlantConfig = PlantConfig()
    controller: Any
    trajectory: TrajectoryConfig
    disturbance: DisturbanceConfig = DisturbanceConfig()
    simulation: SimulationConfig
    actuation: ActuationConfig = ActuationConfig()
    #: :class:`SensingConfig`, or for ``kind = "rov"`` the table of
    #: :func:`uvms.sensing.rov.rov_sensing_schema` (any number of DOFs, 4- or 6-DOF vehicle)
    sensing: Any = SensingConfig()
    analysis: AnalysisConfig = AnalysisConfig()
    output: OutputConfig = OutputConfig()

    @model_validator(mode="after")
    def _run_size(self):
        _check_run_size(self.simulation)
        return self

    @field_validator("sensing", mode="before")
    @classmethod
    def _sensing(cls, v):
        if isinstance(v, BaseModel):
            return v
        return sensing_schema(v).model_validate(v)

    @field_validator("controller", mode="before")
    @classmethod
    def _controller(cls, v):
        if isinstance(v, BaseModel):
            return v
        if not isinstance(v, dict):
            raise ValueError("must be a table with a 'kind' key")
        kinds = controller_kinds()
        kind = v.get("kind")
        if kind not in kinds:
            raise ValueError(f"unknown controller kind {kind!r}; valid: {sorted(kinds)}")
        return kinds[kind][0].model_validate(v)

    @model_validator(mode="after")
    def _check(self):
        if self.analysis.steady_from >= self.simulation.duration:
            raise ValueError(
                f"analysis.steady_from ({self.analysis.steady_from} s) must be before the end "
                f"of the run (simulation.duration = {self.simulation.duration} s)"
            )
        dur = self.simulation.duration
        T = getattr(self.controller, "T", None)
        if T is not None and T > dur:
            raise ValueError(
                f"controller.T = {T:g} s is longer than the run (simulation.duration = "
                f"{dur:g} s): the run would have no control step"
            )
        if not self.trajectory.truncate:
            for j, seg in enumerate(self.trajectory.segments):
                if seg.end > dur * (1 + 1e-12):
                    raise ValueError(
                        f"trajectory.segments[{j}] ends at {seg.end:g} s, after the run ends "
                        f"(simulation.duration = {dur:g} s), so the run would stop mid-move; "
                        f"set simulation.duration >= {seg.end:g}, end the segment earlier, or "
                        "set trajectory.truncate = true to cut the move on purpose"
                    )
        return self


# --- warnings: legal but suspicious -------------------------------------------

#: m/s: the fastest ocean currents (Gulf Stream, tidal races) reach about 2.5 m/s
FASTEST_CURRENT = 3.0
#: s: above this, time-delay estimation's premise (dynamics nearly constant over one
#: sample) fails; paper-sim's DTDE diverges at 10 ms
SLOW_SAMPLE_TIME = 0.01


def plausibility_warnings(sc: Scenario, dof_names: list[str] | None = None) -> list[str]:
    """Messages for values that are valid but probably not meant (one line each).

    :func:`uvms.scenarios.loader.build` issues them as warnings; ``uvms run``
    prints them and stores them in ``metrics.json``.
    """
    out = []
    p = sc.plant
    if not 990.0 <= p.water_density <= 1050.0:
        out.append(
            f"plant.water_density = {p.water_density:g} kg/m³: fresh water is 1000 kg/m³ and "
            "sea water about 1025 kg/m³"
        )
    speed = math.hypot(*p.current)
    if speed > FASTEST_CURRENT:
        out.append(
            f"plant.current = {list(p.current)}: {speed:.3g} m/s is faster than the fastest "
            "ocean currents (about 2.5 m/s)"
        )
    c = sc.controller
    T = getattr(c, "T", None)
    if T is not None and T > SLOW_SAMPLE_TIME:
        out.append(
            f"controller.T = {T:g} s: time-delay estimation assumes the dynamics barely change "
            f"over one sample; the paper uses 1 ms and 0.1 ms, and paper-sim diverges at 10 ms"
        )
    mask = getattr(c, "controlled", None)
    # Eq. (11) summed is a PI law whose position gain comes from K_D: K_P = 0 drops the integral
    kp_what = ("no integral action: a constant load leaves an offset" if c.kind == "dtde"
               else "no position feedback: the DOF drifts")  # fmt: skip
    for key, what in (
        ("K_P", kp_what),
        ("Mbar_prime", "the law gives this DOF no command"),
        ("Mbar", "the law gives this DOF no command"),
    ):
        gains = getattr(c, key, None)
        on = [True] * len(gains or ()) if mask is None else list(mask)
        if gains is None or len(gains) != len(on):
            continue
        names = list(dof_names or (DOF_NAMES if len(gains) == len(DOF_NAMES) else ()))
        names = names if len(names) == len(gains) else [f"#{i}" for i in range(len(gains))]
        zero = [names[i] for i, g in enumerate(gains) if on[i] and g == 0]
        if zero:
            out.append(
                f"controller.{key} is 0 on controlled DOF(s) {', '.join(zero)}: {what} (set "
                "controller.controlled to exclude a DOF on purpose)"
            )
    d = sc.disturbance
    if d.kind != "none" and d.onset >= sc.simulation.duration:
        out.append(
            f"disturbance.onset = {d.onset:g} s is at or after the end of the run "
            f"({sc.simulation.duration:g} s): the disturbance never acts"
        )
    if sc.sensing.kind != "perfect" and sc.sensing.dropout_rate > 0.5:
        out.append(
            f"sensing.dropout_rate = {sc.sensing.dropout_rate:g}: more than half of all "
            "samples are missing"
        )
    if sc.simulation.period_jitter > 0.5:
        out.append(
            f"simulation.period_jitter = {sc.simulation.period_jitter:g}: control periods vary "
            f"by more than ±50 % of T"
        )
    return out
