"""``uvms run SCENARIO [--out DIR] [--set KEY=VALUE ...]``: one scenario into a run directory."""

from __future__ import annotations

import sys

from .console import Progress, notify, tracking_table
from .options import add_run_options

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.

HELP = "run a scenario and write metrics, trajectory and figures"

DESCRIPTION = (
    "Run a built-in scenario or a scenario file. Writes metrics.json, trajectory.npz, "
    "trajectory.parquet (one row per logged step, columns named with units), "
    "tracking/errors/effort figures and manifest.json (status and every file's sha256) into "
    "the output directory, and prints a table of tracking errors. A non-empty directory is "
    "refused unless --overwrite; a directory another run is writing is refused (lock file). "
    "Ctrl-C saves the trajectory computed so far, marked incomplete."
)


def register(subparsers) -> None:
    sp = subparsers.add_parser("run", help=HELP, description=DESCRIPTION)
    add_run_options(sp, default_out="runs/NAME-TIMESTAMP", strict=True)
    sp.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sp.add_argument(
        "--animate", action="store_true",
        help="also write animation.mp4 and posture.png (as `uvms animate DIR`)",
    )  # fmt: skip
    sp.add_argument(
        "--rerun", metavar="FILE.rrd",
        help="also write a Rerun recording of the run (needs pip install 'uvms[rerun]')",
    )  # fmt: skip
    sp.set_defaults(func=cmd_run)


def cmd_run(args) -> int:
    from ..runs.run import run_scenario

    progress = None if args.quiet else Progress(f"{args.scenario}")
    out = run_scenario(
        args.scenario, args.out, args.set, strict=args.strict, progress=progress,
        figures=not args.no_figures, overwrite=args.overwrite, notify=notify,
    )  # fmt: skip
    for w in out.warnings:
        print(f"warning: {w}", file=sys.stderr)
    m = out.metrics
    print(tracking_table(m))
    for extra in m.get("printed_tables", []):
        print(extra)
    for line in m.get("fault_lines", []):
        print(line)
    rate = m["steps_per_s"] or 0.0
    print(f"simulation loop: {m['sim_wall_s']:.2f} s ({rate:,.0f} steps/s)")
    print(f"success: {m['success']} ({m['message']})")
    status = "interrupted" if out.result.info.get("interrupted") else "failed"
    note = "" if m["success"] else f" (not a complete result: manifest status {status!r})"
    print(f"results in {out.out_dir}/{note}")
    if args.animate and out.result.steps > 1:
        from .animate import animate_run

        print(f"animation: {animate_run(out.out_dir).path}")
    if args.rerun and out.result.steps > 1:
        from ..viz.rerun_export import write_rrd
        from ..viz.rundata import load_run

        print(f"rerun recording: {write_rrd(load_run(out.out_dir), args.rerun)}")
    if out.result.info.get("interrupted"):
        return 130
    return 0 if m["success"] else 1
