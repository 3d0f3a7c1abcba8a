"""Load scenario files (TOML) into typed configs, and build runnable stages.

Every failure raises :class:`uvms.errors.ConfigError` with one message that
names the key path, the bad value, what is valid and, for a near-miss key,
the key that was probably meant.
"""

from __future__ import annotations

import difflib
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from ..errors import ConfigError
from ..framework import catalog
from ..framework.config import dof_context
from ..model import load, paper_from_params
from ..model.params import DOF_NAMES, ArmParams, UVMSParams, VehicleParams
from ..model.plant import UVMS
from ..sim.disturbances import NoDisturbance, SineDisturbance
from ..sim.references import WaypointTrajectory
from .gain_sets import builtin_names, builtin_text, gain_set_file, gain_set_names
from .keys import apply_overrides, get_key, parse_key, set_key
from .schema import Scenario, actuation_schema, plausibility_warnings, sensing_schema
from .toml import parse_toml

# keys, TOML and the shipped files have their own modules; these names stay importable here
__all__ = [
    "RunSetup", "Scenario", "apply_overrides", "build", "builtin_names", "builtin_text",
    "gain_set_file", "gain_set_names", "get_key", "load_scenario", "load_scenario_text",
    "parse_key", "parse_toml", "run_setup", "set_key", "validate", "validation_context",
]  # fmt: skip


def _model_keys(model: type[BaseModel] | None) -> list[str]:
    return list(model.model_fields) if model is not None else []


def _submodel(model: type[BaseModel] | None, key) -> type[BaseModel] | None:
    if model is None or not isinstance(key, str) or key not in model.model_fields:
        return None
    ann = model.model_fields[key].annotation
    for cand in (ann, *getattr(ann, "__args__", ())):
        inner = getattr(cand, "__args__", None)
        if isinstance(cand, type) and issubclass(cand, BaseModel):
            return cand
        for c in inner or ():
            if isinstance(c, type) and issubclass(c, BaseModel):
                return c
    return None


def _format_validation(err: ValidationError, data: dict, root: type[BaseModel]) -> str:
    lines = []
    for e in err.errors()[:5]:
        loc = [p for p in e["loc"] if not (isinstance(p, str) and p.startswith("function-"))]
        path = ".".join(str(p) for p in loc) or "(top level)"
        if e["type"] == "extra_forbidden":
            # walk the schema to the parent to suggest a near miss
            model: type[BaseModel] | None = root
            for p in loc[:-1]:
                if model is Scenario and p == "controller":
                    kind = data.get("controller", {}).get("kind")
                    model = catalog.controller(kind).config if kind in catalog.CONTROLLERS else None
                elif model is Scenario and p == "sensing":
                    model = sensing_schema(data.get("sensing"))
                elif model is Scenario and p == "actuation":
                    model = actuation_schema(data.get("actuation"))
                else:
                    model = _submodel(model, p)
            valid = _model_keys(model)
            close = difflib.get_close_matches(str(loc[-1]), valid, n=1)
            hint = f" Did you mean {'.'.join(map(str, loc[:-1] + [close[0]]))!r}?" if close else ""
            lines.append(f"unknown key {path!r}.{hint} Valid keys here: {', '.join(valid)}")
        elif not loc:
            lines.append(e["msg"].removeprefix("Value error, "))
        else:
            value = e.get("input")
            msg = e["msg"].removeprefix("Value error, ")
            if isinstance(value, dict):  # a table-level check names its own keys
                lines.append(f"{path}: {msg}")
                continue
            shown = json.dumps(value, default=str)
            if len(shown) > 80:
                shown = shown[:77] + "..."
            lines.append(f"{path} = {shown}: {msg}")
    extra = len(err.errors()) - 5
    if extra > 0:
        lines.append(f"... and {extra} more problem(s)")
    return "; ".join(lines)


