"""Load scenario files (TOML) into typed configs, and build runnable stages.

Every failure raises :class:`uvms.errors.ConfigError` with one message that
names the key path, the bad value, what is valid and, for a near-miss key,
the key that was probably meant.
"""

from __future__ import annotations

import difflib
import json
import re
import tomllib
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from ..errors import ConfigError, UnknownScenarioError
from ..model import paper_from_params
from ..model.params import DOF_NAMES, ArmParams, UVMSParams, VehicleParams
from ..model.plant import UVMS
from .catalog import BUILTIN, GAINS, builtin_names, gain_set_names
from .schema import PLANT_DOFS, Scenario, controller_kinds, sensing_schema

# the names live in .catalog, which `uvms list` imports without this module
_BUILTIN, _GAINS = BUILTIN, GAINS


def gain_set_file(name: str) -> str | None:
    """Path of the shipped gain set ``name`` (``uvms/scenarios/gains/NAME.toml``), or None."""
    if name not in gain_set_names():
        return None
    return str(resources.files(_GAINS).joinpath(f"{name}.toml"))


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario or gain set (complete and commented)."""
    if name in builtin_names():
        return resources.files(_BUILTIN).joinpath(f"{name}.toml").read_text(encoding="utf-8")
    if name in gain_set_names():
        return resources.files(_GAINS).joinpath(f"{name}.toml").read_text(encoding="utf-8")
    close = difflib.get_close_matches(name, builtin_names() + gain_set_names(), n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise UnknownScenarioError(
        f"no built-in scenario {name!r}; valid: {', '.join(builtin_names())} (and the gain "
        f"sets of `uvms list --gains`).{hint}"
    )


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
                elif model is Scenario and p == "sensing":
                    model = sensing_schema(data.get("sensing"))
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


_KEY_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)((?:\[\d+\])*)$")


def parse_key(key: str) -> list[str | int]:
    """Split ``a.b[0].c`` into ``["a", "b", 0, "c"]``.

    Raises :class:`ConfigError` naming the key when a part is malformed.
    """
    parts: list[str | int] = []
    for piece in key.strip().split("."):
        m = _KEY_PART.match(piece)
        if not m:
            raise ConfigError(
                f"key {key!r}: {piece!r} is not a name or name[index], "
                "e.g. controller.K_P[0] or trajectory.segments[1].to"
            )
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return parts


def _walk(data, parts: list, key: str, create: bool):
    node = data
    for i, p in enumerate(parts[:-1]):
        where = repr(key)
        if isinstance(p, int):
            if not isinstance(node, list):
                raise ConfigError(f"key {where}: indexing a {type(node).__name__}, not a list")
            if p >= len(node):
                raise ConfigError(f"key {key!r}: index {p} out of range (length {len(node)})")
            node = node[p]
        else:
            if not isinstance(node, dict):
                raise ConfigError(f"key {key!r}: {p!r} is under a value, not a table")
            if p not in node:
                if not create:
                    raise ConfigError(f"key {key!r}: no {p!r} in the scenario")
                node[p] = [] if isinstance(parts[i + 1], int) else {}
            node = node[p]
    return node


def get_key(data: dict, key: str):
    """The value at a dotted key with indices (``controller.K_P[0]``)."""
    parts = parse_key(key)
    node = _walk(data, parts, key, create=False)
    last = parts[-1]
    try:
        return node[last]
    except (KeyError, IndexError, TypeError):
        raise ConfigError(f"key {key!r}: not present in the scenario") from None


def set_key(data: dict, key: str, value) -> None:
    """Set a dotted key with indices in ``data`` in place; tables are created."""
    parts = parse_key(key)
    node = _walk(data, parts, key, create=True)
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list):
            raise ConfigError(f"key {key!r}: indexing a {type(node).__name__}, not a list")
        if last >= len(node):
            raise ConfigError(f"key {key!r}: index {last} out of range (length {len(node)})")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ConfigError(f"key {key!r}: {parts[-2]!r} is a value, not a table")
        node[last] = value


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``dotted.key=value`` overrides (values in TOML syntax) to a copy.

    Keys may index lists: ``controller.K_P[0]=0.8``,
    ``trajectory.segments[0].to=[...]``.
    """
    data = json.loads(json.dumps(data))
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected dotted.key=value, e.g. controller.T=0.002")
        key, raw = item.split("=", 1)
        if not key.strip():
            raise ConfigError(f"--set {item!r}: empty key")
        try:
            set_key(data, key, _parse_value(raw.strip()))
        except ConfigError as exc:
            raise ConfigError(f"--set {item!r}: {exc}") from None
    return data


