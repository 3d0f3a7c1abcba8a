"""The ``uvms`` command line: list, show and run scenarios.

Exit codes: 0 success, 1 the run failed (diverged), 2 bad input (a clear
message, no traceback), 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import time

from . import __version__
from .errors import UVMSError

EPILOG = """examples:
  uvms list
  uvms run paper-sim                     # the paper's 9-DOF simulation study
  uvms run paper-sim --out runs/mine --set controller.T=0.002
  uvms show paper-sim --toml > s.toml && uvms run s.toml
"""


class Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, label: str, stream=None):
        self.label = label
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.tty = self.stream.isatty()
        self._last = -1

    def __call__(self, k: int, n: int) -> None:
        pct = int(100 * k / max(n, 1))
        if pct == self._last or (not self.tty and pct not in (0, 100) and pct % 25):
            return
        self._last = pct
        bar = "#" * (pct // 4) + "." * (25 - pct // 4)
        el = time.perf_counter() - self.t0
        end = "\n" if (k >= n or not self.tty) else ""
        self.stream.write(f"\r{self.label} [{bar}] {pct:3d}% {k}/{n} steps {el:5.1f}s{end}")
        self.stream.flush()


def _fmt_table(metrics: dict) -> str:
    names = metrics["dof_names"]
    ctrl = metrics.get("controlled") or [True] * len(names)
    window = metrics.get("window") or f"t >= {metrics['steady_from_s']:g} s"
    lines = [
        f"tracking error over {window}",
        f"{'DOF':>6} {'RMS':>12} {'max':>12}",
    ]
    for i, nm in enumerate(names):
        ang = metrics["units"][i] == "rad"
        sc, unit = (57.29577951308232, "deg") if ang else (1.0, "m")
        note = "" if ctrl[i] else "   (not controlled: drift)"
        lines.append(
            f"{nm:>6} {metrics['rms'][i] * sc:>9.4f} {unit:<3}{metrics['max'][i] * sc:>9.4f} "
            f"{unit}{note}"
        )
    note = "   (end-effector position error norm)"
    if "table3" in metrics:
        note = "   (norm, with the vehicle's true x, y drift; Table 3's e_p is below)"
    lines.append(f"{'e_p':>6} {metrics['ee_rms_m']:>9.4f} m  {metrics['ee_max_m']:>9.4f} m{note}")
    return "\n".join(lines)


def cmd_list(args) -> int:
    from .scenarios.loader import builtin_names, load_scenario

    if args.gains:
        from .tuning import gain_names, gain_path

        for name in gain_names():
            print(f"{name:<20} {load_scenario(gain_path(name)).description}")
        print("(use a name with `uvms compare --controllers`, or `uvms run NAME`; "
              "python -m uvms.tuning regenerates them)", file=sys.stderr)  # fmt: skip
        return 0
    for name in builtin_names():
        print(f"{name:<20} {load_scenario(name).description}")
    print("(the tuned gain sets for `uvms compare`: uvms list --gains)", file=sys.stderr)
    return 0


def cmd_show(args) -> int:
    from .scenarios.loader import builtin_text, load_scenario

    if args.toml:
        sys.stdout.write(builtin_text(args.scenario))
    else:
        s = load_scenario(args.scenario)
        print(f"{s.name}: {s.description}")
        print(f"controller: {s.controller.kind}, T = {s.controller.T} s")
        print(f"duration: {s.simulation.duration} s, integrator {s.simulation.integrator}")
        print("(use --toml for the complete, editable file)")
    return 0


def notify(text: str) -> None:
    """A status line for the user on stderr, on a line of its own."""
    sys.stderr.write(("\n" if sys.stderr.isatty() else "") + text + "\n")
    sys.stderr.flush()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="uvms",
        description="Simulate and control an underwater vehicle-manipulator system (UVMS) with "
        'the discrete time-delay estimation (DTDE) controller of "Trajectory Tracking Control of '
        'Underwater Vehicle-Manipulator System Using Discrete Time Delay Estimation", IEEE Access '
        "5 (2017).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"uvms {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sp = sub.add_parser(
        "list", help="name the built-in scenarios (or, with --gains, the tuned gain sets)",
        description="Name the built-in scenarios, or with --gains the tuned gain sets that "
        "`uvms compare` uses (uvms/scenarios/gains/).",
    )  # fmt: skip
    sp.add_argument("--gains", action="store_true", help="list the tuned gain sets instead")
    sp.set_defaults(func=cmd_list)
    sp = sub.add_parser(
        "show",
        help="describe a built-in scenario, or print it as TOML",
        description="Describe a built-in scenario (controller, T, duration), or with --toml "
        "print its complete, commented file to edit and run with `uvms run FILE`.",
    )
    sp.add_argument("scenario", help="a built-in scenario name (see `uvms list`)")
    sp.add_argument("--toml", action="store_true", help="print the complete, commented file")
    sp.set_defaults(func=cmd_show)
    for register in _EXTRA_COMMANDS:
        register(sub)
    return p


# Subcommands in uvms/commands/ (run, compare, export, stability) add a ``register(subparsers)``.
_EXTRA_COMMANDS: list = []


def _load_extra_commands() -> None:
    import importlib
    import pkgutil

    from . import commands

    for mod in pkgutil.iter_modules(commands.__path__):
        m = importlib.import_module(f"{commands.__name__}.{mod.name}")
        if hasattr(m, "register") and m.register not in _EXTRA_COMMANDS:
            _EXTRA_COMMANDS.append(m.register)


@contextlib.contextmanager
def _terminate_as_interrupt():
    """SIGTERM (``kill``, ``timeout``, batch schedulers) ends a run like Ctrl-C: the
    trajectory so far is saved and the manifest says ``interrupted``, never ``running``."""

    def handler(signum, frame):
        raise KeyboardInterrupt("terminated (SIGTERM)")

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """A Python warning as one ``warning:`` line on stderr (no source file and line)."""
    (file or sys.stderr).write(f"warning: {message}\n")


def main(argv: list[str] | None = None) -> int:
    import warnings

    warnings.showwarning = _one_line_warning
    _load_extra_commands()
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with _terminate_as_interrupt():
            return args.func(args)
    except UVMSError as exc:
        print(f"uvms: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print(
            "uvms: error: out of memory; log fewer steps (--set output.every=10) or shorten "
            "simulation.duration",
            file=sys.stderr,
        )
        return 2
    except BrokenPipeError:  # `uvms list | head`: the reader left; nothing more to say
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        # the environment refused (disk full, permissions): name the file and the reason
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"uvms: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("uvms: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
