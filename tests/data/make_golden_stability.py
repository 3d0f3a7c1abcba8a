"""Record the stability analysis of the built-in scenarios (tests/test_stability_golden.py).

    PYTHONPATH=src python tests/data/make_golden_stability.py

writes ``tests/data/golden_stability.json``: for each case, ``StabilityReport.to_dict()``
(the content of ``stability.json`` without the run's wall-clock fields) and the
validation points of DOF x. The record was first written by the code before
the issue-16 restructuring (``uvms.analysis.stability_report``); the fallback
import below is how that layout is reached.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import warnings
from pathlib import Path

try:
    from uvms.stability.scenario import analyse_scenario
    from uvms.stability.validation import validation_points
except ImportError:  # the layout before issue 16, which made the record
    from uvms.analysis.stability_report import analyse_scenario
    from uvms.analysis.stability_validation import validation_points

OUT = Path(__file__).resolve().parent / "golden_stability.json"

# name: (scenario, analyse keywords, validation DOF or None). Few reference
# samples keep the run short; margins only where they are cheap enough.
CASES = {
    "paper-sim": ("paper-sim", {"samples": 3}, "x"),
    "paper-sim-peak-fc": ("paper-sim", {"samples": 3, "speed": "peak", "f_c": 20.0}, None),
    "bluerov2-alpha5": ("bluerov2-alpha5", {"samples": 3, "margins": False}, None),
    "pool-experiment": ("pool-experiment", {"samples": 3, "margins": False}, None),
}


def _plain(obj):
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)
    return obj


def run_case(name: str) -> dict:
    """The recorded content of case ``name`` (JSON-ready)."""
    scenario, kw, dof = CASES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        report = analyse_scenario(scenario, None, **kw)
    out = {"report": report.to_dict()}
    if dof is not None:
        out["validation_points"] = [
            _plain(dataclasses.asdict(p)) for p in validation_points(report, dof)
        ]
    return json.loads(json.dumps(out))


def main() -> int:
    record = {name: run_case(name) for name in CASES}
    OUT.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    print(f"wrote {OUT} ({len(record)} cases)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
