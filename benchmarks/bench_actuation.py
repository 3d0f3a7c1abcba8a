"""CPU time of the per-step actuation calls of a 10 kHz loop: one bounded least-squares
thrust allocation (the pool vehicle's six thrusters) and one call of each Section III.D
stage (first-order filter, sign compensator, saturation) on 7 DOFs.

Process CPU time (not wall time), best of several repeats, so that the figure holds on
a shared machine. The pool experiment's loop runs at 10 kHz: an allocation well under
100 µs leaves the rest of the period to the controller and the plant.

    python benchmarks/bench_actuation.py
"""

from __future__ import annotations

import time

import numpy as np


def best_cpu(call, n: int = 20_000, repeats: int = 5) -> float:
    """Best per-call process CPU time of ``call()`` over ``repeats`` x ``n`` calls, s."""
    call()
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(n):
            call()
        best = min(best, (time.process_time() - t0) / n)
    return best


def stages() -> None:
    from uvms.control.stages import FirstOrderFilter, Saturation, SignCompensator

    k_w = 0.1 * np.array([5, 5, 1, 1, 1, 1, 1.0])  # sign-compensation gains, Section V.A
    x = np.linspace(-1, 1, 7)
    for stage in (FirstOrderFilter(1e-4, 5.0, 7), SignCompensator(k_w),
                  Saturation.symmetric(5.0, 7)):  # fmt: skip
        state = stage.reset()
        t = best_cpu(lambda stage=stage, state=state: stage.apply(state, x))
        print(f"{type(stage).__name__}.apply: {t * 1e6:.2f} µs CPU per call")


def main() -> None:
    from uvms.actuation.thrusters import BoundedLSQAllocator, pool_vehicle_thrusters

    alloc = BoundedLSQAllocator(pool_vehicle_thrusters())
    tau = np.array([35.0, -20.0, 48.0, 12.0])  # X, Y, Z [N], N [N m]: some thrusters at limits
    alloc.allocate(tau)
    n, best = 20_000, np.inf
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(n):
            alloc.allocate(tau)
        best = min(best, (time.process_time() - t0) / n)
    print(f"bounded LSQ allocation: {best * 1e6:.2f} µs CPU per call (best of 5 x {n:,}); "
          f"{best * 1e4 * 100:.1f} % of a 0.1 ms control period")  # fmt: skip


if __name__ == "__main__":
    main()
    stages()
