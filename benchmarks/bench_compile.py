"""Numba compile time of the compiled closed loop (``uvms.sim.compiled.run_steps``).

Each repetition starts a fresh interpreter with an empty ``NUMBA_CACHE_DIR``
and, for the paper-sim scenario (DTDE, perfect sensing, direct actuation):

1. runs the Python loop for a few steps (compiles the kernels it calls: the
   plant step, the control law, ...), then
2. runs the compiled loop for a few steps: the time of this call is almost
   all the compilation of ``run_steps`` (printed as ``run_steps``),
3. runs it again (``warm``: the same call without compilation).

Times are the child's CPU time (``--wall`` for wall time). ``PYTHONPATH`` picks
the code measured, so the same script compares two
checkouts back to back:

    PYTHONPATH=src python benchmarks/bench_compile.py [--repeats 3]
    PYTHONPATH=/path/to/other/src python benchmarks/bench_compile.py
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

_CHILD = r"""
import json, time
clock = time.process_time if CPU else time.perf_counter
t0 = clock()
from uvms.scenarios.loader import build, load_scenario, run_setup
setup = build(load_scenario("paper-sim"))
t1 = clock()
run_setup(setup, duration=0.01, loop="python")
t2 = clock()
run_setup(setup, duration=0.01, loop="compiled")
t3 = clock()
run_setup(setup, duration=0.01, loop="compiled")
t4 = clock()
print(json.dumps({"import_build": t1 - t0, "python_loop_kernels": t2 - t1,
                  "run_steps": t3 - t2, "warm": t4 - t3}))
"""


def one(cpu: bool) -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        code = f"CPU = {cpu}\n" + _CHILD
        out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                             capture_output=True, text=True).stdout  # fmt: skip
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    # numba compiles on one thread: CPU time is what a loaded machine does not distort
    ap.add_argument("--wall", action="store_true", help="wall time instead of CPU time")
    args = ap.parse_args()
    rows = [one(not args.wall) for _ in range(args.repeats)]
    clock = "wall" if args.wall else "CPU"
    print(f"load average {os.getloadavg()[0]:.2f}; {args.repeats} cold-cache runs; {clock} s")
    for key in rows[0]:
        vals = [r[key] for r in rows]
        print(
            f"  {key:22s} median {statistics.median(vals):7.3f}   "
            + " ".join(f"{v:.3f}" for v in vals)
        )


if __name__ == "__main__":
    main()
