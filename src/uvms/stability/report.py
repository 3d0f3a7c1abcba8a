r"""Stability of a scenario's loop: the paper's conditions, the exact loop, maps, validation.

:mod:`uvms.stability.linear` analyses one linear DOF. This module applies it
to a built scenario (:class:`uvms.scenarios.loader.RunSetup`):

1. **The paper's conditions, as published**, per DOF: Eq. (22),
   0 < M̄_ii < 2M_ii, with M_ii the plant's diagonal inertia incl. added mass
   at ζ_d(0) and over the reference trajectory (the arm moves, so M_ii does);
   and the roots of the Eq. (14) polynomial.
2. **The exact sampled-data loop** of each DOF (:func:`analyse`). The plant is
   linearised per DOF: inertia M_ii(ζ); damping d = d_lin + 2 d_q |v₀|, the
   linear damping plus the quadratic damping (vehicle |ν|ν terms and
   strip-theory link drag) linearised at the stated speed v₀ (``speed``;
   default 0, regulation, the least damping the DOF ever has). The ZOH plant
   and each law (dtde, tdc, tde) give ρ(A_cl), the margins by which M̄, K_P
   or K_D can be scaled before ρ = 1, and the damping each law needs.
   A coupled loop of all DOFs with the full M(ζ) is computed beside it
   (:func:`uvms.stability.linear.coupled_closed_loop_matrix`).
3. **Maps** of ρ over (M̄/M_ii, T) and (K_P, K_D) for a chosen DOF
   (:func:`plot_maps`).
4. **Validation** is in :mod:`uvms.stability.validation`: the full
   nonlinear 9-DOF simulation at points on both sides of every predicted
   boundary.

**Damping extraction.** With no current, the plant's generalized force
splits into an even part in ξ (Coriolis and centripetal, rigid and added
mass) and an odd part, −D(ζ,ξ)ξ. Moving DOF i alone at speed s, every body
point's velocity scales with s, so the odd part is exactly
−(d_lin s + d_q |s| s): two speeds give d_lin and d_q
(:func:`dof_damping`).

**Gains of the three laws.** The scenario fixes one law's gains; the other
two are compared at the *same* M̄ and the same desired error dynamics.
Eq. (11) is, for one DOF,
τ(k) = τ(k−1) + M̄[((1 + K_D)/T) ė + (K_P/T) e]; the tdc law is the same
bracket minus the measured acceleration (v(k) − v(k−1))/T. So
K_P,tdc = K_P/T (1/s²) and K_D,tdc = (1 + K_D)/T (1/s) make tdc exactly
Eq. (11) plus acceleration feedback (:func:`law_gains`). tde is tdc with
the acceleration low-pass filtered at f_c.

Units: SI; x, y are analysed along the body axes (surge, sway), which are
x, y at ψ = 0; with equal gains on x and y, as in the paper, the law does
not depend on the heading.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from . import linear as sa

__all__ = [
    "DEFAULT_FC",
    "DOFStability",
    "LawGains",
    "LawStability",
    "PIEquivalent",
    "PlantLinearisation",
    "StabilityReport",
    "analyse",
    "analyse_scenario",
    "dof_damping",
    "format_summary",
    "law_gains",
    "linearise_plant",
    "plot_maps",
]

LAWS = sa.LAWS

#: tde's acceleration-filter cutoff when the scenario does not set one, Hz.
DEFAULT_FC = 50.0

#: Speeds (m/s or rad/s) at which the odd part of the force is sampled to
#: separate linear from quadratic damping; any two distinct values are exact.
_PROBE_SPEEDS = (0.1, 0.2)

_GAIN_UNITS = {"dtde": ("1/s", "–"), "tdc": ("1/s²", "1/s"), "tde": ("1/s²", "1/s")}


def _law_kw(law: str, f_c) -> dict:
    return {"f_c": float(f_c)} if law == "tde" else {}


# --------------------------------------------------------------------------- gains


@dataclass(frozen=True)
class LawGains:
    """Per-DOF gains of one law, in that law's units.

    Attributes
    ----------
    law : {"dtde", "tdc", "tde"}
    T : float
        Sample time, s.
    Mbar : (n,) ndarray
        M̄ (not M̄'), kg (kg·m²); for dtde M̄' = M̄/T.
    K_P, K_D : (n,) ndarray
        dtde: 1/s and dimensionless; tdc/tde: 1/s² and 1/s.
    f_c : (n,) ndarray
        tde's acceleration-filter cutoff, Hz (``inf`` for the others).
    controlled : (n,) ndarray of bool
    source : str
        ``"scenario"`` or how the gains were mapped from it.
    """

    law: str
    T: float
    Mbar: np.ndarray
    K_P: np.ndarray
    K_D: np.ndarray
    f_c: np.ndarray
    controlled: np.ndarray
    source: str

    def kw(self, i: int) -> dict:
        """Keyword arguments of DOF ``i`` for :mod:`uvms.stability.linear` functions."""
        return dict(
            Mbar=float(self.Mbar[i]),
            K_P=float(self.K_P[i]),
            K_D=float(self.K_D[i]),
            T=self.T,
            **_law_kw(self.law, self.f_c[i]),
        )

    def to_dict(self) -> dict:
        out = {
            "T_s": self.T,
            "Mbar": self.Mbar.tolist(),
            "K_P": self.K_P.tolist(),
            "K_D": self.K_D.tolist(),
            "units": {"K_P": _GAIN_UNITS[self.law][0], "K_D": _GAIN_UNITS[self.law][1]},
            "source": self.source,
        }
        if self.law == "dtde":
            out["Mbar_prime"] = (self.Mbar / self.T).tolist()
        if self.law == "tde":
            out["f_c_hz"] = self.f_c.tolist()
        return out


def law_gains(controller, *, f_c: float | None = None, n: int = 9) -> dict[str, LawGains]:
    """Gains of dtde, tdc and tde from a scenario's ``[controller]`` table.

    The scenario's own law keeps its gains; the other two get the same M̄ and
    the mapping K_P,tdc = K_P/T, K_D,tdc = (1 + K_D)/T (module docstring),
    under which tdc is Eq. (11) plus acceleration feedback.

    Parameters
    ----------
    controller : a validated controller config with ``kind`` in
        {"dtde", "tdc", "tde"} (``Mbar_prime`` for dtde, ``Mbar`` otherwise,
        and ``T``, ``K_P``, ``K_D``, ``controlled``).
    f_c : float, optional
        tde's cutoff, Hz; default the scenario's ``accel_cutoff_hz`` for a
        tde scenario, else :data:`DEFAULT_FC`.
    n : int
        Number of DOFs.

    Returns
    -------
    dict
        ``{"dtde": LawGains, "tdc": LawGains, "tde": LawGains}``.
    """
    kind = getattr(controller, "kind", None)
    if kind not in LAWS:
        raise ConfigError(f"stability analysis covers controller kinds {list(LAWS)}; got {kind!r}")
    T = float(controller.T)
    ctrl = np.ones(n, bool) if controller.controlled is None else np.array(controller.controlled)
    K_P = np.asarray(controller.K_P, float)
    K_D = np.asarray(controller.K_D, float)
    if kind == "dtde":
        Mbar = np.asarray(controller.Mbar_prime, float) * T
        dt = (K_P, K_D)
        cl = (K_P / T, (1.0 + K_D) / T)
    else:
        Mbar = np.asarray(controller.Mbar, float)
        cl = (K_P, K_D)
        dt = (K_P * T, K_D * T - 1.0)
    if f_c is not None:
        fc = np.full(n, sa._positive("f_c", f_c))
    elif kind == "tde":
        fc = np.asarray(controller.accel_cutoff_hz, float)
    else:
        fc = np.full(n, DEFAULT_FC)
    inf = np.full(n, math.inf)
    mapped = {
        "dtde": "mapped: K_P = T·K_P,tdc, K_D = T·K_D,tdc − 1, same M̄",
        "tdc": "mapped from Eq. (11): K_P,tdc = K_P/T, K_D,tdc = (1 + K_D)/T, same M̄",
        "tde": "as tdc, acceleration filtered at f_c",
    }
    out = {}
    for law in LAWS:
        kp, kd = dt if law == "dtde" else cl
        src = "scenario" if law == kind else mapped[law]
        if law == "tde" and kind == "tdc":
            src = "the scenario's tdc gains, acceleration filtered at f_c"
        if law == "tdc" and kind == "tde":
            src = "the scenario's tde gains without the filter"
        arrays = [a.copy() for a in (Mbar, kp, kd, fc if law == "tde" else inf, ctrl)]
        for a in arrays:
            a.setflags(write=False)
        out[law] = LawGains(law, T, *arrays, source=src)
    return out


# --------------------------------------------------------------------------- plant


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
    duration = sa._positive("duration", duration)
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


# --------------------------------------------------------------------------- per-DOF analysis


@dataclass(frozen=True)
class LawStability:
    """One law's exact sampled loop for one DOF.

    Attributes
    ----------
    rho : float
        ρ(A_cl) at ζ_d(0), damping at the stated speed.
    rate : float
        ln(ρ)/T, 1/s: the slowest mode's growth (> 0) or decay (< 0) rate.
    rho_trajectory_max : float
        Largest ρ over the reference samples (frozen-time: M_ii(t), d(t)).
    margins : :class:`uvms.stability.linear.Margins` or None
        Scale factors on M̄, K_P, K_D before ρ = 1 (None if not computed).
    d_needed : float
        Smallest damping with ρ < 1, everything else fixed (controller
        units; NaN if not computed).
    """

    rho: float
    rate: float
    rho_trajectory_max: float
    margins: sa.Margins | None
    d_needed: float


@dataclass(frozen=True)
class PIEquivalent:
    """The published law as a continuous PI loop on position (docs/paper-reading.md), checked.

    Attributes
    ----------
    Kp_eq, Ki_eq : float
        :func:`uvms.stability.linear.equivalent_pi_gains`, N/m and N/(m·s)
        (N·m/rad, N·m/(rad·s)).
    d_needed : float
        Routh–Hurwitz bound m K_P/(1 + K_D).
    poles_exact : (3,) complex ndarray
        ln(eig A_cl)/T of the exact dtde loop, 1/s.
    poles_pi : (3,) complex ndarray
        Roots of m s³ + d s² + K_p,eq s + K_i,eq, 1/s, matched to ``poles_exact``.
    pole_error : float
        max |Δs| / max |s|: how well the PI model describes the loop.
    poles_eq13 : (2,) complex ndarray
        Roots of s² + ((1 + K_D)/T) s + K_P/T: the error dynamics that
        Eq. (13) intends, for contrast.
    """

    Kp_eq: float
    Ki_eq: float
    d_needed: float
    poles_exact: np.ndarray
    poles_pi: np.ndarray
    pole_error: float
    poles_eq13: np.ndarray

    @property
    def oscillatory(self) -> tuple[float, float] | None:
        """(ω_n in rad/s, damping ratio ζ) of the complex pole pair, if any."""
        cx = self.poles_exact[np.abs(self.poles_exact.imag) > 1e-12]
        if cx.size == 0:
            return None
        s = cx[np.argmax(cx.imag)]
        wn = abs(s)
        return float(wn), float(-s.real / wn)


def _pi_equivalent(m, d, gains: LawGains, i) -> PIEquivalent:
    T, Mbar = gains.T, gains.Mbar[i]
    K_P, K_D = gains.K_P[i], gains.K_D[i]
    kp, ki = (float(x) for x in sa.equivalent_pi_gains(Mbar / T, K_P, K_D, T))
    A = sa.closed_loop_matrix("dtde", m, d, Mbar=Mbar, K_P=K_P, K_D=K_D, T=T)
    exact = np.log(np.linalg.eigvals(A).astype(complex)) / T
    pi = np.roots([m, d, kp, ki]).astype(complex)
    best = None
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        err = np.max(np.abs(exact - pi[list(perm)]))
        if best is None or err < best[0]:
            best = (err, pi[list(perm)])
    order = np.argsort(exact.real)
    eq13 = np.roots([1.0, (1.0 + K_D) / T, K_P / T]).astype(complex)
    return PIEquivalent(
        Kp_eq=kp,
        Ki_eq=ki,
        d_needed=float(sa.pi_damping_bound(m, K_P, K_D)),
        poles_exact=exact[order],
        poles_pi=best[1][order],
        pole_error=float(best[0] / max(np.max(np.abs(pi)), 1e-300)),
        poles_eq13=eq13,
    )


@dataclass(frozen=True)
class DOFStability:
    """Everything :func:`analyse` reports for one DOF.

    Attributes
    ----------
    name, unit : str
    controlled : bool
        Uncontrolled DOFs (τ_i = 0) have no loop: ``laws`` is empty.
    M_ii, M_ii_min, M_ii_max : float
        At ζ_d(0), and the range over the reference (controller units).
    M_eff : float
        1/(M⁻¹)_ii at ζ_d(0): the inertia DOF i has when the other DOFs
        move freely, which it does within one sample when their M̄ ≪ M. It
        sets the coupled loop's M̄ flip (M̄(1 + K_D) ≈ 4 M_eff for dtde).
    Mbar_prime, Mbar : float
        The dtde gain M̄' (kg/s) and M̄ = T·M̄' (kg).
    eq22_ok : bool
        Eq. (22) at ζ_d(0).
    eq22_ok_trajectory : bool
        Eq. (22) at every reference sample.
    eq14_roots : (2,) complex ndarray
        Roots of Eq. (14), by decreasing modulus.
    eq14_ok : bool
        Both roots inside the unit circle (the paper's "proper selection of
        K_P and K_D").
    d_linear, d_quadratic, speed, d : float
        Damping: linear, quadratic coefficient, linearisation speed, and
        the damping used, d_lin + 2 d_q |speed|.
    laws : dict of str to LawStability
    pi : PIEquivalent or None
    """

    name: str
    unit: str
    controlled: bool
    M_ii: float
    M_ii_min: float
    M_ii_max: float
    M_eff: float
    Mbar_prime: float
    Mbar: float
    eq22_ok: bool
    eq22_ok_trajectory: bool
    eq14_roots: np.ndarray
    eq14_ok: bool
    d_linear: float
    d_quadratic: float
    speed: float
    d: float
    laws: dict[str, LawStability] = field(default_factory=dict)
    pi: PIEquivalent | None = None

    @property
    def rotational(self) -> bool:
        return self.unit == "rad"


@dataclass(frozen=True)
class StabilityReport:
    """The stability analysis of one scenario (:func:`analyse`).

    Attributes
    ----------
    scenario : the validated :class:`uvms.scenarios.schema.Scenario`
    kind : str
        The scenario's controller kind.
    gains : dict of str to LawGains
    plant : PlantLinearisation
    dofs : tuple of DOFStability
    coupled_rho : dict of str to float
        ρ of the coupled loop of all DOFs (full M(ζ_d(0)), linear damping,
        at rest) per law.
    coupled_rho_trajectory_max : dict of str to float
        Its largest value over the reference samples.
    notes : tuple of str
    """

    scenario: object
    kind: str
    gains: dict[str, LawGains]
    plant: PlantLinearisation
    dofs: tuple[DOFStability, ...]
    coupled_rho: dict[str, float]
    coupled_rho_trajectory_max: dict[str, float]
    notes: tuple[str, ...] = ()

    @property
    def T(self) -> float:
        return self.gains["dtde"].T

    @property
    def dof_names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.dofs)

    def dof(self, name: str) -> DOFStability:
        """The entry of DOF ``name``."""
        for d in self.dofs:
            if d.name == name:
                return d
        raise ConfigError(f"unknown DOF {name!r}; valid: {list(self.dof_names)}")

    def to_dict(self) -> dict:
        """JSON-ready content of ``stability.json`` (``null`` for ∞/NaN)."""
        return _clean(
            {
                "scenario": self.scenario.name,
                "controller_kind": self.kind,
                "T_s": self.T,
                "laws": {law: g.to_dict() for law, g in self.gains.items()},
                "linearisation": {
                    "posture": "zeta_d(0)",
                    "speed_rule": "d = d_linear + 2 d_quadratic |speed|",
                    "trajectory_samples": int(self.plant.t.size),
                    "trajectory_span_s": [float(self.plant.t[0]), float(self.plant.t[-1])],
                    "input_gain": self.plant.input_gain.tolist(),
                },
                "dofs": [_dof_dict(d) for d in self.dofs],
                "coupled": {
                    "spectral_radius": self.coupled_rho,
                    "spectral_radius_trajectory_max": self.coupled_rho_trajectory_max,
                    "model": "all DOFs, full M(zeta), linear damping, at rest",
                },
                "notes": list(self.notes),
            }
        )


def _margins_dict(mg: sa.Margins | None) -> dict | None:
    if mg is None:
        return None
    return {
        k: {"down": getattr(mg, k)[0], "up": getattr(mg, k)[1]} for k in ("Mbar", "K_P", "K_D")
    } | {"span": mg.span}


def _cplx(z) -> list:
    return [[float(np.real(x)), float(np.imag(x))] for x in np.atleast_1d(z)]


def _dof_dict(d: DOFStability) -> dict:
    out = {
        "name": d.name,
        "unit": d.unit,
        "controlled": d.controlled,
        "M_ii": d.M_ii,
        "M_ii_range": [d.M_ii_min, d.M_ii_max],
        "M_eff": d.M_eff,
        "Mbar_prime_ii": d.Mbar_prime,
        "Mbar_ii": d.Mbar,
        "Mbar_over_M": d.Mbar / d.M_ii,
        "eq22_ok": d.eq22_ok,
        "eq22_ok_trajectory": d.eq22_ok_trajectory,
        "eq14_roots": _cplx(d.eq14_roots),
        "eq14_max_modulus": float(np.max(np.abs(d.eq14_roots))),
        "eq14_ok": d.eq14_ok,
        "damping": {
            "linear": d.d_linear,
            "quadratic": d.d_quadratic,
            "speed": d.speed,
            "used": d.d,
        },
        "spectral_radius": {law: r.rho for law, r in d.laws.items()} or None,
        "spectral_radius_trajectory_max": {law: r.rho_trajectory_max for law, r in d.laws.items()}
        or None,
        "rate_per_s": {law: r.rate for law, r in d.laws.items()} or None,
        "margins": {law: _margins_dict(r.margins) for law, r in d.laws.items()} or None,
        "damping_needed": {law: r.d_needed for law, r in d.laws.items()} or None,
    }
    if d.pi is not None:
        osc = d.pi.oscillatory
        out["pi_equivalent"] = {
            "Kp_eq": d.pi.Kp_eq,
            "Ki_eq": d.pi.Ki_eq,
            "damping_needed": d.pi.d_needed,
            "poles_exact": _cplx(d.pi.poles_exact),
            "poles_pi": _cplx(d.pi.poles_pi),
            "pole_rel_error": d.pi.pole_error,
            "poles_eq13_intended": _cplx(d.pi.poles_eq13),
            "omega_n": None if osc is None else osc[0],
            "damping_ratio": None if osc is None else osc[1],
        }
    return out


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    return obj


def _input_gain(scenario, n: int):
    """Generalized force per command unit: 1, or N·m/V for voltage-driven joints."""
    act = getattr(scenario, "actuation", None)
    if act is None or getattr(act, "kind", "direct") == "direct":
        return None, ()
    try:
        from ..scenarios.loader import build_actuation

        _, drives = build_actuation(act, scenario.controller.T)
        g = np.concatenate([np.ones(n - 5), np.asarray(drives.stall_torque_per_volt, float)])
        note = (
            f"actuation kind {act.kind!r}: joint commands are volts; inertia and damping are "
            "divided by the drives' N·m per V. Allocation, saturation, filtering and sensing "
            "are not in the linear model."
        )
        return g, (note,)
    except Exception as exc:  # a changing actuation API must not stop the analysis
        return None, (f"actuation kind {act.kind!r} not modelled ({exc}); analysed in plant units",)


def analyse(
    setup,
    *,
    speed="zero",
    f_c: float | None = None,
    samples: int = 41,
    span: float = 1e6,
    margins: bool = True,
) -> StabilityReport:
    """The per-DOF stability report of a built scenario.

    Parameters
    ----------
    setup : :class:`uvms.scenarios.loader.RunSetup`
        Its controller kind must be dtde, tdc or tde.
    speed : "zero", "peak", float or (n,)
        Linearisation speed of the quadratic damping for the nominal analysis
        (:func:`linearise_plant`); default ``"zero"``.
    f_c : float, optional
        tde's cutoff, Hz (:func:`law_gains`).
    samples : int
        Reference samples for the ranges over the trajectory.
    span : float
        Largest scale factor searched by the margins.
    margins : bool
        Compute the margins and the needed damping (most of the run time;
        about 10⁴ closed-loop eigenvalue problems).


    Returns
    -------
    StabilityReport
    """
    scenario = setup.scenario
    gains = law_gains(scenario.controller, f_c=f_c, n=setup.plant.dof)
    g, notes = _input_gain(scenario, setup.plant.dof)
    lin = linearise_plant(
        setup.plant,
        setup.reference,
        duration=scenario.simulation.duration,
        samples=samples,
        speed=speed,
        input_gain=g,
    )
    if np.any(np.asarray(scenario.plant.current) != 0.0):
        notes += ("a non-zero current makes the damping extraction approximate",)
    dt = gains["dtde"]
    T = dt.T
    Mii, Mtraj, dtraj = lin.M_ii, lin.M_ii_traj, lin.d_traj
    roots = sa.eq14_roots(dt.K_P, dt.K_D, T)
    m_eff = 1.0 / np.diag(np.linalg.inv(lin.M))
    dofs = []
    for i, name in enumerate(lin.dof_names):
        ctrl = bool(dt.controlled[i])
        m, d = float(Mii[i]), float(lin.d[i])
        laws: dict[str, LawStability] = {}
        pi = None
        if ctrl:
            for law in LAWS:
                lg = gains[law]
                kw = lg.kw(i)
                rho = sa.spectral_radius(law, m, d, **kw)
                rho_t = max(
                    sa.spectral_radius(law, float(Mtraj[j, i]), float(dtraj[j, i]), **kw)
                    for j in range(lin.t.size)
                )
                laws[law] = LawStability(
                    rho=rho,
                    rate=math.log(rho) / T if rho > 0 else -math.inf,
                    rho_trajectory_max=rho_t,
                    margins=(
                        sa.margin(law, m, d, span=span, per_decade=4, rtol=1e-5, **kw)
                        if margins
                        else None
                    ),
                    d_needed=(
                        sa.min_damping(law, m, per_decade=4, rtol=1e-7, **kw)
                        if margins
                        else math.nan
                    ),
                )
            pi = _pi_equivalent(m, d, dt, i)
        dofs.append(
            DOFStability(
                name=name,
                unit=lin.dof_units[i],
                controlled=ctrl,
                M_ii=m,
                M_ii_min=float(Mtraj[:, i].min()),
                M_ii_max=float(Mtraj[:, i].max()),
                M_eff=float(m_eff[i]),
                Mbar_prime=float(dt.Mbar[i] / T),
                Mbar=float(dt.Mbar[i]),
                eq22_ok=bool(sa.eq22_ok(dt.Mbar[i], m)),
                eq22_ok_trajectory=bool(np.all(sa.eq22_ok(dt.Mbar[i], Mtraj[:, i]))),
                eq14_roots=roots[i].copy(),
                eq14_ok=bool(np.max(np.abs(roots[i])) < 1.0),
                d_linear=float(lin.d_linear[i]),
                d_quadratic=float(lin.d_quadratic[i]),
                speed=float(lin.speed[i]),
                d=d,
                laws=laws,
                pi=pi,
            )
        )
    coupled, coupled_t = {}, {}
    for law in LAWS:
        rhos = [
            _coupled_rho(law, gains[law], lin.M_traj[j], lin.d_linear) for j in range(lin.t.size)
        ]
        coupled[law] = rhos[0]
        coupled_t[law] = max(rhos)
    return StabilityReport(
        scenario=scenario,
        kind=scenario.controller.kind,
        gains=gains,
        plant=lin,
        dofs=tuple(dofs),
        coupled_rho=coupled,
        coupled_rho_trajectory_max=coupled_t,
        notes=tuple(notes),
    )


def _coupled_rho(law, lg: LawGains, M, d, *, Mbar=None, K_P=None, K_D=None, T=None) -> float:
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
    return sa.coupled_spectral_radius(
        law,
        0.5 * (M + M.T),
        np.asarray(d, float)[c],
        Mbar=np.asarray(Mbar)[c],
        K_P=np.asarray(K_P)[c],
        K_D=np.asarray(K_D)[c],
        T=T,
        **kw,
    )


def analyse_scenario(
    name_or_path: str, overrides: list[str] | None = None, **kw
) -> StabilityReport:
    """Load, build and :func:`analyse` a scenario (built-in name or TOML path)."""
    from ..scenarios.loader import build, load_scenario

    scenario = load_scenario(name_or_path, overrides)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Eq. (22) warnings: the report states them
        setup = build(scenario)
    return analyse(setup, **kw)


# --------------------------------------------------------------------------- summary


def _fmt(x: float, spec: str = ".3g") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if math.isinf(x):
        return "∞"
    return format(x, spec)


def format_summary(report: StabilityReport, validation=None) -> str:
    """A readable plain-text summary: the paper's conditions, ρ, margins, damping.

    ``validation`` (a :class:`uvms.stability.validation.Validation`)
    appends its table.
    """
    T = report.T
    L = []
    L.append(
        f"stability of {report.scenario.name!r} ({report.kind} controller), T = {T:g} s; "
        f"per DOF at zeta_d(0), M_ii range over the reference (0–{report.plant.t[-1]:g} s)"
    )
    lin = ", ".join(d.name for d in report.dofs if d.unit != "rad")  # the plant's own DOF names
    ang = ", ".join(d.name for d in report.dofs if d.unit == "rad")
    L.append(
        f"units: M in kg ({lin}) or kg·m² ({ang}); M̄' in kg/s or kg·m²/s; d in N·s/m or N·m·s/rad"
    )
    L.append("")
    L.append(
        "The paper's conditions, as published (Eq. 22 with M_ii incl. added mass; Eq. 14 roots):"
    )
    L.append(
        f"{'DOF':>4} {'M_ii':>9} {'M_ii range':>22} {'M_eff':>9} {'Mbar_prime':>10} {'Mbar/M':>9} "
        f"{'Eq22':>5} {'Eq22 traj':>9} {'Eq14 roots':>22} {'Eq14':>5}"
    )
    for d in report.dofs:
        r = d.eq14_roots
        rs = ", ".join(_fmt(float(z.real), ".4g") if abs(z.imag) < 1e-12 else f"{z:.3g}" for z in r)
        L.append(
            f"{d.name:>4} {d.M_ii:>9.4g} {f'[{d.M_ii_min:.4g}, {d.M_ii_max:.4g}]':>22} "
            f"{d.M_eff:>9.4g} "
            f"{d.Mbar_prime:>10.4g} {d.Mbar / d.M_ii:>9.2e} {_ok(d.eq22_ok):>5} "
            f"{_ok(d.eq22_ok_trajectory):>9} {rs:>22} {_ok(d.eq14_ok):>5}"
        )
    L.append("")
    L.append(
        "The exact sampled-data loop (ZOH plant, each law), spectral radius rho at zeta_d(0) "
        "and its max over the reference; rho < 1 is stable:"
    )
    L.append(
        f"{'DOF':>4} {'d used':>8} "
        + " ".join(f"{'rho ' + law:>11} {'max traj':>10}" for law in LAWS)
        + f" {'decay (dtde)':>13}"
    )
    for d in report.dofs:
        if not d.controlled:
            L.append(f"{d.name:>4} (not controlled)")
            continue
        row = f"{d.name:>4} {d.d:>8.4g} "
        row += " ".join(
            f"{d.laws[law].rho:>11.8f} {d.laws[law].rho_trajectory_max:>10.7f}" for law in LAWS
        )
        rate = d.laws["dtde"].rate
        row += f" {('%.3g s' % (-1.0 / rate)) if rate < 0 else 'grows':>13}"
        L.append(row)
    cr = report.coupled_rho
    L.append(
        "coupled loop of all DOFs (full M, at rest): rho = "
        + ", ".join(f"{law} {cr[law]:.8f}" for law in LAWS)
        + "; max over the reference: "
        + ", ".join(f"{law} {report.coupled_rho_trajectory_max[law]:.8f}" for law in LAWS)
    )
    L.append("")
    L.append(
        "Margins (factor by which one parameter can be divided / multiplied before rho = 1) "
        "and damping:"
    )
    L.append(
        f"{'DOF':>4} {'law':>5} {'Mbar ÷':>8} {'Mbar ×':>9} {'K_P ÷':>8} {'K_P ×':>8} "
        f"{'K_D ÷':>8} {'K_D ×':>8} {'d needed':>10} {'d actual':>9} {'d ratio':>8}"
    )
    for d in report.dofs:
        if not d.controlled:
            continue
        for law in LAWS:
            r = d.laws[law]
            nan2 = (math.nan, math.nan)
            mg = r.margins or sa.Margins(math.nan, nan2, nan2, nan2, math.nan)
            ratio = d.d / r.d_needed if r.d_needed > 0 else math.inf
            if math.isnan(r.d_needed):
                ratio = math.nan
            L.append(
                f"{d.name if law == 'dtde' else '':>4} {law:>5} {_fmt(mg.Mbar[0]):>8} "
                f"{_fmt(mg.Mbar[1]):>9} {_fmt(mg.K_P[0]):>8} {_fmt(mg.K_P[1]):>8} "
                f"{_fmt(mg.K_D[0]):>8} {_fmt(mg.K_D[1]):>8} {_fmt(r.d_needed, '.4g'):>10} "
                f"{d.d:>9.4g} {_fmt(ratio):>8}"
            )
    L.append("")
    L.append(
        "Eq. (11) as a PI loop on position: Kp_eq = M̄'(1+K_D)/T, Ki_eq = M̄'K_P/T; "
        "needs d > m K_P/(1+K_D):"
    )
    L.append(
        f"{'DOF':>4} {'Kp_eq':>10} {'Ki_eq':>10} {'omega_n':>9} {'zeta':>9} "
        f"{'PI pole err':>11} {'Eq.13 intended poles (1/s)':>28}"
    )
    for d in report.dofs:
        if d.pi is None:
            continue
        osc = d.pi.oscillatory
        p13 = ", ".join(_fmt(float(z.real), ".3g") for z in d.pi.poles_eq13)
        L.append(
            f"{d.name:>4} {d.pi.Kp_eq:>10.4g} {d.pi.Ki_eq:>10.4g} "
            f"{_fmt(osc[0] if osc else math.nan):>9} {_fmt(osc[1] if osc else math.nan):>9} "
            f"{d.pi.pole_error:>11.1e} {p13:>28}"
        )
    for note in report.notes:
        L.append(f"note: {note}")
    if validation is not None and validation.runs:
        L.append("")
        L.append(validation.summary())
    return "\n".join(L)


def _ok(b: bool) -> str:
    return "ok" if b else "NO"


# --------------------------------------------------------------------------- maps


def _map_axes(report: StabilityReport, law: str, i: int, resolution: float = 1.0):
    lg = report.gains[law]
    m = report.plant.M_ii[i]
    r0 = lg.Mbar[i] / m
    T0 = lg.T
    lo = min(r0, 1e-3) if r0 > 0 else 1e-6

    def n(k: int) -> int:
        return max(4, round(k * resolution))

    ratios = np.logspace(math.log10(lo) - 1.0, math.log10(30.0), n(90))
    Ts = np.logspace(math.log10(T0) - 1.5, math.log10(T0) + 1.5, n(61))
    kp0 = abs(lg.K_P[i]) or 1.0
    kd0 = abs(lg.K_D[i]) or 1.0
    K_Ps = np.logspace(math.log10(kp0) - 3.0, math.log10(kp0) + 3.0, n(81))
    K_Ds = np.logspace(math.log10(kd0) - 3.0, math.log10(kd0) + 3.0, n(81))
    return ratios, Ts, K_Ps, K_Ds


def plot_maps(
    report: StabilityReport,
    dof: str,
    out_dir: str | Path,
    *,
    laws: Sequence[str] = LAWS,
    validation=None,
    dpi: int = 120,
    resolution: float = 1.0,
) -> list[Path]:
    """Write ρ maps of one DOF for each law: over (M̄/M_ii, T) and over (K_P, K_D).

    Filled contours of ρ (bold: ρ = 1), the operating point (star), the
    Eq. (22) boundary M̄ = 2M_ii (first map), for dtde the Eq. (14) boundary
    and the damping bound d = M_ii K_P/(1 + K_D) (second map), and the
    validation points of ``validation`` (circle: simulation bounded, cross:
    divergent; red edge: disagrees with ρ). M̄ is held physical on the first
    map (for dtde M̄' = M̄/T changes with T); other gains are fixed.

    Parameters
    ----------
    report : StabilityReport
    dof : str
        The DOF to map.
    out_dir : str or Path
        Created if missing; files are written atomically.
    laws : sequence of str
    validation : :class:`uvms.stability.validation.Validation`, optional
        Its runs on ``dof`` are drawn on the maps.
    dpi : int
    resolution : float
        Grid density factor (1: 90×61 and 81×81 points).

    Returns
    -------
    list of Path
        ``stability-<law>-<dof>-mbar-T.png`` and ``stability-<law>-<dof>-gains.png``.
    """
    from matplotlib.figure import Figure

    from ..io import atomic_savefig

    i = report.dof_names.index(report.dof(dof).name)
    dd = report.dofs[i]
    if not dd.controlled:
        raise ConfigError(f"DOF {dof!r} is not controlled in this scenario; choose another")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    m, d = dd.M_ii, dd.d
    mu, du = ("kg·m²", "N·m·s/rad") if dd.rotational else ("kg", "N·s/m")
    paths = []
    for law in laws:
        lg = report.gains[law]
        kw = lg.kw(i)
        T0, Mb0, KP0, KD0 = kw.pop("T"), kw.pop("Mbar"), kw.pop("K_P"), kw.pop("K_D")
        ratios, Ts, K_Ps, K_Ds = _map_axes(report, law, i, resolution)
        kp_u, kd_u = _GAIN_UNITS[law]
        extra = f", f_c = {lg.f_c[i]:g} Hz" if law == "tde" else ""
        head = f"{law} law, DOF {dd.name}: M_ii = {m:.4g} {mu}, d = {d:.4g} {du}{extra}"
        pts = []
        if validation is not None:
            pts = [
                r
                for r in (*validation.runs, *validation.coupling_runs)
                if r.point.law == law and r.point.dof == dd.name
            ]

        rho = sa.spectral_radius_map(law, m, d, ratios, Ts, K_P=KP0, K_D=KD0, **kw)
        fig = Figure(figsize=(7.8, 5.6), layout="constrained")
        ax = fig.add_subplot()
        sa._draw_rho(fig, ax, ratios, Ts, rho.T)
        ax.axvline(2.0, color="tab:orange", ls="--", lw=1.8, label="Eq. (22) boundary M̄ = 2M_ii")
        op = (
            f"operating point (M̄' = {Mb0 / T0:.4g} {mu}/s)"
            if law == "dtde"
            else f"operating point (M̄ = {Mb0:.4g} {mu})"
        )
        _overlay(ax, [r for r in pts if r.point.family == "mbar_T"], lambda p: (p.ratio, p.T))
        _star(ax, Mb0 / m, T0, op)
        ax.set_xlabel("M̄ / M_ii  (–)")
        ax.set_ylabel("sample time T  (s)")
        kd_v = f"{KD0:.4g}" if law == "dtde" else f"{KD0:.4g} {kd_u}"
        ax.set_title(
            f"{head}\nK_P = {KP0:.4g} {kp_u}, K_D = {kd_v}; M̄ fixed as T varies", fontsize=9
        )
        ax.legend(loc="lower left", fontsize=7.5, framealpha=0.9)
        p1 = out_dir / f"stability-{law}-{dd.name}-mbar-T.png"
        atomic_savefig(fig, p1, dpi=dpi)

        rho = sa.gain_map(law, m, d, K_Ps, K_Ds, Mbar=Mb0, T=T0, **kw)
        fig = Figure(figsize=(7.8, 5.6), layout="constrained")
        ax = fig.add_subplot()
        sa._draw_rho(fig, ax, K_Ps, K_Ds, rho.T)
        if law == "dtde":
            sa.draw_eq14_boundary(ax, K_Ps, K_Ds, T0)
            kd_line = K_Ds[(K_Ds > -1.0)]
            ax.plot(
                d * (1.0 + kd_line) / m,
                kd_line,
                color="tab:green",
                ls=":",
                lw=2.0,
                label="d = M_ii K_P / (1 + K_D) (PI bound)",
            )
            ax.set_xlim(K_Ps[0], K_Ps[-1])
            ax.set_ylim(K_Ds[0], K_Ds[-1])
        _overlay(ax, [r for r in pts if r.point.family == "gains"], lambda p: (p.K_P, p.K_D))
        _star(ax, KP0, KD0, "operating point")
        ax.set_xlabel(f"K_P  ({kp_u})")
        ax.set_ylabel(f"K_D  ({kd_u})")
        ax.set_title(f"{head}\nM̄/M_ii = {Mb0 / m:.3g}, T = {T0:g} s", fontsize=9)
        ax.legend(loc="lower left", fontsize=7.5, framealpha=0.9)
        p2 = out_dir / f"stability-{law}-{dd.name}-gains.png"
        atomic_savefig(fig, p2, dpi=dpi)
        paths += [p1, p2]
    return paths


def _star(ax, x, y, label):
    ax.plot([x], [y], marker="*", ms=11, color="gold", mec="k", ls="none", label=label, zorder=6)


def _overlay(ax, runs, xy):
    first = {"bounded": True, "divergent": True}
    for r in runs:
        x, y = xy(r.point)
        if not (x > 0 and y > 0):
            continue
        bounded = r.outcome == "bounded"
        lab = None
        if first[r.outcome]:
            lab = f"simulated {r.outcome}"
            first[r.outcome] = False
        ax.plot(
            [x],
            [y],
            marker="o" if bounded else "X",
            ms=13 if bounded else 10,
            mfc="white" if bounded else "black",
            mec="red" if not r.agree else "black",
            mew=2.2 if not r.agree else 1.0,
            ls="none",
            label=lab,
            zorder=5,
        )
