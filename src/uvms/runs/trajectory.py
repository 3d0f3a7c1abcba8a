"""Trajectory files a user can load without reading the source.

One row per logged control step, one column per signal, each column named
with its unit (``t_s``, ``x_m``, ``psi_rad``, ``u_m_per_s``, ``tau_x_N``,
``tau_psi_N_m``, ``thrust_T3_N``, ``volts_q2_V``, ...). The same columns go
to every format:

* ``trajectory.parquet`` (pyarrow): the columns, each field's metadata holding
  its unit and meaning, and the schema metadata key ``uvms`` holding JSON with
  the scenario name, the DOF order, the frame conventions, the final state and
  the column list;
* ``trajectory.npz`` keeps its original keys (2-D arrays, see
  :data:`NPZ_KEYS`), plus ``meta_json`` with the same JSON;
* ``uvms export`` writes CSV (a header row of the column names) and MATLAB
  ``.mat`` (one variable per column, plus ``meta``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io import atomic_write_with
from ..model.params import DOF_NAMES, DOF_UNITS

# Start-up time: pyarrow and scipy.io load only when a file of theirs is written or read.

#: ξ's components, SNAME names: body-frame u, v, w, r and the joint rates
XI_NAMES = ("u", "v", "w", "r", "dq1", "dq2", "dq3", "dq4", "dq5")

FRAMES = {
    "inertial": "NED: x north, y east, z down (z is depth); origin at the start",
    "body": "vehicle body frame: x forward, y starboard, z down",
    "zeta": "ζ = [x, y, z, ψ, q1..q5]: vehicle position in the inertial NED frame (m), yaw ψ "
    "(rad), joint angles (rad)",
    "xi": "ξ = [u, v, w, r, dq1..dq5]: vehicle velocity in the BODY frame (m/s, rad/s), joint "
    "rates (rad/s); ζ̇ = J(ψ) ξ",
    "tau": "τ = [X, Y, Z, N, τ1..τ5]: generalized force, vehicle part in the body frame (N, "
    "N·m); tau_* columns are named by the DOF they act on",
    "end_effector": "ee_* columns: end-effector position in the inertial NED frame (m)",
}

#: what each npz key holds (the keys scripts already use stay as they were)
NPZ_KEYS = {
    "t": "(N,) s",
    "zeta": "(N, 9) true ζ",
    "zeta_d": "(N, 9) reference ζ_d",
    "zeta_dot_d": "(N, 9) reference ζ̇_d",
    "xi": "(N, 9) true ξ, body frame",
    "tau": "(N, 9) τ the plant received",
    "tau_cmd": "(N, 9) controller output (joint commands in V with pool drives)",
    "tau_d": "(N, 9) disturbance τ_d",
    "ee": "(N, 3) end-effector position, NED, m",
    "ee_d": "(N, 3) end-effector position of ζ_d, NED, m",
    "zeta_meas, xi_meas": "(N, 9) what the controller saw (non-ideal sensing only; NaN = not "
    "measured)",
    "final_t, final_zeta, final_xi": "the state after the last step",
    "complete": "False if the run stopped early (divergence, Ctrl-C)",
    "thrust, volts, wrench_deficit": "actuator channels (pool actuation)",
}


def _unit(u: str) -> str:
    return {"N·m": "N_m", "m/s": "m_per_s", "rad/s": "rad_per_s"}.get(u, u)


def _force_unit(u: str) -> str:
    return "N" if u == "m" else "N·m"


_XI = {"x": "u", "y": "v", "z": "w", "phi": "p", "theta": "q", "psi": "r"}
_WRENCH = {"x": "X", "y": "Y", "z": "Z", "phi": "K", "theta": "M", "psi": "N"}


def xi_names(dof_names) -> tuple[str, ...]:
    """Names of ξ's entries: u, v, w, (p, q,) r for the vehicle, ``d<joint>`` for the joints."""
    return tuple(_XI.get(d, f"d{d}") for d in dof_names)


