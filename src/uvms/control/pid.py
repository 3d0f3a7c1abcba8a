"""Per-DOF PID with back-calculation anti-windup: the practitioners' default.

Each DOF is a PID on the inertial-frame error (e = ζ_d − ζ, ė = ζ̇_d − Jξ,
the derivative from the measured velocity, so no derivative filter), and the
generalized force is rotated into the body frame (J⁻¹ = Jᵀ, Eq. 3):

.. math::

    w(k) = K_p e(k) + I(k) + K_d \\dot e(k), \\qquad τ(k) = J^{T}(k) w(k)

    I(k) = I(k-1) + T K_i e(k) + \\frac{T}{T_t} J(k)\\big(τ(k-1) - τ_c(k-1)\\big)

τ(k−1) is the command the loop actually applied (after saturation) and
τ_c(k−1) the one this controller computed; their difference is zero unless
an actuation stage clips, and then bleeds the integrator with the tracking
time T_t (back-calculation, Åström & Hägglund, *Advanced PID Control*, 2006,
§3.5). The default T_t = √(T_i T_d) = √(K_d/K_i) is their rule of thumb
(T_i = K_p/K_i if K_d = 0). ``integral_limit`` optionally clamps |I| too.
The integral is forward Euler (it includes e(k)). No model, no feedforward.

State (:class:`PIDState`): I(k−1) (inertial, N and N·m) and τ_c(k−1).
Units: K_p N/m (N·m/rad), K_i N/(m·s), K_d N·s/m (N·m·s/rad), T_t s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np

from ..errors import PhysicsError
from ..framework.config import Mask, NonNegFloat, PosFloat, PosFloatOrInf, Strict, per_dof
from ..framework.forms import CTRL_PID, PID_LAYOUT
from ..framework.specs import ControllerSpec, TuningSpace
from .base import Controller
from .dtde import _diag, _vehicle_type
from .kinematics import jinvT_apply, jT_apply, zeta_dot_v
from .tdc import check_T, controlled_mask

__all__ = ["PID", "PIDConfig", "PIDState", "pid_law"]


@nb.njit(cache=True)
def pid_law(vt, kp, ki, kd, kaw, ilim, T, controlled, zeta, xi, ref, tau_prev, integ, tau_c, out):
    """PID into ``out``; ``integ`` (I) and ``tau_c`` (τ_c) are advanced to sample k.

    ``kaw`` is T/T_t per DOF (0: no back-calculation).
    """
    n = zeta.shape[0]
    zd = np.empty(n)
    zeta_dot_v(vt, zeta, xi, zd)
    # saturation deficit of the last sample, in the inertial frame (forces map by J⁻ᵀ)
    dbody = np.empty(n)
    for i in range(n):
        dbody[i] = tau_prev[i] - tau_c[i]
    dinert = np.empty(n)
    jinvT_apply(vt, zeta, dbody, dinert)
    w = np.empty(n)
    for i in range(n):
        if not controlled[i]:
            w[i] = 0.0
            integ[i] = 0.0
            continue
        deficit = dinert[i]
        e = ref[0, i] - zeta[i]
        edot = ref[1, i] - zd[i]
        integ[i] += T * ki[i] * e + kaw[i] * deficit
        if integ[i] > ilim[i]:
            integ[i] = ilim[i]
        elif integ[i] < -ilim[i]:
            integ[i] = -ilim[i]
        w[i] = kp[i] * e + integ[i] + kd[i] * edot
    jT_apply(vt, zeta, w, out)
    for i in range(n):
        if not controlled[i]:
            out[i] = 0.0
        tau_c[i] = out[i]


@dataclass
class PIDState:
    """Integral term I(k−1) (inertial frame, N / N·m) and the last computed command τ_c(k−1)."""

    integral: np.ndarray
    tau_c: np.ndarray


class PID(Controller):
    """Per-DOF PID with back-calculation anti-windup (module docstring).

    Parameters
    ----------
    T : float
        Sample time, s.
    K_p, K_i, K_d : (n,)
        N/m, N/(m·s), N·s/m (N·m/rad, N·m/(rad·s), N·m·s/rad); all >= 0.
    tracking_time : (n,) s, optional
        T_t of the back-calculation; default √(K_d/K_i) (K_p/K_i if K_d = 0).
        ``inf`` disables back-calculation.
    integral_limit : (n,), optional
        Clamp on |I|, N (N·m); default ``inf``.
    controlled : (n,) bool, default all True.
    """

    def __init__(
        self, T, K_p, K_i, K_d, *, tracking_time=None, integral_limit=None, controlled=None,
        n: int = 9, vehicle_dofs: str = "4dof",
    ):  # fmt: skip
        self.T = check_T(T)
        self.n = n
        self._vt = _vehicle_type(vehicle_dofs)
        self.K_p = _diag("K_p", K_p, n)
        self.K_i = _diag("K_i", K_i, n)
        self.K_d = _diag("K_d", K_d, n)
        for name in ("K_p", "K_i", "K_d"):
            if np.any(getattr(self, name) < 0):
                raise PhysicsError(f"{name} must be >= 0, got {getattr(self, name).tolist()}")
        if tracking_time is None:
            with np.errstate(divide="ignore", invalid="ignore"):
                tt = np.where(self.K_d > 0, np.sqrt(self.K_d / self.K_i), self.K_p / self.K_i)
            tt = np.where(np.isfinite(tt) & (tt > 0), tt, np.inf)
        else:
            tt = np.broadcast_to(np.asarray(tracking_time, dtype=float), (n,)).copy()
            if np.any(np.isnan(tt)) or np.any(tt <= 0):
                raise PhysicsError(f"tracking_time must be > 0 s (inf: off), got {tt.tolist()}")
        self.tracking_time = tt
        self._kaw = np.where(np.isfinite(tt), self.T / tt, 0.0)
        lim = np.full(n, np.inf) if integral_limit is None else np.broadcast_to(
            np.asarray(integral_limit, dtype=float), (n,)
        ).copy()  # fmt: skip
        if np.any(np.isnan(lim)) or np.any(lim <= 0):
            raise PhysicsError(f"integral_limit must be > 0 (inf: none), got {lim.tolist()}")
        self.integral_limit = lim
        for a in (self.tracking_time, self._kaw, self.integral_limit):
            a.setflags(write=False)
        self.controlled = controlled_mask(controlled, n)

    def reset(self, zeta0, xi0) -> PIDState:
        """Integral and last command start at zero."""
        return PIDState(integral=np.zeros(self.n), tau_c=np.zeros(self.n))

    def compiled_form(self):
        """The law for :mod:`uvms.sim.compiled`; None if ``step`` is overridden."""
        if type(self).step is not PID.step:
            return None
        return PID_LAYOUT.pack(self._vt, 0, self.controlled, self.T, K_p=self.K_p, K_i=self.K_i,
                               K_d=self.K_d, kaw=self._kaw,
                               integral_limit=self.integral_limit)  # fmt: skip

    def compiled_state(self, state):
        """I(k−1) and τ_c(k−1), as :meth:`reset` gave them."""
        return PID_LAYOUT.pack_state(integral=state.integral, tau_c=state.tau_c)

    def step(self, state, zeta, xi, ref, tau_prev) -> np.ndarray:
        out = np.empty(self.n)
        pid_law(
            self._vt, self.K_p, self.K_i, self.K_d, self._kaw, self.integral_limit, self.T,
            self.controlled, zeta, xi, ref, tau_prev, state.integral, state.tau_c, out,
        )  # fmt: skip
        return out


class PIDConfig(Strict):
    """``[controller] kind = "pid"``. Gains per DOF (SI), see :class:`PID`."""

    kind: Literal["pid"] = "pid"
    T: PosFloat
    K_p: list[NonNegFloat]
    K_i: list[NonNegFloat]
    K_d: list[NonNegFloat]
    tracking_time: list[PosFloatOrInf] | None = None
    integral_limit: list[PosFloatOrInf] | None = None
    controlled: Mask | None = None

    _n = per_dof("K_p", "K_i", "K_d", "tracking_time", "integral_limit", "controlled")


def _build(cfg, plant, reference, strict: bool = False, input_gain=None) -> PID:
    """From the scenario table. Gains are in command units, so ``input_gain`` is not used."""
    return PID(
        cfg.T, cfg.K_p, cfg.K_i, cfg.K_d, tracking_time=cfg.tracking_time,
        integral_limit=cfg.integral_limit, controlled=cfg.controlled, n=plant.dof,
        vehicle_dofs=plant.vehicle_dofs,
    )  # fmt: skip


def tuning_table(th, m, T) -> dict:
    """θ = (κ, ω, β) per DOF: K_d = 3κmω, K_p = 3κmω², K_i = βκmω³."""
    k, w, b = th[:, 0] * m, th[:, 1], th[:, 2]
    return dict(kind="pid", T=T, K_p=(3 * k * w**2).tolist(), K_i=(b * k * w**3).tolist(),
                K_d=(3 * k * w).tolist())  # fmt: skip


SPEC = ControllerSpec(
    kind="pid",
    config=PIDConfig,
    build=_build,
    summary="per-DOF PID with anti-windup (tracking back-calculation)",
    compiled_code=CTRL_PID,
    units={"K_p": "N/m, N m/rad", "K_i": "N/(m s), N m/(rad s)", "K_d": "N s/m, N m s/rad"},
    force_unit_keys=("K_p", "K_i", "K_d", "integral_limit"),
    tuning=TuningSpace(
        names=("kappa", "omega", "beta"), lo=(1e-2, 0.3, 1e-2), hi=(1e2, 1e3, 1e1),
        to_table=tuning_table,
        doc="K_d = 3κmω, K_p = 3κmω², K_i = βκmω³ (κ = β = 1: triple pole at −ω on m)",
        pool_lo=(1e-5, 0.1, 1e-3), pool_hi=(1e2, 1e3, 1e1),
        param_of={"kappa": "K_p", "omega": "K_d", "beta": "K_i"},
    ),
)  # fmt: skip
