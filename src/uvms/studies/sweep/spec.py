"""Sweep files: schema, validation and expansion into runs.

A sweep file (TOML) names a base scenario and what to vary::

    scenario = "paper-sim"            # built-in name, or a path (relative to this file)
    controllers = ["dtde", "ctc"]     # optional: `uvms compare` tokens, one table each
    seeds = 3                         # or a list [0, 5, 9]; N = base seed .. base seed + N-1
    keep = "metrics"                  # or "trajectories": also keep every run's directory

    [set]                             # fixed overrides, every run
    "simulation.duration" = 2.0
    "trajectory.truncate" = true

    [grid]                            # full factorial
    "controller.T" = [0.0005, 0.001, 0.002]
    "controller.Mbar_prime" = { scale = [0.5, 1, 2] }   # factors of the base value

    [random]                          # Monte Carlo, from one seeded generator
    samples = 50
    seed = 0
    "plant.vehicle.mass" = { scale = [0.7, 1.3] }    # base value x U(0.7, 1.3)
    "controller.K_P[0]" = { normal = [0.4, 0.05] }

Keys are the scenario's dotted keys with indices
(:func:`uvms.scenarios.loader.parse_key`). Distributions: ``normal = [mean,
std]``, ``uniform = [lo, hi]``, ``lognormal = [mu, sigma]`` (of the log),
``scale = [lo, hi]`` (multiplies the base value, vectors as a whole, by one
U(lo, hi) factor). Runs are the product controllers × grid × samples ×
seeds, in that order, seeds innermost; every run gets the same samples, so
grid points and controllers are compared on paired draws.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ...errors import ConfigError
from ...scenarios.loader import (
    anchor_model_path,
    builtin_names,
    builtin_text,
    get_key,
    parse_key,
    parse_toml,
    set_key,
    validate,
)
from ..controllers import resolve_controllers

__all__ = ["DISTRIBUTIONS", "Run", "SweepPlan", "SweepSpec", "expand", "load_spec", "parse_spec"]

DISTRIBUTIONS = ("normal", "uniform", "lognormal", "scale")
_RESERVED_RANDOM = ("samples", "seed")


class SpecError(ConfigError):
    """A sweep file is invalid (the message names the key and the fix)."""


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class RandomSpec(_Strict):
    samples: Annotated[int, Field(ge=1)]
    seed: Annotated[int, Field(ge=0)] = 0
    dists: dict[str, tuple[str, tuple[float, float]]] = {}


class SweepSpec(_Strict):
    """A validated sweep file (module docstring)."""

    scenario: str
    description: str = ""
    controllers: list[str] | None = None
    seeds: Annotated[int, Field(ge=1)] | list[Annotated[int, Field(ge=0)]] = 1
    keep: Literal["metrics", "trajectories"] = "metrics"
    #: metrics to tabulate and plot (column names); default: the headline metrics
    metrics: list[str] | None = None
    set: dict[str, Any] = {}
    grid: dict[str, list[Any]] = {}
    #: grid keys given as ``{ scale = [f1, f2, ...] }``: their values are factors of the base
    grid_scale: list[str] = []
    random: RandomSpec | None = None

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if isinstance(v, list):
            if not v:
                raise ValueError("an empty list; give a count (seeds = 3) or seeds")
            if len(set(v)) != len(v):
                raise ValueError(f"lists a seed twice: {v}")
        return v

    def canonical(self) -> str:
        """The fields that decide the runs, as JSON (``description``, ``metrics`` only display)."""
        return json.dumps(self.model_dump(mode="json", exclude={"description", "metrics"}),
                          sort_keys=True)  # fmt: skip


def _flatten(table: dict, where: str, is_leaf) -> dict[str, Any]:
    """``{"a": {"b": 1}}`` (TOML dotted keys unquoted) -> ``{"a.b": 1}``."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict) and not is_leaf(v):
            for kk, vv in _flatten(v, where, is_leaf).items():
                out[f"{k}.{kk}"] = vv
        else:
            out[k] = v
    return out


def _is_scale_list(v) -> bool:
    return isinstance(v, dict) and list(v) == ["scale"]


def _is_dist(v) -> bool:
    return isinstance(v, dict) and len(v) == 1 and next(iter(v)) in DISTRIBUTIONS


