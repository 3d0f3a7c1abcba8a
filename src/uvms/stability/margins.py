"""How far one DOF's loop is from ρ(A_cl) = 1: gain margins and the damping it needs."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ConfigError
from .linear import spectral_radius
from .loop import Loop, finite, positive

__all__ = [
    "margin",
    "Margins",
    "min_damping",
]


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
    loop: Loop,
    *,
    span: float = 1e6,
    per_decade: int = 8,
    rtol: float = 1e-6,
) -> Margins:
    """Factors by which M̄, K_P, K_D can each be scaled down and up before ρ(A_cl) = 1.

    Each parameter is scaled alone on a log grid of ``per_decade`` points per
    decade out to ``span`` in each direction; the first grid cell where ρ >= 1
    is refined by bisection in log(factor) to relative width ``rtol``. A window
    of instability narrower than one grid cell can be missed. Scaling M̄ is the
    same as scaling M̄' (T fixed).

    Parameters
    ----------
    loop : Loop
        The nominal loop.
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
    p = loop
    span = finite("span", span)
    if span <= 1.0:
        raise ConfigError(f"span must be > 1, got {span!r}")
    rho0 = spectral_radius(p)
    out: dict[str, tuple[float, float]] = {}
    for name in ("Mbar", "K_P", "K_D"):
        if rho0 >= 1.0:
            out[name] = (math.nan, math.nan)
            continue
        base = getattr(p, name)

        def f(g, name=name, base=base):
            return spectral_radius(replace(p, **{name: base * g}))

        out[name] = (
            _first_crossing(f, -1.0, span, per_decade, rtol),
            _first_crossing(f, 1.0, span, per_decade, rtol),
        )
    return Margins(rho=rho0, span=span, **out)


def min_damping(
    loop: Loop,
    *,
    d_max: float | None = None,
    per_decade: int = 8,
    rtol: float = 1e-9,
) -> float:
    """Smallest linear damping d >= 0 for which ρ(A_cl) < 1, all else of ``loop`` fixed.

    Returns 0.0 if the loop is stable at d = 0. Otherwise d is scanned upward on
    a log grid from ``1e-9·m/T`` to ``d_max`` (default ``1e3·m/T``) and the
    first unstable→stable change is refined by bisection (relative width
    ``rtol``): the lower edge of the first stable interval found. ``inf`` if no
    stable d is found.

    Parameters
    ----------
    loop : Loop
        Its ``d`` is not used.
    d_max : float, optional
        Upper end of the scan, N·s/m (N·m·s/rad).

    Returns
    -------
    float
        N·s/m (N·m·s/rad).
    """
    p = replace(loop, d=0.0)
    if spectral_radius(p) < 1.0:
        return 0.0
    d_lo = 1e-9 * p.m / p.T
    d_hi = 1e3 * p.m / p.T if d_max is None else positive("d_max", d_max)
    if d_hi <= d_lo:
        raise ConfigError(f"d_max must exceed {d_lo:g}, got {d_max!r}")
    n = max(2, math.ceil(per_decade * math.log10(d_hi / d_lo)))
    grid = np.concatenate(([0.0], np.logspace(math.log10(d_lo), math.log10(d_hi), n + 1)))
    for lo, hi in zip(grid[:-1], grid[1:], strict=True):
        if spectral_radius(replace(p, d=hi)) < 1.0:
            while hi - lo > rtol * hi:
                mid = 0.5 * (lo + hi)
                if spectral_radius(replace(p, d=mid)) < 1.0:
                    hi = mid
                else:
                    lo = mid
            return float(hi)
    return math.inf
