"""``uvms hil controller|plant``: the scenario's controller in real time against a plant
in another process over UDP (hardware-in-the-loop), and the plant server for it."""

from __future__ import annotations

import argparse
import sys

from . import ardusub
from .options import add_run_options

HELP = "hardware-in-the-loop: a controller or a plant server over UDP, or ArduSub's SITL physics"

DESCRIPTION = (
    "Run a scenario split in two processes that talk UDP (the wire protocol is in "
    "docs/hil.md). `uvms hil plant SCENARIO --listen udp://HOST:PORT --lockstep` serves the "
    "scenario's plant, disturbance and sensing; `uvms hil controller SCENARIO --plant "
    "udp://HOST:PORT` runs its controller and actuation chain at the period T with absolute "
    "deadlines. Lock-step reproduces `uvms run` of the same scenario; --realtime paces the "
    "plant with the wall clock. Both write run directories (manifest, trajectory.parquet, "
    "metrics.json; timing.parquet on the controller side) that `uvms report` and `uvms "
    "export` read."
)

EPILOG = """examples:
  uvms hil plant paper-sim --listen udp://127.0.0.1:9870 --lockstep --out runs/plant &
  uvms hil controller paper-sim --plant udp://127.0.0.1:9870 --out runs/ctrl
  uvms hil plant paper-sim --listen udp://127.0.0.1:9870 --realtime &
  uvms hil controller paper-sim --plant udp://127.0.0.1:9870 --cpu 1 --realtime
"""


def _common(sp) -> None:
    add_run_options(sp, default_out="runs/NAME-hil-...", quiet_help="only the final summary",
                    seed=True, strict=True)  # fmt: skip
    sp.add_argument(
        "--timeout",
        type=float,
        default=0.1,
        metavar="S",
        help="seconds without a datagram from the peer before it counts as gone (default 0.1)",
    )


def register(subparsers) -> None:
    sp = subparsers.add_parser(
        "hil",
        help=HELP,
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = sp.add_subparsers(dest="hil_command", metavar="SUBCOMMAND")
    c = sub.add_parser(
        "controller",
        help="run the scenario's controller against a plant over UDP",
        description="Run the scenario's controller and actuation chain at its period T "
        "against the plant server at --plant; every step's timing goes to timing.parquet, a "
        "summary (p50/p99/max, misses) to metrics.json and the screen.",
    )
    _common(c)
    c.add_argument("--plant", required=True, metavar="udp://HOST:PORT", help="the plant server")
    c.add_argument(
        "--connect-timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="seconds to wait for the plant's hello (default 60: a first start compiles kernels)",
    )
    c.add_argument("--cpu", type=int, metavar="N", help="pin the controller to CPU N")
    c.add_argument(
        "--realtime",
        action="store_true",
        help="SCHED_FIFO priority when permitted (a message, and normal priority, when not)",
    )
    c.set_defaults(func=cmd_controller)
    p = sub.add_parser(
        "plant",
        help="serve the scenario's plant and sensing over UDP",
        description="Serve the scenario's plant, disturbance and sensing on --listen. "
        "--lockstep advances one control period per command (deterministic); --realtime "
        "advances with the wall clock and holds the last command when one is late. No "
        "command for --timeout zeroes the actuators, saves the run as failed and waits for a "
        "new controller.",
    )
    _common(p)
    p.add_argument("--listen", required=True, metavar="udp://HOST:PORT", help="where to listen")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="one period per command (default)")
    mode.add_argument("--realtime", action="store_true", help="advance with the wall clock")
    p.add_argument("--cpu", type=int, metavar="N", help="pin the plant server to CPU N")
    p.add_argument(
        "--fifo", action="store_true",
        help="SCHED_FIFO priority when permitted (a message, and normal priority, when not)",
    )  # fmt: skip
    p.set_defaults(func=cmd_plant)
    ardusub.register(sub)  # `uvms hil ardusub`: ArduSub's SITL physics (cli/ardusub.py)
    sp.set_defaults(func=lambda args: _no_sub(sp))


def _no_sub(sp) -> int:
    sp.print_help()
    return 2


def _say(quiet: bool):
    def say(text: str) -> None:
        if not quiet or text.startswith(
            ("plant: the controller went silent", "--realtime", "--fifo")
        ):
            print(text, flush=True)

    return say


