"""The tuned gain sets live in uvms/scenarios/gains/, apart from the scenarios, and load."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from uvms.actuation.motors import paper_joint_drives
from uvms.cli import main
from uvms.errors import UnknownScenarioError
from uvms.scenarios.loader import builtin_names, load_scenario
from uvms.studies.controllers import resolve_controllers
from uvms.studies.gainsets import gain_names, gain_path, gain_table, load_gain_set
from uvms.studies.tuning import search_spaces

KINDS = tuple(search_spaces())
K_V = np.concatenate([np.ones(4), paper_joint_drives().stall_torque_per_volt])


def test_list_shows_scenarios_only(capsys):
    assert main(["list"]) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert names == builtin_names()
    assert not [n for n in names if n.startswith("tuned-")]
    assert {"paper-sim", "pool-experiment", "pool-tuning"} <= set(names)


def test_list_gains_lists_every_set(capsys):
    assert main(["list", "--gains"]) == 0
    out = capsys.readouterr().out
    for name in gain_names():
        assert name in out
    for kind in KINDS:
        for suffix in ("", "-clean", "-pool"):
            assert f"tuned-{kind}{suffix}" in gain_names()


def test_gain_sets_and_scenarios_are_disjoint():
    assert not set(gain_names()) & set(builtin_names())
    # not listed as a scenario, but still loadable (and runnable) by name
    assert load_scenario("tuned-tdc") == load_gain_set("tuned-tdc")


@pytest.mark.parametrize("name", gain_names())
def test_every_gain_set_loads(name):
    sc = load_gain_set(name)
    assert sc.name == name
    assert sc.controller.kind == name.split("-")[-1 if name.startswith("bluerov2") else 1]
    assert Path(gain_path(name)).is_file()


def test_unknown_gain_set_names_the_valid_ones():
    with pytest.raises(UnknownScenarioError, match="tuned-tdc-clean.*Did you mean 'tuned-tdc'"):
        gain_path("tuned-tdcc")


def test_package_data_ships_the_gain_files():
    root = Path(__file__).resolve().parents[1]
    data = tomllib.loads((root / "pyproject.toml").read_text())
    assert "scenarios/gains/*.toml" in data["tool"]["setuptools"]["package-data"]["uvms"]


def test_pool_sets_are_tuned_on_pool_tuning_with_volts_on_the_joints():
    for kind in KINDS:
        sc = load_gain_set(f"tuned-{kind}-pool")
        assert sc.actuation.kind == "pool" and sc.sensing.kind == "pool"
        assert sc.controller.T == load_scenario("pool-tuning").controller.T
        assert list(sc.controller.controlled) == [False, False] + [True] * 7


def test_compare_on_pool_experiment_uses_the_pool_set_unchanged():
    sc = load_scenario("pool-experiment")
    rows = resolve_controllers(["dtde-tuned", "tdc", "pid", "ctc", "ctc+30"], sc)
    assert [r.source.split()[0] for r in rows[:4]] == [
        "tuned-dtde-pool", "tuned-tdc-pool", "tuned-pid-pool", "tuned-ctc-pool",
    ]  # fmt: skip
    assert rows[4].source.startswith("tuned-ctc-pool,")
    # the file's gains are already in volts: the compare row has them as they are
    for row, key in ((rows[0], "Mbar_prime"), (rows[1], "Mbar"), (rows[2], "K_p")):
        own = getattr(load_gain_set(row.source.split()[0]).controller, key)
        assert np.allclose(getattr(row.config, key), own, rtol=1e-12)


def test_torque_units_scale_only_volt_entries():
    v = gain_table("tuned-tdc-pool")
    t = gain_table("tuned-tdc-pool", torque_units=True)
    assert np.allclose(t["Mbar"], np.asarray(v["Mbar"]) * K_V)
    assert t["K_P"] == v["K_P"]
    clean = gain_table("tuned-tdc-clean")
    assert gain_table("tuned-tdc-clean", torque_units=True) == clean  # no drives: unchanged


def test_forced_sets_and_gain_names_as_tokens():
    paper = load_scenario("paper-sim")
    rows = resolve_controllers(["tdc-pool", "tuned-pid-clean", "smc-robust"], paper)
    assert rows[0].source.startswith("tuned-tdc-pool")
    assert rows[1].source.startswith("tuned-pid-clean")
    assert rows[2].source.startswith("tuned-smc ")
    # on paper-sim (no drives) a pool set's joint entries are back in N·m
    assert np.allclose(rows[0].config.Mbar, np.asarray(gain_table("tuned-tdc-pool")["Mbar"]) * K_V)
