r"""Per-DOF gains of dtde, tdc and tde from a scenario's controller table.

The scenario fixes one law's gains; the other two are compared at the
*same* M̄ and the same desired error dynamics. Eq. (11) is, for one DOF,
τ(k) = τ(k−1) + M̄[((1 + K_D)/T) ė + (K_P/T) e]; the tdc law is the same
bracket minus the measured acceleration (v(k) − v(k−1))/T. So
K_P,tdc = K_P/T (1/s²) and K_D,tdc = (1 + K_D)/T (1/s) make tdc exactly
Eq. (11) plus acceleration feedback (:func:`law_gains`). tde is tdc with
the acceleration low-pass filtered at f_c.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .loop import Loop, gain_units, linear_spec, positive

__all__ = [
    "DEFAULT_FC",
    "law_gains",
    "LawGains",
]


#: The laws a report compares, at the same M̄ and with gains mapped from the
#: scenario's law (:func:`law_gains`). The mapping is a relation between these
#: three laws, so it is written here; any other kind with a ``SPEC.linear`` is
#: analysed on its own through a :class:`~uvms.stability.loop.Loop`.
LAWS = ("dtde", "tdc", "tde")

#: tde's acceleration-filter cutoff when the scenario does not set one, Hz.
DEFAULT_FC = 50.0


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
    f_c : (n,) ndarray or None
        tde's acceleration-filter cutoff, Hz (:func:`law_gains`: ``inf`` for
        the others); needed for tde only.
    controlled : (n,) ndarray of bool or None
        None: every DOF.
    source : str
        ``"scenario"`` or how the gains were mapped from it.
    """

    law: str
    T: float
    Mbar: np.ndarray
    K_P: np.ndarray
    K_D: np.ndarray
    f_c: np.ndarray | None = None
    controlled: np.ndarray | None = None
    source: str = ""

    def loop(self, i: int, m: float, d: float) -> Loop:
        """The :class:`~uvms.stability.loop.Loop` of DOF i: plant inertia m, damping d."""
        return Loop(
            self.law,
            m,
            d,
            Mbar=float(self.Mbar[i]),
            K_P=float(self.K_P[i]),
            K_D=float(self.K_D[i]),
            T=self.T,
            f_c=float(self.f_c[i]) if self.has_filter else None,
        )

    @property
    def has_filter(self) -> bool:
        """The law takes an acceleration-filter cutoff f_c (``SPEC.linear.law_kw``)."""
        return "f_c" in linear_spec(self.law).law_kw

    def to_dict(self) -> dict:
        out = {
            "T_s": self.T,
            "Mbar": self.Mbar.tolist(),
            "K_P": self.K_P.tolist(),
            "K_D": self.K_D.tolist(),
            "units": {"K_P": gain_units(self.law)[0], "K_D": gain_units(self.law)[1]},
            "source": self.source,
        }
        if self.law == "dtde":
            out["Mbar_prime"] = (self.Mbar / self.T).tolist()
        if self.has_filter:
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
        fc = np.full(n, positive("f_c", f_c))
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
        has_fc = "f_c" in linear_spec(law).law_kw
        arrays = [a.copy() for a in (Mbar, kp, kd, fc if has_fc else inf, ctrl)]
        for a in arrays:
            a.setflags(write=False)
        out[law] = LawGains(law, T, *arrays, source=src)
    return out
