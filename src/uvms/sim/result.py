"""Labelled simulation results."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SimResult:
    """One closed-loop run, sampled at the control instants t_k = kT.

    Every array has one row per completed control step (``steps``): the row
    holds the true state at t_k, the reference at t_k, the command computed
    from the measurement at t_k and what the plant received over
    [t_k, t_k + T).

    Attributes
    ----------
    t : (N,) s.
    zeta, xi : (N, n) true ζ (m, rad) and ξ (body frame, m/s, rad/s).
    zeta_meas, xi_meas : (N, n) what the controller saw (NaN where not measured).
    ref : (N, 3, n) ζ_d, ζ̇_d, ζ̈_d.
    tau_cmd : (N, n) controller output τ(k).
    tau_applied : (N, n) generalized force the plant received.
    channels : actuator-level logs, e.g. ``thrust`` (N, 6) N, ``volts`` (N, 5) V.
    dof_names, dof_units : labels of the n columns.
    T : control period, s.  success, message : outcome.
    final_zeta, final_xi : state at t_N = N·T (after the last step).
    wall_s : seconds spent in the simulation loop.
    seed : the seed of the run's random generator (None if nothing was random).
    info : extra scalar counters (e.g. sensor dropouts).
    tau_d : (N, n) disturbance τ_d(t_k), N / N·m (vehicle part body frame).
    every : rows are every ``every``-th control step (k = 0, every, 2·every, ...).
    completed : control steps completed (``N`` when ``every`` is 1).
    final_t : s, the time of ``final_zeta``/``final_xi``.
    full : with ``every > 1``, t, ζ and ζ_d at every step (see :meth:`full_rate`).
    """

    t: np.ndarray
    zeta: np.ndarray
    xi: np.ndarray
    zeta_meas: np.ndarray
    xi_meas: np.ndarray
    ref: np.ndarray
    tau_cmd: np.ndarray
    tau_applied: np.ndarray
    channels: dict[str, np.ndarray]
    dof_names: tuple[str, ...]
    dof_units: tuple[str, ...]
    T: float
    success: bool
    message: str
    final_zeta: np.ndarray
    final_xi: np.ndarray
    wall_s: float
    seed: int | None = None
    info: dict = field(default_factory=dict)
    tau_d: np.ndarray | None = None
    every: int = 1
    completed: int | None = None
    final_t: float | None = None
    full: FullRate | None = None

    @property
    def steps(self) -> int:
        """Control steps completed (more than :attr:`rows` when ``every > 1``)."""
        return int(self.t.size if self.completed is None else self.completed)

    @property
    def rows(self) -> int:
        """Logged rows."""
        return int(self.t.size)

    def full_rate(self) -> SimResult | FullRate:
        """t, ζ, ζ_d and the error at every control step, for metrics.

        The result itself when every step was logged, else its :class:`FullRate`.
        """
        return self if self.full is None else self.full

    @property
    def zeta_d(self) -> np.ndarray:
        return self.ref[:, 0, :]

    @property
    def error(self) -> np.ndarray:
        """e = ζ_d − ζ, (N, n); the vehicle's Euler-angle errors wrapped to (−π, π]."""
        return _error(self.ref[:, 0, :], self.zeta, self.dof_names)


#: vehicle DOFs whose error is an angle difference, wrapped (ψ on a 4-DOF vehicle; φ, θ, ψ on 6)
VEHICLE_ANGLES = ("phi", "theta", "psi")


def _error(zeta_d: np.ndarray, zeta: np.ndarray, names) -> np.ndarray:
    e = zeta_d - zeta
    names = tuple(names)
    n_veh = 6 if names[3:6] == VEHICLE_ANGLES else 4  # the vehicle's DOFs come first
    for i, name in enumerate(names[:n_veh]):
        if name in VEHICLE_ANGLES:
            e[:, i] = np.angle(np.exp(1j * e[:, i]))
    return e


@dataclass(frozen=True)
class FullRate:
    """t (N,) s, ζ and ζ_d (N, n) at every control step of a decimated run.

    Has the attributes the metrics read (``t``, ``zeta``, ``zeta_d``,
    ``error``, ``steps``, ``dof_names``), so metrics use every step even when
    :class:`SimResult` logged only every N-th.
    """

    t: np.ndarray
    zeta: np.ndarray
    zeta_d: np.ndarray
    dof_names: tuple[str, ...]
    T: float

    @property
    def steps(self) -> int:
        return int(self.t.size)

    @property
    def error(self) -> np.ndarray:
        """e = ζ_d − ζ, (N, n); yaw error wrapped to (−π, π]."""
        return _error(self.zeta_d, self.zeta, self.dof_names)
