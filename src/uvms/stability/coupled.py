"""The coupled loop of all DOFs at once, with the plant's full inertia and damping."""

from __future__ import annotations

import math

import numpy as np

from ..errors import PhysicsError
from .gains import LawGains
from .loop import check_law, check_law_kw
from .plant import as_square, coupled_zoh_plant

__all__ = [
    "coupled_closed_loop_matrix",
    "coupled_spectral_radius",
]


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
    law = check_law(law)
    Phi, Gam = coupled_zoh_plant(M, D, T, B)
    n = Gam.shape[1]
    Mb = as_square("Mbar", Mbar, n)
    Kp = as_square("K_P", K_P, n)
    Kd = as_square("K_D", K_D, n)
    check_law_kw(law, law_kw)
    eye, zero = np.eye(n), np.zeros((n, n))
    a_rows = None
    if law == "dtde":
        Mp = Mb / T
        K = np.hstack([-Mp @ Kp, -Mp @ (eye + Kd), eye])
    elif law == "tdc":
        K = np.hstack([-Mb @ Kp, -Mb @ (Kd + eye / T), eye, Mb / T])
    else:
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


def controlled_spectral_radius(
    law, lg: LawGains, M, d, *, Mbar=None, K_P=None, K_D=None, T=None
) -> float:
    """Coupled ρ over the controlled DOFs (uncontrolled ones are free and τ = 0)."""
    c = np.flatnonzero(lg.controlled)
    Mbar = lg.Mbar if Mbar is None else Mbar
    K_P = lg.K_P if K_P is None else K_P
    K_D = lg.K_D if K_D is None else K_D
    T = lg.T if T is None else T
    # An uncontrolled DOF drifts freely (pure integrator in position): eliminate it
    # by the Schur complement of its inertia, as it carries no feedback.
    M = np.asarray(M, float)
    u = np.flatnonzero(~np.asarray(lg.controlled))
    if u.size:
        M = M[np.ix_(c, c)] - M[np.ix_(c, u)] @ np.linalg.solve(M[np.ix_(u, u)], M[np.ix_(u, c)])
    else:
        M = M[np.ix_(c, c)]
    kw = {"f_c": np.asarray(lg.f_c)[c]} if law == "tde" else {}
    return coupled_spectral_radius(
        law,
        0.5 * (M + M.T),
        np.asarray(d, float)[c],
        Mbar=np.asarray(Mbar)[c],
        K_P=np.asarray(K_P)[c],
        K_D=np.asarray(K_D)[c],
        T=T,
        **kw,
    )
