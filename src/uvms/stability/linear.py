r"""Exact sampled-data closed-loop analysis of one DOF under DTDE, TDC and TDE.

The paper's stability argument (Section III.C) rests on two conditions: the
error polynomial of Eq. (14) and the estimator bound 0 < M̄ < 2M of Eq. (22).
Neither is the spectrum of the loop that is actually simulated (see
``docs/paper-reading.md``). This module builds that loop exactly, for
one decoupled DOF, and measures its spectral radius.

Plant, per DOF (linear; quadratic damping linearised as ``2·d_q·|v0|``):

.. math::

    m \dot v + d v = \tau + w, \qquad \dot x = v,

with ``m > 0`` the diagonal inertia including added mass (kg or kg·m²) and
``d >= 0`` the linear damping (N·s/m or N·m·s/rad). τ and w are held over each
sample (zero-order hold), so the plant map over one sample ``T`` is exact.

Laws (regulation and tracking, ``e = x_d − x``, ``ė = v_d − v``; τ(k−1) is the
previously applied command, no saturation):

``"dtde"``
    The published law, Eq. (11) with J = 1,
    ``τ(k) = τ(k−1) + M̄'·(v_d(k) + K_D ė(k) + K_P e(k) − v(k))``, M̄' = M̄/T.
    Here K_P is in 1/s and K_D is dimensionless (u(k) is a velocity).
``"tdc"``
    Classical discrete time-delay control (acceleration form),
    ``τ(k) = τ(k−1) + M̄·(a_d + K_D ė + K_P e − (v(k) − v(k−1))/T)``.
    K_P in 1/s², K_D in 1/s.
``"tde"``
    As ``"tdc"`` but the acceleration estimate is low-pass filtered:
    ``â(k) = α·â(k−1) + (1 − α)·(v(k) − v(k−1))/T``, ``α = exp(−2π f_c T)``,
    ``τ(k) = τ(k−1) + M̄·(a_d + K_D ė + K_P e − â(k))``. The raw difference
    quotient is the exact mean of v̇ over the previous sample, so this is the
    exact zero-order-hold discretisation of the filter ``ω_c⁻¹ â̇ + â = v̇``
    (ω_c = 2π f_c) driven by that mean. ``f_c = inf`` gives α = 0 and reduces
    the law to ``"tdc"`` exactly.

Every function takes the estimator gain as exactly one of two keyword
arguments, accepted for every law: ``Mbar`` (M̄, kg or kg·m², the quantity
bounded by Eq. (22)) or ``Mbar_prime`` (the paper's M̄' = M̄/T, kg/s, the
number printed in Sections IV and V). Maps are parametrised by M̄/m.

State orderings of the regulation recursion ``s(k+1) = A_cl s(k)``
(see :func:`state_names`):

- ``"dtde"``: ``[x(k), v(k), τ(k−1)]``
- ``"tdc"``:  ``[x(k), v(k), τ(k−1), v(k−1)]``
- ``"tde"``:  ``[x(k), v(k), τ(k−1), v(k−1), â(k−1)]``

Results (derived in the docstrings named, checked in ``tests/test_stability_linear.py``):

- Summing the increments of Eq. (11) gives a PI law on position,
  τ ≈ (M̄'(1 + K_D)/T)·e + (M̄' K_P/T)·∫e dt (:func:`equivalent_pi_gains`).
- For dtde the exact sampled loop is a cubic whose Jury conditions are closed
  form (:func:`dtde_jury`). One of them is exactly d > m K_P/(1 + K_D) for
  every T and M̄' > 0 (:func:`pi_damping_bound`): a pure inertia is never
  stabilised. The flip condition replaces Eq. (22): M̄(1 + K_D) < 4m for
  dT/m ≪ 1.
- For tdc on a pure mass the flip bound is exactly M̄ < 2m/(1 + K_D T/2),
  whatever K_P: Eq. (22) as T → 0.

Units: m (rad), m/s (rad/s), N (N·m), m/s² (rad/s²).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.linalg import expm

from uvms.errors import ConfigError, PhysicsError, ShapeError

__all__ = [
    "DTDEJury",
    "LAWS",
    "LinearResponse",
    "Margins",
    "closed_loop_matrix",
    "coupled_closed_loop_matrix",
    "coupled_spectral_radius",
    "coupled_zoh_plant",
    "dtde_jury",
    "eq14_roots",
    "eq22_ok",
    "equivalent_pi_gains",
    "gain_map",
    "margin",
    "min_damping",
    "pi_damping_bound",
    "plot_stability_maps",
    "simulate_linear",
    "spectral_radius",
    "spectral_radius_map",
    "state_names",
    "zoh_plant",
]

LAWS = ("dtde", "tdc", "tde")

_STATE_NAMES = {
    "dtde": ("x", "v", "tau_prev"),
    "tdc": ("x", "v", "tau_prev", "v_prev"),
    "tde": ("x", "v", "tau_prev", "v_prev", "a_hat_prev"),
}

_LAW_KW = {"dtde": (), "tdc": (), "tde": ("f_c",)}


# --------------------------------------------------------------------------- checks


def _finite(name: str, value) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(out):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return out


def _positive(name: str, value) -> float:
    out = _finite(name, value)
    if out <= 0.0:
        raise PhysicsError(f"{name} must be > 0, got {value!r}")
    return out


def _nonnegative(name: str, value) -> float:
    out = _finite(name, value)
    if out < 0.0:
        raise PhysicsError(f"{name} must be >= 0, got {value!r}")
    return out


def _check_law(law) -> str:
    if law not in LAWS:
        raise ConfigError(f"law must be one of {LAWS}, got {law!r}")
    return law


@dataclass(frozen=True)
class _Loop:
    """Validated parameters of one DOF's loop (M̄ always the physical M̄)."""

    law: str
    m: float
    d: float
    Mbar: float
    K_P: float
    K_D: float
    T: float
    alpha: float  # tde filter pole; 0 for the other laws


