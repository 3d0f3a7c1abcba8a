"""The catalogue of stage kinds: kind → ``"module:attribute"`` of its ``SPEC``.

A module is imported only when one of its kinds is asked for
(:func:`controller`, :func:`sensing`, :func:`actuation`), so reading the
catalogue costs nothing and no stage imports it. A new controller is one
new module with a :class:`~uvms.framework.specs.ControllerSpec` plus one line
here (or, from outside the package, :func:`register`).
"""

from __future__ import annotations

import importlib

from ..errors import ConfigError

CONTROLLERS: dict[str, str] = {
    "dtde": "uvms.control.dtde:SPEC",
    "tdc": "uvms.control.tdc:SPEC",
    "tde": "uvms.control.tde:SPEC",
    "pid": "uvms.control.pid:SPEC",
    "ctc": "uvms.control.ctc:SPEC",
    "smc": "uvms.control.smc:SPEC",
}
SENSING: dict[str, str] = {
    "perfect": "uvms.sensing.perfect:SPEC",
    "pool": "uvms.sensing.pool:SPEC",
    "scaled_pool": "uvms.sensing.scaled:SPEC",
    "rov": "uvms.sensing.rov:SPEC",
}
ACTUATION: dict[str, str] = {
    "direct": "uvms.actuation.direct:SPEC",
    "pool": "uvms.actuation.pool:SPEC",
    "thrusters": "uvms.actuation.model_stage:SPEC",
}
_TABLES = {"controller": CONTROLLERS, "sensing": SENSING, "actuation": ACTUATION}
#: specs given as objects (:func:`register`) or already imported
_LOADED: dict[tuple[str, str], object] = {}


def load(entry: str):
    """The object an ``"module:attribute"`` entry names (the module is imported now)."""
    module, _, attr = entry.partition(":")
    return getattr(importlib.import_module(module), attr)


def _get(stage: str, kind: str):
    key = (stage, kind)
    if key not in _LOADED:
        table = _TABLES[stage]
        if kind not in table:
            raise ConfigError(f"unknown {stage} kind {kind!r}; valid: {sorted(table)}")
        _LOADED[key] = load(table[kind])
    return _LOADED[key]


def controller(kind: str):
    """The :class:`~uvms.framework.specs.ControllerSpec` of ``kind``."""
    return _get("controller", kind)


def sensing(kind: str):
    """The :class:`~uvms.framework.specs.SensingSpec` of ``kind``."""
    return _get("sensing", kind)


def actuation(kind: str):
    """The :class:`~uvms.framework.specs.ActuationSpec` of ``kind``."""
    return _get("actuation", kind)


def kinds(stage: str) -> list[str]:
    """The catalogued kinds of ``stage`` (``"controller"``, ``"sensing"``, ``"actuation"``)."""
    return list(_TABLES[stage])


def specs(stage: str) -> dict:
    """``{kind: SPEC}`` of every catalogued kind of ``stage`` (imports them all)."""
    return {kind: _get(stage, kind) for kind in _TABLES[stage]}


def register(stage: str, kind: str, spec) -> None:
    """Add a kind from outside the package: ``spec`` is a SPEC or an ``"module:attribute"``."""
    table = _TABLES[stage]
    if isinstance(spec, str):
        table[kind] = spec
        _LOADED.pop((stage, kind), None)
    else:
        table[kind] = f"<registered {type(spec).__name__}>"
        _LOADED[(stage, kind)] = spec