def validate(data: dict, source: str = "<scenario>") -> Scenario:
    """Validate a parsed scenario dict into a frozen :class:`Scenario`."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a scenario must be a table, got {type(data).__name__}")
    plant_data = data.get("plant", {})
    context = None
    if isinstance(plant_data, dict) and plant_data.get("model") is not None:
        try:
            plant = _model_plant(plant_data["model"], _model_overrides(plant_data))
        except ConfigError as exc:
            raise ConfigError(f"{source}: plant.model: {exc}") from None
        context = dof_context(plant.dof, plant.dof_names)
    try:
        return Scenario.model_validate(data, context=context)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {_format_validation(exc, data, Scenario)}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: {exc}") from None


_OPTION_KEYS = ("hydrodynamics", "restoring", "current")


def _model_overrides(plant_data: dict) -> dict:
    """Model-file overrides and plant options of a ``[plant]`` table with ``model``."""
    over = dict(plant_data.get("model_overrides", {}) or {})
    for k, v in plant_data.items():
        if k not in ("model", "model_overrides"):
            over[k] = v
    return over


_PLANTS: dict = {}


def validation_context(plant_cfg) -> dict | None:
    """The validation context (per-DOF lengths, DOF names) for ``plant_cfg``'s plant.

    ``plant_cfg`` is a :class:`~uvms.scenarios.schema.PlantConfig`; None (the paper's nine
    DOFs) without a model: ``Config.model_validate(table, context=validation_context(p))``.
    """
    if getattr(plant_cfg, "model", None) is None:
        return None
    over = dict(plant_cfg.model_overrides)
    over.update(hydrodynamics=plant_cfg.hydrodynamics, restoring=plant_cfg.restoring,
                current=plant_cfg.current)  # fmt: skip
    plant = _model_plant(plant_cfg.model, over)
    return dof_context(plant.dof, plant.dof_names)


def _model_plant(model: str, overrides: dict):
    """The plant of ``[plant] model = ...`` (cached: scenarios are validated, then built)."""
    key = (str(model), json.dumps(overrides, sort_keys=True, default=str))
    if key not in _PLANTS:
        if len(_PLANTS) > 16:
            _PLANTS.clear()
        _PLANTS[key] = load(model, **overrides)
    return _PLANTS[key]


def _read_scenario_file(path: Path) -> str:
    """The file's text; a binary, non-UTF-8 or unreadable file is a :class:`ConfigError`."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"scenario file {str(path)!r}: cannot read it ({exc.strerror})") from None
    if b"\x00" in raw:
        raise ConfigError(
            f"scenario file {str(path)!r} is binary (contains NUL bytes), not a TOML text file"
        )
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"scenario file {str(path)!r} is not UTF-8 text (byte {raw[exc.start]:#04x} at "
            f"offset {exc.start}); save it as UTF-8 (TOML files must be UTF-8)"
        ) from None


def load_scenario_text(name_or_path: str, overrides: list[str] | None = None):
    """(text, data, scenario) for a built-in name or a TOML path, with overrides."""
    path = Path(name_or_path)
    if path.is_dir():
        raise ConfigError(f"{name_or_path!r} is a directory; give a scenario .toml file or name")
    if name_or_path.endswith(".toml") or path.is_file():
        if not path.is_file():
            raise ConfigError(f"scenario file {name_or_path!r} does not exist")
        text = _read_scenario_file(path)
        source = str(path)
    else:
        text = builtin_text(name_or_path)
        source = name_or_path
    parsed = parse_toml(text, source)
    if source == str(path) and path.is_file():
        anchor_model_path(parsed, path.parent)
    data = apply_overrides(parsed, overrides or [])
    return text, data, validate(data, source)


def anchor_model_path(data: dict, base_dir) -> dict:
    """Make ``[plant] model`` a path relative to the file that names it (``base_dir``),
    not to the working directory: a relative path becomes an absolute one (in place).
    Built-in model names and absolute paths are left as they are."""
    from ..model.files import builtin_names

    plant = data.get("plant") if isinstance(data, dict) else None
    model = plant.get("model") if isinstance(plant, dict) else None
    if isinstance(model, str) and model and model not in builtin_names():
        p = Path(model)
        if not p.is_absolute():
            plant["model"] = str((Path(base_dir) / p).resolve())
    return data


