"""Classical discrete time-delay control (TDC), acceleration form.

The baseline the paper's DTDE is measured against (Youcef-Toumi & Ito 1990;
Hsia & Gao 1990), as written in docs/paper-reading.md:

.. math::

    τ(k) = τ(k-1) + \\bar M \\Big[ J^{-1}(k)\\big(\\ddot ζ_d(k) + K_D \\dot e(k)
           + K_P e(k) - \\dot J(k) ξ(k)\\big) - \\frac{ξ(k) - ξ(k-1)}{T} \\Big],
    \\qquad e = ζ_d - ζ

The bracket's first term is the desired body-frame acceleration (ζ̈ = Jξ̇ + J̇ξ,
Eq. 2); the second is the time-delayed estimate of the actual one, the mean
of ξ̇ over the previous sample, which is the acceleration τ(k−1) produced.
With M̄ = M the law cancels the unknown dynamics H exactly up to one sample of
delay; 0 < M̄ < 2M is the known bound of the estimation-error recursion
(Eq. 22 is the same condition for DTDE). Gains are continuous-time: K_P in
1/s², K_D in 1/s, M̄ in kg (kg·m²).

J(ψ) rotates x, y by ψ (Eq. 3), so J⁻¹ = Jᵀ and the vehicle's J̇ξ is the
rotation-rate term r·[−ẏ, ẋ]; z, ψ and the joints have J = I. Unlike DTDE's
J⁻¹(k+1), TDC needs J(k) only: no heading prediction.

State (:class:`TDCState`, from ``reset``): ξ(k−1). τ(k−1) is the loop's
applied command (anti-windup). Uncontrolled DOFs get τ_i = 0.

This module also holds the small kernels the other baselines share
(:func:`desired_acceleration`, :func:`inertial_to_body`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np

from ..errors import PhysicsError, ShapeError
from ..framework.config import FiniteFloat, Mask, PosFloat, Strict, nonnegative_gains, per_dof
from ..framework.forms import CTRL_TDC, TDC_LAYOUT
from ..framework.specs import ControllerSpec, LinearSpec, TuningSpace
from .base import Controller
from .dtde import _diag, _vehicle_type
from .kinematics import jdot_xi, jinv_apply, zeta_dot_v

__all__ = ["TDC", "TDCConfig", "TDCState", "desired_acceleration", "tdc_law"]


@nb.njit(cache=True)
def desired_acceleration(vt, kp, kd, controlled, zeta, xi, ref, out):
    """ξ̇_des = J⁻¹(ζ̈_d + K_D ė + K_P e − J̇ξ), body frame, into ``out`` (n,).

    ``ref`` is (3, n): ζ_d, ζ̇_d, ζ̈_d. ė = ζ̇_d − Jξ. Uncontrolled entries are 0.
    """
    n = zeta.shape[0]
    zdot = np.empty(n)
    zeta_dot_v(vt, zeta, xi, zdot)  # ζ̇ = J ξ
    w = np.empty(n)
    for i in range(n):
        if controlled[i]:
            w[i] = ref[2, i] + kd[i] * (ref[1, i] - zdot[i]) + kp[i] * (ref[0, i] - zeta[i])
        else:
            w[i] = 0.0
    # − J̇ξ (4-DOF: on (x, y), r·[ẏ, −ẋ]); only on controlled rows, as an uncontrolled
    # DOF may be unmeasured (NaN)
    nv = 6 if vt == 6 else 2
    any_c = False
    for i in range(nv):
        any_c = any_c or controlled[i]
    if any_c:
        jd = np.empty(n)
        jdot_xi(vt, zeta, xi, jd)
        for i in range(nv):
            if controlled[i]:
                w[i] -= jd[i]
    jinv_apply(vt, zeta, w, out)
    for i in range(n):
        if not controlled[i]:
            out[i] = 0.0


@nb.njit(cache=True)
def inertial_to_body(psi, w, out):
    """``out = J(ψ)ᵀ w``: an inertial (x, y) pair rotated into the body frame."""
    c = math.cos(psi)
    s = math.sin(psi)
    out[0] = c * w[0] + s * w[1]
    out[1] = -s * w[0] + c * w[1]
    for i in range(2, w.shape[0]):
        out[i] = w[i]


@nb.njit(cache=True)
def tdc_law(vt, mbar, kp, kd, T, controlled, zeta, xi, ref, tau_prev, xi_prev, out):
    """The TDC law into ``out`` (n,); ``xi_prev`` is ξ(k−1) and is overwritten with ξ(k)."""
    n = zeta.shape[0]
    desired_acceleration(vt, kp, kd, controlled, zeta, xi, ref, out)
    for i in range(n):
        if controlled[i]:
            out[i] = tau_prev[i] + mbar[i] * (out[i] - (xi[i] - xi_prev[i]) / T)
        else:
            out[i] = 0.0
        xi_prev[i] = xi[i]


def check_T(T) -> float:
    """A validated sample time, s."""
    if not (isinstance(T, int | float) and math.isfinite(T) and T > 0):
        raise PhysicsError(f"T must be a finite sample time > 0 s, got {T!r}")
    return float(T)


def controlled_mask(controlled, n: int) -> np.ndarray:
    """A read-only (n,) bool mask, default all True."""
    ctrl = np.ones(n, dtype=bool) if controlled is None else np.array(controlled, dtype=bool)
    if ctrl.shape != (n,):
        raise ShapeError(f"controlled must have {n} entries, got shape {ctrl.shape}")
    ctrl.setflags(write=False)
    return ctrl


def state_vector(name: str, value, n: int) -> np.ndarray:
    """A float copy of an (n,) state vector, checked."""
    arr = np.array(value, dtype=float)
    if arr.shape != (n,):
        raise ShapeError(f"{name} must have shape ({n},), got {arr.shape}")
    return arr


@dataclass
class TDCState:
    """ξ(k−1), body frame (m/s, rad/s); updated by every step."""

    xi_prev: np.ndarray


class TDC(Controller):
    """Classical discrete time-delay control (module docstring).

    Parameters
    ----------
    T : float
        Sample time, s.
    Mbar : (n,) or diagonal (n, n)
        M̄, kg (kg·m²): the constant inertia estimate. M̄ ≈ M is the usual
        choice; 0 < M̄ < 2M bounds the estimation error.
    K_P : (n,) 1/s².  K_D : (n,) 1/s.
    controlled : (n,) bool, default all True.
    n : int, default 9.
    """

    def __init__(self, T, Mbar, K_P, K_D, *, controlled=None, n: int = 9,
                 vehicle_dofs: str = "4dof"):  # fmt: skip
        self.T = check_T(T)
        self.n = n
        self._vt = _vehicle_type(vehicle_dofs)
        self.Mbar = _diag("Mbar", Mbar, n)
        self.K_P = _diag("K_P", K_P, n)
        self.K_D = _diag("K_D", K_D, n)
        self.controlled = controlled_mask(controlled, n)

    def reset(self, zeta0, xi0) -> TDCState:
        """ξ(−1) = ξ0: the first acceleration estimate is zero."""
        return TDCState(xi_prev=state_vector("xi0", xi0, self.n))

    def compiled_form(self):
        """The law for :mod:`uvms.sim.compiled`; None if ``step`` is overridden."""
        if type(self).step is not TDC.step:
            return None
        return TDC_LAYOUT.pack(self._vt, 0, self.controlled, self.T, Mbar=self.Mbar, K_P=self.K_P,
                               K_D=self.K_D)  # fmt: skip

    def compiled_state(self, state):
        """ξ(k−1), as :meth:`reset` gave it."""
        return TDC_LAYOUT.pack_state(xi_prev=state.xi_prev)

    def step(self, state, zeta, xi, ref, tau_prev) -> np.ndarray:
        out = np.empty(self.n)
        tdc_law(
            self._vt, self.Mbar, self.K_P, self.K_D, self.T, self.controlled,
            zeta, xi, ref, tau_prev, state.xi_prev, out,
        )  # fmt: skip
        return out


class TDCConfig(Strict):
    """``[controller] kind = "tdc"``. Gains per DOF in ``plant.dof_names`` order.

    ``Mbar`` in kg / kg·m², ``K_P`` in 1/s², ``K_D`` in 1/s.
    """

    kind: Literal["tdc"] = "tdc"
    T: PosFloat
    Mbar: list[FiniteFloat]
    K_P: list[FiniteFloat]
    K_D: list[FiniteFloat]
    controlled: Mask | None = None

    _n = per_dof("Mbar", "K_P", "K_D", "controlled")
    _gains = nonnegative_gains("Mbar", "K_P", "K_D")


def _build(cfg, plant, reference, strict: bool = False, input_gain=None) -> TDC:
    """From the scenario table. Gains are in command units, so ``input_gain`` is not used."""
    return TDC(cfg.T, cfg.Mbar, cfg.K_P, cfg.K_D, controlled=cfg.controlled, n=plant.dof,
               vehicle_dofs=plant.vehicle_dofs)  # fmt: skip


def tuning_table(th, m, T) -> dict:
    """θ = (M̄/m, ω) per DOF: M̄ = (M̄/m)·m, K_P = ω², K_D = 2ω."""
    w = th[:, 1]
    return dict(kind="tdc", T=T, Mbar=(th[:, 0] * m).tolist(), K_P=(w**2).tolist(),
                K_D=(2 * w).tolist())  # fmt: skip


def scalar_step(Mbar, K_P, K_D, T):
    """The TDC law on one DOF with J = 1; memory ``c = (τ(k−1), v(k−1))``."""

    def step(c, x, v, xd, vd, ad):
        tau_prev, v_prev = c
        a_meas = (v - v_prev) / T
        tau = tau_prev + Mbar * (ad + K_D * (vd - v) + K_P * (xd - x) - a_meas)
        return tau, (tau, v)

    return step


SPEC = ControllerSpec(
    kind="tdc",
    config=TDCConfig,
    build=_build,
    summary="classical time-delay control, acceleration form",
    compiled_code=CTRL_TDC,
    units={"Mbar": "kg, kg m²", "K_P": "1/s²", "K_D": "1/s"},
    force_unit_keys=("Mbar",),
    tuning=TuningSpace(
        names=("Mbar/m", "omega"), lo=(1e-5, 0.3), hi=(2.0, 1e3), to_table=tuning_table,
        doc="M̄ = (M̄/m)·m, K_P = ω², K_D = 2ω (critically damped error)",
        pool_lo=(1e-8, 0.1), pool_hi=(2.0, 1e3), param_of={"Mbar/m": "Mbar", "omega": "K_P"},
    ),
    linear=LinearSpec(state_names=("x", "v", "tau_prev", "v_prev"), law_kw=(),
                      gain_units=("1/s²", "1/s"), scalar_step=scalar_step),
)  # fmt: skip
