"""Load scenario files (TOML) into typed configs, and build runnable stages.

Every failure raises :class:`uvms.errors.ConfigError` with one message that
names the key path, the bad value, what is valid and, for a near-miss key,
the key that was probably meant.
"""

from __future__ import annotations

import difflib
import json
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from ..errors import ConfigError, UnknownScenarioError
from ..model.params import DOF_NAMES, ArmParams, UVMSParams, VehicleParams
from ..model.plant import UVMS
from .schema import Scenario, controller_kinds

_BUILTIN = "uvms.scenarios.builtin"


def builtin_names() -> list[str]:
    """Names of the shipped scenarios."""
    files = resources.files(_BUILTIN).iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario (complete and commented)."""
    if name not in builtin_names():
        close = difflib.get_close_matches(name, builtin_names(), n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise UnknownScenarioError(
            f"no built-in scenario {name!r}; valid: {', '.join(builtin_names())}.{hint}"
        )
    return resources.files(_BUILTIN).joinpath(f"{name}.toml").read_text(encoding="utf-8")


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
                    model = controller_kinds().get(kind, (None,))[0]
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
            shown = json.dumps(value, default=str) if not isinstance(value, dict) else "{...}"
            if len(shown) > 80:
                shown = shown[:77] + "..."
            lines.append(f"{path} = {shown}: {e['msg']}")
    extra = len(err.errors()) - 5
    if extra > 0:
        lines.append(f"... and {extra} more problem(s)")
    return "; ".join(lines)


def parse_toml(text: str, source: str = "<string>") -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None


def _parse_value(raw: str):
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw  # a bare word is a string


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``dotted.key=value`` overrides (values in TOML syntax) to a copy."""
    data = json.loads(json.dumps(data))
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected dotted.key=value, e.g. controller.T=0.002")
        key, raw = item.split("=", 1)
        parts = [p for p in key.strip().split(".") if p]
        if not parts:
            raise ConfigError(f"--set {item!r}: empty key")
        node = data
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"--set {item!r}: {p!r} is a value, not a table")
            node = nxt
        node[parts[-1]] = _parse_value(raw.strip())
    return data


def validate(data: dict, source: str = "<scenario>") -> Scenario:
    """Validate a parsed scenario dict into a frozen :class:`Scenario`."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a scenario must be a table, got {type(data).__name__}")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {_format_validation(exc, data, Scenario)}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: {exc}") from None


def load_scenario_text(name_or_path: str, overrides: list[str] | None = None):
    """(text, data, scenario) for a built-in name or a TOML path, with overrides."""
    path = Path(name_or_path)
    if name_or_path.endswith(".toml") or path.is_file():
        if not path.is_file():
            raise ConfigError(f"scenario file {name_or_path!r} does not exist")
        text = path.read_text(encoding="utf-8")
        source = str(path)
    else:
        text = builtin_text(name_or_path)
        source = name_or_path
    data = apply_overrides(parse_toml(text, source), overrides or [])
    return text, data, validate(data, source)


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
    try:
        return UVMS(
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


def build_reference(cfg):
    from ..sim.references import WaypointTrajectory

    scale = np.ones(9)
    if cfg.angle_unit == "deg":
        scale[3:] = np.pi / 180.0
    initial = np.asarray(cfg.initial, float) * scale
    times = [[0.0] for _ in range(9)]
    poses = [[initial[i]] for i in range(9)]
    for j, seg in enumerate(sorted(cfg.segments, key=lambda s: s.start)):
        for name, value in zip(seg.dofs, seg.to, strict=True):
            i = DOF_NAMES.index(name)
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
    t_arr = np.empty((w, 9))
    p_arr = np.empty((w, 9))
    for i in range(9):
        extra = w - len(times[i])
        last_t = times[i][-1]
        ti = times[i] + [last_t + 1.0 + k for k in range(extra)]
        pi = poses[i] + [poses[i][-1]] * extra
        t_arr[:, i], p_arr[:, i] = ti, pi
    return WaypointTrajectory(times=t_arr, poses=p_arr)


def build_disturbance(cfg):
    from ..sim.disturbances import NoDisturbance, SineDisturbance

    if cfg.kind == "none":
        return NoDisturbance(9)
    return SineDisturbance(gain=tuple(cfg.gain), omega=cfg.omega, onset=cfg.onset)


def build(scenario: Scenario, *, strict: bool = False) -> RunSetup:
    """Build plant, controller and stages from a validated scenario."""
    plant = build_plant(scenario.plant)
    reference = build_reference(scenario.trajectory)
    kind = scenario.controller.kind
    controller = controller_kinds()[kind][1](scenario.controller, plant, reference, strict=strict)
    sim = scenario.simulation
    return RunSetup(
        scenario=scenario,
        plant=plant,
        controller=controller,
        reference=reference,
        disturbance=build_disturbance(scenario.disturbance),
        sim_kwargs=dict(
            duration=sim.duration,
            integrator=sim.integrator,
            substeps=sim.substeps,
            seed=sim.seed,
            divergence_limit=sim.divergence_limit,
        ),
    )


def run_setup(setup: RunSetup, **kwargs):
    """Simulate a built scenario; keyword arguments override ``sim_kwargs``."""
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
