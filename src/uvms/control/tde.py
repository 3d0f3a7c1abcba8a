"""Continuous-time time-delay estimation (TDE) with a numerically differentiated velocity.

The TDE the paper says DTDE improves on (its refs. [14]–[19]): the
continuous law

.. math::

    τ(t) = τ(t-L) + \\bar M \\big[ J^{-1}(\\ddot ζ_d + K_D \\dot e + K_P e - \\dot J ξ)
           - \\hat{\\dot ξ}(t-L) \\big]

with L = T, implemented digitally with the acceleration ξ̇ taken from a
differentiator, as a practitioner builds it: the backward difference of the
measured velocity through a first-order low-pass of cutoff f_c,

.. math::

    \\hat a(k) = α \\hat a(k-1) + (1-α)\\,\\frac{ξ(k) - ξ(k-1)}{T},
    \\qquad α = e^{-2π f_c T},

    τ(k) = τ(k-1) + \\bar M \\big[ ξ̇_{des}(k) - \\hat a(k) \\big].

The raw difference quotient is the exact mean of ξ̇ over the previous sample,
so â is the exact zero-order-hold discretisation of ``ω_c⁻¹ â̇ + â = ξ̇``
(ω_c = 2π f_c): the design (gains, f_c) is continuous-time and does not
change with T. ``f_c = inf`` gives α = 0 and reduces the law to
:mod:`uvms.control.tdc` exactly. This is the ``"tde"`` law of
:mod:`uvms.stability.loop`, here with the 9-DOF kinematics (J⁻¹ = Jᵀ,
J̇ξ the rotation-rate term, see :mod:`uvms.control.tdc`).

State (:class:`TDEState`): ξ(k−1) and â(k−1). Units: M̄ kg (kg·m²),
K_P 1/s², K_D 1/s, f_c Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np

from ..errors import PhysicsError
from ..framework.config import (
    FiniteFloat,
    Mask,
    PosFloat,
    PosFloatOrInf,
    Strict,
    nonnegative_gains,
    per_dof,
)
from ..framework.forms import CTRL_TDE, TDE_LAYOUT
from ..framework.specs import ControllerSpec, LinearSpec, TuningSpace
from .base import Controller
from .dtde import _diag, _vehicle_type
from .tdc import check_T, controlled_mask, desired_acceleration, state_vector
from .tdc import tuning_table as tdc_tuning_table

__all__ = ["TDE", "TDEConfig", "TDEState", "tde_law"]


@nb.njit(cache=True)
def tde_law(vt, mbar, kp, kd, alpha, T, controlled, zeta, xi, ref, tau_prev, xi_prev, a_hat, out):
    """The TDE law into ``out``; ``xi_prev`` and ``a_hat`` are advanced to sample k."""
    n = zeta.shape[0]
    desired_acceleration(vt, kp, kd, controlled, zeta, xi, ref, out)
    for i in range(n):
        a_hat[i] = alpha[i] * a_hat[i] + (1.0 - alpha[i]) * (xi[i] - xi_prev[i]) / T
        xi_prev[i] = xi[i]
        if controlled[i]:
            out[i] = tau_prev[i] + mbar[i] * (out[i] - a_hat[i])
        else:
            out[i] = 0.0


@dataclass
class TDEState:
    """ξ(k−1) (m/s, rad/s) and the filtered acceleration â(k−1) (m/s², rad/s²)."""

    xi_prev: np.ndarray
    a_hat: np.ndarray


class TDE(Controller):
    """Continuous TDE with a filtered numerical derivative (module docstring).

    Parameters
    ----------
    T : float
        Sample time, s.
    Mbar : (n,) kg (kg·m²).  K_P : (n,) 1/s².  K_D : (n,) 1/s.
    accel_cutoff_hz : float or (n,)
        f_c of the acceleration estimate, Hz (> 0; ``inf``: no filter, = TDC).
    controlled : (n,) bool, default all True.
    """

    def __init__(self, T, Mbar, K_P, K_D, accel_cutoff_hz, *, controlled=None, n: int = 9,
                 vehicle_dofs: str = "4dof"):  # fmt: skip
        self.T = check_T(T)
        self.n = n
        self._vt = _vehicle_type(vehicle_dofs)
        self.Mbar = _diag("Mbar", Mbar, n)
        self.K_P = _diag("K_P", K_P, n)
        self.K_D = _diag("K_D", K_D, n)
        fc = np.broadcast_to(np.asarray(accel_cutoff_hz, dtype=float), (n,)).copy()
        if np.any(np.isnan(fc)) or np.any(fc <= 0):
            raise PhysicsError(
                f"accel_cutoff_hz must be > 0 Hz (inf: no filtering), got {fc.tolist()}"
            )
        self.accel_cutoff_hz = fc
        self.alpha = np.exp(-2.0 * np.pi * fc * self.T)
        for a in (self.accel_cutoff_hz, self.alpha):
            a.setflags(write=False)
        self.controlled = controlled_mask(controlled, n)

    def reset(self, zeta0, xi0) -> TDEState:
        """ξ(−1) = ξ0 and â(−1) = 0."""
        return TDEState(xi_prev=state_vector("xi0", xi0, self.n), a_hat=np.zeros(self.n))

    def compiled_form(self):
        """The law for :mod:`uvms.sim.compiled`; None if ``step`` is overridden."""
        if type(self).step is not TDE.step:
            return None
        return TDE_LAYOUT.pack(self._vt, 0, self.controlled, self.T, Mbar=self.Mbar, K_P=self.K_P,
                               K_D=self.K_D, alpha=self.alpha)  # fmt: skip

    def compiled_state(self, state):
        """ξ(k−1) and â(k−1), as :meth:`reset` gave them."""
        return TDE_LAYOUT.pack_state(xi_prev=state.xi_prev, a_hat=state.a_hat)

    def step(self, state, zeta, xi, ref, tau_prev) -> np.ndarray:
        out = np.empty(self.n)
        tde_law(
            self._vt, self.Mbar, self.K_P, self.K_D, self.alpha, self.T, self.controlled,
            zeta, xi, ref, tau_prev, state.xi_prev, state.a_hat, out,
        )  # fmt: skip
        return out


class TDEConfig(Strict):
    """``[controller] kind = "tde"``: as ``tdc`` plus ``accel_cutoff_hz`` (9 numbers, Hz)."""

    kind: Literal["tde"] = "tde"
    T: PosFloat
    Mbar: list[FiniteFloat]
    K_P: list[FiniteFloat]
    K_D: list[FiniteFloat]
    accel_cutoff_hz: list[PosFloatOrInf]
    controlled: Mask | None = None

    _n = per_dof("Mbar", "K_P", "K_D", "accel_cutoff_hz", "controlled")
    _gains = nonnegative_gains("Mbar", "K_P", "K_D")


def _build(cfg, plant, reference, strict: bool = False, input_gain=None) -> TDE:
    """From the scenario table. Gains are in command units, so ``input_gain`` is not used."""
    return TDE(cfg.T, cfg.Mbar, cfg.K_P, cfg.K_D, cfg.accel_cutoff_hz, controlled=cfg.controlled,
               n=plant.dof, vehicle_dofs=plant.vehicle_dofs)  # fmt: skip


def tuning_table(th, m, T) -> dict:
    """As tdc's, plus θ[:, 2] = the acceleration filter cutoff f_c, Hz."""
    d = tdc_tuning_table(th, m, T)
    d.update(kind="tde", accel_cutoff_hz=th[:, 2].tolist())
    return d


