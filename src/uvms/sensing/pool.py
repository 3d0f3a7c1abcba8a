"""The pool experiment's sensing stage: noisy z, ψ, q and estimated velocities.

Composes :class:`~uvms.sensing.sensors.PoolSensors` (what is measured, with
which accuracy) and :class:`~uvms.sensing.sensors.FilteredDifference` (how
velocities are estimated from those measurements) into the simulator's
:class:`~uvms.sensing.base.Sensing` interface. The controller never sees the
true velocity. x, y, u, v are returned as NaN (not measured).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Sensing
from .sensors import FilteredDifference, PoolSensors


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

    def __init__(self, sensors: PoolSensors, velocity: FilteredDifference, dropout_rate=0.0):
        self.sensors = sensors
        self.velocity = velocity
        self.idx = np.flatnonzero(sensors.measured)
        if not (0.0 <= float(dropout_rate) < 1.0):
            from ..errors import PhysicsError

            raise PhysicsError(f"dropout_rate must be in [0, 1), got {dropout_rate!r}")
        self.dropout_rate = float(dropout_rate)

    def reset(self, rng, n_steps):
        drop = None
        if self.dropout_rate > 0:
            drop = rng.random((n_steps, self.idx.size)) < self.dropout_rate
        st = PoolSensingState(
            sensors=self.sensors.reset(rng),
            velocity=self.velocity.reset(),
            xi=np.full(9, np.nan),
        )
        st.drop = drop
        return st

    def measure(self, state, k, zeta, xi):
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
