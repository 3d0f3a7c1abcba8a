"""``uvms tune [--set pool|robust|clean] [--stage STAGE] [--kinds LIST] [--out DIR]``.

The one tuning procedure (:mod:`uvms.studies.tuning`) as a verb. Everything it
writes goes into the run directory ``--out`` (default ``runs/tune-<timestamp>``,
opened through :class:`uvms.runs.rundir.RunDir` like every verb's): the search
record, the gain files, the held-out evaluation and its per-run rows, the page.
Updating the shipped gain sets and ``docs/studies/tuning.md`` is the explicit
``--update-package``, from a source checkout only.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import platform
import sys
from pathlib import Path

from .._version import __version__
from ..errors import ConfigError

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions.

HELP = """Tune the controllers' gains by the one procedure for every law (a bounded per-DOF
search on a tuning scenario; see docs/studies/tuning.md), then, for the pool set, evaluate
them on held-out conditions and write the tuning page.

Everything goes into the run directory --out (default runs/tune-TIMESTAMP): manifest.json,
the search record (tuning-pool.json, tuning.json or tuning-clean.json), the gain files
(gains/tuned-KIND[-SET].toml, each runnable with `uvms run FILE`), the held-out evaluation
(tuning-heldout.json, and heldout-runs.csv with one row per run) and the page tuning.md.
Each controller's search and each evaluated row are on disk as soon as they finish: rerun the
same command with the same --out to resume an interrupted run where it stopped.

Nothing is written outside --out unless --update-package: from a source checkout, it then
copies the gain files into src/uvms/scenarios/gains/, the records into docs/studies/figures/
and rewrites docs/studies/tuning.md (what `uvms compare` and the README use)."""

EPILOG = """examples:
  uvms tune --stage evaluate --kinds dtde,tde,paper --jobs 2   # re-evaluate shipped gains
  uvms tune --kinds pid --budget 40 --out runs/tune-pid         # tune one law
  uvms tune --update-package                                    # regenerate the pool set
                                                                # (~50 min on 2 cores)"""

#: The search record of each gain set, as in docs/studies/figures/.
RECORDS = {"pool": "tuning-pool.json", "robust": "tuning.json", "clean": "tuning-clean.json"}
HELDOUT = "tuning-heldout.json"
RUN_ROWS = "heldout-runs.csv"
PAGE = "tuning.md"
#: ``--kinds`` names of the evaluation rows that are not a kind's own label.
_ROW_OF = {"dtde": "dtde-tuned", "paper": "dtde (paper gains)"}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "tune", help="tune the controllers' gains (one procedure for every law) into a run dir",
        description=HELP, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    p.add_argument("--set", dest="gain_set", choices=("clean", "pool", "robust"), default="pool",
                   help="which gain set to tune (default pool: the like-for-like set; clean "
                   "and robust: the limit cases on paper-sim's plant)")  # fmt: skip
    p.add_argument("--stage", choices=("all", "tune", "evaluate", "report"), default="all",
                   help="all (default): tune, then (pool set) evaluate, then write the page; "
                   "evaluate: held-out evaluation of the shipped pool gains and the page; "
                   "report: only the page")  # fmt: skip
    p.add_argument("--kinds", default=None, metavar="LIST",
                   help="comma-separated controller kinds (default all six; with --stage "
                   "evaluate also 'paper', the pool experiment's own DTDE gains)")  # fmt: skip
    p.add_argument("--budget", type=int, default=None,
                   help="simulations per controller (default 160; pool 600)")  # fmt: skip
    p.add_argument("--global", dest="n_global", type=int, default=None,
                   help="of which global Sobol points (default 32; pool 120)")  # fmt: skip
    p.add_argument("--rounds", type=int, default=4, help="local search rounds (default 4)")
    p.add_argument("--noise", type=float, default=1.0, help="noise scale of the robust set's "
                   "second run")  # fmt: skip
    p.add_argument("--clean", action="store_true", help="same as --set clean")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (1-2 on a shared box)")
    p.add_argument("--out", metavar="DIR",
                   help="the run directory (default runs/tune-TIMESTAMP); the same DIR again "
                   "resumes an unfinished run")  # fmt: skip
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the contents of a finished run directory given by --out",
    )
    p.add_argument("--update-package", action="store_true",
                   help="also copy the results into the source checkout: the shipped gain "
                   "sets, docs/studies/figures/ and docs/studies/tuning.md")  # fmt: skip
    p.add_argument("--no-write", action="store_true",
                   help="write nothing outside --out (the default; refuses --update-package "
                   "and a --log outside --out)")  # fmt: skip
    p.add_argument("--write", action="store_true", help=argparse.SUPPRESS)  # old spelling
    p.add_argument(
        "--log",
        default=None,
        metavar="FILE",
        help="where to write the search record (JSON); default in --out",
    )
    p.add_argument(
        "--eval-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override the held-out scenario for every evaluation run, e.g. "
        "simulation.duration=2 for a quick look (recorded in the manifest)",
    )
    p.set_defaults(func=cmd_tune)


