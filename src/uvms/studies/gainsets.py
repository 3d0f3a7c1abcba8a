"""The shipped tuned gain sets (``uvms/scenarios/gains/``, ``uvms list --gains``), read.

Each gain file is a complete scenario whose ``[controller]`` table holds the
gains the tuning procedure (:mod:`uvms.studies.tuning`) found; ``uvms compare``
and the sweeps take their rows from here.
"""

from __future__ import annotations

import difflib

import numpy as np

from ..actuation.motors import paper_joint_drives
from ..errors import UnknownScenarioError
from ..framework import catalog
from ..scenarios.loader import gain_set_file, gain_set_names, load_scenario


def gain_names() -> list[str]:
    """Names of the shipped tuned gain sets (``uvms list --gains``), e.g. ``tuned-tdc-pool``."""
    return gain_set_names()


def gain_path(name: str) -> str:
    """Path of a shipped gain set's TOML file (:class:`UnknownScenarioError` names the valid)."""
    names = gain_names()
    path = gain_set_file(name)
    if path is None:
        close = difflib.get_close_matches(name, names, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise UnknownScenarioError(
            f"no tuned gain set {name!r}; valid: {', '.join(names)} (`uvms list --gains`).{hint}"
        )
    return path


def load_gain_set(name: str):
    """A shipped gain set as a validated :class:`~uvms.scenarios.schema.Scenario`.

    Each gain file is a complete scenario (its tuning scenario with the tuned
    ``[controller]``), so ``uvms run PATH`` runs it; its ``[controller]`` table is the gains.
    """
    return load_scenario(gain_path(name))


def gain_table(name: str, *, torque_units: bool = False) -> dict:
    """The ``[controller]`` table of a shipped gain set, as a dict.

    With ``torque_units``, entries that a volt-driven gain set holds in volts (the joint
    entries of force-like gains, its SPEC's ``force_unit_keys``, of a set tuned with ``[actuation]
    kind = "pool"``) are multiplied by the drives' N·m per V, so that every table is in the
    N / N·m units of the sets tuned without drives.
    """
    sc = load_gain_set(name)
    table = sc.controller.model_dump()
    if torque_units and sc.actuation.kind == "pool":
        k_v = np.concatenate([np.ones(4), paper_joint_drives().stall_torque_per_volt])
        for key in catalog.controller(table["kind"]).force_unit_keys:
            if table.get(key) is not None:
                table[key] = (np.asarray(table[key], dtype=float) * k_v).tolist()
    return table
