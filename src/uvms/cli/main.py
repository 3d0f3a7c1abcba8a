"""The ``uvms`` command: the parser over every verb module, and the exit codes.

Each verb is a module of this package with ``register(subparsers)``, listed in
:data:`VERBS`. They keep their heavy imports inside their ``cmd_*`` functions:
every ``uvms`` start imports all of them to build the parser.

Exit codes: 0 success, 1 the run failed (diverged), 2 bad input (a clear
message, no traceback), 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import warnings

from .._version import __version__
from ..errors import UVMSError
from . import animate, compare, export, hil, model, report, run, show, stability, sweep, tune
from . import list as list_verb

#: The verbs in the order ``uvms --help`` lists them.
VERBS = (list_verb, show, animate, compare, export, hil, model, report, run, stability, sweep, tune)

EPILOG = """examples:
  uvms list
  uvms run paper-sim                     # the paper's 9-DOF simulation study
  uvms run paper-sim --out runs/mine --set controller.T=0.002
  uvms show paper-sim --toml > s.toml && uvms run s.toml
"""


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
    for verb in VERBS:
        verb.register(sub)
    return p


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
    warnings.showwarning = _one_line_warning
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
