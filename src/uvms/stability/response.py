"""Time response of one DOF's linear loop, sample by sample, with the laws as written.

Independent of :func:`uvms.stability.linear.closed_loop_matrix`, so the two
can be checked against each other: the plant is propagated by
:func:`uvms.stability.plant.zoh_plant` and each law is evaluated as written
by its controller's ``SPEC.linear.scalar_step`` (``"dtde"``: Eq. (11)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, ShapeError
from .loop import Loop, finite, linear_spec
from .plant import zoh_plant

__all__ = [
    "LinearResponse",
    "simulate_linear",
]


@dataclass(frozen=True)
class LinearResponse:
    """Sample-by-sample response of one DOF's linear loop (:func:`simulate_linear`).

    Attributes
    ----------
    law : str
    T : float
        Sample time, s.
    t : (n_steps + 1,) ndarray
        Sample instants k·T, s.
    states : (n_steps + 1, n) ndarray
        Closed-loop state at each sample, ordered as ``state_names``.
    tau : (n_steps,) ndarray
        Command τ(k) held over [kT, (k+1)T), N (N·m).
    state_names : tuple of str
    """

    law: str
    T: float
    t: np.ndarray
    states: np.ndarray
    tau: np.ndarray
    state_names: tuple[str, ...]

    @property
    def x(self) -> np.ndarray:
        """Position x(k), m (rad), shape (n_steps + 1,)."""
        return self.states[:, 0]

    @property
    def v(self) -> np.ndarray:
        """Velocity v(k), m/s (rad/s), shape (n_steps + 1,)."""
        return self.states[:, 1]


def _per_step(name: str, value, n_steps: int, width: int | None = None) -> np.ndarray:
    shape = (n_steps,) if width is None else (n_steps, width)
    arr = np.asarray(value, dtype=float)
    try:
        arr = np.broadcast_to(arr, shape)
    except ValueError:
        raise ShapeError(f"{name} must broadcast to shape {shape}, got shape {arr.shape}") from None
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite")
    return arr


def simulate_linear(
    loop: Loop,
    *,
    x0: float,
    v0: float,
    n_steps: int,
    w=None,
    ref=None,
    tau_prev0: float = 0.0,
    v_prev0: float | None = None,
    a_hat0: float = 0.0,
) -> LinearResponse:
    """Time simulation of one DOF's linear loop, sample by sample.

    Independent of :func:`closed_loop_matrix`: the plant is propagated by
    :func:`zoh_plant` and the law is evaluated as written in the module
    docstring (``"dtde"``: Eq. (11)), so the two can be checked against each
    other.

    Parameters
    ----------
    loop : Loop
    x0, v0 : float
        x(0), m (rad), and v(0), m/s (rad/s).
    n_steps : int
        Number of samples, >= 0.
    w : array_like, optional
        Disturbance force, N (N·m), scalar or shape (n_steps,); w[k] is held
        over [kT, (k+1)T) and adds to τ(k). Default 0.
    ref : array_like, optional
        Shape (n_steps, 3): rows ``(x_d(k), v_d(k), a_d(k))``. Default 0
        (regulation). dtde ignores a_d.
    tau_prev0 : float
        τ(−1), N (N·m).
    v_prev0 : float, optional
        v(−1) for tdc/tde; default v0 (zero initial difference quotient).
    a_hat0 : float
        â(−1) for tde, m/s² (rad/s²).

    Returns
    -------
    LinearResponse
        ``states[0]`` is the initial state ``[x0, v0, tau_prev0, v_prev0, a_hat0]``
        truncated to the law's state.
    """
    p = loop
    if int(n_steps) != n_steps or n_steps < 0:
        raise ConfigError(f"n_steps must be a non-negative integer, got {n_steps!r}")
    n_steps = int(n_steps)
    x, v = finite("x0", x0), finite("v0", v0)
    w = _per_step("w", 0.0 if w is None else w, n_steps)
    ref = _per_step("ref", 0.0 if ref is None else ref, n_steps, 3)
    v_prev = v if v_prev0 is None else finite("v_prev0", v_prev0)
    c = (finite("tau_prev0", tau_prev0), v_prev, finite("a_hat0", a_hat0))
    names = p.state_names
    c = c[: len(names) - 2]
    step = linear_spec(p.law).scalar_step(p.Mbar, p.K_P, p.K_D, p.T, **p.law_kw)
    Phi, Gam = zoh_plant(p.m, p.d, p.T)

    states = np.empty((n_steps + 1, len(names)))
    tau = np.empty(n_steps)
    states[0] = (x, v, *c)
    for k in range(n_steps):
        tau[k], c = step(c, x, v, *ref[k])
        u = tau[k] + w[k]
        x, v = (
            Phi[0, 0] * x + Phi[0, 1] * v + Gam[0] * u,
            Phi[1, 0] * x + Phi[1, 1] * v + Gam[1] * u,
        )
        states[k + 1] = (x, v, *c)
    return LinearResponse(
        law=p.law,
        T=p.T,
        t=np.arange(n_steps + 1) * p.T,
        states=states,
        tau=tau,
        state_names=names,
    )
