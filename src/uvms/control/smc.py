"""Model-based sliding-mode control with a smooth boundary layer (UUV Simulator's MB-SMC).

The law of UUV Simulator's ``rov_mb_sm_controller`` (uuvsimulator/uuv_simulator,
``uuv_trajectory_control``), with its defaults of no integral term in the
surface and a constant (non-adaptive) uncertainty bound, written for the
9-DOF UVMS (inertial errors, J⁻¹ = Jᵀ, Eq. 3):

.. math::

    s = \\dot e + Λ e, \\qquad a_r = J^{-1}\\big(\\ddot ζ_d + Λ \\dot e - \\dot J ξ\\big)

    τ = \\underbrace{\\hat M(ζ) a_r - \\hat f(ζ, ξ)}_{\\text{equivalent control}}
        + J^{T}\\Big(K s + ρ \\tfrac{2}{π} \\arctan(c\\, s)\\Big)

The arctan is the boundary layer: it replaces sgn(s) by a slope-c ramp of
width ~1/c, trading the ideal sliding mode's invariance for no chattering.
M̂, f̂ are the plant model with the same model-error factors as
:mod:`uvms.control.ctc`. Units per DOF: Λ 1/s, K N·s/m (N·m·s/rad),
ρ N (N·m), c s/m (s/rad). Stateless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np

from ..errors import PhysicsError
from ..framework.config import Mask, NonNegFloat, PosFloat, Strict, per_dof
from ..framework.forms import CTRL_SMC, SMC_LAYOUT
from ..framework.specs import ControllerSpec, TuningSpace
from ..model.plant import UVMS
from .base import Controller
from .ctc import ModelErrorConfig, _inv_gain, model_inverse_dynamics, model_with_error
from .dtde import _diag
from .kinematics import jT_apply, zeta_dot_v
from .tdc import check_T, controlled_mask, desired_acceleration

__all__ = ["SMC", "SMCConfig", "SMCState", "smc_law"]


@nb.njit(cache=True)
def smc_law(vt, P, lam, k, rho, c_bl, controlled, inv_gain, zeta, xi, ref, out):
    """Sliding-mode law into ``out`` (n,)."""
    n = zeta.shape[0]
    zero = np.zeros(n)
    acc = np.empty(n)
    # a_r: ζ̈_d + Λ ė − J̇ξ, in the body frame
    desired_acceleration(vt, zero, lam, controlled, zeta, xi, ref, acc)
    model_inverse_dynamics(P, zeta, xi, acc, controlled, inv_gain, out)
    zdot = np.empty(n)
    zeta_dot_v(vt, zeta, xi, zdot)  # ζ̇ = J ξ
    w = np.zeros(n)
    for i in range(n):
        if not controlled[i]:
            continue
        s = (ref[1, i] - zdot[i]) + lam[i] * (ref[0, i] - zeta[i])
        w[i] = k[i] * s + rho[i] * (2.0 / math.pi) * math.atan(c_bl[i] * s)
    wb = np.empty(n)
    jT_apply(vt, zeta, w, wb)  # inertial force into the body frame
    for i in range(n):
        out[i] += wb[i] * inv_gain[i]
    for i in range(n):
        if not controlled[i]:
            out[i] = 0.0


@dataclass
class SMCState:
    """The sliding-mode law keeps no state."""


class SMC(Controller):
    """Model-based sliding mode with an arctan boundary layer (module docstring).

    Parameters
    ----------
    T : float
        Sample time, s.
    model : UVMS
        The controller's model (:func:`uvms.control.ctc.model_with_error`).
    Lambda : (n,) 1/s, surface slope.  K : (n,) linear gain on s.
    rho : (n,) robust-term amplitude.  c : (n,) boundary-layer slope.
    controlled : (n,) bool.  input_gain : (n,), optional (see CTC).
    """

    def __init__(self, T, model: UVMS, Lambda, K, rho, c, *, controlled=None, input_gain=None, n=9):
        if not isinstance(model, UVMS):
            raise PhysicsError(f"model must be a UVMS, got {type(model).__name__}")
        self.T = check_T(T)
        self.n = n
        self.model = model
        self._vt = 6 if model.vehicle_dofs == "6dof" else 4
        self.Lambda = _diag("Lambda", Lambda, n)
        self.K = _diag("K", K, n)
        self.rho = _diag("rho", rho, n)
        self.c = _diag("c", c, n)
        for name in ("Lambda", "K", "rho", "c"):
            if np.any(getattr(self, name) < 0):
                raise PhysicsError(f"{name} must be >= 0, got {getattr(self, name).tolist()}")
        self.controlled = controlled_mask(controlled, n)
        self.inv_gain = _inv_gain(input_gain, n)

    def reset(self, zeta0, xi0) -> SMCState:
        return SMCState()

    def compiled_form(self):
        """The law for :mod:`uvms.sim.compiled`; None if ``step`` is overridden."""
        if type(self).step is not SMC.step:
            return None
        return SMC_LAYOUT.pack(self._vt, 0, self.controlled, self.T, Lambda=self.Lambda, K=self.K,
                               rho=self.rho, c=self.c, inv_gain=self.inv_gain)  # fmt: skip

    def compiled_state(self, state):
        """The sliding-mode law keeps no state."""
        return SMC_LAYOUT.pack_state()

    def compiled_model(self):
        """The controller's model, packed (``UVMS.packed``), for the compiled loop."""
        return self.model.packed

    def step(self, state, zeta, xi, ref, tau_prev) -> np.ndarray:
        out = np.empty(self.n)
        smc_law(
            self._vt, self.model.packed, self.Lambda, self.K, self.rho, self.c, self.controlled,
            self.inv_gain, zeta, xi, ref, out,
        )  # fmt: skip
        return out


