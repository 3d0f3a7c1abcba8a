r"""Stability of a scenario's loop: the paper's conditions, the exact loop, the coupled loop.

The one-DOF analysis (:mod:`uvms.stability.linear`) applied to a built
scenario (:class:`uvms.scenarios.loader.RunSetup`):

1. **The paper's conditions, as published**, per DOF: Eq. (22),
   0 < M̄_ii < 2M_ii, with M_ii the plant's diagonal inertia incl. added mass
   at ζ_d(0) and over the reference trajectory (the arm moves, so M_ii does);
   and the roots of the Eq. (14) polynomial.
2. **The exact sampled-data loop** of each DOF (:func:`analyse`). The plant is
   linearised per DOF (:func:`uvms.stability.plant.linearise_plant`): inertia
   M_ii(ζ); damping d = d_lin + 2 d_q |v₀|, the linear damping plus the
   quadratic damping (vehicle |ν|ν terms and strip-theory link drag)
   linearised at the stated speed v₀ (``speed``; default 0, regulation, the
   least damping the DOF ever has). The ZOH plant and each law (dtde, tdc,
   tde, gains from :func:`uvms.stability.gains.law_gains`) give ρ(A_cl), the
   margins by which M̄, K_P or K_D can be scaled before ρ = 1, and the
   damping each law needs. A coupled loop of all DOFs with the full M(ζ) is
   computed beside it (:mod:`uvms.stability.coupled`).
3. **Maps** of ρ over (M̄/M_ii, T) and (K_P, K_D) for a chosen DOF are in
   :func:`uvms.stability.maps.plot_maps`.
4. **Validation** is in :mod:`uvms.stability.validation`: the full
   nonlinear 9-DOF simulation at points on both sides of every predicted
   boundary.

Units: SI; x, y are analysed along the body axes (surge, sway), which are
x, y at ψ = 0; with equal gains on x and y, as in the paper, the law does
not depend on the heading.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np

from ..scenarios.loader import build, build_actuation, load_scenario
from .coupled import controlled_spectral_radius
from .gains import LAWS, LawGains, law_gains
from .linear import closed_loop_matrix, spectral_radius
from .margins import margin, min_damping
from .paper import eq14_roots, eq22_ok, equivalent_pi_gains, pi_damping_bound
from .plant import linearise_plant
from .report import DOFStability, LawStability, PIEquivalent, StabilityReport

__all__ = [
    "analyse",
    "analyse_scenario",
]


def _pi_equivalent(m, d, gains: LawGains, i) -> PIEquivalent:
    T, Mbar = gains.T, gains.Mbar[i]
    K_P, K_D = gains.K_P[i], gains.K_D[i]
    kp, ki = (float(x) for x in equivalent_pi_gains(Mbar / T, K_P, K_D, T))
    A = closed_loop_matrix(gains.loop(i, m, d))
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
        d_needed=float(pi_damping_bound(m, K_P, K_D)),
        poles_exact=exact[order],
        poles_pi=best[1][order],
        pole_error=float(best[0] / max(np.max(np.abs(pi)), 1e-300)),
        poles_eq13=eq13,
    )


def _input_gain(scenario, n: int):
    """Generalized force per command unit: 1, or N·m/V for voltage-driven joints."""
    act = getattr(scenario, "actuation", None)
    if act is None or getattr(act, "kind", "direct") == "direct":
        return None, ()
    try:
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
    roots = eq14_roots(dt.K_P, dt.K_D, T)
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
                loop = lg.loop(i, m, d)
                rho = spectral_radius(loop)
                rho_t = max(
                    spectral_radius(replace(loop, m=float(Mtraj[j, i]), d=float(dtraj[j, i])))
                    for j in range(lin.t.size)
                )
                laws[law] = LawStability(
                    rho=rho,
                    rate=math.log(rho) / T if rho > 0 else -math.inf,
                    rho_trajectory_max=rho_t,
                    margins=(margin(loop, span=span, per_decade=4, rtol=1e-5) if margins else None),
                    d_needed=(min_damping(loop, per_decade=4, rtol=1e-7) if margins else math.nan),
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
                eq22_ok=bool(eq22_ok(dt.Mbar[i], m)),
                eq22_ok_trajectory=bool(np.all(eq22_ok(dt.Mbar[i], Mtraj[:, i]))),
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
            controlled_spectral_radius(gains[law], lin.M_traj[j], lin.d_linear)
            for j in range(lin.t.size)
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


def analyse_scenario(
    name_or_path: str, overrides: list[str] | None = None, **kw
) -> StabilityReport:
    """Load, build and :func:`analyse` a scenario (built-in name or TOML path)."""
    scenario = load_scenario(name_or_path, overrides)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Eq. (22) warnings: the report states them
        setup = build(scenario)
    return analyse(setup, **kw)
