"""Run a scenario into a run directory: metrics, trajectory, figures, manifest.

The directory is a :class:`uvms.runs.rundir.RunDir`: refused if not empty (unless
``overwrite``), locked while the run writes, and its ``manifest.json`` goes
from ``running`` to ``complete``, ``failed`` or ``interrupted`` with every
file's size and sha256, whatever exception ends the run. Every file is
written to a temporary name and renamed, so a crash never leaves a
half-written file that looks complete. After a Ctrl-C the trajectory
computed so far is saved first (a second Ctrl-C cannot interrupt that),
marked incomplete.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import sys
import threading
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._version import __version__
from ..analysis.metrics import end_effector_error, tracking_metrics, window_text
from ..analysis.paper_tables import format_tables, tables
from ..errors import ResourceError
from ..io import atomic_savez, atomic_write_json, atomic_write_text, git_revision
from ..scenarios.loader import build, load_scenario_text, run_setup
from ..sim.simulator import available_memory, format_bytes, memory_estimate
from .rundir import RunDir, default_dir, deferred_sigint
from .trajectory import column_specs, meta_json, trajectory_arrays, trajectory_meta, write_parquet

# Start-up time: the figures (matplotlib) load only when a run draws them.


@dataclass(frozen=True)
class RunOutput:
    out_dir: Path
    result: object
    metrics: dict
    warnings: list[str]


def default_out_dir(name: str) -> Path:
    return default_dir(name)


def _manifest_meta(text: str, scenario, extra: dict) -> dict:
    data = {
        "kind": "run",
        "scenario_name": scenario.name,
        "scenario_toml": text,
        "uvms_version": __version__,
        "git_revision": git_revision(),
        "python": platform.python_version(),
        "started": _dt.datetime.now().isoformat(timespec="seconds"),
        "seeds": {"simulation": scenario.simulation.seed},
    }
    data.update(extra)
    return data


def check_memory(setup) -> int:
    """Bytes the run will need; raise :class:`ResourceError` if the machine lacks them.

    The message names the size, the available memory and the scenario key
    that reduces it (``output.every``), or ``simulation.duration`` where the
    per-step arrays alone do not fit.
    """
    sc = setup.scenario
    T = float(setup.controller.T)
    n_steps = int(round(sc.simulation.duration / T))
    width = sum(getattr(setup.actuation, "channels", {}).values()) if setup.actuation else 0
    every = sc.output.every

    def need(e):
        return memory_estimate(n_steps, setup.plant.dof, sc.simulation.substeps, width, e)

    have = available_memory()
    if have is None or need(every) <= have:
        return need(every)
    size = (
        f"this run needs about {format_bytes(need(every))} of memory ({n_steps:,} control steps "
        f"of T = {T:g} s, logging every {every}) but the machine has "
        f"{format_bytes(have)} available"
    )
    fits = [e for e in (10, 100, 1000, 10_000, 100_000) if e > every and need(e) <= 0.8 * have]
    if fits:
        raise ResourceError(
            f"{size}; log fewer steps with output.every (e.g. --set output.every={fits[0]}; "
            "metrics still use every step) or shorten simulation.duration"
        )
    raise ResourceError(
        f"{size}, and even logging few steps (output.every) leaves too much per step; "
        "shorten simulation.duration or lengthen controller.T"
    )


#: CPU seconds a first ``uvms run paper-sim`` takes with an empty numba cache on a
#: 2-core x86_64 (AMD EPYC, KVM): 73 s user + 5 s system measured 2026-12-16 at load 1.5,
#: of which the run itself is about 2.5 s. The compiled loop carries every built-in
#: compiled stage (ROV sensing and PWM thrusters included) and all three integrators, so
#: the other scenarios take about as long.
COLD_COMPILE_CPU_S = 75.0


def compile_estimate(cpu_s: float = COLD_COMPILE_CPU_S) -> str:
    """The "compiling kernels" line: ``cpu_s`` on an idle machine, and a bound on a busy one.

    Compilation runs on one core. With a load average above the core count
    the process gets between about cores / load of a core (the bound given)
    and a whole one: measured at load 10.5 on 2 cores, a cold compile of
    32 s CPU took 76 s.
    """
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except OSError:  # not available on this platform
        load = 0.0
    stretch = load / cores
    busy = (
        f", up to {cpu_s * stretch:.0f} s on this busy machine (load {load:.1f} on {cores} cores)"
        if stretch > 1.25
        else ""
    )
    where = kernel_cache_dir()
    cache = f"cached in {where} for later runs" if where else "cached for later runs"
    return f"compiling kernels (first run only, about {cpu_s:.0f} s{busy}; {cache})"


def kernel_cache_dir() -> str | None:
    """Where numba caches the compiled loop (its ``__pycache__``, a user-wide cache
    directory when that is not writable, or ``NUMBA_CACHE_DIR``), or None if unknown."""
    from ..sim import compiled

    cache = getattr(getattr(compiled, "run_steps", None), "_cache", None)
    return getattr(cache, "_cache_path", None)


def _kernels_cached() -> bool:
    """False if numba's cache has no index for the compiled loop at all (a first run)."""
    from ..sim import compiled

    cache = getattr(getattr(compiled, "run_steps", None), "_cache", None)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return index is None or os.path.exists(index)


