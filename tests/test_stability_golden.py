"""Stability equality: the analysis of the built-in scenarios reproduces its record.

The record (``tests/data/golden_stability.json``, written by
``tests/data/make_golden_stability.py`` on the code before the issue-16
restructuring) holds ``stability.json``'s report and the validation points of
DOF x. Moving code must not change a bit of either; a change meant to alter the
analysis regenerates the record and says so in its commit.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data"
RECORD = json.loads((DATA / "golden_stability.json").read_text())

_spec = importlib.util.spec_from_file_location(
    "make_golden_stability", DATA / "make_golden_stability.py"
)
make_golden_stability = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_golden_stability)


def test_record_covers_every_case():
    assert sorted(RECORD) == sorted(make_golden_stability.CASES)


@pytest.mark.parametrize("case", sorted(RECORD))
def test_analysis_is_unchanged(case):
    got = make_golden_stability.run_case(case)
    want = RECORD[case]
    assert sorted(got) == sorted(want)
    # exact: JSON keeps every float's repr, and the same numbers in the same order
    assert got["report"] == want["report"]
    assert got.get("validation_points") == want.get("validation_points")
