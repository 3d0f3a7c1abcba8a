"""One sweep run, as it executes on a worker: scenario in, metrics out.

:func:`run_task` is what each Dask task calls. It applies the run's values
to the base scenario, builds and simulates it with the scenario loader
(:func:`uvms.scenarios.loader.build`, :func:`~uvms.scenarios.loader.run_setup`)
and computes the run's ``metrics.json`` figures with the runner's own
:func:`uvms.runs.run.metrics_dict` and :func:`~uvms.runs.run.fault_report`,
plus the effort, smoothness and saturation figures of
:func:`uvms.analysis.effort.controller_metrics`. It never raises for a bad
value or a diverging run: those come back with status ``invalid`` or
``failed`` and a message.

Numba kernels are compiled (or loaded from numba's on-disk cache) once per
worker process: :func:`warm_up` runs two control steps of a scenario the
first time a process meets its combination of controller, sensing and
actuation kinds, before the run's clock starts.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import socket
import time
import traceback
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ...analysis.effort import controller_metrics, scenario_limits
from ...analysis.metrics import end_effector_error, tracking_metrics
from ...analysis.paper_tables import tables
from ...errors import UVMSError
from ...io import atomic_write_text
from ...runs.run import _manifest_meta, _run_and_write, fault_report, metrics_dict
from ...runs.rundir import RunDir
from ...scenarios.loader import build, run_setup, set_key, validate
from ...sim.batch import BatchRun, batchable, simulate_batch
from ...sim.simulator import memory_estimate
from .spec import toml_value

# Start-up time: distributed is imported only on a Dask worker.

__all__ = ["run_batch", "run_task", "warm_up"]

_WARM: set[tuple] = set()


class _NoTracking:
    """Stands in for TrackingMetrics: the sweep takes only effort figures from controller_metrics
    (the tracking ones come from metrics_dict, computed once)."""

    rms = max = np.zeros(0)
    ee_rms_m = ee_max_m = float("nan")


_NO_TRACKING = _NoTracking()


def _kinds(scenario) -> tuple:
    return (
        scenario.controller.kind,
        scenario.sensing.kind,
        scenario.actuation.kind,
        scenario.simulation.integrator,
        scenario.simulation.period_jitter > 0,
    )


def warm_up(setup) -> bool:
    """Compile this setup's kernels in this process (once per kind combination)."""
    key = _kinds(setup.scenario)
    if key in _WARM:
        return False
    run_setup(setup, duration=2 * setup.controller.T)
    _WARM.add(key)
    return True


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"local:{socket.gethostname()}:{os.getpid()}"


def _limits(scenario, limits=None):
    return scenario_limits(scenario, limits)


def _effort(setup, result, limits=None) -> dict:
    """`uvms compare`'s effort, smoothness and saturation figures of a run."""
    sc = setup.scenario
    lim, vlim = _limits(sc, limits)
    extra = controller_metrics(setup.plant, result, sc.analysis.steady_from, lim, vlim,
                               tracking=_NO_TRACKING)  # fmt: skip
    return {k: v for k, v in extra.items()
            if k.startswith(("effort_", "saturated_", "over_limit_"))}  # fmt: skip


def _metrics(setup, result, limits=None) -> dict:
    sc = setup.scenario
    steady = sc.analysis.steady_from
    m = metrics_dict(setup, result, steady)
    m.update(fault_report(setup, result))
    m.update(_effort(setup, result, limits))
    if sc.analysis.paper_tables:
        ctrl = getattr(setup.controller, "controlled", None)
        unmeasured = None if ctrl is None else ~np.asarray(ctrl, bool)
        m["table2"], m["table3"] = tables(
            tracking_metrics(setup.plant, result, steady, unmeasured=unmeasured)
        )
    return m


