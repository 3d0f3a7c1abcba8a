"""Read and check a run directory written by ``uvms run`` (:mod:`uvms.runs.run`).

A run directory holds ``manifest.json``, ``scenario.toml`` (the scenario as
run, overrides included), ``trajectory.npz`` and usually ``metrics.json``.
The plant is rebuilt from the manifest's resolved scenario, so the picture
is the model that was simulated.
"""

from __future__ import annotations

import json
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..runs.rundir import RunDirError

#: Arrays ``trajectory.npz`` must hold for a picture.
REQUIRED = ("t", "zeta", "zeta_d")


@dataclass(frozen=True)
class RunData:
    """One run directory, loaded and checked.

    Attributes
    ----------
    path : the directory.
    t : (N,) s.  zeta, zeta_d : (N, n) actual and desired ζ (m, rad).
    tau : (N, n) or None, generalized force the plant received.
    channels : the other logged arrays (``thrust`` (N, 6) N, ``volts`` ...).
    plant : the UVMS rebuilt from the scenario as run.
    thrusters : None or dict with ``position``, ``direction`` (nt, 3) body
        frame, ``f_min``, ``f_max`` (nt,) N, ``names``.
    manifest, metrics : the JSON files (metrics None if absent).
    scenario_text : ``scenario.toml`` as run.  scenario : the validated config.
    status : the manifest's status (``complete``, ``failed``, ``interrupted``).
    T : control period, s.
    """

    path: Path
    t: np.ndarray
    zeta: np.ndarray
    zeta_d: np.ndarray
    tau: np.ndarray | None
    channels: dict
    plant: object
    thrusters: dict | None
    manifest: dict
    metrics: dict | None
    scenario_text: str
    scenario: object
    status: str

    @property
    def T(self) -> float:
        return float(self.scenario.controller.T)

    @property
    def duration(self) -> float:
        """Simulated time covered, s (t of the last row plus one period)."""
        return float(self.t[-1] - self.t[0] + self.T)

    @property
    def name(self) -> str:
        return str(self.manifest.get("scenario_name", self.path.name))


def _json(path: Path, what: str) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunDirError(f"{path} is missing: {what}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunDirError(
            f"{path} is not valid JSON ({exc}); the run directory is corrupted"
        ) from None
    if not isinstance(data, dict):
        raise RunDirError(f"{path} must hold a JSON object, got {type(data).__name__}")
    return data


def _thrusters(scenario, plant) -> dict | None:
    """Thruster layout to draw: from the model's geometry or file, else the pool vehicle's."""
    from .geometry import drawing_geometry

    g = drawing_geometry(plant)
    if "thruster_position" in g:
        return {
            "position": np.asarray(g["thruster_position"], float),
            "direction": np.asarray(g["thruster_direction"], float),
            "f_min": np.asarray(g.get("thruster_f_min", -np.ones(len(g["thruster_position"])))),
            "f_max": np.asarray(g.get("thruster_f_max", np.ones(len(g["thruster_position"])))),
            "names": tuple(g.get("thruster_names", ())),
        }
    act = getattr(scenario, "actuation", None)
    spec_thr = getattr(getattr(plant, "spec", None), "thrusters", None)
    if spec_thr:  # a model file's [[thrusters]] (issue 9)
        from ..model.spec import unit_direction

        lo, hi = plant.thrust_limits()  # a PWM thruster's from its curve (issue 18)
        return {
            "position": np.array([t.position for t in spec_thr], float),
            "direction": np.array([unit_direction(t.direction) for t in spec_thr]),
            "f_min": np.asarray(lo, float),
            "f_max": np.asarray(hi, float),
            "names": tuple(t.name for t in spec_thr),
        }
    if act is None or act.kind != "pool":
        return None
    from ..actuation.thrusters import pool_vehicle_thrusters

    thr = pool_vehicle_thrusters(f_max=act.thrust_max, f_min=act.thrust_min)
    return {
        "position": np.array([t.position for t in thr]),
        "direction": np.array([t.direction for t in thr]),
        "f_min": np.array([t.f_min for t in thr]),
        "f_max": np.array([t.f_max for t in thr]),
        "names": tuple(t.name for t in thr),
    }


