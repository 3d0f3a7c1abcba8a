"""Which controller table each ``uvms compare --controllers`` token names.

:func:`resolve_controllers` turns tokens (``dtde``, ``tdc``, ``ctc+30``, a gain
set, a scenario file) into validated controller tables adapted to one
scenario; the rules are in :mod:`uvms.studies.compare`'s docstring.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from ..actuation.motors import paper_joint_drives
from ..errors import ConfigError
from ..framework import catalog
from ..scenarios.loader import builtin_names, gain_set_file, load_scenario, validation_context
from .gainsets import gain_names, gain_table

__all__ = ["ControllerEntry", "baseline_kinds", "resolve_controllers", "volt_driven"]

#: ``<kind>+30``, ``<kind>-15``: a model-based law with every model factor 1 ± 30 %, 15 %
_MODEL_ERROR = re.compile(r"^([a-z_]+)([+-])(\d+(?:\.\d+)?)%?$")


def baseline_kinds() -> list[str]:
    """The catalogued controller kinds that are comparison baselines (``SPEC.baseline``)."""
    return [k for k, s in catalog.specs("controller").items() if s.baseline]


def model_kinds() -> list[str]:
    """The catalogued controller kinds that use a plant model (``SPEC.uses_model``)."""
    return [k for k, s in catalog.specs("controller").items() if s.uses_model]


@dataclass(frozen=True)
class ControllerEntry:
    """One row of a comparison: a label, its validated controller table and where it came from."""

    label: str
    config: object
    source: str


def volt_driven(scenario) -> bool:
    """True if the scenario's joint commands are volts (pool actuation)."""
    act = getattr(scenario, "actuation", None)
    return act is not None and act.kind == "pool"


def _scenario_controller(name_or_path: str) -> tuple[dict, bool]:
    """(controller table, its joint gains are in volts) of a built-in name or a file."""
    sc = load_scenario(name_or_path)
    return sc.controller.model_dump(), volt_driven(sc)


def _adapt(table: dict, scenario, in_volts: bool) -> dict:
    """Give a controller table the scenario's T and controlled mask, and its command units.

    ``in_volts``: the table's joint gains are already per volt (they come from
    a scenario with pool actuation) and are not converted again.
    """
    own = scenario.controller
    table = dict(table)
    table["T"] = own.T
    mask = getattr(own, "controlled", None)
    if mask is not None:
        table["controlled"] = list(mask)
    if volt_driven(scenario) and not in_volts:
        k_v = np.concatenate([np.ones(4), paper_joint_drives().stall_torque_per_volt])
        for key in catalog.controller(table["kind"]).force_unit_keys:
            if table.get(key) is not None:
                table[key] = (np.asarray(table[key], dtype=float) / k_v).tolist()
    return table


def _validate_for(schema, table, scenario, tok, source):
    """The controller table validated against the scenario plant's DOFs."""
    try:
        return schema.model_validate(table, context=validation_context(scenario.plant))
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        own = _own_gain_kinds(scenario.name)
        also = f" (scenario {scenario.name!r} ships gains for: dtde, {', '.join(own)})"
        also = also if own else ""
        raise ConfigError(
            f"--controllers {tok!r} (gains from {source}): {where}: "
            f"{first['msg'].removeprefix('Value error, ')}; for this plant give a scenario or "
            f".toml file whose [controller] has one gain per DOF{also}"
        ) from None


def _own_gain_kinds(name: str) -> list[str]:
    """The kinds ``K`` with a shipped gain set ``NAME-K`` (see :func:`_own_gain_file`)."""
    return [k for k in baseline_kinds() if _own_gain_file(f"{name}-{k}") is not None]


def _own_gain_file(name: str) -> str | None:
    """Path of the shipped gain set ``name``, or None (see ``loader.gain_set_file``)."""
    return gain_set_file(name)


_GAIN_SUFFIXES = (("-clean", "-clean"), ("-robust", ""), ("-pool", "-pool"))


def _gain_set(tok: str, noisy: bool, pool: bool = False) -> tuple[str, str]:
    """(kind, file suffix) for a tuned-gains token.

    ``-clean``, ``-robust`` or ``-pool`` force a set; otherwise the pool set for a scenario
    with the pool actuators, else the robust set with noise and the clean set without.
    """
    for suffix, files in _GAIN_SUFFIXES:
        if tok.endswith(suffix):
            return tok.removesuffix(suffix).removesuffix("-tuned"), files
    return tok.removesuffix("-tuned"), "-pool" if pool else ("" if noisy else "-clean")


