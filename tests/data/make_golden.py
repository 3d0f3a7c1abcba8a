"""Write tests/data/golden_behaviour.json: the behaviour record the restructuring must keep.

For each case (every built-in scenario, shortened, plus every shipped gain set
so that every controller kind runs, and one ``scaled_pool`` run) it stores the
``metrics.json`` content (without the wall-clock fields) and the sha256 of
every array in ``trajectory.npz``. ``tests/test_behaviour_golden.py`` reruns
the cases and compares.

    PYTHONPATH=src python tests/data/make_golden.py            # rewrite the record
    PYTHONPATH=src python tests/data/make_golden.py --check    # compare only
    PYTHONPATH=src python tests/data/make_golden.py --cases bluerov2-alpha5  # just these

Rewrite the record only for a change meant to alter behaviour, and say so in
the commit.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RECORD = HERE / "golden_behaviour.json"

#: metrics that are wall-clock measurements, not behaviour
TIMING_KEYS = ("sim_wall_s", "steps_per_s")

# Each run is short (a few thousand control steps) but long enough that the
# reference moves, the disturbance acts, a fault fires or the run diverges.
_PAPER = ["simulation.duration=4.3", "analysis.steady_from=4.1", "trajectory.truncate=true"]
_POOL = ["simulation.duration=2.2", "analysis.steady_from=1.0", "trajectory.truncate=true"]
_TUNING = ["simulation.duration=1.3", "analysis.steady_from=0.5", "trajectory.truncate=true"]
_POOL_TUNING = ["simulation.duration=0.7", "analysis.steady_from=0.25", "trajectory.truncate=true"]
_BLUEROV = ["simulation.duration=10.5", "analysis.steady_from=5.0", "trajectory.truncate=true"]

CASES: dict[str, tuple[str, list[str]]] = {
    "paper-sim": ("paper-sim", _PAPER),
    "divergence": ("divergence", ["simulation.duration=2.1", "analysis.steady_from=1.0",
                                  "trajectory.truncate=true"]),
    "pool-experiment": ("pool-experiment", _POOL),
    "pool-tuning": ("pool-tuning", _POOL_TUNING),
    "sensor-dropout": ("sensor-dropout", _POOL),
    "thruster-failure": ("thruster-failure", [*_POOL, "actuation.failure.at=2.0"]),
    "timing-jitter": ("timing-jitter", _POOL),
    "tuning": ("tuning", _TUNING),
    "bluerov2-alpha5": ("bluerov2-alpha5", _BLUEROV),
    "bluerov2-alpha5-pwm": ("bluerov2-alpha5-pwm", _BLUEROV),  # issue 18
    "scaled-pool": ("pool-tuning", [*_POOL_TUNING, "sensing.kind=\"scaled_pool\"",
                                    "sensing.noise_scale=2.0",
                                    "sensing.velocity_cutoff_hz=[1.0, 5.0]"]),
}  # fmt: skip


def _gain_cases() -> dict[str, tuple[str, list[str]]]:
    from uvms.scenarios.loader import gain_set_file, gain_set_names

    out = {}
    for name in gain_set_names():
        path = gain_set_file(name)
        if name.startswith("bluerov2-alpha5"):
            over = _BLUEROV
        elif name.endswith("-pool"):
            over = _POOL_TUNING
        else:
            over = _TUNING
        out[f"gains/{name}"] = (path, over)
    return out


def all_cases() -> dict[str, tuple[str, list[str]]]:
    return {**CASES, **_gain_cases()}


def run_case(source: str, overrides: list[str]) -> dict:
    """``{"metrics": ..., "arrays": {name: {"sha256", "dtype", "shape"}}}`` of one run."""
    import uvms

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        uvms.run(source, out, overrides=overrides, figures=False)
        metrics = json.loads((out / "metrics.json").read_text())
        for k in TIMING_KEYS:
            metrics.pop(k, None)
        arrays = {}
        with np.load(out / "trajectory.npz") as z:
            for name in sorted(z.files):
                a = np.ascontiguousarray(z[name])
                arrays[name] = {
                    "sha256": hashlib.sha256(a.tobytes()).hexdigest(),
                    "dtype": str(a.dtype),
                    "shape": list(a.shape),
                }
    return {"metrics": metrics, "arrays": arrays}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the record, write nothing")
    ap.add_argument("--cases", nargs="+", metavar="CASE",
                    help="run (and re-record) only these cases; keep the others")  # fmt: skip
    args = ap.parse_args(argv)
    cases = all_cases()
    unknown = sorted(set(args.cases or ()) - set(cases))
    if unknown:
        ap.error(f"unknown case(s) {unknown}; valid: {sorted(cases)}")
    record = {}
    if args.cases:
        kept = json.loads(RECORD.read_text())
        record = {k: v for k, v in kept.items() if k in cases and k not in args.cases}
        cases = {k: cases[k] for k in args.cases}
    for name, (source, over) in cases.items():
        record[name] = {"source": Path(source).name, "overrides": over, **run_case(source, over)}
        print(name, record[name]["metrics"].get("steps"), record[name]["metrics"].get("message"))
    if args.check:
        old = json.loads(RECORD.read_text())
        bad = [k for k in cases if old.get(k) != record[k]]
        print("different:", bad or "none")
        return 1 if bad else 0
    RECORD.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    print(f"wrote {RECORD}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
