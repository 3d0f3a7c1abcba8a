"""`uvms tune` (issue 21): it writes only into its run directory, resumes, and updates the
package only when told to, from a source checkout."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import uvms
from uvms.cli import main
from uvms.runs.rundir import RunDir, RunDirError
from uvms.scenarios.loader import load_scenario

PKG = Path(uvms.__file__).resolve().parent
ROOT = PKG.parents[1]


def _snapshot(folder: Path) -> dict:
    """Every file under ``folder`` with its size and mtime (Python's and numba's caches in
    ``__pycache__`` left out: they are the interpreter's, not results)."""
    out = {}
    for p in folder.rglob("*"):
        if p.is_file() and "__pycache__" not in p.parts:
            st = p.stat()
            out[p.relative_to(folder).as_posix()] = (st.st_size, st.st_mtime_ns)
    return out


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(PKG.parent) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _uvms(*args: str) -> list[str]:
    return [sys.executable, "-m", "uvms.cli", *args]


def test_a_tiny_tune_from_another_folder_writes_only_its_out(tmp_path):
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    (cwd / "notes.txt").write_text("mine\n")
    watched = {"cwd": cwd, "package": PKG, "docs": ROOT / "docs"}
    before = {k: _snapshot(v) for k, v in watched.items()}
    args = ["tune", "--set", "clean", "--kinds", "pid", "--budget", "3", "--global", "2",
            "--rounds", "1", "--jobs", "1", "--out", "out"]  # fmt: skip
    r = subprocess.run(_uvms(*args), cwd=cwd, env=_env(), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    after = {k: _snapshot(v) for k, v in watched.items()}
    assert after["package"] == before["package"]
    assert after["docs"] == before["docs"]
    changed = {k for k in after["cwd"].keys() | before["cwd"].keys()
               if after["cwd"].get(k) != before["cwd"].get(k)}  # fmt: skip
    assert changed and all(k.startswith("out/") for k in changed), sorted(changed)
    out = cwd / "out"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["kind"] == "tune"
    assert manifest["arguments"]["kinds"] == ["pid"] and manifest["arguments"]["budget"] == 3
    names = {f["name"] for f in manifest["files"]}
    assert {"tuning-clean.json", "gains/tuned-pid-clean.toml", "tuning.md"} <= names
    record = json.loads((out / "tuning-clean.json").read_text())
    assert list(record) == ["pid"] and record["pid"]["evaluations"] == 4  # 3 + the final run
    tuned = load_scenario(str(out / "gains" / "tuned-pid-clean.toml"))
    assert tuned.controller.kind == "pid"
    assert tuned.controller.K_p == pytest.approx(record["pid"]["controller"]["K_p"], rel=1e-5)
    # a second run into the finished directory is refused, as for every verb
    r = subprocess.run(_uvms(*args), cwd=cwd, env=_env(), capture_output=True, text=True)
    assert r.returncode == 2 and "not empty" in r.stderr and "Traceback" not in r.stderr


def test_an_interrupted_evaluation_resumes_where_it_stopped(tmp_path):
    args = ["tune", "--stage", "evaluate", "--kinds", "paper,dtde", "--jobs", "1",
            "--eval-set", "simulation.duration=1.2", "--eval-set", "trajectory.truncate=true",
            "--out", "out"]  # fmt: skip
    p = subprocess.Popen(_uvms(*args), cwd=tmp_path, env=_env(), stderr=subprocess.PIPE,
                         stdout=subprocess.DEVNULL, text=True)  # fmt: skip
    seen = []
    for line in p.stderr:  # the line evaluate prints after the first row is on disk
        seen.append(line)
        if line.startswith("dtde (paper gains): cost"):
            p.send_signal(signal.SIGINT)
            break
    rest = p.stderr.read()
    assert p.wait() == 130, "".join(seen) + rest
    out = tmp_path / "out"
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"
    first = json.loads((out / "tuning-heldout.json").read_text())
    assert list(first["rows"]) == ["dtde (paper gains)"]
    with open(out / "heldout-runs.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 14 and {r["controller"] for r in rows} == {"dtde (paper gains)"}

    r = subprocess.run(_uvms(*args), cwd=tmp_path, env=_env(), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "dtde (paper gains) (resumed, skipped)" in r.stderr
    assert "dtde (paper gains): cost" not in r.stderr  # not evaluated again
    done = json.loads((out / "tuning-heldout.json").read_text())
    assert list(done["rows"]) == ["dtde (paper gains)", "dtde-tuned"]
    assert done["rows"]["dtde (paper gains)"] == first["rows"]["dtde (paper gains)"]
    assert json.loads((out / "manifest.json").read_text())["status"] == "complete"
    assert "| dtde-tuned | none |" in (out / "tuning.md").read_text()


def test_update_package_is_refused_from_an_installed_package(tmp_path, monkeypatch, capsys):
    import uvms.cli.tune as tune_verb

    monkeypatch.setattr(tune_verb, "source_checkout", lambda: None)
    out = tmp_path / "out"
    assert main(["tune", "--stage", "report", "--update-package", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "installed package" in err and "--update-package" in err
    assert not out.exists()  # refused before anything was written
    assert main(["tune", "--update-package", "--no-write", "--out", str(out)]) == 2
    assert "contradict" in capsys.readouterr().err


def test_update_package_copies_the_results_into_a_checkout(tmp_path):
    from uvms.cli.tune import _update_package, write_record

    root, out = tmp_path / "checkout", tmp_path / "out"
    (root / "src" / "uvms" / "scenarios" / "gains").mkdir(parents=True)
    (root / "docs" / "studies" / "figures").mkdir(parents=True)
    write_record(root / "docs" / "studies" / "figures" / "tuning-clean.json", {"tdc": {"a": 1}})
    (out / "gains").mkdir(parents=True)
    (out / "gains" / "tuned-pid-clean.toml").write_text("# gains\n")
    write_record(out / "tuning-clean.json", {"pid": {"b": 2}})
    written = _update_package(out, root, "clean", "tune")
    gain = root / "src" / "uvms" / "scenarios" / "gains" / "tuned-pid-clean.toml"
    assert gain in written and gain.read_text() == "# gains\n"
    record = json.loads((root / "docs" / "studies" / "figures" / "tuning-clean.json").read_text())
    assert record == {"tdc": {"a": 1}, "pid": {"b": 2}}  # the other kinds kept


def test_a_run_directory_resumes_only_with_the_same_arguments(tmp_path):
    meta = {"kind": "tune", "arguments": {"budget": 3}}
    rd = RunDir(tmp_path, meta=meta, resume=True).open()
    (tmp_path / "partial.json").write_text("{}")
    rd.finish("interrupted")
    again = RunDir(tmp_path, meta=meta, resume=True).open()
    assert again.resumed and (tmp_path / "partial.json").is_file()
    again.finish("interrupted")
    other = {"kind": "tune", "arguments": {"budget": 4}}
    with pytest.raises(RunDirError, match="budget: 3 then, 4 now"):
        RunDir(tmp_path, meta=other, resume=True).open()
    with pytest.raises(RunDirError, match="not empty"):  # without resume: the usual refusal
        RunDir(tmp_path, meta=meta).open()