def with_model_copy(d: Path, manifest: dict, resolved):
    """The resolved scenario with ``[plant] model`` pointing at the run's own copy of a
    custom model (``manifest["model_copy"]``), so that a run directory replays what ran."""
    copy = manifest.get("model_copy")
    if not isinstance(resolved, dict) or not isinstance(copy, str):
        return resolved
    p = d / copy
    if ".." in Path(copy).parts or not p.is_file():
        raise RunDirError(f"{d}: the run's copy of its model, {copy}, is missing; run it again")
    import copy as _copy

    out = _copy.deepcopy(resolved)
    out.setdefault("plant", {})["model"] = str(p.resolve())
    return out


def load_run(path) -> RunData:
    """Load and check a run directory; raise :class:`RunDirError` naming what is wrong."""
    from ..scenarios.loader import build, validate

    d = Path(path)
    if not d.is_dir():
        raise RunDirError(f"run directory {str(d)!r} does not exist (give a `uvms run` --out DIR)")
    manifest = _json(d / "manifest.json", "not a `uvms run` directory, or the run never started")
    status = manifest.get("status")
    if status == "running":
        raise RunDirError(
            f"{d}: manifest.json says status 'running': the run is incomplete (still running, "
            "or it crashed); run it again"
        )
    traj = d / "trajectory.npz"
    if not traj.is_file():
        raise RunDirError(f"{traj} is missing: the run wrote no trajectory; run it again")
    try:
        with np.load(traj, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise RunDirError(f"{traj} cannot be read ({exc}); the file is corrupted") from None
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise RunDirError(f"{traj} lacks {missing}; it holds {sorted(arrays)}")
    t = np.asarray(arrays.pop("t"), float)
    zeta = np.asarray(arrays.pop("zeta"), float)
    zeta_d = np.asarray(arrays.pop("zeta_d"), float)
    if t.ndim != 1 or t.size < 1 or zeta.shape != zeta_d.shape or zeta.shape[:1] != t.shape:
        raise RunDirError(
            f"{traj}: inconsistent shapes t {t.shape}, zeta {zeta.shape}, zeta_d {zeta_d.shape}"
        )
    # a diverged run keeps its partial trajectory; draw only its finite rows
    good = np.all(np.isfinite(zeta), axis=1) & np.isfinite(t)
    n = int(np.argmin(good)) if not good.all() else t.size
    if n < 1:
        raise RunDirError(f"{traj}: the first state is not finite; nothing to draw")
    resolved = with_model_copy(d, manifest, manifest.get("scenario_resolved"))
    text = (
        (d / "scenario.toml").read_text(encoding="utf-8") if (d / "scenario.toml").is_file() else ""
    )
    try:
        if isinstance(resolved, dict):
            scenario = validate(resolved, str(d / "manifest.json"))
        else:
            from ..scenarios.loader import parse_toml

            if not text:
                raise RunDirError(f"{d}: neither manifest.json nor scenario.toml has the scenario")
            scenario = validate(
                parse_toml(text, str(d / "scenario.toml")), str(d / "scenario.toml")
            )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            plant = build(scenario).plant
    except RunDirError:
        raise
    except ConfigError as exc:
        raise RunDirError(f"{d}: the scenario as run does not load: {exc}") from None
    if zeta.shape[1] != plant.dof:
        raise RunDirError(f"{traj}: zeta has {zeta.shape[1]} columns, the plant {plant.dof} DOF")
    metrics = _json(d / "metrics.json", "") if (d / "metrics.json").is_file() else None
    tau = arrays.pop("tau", None)
    channels = {
        k: v[:n] for k, v in arrays.items() if getattr(v, "ndim", 0) >= 1 and len(v) == t.size
    }
    return RunData(
        path=d,
        t=t[:n],
        zeta=zeta[:n],
        zeta_d=zeta_d[:n],
        tau=None if tau is None else np.asarray(tau, float)[:n],
        channels=channels,
        plant=plant,
        thrusters=_thrusters(scenario, plant),
        manifest=manifest,
        metrics=metrics,
        scenario_text=text or str(manifest.get("scenario_toml", "")),
        scenario=scenario,
        status=str(status),
    )


def frame_indices(t: np.ndarray, duration: float, fps: float, speed: float) -> np.ndarray:
    """Row of ``t`` shown in each video frame: frame k shows sim time k·speed/fps.

    ``floor(duration·fps/speed) + 1`` frames (capped to the last sample),
    each the latest row at or before its time: decimation of the logged
    samples only, never of the physics.
    """
    n = int(np.floor(duration * fps / speed + 1e-9)) + 1
    times = t[0] + np.arange(n) * speed / fps
    idx = np.searchsorted(t, times + 1e-12, side="right") - 1
    return np.clip(idx, 0, t.size - 1)