def source_checkout() -> Path | None:
    """The root of the source checkout this uvms runs from, or None (an installed package).

    A checkout has ``src/uvms`` (this package) beside ``pyproject.toml`` and ``docs/studies``.
    """
    pkg = Path(__file__).resolve().parents[1]
    root = pkg.parents[1]
    if (
        pkg.parent.name == "src"
        and (root / "pyproject.toml").is_file()
        and (root / "docs" / "studies").is_dir()
    ):
        return root
    return None


def _inside(path: Path, folder: Path) -> bool:
    return path.resolve().is_relative_to(folder.resolve())


def _read_json(path: Path | None):
    if path is None or not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))


def write_record(path: Path, record: dict) -> None:
    """A search record, one line per controller kind (thousands of candidates each)."""
    from ..io import atomic_write_text

    body = ",\n".join(f"{json.dumps(k)}: {json.dumps(v, separators=(',', ':'))}"
                      for k, v in record.items())  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, "{\n" + body + "\n}\n")


def run_rows_csv(ev: dict) -> str:
    """``heldout-runs.csv``: one row per held-out run (controller, condition, seed, metrics)."""
    from ..studies.tuning import EVAL_METRICS

    cols = ["controller", "gains", "condition", "seed", "success", "message", *EVAL_METRICS,
            "wall_s"]  # fmt: skip
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for label, row in ev["rows"].items():
        for cond, runs in row["runs"].items():
            for r in runs:
                w.writerow({"controller": label, "gains": row["gains"], "condition": cond, **r})
    return buf.getvalue()


def _check(args, kinds: list[str], spaces: dict, pool: bool) -> None:
    tuning = args.stage in ("all", "tune")
    valid = list(spaces) + (["paper"] if args.stage == "evaluate" else [])
    bad = [k for k in kinds if k not in valid]
    if bad:
        raise ConfigError(f"--kinds: unknown {', '.join(map(repr, bad))}; valid: "
                          f"{', '.join(valid)}")  # fmt: skip
    if not kinds:
        raise ConfigError("--kinds is empty; give e.g. --kinds dtde,pid")
    if args.stage == "evaluate" and not pool:
        raise ConfigError(f"--stage evaluate: only the pool set has a held-out evaluation, "
                          f"not {args.gain_set!r}; drop --set or use --stage tune")  # fmt: skip
    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    if tuning:
        budget = args.budget or (600 if pool else 160)
        n_global = args.n_global or (120 if pool else 32)
        if not (budget > n_global >= 2 and args.rounds >= 1):
            raise ConfigError(f"need --budget > --global >= 2 and --rounds >= 1, got budget "
                              f"{budget}, global {n_global}, rounds {args.rounds}")  # fmt: skip
    if args.no_write and args.update_package:
        raise ConfigError("--no-write and --update-package contradict each other: drop one "
                          "(--no-write is the default)")  # fmt: skip


