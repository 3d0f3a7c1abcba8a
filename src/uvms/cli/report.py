"""``uvms report RUN_DIR|SWEEP_DIR [--out FILE.html]``."""

from __future__ import annotations

import sys
import time
from pathlib import Path

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.

HELP = """Write RUN_DIR/report.html: one self-contained file (every script inline, no network
needed to open it) with the scenario as run, the manifest, the metrics table over the steady
window, the paper's Tables 2-3 beside ours where the run has them (pool-experiment),
interactive time series (zoom, pan, toggle DOFs; desired and actual overlaid; effort with its
limits) and an interactive 3-D view of the robot with a time slider, play/pause, the desired
posture as a ghost and the end-effector trail.

For a sweep directory (DIR/results.parquet) it writes the results table and, per varied key,
the end-effector errors against that key."""


def register(subparsers) -> None:
    sp = subparsers.add_parser(
        "report",
        help="self-contained HTML report of a run (or sweep) directory",
        description=HELP,
    )
    sp.add_argument("directory", metavar="RUN_DIR", help="a `uvms run` (or sweep) directory")
    sp.add_argument("--out", metavar="FILE.html", help="default RUN_DIR/report.html")
    sp.add_argument(
        "--no-verify",
        action="store_true",
        help="read files whose sha256 differs from manifest.json (with a warning)",
    )
    sp.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from ..runs.rundir import MANIFEST, check_target, verify
    from ..viz.report import write_report

    def warn(text):
        print(f"warning: {text}", file=sys.stderr)

    t0 = time.perf_counter()
    verify(args.directory, check=not args.no_verify, warn=warn)
    target = Path(args.out) if args.out else Path(args.directory) / "report.html"
    if (Path(args.directory) / MANIFEST).is_file():  # a run's own files are never replaced
        check_target(args.directory, target, overwrite=True)
    path = write_report(args.directory, args.out)
    if (Path(args.directory) / "manifest.json").is_file():
        from .animate import _record

        _record(Path(args.directory), [path])
    size = path.stat().st_size / 1e6
    print(f"wrote {path} ({size:.1f} MB) in {time.perf_counter() - t0:.1f} s")
    return 0
