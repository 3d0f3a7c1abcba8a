"""`uvms compare` on the sweep engine: seeds in parallel, spread in the overlays."""

import numpy as np
import pytest
from _helpers import same_result

from uvms.scenarios.loader import build, load_scenario, run_setup
from uvms.sensing.scaled import ScaledPoolSensing
from uvms.studies.compare import run_comparison, write_comparison

SHORT = ["simulation.duration=0.6", "analysis.steady_from=0.2", "trajectory.truncate=true"]


def test_parallel_seeds_equal_serial_seeds_and_figures_show_every_seed(tmp_path):
    kw = dict(seeds=3, noise=1.0, overrides=SHORT)
    serial = run_comparison("paper-sim", ["pid", "tdc"], **kw)
    parallel = run_comparison("paper-sim", ["pid", "tdc"], workers=2, **kw)
    for a, b in zip(serial.rows, parallel.rows, strict=True):
        assert a["controller"] == b["controller"]
        assert same_result(a["per_seed"], b["per_seed"])
        assert a["seeds"] == [0, 1, 2]
        assert a["ee_rms_m_std"] > 0  # the seeds differ
    # every seed's trace reaches the figures, not only the first one
    tr = parallel.traces["pid"]
    assert len(tr) == 3 and not np.array_equal(tr[0]["error"], tr[1]["error"])
    paths = write_comparison(parallel, tmp_path)
    assert {p.name for p in paths} >= {"errors_overlay.png", "effort_overlay.png",
                                       "ee_error_overlay.png"}  # fmt: skip
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_seeds_on_a_deterministic_scenario_warn():
    comp = run_comparison("paper-sim", ["pid"], seeds=2, overrides=SHORT)
    assert any("every seed gives the same run" in w for w in comp.warnings)
    assert comp.rows[0]["ee_rms_m_std"] == 0.0
    noisy = run_comparison("paper-sim", ["pid"], seeds=2, noise=1.0, overrides=SHORT)
    assert not any("same run" in w for w in noisy.warnings)


def test_scaled_pool_sensing_kind_is_the_compare_noise_stage():
    """[sensing] kind = "scaled_pool" builds the stage `compare --noise` uses, seed for seed."""
    sets = ['sensing.kind="scaled_pool"', "sensing.noise_scale=2.0",
            "sensing.velocity_cutoff_hz=[50.0, 500.0]"]  # fmt: skip
    sc = load_scenario("paper-sim", SHORT + sets)
    setup = build(sc)
    assert isinstance(setup.sensing, ScaledPoolSensing)
    assert setup.sensing.scale == 2.0
    np.testing.assert_array_equal(setup.sensing.velocity_cutoff_hz, [50.0] * 4 + [500.0] * 5)
    by_file = run_setup(setup, seed=4)
    comp = run_comparison("paper-sim", ["dtde"], noise=2.0, velocity_cutoff_hz=[50.0, 500.0],
                          overrides=SHORT + ["simulation.seed=4"])  # fmt: skip
    stride = max(1, by_file.steps // 1500)
    np.testing.assert_array_equal(comp.traces["dtde"][0]["error"], by_file.error[::stride])


@pytest.mark.parametrize(
    "setting, msg",
    [("sensing.velocity_cutoff_hz=[1.0, 2.0, 3.0]", "9, 7"),
     ("sensing.dropout_rate=0.1", "dropout_rate")],
)  # fmt: skip
def test_scaled_pool_rejects_what_it_cannot_do(setting, msg):
    from uvms.errors import ConfigError

    with pytest.raises(ConfigError, match=msg):
        load_scenario("paper-sim", ['sensing.kind="scaled_pool"', setting])