def load_scenario(name_or_path: str, overrides: list[str] | None = None) -> Scenario:
    """A built-in scenario by name, or a scenario file by path."""
    return load_scenario_text(name_or_path, overrides)[2]


# --- building the run ----------------------------------------------------


@dataclass(frozen=True)
class RunSetup:
    """Everything :func:`uvms.sim.simulate` needs, built from a scenario."""

    scenario: Scenario
    plant: UVMS
    controller: Any
    reference: Any
    disturbance: Any
    actuation: Any = None
    sensing: Any = None
    sim_kwargs: dict | None = None


def build_plant(cfg) -> UVMS:
    if cfg.model is not None:
        over = dict(cfg.model_overrides)
        over.update(hydrodynamics=cfg.hydrodynamics, restoring=cfg.restoring, current=cfg.current)
        try:
            return _model_plant(cfg.model, over)
        except ConfigError as exc:
            raise ConfigError(f"plant.model: {exc}") from None
    try:
        return paper_from_params(
            UVMSParams(
                vehicle=VehicleParams(**cfg.vehicle.model_dump()),
                arm=ArmParams(**cfg.arm.model_dump()),
                hydrodynamics=cfg.hydrodynamics,
                restoring=cfg.restoring,
                water_density=cfg.water_density,
                current=cfg.current,
            )
        )
    except ConfigError as exc:
        raise ConfigError(f"plant.{exc}") from None


def build_reference(cfg, plant: UVMS | None = None):
    """Waypoint trajectory for the plant's DOFs (the paper's nine by default)."""
    names = list(DOF_NAMES) if plant is None else list(plant.dof_names)
    units = ["m"] * 3 + ["rad"] * 6 if plant is None else list(plant.dof_units)
    n = len(names)
    scale = np.ones(n)
    if cfg.angle_unit == "deg":
        scale[[i for i, u in enumerate(units) if u == "rad"]] = np.pi / 180.0
    initial = np.asarray(cfg.initial, float) * scale
    times = [[0.0] for _ in range(n)]
    poses = [[initial[i]] for i in range(n)]
    for j, seg in enumerate(sorted(cfg.segments, key=lambda s: s.start)):
        for name, value in zip(seg.dofs, seg.to, strict=True):
            i = names.index(name)
            if seg.start < times[i][-1]:
                raise ConfigError(
                    f"trajectory.segments[{j}]: DOF {name} starts at {seg.start} s, before its "
                    f"previous move ends at {times[i][-1]} s"
                )
            if seg.start > times[i][-1]:
                times[i].append(seg.start)
                poses[i].append(poses[i][-1])
            times[i].append(seg.end)
            poses[i].append(value * scale[i])
    # pad every DOF to a common number of waypoints (rest at the end)
    w = max(len(t) for t in times)
    t_arr = np.empty((w, n))
    p_arr = np.empty((w, n))
    for i in range(n):
        extra = w - len(times[i])
        last_t = times[i][-1]
        ti = times[i] + [last_t + 1.0 + k for k in range(extra)]
        pi = poses[i] + [poses[i][-1]] * extra
        t_arr[:, i], p_arr[:, i] = ti, pi
    return WaypointTrajectory(times=t_arr, poses=p_arr)


def build_disturbance(cfg, n: int = 9):
    if cfg.kind == "none":
        return NoDisturbance(n)
    return SineDisturbance(gain=tuple(cfg.gain), omega=cfg.omega, onset=cfg.onset)


def build_actuation(cfg, T: float):
    """(actuation stage or None, drives or None) from ``[actuation]``, for stages that
    need no plant (a ``needs_model`` kind is built in :func:`build`, with the plant)."""
    spec = catalog.actuation(cfg.kind)
    drives = spec.drives(cfg) if spec.drives is not None else None
    if spec.needs_model:
        return None, drives
    return spec.build(cfg, T), drives


