r"""Exact sampled-data closed loop of one DOF under DTDE, TDC and TDE.

The paper's stability argument (Section III.C) rests on two conditions: the
error polynomial of Eq. (14) and the estimator bound 0 < M̄ < 2M of Eq. (22).
Neither is the spectrum of the loop that is actually simulated (see
``docs/paper-reading.md``). This module builds that loop exactly, for
one decoupled DOF (a :class:`~uvms.stability.loop.Loop`: the laws, units and
state orderings are described in :mod:`uvms.stability.loop`), and measures
its spectral radius.

Results (derived in the docstrings named, checked in ``tests/test_stability_linear.py``):

- Summing the increments of Eq. (11) gives a PI law on position,
  τ ≈ (M̄'(1 + K_D)/T)·e + (M̄' K_P/T)·∫e dt
  (:func:`uvms.stability.paper.equivalent_pi_gains`).
- For dtde the exact sampled loop is a cubic whose Jury conditions are closed
  form (:func:`dtde_jury`). One of them is exactly d > m K_P/(1 + K_D) for
  every T and M̄' > 0 (:func:`uvms.stability.paper.pi_damping_bound`): a pure
  inertia is never stabilised. The flip condition replaces Eq. (22):
  M̄(1 + K_D) < 4m for dT/m ≪ 1.
- For tdc on a pure mass the flip bound is exactly M̄ < 2m/(1 + K_D T/2),
  whatever K_P: Eq. (22) as T → 0.

Units: m (rad), m/s (rad/s), N (N·m), m/s² (rad/s²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .loop import Loop, linear_spec
from .plant import zoh_plant

__all__ = [
    "closed_loop_matrix",
    "control_rows",
    "step_rows",
    "dtde_jury",
    "DTDEJury",
    "spectral_radius",
]


def _dtde_rows(p: Loop) -> np.ndarray:
    Mp = p.Mbar / p.T
    return np.array([[-Mp * p.K_P, -Mp * (1.0 + p.K_D), 1.0]])


def _tdc_rows(p: Loop) -> np.ndarray:
    Mb, T = p.Mbar, p.T
    return np.array([[-Mb * p.K_P, -Mb * (p.K_D + 1.0 / T), 1.0, Mb / T], [0.0, 1.0, 0.0, 0.0]])


def _tde_rows(p: Loop) -> np.ndarray:
    Mb = p.Mbar
    g = (1.0 - p.alpha) / p.T
    a_row = np.array([0.0, g, 0.0, -g, p.alpha])
    K = np.array([-Mb * p.K_P, -Mb * p.K_D, 1.0, 0.0, 0.0]) - Mb * a_row
    return np.array([K, [0.0, 1.0, 0.0, 0.0, 0.0], a_row])


# The closed forms whose algebra the docstrings and docs/stability.md derive
# (and whose rounding the recorded analysis pins); any other law with a
# SPEC.linear is read off its scalar_step (step_rows).
_CLOSED_FORM_ROWS = {"dtde": _dtde_rows, "tdc": _tdc_rows, "tde": _tde_rows}


def step_rows(loop: Loop) -> np.ndarray:
    """The law's memory update read off its ``SPEC.linear.scalar_step``, as rows over s(k).

    Regulation (x_d = v_d = a_d = 0): the law is linear in the state
    s(k) = [x(k), v(k), c(k)], so stepping it once from each unit vector gives
    the columns of the map s(k) ↦ c(k+1) = [τ(k), the law's other memory].

    Returns
    -------
    (n − 2, n) ndarray
        Row 0 is K with τ(k) = K·s(k); n = ``len(loop.state_names)``.
    """
    names = loop.state_names
    n = len(names)
    step = linear_spec(loop.law).scalar_step(loop.Mbar, loop.K_P, loop.K_D, loop.T, **loop.law_kw)
    rows = np.empty((n - 2, n))
    for j in range(n):
        s = np.zeros(n)
        s[j] = 1.0
        _, c_next = step(tuple(s[2:]), s[0], s[1], 0.0, 0.0, 0.0)
        rows[:, j] = c_next
    return rows


def control_rows(loop: Loop) -> np.ndarray:
    """Rows of c(k+1) = R·s(k), c = [τ, the law's memory]; row 0 is τ(k) = K·s(k).

    Closed forms for dtde, tdc and tde; :func:`step_rows` for any other law.
    """
    rows = _CLOSED_FORM_ROWS.get(loop.law, step_rows)
    return rows(loop)


def closed_loop_matrix(loop: Loop) -> np.ndarray:
    r"""Regulation closed loop ``s(k+1) = A_cl s(k)`` of one DOF (x_d = v_d = a_d = 0).

    The plant is propagated by the exact ZOH map (:func:`zoh_plant`); the
    controller is ``loop.law`` (:mod:`uvms.stability.loop`; ``"dtde"`` is Eq. (11)).

    Parameters
    ----------
    loop : Loop

    Returns
    -------
    A_cl : (n, n) ndarray
        n = 3, 4, 5 for dtde, tdc, tde; state ordering :func:`state_names`.
    """
    Phi, Gam = zoh_plant(loop.m, loop.d, loop.T)
    R = control_rows(loop)
    n = R.shape[1]
    A = np.zeros((n, n))
    A[:2, :2] = Phi
    A[:2, :] += np.outer(Gam, R[0])
    A[2:, :] = R
    return A


def spectral_radius(loop: Loop) -> float:
    """Spectral radius ρ(A_cl) of :func:`closed_loop_matrix`; ρ < 1 is asymptotic stability.

    Returns a float (dimensionless), ``inf`` where A_cl overflows.
    """
    with np.errstate(all="ignore"):
        A = closed_loop_matrix(loop)
    if not np.all(np.isfinite(A)):
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(A))))


@dataclass(frozen=True)
class DTDEJury:
    r"""Closed-form characteristic polynomial and Jury test of the dtde loop (one DOF).

    With the ZOH entries φ = e^{−dT/m}, φ₁ = Φ[0, 1], γ_x, γ_v = Γ
    (:func:`zoh_plant`) and c = 1 + K_D,

    .. math::

        \det(zI - A_{cl}) = (z-1)^2 (z-\varphi) + A z^2 + B z,\qquad
        A = \bar M'(K_P\gamma_x + c\gamma_v),\quad
        B = \bar M'\big(K_P(\varphi_1\gamma_v - \varphi\gamma_x) - c\gamma_v\big).

    The loop is Schur stable iff all four margins are > 0:

    - ``p_at_1`` = p(1) = A + B = M̄' K_P (γ_x(1 − φ) + φ₁γ_v): M̄' K_P > 0.
    - ``minus_p_at_minus_1`` = 4(1 + φ) − A + B: no real root below −1. For
      dT/m ≪ 1 it reads M̄ (1 + K_D) < 4m, the counterpart of Eq. (22).
    - ``one_minus_abs_a0`` = 1 − φ: d > 0.
    - ``schur_cohn`` = (1 − φ²) − |1 − φ² + S|, with
      S = M̄' γ_v (K_P φ₁ − c(1 − φ)) = M̄' γ_v (1 − φ)(K_P m/d − c).
      S < 0 is exactly **d > m K_P / (1 + K_D)**, for every T and M̄' > 0:
      the continuous PI bound (:func:`pi_damping_bound`) holds exactly.

    Attributes
    ----------
    coeffs : (4,) ndarray
        ``[1, a2, a1, a0]`` of det(zI − A_cl), highest power first.
    p_at_1, minus_p_at_minus_1, one_minus_abs_a0, schur_cohn : float
    stable : bool
    """

    coeffs: np.ndarray
    p_at_1: float
    minus_p_at_minus_1: float
    one_minus_abs_a0: float
    schur_cohn: float
    stable: bool


def dtde_jury(loop: Loop) -> DTDEJury:
    """Closed-form characteristic polynomial and Jury margins of the dtde loop.

    ``loop.law`` must be ``"dtde"``. See :class:`DTDEJury` for the formulas;
    the result is independent of ``A_cl`` and is checked against it in the tests.

    Returns
    -------
    DTDEJury
    """
    if loop.law != "dtde":
        raise ConfigError(f"dtde_jury needs a loop of law 'dtde', got {loop.law!r}")
    p = loop
    Phi, (g_x, g_v) = zoh_plant(p.m, p.d, p.T)
    phi, phi1 = Phi[1, 1], Phi[0, 1]
    Mp, c = p.Mbar / p.T, 1.0 + p.K_D
    A = Mp * (p.K_P * g_x + c * g_v)
    B = Mp * (p.K_P * (phi1 * g_v - phi * g_x) - c * g_v)
    S = Mp * g_v * (p.K_P * phi1 - c * (1.0 - phi))
    one_m_phi2 = 1.0 - phi * phi
    margins = (A + B, 4.0 * (1.0 + phi) - A + B, 1.0 - abs(phi), one_m_phi2 - abs(one_m_phi2 + S))
    return DTDEJury(
        np.array([1.0, A - 2.0 - phi, 1.0 + 2.0 * phi + B, -phi]),
        *(float(x) for x in margins),
        stable=all(x > 0.0 for x in margins),
    )
