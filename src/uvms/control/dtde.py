"""The published DTDE controller, Eq. (11), as read in docs/paper-reading.md.

.. math::

    τ(k) = \\bar M' J^{-1}(k+1) (\\dot ζ_d(k) + K_D \\dot e(k) + K_P e(k))
           + τ(k-1) - \\bar M' J^{-1}(k) \\dot ζ(k),
    \\qquad \\bar M' = \\bar M / T,\\quad e = ζ_d - ζ

Since ζ̇(k) = J(k) ξ(k), the DTDE term is simply −M̄'ξ(k): the law is the
velocity-form (incremental) update τ(k) = τ(k−1) + M̄'(u(k) − ξ(k)) with
u(k) of Eq. (9), a desired next-sample velocity. It uses positions and
velocities only, never accelerations.

**J⁻¹(k+1).** It needs the attitude at k+1, unknown at time k. We predict
it by one Euler step of the measured state, ζ̂(k+1) = ζ(k) + T·J(k)ξ(k)
(``"euler"``, the default: uses only measurements, as the model-free law
intends); for the paper's 4-DOF vehicle that is ψ̂(k+1) = ψ(k) + T·r(k),
for a 6-DOF vehicle it predicts φ, θ, ψ with Fossen's Euler-rate transform.
``"reference"`` uses ζ_d(k) + T·ζ̇_d(k), and ``"current"`` uses ζ(k).

**τ(k−1)** is supplied by the loop: the command actually applied last, after
saturation and filtering (anti-windup, Section III.D). The law itself never
stores its own output.

Uncontrolled DOFs (``controlled[i] = False``, e.g. x and y in the pool
experiment, which are neither measured nor controlled) get τ_i = 0 and
their errors are treated as zero.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np

from ..errors import PhysicsError, ShapeError, StabilityConditionError
from ..framework.config import FiniteFloat, Mask, PosFloat, Strict, nonnegative_gains, per_dof
from ..framework.forms import CTRL_DTDE, DTDE_LAYOUT
from ..framework.specs import ControllerSpec, LinearSpec, TuningSpace
from .base import Controller
from .kinematics import jinv_apply, zeta_dot_v

_PREDICTIONS = {"euler": 0, "reference": 1, "current": 2}


@nb.njit(cache=True)
def dtde_law(vt, mbar_p, kp, kd, T, controlled, pred, zeta, xi, ref, tau_prev, out):
    """Eq. (11) into ``out`` (n,), for a 4- (``vt`` = 4) or 6-DOF (6) vehicle + arm.

    ``ref`` is (3, n): ζ_d, ζ̇_d, ζ̈_d. ``pred`` selects the ζ(k+1) predictor
    used in J⁻¹(k+1): 0 = ζ(k) + T·J(k)ξ(k) (measured), 1 = ζ_d(k) + T·ζ̇_d(k),
    2 = ζ(k).
    """
    n = zeta.shape[0]
    zdot = np.empty(n)
    zeta_dot_v(vt, zeta, xi, zdot)  # ζ̇(k) = J(k) ξ(k)
    w = np.empty(n)  # ζ̇_d + K_D ė + K_P e, inertial
    for i in range(n):
        if controlled[i]:
            e = ref[0, i] - zeta[i]
            edot = ref[1, i] - zdot[i]
            w[i] = ref[1, i] + kd[i] * edot + kp[i] * e
        else:
            w[i] = 0.0
    u = np.empty(n)
    if vt == 4:  # only ψ(k+1) enters J⁻¹: rotate (x, y) in place of the general path
        if pred == 0:
            psi1 = zeta[3] + T * xi[3]
        elif pred == 1:
            psi1 = ref[0, 3] + T * ref[1, 3]
        else:
            psi1 = zeta[3]
        c1 = math.cos(psi1)
        s1 = math.sin(psi1)
        u[0] = c1 * w[0] + s1 * w[1]
        u[1] = -s1 * w[0] + c1 * w[1]
        for i in range(2, n):
            u[i] = w[i]
    else:
        z1 = np.empty(n)
        for i in range(n):
            if pred == 0:
                z1[i] = zeta[i] + T * zdot[i]
            elif pred == 1:
                z1[i] = ref[0, i] + T * ref[1, i]
            else:
                z1[i] = zeta[i]
        jinv_apply(vt, z1, w, u)  # u(k) = J⁻¹(k+1) w
    for i in range(n):
        if not controlled[i]:
            out[i] = 0.0
            continue
        # DTDE term: τ(k−1) − M̄' J⁻¹(k) ζ̇(k) = τ(k−1) − M̄' ξ(k)
        out[i] = mbar_p[i] * u[i] + tau_prev[i] - mbar_p[i] * xi[i]


def _diag(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 2:
        if arr.shape != (n, n) or np.any(arr != np.diag(np.diag(arr))):
            raise ShapeError(f"{name} must be a diagonal {n}×{n} matrix or {n} numbers")
        arr = np.diag(arr)
    if arr.shape != (n,):
        raise ShapeError(f"{name} must have {n} entries (one per DOF), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PhysicsError(f"{name} must be finite, got {arr.tolist()}")
    out = arr.copy()
    out.setflags(write=False)
    return out


def _vehicle_type(vehicle_dofs: str) -> int:
    if vehicle_dofs not in ("4dof", "6dof"):
        raise PhysicsError(f"vehicle_dofs must be '4dof' or '6dof', got {vehicle_dofs!r}")
    return 6 if vehicle_dofs == "6dof" else 4


def check_eq22(mbar: np.ndarray, m_diag: np.ndarray, names=None) -> list[str]:
    """Eq. (22): 0 < M̄_ii < 2 M_ii. Returns one message per offending DOF."""
    names = names or [str(i) for i in range(len(mbar))]
    msgs = []
    for i, (mb, m) in enumerate(zip(mbar, m_diag, strict=True)):
        if not (0.0 < mb < 2.0 * m):
            msgs.append(f"DOF {names[i]}: M̄ = {mb:.6g} is outside (0, 2·M_ii) = (0, {2 * m:.6g})")
    return msgs


@dataclass
class DTDEState:
    """DTDE has no memory of its own: τ(k−1) comes from the loop."""


class DTDE(Controller):
    """Discrete time-delay estimation controller, Eq. (11).

    Parameters
    ----------
    T : float
        Sample time, s.
    Mbar_prime : (n,) or diagonal (n, n)
        M̄' = M̄/T, the paper's tuning matrix (kg/s, kg·m²/s, or V·s/rad).
    K_P : (n,) 1/s.  K_D : (n,) dimensionless (per Eq. 9, multiplies ė).
    controlled : (n,) bool, default all True.
    jinv_prediction : "euler" (default), "reference" or "current".
    plant_mass_diag : optional (n,) M_ii of the plant; if given, Eq. (22) is
        checked and a warning names every offending DOF (an error if
        ``strict``).
    dof_names : optional names for messages.
    """

    def __init__(
        self,
        T: float,
        Mbar_prime,
        K_P,
        K_D,
        *,
        controlled=None,
        jinv_prediction: str = "euler",
        plant_mass_diag=None,
        dof_names=None,
        strict: bool = False,
        n: int = 9,
        vehicle_dofs: str = "4dof",
    ):
        if not (isinstance(T, int | float) and np.isfinite(T) and T > 0):
            raise PhysicsError(f"T must be a finite sample time > 0 s, got {T!r}")
        if jinv_prediction not in _PREDICTIONS:
            raise PhysicsError(
                f"jinv_prediction must be one of {sorted(_PREDICTIONS)}, got {jinv_prediction!r}"
            )
        self.T = float(T)
        self.n = n
        self._vt = _vehicle_type(vehicle_dofs)
        self.Mbar_prime = _diag("Mbar_prime", Mbar_prime, n)
        self.K_P = _diag("K_P", K_P, n)
        self.K_D = _diag("K_D", K_D, n)
        ctrl = np.ones(n, dtype=bool) if controlled is None else np.asarray(controlled, bool)
        if ctrl.shape != (n,):
            raise ShapeError(f"controlled must have {n} entries, got shape {ctrl.shape}")
        self.controlled = ctrl
        self.jinv_prediction = jinv_prediction
        self._pred = _PREDICTIONS[jinv_prediction]
        self.eq22_messages: list[str] = []
        if plant_mass_diag is not None:
            mdiag = np.asarray(plant_mass_diag, dtype=float)
            msgs = check_eq22(self.Mbar[ctrl], mdiag[ctrl], [
                (dof_names[i] if dof_names else str(i)) for i in np.flatnonzero(ctrl)
            ])  # fmt: skip
            self.eq22_messages = msgs
            if msgs:
                text = "Eq. (22) violated: " + "; ".join(msgs)
                if strict:
                    raise StabilityConditionError(text)
                warnings.warn(text, stacklevel=2)

    @property
    def Mbar(self) -> np.ndarray:
        """M̄ = T·M̄' (kg, kg·m²)."""
        return self.Mbar_prime * self.T

    def reset(self, zeta0, xi0) -> DTDEState:
        return DTDEState()

    def compiled_form(self):
        """Eq. (11) for :mod:`uvms.sim.compiled`; None if ``step`` is overridden."""
        if type(self).step is not DTDE.step:
            return None
        return DTDE_LAYOUT.pack(self._vt, self._pred, self.controlled, self.T,
                                Mbar_prime=self.Mbar_prime, K_P=self.K_P,
                                K_D=self.K_D)  # fmt: skip

    def compiled_state(self, state):
        """DTDE keeps no state."""
        return DTDE_LAYOUT.pack_state()

    def step(self, state, zeta, xi, ref, tau_prev) -> np.ndarray:
        out = np.empty(self.n)
        dtde_law(
            self._vt, self.Mbar_prime, self.K_P, self.K_D, self.T, self.controlled, self._pred,
            zeta, xi, ref, tau_prev, out,
        )  # fmt: skip
        return out


