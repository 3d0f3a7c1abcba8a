"""Scaled pool-sensor noise on all nine DOFs: ``[sensing] kind = "scaled_pool"``.

Used by ``uvms compare --noise``, the noise study (``docs/studies/noise.toml``)
and the tuning procedure.

:class:`ScaledPoolSensing` is a :class:`~uvms.sensing.base.Sensing` stage:

* z, ψ, q1..q5 are read by the project's pool sensor model,
  :class:`uvms.sensing.sensors.PoolSensors` (Section V.A: depth 1 cm,
  compass 0.5°, encoders 0.03°; accuracy read as 2σ of noise plus
  quantisation, encoders as a 0.03° quantisation step), with **every**
  accuracy and resolution multiplied by ``scale``. Scaling both scales the
  reading error exactly, so ``scale = 2`` is twice the pool sensors' error
  and ``scale = 0`` is exact positions.
* x and y are not measured in the pool (the paper controls 7 DOF there), but
  the 9-DOF simulation study controls them, so they get a position fix with
  the depth sensor's model (1 cm accuracy, 1 mm resolution, scaled alike).
  That is optimistic for a real USBL/DVL fix; it keeps the nine DOFs on one
  footing.
* Velocities are never the true ones: ζ̇ is the filtered backward difference
  of the measured positions (:class:`uvms.sensing.sensors.FilteredDifference`)
  and ξ = Jᵀ(ψ_meas) ζ̇ (Eq. 3).

**Velocity cutoffs** (:data:`DEFAULT_VELOCITY_CUTOFF_HZ`) are part of the
sensing, the same for every controller: the pool sensor module's own choice
(:data:`uvms.sensing.sensors.POOL_VELOCITY_CUTOFF_HZ`: 1 Hz for z and ψ, 5 Hz
for the joints; x and y get z's 1 Hz). They are not ours to pick per
controller: at 1 kHz, differentiating 5 mm of depth noise needs that much
filtering (the estimate's noise is ≈ 2π f_c σ: 3 cm/s at 1 Hz, 1.5 m/s at
50 Hz). The paper gives no velocity estimator, and its Section IV gains do
not survive this one even without noise: on the tuning trajectory (q5's gain
lowered to keep q5 stable) the x and y RMS errors grow to 0.6 m and 6.8 m,
because the filter's 0.16 s lag meets loops of ≈ 8 rad/s. They need ≈ 50 Hz
on the vehicle and 500 Hz on the joints to match perfect sensing, and the
paper's q5 gain (M̄' = 0.06, M̄ = 0.6·M_55) diverges with *any* sampled
velocity: the backward difference's half-sample delay is enough (it is
stable for M̄' ≤ 0.01).

All noise comes from the generator passed to ``reset`` (the run's seeded
``np.random.Generator``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from ..errors import PhysicsError
from ..framework.forms import SENS_SCALED, PoolSensingArrays, plain_form
from ..framework.specs import SensingSpec
from .base import Sensing
from .config import SensingConfig
from .sensors import FilteredDifference, PoolSensors

__all__ = ["DEFAULT_VELOCITY_CUTOFF_HZ", "ScaledPoolSensing"]

#: Velocity-estimate cutoffs for [x, y, z, ψ, q1..q5], Hz (module docstring).
DEFAULT_VELOCITY_CUTOFF_HZ = (1.0, 1.0, 1.0, 1.0, 5.0, 5.0, 5.0, 5.0, 5.0)

_DEPTH_ACC, _DEPTH_RES = 0.01, 1e-3
_COMPASS_ACC, _COMPASS_RES = math.radians(0.5), math.radians(0.1)
_ENCODER_RES = math.radians(0.03)


@nb.njit(cache=True)
def body_velocity_from_rates(zm, xm):
    """ξ = Jᵀ(ψ_meas) ζ̇ in place on ``xm`` (u, v from ẋ, ẏ; Eq. 3), ψ = ``zm[3]``."""
    c, s = math.cos(zm[3]), math.sin(zm[3])
    u = c * xm[0] + s * xm[1]
    v = -s * xm[0] + c * xm[1]
    xm[0] = u
    xm[1] = v


#: noise block rows when there are no pool sensors (scale 0; the block is zeros)
_ZERO_BLOCK = 4096


@dataclass
class ScaledPoolSensingState:
    sensors: object
    velocity: object
    xy_noise: np.ndarray | None


class ScaledPoolSensing(Sensing):
    """Pool-accuracy readings on all nine DOFs, scaled, with estimated velocities.

    Parameters
    ----------
    T : float
        Sample time, s.
    scale : float, >= 0
        Multiplies every accuracy and resolution (0: exact positions, the
        velocity still estimated from them).
    velocity_cutoff_hz : (9,) Hz
        Cutoffs of the velocity estimate per DOF.
    xy_accuracy, xy_resolution : float
        Stated accuracy (2σ incl. quantisation) and resolution of the x, y
        fix at ``scale = 1``, m.
    depth_accuracy, compass_accuracy, encoder_resolution : float
        The pool sensors at ``scale = 1`` (m, rad, rad); defaults Section V.A.
    """

    def __init__(
        self,
        T: float,
        scale: float = 1.0,
        *,
        velocity_cutoff_hz=DEFAULT_VELOCITY_CUTOFF_HZ,
        xy_accuracy: float = _DEPTH_ACC,
        xy_resolution: float = _DEPTH_RES,
        depth_accuracy: float = _DEPTH_ACC,
        compass_accuracy: float = _COMPASS_ACC,
        encoder_resolution: float = _ENCODER_RES,
    ):
        if not (isinstance(scale, int | float) and math.isfinite(scale) and scale >= 0):
            raise PhysicsError(f"noise scale must be a finite number >= 0, got {scale!r}")
        self.T = float(T)
        self.scale = float(scale)
        self.velocity = FilteredDifference(self.T, cutoff_hz=velocity_cutoff_hz, n=9)
        self.velocity_cutoff_hz = self.velocity.cutoff_hz
        if self.scale > 0:
            s = self.scale
            self.sensors = PoolSensors(
                self.T,
                depth_accuracy=s * depth_accuracy,
                compass_accuracy=s * compass_accuracy,
                encoder_resolution=s * encoder_resolution,
                depth_resolution=s * _DEPTH_RES,
                compass_resolution=s * _COMPASS_RES,
            )
            a, res = s * xy_accuracy, s * xy_resolution
            var = (a / 2.0) ** 2 - res**2 / 12.0
            if var < 0:
                raise PhysicsError(
                    f"xy_resolution {xy_resolution!r} is too coarse for xy_accuracy {xy_accuracy!r}"
                )
            self.xy_sigma = math.sqrt(var)
            self.xy_resolution = res
        else:
            self.sensors = None
            self.xy_sigma = 0.0
            self.xy_resolution = 0.0

    def reset(self, rng: np.random.Generator, n_steps: int) -> ScaledPoolSensingState:
        sensors = self.sensors.reset(rng) if self.sensors is not None else None
        xy = None
        if self.xy_sigma > 0:
            xy = rng.standard_normal((n_steps, 2)) * self.xy_sigma
        return ScaledPoolSensingState(sensors=sensors, velocity=self.velocity.reset(), xy_noise=xy)

    def compiled_form(self):
        """The form for :mod:`uvms.sim.compiled` (the pool kernel on nine channels, then
        ξ = Jᵀ ζ̇); None if ``measure`` or ``reset`` is overridden."""
        cls = type(self)
        if cls.measure is not ScaledPoolSensing.measure or cls.reset is not ScaledPoolSensing.reset:
            return None
        return plain_form(SENS_SCALED)

    def _block(self, state, k: int) -> np.ndarray:
        """The nine-channel noise block from sample k: x, y fix noise, then the pool sensors'."""
        if self.sensors is None:
            return np.zeros((_ZERO_BLOCK, 9))
        ss = state.sensors
        block = np.array(ss.block, dtype=float)
        block[:, :2] = 0.0
        if state.xy_noise is not None:
            rows = state.xy_noise[k : k + block.shape[0]]
            block[: rows.shape[0], :2] = rows
        return block

    def compiled_arrays(self, state):
        """What :func:`uvms.sensing.pool.pool_measure` works on: all nine channels measured,
        quantised with the scaled steps (0: not quantised), the state's filter arrays."""
        if self.sensors is not None:
            res = np.array(self.sensors.resolution, dtype=float)
            res[:2] = self.xy_resolution
            start = state.sensors.block_start
            last_valid = state.sensors.last_valid
        else:
            res, start, last_valid = np.zeros(9), 0, np.full(9, np.nan)
        inv_res = np.where(res > 0, 1.0 / np.where(res > 0, res, 1.0), 0.0)
        vs = state.velocity
        # readings round as np.round does in measure (−0.0 stays −0.0)
        si = np.array([int(vs.started), int(vs.any_gap), start, 0, 0, 0, 1], dtype=np.int64)
        return PoolSensingArrays(
            si=si, block=self._block(state, start), res=res, inv_res=inv_res,
            idx=np.arange(9, dtype=np.int64), measured=np.ones(9, dtype=np.int64),
            last_valid=last_valid, prev=vs.prev, v=vs.v, a=np.array(self.velocity.a, float),
            b=np.array(self.velocity._b, float), gap=vs.gap,
            drop=np.zeros((0, 9), dtype=np.bool_), xm=np.full(9, np.nan),
            hold=np.ones(9, dtype=np.int64), held=np.full(9, np.nan),
        )  # fmt: skip

    def compiled_refill(self, state, arrays, k):
        """The noise block from sample k (drawn as :meth:`measure` would); updated ``arrays``."""
        if self.sensors is not None:
            self.sensors._refill(state.sensors, k)
        arrays.si[2] = k
        return arrays._replace(block=self._block(state, k))

    def compiled_done(self, state, arrays):
        """Write the compiled loop's filter flags back into ``state``."""
        state.velocity.started = bool(arrays.si[0])
        state.velocity.any_gap = bool(arrays.si[1])

    def measure(self, state, k, zeta, xi):
        if self.sensors is None:
            zm = np.array(zeta, dtype=float)
        else:
            zm = self.sensors.measure(state.sensors, k, zeta)
            xy = zeta[:2] + state.xy_noise[k]
            if self.xy_resolution > 0:
                xy = np.round(xy / self.xy_resolution) * self.xy_resolution
            zm[:2] = xy
        zdot = self.velocity.apply(state.velocity, zm)
        c, s = math.cos(zm[3]), math.sin(zm[3])
        xm = zdot
        u = c * zdot[0] + s * zdot[1]
        v = -s * zdot[0] + c * zdot[1]
        xm[0], xm[1] = u, v
        return zm, xm


def build(cfg, T: float, plant=None) -> ScaledPoolSensing:
    """The stage of a ``[sensing] kind = "scaled_pool"`` table (:class:`SensingConfig`).

    ``velocity_cutoff_hz`` of 2 (vehicle, joints) or 7 ([z, ψ, q1..q5]; x and y take
    z's) numbers are spread to the nine DOFs.
    """
    cut = cfg.velocity_cutoff_hz
    if cut is None:
        cut = DEFAULT_VELOCITY_CUTOFF_HZ
    if len(cut) == 2:
        cut = [cut[0]] * 4 + [cut[1]] * 5
    elif len(cut) == 7:
        cut = [cut[0], cut[0], *cut]
    return ScaledPoolSensing(
        T,
        cfg.noise_scale,
        velocity_cutoff_hz=cut,
        depth_accuracy=cfg.depth_accuracy,
        compass_accuracy=np.deg2rad(cfg.compass_accuracy_deg),
        encoder_resolution=np.deg2rad(cfg.encoder_resolution_deg),
    )


SPEC = SensingSpec(
    kind="scaled_pool",
    config=SensingConfig,
    build=build,
    summary="the pool sensors on all nine DOFs, every accuracy scaled by noise_scale",
    compiled_code=SENS_SCALED,
)
