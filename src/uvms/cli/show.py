"""``uvms show SCENARIO [--toml]``: describe a built-in scenario or print its file."""

from __future__ import annotations

import sys

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.


def register(subparsers) -> None:
    sp = subparsers.add_parser(
        "show",
        help="describe a built-in scenario, or print it as TOML",
        description="Describe a built-in scenario (controller, T, duration), or with --toml "
        "print its complete, commented file to edit and run with `uvms run FILE`.",
    )
    sp.add_argument("scenario", help="a built-in scenario name (see `uvms list`)")
    sp.add_argument("--toml", action="store_true", help="print the complete, commented file")
    sp.set_defaults(func=cmd_show)


def cmd_show(args) -> int:
    from ..scenarios.loader import builtin_text, load_scenario

    if args.toml:
        sys.stdout.write(builtin_text(args.scenario))
    else:
        s = load_scenario(args.scenario)
        print(f"{s.name}: {s.description}")
        print(f"controller: {s.controller.kind}, T = {s.controller.T} s")
        print(f"duration: {s.simulation.duration} s, integrator {s.simulation.integrator}")
        print("(use --toml for the complete, editable file)")
    return 0
