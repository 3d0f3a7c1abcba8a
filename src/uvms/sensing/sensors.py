"""Pool-experiment sensors and velocity estimation (Section V.A).

Section V.A gives three sensors: a depth sensor with "an accuracy of 1 cm",
a Honeywell HMR3000 compass "with an accuracy of 0.5°", and joint angle
sensors whose "accuracy ... is about 0.03°". Only ``z``, ``ψ`` and
``q1..q5`` are measured; ``x`` and ``y`` are not (which is why the experiment
controls 7 DOF).

Interpretation of "accuracy" (the paper does not define it)
-----------------------------------------------------------
* Depth and compass: the stated accuracy ``a`` is read as an expanded
  uncertainty with coverage factor ``k = 2`` (the GUM convention, ≈95 %
  of errors within ±a). The reading is ``Δ·round((true + n)/Δ)``, with white
  Gaussian noise ``n`` and output resolution ``Δ``; σ of ``n`` is chosen so
  that noise and quantisation together have standard deviation ``a/k``:
  ``σ = sqrt((a/k)² − Δ²/12)``. Depth: a = 1 cm, Δ = 1 mm (assumed
  pressure-sensor resolution) → total 5 mm RMS. Compass: a = 0.5°,
  Δ = 0.1° (the HMR3000 reports heading to 0.1° in its NMEA sentence) →
  total 0.25° RMS.
* Joint encoders: "about 0.03°" is read as the quantisation step of the
  angle reading, ``Δ = 0.03°``, with no further noise: error uniform in
  ±0.015°, RMS 0.0087°.
* The compass reading is returned unwrapped (noise added to the continuous
  plant angle ψ), so the controller sees no ±180° jumps.
* Readings are taken every control sample by default. The HMR3000 updates
  at most 20 times per second; ``compass_rate_hz`` / ``depth_rate_hz``
  model a slower sensor by sample-and-hold (fresh reading every
  ``round(1/(rate·T))`` samples).

``x`` and ``y`` are returned as NaN; :attr:`PoolSensors.measured` is the mask
of measured entries, and the controller must not use the others.

Noise comes only from the ``np.random.Generator`` passed to
:meth:`PoolSensors.reset`, drawn in blocks for speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uvms.errors import ConfigError, PhysicsError, ShapeError

__all__ = [
    "DOF_NAMES",
    "FilteredDifference",
    "FilteredDifferenceState",
    "POOL_VELOCITY_CUTOFF_HZ",
    "PoolSensors",
    "PoolSensorsState",
    "velocity_noise_std",
    "zeta_dot_to_xi",
]

#: Names of the entries of ζ, in order.
DOF_NAMES = ("x", "y", "z", "psi", "q1", "q2", "q3", "q4", "q5")

#: Default low-pass cutoffs of the velocity estimate for the measured DOFs
#: [z, ψ, q1..q5], Hz (see :meth:`PoolSensors.velocity_estimator`). Chosen by
#: a closed-loop sweep of the pool experiment (README, "Pool experiment"):
#: lower cutoffs lag and limit-cycle the high-gain z/ψ loops, higher ones
#: pass more depth noise.
POOL_VELOCITY_CUTOFF_HZ = (3.0, 5.0, 20.0, 20.0, 20.0, 20.0, 20.0)


def _finite_positive(name: str, value, *, allow_zero: bool = False) -> float:
    ok = isinstance(value, int | float) and math.isfinite(value)
    ok = ok and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise PhysicsError(f"{name} must be a finite number {bound}, got {value!r}")
    return float(value)


@dataclass
class PoolSensorsState:
    """Mutable per-run state of :class:`PoolSensors` (created by ``reset``)."""

    rng: np.random.Generator
    block: np.ndarray
    block_start: int
    last_valid: np.ndarray
    held: np.ndarray


class PoolSensors:
    """Depth sensor, compass and joint encoders of the pool experiment.

    Parameters
    ----------
    T : float
        Control sample time, s (Section V.A: 1e-4).
    depth_accuracy : float, default 0.01
        Stated depth accuracy ``a_z``, m.
    compass_accuracy : float, default 0.5° in rad
        Stated heading accuracy ``a_ψ``, rad.
    encoder_resolution : float, default 0.03° in rad
        Joint-angle quantisation step, rad.
    noise_scale : float, default 1.0
        Multiplies the Gaussian noise σ of depth and compass (0: quantisation
        only). Quantisation is not scaled.
    coverage : float, default 2.0
        Coverage factor ``k``: stated accuracy = k × total RMS error.
    depth_resolution : float, default 1e-3
        Depth output resolution, m (0: none).
    compass_resolution : float, default 0.1° in rad
        Heading output resolution, rad (0: none).
    depth_rate_hz, compass_rate_hz : float or None, default None
        Update rate of the sensor; None: a fresh reading every sample.
    block_size : int, default 4096
        Samples of noise drawn per call to the generator.

    Attributes
    ----------
    measured : (9,) bool ndarray
        True for z, ψ, q1..q5; x and y readings are NaN.
    sigma : (9,) ndarray
        Gaussian noise standard deviation per entry of ζ (m or rad).
    resolution : (9,) ndarray
        Quantisation step per entry (0: none).
    error_std : (9,) ndarray
        Total RMS reading error, ``sqrt(σ² + Δ²/12)`` (NaN for x, y).
    hold_steps : (9,) int ndarray
        Samples between fresh readings.
    """

    dof_names = DOF_NAMES

    def __init__(
        self,
        T: float,
        depth_accuracy: float = 0.01,
        compass_accuracy: float = math.radians(0.5),
        encoder_resolution: float = math.radians(0.03),
        *,
        noise_scale: float = 1.0,
        coverage: float = 2.0,
        depth_resolution: float = 1e-3,
        compass_resolution: float = math.radians(0.1),
        depth_rate_hz: float | None = None,
        compass_rate_hz: float | None = None,
        block_size: int = 4096,
    ):
        self.T = _finite_positive("T (s)", T)
        a_z = _finite_positive("depth_accuracy (m)", depth_accuracy)
        a_psi = _finite_positive("compass_accuracy (rad)", compass_accuracy)
        d_q = _finite_positive("encoder_resolution (rad)", encoder_resolution)
        scale = _finite_positive("noise_scale", noise_scale, allow_zero=True)
        k = _finite_positive("coverage", coverage)
        d_z = _finite_positive("depth_resolution (m)", depth_resolution, allow_zero=True)
        d_psi = _finite_positive("compass_resolution (rad)", compass_resolution, allow_zero=True)
        if not (isinstance(block_size, int) and block_size >= 1):
            raise ConfigError(f"block_size must be a positive int, got {block_size!r}")
        self.block_size = block_size
        self.noise_scale = scale
        self.coverage = k

        def noise_sigma(a, delta, name):
            try:
                target = (a / k) ** 2 - delta**2 / 12.0
            except OverflowError:
                raise PhysicsError(
                    f"{name}: accuracy {a!r} / resolution {delta!r} are too large to compute "
                    "with; use the values of a real sensor (m, rad)"
                ) from None
            if target < 0.0:
                raise ConfigError(
                    f"{name}: the resolution {delta!r} alone gives an RMS error above the "
                    f"stated accuracy/coverage {a / k!r}; use a finer resolution"
                )
            return math.sqrt(target)

        measured = np.array([False, False] + [True] * 7)
        sigma = np.zeros(9)
        sigma[2] = scale * noise_sigma(a_z, d_z, "depth")
        sigma[3] = scale * noise_sigma(a_psi, d_psi, "compass")
        res = np.zeros(9)
        res[2], res[3], res[4:] = d_z, d_psi, d_q
        self.measured = measured
        self.sigma = sigma
        self.resolution = res
        with np.errstate(over="ignore", invalid="ignore"):
            err = np.sqrt(sigma**2 + res**2 / 12.0)
        if not np.all(np.isfinite(err[measured])):
            raise PhysicsError(
                f"sensor accuracies/resolutions are too large to compute with (noise σ "
                f"{sigma[measured].tolist()}, resolution {res[measured].tolist()}); use values "
                "in metres and radians of a real sensor"
            )
        self.error_std = np.where(measured, err, np.nan)

        hold = np.ones(9, dtype=np.int64)
        for i, rate, name in (
            (2, depth_rate_hz, "depth_rate_hz"),
            (3, compass_rate_hz, "compass_rate_hz"),
        ):
            if rate is not None:
                r = _finite_positive(name, rate)
                hold[i] = max(1, round(1.0 / (r * self.T)))
        self.hold_steps = hold
        self._any_hold = bool(np.any(hold > 1))

        self._noisy = np.flatnonzero(sigma > 0.0)
        self._quantised = res > 0.0
        self._all_quantised = bool(np.all(self._quantised[measured]))
        safe = np.where(self._quantised, res, 1.0)
        self._res = safe
        self._inv_res = 1.0 / safe
        self._qidx = np.flatnonzero(self._quantised)
        self._n_unmeasured = int(np.count_nonzero(~measured))
        for arr in (self.measured, self.sigma, self.resolution, self.error_std, self.hold_steps):
            arr.flags.writeable = False

    def reset(self, rng: np.random.Generator) -> PoolSensorsState:
        """Fresh state for a run; all noise is drawn from ``rng``.

        Parameters
        ----------
        rng : numpy.random.Generator
            The run's generator (kept by reference and advanced by
            :meth:`measure`).
        """
        if not isinstance(rng, np.random.Generator):
            raise ConfigError(f"rng must be a numpy.random.Generator, got {rng!r}")
        state = PoolSensorsState(
            rng=rng,
            block=np.empty((0, 9)),
            block_start=0,
            last_valid=np.full(9, np.nan),
            held=np.full(9, np.nan),
        )
        self._refill(state, 0)
        return state

    def _refill(self, state: PoolSensorsState, k: int) -> None:
        block = np.zeros((self.block_size, 9))
        if self._noisy.size:
            block[:, self._noisy] = (
                state.rng.standard_normal((self.block_size, self._noisy.size))
                * self.sigma[self._noisy]
            )
        block[:, ~self.measured] = np.nan
        state.block = block
        state.block_start = k

    def measure(self, state: PoolSensorsState, k: int, zeta) -> np.ndarray:
        """Reading at sample ``k`` of the true generalized position ``zeta``.

        Parameters
        ----------
        state : PoolSensorsState
            From :meth:`reset`; updated in place.
        k : int
            Sample index. Call with k = 0, 1, 2, ... (the noise sequence is a
            function of the generator and the order of calls; repeating a
            ``k`` within a noise block repeats its noise).
        zeta : (9,) array_like
            True ζ = [x, y, z, ψ, q1..q5], m / rad (ψ continuous, unwrapped).

        Returns
        -------
        zeta_meas : (9,) ndarray
            Measured ζ; x and y are NaN. A NaN reading in a measured entry
            (a dropout upstream) is replaced by that entry's last valid one.
        """
        z = np.asarray(zeta, dtype=float)
        if z.shape != (9,):
            raise ShapeError(f"zeta must have shape (9,), got shape {z.shape}")
        i = k - state.block_start
        if i < 0 or i >= self.block_size:
            self._refill(state, k)
            i = 0
        y = z + state.block[i]
        if self._all_quantised:
            y *= self._inv_res
            np.round(y, out=y)
            y *= self._res
        elif self._qidx.size:
            q = self._qidx
            y[q] = np.round(y[q] * self._inv_res[q]) * self._res[q]
        if self._any_hold:
            fresh = ((k % self.hold_steps) == 0) | np.isnan(state.held)
            y = np.where(fresh, y, state.held)
            state.held[:] = y
        if np.count_nonzero(np.isnan(y)) > self._n_unmeasured:
            bad = np.isnan(y) & self.measured
            y[bad] = state.last_valid[bad]
        state.last_valid[:] = y
        return y

    def velocity_estimator(self, cutoff_hz=None) -> FilteredDifference:
        """A :class:`FilteredDifference` for the 7 measured DOFs [z, ψ, q1..q5].

        Parameters
        ----------
        cutoff_hz : float or (7,) array_like, optional
            Default :data:`POOL_VELOCITY_CUTOFF_HZ`: 3 Hz for z, 5 Hz for ψ,
            20 Hz for the joints. With this sensor model the resulting white-noise
            velocity error is about 3 cm/s (z) and 1.6°/s (ψ), see
            :func:`velocity_noise_std`; the encoders, whose error is
            quantisation only, give at most ~0.3°/s at 5 Hz. The lags
            (0.16 s and 0.03 s) are small against the seconds-long vehicle
            and sub-second joint responses. Tune in closed loop.
        """
        c = POOL_VELOCITY_CUTOFF_HZ if cutoff_hz is None else cutoff_hz
        return FilteredDifference(self.T, cutoff_hz=c, n=int(self.measured.sum()))


def velocity_noise_std(sigma, T: float, cutoff_hz) -> np.ndarray:
    """Standard deviation of the :class:`FilteredDifference` output for white position noise.

    For i.i.d. position errors of standard deviation σ the estimate's error
    is ``(1−a)/T · Σ_j a^j (n_{k−j} − n_{k−j−1})`` with ``a = e^{−2π f_c T}``,
    whose standard deviation is

    .. math::

        σ_v = \\frac{σ (1 − a)}{T} \\sqrt{\\frac{2}{1 + a}} ≈ 2π f_c σ .

    Parameters
    ----------
    sigma : float or array_like
        Position noise standard deviation (m or rad).
    T : float
        Sample time, s.
    cutoff_hz : float or array_like
        Filter cutoff, Hz.

    Returns
    -------
    ndarray
        σ_v (m/s or rad/s). Quantisation of a slowly varying signal is not
        white, so this overstates the encoder contribution.
    """
    a = np.exp(-2.0 * np.pi * np.asarray(cutoff_hz, dtype=float) * T)
    return np.asarray(sigma, dtype=float) * (1.0 - a) / T * np.sqrt(2.0 / (1.0 + a))


@dataclass
class FilteredDifferenceState:
    """Mutable state of :class:`FilteredDifference`."""

    prev: np.ndarray
    v: np.ndarray
    gap: np.ndarray = field(default_factory=lambda: np.zeros(0))
    started: bool = False
    any_gap: bool = False


class FilteredDifference:
    """Velocity estimate from measured positions: backward difference + first-order low-pass.

    .. math::

        d(k) = \\frac{y(k) − y(k−1)}{T}, \\qquad
        \\hat{\\dot y}(k) = a \\, \\hat{\\dot y}(k−1) + (1 − a) \\, d(k), \\qquad
        a = e^{−2π f_c T}

    The low-pass is the exact discretisation of ``1/(τ_f s + 1)``,
    ``τ_f = 1/(2π f_c)``, with the pole mapped by ``z = e^{sT}`` (the same form
    as :class:`uvms.actuation.filters.FirstOrderFilter`). For a slowly varying
    signal the estimate is the derivative delayed by ≈ τ_f (the filter's
    τ_f − T/2 plus the difference's T/2) with gain 1 at DC; a ramp is
    recovered exactly in steady state.

    Parameters
    ----------
    T : float
        Sample time, s.
    cutoff_hz : float or (n,) array_like, default 5.0
        Cutoff ``f_c`` per channel, Hz. The default suits quantisation-limited
        joint encoders (velocity error ≲ 0.3°/s at 0.03° steps, lag 32 ms);
        noisy channels need lower cutoffs, see :func:`velocity_noise_std` and
        :meth:`PoolSensors.velocity_estimator`.
    n : int, default 7
        Number of channels (the 7 measured DOFs of the pool experiment).

    Notes
    -----
    NaN inputs are dropouts: that channel's estimate is held, and the next
    valid sample is differenced against the last valid one over the elapsed
    time. The first sample only initialises the filter (estimate ``v0``).
    For z, ψ and the joints ``ξ = ζ̇`` (J is the identity there, Eq. 3), so
    the estimate is directly the body-frame velocity; see
    :func:`zeta_dot_to_xi` for the full conversion.
    """

    def __init__(self, T: float, cutoff_hz=5.0, n: int = 7):
        self.T = _finite_positive("T (s)", T)
        if not (isinstance(n, int) and n >= 1):
            raise ConfigError(f"n must be a positive int, got {n!r}")
        self.n = n
        fc = np.array(np.broadcast_to(np.asarray(cutoff_hz, dtype=float), (n,)), dtype=float)
        if np.shape(cutoff_hz) not in ((), (n,)):
            raise ShapeError(f"cutoff_hz must be a scalar or shape ({n},), got {cutoff_hz!r}")
        if not np.all(fc > 0.0) or np.any(np.isnan(fc)):
            raise PhysicsError(f"cutoff_hz must be > 0 Hz (inf: no filtering), got {cutoff_hz!r}")
        self.cutoff_hz = fc
        self.a = np.exp(-2.0 * np.pi * fc * self.T)
        self._b = (1.0 - self.a) / self.T
        for arr in (self.cutoff_hz, self.a):
            arr.flags.writeable = False

    def reset(self, v0=None) -> FilteredDifferenceState:
        """Fresh state; ``v0`` (n,) is the estimate before the first difference (default 0)."""
        v = np.zeros(self.n) if v0 is None else np.array(v0, dtype=float)
        if v.shape != (self.n,):
            raise ShapeError(f"v0 must have shape ({self.n},), got shape {v.shape}")
        return FilteredDifferenceState(prev=np.full(self.n, np.nan), v=v, gap=np.zeros(self.n))

    def apply(self, state: FilteredDifferenceState, y) -> np.ndarray:
        """Feed this sample's measured positions ``y`` (n,); return the velocity estimate (n,)."""
        y = np.asarray(y, dtype=float)
        if y.shape != (self.n,):
            raise ShapeError(f"y must have shape ({self.n},), got shape {y.shape}")
        if state.started and not state.any_gap and not np.isnan(y).any():
            d = y - state.prev
            d *= self._b
            state.v *= self.a
            state.v += d
            state.prev[:] = y
            return state.v.copy()
        return self._apply_slow(state, y)

    def _apply_slow(self, state: FilteredDifferenceState, y: np.ndarray) -> np.ndarray:
        valid = ~np.isnan(y)
        if not state.started:
            state.prev[valid] = y[valid]
            state.gap[:] = 0.0
            state.started = True
        else:
            has_prev = valid & ~np.isnan(state.prev)
            d = (y[has_prev] - state.prev[has_prev]) / (state.gap[has_prev] + 1.0)
            a = self.a[has_prev]
            state.v[has_prev] = a * state.v[has_prev] + self._b[has_prev] * d
            state.prev[valid] = y[valid]
            state.gap[valid] = 0.0
            state.gap[~valid] += 1.0
        state.any_gap = bool(np.any(state.gap > 0.0) or np.isnan(state.prev).any())
        return state.v.copy()


def zeta_dot_to_xi(zeta_dot, psi: float) -> np.ndarray:
    """Body-frame velocity ``ξ = J(ψ)ᵀ ζ̇`` from inertial rates (Eqs. 2–3; J⁻¹ = Jᵀ).

    Parameters
    ----------
    zeta_dot : (9,) array_like
        ζ̇ = [ẋ, ẏ, ż, ψ̇, q̇1..q̇5], m/s / rad/s.
    psi : float
        Yaw ψ, rad.

    Returns
    -------
    xi : (9,) ndarray
        ξ = [u, v, w, r, q̇1..q̇5]: ``u, v`` rotate (ẋ, ẏ) by −ψ, the rest is
        unchanged (w = ż, r = ψ̇ in this 4-DOF vehicle model). With
        unmeasured ẋ, ẏ (NaN) u and v are NaN and the rest is still valid.
    """
    zd = np.asarray(zeta_dot, dtype=float)
    if zd.shape != (9,):
        raise ShapeError(f"zeta_dot must have shape (9,), got shape {zd.shape}")
    c, s = math.cos(psi), math.sin(psi)
    xi = zd.copy()
    xi[0] = c * zd[0] + s * zd[1]
    xi[1] = -s * zd[0] + c * zd[1]
    return xi
