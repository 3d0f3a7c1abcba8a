"""The stage interfaces: sensing → control → actuation, and the ideal stages.

Every controller follows :class:`Controller`; the simulator only ever calls
``reset`` and ``step`` and never branches on a controller's type or name.
Controller *parameters* are frozen at construction; controller *state*
(τ(k−1), ξ(k−1), filter states, ...) lives in the object that ``reset``
returns, so one controller object can drive many runs and a reset always
gives the same result.

Shapes: every array is length ``n = plant.dof`` (9 for the paper's UVMS),
ordered as the plant's ``dof_names``; SI units (m, rad, N, N·m, or volts for
joint drives when an actuation chain says so).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from .forms import ACT_DIRECT, SENS_PERFECT, plain_form


class Controller(ABC):
    """A discrete-time controller running at a fixed sample time ``T``.

    Attributes
    ----------
    T : float
        Sample time, s.
    n : int
        Length of every input and output vector.
    """

    T: float
    n: int

    @abstractmethod
    def reset(self, zeta0: np.ndarray, xi0: np.ndarray) -> Any:
        """Return a fresh controller state for a run starting at (ζ0, ξ0)."""

    @abstractmethod
    def step(
        self,
        state: Any,
        zeta: np.ndarray,
        xi: np.ndarray,
        ref: np.ndarray,
        tau_prev: np.ndarray,
    ) -> np.ndarray:
        """Compute the command τ(k), shape (n,).

        Parameters
        ----------
        state
            The object returned by :meth:`reset`; updated in place.
        zeta : (n,) measured ζ(k) = [x, y, z, ψ, q1..q5], m / rad.
        xi : (n,) measured ξ(k) = [u, v, w, r, q̇1..q̇5], body frame, m/s / rad/s.
        ref : (3, n) the reference at k: rows ζ_d, ζ̇_d, ζ̈_d.
        tau_prev : (n,) τ(k−1) as actually applied (after saturation and
            filtering: the anti-windup signal of Section III.D).

        Returns
        -------
        tau : (n,) a new array (the caller may keep it).
        """


class Actuation(ABC):
    """Turns the controller's generalized command into what the plant receives.

    ``apply`` returns the generalized force τ the plant gets (held over the
    control period), the signal fed back to the controller as τ(k−1)
    (anti-windup), and the actuator-level channels to log (e.g. thrust in N,
    drive volts). ``channels`` names those and their widths.
    """

    channels: dict[str, int] = {}

    @abstractmethod
    def reset(self) -> Any:
        """Return a fresh actuation state."""

    @abstractmethod
    def apply(
        self, state: Any, tau_cmd: np.ndarray, t: float
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """Return ``(tau_applied, tau_feedback, channel_values)``."""


class DirectActuation(Actuation):
    """Ideal actuation: the plant receives the command unchanged (the paper's Section IV)."""

    channels: dict[str, int] = {}

    def reset(self) -> None:
        return None

    def apply(self, state, tau_cmd, t):
        return tau_cmd, tau_cmd, ()

    def compiled_form(self):
        """The compiled form (:mod:`uvms.framework.forms`); None if ``apply`` is overridden."""
        if type(self).apply is not DirectActuation.apply:
            return None
        return plain_form(ACT_DIRECT)


class Sensing(ABC):
    """Produces the controller's measurements at each sample k.

    ``reset(rng)`` returns a fresh state (all randomness comes from ``rng``,
    a seeded :class:`numpy.random.Generator`); ``measure`` returns the
    measured ``(zeta, xi)`` (both (n,)) from the true state at sample k.
    ``n_dropouts(state)`` counts samples that were missing.
    """

    @abstractmethod
    def reset(self, rng: np.random.Generator, n_steps: int) -> Any: ...

    @abstractmethod
    def measure(
        self, state: Any, k: int, zeta: np.ndarray, xi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]: ...

    def n_dropouts(self, state: Any) -> int:
        return 0


class PerfectSensing(Sensing):
    """The true state, as in the paper's simulation study (Section IV)."""

    def reset(self, rng, n_steps):
        return None

    def measure(self, state, k, zeta, xi):
        return zeta, xi

    def compiled_form(self):
        """The compiled form (:mod:`uvms.framework.forms`); None if ``measure`` is overridden."""
        cls = type(self)
        if cls.measure is not PerfectSensing.measure or cls.reset is not PerfectSensing.reset:
            return None
        return plain_form(SENS_PERFECT)