def _trace(setup, result, n: int = 1500) -> dict:
    """Decimated time series for overlay figures: t, e, τ, ‖e_p‖ (a few hundred kB at most)."""
    if result.steps < 2:
        return {}
    stride = max(1, result.steps // n)
    t_ee, e_ee = end_effector_error(setup.plant, result, stride=stride)
    return {
        "t": result.t[::stride].copy(),
        "error": result.error[::stride].copy(),
        "tau": result.tau_applied[::stride].copy(),
        "ee_norm": np.linalg.norm(e_ee, axis=1),
        "dof_names": list(result.dof_names),
        "dof_units": list(result.dof_units),
    }


def _prepare(bases: dict, run):
    """Apply the run's values and build it: ``(data, setup, warning messages)``."""
    data = copy.deepcopy(bases[run.controller])
    for key, value in run.values.items():
        set_key(data, key, value)
    set_key(data, "simulation.seed", int(run.seed))
    scenario = validate(data, run.run_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        setup = build(scenario)
    return data, setup, [str(w.message) for w in caught]


def _finish(out: dict, setup, result, msgs: list[str], options: dict) -> None:
    """A simulated run's metrics, status and message (and trace) into ``out``."""
    metrics = _metrics(setup, result, options.get("limits"))
    metrics["warnings"] = msgs
    out["metrics"] = metrics
    out["status"] = "complete" if result.success else "failed"
    out["message"] = result.message
    if options.get("trace"):
        out["trace"] = _trace(setup, result)


def _fail(out: dict, exc: Exception) -> None:
    if isinstance(exc, UVMSError):
        out["status"], out["message"] = "invalid", str(exc)
    else:
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        out["status"], out["message"] = "error", last


def _fold_warnings(fn):
    """Run a task with every Python warning (a UserWarning, numpy's RuntimeWarning) caught
    and added to its rows' ``warnings`` metric, never printed on the worker's stderr with
    its source line."""
    import functools

    @functools.wraps(fn)
    def task(*args, **kwargs):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = fn(*args, **kwargs)
        extra = list(dict.fromkeys(str(w.message) for w in caught))
        for r in [res] if isinstance(res, dict) else res:
            if extra:
                m = r.setdefault("metrics", {})
                have = list(m.get("warnings") or [])
                m["warnings"] = have + [x for x in extra if x not in have]
        return res

    return task


@_fold_warnings
def run_task(bases: dict, run, options: dict | None = None) -> dict[str, Any]:
    """Run one sweep run; returns ``{run_id, status, message, wall_s, worker, metrics[, trace]}``.

    ``wall_s`` is the whole task (validate, build, simulate, metrics) but a
    first-time kernel compile in this process; ``cpu_s`` the CPU time the
    process got meanwhile (below ``wall_s`` when other jobs share the cores).

    ``bases`` maps the run's controller label (None: the scenario's own) to
    the base scenario data; ``run`` is a :class:`uvms.studies.sweep.spec.Run`.
    ``options``: ``keep`` ("metrics" or "trajectories"), ``out`` (the sweep
    directory, for run directories), ``trace`` (also return decimated time
    series, for `uvms compare`'s figures), ``limits`` (actuator limits for
    the saturation figures).
    Status: ``complete``; ``failed`` (the simulation stopped: divergence,
    non-finite state); ``invalid`` (a value the scenario rejects);
    ``error`` (anything unexpected, with the traceback's last line).
    """
    options = options or {}
    out: dict[str, Any] = {"run_id": run.run_id, "worker": _worker_name(), "metrics": {}}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        data, setup, msgs = _prepare(bases, run)
        if warm_up(setup):
            t0, c0 = time.perf_counter(), time.process_time()  # a first compile is not the run's
        if options.get("keep") == "trajectories":
            result, metrics = _run_to_dir(setup, data, run, options, msgs)
            out["metrics"] = metrics
            out["status"] = "complete" if result.success else "failed"
            out["message"] = result.message
            if options.get("trace"):
                out["trace"] = _trace(setup, result)
        else:
            _finish(out, setup, run_setup(setup), msgs, options)
    except Exception as exc:  # noqa: BLE001 - a sweep reports, it does not stop
        _fail(out, exc)
    out["wall_s"] = time.perf_counter() - t0
    out["cpu_s"] = time.process_time() - c0
    return out


#: simulation settings a batch shares (``seed`` seeds only sensing noise; batches have none)
_SHARED_SIM = ("duration", "integrator", "substeps", "divergence_limit")


def _batch_key(setup):
    """What the runs of one ``simulate_batch`` call must share; None: not batchable."""
    kw = setup.sim_kwargs or {}
    if set(kw) - {*_SHARED_SIM, "seed"} or not batchable(
        setup.controller, setup.actuation, setup.sensing
    ):
        return None
    ib, fb = setup.plant.packed
    form = setup.controller.compiled_form()
    return (
        float(setup.controller.T), form[0], form[1].size, form[2].size,
        tuple(kw.get(k) for k in _SHARED_SIM), tuple(setup.plant.dof_names),
        tuple(setup.plant.dof_units), ib.tobytes(), fb.tobytes(),
    )  # fmt: skip


def _warm_batch(setup, threads: int) -> bool:
    """Compile (or load) the batch kernel in this process, once per kind combination."""
    key = ("batch", *_kinds(setup.scenario))
    if key in _WARM:
        return False
    kw = setup.sim_kwargs
    simulate_batch(setup.plant, [BatchRun(setup.controller, setup.reference, setup.disturbance)],
                   duration=2 * setup.controller.T, integrator=kw["integrator"],
                   substeps=kw["substeps"], threads=threads)  # fmt: skip
    _WARM.add(key)
    return True


#: bytes the runs of one batch may hold at once (estimated as simulate does); more run alone
BATCH_MEMORY = 512 * 2**20


@_fold_warnings
def run_batch(bases: dict, runs: list, options: dict | None = None) -> list[dict[str, Any]]:
    """Run several sweep runs as one task; one :func:`run_task`-style result per run, in order.

    The runs whose built setups share a plant, T, controller kind and
    simulation settings and are :func:`~uvms.sim.batch.batchable` (those
    of the first such run) go through one :func:`~uvms.sim.batch.simulate_batch`
    call with ``options["threads"]`` numba threads (default 1); every
    other run, and those beyond :data:`BATCH_MEMORY`, go through
    :func:`run_task`. Metrics are computed per run
    exactly as :func:`run_task` does. ``wall_s``/``cpu_s`` of a batched
    run: its own build and metrics time plus an equal share of the batch's
    simulation time.
    """
    options = options or {}
    if len(runs) == 1 or options.get("keep") == "trajectories":
        return [run_task(bases, r, options) for r in runs]
    threads = int(options.get("threads") or 1)
    worker = _worker_name()
    outs: dict[str, dict] = {}
    batch, key = [], None
    for run in runs:
        out: dict[str, Any] = {"run_id": run.run_id, "worker": worker, "metrics": {}}
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            _, setup, msgs = _prepare(bases, run)
        except Exception as exc:  # noqa: BLE001 - a sweep reports, it does not stop
            _fail(out, exc)
            out["wall_s"] = time.perf_counter() - t0
            out["cpu_s"] = time.process_time() - c0
            outs[run.run_id] = out
            continue
        k = _batch_key(setup)
        if k is not None and key is None:
            key = k
        if k is not None and k == key:
            wt, ct = time.perf_counter() - t0, time.process_time() - c0
            batch.append([run, out, setup, msgs, wt, ct])
    if batch:
        kw0, c = batch[0][2].sim_kwargs, batch[0][2].controller
        need = memory_estimate(round(kw0["duration"] / c.T), batch[0][2].plant.dof, kw0["substeps"])
        del batch[max(1, BATCH_MEMORY // max(1, need)) :]  # the rest run one at a time
    if len(batch) > 1:
        setup0 = batch[0][2]
        try:
            warm_up(setup0)
            _warm_batch(setup0, threads)
            kw = setup0.sim_kwargs
            t0, c0 = time.perf_counter(), time.process_time()
            results = simulate_batch(
                setup0.plant,
                [BatchRun(b[2].controller, b[2].reference, b[2].disturbance) for b in batch],
                duration=kw["duration"], integrator=kw["integrator"], substeps=kw["substeps"],
                divergence_limit=kw["divergence_limit"], threads=threads,
            )  # fmt: skip
            share_t = (time.perf_counter() - t0) / len(batch)
            share_c = (time.process_time() - c0) / len(batch)
        except Exception:  # noqa: BLE001 - let each run report its own problem, one at a time
            batch, results = [], []
        for (run, out, setup, msgs, wt, ct), res in zip(batch, results, strict=True):
            t0, c0 = time.perf_counter(), time.process_time()
            # as simulate gives it: the run's seed, and the loop time its own
            res = dataclasses.replace(res, seed=setup.sim_kwargs.get("seed"), wall_s=share_t)
            try:
                _finish(out, setup, res, msgs, options)
            except Exception as exc:  # noqa: BLE001
                _fail(out, exc)
            out["wall_s"] = wt + share_t + time.perf_counter() - t0
            out["cpu_s"] = ct + share_c + time.process_time() - c0
            outs[run.run_id] = out
    return [outs.get(r.run_id) or run_task(bases, r, options) for r in runs]


def _run_to_dir(setup, data, run, options, warn_msgs):
    """``keep = "trajectories"``: the runner's own run directory (no figures)."""
    out = Path(options["out"]) / "runs" / run.run_id
    lines = [f"# sweep run {run.run_id}: the base scenario with these values", "#"]
    lines += [f"#   --set {o}" for o in run.overrides()]
    as_run = "\n".join(lines) + "\n" + _scenario_text(data)
    resolved = {"overrides": run.overrides(), "scenario_resolved": data}
    # a rerun of an unfinished row replaces what its earlier attempt left
    rd = RunDir(out, overwrite=True, meta=_manifest_meta(as_run, setup.scenario, resolved))
    with rd:
        atomic_write_text(out / "scenario.toml", as_run)
        ro = _run_and_write(setup, rd, warn_msgs, None, False, None)
    metrics = dict(ro.metrics)
    metrics.update(_effort(setup, ro.result, options.get("limits")))
    return ro.result, metrics


def _scenario_text(data: dict, prefix: str = "") -> str:
    """A resolved scenario dict as TOML (runnable with ``uvms run``)."""
    scalars, tables, arrays = [], [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        elif v is not None:
            scalars.append(f"{k} = {toml_value(v)}")
    parts = ["\n".join(scalars)] if scalars else []
    for k, v in tables:
        name = f"{prefix}{k}"
        parts.append(f"[{name}]\n" + _scenario_text(v, f"{name}.").lstrip())
    for k, items in arrays:
        for item in items:
            parts.append(f"[[{prefix}{k}]]\n" + _scenario_text(item, f"{prefix}{k}.").lstrip())
    return "\n\n".join(p for p in parts if p) + "\n"
