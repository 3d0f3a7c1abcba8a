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

from ..errors import PhysicsError
from ..framework.forms import SENS_POOL, PoolSensingArrays, plain_form
from ..framework.specs import SensingSpec
from .base import Sensing
from .config import SensingConfig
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


@nb.njit(cache=True)
def pool_measure(k, zeta, si, block, res, inv_res, idx, measured, last_valid, prev, v, a, b,
                 gap, drop, zm, xm, hold, held):  # fmt: skip
    """:meth:`PoolSensing.measure_reference` for the compiled loop.

    ``si`` = [started, any_gap, block_start, dropouts, has_drop, any_hold,
    numpy_round] (updated in place; ``numpy_round``: zero keeps the reading's
    sign, as ``np.round``). With ``any_hold``, channel c takes a fresh reading
    every ``hold[c]`` samples (or when its held one is NaN) and repeats
    ``held[c]`` in between (:meth:`uvms.sensing.sensors.PoolSensors.measure`).
    Returns False, doing nothing, if sample k is outside the noise block (the
    caller draws the next block and calls again).
    """
    i = k - si[2]
    if i < 0 or i >= block.shape[0]:
        return False
    n_bad = 0
    n_unmeasured = 0
    for c in range(9):
        y = zeta[c]
        zm[c] = y
        if not measured[c]:
            n_unmeasured += 1
    if si[4]:
        for j in range(idx.shape[0]):
            if drop[k, j]:
                zm[idx[j]] = math.nan
                si[3] += 1
    for c in range(9):
        y = zm[c] + block[i, c]
        if res[c] > 0.0:
            y *= inv_res[c]
            if math.isfinite(y):
                y = math.copysign(float(round(y)), y) if si[6] else float(round(y))
            y *= res[c]
        if si[5]:  # sensors slower than the loop: hold the last fresh reading
            if k % hold[c] != 0 and not math.isnan(held[c]):
                y = held[c]
            held[c] = y
        zm[c] = y
        if math.isnan(y):
            n_bad += 1
    if n_bad > n_unmeasured:
        for c in range(9):
            if measured[c] and math.isnan(zm[c]):
                zm[c] = last_valid[c]
    for c in range(9):
        last_valid[c] = zm[c]
    m = idx.shape[0]
    fast = si[0] != 0 and si[1] == 0
    if fast:
        for j in range(m):
            if math.isnan(zm[idx[j]]):
                fast = False
    if fast:
        for j in range(m):
            y = zm[idx[j]]
            d = y - prev[j]
            d *= b[j]
            v[j] *= a[j]
            v[j] += d
            prev[j] = y
    elif si[0] == 0:
        for j in range(m):
            y = zm[idx[j]]
            if not math.isnan(y):
                prev[j] = y
            gap[j] = 0.0
        si[0] = 1
    else:
        for j in range(m):
            y = zm[idx[j]]
            if not math.isnan(y):
                if not math.isnan(prev[j]):
                    d = (y - prev[j]) / (gap[j] + 1.0)
                    v[j] = a[j] * v[j] + b[j] * d
                prev[j] = y
                gap[j] = 0.0
            else:
                gap[j] += 1.0
    if not fast:
        any_gap = 0
        for j in range(m):
            if gap[j] > 0.0 or math.isnan(prev[j]):
                any_gap = 1
        si[1] = any_gap
    for j in range(m):
        xm[idx[j]] = v[j]
    return True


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
        # the compiled loop covers quantised channels (held readings included); the fast
        # Python path only the common case of every reading fresh
        self.compiled_loop = bool(compiled and np.all(sensors.resolution[self.idx] > 0))
        self.compiled = bool(self.compiled_loop and np.all(sensors.hold_steps == 1))
        self._res = np.where(sensors.resolution > 0, sensors.resolution, 1.0)
        self._inv_res = 1.0 / self._res
        if not (0.0 <= float(dropout_rate) < 1.0):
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

    def compiled_form(self):
        """The form for :mod:`uvms.sim.compiled`, or None (unquantised channels or an
        overridden ``measure``)."""
        if not self.compiled_loop or type(self).measure is not PoolSensing.measure:
            return None
        return plain_form(SENS_POOL)

    def compiled_arrays(self, state):
        """The state arrays :func:`pool_measure` works on (shared with ``state``)."""
        ss, vs = state.sensors, state.velocity
        has_drop = state.drop is not None
        any_hold = bool(np.any(self.sensors.hold_steps > 1))
        si = np.array([int(vs.started), int(vs.any_gap), ss.block_start, state.dropouts,
                       int(has_drop), int(any_hold), 0], dtype=np.int64)  # fmt: skip
        drop = state.drop if has_drop else np.zeros((0, self.idx.size), dtype=np.bool_)
        if vs.gap.shape != vs.prev.shape:
            vs.gap = np.zeros(vs.prev.shape)
        return PoolSensingArrays(
            si=si, block=ss.block, res=np.array(self._res, float),
            inv_res=np.array(self._inv_res, float), idx=self.idx.astype(np.int64),
            measured=self.sensors.measured.astype(np.int64), last_valid=ss.last_valid,
            prev=vs.prev, v=vs.v, a=np.array(self.velocity.a, float),
            b=np.array(self.velocity._b, float), gap=vs.gap,
            drop=np.ascontiguousarray(drop, dtype=np.bool_), xm=state.xi,
            hold=np.array(self.sensors.hold_steps, dtype=np.int64), held=ss.held,
        )  # fmt: skip

    def compiled_refill(self, state, arrays, k):
        """Draw the noise block that starts at sample k; returns the updated ``arrays``."""
        self.sensors._refill(state.sensors, k)
        arrays.si[2] = k
        return arrays._replace(block=state.sensors.block)

    def compiled_done(self, state, arrays):
        """Write the compiled loop's counters back into ``state``."""
        si = arrays.si
        state.dropouts = int(si[3])
        state.velocity.started = bool(si[0])
        state.velocity.any_gap = bool(si[1])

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


def build(cfg, T: float, plant=None) -> PoolSensing:
    """The pool sensors of a ``[sensing] kind = "pool"`` table (:class:`SensingConfig`)."""
    sensors = PoolSensors(
        T,
        depth_accuracy=cfg.depth_accuracy,
        compass_accuracy=np.deg2rad(cfg.compass_accuracy_deg),
        encoder_resolution=np.deg2rad(cfg.encoder_resolution_deg),
        noise_scale=cfg.noise_scale,
        depth_rate_hz=cfg.depth_rate_hz,
        compass_rate_hz=cfg.compass_rate_hz,
    )
    velocity = FilteredDifference(T, cutoff_hz=np.asarray(cfg.velocity_cutoff_hz), n=7)
    return PoolSensing(sensors, velocity, dropout_rate=cfg.dropout_rate)


SPEC = SensingSpec(
    kind="pool",
    config=SensingConfig,
    build=build,
    summary="the pool experiment's sensors (Section V.A): noisy z, psi, q; estimated velocities",
    compiled_code=SENS_POOL,
    paper_plant_only=True,
)
