"""``uvms hil``: hardware and autopilot in the loop (minimal verb of the rov branch; the
hil issue's own verb replaces it and calls :func:`uvms.cli.ardusub.register`)."""

from __future__ import annotations

from . import ardusub

HELP = "hardware / autopilot in the loop (ardusub: be ArduSub's SITL physics)"


def register(subparsers) -> None:
    sp = subparsers.add_parser("hil", help=HELP, description=HELP)
    sub = sp.add_subparsers(dest="hil_command", metavar="KIND")
    ardusub.register(sub)
    sp.set_defaults(func=lambda args: (sp.print_help(), 2)[1])
