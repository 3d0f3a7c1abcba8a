"""Computed-torque control (CTC): model-based inverse dynamics with PD.

.. math::

    τ(k) = \\hat M(ζ) \\, J^{-1}\\big(\\ddot ζ_d + K_D \\dot e + K_P e - \\dot J ξ\\big)
           - \\hat f(ζ, ξ), \\qquad \\hat f = -(\\hat C ξ + \\hat D ξ + \\hat g)

with \\hat M and \\hat f the plant's own model (Eq. 1: rigid body, added mass
and its Coriolis terms, damping, restoring) evaluated on a *copy* of the
plant parameters with model-error scale factors applied
(:func:`model_with_error`). With factors 1 and no disturbance the closed
loop is ë + K_D ė + K_P e = 0 up to the zero-order hold; the Eq. (25)
disturbance and any model error are left to the PD. Gains K_P 1/s²,
K_D 1/s. M̂ and f̂ come from the compiled kernels
(:func:`uvms.model.kernels.mass_and_bias`), a few µs per step.

CTC needs the model the paper's DTDE claims to do without: that is the
point of the comparison. It is stateless (:class:`CTCState` is empty).

When the actuation chain takes joint commands in volts (``input_gain``,
N·m per V, from the scenario builder), the joint torques are divided by it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np

from ..errors import PhysicsError
from ..framework.config import FiniteFloat, Mask, PosFloat, Strict, nonnegative_gains, per_dof
from ..framework.forms import CTC_LAYOUT, CTRL_CTC
from ..framework.specs import ControllerSpec, TuningSpace
from ..model import kernels, paper_from_params
from ..model.params import UVMSParams
from ..model.plant import UVMS
from .base import Controller
from .dtde import _diag
from .tdc import check_T, controlled_mask, desired_acceleration

__all__ = ["CTC", "CTCConfig", "CTCState", "ModelErrorConfig", "ctc_law", "model_with_error"]


def model_with_error(
    plant, *, added_mass: float = 1.0, damping: float = 1.0, link_mass: float = 1.0
) -> UVMS:
    """A controller's model of the plant: the plant with scale factors applied.

    Parameters
    ----------
    plant : UVMS (or the paper's UVMSParams)
        The true plant (not modified; a scaled copy is built).
    added_mass : float
        Scales every body's added mass: the vehicle's M_A and the links'
        transverse added-mass coefficient C_a. 1.3 = the model
        over-estimates by 30 %.
    damping : float
        Scales the vehicle's linear and quadratic damping, the links' drag
        coefficient C_d and the joints' viscous friction.
    link_mass : float
        Scales the arm links' masses (and so their rigid inertias).

    Returns
    -------
    UVMS
        Everything else (geometry, vehicle mass, current, restoring forces)
        is the plant's (see :meth:`uvms.model.UVMS.with_model_error`).
    """
    if isinstance(plant, UVMSParams):
        plant = paper_from_params(plant)
    return plant.with_model_error(added_mass=added_mass, damping=damping, link_mass=link_mass)


@nb.njit(cache=True)
def model_inverse_dynamics(P, zeta, xi, acc, controlled, inv_gain, out):
    """``out = (M̂(ζ) acc − f̂(ζ, ξ)) / input_gain``, zero on uncontrolled DOFs."""
    n = zeta.shape[0]
    M = np.empty((n, n))
    f = np.empty(n)
    kernels.mass_and_bias(zeta, xi, P, M, f)
    # an uncontrolled DOF may be unmeasured (NaN): evaluate the model with ζ, ξ = 0 there
    if not np.all(np.isfinite(f)):
        z = zeta.copy()
        x = xi.copy()
        for i in range(n):
            if not controlled[i]:
                z[i] = 0.0
                x[i] = 0.0
        kernels.mass_and_bias(z, x, P, M, f)
    for i in range(n):
        if controlled[i]:
            s = -f[i]
            for j in range(n):
                s += M[i, j] * acc[j]
            out[i] = s * inv_gain[i]
        else:
            out[i] = 0.0


@nb.njit(cache=True)
def ctc_law(vt, P, kp, kd, controlled, inv_gain, zeta, xi, ref, out):
    """Computed torque into ``out`` (n,)."""
    acc = np.empty(zeta.shape[0])
    desired_acceleration(vt, kp, kd, controlled, zeta, xi, ref, acc)
    model_inverse_dynamics(P, zeta, xi, acc, controlled, inv_gain, out)


@dataclass
class CTCState:
    """CTC keeps no state."""


def _inv_gain(input_gain, n: int) -> np.ndarray:
    g = np.ones(n) if input_gain is None else np.broadcast_to(
        np.asarray(input_gain, dtype=float), (n,)
    ).copy()  # fmt: skip
    if not np.all(np.isfinite(g)) or np.any(g <= 0):
        raise PhysicsError(f"input_gain must be finite and > 0, got {g.tolist()}")
    out = 1.0 / g
    out.setflags(write=False)
    return out


class CTC(Controller):
    """Computed-torque control on a (possibly wrong) model of the plant.

    Parameters
    ----------
    T : float
        Sample time, s.
    model : UVMS
        The controller's model, e.g. :func:`model_with_error` of the plant.
    K_P : (n,) 1/s².  K_D : (n,) 1/s.
    controlled : (n,) bool, default all True.
    input_gain : (n,), optional
        Plant force per unit command (N·m per V for voltage-driven joints);
        default 1.
    """

    def __init__(self, T, model: UVMS, K_P, K_D, *, controlled=None, input_gain=None, n=9):
        if not isinstance(model, UVMS):
            raise PhysicsError(f"model must be a UVMS, got {type(model).__name__}")
        self.T = check_T(T)
        self.n = n
        self.model = model
        self._vt = 6 if model.vehicle_dofs == "6dof" else 4
        self.K_P = _diag("K_P", K_P, n)
        self.K_D = _diag("K_D", K_D, n)
        self.controlled = controlled_mask(controlled, n)
        self.inv_gain = _inv_gain(input_gain, n)

    def reset(self, zeta0, xi0) -> CTCState:
        return CTCState()

    def compiled_form(self):
        """The law for :mod:`uvms.sim.compiled`; None if ``step`` is overridden."""
        if type(self).step is not CTC.step:
            return None
        return CTC_LAYOUT.pack(self._vt, 0, self.controlled, self.T, K_P=self.K_P, K_D=self.K_D,
                               inv_gain=self.inv_gain)  # fmt: skip

    def compiled_state(self, state):
        """CTC keeps no state."""
        return CTC_LAYOUT.pack_state()

    def compiled_model(self):
        """The controller's model, packed (``UVMS.packed``), for the compiled loop."""
        return self.model.packed

    def step(self, state, zeta, xi, ref, tau_prev) -> np.ndarray:
        out = np.empty(self.n)
        ctc_law(
            self._vt, self.model.packed, self.K_P, self.K_D, self.controlled, self.inv_gain,
            zeta, xi, ref, out,
        )  # fmt: skip
        return out


class ModelErrorConfig(Strict):
    """Scale factors of the controller's model against the plant (1 = exact)."""

    added_mass: PosFloat = 1.0
    damping: PosFloat = 1.0
    link_mass: PosFloat = 1.0


class CTCConfig(Strict):
    """``[controller] kind = "ctc"``: K_P (1/s²), K_D (1/s) per DOF, plus ``model_error``."""

    kind: Literal["ctc"] = "ctc"
    T: PosFloat
    K_P: list[FiniteFloat]
    K_D: list[FiniteFloat]
    model_error: ModelErrorConfig = ModelErrorConfig()
    controlled: Mask | None = None

    _n = per_dof("K_P", "K_D", "controlled")
    _gains = nonnegative_gains("K_P", "K_D")


def _build(cfg, plant, reference, strict: bool = False, input_gain=None) -> CTC:
    model = model_with_error(plant, **cfg.model_error.model_dump())
    return CTC(cfg.T, model, cfg.K_P, cfg.K_D, controlled=cfg.controlled, input_gain=input_gain,
               n=plant.dof)  # fmt: skip


def tuning_table(th, m, T) -> dict:
    """θ = (ω, ζ) per DOF: K_P = ω², K_D = 2ζω."""
    w, z = th[:, 0], th[:, 1]
    return dict(kind="ctc", T=T, K_P=(w**2).tolist(), K_D=(2 * z * w).tolist())


SPEC = ControllerSpec(
    kind="ctc",
    config=CTCConfig,
    build=_build,
    summary="computed-torque control on the plant model (with model_error)",
    uses_model=True,
    compiled_code=CTRL_CTC,
    units={"K_P": "1/s²", "K_D": "1/s"},
    tuning=TuningSpace(
        names=("omega", "zeta"), lo=(0.3, 0.3), hi=(1e3, 3.0), to_table=tuning_table,
        doc="K_P = ω², K_D = 2ζω (perfect model while tuning)",
        pool_lo=(0.1, 0.01), pool_hi=(1e3, 10.0), param_of={"omega": "K_P", "zeta": "K_D"},
    ),
)  # fmt: skip
