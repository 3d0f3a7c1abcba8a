"""Figures and tables that explain themselves (issue 10)."""

from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from uvms.plotting import figures as fg
from uvms.scenarios.loader import load_scenario
from uvms.sim.result import SimResult
from uvms.studies.compare import format_table, random_sources, run_comparison

NAMES = ("x", "y", "z", "psi", "q1", "q2", "q3", "q4", "q5")


def _result(T=1e-3, N=3000, pool=False):
    t = np.arange(N) * T
    rng = np.random.default_rng(0)
    z = rng.normal(0, 1e-3, (N, 9))
    ref = np.zeros((N, 3, 9))
    ch = {}
    if pool:
        volts = 5.0 * np.sign(np.sin(t * 300))[:, None] * np.ones((1, 5))
        ch = {"thrust": rng.uniform(-10, 30, (N, 6)), "volts": volts}
    return SimResult(
        t=t, zeta=z, xi=z, zeta_meas=z, xi_meas=z, ref=ref, tau_cmd=z, tau_applied=z,
        channels=ch, dof_names=NAMES, dof_units=("m",) * 3 + ("rad",) * 6, T=T, success=True,
        message="completed", final_zeta=z[-1], final_xi=z[-1], wall_s=0.0,
    )  # fmt: skip


@pytest.fixture
def captured(monkeypatch):
    """The matplotlib figures the plotting functions save (instead of writing files)."""
    figs = []
    monkeypatch.setattr(fg, "atomic_savefig", lambda fig, path, **kw: figs.append(fig))
    return figs


def _has_band(ax, steady):
    for p in ax.patches:
        x0, x1 = p.get_extents().x0, p.get_extents().x1
        if x1 > x0 and abs(ax.transData.inverted().transform((x1, 0))[0] - steady) < 1e-6:
            return True
    return False


def test_band_label_says_why():
    assert fg.band_label(4.0, 4.0) == "t < 4 s: before disturbance onset / excluded from metrics"
    assert fg.band_label(1.0, None) == "t < 1 s: excluded from metrics (analysis.steady_from)"
    assert "onset" not in fg.band_label(1.0, 4.0)


@pytest.mark.parametrize("which", ["tracking", "errors", "effort"])
def test_grey_band_on_every_panel_and_named(which, captured):
    r = _result()
    band = fg.band_label(1.0, 1.0)
    if which == "tracking":
        fg.tracking_figure(r, "x.png", "t", 1.0, band=band)
    elif which == "errors":
        fg.errors_figure(r, "x.png", "t", 1.0, band=band)
    else:
        fg.effort_figure(r, "x.png", "t", steady_from=1.0, band=band)
    (fig,) = captured
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 9 and all(_has_band(ax, 1.0) for ax in panels)
    texts = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert band in texts


def test_ee_error_band_in_legend(captured):
    t = np.linspace(0, 10, 500)
    fg.ee_error_figure(t, np.zeros((500, 3)), "x.png", "t", 4.0, fg.band_label(4.0, 4.0))
    (fig,) = captured
    labels = [x.get_text() for x in fig.axes[0].get_legend().get_texts()]
    assert labels[0] == "t < 4 s: before disturbance onset / excluded from metrics"


def test_block_stats_by_hand():
    t = np.arange(10) * 0.1
    x = np.array([1, -1, 1, -1, 5, 5, 5, 5, 0, 9], float)
    tb, mean, lo, hi = fg.block_stats(t, x, 0.4)
    np.testing.assert_allclose(mean, [0.0, 5.0])
    np.testing.assert_allclose(lo, [-1, 5])
    np.testing.assert_allclose(hi, [1, 5])
    np.testing.assert_allclose(tb, [0.15, 0.55])


def test_pool_effort_joint_panels_show_mean_envelope_and_zoom(captured):
    r = _result(T=1e-4, N=40000, pool=True)
    fg.actuator_effort_figure(r, "x.png", "t", (-10, 30), 5.0, steady_from=1.0, band="b")
    (fig,) = captured
    joints = [ax for ax in fig.axes if ax.get_title().startswith("joint")]
    assert len(joints) == 5
    for ax in joints:
        assert _has_band(ax, 1.0)
        assert any(isinstance(c, PolyCollection) for c in ax.collections)  # the envelope
        labels = [ln.get_label() for ln in ax.lines]
        assert "mean over 250 ms" in labels
        (ins,) = ax.child_axes  # the zoom
        assert "every sample" in ins.get_title()
        mean = next(ln for ln in ax.lines if ln.get_label() == "mean over 250 ms").get_ydata()
        assert np.all(np.abs(mean) < 1.0)  # ±5 V chatter averages to ~0
    thrusters = [ax for ax in fig.axes if ax.get_title().startswith("thruster")]
    assert len(thrusters) == 6 and all(_has_band(ax, 1.0) for ax in thrusters)


SHORT = ["simulation.duration=0.3", "analysis.steady_from=0.1", "trajectory.truncate=true"]


def test_pool_limit_column_only_with_pool_actuators():
    direct = run_comparison("paper-sim", ["dtde"], overrides=SHORT)
    pool = run_comparison("pool-experiment", ["dtde"], overrides=SHORT)
    assert "over pool lim" not in format_table(direct)
    assert "over pool lim" in format_table(pool)


