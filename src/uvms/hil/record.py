"""What one HIL side logged, as a :class:`~uvms.sim.result.SimResult`, and its run directory.

Both sides log one row per control step with the simulator's meaning (the
state at t_k, the measurement and command of step k, what the plant received
over [t_k, t_k + T)), so the files are those of ``uvms run``:
``trajectory.npz``/``.parquet``, ``metrics.json``, ``scenario.toml`` and the
manifest, plus ``timing.parquet`` on the controller side.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..sim.result import FullRate, SimResult


class StepLog:
    """Preallocated per-step arrays for N control steps of an n-DOF plant."""

    def __init__(self, n_steps: int, n: int, channels: dict[str, int]):
        self.n_steps, self.n = n_steps, n
        nan = np.full((n_steps, n), np.nan)
        self.zeta, self.xi, self.zm, self.xm = nan.copy(), nan.copy(), nan.copy(), nan.copy()
        self.cmd, self.app, self.dist = nan.copy(), nan.copy(), np.zeros((n_steps, n))
        self.ref = np.full((n_steps, 3, n), np.nan)
        self.channels = {k: np.full((n_steps, w), np.nan) for k, w in channels.items()}
        self.done = 0

    def channel_values(self, flat: np.ndarray):
        """Split a flat per-actuator vector into the channel arrays' widths."""
        out, i = [], 0
        for arr in self.channels.values():
            w = arr.shape[1]
            out.append(flat[i : i + w])
            i += w
        return out

    def result(
        self,
        *,
        T,
        t_grid,
        periods,
        names,
        units,
        success,
        message,
        final_zeta,
        final_xi,
        wall_s,
        seed,
        info,
        every,
    ) -> SimResult:
        """The log as the simulator's result (rows every ``every`` steps, metrics at every)."""
        k = self.done
        sl = slice(0, k, every)
        full = None
        if every > 1:
            full = FullRate(
                t=t_grid[:k].copy(),
                zeta=self.zeta[:k].copy(),
                zeta_d=self.ref[:k, 0].copy(),
                dof_names=tuple(names),
                T=T,
            )
        return SimResult(
            t=t_grid[sl].copy(),
            zeta=self.zeta[sl],
            xi=self.xi[sl],
            zeta_meas=self.zm[sl],
            xi_meas=self.xm[sl],
            ref=self.ref[sl],
            tau_cmd=self.cmd[sl],
            tau_applied=self.app[sl],
            channels={c: v[sl] for c, v in self.channels.items()},
            dof_names=tuple(names),
            dof_units=tuple(units),
            T=T,
            success=success,
            message=message,
            final_zeta=np.asarray(final_zeta, float).copy(),
            final_xi=np.asarray(final_xi, float).copy(),
            wall_s=wall_s,
            seed=seed,
            info=info,
            tau_d=self.dist[sl],
            every=int(every),
            completed=int(k),
            final_t=float(t_grid[k - 1] + periods[k - 1]) if k else 0.0,
            full=full,
        )


@dataclass
class HilRun:
    """The outcome of one HIL side: the result, the status and what to add to metrics.json."""

    result: SimResult
    status: str  # complete | failed | interrupted
    message: str
    summary: dict = field(default_factory=dict)
    timing: dict | None = None  # column name -> (N,) array, for timing.parquet


def write_run_dir(setup, rd, run: HilRun, warn_msgs=(), figures: bool = False) -> dict:
    """Write a HIL run into the open :class:`~uvms.runs.rundir.RunDir` ``rd``, as ``uvms run``
    would, and set its status. Returns the metrics written."""
    from ..io import atomic_savez, atomic_write_json, atomic_write_with
    from ..runs import run as runner
    from ..runs.rundir import deferred_sigint
    from ..runs.trajectory import (
        column_specs,
        meta_json,
        trajectory_arrays,
        trajectory_meta,
        write_parquet,
    )

    result, out = run.result, rd.path
    rd.update(message=run.message, steps=result.steps)
    with deferred_sigint():
        arrays = trajectory_arrays(setup, result)
        meta = trajectory_meta(setup, result)
        arrays["meta_json"] = np.array(meta_json(meta, column_specs(arrays, meta)))
        atomic_savez(out / "trajectory.npz", **arrays)
        write_parquet(out / "trajectory.parquet", arrays, meta)
        if run.timing is not None:
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.table({k: np.asarray(v) for k, v in run.timing.items()})
            atomic_write_with(out / "timing.parquet", lambda p: pq.write_table(table, p))
        steady = setup.scenario.analysis.steady_from
        if result.steps == 0:
            metrics = runner._no_metrics(setup, result, steady)
        else:
            metrics = runner.metrics_dict(setup, result, steady)
        metrics["warnings"] = list(warn_msgs)
        metrics["output_every"] = result.every
        metrics["logged_rows"] = result.rows
        metrics["hil"] = run.summary
        metrics["success"] = run.status == "complete"
        metrics["message"] = run.message
        atomic_write_json(out / "metrics.json", metrics)
        if figures and result.rows > 1:
            runner._figures(setup, result, out, steady)
        rd.write_manifest(run.status, run.message)
    return metrics


def percentiles(x) -> dict:
    """p50/p99/max (and count) of the finite entries of x, in the units of x."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not x.size:
        return {"p50": None, "p99": None, "max": None, "count": 0}
    return {
        "p50": float(np.percentile(x, 50)),
        "p99": float(np.percentile(x, 99)),
        "max": float(x.max()),
        "count": int(x.size),
    }