def _resolve(law, m, d, Mbar, Mbar_prime, K_P, K_D, T, law_kw) -> _Loop:
    law = _check_law(law)
    m = _positive("m", m)
    d = _nonnegative("d", d)
    T = _positive("T", T)
    if (Mbar is None) == (Mbar_prime is None):
        raise ConfigError(
            "give exactly one of Mbar (M̄, kg) or Mbar_prime (M̄' = M̄/T, kg/s); "
            f"got Mbar={Mbar!r}, Mbar_prime={Mbar_prime!r}"
        )
    Mb = _finite("Mbar", Mbar) if Mbar is not None else _finite("Mbar_prime", Mbar_prime) * T
    K_P = _finite("K_P", K_P)
    K_D = _finite("K_D", K_D)
    unknown = sorted(set(law_kw) - set(_LAW_KW[law]))
    if unknown:
        raise ConfigError(
            f"unknown keyword argument(s) {unknown} for law {law!r}; "
            f"valid: {list(_LAW_KW[law]) or 'none'}"
        )
    alpha = 0.0
    if law == "tde":
        if "f_c" not in law_kw:
            raise ConfigError("law 'tde' needs f_c, the filter cutoff in Hz (> 0, inf allowed)")
        try:
            f_c = float(law_kw["f_c"])
        except (TypeError, ValueError):
            f_c = math.nan
        if not f_c > 0.0:
            raise PhysicsError(f"f_c must be > 0 Hz (inf allowed), got {law_kw['f_c']!r}")
        alpha = math.exp(-2.0 * math.pi * f_c * T)
    return _Loop(law, m, d, Mb, K_P, K_D, T, alpha)


def state_names(law: str) -> tuple[str, ...]:
    """Names of the closed-loop state entries of ``law``, in the order of ``A_cl``.

    Parameters
    ----------
    law : {"dtde", "tdc", "tde"}

    Returns
    -------
    tuple of str
        ``("x", "v", "tau_prev")`` for dtde, plus ``"v_prev"`` for tdc, plus
        ``"a_hat_prev"`` for tde. At sample k these are x(k), v(k), τ(k−1),
        v(k−1), â(k−1).
    """
    return _STATE_NAMES[_check_law(law)]


# --------------------------------------------------------------------------- plant


