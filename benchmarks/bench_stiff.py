"""Accuracy and cost of the plant integrators on the stiff BlueROV2 + Alpha 5 (issue 19).

The Alpha 5 wrist (axis_b: about 4e-5 kg·m² behind 0.1 N·m·s/rad of joint
damping) has a velocity mode near −2,500 1/s, so RK4 needs h < 2.79/2,500 s
≈ 1.1 ms. Per scenario this prints:

1. Closed loop, whole run, same seed: a reference with RK4 at h = 0.1 ms
   (``substeps = 100`` at T = 10 ms) against RK4 × 20 (the setting before
   issue 19), RK4 × 10 and ``ros2_implicit_damping`` × 1, 2, 4 … 8: dynamics
   evaluations per control step, per DOF the largest deviation from the
   reference as a fraction of that DOF's RMS tracking error |ζ − ζ_d| in the
   reference (criterion < 1 %; DOFs whose RMS is below 1e-6 are not moved by
   the run and are left out of the criterion, their deviation printed in
   absolute terms), the largest end-effector deviation (criterion < 0.1 mm),
   and the smallest substep count of the new integrator that meets both.
   Once with the scenario's sensors (``--sensing as-configured``: noise and
   quantisation) and once with ``[sensing] kind = "perfect"``, there also
   against ``ros2_implicit_damping`` at h = 0.1 ms (RK4's limit, see 2.).
2. One control period, open loop (``--periods``): from the reference's
   state at sampled t_k with its applied τ, each integrator against RK4 at
   0.1 ms, and RK4 at 0.1, 0.05 and 0.025 ms against ROS2 at 0.1 ms: the
   per-period integration error without closed-loop amplification, and
   whether RK4's limit as h → 0 is the ROS2 one (the reference's own error).

    PYTHONPATH=src python benchmarks/bench_stiff.py [--scenario NAME] [--duration S]
        [--sensing as-configured|perfect|both] [--no-periods] [--cost-only]

3. The plant's own cost per control step (``kernels.advance``, CPU time) per integrator.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from uvms.model import kernels
from uvms.scenarios.loader import build, load_scenario, run_setup
from uvms.sim.simulator import INTEGRATORS

#: dynamics evaluations per plant step
EVALS = {"rk4": 4, "ros2_implicit_damping": 2, "semi_implicit_euler": 1}
CANDIDATES = (
    ("rk4", 20),
    ("rk4", 10),
    ("ros2_implicit_damping", 1),
    ("ros2_implicit_damping", 2),
    ("ros2_implicit_damping", 4),
    ("ros2_implicit_damping", 5),
    ("ros2_implicit_damping", 6),
    ("ros2_implicit_damping", 7),
    ("ros2_implicit_damping", 8),
)
DOF_TOL = 0.01  # of the DOF's RMS tracking error
EE_TOL = 1e-4  # m
MOVED = 1e-6  # m or rad: RMS tracking error below this: the DOF is not moved by the run


def _run(setup, integrator, substeps, duration):
    t0 = time.perf_counter()
    r = run_setup(setup, integrator=integrator, substeps=substeps, duration=duration)
    wall = time.perf_counter() - t0
    if not r.success:
        raise SystemExit(f"{integrator} x {substeps}: {r.message}")
    return r, wall


def _table(plant, title, ref, runs):
    """Print each run's deviation from ``ref``; the smallest passing ROS2 substep count."""
    rms = np.sqrt(np.mean((ref.zeta - ref.ref[:, 0, :]) ** 2, axis=0))
    moved = rms >= MOVED
    ee_ref = plant.end_effector_positions(ref.zeta)
    names = plant.dof_names
    print(f"-- against {title}; RMS tracking error per DOF: " + ", ".join(
        f"{d} {v:.3g}" for d, v in zip(names, rms, strict=True)
    ))  # fmt: skip
    print(f"{'integrator':>22} {'sub':>4} {'evals':>6} {'worst DOF':>10} {'dev/RMS':>9} "
          f"{'EE mm':>8} {'pass':>5}   unmoved DOFs: max |dev|")  # fmt: skip
    chosen = None
    for (integ, sub), r in runs.items():
        dev = np.abs(r.zeta - ref.zeta).max(axis=0)
        frac = np.where(moved, dev / np.where(moved, rms, 1.0), 0.0)
        worst = int(np.argmax(frac))
        ee = np.linalg.norm(plant.end_effector_positions(r.zeta) - ee_ref, axis=1).max()
        ok = bool(frac.max() < DOF_TOL and ee < EE_TOL)
        if ok and chosen is None and integ == "ros2_implicit_damping":
            chosen = sub
        rest = " ".join(f"{names[i]} {dev[i]:.1e}" for i in np.flatnonzero(~moved))
        print(
            f"{integ:>22} {sub:>4} {EVALS[integ] * sub:>6} {names[worst]:>10} "
            f"{frac.max() * 100:>8.3f}% {ee * 1e3:>8.4f} {'yes' if ok else 'no':>5}   {rest}"
        )
        print("      dev/RMS % per moved DOF: " + ", ".join(
            f"{names[i]} {frac[i] * 100:.3g}" for i in np.flatnonzero(moved)
        ))  # fmt: skip
    print(f"smallest ros2_implicit_damping substeps meeting both: {chosen}")