def cmd_tune(args) -> int:
    import datetime as _dt

    import numpy as np

    from ..io import atomic_write_json, atomic_write_text, git_revision
    from ..runs.rundir import RunDir, default_dir
    from ..scenarios.loader import builtin_text, load_scenario
    from ..studies.tuning import (
        DOF_ORDER,
        EVAL_SCENARIO,
        SETS,
        compact,
        controller_toml,
        eval_rows,
        evaluate,
        search_spaces,
        tune,
        tuned_scenario_text,
    )  # fmt: skip
    from ..studies.tuning_report import write_report

    name = "clean" if args.clean else args.gain_set
    args.gain_set = name
    args.update_package = args.update_package or args.write
    cfg = SETS[name]
    pool = name == "pool"
    spaces = search_spaces(cfg["pool_bounds"])
    kinds = [k.strip() for k in (args.kinds or ",".join(spaces)).split(",") if k.strip()]
    _check(args, kinds, spaces, pool)
    root = source_checkout()
    if args.update_package and root is None:
        where = Path(__file__).resolve().parents[1]
        raise ConfigError(
            f"--update-package rewrites the shipped gain sets and docs/studies/tuning.md of a "
            f"source checkout, but this uvms is an installed package ({where}); run without "
            "--update-package (the results stay in --out) or from a clone of the repository"
        )
    if pool and args.stage in ("all", "evaluate"):  # a bad --eval-set: refused before any run
        load_scenario(EVAL_SCENARIO, list(args.eval_set))
    budget = args.budget or (600 if pool else 160)
    n_global = args.n_global or (120 if pool else 32)
    conditions = (None, args.noise) if name == "robust" else cfg["conditions"]
    out = Path(args.out) if args.out else default_dir("tune")
    log = Path(args.log) if args.log else out / RECORDS[name]
    if args.no_write and not _inside(log, out):
        raise ConfigError(f"--no-write: --log {str(log)!r} lies outside --out {str(out)!r}")
    shipped = root / "docs" / "studies" / "figures" if root is not None else None
    say = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731

    arguments = {"set": name, "stage": args.stage, "kinds": kinds, "budget": budget,
                 "global": n_global, "rounds": args.rounds, "noise": args.noise,
                 "eval_set": list(args.eval_set)}  # fmt: skip
    meta = {"kind": "tune", "arguments": arguments, "uvms_version": __version__,
            "git_revision": git_revision(), "python": platform.python_version(),
            "started": _dt.datetime.now().isoformat(timespec="seconds")}  # fmt: skip
    rd = RunDir(out, overwrite=args.overwrite, meta=meta, resume=True).open()
    with rd:
        if rd.resumed:
            say(f"resuming the unfinished run in {out}")
        if args.stage in ("all", "tune"):
            base_text = builtin_text(cfg["scenario"])
            record = _read_json(log) if rd.resumed else None
            record = record or {}
            for kind in kinds:
                gain_file = out / "gains" / f"tuned-{kind}{cfg['suffix']}.toml"
                if kind in record and gain_file.is_file():
                    say(f"{kind}: already tuned in {out} (resumed), skipped")
                    continue
                res = tune(kind, scenario=cfg["scenario"], budget=budget, n_global=n_global,
                           rounds=args.rounds, conditions=conditions, jobs=args.jobs,
                           spaces=spaces, log=say)  # fmt: skip
                note = " " + res.note if res.note else ""
                print(f"{kind}: final per-DOF cost {np.round(res.J_final, 4).tolist()} "
                      f"({res.wall_s:.0f} s){note}", flush=True)  # fmt: skip
                bound = [f"{n}: {', '.join(h)}" for n, h in zip(DOF_ORDER, res.on_bound(),
                                                                strict=True) if h]  # fmt: skip
                if bound:
                    print(f"{kind}: on a search bound: {'; '.join(bound)}", flush=True)
                print(controller_toml(res.table), flush=True)
                # the gain file first: a record entry always has its gain file
                gain_file.parent.mkdir(exist_ok=True)
                text = tuned_scenario_text(res, base_text, cfg["suffix"], cfg["doc"])
                atomic_write_text(gain_file, text)
                record[kind] = compact(res.summary())
                write_record(log, record)
        heldout = None
        if pool and args.stage in ("all", "evaluate"):
            every = eval_rows()
            rows = dict(every)
            if args.kinds is not None:  # a subset: re-run those rows, keep the others
                want = {_ROW_OF.get(k, k) for k in kinds}
                rows = {k: v for k, v in every.items() if k in want}
            old = _read_json(shipped / HELDOUT) if shipped is not None else None
            if old and old.get("base_overrides", []) != list(args.eval_set):
                old = None  # the shipped rows ran another scenario: not comparable
            keep = {k: v for k, v in (old or {}).get("rows", {}).items() if k not in rows}
            prev = _read_json(out / HELDOUT) if rd.resumed else None
            done = {k: v for k, v in (prev or {}).get("rows", {}).items() if k in rows}
            if done:
                say(f"held-out rows already in {out}: {', '.join(done)} (resumed, skipped)")

            def save(ev):
                merged = dict(ev, rows={**keep, **done, **ev["rows"]})
                merged["rows"] = {k: merged["rows"][k] for k in every if k in merged["rows"]}
                atomic_write_json(out / HELDOUT, merged)
                atomic_write_text(out / RUN_ROWS, run_rows_csv(merged))
                return merged

            todo = {k: v for k, v in rows.items() if k not in done}
            ev = evaluate(todo, jobs=args.jobs, log=say, on_row=save,
                          base_overrides=list(args.eval_set), gain_dir=out / "gains")  # fmt: skip
            heldout = save(ev)
        if args.stage != "tune":
            records = _page_records(out, shipped, heldout)
            page = write_report(out / PAGE, records=records)
            print(f"wrote {page}")
        if args.update_package:
            written = _update_package(out, root, name, args.stage)
            rd.update(package_updates=[str(p) for p in written])
            for p in written:
                print(f"updated {p}")
    print(f"results in {out}/")
    return 0


