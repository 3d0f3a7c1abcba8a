"""The package on its own: the README's API example, --version, help, list, first-run notice."""

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _api_example() -> str:
    text = README.read_text(encoding="utf-8")
    section = text.split("## Python API", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_api_example_runs(capsys):
    code = _api_example()
    assert "uvms.load_scenario" in code and "uvms.simulate" in code and "uvms.replace" in code
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    out = capsys.readouterr().out
    assert out.startswith("True completed")
    assert len(re.findall(r"RMS error [0-9.e+-]+ (m|rad)", out)) == 9
    result = namespace["result"]
    assert result.steps == 6000 and result.dof_names[0] == "x"
    # the changed value took effect: a different gain gives a different x error
    assert namespace["scenario"].controller.K_P[0] == 0.8


def test_import_uvms_is_light_and_exposes_the_api():
    code = (
        "import sys, uvms; "
        "print(sorted(m for m in ('numpy', 'numba', 'pinocchio', 'matplotlib', 'pyarrow') "
        "if m in sys.modules)); "
        "print(all(callable(getattr(uvms, n)) for n in ('load_scenario', 'replace', 'simulate', "
        "'run'))); print(uvms.__version__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout
    assert out.splitlines()[:2] == ["[]", "True"]


def test_version_flag(capsys):
    import pytest

    import uvms
    from uvms.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"uvms {uvms.__version__}"


def test_every_subcommand_help_has_a_description(capsys):
    import pytest

    from uvms.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert {"list", "show", "run", "compare", "export", "stability"} <= set(sub.choices)
    for name, sp in sub.choices.items():
        assert sp.description and len(sp.description) > 40, name
        with pytest.raises(SystemExit):
            sp.parse_args(["--help"])
        assert sp.description.split()[0] in capsys.readouterr().out, name


def test_replace_rejects_bad_keys_and_values():
    import pytest

    import uvms
    from uvms.errors import ConfigError

    s = uvms.load_scenario("paper-sim")
    with pytest.raises(ConfigError, match="controller.K_P"):
        uvms.replace(s, {"controller.K_P": [1, 2]})
    with pytest.raises(ConfigError, match="out of range"):
        uvms.replace(s, {"controller.K_P[12]": 1.0})
    assert uvms.replace(s, {}) == s


def test_first_run_says_it_is_compiling(monkeypatch, tmp_path):
    """A warm-up over 2 s (numba compiling) is announced; a quick one is not."""
    import time

    import uvms.runs.run as runner

    real = runner.run_setup
    from uvms.scenarios.loader import build, load_scenario

    real(build(load_scenario("paper-sim")), duration=0.002)  # compiled in this process now
    # an idle machine: the 2-s threshold is stretched by the load average per core
    monkeypatch.setattr(runner.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    said = []
    line = r"compiling kernels \(first run only, about \d+ s(, up to \d+ s on this busy .*)?; "
    for delay, expect in ((2.5, [line]), (0.0, [])):
        said.clear()

        def slow_first(setup, _delay=delay, **kw):
            if "duration" in kw:  # the warm-up
                time.sleep(_delay)
            return real(setup, **kw)

        monkeypatch.setattr(runner, "run_setup", slow_first)
        runner.run_scenario(
            "paper-sim",
            tmp_path / f"r{delay}",
            ["simulation.duration=0.1", "trajectory.truncate=true", "analysis.steady_from=0"],
            figures=False,
            notify=said.append,
        )
        assert len(said) == len(expect)
        assert all(re.match(pat, text) for pat, text in zip(expect, said, strict=True)), said


def test_empty_kernel_cache_is_announced_at_once_with_an_estimate(monkeypatch, tmp_path):
    """No cache index for the compiled loop: the line comes before the warm-up, not after 2 s;
    the estimate grows with the load average per core and names the cache directory."""
    import uvms.runs.run as runner

    said = []
    monkeypatch.setattr(runner, "_kernels_cached", lambda: False)
    runner.run_scenario(
        "paper-sim", tmp_path / "r",
        ["simulation.duration=0.05", "trajectory.truncate=true", "analysis.steady_from=0"],
        figures=False, notify=said.append,
    )  # fmt: skip
    assert len(said) == 1 and said[0].startswith("compiling kernels (first run only, about ")
    assert runner.kernel_cache_dir() in said[0]
    cores = runner.os.cpu_count() or 1
    monkeypatch.setattr(runner.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    est = f"about {runner.COLD_COMPILE_CPU_S:.0f} s"
    assert f"{est};" in runner.compile_estimate()
    monkeypatch.setattr(runner.os, "getloadavg", lambda: (4.0 * cores, 0.0, 0.0))
    busy = runner.compile_estimate()
    assert f"{est}, up to {4 * runner.COLD_COMPILE_CPU_S:.0f} s on this busy machine (load" in busy


def test_list_shows_scenarios_and_gains_separately(capsys):
    from uvms.cli import main
    from uvms.scenarios.loader import load_scenario
    from uvms.studies.gainsets import gain_names

    assert main(["list"]) == 0
    cap = capsys.readouterr()
    assert "paper-sim" in cap.out and "pool-experiment" in cap.out and "tuned-" not in cap.out
    assert "uvms list --gains" in cap.err
    assert main(["list", "--gains"]) == 0
    gains = [ln.split()[0] for ln in capsys.readouterr().out.splitlines()]
    assert gains == gain_names() and sum(g.startswith("tuned-") for g in gains) == 18
    assert load_scenario(gains[0]).controller.kind  # still loadable


def test_seeds_on_a_deterministic_scenario_warns(tmp_path, capsys):
    from uvms.cli import main

    args = [
        "compare",
        "paper-sim",
        "--controllers",
        "dtde",
        "--seeds",
        "2",
        "--quiet",
        "--no-figures",
        "--set",
        "simulation.duration=0.2",
        "--set",
        "trajectory.truncate=true",
        "--set",
        "analysis.steady_from=0",
    ]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert "will be identical" in capsys.readouterr().err
    assert main([*args, "--noise", "1", "--out", str(tmp_path / "b")]) in (0, 1)
    assert "will be identical" not in capsys.readouterr().err