def closed_loop(name: str, duration: float | None, sensing: str):
    over = ['sensing={kind="perfect"}'] if sensing == "perfect" else []
    setup = build(load_scenario(name, over))
    dur = duration or setup.sim_kwargs["duration"]
    T = setup.controller.T
    print(f"\n== {name}, sensing {sensing}: closed loop {dur:g} s, T = {T * 1e3:g} ms")
    ref, wall = _run(setup, "rk4", 100, dur)
    print(f"reference rk4 x 100 (h = {T / 100 * 1e3:g} ms): {wall:.1f} s wall")
    runs = {c: _run(setup, *c, dur)[0] for c in CANDIDATES}
    _table(setup.plant, "rk4 x 100", ref, runs)
    if sensing == "perfect":
        # RK4's own O(h) error at a resting joint stop (see the one-period study): also
        # against the method's converged run at the same h = 0.1 ms
        ref2, _ = _run(setup, "ros2_implicit_damping", 100, dur)
        _table(setup.plant, "ros2_implicit_damping x 100", ref2, {("rk4", 100): ref, **runs})
    return setup, ref


def _period(plant, method, sub, z0, x0, tau, T):
    z, x = z0.copy(), x0.copy()
    d = np.zeros((2 * sub + 1, plant.dof))
    status = kernels.advance(method, z, x, tau, d, T / sub, sub, plant.packed, 1e9)
    assert status == 0, status
    return z


def periods(setup, ref, every: int = 7) -> None:
    """Open-loop one-period errors from the reference's states (see the module docstring)."""
    plant, T = setup.plant, setup.controller.T
    ks = np.arange(0, ref.zeta.shape[0] - 1, every)
    rk4, ros2 = INTEGRATORS["rk4"], INTEGRATORS["ros2_implicit_damping"]
    rows = {}
    for k in ks:
        z0, x0, tau = ref.zeta[k], ref.xi[k], ref.tau_applied[k]
        for key, m, sub in (("rk4 x 20", rk4, 20), ("rk4 x 100", rk4, 100),
                            ("rk4 x 200", rk4, 200), ("rk4 x 400", rk4, 400),
                            ("ros2 x 100", ros2, 100), *(
                                (f"ros2 x {s}", ros2, s) for s in (1, 2, 4, 5, 8))):  # fmt: skip
            rows.setdefault(key, []).append(_period(plant, m, sub, z0, x0, tau, T))
    names = plant.dof_names
    print(f"\none control period open loop, {len(ks)} periods from the reference's states:")
    for base in ("rk4 x 100", "ros2 x 100"):
        b = np.array(rows[base])
        eb = plant.end_effector_positions(b)
        print(f"  largest |Δζ| per DOF against {base} (and EE, mm):")
        for key, zs in rows.items():
            if key == base:
                continue
            zs = np.array(zs)
            dz = np.abs(zs - b).max(axis=0)
            de = np.linalg.norm(plant.end_effector_positions(zs) - eb, axis=1).max()
            print(f"    {key:>11}: EE {de * 1e3:.2e}  " + " ".join(
                f"{n} {v:.1e}" for n, v in zip(names, dz, strict=True)
            ))  # fmt: skip


def plant_cost(setup, repeats: int = 5, periods: int = 2000) -> None:
    """CPU µs per control period of ``kernels.advance`` alone (the plant, no loop around it)."""
    plant, T = setup.plant, setup.controller.T
    z0 = np.asarray(setup.reference.sample(np.zeros(1))[0, 0], float)
    tau = np.zeros(plant.dof)
    print(f"\nplant cost per {T * 1e3:g} ms control period (kernels.advance, CPU time, best of "
          f"{repeats} x {periods} periods):")  # fmt: skip
    base = None
    for integ, sub in (("rk4", 20), *(("ros2_implicit_damping", s) for s in (4, 8))):
        m = INTEGRATORS[integ]
        d = np.zeros((2 * sub + 1, plant.dof))
        z, x = z0.copy(), np.zeros(plant.dof)
        kernels.advance(m, z, x, tau, d, T / sub, sub, plant.packed, 1e9)  # compile / load
        best = np.inf
        for _ in range(repeats):
            z, x = z0.copy(), np.zeros(plant.dof)
            c0 = time.process_time()
            for _ in range(periods):
                kernels.advance(m, z, x, tau, d, T / sub, sub, plant.packed, 1e9)
            best = min(best, (time.process_time() - c0) / periods)
        base = base or best
        print(f"  {integ:>22} x {sub:<3} {EVALS[integ] * sub:>3} evaluations: {best * 1e6:7.1f} µs"
              f"  ({base / best:.2f}x rk4 x 20)")  # fmt: skip


def main() -> None:
    warnings.simplefilter("ignore", UserWarning)  # the scenarios' K_P = 0 notice
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", action="append",
                    help="repeatable; default bluerov2-alpha5 and bluerov2-alpha5-pwm")  # fmt: skip
    ap.add_argument("--duration", type=float, default=None, help="s (default: the scenario's)")
    ap.add_argument("--sensing", choices=("as-configured", "perfect", "both"), default="both")
    ap.add_argument("--no-periods", action="store_true", help="skip the one-period study")
    ap.add_argument("--cost-only", action="store_true", help="only the plant cost per step")
    args = ap.parse_args()
    if args.cost_only:
        for name in args.scenario or ["bluerov2-alpha5"]:
            plant_cost(build(load_scenario(name)))
        return
    modes = ("as-configured", "perfect") if args.sensing == "both" else (args.sensing,)
    for name in args.scenario or ["bluerov2-alpha5", "bluerov2-alpha5-pwm"]:
        for mode in modes:
            setup, ref = closed_loop(name, args.duration, mode)
            if mode == modes[-1] and not args.no_periods:
                periods(setup, ref)
        plant_cost(setup)


if __name__ == "__main__":
    main()
