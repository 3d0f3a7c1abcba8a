"""The plain-text summary of a stability report, as ``uvms stability`` prints it."""

from __future__ import annotations

import math

from .gains import LAWS
from .margins import Margins
from .report import StabilityReport

__all__ = [
    "format_summary",
]


def fmt(x: float, spec: str = ".3g") -> str:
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
        rs = ", ".join(fmt(float(z.real), ".4g") if abs(z.imag) < 1e-12 else f"{z:.3g}" for z in r)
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
            mg = r.margins or Margins(math.nan, nan2, nan2, nan2, math.nan)
            ratio = d.d / r.d_needed if r.d_needed > 0 else math.inf
            if math.isnan(r.d_needed):
                ratio = math.nan
            L.append(
                f"{d.name if law == 'dtde' else '':>4} {law:>5} {fmt(mg.Mbar[0]):>8} "
                f"{fmt(mg.Mbar[1]):>9} {fmt(mg.K_P[0]):>8} {fmt(mg.K_P[1]):>8} "
                f"{fmt(mg.K_D[0]):>8} {fmt(mg.K_D[1]):>8} {fmt(r.d_needed, '.4g'):>10} "
                f"{d.d:>9.4g} {fmt(ratio):>8}"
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
        p13 = ", ".join(fmt(float(z.real), ".3g") for z in d.pi.poles_eq13)
        L.append(
            f"{d.name:>4} {d.pi.Kp_eq:>10.4g} {d.pi.Ki_eq:>10.4g} "
            f"{fmt(osc[0] if osc else math.nan):>9} {fmt(osc[1] if osc else math.nan):>9} "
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
