"""``uvms sweep SPEC.toml [--out DIR] [--workers N | --scheduler ADDRESS]``; ``show``, ``plot``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.

HELP = """Run many variants of one scenario on dask.distributed and collect one row per run in
DIR/results.parquet (loads directly in pandas or polars): the varied values, the seed, every
metric of metrics.json (per-DOF values as their own columns), status, message, wall time and
worker. A sweep file names a base scenario and holds [set] (fixed overrides), [grid] (a full
factorial), [random] (samples = N and distributions: { normal = [mean, std] },
{ uniform = [lo, hi] }, { lognormal = [mu, sigma] }, { scale = [lo, hi] } x the base value),
seeds = N or a list, and keep = "metrics" | "trajectories". Keys are the scenario's dotted keys
with indices, quoted: "controller.K_P[0]", "plant.vehicle.mass".

A rerun into the same DIR resumes (skips finished runs); a changed sweep file is refused.
A run that diverges or gets an invalid value is a row with its status, never a stop.
See docs/sweeps.md."""

EPILOG = """examples:
  uvms sweep docs/studies/sample-time.toml --out runs/sample-time
  uvms sweep my.toml --workers 2
  uvms sweep my.toml --scheduler tcp://10.0.0.5:8786     # an existing Dask cluster
  uvms sweep show runs/sample-time                        # the summary table
  uvms sweep plot runs/sample-time                        # (re)draw the figures
"""


def register(subparsers) -> None:
    sp = subparsers.add_parser(
        "sweep",
        help="run a sweep file (grid, Monte Carlo, seeds) on Dask into a Parquet table",
        description=HELP,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sp.add_argument("spec", metavar="SPEC.toml|show|plot",
                    help="a sweep file, or `show DIR` / `plot DIR`")  # fmt: skip
    sp.add_argument("dir", nargs="?", metavar="DIR", help="with show / plot: the sweep directory")
    sp.add_argument("--out", metavar="DIR", help="output directory (default runs/sweep-NAME)")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: one per core)")  # fmt: skip
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="join an existing Dask cluster, e.g. tcp://host:8786")  # fmt: skip
    sp.add_argument(
        "--max-runs",
        type=int,
        metavar="N",
        help="run a sweep of more than 10,000 runs (up to N); see docs/sweeps.md",
    )
    sp.add_argument(
        "--no-verify",
        action="store_true",
        help="resume from a results.parquet whose sha256 differs from sweep.json",
    )
    sp.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.add_argument(
        "--metrics", metavar="LIST",
        help="with show: comma-separated columns (default: the sweep's metrics)",
    )  # fmt: skip
    sp.add_argument("--markdown", action="store_true", help="with show: a Markdown table")
    sp.set_defaults(func=cmd_sweep)


def _dir(args, verb: str):
    if not args.dir:
        raise ConfigError(f"uvms sweep {verb} needs the sweep directory: uvms sweep {verb} DIR")
    d = Path(args.dir)
    if not (d / "results.parquet").is_file() or not (d / "sweep.json").is_file():
        raise ConfigError(
            f"{d} is not a sweep directory (no results.parquet and sweep.json); run "
            "`uvms sweep SPEC.toml --out DIR` first"
        )
    return d


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr)


def cmd_sweep(args) -> int:
    if args.spec == "show":
        from ..studies.sweep.figures import format_summary

        d = _dir(args, "show")
        metrics = [m.strip() for m in args.metrics.split(",")] if args.metrics else None
        print(format_summary(d, metrics, markdown=args.markdown))
        return 0
    if args.spec == "plot":
        from ..studies.sweep.figures import sweep_figures

        for p in sweep_figures(_dir(args, "plot")):
            print(p)
        return 0
    if args.dir:
        raise ConfigError(f"unexpected argument {args.dir!r}; the output directory is --out DIR")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if args.max_runs is not None and args.max_runs < 1:
        raise ConfigError(f"--max-runs must be >= 1, got {args.max_runs}")
    from ..studies.sweep.engine import run_sweep

    def on_plan(plan, n_done):
        for w in plan.warnings:
            print(f"warning: {w}", file=sys.stderr)
        if not args.quiet:
            where = args.scheduler or f"{args.workers or 'one per core'} local worker(s)"
            print(f"{len(plan.runs)} runs ({n_done} already in the table) on {where}",
                  file=sys.stderr)  # fmt: skip

    try:
        res = run_sweep(args.spec, args.out, workers=args.workers, scheduler=args.scheduler,
                        quiet=args.quiet, figures=not args.no_figures, on_plan=on_plan,
                        max_runs=args.max_runs, warn=_warn,
                        verify=not args.no_verify)  # fmt: skip
    except KeyboardInterrupt:
        print("uvms: sweep interrupted; finished runs are in the table, rerun the same command "
              "to resume", file=sys.stderr)  # fmt: skip
        return 130
    from ..studies.sweep.figures import format_summary

    print(format_summary(res.out))
    c = res.counts
    print(f"{res.ran} run(s) this time, {res.skipped} already in the table; "
          f"{res.wall_s:.1f} s; results in {res.out}/results.parquet")  # fmt: skip
    return 0 if c.get("error", 0) == 0 else 1
