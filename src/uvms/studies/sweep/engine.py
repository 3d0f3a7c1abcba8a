"""Run a sweep on ``dask.distributed``: cluster, tasks, incremental results, resume.

Each run is one Dask task (:func:`uvms.studies.sweep.execute.run_task`). By default a
``LocalCluster`` with one single-threaded worker process per core is started
and closed again; ``scheduler="tcp://host:port"`` joins an existing cluster
(e.g. one started by dask-jobqueue on SLURM, docs/sweeps.md) instead.

``DIR`` holds ``sweep.toml`` (the sweep file as given), ``sweep.json``
(the fingerprint of the expanded sweep, its keys and the run count),
``results.parquet`` (rewritten atomically as runs finish, at most every
``flush_s`` seconds and at the end) and the figures. Rerunning the same
sweep into ``DIR`` skips every run already in the table (resume); a sweep
whose fingerprint differs is refused.
"""

from __future__ import annotations

import copy
import json
import logging
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from ...errors import ConfigError
from ...io import atomic_write_json, atomic_write_text, read_input_text
from ...scenarios.loader import build, validate
from .execute import _batch_key, run_batch, run_task
from .figures import sweep_figures
from .spec import Run, SweepPlan, expand, load_spec
from .table import read_rows, row_for

# Start-up time: dask.distributed (also behind ._plugin) and tqdm load only when a sweep runs.

__all__ = ["SweepOutcome", "default_workers", "run_sweep", "run_tasks"]

#: Rows with these statuses are final; ``error`` rows (a lost worker, a bug) are retried.
FINAL = ("complete", "failed", "invalid")


class SweepDirError(ConfigError):
    """DIR holds a different sweep."""


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _client(workers: int | None, scheduler: str | None, processes: bool = True):
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="5s"), None
        except OSError as exc:
            raise ConfigError(
                f"--scheduler {scheduler!r}: cannot connect ({exc}); start one with "
                "`dask scheduler` (or dask-jobqueue, docs/sweeps.md) or drop --scheduler"
            ) from None
    n = workers or default_workers()
    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=processes, dashboard_address=":0",
        silence_logs=logging.ERROR,
    )  # fmt: skip
    return Client(cluster), cluster


#: keys a batch's runs may differ in (besides the seed): not the plant, T, sensing or settings
_PER_RUN = ("controller.", "trajectory.", "disturbance.", "analysis.")
_SHARED_CONTROLLER = ("controller.T", "controller.kind")
#: at most this many runs per batch task (memory: each keeps its full-rate logs until done)
MAX_BATCH = 8


def _shared_part(run: Run) -> tuple:
    return (run.controller,) + tuple(
        (k, json.dumps(v, sort_keys=True, default=str))
        for k, v in sorted(run.values.items())
        if not k.startswith(_PER_RUN) or k.startswith(_SHARED_CONTROLLER)
    )


def _base_batchable(base: dict) -> bool:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return _batch_key(build(validate(copy.deepcopy(base), "batch-check"))) is not None
    except Exception:  # noqa: BLE001 - the runs report their own problems
        return False


