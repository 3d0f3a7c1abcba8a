"""Issue 20: sweeps under hostile input and load (items 12, 14, 15, 16, 17)."""

import signal
import subprocess
import sys
import textwrap

import pytest

from uvms.cli import main
from uvms.studies.sweep.spec import SpecError, expand, load_spec

SHORT = """
[set]
"simulation.duration" = 0.2
"trajectory.truncate" = true
"analysis.steady_from" = 0.05
"""


def spec_file(tmp_path, body: str, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return p


def _err(capsys):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


# --- item 16: sweep size and workers -------------------------------------------


def test_a_grid_over_the_limit_is_refused_before_expanding(tmp_path, capsys):
    values = "[" + ", ".join(str(0.001 * (i + 1)) for i in range(1000)) + "]"
    f = spec_file(tmp_path, f"""
        scenario = "paper-sim"
        [grid]
        "controller.K_P[0]" = {values}
        "controller.K_D[0]" = {values}
    """)  # fmt: skip
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = _err(capsys)
    assert "1,000,000 runs" in err and "10,000" in err and "--max-runs 1000000" in err
    assert not (tmp_path / "o").exists()


def test_a_grid_of_ten_to_the_fifteen_points_is_refused(tmp_path, capsys):
    values = "[" + ", ".join(str(float(i + 1)) for i in range(1000)) + "]"
    keys = "\n".join(f'"controller.K_P[{i}]" = {values}' for i in range(5))
    f = spec_file(tmp_path, 'scenario = "paper-sim"\n[grid]\n' + keys)
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "1,000,000,000,000,000 runs" in _err(capsys)


def test_max_runs_moves_the_limit(tmp_path):
    f = spec_file(tmp_path, """
        scenario = "paper-sim"
        seeds = 3
        [grid]
        "controller.T" = [0.0005, 0.001]
    """)  # fmt: skip
    spec, here = load_spec(f)
    with pytest.raises(SpecError, match="6 runs .*over the limit of 5.*--max-runs 6"):
        expand(spec, here, max_runs=5)
    assert len(expand(spec, here, max_runs=6).runs) == 6


def test_workers_are_capped_at_what_fits_in_memory(tmp_path, capsys, monkeypatch):
    import uvms.sim.simulator as sim
    from uvms.studies.sweep.engine import WORKER_BYTES, cap_workers
    from uvms.studies.sweep.spec import expand, load_spec

    f = spec_file(tmp_path, 'scenario = "paper-sim"\n' + SHORT)
    spec, here = load_spec(f)
    base = expand(spec, here).base[None]
    monkeypatch.setattr(sim, "available_memory", lambda: int(3.5 * WORKER_BYTES))
    said = []
    n = cap_workers(1000, base, 5000, said.append)
    assert n == 2 and "--workers 1000" in said[0] and "fits 2; using 2" in said[0]
    assert cap_workers(1000, base, 1, said.append) == 1  # never more workers than runs


# --- item 14: messages that name the user's key --------------------------------


def test_base_instead_of_scenario_names_the_key(tmp_path, capsys):
    f = spec_file(tmp_path, 'base = "paper-sim"\n[grid]\n"controller.T" = [0.001]\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "o")]) == 2
    err = _err(capsys)
    assert "unknown key 'base' (did you mean 'scenario'?)" in err
    assert "grid_scale" not in err and "Field required" not in err


def test_a_missing_scenario_key_says_so(tmp_path, capsys):
    f = spec_file(tmp_path, '[grid]\n"controller.T" = [0.001]\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "o")]) == 2
    err = _err(capsys)
    assert "needs scenario = " in err and "grid_scale" not in err


def test_a_waypoints_trajectory_without_segments_names_the_key(tmp_path, capsys):
    import re

    from uvms.scenarios.loader import builtin_text

    text = builtin_text("paper-sim")
    text = re.sub(r"(?ms)^\[\[trajectory\.segments\]\].*?(?=^\[(?!\[trajectory\.segments))", "",
                  text)  # fmt: skip
    assert "[[trajectory.segments]]" not in text
    (tmp_path / "s.toml").write_text(text)
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 2
    err = _err(capsys)
    assert "trajectory.segments" in err and "poses must be" not in err


# --- item 12: encodings and corrupt tables ---------------------------------------


def test_non_utf8_sweep_file_and_sweep_scenario_are_one_message(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_bytes(b'# \xff\xfe\nscenario = "paper-sim"\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "not UTF-8" in _err(capsys)
    (tmp_path / "base.toml").write_bytes(b"# \xff\nname = 'x'\n")
    g = spec_file(tmp_path, 'scenario = "base.toml"\n', name="g.toml")
    assert main(["sweep", str(g), "--out", str(tmp_path / "o2")]) == 2
    assert "not UTF-8" in _err(capsys)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    f = spec_file(d, 'scenario = "paper-sim"\n[grid]\n"controller.K_P[0]" = [0.3, 0.4]\n'
                  + SHORT)  # fmt: skip
    from uvms.studies.sweep.engine import run_sweep

    run_sweep(f, d / "o", in_process=True, quiet=True, figures=False)
    return f, d / "o"


def _copy_sweep(swept, tmp_path):
    import shutil

    f, out = swept
    shutil.copy(f, tmp_path / "s.toml")
    shutil.copytree(out, tmp_path / "o")
    return tmp_path / "s.toml", tmp_path / "o"


@pytest.mark.parametrize("verb", ["show", "plot", "resume"])
def test_a_corrupt_results_parquet_is_one_message(swept, tmp_path, capsys, verb):
    f, out = _copy_sweep(swept, tmp_path)
    p = out / "results.parquet"
    p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])
    args = {"show": ["sweep", "show", str(out)], "plot": ["sweep", "plot", str(out)],
            "resume": ["sweep", str(f), "--out", str(out), "--quiet"],
            "report": ["report", str(out), "--out", str(tmp_path / "r.html")]}[verb]  # fmt: skip
    assert main(args) == 2
    assert "results.parquet" in _err(capsys)


def test_a_truncated_trajectory_parquet_is_one_message_on_export(tmp_path, capsys):
    out = tmp_path / "run"
    sets = ["simulation.duration=0.2", "trajectory.truncate=true", "analysis.steady_from=0.05"]
    args = [a for k in sets for a in ("--set", k)]
    assert main(["run", "paper-sim", "--out", str(out), "--quiet", "--no-figures", *args]) == 0
    p = out / "trajectory.parquet"
    p.write_bytes(p.read_bytes()[:1000])
    capsys.readouterr()
    code = main(["export", str(out), "--to", "csv", "--out", str(tmp_path / "t.csv"),
                 "--no-verify"])  # fmt: skip
    assert code == 2 and "trajectory.parquet" in _err(capsys)


# --- item 17: a sweep folder is locked and never mixed --------------------------


@pytest.mark.parametrize("what", ["user", "run"])
def test_a_sweep_into_a_folder_that_is_not_a_sweep_is_refused(tmp_path, capsys, what):
    out = tmp_path / "o"
    out.mkdir()
    if what == "user":
        (out / "thesis.tex").write_text("precious")
    else:
        (out / "manifest.json").write_text('{"status": "complete", "kind": "run", "files": []}')
    f = spec_file(tmp_path, 'scenario = "paper-sim"\n' + SHORT)
    assert main(["sweep", str(f), "--out", str(out), "--quiet"]) == 2
    err = _err(capsys)
    assert "not empty" in err and ("not a sweep directory" in err or "run directory" in err)
    assert not (out / "sweep.json").exists()


HOLD = """
import sys
import uvms.studies.sweep.engine as e
real = e._check_dir
def held(*a, **k):
    rows = real(*a, **k)
    print("HOLDING", flush=True)
    sys.stdin.readline()
    return rows
e._check_dir = held
from uvms.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_second_sweep_into_a_running_sweeps_folder_is_refused(tmp_path, capsys):
    f = spec_file(tmp_path, 'scenario = "paper-sim"\n' + SHORT)
    out = tmp_path / "o"
    first = subprocess.Popen(
        [sys.executable, "-c", HOLD, "sweep", str(f), "--out", str(out), "--quiet",
         "--no-figures", "--workers", "1"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert first.stdout.readline().strip() == "HOLDING", first.stderr.read()
        # the first sweep holds DIR (it is past its checks, before any run)
        assert main(["sweep", str(f), "--out", str(out), "--quiet", "--no-figures"]) == 2
        assert "in use by another uvms run" in _err(capsys)
    finally:
        first.kill()
        first.wait()


# --- items 15, 16: interrupts and warnings -------------------------------------

STOP_AFTER_FIRST = """
import sys
import uvms.studies.sweep.engine as e
real = e._Progress.update
def update(self, status):
    real(self, status)
    print("RESULT", flush=True)
    sys.stdin.readline()
e._Progress.update = update
from uvms.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_sigterm_mid_sweep_is_quiet_and_resumable(tmp_path):
    f = spec_file(tmp_path, """
        scenario = "paper-sim"
        [grid]
        "controller.K_P[0]" = [0.2, 0.25, 0.3, 0.35, 0.4, 0.45]
    """ + SHORT)  # fmt: skip
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-c", STOP_AFTER_FIRST, "sweep", str(f), "--out", str(out), "--quiet",
         "--no-figures", "--workers", "2"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdout.readline().strip() == "RESULT"  # one run is done, others are running
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "CRITICAL" not in err, err
    assert "sweep interrupted" in err
    assert err.strip().count("\n") <= 1, err


def test_a_worker_warning_is_a_row_warning_not_a_source_line(tmp_path, capfd):
    # disturbance onset 4 s after a 0.2 s run: a UserWarning at build time
    f = spec_file(tmp_path, 'scenario = "paper-sim"\n[grid]\n"controller.K_P[0]" = [0.3]\n'
                  + SHORT)  # fmt: skip
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--quiet", "--no-figures",
                 "--workers", "1"]) == 0  # fmt: skip
    err = capfd.readouterr().err
    assert "UserWarning" not in err and ".py:" not in err, err


def test_a_changed_results_parquet_is_refused_on_resume(swept, tmp_path, capsys):
    import pyarrow.parquet as pq

    f, out = _copy_sweep(swept, tmp_path)
    p = out / "results.parquet"
    t = pq.read_table(p)
    # a valid table with one value changed by hand
    col = t.column_names.index("controller.K_P[0]")
    t = t.set_column(col, "controller.K_P[0]", [[0.3, 0.45]])
    pq.write_table(t, p)
    assert main(["sweep", str(f), "--out", str(out), "--quiet", "--no-figures"]) == 2
    err = _err(capsys)
    assert "results.parquet" in err and "sha256" in err and "--no-verify" in err
    args = ["sweep", str(f), "--out", str(out), "--quiet", "--no-figures", "--no-verify"]
    assert main(args) == 0
    assert "warning: --no-verify" in _err(capsys)
    assert pq.read_metadata(p).num_rows == 2
