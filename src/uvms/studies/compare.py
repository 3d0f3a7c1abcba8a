"""Side-by-side comparison of controllers on one scenario (``uvms compare``).

Every controller runs on the identical plant, reference, disturbance,
actuation, sensing and noise seed; only the ``[controller]`` table changes.
Where each row's gains come from (:func:`resolve_controllers`):

``dtde``
    The published law with the paper's gains: the scenario's own controller
    if it is a DTDE, else the ``paper-sim`` gains.
``<kind>`` (``tdc``, ``tde``, ``pid``, ``ctc``, ``smc``) and ``dtde-tuned``
    The gains found by the one tuning procedure (:mod:`uvms.studies.tuning`; gain
    sets in ``uvms/scenarios/gains/``, ``uvms list --gains``) for the run's
    conditions: on a scenario with the pool actuators the *pool* set
    (``tuned-<kind>-pool``, tuned with the pool vehicle's actuators and
    sensors); otherwise with perfect sensing the *clean* set (tuned with
    perfect sensing, ``tuned-<kind>-clean``), with noise the *robust* set
    (tuned with and without pool-accuracy noise, ``tuned-<kind>``).
    ``-clean`` / ``-robust`` / ``-pool`` (``tdc-robust``,
    ``dtde-tuned-clean``) force a set; a gain set's name works too.
``<kind>`` on a scenario that ships its own gain set
    A plain ``tdc``, ``pid``, ... on scenario ``NAME`` takes the gain set
    ``NAME-<kind>`` in ``uvms/scenarios/gains/`` if there is one (e.g.
    ``bluerov2-alpha5-tdc``: the tuned sets above are for the paper's 9-DOF
    plant); the name ``NAME-<kind>`` works as a token too.
``ctc+30``, ``ctc-15``, ...
    ``ctc`` (tuned gains, set chosen as above) with every model-error factor (added mass,
    damping, link masses) set to 1 ± the given percentage.
a built-in scenario name or a ``.toml`` path
    That file's ``[controller]`` table.

The row's sample time and ``controlled`` mask are the scenario's. When the
scenario's actuation takes joint commands in volts (``[actuation] kind =
"pool"``) and a row's gains come from a file whose joint commands are forces
(direct actuation: the tuned sets, ``paper-sim``), the joint entries of gains
in force units (tdc/tde ``Mbar``, pid gains, DTDE ``Mbar_prime``) are divided
by the drives' N·m per V. Gains from a volt-driven file (the scenario's own
``dtde``, another pool scenario) are used as they are, so the ``dtde`` row of
a comparison is the scenario's own run. Model-based laws get the factor from
the scenario builder.

Metrics (:func:`controller_metrics`) cover the scenario's steady window
t ≥ ``analysis.steady_from``: RMS and max error per DOF and of the end
effector, control effort RMS, the control total variation
Σ_k |τ(k) − τ(k−1)| (the smoothness the paper appeals to), and two
saturation measures (see :func:`controller_metrics`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..analysis.effort import LIST_KEYS, SCALAR_KEYS
from ..errors import ConfigError
from ..io import atomic_savefig, atomic_write_json
from ..scenarios.loader import build, load_scenario_text
from ..sensing.scaled import DEFAULT_VELOCITY_CUTOFF_HZ
from .controllers import ControllerEntry, resolve_controllers, volt_driven
from .sweep.engine import run_tasks
from .sweep.spec import Run

__all__ = ["Comparison", "format_table", "run_comparison", "write_comparison"]


def _aggregate(label: str, entry: ControllerEntry, runs: list[dict]) -> dict:
    row: dict = {"controller": label, "kind": entry.config.kind, "gains_from": entry.source}
    ok = [r for r in runs if r["success"]]
    row["success"] = len(ok) == len(runs)
    row["runs_failed"] = len(runs) - len(ok)
    failed = [r["message"] for r in runs if not r["success"]]
    row["message"] = (
        "completed"
        if not failed
        else failed[0] + (f" (and {len(failed) - 1} more seed(s))" if len(failed) > 1 else "")
    )
    use = ok if ok else runs
    for k in SCALAR_KEYS:
        v = np.array([r[k] for r in use], dtype=float)
        row[k] = float(np.mean(v)) if ok else math.nan
        row[f"{k}_std"] = float(np.std(v)) if ok else math.nan
    for k in LIST_KEYS:
        v = np.array([r[k] for r in use], dtype=float)
        row[k] = np.mean(v, axis=0).tolist() if ok else [math.nan] * v.shape[1]
        row[f"{k}_std"] = np.std(v, axis=0).tolist() if ok else [math.nan] * v.shape[1]
    row["seeds"] = [r["seed"] for r in runs]
    keys = ("seed", "success", "message", *SCALAR_KEYS)
    row["per_seed"] = [{k: r[k] for k in keys} for r in runs]
    return row


@dataclass
class Comparison:
    """Result of :func:`run_comparison`.

    ``rows`` is one aggregated dict per controller (``results`` in
    ``comparison.json``); ``traces`` maps a row label to one decimated time
    series per seed (``t``, ``error``, ``tau``, ``ee_norm``; for the
    figures); ``plant`` is the scenario's plant.
    """

    scenario: str
    dof_names: tuple[str, ...]
    steady_from: float
    seeds: list[int]
    noise: float | None
    rows: list[dict]
    traces: dict = field(default_factory=dict)
    plant: object = None
    warnings: list[str] = field(default_factory=list)
    velocity_cutoff_hz: list | None = None
    #: the scenario drives the pool vehicle's actuators (thrusters, volt-driven joints)
    pool_actuation: bool = False


def random_sources(scenario, noise: float | None = None) -> list[str]:
    """What makes two seeds of ``scenario`` differ (empty: every seed gives the same run).

    Sensor noise (``--noise`` > 0, or pool sensing with ``noise_scale`` > 0),
    sensor dropouts and control-period jitter draw from the run's generator;
    nothing else in a run is random.
    """
    out = []
    if noise is not None:
        if noise > 0:
            out.append(f"sensor noise ({noise:g}x pool accuracy)")
    else:
        sen = scenario.sensing
        if sen.kind != "perfect" and sen.noise_scale > 0:
            out.append("sensor noise")
        if sen.kind != "perfect" and sen.dropout_rate > 0:
            out.append("sensor dropouts")
    if scenario.simulation.period_jitter > 0:
        out.append("control-period jitter")
    return out


def run_comparison(
    scenario_name_or_path: str,
    controllers: Sequence[str | ControllerEntry],
    *,
    seeds: int = 1,
    noise: float | None = None,
    velocity_cutoff_hz=None,
    overrides: list[str] | None = None,
    limits=None,
    progress: Callable[[str, int, int], None] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
) -> Comparison:
    """Run every controller on the same scenario and collect :func:`controller_metrics`.

    Parameters
    ----------
    scenario_name_or_path : a built-in scenario or a ``.toml`` file.
    controllers : tokens (see :func:`resolve_controllers`) or ready
        :class:`ControllerEntry` objects (used as given: T, mask and units are
        the caller's).
    seeds : runs per controller with seeds ``s0, s0 + 1, ...`` (``s0`` the
        scenario's ``simulation.seed``); rows report mean and spread
        (standard deviation). Only sensing noise (and timing jitter, if set)
        is random: without noise every seed gives the same run.
    noise : if given, replace the scenario's sensing by
        :class:`~uvms.analysis.noise.ScaledPoolSensing` at this scale
        (pool-sensor accuracy × ``noise``, on all nine DOFs).
    velocity_cutoff_hz : with ``noise``: the velocity-estimate cutoffs, Hz — one
        number, two (vehicle, joints) or nine; default
        :data:`~uvms.analysis.noise.DEFAULT_VELOCITY_CUTOFF_HZ`.
    overrides : ``dotted.key=value`` scenario overrides (as ``uvms run --set``).
    limits : (lo, hi) generalized limits for ``over_limit_frac``.
    progress : called as ``progress("runs", k, N)`` as runs finish.
    workers, scheduler : every (controller, seed) run is one task of the
        sweep engine: ``workers`` > 1 runs them on a local Dask cluster of that
        many processes, ``scheduler`` on an existing one; default (None, None)
        one after another in this process.
    """
    if not (isinstance(seeds, int) and seeds >= 1):
        raise ConfigError(f"seeds must be an integer >= 1, got {seeds!r}")
    _, data, scenario = load_scenario_text(scenario_name_or_path, overrides)
    tokens = [c for c in controllers if isinstance(c, str)]
    noisy = noise is not None or scenario.sensing.kind != "perfect"
    resolved = iter(resolve_controllers(tokens, scenario, noisy=noisy) if tokens else [])
    entries = [c if isinstance(c, ControllerEntry) else next(resolved) for c in controllers]
    if not entries:
        raise ConfigError("no controllers to compare")
    labels = [e.label for e in entries]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"two controllers share a label: {labels}")
    seed0 = scenario.simulation.seed
    seed_list = [seed0 + i for i in range(seeds)]
    steady = scenario.analysis.steady_from
    comp = Comparison(
        scenario=scenario.name, dof_names=(), steady_from=steady, seeds=seed_list, noise=noise,
        rows=[], pool_actuation=volt_driven(scenario),
    )  # fmt: skip
    if seeds > 1 and not random_sources(scenario, noise):
        comp.warnings.append(
            f"--seeds {seeds}: scenario {scenario.name!r} has no random element (no sensor "
            "noise, dropouts or period jitter): every seed gives the same run, so the "
            f"{seeds} runs of each controller will be identical and the spread is 0; add "
            "--noise SCALE or pick a scenario with noisy sensing to make seeds differ"
        )
    if noise is not None:
        comp.velocity_cutoff_hz = list(
            DEFAULT_VELOCITY_CUTOFF_HZ
            if velocity_cutoff_hz is None
            else expand_cutoffs(velocity_cutoff_hz)
        )
        # the scenario's own sensing is replaced by scaled pool sensing on all nine DOFs
        data = dict(data)
        data["sensing"] = {"kind": "scaled_pool", "noise_scale": float(noise),
                           "velocity_cutoff_hz": comp.velocity_cutoff_hz}  # fmt: skip
    bases = {}
    for entry in entries:
        d = dict(data)
        d["controller"] = entry.config.model_dump(mode="json")
        sc = scenario.model_copy(update={"controller": entry.config})
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            setup = build(sc)
        comp.warnings += [f"{entry.label}: {w.message}" for w in caught]
        comp.plant = setup.plant
        comp.dof_names = tuple(setup.plant.dof_names)
        bases[entry.label] = d
    comp.traces, per_run = _run_seeds(
        bases, seed_list, limits, progress, workers=workers, scheduler=scheduler
    )
    for entry in entries:
        comp.rows.append(_aggregate(entry.label, entry, per_run[entry.label]))
    return comp


def _run_seeds(bases, seed_list, limits, progress, *, workers, scheduler):
    """Every (controller, seed) as one task of the sweep engine (:mod:`uvms.studies.sweep.engine`).

    Returns (traces, runs): per label, the decimated time series and the
    :func:`controller_metrics` figures of each seed, in seed order.
    """
    runs = [Run(f"r{i:05d}", i, label, {}, {}, None, s)
            for i, (label, s) in enumerate((lb, s) for lb in bases for s in seed_list)]  # fmt: skip
    done = [0]

    def on_result(run, res):
        done[0] += 1
        if progress is not None:
            progress("runs", done[0], len(runs))

    local = scheduler is None and ((workers or 1) <= 1 or len(runs) == 1)
    results = run_tasks(
        bases, runs, options={"trace": True, "limits": limits}, workers=workers,
        scheduler=scheduler, in_process=local, on_result=on_result,
    )  # fmt: skip
    traces: dict[str, list] = {lb: [] for lb in bases}
    per_run: dict[str, list] = {lb: [] for lb in bases}
    for run in runs:
        res = results[run.run_id]
        if res["status"] == "invalid":
            raise ConfigError(f"{run.controller} seed {run.seed}: {res['message']}")
        m = dict(res["metrics"])
        m.update(success=res["status"] == "complete", message=res["message"], seed=run.seed)
        n = len(m.get("dof_names") or ()) or 9
        for k in SCALAR_KEYS:
            m.setdefault(k, math.nan)
        for k in LIST_KEYS:
            m.setdefault(k, [math.nan] * n)
        per_run[run.controller].append(m)
        traces[run.controller].append(res.get("trace") or {})
    return traces, per_run


def expand_cutoffs(value) -> list[float]:
    """Velocity cutoffs as 9 numbers from 1 (all), 2 (vehicle, joints) or 9 values, Hz."""
    v = [float(x) for x in np.atleast_1d(np.asarray(value, dtype=float))]
    if len(v) == 1:
        v = v * 9
    elif len(v) == 2:
        v = [v[0]] * 4 + [v[1]] * 5
    if len(v) != 9 or not all(x > 0 for x in v):
        raise ConfigError(
            f"velocity cutoffs must be 1, 2 (vehicle, joints) or 9 numbers > 0 Hz, got {value!r}"
        )
    return v


# --------------------------------------------------------------------------- output


def _deg(names_units, i) -> tuple[float, str]:
    return (180.0 / math.pi, "°") if names_units[i] == "rad" else (1e3, "mm")


def format_table(comp: Comparison) -> str:
    """A plain-text table of the comparison (mean ± std over seeds when more than one)."""
    if not comp.rows:
        return "(no controllers)"
    names = comp.dof_names or tuple(f"q{i}" for i in range(len(comp.rows[0]["rms"])))
    units = comp.plant.dof_units if comp.plant is not None else ("m",) * len(names)
    many = len(comp.seeds) > 1
    w = max(10, max(len(r["controller"]) for r in comp.rows) + 1)

    def fmt(v, sd=None, digits=3):
        if v is None or not np.isfinite(v):
            return "—"
        s = f"{v:.{digits}g}"
        if many and sd is not None and np.isfinite(sd):
            s += f"±{sd:.2g}"
        return s

    head = (
        f"{comp.scenario}: t >= {comp.steady_from:g} s, "
        f"{len(comp.seeds)} seed(s) {comp.seeds[0]}..{comp.seeds[-1]}"
        + (f", sensor noise {comp.noise:g}x pool accuracy" if comp.noise is not None else "")
        + (
            f", velocity filters {'/'.join(f'{c:g}' for c in comp.velocity_cutoff_hz)} Hz"
            if comp.velocity_cutoff_hz
            else ""
        )
    )
    lines = [head, "", "tracking error per DOF, RMS / max (mm or deg)"]
    table = []
    for r in comp.rows:
        cells = []
        for i in range(len(names)):
            sc, _ = _deg(units, i)
            rms, mx = (r[k][i] if i < len(r[k]) else math.nan for k in ("rms", "max"))
            cells.append(f"{fmt(rms * sc)}/{fmt(mx * sc)}")
        table.append(cells)
    cw = max(8, *(len(c) for cells in table for c in cells)) + 2
    lines.append(f"{'controller':<{w}}" + "".join(f"{n:>{cw}}" for n in names))
    for r, cells in zip(comp.rows, table, strict=True):
        lines.append(f"{r['controller']:<{w}}" + "".join(f"{c:>{cw}}" for c in cells))
    lines += [
        "",
        "summary (effort and TV in SI units summed over DOFs; per-DOF in comparison.json)",
    ]
    # the pool-limit column only means something where the pool's actuators are simulated
    cols = ("e_p RMS mm", "e_p max mm", "effort RMS", "effort TV", "saturated")
    if comp.pool_actuation:
        cols += ("over pool lim",)
    body = []
    for r in comp.rows:
        vals = (
            fmt(r["ee_rms_m"] * 1e3, r["ee_rms_m_std"] * 1e3),
            fmt(r["ee_max_m"] * 1e3, r["ee_max_m_std"] * 1e3),
            fmt(r["effort_rms"], r["effort_rms_std"]),
            fmt(r["effort_tv"], r["effort_tv_std"]),
            fmt(r["saturated_frac"], r["saturated_frac_std"], 2),
        )
        if comp.pool_actuation:
            vals += (fmt(r["over_limit_frac"], r["over_limit_frac_std"], 2),)
        status = "ok" if r["success"] else f"FAILED ({r['message']})"
        body.append((r["controller"], vals, status))
    cw = max(len(c) for c in cols) + 2
    cw = max(cw, *(len(v) + 2 for _, vals, _ in body for v in vals))
    lines.append(f"{'controller':<{w}}" + "".join(f"{c:>{cw}}" for c in cols) + "  status")
    for name, vals, status in body:
        lines.append(f"{name:<{w}}" + "".join(f"{v:>{cw}}" for v in vals) + f"  {status}")
    return "\n".join(lines)


def comparison_dict(comp: Comparison) -> dict:
    """The ``comparison.json`` content (non-finite numbers become null)."""

    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        if isinstance(x, float | np.floating) and not np.isfinite(x):
            return None
        if isinstance(x, np.generic):
            return x.item()
        return x

    units = list(comp.plant.dof_units) if comp.plant is not None else None
    return clean(
        {
            "scenario": comp.scenario,
            "dof_names": list(comp.dof_names),
            "units": units,
            "steady_from_s": comp.steady_from,
            "seeds": comp.seeds,
            "noise_scale": comp.noise,
            "velocity_cutoff_hz": comp.velocity_cutoff_hz,
            "metrics_doc": (
                "rms/max: per-DOF error (m, rad); ee_*: end-effector error norm (m); "
                "effort_rms(_dof): RMS of applied tau (N, N·m); effort_tv(_dof): "
                "sum_k |tau(k)-tau(k-1)| (N, N·m); saturated_frac: share of samples where the "
                "applied tau differs from the command; over_limit_frac: share of samples where "
                "the command exceeds the pool actuators' per-DOF capacity; *_std: spread "
                "(standard deviation) over seeds; all over t >= steady_from_s"
            ),
            "warnings": comp.warnings,
            "results": comp.rows,
        }
    )


def write_comparison(comp: Comparison, out_dir, *, figures: bool = True) -> list[Path]:
    """Write ``comparison.json`` and (optionally) overlay figures into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "comparison.json"]
    atomic_write_json(paths[0], comparison_dict(comp))
    if figures and comp.traces:
        paths += overlay_figures(comp, out)
    return paths


def _bands(traces: list[dict], key: str, fn=None):
    """(t, median, p5, p95) across seeds of ``trace[key]`` (runs cut to the shortest)."""
    ok = [tr for tr in traces if tr and len(tr["t"]) > 1]
    if not ok:
        return None
    n = min(len(tr["t"]) for tr in ok)
    stack = np.stack([np.asarray(tr[key][:n], dtype=float) for tr in ok])
    if fn is not None:
        stack = fn(stack)
    return (ok[0]["t"][:n], np.median(stack, axis=0), np.percentile(stack, 5, axis=0),
            np.percentile(stack, 95, axis=0), len(ok))  # fmt: skip


def overlay_figures(comp: Comparison, out: Path) -> list[Path]:
    """``errors_overlay.png``, ``effort_overlay.png``, ``ee_error_overlay.png`` over every seed.

    Each controller is drawn as its median across seeds with a 5–95 % band.
    Errors are shown as |e| and ‖e_p‖ on a log scale (the controllers differ
    by decades, and on a linear scale their lines coincide); efforts, which
    all controllers spend mostly on the same disturbance, as small
    multiples: one row per controller, vehicle and arm DOFs apart.
    """
    from matplotlib.figure import Figure  # plotting loads only when a figure is drawn

    names = comp.dof_names
    units = comp.plant.dof_units
    paths = []
    n_seeds = len(comp.seeds)
    spread = f"median of {n_seeds} seeds, 5–95 % band" if n_seeds > 1 else "one seed"
    colors = {lb: f"C{i % 10}" for i, lb in enumerate(comp.traces)}

    rows_n = max(3, math.ceil(len(names) / 3))
    fig = Figure(figsize=(13, 3 * rows_n), layout="constrained")
    axes = fig.subplots(rows_n, 3, sharex=True).ravel()
    for ax in axes[len(names) :]:
        ax.set_visible(False)
    floor = [[] for _ in names]  # per DOF: the smallest errors worth showing
    for label, traces in comp.traces.items():
        b = _bands(traces, "error", np.abs)
        if b is None:
            continue
        t, med, lo, hi, k = b
        for i, ax in enumerate(axes[: len(names)]):
            sc = 180 / math.pi if units[i] == "rad" else 1e3
            pos = med[:, i][med[:, i] > 0]
            if pos.size:
                floor[i].append(np.percentile(pos, 2) * sc)
            ax.semilogy(t, np.maximum(med[:, i] * sc, 1e-9), lw=0.8, color=colors[label],
                        label=label)  # fmt: skip
            if k > 1:
                ax.fill_between(t, np.maximum(lo[:, i] * sc, 1e-9), np.maximum(hi[:, i] * sc, 1e-9),
                                color=colors[label], alpha=0.2, lw=0)  # fmt: skip
    for i, ax in enumerate(axes[: len(names)]):
        u = "deg" if units[i] == "rad" else "mm"
        if floor[i]:
            ax.set_ylim(bottom=min(floor[i]) / 3)  # not down to the exact zero at t = 0
        ax.set_title(f"|e| {names[i]} ({u})", fontsize=9)
        ax.axvline(comp.steady_from, color="0.6", lw=0.6, ls=":")
        ax.grid(alpha=0.3, which="both")
    for ax in axes[max(0, len(names) - 3) : len(names)]:
        ax.set_xlabel("t (s)")
        ax.xaxis.set_tick_params(labelbottom=True)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{comp.scenario}: tracking error |ζ_d − ζ| per DOF ({spread})")
    path = out / "errors_overlay.png"
    atomic_savefig(fig, path, dpi=110)
    paths.append(path)

    rows = [lb for lb, tr in comp.traces.items() if _bands(tr, "tau") is not None]
    if rows:
        fig = Figure(figsize=(13, 1.9 * len(rows) + 1.0), layout="constrained")
        # each panel its own scale: the controllers differ by decades (the table compares them)
        axes = fig.subplots(len(rows), 2, sharex=True, squeeze=False)
        nvv = len(getattr(comp.plant, "vehicle_axes", range(4)))
        groups = ((range(0, min(nvv, len(names))), "vehicle τ (N, N·m)"),
                  (range(nvv, len(names)), "arm τ (N·m)"))  # fmt: skip
        for r, label in enumerate(rows):
            t, med, lo, hi, k = _bands(comp.traces[label], "tau")
            for c, (idx, title) in enumerate(groups):
                ax = axes[r, c]
                for j, i in enumerate(idx):
                    ax.plot(t, med[:, i], lw=0.7, color=f"C{j}", label=names[i])
                    if k > 1:
                        ax.fill_between(t, lo[:, i], hi[:, i], color=f"C{j}", alpha=0.2, lw=0)
                ax.axvline(comp.steady_from, color="0.6", lw=0.6, ls=":")
                ax.grid(alpha=0.3)
                ax.set_ylabel(label, fontsize=8)
                if r == 0:
                    ax.set_title(title, fontsize=9)
                    ax.legend(fontsize=7, ncol=5, loc="upper left")
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
        fig.suptitle(f"{comp.scenario}: applied τ, one row per controller ({spread})")
        path = out / "effort_overlay.png"
        atomic_savefig(fig, path, dpi=110)
        paths.append(path)

    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for label, traces in comp.traces.items():
        b = _bands(traces, "ee_norm")
        if b is None:
            continue
        t, med, lo, hi, k = b
        ax.semilogy(t, np.maximum(med * 1e3, 1e-6), lw=0.9, color=colors[label], label=label)
        if k > 1:
            ax.fill_between(t, np.maximum(lo * 1e3, 1e-6), np.maximum(hi * 1e3, 1e-6),
                            color=colors[label], alpha=0.2, lw=0)  # fmt: skip
    ax.axvline(comp.steady_from, color="0.6", lw=0.6, ls=":")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("‖e_p‖ (mm)")
    ax.set_title(f"{comp.scenario}: end-effector position error ({spread})")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    path = out / "ee_error_overlay.png"
    atomic_savefig(fig, path, dpi=110)
    paths.append(path)
    return paths