def group_runs(bases: dict, runs: list[Run], workers: int, options: dict | None = None):
    """The runs as task groups: runs that may share one built plant, up to :data:`MAX_BATCH`
    per group and about 4 groups per worker; a run on its own where batching cannot apply.

    Whether a group really shares a plant is checked on the worker
    (:func:`uvms.studies.sweep.execute.run_batch`); a run that does not fit runs alone.
    """
    options = options or {}
    if options.get("keep") == "trajectories" or options.get("batch") is False:
        return [[r] for r in runs]
    ok = {label: _base_batchable(base) for label, base in bases.items()}
    by_key: dict[tuple, list[Run]] = {}
    singles = []
    for r in runs:
        if ok.get(r.controller):
            by_key.setdefault(_shared_part(r), []).append(r)
        else:
            singles.append([r])
    size = max(1, min(MAX_BATCH, len(runs) // (4 * max(1, workers))))
    groups = [g[i : i + size] for g in by_key.values() for i in range(0, len(g), size)]
    return sorted(groups + singles, key=lambda g: g[0].index)


def run_tasks(
    bases: dict,
    runs: list[Run],
    *,
    options: dict | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    processes: bool = True,
    in_process: bool = False,
    on_result: Callable[[Run, dict], None] | None = None,
) -> dict[str, dict]:
    """Run ``runs`` and return ``{run_id: result}``; ``on_result`` sees each as it finishes.

    Runs that share a built plant go, a few at a time, through one task of
    :func:`uvms.studies.sweep.execute.run_batch` (one ``simulate_batch`` call, same
    rows as one task per run); ``options["batch"] = False`` turns that off
    and ``options["threads"]`` sets the numba threads per batch (default 1).
    ``in_process``: run them here, without Dask (same task code).
    ``client``: an existing ``distributed.Client`` to use (not closed).
    """
    results: dict[str, dict] = {}
    if not runs:
        return results
    if in_process:
        for group in group_runs(bases, runs, 1, options):
            for run, res in zip(group, run_batch(bases, group, options), strict=True):
                results[run.run_id] = res
                if on_result:
                    on_result(run, res)
        return results
    from distributed import as_completed

    own = client is None
    cluster = None
    if own:
        client, cluster = _client(workers, scheduler, processes)
    try:
        from ._plugin import WarmUp

        client.register_plugin(WarmUp(next(iter(bases.values()))), name="uvms-warm-up")
        [base_f] = client.scatter([bases], broadcast=True, hash=False)
        n_workers = len(client.scheduler_info().get("workers", {})) or workers or 1
        by_key = {}
        futures = []
        for group in group_runs(bases, runs, n_workers, options):
            if len(group) == 1:
                f = client.submit(run_task, base_f, group[0], options, pure=False,
                                  key=f"uvms-{group[0].run_id}-{os.urandom(4).hex()}")  # fmt: skip
            else:
                key = f"uvms-{group[0].run_id}+{len(group)}-{os.urandom(4).hex()}"
                f = client.submit(run_batch, base_f, group, options, pure=False, key=key)
            by_key[f.key] = group
            futures.append(f)
        for f in as_completed(futures):
            group = by_key[f.key]
            try:
                res = f.result()
                res = [res] if isinstance(res, dict) else res
            except Exception as exc:  # noqa: BLE001 - e.g. a worker died mid-run
                res = [{"run_id": run.run_id, "status": "error", "metrics": {},
                        "message": f"task lost: {type(exc).__name__}: {exc}",
                        "wall_s": float("nan"), "worker": ""} for run in group]  # fmt: skip
            for run, r in zip(group, res, strict=True):
                results[run.run_id] = r
                if on_result:
                    on_result(run, r)
            f.release()
    except BaseException:
        if own:  # Ctrl-C / SIGTERM: stop quietly and promptly (no CRITICAL tracebacks)
            _silence_distributed()
        raise
    finally:
        if own:
            _close(client, cluster)
    return results


def _silence_distributed() -> None:
    """Mute distributed's loggers: a shutdown on Ctrl-C makes them log CRITICAL tracebacks
    of the tasks it cancels, which say nothing to the user."""
    import logging

    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 10)


def _close(client, cluster) -> None:
    import contextlib

    with contextlib.suppress(Exception):
        client.close(timeout=3)
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close(timeout=3)


@dataclass
class SweepOutcome:
    out: Path
    plan: SweepPlan
    rows: list[dict]
    skipped: int
    ran: int
    wall_s: float
    counts: dict = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)


def _check_dir(out: Path, plan: SweepPlan, spec_text: str, verify: bool = True) -> list[dict]:
    """Rows already in DIR for this sweep; refuse a different sweep, and (``verify``) a
    results.parquet whose sha256 differs from the one the sweep recorded in sweep.json."""
    meta = out / "sweep.json"
    fp = plan.fingerprint()
    _refuse_foreign(out)
    old: dict = {}
    if meta.exists():
        try:
            old = json.loads(meta.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            old = {}
        if old.get("fingerprint") != fp:
            raise SweepDirError(
                f"{out} holds a different sweep (fingerprint {old.get('fingerprint')}, this one "
                f"{fp}: the sweep file or its base scenario changed); give a new --out DIR, or "
                f"delete {out} to start over"
            )
    else:
        if (out / "results.parquet").exists():
            raise SweepDirError(
                f"{out} has a results.parquet but no sweep.json: not a sweep directory this "
                "version can resume; give a new --out DIR or delete it"
            )
    path = out / "results.parquet"
    if verify and path.exists() and old.get("results_sha256"):
        from ...runs.rundir import sha256

        known = old["results_sha256"]
        if sha256(path) not in ([known] if isinstance(known, str) else known):
            raise SweepDirError(
                f"{str(path)!r} differs from what the sweep wrote (its sha256 in sweep.json "
                "does not match): it was changed or corrupted afterwards; delete it to run "
                "every run again, or pass --no-verify to resume from it anyway"
            )
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "sweep.toml", spec_text)
    keep = {k: old[k] for k in ("results_sha256",) if k in old and verify}
    atomic_write_json(meta, {**keep,
        "fingerprint": fp, "scenario": plan.spec.scenario, "base": plan.base_source,
        "runs": len(plan.runs), "varied": plan.varied, "grid": plan.grid_keys,
        "random": plan.random_keys, "controllers": plan.spec.controllers,
        "keep": plan.spec.keep, "metrics": plan.spec.metrics,
    })  # fmt: skip
    if not path.exists():
        return []
    ids = {r.run_id for r in plan.runs}
    return [r for r in read_rows(path) if r.get("run_id") in ids and r.get("status") in FINAL]