def _pair(key: str, name: str, v) -> tuple[float, float]:
    ok = (isinstance(v, list) and len(v) == 2
          and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v))  # fmt: skip
    if not ok or not all(math.isfinite(x) for x in v):
        raise SpecError(f"[random] {key!r}: {name} needs two finite numbers, got {v!r}")
    a, b = float(v[0]), float(v[1])
    if name in ("uniform", "scale") and not a < b:
        raise SpecError(f"[random] {key!r}: {name} = [lo, hi] needs lo < hi, got {v!r}")
    if name in ("normal", "lognormal") and not b >= 0:
        raise SpecError(f"[random] {key!r}: {name} = [mean, std] needs std >= 0, got {v!r}")
    return a, b


def parse_spec(data: dict, source: str = "<sweep>") -> SweepSpec:
    """Validate a parsed sweep file into a :class:`SweepSpec`."""
    if not isinstance(data, dict):
        raise SpecError(f"{source}: a sweep file must be a table")
    _check_top_keys(data, source)
    data = dict(data)
    for name in ("set", "grid", "random"):
        if name in data and not isinstance(data[name], dict):
            raise SpecError(f"{source}: [{name}] must be a table, got {data[name]!r}")
    data["set"] = _flatten(data.get("set", {}), "set", lambda v: False)
    grid = _flatten(data.get("grid", {}), "grid", _is_scale_list)
    data["grid_scale"] = []
    for key, values in list(grid.items()):
        if _is_scale_list(values):
            values = values["scale"]
            ok = isinstance(values, list) and values and all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                and x > 0 for x in values)  # fmt: skip
            if not ok:
                raise SpecError(f"{source}: [grid] {key!r}: scale needs a list of factors > 0, "
                                f"got {values!r}")  # fmt: skip
            grid[key] = [float(x) for x in values]
            data["grid_scale"].append(key)
            continue
        if not isinstance(values, list) or not values:
            raise SpecError(
                f"{source}: [grid] {key!r} = {values!r}: give a non-empty list of values, "
                f'e.g. "{key}" = [1, 2, 3]'
            )
    data["grid"] = grid
    if "random" in data:
        rnd = dict(data["random"])
        head = {k: rnd.pop(k) for k in _RESERVED_RANDOM if k in rnd}
        if "samples" not in head:
            raise SpecError(f"{source}: [random] needs samples = N (the number of draws)")
        dists = {}
        for key, v in _flatten(rnd, "random", _is_dist).items():
            if not _is_dist(v):
                raise SpecError(
                    f"{source}: [random] {key!r} = {v!r}: give one distribution, "
                    f"{{ normal = [mean, std] }}, {{ uniform = [lo, hi] }}, "
                    f"{{ lognormal = [mu, sigma] }} or {{ scale = [lo, hi] }}"
                )
            name, pair = next(iter(v.items()))
            dists[key] = (name, _pair(key, name, pair))
        data["random"] = {**head, "dists": dists}
    for table in ("set", "grid"):
        for key in data[table]:
            _check_key_syntax(parse_key, source, table, key)
    for key in data.get("random", {}).get("dists", {}):
        _check_key_syntax(parse_key, source, "random", key)
    both = set(data["grid"]) & set(data.get("random", {}).get("dists", {}))
    both |= (set(data["grid"]) | set(data.get("random", {}).get("dists", {}))) & set(data["set"])
    if both:
        raise SpecError(f"{source}: key {sorted(both)[0]!r} is in more than one of [set], [grid], "
                        "[random]; give each key once")  # fmt: skip
    for key in list(data["grid"]) + list(data.get("random", {}).get("dists", {})):
        if parse_key(key)[:2] == ["simulation", "seed"]:
            raise SpecError(f"{source}: vary the seed with seeds = N or a list, not {key!r}")
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as exc:
        e = exc.errors()[0]
        loc = ".".join(str(p) for p in e["loc"] if p != "dists")
        if e["type"] == "missing" and loc == "scenario":
            raise SpecError(
                f'{source}: the sweep file needs scenario = "NAME" (a built-in scenario name, '
                "or a path relative to the sweep file)"
            ) from None
        if e["type"] == "missing":
            raise SpecError(f"{source}: required key {loc!r} is missing") from None
        if e["type"] == "extra_forbidden":
            raise SpecError(
                f"{source}: unknown key {loc!r} in the sweep file; valid: "
                f"{', '.join(SweepSpec.model_fields)} (scenario keys go in [set], [grid] or "
                "[random], quoted)"
            ) from None
        raise SpecError(
            f"{source}: {loc} = {e.get('input')!r}: {e['msg'].removeprefix('Value error, ')}"
        ) from None


