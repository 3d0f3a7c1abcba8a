"""Thrusters commanded by ESC pulse width: thrust curves, their inverse and thrust dynamics.

A real BlueROV2 thruster is commanded by a pulse width p (µs, 1100–1900 with
neutral 1500 for the T200's ESC), not by newtons. Its bollard thrust is a
measured function of p and of the supply voltage V, zero in a deadband around
neutral, and the thrust follows a change of command with a lag. This module
holds

* :class:`ThrustCurve`: the published table F(p, V) (N), interpolated
  bilinearly in p and V; :data:`CURVES` names the shipped ones (``"t200"``:
  Blue Robotics' T200 data at 10–20 V, ``data/t200.csv`` with its source);
* :class:`CurveAtVoltage`: F(p) at one voltage on a 1 µs grid, its limits
  F(p_min) … F(p_max), and the inverse p(f) to the nearest 1 µs (what a
  controller sends when it wants f newtons);
* :class:`LinearThrustDynamics`: a unit-gain linear filter from the curve's
  thrust to the thrust the vehicle feels, first order τ ḟ + f = f_curve or a
  transfer function num(s)/den(s), discretised exactly for a command held over
  the period (zero-order hold), returning the period average so that the
  plant gets the exact impulse of the continuous response.

The actuation stage that chains them is
:class:`uvms.actuation.model_stage.ModelActuation`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..errors import ConfigError, PhysicsError, ShapeError

#: N per kgf (standard gravity, the definition of the kilogram-force)
KGF = 9.80665
#: µs, the ESC's neutral pulse width
NEUTRAL_US = 1500.0

__all__ = [
    "CURVES",
    "KGF",
    "CurveAtVoltage",
    "LinearThrustDynamics",
    "ThrustCurve",
    "curve_thrusters",
    "thruster_limits",
]


class ThrustCurve:
    """A thruster's published bollard thrust F(p, V), N.

    Parameters
    ----------
    pwm : (np,) µs, increasing, evenly spaced.
    volts : (nv,) V, increasing.
    thrust : (nv, np) N; row i at ``volts[i]``.
    name : label for messages.

    Between table points F is bilinear in p and V; outside ``volts`` it is
    not defined (:meth:`at_voltage` raises).
    """

    def __init__(self, pwm, volts, thrust, name: str = "curve"):
        self.pwm = np.asarray(pwm, float)
        self.volts = np.asarray(volts, float)
        self.thrust = np.asarray(thrust, float)
        self.name = name
        if self.thrust.shape != (self.volts.size, self.pwm.size):
            raise ShapeError(
                f"curve {name}: thrust has shape {self.thrust.shape}, expected "
                f"({self.volts.size}, {self.pwm.size})"
            )
        if np.any(np.diff(self.pwm) <= 0) or np.any(np.diff(self.volts) <= 0):
            raise ConfigError(f"curve {name}: pwm and volts must increase")
        self.pwm_min = float(self.pwm[0])
        self.pwm_max = float(self.pwm[-1])
        self.v_min = float(self.volts[0])
        self.v_max = float(self.volts[-1])

    @classmethod
    def from_csv(cls, text: str, name: str) -> ThrustCurve:
        """Read ``voltage_V,pwm_us,thrust_kgf`` rows (``#`` comments, one header line)."""
        rows = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
        data = np.array([[float(x) for x in ln.split(",")] for ln in rows[1:]])
        volts = np.unique(data[:, 0])
        pwm = np.unique(data[:, 1])
        thrust = np.full((volts.size, pwm.size), np.nan)
        vi = np.searchsorted(volts, data[:, 0])
        pi = np.searchsorted(pwm, data[:, 1])
        thrust[vi, pi] = data[:, 2] * KGF
        if not np.all(np.isfinite(thrust)):
            raise ConfigError(f"curve {name}: the table does not cover every (V, pwm) pair")
        return cls(pwm, volts, thrust, name)

    def at_voltage(self, volts: float, deadband: float | None = None) -> CurveAtVoltage:
        """F(p) at ``volts`` on a 1 µs grid; ``deadband`` (µs) zeroes |p − 1500| ≤ deadband."""
        v = float(volts)
        if not (math.isfinite(v) and self.v_min <= v <= self.v_max):
            raise PhysicsError(
                f"battery voltage {volts!r} V is outside the {self.v_min:g}..{self.v_max:g} V "
                f"of the {self.name} data; the thrust there is unknown"
            )
        i = int(np.clip(np.searchsorted(self.volts, v, side="right") - 1, 0, self.volts.size - 2))
        w = (v - self.volts[i]) / (self.volts[i + 1] - self.volts[i])
        row = (1.0 - w) * self.thrust[i] + w * self.thrust[i + 1]
        grid = np.arange(self.pwm_min, self.pwm_max + 0.5, 1.0)
        table = np.interp(grid, self.pwm, row)
        if deadband is not None:
            table[np.abs(grid - NEUTRAL_US) <= deadband] = 0.0
        return CurveAtVoltage(grid, table, v, self.name)

    def __call__(self, pwm, volts: float) -> np.ndarray:
        """F(p, V), N, for an array of pulse widths (bilinear in the table)."""
        return self.at_voltage(volts).thrust(pwm)


@dataclass(frozen=True)
class CurveAtVoltage:
    """F(p) at one voltage: ``grid`` µs (1 µs steps) and ``table`` N."""

    grid: np.ndarray
    table: np.ndarray
    volts: float
    name: str

    @property
    def f_min(self) -> float:
        """Most negative thrust (full reverse), N."""
        return float(self.table.min())

    @property
    def f_max(self) -> float:
        """Largest thrust (full forward), N."""
        return float(self.table.max())

    def limited(self, lo: float, hi: float) -> CurveAtVoltage:
        """The same curve with commands restricted to ``lo``..``hi`` µs (a pwm_range)."""
        keep = (self.grid >= lo) & (self.grid <= hi)
        return CurveAtVoltage(self.grid[keep], self.table[keep], self.volts, self.name)

    def thrust(self, pwm) -> np.ndarray:
        """F(p), N: linear between the 1 µs points, p clipped to the grid."""
        return np.interp(np.asarray(pwm, float), self.grid, self.table)

    def pwm(self, f) -> np.ndarray:
        """The integer pulse width (µs) whose thrust is nearest to each ``f`` (N).

        Positive f is searched among p > 1500, negative among p < 1500, f = 0
        gives 1500 exactly. A thrust inside the deadband's gap goes to the
        nearest achievable value (possibly 1500, zero thrust). Ties take the
        pulse width closer to neutral.
        """
        f = np.atleast_1d(np.asarray(f, float))
        out = np.full(f.shape, NEUTRAL_US)
        fwd = self.grid >= NEUTRAL_US
        rev = self.grid <= NEUTRAL_US
        for mask, sel in ((fwd, f > 0.0), (rev, f < 0.0)):
            if not np.any(sel):
                continue
            g, t = self.grid[mask], self.table[mask]
            # distance to every grid point; ties resolved towards neutral
            d = np.abs(t[None, :] - f[sel, None]) + 1e-12 * np.abs(g - NEUTRAL_US)[None, :]
            out[sel] = g[np.argmin(d, axis=1)]
        return out


def _load_t200() -> ThrustCurve:
    text = resources.files("uvms.actuation").joinpath("data/t200.csv").read_text("utf-8")
    return ThrustCurve.from_csv(text, "t200")


#: The shipped curves, by the name a model file's ``curve`` gives.
CURVES: dict[str, ThrustCurve] = {"t200": _load_t200()}


class LinearThrustDynamics:
    """Unit-gain linear thrust response of ``n`` thrusters, exact for a held command.

    Parameters
    ----------
    num, den : polynomial coefficients in s, highest power first:
        f(s) = num(s)/den(s) · f_curve(s). First order τ: ``num=[1], den=[τ, 1]``.
    T : float
        Period over which each command is held, s.
    n : int
        Number of thrusters sharing this response.

    With the state-space form (A, B, C, D) of num/den, the held command u over
    [0, T] gives x(T) = Φ x(0) + Γ u and the period-average output
    ȳ = (1/T)∫₀ᵀ (C x + D u) dt = C̄ x(0) + D̄ u, all from one matrix
    exponential of [[A, B, 0], [0, 0, 0], [C, D, 0]]·T. The plant, which holds
    the thrust over the period, then receives exactly the impulse of the
    continuous response.
    """

    def __init__(self, num, den, T: float, n: int):
        from scipy.linalg import expm
        from scipy.signal import tf2ss

        if not (isinstance(T, int | float) and math.isfinite(T) and T > 0.0):
            raise PhysicsError(f"T must be a positive finite sample time in s, got {T!r}")
        A, B, C, D = (np.atleast_2d(np.asarray(a, float)) for a in tf2ss(num, den))
        nx = A.shape[0]
        W = np.zeros((nx + 2, nx + 2))
        W[:nx, :nx] = A
        W[:nx, nx] = B[:, 0]
        W[nx + 1, :nx] = C[0]
        W[nx + 1, nx] = D[0, 0]
        E = expm(W * T)
        self.phi = E[:nx, :nx]
        self.gamma = E[:nx, nx]
        self.c_avg = E[nx + 1, :nx] / T
        self.d_avg = E[nx + 1, nx] / T
        self._c = C[0].copy()
        # steady state for a constant u: x = (I − Φ)⁻¹ Γ u
        self._x_per_u = np.linalg.solve(np.eye(nx) - self.phi, self.gamma)
        self.T = float(T)
        self.n = int(n)
        self.nx = nx
        self.num = list(num)
        self.den = list(den)

    def reset(self, f0=None) -> np.ndarray:
        """State (n, nx) at rest at thrust ``f0`` (n,) N (default 0)."""
        f = np.zeros(self.n) if f0 is None else np.asarray(f0, float)
        if f.shape != (self.n,):
            raise ShapeError(f"f0 must have shape ({self.n},), got shape {f.shape}")
        return f[:, None] * self._x_per_u[None, :]

    def apply(self, state: np.ndarray, u) -> np.ndarray:
        """Advance one period under the held thrust ``u`` (n,) N; return the period average."""
        u = np.asarray(u, float)
        out = state @ self.c_avg + self.d_avg * u
        state[:] = state @ self.phi.T + u[:, None] * self.gamma[None, :]
        return out

    def output(self, state: np.ndarray) -> np.ndarray:
        """Instantaneous thrust at the end of the last period, (n,) N (D·u not included)."""
        return state @ self._c


def dynamics_coefficients(spec) -> tuple[list[float], list[float]] | None:
    """(num, den) of a ``[thrusters.dynamics]`` table, or None (no lag)."""
    if spec is None:
        return None
    if spec.kind == "first_order":
        return [1.0], [float(spec.time_constant), 1.0]
    return [float(x) for x in spec.num], [float(x) for x in spec.den]


def thruster_limits(spec) -> tuple[np.ndarray, np.ndarray]:
    """(f_min, f_max) per thruster of a model file, N: a curve's at ``battery_voltage``."""
    lo, hi = [], []
    for t in spec.thrusters:
        if t.curve is None:
            lo.append(t.f_min)
            hi.append(t.f_max)
        else:
            c = curve_of(spec, t)
            lo.append(c.f_min)
            hi.append(c.f_max)
    return np.array(lo, float), np.array(hi, float)


def curve_of(spec, t) -> CurveAtVoltage:
    """The :class:`CurveAtVoltage` of curve thruster ``t`` of model ``spec``."""
    c = CURVES[t.curve].at_voltage(spec.battery_voltage, t.pwm_deadband)
    if t.pwm_range is not None:
        c = c.limited(*t.pwm_range)
    return c


def curve_thrusters(spec) -> list[int]:
    """Indices of the model's thrusters that have a curve."""
    return [j for j, t in enumerate(spec.thrusters) if t.curve is not None]
