"""Issue 10's correctness defects: compare = run, the disturbance sign, the metrics window."""

import json
from dataclasses import dataclass

import numpy as np
import pytest

from uvms.actuation.motors import paper_joint_drives
from uvms.runs.run import run_scenario
from uvms.scenarios.loader import builtin_names, load_scenario
from uvms.sim.disturbances import Disturbance, SineDisturbance, external_force
from uvms.sim.simulator import simulate
from uvms.studies.compare import run_comparison
from uvms.studies.controllers import resolve_controllers


def _short(name: str) -> list[str]:
    """Overrides that cut a built-in to a cheap run (a few thousand steps)."""
    sc = load_scenario(name)
    dur = 0.3 if sc.controller.T < 5e-4 else 1.0
    return [f"simulation.duration={dur}", f"analysis.steady_from={dur / 3}",
            "trajectory.truncate=true"]  # fmt: skip


@pytest.mark.parametrize("name", builtin_names())
def test_compare_dtde_row_is_the_scenario_run(name, tmp_path):
    """`uvms compare NAME --controllers dtde` (or NAME's own controller) = `uvms run NAME`."""
    over = _short(name)
    sc = load_scenario(name, over)
    token = "dtde" if sc.controller.kind == "dtde" else name
    comp = run_comparison(name, [token], overrides=over)
    run = run_scenario(name, tmp_path / "run", over, figures=False)
    entry = resolve_controllers([token], sc)[0]
    assert entry.config == sc.controller  # gains, T and mask untouched (no second V conversion)
    (a,), b = comp.traces[token], run.result  # one seed: its (decimated) trace
    assert comp.rows[0]["success"] == b.success
    stride = max(1, b.steps // 1500)  # the trace's decimation (uvms.studies.sweep.execute)
    np.testing.assert_array_equal(a["t"], b.t[::stride])
    np.testing.assert_allclose(a["error"], b.error[::stride], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["tau"], b.tau_applied[::stride], rtol=0, atol=1e-12)
    row, m = comp.rows[0], run.metrics
    np.testing.assert_allclose(row["rms"], m["rms"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(row["max"], m["max"], rtol=1e-12, atol=1e-15)


def test_pool_dtde_gains_stay_in_volts():
    sc = load_scenario("pool-experiment")
    entry = resolve_controllers(["dtde"], sc)[0]
    assert list(entry.config.Mbar_prime) == [0, 0, 0.15, 0.02, 0.30, 0.30, 0.30, 0.15, 0.20]
    # a force-unit set (tuned on direct actuation) is still converted to volts
    tuned = resolve_controllers(["dtde-tuned-clean"], sc)[0]
    raw = load_scenario("tuned-dtde-clean").controller
    k_v = paper_joint_drives().stall_torque_per_volt
    np.testing.assert_allclose(tuned.config.Mbar_prime[4:], np.divide(raw.Mbar_prime[4:], k_v))


def test_model_error_rows_name_the_gain_set_they_load():
    sc = load_scenario("paper-sim")  # perfect sensing: the clean set
    rows = resolve_controllers(["ctc+30", "ctc-15"], sc)
    clean = load_scenario("tuned-ctc-clean").controller
    for r in rows:
        assert r.source.startswith("tuned-ctc-clean,")
        assert list(r.config.K_P) == list(clean.K_P)
    noisy = resolve_controllers(["ctc+30"], sc, noisy=True)[0]
    assert noisy.source.startswith("tuned-ctc,")


class _Zero:
    """A controller that commands nothing (the plant sees only the disturbance)."""

    T = 1e-4

    def reset(self, zeta0, xi0):
        return None

    def step(self, state, zeta, xi, ref, tau_prev):
        return np.zeros(9)


@dataclass(frozen=True)
class _Const(Disturbance):
    value: tuple

    def __call__(self, t):
        return np.tile(np.asarray(self.value, float), (np.size(t), 1))


def test_disturbance_enters_eq1_on_the_plant_side(bare):
    """Eq. (1): M ξ̇ + Cξ + Dξ + g + τ_d = τ, so from rest with τ = 0: ξ̇(0) = −M⁻¹ τ_d."""
    from uvms.sim.references import WaypointTrajectory

    zeta0 = np.array([0, 0, 0, 0.3, 0.2, -0.4, 0.9, 0.3, 0.1])
    ref = WaypointTrajectory(times=np.array([[0.0] * 9, [1.0] * 9]), poses=np.tile(zeta0, (2, 1)))
    tau_d = (20.0, -10.0, 5.0, 3.0, 1.0, -1.0, 0.5, 0.2, 0.05)
    r = simulate(bare, _Zero(), ref, duration=3e-4, disturbance=_Const(tau_d), zeta0=zeta0)
    expected = -np.linalg.solve(bare.mass_matrix(zeta0), np.asarray(tau_d))
    accel = r.final_xi / 3e-4  # three steps from rest: ξ ≈ t·ξ̇(0)
    np.testing.assert_allclose(accel, expected, rtol=2e-3, atol=1e-9)
    # the paper's sine (Eq. 25) pushes the same way
    sine = SineDisturbance(gain=tau_d, omega=np.pi / 2, onset=0.0)
    np.testing.assert_allclose(external_force(sine, [1.0]), -np.array([tau_d]), atol=1e-12)


def test_metrics_window_is_the_one_used(tmp_path, capsys):
    """metrics.json and the printed header name the window and its sample count."""
    from uvms.cli import main

    over = ["simulation.duration=2", "analysis.steady_from=0.5", "trajectory.truncate=true"]
    m = run_scenario("paper-sim", tmp_path / "a", over, figures=False).metrics
    assert m["steady_from_s"] == 0.5 and m["window_end_s"] == pytest.approx(2.0)
    assert m["window_samples"] == 1500 and m["steps"] == 2000
    assert m["window"] == "t = 0.5–2 s (1,500 of 2,000 control steps)"

    rc = main(["run", "divergence", "--out", str(tmp_path / "d"), "--quiet", "--no-figures"])
    assert rc == 1
    out = capsys.readouterr().out
    head = "tracking error over t = 0–2.011 s (2,011 of 2,011 control steps): the run stopped"
    assert head in out
    m = json.loads((tmp_path / "d" / "metrics.json").read_text())
    assert m["steady_from_s"] == 0.0 and m["steady_from_requested_s"] == 4.0
    assert m["window_end_s"] == pytest.approx(2.011) and m["window_samples"] == 2011


def test_docs_never_point_into_shared_and_paper_reading_links_resolve():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    files = [root / "README.md", *root.glob("docs/**/*.md"), *root.glob("src/uvms/**/*.py")]
    for f in files:
        text = f.read_text(encoding="utf-8")
        assert "shared/paper" not in text and "READING.md" not in text, f
    reading = root / "docs" / "paper-reading.md"
    for link in re.findall(r"\]\(([^)#]+)\)", reading.read_text(encoding="utf-8")):
        if not link.startswith("http"):
            assert (reading.parent / link).is_file(), link
    assert "docs/paper-reading.md" in (root / "README.md").read_text(encoding="utf-8")
