"""Analytic references ζ_d(t), ζ̇_d(t), ζ̈_d(t) (Assumption 2: smooth, bounded)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, ShapeError


def _quintic(s: np.ndarray):
    """Minimum-jerk blend 10s³ − 15s⁴ + 6s⁵ and its first two s-derivatives."""
    s = np.clip(s, 0.0, 1.0)
    p = s**3 * (10 - 15 * s + 6 * s**2)
    dp = 30 * s**2 * (1 - s) ** 2
    ddp = 60 * s * (1 - s) * (1 - 2 * s)
    return p, dp, ddp


@dataclass(frozen=True)
class WaypointTrajectory:
    """Rest-to-rest quintic (minimum-jerk) moves between waypoints, per DOF.

    Between consecutive waypoints (t_j, ζ_j) → (t_{j+1}, ζ_{j+1}) each DOF
    follows ζ_j + (ζ_{j+1} − ζ_j)·p(s), s = (t − t_j)/(t_{j+1} − t_j), with
    p the quintic blend, so ζ̇_d and ζ̈_d are continuous and zero at every
    waypoint. Per-DOF segment times allow the vehicle and arm to move at
    different times: ``times`` is (W,) shared, or (W, n) per DOF.

    Attributes
    ----------
    times : (W,) or (W, n) s, strictly increasing along W.
    poses : (W, n) ζ at the waypoints, m / rad.
    """

    times: np.ndarray
    poses: np.ndarray

    def __post_init__(self):
        poses = np.asarray(self.poses, dtype=float)
        times = np.asarray(self.times, dtype=float)
        if poses.ndim != 2 or poses.shape[0] < 2:
            raise ShapeError(f"poses must be (W >= 2, n), got shape {poses.shape}")
        if times.ndim == 1:
            times = np.repeat(times[:, None], poses.shape[1], axis=1)
        if times.shape != poses.shape:
            raise ShapeError(f"times {times.shape} must match poses {poses.shape} (or be (W,))")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(poses))):
            raise ConfigError("waypoint times and poses must be finite")
        if np.any(np.diff(times, axis=0) <= 0):
            raise ConfigError(f"waypoint times must increase strictly, got {times[:, 0].tolist()}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "poses", poses)

    @property
    def n(self) -> int:
        return self.poses.shape[1]

    def sample(self, t) -> np.ndarray:
        """(len(t), 3, n): ζ_d, ζ̇_d, ζ̈_d at times t (s)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((t.size, 3, self.n))
        # ζ_d = ζ_0 + Σ_j dq_j p(s_j) with p = 0 before segment j and exactly 1 after it:
        # the blend is evaluated only inside the segment (found by bisection on a
        # sorted t such as the simulator's time grid, else by masks); same arithmetic
        in_order = t.size < 2 or bool(np.all(t[1:] >= t[:-1]))
        for i in range(self.n):
            ti, pi = self.times[:, i], self.poses[:, i]
            col = np.full(t.size, pi[0])
            vel, acc = out[:, 1, i], out[:, 2, i]
            for j in range(len(ti) - 1):
                dq = pi[j + 1] - pi[j]
                if in_order:
                    lo = int(np.searchsorted(t, ti[j], "left"))
                    hi = int(np.searchsorted(t, ti[j + 1], "right"))
                    col[hi:] += dq
                    if lo >= hi:
                        continue
                    sel = slice(lo, hi)
                else:
                    before_end = t <= ti[j + 1]
                    col += np.where(before_end, 0.0, dq)
                    sel = (t >= ti[j]) & before_end
                    if not sel.any():
                        continue
                dt = ti[j + 1] - ti[j]
                p, dp, ddp = _quintic((t[sel] - ti[j]) / dt)
                col[sel] += dq * p
                vel[sel] += dq * dp / dt
                acc[sel] += dq * ddp / dt**2
            out[:, 0, i] = col
        return out
