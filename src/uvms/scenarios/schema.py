"""Typed, frozen scenario schemas (pydantic, ``extra="forbid"``).

A scenario file (TOML) has the tables ``[plant]``, ``[controller]``,
``[trajectory]``, ``[disturbance]``, ``[simulation]`` and ``[analysis]``,
plus optional ``[actuation]``, ``[sensing]`` and ``[output]``. Unknown keys are errors.
Each stage kind brings its own table schema (its ``SPEC.config``), found through
the catalogue (:mod:`uvms.framework.catalog`) by ``kind``. Per-DOF lists are checked
against the plant passed in the validation context
(:func:`uvms.framework.config.dof_context`); without one, the paper's nine DOFs.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    Field,
    StrictBool,
    StrictInt,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from ..actuation.config import ActuationConfig, FailureConfig
from ..framework import catalog
from ..framework.config import (
    GAIN_REASONS,
    FiniteFloat,
    Fraction,
    Mask,
    NonNegFloat,
    PosFloat,
    PosFloatOrInf,
    Strict,
    dof_context,
    nonnegative_gains,
    per_dof,
    plant_dofs,
)
from ..framework.specs import ControllerSpec
from ..model.params import DOF_NAMES, GRAVITY, ArmParams, UVMSParams, VehicleParams
from ..sensing.config import SensingConfig

# the shared types and tables live beside their users; kept here for old import paths
__all__ = [
    "GAIN_REASONS", "ActuationConfig", "FailureConfig", "FiniteFloat", "Fraction", "Mask",
    "NonNegFloat", "PosFloat", "PosFloatOrInf", "SensingConfig", "Strict", "dof_context",
    "nonnegative_gains", "Scenario",
]  # fmt: skip


#: m/s: above any natural water current (tidal races reach about 10 m/s)
FASTEST_WATER = 20.0
#: kg/m³, the densest element: no link can be denser
OSMIUM_DENSITY = 22_590.0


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


#: the ``[plant]`` keys of a scenario with ``model``; every other key overrides the model file
_MODEL_PLANT_KEYS = frozenset({"model", "model_overrides", "hydrodynamics", "restoring", "current"})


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
            keep = _MODEL_PLANT_KEYS
            over = dict(data.pop("model_overrides", {}) or {})
            for k in list(data):
                if k not in keep:
                    over[k] = data.pop(k)
            data["model_overrides"] = over
        return data

    @model_serializer(mode="wrap")
    def _dump(self, handler):
        out = handler(self)
        if self.model is not None and isinstance(out, dict):
            # with a model file the paper's vehicle/arm keys are unused: leave them out, so
            # that a dumped table validates back to the same scenario
            out = {k: v for k, v in out.items() if k in _MODEL_PLANT_KEYS}
        return out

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


# --- controllers -------------------------------------------------------------


def register_controller(kind: str, schema: type[BaseModel], build) -> None:
    """Make ``[controller] kind = "<kind>"`` valid: ``build(cfg, plant, reference, ...)``.

    Kept for old code; a new controller gives a :class:`~uvms.framework.specs.ControllerSpec`
    to :func:`uvms.framework.catalog.register` (or one line in the catalogue).
    """
    catalog.register("controller", kind, ControllerSpec(kind, schema, build, summary=kind))


def controller_kinds() -> dict[str, tuple[type[BaseModel], Any]]:
    """``{kind: (Config, build)}`` of every catalogued controller (imports them)."""
    return {k: (spec.config, spec.build) for k, spec in catalog.specs("controller").items()}


def __getattr__(name: str):
    if name == "DTDEConfig":  # moved to uvms.control.dtde
        return catalog.controller("dtde").config
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# --- trajectory, disturbance, simulation ------------------------------------


class Segment(Strict):
    """A rest-to-rest quintic move of some DOFs from ``start`` to ``end`` (s)."""

    dofs: list[str]
    start: NonNegFloat
    end: PosFloat
    to: list[FiniteFloat]

    @model_validator(mode="after")
    def _check(self, info: ValidationInfo):
        names = plant_dofs(info)[1]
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

    _n = per_dof("initial")

    @field_validator("segments")
    @classmethod
    def _some_segment(cls, v):
        if not v:
            raise ValueError(
                "trajectory.segments is empty: a waypoints trajectory needs at least one "
                "[[trajectory.segments]] (to hold a pose, give one segment whose 'to' is the "
                "initial pose)"
            )
        return v


class DisturbanceConfig(Strict):
    kind: Literal["none", "sine"] = "none"
    gain: list[FiniteFloat] | None = None
    omega: FiniteFloat = float(np.pi / 2)
    onset: NonNegFloat = 4.0

    _n = per_dof("gain")

    @model_validator(mode="after")
    def _check(self):
        if self.kind == "sine" and self.gain is None:
            raise ValueError("kind = 'sine' needs 'gain' (one number per DOF, N / N·m)")
        return self


class SimulationConfig(Strict):
    duration: PosFloat
    integrator: Literal["rk4", "semi_implicit_euler", "ros2_implicit_damping"] = "rk4"
    substeps: Annotated[StrictInt, Field(ge=1)] = 1
    seed: Annotated[StrictInt, Field(ge=0)] = 0
    divergence_limit: PosFloat = 1e4
    #: control-period jitter: each period is T·(1 + U(−j, j)); 0 = a fixed T
    period_jitter: Fraction = 0.0


def actuation_schema(table) -> type[BaseModel]:
    """The schema of an ``[actuation]`` table, by its ``kind`` (the catalogue's).

    An unknown kind gets the shared table, whose ``kind`` check names the valid ones.
    """
    kind = table.get("kind", "direct") if isinstance(table, dict) else "direct"
    if kind in catalog.ACTUATION:
        return catalog.actuation(kind).config
    return ActuationConfig


def sensing_schema(table) -> type[BaseModel]:
    """The schema of a ``[sensing]`` table, by its ``kind`` (the catalogue's).

    An unknown kind gets the shared table, whose ``kind`` check names the valid ones.
    """
    kind = table.get("kind", "perfect") if isinstance(table, dict) else "perfect"
    if kind in catalog.SENSING:
        return catalog.sensing(kind).schema()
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


_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,99}")


def identifier_name(v: str, key: str) -> str:
    """A name that becomes part of a path (``runs/NAME-TIMESTAMP``): letters, digits and
    ``_ . + -``, starting with a letter or digit, no ``..``, at most 100 characters."""
    if not isinstance(v, str) or not _NAME_RE.fullmatch(v) or ".." in v:
        raise ValueError(
            f"{key} = {v!r} is not a name: it becomes part of the run directory's path, so it "
            "must be 1-100 letters, digits, '_', '.', '+' or '-', starting with a letter or "
            "digit, without '/', '\\' or '..' (e.g. 'my-study'); choose the folder with --out"
        )
    return v


class Scenario(Strict):
    """A complete, runnable scenario."""

    name: str
    description: str = ""
    plant: PlantConfig = PlantConfig()
    controller: Any
    trajectory: TrajectoryConfig
    disturbance: DisturbanceConfig = DisturbanceConfig()
    simulation: SimulationConfig
    #: :class:`~uvms.actuation.config.ActuationConfig` for the shipped kinds; the table's
    #: ``kind`` picks its schema from the catalogue
    actuation: Any = ActuationConfig()
    #: :class:`SensingConfig`, or for ``kind = "rov"`` the table of
    #: :func:`uvms.sensing.rov.rov_sensing_schema` (any number of DOFs, 4- or 6-DOF vehicle)
    sensing: Any = SensingConfig()
    analysis: AnalysisConfig = AnalysisConfig()
    output: OutputConfig = OutputConfig()

    @model_validator(mode="after")
    def _run_size(self):
        _check_run_size(self.simulation)
        return self

    @field_validator("name")
    @classmethod
    def _name_is_identifier(cls, v):
        return identifier_name(v, "name")

    @field_validator("actuation", mode="before")
    @classmethod
    def _actuation(cls, v, info: ValidationInfo):
        if isinstance(v, BaseModel):
            return v
        return actuation_schema(v).model_validate(v, context=info.context)

    @field_validator("sensing", mode="before")
    @classmethod
    def _sensing(cls, v, info: ValidationInfo):
        if isinstance(v, BaseModel):
            return v
        return sensing_schema(v).model_validate(v, context=info.context)

    @field_validator("controller", mode="before")
    @classmethod
    def _controller(cls, v, info: ValidationInfo):
        if isinstance(v, BaseModel):
            return v
        if not isinstance(v, dict):
            raise ValueError("must be a table with a 'kind' key")
        kind = v.get("kind")
        if kind not in catalog.CONTROLLERS:
            raise ValueError(
                f"unknown controller kind {kind!r}; valid: {sorted(catalog.CONTROLLERS)}"
            )
        return catalog.controller(kind).config.model_validate(v, context=info.context)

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
    if not catalog.sensing(sc.sensing.kind).ideal and sc.sensing.dropout_rate > 0.5:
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