def _gain_table(name: str) -> tuple[dict, bool]:
    """(controller table in N / N·m units, False) of a shipped gain set."""
    # a pool set holds volts on the joints: back to N·m here, _adapt converts to the
    # scenario's command units (so a pool set also runs on a direct-actuation scenario)
    return gain_table(name, torque_units=True), False


def resolve_controllers(
    tokens: Sequence[str], scenario, *, noisy: bool | None = None
) -> list[ControllerEntry]:
    """Controller tables for ``tokens`` (module docstring), adapted to ``scenario``.

    ``noisy`` picks the gain set of a plain ``<kind>`` token: the robust set
    (tuned with and without noise) if True, the clean set if False; default
    True unless the scenario's sensing is perfect.

    Raises
    ------
    ConfigError
        For an unknown token, naming the valid ones.
    """
    baselines, with_model = baseline_kinds(), model_kinds()
    if noisy is None:
        sensing = getattr(scenario, "sensing", None)
        noisy = sensing is not None and sensing.kind != "perfect"
    actuation = getattr(scenario, "actuation", None)
    pool = actuation is not None and actuation.kind == "pool"
    tuned = ("dtde-tuned", *baselines)
    out = []
    seen = set()
    for raw in tokens:
        tok = raw.strip()
        if not tok:
            continue
        if tok in seen:
            raise ConfigError(f"--controllers lists {tok!r} twice")
        seen.add(tok)
        m = _MODEL_ERROR.match(tok)
        m = m if m and m.group(1) in with_model else None
        gains = _own_gain_file(f"{scenario.name}-{tok}") if tok in baselines else None
        gains = gains or (_own_gain_file(tok) if tok.startswith(f"{scenario.name}-") else None)
        if gains is not None:
            table, in_volts = _scenario_controller(gains)
            source = f"{Path(gains).stem} (this scenario's gain set)"
        elif tok == "dtde":
            own = scenario.controller
            if own.kind == "dtde":
                paper = scenario.plant.model in (None, "paper-uvms")
                what = "paper gains" if paper else "its gains"
                table, source = own.model_dump(), f"scenario {scenario.name!r} ({what})"
                in_volts = volt_driven(scenario)
            else:
                table, in_volts = _scenario_controller("paper-sim")
                source = "paper-sim (paper gains)"
        elif re.sub(r"-(clean|robust|pool)$", "", tok) in tuned:
            kind, files = _gain_set(tok, noisy, pool)
            table, in_volts = _gain_table(f"tuned-{kind}{files}")
            source = f"tuned-{kind}{files} (uvms tune)"
        elif m:
            kind, sign, pct = m.group(1), m.group(2), float(m.group(3))
            f = 1.0 + (pct if sign == "+" else -pct) / 100.0
            if f <= 0:
                raise ConfigError(f"{tok!r}: model error must stay above -100 %")
            files = _gain_set(kind, noisy, pool)[1]
            table, in_volts = _gain_table(f"tuned-{kind}{files}")
            table["model_error"] = dict(added_mass=f, damping=f, link_mass=f)
            source = f"tuned-{kind}{files}, every model factor × {f:g}"
        elif tok in gain_names():
            (table, in_volts), source = _gain_table(tok), f"{tok} (uvms tune)"
        elif tok.endswith(".toml") or tok in builtin_names():
            (table, in_volts), source = _scenario_controller(tok), tok
        else:
            errs = [f"{k}+30" for k in with_model[:1]] + [f"{k}-15" for k in with_model[1:2]]
            valid = ["dtde", "dtde-tuned", *baselines, "<any of these>-clean",
                     "<any of these>-robust", "<any of these>-pool", *errs,
                     "a gain set of `uvms list --gains`"]  # fmt: skip
            raise ConfigError(
                f"unknown controller {tok!r}; valid: {', '.join(valid)}, a built-in scenario "
                "name or a .toml file"
            )
        table = _adapt(table, scenario, in_volts)
        schema = catalog.controller(table["kind"]).config
        out.append(ControllerEntry(tok, _validate_for(schema, table, scenario, tok, source),
                                   source))  # fmt: skip
    if not out:
        raise ConfigError("--controllers is empty; give e.g. dtde,tdc,pid,ctc")
    return out
