"""The plant: any UVMS described by a model file (TOML + URDF), Eqs. (1)–(3).

``load(name_or_path, **overrides)`` builds a :class:`UVMS` from a shipped
model (``uvms model list``) or a file; ``paper_uvms(**overrides)`` is the
paper's robot, the shipped ``paper-uvms`` model. Conventions and the file
format: ``docs/models.md``.
"""

from __future__ import annotations

import dataclasses

from ..errors import ConfigError
from . import paper
from .build import Options
from .files import builtin_names, builtin_path, load, parse, read
from .params import DOF_NAMES, DOF_UNITS, ArmParams, UVMSParams, VehicleParams
from .plant import UVMS, from_spec

__all__ = [
    "UVMS",
    "load",
    "builtin_names",
    "paper_uvms",
    "paper_from_params",
    "UVMSParams",
    "VehicleParams",
    "ArmParams",
    "DOF_NAMES",
    "DOF_UNITS",
]


def paper_from_params(params: UVMSParams) -> UVMS:
    """The paper's UVMS for any :class:`UVMSParams`, through the generic model path.

    The default parameters load the shipped ``paper-uvms`` files; other
    parameters generate the same model file and URDF in memory.
    """
    if not isinstance(params, UVMSParams):
        raise ConfigError(f"params must be a UVMSParams, got {type(params).__name__}")
    options = Options(
        hydrodynamics=params.hydrodynamics,
        restoring=params.restoring,
        current=tuple(float(c) for c in params.current),
    )
    default = UVMSParams()
    if (
        params.vehicle == default.vehicle
        and params.arm == default.arm
        and (params.water_density == default.water_density)
    ):
        path = builtin_path("paper-uvms")
        spec, _, source = _read(path)
        return from_spec(spec, options, base_dir=path.parent, source=source, params=params)
    spec = parse(paper.paper_spec_dict(params), "paper-uvms (from parameters)")
    return from_spec(spec, options, urdf_text=paper.urdf_text(params),
                     source="paper-uvms (from parameters)", params=params)  # fmt: skip


def _read(path):
    return read(path)


def paper_uvms(**overrides) -> UVMS:
    """The paper's UVMS (Table 1) with our documented hydrodynamics.

    Keyword overrides: any :class:`UVMSParams` field (``hydrodynamics``,
    ``restoring``, ``water_density``, ``current``), ``vehicle`` / ``arm`` as
    dataclasses or dicts of their fields. ``paper_uvms(hydrodynamics=False)``
    is the bare rigid-body system (no added mass, damping or restoring).
    """
    changes = dict(overrides)
    for key, cls in (("vehicle", VehicleParams), ("arm", ArmParams)):
        if isinstance(changes.get(key), dict):
            sub = changes[key]
            valid = {f.name for f in dataclasses.fields(cls)}
            bad = sorted(set(sub) - valid)
            if bad:
                raise ConfigError(f"unknown {key} parameter(s) {bad}; valid: {sorted(valid)}")
            changes[key] = cls(**sub)
    return paper_from_params(UVMSParams().replace(**changes))
