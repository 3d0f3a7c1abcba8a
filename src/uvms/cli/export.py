"""``uvms export RUN_DIR --to csv|parquet|mat``: a run's trajectory for other tools."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.

HELP = "write a run's trajectory as CSV, Parquet, MATLAB .mat or a ROS 2 bag (MCAP)"

DESCRIPTION = (
    "Write the trajectory of a run directory (from its trajectory.parquet, or trajectory.npz "
    "for older runs) as CSV (pandas, polars, spreadsheets: one header row of column names "
    "with units, e.g. t_s, x_m, psi_rad, tau_x_N, thrust_T3_N, volts_q2_V), Parquet (with "
    "the units, DOF order and frame conventions as metadata) or MATLAB .mat (one column "
    "vector per column and a `meta` struct; load with load('trajectory.mat')) or a ROS 2 bag "
    "with MCAP storage (--to mcap: a directory RUN_DIR/rosbag2 with nav_msgs/Odometry, "
    "sensor_msgs/JointState, geometry_msgs/WrenchStamped and PointStamped topics; see "
    "docs/hil.md). The file "
    "goes into the run directory unless --out names another path, and is listed under "
    "'exports' in the run's manifest.json."
)

EPILOG = """examples:
  uvms export runs/paper-sim-20260101-120000 --to csv
  uvms export runs/pool --to mat --out pool.mat
  uvms export runs/paper-sim-20260101-120000 --to mcap   # ros2 bag play .../rosbag2
"""

FORMATS = {"csv": ".csv", "parquet": ".parquet", "mat": ".mat", "mcap": "/"}


def register(subparsers) -> None:
    sp = subparsers.add_parser(
        "export", help=HELP, description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    sp.add_argument("run_dir", metavar="RUN_DIR", help="a directory written by `uvms run`")
    sp.add_argument("--to", required=True, choices=sorted(FORMATS), help="the file format")
    sp.add_argument("--out", metavar="FILE", help="output file (default RUN_DIR/trajectory.EXT)")
    sp.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing output file (never one of the run's own files)",
    )
    sp.add_argument(
        "--no-verify",
        action="store_true",
        help="read files whose sha256 differs from manifest.json (with a warning)",
    )
    sp.set_defaults(func=cmd_export)


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr)


def cmd_export(args) -> int:
    if args.to == "mcap":  # a ROS 2 bag directory (uvms.bag)
        from ..bag import cmd_export_mcap

        return cmd_export_mcap(args)
    from ..runs.rundir import RunDir, RunDirError, check_target, verify
    from ..runs.trajectory import read_run, write_csv, write_mat, write_parquet_columns

    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"RUN_DIR {args.run_dir!r} is not a directory (a `uvms run` --out)")
    ext = FORMATS[args.to]
    target = Path(args.out) if args.out else run_dir / f"trajectory{ext}"
    if target.is_dir():
        raise ConfigError(f"--out {args.out!r} is a directory; give a file name ending in {ext}")
    if not target.parent.is_dir():
        raise ConfigError(
            f"--out {args.out!r}: the directory {str(target.parent)!r} does not exist"
        )
    inside = target.resolve().parent == run_dir.resolve()
    rd = RunDir(run_dir, flag="RUN_DIR")
    if inside:
        rd.lock_existing()
    try:
        verify(run_dir, check=not args.no_verify, warn=_warn)
        same = target.resolve() == (run_dir / "trajectory.parquet").resolve()
        if not (same and target.exists()):
            check_target(run_dir, target, overwrite=args.overwrite)
        cols, meta = read_run(run_dir)
        status = rd.manifest().get("status")
        if status not in (None, "complete"):
            print(
                f"warning: the run's manifest says {status!r}: the trajectory may be incomplete",
                file=sys.stderr,
            )
        if target.resolve() == (run_dir / "trajectory.parquet").resolve() and target.exists():
            print(f"{target} already holds the trajectory (Parquet)")
            return 0
        try:
            if args.to == "csv":
                write_csv(target, cols, meta)
            elif args.to == "parquet":
                write_parquet_columns(target, cols, meta)
            else:
                write_mat(target, cols, meta)
        except OSError as exc:
            raise RunDirError(f"cannot write {str(target)!r} ({exc.strerror or exc})") from None
        if inside:
            rd.record_export(target.name)
    finally:
        rd.release()
    rows = len(cols[0][1]) if cols else 0
    print(f"wrote {target} ({rows} rows, {len(cols)} columns)")
    return 0
