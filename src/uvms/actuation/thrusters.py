"""Thrusters of the pool vehicle and thrust allocation (Section V.A, Eqs. 24 and 26).

The vehicle is actuated in 4 DOF, ``τ_v = [X, Y, Z, N]`` (body frame, N and
N·m). With ``n`` thrusters of thrust ``f`` (N, positive along each thruster's
``direction``) the generated wrench is

.. math::

    τ_v = B f,  \\qquad
    B_{:,j} = [d_{x,j},\\ d_{y,j},\\ d_{z,j},\\ (p_j × d_j)_z]^T

where ``p_j`` is the thruster position and ``d_j`` its unit direction, both in
the body frame (x forward, y starboard, z down; Fossen/SNAME). Allocation
inverts this map under the per-thruster limits ``f_min ≤ f ≤ f_max``, which
for the paper's propellers are asymmetric: 30 N forward and 10 N backward.

Two allocators share one interface, ``allocate(τ_v) -> (f, τ_achieved)``:

* :class:`PseudoInverseAllocator` — the paper's ``u = B⁺ τ`` (Eq. 24) followed
  by clipping each thrust to its limits;
* :class:`BoundedLSQAllocator` — the thrusts within limits whose wrench is
  closest to the command (bounded least squares), solved exactly by a small
  compiled active-set method.

Both take a mask of failed thrusters (stuck at zero thrust) so that a failure
is reallocated over the remaining thrusters; ``τ_v − τ_achieved`` is the part
of the command that could not be produced. :func:`compare_allocators` reports
that loss for several methods. :class:`ThrusterDynamics` adds the optional
first-order thrust lag and deadband of each :class:`Thruster`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numba as nb
import numpy as np

from uvms.errors import ConfigError, PhysicsError, ShapeError

__all__ = [
    "BoundedLSQAllocator",
    "PseudoInverseAllocator",
    "Thruster",
    "ThrusterDynamics",
    "compare_allocators",
    "configuration_matrix",
    "pool_vehicle_thrusters",
    "wrench_loss",
]

#: Names of the rows of B and of the entries of τ_v.
WRENCH_NAMES = ("X", "Y", "Z", "N")
#: Units of the entries of τ_v.
WRENCH_UNITS = ("N", "N", "N", "N·m")

#: Half the distance between the two lateral thrusters of the pool vehicle, m.
#: Chosen so that 1/(2a) = 0.6757 (to 4 decimals), the yaw entries of Eq. (26).
POOL_LATERAL_ARM = 0.74


def _vec3(name: str, value) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise ShapeError(f"{name} must have shape (3,), got shape {arr.shape} ({value!r})")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class Thruster:
    """One fixed thruster of the vehicle.

    Parameters
    ----------
    name : str
        Label used in logs and plots.
    position : (3,) array_like
        Thruster position ``p`` in the body frame, m (x forward, y starboard,
        z down), relative to the origin of the body frame.
    direction : (3,) array_like
        Unit vector ``d`` of positive thrust in the body frame. Must have norm
        1 to within 1e-6.
    f_max : float, default 30.0
        Largest thrust along ``direction`` ("forward"), N. Section V.A: 30 N.
    f_min : float, default -10.0
        Most negative thrust ("backward"), N. Section V.A: 10 N backward.
        ``f_min ≤ 0 ≤ f_max`` is required, so zero thrust is always feasible.
    time_constant : float, default 0.0
        First-order lag of the thrust response, s (0: instantaneous). Used
        only by :class:`ThrusterDynamics`.
    deadband : float, default 0.0
        Commands with ``|f| < deadband`` produce no thrust, N. Used only by
        :class:`ThrusterDynamics`.

    Notes
    -----
    Positions and directions are stored as tuples so that the object is
    immutable and hashable; :func:`configuration_matrix` turns them into B.
    """

    name: str
    position: tuple[float, float, float]
    direction: tuple[float, float, float]
    f_max: float = 30.0
    f_min: float = -10.0
    time_constant: float = 0.0
    deadband: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"Thruster name must be a non-empty string, got {self.name!r}")
        pos = _vec3(f"Thruster {self.name!r} position", self.position)
        d = _vec3(f"Thruster {self.name!r} direction", self.direction)
        norm = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        if abs(norm - 1.0) > 1e-6:
            raise PhysicsError(
                f"Thruster {self.name!r} direction must be a unit vector, got {self.direction!r} "
                f"with norm {norm:.6g}"
            )
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "direction", d)
        for key in ("f_max", "f_min", "time_constant", "deadband"):
            val = getattr(self, key)
            if not isinstance(val, int | float) or not math.isfinite(val):
                raise ConfigError(
                    f"Thruster {self.name!r} {key} must be a finite number, got {val!r}"
                )
            object.__setattr__(self, key, float(val))
        if not (self.f_min <= 0.0 <= self.f_max) or self.f_min == self.f_max:
            raise PhysicsError(
                f"Thruster {self.name!r} limits must satisfy f_min <= 0 <= f_max with "
                f"f_min < f_max, got f_min={self.f_min!r}, f_max={self.f_max!r}"
            )
        if self.time_constant < 0.0:
            raise PhysicsError(
                f"Thruster {self.name!r} time_constant must be >= 0 s, got {self.time_constant!r}"
            )
        if not (0.0 <= self.deadband < self.f_max):
            raise PhysicsError(
                f"Thruster {self.name!r} deadband must be in [0, f_max={self.f_max}) N, "
                f"got {self.deadband!r}"
            )


def configuration_matrix(thrusters: Sequence[Thruster]) -> np.ndarray:
    """Thrust configuration matrix ``B`` of the 4-DOF vehicle (``τ_v = B f``).

    Parameters
    ----------
    thrusters : sequence of Thruster
        The ``n`` thrusters, in the order of the entries of ``f``.

    Returns
    -------
    B : (4, n) ndarray
        Column ``j`` is ``[d_x, d_y, d_z, (p × d)_z]`` of thruster ``j``: the
        body-frame force (N per N of thrust) and yaw moment (N·m per N, i.e.
        the lever arm in m). Roll and pitch moments are not part of the 4-DOF
        model (Eq. 1) and are dropped.
    """
    thr = list(thrusters)
    if not thr or not all(isinstance(t, Thruster) for t in thr):
        raise ConfigError(f"thrusters must be a non-empty sequence of Thruster, got {thrusters!r}")
    B = np.empty((4, len(thr)))
    for j, t in enumerate(thr):
        p, d = t.position, t.direction
        B[0, j], B[1, j], B[2, j] = d
        B[3, j] = p[0] * d[1] - p[1] * d[0]
    return B


def pool_vehicle_thrusters(
    *, f_max: float = 30.0, f_min: float = -10.0, time_constant: float = 0.0, deadband: float = 0.0
) -> tuple[Thruster, ...]:
    """The six-thruster layout of the pool vehicle (Fig. 7), consistent with Eq. (26).

    Fig. 7 is only a sketch, so the geometry is reconstructed from Eq. (26):
    ``pinv(configuration_matrix(pool_vehicle_thrusters()))`` equals the
    published ``B1⁺`` to 4 decimals. Body frame, origin at the centre of the
    1.7 m × 0.9 m × 1.1 m hull (Table 1), x forward, y starboard, z down:

    ====  ====================  ==============  ==============
    name  position (m)          direction       role
    ====  ====================  ==============  ==============
    T1    (-0.60, 0, -0.20)     +x              surge, upper
    T2    (-0.60, 0, +0.20)     +x              surge, lower
    T3    (-0.74, 0,  0)        -y              sway/yaw, stern
    T4    (+0.74, 0,  0)        +y              sway/yaw, bow
    T5    (+0.45, 0,  0)        +z (down)       heave, fore
    T6    (-0.45, 0,  0)        +z (down)       heave, aft
    ====  ====================  ==============  ==============

    Why: rows 1–2 of Eq. (26) have no yaw entry, so the surge thrusters sit
    on the centre line (stacked vertically, symmetric about the origin so that
    equal thrust gives no pitch moment). Rows 3–4 are ``[0, ∓0.5, 0, 0.6757]``:
    T3 points to port (−y) at ``x = −a`` and T4 to starboard (+y) at
    ``x = +a``; each then gives yaw moment ``a`` per newton and
    ``B⁺`` has yaw entries ``1/(2a)``, so ``a = 0.74 m`` (1/1.48 = 0.67568),
    within the 0.85 m half-length. Rows 5–6 are ``+0.5`` in Z, so T5 and T6
    push down (+z in NED) for positive thrust; their x positions do not enter
    the 4-DOF B.

    Parameters
    ----------
    f_max, f_min : float
        Thrust limits of every thruster, N (Section V.A: +30 N, −10 N).
    time_constant, deadband : float
        Passed to every :class:`Thruster` (defaults: ideal thrusters).

    Returns
    -------
    tuple of Thruster
        ``(T1, ..., T6)`` in the row order of Eq. (26).
    """
    a = POOL_LATERAL_ARM
    kw = dict(f_max=f_max, f_min=f_min, time_constant=time_constant, deadband=deadband)
    return (
        Thruster("T1", (-0.60, 0.0, -0.20), (1.0, 0.0, 0.0), **kw),
        Thruster("T2", (-0.60, 0.0, 0.20), (1.0, 0.0, 0.0), **kw),
        Thruster("T3", (-a, 0.0, 0.0), (0.0, -1.0, 0.0), **kw),
        Thruster("T4", (a, 0.0, 0.0), (0.0, 1.0, 0.0), **kw),
        Thruster("T5", (0.45, 0.0, 0.0), (0.0, 0.0, 1.0), **kw),
        Thruster("T6", (-0.45, 0.0, 0.0), (0.0, 0.0, 1.0), **kw),
    )


def thrusters_from_model(spec, *, f_max=None, f_min=None, time_constant=None, deadband=None):
    """The :class:`Thruster` set of a model file's ``[[thrusters]]`` (body frame).

    Parameters
    ----------
    spec : :class:`uvms.model.spec.ModelFile` (or a UVMS, whose ``spec`` is used).
    f_max, f_min, time_constant, deadband : optional overrides applied to
        every thruster (a scenario's ``actuation.thrust_max`` etc.).

    Raises :class:`~uvms.errors.ConfigError` if the model has no thrusters.
    """
    spec = getattr(spec, "spec", spec)
    if not spec.thrusters:
        raise ConfigError(
            f"model {spec.name!r} has no [[thrusters]]; add them to the model file to use "
            "thruster allocation"
        )
    from .pwm import thruster_limits

    out = []
    lo, hi = thruster_limits(spec)  # a curve thruster's at the battery voltage
    for t, t_lo, t_hi in zip(spec.thrusters, lo.tolist(), hi.tolist(), strict=True):
        d = np.asarray(t.direction, float)
        d = tuple(float(x) for x in d / np.linalg.norm(d))
        out.append(Thruster(
            t.name, tuple(t.position), d,
            f_max=t_hi if f_max is None else f_max,
            f_min=t_lo if f_min is None else f_min,
            time_constant=t.time_constant if time_constant is None else time_constant,
            deadband=t.deadband if deadband is None else deadband,
        ))  # fmt: skip
    return tuple(out)


# --------------------------------------------------------------------------- allocators


def _check_matrix_and_bounds(B, f_min, f_max, failed):
    B = np.array(B, dtype=float, copy=True)
    if B.ndim != 2 or B.shape[1] == 0:
        raise ShapeError(f"B must be a 2-D (m, n_thr) array, got shape {B.shape}")
    if not np.all(np.isfinite(B)):
        raise ConfigError("B must be finite")
    m, n = B.shape
    lo = np.array(np.broadcast_to(np.asarray(f_min, dtype=float), (n,)), dtype=float)
    hi = np.array(np.broadcast_to(np.asarray(f_max, dtype=float), (n,)), dtype=float)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ConfigError(f"thrust limits must be finite, got f_min={f_min!r}, f_max={f_max!r}")
    if np.any(lo > 0.0) or np.any(hi < 0.0) or np.any(lo >= hi):
        raise PhysicsError(
            f"thrust limits must satisfy f_min <= 0 <= f_max and f_min < f_max for every "
            f"thruster, got f_min={lo.tolist()}, f_max={hi.tolist()}"
        )
    if failed is None:
        mask = np.zeros(n, dtype=bool)
    else:
        mask = np.asarray(failed)
        if mask.shape != (n,) or mask.dtype != bool:
            raise ShapeError(
                f"failed must be a boolean mask of shape ({n},), got {failed!r} "
                f"(dtype {mask.dtype}, shape {mask.shape})"
            )
        mask = mask.copy()
    return B, lo, hi, mask


class _Allocator:
    """Shared construction, validation and batch helpers of the allocators."""

    def __init__(self, thrusters: Sequence[Thruster], *, failed=None, **options):
        thr = tuple(thrusters)
        B = configuration_matrix(thr)
        self._setup(
            B,
            [t.f_min for t in thr],
            [t.f_max for t in thr],
            failed,
            tuple(t.name for t in thr),
            **options,
        )

    @classmethod
    def from_matrix(cls, B, f_min, f_max, *, failed=None, names=None, **kwargs):
        """Build from a configuration matrix instead of thrusters.

        Parameters
        ----------
        B : (m, n_thr) array_like
            Configuration matrix (``τ = B f``).
        f_min, f_max : float or (n_thr,) array_like
            Thrust limits, N; ``f_min ≤ 0 ≤ f_max``, ``f_min < f_max``.
        failed : (n_thr,) bool array_like, optional
            Thrusters stuck at zero.
        names : sequence of str, optional
            Thruster names (default ``T1..Tn``).
        **kwargs
            Further keyword arguments of the allocator (e.g. ``weights``).
        """
        self = cls.__new__(cls)
        n = np.asarray(B).shape[-1] if np.ndim(B) == 2 else 0
        names = tuple(names) if names is not None else tuple(f"T{j + 1}" for j in range(n))
        self._setup(B, f_min, f_max, failed, names, **kwargs)
        return self

    def _setup(self, B, f_min, f_max, failed, names, **kwargs):
        B, lo, hi, mask = _check_matrix_and_bounds(B, f_min, f_max, failed)
        if len(names) != B.shape[1]:
            raise ShapeError(f"names must have {B.shape[1]} entries, got {names!r}")
        self.B = B
        self.f_min = lo
        self.f_max = hi
        self.failed = mask
        self.names = tuple(names)
        # Effective bounds: a failed thruster is pinned to zero.
        self._lo = np.where(mask, 0.0, lo)
        self._hi = np.where(mask, 0.0, hi)
        self._B_healthy = B * (~mask)[None, :]
        for arr in (self.B, self.f_min, self.f_max, self.failed):
            arr.flags.writeable = False
        self._prepare(**kwargs)

    def _prepare(self, **kwargs):  # pragma: no cover - overridden
        raise NotImplementedError

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters ``n_thr``."""
        return self.B.shape[1]

    @property
    def n_wrench(self) -> int:
        """Number of wrench components ``m`` (4 for the pool vehicle)."""
        return self.B.shape[0]

    def _options(self) -> dict:
        return {}

    def with_failed(self, failed) -> _Allocator:
        """A new allocator of the same kind with thrusters ``failed`` stuck at zero.

        Parameters
        ----------
        failed : (n_thr,) bool array_like
            True for each failed thruster. The healthy ones take over the
            command; nothing about this allocator changes.
        """
        return type(self).from_matrix(
            self.B, self.f_min, self.f_max, failed=failed, names=self.names, **self._options()
        )

    def _check_tau(self, tau_v) -> np.ndarray:
        tau = np.asarray(tau_v, dtype=float)
        if tau.shape != (self.B.shape[0],):
            raise ShapeError(
                f"tau_v must have shape ({self.B.shape[0]},) = [X, Y, Z, N], got shape {tau.shape}"
            )
        return tau

    def _check_taus(self, taus) -> np.ndarray:
        arr = np.ascontiguousarray(taus, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != self.B.shape[0]:
            raise ShapeError(
                f"taus must have shape (N, {self.B.shape[0]}), got shape {np.shape(taus)}"
            )
        return arr


class PseudoInverseAllocator(_Allocator):
    """The paper's allocation ``f = clip(B⁺ τ_v)`` (Eq. 24), Moore–Penrose inverse.

    Parameters
    ----------
    thrusters : sequence of Thruster
        Geometry and limits (see :func:`pool_vehicle_thrusters`).
    failed : (n_thr,) bool array_like, optional
        Thrusters stuck at zero. ``B⁺`` is then the pseudo-inverse of ``B``
        with those columns removed, so the healthy thrusters take over.

    Attributes
    ----------
    B : (m, n_thr) ndarray
        Configuration matrix (read-only).
    B_pinv : (n_thr, m) ndarray
        The distribution matrix used, ``B⁺`` of the healthy thrusters; for the
        intact pool vehicle this is ``B1⁺`` of Eq. (26).
    f_min, f_max : (n_thr,) ndarray
        Thrust limits, N.
    failed : (n_thr,) bool ndarray
        Failed-thruster mask.

    Notes
    -----
    For an achievable command whose unconstrained solution is within limits,
    ``B B⁺ τ = τ`` exactly; otherwise clipping changes both the magnitude and
    the direction of the produced wrench (e.g. a pure sway command on the
    pool vehicle also yaws it once T3 saturates backward). About 3 µs per call.
    """

    def _prepare(self):
        P = np.linalg.pinv(self._B_healthy)
        P[self.failed, :] = 0.0
        self.B_pinv = P
        self.B_pinv.flags.writeable = False

    def allocate(self, tau_v) -> tuple[np.ndarray, np.ndarray]:
        """Allocate one command.

        Parameters
        ----------
        tau_v : (m,) array_like
            Commanded wrench ``[X, Y, Z, N]``, body frame, N and N·m.

        Returns
        -------
        f : (n_thr,) ndarray
            Thrusts within ``[f_min, f_max]`` (0 for failed thrusters), N.
        tau_achieved : (m,) ndarray
            ``B f``, the wrench actually produced; ``tau_v − tau_achieved`` is
            the unachievable part.
        """
        tau = self._check_tau(tau_v)
        f = self.B_pinv @ tau
        np.maximum(f, self._lo, out=f)
        np.minimum(f, self._hi, out=f)
        return f, self.B @ f

    def allocate_many(self, taus) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`allocate` over rows of ``taus`` (N, m) -> ((N, n_thr), (N, m))."""
        arr = self._check_taus(taus)
        F = np.clip(arr @ self.B_pinv.T, self._lo, self._hi)
        return F, F @ self.B.T


# Compiled bounded least squares ------------------------------------------------------


@nb.njit(cache=True)
def _bounded_lsq_kernel(A, b, eps, lo, hi, f, tol, maxit):
    """Minimise ‖A f − b‖² + Σ ε_i f_i² subject to lo ≤ f ≤ hi, in place in ``f``.

    Primal active-set method (Nocedal & Wright, *Numerical Optimization*,
    Alg. 16.3, specialised to bounds); ε_i > 0 makes the problem strictly
    convex, so it terminates at the unique minimiser. ``f`` enters as any
    point (it is clipped) and leaves as the minimiser. Each working set's
    subproblem ``min ‖A_F x − (b − A_W f_W)‖² + Σ ε_i x_i²`` is solved by
    Householder QR of ``[A_F; diag(√ε_F)]``, never by forming AᵀA.
    Returns the iteration count (> maxit: stopped at the cap, ``f`` feasible).
    """
    m, n = A.shape
    state = np.zeros(n, dtype=np.int64)  # 0 free, -1 at lower bound, +1 at upper bound
    for i in range(n):
        if f[i] <= lo[i]:
            f[i] = lo[i]
            state[i] = -1
        elif f[i] >= hi[i]:
            f[i] = hi[i]
            state[i] = 1
    idx = np.empty(n, dtype=np.int64)
    M = np.empty((m + n, n))
    y = np.empty(m + n)
    x = np.empty(n)
    res = np.empty(m)
    at_min = False
    it = 0
    while it <= maxit:
        it += 1
        if not at_min:
            nf = 0
            for i in range(n):
                if state[i] == 0:
                    idx[nf] = i
                    nf += 1
            if nf == 0:
                at_min = True
            else:
                rows = m + nf
                for r in range(m):
                    s = b[r]
                    for j in range(n):
                        if state[j] != 0:
                            s -= A[r, j] * f[j]
                    y[r] = s
                    for a in range(nf):
                        M[r, a] = A[r, idx[a]]
                for r in range(nf):
                    y[m + r] = 0.0
                    for a in range(nf):
                        M[m + r, a] = math.sqrt(eps[idx[a]]) if a == r else 0.0
                # Householder QR, applied to y on the fly.
                for a in range(nf):
                    nrm = 0.0
                    for r in range(a, rows):
                        nrm += M[r, a] * M[r, a]
                    nrm = math.sqrt(nrm)
                    alpha = -nrm if M[a, a] >= 0.0 else nrm
                    v0 = M[a, a] - alpha
                    vnorm2 = v0 * v0
                    for r in range(a + 1, rows):
                        vnorm2 += M[r, a] * M[r, a]
                    if vnorm2 > 0.0:
                        M[a, a] = v0
                        for c in range(a + 1, nf):
                            s = 0.0
                            for r in range(a, rows):
                                s += M[r, a] * M[r, c]
                            s = 2.0 * s / vnorm2
                            for r in range(a, rows):
                                M[r, c] -= s * M[r, a]
                        s = 0.0
                        for r in range(a, rows):
                            s += M[r, a] * y[r]
                        s = 2.0 * s / vnorm2
                        for r in range(a, rows):
                            y[r] -= s * M[r, a]
                    M[a, a] = alpha
                for a in range(nf - 1, -1, -1):
                    s = y[a]
                    for c in range(a + 1, nf):
                        s -= M[a, c] * x[c]
                    x[a] = s / M[a, a]
                # Longest feasible step towards the subspace minimiser.
                step = 1.0
                block = -1
                side = 0
                for a in range(nf):
                    i = idx[a]
                    p = x[a] - f[i]
                    if p < 0.0 and x[a] < lo[i]:
                        t = (lo[i] - f[i]) / p
                        if t < step:
                            step, block, side = t, i, -1
                    elif p > 0.0 and x[a] > hi[i]:
                        t = (hi[i] - f[i]) / p
                        if t < step:
                            step, block, side = t, i, 1
                if block < 0:
                    for a in range(nf):
                        f[idx[a]] = x[a]
                    at_min = True
                else:
                    if step < 0.0:
                        step = 0.0
                    for a in range(nf):
                        i = idx[a]
                        f[i] += step * (x[a] - f[i])
                    f[block] = lo[block] if side < 0 else hi[block]
                    state[block] = side
                    continue
        # At the working-set minimiser: release the bound whose multiplier is most wrong.
        for r in range(m):
            s = -b[r]
            for j in range(n):
                s += A[r, j] * f[j]
            res[r] = s
        worst = -1
        wval = tol
        for i in range(n):
            if state[i] == -1 or state[i] == 1:
                g = eps[i] * f[i]
                for r in range(m):
                    g += A[r, i] * res[r]
                v = -g if state[i] == -1 else g
                if v > wval:
                    wval = v
                    worst = i
        if worst < 0:
            break
        state[worst] = 0
        at_min = False
    for i in range(n):
        if f[i] < lo[i]:
            f[i] = lo[i]
        elif f[i] > hi[i]:
            f[i] = hi[i]
    return it


@nb.njit(cache=True)
def _bounded_lsq_one(tau, B, A, w, P, eps, lo, hi, group, tol, maxit):
    # Reduced problem over thruster groups; group[j] = -1 for a failed thruster.
    m, n = B.shape
    ng = A.shape[1]
    bw = np.empty(m)
    for r in range(m):
        bw[r] = w[r] * tau[r]
    g = np.empty(ng)
    scale = 0.0
    for i in range(ng):
        s = 0.0
        c = 0.0
        for r in range(m):
            s += P[i, r] * tau[r]
            c += A[r, i] * bw[r]
        g[i] = s
        if abs(c) > scale:
            scale = abs(c)
    _bounded_lsq_kernel(A, bw, eps, lo, hi, g, tol * (1.0 + scale), maxit)
    f = np.zeros(n)
    for j in range(n):
        if group[j] >= 0:
            f[j] = g[group[j]]
    out = np.empty(m)
    for r in range(m):
        s = 0.0
        for j in range(n):
            s += B[r, j] * f[j]
        out[r] = s
    return f, out


@nb.njit(cache=True)
def _bounded_lsq_many(taus, B, A, w, P, eps, lo, hi, group, tol, maxit):
    N = taus.shape[0]
    m, n = B.shape
    F = np.empty((N, n))
    W = np.empty((N, m))
    for k in range(N):
        f, out = _bounded_lsq_one(taus[k], B, A, w, P, eps, lo, hi, group, tol, maxit)
        F[k] = f
        W[k] = out
    return F, W


class BoundedLSQAllocator(_Allocator):
    """Thrusts within limits whose wrench is closest to the command.

    Solves

    .. math::

        \\min_f \\; \\|W (B f − τ_v)\\|^2 + ε \\|f\\|^2
        \\quad \\text{s.t.} \\quad f_{min} ≤ f ≤ f_{max}

    with a compiled primal active-set method, warm-started at the clipped
    regularised pseudo-inverse solution (usually 0–3 active-set changes).

    Parameters
    ----------
    thrusters : sequence of Thruster
        Geometry and limits.
    failed : (n_thr,) bool array_like, optional
        Thrusters stuck at zero thrust; the others take over.
    weights : (m,) array_like, optional
        Diagonal of ``W``, weighting the wrench error per component
        (default ones: 1 N of force error counts as 1 N·m of moment error).
    regularization : float, default 1e-9
        ``ε`` relative to the mean squared column norm of ``W B``.

    Attributes
    ----------
    groups : tuple of tuple of int
        Healthy thrusters merged into one variable (identical column of B and
        identical limits), e.g. ``((0, 1), (2,), (3,), (4, 5))`` for the pool
        vehicle.

    Notes
    -----
    Tie-break. When several thrust vectors reach the same closest wrench, the
    minimum-norm one is wanted. Identical thrusters are merged before solving
    and share their group's thrust equally — exactly the minimum-norm split —
    so for the pool vehicle (whose only redundancy is the pairs T1/T2 and
    T5/T6) the reduced problem has full rank and the answer is the exact
    bounded least-squares solution, up to a wrench bias of order ε (≈1e-8 N
    here). For other redundant layouts ``ε`` is the tie-break (minimum-norm
    in the limit ε → 0), resolved to about ``1e-16 ‖τ‖ / ε`` N in the
    null-space directions.

    Never loses more wrench than :class:`PseudoInverseAllocator` in the
    ``W``-norm (the clipped pseudo-inverse is one feasible point of the same
    problem), and returns ``B⁺τ`` itself when that is within limits. Tested
    against ``scipy.optimize.lsq_linear(bounds=...)``. About 3 µs per call
    (numba; the first call compiles or loads the cache).
    """

    def _prepare(self, weights=None, regularization: float = 1e-9):
        m, n = self.B.shape
        if weights is None:
            w = np.ones(m)
        else:
            w = np.asarray(weights, dtype=float)
            if w.shape != (m,) or not np.all(np.isfinite(w)) or np.any(w <= 0.0):
                raise ConfigError(f"weights must be {m} positive finite numbers, got {weights!r}")
        if not (isinstance(regularization, int | float) and 0.0 < regularization < 1e-3):
            raise ConfigError(f"regularization must be in (0, 1e-3), got {regularization!r}")
        self.weights = w.copy()
        self.regularization = float(regularization)
        # Identical healthy thrusters (same column and limits) share one variable:
        # their minimum-norm split is the equal split, so the tie-break is exact
        # and the reduced problem loses the rank deficiency they cause.
        groups: dict = {}
        group = np.full(n, -1, dtype=np.int64)
        for j in range(n):
            if self.failed[j]:
                continue
            key = (tuple(np.round(self.B[:, j], 12) + 0.0), self.f_min[j], self.f_max[j])
            group[j] = groups.setdefault(key, len(groups))
        ng = len(groups)
        count = np.bincount(group[group >= 0], minlength=ng).astype(float)
        first = np.array([int(np.flatnonzero(group == g)[0]) for g in range(ng)], dtype=np.int64)
        A = (w[:, None] * self.B[:, first]) * count[None, :] if ng else np.zeros((m, 0))
        eps0 = self.regularization * max(float(np.sum(A * A)) / max(ng, 1), 1e-300)
        eps = eps0 * count  # Σ over a group of (shared thrust)² = count · g²
        # Warm start: the regularised pseudo-inverse (AᵀA + diag ε)⁻¹ Aᵀ W.
        if ng:
            P = np.linalg.solve(A.T @ A + np.diag(eps), A.T * w[None, :])
        else:
            P = np.zeros((0, m))
        self.groups = tuple(tuple(int(j) for j in np.flatnonzero(group == g)) for g in range(ng))
        self._A = np.ascontiguousarray(A)
        self._P = np.ascontiguousarray(P)
        self._eps = np.ascontiguousarray(eps)
        self._glo = np.ascontiguousarray(self.f_min[first]) if ng else np.zeros(0)
        self._ghi = np.ascontiguousarray(self.f_max[first]) if ng else np.zeros(0)
        self._group = group
        self._Bc = np.ascontiguousarray(self.B)
        self._tol = 1e-11
        self._maxit = 10 * max(ng, 1) + 20

    def _options(self) -> dict:
        return {"weights": self.weights, "regularization": self.regularization}

    def allocate(self, tau_v) -> tuple[np.ndarray, np.ndarray]:
        """Allocate one command.

        Parameters
        ----------
        tau_v : (m,) array_like
            Commanded wrench ``[X, Y, Z, N]``, body frame, N and N·m.

        Returns
        -------
        f : (n_thr,) ndarray
            Thrusts within ``[f_min, f_max]`` (0 for failed thrusters), N.
        tau_achieved : (m,) ndarray
            ``B f``; ``tau_v − tau_achieved`` is the unachievable part.
        """
        tau = self._check_tau(tau_v)
        return _bounded_lsq_one(
            tau,
            self._Bc,
            self._A,
            self.weights,
            self._P,
            self._eps,
            self._glo,
            self._ghi,
            self._group,
            self._tol,
            self._maxit,
        )

    def allocate_many(self, taus) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`allocate` over rows of ``taus`` (N, m) -> ((N, n_thr), (N, m)), compiled loop."""
        arr = self._check_taus(taus)
        return _bounded_lsq_many(
            arr,
            self._Bc,
            self._A,
            self.weights,
            self._P,
            self._eps,
            self._glo,
            self._ghi,
            self._group,
            self._tol,
            self._maxit,
        )


def wrench_loss(allocator, taus) -> np.ndarray:
    """Wrench each command loses to the thrust limits, ``‖τ_v − B f‖``.

    Parameters
    ----------
    allocator : PseudoInverseAllocator or BoundedLSQAllocator
        Any object with ``allocate_many``.
    taus : (N, m) array_like
        Commanded wrenches ``[X, Y, Z, N]``, N and N·m.

    Returns
    -------
    loss : (N,) ndarray
        Euclidean norm of the unachievable wrench (N and N·m summed as
        numbers, i.e. unweighted), per command.
    """
    arr = np.asarray(taus, dtype=float)
    _, achieved = allocator.allocate_many(arr)
    return np.linalg.norm(arr - achieved, axis=1)


def compare_allocators(taus, allocators: Mapping[str, object]) -> dict[str, np.ndarray]:
    """:func:`wrench_loss` of several allocation methods on the same commands.

    Parameters
    ----------
    taus : (N, m) array_like
        Commanded wrenches.
    allocators : mapping of str to allocator
        E.g. ``{"pinv+clip": PseudoInverseAllocator(thr),
        "bounded-lsq": BoundedLSQAllocator(thr)}``.

    Returns
    -------
    dict of str to (N,) ndarray
        Loss ``‖τ_v − τ_achieved‖`` per method, same keys and order.
    """
    if not isinstance(allocators, Mapping) or not allocators:
        raise ConfigError(
            f"allocators must be a non-empty mapping name -> allocator, got {allocators!r}"
        )
    return {name: wrench_loss(a, taus) for name, a in allocators.items()}


# --------------------------------------------------------------------------- dynamics


class ThrusterDynamics:
    """First-order thrust lag and deadband of each thruster, at sample time ``T``.

    Per thruster with time constant ``τ_c`` and deadband ``δ``, the command
    ``f_c`` (held over one period) first passes the deadband
    (``f_c ← 0`` if ``|f_c| < δ``, unchanged otherwise), then drives

    .. math::

        τ_c \\dot f + f = f_c .

    The update is exact for the held command: the end-of-period thrust is
    ``f(k+1) = f_c + (f(k) − f_c) e^{−T/τ_c}`` (kept in the state) and the
    value returned is the period average
    ``f̄ = f_c + (f(k) − f_c) (τ_c/T)(1 − e^{−T/τ_c})``, which gives the
    plant the exact impulse when held constant over the period.
    ``τ_c = 0`` passes the command through. Because the response is a convex
    combination of in-limit values, limits enforced by the allocator stay
    enforced.

    Parameters
    ----------
    thrusters : sequence of Thruster
        Source of each ``time_constant`` (s) and ``deadband`` (N).
    T : float
        Sample time, s (> 0).
    """

    def __init__(self, thrusters: Sequence[Thruster], T: float):
        thr = tuple(thrusters)
        if not thr or not all(isinstance(t, Thruster) for t in thr):
            raise ConfigError(
                f"thrusters must be a non-empty sequence of Thruster, got {thrusters!r}"
            )
        if not (isinstance(T, int | float) and math.isfinite(T) and T > 0.0):
            raise PhysicsError(f"T must be a positive finite sample time in s, got {T!r}")
        self.T = float(T)
        self.n = len(thr)
        tc = np.array([t.time_constant for t in thr])
        self.time_constant = tc
        self.deadband = np.array([t.deadband for t in thr])
        with np.errstate(divide="ignore", invalid="ignore"):
            decay = np.where(tc > 0.0, np.exp(-self.T / np.where(tc > 0, tc, 1.0)), 0.0)
            mean = np.where(tc > 0.0, tc / self.T * (1.0 - decay), 0.0)
        self._decay = decay
        self._mean = mean

    def reset(self, f0=None) -> np.ndarray:
        """Fresh state: the current thrust of each thruster, (n_thr,) N (default 0)."""
        if f0 is None:
            return np.zeros(self.n)
        f = np.array(f0, dtype=float)
        if f.shape != (self.n,):
            raise ShapeError(f"f0 must have shape ({self.n},), got shape {f.shape}")
        return f

    def apply(self, state: np.ndarray, f_cmd) -> np.ndarray:
        """Advance one period; return the period-average thrust (n_thr,), N.

        ``state`` (from :meth:`reset`) is updated in place to the thrust at
        the end of the period.
        """
        fc = np.asarray(f_cmd, dtype=float)
        if fc.shape != (self.n,):
            raise ShapeError(f"f_cmd must have shape ({self.n},), got shape {fc.shape}")
        fc = np.where(np.abs(fc) < self.deadband, 0.0, fc)
        diff = state - fc
        out = fc + diff * self._mean
        state[:] = fc + diff * self._decay
        return out