def zoh_plant(m: float, d: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact zero-order-hold map of ``m v̇ + d v = τ``, ``ẋ = v`` over one sample.

    .. math::

        \begin{bmatrix} x \\ v \end{bmatrix}_{k+1}
        = \Phi \begin{bmatrix} x \\ v \end{bmatrix}_k + \Gamma\,\tau(k),
        \qquad \Phi = e^{A T},\ \Gamma = \int_0^T e^{A s}\,ds\,B,

    with ``A = [[0, 1], [0, −d/m]]``, ``B = [0, 1/m]``. Computed from the matrix
    exponential of the augmented system, so ``d = 0`` needs no special case.

    Parameters
    ----------
    m : float
        Inertia incl. added mass, kg (kg·m²), > 0.
    d : float
        Linear damping, N·s/m (N·m·s/rad), >= 0.
    T : float
        Sample time, s, > 0.

    Returns
    -------
    Phi : (2, 2) ndarray
    Gamma : (2,) ndarray
        Response to a unit force (N) held over the sample, in m and m/s.
    """
    m = _positive("m", m)
    d = _nonnegative("d", d)
    T = _positive("T", T)
    # Input normalised to force/m so the augmented matrix stays well scaled.
    F = np.array([[0.0, 1.0, 0.0], [0.0, -d / m, 1.0], [0.0, 0.0, 0.0]]) * T
    E = expm(F)
    return E[:2, :2].copy(), E[:2, 2] / m


# --------------------------------------------------------------------------- closed loop


def _control_rows(p: _Loop) -> tuple[np.ndarray, np.ndarray | None]:
    """Row ``K`` with τ(k) = K·s(k) (regulation), and the row giving â(k) for tde."""
    T, Mb = p.T, p.Mbar
    if p.law == "dtde":
        Mp = Mb / T
        return np.array([-Mp * p.K_P, -Mp * (1.0 + p.K_D), 1.0]), None
    if p.law == "tdc":
        return np.array([-Mb * p.K_P, -Mb * (p.K_D + 1.0 / T), 1.0, Mb / T]), None
    g = (1.0 - p.alpha) / T
    a_row = np.array([0.0, g, 0.0, -g, p.alpha])
    K = np.array([-Mb * p.K_P, -Mb * p.K_D, 1.0, 0.0, 0.0]) - Mb * a_row
    return K, a_row


def _a_cl(p: _Loop) -> np.ndarray:
    Phi, Gam = zoh_plant(p.m, p.d, p.T)
    K, a_row = _control_rows(p)
    n = K.size
    A = np.zeros((n, n))
    A[:2, :2] = Phi
    A[:2, :] += np.outer(Gam, K)
    A[2, :] = K
    if n >= 4:
        A[3, 1] = 1.0
    if a_row is not None:
        A[4, :] = a_row
    return A


def closed_loop_matrix(
    law: str,
    m: float,
    d: float,
    *,
    Mbar: float | None = None,
    Mbar_prime: float | None = None,
    K_P: float,
    K_D: float,
    T: float,
    **law_kw,
) -> np.ndarray:
    r"""Regulation closed loop ``s(k+1) = A_cl s(k)`` of one DOF (x_d = v_d = a_d = 0).

    The plant is propagated by the exact ZOH map (:func:`zoh_plant`); the
    controller is ``law`` (module docstring; ``"dtde"`` is Eq. (11)).

    Parameters
    ----------
    law : {"dtde", "tdc", "tde"}
    m : float
        Inertia incl. added mass, kg (kg·m²), > 0.
    d : float
        Linear damping, N·s/m (N·m·s/rad), >= 0.
    Mbar, Mbar_prime : float
        Exactly one: M̄ (kg, Eq. (22)) or the paper's M̄' = M̄/T (kg/s, Eq. (11)).
    K_P, K_D : float
        Gains. dtde: K_P in 1/s, K_D dimensionless. tdc/tde: 1/s², 1/s.
    T : float
        Sample time, s.
    **law_kw
        ``f_c`` (Hz, > 0, ``inf`` allowed) for ``"tde"``; nothing else is accepted.

    Returns
    -------
    A_cl : (n, n) ndarray
        n = 3, 4, 5 for dtde, tdc, tde; state ordering :func:`state_names`.
    """
    return _a_cl(_resolve(law, m, d, Mbar, Mbar_prime, K_P, K_D, T, law_kw))


def _rho(p: _Loop) -> float:
    with np.errstate(all="ignore"):
        A = _a_cl(p)
    if not np.all(np.isfinite(A)):
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def spectral_radius(
    law: str,
    m: float,
    d: float,
    *,
    Mbar: float | None = None,
    Mbar_prime: float | None = None,
    K_P: float,
    K_D: float,
    T: float,
    **law_kw,
) -> float:
    """Spectral radius ρ(A_cl) of :func:`closed_loop_matrix`; ρ < 1 is asymptotic stability.

    Same parameters as :func:`closed_loop_matrix`. Returns a float (dimensionless).
    """
    return _rho(_resolve(law, m, d, Mbar, Mbar_prime, K_P, K_D, T, law_kw))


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


def dtde_jury(
    m: float,
    d: float,
    *,
    Mbar: float | None = None,
    Mbar_prime: float | None = None,
    K_P: float,
    K_D: float,
    T: float,
) -> DTDEJury:
    """Closed-form characteristic polynomial and Jury margins of the dtde loop.

    Parameters are those of :func:`closed_loop_matrix` for ``law="dtde"``.
    See :class:`DTDEJury` for the formulas; the result is independent of
    ``A_cl`` and is checked against it in the tests.

    Returns
    -------
    DTDEJury
    """
    p = _resolve("dtde", m, d, Mbar, Mbar_prime, K_P, K_D, T, {})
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


# --------------------------------------------------------------------------- margins


@dataclass(frozen=True)
class Margins:
    """Gain margins of one DOF's loop.

    Each of ``Mbar``, ``K_P``, ``K_D`` is ``(down, up)``: the factors (>= 1) by
    which that one parameter can be divided / multiplied, the others fixed,
    before ρ(A_cl) first reaches 1. ``inf`` means ρ stays below 1 over the
    whole searched range (``span``); ``nan`` means the nominal loop is already
    unstable (``rho >= 1``).
    """

    rho: float
    Mbar: tuple[float, float]
    K_P: tuple[float, float]
    K_D: tuple[float, float]
    span: float


def _first_crossing(
    f: Callable[[float], float], direction: float, span: float, per_decade: int, rtol: float
) -> float:
    """Smallest factor g in (1, span] with f(g**direction) >= 1 (log grid + bisection)."""
    n = max(1, math.ceil(per_decade * math.log10(span)))
    grid = np.logspace(0.0, math.log10(span), n + 1)
    for lo, hi in zip(grid[:-1], grid[1:], strict=True):
        if f(hi**direction) >= 1.0:
            llo, lhi = math.log(lo), math.log(hi)
            while lhi - llo > rtol:
                mid = 0.5 * (llo + lhi)
                if f(math.exp(mid) ** direction) >= 1.0:
                    lhi = mid
                else:
                    llo = mid
            return math.exp(lhi)
    return math.inf


def margin(
    law: str,
    m: float,
    d: float,
    *,
    Mbar: float | None = None,
    Mbar_prime: float | None = None,
    K_P: float,
    K_D: float,
    T: float,
    span: float = 1e6,
    per_decade: int = 8,
    rtol: float = 1e-6,
    **law_kw,
) -> Margins:
    """Factors by which M̄, K_P, K_D can each be scaled down and up before ρ(A_cl) = 1.

    Each parameter is scaled alone on a log grid of ``per_decade`` points per
    decade out to ``span`` in each direction; the first grid cell where ρ >= 1
    is refined by bisection in log(factor) to relative width ``rtol``. A window
    of instability narrower than one grid cell can be missed. Scaling M̄ is the
    same as scaling M̄' (T fixed).

    Parameters
    ----------
    law, m, d, Mbar, Mbar_prime, K_P, K_D, T, **law_kw
        As :func:`closed_loop_matrix`.
    span : float
        Largest factor searched, > 1.
    per_decade : int
        Grid density.
    rtol : float
        Bisection tolerance on log(factor).

    Returns
    -------
    Margins
    """
    p = _resolve(law, m, d, Mbar, Mbar_prime, K_P, K_D, T, law_kw)
    span = _finite("span", span)
    if span <= 1.0:
        raise ConfigError(f"span must be > 1, got {span!r}")
    rho0 = _rho(p)
    out: dict[str, tuple[float, float]] = {}
    for name in ("Mbar", "K_P", "K_D"):
        if rho0 >= 1.0:
            out[name] = (math.nan, math.nan)
            continue
        base = getattr(p, name)

        def f(g, name=name, base=base):
            return _rho(_replace(p, **{name: base * g}))

        out[name] = (
            _first_crossing(f, -1.0, span, per_decade, rtol),
            _first_crossing(f, 1.0, span, per_decade, rtol),
        )
    return Margins(rho=rho0, span=span, **out)


def _replace(p: _Loop, **kw) -> _Loop:
    vals = {f: getattr(p, f) for f in p.__dataclass_fields__}
    vals.update(kw)
    return _Loop(**vals)


def min_damping(
    law: str,
    m: float,
    *,
    Mbar: float | None = None,
    Mbar_prime: float | None = None,
    K_P: float,
    K_D: float,
    T: float,
    d_max: float | None = None,
    per_decade: int = 8,
    rtol: float = 1e-9,
    **law_kw,
) -> float:
    """Smallest linear damping d >= 0 for which ρ(A_cl) < 1, all else fixed.

    Returns 0.0 if the loop is stable at d = 0. Otherwise d is scanned upward on
    a log grid from ``1e-9·m/T`` to ``d_max`` (default ``1e3·m/T``) and the
    first unstable→stable change is refined by bisection (relative width
    ``rtol``): the lower edge of the first stable interval found. ``inf`` if no
    stable d is found.

    Parameters
    ----------
    law, m, Mbar, Mbar_prime, K_P, K_D, T, **law_kw
        As :func:`closed_loop_matrix`.
    d_max : float, optional
        Upper end of the scan, N·s/m (N·m·s/rad).

    Returns
    -------
    float
        N·s/m (N·m·s/rad).
    """
    p = _resolve(law, m, 0.0, Mbar, Mbar_prime, K_P, K_D, T, law_kw)
    if _rho(p) < 1.0:
        return 0.0
    d_lo = 1e-9 * p.m / p.T
    d_hi = 1e3 * p.m / p.T if d_max is None else _positive("d_max", d_max)
    if d_hi <= d_lo:
        raise ConfigError(f"d_max must exceed {d_lo:g}, got {d_max!r}")
    n = max(2, math.ceil(per_decade * math.log10(d_hi / d_lo)))
    grid = np.concatenate(([0.0], np.logspace(math.log10(d_lo), math.log10(d_hi), n + 1)))
    for lo, hi in zip(grid[:-1], grid[1:], strict=True):
        if _rho(_replace(p, d=hi)) < 1.0:
            while hi - lo > rtol * hi:
                mid = 0.5 * (lo + hi)
                if _rho(_replace(p, d=mid)) < 1.0:
                    hi = mid
                else:
                    lo = mid
            return float(hi)
    return math.inf


# --------------------------------------------------------------------------- the paper's conditions


def eq22_ok(Mbar, M_ii) -> np.ndarray:
    """The paper's estimator condition Eq. (22): ``0 < M̄_ii < 2 M_ii``, elementwise.

    Eq. (22) is |1 − M̄/M| < 1 (Eq. (21)) per DOF. It bounds the
    estimation-error recursion Eq. (20) only; it is not a stability proof of
    the closed loop (see :func:`spectral_radius`).

    Parameters
    ----------
    Mbar : array_like
        M̄ (not M̄'), kg or kg·m².
    M_ii : array_like
        Diagonal inertia incl. added mass, same units, > 0; broadcast with Mbar.

    Returns
    -------
    ndarray of bool
        Broadcast shape of the inputs.
    """
    Mbar = np.asarray(Mbar, dtype=float)
    M_ii = np.asarray(M_ii, dtype=float)
    if not np.all(M_ii > 0.0):
        raise PhysicsError(f"M_ii must be > 0 everywhere, got {M_ii!r}")
    try:
        return (Mbar > 0.0) & (Mbar < 2.0 * M_ii)
    except ValueError:
        raise ShapeError(
            f"Mbar shape {Mbar.shape} does not broadcast with M_ii shape {M_ii.shape}"
        ) from None


def eq14_roots(K_P, K_D, T) -> np.ndarray:
    """Roots of the paper's error polynomial Eq. (14), ``z² + (K_D − 1) z + (T K_P − K_D)``.

    Eq. (14) is the forward-difference model of Eq. (13) with the estimation
    error treated as an input; its roots are not eigenvalues of the actual
    loop (compare :func:`spectral_radius`).

    Parameters
    ----------
    K_P : array_like
        1/s (the dtde law's K_P).
    K_D : array_like
        Dimensionless.
    T : array_like
        Sample time, s.

    Returns
    -------
    ndarray of complex, shape ``broadcast(K_P, K_D, T).shape + (2,)``
        Sorted by decreasing modulus.
    """
    K_P, K_D, T = np.broadcast_arrays(
        np.asarray(K_P, float), np.asarray(K_D, float), np.asarray(T, float)
    )
    b = (K_D - 1.0).astype(complex)
    c = (T * K_P - K_D).astype(complex)
    sq = np.sqrt(b * b - 4.0 * c)
    # Cancellation-free form: take the root of larger modulus first.
    sq = np.where((b.conjugate() * sq).real < 0.0, -sq, sq)
    q = -0.5 * (b + sq)
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = np.where(q != 0.0, c / np.where(q != 0.0, q, 1.0), 0.0)
    roots = np.stack([q, r2], axis=-1)
    order = np.argsort(-np.abs(roots), axis=-1, kind="stable")
    return np.take_along_axis(roots, order, axis=-1)


def equivalent_pi_gains(Mbar_prime, K_P, K_D, T) -> tuple[np.ndarray, np.ndarray]:
    r"""Continuous PI gains that the published law Eq. (11) amounts to.

    Summing the increments of Eq. (11) (J = 1) from k = 0,

    .. math::

        \tau(k) = \tau(-1) + \bar M' \sum_{j=0}^{k}
            \big[(1 + K_D)\,\dot e(j) + K_P\, e(j)\big],

    and with :math:`T\sum_j \dot e(j) \to e(t) - e(0)`,
    :math:`T\sum_j e(j) \to \int_0^t e\,dt` as T → 0,

    .. math::

        \tau(t) \approx \underbrace{\frac{\bar M'(1+K_D)}{T}}_{K_{p,eq}} e(t)
            + \underbrace{\frac{\bar M' K_P}{T}}_{K_{i,eq}} \int_0^t e\,dt + \text{const}.

    Equivalently τ̇ = K_p,eq ė + K_i,eq e: PI on position, with no derivative
    term. Against ``m ẍ + d ẋ = τ`` the loop's characteristic polynomial is
    ``m s³ + d s² + K_p,eq s + K_i,eq`` (see :func:`pi_damping_bound`).

    Parameters
    ----------
    Mbar_prime : array_like
        The paper's M̄' = M̄/T, kg/s (kg·m²/s).
    K_P : array_like
        1/s.
    K_D : array_like
        Dimensionless.
    T : array_like
        Sample time, s.

    Returns
    -------
    Kp_eq : ndarray
        N/m (N·m/rad).
    Ki_eq : ndarray
        N/(m·s) (N·m/(rad·s)).
    """
    Mp = np.asarray(Mbar_prime, dtype=float)
    T = np.asarray(T, dtype=float)
    if not np.all(T > 0.0):
        raise PhysicsError(f"T must be > 0, got {T!r}")
    return Mp * (1.0 + np.asarray(K_D, float)) / T, Mp * np.asarray(K_P, float) / T


def pi_damping_bound(m, K_P, K_D) -> np.ndarray:
    r"""Damping the PI equivalent of Eq. (11) needs: ``d > m K_P / (1 + K_D)``.

    Routh–Hurwitz on ``m s³ + d s² + K_p,eq s + K_i,eq`` (all coefficients
    positive) requires ``d K_p,eq > m K_i,eq``; with
    :func:`equivalent_pi_gains` M̄' and T cancel. A pure inertia (d = 0) has
    no s² term and is never stabilised. Valid in the continuous limit
    (fast sampling relative to the loop); :func:`min_damping` gives the exact
    sampled-data value.

    Parameters
    ----------
    m : array_like
        kg (kg·m²).
    K_P : array_like
        1/s.
    K_D : array_like
        Dimensionless.

    Returns
    -------
    ndarray
        N·s/m (N·m·s/rad).
    """
    return np.asarray(m, float) * np.asarray(K_P, float) / (1.0 + np.asarray(K_D, float))


# --------------------------------------------------------------------------- time simulation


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


def _dtde_step(p: _Loop):
    Mp = p.Mbar / p.T

    def step(c, x, v, xd, vd, ad):
        # Eq. (11), J = 1
        tau = c[0] + Mp * (vd + p.K_D * (vd - v) + p.K_P * (xd - x) - v)
        return tau, (tau,)

    return step


def _tdc_step(p: _Loop):
    def step(c, x, v, xd, vd, ad):
        tau_prev, v_prev = c
        a_meas = (v - v_prev) / p.T
        tau = tau_prev + p.Mbar * (ad + p.K_D * (vd - v) + p.K_P * (xd - x) - a_meas)
        return tau, (tau, v)

    return step


def _tde_step(p: _Loop):
    def step(c, x, v, xd, vd, ad):
        tau_prev, v_prev, a_prev = c
        a_hat = p.alpha * a_prev + (1.0 - p.alpha) * (v - v_prev) / p.T
        tau = tau_prev + p.Mbar * (ad + p.K_D * (vd - v) + p.K_P * (xd - x) - a_hat)
        return tau, (tau, v, a_hat)

    return step


_STEPS = {"dtde": _dtde_step, "tdc": _tdc_step, "tde": _tde_step}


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
    law: str,
    m: float,
    d: float,
    *,
    Mbar: float | None = None,
    Mbar_prime: float | None = None,
    K_P: float,
    K_D: float,
    T: float,
    x0: float,
    v0: float,
    n_steps: int,
    w=None,
    ref=None,
    tau_prev0: float = 0.0,
    v_prev0: float | None = None,
    a_hat0: float = 0.0,
    **law_kw,
) -> LinearResponse:
    """Time simulation of one DOF's linear loop, sample by sample.

    Independent of :func:`closed_loop_matrix`: the plant is propagated by
    :func:`zoh_plant` and the law is evaluated as written in the module
    docstring (``"dtde"``: Eq. (11)), so the two can be checked against each
    other.

    Parameters
    ----------
    law, m, d, Mbar, Mbar_prime, K_P, K_D, T, **law_kw
        As :func:`closed_loop_matrix`.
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
    p = _resolve(law, m, d, Mbar, Mbar_prime, K_P, K_D, T, law_kw)
    if int(n_steps) != n_steps or n_steps < 0:
        raise ConfigError(f"n_steps must be a non-negative integer, got {n_steps!r}")
    n_steps = int(n_steps)
    x, v = _finite("x0", x0), _finite("v0", v0)
    w = _per_step("w", 0.0 if w is None else w, n_steps)
    ref = _per_step("ref", 0.0 if ref is None else ref, n_steps, 3)
    v_prev = v if v_prev0 is None else _finite("v_prev0", v_prev0)
    c = (_finite("tau_prev0", tau_prev0), v_prev, _finite("a_hat0", a_hat0))
    names = _STATE_NAMES[p.law]
    c = c[: len(names) - 2]
    step = _STEPS[p.law](p)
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


# --------------------------------------------------------------------------- maps


def spectral_radius_map(
    law: str,
    m: float,
    d: float,
    ratios: Sequence[float],
    Ts: Sequence[float],
    *,
    K_P: float,
    K_D: float,
    **law_kw,
) -> np.ndarray:
    """ρ(A_cl) over a grid of M̄/m and sample time T, gains fixed.

    M̄ = ratio·m is held physical: for dtde M̄' = ratio·m/T changes with T.
    The Eq. (22) boundary is ratio = 2.

    Parameters
    ----------
    law, m, d, K_P, K_D, **law_kw
        As :func:`closed_loop_matrix`.
    ratios : (nr,) array_like
        M̄/m, dimensionless.
    Ts : (nT,) array_like
        Sample times, s.

    Returns
    -------
    (nr, nT) ndarray
        ``out[i, j] = ρ`` at ``ratios[i]``, ``Ts[j]`` (``inf`` where A_cl overflows).
    """
    ratios = np.asarray(ratios, dtype=float).ravel()
    Ts = np.asarray(Ts, dtype=float).ravel()
    out = np.empty((ratios.size, Ts.size))
    for j, T in enumerate(Ts):
        p = _resolve(law, m, d, m, None, K_P, K_D, T, law_kw)
        for i, r in enumerate(ratios):
            out[i, j] = _rho(_replace(p, Mbar=_finite("ratio", r) * p.m))
    return out


def gain_map(
    law: str,
    m: float,
    d: float,
    K_Ps: Sequence[float],
    K_Ds: Sequence[float],
    *,
    Mbar: float | None = None,
    Mbar_prime: float | None = None,
    T: float,
    **law_kw,
) -> np.ndarray:
    """ρ(A_cl) over a grid of K_P and K_D, M̄ and T fixed.

    Parameters
    ----------
    law, m, d, Mbar, Mbar_prime, T, **law_kw
        As :func:`closed_loop_matrix`.
    K_Ps : (nP,) array_like
        dtde: 1/s; tdc/tde: 1/s².
    K_Ds : (nD,) array_like
        dtde: dimensionless; tdc/tde: 1/s.

    Returns
    -------
    (nP, nD) ndarray
        ``out[i, j] = ρ`` at ``K_Ps[i]``, ``K_Ds[j]``.
    """
    K_Ps = np.asarray(K_Ps, dtype=float).ravel()
    K_Ds = np.asarray(K_Ds, dtype=float).ravel()
    p = _resolve(law, m, d, Mbar, Mbar_prime, 0.0, 0.0, T, law_kw)
    out = np.empty((K_Ps.size, K_Ds.size))
    for i, kp in enumerate(K_Ps):
        for j, kd in enumerate(K_Ds):
            out[i, j] = _rho(_replace(p, K_P=_finite("K_P", kp), K_D=_finite("K_D", kd)))
    return out


_RHO_LEVELS = (
    0.0,
    0.5,
    0.9,
    0.99,
    0.999,
    0.9999,
    0.99999,
    0.999999,
    1.0,
    1.000001,
    1.00001,
    1.0001,
    1.001,
    1.01,
    1.1,
    2.0,
    10.0,
)


def _draw_rho(fig, ax, X, Y, rho):
    from matplotlib.colors import BoundaryNorm

    levels = list(_RHO_LEVELS)
    cmap = _rho_cmap(len(levels) - 1)
    z = np.where(np.isfinite(rho), np.minimum(rho, 1e300), 1e300)
    cs = ax.contourf(
        X, Y, z, levels=levels, cmap=cmap, norm=BoundaryNorm(levels, cmap.N), extend="max"
    )
    if np.nanmin(z) < 1.0 < np.nanmax(z):
        ax.contour(X, Y, z, levels=[1.0], colors="k", linewidths=2.5)
    cb = fig.colorbar(cs, ax=ax, spacing="uniform", ticks=levels)
    cb.ax.set_yticklabels([f"{lv:.10g}" for lv in levels])
    cb.set_label("spectral radius ρ(A_cl)  (bold: ρ = 1)")
    ax.set_xscale("log")
    ax.set_yscale("log")


def _rho_cmap(n: int):
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    # Blues below ρ = 1, reds above, so the stability boundary is the colour change.
    n_below = _RHO_LEVELS.index(1.0)
    blues = colormaps["Blues_r"](np.linspace(0.15, 0.85, n_below))
    reds = colormaps["Reds"](np.linspace(0.25, 0.9, n - n_below + 1))
    return ListedColormap(np.vstack([blues, reds[:-1]])).with_extremes(over=reds[-1])


def draw_eq14_boundary(ax, K_Ps, K_Ds, T: float) -> None:
    """Draw where Eq. (14)'s larger root has |z| = 1 on a (K_P, K_D) map, if it crosses."""
    KP, KD = np.meshgrid(K_Ps, K_Ds)
    r14 = np.abs(eq14_roots(KP, KD, T)[..., 0])
    if r14.min() < 1.0 < r14.max():
        ax.contour(KP, KD, r14, levels=[1.0], colors="tab:orange", linestyles="--", linewidths=1.8)
        ax.plot(
            [], [], color="tab:orange", ls="--", label="Eq. (14): roots on |z| = 1 (inside below)"
        )


def plot_stability_maps(
    law: str,
    m: float,
    d: float,
    *,
    Mbar: float | None = None,
    Mbar_prime: float | None = None,
    K_P: float,
    K_D: float,
    T: float,
    out_dir: str | Path,
    name: str = "dof",
    rotational: bool = False,
    ratios: Sequence[float] | None = None,
    Ts: Sequence[float] | None = None,
    K_Ps: Sequence[float] | None = None,
    K_Ds: Sequence[float] | None = None,
    dpi: int = 150,
    **law_kw,
) -> tuple[Path, Path]:
    """Write two PNG stability maps of one DOF: (M̄/m, T) and (K_P, K_D).

    Filled contours of ρ(A_cl) with ρ = 1 drawn bold, log axes, the operating
    point (the given M̄/M̄', K_P, K_D, T) marked, and for comparison the
    Eq. (22) boundary M̄ = 2m (first map) and, for dtde, the boundary where
    the Eq. (14) polynomial's largest root has modulus 1 (second map).
    matplotlib is imported here only.

    Parameters
    ----------
    law, m, d, Mbar, Mbar_prime, K_P, K_D, T, **law_kw
        As :func:`closed_loop_matrix`; they fix the operating point.
    out_dir : str or Path
        Created if missing.
    name : str
        DOF label used in titles and file names (e.g. ``"x"``, ``"q2"``).
    rotational : bool
        Label units kg·m², N·m·s/rad instead of kg, N·s/m.
    ratios, Ts, K_Ps, K_Ds : array_like, optional
        Grid axes; default: log ranges around the operating point.
    dpi : int

    Returns
    -------
    (Path, Path)
        ``<out_dir>/stability_<law>_<name>_mbar_T.png`` and ``..._gains.png``.
    """
    from matplotlib.figure import Figure

    p = _resolve(law, m, d, Mbar, Mbar_prime, K_P, K_D, T, law_kw)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    r0 = p.Mbar / p.m
    if ratios is None:
        lo = min(r0, 1.0) if r0 > 0 else 1e-3
        ratios = np.logspace(math.log10(lo) - 2.0, math.log10(max(r0, 2.0)) + 1.0, 90)
    if Ts is None:
        Ts = np.logspace(math.log10(p.T) - 2.0, math.log10(p.T) + 2.0, 70)
    if K_Ps is None:
        c = abs(p.K_P) if p.K_P != 0 else 1.0
        K_Ps = np.logspace(math.log10(c) - 3.0, math.log10(c) + 3.0, 80)
    if K_Ds is None:
        c = abs(p.K_D) if p.K_D != 0 else 1.0
        K_Ds = np.logspace(math.log10(c) - 3.0, math.log10(c) + 3.0, 80)
    ratios, Ts = np.asarray(ratios, float), np.asarray(Ts, float)
    K_Ps, K_Ds = np.asarray(K_Ps, float), np.asarray(K_Ds, float)

    mu, du = ("kg·m²", "N·m·s/rad") if rotational else ("kg", "N·s/m")
    kp_u, kd_u = ("1/s", "–") if p.law == "dtde" else ("1/s²", "1/s")
    kd_v = f"{p.K_D:g}" if p.law == "dtde" else f"{p.K_D:g} {kd_u}"
    extra = f", f_c = {law_kw['f_c']:g} Hz" if p.law == "tde" else ""
    head = f"{p.law} law, DOF {name}: m = {p.m:g} {mu}, d = {p.d:g} {du}{extra}"
    op_label = (
        f"operating point (M̄' = {p.Mbar / p.T:g} {mu}/s)"
        if p.law == "dtde"
        else f"operating point (M̄ = {p.Mbar:g} {mu})"
    )
    paths = (
        out_dir / f"stability_{p.law}_{name}_mbar_T.png",
        out_dir / f"stability_{p.law}_{name}_gains.png",
    )

    rho = spectral_radius_map(p.law, p.m, p.d, ratios, Ts, K_P=p.K_P, K_D=p.K_D, **law_kw)
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    ax = fig.add_subplot()
    _draw_rho(fig, ax, ratios, Ts, rho.T)
    ax.axvline(2.0, color="tab:orange", ls="--", lw=1.8, label="Eq. (22) boundary M̄ = 2m")
    ax.plot([r0], [p.T], marker="*", ms=14, color="gold", mec="k", ls="none", label=op_label)
    ax.set_xlabel("M̄ / m  (–)")
    ax.set_ylabel("sample time T  (s)")
    ax.set_title(f"{head}\nK_P = {p.K_P:g} {kp_u}, K_D = {kd_v}", fontsize=10)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)
    fig.savefig(paths[0], dpi=dpi)

    rho = gain_map(p.law, p.m, p.d, K_Ps, K_Ds, Mbar=p.Mbar, T=p.T, **law_kw)
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    ax = fig.add_subplot()
    _draw_rho(fig, ax, K_Ps, K_Ds, rho.T)
    if p.law == "dtde":
        draw_eq14_boundary(ax, K_Ps, K_Ds, p.T)
    ax.plot(
        [p.K_P],
        [p.K_D],
        marker="*",
        ms=14,
        color="gold",
        mec="k",
        ls="none",
        label="operating point",
    )
    ax.set_xlabel(f"K_P  ({kp_u})")
    ax.set_ylabel(f"K_D  ({kd_u})")
    ax.set_title(f"{head}\nM̄/m = {r0:.3g}, T = {p.T:g} s", fontsize=10)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)
    fig.savefig(paths[1], dpi=dpi)
    return paths


# --------------------------------------------------------------------------- coupled (n-DOF) loop


def _square(name: str, value, n: int | None = None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1:
        arr = np.diag(arr)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or (n is not None and arr.shape[0] != n):
        want = "a square matrix" if n is None else f"({n}, {n}) or ({n},)"
        raise ShapeError(f"{name} must be {want}, got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite")
    return arr


def coupled_zoh_plant(M, D, T: float, B=None) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact ZOH map of the n-DOF linear plant ``M v̇ + D v = B τ``, ``ẋ = v``.

    The multi-DOF counterpart of :func:`zoh_plant`, with the full (coupled)
    inertia and damping matrices:

    .. math::

        \begin{bmatrix} x \\ v \end{bmatrix}_{k+1}
        = \Phi \begin{bmatrix} x \\ v \end{bmatrix}_k + \Gamma\,\tau(k).

    Parameters
    ----------
    M : (n, n) array_like
        Inertia incl. added mass, symmetric positive definite (kg, kg·m²).
    D : (n, n) or (n,) array_like
        Linear(ised) damping (N·s/m, N·m·s/rad); a vector is a diagonal.
    T : float
        Sample time, s.
    B : (n,) or (n, n) array_like, optional
        Input gain from the command to the generalized force (e.g. N·m per
        volt for a voltage-driven joint); default identity.

    Returns
    -------
    Phi : (2n, 2n) ndarray
    Gamma : (2n, n) ndarray
        Response to a unit command held over the sample.
    """
    M = _square("M", M)
    n = M.shape[0]
    D = _square("D", D, n)
    T = _positive("T", T)
    try:
        np.linalg.cholesky(0.5 * (M + M.T))
    except np.linalg.LinAlgError:
        raise PhysicsError("M must be symmetric positive definite") from None
    Minv = np.linalg.inv(M)
    Bm = np.eye(n) if B is None else _square("B", B, n)
    F = np.zeros((3 * n, 3 * n))
    F[:n, n : 2 * n] = np.eye(n)
    F[n : 2 * n, n : 2 * n] = -Minv @ D
    F[n : 2 * n, 2 * n :] = Minv @ Bm
    E = expm(F * T)
    return E[: 2 * n, : 2 * n].copy(), E[: 2 * n, 2 * n :].copy()


def coupled_closed_loop_matrix(
    law: str,
    M,
    D,
    *,
    Mbar,
    K_P,
    K_D,
    T: float,
    B=None,
    **law_kw,
) -> np.ndarray:
    r"""Regulation closed loop of all DOFs at once, with the plant's full M and D.

    The per-DOF loop (:func:`closed_loop_matrix`) takes one diagonal entry
    M_ii and d_ii and ignores the off-diagonal inertia, which couples, e.g.,
    the arm's pitch joints strongly. Here the plant is :func:`coupled_zoh_plant`
    and each law acts on every DOF with its diagonal gains, as in the
    simulator, so the loop is exact for the linearised n-DOF plant (J = I:
    heading frozen, coordinates along the body axes).

    State ordering: the per-DOF blocks of :func:`state_names` stacked as
    vectors, e.g. ``[x(n), v(n), τ(k−1)(n)]`` for dtde.

    Parameters
    ----------
    law : {"dtde", "tdc", "tde"}
    M : (n, n) array_like
        kg (kg·m²), SPD.
    D : (n, n) or (n,) array_like
        N·s/m (N·m·s/rad).
    Mbar : (n,) or (n, n) array_like
        M̄ (not M̄'), kg (kg·m²); for dtde M̄' = M̄/T.
    K_P, K_D : (n,) or (n, n) array_like
        Per-law units as in :func:`closed_loop_matrix`.
    T : float
        Sample time, s.
    B : (n,) or (n, n) array_like, optional
        Input gain, as :func:`coupled_zoh_plant`; M̄ is then in command units.
    **law_kw
        ``f_c`` (Hz, scalar or (n,)) for ``"tde"``; nothing else.

    Returns
    -------
    A_cl : (k·n, k·n) ndarray
        k = 3, 4, 5 for dtde, tdc, tde. With diagonal M and D its eigenvalues
        are the union of the per-DOF loops' eigenvalues.
    """
    law = _check_law(law)
    Phi, Gam = coupled_zoh_plant(M, D, T, B)
    n = Gam.shape[1]
    Mb = _square("Mbar", Mbar, n)
    Kp = _square("K_P", K_P, n)
    Kd = _square("K_D", K_D, n)
    unknown = sorted(set(law_kw) - set(_LAW_KW[law]))
    if unknown:
        raise ConfigError(
            f"unknown keyword argument(s) {unknown} for law {law!r}; "
            f"valid: {list(_LAW_KW[law]) or 'none'}"
        )
    eye, zero = np.eye(n), np.zeros((n, n))
    a_rows = None
    if law == "dtde":
        Mp = Mb / T
        K = np.hstack([-Mp @ Kp, -Mp @ (eye + Kd), eye])
    elif law == "tdc":
        K = np.hstack([-Mb @ Kp, -Mb @ (Kd + eye / T), eye, Mb / T])
    else:
        if "f_c" not in law_kw:
            raise ConfigError("law 'tde' needs f_c, the filter cutoff in Hz (> 0, inf allowed)")
        f_c = np.broadcast_to(np.asarray(law_kw["f_c"], dtype=float), (n,))
        if not np.all(f_c > 0.0):
            raise PhysicsError(f"f_c must be > 0 Hz (inf allowed), got {law_kw['f_c']!r}")
        alpha = np.diag(np.exp(-2.0 * np.pi * f_c * T))
        g = (eye - alpha) / T
        a_rows = np.hstack([zero, g, zero, -g, alpha])
        K = np.hstack([-Mb @ Kp, -Mb @ Kd, eye, zero, zero]) - Mb @ a_rows
    size = K.shape[1]
    A = np.zeros((size, size))
    A[: 2 * n, : 2 * n] = Phi
    A[: 2 * n, :] += Gam @ K
    A[2 * n : 3 * n, :] = K
    if size >= 4 * n:
        A[3 * n : 4 * n, n : 2 * n] = eye
    if a_rows is not None:
        A[4 * n :, :] = a_rows
    return A


def coupled_spectral_radius(law: str, M, D, *, Mbar, K_P, K_D, T: float, B=None, **law_kw) -> float:
    """ρ of :func:`coupled_closed_loop_matrix` (``inf`` if it overflows). Same parameters."""
    with np.errstate(all="ignore"):
        A = coupled_closed_loop_matrix(law, M, D, Mbar=Mbar, K_P=K_P, K_D=K_D, T=T, B=B, **law_kw)
    if not np.all(np.isfinite(A)):
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(A))))
