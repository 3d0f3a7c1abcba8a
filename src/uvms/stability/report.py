"""The stability report of one scenario: what :func:`uvms.stability.scenario.analyse` returns.

Per DOF the paper's conditions, each law's exact loop (ρ, margins, needed
damping) and the PI reading of Eq. (11); for all DOFs the coupled loop.
:meth:`StabilityReport.to_dict` is the content of ``stability.json``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .gains import LawGains
from .margins import Margins
from .plant import PlantLinearisation

__all__ = [
    "DOFStability",
    "LawStability",
    "PIEquivalent",
    "StabilityReport",
]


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
    margins : :class:`uvms.stability.margins.Margins` or None
        Scale factors on M̄, K_P, K_D before ρ = 1 (None if not computed).
    d_needed : float
        Smallest damping with ρ < 1, everything else fixed (controller
        units; NaN if not computed).
    """

    rho: float
    rate: float
    rho_trajectory_max: float
    margins: Margins | None
    d_needed: float


@dataclass(frozen=True)
class PIEquivalent:
    """The published law as a continuous PI loop on position (docs/paper-reading.md), checked.

    Attributes
    ----------
    Kp_eq, Ki_eq : float
        :func:`uvms.stability.paper.equivalent_pi_gains`, N/m and N/(m·s)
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
        return json_ready(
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


def _margins_dict(mg: Margins | None) -> dict | None:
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


def json_ready(obj):
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    return obj
