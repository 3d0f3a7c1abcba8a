"""``uvms list [--gains]``: the built-in scenarios, or the tuned gain sets."""

from __future__ import annotations

import sys

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.


def register(subparsers) -> None:
    sp = subparsers.add_parser(
        "list", help="name the built-in scenarios (or, with --gains, the tuned gain sets)",
        description="Name the built-in scenarios, or with --gains the tuned gain sets that "
        "`uvms compare` uses (uvms/scenarios/gains/).",
    )  # fmt: skip
    sp.add_argument("--gains", action="store_true", help="list the tuned gain sets instead")
    sp.set_defaults(func=cmd_list)


def cmd_list(args) -> int:
    # names and descriptions without the loader (which imports numba and Pinocchio)
    from ..scenarios.gain_sets import builtin_names, description, gain_set_names

    if args.gains:
        for name in gain_set_names():
            print(f"{name:<20} {description(name, gains=True)}")
        print("(use a name with `uvms compare --controllers`, or `uvms run NAME`; "
              "uvms tune regenerates them)", file=sys.stderr)  # fmt: skip
        return 0
    for name in builtin_names():
        print(f"{name:<20} {description(name)}")
    print("(the tuned gain sets for `uvms compare`: uvms list --gains)", file=sys.stderr)
    return 0
