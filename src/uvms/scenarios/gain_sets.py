"""The shipped scenario files by name: built-in scenarios and tuned gain sets.

(Named gain_sets.py, not gains.py: `uvms/scenarios/gains/` is the data folder of the sets.)

Built-ins live in ``uvms/scenarios/builtin/`` (``uvms list``); gain sets in
``uvms/scenarios/gains/`` (``uvms list --gains``): each gain set is a complete
scenario whose ``[controller]`` table holds tuned gains.

Nothing here imports numpy, numba or Pinocchio: ``uvms list`` reads names and
descriptions through this module alone (through the loader it took over a
second, most of ``uvms list``).
"""

from __future__ import annotations

import difflib
import tomllib
from importlib import resources

from ..errors import UnknownScenarioError

_BUILTIN = "uvms.scenarios.builtin"


def builtin_names() -> list[str]:
    """Names of the shipped scenarios."""
    files = resources.files(_BUILTIN).iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


_GAINS = "uvms.scenarios.gains"


def gain_set_names() -> list[str]:
    """Names of the shipped tuned gain sets (``uvms list --gains``), e.g. ``tuned-tdc-pool``.

    Each is a complete scenario file in ``uvms/scenarios/gains/``; it loads by
    name like a built-in scenario but is not listed among them.
    """
    files = resources.files(_GAINS).iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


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


def description(name: str, *, gains: bool = False) -> str:
    """The ``description`` of shipped scenario (or gain set, ``gains``) ``name``, unvalidated.

    ``uvms list`` shows it; the loader validates a file when it is loaded, shown
    or run, and the test suite validates every shipped one.
    """
    path = resources.files(_GAINS if gains else _BUILTIN).joinpath(f"{name}.toml")
    return str(tomllib.loads(path.read_text(encoding="utf-8")).get("description", ""))
