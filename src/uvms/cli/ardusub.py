"""``uvms hil ardusub SCENARIO``: uvms as ArduSub's SITL physics (issue 18).

Exposes ``register(hil_subparsers)`` (adds the ``ardusub`` subcommand to a ``uvms hil``
verb) and ``main(args)``. The protocol and the physics are in :mod:`uvms.hil.ardusub`;
how to start ArduSub against it: docs/ardusub.md.
"""

from __future__ import annotations

import sys

from .options import add_run_options

HELP = "be ArduSub's SITL physics (ArduPilot JSON interface, UDP)"
DESCRIPTION = (
    "Listen for ArduPilot's JSON SITL servo packets (start ArduSub with sim_vehicle.py -v "
    "ArduSub --model JSON:127.0.0.1, see docs/ardusub.md), step the scenario's plant with the "
    "PWMs through its thrusters' curves and dynamics, and answer with the vehicle state. The "
    "arm follows the scenario's joint trajectory under the scenario's controller. The flight "
    "is written as a run directory (trajectory.parquet with the PWMs; uvms report works)."
)


def register(hil_subparsers) -> None:
    sp = hil_subparsers.add_parser("ardusub", help=HELP, description=DESCRIPTION)
    add_run_options(sp, default_out="runs/NAME-ardusub-TIME", quiet_help="no status lines",
                    seed=True, scenario_help="built-in name (e.g. bluerov2-alpha5-pwm) or a "
                    ".toml path")  # fmt: skip
    sp.add_argument("--port", type=int, default=9002, help="UDP port to listen on (default 9002)")
    sp.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    sp.add_argument(
        "--max-frames", type=int, default=None, metavar="N",
        help="stop after N new frames (default: until Ctrl-C)",
    )  # fmt: skip
    sp.add_argument(
        "--idle-timeout", type=float, default=None, metavar="S",
        help="stop S seconds after the last packet (default: never)",
    )  # fmt: skip
    sp.set_defaults(func=main)


def main(args) -> int:
    from ..errors import ConfigError
    from ..hil.ardusub import fly

    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port {args.port}: a UDP port is 0..65535 (ArduPilot uses 9002)")
    overrides = list(args.set)
    if args.seed is not None:
        overrides.append(f"simulation.seed={args.seed}")

    def say(text: str) -> None:
        if not args.quiet or text.startswith("listening"):
            print(text, flush=True)

    out = fly(
        args.scenario, args.out, overrides, host=args.host, port=args.port,
        overwrite=args.overwrite, max_frames=args.max_frames, idle_timeout=args.idle_timeout,
        say=say,
    )  # fmt: skip
    for w in out.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return 0
