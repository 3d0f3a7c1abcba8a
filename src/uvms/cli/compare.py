"""``uvms compare SCENARIO --controllers dtde,tdc,pid,ctc [--seeds N] [--out DIR]``."""

from __future__ import annotations

import sys
from pathlib import Path

from .._version import __version__
from ..errors import ConfigError
from .options import add_run_options

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.

HELP = """Run several controllers on the identical scenario (plant, reference, disturbance,
actuation, sensing, noise seed) and print a table of RMS / max error per DOF, end-effector
RMS / max, control effort RMS, control total variation sum |tau(k) - tau(k-1)| and the
fraction of time saturated. Writes comparison.json and overlay figures of error and effort.

controllers: dtde (the paper's gains), dtde-tuned, tdc, tde, pid, ctc, smc (gains from the
one tuning procedure for this run's sensing: tuned-<kind>-clean with perfect sensing,
tuned-<kind> with noise; force one with -clean / -robust, e.g. tdc-robust), ctc+30 / ctc-15
(ctc with every model factor x 1.30 / 0.85), or a scenario name / .toml file whose
[controller] to use."""


def register(subparsers) -> None:
    sp = subparsers.add_parser(
        "compare",
        help="run controllers side by side on one scenario and tabulate the results",
        description=HELP,
    )
    add_run_options(sp, default_out="runs/compare-NAME-TIME", quiet_help="no progress output")
    sp.add_argument(
        "--controllers", default="dtde,tdc,pid,ctc", metavar="LIST",
        help="comma-separated controllers (default dtde,tdc,pid,ctc)",
    )  # fmt: skip
    sp.add_argument(
        "--seeds", type=int, default=1, metavar="N",
        help="runs per controller, seeds s0..s0+N-1; report mean and spread (default 1)",
    )  # fmt: skip
    sp.add_argument(
        "--noise",
        type=float,
        default=None,
        metavar="SCALE",
        help="pool-sensor noise on all nine DOFs at SCALE x the pool accuracy, velocities "
        "estimated from the noisy positions (default: the scenario's own sensing)",
    )
    sp.add_argument(
        "--velocity-cutoff", metavar="HZ[,HZ]", default=None,
        help="with --noise: velocity-estimate cutoffs, 1, 2 (vehicle,joints) or 9 numbers "
        "(default 1 Hz vehicle, 5 Hz joints: the pool sensor module's)",
    )  # fmt: skip
    g = sp.add_mutually_exclusive_group()
    g.add_argument(
        "--workers", type=int, metavar="N",
        help="run the (controller, seed) runs on N local worker processes (default: one per "
        "core; 1: one after another in this process)",
    )  # fmt: skip
    g.add_argument(
        "--scheduler", metavar="ADDRESS", help="run them on an existing Dask cluster instead"
    )
    sp.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sp.set_defaults(func=cmd_compare)


def _open_out(args):
    """The run directory (see :mod:`uvms.runs.rundir`), opened before any simulation runs."""
    from ..runs.rundir import RunDir, default_dir
    from ..scenarios.loader import load_scenario

    name = load_scenario(args.scenario, args.set).name
    out = Path(args.out) if args.out else default_dir(f"compare-{name}")
    arguments = {k: v for k, v in vars(args).items() if k not in ("func", "command")}
    meta = {"kind": "compare", "scenario_name": name, "arguments": arguments,
            "uvms_version": __version__}  # fmt: skip
    return RunDir(out, overwrite=args.overwrite, meta=meta).open()


def cmd_compare(args) -> int:
    from ..studies.compare import format_table, run_comparison, write_comparison

    if args.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {args.seeds}")
    if args.noise is not None and not args.noise >= 0:
        raise ConfigError(f"--noise must be >= 0, got {args.noise}")
    progress = None
    if not args.quiet:
        from tqdm import tqdm

        bars: dict = {}

        def progress(label, k, n):  # one tick per finished (controller, seed) run
            bar = bars.setdefault(label, tqdm(total=n, desc="compare", unit="run",
                                              file=sys.stderr))  # fmt: skip
            bar.update(k - bar.n)
            if k >= n:
                bar.close()

    tokens = [t for t in args.controllers.split(",") if t.strip()]
    cut = None
    if args.velocity_cutoff is not None:
        try:
            cut = [float(x) for x in args.velocity_cutoff.split(",")]
        except ValueError:
            raise ConfigError(
                f"--velocity-cutoff must be comma-separated numbers, got {args.velocity_cutoff!r}"
            ) from None
        if args.noise is None:
            raise ConfigError("--velocity-cutoff needs --noise (it configures that sensing)")
    from ..studies.sweep.engine import default_workers

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    workers = args.workers if args.workers is not None else default_workers()
    rd = _open_out(args)
    with rd:
        comp = run_comparison(
            args.scenario, tokens, seeds=args.seeds, noise=args.noise, velocity_cutoff_hz=cut,
            overrides=args.set, progress=progress, workers=workers, scheduler=args.scheduler,
        )  # fmt: skip
        write_comparison(comp, rd.path, figures=not args.no_figures)
        ok = sum(r["success"] for r in comp.rows)
        rd.finish("complete", f"{ok} of {len(comp.rows)} runs completed without divergence")
    out = rd.path
    for w in comp.warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(format_table(comp))
    print(f"results in {out}/")
    return 0 if all(r["success"] for r in comp.rows) else 1