def _build(cfg, plant, reference, strict: bool = False, input_gain=None) -> DTDE:
    """DTDE from its scenario table.

    Eq. (22) is checked against the plant's M_ii at ζ_d(0) in controller
    units: M_ii / input_gain (e.g. per volt for the joint drives).
    """
    zeta0 = reference.sample([0.0])[0, 0]
    m_diag = plant.diagonal_inertia(zeta0)
    if input_gain is not None:
        m_diag = m_diag / np.asarray(input_gain, dtype=float)
    return DTDE(
        cfg.T,
        cfg.Mbar_prime,
        cfg.K_P,
        cfg.K_D,
        controlled=cfg.controlled,
        jinv_prediction=cfg.jinv_prediction,
        plant_mass_diag=m_diag,
        dof_names=plant.dof_names,
        strict=strict,
        n=plant.dof,
        vehicle_dofs=plant.vehicle_dofs,
    )


class DTDEConfig(Strict):
    """``[controller] kind = "dtde"``: Eq. (11). Gains are per DOF, in ``plant.dof_names`` order.

    ``Mbar_prime`` (M̄' = M̄/T) in kg/s, kg·m²/s (V·s/rad on volt-driven joints),
    ``K_P`` in 1/s, ``K_D`` dimensionless.
    """

    kind: Literal["dtde"] = "dtde"
    T: PosFloat
    Mbar_prime: list[FiniteFloat]
    K_P: list[FiniteFloat]
    K_D: list[FiniteFloat]
    controlled: Mask | None = None
    jinv_prediction: Literal["euler", "reference", "current"] = "euler"

    _n = per_dof("Mbar_prime", "K_P", "K_D", "controlled")
    _gains = nonnegative_gains("Mbar_prime", "K_P", "K_D")


