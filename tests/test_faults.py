"""Runtime faults and the run directory: every fault scenario completes and reports."""

import json
import tomllib

import numpy as np
import pytest

from uvms.cli import main
from uvms.runs.run import run_scenario
from uvms.scenarios.loader import builtin_text

SHORT = ["simulation.duration=1.0", "analysis.steady_from=0.2", "trajectory.truncate=true"]


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


@pytest.mark.parametrize(("name", "base", "fault_keys"), [
    ("thruster-failure", "pool-experiment", {"actuation.failure.thruster", "actuation.failure.at"}),
    ("sensor-dropout", "pool-experiment", {"sensing.dropout_rate"}),
    ("timing-jitter", "pool-experiment", {"simulation.period_jitter"}),
    ("divergence", "paper-sim", {"controller.Mbar_prime"}),
])  # fmt: skip
def test_fault_scenarios_differ_from_their_base_only_by_the_fault(name, base, fault_keys):
    a = _flatten(tomllib.loads(builtin_text(name)))
    b = _flatten(tomllib.loads(builtin_text(base)))
    differ = {k for k in a.keys() | b.keys() if a.get(k) != b.get(k)}
    assert differ == fault_keys | {"name", "description"}


def test_thruster_failure_reallocates_and_reports_deficit(tmp_path):
    out = run_scenario(
        "thruster-failure", tmp_path, SHORT + ["actuation.failure.at=0.5"], figures=False
    )
    m = out.metrics
    assert m["success"]
    thrust = out.result.channels["thrust"]
    after = out.result.t >= 0.5
    assert np.all(thrust[after, 3] == 0.0) and np.any(thrust[~after, 3] != 0.0)
    wd = m["wrench_deficit"]
    assert wd["failed_thruster"] == 3 and all(np.isfinite(wd["rms"] + wd["max"]))
    assert np.all(np.isfinite(m["rms"])) and np.isfinite(m["ee_max_m"])


def test_sensor_dropout_holds_and_counts(tmp_path):
    out = run_scenario("sensor-dropout", tmp_path, SHORT, figures=False)
    r = out.result
    assert out.metrics["success"]
    n_expected = 0.05 * 7 * r.steps
    assert abs(out.metrics["dropouts"] - n_expected) < 5 * np.sqrt(n_expected)
    assert np.all(np.isfinite(r.zeta_meas[:, 2:])) and np.all(np.isfinite(r.tau_cmd))


def test_timing_jitter_runs_with_varying_periods(tmp_path):
    out = run_scenario("timing-jitter", tmp_path, SHORT, figures=False)
    pj = out.metrics["period_jitter"]
    assert out.metrics["success"]
    assert 0.7e-4 <= pj["period_min_s"] < 0.8e-4 and 1.2e-4 < pj["period_max_s"] <= 1.3e-4
    assert np.all(np.isfinite(out.metrics["rms"]))


def test_divergence_stops_saves_partial_and_marks_it(tmp_path, capsys):
    rc = main(["run", "divergence", "--out", str(tmp_path), "--quiet", "--no-figures"])
    assert rc == 1
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["success"] is False and " s in DOF " in m["message"] and "t = " in m["message"]
    z = np.load(tmp_path / "trajectory.npz")
    assert not bool(z["complete"]) and 0 < z["zeta"].shape[0] < 20000
    assert json.loads((tmp_path / "manifest.json").read_text())["status"] == "failed"
    assert np.all(np.isfinite(z["zeta"]))


def test_interrupted_run_leaves_a_marked_readable_directory(tmp_path):
    def progress(k, n):
        if k > n // 3:
            raise KeyboardInterrupt

    out = run_scenario("paper-sim", tmp_path, SHORT, progress=progress, figures=False)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    assert out.result.info["interrupted"] and 0 < out.result.steps < 1000
    z = np.load(tmp_path / "trajectory.npz")
    assert z["zeta"].shape[0] == out.result.steps and not bool(z["complete"])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def test_eq22_violation_warns_or_fails_strict(tmp_path, capsys):
    bad = ["--set", "controller.Mbar_prime=[6,6,6,6,2,2,1,0.8,1]", "--set", SHORT[0],
           "--set", SHORT[1], "--set", SHORT[2], "--quiet", "--no-figures"]  # fmt: skip
    assert main(["run", "paper-sim", "--out", str(tmp_path / "a"), *bad]) == 0
    err = capsys.readouterr().err
    assert "Eq. (22) violated" in err and "DOF q5" in err
    assert main(["run", "paper-sim", "--out", str(tmp_path / "b"), "--strict", *bad]) == 2
    assert "Eq. (22) violated" in capsys.readouterr().err


def test_result_files_are_readable_like_plain_files(tmp_path):
    import os
    import stat

    run_scenario("paper-sim", tmp_path, SHORT, figures=False)
    mask = os.umask(0)
    os.umask(mask)
    for name in ("metrics.json", "trajectory.npz", "manifest.json"):
        mode = stat.S_IMODE((tmp_path / name).stat().st_mode)
        assert mode == 0o666 & ~mask, (name, oct(mode))
