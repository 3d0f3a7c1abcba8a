"""What the verbs print with: a progress bar, status lines, the tracking table."""

from __future__ import annotations

import sys
import time


class Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, label: str, stream=None):
        self.label = label
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.tty = self.stream.isatty()
        self._last = -1

    def __call__(self, k: int, n: int) -> None:
        pct = int(100 * k / max(n, 1))
        if pct == self._last or (not self.tty and pct not in (0, 100) and pct % 25):
            return
        self._last = pct
        bar = "#" * (pct // 4) + "." * (25 - pct // 4)
        el = time.perf_counter() - self.t0
        end = "\n" if (k >= n or not self.tty) else ""
        self.stream.write(f"\r{self.label} [{bar}] {pct:3d}% {k}/{n} steps {el:5.1f}s{end}")
        self.stream.flush()


def tracking_table(metrics: dict) -> str:
    """The per-DOF RMS / max tracking errors of a ``metrics.json`` dict, as text."""
    names = metrics["dof_names"]
    ctrl = metrics.get("controlled") or [True] * len(names)
    window = metrics.get("window") or f"t >= {metrics['steady_from_s']:g} s"
    lines = [
        f"tracking error over {window}",
        f"{'DOF':>6} {'RMS':>12} {'max':>12}",
    ]
    for i, nm in enumerate(names):
        ang = metrics["units"][i] == "rad"
        sc, unit = (57.29577951308232, "deg") if ang else (1.0, "m")
        note = "" if ctrl[i] else "   (not controlled: drift)"
        lines.append(
            f"{nm:>6} {metrics['rms'][i] * sc:>9.4f} {unit:<3}{metrics['max'][i] * sc:>9.4f} "
            f"{unit}{note}"
        )
    note = "   (end-effector position error norm)"
    if "table3" in metrics:
        note = "   (norm, with the vehicle's true x, y drift; Table 3's e_p is below)"
    lines.append(f"{'e_p':>6} {metrics['ee_rms_m']:>9.4f} m  {metrics['ee_max_m']:>9.4f} m{note}")
    return "\n".join(lines)


def notify(text: str) -> None:
    """A status line for the user on stderr, on a line of its own."""
    sys.stderr.write(("\n" if sys.stderr.isatty() else "") + text + "\n")
    sys.stderr.flush()
