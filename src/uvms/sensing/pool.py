"""The pool experiment's sensing stage: noisy z, ψ, q and estimated velocities.

Composes :class:`~uvms.sensing.sensors.PoolSensors` (what is measured, with
which accuracy) and :class:`~uvms.sensing.sensors.FilteredDifference` (how
velocities are estimated from those measurements) into the simulator's
:class:`~uvms.sensing.base.Sensing` interface. The controller never sees the
true velocity. x, y, u, v are returned as NaN (not measured).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from .base import Sensing
from .sensors import FilteredDifference, PoolSensors


@nb.njit(cache=True)
def _measure_fast(zeta, noise, res, inv_res, idx, last_valid, prev, v, a, b, zm, xm):
    """Compiled twin of PoolSensors.measure + FilteredDifference.apply (no hold, no gap)."""
    for i in range(9):
        y = zeta[i] + noise[i]
        y *= inv_res[i]
        y = float(round(y)) if math.isfinite(y) else y
        y *= res[i]
        zm[i] = y
        last_valid[i] = y
        xm[i] = math.nan
    for j in range(idx.shape[0]):
        i = idx[j]
        d = zm[i] - prev[j]
        d *= b[j]
        v[j] *= a[j]
        v[j] += d
        prev[j] = zm[i]
        xm[i] = v[j]


@dataclass
class PoolSensingState:
    sensors: object
    velocity: object
    xi: np.ndarray
    dropouts: int = 0


class PoolSensing(Sensing):
    """Measured ζ for z, ψ, q1..q5 and ξ from their filtered differences.

    Parameters
    ----------
    sensors : PoolSensors
    velocity : FilteredDifference over the 7 measured DOFs.
    dropout_rate : probability that a sample of each measured channel is
        missing (NaN); the sensor holds the last valid reading and the
        dropout is counted.
    """

    def __init__(
        self,
        sensors: PoolSensors,
        velocity: FilteredDifference,
        dropout_rate=0.0,
        compiled: bool = True,
    ):
        self.sensors = sensors
        self.velocity = velocity
        self.idx = np.flatnonzero(sensors.measured)
        # the compiled path covers the common case: every reading fresh and quantised
        self.compiled = bool(
            compiled
            and np.all(sensors.hold_steps == 1)
            and np.all(sensors.resolution[self.idx] > 0)
        )
        self._res = np.where(sensors.resolution > 0, sensors.resolution, 1.0)
        self._inv_res = 1.0 / self._res
        if not (0.0 <= float(dropout_rate) < 1.0):
            from ..errors import PhysicsError

            raise PhysicsError(f"dropout_rate must be in [0, 1), got {dropout_rate!r}")
        self.dropout_rate = float(dropout_rate)

    def reset(self, rng, n_steps):
        drop = None
        if self.dropout_rate > 0:
            drop = rng.random((n_steps, self.idx.size)) < self.dropout_rate
            drop[0] = False  # the sensors deliver one valid reading before the run starts
        st = PoolSensingState(
            sensors=self.sensors.reset(rng),
            velocity=self.velocity.reset(),
            xi=np.full(9, np.nan),
        )
        st.drop = drop
        return st

    def measure(self, state, k, zeta, xi):
        ss, vs = state.sensors, state.velocity
        if (
            self.compiled
            and vs.started
            and not vs.any_gap
            and (state.drop is None or not state.drop[k].any())
            and 0 <= k - ss.block_start < self.sensors.block_size
        ):
            zm, xm = np.empty(9), np.empty(9)
            _measure_fast(
                zeta, ss.block[k - ss.block_start], self._res, self._inv_res, self.idx,
                ss.last_valid, vs.prev, vs.v, self.velocity.a, self.velocity._b, zm, xm,
            )  # fmt: skip
            return zm, xm
        return self.measure_reference(state, k, zeta, xi)

    def measure_reference(self, state, k, zeta, xi):
        """The readable path (also used for dropouts, held readings and block refills)."""
        z_in = zeta
        if state.drop is not None and state.drop[k].any():
            z_in = zeta.copy()
            z_in[self.idx[state.drop[k]]] = np.nan
            state.dropouts += int(state.drop[k].sum())
        zm = self.sensors.measure(state.sensors, k, z_in)
        v = self.velocity.apply(state.velocity, zm[self.idx])
        xm = state.xi
        xm[self.idx] = v  # z, ψ and joints: ξ = ζ̇ (J is the identity there)
        return zm, xm.copy()

    def n_dropouts(self, state):
        return state.dropouts