def _warm_up(setup, say: Callable[[str], None]) -> None:
    """Compile every kernel (numba caches them on disk after the first run), so that
    ``sim_wall_s`` measures the loop. Loading cached kernels takes well under a
    second. With no cache at all the user is told at once; otherwise if the
    warm-up takes over 2 s (a new specialisation is being compiled), stretched by
    the load average per core (loading alone took over 2 s at load 10 on 2 cores)."""
    try:
        stretch = max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))
    except OSError:  # not available on this platform
        stretch = 1.0
    timer = threading.Timer(2.0 * stretch, lambda: say(compile_estimate()))
    timer.daemon = True
    if _kernels_cached():
        timer.start()
    else:
        say(compile_estimate())
    try:
        warm = run_setup(setup, duration=2 * setup.controller.T)
    finally:
        timer.cancel()
    if warm.info.get("interrupted"):
        raise KeyboardInterrupt


def metrics_dict(setup, result, steady_from: float, ee=None) -> dict:
    """The ``metrics.json`` content for a run (``ee``: see :func:`end_effector_error`)."""
    tm = tracking_metrics(setup.plant, result.full_rate(), steady_from, ee=ee)
    ctrl = getattr(setup.controller, "controlled", None)
    return {
        "scenario": setup.scenario.name,
        "dof_names": list(result.dof_names),
        "units": ["m" if u == "m" else "rad" for u in result.dof_units],
        "rms": tm.rms.tolist(),
        "max": tm.max.tolist(),
        "ee_rms_m": tm.ee_rms_m,
        "ee_max_m": tm.ee_max_m,
        "ee_axis_rms_m": tm.ee_axis_rms.tolist(),
        "ee_axis_max_m": tm.ee_axis_max.tolist(),
        "steady_from_s": tm.steady_from_s,
        "window_end_s": tm.window_end_s,
        "window_samples": tm.samples,
        "ee_window_samples": tm.ee_samples,
        "steady_from_requested_s": tm.requested_from_s,
        "window": window_text(tm, result.steps),
        "controlled": None if ctrl is None else [bool(c) for c in ctrl],
        "steps": result.steps,
        "T_s": result.T,
        "sim_wall_s": result.wall_s,
        "steps_per_s": result.steps / result.wall_s if result.wall_s > 0 else None,
        "success": bool(result.success),
        "message": result.message,
        "seed": result.seed,
        "info": result.info,
    }


