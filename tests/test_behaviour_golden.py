"""Behaviour equality: every built-in scenario and gain set reproduces its recorded run.

The record (``tests/data/golden_behaviour.json``, written by
``tests/data/make_golden.py`` on the code before the issue-16 restructuring)
holds each short run's ``metrics.json`` (wall-clock fields removed) and the
sha256 of every ``trajectory.npz`` array. A move of code must not change a
bit of either; a change that is meant to alter behaviour regenerates the record
and says so in its commit.

The BlueROV2 cases were recorded on the Python loop, which calls the numba
kernels from Python; there numba's freshly compiled code and the same code
loaded from its on-disk cache differ in the last bit (measured: a fresh cache
passes, the second run from that cache is off by 1.5e-9 relative in the
end-effector RMS and by up to 1.3e-5 in single per-DOF RMS values after the
10 s closed loop, with its quantised sensors and 1 µs PWM steps, amplifies
it). Those cases are held to ``CACHE_SENSITIVE_RTOL`` on the metrics instead
of bit for bit. Since their stages have compiled forms (ROV sensing, the
model file's thrusters) they run the compiled loop, which equals the Python
loop to ~1e-14 per step but not bit for bit, so they were re-recorded on it
(with ros2_implicit_damping x 8: the end-effector RMS moved by at most 7e-4
relative; single per-DOF RMS/max values by up to 6.1 % (bluerov2-alpha5, the
1.17 mrad maximum error of joint axis_e), 2.3 % (the PID gain set), 4e-8 (-pwm,
TDC); medians 2e-12 to 6e-5). Every other case runs the compiled loop and stays
bit for bit.

Since they run the compiled loop too, the BlueROV2 cases still depend on how
the loop was compiled: the same source compiled fresh (an empty numba cache, as
in CI) and loaded from the cache differ in the last bit, and the quantised
10-s closed loop amplifies that to 1.51e-3 relative in bluerov2-alpha5's rms of
DOF 6 (0.00061035 fresh, 0.00060943 from the cache; measured with two runs of
the case under one empty ``NUMBA_CACHE_DIR``). Hence 5e-3 for these four.

Every other case was bit for bit (metrics and array sha256) until the compiled
loop gained the articulated-body plant steps and the ROV and PWM stages; since
then a fresh compile and a cache load of it differ by up to ~2e-12 relative in
the metrics (measured: paper-sim 8.7e-13, pool-experiment 6.7e-13, under an
empty ``NUMBA_CACHE_DIR``), so those cases hold every metric to 1e-9 relative
and the arrays to their names, dtypes and shapes. A change of behaviour moves
metrics by far more than 1e-9; ``make_golden.py --check`` still reports exact
differences.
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


#: cases held to a tolerance, not bit for bit (see the module docstring)
CACHE_SENSITIVE = tuple(c for c in RECORD if "bluerov2" in c)
CACHE_SENSITIVE_RTOL = 5e-3
#: every other case: fresh compile and cache load differ by up to ~2e-12 relative
COMPILED_RTOL = 1e-9


def _assert_close(got, want, where: str, rtol: float = CACHE_SENSITIVE_RTOL) -> None:
    """Equal structure, equal strings and bools, numbers to ``rtol``."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and sorted(got) == sorted(want), where
        for k in want:
            _assert_close(got[k], want[k], f"{where}.{k}", rtol)
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _assert_close(g, w, f"{where}[{i}]", rtol)
    elif isinstance(want, bool) or not isinstance(want, int | float):
        assert got == want, where
    else:
        assert got == pytest.approx(want, rel=rtol, abs=1e-15), where


def test_record_covers_every_case():
    assert sorted(RECORD) == sorted(make_golden.all_cases())


@pytest.mark.parametrize("case", sorted(RECORD))
def test_run_is_unchanged(case):
    source, overrides = make_golden.all_cases()[case]
    want = RECORD[case]
    assert overrides == want["overrides"]
    got = make_golden.run_case(source, overrides)
    rtol = CACHE_SENSITIVE_RTOL if case in CACHE_SENSITIVE else COMPILED_RTOL
    _assert_close(got["metrics"], want["metrics"], case, rtol)

    # the same arrays, dtypes and shapes; their bytes (sha256) depend on the compile's last
    # bits, and so does the length of the text array meta_json (numbers printed in it)
    def kinds(arrays):
        return {k: (v["dtype"][:2] if v["dtype"].startswith("<U") else v["dtype"], v["shape"])
                for k, v in arrays.items()}  # fmt: skip

    assert kinds(got["arrays"]) == kinds(want["arrays"])
