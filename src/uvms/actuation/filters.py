"""The stages of Section III.D between the DTDE law and the actuators.

Section III.D puts the DTDE output, Eq. (11), through an anti-windup scheme
and a first-order filter, giving ``τ_fdtd``, then adds a sign compensator:

.. math::

    τ = τ_{fdtd} + τ_{comp}, \\qquad τ_{comp} = K_w \\,\\mathrm{sgn}(τ_{fdtd})   \\quad (23)

Each piece is a separate stage with the same two methods,
``reset() -> state`` and ``apply(state, x) -> y``, so that the chain is
composed, not fused (the anti-windup itself is the controller feeding back
the applied τ(k−1), see :class:`uvms.control.base.Controller`). Parameters
are fixed at construction; state lives in the object ``reset`` returns
(``None`` for the stateless stages). Each ``apply`` is a few numpy
operations on an (n,) vector and costs ~1–2 µs; it returns a new array.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.errors import ConfigError, PhysicsError, ShapeError

__all__ = ["FirstOrderFilter", "Saturation", "SignCompensator"]


def _vector(name: str, value, n: int | None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        if n is None:
            return arr.reshape(1).copy()
        return np.full(n, float(arr))
    if arr.ndim != 1 or (n is not None and arr.shape != (n,)):
        want = "a scalar or a 1-D array" if n is None else f"a scalar or shape ({n},)"
        raise ShapeError(f"{name} must be {want}, got shape {arr.shape}")
    return arr.copy()


def _check_x(x, n: int) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != (n,):
        raise ShapeError(f"input must have shape ({n},), got shape {arr.shape}")
    return arr


class FirstOrderFilter:
    """Discrete first-order low-pass ``1/(τ_f s + 1)`` per channel, ``τ_f = 1/(2π f_c)``.

    .. math::

        y(k) = a \\, y(k−1) + (1 − a) \\, x(k), \\qquad a = e^{−T/τ_f}

    This is the exact (zero-order-hold) discretisation of ``1/(τ_f s + 1)``
    with the output read at the end of the period over which ``x(k)`` is
    held: ``y(k)`` equals the continuous response at ``t = kT`` for an input
    equal to ``x(k)`` on ``((k−1)T, kT]``. So a unit step gives exactly
    ``1 − e^{−kT/τ_f}`` and the DC gain is 1. The strictly causal ZOH form
    ``y(k) = a y(k−1) + (1−a) x(k−1)`` is the same filter delayed by one
    sample; it is not used because the chain would gain a sample of delay.

    Parameters
    ----------
    T : float
        Sample time, s.
    cutoff_hz : float or (n,) array_like
        Cutoff ``f_c`` per channel, Hz (> 0; ``inf`` passes the input through).
        The paper gives no value.
    n : int
        Number of channels.
    """

    def __init__(self, T: float, cutoff_hz, n: int):
        if not (isinstance(T, int | float) and math.isfinite(T) and T > 0.0):
            raise PhysicsError(f"T must be a positive finite sample time in s, got {T!r}")
        if not (isinstance(n, int) and n >= 1):
            raise ConfigError(f"n must be a positive int, got {n!r}")
        fc = _vector("cutoff_hz", cutoff_hz, n)
        if np.any(np.isnan(fc)) or np.any(fc <= 0.0):
            raise PhysicsError(f"cutoff_hz must be > 0 Hz (inf: no filtering), got {cutoff_hz!r}")
        self.T = float(T)
        self.n = n
        self.cutoff_hz = fc
        self.time_constant = 1.0 / (2.0 * np.pi * fc)
        self.a = np.exp(-2.0 * np.pi * fc * self.T)
        self._b = 1.0 - self.a
        for arr in (self.cutoff_hz, self.time_constant, self.a):
            arr.flags.writeable = False

    def reset(self, y0=None) -> np.ndarray:
        """Fresh state: the filter output ``y(−1)``, (n,) (default zeros)."""
        if y0 is None:
            return np.zeros(self.n)
        return _check_x(y0, self.n).copy()

    def apply(self, state: np.ndarray, x) -> np.ndarray:
        """Filter one sample ``x`` (n,); ``state`` is updated in place; returns ``y(k)`` (n,)."""
        x = _check_x(x, self.n)
        state *= self.a
        state += self._b * x
        return state.copy()


class SignCompensator:
    """The compensator of Eq. (23): ``τ = τ_fdtd + K_w sgn(τ_fdtd)``.

    Parameters
    ----------
    K_w : float or (n,) array_like
        Compensation gain per channel, ≥ 0, in the units of τ (N, N·m, or
        drive volts). Pool experiment: ``K_W = 0.1 diag(5, 5, 1, 1, 1, 1, 1)``.
    n : int, optional
        Number of channels; default ``len(K_w)`` (a scalar ``K_w`` then needs
        ``n``).

    Notes
    -----
    ``sgn(0) = 0``: an exactly zero input gets no compensation. The
    compensator is discontinuous at zero; that is the paper's design (it
    offsets dead zones and static friction) and a source of chattering.
    """

    def __init__(self, K_w, n: int | None = None):
        if n is not None and not (isinstance(n, int) and n >= 1):
            raise ConfigError(f"n must be a positive int, got {n!r}")
        if n is None and np.ndim(K_w) == 0:
            raise ShapeError("a scalar K_w needs n, the number of channels")
        k = _vector("K_w", K_w, n)
        if not np.all(np.isfinite(k)) or np.any(k < 0.0):
            raise ConfigError(f"K_w must be finite and >= 0, got {K_w!r}")
        self.K_w = k
        self.n = k.size
        self.K_w.flags.writeable = False

    def reset(self) -> None:
        """No state."""
        return None

    def apply(self, state, x) -> np.ndarray:
        """``x + K_w sgn(x)`` for ``x = τ_fdtd`` (n,)."""
        x = _check_x(x, self.n)
        return x + self.K_w * np.sign(x)


class Saturation:
    """Elementwise clamp to ``[lower, upper]``.

    Parameters
    ----------
    lower, upper : float or (n,) array_like
        Bounds per channel, ``lower ≤ upper`` (±inf allowed), e.g. ±5 V for
        the joint drives (Section V.A).
    n : int, optional
        Number of channels; default from the array bounds.
    """

    def __init__(self, lower, upper, n: int | None = None):
        if n is not None and not (isinstance(n, int) and n >= 1):
            raise ConfigError(f"n must be a positive int, got {n!r}")
        if n is None:
            sizes = {np.size(v) for v in (lower, upper) if np.ndim(v) > 0}
            if len(sizes) > 1:
                raise ShapeError(
                    f"lower and upper must have the same length, got {lower!r}, {upper!r}"
                )
            if not sizes:
                raise ShapeError("scalar lower and upper need n, the number of channels")
            n = sizes.pop()
        lo = _vector("lower", lower, n)
        hi = _vector("upper", upper, n)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise ConfigError(
                f"need lower <= upper elementwise, got lower={lower!r}, upper={upper!r}"
            )
        self.lower = lo
        self.upper = hi
        self.n = n
        self.lower.flags.writeable = False
        self.upper.flags.writeable = False

    @classmethod
    def symmetric(cls, limit, n: int | None = None) -> Saturation:
        """``Saturation(−limit, limit)``; ``limit`` ≥ 0."""
        lim = np.asarray(limit, dtype=float)
        if np.any(lim < 0.0):
            raise ConfigError(f"limit must be >= 0, got {limit!r}")
        return cls(-lim, lim, n)

    def reset(self) -> None:
        """No state."""
        return None

    def apply(self, state, x) -> np.ndarray:
        """``min(max(x, lower), upper)`` for ``x`` (n,)."""
        x = _check_x(x, self.n)
        return np.minimum(np.maximum(x, self.lower), self.upper)
