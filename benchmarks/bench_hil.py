"""HIL timing: controller and plant as two processes on loopback (``uvms hil``).

Prints, for one machine at one load:

* lock-step throughput on paper-sim (control steps per second, both processes
  as fast as they go; the plant's `--lockstep` mode);
* real time at 1 kHz for 60 s (paper-sim as published, T = 1 ms) and at
  10 kHz for 10 s (paper-sim with ``controller.T = 1e-4``, the paper's rate)
  against a ``--realtime`` plant: missed deadlines, stale measurements,
  p50/p99/max period jitter, p99 round trip (command sent -> next measurement
  received), p50/p99 compute, and the plant's late commands;
* the machine's floor: the controller's wait alone at 1 kHz for as long as the
  1 kHz run (:func:`uvms.hil.wakeup_lateness`: same CPU, SCHED_FIFO, no work, no
  peer). Deadlines this misses, no HIL loop on this machine can meet.

The controller runs with ``--cpu`` (default 1) and ``--realtime`` (SCHED_FIFO
where permitted), the plant with ``--cpu`` (default 0) and ``--fifo``. The machine's
CPU (``lscpu``) and load average (``/proc/loadavg``, before and after) are
printed with the table, since other work on the machine shows in every figure.

    python benchmarks/bench_hil.py [--rt-seconds 60] [--rt10k-seconds 10] [--lockstep-seconds 5]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _env():
    return dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""),
                PYTHONUNBUFFERED="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")  # fmt: skip


def _pair(tmp: Path, tag: str, sets: list[str], mode: str, cpu_ctrl: int, cpu_plant: int):
    """Run plant + controller once; return (controller metrics, plant metrics)."""
    s = [a for x in sets for a in ("--set", x)]
    cmd = [sys.executable, "-m", "uvms.cli", "hil"]
    pextra = ["--cpu", str(cpu_plant)] if cpu_plant >= 0 else []
    plant = subprocess.Popen(
        [*cmd, "plant", *pextra, "--fifo", "paper-sim", "--listen", "udp://127.0.0.1:0",
         f"--{mode}",
         "--out", str(tmp / f"{tag}-plant"), "--timeout", "1.0", *s],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=_env(),
    )  # fmt: skip
    port, seen = None, []
    for line in plant.stdout:
        seen.append(line)
        m = re.search(r"server on udp://127\.0\.0\.1:(\d+)", line)
        if m:
            port = int(m.group(1))
            break
    if port is None:
        raise SystemExit("the plant did not start: " + "".join(seen))
    extra = ["--cpu", str(cpu_ctrl)] if cpu_ctrl >= 0 else []
    ctrl = subprocess.run(
        [*cmd, "controller", "paper-sim", "--plant", f"udp://127.0.0.1:{port}", "--out",
         str(tmp / f"{tag}-ctrl"), "--quiet", "--realtime", "--timeout", "1.0", *extra, *s],
        capture_output=True, text=True, env=_env(),
    )  # fmt: skip
    # a plant whose controller went silent keeps serving: stop it once it has saved
    try:
        plant.wait(30)
    except subprocess.TimeoutExpired:
        plant.send_signal(signal.SIGINT)
        plant.wait(60)
    if ctrl.returncode != 0:
        print(ctrl.stdout, ctrl.stderr, file=sys.stderr)
    mc = json.loads((tmp / f"{tag}-ctrl" / "metrics.json").read_text())
    mp = json.loads((tmp / f"{tag}-plant" / "metrics.json").read_text())
    return mc, mp, ctrl


_FLOOR = """
import json, sys
import numpy as np
from uvms.hil import wakeup_lateness
T, secs, cpu = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
late = wakeup_lateness(T, secs, cpu=None if cpu < 0 else cpu, realtime=True,
                       say=lambda m: print(m, file=sys.stderr))
big = np.nonzero(late > T / 2)[0]
print(json.dumps({"steps": int(late.size), "missed": int(big.size),
                  "p50": float(np.median(late)), "p99": float(np.percentile(late, 99)),
                  "max": float(late.max()), "first_missed": big[:20].tolist()}))
