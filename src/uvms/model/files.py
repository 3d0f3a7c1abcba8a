"""Finding, reading and validating model files; :func:`load`.

A model is named by a built-in name (``uvms model list``) or a path to a
``.toml`` file. Errors are :class:`uvms.errors.ConfigError` naming the file,
the element and the fix.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import tomllib
from importlib import resources
from pathlib import Path

from pydantic import ValidationError

from ..errors import ConfigError
from .build import Options
from .plant import from_spec
from .spec import ModelFile

_BUILTIN = "uvms.model.builtin"
_OPTION_KEYS = {f.name for f in dataclasses.fields(Options)}


def builtin_names() -> list[str]:
    """Names of the shipped model files."""
    files = resources.files(_BUILTIN).iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


def builtin_path(name: str) -> Path:
    return Path(str(resources.files(_BUILTIN).joinpath(f"{name}.toml")))


def resolve(name_or_path) -> Path:
    """The model file a name or path refers to."""
    s = str(name_or_path)
    if s in builtin_names():
        return builtin_path(s)
    p = Path(s)
    if p.suffix == ".toml" or p.exists() or "/" in s:
        if not p.is_file():
            raise ConfigError(f"model file {s!r} does not exist; give a .toml path or a built-in "
                              f"name ({', '.join(builtin_names())})")  # fmt: skip
        return p
    close = difflib.get_close_matches(s, builtin_names(), n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise ConfigError(
        f"no built-in model {s!r}; valid: {', '.join(builtin_names())}, or a path to a .toml "
        f"file.{hint}"
    )


def model_text(name_or_path) -> str:
    """The TOML text of a model file."""
    from ..io import read_input_text

    return read_input_text(resolve(name_or_path), "model file")


def _merge(base: dict, over: dict, path: str = "") -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k not in (
            "joint_damping", "armature", "joint_names", "lock_positions"
        ):  # fmt: skip
            out[k] = _merge(out[k], v, f"{path}{k}.")
        else:
            out[k] = copy.deepcopy(v)
    return out


def format_errors(err: ValidationError) -> str:
    lines = []
    for e in err.errors()[:4]:
        path = ".".join(str(p) for p in e["loc"]) or "(top level)"
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key (see docs/models.md for the valid keys)"
        if e["type"] == "missing":
            msg = "required key is missing"
        lines.append(f"{path}: {msg}")
    return "; ".join(lines)


def parse(data: dict, source: str) -> ModelFile:
    """Validate a model-file dict."""
    try:
        return ModelFile.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {format_errors(exc)}") from None


def read(name_or_path, overrides: dict | None = None) -> tuple[ModelFile, Path, str]:
    """(spec, directory, source name) of a model file, with ``overrides`` merged in."""
    from ..io import read_input_text

    path = resolve(name_or_path)
    try:
        data = tomllib.loads(read_input_text(path, "model file"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc}); fix the file") from None
    if overrides:
        data = _merge(data, overrides)
    return parse(data, str(path)), path.parent, str(path)


def split_overrides(overrides: dict) -> tuple[dict, Options]:
    """Model-file overrides vs plant :class:`Options` (hydrodynamics, restoring, current)."""
    file_over = {k: v for k, v in overrides.items() if k not in _OPTION_KEYS}
    opt = {k: v for k, v in overrides.items() if k in _OPTION_KEYS}
    if "current" in opt:
        raw = opt["current"]
        try:
            cur = tuple(float(c) for c in raw)
        except (TypeError, ValueError):
            cur = ()
        if len(cur) != 3 or not all(math.isfinite(c) for c in cur):
            raise ConfigError(f"current must be 3 finite numbers (m/s, NED), got {raw!r}")
        opt["current"] = cur
    return file_over, Options(**opt)


def load(name_or_path, **overrides):
    """Load a model file into a :class:`~uvms.model.plant.UVMS`.

    Parameters
    ----------
    name_or_path : a built-in name (``uvms model list``) or a ``.toml`` path.
    **overrides : model-file fields, nested tables as dicts, e.g.
        ``vehicle={"mass": 14.0}``, ``water_density=1025.0``; and the plant
        options ``hydrodynamics`` (False: the bare rigid body), ``restoring``
        and ``current`` ((3,) m/s, NED).
    """
    file_over, options = split_overrides(overrides)
    spec, base_dir, source = read(name_or_path, file_over)
    return from_spec(spec, options, base_dir=base_dir, source=source)


def bundle(plant) -> list[tuple[str, bytes]]:
    """The files that define a plant built from a model file on disk, for a run directory.

    Returns ``(relative name, content)`` pairs: the model file (its own name), its URDF
    and the meshes the URDF names by relative path, at the same relative paths as
    beside the model file, so that the copies load alone. A URDF named by an absolute
    path or one outside the model's folder goes to ``urdf/NAME`` and the copied model
    file names it there. Empty for a built-in model (its files ship with uvms) or a
    plant built from parameters.
    """
    import re
    import xml.etree.ElementTree as ET

    from ..io import read_input_text

    src = Path(str(getattr(plant, "_source", "")))
    builtin = builtin_path("any").parent  # (resources.files may be a MultiplexedPath)
    if not src.is_file() or builtin.resolve() in src.resolve().parents:
        return []
    text = read_input_text(src, "model file")
    out = []
    arm = plant.spec.arm
    if arm is not None:
        urdf = src.parent / arm.urdf
        rel = Path(arm.urdf)
        if rel.is_absolute() or ".." in rel.parts:
            rel = Path("urdf") / urdf.name
            text = re.sub(r'(?m)^(\s*urdf\s*=\s*)(["\']).*?\2', lambda m: f'{m.group(1)}"{rel}"',
                          text, count=1)  # fmt: skip
        urdf_text = read_input_text(urdf, "arm.urdf")
        out.append((rel.as_posix(), urdf_text.encode("utf-8")))
        for mesh in ET.fromstring(urdf_text).iter("mesh"):
            name = mesh.get("filename") or ""
            mp = Path(name)
            if not name or "://" in name or mp.is_absolute() or ".." in mp.parts:
                continue  # package:// and absolute meshes are not copied
            f = urdf.parent / mp
            if f.is_file():
                out.append(((rel.parent / mp).as_posix(), f.read_bytes()))
    return [(src.name, text.encode("utf-8"))] + out
