"""Time `uvms animate` and `uvms report` on a 20 s paper-sim run (prints figures).

    python benchmarks/bench_viz.py [RUN_DIR]

Without RUN_DIR it runs paper-sim first (20 s simulated, 20,000 control steps).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    from uvms.runs.run import run_scenario
    from uvms.viz.animate import animate, posture_figure
    from uvms.viz.report import write_report
    from uvms.viz.rundata import load_run

    if len(sys.argv) > 1:
        d = Path(sys.argv[1])
    else:
        d = Path(tempfile.mkdtemp()) / "paper-sim"
        run_scenario("paper-sim", d, figures=False)
    t0 = time.perf_counter()
    run = load_run(d)
    print(f"load run dir: {time.perf_counter() - t0:.2f} s ({run.t.size} samples)")
    for out, kw in (("animation.mp4", {}), ("animation.gif", {"fps": 10, "speed": 2.0})):
        info = animate(run, d / out, **kw)
        size = info.path.stat().st_size / 1e6
        print(f"{out}: {info.frames} frames, {info.duration_s:.1f} s of video, "
              f"{info.wall_s:.2f} s to write, {size:.2f} MB")  # fmt: skip
    t0 = time.perf_counter()
    posture_figure(run, d / "posture.png")
    print(f"posture.png: {time.perf_counter() - t0:.2f} s")
    t0 = time.perf_counter()
    path = write_report(d)
    print(f"report.html: {time.perf_counter() - t0:.2f} s, {path.stat().st_size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