#: what a sweep directory may hold besides its figures (``*.png``)
SWEEP_FILES = ("sweep.toml", "sweep.json", "results.parquet", "runs", "report.html", ".uvms.lock")


def _refuse_foreign(out: Path) -> None:
    """A sweep goes into a new or empty folder or a sweep directory, never a folder that
    holds something else (user files, a run directory): the files would mix."""
    if not out.is_dir():
        return
    names = sorted(p.name for p in out.iterdir() if p.name != ".uvms.lock")
    if not names or (out / "sweep.json").is_file():
        return
    what = "a uvms run directory (manifest.json)" if "manifest.json" in names else (
        f"not a sweep directory (no sweep.json; it holds {', '.join(names[:3])}"
        f"{', ...' if len(names) > 3 else ''})")  # fmt: skip
    raise SweepDirError(
        f"--out {str(out)!r} is not empty and is {what}; a sweep never mixes its files with "
        "others: choose a new or empty directory"
    )


def _lock(out: Path):
    """Hold the run directory's lock (``.uvms.lock``) on DIR while the sweep runs: a second
    sweep into the same DIR is refused instead of running every run again."""
    from ...runs.rundir import RunDir

    out.mkdir(parents=True, exist_ok=True)
    rd = RunDir(out, flag="--out")
    rd.lock_existing()
    return rd


#: bytes one local Dask worker process is counted at before any run: Python, numpy, numba,
#: pinocchio, distributed and uvms's compiled kernels (measured: 250 MiB resident after the
#: warm-up on paper-sim; the rest is room for a run's temporaries)
WORKER_BYTES = 400 * 2**20


