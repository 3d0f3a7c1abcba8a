"""The paper's own conditions, Eq. (14) and Eq. (22), and Eq. (11) read as a PI law.

None of these is the spectrum of the sampled loop
(:func:`uvms.stability.linear.spectral_radius`); they are computed as
published, to be compared with it.
"""

from __future__ import annotations

import numpy as np

from ..errors import PhysicsError, ShapeError

__all__ = [
    "eq14_roots",
    "eq22_ok",
    "equivalent_pi_gains",
    "pi_damping_bound",
]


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