#: what users write for a sweep file's keys, and the key they mean
_SYNONYMS = {"base": "scenario", "base_scenario": "scenario", "scenario_file": "scenario",
             "seed": "seeds", "controller": "controllers", "sample": "random",
             "samples": "random", "fixed": "set", "overrides": "set"}  # fmt: skip
#: fields of :class:`SweepSpec` the parser fills in itself (never a user's key)
_INTERNAL = ("grid_scale",)


def _check_top_keys(data: dict, source: str) -> None:
    """An unknown top-level key is named with the key it is most likely meant to be."""
    import difflib

    valid = [k for k in SweepSpec.model_fields if k not in _INTERNAL]
    for k in data:
        if k in valid:
            continue
        close = [_SYNONYMS[k]] if k in _SYNONYMS else difflib.get_close_matches(k, valid, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise SpecError(
            f"{source}: unknown key {k!r}{hint}; a sweep file's keys are {', '.join(valid)} "
            "(scenario keys go in [set], [grid] or [random], quoted)"
        )


#: the most runs a sweep may have without ``--max-runs`` (docs/sweeps.md)
MAX_RUNS = 10_000


def run_count(spec: SweepSpec) -> int:
    """How many runs a sweep expands to: controllers x grid points x samples x seeds
    (exact integer arithmetic, computed before anything is expanded)."""
    n = len(spec.controllers) if spec.controllers else 1
    for values in spec.grid.values():
        n *= len(values)
    if spec.random:
        n *= spec.random.samples
    return n * (spec.seeds if isinstance(spec.seeds, int) else len(spec.seeds))


def check_size(spec: SweepSpec, max_runs: int | None, source: str) -> int:
    """The run count; :class:`SpecError` if it is over ``max_runs`` (default
    :data:`MAX_RUNS`), naming the count, its factors and ``--max-runs``."""
    limit = MAX_RUNS if max_runs is None else int(max_runs)
    n = run_count(spec)
    if n > limit:
        parts = [f"{len(spec.controllers)} controllers"] if spec.controllers else []
        parts += [f"{len(v)} {k}" for k, v in spec.grid.items()]
        if spec.random:
            parts.append(f"{spec.random.samples} samples")
        seeds = spec.seeds if isinstance(spec.seeds, int) else len(spec.seeds)
        if seeds > 1:
            parts.append(f"{seeds} seeds")
        raise SpecError(
            f"{source}: the sweep has {n:,} runs ({' x '.join(parts) or '1'}), over the limit "
            f"of {limit:,}; shrink the grid, or pass --max-runs {n} to run it anyway "
            "(docs/sweeps.md)"
        )
    return n


def _check_key_syntax(parse_key, source, table, key):
    try:
        parse_key(key)
    except ConfigError as exc:
        raise SpecError(f"{source}: [{table}] {exc}") from None


def load_spec(path: str | Path) -> tuple[SweepSpec, Path]:
    """(spec, the file's directory) from a sweep file path."""
    p = Path(path)
    if not p.is_file():
        raise SpecError(f"sweep file {str(path)!r} does not exist")
    from ...io import read_input_text

    try:
        text = read_input_text(p, "sweep file")
    except ConfigError as exc:
        raise SpecError(str(exc)) from None
    return parse_spec(parse_toml(text, str(p)), str(p)), p.parent


# --------------------------------------------------------------------------- expansion


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its id, the values it sets and its seed."""

    run_id: str
    index: int
    controller: str | None
    values: dict[str, Any]  # key -> value applied (after scale)
    factors: dict[str, float]  # scale keys -> the drawn factor
    sample: int | None
    seed: int

    def overrides(self) -> list[str]:
        """``--set`` strings that replay this run with ``uvms run`` (plus the [set] table)."""
        return [f"{k}={toml_value(v)}" for k, v in self.values.items()] + [
            f"simulation.seed={self.seed}"
        ]


@dataclass
class SweepPlan:
    """The expanded sweep: base scenario data (after ``[set]``) per controller, and the runs."""

    spec: SweepSpec
    base_source: str
    base: dict[str | None, dict]  # controller token (None: the scenario's own) -> data
    runs: list[Run]
    grid_keys: list[str]
    random_keys: list[str]
    samples: dict[str, np.ndarray] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def varied(self) -> list[str]:
        lead = ["controller"] if self.spec.controllers and len(self.spec.controllers) > 1 else []
        return lead + self.grid_keys + self.random_keys

    def fingerprint(self) -> str:
        """A hash of everything that decides the runs (spec and resolved base scenarios)."""
        h = hashlib.sha256(self.spec.canonical().encode())
        h.update(json.dumps(self.base, sort_keys=True, default=str).encode())
        return h.hexdigest()[:16]


def toml_value(v) -> str:
    """A Python value as TOML (for ``--set`` strings)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float | np.integer | np.floating):
        f = float(v)
        if isinstance(v, int | np.integer):
            return str(int(v))
        return "nan" if math.isnan(f) else ("inf" if f == math.inf else repr(f).replace("e+", "e"))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple | np.ndarray):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        items = (f"{k} = {toml_value(x)}" for k, x in v.items() if x is not None)
        return "{" + ", ".join(items) + "}"
    raise SpecError(f"cannot write {v!r} as TOML")


