"""``uvms stability SCENARIO [--validate] [--out DIR]``: what is actually stable, and by how much.

Prints a per-DOF table (the paper's Eq. (22) and Eq. (14) as published, the
exact sampled-data loop's spectral radius for dtde/tdc/tde, margins, the
damping each law needs) and writes ``stability.json`` and the stability maps
into the output directory. ``--validate`` adds nonlinear 9-DOF simulations at
points on both sides of every predicted boundary (:mod:`uvms.stability.validation`).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import os
import platform
import sys
import time
from pathlib import Path

from .._version import __version__
from ..errors import ConfigError
from .options import add_run_options

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.

HELP = "stability of a scenario's loop: the paper's conditions, the exact loop, maps"

EPILOG = """examples:
  uvms stability paper-sim                       # analysis and maps of DOF x
  uvms stability paper-sim --validate            # + nonlinear validation (~1 min)
  uvms stability paper-sim --dof psi --speed peak --set controller.T=0.002
"""


def register(subparsers) -> None:
    sp = subparsers.add_parser(
        "stability",
        help=HELP,
        description="Stability analysis of a scenario's controller, per DOF: the paper's "
        "conditions Eq. (22) and Eq. (14) as published; the exact sampled-data closed loop "
        "(ZOH plant, linearised per DOF) for the published law (dtde) and the classical tdc "
        "and tde laws, with spectral radius, gain margins and the damping each needs; maps of "
        "the spectral radius; and, with --validate, nonlinear simulations that check the "
        "predictions. Writes stability.json and PNG maps.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_run_options(sp, default_out="runs/stability-NAME-TIMESTAMP", quiet_help="no progress lines")
    sp.add_argument(
        "--dof", default=None,
        help="DOF of the maps and the validation (default x, or the first controlled DOF)",
    )  # fmt: skip
    sp.add_argument(
        "--coupling-dof", default="q2", metavar="DOF",
        help="DOF of the coupling check in --validate ('none' to skip; default q2)",
    )  # fmt: skip
    sp.add_argument(
        "--validate", action="store_true",
        help="run the nonlinear 9-DOF simulation at points across the maps",
    )  # fmt: skip
    sp.add_argument(
        "--speed", default="zero",
        help="speed at which quadratic damping is linearised: zero (default), peak (each "
        "DOF's peak reference speed), or a number (m/s, rad/s)",
    )  # fmt: skip
    sp.add_argument(
        "--fc", type=float, default=None, metavar="HZ",
        help="tde acceleration-filter cutoff, Hz (default: the scenario's, else 50)",
    )  # fmt: skip
    sp.add_argument(
        "--duration", type=float, default=60.0, metavar="S",
        help="simulated time per validation run, s (default 60)",
    )  # fmt: skip
    sp.add_argument(
        "--kick", type=float, default=1e-3, metavar="V",
        help="initial velocity of the analysed DOF in validation runs (default 1e-3)",
    )  # fmt: skip
    sp.add_argument(
        "--integrator", default="rk4",
        choices=["rk4", "semi_implicit_euler", "ros2_implicit_damping"],
        help="plant integrator of the validation runs (default rk4)",
    )  # fmt: skip
    sp.add_argument(
        "--laws", default="dtde,tdc,tde",
        help="comma-separated laws to map and validate (default dtde,tdc,tde)",
    )  # fmt: skip
    sp.add_argument(
        "--samples", type=int, default=41,
        help="reference samples for the ranges over the trajectory (default 41)",
    )  # fmt: skip
    sp.add_argument("--no-figures", action="store_true", help="skip the PNG maps")
    sp.set_defaults(func=cmd_stability)


def _speed(text: str):
    if text in ("zero", "peak"):
        return text
    try:
        v = float(text)
    except ValueError:
        raise ConfigError(
            f"--speed must be 'zero', 'peak' or a number >= 0 (m/s, rad/s), got {text!r}"
        ) from None
    if not (math.isfinite(v) and v >= 0):
        raise ConfigError(f"--speed must be finite and >= 0, got {text!r}")
    return v


def _laws(text: str) -> list[str]:
    from ..stability.gains import LAWS

    laws = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in laws if s not in LAWS]
    if bad or not laws:
        raise ConfigError(f"--laws: unknown law(s) {bad or text!r}; valid: {','.join(LAWS)}")
    return laws


def _check_args(args, report) -> None:
    if args.dof is None:
        ctrl = [d.name for d in report.dofs if d.controlled]
        if not ctrl:
            raise ConfigError("no DOF is controlled in this scenario: nothing to analyse")
        args.dof = "x" if "x" in ctrl else ctrl[0]
    if not report.dof(args.dof).controlled:
        raise ConfigError(f"--dof {args.dof!r} is not controlled in this scenario")


def _log(args, text: str) -> None:
    if not args.quiet:
        print(text, file=sys.stderr, flush=True)


def _single_threaded_blas() -> None:
    # The analysis does ~10⁵ eigen/expm calls on 3×3–45×45 matrices; a
    # multi-threaded BLAS spin-waits on them and, on a busy 2-core machine,
    # runs 2–6× slower. Effective only before numpy is first imported.
    if "numpy" not in sys.modules:
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")


def cmd_stability(args) -> int:
    _single_threaded_blas()
    from ..stability.scenario import analyse_scenario

    speed = _speed(args.speed)
    laws = _laws(args.laws)
    if not (isinstance(args.samples, int) and args.samples >= 2):
        raise ConfigError(f"--samples must be an integer >= 2, got {args.samples!r}")
    for name in ("duration", "kick"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0):
            raise ConfigError(f"--{name} must be a finite number > 0, got {v!r}")
    t0 = time.perf_counter()
    _log(args, f"analysing {args.scenario} ...")
    report = analyse_scenario(
        args.scenario, args.set, speed=speed, f_c=args.fc, samples=args.samples
    )
    dof_names = [d.name for d in report.dofs]  # the scenario plant's DOFs
    if args.coupling_dof == "q2" and "q2" not in dof_names:  # the default is the paper's
        args.coupling_dof = "none"
    for opt, name in (("--dof", args.dof), ("--coupling-dof", args.coupling_dof)):
        if name is None:
            continue
        if name not in dof_names and not (opt == "--coupling-dof" and name == "none"):
            valid = ("none, " if opt == "--coupling-dof" else "") + ", ".join(dof_names)
            raise ConfigError(f"{opt} {name!r}: not a DOF; valid: {valid}")
    _check_args(args, report)
    name = report.scenario.name
    from ..runs.rundir import RunDir, default_dir

    out = Path(args.out) if args.out is not None else default_dir(f"stability-{name}")
    meta = {"kind": "stability", "scenario_name": name, "uvms_version": __version__}
    with RunDir(out, overwrite=args.overwrite, meta=meta) as rd:
        return _analyse_into(args, report, laws, out, rd, t0)


def _analyse_into(args, report, laws, out, rd, t0) -> int:
    from ..io import atomic_write_json, git_revision
    from ..stability import validation as sv
    from ..stability.maps import plot_maps
    from ..stability.summary import format_summary

    validation = None
    if args.validate:
        points = sv.validation_points(report, args.dof, laws=laws)
        cpl = []
        if args.coupling_dof not in ("none", args.dof):
            if report.dof(args.coupling_dof).controlled:
                cpl = sv.validation_points(
                    report,
                    args.coupling_dof,
                    laws=["dtde"],
                    families=["mbar_T", "damping"],
                    T_factors=(1.0,),
                )
        n = len(points) + len(cpl)
        _log(args, f"validation: {n} nonlinear runs of {args.duration:g} s ({args.integrator})")
        tv = time.perf_counter()

        def progress(k, total, run):
            p = run.point
            mark = "ok" if run.agree else "DISAGREE"
            el = time.perf_counter() - tv
            _log(
                args,
                f"  [{k:2d}/{total}] {p.label()}: rho = {p.rho:.6g} "
                f"({'stable' if p.predicted_stable else 'unstable'}) -> {run.outcome} "
                f"[{mark}] {el:5.1f}s",
            )

        validation = sv.run_validation(
            report,
            points,
            coupling_points=cpl,
            duration=args.duration,
            kick=args.kick,
            integrator=args.integrator,
            progress=progress,
        )

    figures = []
    if not args.no_figures:
        _log(args, f"drawing maps of DOF {args.dof} ...")
        figures = plot_maps(report, args.dof, out, laws=laws, validation=validation)
        if validation is not None and (validation.runs or validation.coupling_runs):
            figures.append(sv.plot_validation(validation, out / "stability-validation.png"))

    data = report.to_dict()
    if validation is not None:
        data["validation"] = validation.to_dict()
    else:
        data["validation"] = {"points": 0, "agree": 0, "list": [], "ran": False}
    data["maps"] = {"dof": args.dof, "files": [p.name for p in figures]}
    data["run"] = {
        "arguments": {k: v for k, v in vars(args).items() if k not in ("func", "command")},
        "uvms_version": __version__,
        "git_revision": git_revision(),
        "python": platform.python_version(),
        "written": _dt.datetime.now().isoformat(timespec="seconds"),
        "wall_s": time.perf_counter() - t0,
    }
    atomic_write_json(out / "stability.json", data)
    rd.finish("complete")

    print(format_summary(report, validation))
    print(
        f"results in {out}/ (stability.json{', ' + str(len(figures)) + ' maps' if figures else ''})"
    )
    return 0