def tuning_table(th, m, T) -> dict:
    """The table of one tuning point: θ = (M̄/m, K_P, K_D) per DOF, M̄' = (M̄/m)·m/T."""
    return dict(kind="dtde", T=T, Mbar_prime=(th[:, 0] * m / T).tolist(), K_P=th[:, 1].tolist(),
                K_D=th[:, 2].tolist())  # fmt: skip


def scalar_step(Mbar, K_P, K_D, T):
    """Eq. (11) on one DOF with J = 1; memory ``c = (τ(k−1),)``."""
    Mp = Mbar / T

    def step(c, x, v, xd, vd, ad):
        tau = c[0] + Mp * (vd + K_D * (vd - v) + K_P * (xd - x) - v)
        return tau, (tau,)

    return step


SPEC = ControllerSpec(
    kind="dtde",
    config=DTDEConfig,
    build=_build,
    summary="the paper's discrete time-delay estimation law, Eq. (11)",
    compiled_code=CTRL_DTDE,
    baseline=False,
    units={"Mbar_prime": "kg/s, kg m²/s (M' = M/T)", "K_P": "1/s", "K_D": "-"},
    force_unit_keys=("Mbar_prime",),
    tuning=TuningSpace(
        names=("Mbar/m", "K_P", "K_D"), lo=(1e-6, 1e-3, 1e-3), hi=(2.0, 1e2, 1e1),
        to_table=tuning_table, doc="M̄' = (M̄/m)·m/T, K_P (1/s), K_D (–)",
        pool_lo=(1e-9, 1e-3, 1e-3), pool_hi=(2.0, 1e3, 1e3),
        param_of={"Mbar/m": "Mbar_prime", "K_P": "K_P", "K_D": "K_D"},
    ),
    linear=LinearSpec(state_names=("x", "v", "tau_prev"), law_kw=(), gain_units=("1/s", "–"),
                      scalar_step=scalar_step),
)  # fmt: skip
