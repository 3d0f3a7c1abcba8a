r"""The plant side of the loop: the UVMS linearised per DOF, and its exact ZOH maps.

**Damping extraction.** With no current, the plant's generalized force
splits into an even part in ξ (Coriolis and centripetal, rigid and added
mass) and an odd part, −D(ζ,ξ)ξ. Moving DOF i alone at speed s, every body
point's velocity scales with s, so the odd part is exactly
−(d_lin s + d_q |s| s): two speeds give d_lin and d_q
(:func:`dof_damping`). The damping of the analysis is d = d_lin + 2 d_q |v₀|,
the quadratic damping linearised at the stated speed v₀ (default 0,
regulation, the least damping the DOF ever has).

**Discretisation.** τ is held over each sample (zero-order hold), so
:func:`zoh_plant` (one DOF) and :func:`coupled_zoh_plant` (n DOFs with the
full inertia and damping) are exact maps of the linear plant over one sample.

Units: SI; x, y are analysed along the body axes (surge, sway), which are
x, y at ψ = 0.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..errors import ConfigError, PhysicsError, ShapeError
from .loop import nonnegative, positive

__all__ = [
    "coupled_zoh_plant",
    "dof_damping",
    "linearise_plant",
    "PlantLinearisation",
    "zoh_plant",
]


#: Speeds (m/s or rad/s) at which the odd part of the force is sampled to
#: separate linear from quadratic damping; any two distinct values are exact.
_PROBE_SPEEDS = (0.1, 0.2)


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
    m = positive("m", m)
    d = nonnegative("d", d)
    T = positive("T", T)
    # Input normalised to force/m so the augmented matrix stays well scaled.
    F = np.array([[0.0, 1.0, 0.0], [0.0, -d / m, 1.0], [0.0, 0.0, 0.0]]) * T
    E = expm(F)
    return E[:2, :2].copy(), E[:2, 2] / m


def as_square(name: str, value, n: int | None = None) -> np.ndarray:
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
    M = as_square("M", M)
    n = M.shape[0]
    D = as_square("D", D, n)
    T = positive("T", T)
    try:
        np.linalg.cholesky(0.5 * (M + M.T))
    except np.linalg.LinAlgError:
        raise PhysicsError("M must be symmetric positive definite") from None
    Minv = np.linalg.inv(M)
    Bm = np.eye(n) if B is None else as_square("B", B, n)
    F = np.zeros((3 * n, 3 * n))
    F[:n, n : 2 * n] = np.eye(n)
    F[n : 2 * n, n : 2 * n] = -Minv @ D
    F[n : 2 * n, 2 * n :] = Minv @ Bm
    E = expm(F * T)
    return E[: 2 * n, : 2 * n].copy(), E[: 2 * n, 2 * n :].copy()


def dof_damping(plant, zeta, probe: tuple[float, float] = _PROBE_SPEEDS):
    """Linear and quadratic damping of each DOF moving alone at posture ζ.

    The odd part of the generalized force, f_odd(ξ) = ½(f(ξ) − f(−ξ)), is
    −D(ζ,ξ)ξ (the Coriolis terms are even in ξ). Moving DOF i alone at speed
    s it is exactly −(d_lin s + d_q |s| s); two speeds give both.
    Exact with no ocean current.

    Parameters
    ----------
    plant : :class:`uvms.model.plant.UVMS`
    zeta : (n,) array_like
        Posture ζ, m / rad.
    probe : (float, float)
        The two speeds, m/s or rad/s.

    Returns
    -------
    d_lin : (n,) ndarray
        N·s/m (N·m·s/rad).
    d_quad : (n,) ndarray
        N·s²/m² (N·m·s²/rad²); the damping at speed v is d_lin + 2 d_q |v|.
    """
    zeta = np.asarray(zeta, float)
    n = zeta.size
    s1, s2 = probe
    d_lin, d_quad = np.empty(n), np.empty(n)
    for i in range(n):
        f = []
        for s in (s1, s2):
            xi = np.zeros(n)
            xi[i] = s
            f.append(
                0.5
                * (plant.generalized_forces(zeta, xi)[i] - plant.generalized_forces(zeta, -xi)[i])
            )
        # −f(s) = a s + b s²  for s > 0
        A = np.array([[s1, s1 * s1], [s2, s2 * s2]])
        d_lin[i], d_quad[i] = np.linalg.solve(A, -np.array(f))
    return d_lin, d_quad


@dataclass(frozen=True)
class PlantLinearisation:
    """The plant, linearised per DOF at ζ_d(0) and along the reference.

    All inertias and dampings are in controller units: the plant's value
    divided by ``input_gain`` (1 for force/torque commands).

    Attributes
    ----------
    dof_names, dof_units : tuple of str
    zeta0 : (n,) ndarray
        ζ_d(0), the posture of the nominal analysis.
    M : (n, n) ndarray
        M(ζ_d(0)) incl. added mass, kg / kg·m² (controller units).
    d_linear, d_quadratic : (n,) ndarray
        At ζ_d(0) (:func:`dof_damping`).
    speed : (n,) ndarray
        Speed at which the quadratic damping is linearised, m/s / rad/s.
    t : (N,) ndarray
        Reference sample times, s.
    M_traj : (N, n, n) ndarray
        M(ζ_d(t)).
    d_traj : (N, n) ndarray
        Damping of each DOF at ζ_d(t), linearised at that DOF's reference
        speed |ξ_d,i(t)| (body frame).
    input_gain : (n,) ndarray
        Generalized force per unit command (N or N·m per N, N·m, or V).
    """

    dof_names: tuple[str, ...]
    dof_units: tuple[str, ...]
    zeta0: np.ndarray
    M: np.ndarray
    d_linear: np.ndarray
    d_quadratic: np.ndarray
    speed: np.ndarray
    t: np.ndarray
    M_traj: np.ndarray
    d_traj: np.ndarray
    input_gain: np.ndarray

    @property
    def M_ii(self) -> np.ndarray:
        """Diagonal of M(ζ_d(0)), (n,)."""
        return np.diag(self.M).copy()

    @property
    def d(self) -> np.ndarray:
        """Damping of the nominal analysis, d_lin + 2 d_q |speed|, (n,)."""
        return self.d_linear + 2.0 * self.d_quadratic * np.abs(self.speed)

    @property
    def M_ii_traj(self) -> np.ndarray:
        """(N, n) diagonal inertia along the reference."""
        return np.diagonal(self.M_traj, axis1=1, axis2=2)


def _speed_vector(speed, peak: np.ndarray) -> np.ndarray:
    n = peak.size
    if isinstance(speed, str):
        if speed == "zero":
            return np.zeros(n)
        if speed == "peak":
            return peak.copy()
        raise ConfigError(
            f"speed must be 'zero', 'peak' or a number >= 0 (m/s, rad/s), got {speed!r}"
        )
    arr = np.asarray(speed, dtype=float)
    try:
        arr = np.broadcast_to(arr, (n,)).copy()
    except ValueError:
        raise ConfigError(f"speed must be one number or {n}, got shape {arr.shape}") from None
    if not (np.all(np.isfinite(arr)) and np.all(arr >= 0)):
        raise ConfigError(f"speed must be finite and >= 0, got {speed!r}")
    return arr


def _body_rates(ref: np.ndarray) -> np.ndarray:
    """ξ_d = J(ψ_d)ᵀ ζ̇_d for reference samples ``ref`` (N, 3, n) → (N, n)."""
    zd = ref[:, 1, :].copy()
    c, s = np.cos(ref[:, 0, 3]), np.sin(ref[:, 0, 3])
    zd[:, 0], zd[:, 1] = c * ref[:, 1, 0] + s * ref[:, 1, 1], -s * ref[:, 1, 0] + c * ref[:, 1, 1]
    return zd


def linearise_plant(
    plant,
    reference,
    *,
    duration: float,
    samples: int = 41,
    speed="zero",
    input_gain=None,
) -> PlantLinearisation:
    """Per-DOF inertia and damping at ζ_d(0) and at ``samples`` instants of the reference.

    Parameters
    ----------
    plant : :class:`uvms.model.plant.UVMS`
    reference : object with ``sample(t) -> (N, 3, n)``
    duration : float
        The reference is sampled uniformly over [0, duration], s.
    samples : int
        Number of reference samples, >= 2.
    speed : "zero", "peak" or float or (n,) array_like
        Speed of the nominal linearisation: 0 (regulation), each DOF's peak
        reference speed, or given values (m/s, rad/s).
    input_gain : (n,) array_like, optional
        Generalized force per unit command; default 1.

    Returns
    -------
    PlantLinearisation
    """
    if not (isinstance(samples, int) and samples >= 2):
        raise ConfigError(f"samples must be an integer >= 2, got {samples!r}")
    duration = positive("duration", duration)
    n = plant.dof
    g = np.ones(n) if input_gain is None else np.asarray(input_gain, float)
    if g.shape != (n,) or not np.all(g > 0):
        raise ConfigError(f"input_gain must be {n} numbers > 0, got {input_gain!r}")
    t = np.linspace(0.0, duration, samples)
    ref = np.asarray(reference.sample(t))
    rates = np.abs(_body_rates(ref))
    M_traj = np.empty((samples, n, n))
    d_traj = np.empty((samples, n))
    scale = np.outer(1.0 / g, np.ones(n))
    d0 = q0 = None
    for j in range(samples):
        M_traj[j] = plant.mass_matrix(ref[j, 0]) * scale
        dl, dq = dof_damping(plant, ref[j, 0])
        if j == 0:
            d0, q0 = dl, dq
        d_traj[j] = (dl + 2.0 * dq * rates[j]) / g
    out = PlantLinearisation(
        dof_names=tuple(plant.dof_names),
        dof_units=tuple(plant.dof_units),
        zeta0=ref[0, 0].copy(),
        M=M_traj[0].copy(),
        d_linear=d0 / g,
        d_quadratic=q0 / g,
        speed=_speed_vector(speed, rates.max(axis=0)),
        t=t,
        M_traj=M_traj,
        d_traj=d_traj,
        input_gain=g,
    )
    for f in dataclasses.fields(out):
        a = getattr(out, f.name)
        if isinstance(a, np.ndarray):
            a.setflags(write=False)
    return out