def column_specs(arrays: dict, meta: dict) -> list[tuple[str, np.ndarray, str, str]]:
    """``(name, values (N,), unit, description)`` for every column.

    ``arrays``: the npz arrays (``t``, ``zeta``, ``zeta_d``, ...); ``meta``:
    :func:`trajectory_meta`'s dict (for the command units).
    """
    cols: list[tuple[str, np.ndarray, str, str]] = []

    def add(name, values, unit, desc):
        cols.append((f"{name}_{_unit(unit)}", np.asarray(values, float), unit, desc))

    add("t", arrays["t"], "s", "time of the control step t_k")
    names = tuple(meta.get("dof_order") or DOF_NAMES)  # the plant's (paper: DOF_NAMES)
    units = tuple(meta.get("dof_units") or DOF_UNITS)
    pos = list(zip(names, units, strict=True))
    vel = list(zip(xi_names(names), units, strict=True))
    for i, (d, u) in enumerate(pos):
        add(d, arrays["zeta"][:, i], u, f"true {d} (ζ)")
    for i, (d, u) in enumerate(pos):
        add(f"{d}_d", arrays["zeta_d"][:, i], u, f"reference {d} (ζ_d)")
    for i, (d, u) in enumerate(pos):
        add(f"{d}_d_dot", arrays["zeta_dot_d"][:, i], f"{u}/s", f"reference rate of {d} (ζ̇_d)")
    for i, (d, u) in enumerate(vel):
        add(d, arrays["xi"][:, i], f"{u}/s", f"true {d} (ξ, body frame)")
    if "zeta_meas" in arrays:
        for i, (d, u) in enumerate(pos):
            add(f"{d}_meas", arrays["zeta_meas"][:, i], u, f"measured {d} (NaN: not measured)")
        for i, (d, u) in enumerate(vel):
            add(f"{d}_meas", arrays["xi_meas"][:, i], f"{u}/s", f"estimated {d} (NaN: none)")
    cmd_units = meta.get("command_units")
    if not cmd_units:  # an older npz without metadata: pool drives are commanded in volts
        cmd_units = [_force_unit(u) for u in units]
        if "volts" in arrays:
            cmd_units[4:] = ["V"] * 5
    for i, (d, u) in enumerate(pos):
        add(f"tau_{d}", arrays["tau"][:, i], _force_unit(u), f"τ on {d} the plant received")
    for i, d in enumerate(names):
        add(f"tau_cmd_{d}", arrays["tau_cmd"][:, i], cmd_units[i], f"controller output for {d}")
    if "tau_d" in arrays:
        for i, (d, u) in enumerate(pos):
            add(f"tau_d_{d}", arrays["tau_d"][:, i], _force_unit(u), f"disturbance τ_d on {d}")
    for key, label in (("ee", "end-effector position"), ("ee_d", "end-effector position of ζ_d")):
        if key in arrays:
            for i, axis in enumerate("xyz"):
                add(f"{key}_{axis}", arrays[key][:, i], "m", f"{label}, NED {axis}")
    if "thrust" in arrays:
        for i in range(arrays["thrust"].shape[1]):
            add(f"thrust_T{i + 1}", arrays["thrust"][:, i], "N", f"thruster T{i + 1} force")
    if "pwm" in arrays:
        for i in range(arrays["pwm"].shape[1]):
            add(f"pwm_T{i + 1}", arrays["pwm"][:, i], "us",
                f"thruster T{i + 1} ESC pulse width (NaN: a newton thruster)")  # fmt: skip
    if "volts" in arrays:
        for i in range(arrays["volts"].shape[1]):
            add(f"volts_q{i + 1}", arrays["volts"][:, i], "V", f"joint {i + 1} drive voltage")
    if "wrench_deficit" in arrays:
        nvv = arrays["wrench_deficit"].shape[1]
        axes = [(_WRENCH.get(d, d), _force_unit(u)) for d, u in pos[:nvv]]
        for i, (c, u) in enumerate(axes):
            add(f"wrench_deficit_{c}", arrays["wrench_deficit"][:, i], u,
                f"commanded {c} the thrusters could not produce")  # fmt: skip
    return cols


def trajectory_meta(setup, result) -> dict:
    """What a trajectory file says about itself (JSON-able)."""
    sc = setup.scenario
    pool = sc.actuation.kind == "pool"
    cmd_units = [_force_unit(u) for u in result.dof_units]
    if pool:
        cmd_units[4:] = ["V"] * 5
    return {
        "scenario": sc.name,
        "description": sc.description,
        "dof_order": list(result.dof_names),
        "dof_units": list(result.dof_units),
        "xi_order": list(xi_names(result.dof_names)),
        "frames": FRAMES,
        "command_units": cmd_units,
        "T_s": result.T,
        "every": result.every,
        "rows": result.rows,
        "control_steps": result.steps,
        "complete": bool(result.success),
        "success": bool(result.success),
        "message": result.message,
        "seed": result.seed,
        "sensing": sc.sensing.kind,
        "actuation": sc.actuation.kind,
        "final_state": {
            "t_s": result.final_t,
            "zeta": np.asarray(result.final_zeta).tolist(),
            "xi": np.asarray(result.final_xi).tolist(),
        },
        "npz_keys": NPZ_KEYS,
    }


