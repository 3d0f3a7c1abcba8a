"""Sweep throughput on dask.distributed: speed-up, scheduling overhead, 1,000 full runs.

Runs ``--runs`` (default 200) short ``paper-sim`` runs (2 s simulated each,
a Monte Carlo over the vehicle mass) through the sweep engine on a
LocalCluster of 1 worker and of 2 workers, then ``--full`` (default 20) full
20 s ``paper-sim`` runs on 2 workers, and prints

* the speed-up of 2 workers over 1 (target >= 1.8x);
* the scheduling overhead: the share of worker time not spent inside runs,
  (workers x wall - sum of run times) / sum of run times (target < 5 %);
* the wall time of 1,000 full paper-sim runs on 2 workers, extrapolated
  from the measured full-run throughput (goal <= 5 min);
* how much of a core each worker's runs got (CPU time / wall time): on a
  shared machine that, not the engine, bounds the speed-up.

Cluster start-up (and the one-off kernel warm-up on each worker) is timed
apart and not counted in the throughput. The machine's load average is
printed with the figures: on a shared machine they are noisy.

    python benchmarks/bench_sweep.py [--runs 200] [--full 20] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import textwrap
import time
from pathlib import Path

SHORT = """
scenario = "paper-sim"
[set]
"simulation.duration" = 2.0
"trajectory.truncate" = true
"analysis.steady_from" = 1.0
"disturbance.onset" = 0.5
[random]
samples = {n}
seed = 0
"plant.vehicle.mass" = {{ scale = [0.9, 1.1] }}
"""

FULL = """
scenario = "paper-sim"
[random]
samples = {n}
seed = 1
"plant.vehicle.mass" = {{ scale = [0.9, 1.1] }}
"""


def measure(body: str, workers: int, tmp: Path, tag: str) -> dict:
    import logging

    from distributed import Client, LocalCluster

    from uvms.studies.sweep.engine import run_sweep

    spec = tmp / f"{tag}.toml"
    spec.write_text(textwrap.dedent(body))
    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR)  # fmt: skip
    client = Client(cluster)
    # warm every worker (imports, numba cache) before the clock starts
    warm = tmp / f"{tag}-warm.toml"
    warm.write_text(textwrap.dedent(SHORT.format(n=2 * workers)))
    run_sweep(warm, tmp / f"{tag}-warm", client=client, quiet=True, figures=False)
    startup = time.perf_counter() - t0
    try:
        out = run_sweep(spec, tmp / tag, client=client, quiet=True, figures=False)
    finally:
        client.close()
        cluster.close()
    busy = sum(r["wall_s"] for r in out.rows)
    cpu = sum(r["cpu_s"] for r in out.rows)
    n_ok = sum(r["status"] == "complete" for r in out.rows)
    if n_ok < len(out.rows):
        bad = next(r for r in out.rows if r["status"] != "complete")
        raise SystemExit(f"{tag}: {len(out.rows) - n_ok} runs not complete: {bad['message']}")
    return {"wall": out.wall_s, "busy": busy, "cpu": cpu, "runs": len(out.rows), "ok": n_ok,
            "startup": startup, "workers": workers,
            "overhead": (workers * out.wall_s - busy) / busy}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=200, help="short runs per measurement")
    p.add_argument("--full", type=int, default=20, help="full paper-sim runs to extrapolate from")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    print(f"# {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")  # fmt: skip
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        one = measure(SHORT.format(n=args.runs), 1, tmp, "one")
        many = measure(SHORT.format(n=args.runs), args.workers, tmp, "many")
        full = measure(FULL.format(n=args.full), args.workers, tmp, "full")
    for name, m in (("1 worker", one), (f"{args.workers} workers", many)):
        print(f"{args.runs} x 2 s paper-sim, {name}: {m['wall']:.1f} s wall "
              f"({m['runs'] / m['wall']:.1f} runs/s, {m['busy'] / m['runs'] * 1e3:.0f} ms per run "
              f"inside the task, {m['ok']} complete), scheduling overhead "
              f"{100 * m['overhead']:.1f} %, cluster start + warm-up "
              f"{m['startup']:.1f} s")  # fmt: skip
    print(
        f"speed-up, {args.workers} workers over 1: {one['wall'] / many['wall']:.2f}x "
        "(target >= 1.8x)"
    )
    # on a shared machine the workers get less than a core each: say how much they got
    for name, m in (("1 worker", one), (f"{args.workers} workers", many)):
        print(f"  {name}: the runs got {m['cpu'] / m['busy']:.0%} of a core while they ran, "
              f"{m['cpu'] / m['runs'] * 1e3:.0f} ms CPU per run")  # fmt: skip
    ideal = (one["cpu"] / one["runs"]) / (many["cpu"] / many["runs"]) * args.workers
    print(f"  speed-up had every worker had a core of its own (from CPU per run): "
          f"{ideal:.2f}x less the scheduling overhead")  # fmt: skip
    per = full["wall"] / full["runs"]
    print(f"{full['runs']} x full paper-sim (20 s) on {args.workers} workers: {full['wall']:.1f} s "
          f"wall, {full['busy'] / full['runs']:.2f} s per run inside the task, overhead "
          f"{100 * full['overhead']:.1f} %")  # fmt: skip
    print(f"1,000 full paper-sim runs on {args.workers} workers, extrapolated: {1000 * per:.0f} s "
          f"= {1000 * per / 60:.1f} min (goal <= 5 min)")  # fmt: skip
    print(f"# load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
