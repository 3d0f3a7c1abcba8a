"""The results table: one row per run, flattened, in ``DIR/results.parquet``.

Columns: ``run_id``, ``index``, ``controller`` (with a controllers list),
every varied key (a vector value as ``key[i]``; a ``scale`` draw also as
``key:scale``, the factor), ``sample``, ``seed``, every number of the run's
``metrics.json`` (per-DOF lists as ``<metric>_<dof>``, e.g. ``rms_psi``;
end-effector axes as ``_x``/``_y``/``_z``; nested tables joined with ``_``),
``status``, ``message``, ``wall_s``, ``cpu_s``, ``worker`` and ``replay`` (the
``--set`` options that rerun it alone with ``uvms run``).

The file is rewritten whole, to a temporary name and renamed
(:func:`write_table`), so a reader or a killed sweep never sees half a file.
"""

from __future__ import annotations

import math
import os
import shlex
from pathlib import Path
from typing import Any

import numpy as np

from ...io import _tmp_in
from .spec import toml_value

# Start-up time: pyarrow loads only when the table is written or read.

__all__ = ["flatten_metrics", "read_table", "row_for", "write_table"]

_SKIP = {"scenario", "dof_names", "units", "controlled", "warnings", "printed_tables",
         "fault_lines", "table3_note", "success", "message", "seed", "steps_per_s"}  # fmt: skip
_AXES = ("x", "y", "z")
META = ("run_id", "index", "status", "message", "wall_s", "worker", "replay")


def _suffixes(key: str, n: int, dof_names: list[str]) -> list[str]:
    if n == len(dof_names):
        return list(dof_names)
    if n == 3 and "ee_axis" in key:
        return list(_AXES)
    if n == 4 and key.startswith("wrench_deficit"):
        return ["X", "Y", "Z", "N"]
    return [str(i) for i in range(n)]


def flatten_metrics(m: dict, prefix: str = "", dof_names: list[str] | None = None) -> dict:
    """Numbers of a metrics dict as flat columns (module docstring)."""
    dof_names = list(dof_names or m.get("dof_names") or [])
    out: dict[str, Any] = {}
    for k, v in m.items():
        if not prefix and k in _SKIP:
            continue
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten_metrics(v, f"{name}_", dof_names))
        elif isinstance(v, list | tuple):
            if v and all(_num(x) for x in v):
                for suf, x in zip(_suffixes(name, len(v), dof_names), v, strict=True):
                    out[f"{name}_{suf}"] = _f(x)
        elif isinstance(v, bool):
            out[name] = v
        elif _num(v):
            out[name] = _f(v)
        elif isinstance(v, str) and prefix:
            out[name] = v
    return out


def _num(x) -> bool:
    return x is None or (isinstance(x, int | float | np.integer | np.floating)
                         and not isinstance(x, bool))  # fmt: skip


def _f(x) -> float:
    return math.nan if x is None else float(x)


def _values(run) -> dict:
    out: dict[str, Any] = {}
    for k, v in run.values.items():
        if isinstance(v, list):
            for i, x in enumerate(v):
                out[f"{k}[{i}]"] = x
        else:
            out[k] = v
    for k, f in run.factors.items():
        out[f"{k}:scale"] = f
    return out


def row_for(run, res: dict, fixed: dict | None = None, controller: dict | None = None) -> dict:
    """The table row of a finished run (``res`` from :func:`uvms.studies.sweep.execute.run_task`).

    ``fixed``: the sweep's ``[set]``; ``controller``: the run's controller
    table when the sweep lists controllers (both go into ``replay``).
    """
    row: dict[str, Any] = {"run_id": run.run_id, "index": run.index}
    if run.controller is not None:
        row["controller"] = run.controller
    row.update(_values(run))
    row["sample"] = -1 if run.sample is None else run.sample
    row["seed"] = run.seed
    row.update(flatten_metrics(res.get("metrics") or {}))
    row["status"] = res["status"]
    row["message"] = str(res.get("message", ""))
    row["wall_s"] = float(res.get("wall_s", math.nan))
    row["cpu_s"] = float(res.get("cpu_s", math.nan))
    row["worker"] = str(res.get("worker", ""))
    sets = {"controller": controller} if controller is not None else {}
    sets.update({**(fixed or {}), **run.values, "simulation.seed": run.seed})
    row["replay"] = " ".join(
        "--set " + shlex.quote(f"{k}={toml_value(v).replace(', ', ',')}") for k, v in sets.items()
    )
    return row


def _column(values: list):
    import pyarrow as pa

    kinds = {type(v) for v in values if v is not None}
    if kinds <= {bool}:
        return pa.array(values, type=pa.bool_())
    if kinds <= {int, np.int64}:
        return pa.array(values, type=pa.int64())
    if kinds <= {int, float, bool, np.float64, np.int64}:
        return pa.array([math.nan if v is None else float(v) for v in values], type=pa.float64())
    return pa.array([None if v is None else str(v) for v in values], type=pa.string())


def write_table(path: Path, rows: list[dict], metadata: dict[str, str] | None = None,
                before_replace=None) -> None:  # fmt: skip
    """Write ``rows`` (sorted by run index) to ``path`` atomically, as Parquet.

    ``before_replace(tmp)`` is called with the complete temporary file just before it
    is renamed to ``path`` (the sweep records its sha256 there)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["index"])
    cols: list[str] = []
    seen = set()
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    tail = [c for c in ("status", "message", "wall_s", "cpu_s", "worker", "replay") if c in seen]
    cols = [c for c in cols if c not in tail] + tail
    arrays = [_column([r.get(c) for r in rows]) for c in cols]
    table = pa.Table.from_arrays(arrays, names=cols) if cols else pa.table({})
    if metadata:
        table = table.replace_schema_metadata({k.encode(): v.encode() for k, v in metadata.items()})
    path = Path(path)
    tmp = _tmp_in(path, ".parquet")
    try:
        pq.write_table(table, tmp)
        if before_replace is not None:
            before_replace(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_table(path: Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """(columns as numpy arrays, metadata) of a results file."""
    t = _read(path)
    meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    return {name: t.column(name).to_numpy(zero_copy_only=False) for name in t.column_names}, meta


def read_rows(path: Path) -> list[dict]:
    """The rows of a results file as dicts (for resuming)."""
    return _read(path).to_pylist()


def _read(path: Path):
    """The Arrow table of a results file; a corrupt or truncated file is a
    :class:`uvms.errors.ConfigError` naming it (never pyarrow's traceback)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ...errors import ConfigError

    try:
        return pq.read_table(path)
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise ConfigError(
            f"{str(path)!r} cannot be read as Parquet ({str(exc).splitlines()[0][:200]}): the "
            "file is corrupted or truncated; delete it (a sweep then runs every run again)"
        ) from None