def fault_report(setup, result) -> dict:
    """Figures of the runtime faults a scenario injects (empty when it injects none)."""
    out: dict = {}
    lines = []
    sc = setup.scenario
    deficit = result.channels.get("wrench_deficit")
    fail = getattr(sc.actuation, "failure", None)
    if deficit is not None and fail is not None and result.steps:
        m = result.t >= fail.at
        d = deficit[m] if np.any(m) else deficit[:0]
        rms = np.sqrt(np.mean(d**2, axis=0)) if d.size else np.zeros(4)
        mx = np.abs(d).max(axis=0) if d.size else np.zeros(4)
        out["wrench_deficit"] = {
            "components": ["X [N]", "Y [N]", "Z [N]", "N [N m]"],
            "from_s": fail.at,
            "failed_thruster": fail.thruster,
            "rms": rms.tolist(),
            "max": mx.tolist(),
        }
        lines.append(
            f"thruster index {fail.thruster} (T{fail.thruster + 1}) failed at {fail.at:g} s; "
            "wrench the other thrusters could not achieve (X, Y, Z [N], N [N m]): RMS "
            + ", ".join(f"{v:.3g}" for v in rms)
            + "; max "
            + ", ".join(f"{v:.3g}" for v in mx)
        )
    drops = int(result.info.get("dropouts", 0))
    if sc.sensing.kind != "perfect" and sc.sensing.dropout_rate > 0:
        out["dropouts"] = drops
        lines.append(
            f"sensor dropouts: {drops} missing samples, each replaced by the last valid one"
        )
    if sc.simulation.period_jitter > 0 and result.steps > 1:
        periods = np.diff(result.full_rate().t)
        out["period_jitter"] = {
            "fraction": sc.simulation.period_jitter,
            "period_min_s": float(periods.min()),
            "period_max_s": float(periods.max()),
            "period_std_s": float(periods.std()),
        }
        lines.append(
            f"control period jitter ±{100 * sc.simulation.period_jitter:g} %: periods "
            f"{periods.min() * 1e3:.4g}..{periods.max() * 1e3:.4g} ms "
            f"(nominal {result.T * 1e3:g} ms)"
        )
    if lines:
        out["fault_lines"] = lines
    return out


def run_scenario(
    name_or_path: str | Path,
    out_dir: str | Path | None = None,
    overrides: list[str] | None = None,
    **options,
) -> RunOutput:
    """Load a built-in scenario or a TOML file, then :func:`run_loaded`. Returns what was written.

    ``overrides``: ``"key=value"`` strings as for ``uvms run --set``; ``options`` as
    for :func:`run_loaded`. Raises :class:`uvms.errors.ConfigError` (or a subclass)
    for any bad input, before the directory is created.
    """
    text, data, scenario = load_scenario_text(str(name_or_path), overrides)
    return run_loaded(text, data, scenario, out_dir, overrides, **options)


