"""How much control-period jitter does DTDE tolerate? A sweep.

DTDE (Eq. 11) assumes a fixed T: M̄' = M̄/T and the increment
τ(k) − τ(k−1) are both tied to it. This sweep runs a scenario with each
control period drawn as T·(1 + U(−j, j)) for several j (same seed) and
reports the tracking and end-effector errors.

    python -m uvms.analysis.jitter [SCENARIO] [--jitter 0,0.1,0.3,0.5,0.7,0.9]
"""

from __future__ import annotations

import argparse

import numpy as np

from ..scenarios.loader import build, load_scenario, run_setup
from .metrics import tracking_metrics


def jitter_sweep(scenario: str, fractions, duration: float | None = None) -> list[dict]:
    """One row per jitter fraction: success, max |e| per DOF, end-effector RMS/max."""
    rows = []
    for j in fractions:
        setup = build(load_scenario(scenario, [f"simulation.period_jitter={float(j)}"]))
        kw = {} if duration is None else {"duration": duration}
        r = run_setup(setup, **kw)
        ctrl = getattr(setup.controller, "controlled", None)
        unmeasured = None if ctrl is None else ~np.asarray(ctrl, bool)
        steady = min(setup.scenario.analysis.steady_from, 0.5 * r.t[-1]) if r.steps else 0.0
        tm = tracking_metrics(setup.plant, r, steady, unmeasured=unmeasured)
        rows.append(
            {
                "jitter": float(j),
                "success": bool(r.success),
                "message": r.message,
                "max_error": tm.max.tolist(),
                "ee_rms_m": tm.ee_rms_m,
                "ee_max_m": tm.ee_max_m,
            }
        )
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description="Control-period jitter sweep for a scenario.")
    ap.add_argument("scenario", nargs="?", default="paper-sim")
    ap.add_argument("--jitter", default="0,0.1,0.3,0.5,0.7,0.9", help="comma-separated fractions")
    ap.add_argument("--duration", type=float, default=None, help="override the run length, s")
    args = ap.parse_args(argv)
    fractions = [float(x) for x in args.jitter.split(",")]
    print(f"{'jitter':>7} {'ok':>5} {'EE RMS [mm]':>12} {'EE max [mm]':>12}  worst DOF max error")
    for row in jitter_sweep(args.scenario, fractions, args.duration):
        worst = int(np.argmax(row["max_error"]))
        print(
            f"{row['jitter']:>7.2f} {str(row['success']):>5} {row['ee_rms_m'] * 1e3:>12.2f} "
            f"{row['ee_max_m'] * 1e3:>12.2f}  #{worst}: {row['max_error'][worst]:.4g}"
            + ("" if row["success"] else f"  ({row['message']})")
        )


if __name__ == "__main__":
    main()
