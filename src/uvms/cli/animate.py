"""``uvms animate RUN_DIR [--out FILE.mp4|FILE.gif] [--fps] [--speed] [--view iso|top|side]``."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

from ..errors import ConfigError
from .console import Progress

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.

HELP = """Animate a run directory written by `uvms run` in 3-D: the vehicle hull as its box,
the arm links as cylinders, joints, thrusters as arrows scaled by the logged thrust (the
vehicle's force X, Y, Z where no thrusters are logged), the end-effector trail and the
desired posture (the logged reference) as a translucent ghost, with a clock and the
end-effector error. Axes are NED, depth increasing downward. The robot is drawn from the
plant's own kinematics, rebuilt from the scenario as run.

Also writes RUN_DIR/posture.png, the analogue of the paper's Fig. 2: the posture at several
instants of the motion, with the end-effector and vehicle paths.

MP4 is encoded by the ffmpeg that the imageio-ffmpeg wheel ships; without it the animation
falls back to a GIF (pillow). Frames are decimated from the logged samples (fps/speed per
simulated second), never the physics."""


def register(subparsers) -> None:
    sp = subparsers.add_parser(
        "animate",
        help="3-D animation (MP4/GIF) of a run, and its posture.png (Fig. 2)",
        description=HELP,
    )
    sp.add_argument("run_dir", metavar="RUN_DIR", help="a directory written by `uvms run`")
    sp.add_argument(
        "--out", metavar="FILE", help="FILE.mp4 or FILE.gif (default RUN_DIR/animation.mp4)"
    )
    sp.add_argument("--fps", type=float, default=15.0, help="video frames per second (default 15)")
    sp.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per video second (default 1 = real time; 2 = twice as fast)",
    )
    sp.add_argument("--view", choices=("iso", "top", "side"), default="iso", help="camera")
    sp.add_argument("--size", default="720x540", metavar="WxH", help="pixels (default 720x540)")
    sp.add_argument("--no-posture", action="store_true", help="skip posture.png")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing animation / posture.png (never the run's own files)",
    )
    sp.add_argument(
        "--no-verify",
        action="store_true",
        help="read files whose sha256 differs from manifest.json (with a warning)",
    )
    sp.set_defaults(func=cmd_animate)


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(
            f"--size must be WIDTHxHEIGHT in pixels, e.g. 720x540; got {text!r}"
        ) from None
    if not (64 <= w <= 4096 and 64 <= h <= 4096):
        raise ConfigError(f"--size {text!r}: width and height must be in 64..4096 pixels")
    return w, h


def animate_run(
    run_dir,
    out=None,
    *,
    fps=15.0,
    speed=1.0,
    view="iso",
    size=(720, 540),
    posture=True,
    progress=None,
    overwrite=True,
    verify=True,
):
    """Animate ``run_dir`` (and write its posture.png); returns the AnimationInfo.

    The one call ``uvms run --animate`` makes after a run. ``overwrite=False`` refuses
    an existing output file; the run's own files are always refused, and its files are
    checked against the manifest's sha256 unless ``verify=False``.
    """
    import sys

    from ..runs.rundir import check_target
    from ..runs.rundir import verify as verify_run
    from ..viz.animate import animate, posture_figure
    from ..viz.rundata import load_run

    def warn(text):
        print(f"warning: {text}", file=sys.stderr)

    verify_run(run_dir, check=verify, warn=warn)
    out = Path(out) if out else Path(run_dir) / "animation.mp4"
    check_target(run_dir, out, overwrite=overwrite)
    if posture:
        check_target(run_dir, Path(run_dir) / "posture.png", overwrite=overwrite,
                     flag="posture.png:")  # fmt: skip
    run = load_run(run_dir)
    info = animate(run, out, fps=fps, speed=speed, view=view, size=size, progress=progress)
    written = [out]
    if posture:
        written.append(posture_figure(run, Path(run_dir) / "posture.png"))
    _record(Path(run_dir), written)
    return info


def _record(run_dir: Path, paths) -> None:
    """List files written into a run directory under ``exports`` in its manifest."""
    from ..runs.rundir import RunDir

    for p in paths:
        p = Path(p)
        if p.resolve().parent == run_dir.resolve() and p.is_file():
            RunDir(run_dir, flag="RUN_DIR").record_export(p.name)


def cmd_animate(args) -> int:
    progress = None
    if not args.quiet:
        bar = Progress("animate")

        def progress(k, n):
            bar(k, n)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        info = animate_run(
            args.run_dir,
            args.out,
            fps=args.fps,
            speed=args.speed,
            view=args.view,
            size=parse_size(args.size),
            posture=not args.no_posture,
            progress=progress,
            overwrite=args.overwrite,
            verify=not args.no_verify,
        )
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    print(
        f"wrote {info.path} ({info.format}, {info.frames} frames at {info.fps:g} fps, "
        f"{info.duration_s:.1f} s) in {info.wall_s:.1f} s"
    )
    if not args.no_posture:
        print(f"wrote {Path(args.run_dir) / 'posture.png'}")
    return 0
