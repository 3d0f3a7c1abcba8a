"""Issue 20, data loss: --overwrite, export/animate targets, sha256 checks, names as paths."""

import json
import shutil

import pytest

from uvms.cli import main

SHORT = ["--set", "simulation.duration=0.3", "--set", "trajectory.truncate=true",
         "--set", "analysis.steady_from=0.1", "--quiet", "--no-figures"]  # fmt: skip


def _err(capsys):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


@pytest.fixture(scope="module")
def made_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("hostile") / "run"
    assert main(["run", "paper-sim", "--out", str(out), *SHORT]) == 0
    return out


@pytest.fixture
def run(made_run, tmp_path):
    d = tmp_path / "run"
    shutil.copytree(made_run, d)
    return d


# --- item 1: --overwrite clears only what a uvms run wrote -------------------


@pytest.mark.parametrize("manifest", ['{"hello": "world"}', "garbage{", ""])
def test_overwrite_refuses_a_folder_whose_manifest_is_not_uvms(tmp_path, capsys, manifest):
    (tmp_path / "manifest.json").write_text(manifest)
    (tmp_path / "thesis.tex").write_text("precious")
    (tmp_path / ".git").mkdir()
    (tmp_path / ".git" / "HEAD").write_text("ref: refs/heads/main")
    assert main(["run", "paper-sim", "--out", str(tmp_path), "--overwrite", *SHORT]) == 2
    assert "not a uvms run directory" in _err(capsys)
    assert (tmp_path / "thesis.tex").read_text() == "precious"
    assert (tmp_path / ".git" / "HEAD").is_file()
    assert (tmp_path / "manifest.json").read_text() == manifest


def test_overwrite_refuses_a_run_folder_holding_a_foreign_file(run, capsys):
    (run / "notes.txt").write_text("mine")
    (run / "sub").mkdir()
    (run / "sub" / "data.csv").write_text("1,2")
    assert main(["run", "paper-sim", "--out", str(run), "--overwrite", *SHORT]) == 2
    err = _err(capsys)
    assert "'notes.txt' is not a file of this uvms run" in err
    assert (run / "notes.txt").is_file() and (run / "sub" / "data.csv").is_file()
    assert (run / "trajectory.npz").is_file()  # nothing was removed


def test_overwrite_refuses_a_manifest_whose_listed_file_is_gone(run, capsys):
    (run / "metrics.json").unlink()
    assert main(["run", "paper-sim", "--out", str(run), "--overwrite", *SHORT]) == 2
    assert "'metrics.json' is missing" in _err(capsys)


def test_overwrite_never_clears_through_a_symlink(run, tmp_path, capsys):
    link = tmp_path / "link"
    link.symlink_to(run, target_is_directory=True)
    before = sorted(p.name for p in run.iterdir())
    assert main(["run", "paper-sim", "--out", str(link), "--overwrite", *SHORT]) == 2
    assert "symbolic link" in _err(capsys)
    assert sorted(p.name for p in run.iterdir()) == before


def test_overwrite_still_clears_a_genuine_run(run, capsys):
    assert main(["run", "paper-sim", "--out", str(run), "--overwrite", *SHORT]) == 0
    assert json.loads((run / "manifest.json").read_text())["status"] == "complete"


# --- item 2: export / animate never write over a run's files ------------------


@pytest.mark.parametrize(("to", "name"), [("csv", "manifest.json"), ("mat", "trajectory.npz"),
                                          ("csv", "metrics.json")])  # fmt: skip
def test_export_refuses_to_write_over_the_runs_own_files(run, capsys, to, name):
    before = (run / name).read_bytes()
    assert main(["export", str(run), "--to", to, "--out", str(run / name)]) == 2
    assert f"the run's own {name}" in _err(capsys)
    assert (run / name).read_bytes() == before
    assert main(["export", str(run), "--to", to, "--out", str(run / name), "--overwrite"]) == 2
    assert (run / name).read_bytes() == before


def test_export_refuses_an_existing_file_unless_overwrite(run, tmp_path, capsys):
    other = tmp_path / "keep.csv"
    other.write_text("precious")
    assert main(["export", str(run), "--to", "csv", "--out", str(other)]) == 2
    assert "exists already; pass --overwrite" in _err(capsys)
    assert other.read_text() == "precious"
    assert main(["export", str(run), "--to", "csv", "--out", str(other), "--overwrite"]) == 0
    assert other.read_text().startswith('"t_s"')


def test_animate_refuses_to_write_over_the_runs_own_files(run, capsys):
    before = (run / "trajectory.npz").read_bytes()
    out = str(run / "trajectory.npz")
    assert main(["animate", str(run), "--out", out, "--quiet", "--no-posture"]) == 2
    assert "the run's own trajectory.npz" in _err(capsys)
    assert (run / "trajectory.npz").read_bytes() == before


def test_animate_refuses_an_existing_file_unless_overwrite(run, tmp_path, capsys):
    other = tmp_path / "a.gif"
    other.write_bytes(b"precious")
    assert main(["animate", str(run), "--out", str(other), "--quiet", "--no-posture"]) == 2
    assert "exists already" in _err(capsys)
    assert other.read_bytes() == b"precious"


# --- item 3: sha256 checked on read ------------------------------------------


def _tamper(run, name):
    p = run / name
    data = bytearray(p.read_bytes())
    data[-1] ^= 1
    p.write_bytes(bytes(data))


@pytest.mark.parametrize("verb", [["export", "--to", "csv"], ["report"],
                                  ["animate", "--quiet", "--no-posture"]])  # fmt: skip
def test_a_tampered_file_is_refused_on_read(run, tmp_path, capsys, verb):
    _tamper(run, "scenario.toml")
    ext = {"export": "csv", "report": "html", "animate": "gif"}[verb[0]]
    out = ["--out", str(tmp_path / f"o.{ext}")]
    assert main([verb[0], str(run), *verb[1:], *out]) == 2
    err = _err(capsys)
    assert "scenario.toml" in err and "sha256" in err and "--no-verify" in err


def test_no_verify_reads_it_with_a_warning(run, tmp_path, capsys):
    _tamper(run, "metrics.json")
    out = str(tmp_path / "t.csv")
    assert main(["export", str(run), "--to", "csv", "--out", out, "--no-verify"]) == 0
    assert "warning: --no-verify" in _err(capsys)


# --- item 5: a scenario name is an identifier, never a path --------------------


@pytest.mark.parametrize("name", ["../../escaped/x", "/tmp/abs", "a/b", "..", "a\\b", ""])
def test_a_scenario_name_that_is_a_path_is_refused(tmp_path, capsys, monkeypatch, name):
    from uvms.scenarios.loader import builtin_text

    monkeypatch.chdir(tmp_path)
    text = builtin_text("paper-sim")
    import re

    text = re.sub(r'(?m)^name = ".*"$', f"name = {json.dumps(name)}", text, count=1)
    (tmp_path / "s.toml").write_text(text)
    assert main(["run", "s.toml", *SHORT]) == 2
    err = _err(capsys)
    assert "name" in err
    assert not any(p.name.startswith("x-") for p in tmp_path.parent.rglob("x-*"))
    assert not (tmp_path / "runs").exists()
