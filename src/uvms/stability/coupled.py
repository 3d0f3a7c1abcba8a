"""The coupled loop of all DOFs at once, with the plant's full inertia and damping."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import ConfigError, PhysicsError
from .gains import LawGains
from .loop import check_law
from .plant import as_square, coupled_zoh_plant

__all__ = [
    "coupled_closed_loop_matrix",
    "coupled_spectral_radius",
    "controlled_spectral_radius",
]


# The laws whose matrix (n-DOF) form is written below.
_COUPLED_FORMS = ("dtde", "tdc", "tde")


def coupled_closed_loop_matrix(gains: LawGains, M, D, B=None) -> np.ndarray:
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
    gains : LawGains
        The law, T and the per-DOF gains: ``Mbar`` (M̄, not M̄', kg or kg·m²;
        (n,) or (n, n)), ``K_P``, ``K_D`` (law units, (n,) or (n, n)) and, for
        tde, ``f_c`` (Hz, scalar or (n,)). ``controlled`` is not used: every
        DOF is in the loop (:func:`controlled_spectral_radius` drops the others).
    M : (n, n) array_like
        kg (kg·m²), SPD.
    D : (n, n) or (n,) array_like
        N·s/m (N·m·s/rad).
    B : (n,) or (n, n) array_like, optional
        Input gain, as :func:`coupled_zoh_plant`; M̄ is then in command units.

    Returns
    -------
    A_cl : (k·n, k·n) ndarray
        k = 3, 4, 5 for dtde, tdc, tde. With diagonal M and D its eigenvalues
        are the union of the per-DOF loops' eigenvalues.
    """
    law, T = check_law(gains.law), gains.T
    if law not in _COUPLED_FORMS:
        raise ConfigError(
            f"the coupled loop is written for laws {list(_COUPLED_FORMS)}, not {law!r}; "
            "analyse that law per DOF with a Loop (uvms.stability.linear)"
        )
    Phi, Gam = coupled_zoh_plant(M, D, T, B)
    n = Gam.shape[1]
    Mb = as_square("Mbar", gains.Mbar, n)
    Kp = as_square("K_P", gains.K_P, n)
    Kd = as_square("K_D", gains.K_D, n)
    if gains.has_filter and gains.f_c is None:
        raise ConfigError(f"law {law!r} needs f_c, the filter cutoff in Hz (> 0, inf allowed)")
    eye, zero = np.eye(n), np.zeros((n, n))
    a_rows = None
    if law == "dtde":
        Mp = Mb / T
        K = np.hstack([-Mp @ Kp, -Mp @ (eye + Kd), eye])
    elif law == "tdc":
        K = np.hstack([-Mb @ Kp, -Mb @ (Kd + eye / T), eye, Mb / T])
    else:  # tde
        f_c = np.broadcast_to(np.asarray(gains.f_c, dtype=float), (n,))
        if not np.all(f_c > 0.0):
            raise PhysicsError(f"f_c must be > 0 Hz (inf allowed), got {gains.f_c!r}")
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


def coupled_spectral_radius(gains: LawGains, M, D, B=None) -> float:
    """ρ of :func:`coupled_closed_loop_matrix` (``inf`` if it overflows). Same parameters."""
    with np.errstate(all="ignore"):
        A = coupled_closed_loop_matrix(gains, M, D, B)
    if not np.all(np.isfinite(A)):
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def controlled_spectral_radius(gains: LawGains, M, d) -> float:
    """Coupled ρ over the controlled DOFs of ``gains`` (uncontrolled ones are free, τ = 0).

    Parameters
    ----------
    gains : LawGains
        ``controlled`` None means every DOF.
    M : (n, n) array_like
        Inertia, kg (kg·m²).
    d : (n,) array_like
        Linear damping per DOF, N·s/m (N·m·s/rad).
    """
    lg = gains
    ctrl = np.ones(len(lg.Mbar), bool) if lg.controlled is None else np.asarray(lg.controlled)
    c = np.flatnonzero(ctrl)
    # An uncontrolled DOF drifts freely (pure integrator in position): eliminate it
    # by the Schur complement of its inertia, as it carries no feedback.
    M = np.asarray(M, float)
    u = np.flatnonzero(~ctrl)
    if u.size:
        M = M[np.ix_(c, c)] - M[np.ix_(c, u)] @ np.linalg.solve(M[np.ix_(u, u)], M[np.ix_(u, c)])
    else:
        M = M[np.ix_(c, c)]
    sub = replace(
        lg,
        Mbar=np.asarray(lg.Mbar)[c],
        K_P=np.asarray(lg.K_P)[c],
        K_D=np.asarray(lg.K_D)[c],
        f_c=np.asarray(lg.f_c)[c] if lg.has_filter else None,
        controlled=None,
    )
    return coupled_spectral_radius(sub, 0.5 * (M + M.T), np.asarray(d, float)[c])
