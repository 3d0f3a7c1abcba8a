"""The shipped scenario files by name, without the loader (no numpy, numba or Pinocchio).

``uvms list`` needs only the names and descriptions of the built-in scenarios
and gain sets; importing :mod:`uvms.scenarios.loader` for them (it imports the
plant, hence numba and Pinocchio) took over a second, most of ``uvms list``.
The loader validates a file when a scenario is loaded, shown or run; the
built-ins are validated by the test suite.
"""

from __future__ import annotations

import tomllib
from importlib import resources

BUILTIN = "uvms.scenarios.builtin"
GAINS = "uvms.scenarios.gains"


def _names(package: str) -> list[str]:
    files = resources.files(package).iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


def builtin_names() -> list[str]:
    """Names of the shipped scenarios."""
    return _names(BUILTIN)


def gain_set_names() -> list[str]:
    """Names of the shipped tuned gain sets (``uvms list --gains``), e.g. ``tuned-tdc-pool``.

    Each is a complete scenario file in ``uvms/scenarios/gains/``; it loads by
    name like a built-in scenario but is not listed among them.
    """
    return _names(GAINS)


def description(name: str, *, gains: bool = False) -> str:
    """The ``description`` of shipped scenario (or gain set, ``gains``) ``name``, unvalidated."""
    path = resources.files(GAINS if gains else BUILTIN).joinpath(f"{name}.toml")
    text = path.read_text(encoding="utf-8")
    return str(tomllib.loads(text).get("description", ""))