def validate(data: dict, source: str = "<scenario>") -> Scenario:
    """Validate a parsed scenario dict into a frozen :class:`Scenario`."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a scenario must be a table, got {type(data).__name__}")
    plant_data = data.get("plant", {})
    token = None
    if isinstance(plant_data, dict) and plant_data.get("model") is not None:
        try:
            plant = _model_plant(plant_data["model"], _model_overrides(plant_data))
        except ConfigError as exc:
            raise ConfigError(f"{source}: plant.model: {exc}") from None
        token = PLANT_DOFS.set((plant.dof, tuple(plant.dof_names)))
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {_format_validation(exc, data, Scenario)}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: {exc}") from None
    finally:
        if token is not None:
            PLANT_DOFS.reset(token)


_OPTION_KEYS = ("hydrodynamics", "restoring", "current")


def _model_overrides(plant_data: dict) -> dict:
    """Model-file overrides and plant options of a ``[plant]`` table with ``model``."""
    over = dict(plant_data.get("model_overrides", {}) or {})
    for k, v in plant_data.items():
        if k not in ("model", "model_overrides"):
            over[k] = v
    return over


_PLANTS: dict = {}


@contextmanager
def plant_dofs(plant_cfg):
    """Within this block, per-DOF lists validate against ``plant_cfg``'s plant (a
    :class:`~uvms.scenarios.schema.PlantConfig`); the paper's nine DOFs without a model."""
    token = None
    if getattr(plant_cfg, "model", None) is not None:
        over = dict(plant_cfg.model_overrides)
        over.update(hydrodynamics=plant_cfg.hydrodynamics, restoring=plant_cfg.restoring,
                    current=plant_cfg.current)  # fmt: skip
        plant = _model_plant(plant_cfg.model, over)
        token = PLANT_DOFS.set((plant.dof, tuple(plant.dof_names)))
    try:
        yield
    finally:
        if token is not None:
            PLANT_DOFS.reset(token)


def _model_plant(model: str, overrides: dict):
    """The plant of ``[plant] model = ...`` (cached: scenarios are validated, then built)."""
    from ..model import load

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
    from ..sim.references import WaypointTrajectory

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
    from ..sim.disturbances import NoDisturbance, SineDisturbance

    if cfg.kind == "none":
        return NoDisturbance(n)
    return SineDisturbance(gain=tuple(cfg.gain), omega=cfg.omega, onset=cfg.onset)


def build_actuation(cfg, T: float):
    """(actuation stage or None, drives or None) from ``[actuation]``."""
    if cfg.kind in ("direct", "thrusters"):  # thrusters: built with the plant, see build()
        return None, None
    from ..actuation.motors import paper_joint_drives
    from ..actuation.pool import PoolActuation
    from ..actuation.thrusters import (
        BoundedLSQAllocator,
        PseudoInverseAllocator,
        thrusters_from_model,
    )
    from ..control.stages import FirstOrderFilter
    from ..model.files import read

    # the pool vehicle's geometry comes from its model file (Eq. 26 follows from it)
    thrusters = thrusters_from_model(
        read("paper-uvms")[0], f_max=cfg.thrust_max, f_min=cfg.thrust_min
    )
    cls = PseudoInverseAllocator if cfg.allocator == "pinv" else BoundedLSQAllocator
    allocator = cls(thrusters)
    if cfg.failure is not None and cfg.failure.thruster >= allocator.n_thrusters:
        raise ConfigError(
            f"actuation.failure.thruster = {cfg.failure.thruster}: the pool vehicle has "
            f"thrusters 0..{allocator.n_thrusters - 1}"
        )
    drives = paper_joint_drives(command_limit=cfg.joint_command_limit)
    filt = None
    if cfg.filter_cutoff_hz > 0 and np.isfinite(cfg.filter_cutoff_hz):
        filt = FirstOrderFilter(T, cfg.filter_cutoff_hz, 9)
    failure = None if cfg.failure is None else (cfg.failure.thruster, cfg.failure.at)
    act = PoolActuation(
        allocator,
        drives,
        cfg.K_w if cfg.K_w is not None else [0.0] * 9,
        filt=filt,
        anti_windup=cfg.anti_windup,
        failure=failure,
        T=T,
        thruster_time_constant=cfg.thruster_time_constant,
        deadband=cfg.thruster_deadband,
    )
    return act, drives


