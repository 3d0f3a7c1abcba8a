"""Behaviour equality: every built-in scenario and gain set reproduces its recorded run.

The record (``tests/data/golden_behaviour.json``, written by
``tests/data/make_golden.py`` on the code before the issue-16 restructuring)
holds each short run's ``metrics.json`` (wall-clock fields removed) and the
sha256 of every ``trajectory.npz`` array. A move of code must not change a
bit of either; a change that is meant to alter behaviour regenerates the record
and says so in its commit.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data"
RECORD = json.loads((DATA / "golden_behaviour.json").read_text())

_spec = importlib.util.spec_from_file_location("make_golden", DATA / "make_golden.py")
make_golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_golden)


def test_record_covers_every_case():
    assert sorted(RECORD) == sorted(make_golden.all_cases())


@pytest.mark.parametrize("case", sorted(RECORD))
def test_run_is_unchanged(case):
    source, overrides = make_golden.all_cases()[case]
    want = RECORD[case]
    assert overrides == want["overrides"]
    got = make_golden.run_case(source, overrides)
    assert got["metrics"] == want["metrics"]
    # bit-for-bit: the same kernels in the same order give the same bytes
    assert got["arrays"] == want["arrays"]