def cap_workers(requested: int | None, base: dict, n_runs: int, warn) -> int:
    """Local worker processes: ``requested`` (default one per core), capped at the runs to
    do and at what fits in the available memory (:data:`WORKER_BYTES` plus one run's
    arrays each); ``warn(text)`` names the numbers when it caps."""
    from ...runs.run import check_memory
    from ...sim.simulator import available_memory, format_bytes

    n = requested or default_workers()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run_bytes = check_memory(build(validate(copy.deepcopy(base), "sweep base")))
    except ConfigError:
        raise
    except Exception:  # noqa: BLE001 - the runs report their own problems
        run_bytes = 0
    per = WORKER_BYTES + run_bytes
    have = available_memory()
    if have is not None:
        fit = max(1, int(0.8 * have) // per)
        if n > fit:
            warn(
                f"--workers {n}: each worker needs about {format_bytes(per)} "
                f"({format_bytes(WORKER_BYTES)} for the process, {format_bytes(run_bytes)} for "
                f"one run) and {format_bytes(have)} is available, which fits {fit}; using {fit}"
            )
            n = fit
    return max(1, min(n, n_runs))


def _write_results(out: Path, rows: list[dict], meta: dict) -> None:
    """Write results.parquet, recording its sha256 in sweep.json (checked on resume).

    The new sha256 is recorded before the new table replaces the old one, and the
    previous one is kept, so a sweep killed between the two writes still resumes."""
    from ...runs.rundir import sha256
    from . import table

    info = out / "sweep.json"

    def record(tmp) -> None:
        try:
            data = json.loads(info.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            return
        old = data.get("results_sha256") or []
        old = [old] if isinstance(old, str) else list(old)
        data["results_sha256"] = old[-1:] + [sha256(Path(tmp))]
        atomic_write_json(info, data)

    table.write_table(out / "results.parquet", rows, meta, before_replace=record)


class _Progress:
    """tqdm bar on stderr with completed / failed counts and the ETA."""

    def __init__(self, total: int, initial: int, quiet: bool):
        self.bar = None
        self.counts = {"complete": 0, "failed": 0, "invalid": 0, "error": 0}
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="run", desc="sweep",
                            file=sys.stderr, dynamic_ncols=True)  # fmt: skip

    def update(self, status: str) -> None:
        self.counts[status] = self.counts.get(status, 0) + 1
        if self.bar is not None:
            c = self.counts
            self.bar.set_postfix_str(
                f"ok {c['complete']}, failed {c['failed']}, invalid {c['invalid']}"
                + (f", error {c['error']}" if c["error"] else ""), refresh=False
            )  # fmt: skip
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def run_sweep(
    spec_path: str | Path,
    out: str | Path | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    processes: bool = True,
    in_process: bool = False,
    quiet: bool = False,
    figures: bool = True,
    flush_s: float = 1.0,
    stop_after: int | None = None,
    on_plan: Callable[[SweepPlan, int], None] | None = None,
    batch: bool = True,
    threads: int = 1,
    max_runs: int | None = None,
    warn: Callable[[str], None] | None = None,
    verify: bool = True,
) -> SweepOutcome:
    """Expand a sweep file, run what DIR does not hold yet, write the table and figures.

    ``stop_after``: stop (as a Ctrl-C would) after that many new runs have
    finished; for tests of the resume path. ``on_plan(plan, n_done)`` is
    called once the sweep is expanded and DIR checked, before any run.
    ``batch``: run runs that share a built plant through ``simulate_batch``,
    a few per task (the same rows; docs/sweeps.md); ``threads``: numba
    threads per batch task (1 suits one single-threaded worker per core).
    """

    spec_path = Path(spec_path)
    spec, here = load_spec(spec_path)
    plan = expand(spec, here, str(spec_path), max_runs=max_runs)
    out = Path(out) if out is not None else Path("runs") / f"sweep-{spec_path.stem}"
    _refuse_foreign(out)
    lock = _lock(out)
    try:
        if not verify and warn is not None:
            warn(f"--no-verify: {out}/results.parquet is not checked against sweep.json")
        rows = _check_dir(out, plan, read_input_text(spec_path, "sweep file"), verify)
        done = {r["run_id"] for r in rows}
        todo = [r for r in plan.runs if r.run_id not in done]
        if client is None and scheduler is None and not in_process and todo:
            workers = cap_workers(workers, next(iter(plan.base.values())), len(todo),
                                  warn or (lambda text: None))  # fmt: skip
        if on_plan is not None:
            on_plan(plan, len(done))
        return _run_plan(plan, spec, out, rows, done, todo, workers=workers,
                         scheduler=scheduler, client=client, processes=processes,
                         in_process=in_process, quiet=quiet, figures=figures, flush_s=flush_s,
                         stop_after=stop_after, batch=batch, threads=threads)  # fmt: skip
    finally:
        lock.release()


def _run_plan(
    plan,
    spec,
    out,
    rows,
    done,
    todo,
    *,
    workers,
    scheduler,
    client,
    processes,
    in_process,
    quiet,
    figures,
    flush_s,
    stop_after,
    batch,
    threads,
) -> SweepOutcome:
    meta = {"uvms_sweep": plan.fingerprint()}
    t0 = time.perf_counter()
    progress = _Progress(len(plan.runs), len(done), quiet)
    for r in rows:
        progress.counts[r["status"]] = progress.counts.get(r["status"], 0) + 1
    state = {"last": 0.0, "dirty": False, "new": 0}
    path = out / "results.parquet"

    def on_result(run: Run, res: dict) -> None:
        ctl = None if run.controller is None else plan.base[run.controller]["controller"]
        rows.append(row_for(run, res, spec.set, ctl))
        state["dirty"] = True
        state["new"] += 1
        progress.update(res["status"])
        if state["new"] == len(todo):
            progress.close()  # before the cluster shuts down
        now = time.perf_counter()
        if now - state["last"] >= flush_s:
            _write_results(out, rows, meta)
            state["last"], state["dirty"] = now, False
        if stop_after is not None and state["new"] >= stop_after:
            raise KeyboardInterrupt

    options = {"keep": spec.keep, "out": str(out.resolve()), "batch": batch, "threads": threads}
    try:
        run_tasks(plan.base, todo, options=options, workers=workers, scheduler=scheduler,
                  client=client, processes=processes, in_process=in_process,
                  on_result=on_result)  # fmt: skip
    finally:
        progress.close()
        if state["dirty"] or not path.exists():
            _write_results(out, rows, meta)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    outcome = SweepOutcome(out, plan, rows, len(done), len(todo), time.perf_counter() - t0, counts)
    if figures and rows:
        outcome.figures = sweep_figures(out)
    return outcome


def iter_status(rows: Iterable[dict]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return counts