def trajectory_arrays(setup, result) -> dict:
    """The npz content: the original keys plus ee, ee_d, τ_d, measured signals, final state."""
    arrays = dict(
        t=result.t,
        zeta=result.zeta,
        zeta_d=result.zeta_d,
        xi=result.xi,
        tau=result.tau_applied,
        tau_cmd=result.tau_cmd,
        zeta_dot_d=result.ref[:, 1, :],
        complete=np.array(result.success),
    )
    arrays.update(result.channels)
    if result.tau_d is not None:
        arrays["tau_d"] = result.tau_d
    if setup.scenario.sensing.kind != "perfect":
        arrays["zeta_meas"] = result.zeta_meas
        arrays["xi_meas"] = result.xi_meas
    arrays["ee"] = setup.plant.end_effector_positions(result.zeta)
    arrays["ee_d"] = setup.plant.end_effector_positions(result.zeta_d)
    arrays["final_t"] = np.array(result.final_t if result.final_t is not None else np.nan)
    arrays["final_zeta"] = np.asarray(result.final_zeta)
    arrays["final_xi"] = np.asarray(result.final_xi)
    arrays["every"] = np.array(result.every)
    return arrays


def meta_json(meta: dict, cols) -> str:
    m = dict(meta)
    m["columns"] = {name: {"unit": unit, "description": desc} for name, _, unit, desc in cols}
    return json.dumps(m, ensure_ascii=False)


def arrow_table(arrays: dict, meta: dict):
    """A :class:`pyarrow.Table` of the columns, with field and schema metadata."""
    return table_from_columns(column_specs(arrays, meta), meta)


def table_from_columns(cols, meta: dict):
    import pyarrow as pa

    fields = [
        pa.field(name, pa.float64(), metadata={"unit": unit, "description": desc})
        for name, _, unit, desc in cols
    ]
    schema = pa.schema(fields, metadata={"uvms": meta_json(meta, cols)})
    return pa.Table.from_arrays([pa.array(v) for _, v, _, _ in cols], schema=schema)


def write_parquet(path: Path, arrays: dict, meta: dict) -> None:
    """``trajectory.parquet``, atomically."""
    write_parquet_columns(path, column_specs(arrays, meta), meta)


def write_parquet_columns(path: Path, cols, meta: dict) -> None:
    import pyarrow.parquet as pq

    table = table_from_columns(cols, meta)
    # byte-stream split suits float signals: 30 % smaller than dictionary encoding here
    atomic_write_with(
        Path(path),
        lambda tmp: pq.write_table(
            table, tmp, compression="zstd", use_dictionary=False, use_byte_stream_split=True
        ),
    )


def read_run(run_dir: Path) -> tuple[list, dict]:
    """(columns, meta) of a run directory: from trajectory.parquet, else trajectory.npz."""
    run_dir = Path(run_dir)
    pq_path, npz_path = run_dir / "trajectory.parquet", run_dir / "trajectory.npz"
    if pq_path.is_file():
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(pq_path)
            meta = json.loads(table.schema.metadata[b"uvms"])
        except (pa.ArrowException, OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigError(
                f"{str(pq_path)!r} cannot be read ({str(exc).splitlines()[0][:200]}): the file "
                "is corrupted or truncated; export from trajectory.npz by moving it away, or "
                "run the scenario again"
            ) from None
        cols = []
        for f in table.schema:
            md = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
            values = table.column(f.name).to_numpy()
            cols.append((f.name, values, md.get("unit", ""), md.get("description", "")))
        return cols, meta
    if npz_path.is_file():
        with np.load(npz_path) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays.pop("meta_json"))) if "meta_json" in arrays else {}
        return column_specs(arrays, meta), meta
    raise ConfigError(
        f"{str(run_dir)!r} has no trajectory.parquet or trajectory.npz: not a uvms run directory"
    )


def write_csv(path: Path, cols, meta: dict) -> None:
    """CSV: one header row of the column names (units in the names), then the rows."""
    import pyarrow.csv as pcsv

    table = table_from_columns(cols, meta)
    atomic_write_with(Path(path), lambda tmp: pcsv.write_csv(table, tmp))


def write_mat(path: Path, cols, meta: dict) -> None:
    """MATLAB ``.mat`` (v5): one double column vector per column, and a ``meta`` struct."""
    from scipy.io import savemat

    mdict = {name: v.reshape(-1, 1) for name, v, _, _ in cols}
    info = {
        "scenario": meta.get("scenario", ""),
        "dof_order": np.array(meta.get("dof_order", []), dtype=object),
        "columns": np.array([name for name, *_ in cols], dtype=object),
        "units": np.array([unit for _, _, unit, _ in cols], dtype=object),
        "T_s": float(meta.get("T_s", np.nan)),
        "every": float(meta.get("every", 1)),
        "complete": bool(meta.get("complete", False)),
        "json": meta_json(meta, cols),
    }
    for k, v in meta.get("frames", {}).items():
        info[f"frame_{k}"] = v
    fs = meta.get("final_state") or {}
    if fs:
        info["final_zeta"] = np.asarray(fs.get("zeta", []), float)
        info["final_xi"] = np.asarray(fs.get("xi", []), float)
        info["final_t_s"] = float(fs.get("t_s") or np.nan)
    mdict["meta"] = info
    atomic_write_with(Path(path), lambda tmp: savemat(tmp, mdict, do_compression=True))