def build_sensing(cfg, T: float, plant: UVMS | None = None):
    """The sensing stage of ``[sensing]`` (None: perfect) for ``plant`` (default: the paper's)."""
    if cfg.kind == "perfect":
        return None
    if cfg.kind == "rov":
        from ..sensing.rov import build_rov_sensing

        n, vdofs = (9, "4dof") if plant is None else (plant.dof, plant.vehicle_dofs)
        try:
            return build_rov_sensing(cfg, T, n, vdofs)
        except ConfigError as exc:
            raise ConfigError(f"sensing: {exc}") from None
    if cfg.kind == "scaled_pool":
        from ..sensing.scaled import DEFAULT_VELOCITY_CUTOFF_HZ, ScaledPoolSensing

        cut = cfg.velocity_cutoff_hz
        if cut is None:
            cut = DEFAULT_VELOCITY_CUTOFF_HZ
        if len(cut) == 2:
            cut = [cut[0]] * 4 + [cut[1]] * 5
        elif len(cut) == 7:
            cut = [cut[0], cut[0], *cut]
        return ScaledPoolSensing(
            T,
            cfg.noise_scale,
            velocity_cutoff_hz=cut,
            depth_accuracy=cfg.depth_accuracy,
            compass_accuracy=np.deg2rad(cfg.compass_accuracy_deg),
            encoder_resolution=np.deg2rad(cfg.encoder_resolution_deg),
        )
    from ..sensing.pool import PoolSensing
    from ..sensing.sensors import FilteredDifference, PoolSensors

    sensors = PoolSensors(
        T,
        depth_accuracy=cfg.depth_accuracy,
        compass_accuracy=np.deg2rad(cfg.compass_accuracy_deg),
        encoder_resolution=np.deg2rad(cfg.encoder_resolution_deg),
        noise_scale=cfg.noise_scale,
        depth_rate_hz=cfg.depth_rate_hz,
        compass_rate_hz=cfg.compass_rate_hz,
    )
    velocity = FilteredDifference(T, cutoff_hz=np.asarray(cfg.velocity_cutoff_hz), n=7)
    return PoolSensing(sensors, velocity, dropout_rate=cfg.dropout_rate)


def _model_actuation(cfg, plant, T: float, controlled=None):
    """``[actuation] kind = "thrusters"``: the model file's thrusters and drives.

    The thrusters must produce every controlled vehicle DOF independently:
    the rows of B for those DOFs must have full rank.
    """
    from ..actuation.model_stage import ModelActuation

    if not plant.spec.thrusters:
        raise ConfigError(
            f"actuation.kind = 'thrusters': model {plant.spec.name!r} has no [[thrusters]]; add "
            "them to the model file or use actuation.kind = 'direct'"
        )
    nvv = len(plant.vehicle_axes)
    ctrl = np.ones(nvv, bool) if controlled is None else np.asarray(controlled, bool)[:nvv]
    B = plant.thruster_matrix()[ctrl]
    if B.shape[0] and np.linalg.matrix_rank(B) < B.shape[0]:
        names = [plant.dof_names[i] for i in np.flatnonzero(ctrl)]
        rank = np.linalg.matrix_rank(B)
        bad = next(i for i in range(len(names))
                   if np.linalg.matrix_rank(np.delete(B, i, axis=0)) == rank)  # fmt: skip
        name = names[bad]
        raise ConfigError(
            f"actuation.kind = 'thrusters': the thrusters of {plant.spec.name!r} cannot produce "
            f"controlled DOF {name} independently of {', '.join(n for n in names if n != name)} "
            f"(rank {np.linalg.matrix_rank(B)} < {len(names)}); set controller.controlled false "
            "for it, or add or re-orient [[thrusters]]"
        )
    given = cfg.model_fields_set
    return ModelActuation(
        plant, T, allocator=cfg.allocator, anti_windup=cfg.anti_windup,
        f_max=cfg.thrust_max if "thrust_max" in given else None,
        f_min=cfg.thrust_min if "thrust_min" in given else None,
    )  # fmt: skip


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
    import warnings

    from .schema import plausibility_warnings

    T = scenario.controller.T
    actuation, drives = build_actuation(scenario.actuation, T)
    plant_cfg = scenario.plant
    if drives is not None and scenario.actuation.add_drive_to_plant:
        plant_cfg = _with_drives(plant_cfg, drives)
    if plant_cfg.model is not None and scenario.actuation.kind == "pool":
        raise ConfigError(
            "actuation.kind = 'pool' is the paper's pool vehicle chain; with plant.model use "
            "actuation.kind = 'direct'"
        )
    if plant_cfg.model is not None and scenario.sensing.kind == "pool":
        raise ConfigError(
            "sensing.kind = 'pool' measures the paper's nine DOFs; with plant.model use "
            "sensing.kind = 'perfect' or 'rov'"
        )
    plant = build_plant(plant_cfg)
    for msg in plausibility_warnings(scenario, list(plant.dof_names)):
        warnings.warn(msg, UserWarning, stacklevel=2)
    if scenario.actuation.kind == "thrusters":
        ctrl = getattr(scenario.controller, "controlled", None)
        actuation = _model_actuation(scenario.actuation, plant, T, ctrl)
    reference = build_reference(scenario.trajectory, plant)
    kind = scenario.controller.kind
    extra = {}
    if drives is not None:
        # joint commands are volts: the controller sees M_ii / (N·m per V)
        extra["input_gain"] = np.concatenate([np.ones(4), drives.stall_torque_per_volt])
    controller = controller_kinds()[kind][1](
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
