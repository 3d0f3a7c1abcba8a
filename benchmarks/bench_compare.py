"""Step latency of every controller and the paper-sim loop rate with each.

Prints, per controller (gains from ``paper-sim`` for dtde, ``tuned-<kind>``
otherwise): the median and p99 latency of one ``step`` call (µs) and the
closed-loop rate of paper-sim (RK4, one plant step per control step,
perfect sensing), after JIT warm-up.

    python benchmarks/bench_compare.py [--repeats 3] [--controllers dtde,tdc,tde,pid,ctc,smc]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from uvms.scenarios.loader import build, load_scenario, run_setup
from uvms.studies.controllers import resolve_controllers


def latency(controller, n: int = 100_000) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    zeta, xi = rng.normal(size=9) * 0.3, rng.normal(size=9) * 0.3
    ref = rng.normal(size=(3, 9)) * 0.3
    tau = np.zeros(9)
    state = controller.reset(zeta, xi)
    for _ in range(1000):
        controller.step(state, zeta, xi, ref, tau)
    times = np.empty(n)
    step = controller.step
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        step(state, zeta, xi, ref, tau)
        times[i] = clock() - t0
    return float(np.median(times) / 1e3), float(np.percentile(times, 99) / 1e3)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--controllers", default="dtde,tdc,tde,pid,ctc,smc")
    args = p.parse_args()
    sc = load_scenario("paper-sim")
    entries = resolve_controllers(args.controllers.split(","), sc)
    print(f"# {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print(f"{'controller':<12}{'step median µs':>16}{'p99 µs':>10}{'loop steps/s':>15}")
    for e in entries:
        setup = build(sc.model_copy(update={"controller": e.config}))
        run_setup(setup, duration=0.05)  # JIT warm-up
        best = 0.0
        for _ in range(args.repeats):
            r = run_setup(setup)
            best = max(best, r.steps / r.wall_s)
        med, p99 = latency(setup.controller)
        print(f"{e.label:<12}{med:>16.2f}{p99:>10.2f}{best:>15,.0f}")


if __name__ == "__main__":
    main()
