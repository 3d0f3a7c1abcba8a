"""The short Python API: load a scenario, change values, run it, read the result.

>>> import uvms
>>> s = uvms.load_scenario("paper-sim")
>>> s = uvms.replace(s, {"controller.K_P[0]": 0.8, "simulation.duration": 2.0,
...                          "trajectory.truncate": True})
>>> result = uvms.simulate(s)           # a uvms.SimResult (labelled arrays)
>>> run = uvms.run(s, "runs/demo")      # or: the same as `uvms run`, into a run directory
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .runs.run import check_memory, run_loaded, run_scenario
from .scenarios.loader import apply_overrides, build, run_setup, set_key, validate
from .scenarios.loader import load_scenario as _load
from .scenarios.toml import to_toml


def load_scenario(name_or_path: str, overrides: list[str] | None = None):
    """A built-in scenario by name (``uvms list``) or a TOML file, as a frozen :class:`Scenario`.

    ``overrides``: ``"key=value"`` strings as for ``uvms run --set``.
    """
    return _load(name_or_path, overrides)


def replace(scenario, changes: dict[str, Any]):
    """A new, validated scenario with ``changes`` applied.

    Keys are dotted paths with optional indices, as for ``--set``:
    ``{"controller.T": 0.002, "controller.K_P[0]": 0.8}``. Raises
    :class:`uvms.errors.ConfigError` naming the key for a bad key or value.
    """
    data = json.loads(scenario.model_dump_json())
    for key, value in changes.items():
        try:
            set_key(data, key, value.tolist() if hasattr(value, "tolist") else value)
        except ConfigError as exc:
            raise ConfigError(f"replace({key!r}): {exc}") from None
    return validate(data, scenario.name)


def simulate(scenario, *, strict: bool = False, progress=None):
    """Build and run a scenario in memory; returns a :class:`uvms.sim.result.SimResult`.

    ``result.t`` (s), ``result.zeta`` / ``result.zeta_d`` / ``result.error`` (N, 9)
    in m and rad, ``result.dof_names``, ``result.success`` and ``result.message``.
    Logs every ``output.every``-th step, like ``uvms run``.
    """
    setup = build(scenario, strict=strict)
    check_memory(setup)
    return run_setup(setup, progress=progress, log_every=scenario.output.every)


def run(scenario, out_dir: str | Path | None = None, *, overwrite: bool = False, **kwargs):
    """Run into a run directory as ``uvms run`` does; returns a :class:`uvms.runs.run.RunOutput`.

    ``scenario``: a built-in name, a TOML path or a :class:`Scenario`
    (``replace``'s result). ``.metrics`` is the ``metrics.json`` content,
    ``.result`` the :class:`SimResult`, ``.out_dir`` the directory.
    """
    if isinstance(scenario, str | Path):
        return run_scenario(str(scenario), out_dir, overwrite=overwrite, **kwargs)
    overrides = kwargs.pop("overrides", None)
    dump = json.loads(scenario.model_dump_json())
    data = apply_overrides(json.loads(scenario.model_dump_json()), overrides or [])
    text = "# written by uvms.run() from a Scenario object\n" + to_toml(dump)
    checked = validate(data, scenario.name)
    return run_loaded(text, data, checked, out_dir, overrides, overwrite=overwrite, **kwargs)