def scalar_step(Mbar, K_P, K_D, T, f_c):
    """The TDE law on one DOF with J = 1; memory ``c = (τ(k−1), v(k−1), â(k−1))``."""
    alpha = math.exp(-2.0 * math.pi * float(f_c) * T)

    def step(c, x, v, xd, vd, ad):
        tau_prev, v_prev, a_prev = c
        a_hat = alpha * a_prev + (1.0 - alpha) * (v - v_prev) / T
        tau = tau_prev + Mbar * (ad + K_D * (vd - v) + K_P * (xd - x) - a_hat)
        return tau, (tau, v, a_hat)

    return step


SPEC = ControllerSpec(
    kind="tde",
    config=TDEConfig,
    build=_build,
    summary="time-delay control with a filtered acceleration estimate",
    compiled_code=CTRL_TDE,
    units={"Mbar": "kg, kg m²", "K_P": "1/s²", "K_D": "1/s", "accel_cutoff_hz": "Hz"},
    force_unit_keys=("Mbar",),
    tuning=TuningSpace(
        names=("Mbar/m", "omega", "f_c"), lo=(1e-5, 0.3, 0.5), hi=(2.0, 1e3, 500.0),
        to_table=tuning_table, doc="as tdc, plus the acceleration filter cutoff f_c (Hz)",
        pool_lo=(1e-8, 0.1, 0.1), pool_hi=(2.0, 1e3, 1e3),
        param_of={"Mbar/m": "Mbar", "omega": "K_P", "f_c": "accel_cutoff_hz"},
    ),
    linear=LinearSpec(state_names=("x", "v", "tau_prev", "v_prev", "a_hat_prev"),
                      law_kw=("f_c",), gain_units=("1/s²", "1/s"), scalar_step=scalar_step),
)  # fmt: skip