def _prepare(args, role: str):
    """(setup, text, data, warnings) of the scenario, checked before any socket opens."""
    import warnings

    from ..errors import ConfigError
    from ..runs.run import check_memory
    from ..scenarios.loader import build, load_scenario_text

    if not (args.timeout > 0):
        raise ConfigError(f"--timeout {args.timeout!r}: give a positive number of seconds")
    overrides = list(args.set)
    if args.seed is not None:
        overrides.append(f"simulation.seed={args.seed}")
    text, data, scenario = load_scenario_text(args.scenario, overrides)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        setup = build(scenario, strict=args.strict)
    check_memory(setup)
    if overrides:
        from ..runs.run import _dump_overrides

        text = _dump_overrides(text, overrides)
    return setup, text, data, overrides, [str(w.message) for w in caught]


def _warm_up(setup, say) -> None:
    """Compile the stages' kernels before the clock matters (numba caches them on disk)."""
    import threading

    from ..scenarios.loader import run_setup

    timer = threading.Timer(2.0, say, ["compiling kernels (first run only, about 10 s)"])
    timer.daemon = True
    timer.start()
    try:
        run_setup(setup, duration=2 * setup.controller.T, loop="python")
    finally:
        timer.cancel()


def _rundir(args, setup, text, data, overrides, kind: str):
    from pathlib import Path

    from ..io import atomic_write_text
    from ..runs.run import _manifest_meta, default_out_dir
    from ..runs.rundir import RunDir

    name = setup.scenario.name
    out = Path(args.out) if args.out else default_out_dir(f"{name}-hil-{kind}")
    meta = _manifest_meta(
        text, setup.scenario, {"overrides": overrides, "scenario_resolved": data, "hil": kind}
    )
    meta["kind"] = f"hil-{kind}"
    rd = RunDir(out, overwrite=args.overwrite, meta=meta)
    rd.open()
    atomic_write_text(out / "scenario.toml", text)
    return rd


def _exit(status: str) -> int:
    return {"complete": 0, "interrupted": 130}.get(status, 1)


def cmd_controller(args) -> int:
    from ..hil.record import write_run_dir
    from ..hil.runtime import ControllerRuntime, summary_lines
    from ..hil.transport import UdpTransport
    from .console import tracking_table

    say = _say(args.quiet)
    if not (args.connect_timeout > 0):
        from ..errors import ConfigError

        raise ConfigError(f"--connect-timeout {args.connect_timeout!r}: give seconds > 0")
    setup, text, data, overrides, warn = _prepare(args, "controller")
    tr = UdpTransport.connect(args.plant, "--plant")
    _warm_up(setup, say)
    rt = ControllerRuntime(
        setup,
        tr,
        timeout=args.timeout,
        connect_timeout=args.connect_timeout,
        cpu=args.cpu,
        realtime=args.realtime,
        say=say,
        progress=None if args.quiet else (lambda k, n: say(f"controller: step {k} of {n}")),
    )
    rd = _rundir(args, setup, text, data, overrides, "controller")
    with rd:
        say(f"controller: run directory {rd.path}")
        run = rt.run()
        metrics = write_run_dir(setup, rd, run, warn)
    for w in warn:
        print(f"warning: {w}", file=sys.stderr)
    if run.result.steps and run.result.zeta.size and run.result.steps > 0:
        print(tracking_table(metrics))
    for line in summary_lines(run.summary):
        print(line)
    print(f"status: {run.status} ({run.message})")
    print(f"results in {rd.path}/", flush=True)
    return _exit(run.status)


def cmd_plant(args) -> int:
    from ..hil.plant import PlantServer
    from ..hil.record import write_run_dir
    from ..hil.transport import UdpTransport

    say = _say(args.quiet)
    setup, text, data, overrides, warn = _prepare(args, "plant")
    tr = UdpTransport.listen(args.listen, "--listen")
    _warm_up(setup, say)
    mode = "realtime" if args.realtime else "lockstep"
    server = PlantServer(setup, tr, mode=mode, timeout=args.timeout, say=say)
    from ..hil.common import pin_and_prioritise

    pin_and_prioritise(args.cpu, args.fifo, say, "--fifo")
    rd = _rundir(args, setup, text, data, overrides, "plant")

    def saved(run):
        write_run_dir(setup, rd, run, warn)
        s = run.summary
        print(
            f"plant: saved {run.status} run ({s.get('steps', 0)} steps, "
            f"{s.get('late_commands', 0)} late commands) in {rd.path}/",
            flush=True,
        )

    with rd:
        say(f"plant: run directory {rd.path}")
        run = server.serve(saved)
    print(f"status: {run.status} ({run.message})", flush=True)
    return _exit(run.status)