def _draw(name: str, a: float, b: float, rng: np.random.Generator, n: int) -> np.ndarray:
    if name == "normal":
        return rng.normal(a, b, n)
    if name == "lognormal":
        return rng.lognormal(a, b, n)
    return rng.uniform(a, b, n)  # uniform, scale


def _scaled(base, f: float):
    if isinstance(base, list):
        return [_scaled(x, f) for x in base]
    if isinstance(base, bool) or not isinstance(base, int | float):
        raise SpecError(f"scale needs a number or a list of numbers, the base value is {base!r}")
    return float(base) * f


def _load_base(spec: SweepSpec, here: Path) -> tuple[str, dict]:
    name = spec.scenario
    if name in builtin_names() and not name.endswith(".toml"):
        return name, parse_toml(builtin_text(name), name)
    p = Path(name)
    if not p.is_absolute():
        p = here / p
    if not p.is_file():
        builtin_text(name)  # raises with the valid names and a near miss
    from ...io import read_input_text

    try:
        data = parse_toml(read_input_text(p, "sweep scenario file"), str(p))
    except ConfigError as exc:
        raise SpecError(str(exc)) from None
    return str(p), anchor_model_path(data, p.parent)


def _validate(data: dict, what: str):
    try:
        return validate(data, what)
    except ConfigError as exc:
        raise SpecError(str(exc)) from None


def _probe(base: dict, key: str, value, source: str, table: str) -> None:
    """Exit-2 check: does ``key`` name a scenario entry, and is ``value`` valid there?"""
    d = copy.deepcopy(base)
    try:
        set_key(d, key, value)
    except ConfigError as exc:
        raise SpecError(f"{source}: [{table}] {exc}") from None
    _validate(d, f"{source}: [{table}] {key!r} = {toml_value(value)}")


def _probe_key_only(base: dict, key: str, value, source: str) -> None:
    """A [random] key must name a scenario entry; a bad *value* drawn is the run's problem."""
    d = copy.deepcopy(base)
    try:
        set_key(d, key, value)
    except ConfigError as exc:
        raise SpecError(f"{source}: [random] {exc}") from None
    try:
        validate(d, "")
    except ConfigError as exc:
        msg = str(exc)
        if "unknown key" in msg:
            raise SpecError(f"{source}: [random] {key!r}: {msg.removeprefix(': ')}") from None