class SMCConfig(Strict):
    """``[controller] kind = "smc"``: per-DOF Lambda, K, rho, c and ``[controller.model_error]``."""

    kind: Literal["smc"] = "smc"
    T: PosFloat
    Lambda: list[NonNegFloat]
    K: list[NonNegFloat]
    rho: list[NonNegFloat]
    c: list[NonNegFloat]
    model_error: ModelErrorConfig = ModelErrorConfig()
    controlled: Mask | None = None

    _n = per_dof("Lambda", "K", "rho", "c", "controlled")


def _build(cfg, plant, reference, strict: bool = False, input_gain=None) -> SMC:
    model = model_with_error(plant, **cfg.model_error.model_dump())
    return SMC(
        cfg.T, model, cfg.Lambda, cfg.K, cfg.rho, cfg.c, controlled=cfg.controlled,
        input_gain=input_gain, n=plant.dof,
    )  # fmt: skip


def tuning_table(th, m, T) -> dict:
    """θ = (Λ, K/m, ρ/m, c) per DOF."""
    return dict(kind="smc", T=T, Lambda=th[:, 0].tolist(), K=(th[:, 1] * m).tolist(),
                rho=(th[:, 2] * m).tolist(), c=th[:, 3].tolist())  # fmt: skip


SPEC = ControllerSpec(
    kind="smc",
    config=SMCConfig,
    build=_build,
    summary="sliding-mode control on the plant model (with model_error)",
    uses_model=True,
    compiled_code=CTRL_SMC,
    units={"Lambda": "1/s", "K": "N s/m, N m s/rad", "rho": "N, N m", "c": "s/m, s/rad"},
    tuning=TuningSpace(
        names=("Lambda", "K/m", "rho/m", "c"), lo=(0.1, 0.1, 1e-3, 1.0), hi=(1e3, 1e3, 1e2, 1e4),
        to_table=tuning_table, doc="Λ (1/s), K = (K/m)·m, ρ = (ρ/m)·m, boundary-layer slope c",
        command_units=False, pool_lo=(0.01, 0.01, 1e-5, 0.1), pool_hi=(1e3, 1e3, 1e2, 1e4),
        param_of={"Lambda": "Lambda", "K/m": "K", "rho/m": "rho", "c": "c"},
    ),
)  # fmt: skip
