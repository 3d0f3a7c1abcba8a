"""CPU time of one bounded least-squares thrust allocation (the pool vehicle's six
thrusters), the call a 10 kHz control loop makes every step.

Process CPU time (not wall time), best of several repeats, so that the figure holds on
a shared machine. The pool experiment's loop runs at 10 kHz: an allocation well under
100 µs leaves the rest of the period to the controller and the plant.

    python benchmarks/bench_allocation.py
"""

from __future__ import annotations

import time

import numpy as np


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