def expand(spec: SweepSpec, here: str | Path = ".", source: str = "<sweep>",
           max_runs: int | None = None) -> SweepPlan:  # fmt: skip
    """Resolve the base scenario(s), check every key, draw the samples, list the runs.

    Raises :class:`SpecError` (exit 2 on the command line) for a bad key, a
    grid value the scenario rejects, or a scale on a non-number; values drawn
    at random are checked per run (an invalid draw is a row, not an error).
    """
    check_size(spec, max_runs, source)
    here = Path(here)
    base_source, raw = _load_base(spec, here)
    base = copy.deepcopy(raw)
    for key, value in spec.set.items():
        if key == "plant.model" and isinstance(value, str):  # relative to the sweep file
            value = anchor_model_path({"plant": {"model": value}}, here)["plant"]["model"]
        try:
            set_key(base, key, value)
        except ConfigError as exc:
            raise SpecError(f"{source}: [set] {exc}") from None
    scenario = _validate(base, f"{source}: the base scenario {spec.scenario!r} with [set]")
    bases: dict[str | None, dict] = {}
    if spec.controllers:
        try:
            entries = resolve_controllers(spec.controllers, scenario)
        except ConfigError as exc:
            raise SpecError(f"{source}: controllers: {exc}") from None
        for e in entries:
            d = copy.deepcopy(base)
            d["controller"] = e.config.model_dump(mode="json")
            for key, value in spec.set.items():
                if key.startswith("controller."):  # [set] applies to every controller's table
                    set_key(d, key, value)
            _validate(d, f"{source}: controller {e.label!r} with [set]")
            bases[e.label] = d
    else:
        bases[None] = base
    first = next(iter(bases.values()))
    for key, values in spec.grid.items():
        for v in values:
            for ctl, b in bases.items():
                if key in spec.grid_scale:
                    try:
                        v = _scaled(get_key(b, key), v)
                    except (SpecError, ConfigError) as exc:
                        raise SpecError(
                            f"{source}: [grid] {key!r} = {{ scale = ... }} needs a numeric base "
                            f"value in the scenario{'' if ctl is None else f' ({ctl})'}: {exc}"
                        ) from None
                _probe(b, key, v, source, "grid")
    random_keys = list(spec.random.dists) if spec.random else []
    samples: dict[str, np.ndarray] = {}
    if spec.random:
        rng = np.random.default_rng(spec.random.seed)
        for key, (name, (a, b)) in spec.random.dists.items():
            samples[key] = _draw(name, a, b, rng, spec.random.samples)
        for key, (name, _) in spec.random.dists.items():
            for ctl, b in bases.items():
                if name == "scale":
                    try:
                        bv = get_key(b, key)
                    except ConfigError:
                        raise SpecError(
                            f"{source}: [random] {key!r} = {{ scale = ... }} needs a base value, "
                            f"and the scenario{'' if ctl is None else f' ({ctl})'} sets none "
                            "there; give it in [set] or use uniform"
                        ) from None
                    try:
                        _scaled(bv, 1.0)
                    except SpecError as exc:
                        raise SpecError(f"{source}: [random] {key!r}: {exc}") from None
                    probe = bv
                else:
                    probe = float(samples[key][0])
                _probe_key_only(b, key, probe, source)
    seed0 = int(get_key(first, "simulation.seed")) if _has(first, "simulation.seed") else 0
    seeds = (list(range(seed0, seed0 + spec.seeds)) if isinstance(spec.seeds, int)
             else list(spec.seeds))  # fmt: skip
    grid_points = list(itertools.product(*spec.grid.values())) if spec.grid else [()]
    sample_ids: list[int | None] = list(range(spec.random.samples)) if spec.random else [None]
    runs: list[Run] = []
    for ctl, b in bases.items():
        for point in grid_points:
            for s in sample_ids:
                values = dict(zip(spec.grid, point, strict=True))
                factors = {}
                for key in spec.grid_scale:
                    factors[key] = values[key]
                    values[key] = _scaled(get_key(b, key), values[key])
                for key in random_keys:
                    name = spec.random.dists[key][0]
                    x = float(samples[key][s])
                    if name == "scale":
                        factors[key] = x
                        values[key] = _scaled(get_key(b, key), x)
                    else:
                        values[key] = x
                for seed in seeds:
                    i = len(runs)
                    runs.append(Run(f"r{i:05d}", i, ctl, dict(values), dict(factors), s, seed))
    plan = SweepPlan(spec, base_source, bases, runs, list(spec.grid), random_keys, samples)
    if len(seeds) > 1 and not any(uses_rng(b) for b in bases.values()) and not _varies_rng(spec):
        plan.warnings.append(
            f"seeds = {len(seeds)}, but {spec.scenario!r} has perfect sensing and no period "
            "jitter: nothing random, every seed gives the same run. Set sensing.kind "
            '(e.g. "scaled_pool") or simulation.period_jitter for the seeds to matter.'
        )
    return plan


def _has(data: dict, key: str) -> bool:
    try:
        get_key(data, key)
    except ConfigError:
        return False
    return True


def uses_rng(data: dict) -> bool:
    """Does a scenario (as data) draw random numbers (sensing noise, period jitter)?"""
    sensing = data.get("sensing", {}) or {}
    sim = data.get("simulation", {}) or {}
    return sensing.get("kind", "perfect") != "perfect" or float(sim.get("period_jitter", 0)) > 0


def _varies_rng(spec: SweepSpec) -> bool:
    keys = list(spec.grid) + (list(spec.random.dists) if spec.random else [])
    return any(k.startswith(("sensing.", "simulation.period_jitter")) for k in keys)
