"""``uvms tune [--set pool|robust|clean] [--stage STAGE] [--kinds LIST]``: tune the gains."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.

HELP = """Tune every controller by the one procedure of uvms.studies.tuning (a bounded per-DOF
search on a tuning scenario), then (pool set) evaluate the gains on held-out conditions and
write the tuning page. See docs/studies/tuning.md."""

EPILOG = """With no options: tune the pool set for all six controllers (~40 min on 2 cores), write
gains/tuned-<kind>-pool.toml, evaluate them on the held-out conditions (~10 min) and rewrite
docs/studies/tuning.md. Run from the repository root."""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "tune", help="tune the controllers' gains (one procedure for every law)",
        description=HELP, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    p.add_argument("--set", dest="gain_set", choices=("clean", "pool", "robust"), default="pool",
                   help="which gain set to tune (default pool: the like-for-like set; clean "
                   "and robust: the limit cases on paper-sim's plant)")  # fmt: skip
    p.add_argument("--stage", choices=("all", "tune", "evaluate", "report"), default="all",
                   help="all (default): tune, then (pool set) evaluate, then write the page; "
                   "evaluate: held-out evaluation of the shipped pool gains and the page; "
                   "report: only the page")  # fmt: skip
    p.add_argument("--kinds", default=None,
                   help="comma-separated controller kinds (default all six; with --stage "
                   "evaluate also 'paper', the pool experiment's own DTDE gains)")  # fmt: skip
    p.add_argument("--budget", type=int, default=None,
                   help="simulations per controller (default 160; pool 600)")  # fmt: skip
    p.add_argument("--global", dest="n_global", type=int, default=None,
                   help="of which global Sobol points (default 32; pool 120)")  # fmt: skip
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--noise", type=float, default=1.0, help="noise scale of the robust set's "
                   "second run")  # fmt: skip
    p.add_argument("--clean", action="store_true", help="same as --set clean")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (1-2 on a shared box)")
    p.add_argument("--no-write", action="store_true",
                   help="do not write uvms/scenarios/gains/tuned-<kind><suffix>.toml")  # fmt: skip
    p.add_argument("--write", action="store_true", help=argparse.SUPPRESS)  # the old default
    p.add_argument("--log", default=None,
                   help="where to write the search record (JSON); default "
                   "docs/studies/figures/tuning[-clean|-pool].json")  # fmt: skip
    p.set_defaults(func=cmd_tune)


def cmd_tune(args) -> int:
    import numpy as np

    from ..io import atomic_write_json, atomic_write_text
    from ..scenarios.loader import builtin_text
    from ..studies.tuning import (
        DOF_ORDER,
        EVAL_ROWS,
        SETS,
        SPACES,
        compact,
        controller_toml,
        evaluate,
        tune,
        tuned_scenario_text,
    )  # fmt: skip
    from ..studies.tuning_report import FIG, write_report

    name = "clean" if args.clean else args.gain_set
    cfg = SETS[name]
    pool = name == "pool"
    budget = args.budget or (600 if pool else 160)
    n_global = args.n_global or (120 if pool else 32)
    conditions = (None, args.noise) if name == "robust" else cfg["conditions"]
    kinds = [k.strip() for k in (args.kinds or ",".join(SPACES)).split(",") if k.strip()]
    say = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    if args.stage in ("all", "tune"):
        base_text = builtin_text(cfg["scenario"])
        gains_dir = Path(__file__).resolve().parents[1] / "scenarios" / "gains"
        log = args.log or str(FIG / f"tuning{'' if name == 'robust' else '-' + name}.json")
        for kind in kinds:
            res = tune(kind, scenario=cfg["scenario"], budget=budget, n_global=n_global,
                       rounds=args.rounds, conditions=conditions, jobs=args.jobs,
                       spaces=cfg["spaces"], log=say)  # fmt: skip
            note = " " + res.note if res.note else ""
            print(f"{kind}: final per-DOF cost {np.round(res.J_final, 4).tolist()} "
                  f"({res.wall_s:.0f} s){note}", flush=True)  # fmt: skip
            bound = [f"{n}: {', '.join(h)}" for n, h in zip(DOF_ORDER, res.on_bound(),
                                                            strict=True) if h]  # fmt: skip
            if bound:
                print(f"{kind}: on a search bound: {'; '.join(bound)}", flush=True)
            print(controller_toml(res.table), flush=True)
            if not args.no_write:
                path = gains_dir / f"tuned-{kind}{cfg['suffix']}.toml"
                text = tuned_scenario_text(res, base_text, cfg["suffix"], cfg["doc"])
                atomic_write_text(path, text)
                path.chmod(0o644)
            path = Path(log)
            path.parent.mkdir(parents=True, exist_ok=True)
            old = json.loads(path.read_text()) if path.is_file() else {}
            old[kind] = compact(res.summary())
            # compact: thousands of candidates; one line per controller kind
            body = ",\n".join(f"{json.dumps(k)}: {json.dumps(v, separators=(',', ':'))}"
                               for k, v in old.items())  # fmt: skip
            atomic_write_text(path, "{\n" + body + "\n}\n")
    if pool and args.stage in ("all", "evaluate"):
        rows = EVAL_ROWS
        path = FIG / "tuning-heldout.json"
        old = json.loads(path.read_text()) if path.is_file() else None
        if args.kinds is not None and args.kinds != ",".join(
            SPACES
        ):  # a subset: re-run those rows, keep the others
            names = {"dtde": "dtde-tuned", "paper": "dtde (paper gains)"}
            want = {names.get(k, k) for k in kinds}
            rows = {k: v for k, v in EVAL_ROWS.items() if k in want}
        keep = {}
        if old and rows is not EVAL_ROWS:
            keep = {k: v for k, v in old["rows"].items() if k not in rows}

        def save(ev):
            merged = dict(ev, rows={**keep, **ev["rows"]})
            merged["rows"] = {k: merged["rows"][k] for k in EVAL_ROWS if k in merged["rows"]}
            atomic_write_json(path, merged)

        save(evaluate(rows, jobs=args.jobs, log=say, on_row=save))
    if args.stage != "tune":
        print(f"wrote {write_report()}")
    return 0
