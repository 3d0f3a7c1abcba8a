"""Issue 20 item 4: a run with a custom model is self-contained."""

import json
import shutil

from uvms.cli import main
from uvms.model.files import builtin_path
from uvms.scenarios.loader import builtin_text

SHORT = ["--set", "simulation.duration=0.2", "--set", "analysis.steady_from=0.05",
         "--set", "trajectory.truncate=true",
         "--quiet", "--no-figures"]  # fmt: skip


def _project(tmp_path):
    """proj/s.toml naming model = "m.toml" beside it, with the URDF under alpha5/."""
    proj = tmp_path / "proj"
    proj.mkdir()
    src = builtin_path("bluerov2-heavy-alpha5")
    shutil.copy(src, proj / "m.toml")
    shutil.copytree(src.parent / "alpha5", proj / "alpha5")
    text = builtin_text("bluerov2-alpha5").replace('model = "bluerov2-heavy-alpha5"',
                                                   'model = "m.toml"')  # fmt: skip
    (proj / "s.toml").write_text(text)
    return proj


def test_a_custom_model_is_resolved_beside_the_scenario_and_copied(tmp_path, monkeypatch, capsys):
    proj = _project(tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the working directory holds no m.toml
    out = tmp_path / "run"
    assert main(["run", str(proj / "s.toml"), "--out", str(out), *SHORT]) in (0, 1)
    m = json.loads((out / "manifest.json").read_text())
    names = {f["name"] for f in m["files"]}
    assert {"model/m.toml", "model/alpha5/alpha5.urdf"} <= names
    assert m["model_copy"] == "model/m.toml"
    # the original changes (a different URDF): the run directory still means what ran
    (proj / "alpha5" / "alpha5.urdf").write_text("<robot name='broken'/>")
    shutil.rmtree(proj)
    other = tmp_path / "other"
    other.mkdir()
    monkeypatch.chdir(other)
    capsys.readouterr()
    assert main(["report", str(out), "--out", str(other / "r.html")]) == 0, capsys.readouterr().err
    assert (other / "r.html").stat().st_size > 1000


def test_a_changed_copy_of_the_model_is_refused_on_read(tmp_path, capsys):
    proj = _project(tmp_path)
    out = tmp_path / "run"
    assert main(["run", str(proj / "s.toml"), "--out", str(out), *SHORT]) in (0, 1)
    urdf = out / "model" / "alpha5" / "alpha5.urdf"
    urdf.write_text(urdf.read_text().replace('<mass value="0.429"/>', '<mass value="0.5"/>'))
    capsys.readouterr()
    assert main(["report", str(out), "--out", str(tmp_path / "r.html")]) == 2
    assert "alpha5.urdf" in capsys.readouterr().err


def _names_in(html_text):
    import re

    return [json.loads(f'"{m}"') for m in re.findall(r'"name":"((?:[^"\\]|\\.)*)"', html_text)]


def test_names_in_report_legends_and_hover_are_text_not_html(tmp_path, capsys):
    proj = _project(tmp_path)
    evil = '<a href="https://evil.example/login">CLICKME</a>'
    text = (proj / "m.toml").read_text()
    first = text.index("[[thrusters]]")
    name_at = text.index('name = "', first)
    end = text.index('"', name_at + 8)
    (proj / "m.toml").write_text(text[:name_at] + f"name = '{evil}'" + text[end + 1 :])
    s_toml = proj / "s.toml"  # an absolute model path: this test is about the names only
    s_toml.write_text(
        s_toml.read_text().replace('model = "m.toml"', f'model = "{proj / "m.toml"}"')
    )
    out = tmp_path / "run"
    assert main(["run", str(proj / "s.toml"), "--out", str(out), *SHORT]) in (0, 1)
    assert main(["report", str(out)]) == 0
    names = _names_in((out / "report.html").read_text())
    assert any("CLICKME" in n for n in names)  # the thruster is in a legend ...
    assert not any("<a " in n for n in names)  # ... as text: Plotly shows &lt;a as <a
    assert any("&lt;a href" in n for n in names)


def test_gains_that_saturate_from_the_first_step_warn_naming_the_dofs(tmp_path, capsys):
    kp = "controller.K_P=[" + ", ".join(["1e300"] * 10) + "]"
    assert main(["run", "bluerov2-alpha5", "--out", str(tmp_path / "a"), *SHORT,
                 "--set", kp]) in (0, 1)  # fmt: skip
    err = capsys.readouterr().err
    assert "saturate the actuators from the first step" in err and "axis_d (" in err
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert any("saturate" in w for w in m["warnings"])
    assert main(["run", "bluerov2-alpha5", "--out", str(tmp_path / "b"), *SHORT]) in (0, 1)
    assert "saturate" not in capsys.readouterr().err  # the shipped gains do not
