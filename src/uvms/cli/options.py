"""The options every verb that runs a scenario into a run directory shares.

``SCENARIO``, ``--out``, ``--set``, ``--seed``, ``--strict``, ``--quiet`` and
``--overwrite`` mean the same in ``uvms run``, ``compare``, ``stability``, ``hil``
and ``hil ardusub``; they are declared here once, so their names and help stay alike.
"""

from __future__ import annotations

SCENARIO_HELP = "built-in name (see `uvms list`) or path to a .toml file"
SET_HELP = "override a scenario value, TOML syntax, repeatable: --set controller.T=0.002"


def add_run_options(
    sp,
    *,
    default_out: str,
    quiet_help: str = "no progress bar",
    seed: bool = False,
    strict: bool = False,
    scenario_help: str = SCENARIO_HELP,
) -> None:
    """Add ``SCENARIO --out DIR --set KEY=VALUE [--seed N] [--strict] --quiet --overwrite``.

    ``default_out`` names the default run directory in ``--out``'s help (e.g.
    ``runs/NAME-TIMESTAMP``); ``seed`` and ``strict`` add those two options.
    """
    sp.add_argument("scenario", help=scenario_help)
    sp.add_argument("--out", metavar="DIR", help=f"output directory (default {default_out})")
    sp.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=SET_HELP)
    if seed:
        sp.add_argument("--seed", type=int, default=None,
                        help="the run's seed (as --set simulation.seed=N)")  # fmt: skip
    if strict:
        sp.add_argument("--strict", action="store_true", help="make Eq. (22) violations errors")
    sp.add_argument("--quiet", action="store_true", help=quiet_help)
    sp.add_argument(
        "--overwrite", action="store_true",
        help="replace the contents of a non-empty run directory given by --out",
    )  # fmt: skip