def test_seeds_without_randomness_warn():
    assert random_sources(load_scenario("paper-sim")) == []
    assert random_sources(load_scenario("paper-sim"), noise=1.0) == [
        "sensor noise (1x pool accuracy)"
    ]
    assert random_sources(load_scenario("paper-sim"), noise=0.0) == []
    assert random_sources(load_scenario("pool-experiment")) == ["sensor noise"]
    assert "control-period jitter" in random_sources(load_scenario("timing-jitter"))
    comp = run_comparison("paper-sim", ["dtde"], seeds=2, overrides=SHORT)
    (w,) = [w for w in comp.warnings if "--seeds" in w]
    assert "runs of each controller will be identical" in w
    assert comp.rows[0]["ee_rms_m_std"] == 0.0  # and they are
    noisy = run_comparison("pool-experiment", ["dtde"], seeds=2, overrides=SHORT)
    assert not [w for w in noisy.warnings if "--seeds" in w]
    assert noisy.rows[0]["ee_rms_m_std"] > 0


def test_pool_run_labels_which_e_p_is_table3():
    from uvms.analysis.paper_tables import format_tables, tables
    from uvms.cli.console import tracking_table

    m = {"dof_names": list(NAMES), "units": ["m"] * 3 + ["rad"] * 6, "rms": [0.0] * 9,
         "max": [0.0] * 9, "ee_rms_m": 0.015, "ee_max_m": 0.03, "steady_from_s": 1.0,
         "steps": 10, "window": "t = 1–20 s", "table3": {}}  # fmt: skip
    assert "Table 3's e_p is below" in tracking_table(m)
    del m["table3"]
    assert "Table 3" not in tracking_table(m)

    class TM:
        rms = max = np.zeros(9)
        ee_rms_m = ee_max_m = 0.01
        ee_axis_rms = ee_axis_max = np.zeros(3)

    assert "Table 3's reading" in format_tables(*tables(TM()))


# --- the figure child of `uvms run` (a second core draws tracking and errors) -----------


def _short_run():
    from uvms.scenarios.loader import build, run_setup

    setup = build(load_scenario("paper-sim"))
    return setup, run_setup(setup, duration=0.3)


def test_figures_drawn_in_the_child_are_the_bytes_drawn_here(tmp_path):
    from uvms.runs.run import _figure_jobs, _FigureHelper

    setup, result = _short_run()
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir(), there.mkdir()
    for _name, draw in _figure_jobs(setup, result, here, 0.1):
        draw()
    jobs = _figure_jobs(setup, result, there, 0.1)
    helper = _FigureHelper([j for j in jobs if j[0] in _FigureHelper.NAMES])
    for _name, draw in [j for j in jobs if j[0] not in _FigureHelper.NAMES]:
        draw()
    helper.wait()
    names = sorted(p.name for p in here.iterdir())
    assert names == ["ee_error.png", "effort.png", "errors.png", "tracking.png"]
    assert sorted(p.name for p in there.iterdir()) == names  # no temporary file left
    for n in names:
        assert (here / n).read_bytes() == (there / n).read_bytes(), n


def test_an_error_in_the_figure_child_is_raised_in_the_parent():
    from uvms.runs.run import _FigureHelper

    def full_disk():
        raise OSError(28, "No space left on device", "tracking.png")

    helper = _FigureHelper([("tracking.png", full_disk)])
    with pytest.raises(OSError, match="No space left") as info:
        helper.wait()
    assert info.value.filename == "tracking.png"


def test_no_figure_child_beside_other_threads():
    import threading

    from uvms.runs.run import _FigureHelper

    jobs = [(n, lambda: None) for n in ("tracking.png", "errors.png", "effort.png")]
    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        helper, left = _FigureHelper.start(jobs)
        assert helper is None and left == jobs  # a fork would copy this thread's locks
    finally:
        release.set()
        other.join()


def test_stop_ends_a_drawing_child_and_leaves_no_temporary_file(tmp_path):
    import time

    from uvms.io import atomic_write_with
    from uvms.runs.run import _FigureHelper

    started = tmp_path / "started"
    target = tmp_path / "tracking.png"

    def write(tmp):
        Path(tmp).write_bytes(b"half a figure")
        started.write_text("drawing")
        while True:  # a figure that never ends; stop() must end it
            time.sleep(0.05)

    helper = _FigureHelper([("tracking.png", lambda: atomic_write_with(target, write))])
    deadline = time.monotonic() + 60
    while not started.exists():  # synchronise on the file the child wrote
        assert time.monotonic() < deadline, "the child never started drawing"
        time.sleep(0.01)
    helper.stop()
    assert not helper._proc.is_alive()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["started"]  # no .tracking.png.* left


def test_no_figure_child_when_no_core_is_free(monkeypatch):
    from uvms.runs import run

    monkeypatch.setattr(run.os, "cpu_count", lambda: 2)
    monkeypatch.setattr(run.os, "getloadavg", lambda: (1.6, 1.0, 1.0))  # another job running
    assert not run._free_core()
    monkeypatch.setattr(run.os, "getloadavg", lambda: (1.2, 1.0, 1.0))  # this process alone
    assert run._free_core()
    monkeypatch.setattr(run.os, "cpu_count", lambda: 1)
    assert not run._free_core()
    jobs = [(n, lambda: None) for n in ("tracking.png", "errors.png", "effort.png")]
    assert run._FigureHelper.start(jobs) == (None, jobs)