def _page_records(out: Path, shipped: Path | None, heldout: dict | None) -> dict:
    """The page's JSON records: this run's, completed by the shipped ones (source checkout)."""
    records = {}
    for fname in (*RECORDS.values(), HELDOUT):
        mine = heldout if fname == HELDOUT and heldout is not None else _read_json(out / fname)
        theirs = _read_json(shipped / fname) if shipped is not None else None
        if fname != HELDOUT and mine is not None and theirs is not None:
            mine = {**theirs, **mine}  # one entry per kind: this run's kinds replace those
        records[fname] = mine if mine is not None else theirs
    return records


def _update_package(out: Path, root: Path, name: str, stage: str) -> list[Path]:
    """Copy a finished run's results into the source checkout at ``root``; the paths written."""
    from ..io import atomic_write_json, atomic_write_text
    from ..studies.tuning_report import write_report

    written = []
    gains = root / "src" / "uvms" / "scenarios" / "gains"
    for f in sorted((out / "gains").glob("*.toml")) if (out / "gains").is_dir() else []:
        dest = gains / f.name
        atomic_write_text(dest, f.read_text(encoding="utf-8"))
        dest.chmod(0o644)
        written.append(dest)
    figures = root / "docs" / "studies" / "figures"
    mine = _read_json(out / RECORDS[name])
    if mine is not None:
        dest = figures / RECORDS[name]
        write_record(dest, {**(_read_json(dest) or {}), **mine})
        written.append(dest)
    heldout = _read_json(out / HELDOUT)
    if heldout is not None:
        atomic_write_json(figures / HELDOUT, heldout)
        written.append(figures / HELDOUT)
    if stage != "tune":
        written.append(write_report(root / "docs" / "studies" / PAGE, fig_dir=figures))
    return written