def run_loaded(
    text: str,
    data: dict,
    scenario,
    out_dir: str | Path | None = None,
    overrides: list[str] | None = None,
    *,
    strict: bool = False,
    progress: Callable[[int, int], None] | None = None,
    figures: bool = True,
    overwrite: bool = False,
    notify: Callable[[str], None] | None = None,
) -> RunOutput:
    """Build, simulate and write one loaded scenario into a run directory.

    ``text``: the scenario file as given (written as ``scenario.toml``, headed by
    the ``overrides``); ``data``: the resolved dict (the manifest's
    ``scenario_resolved``); ``scenario``: the validated :class:`Scenario`.
    ``overwrite`` clears a non-empty run directory (else it is refused);
    ``notify(text)`` receives status lines for the user (kernel compilation,
    saving after a Ctrl-C).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        setup = build(scenario, strict=strict)
    warn_msgs = [str(w.message) for w in caught]
    check_memory(setup)
    out = Path(out_dir) if out_dir is not None else default_out_dir(scenario.name)
    as_run = text if not overrides else _dump_overrides(text, overrides)
    resolved = {"overrides": list(overrides or []), "scenario_resolved": data}
    rd = RunDir(out, overwrite=overwrite, meta=_manifest_meta(as_run, scenario, resolved))
    with rd:
        atomic_write_text(out / "scenario.toml", as_run)
        copy_model(setup.plant, rd)
        return _run_and_write(setup, rd, warn_msgs, progress, figures, notify)


#: the run directory's folder for the copy of a custom model (model file, URDF, meshes)
MODEL_DIR = "model"


def copy_model(plant, rd: RunDir) -> str | None:
    """Copy a custom model's files into ``RUN/model/`` (listed and hashed in the manifest
    like every file), so the run directory is self-contained: ``uvms report``,
    ``animate`` and replays load the copies, never the originals, which may change.
    Records ``model_copy`` (the copied model file) and ``model_source`` in the manifest."""
    from ..io import atomic_write_with
    from ..model.files import bundle

    files = bundle(plant)
    if not files:
        return None
    for name, data in files:
        p = rd.path / MODEL_DIR / name
        p.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_with(p, lambda tmp, data=data: Path(tmp).write_bytes(data))
    copy = f"{MODEL_DIR}/{files[0][0]}"
    rd.update(model_copy=copy, model_source=str(Path(plant._source).resolve()))
    return copy


def _run_and_write(setup, rd: RunDir, warn_msgs, progress, figures, notify) -> RunOutput:
    scenario = setup.scenario
    say = notify or (lambda text: None)
    _warm_up(setup, say)
    result = run_setup(setup, progress=progress, log_every=scenario.output.every)
    return write_result(setup, rd, result, warn_msgs, figures, say)


def write_result(setup, rd: RunDir, result, warn_msgs, figures: bool, say) -> RunOutput:
    """Write a finished (or interrupted) :class:`~uvms.sim.result.SimResult` into the open
    run directory ``rd``: trajectory, metrics, figures, manifest status. Shared by
    ``uvms run`` and ``uvms hil ardusub`` (a flight logged frame by frame)."""
    scenario, out = setup.scenario, rd.path
    if result.info.get("interrupted"):
        say("saving partial results… (Ctrl-C again to abort)")
    rd.update(message=result.message, steps=result.steps)
    # the trajectory first, and shielded: a second Ctrl-C cannot lose it. Deflating the npz
    # (0.36 s CPU for paper-sim's 11 MB of arrays, in proportion for longer logs) runs in a
    # thread beside the Parquet file, metrics and figures: zlib releases the GIL. Level 1:
    # 1-2 % larger files than level 6 (paper-sim 7.30 vs 7.24 MB, pool 83 vs 82 MB), 3/4 the time.
    # A Ctrl-C held off by the first block is raised as it closes, so that block sits
    # inside the try: the writer is always waited for before anyone lists the files.
    npz = helper = None
    try:
        with deferred_sigint():
            arrays = trajectory_arrays(setup, result)
            meta = trajectory_meta(setup, result)
            arrays["meta_json"] = np.array(meta_json(meta, column_specs(arrays, meta)))
            # the file's end-effector columns serve the metrics and figures (every row logged)
            ee = (arrays["ee"], arrays["ee_d"]) if result.full is None else None
            jobs = []
            if figures and result.rows > 1:
                jobs = _figure_jobs(setup, result, out, scenario.analysis.steady_from, ee)
            helper, jobs = _FigureHelper.start(jobs)  # before the npz thread: fork, then threads
            npz = _Background(atomic_savez, out / "trajectory.npz", level=1, **arrays)
        write_parquet(out / "trajectory.parquet", arrays, meta)
        metrics = _metrics(setup, result, warn_msgs, ee)
        atomic_write_json(out / "metrics.json", metrics)
        for _name, draw in jobs:
            draw()
        if helper is not None:
            helper.wait()
    finally:
        if helper is not None:
            helper.stop()  # after an error or a Ctrl-C here; nothing left to stop otherwise
        if npz is not None:
            with deferred_sigint():  # whatever ended the block, the trajectory file is whole
                npz.wait()
    if result.info.get("interrupted"):
        status = "interrupted"
    else:
        status = "complete" if result.success else "failed"
    rd.finish(status, result.message)
    return RunOutput(out, result, metrics, warn_msgs)


def _metrics(setup, result, warn_msgs, ee=None) -> dict:
    """``metrics.json`` of a finished (or interrupted) run, paper tables included.

    ``ee``: the end-effector positions of every row, if computed already
    (see :func:`~uvms.analysis.metrics.end_effector_error`)."""
    scenario = setup.scenario
    steady = scenario.analysis.steady_from
    if result.steps == 0:  # stopped (Ctrl-C) before one step completed: nothing to measure
        metrics = _no_metrics(setup, result, steady)
    else:
        metrics = metrics_dict(setup, result, steady, ee)
    warn_msgs.extend(saturation_warnings(setup, result))
    metrics["warnings"] = warn_msgs
    metrics["output_every"] = result.every
    metrics["logged_rows"] = result.rows
    metrics.update(fault_report(setup, result))
    if scenario.analysis.paper_tables and result.steps > 0:
        ctrl = getattr(setup.controller, "controlled", None)
        unmeasured = None if ctrl is None else ~np.asarray(ctrl, bool)
        full = result.full_rate()
        t2, t3 = tables(tracking_metrics(setup.plant, full, steady, unmeasured=unmeasured, ee=ee))
        metrics["table2"], metrics["table3"] = t2, t3
        metrics["table3_note"] = (
            "e_p from the controlled DOFs with x, y at their reference, as the pool "
            "experiment could measure it; ee_rms_m/ee_max_m include the vehicle's x, y drift"
        )
        metrics["printed_tables"] = [format_tables(t2, t3)]
    return metrics


class _Background(threading.Thread):
    """``fn(*args, **kwargs)`` in a thread; :meth:`wait` joins it and re-raises its error."""

    def __init__(self, fn, *args, **kwargs):
        super().__init__(name="uvms-writer")
        self._call, self._error = (fn, args, kwargs), None
        self.start()

    def run(self) -> None:
        fn, args, kwargs = self._call
        try:
            fn(*args, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - handed to the waiting thread
            self._error = exc

    def wait(self) -> None:
        self.join()
        if self._error is not None:
            raise self._error


#: a first command this many times the actuator limit saturates it beyond doubt
SATURATION_FACTOR = 10.0


def saturation_warnings(setup, result) -> list[str]:
    """Warn when the controller's first command exceeds the actuator limits on controlled
    DOFs by :data:`SATURATION_FACTOR` or more: gains so large (K_P = 1e300) that every
    step is clipped at the limits, so the run says nothing about the law. Uses the model's
    generalized limits (thruster wrench per axis, joint torque limits); none without them.
    """
    lims = getattr(setup.plant, "generalized_limits", lambda: None)()
    if lims is None or result.rows == 0 or result.steps == 0:
        return []
    lo, hi = (np.asarray(x, float) for x in lims)
    cmd = np.asarray(result.tau_cmd[0], float)
    ctrl = getattr(setup.controller, "controlled", None)
    on = np.ones(cmd.size, bool) if ctrl is None else np.asarray(ctrl, bool)
    names = list(result.dof_names)
    bad = []
    with np.errstate(all="ignore"):
        for i in np.flatnonzero(on):
            lim = hi[i] if cmd[i] > 0 else -lo[i]
            if not np.isfinite(cmd[i]) or (np.isfinite(lim) and lim > 0
                                           and abs(cmd[i]) >= SATURATION_FACTOR * lim):  # fmt: skip
                bad.append(f"{names[i]} ({cmd[i]:.3g} against a limit of {lim:.3g})")
    if not bad:
        return []
    return [
        f"the first command exceeds the actuator limits {SATURATION_FACTOR:g} times or more on "
        f"{', '.join(bad)}: the gains saturate the actuators from the first step, so the run "
        "shows the limits, not the control law; lower the gains (controller.K_P, K_D)"
    ]


def _no_metrics(setup, result, steady_from: float) -> dict:
    """``metrics.json`` of a run without one completed step: the keys, NaN values."""
    n = len(result.dof_names)
    nan = [float("nan")] * n
    ctrl = getattr(setup.controller, "controlled", None)
    return {
        "scenario": setup.scenario.name, "dof_names": list(result.dof_names),
        "units": ["m" if u == "m" else "rad" for u in result.dof_units],
        "rms": nan, "max": nan, "ee_rms_m": float("nan"), "ee_max_m": float("nan"),
        "ee_axis_rms_m": nan[:3], "ee_axis_max_m": nan[:3], "steady_from_s": steady_from,
        "controlled": None if ctrl is None else [bool(c) for c in ctrl], "steps": 0,
        "T_s": result.T, "sim_wall_s": result.wall_s, "steps_per_s": None,
        "success": False, "message": result.message, "seed": result.seed, "info": result.info,
    }  # fmt: skip


def _figures(setup, result, out: Path, steady: float, ee=None) -> None:
    """Draw every figure of a run into ``out``, in this process."""
    for _name, draw in _figure_jobs(setup, result, out, steady, ee):
        draw()


def _figure_jobs(setup, result, out: Path, steady: float, ee=None) -> list:
    """The figures of a run as ``(file name, draw)`` pairs; ``draw()`` writes ``out/name``.

    ``ee``: the end-effector positions of every row, if computed already
    (see :func:`~uvms.analysis.metrics.end_effector_error`).
    """
    from ..plotting import figures as fg

    title = f"{setup.scenario.name}: "
    ctrl = getattr(setup.controller, "controlled", None)
    dofs = None if ctrl is None or np.all(ctrl) else [
        n for n, c in zip(result.dof_names, ctrl, strict=True) if c
    ]  # fmt: skip
    dist = setup.scenario.disturbance
    band = fg.band_label(steady, None if dist.kind == "none" else dist.onset)
    jobs = [
        ("tracking.png", lambda: fg.tracking_figure(
            result, out / "tracking.png", title + "tracking", steady, dofs, band)),
        ("errors.png", lambda: fg.errors_figure(
            result, out / "errors.png", title + "tracking error", steady, dofs, band)),
    ]  # fmt: skip
    if "thrust" in result.channels and "volts" not in result.channels:  # a model file's
        act = setup.actuation

        def effort():
            fg.thruster_torque_figure(
                result, out / "effort.png", title + "thrusts and joint torques",
                act.allocator.f_min, act.allocator.f_max, act.torque_limit,
                result.dof_names[act.nvv:], steady_from=steady, band=band,
            )  # fmt: skip
    elif "thrust" in result.channels:
        act = setup.actuation

        def effort():
            fg.actuator_effort_figure(
                result, out / "effort.png", title + "control effort",
                thrust_limits=(float(act.allocator.f_min.min()),
                               float(act.allocator.f_max.max())),
                volt_limit=float(np.max(act.drives.command_limit)), steady_from=steady,
                band=band,
            )  # fmt: skip
    else:

        def effort():
            fg.effort_figure(
                result, out / "effort.png", title + "control effort", dofs, steady_from=steady,
                band=band,
            )  # fmt: skip

    jobs.append(("effort.png", effort))
    stride = max(1, result.rows // 4000)  # figures need fewer points than metrics
    # with unmeasured DOFs (the pool's x, y) show the error as Table 3 counts it
    unmeasured = None if dofs is None else ~np.asarray(ctrl, bool)
    note = "" if unmeasured is None else " (x, y at reference, as in Table 3)"

    def ee_figures():
        t_ee, e_ee = end_effector_error(setup.plant, result, stride, unmeasured, ee)
        fg.ee_error_figure(
            t_ee, e_ee, out / "ee_error.png", title + "end-effector error" + note, steady, band
        )
        if setup.scenario.analysis.paper_tables:
            sl = slice(None, None, stride)
            pd = setup.plant.end_effector_positions(result.zeta_d[sl]) if ee is None else ee[1][sl]
            fg.ee_error_3d_figure(
                t_ee, pd - e_ee, pd, out / "ee_error_3d.png", title + "end effector in 3-D" + note
            )

    jobs.append(("ee_error.png", ee_figures))
    return jobs


class _FigureHelper:
    """Figures drawn in a forked child process, on a second core, while this process writes
    the trajectory, metrics and the other figures: matplotlib spends about 0.5 s CPU per
    3 × 3 grid figure in its own Python code (ticks, text layout), not in the lines.
    matplotlib is not imported before the fork: each process imports it (0.45 s CPU
    more in all) so that the child's import runs beside this process's file writing.

    The child draws :attr:`NAMES` (written atomically like every figure) and reports
    success or its exception through a pipe; :meth:`wait` re-raises that exception here.
    Ctrl-C is ignored in the child: this process gets it and :meth:`stop` ends the child
    with SIGTERM, which it turns into an exception, so no temporary file is left.
    """

    #: the figures the child draws: with its own matplotlib import (0.45 s CPU, beside this
    #: process's trajectory and metrics files) about half the figure time of a run
    NAMES = ("tracking.png", "errors.png")

    def __init__(self, jobs: list):
        import multiprocessing

        ctx = multiprocessing.get_context("fork")
        self._reply, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_draw_in_child, args=(jobs, send), name="uvms-figures",
                                 daemon=True)  # fmt: skip
        self._proc.start()
        send.close()

    @classmethod
    def start(cls, jobs: list) -> tuple[_FigureHelper | None, list]:
        """``(helper, the jobs left to this process)``; no helper (all jobs left here) on
        one core or when no core is free (see :func:`_free_core`), off Linux (macOS's
        system libraries are not safe to fork; Windows has no ``fork``), or if this process
        runs other threads (a fork copies only this one, and whatever locks the others held).
        """
        mine = [j for j in jobs if j[0] in cls.NAMES]
        if (
            not mine
            or len(mine) == len(jobs)
            or not _free_core()
            or not sys.platform.startswith("linux")
            or threading.active_count() > 1
            or threading.current_thread() is not threading.main_thread()
        ):
            return None, jobs
        return cls(mine), [j for j in jobs if j[0] not in cls.NAMES]

    def wait(self) -> None:
        """Wait for the child; raise its exception, or say how it ended without one."""
        self._proc.join()
        if self._reply.poll():
            error = self._reply.recv()
        else:
            error = RuntimeError(
                f"the figure process ended without a result (exit code {self._proc.exitcode})"
            )
        self._reply.close()
        if error is not None:
            raise error

    def stop(self) -> None:
        """End the child if it is still drawing (this process is unwinding), and reap it."""
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()


def _free_core() -> bool:
    """Whether a core is idle besides this process: a load average (1 min) below the core
    count less one half (this process counts about one). On a machine busy with other
    jobs the figure child wins no wall time and costs CPU (measured on 2 cores at load
    3.6-4: 7.5-8.3 s CPU with it, 6.2-7.7 s without, no faster)."""
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except OSError:  # not available on this platform
        return cores >= 2
    return cores >= 2 and load < cores - 0.5


def _draw_in_child(jobs: list, reply) -> None:
    """The figure child: draw ``jobs``; send None, or the exception that stopped it."""
    import signal

    def stop(signum, frame):
        raise KeyboardInterrupt("figures stopped")

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, stop)
    try:
        for _name, draw in jobs:
            draw()
    except BaseException as exc:  # noqa: BLE001 - handed to the parent, which raises it
        try:
            reply.send(exc)
        except Exception:  # noqa: BLE001 - an exception that does not pickle
            reply.send(RuntimeError(f"{type(exc).__name__}: {exc}"))
    else:
        reply.send(None)
    finally:
        reply.close()


def _dump_overrides(text: str, overrides: list[str]) -> str:
    """The file text headed by the overrides (the manifest holds the resolved values)."""
    lines = ["# overrides applied on the command line (--set):"]
    lines += [f"#   {o}" for o in overrides]
    return "\n".join(lines) + "\n" + text