"""


def _floor(T: float, seconds: float, cpu: int) -> dict:
    """The wait alone (no work, no peer) at T on the controller's CPU and priority."""
    out = subprocess.run(
        [sys.executable, "-c", _FLOOR, str(T), str(seconds), str(cpu)],
        capture_output=True, text=True, env=_env(), check=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def _loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def _cpu() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    except OSError:
        return "?"
    keep = ("Model name", "CPU(s)", "Thread(s) per core", "CPU max MHz", "Hypervisor vendor")
    return "; ".join(
        " ".join(line.split()) for line in out.splitlines() if line.split(":")[0] in keep
    )


def _fmt(d, key, scale=1.0):
    v = d.get(key)
    return "n/a" if v is None else f"{v * scale:.1f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--lockstep-seconds", type=float, default=5.0)
    ap.add_argument("--rt-seconds", type=float, default=60.0)
    ap.add_argument("--rt10k-seconds", type=float, default=10.0)
    ap.add_argument("--cpu", type=int, default=1, help="controller CPU (-1: no pinning)")
    ap.add_argument("--plant-cpu", type=int, default=0, help="plant CPU (-1: no pinning)")
    ap.add_argument(
        "--no-floor",
        dest="floor",
        action="store_false",
        help="skip the machine's own wake-up floor (the wait alone for --rt-seconds)",
    )
    args = ap.parse_args(argv)
    print(f"machine: {_cpu()}")
    print(f"python {sys.version.split()[0]}; load average before: {_loadavg()}")
    rows = []
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        ls = [f"simulation.duration={args.lockstep_seconds}", "analysis.steady_from=0",
              "trajectory.truncate=true"]  # fmt: skip
        mc, _, _ = _pair(tmp, "lockstep", ls, "lockstep", args.cpu, args.plant_cpu)
        h = mc["hil"]
        rate = h["steps"] / h["wall_s"] if h["wall_s"] else float("nan")
        print(f"lock-step paper-sim: {h['steps']} steps in {h['wall_s']:.2f} s = "
              f"{rate:,.0f} steps/s; round trip p50 {_fmt(h['round_trip_us'], 'p50')} µs, "
              f"p99 {_fmt(h['round_trip_us'], 'p99')} µs")  # fmt: skip
        cases = [
            (
                "1 kHz",
                [
                    f"simulation.duration={args.rt_seconds}",
                    f"analysis.steady_from={min(4.0, args.rt_seconds / 2)}",
                    "trajectory.truncate=true",
                ],
            ),
            (
                "10 kHz",
                [
                    "controller.T=0.0001",
                    f"simulation.duration={args.rt10k_seconds}",
                    f"analysis.steady_from={min(4.0, args.rt10k_seconds / 2)}",
                    "trajectory.truncate=true",
                ],
            ),
        ]
        for label, sets in cases:
            mc, mp, _ = _pair(tmp, label.replace(" ", ""), sets, "realtime", args.cpu,
                              args.plant_cpu)  # fmt: skip
            rows.append((label, mc["hil"], mp["hil"], mc["success"], mc["message"]))
    floor = _floor(1e-3, args.rt_seconds, args.cpu) if args.floor else None
    print(f"load average after: {_loadavg()}")
    print()
    print(
        "| rate | steps | missed deadlines | stale meas. | late cmds (plant) | period jitter "
        "p50 / p99 / max [µs] | round trip p50 / p99 [µs] | compute p50 / p99 [µs] | "
        "SCHED_FIFO |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for label, h, hp, ok, msg in rows:
        n = max(h["steps"], 1)
        pj, rt, cp = h["period_jitter_us"], h["round_trip_us"], h["compute_us"]
        print(
            f"| {label} | {h['steps']:,} | {h['missed_deadlines']} "
            f"({100 * h['missed_deadlines'] / n:.3g} %) | {h['stale_measurements']} | "
            f"{hp.get('late_commands', 'n/a')} | {_fmt(pj, 'p50')} / {_fmt(pj, 'p99')} / "
            f"{_fmt(pj, 'max')} | {_fmt(rt, 'p50')} / {_fmt(rt, 'p99')} | "
            f"{_fmt(cp, 'p50')} / {_fmt(cp, 'p99')} | {h['sched']['sched_fifo']} |"
        )
        if not ok:
            print(f"  ({label} did not complete: {msg})")
    if floor is not None:
        n = max(floor["steps"], 1)
        print(
            f"| 1 kHz floor: the wait alone, no work, no peer (`uvms.hil.wakeup_lateness`) | "
            f"{floor['steps']:,} | {floor['missed']} ({100 * floor['missed'] / n:.3g} %) | – | – "
            f"| lateness {floor['p50'] * 1e6:.1f} / {floor['p99'] * 1e6:.1f} / "
            f"{floor['max'] * 1e6:.1f} | – | – | True |"
        )
        if floor["missed"]:
            print(f"  (floor: first missed steps {floor['first_missed']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
