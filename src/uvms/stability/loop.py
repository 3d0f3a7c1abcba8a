r"""The sampled loop of one DOF: law, gains, sample time and the plant's two numbers.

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

A :class:`Loop` takes the estimator gain as exactly one of two keyword
arguments, accepted for every law: ``Mbar`` (M̄, kg or kg·m², the quantity
bounded by Eq. (22)) or ``Mbar_prime`` (the paper's M̄' = M̄/T, kg/s, the
number printed in Sections IV and V). It always stores the physical M̄.

Which laws have a sampled form, their state, their extra keyword arguments
and their gain units are read from each controller's ``SPEC.linear``
(:class:`uvms.framework.specs.LinearSpec`) through the catalogue
(:mod:`uvms.framework.catalog`); nothing here lists the kinds. State orderings
of the regulation recursion ``s(k+1) = A_cl s(k)`` (see :func:`state_names`):

- ``"dtde"``: ``[x(k), v(k), τ(k−1)]``
- ``"tdc"``:  ``[x(k), v(k), τ(k−1), v(k−1)]``
- ``"tde"``:  ``[x(k), v(k), τ(k−1), v(k−1), â(k−1)]``

Units: m (rad), m/s (rad/s), N (N·m), m/s² (rad/s²).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from ..errors import ConfigError, PhysicsError
from ..framework import catalog
from ..framework.specs import LinearSpec

__all__ = ["Loop", "gain_units", "linear_laws", "linear_spec", "state_names"]


@functools.cache
def linear_laws() -> tuple[str, ...]:
    """The catalogued controller kinds with a sampled single-DOF form (``SPEC.linear``).

    Imports the controller modules on the first call only.
    """
    return tuple(k for k, s in catalog.specs("controller").items() if s.linear is not None)


def linear_spec(law: str) -> LinearSpec:
    """``SPEC.linear`` of controller kind ``law`` (ConfigError if it has none)."""
    return catalog.controller(check_law(law)).linear


# --------------------------------------------------------------------------- checks


def finite(name: str, value) -> float:
    """``value`` as a finite float, or a ConfigError naming ``name``."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(out):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return out


def positive(name: str, value) -> float:
    """``value`` as a finite float > 0 (PhysicsError otherwise)."""
    out = finite(name, value)
    if out <= 0.0:
        raise PhysicsError(f"{name} must be > 0, got {value!r}")
    return out


def nonnegative(name: str, value) -> float:
    """``value`` as a finite float >= 0 (PhysicsError otherwise)."""
    out = finite(name, value)
    if out < 0.0:
        raise PhysicsError(f"{name} must be >= 0, got {value!r}")
    return out


def check_law(law) -> str:
    """``law`` if it is one of :func:`linear_laws`, else a ConfigError listing them."""
    laws = linear_laws()
    if law not in laws:
        raise ConfigError(f"law must be one of {laws}, got {law!r}")
    return law


def check_law_kw(law: str, law_kw) -> None:
    """Reject keyword arguments ``law`` does not take, naming the valid ones."""
    valid = linear_spec(law).law_kw
    unknown = sorted(set(law_kw) - set(valid))
    if unknown:
        raise ConfigError(
            f"unknown keyword argument(s) {unknown} for law {law!r}; valid: {list(valid) or 'none'}"
        )
    missing = [k for k in valid if k not in law_kw]
    if missing:
        what = ", the filter cutoff in Hz (> 0, inf allowed)" if missing == ["f_c"] else ""
        raise ConfigError(f"law {law!r} needs {', '.join(missing)}{what}")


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
    return linear_spec(law).state_names


def gain_units(law: str) -> tuple[str, str]:
    """Units of ``law``'s (K_P, K_D) as printed: ``("1/s", "–")`` for dtde, 1/s² and 1/s else."""
    return linear_spec(law).gain_units


# --------------------------------------------------------------------------- the loop


@dataclass(frozen=True, init=False)
class Loop:
    """One DOF's sampled loop, validated: the law, its gains, T, and the plant's m and d.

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
        Sample time, s, > 0.
    **law_kw
        ``f_c`` (Hz, > 0, ``inf`` allowed) for ``"tde"``; nothing else is
        accepted (``f_c=None`` counts as not given).

    Attributes
    ----------
    law, m, d, Mbar, K_P, K_D, T
        As given; ``Mbar`` is always the physical M̄ (``Mbar_prime · T`` if
        that was given).
    f_c : float or None
        The acceleration-filter cutoff of a law that takes one (tde), Hz;
        None for the others.

    ``dataclasses.replace(loop, d=...)`` gives a validated copy with one
    number changed.
    """

    law: str
    m: float
    d: float
    Mbar: float
    K_P: float
    K_D: float
    T: float
    f_c: float | None

    def __init__(
        self,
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
    ) -> None:
        law = check_law(law)
        m = positive("m", m)
        d = nonnegative("d", d)
        T = positive("T", T)
        if (Mbar is None) == (Mbar_prime is None):
            raise ConfigError(
                "give exactly one of Mbar (M̄, kg) or Mbar_prime (M̄' = M̄/T, kg/s); "
                f"got Mbar={Mbar!r}, Mbar_prime={Mbar_prime!r}"
            )
        Mb = finite("Mbar", Mbar) if Mbar is not None else finite("Mbar_prime", Mbar_prime) * T
        law_kw = {k: v for k, v in law_kw.items() if v is not None}
        check_law_kw(law, law_kw)
        if set(law_kw) - {"f_c"}:
            raise ConfigError(
                f"law {law!r} takes {sorted(law_kw)}; a Loop carries a filter cutoff f_c only"
            )
        f_c = None
        if "f_c" in law_kw:
            try:
                f_c = float(law_kw["f_c"])
            except (TypeError, ValueError):
                f_c = math.nan
            if not f_c > 0.0:
                raise PhysicsError(f"f_c must be > 0 Hz (inf allowed), got {law_kw['f_c']!r}")
        values = (law, m, d, Mb, finite("K_P", K_P), finite("K_D", K_D), T, f_c)
        for name, value in zip(self.__dataclass_fields__, values, strict=True):
            object.__setattr__(self, name, value)

    @property
    def Mbar_prime(self) -> float:
        """The paper's M̄' = M̄/T, kg/s (kg·m²/s)."""
        return self.Mbar / self.T

    @property
    def alpha(self) -> float:
        """The filter pole α = exp(−2π f_c T) (tde); 0 for a law without a filter."""
        if self.f_c is None:
            return 0.0
        return math.exp(-2.0 * math.pi * self.f_c * self.T)

    @property
    def law_kw(self) -> dict:
        """The law's own keyword arguments (``{"f_c": ...}`` for tde, else empty)."""
        return {} if self.f_c is None else {"f_c": self.f_c}

    @property
    def state_names(self) -> tuple[str, ...]:
        """:func:`state_names` of the law."""
        return linear_spec(self.law).state_names