def build_sensing(cfg, T: float, plant: UVMS | None = None):
    """The sensing stage of ``[sensing]`` (None: perfect) for ``plant`` (default: the paper's)."""
    return catalog.sensing(cfg.kind).build(cfg, T, plant)


def _with_drives(plant_cfg, drives):
    """Plant config with the drives' back-EMF damping and rotor inertia on the joints."""
    arm = plant_cfg.arm
    damping = tuple(np.add(arm.joint_damping, drives.back_emf_damping).tolist())
    armature = tuple(np.add(arm.armature, drives.reflected_inertia).tolist())
    new_arm = arm.model_copy(update={"joint_damping": damping, "armature": armature})
    return plant_cfg.model_copy(update={"arm": new_arm})


def _jitter(fraction: float, T: float):
    def periods(rng, n):
        return T * (1.0 + rng.uniform(-fraction, fraction, n))

    return periods


def build(scenario: Scenario, *, strict: bool = False) -> RunSetup:
    """Build plant, controller and stages from a validated scenario.

    Values that are valid but suspicious (:func:`~uvms.scenarios.schema.plausibility_warnings`)
    are issued as :class:`UserWarning`.
    """
    T = scenario.controller.T
    actuation, drives = build_actuation(scenario.actuation, T)
    plant_cfg = scenario.plant
    if drives is not None and scenario.actuation.add_drive_to_plant:
        plant_cfg = _with_drives(plant_cfg, drives)
    act_spec = catalog.actuation(scenario.actuation.kind)
    if plant_cfg.model is not None and act_spec.paper_plant_only:
        raise ConfigError(
            f"actuation.kind = {act_spec.kind!r} is the paper's pool vehicle chain; with "
            "plant.model use actuation.kind = 'direct'"
        )
    if plant_cfg.model is not None and catalog.sensing(scenario.sensing.kind).paper_plant_only:
        raise ConfigError(
            f"sensing.kind = {scenario.sensing.kind!r} measures the paper's nine DOFs; with "
            "plant.model use sensing.kind = 'perfect' or 'rov'"
        )
    plant = build_plant(plant_cfg)
    for msg in plausibility_warnings(scenario, list(plant.dof_names)):
        warnings.warn(msg, UserWarning, stacklevel=2)
    if act_spec.needs_model:
        ctrl = getattr(scenario.controller, "controlled", None)
        actuation = act_spec.build(scenario.actuation, T, plant, ctrl)
    reference = build_reference(scenario.trajectory, plant)
    kind = scenario.controller.kind
    extra = {}
    if drives is not None:
        # joint commands are volts: the controller sees M_ii / (N·m per V)
        extra["input_gain"] = np.concatenate([np.ones(4), drives.stall_torque_per_volt])
    controller = catalog.controller(kind).build(
        scenario.controller, plant, reference, strict=strict, **extra
    )
    sim = scenario.simulation
    kwargs = dict(
        duration=sim.duration,
        integrator=sim.integrator,
        substeps=sim.substeps,
        seed=sim.seed,
        divergence_limit=sim.divergence_limit,
    )
    if sim.period_jitter > 0:
        kwargs["period_jitter"] = _jitter(sim.period_jitter, T)
    return RunSetup(
        scenario=scenario,
        plant=plant,
        controller=controller,
        reference=reference,
        disturbance=build_disturbance(scenario.disturbance, plant.dof),
        actuation=actuation,
        sensing=build_sensing(scenario.sensing, T, plant),
        sim_kwargs=kwargs,
    )


def run_setup(setup: RunSetup, **kwargs):
    """Simulate a built scenario; keyword arguments override ``sim_kwargs``."""
    # the compiled loop (numba) loads when a run starts, not when a scenario is read
    # (start-up of `uvms list`, `show`, `check`)
    from ..sim.simulator import simulate

    kw = dict(setup.sim_kwargs or {})
    kw.update(kwargs)
    return simulate(
        setup.plant,
        setup.controller,
        setup.reference,
        disturbance=setup.disturbance,
        actuation=setup.actuation,
        sensing=setup.sensing,
        **kw,
    )
