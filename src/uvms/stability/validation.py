"""Nonlinear validation of the per-DOF stability predictions.

:mod:`uvms.stability.scenario` predicts, per DOF, whether the exact
sampled-data loop is stable (ρ < 1). This module checks the predictions
against the full nonlinear 9-DOF simulation:

- :func:`validation_points` picks parameter sets of one DOF on both sides of
  every predicted boundary: the exact ρ = 1 boundaries (the M̄ flip, the
  K_P/damping bound), the Eq. (22) boundary M̄ = 2M_ii and, for dtde, the
  Eq. (14) boundary.
- :func:`run_validation` simulates each: regulation at ζ_d(0) after a small
  velocity kick of the analysed DOF, that DOF's parameters varied, the
  other DOFs at the scenario's gains.
- :func:`classify` labels each run bounded or divergent (criterion in
  :data:`CRITERION`).

Regulation after a small kick is the regime the linearisation describes: the
quadratic damping is linearised at zero speed, and the kick (1e-3 m/s by
default) adds at most ~1 % to the damping of the vehicle DOFs. A loop that
the linear model calls unstable grows from the kick; with quadratic drag the
growth ends in a limit cycle far above the kick, which the criterion counts
as divergent (the equilibrium is unstable).
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io import atomic_savefig
from ..scenarios.loader import build, run_setup, validate
from ..scenarios.schema import controller_kinds
from ..sim.disturbances import NoDisturbance
from ..sim.references import WaypointTrajectory
from .coupled import controlled_spectral_radius
from .gains import LAWS
from .linear import spectral_radius
from .loop import Loop, positive
from .margins import min_damping
from .paper import eq14_roots, eq22_ok
from .report import StabilityReport, json_ready
from .summary import fmt

__all__ = [
    "CRITERION",
    "Validation",
    "ValidationPoint",
    "ValidationRun",
    "available_laws",
    "classify",
    "plot_validation",
    "run_validation",
    "validation_points",
]


@dataclass(frozen=True)
class ValidationPoint:
    """One parameter set of the analysed DOF, with its predictions.

    Attributes
    ----------
    law : str
    dof : str
    family : {"mbar_T", "gains", "damping"}
        Which map (or the damping line) the point lies on.
    T : float
        Sample time, s (all DOFs).
    Mbar, K_P, K_D : float
        The analysed DOF's gains (law units; M̄ in kg, not M̄').
    d : float
        The analysed DOF's linear damping, controller units.
    ratio : float
        M̄ / M_ii.
    rho : float
        Per-DOF prediction ρ (at rest, ζ_d(0)).
    rho_coupled : float
        Coupled prediction (all DOFs, full M).
    eq22_ok : bool
    eq14_ok : bool or None
        The paper's conditions (Eq. 14 only for dtde).
    """

    law: str
    dof: str
    family: str
    T: float
    Mbar: float
    K_P: float
    K_D: float
    d: float
    ratio: float
    rho: float
    rho_coupled: float
    eq22_ok: bool
    eq14_ok: bool | None

    @property
    def predicted_stable(self) -> bool:
        return self.rho < 1.0

    @property
    def rate(self) -> float:
        """Predicted ln(ρ)/T, 1/s."""
        return math.log(self.rho) / self.T if 0 < self.rho < math.inf else math.inf

    @property
    def paper_stable(self) -> bool:
        """What Eq. (22) (and, for dtde, Eq. (14)) would conclude."""
        return bool(self.eq22_ok and (self.eq14_ok is not False))

    def label(self) -> str:
        return (
            f"{self.law} {self.dof} [{self.family}]: M̄/M = {self.ratio:.3g}, T = {self.T:g} s, "
            f"K_P = {self.K_P:.4g}, K_D = {self.K_D:.4g}, d = {self.d:.4g}"
        )


@dataclass(frozen=True)
class ValidationRun:
    """A nonlinear simulation at one :class:`ValidationPoint`, classified.

    Attributes
    ----------
    point : ValidationPoint
    outcome : {"bounded", "divergent"}
    growth : float
        E_late / E_early (:func:`classify`).
    rate : float
        Measured ln(growth) / Δt, 1/s.
    success : bool
        Whether the simulator completed the run.
    message : str
    wall_s : float
    """

    point: ValidationPoint
    outcome: str
    growth: float
    rate: float
    success: bool
    message: str
    wall_s: float

    @property
    def agree(self) -> bool:
        """Per-DOF prediction and simulation agree."""
        return self.point.predicted_stable == (self.outcome == "bounded")

    @property
    def agree_coupled(self) -> bool:
        return (self.point.rho_coupled < 1.0) == (self.outcome == "bounded")

    @property
    def agree_paper(self) -> bool:
        return self.point.paper_stable == (self.outcome == "bounded")


CRITERION = (
    "Regulation at zeta_d(0) (reference held, no disturbance) after a velocity kick "
    "of {kick:g} (m/s or rad/s) on the analysed DOF; E = max |xi_i| over a window. "
    "divergent iff the simulator stops (non-finite or runaway state) or E over the last "
    "1/8 of the run exceeds E over the first 1/8 (the kick); otherwise bounded. "
    "Runs last {duration:g} s, {integrator}."
)


@dataclass(frozen=True)
class Validation:
    """Validation runs and their agreement with the predictions.

    Attributes
    ----------
    dof : str
        The DOF of the main set.
    runs : tuple of ValidationRun
        Main set (the DOF of the maps).
    coupling_runs : tuple of ValidationRun
        The coupling check on another DOF (reported apart).
    criterion : str
    skipped : tuple of str
        Laws that could not be simulated, and why.
    duration, kick : float
    integrator : str
    """

    dof: str
    runs: tuple[ValidationRun, ...]
    coupling_runs: tuple[ValidationRun, ...]
    criterion: str
    skipped: tuple[str, ...]
    duration: float
    kick: float
    integrator: str

    @property
    def points(self) -> int:
        return len(self.runs)

    @property
    def agree(self) -> int:
        return sum(r.agree for r in self.runs)

    def summary(self) -> str:
        """Plain-text table of the runs and the agreement counts."""
        L = [f"Validation ({self.criterion})"]
        L.append(
            f"{'law':>5} {'DOF':>4} {'family':>8} {'M̄/M':>9} {'T':>8} {'K_P':>9} {'K_D':>9} "
            f"{'d':>8} {'rho':>11} {'pred':>9} {'sim':>9} {'growth':>9} {'agree':>5}"
        )
        for r in (*self.runs, *self.coupling_runs):
            p = r.point
            L.append(
                f"{p.law:>5} {p.dof:>4} {p.family:>8} {p.ratio:>9.3g} {p.T:>8.2g} {p.K_P:>9.4g} "
                f"{p.K_D:>9.4g} {p.d:>8.4g} {fmt(p.rho, '.8f'):>11} "
                f"{'stable' if p.predicted_stable else 'unstable':>9} {r.outcome:>9} "
                f"{fmt(r.growth, '.3g'):>9} {'yes' if r.agree else 'NO':>5}"
            )
        n = self.points
        L.append(
            f"agreement, DOF {self.dof}: per-DOF rho {self.agree}/{n}, coupled rho "
            f"{sum(r.agree_coupled for r in self.runs)}/{n}, the paper's Eq. (22)+(14) "
            f"{sum(r.agree_paper for r in self.runs)}/{n}"
        )
        if self.coupling_runs:
            c = self.coupling_runs
            L.append(
                f"coupling check, DOF {c[0].point.dof}: per-DOF rho {sum(r.agree for r in c)}/"
                f"{len(c)}, coupled rho {sum(r.agree_coupled for r in c)}/{len(c)}, "
                f"the paper's {sum(r.agree_paper for r in c)}/{len(c)}"
            )
        for s in self.skipped:
            L.append(f"skipped: {s}")
        return "\n".join(L)

    def to_dict(self) -> dict:
        def run(r: ValidationRun) -> dict:
            p = r.point
            return {
                "law": p.law,
                "dof": p.dof,
                "family": p.family,
                "T_s": p.T,
                "Mbar": p.Mbar,
                "Mbar_over_M": p.ratio,
                "K_P": p.K_P,
                "K_D": p.K_D,
                "d": p.d,
                "rho": p.rho,
                "rho_coupled": p.rho_coupled,
                "predicted_rate_per_s": p.rate,
                "predicted": "stable" if p.predicted_stable else "unstable",
                "eq22_ok": p.eq22_ok,
                "eq14_ok": p.eq14_ok,
                "paper_predicted": "stable" if p.paper_stable else "unstable",
                "simulated": r.outcome,
                "growth": r.growth,
                "measured_rate_per_s": r.rate,
                "sim_success": r.success,
                "sim_message": r.message,
                "wall_s": r.wall_s,
                "agree": r.agree,
                "agree_coupled": r.agree_coupled,
                "agree_paper": r.agree_paper,
            }

        c = self.coupling_runs
        return json_ready(
            {
                "points": self.points,
                "agree": self.agree,
                "agreement": self.agree / self.points if self.points else None,
                "agree_coupled": sum(r.agree_coupled for r in self.runs),
                "agree_paper": sum(r.agree_paper for r in self.runs),
                "dof": self.dof,
                "criterion": self.criterion,
                "duration_s": self.duration,
                "kick": self.kick,
                "integrator": self.integrator,
                "list": [run(r) for r in self.runs],
                "coupling_check": {
                    "points": len(c),
                    "agree": sum(r.agree for r in c),
                    "agree_coupled": sum(r.agree_coupled for r in c),
                    "agree_paper": sum(r.agree_paper for r in c),
                    "list": [run(r) for r in c],
                },
                "skipped": list(self.skipped),
            }
        )


def _first_crossing_factor(f: Callable[[float], float], lo=1e-4, hi=1e4, per_decade=6) -> float:
    """The factor g nearest to 1 (log scale) where f(g) − 1 changes sign; nan if none."""
    g = np.logspace(math.log10(lo), math.log10(hi), int(per_decade * math.log10(hi / lo)) + 1)
    vals = np.array([f(x) - 1.0 for x in g])
    sign = np.sign(vals)
    idx = np.flatnonzero(sign[:-1] * sign[1:] < 0)
    if idx.size == 0:
        return math.nan
    k = idx[np.argmin(np.abs(np.log(g[idx]) + np.log(g[idx + 1])))]
    a, b = math.log(g[k]), math.log(g[k + 1])
    fa = vals[k]
    for _ in range(60):
        mid = 0.5 * (a + b)
        fm = f(math.exp(mid)) - 1.0
        if np.sign(fm) == np.sign(fa):
            a, fa = mid, fm
        else:
            b = mid
    return math.exp(0.5 * (a + b))


def _scaled(loop: Loop, name: str) -> Callable[[float], float]:
    """g ↦ ρ with parameter ``name`` of ``loop`` scaled by g."""
    base = getattr(loop, name)

    def f(g: float) -> float:
        return spectral_radius(dataclasses.replace(loop, **{name: base * g}))

    return f


def validation_points(
    report: StabilityReport,
    dof: str,
    *,
    laws: Sequence[str] = LAWS,
    families: Sequence[str] = ("mbar_T", "gains", "damping"),
    T_factors: Sequence[float] | None = None,
) -> list[ValidationPoint]:
    """Points on both sides of every predicted boundary of one DOF, per law.

    The boundaries are found on the per-DOF model at rest (d = d_lin, the
    regime of the regulation runs):

    - ``"mbar_T"`` (first map): at T ∈ {T/2, T, 2T} for dtde, {T} for the
      others: the operating ratio, ½ and 1.5× the ratio where ρ first
      reaches 1 (M̄ flip), and one point on the other side of Eq. (22)'s
      M̄ = 2M_ii from 1.5× the flip (M̄/M = 3 for a flip below 4/3; between
      the flip and 2 for a flip in [4/3, 2); between 2 and the flip above).
    - ``"gains"`` (second map): K_D ∈ {K_D/6, K_D, 10 K_D} for dtde (across
      the Eq. (14) boundary K_D ≈ 1 for the paper's gains), {K_D} otherwise;
      K_P at ½ and 2× the K_P where ρ = 1.
    - ``"damping"``: d ∈ {0, ½, 2}× the least damping that stabilises.

    Parameters
    ----------
    report : StabilityReport
    dof : str
        The analysed DOF.
    laws : sequence of str
    families : sequence of {"mbar_T", "gains", "damping"}
    T_factors : sequence of float, optional
        Sample times of the ``"mbar_T"`` family as multiples of the
        scenario's T; default (0.5, 1, 2) for dtde and (1,) for tdc/tde.

    Returns
    -------
    list of ValidationPoint
    """
    i = report.dof_names.index(report.dof(dof).name)
    dd = report.dofs[i]
    if not dd.controlled:
        raise ConfigError(f"DOF {dof!r} is not controlled in this scenario; choose another")
    bad = sorted(set(families) - {"mbar_T", "gains", "damping"})
    if bad:
        raise ConfigError(f"unknown validation families {bad}; valid: mbar_T, gains, damping")
    m, d0 = dd.M_ii, dd.d_linear
    pts: list[ValidationPoint] = []

    def add(law, family, T, Mbar, K_P, K_D, d):
        lg = report.gains[law]
        rho = spectral_radius(
            dataclasses.replace(lg.loop(i, m, d), Mbar=Mbar, K_P=K_P, K_D=K_D, T=T)
        )
        vec = {k: np.array(getattr(lg, k), float) for k in ("Mbar", "K_P", "K_D")}
        vec["Mbar"][i], vec["K_P"][i], vec["K_D"][i] = Mbar, K_P, K_D
        if law == "dtde" and T != lg.T:  # the other DOFs keep their M̄' (what a user types)
            others = np.arange(vec["Mbar"].size) != i
            vec["Mbar"][others] *= T / lg.T
        dvec = np.array(report.plant.d_linear, float)
        dvec[i] = d
        rc = controlled_spectral_radius(dataclasses.replace(lg, T=T, **vec), report.plant.M, dvec)
        e14 = None
        if law == "dtde":
            e14 = bool(np.max(np.abs(eq14_roots(K_P, K_D, T))) < 1.0)
        pts.append(
            ValidationPoint(
                law=law,
                dof=dd.name,
                family=family,
                T=float(T),
                Mbar=float(Mbar),
                K_P=float(K_P),
                K_D=float(K_D),
                d=float(d),
                ratio=float(Mbar / m),
                rho=rho,
                rho_coupled=rc,
                eq22_ok=bool(eq22_ok(Mbar, m)),
                eq14_ok=e14,
            )
        )

    for law in laws:
        lg = report.gains[law]
        T0, Mb0, KP0, KD0 = lg.T, float(lg.Mbar[i]), float(lg.K_P[i]), float(lg.K_D[i])
        loop0 = lg.loop(i, m, d0)
        r0 = Mb0 / m
        if "mbar_T" in families:
            if T_factors is not None:
                factors = tuple(T_factors)
            else:
                factors = (0.5, 1.0, 2.0) if law == "dtde" else (1.0,)
            for T in (f * T0 for f in factors):
                add(law, "mbar_T", T, Mb0, KP0, KD0, d0)
                g = _first_crossing_factor(
                    _scaled(dataclasses.replace(loop0, T=T), "Mbar"),
                    lo=1.0,
                    hi=max(1e2, 100.0 / max(r0, 1e-12)),
                )
                if math.isnan(g):
                    continue
                rf = r0 * g
                # One more point on the far side of Eq. (22)'s M̄ = 2M from 1.5·rf:
                # unstable outside it if rf < 2, stable inside the exact bound if rf > 2.
                if rf >= 2.0:
                    across = math.sqrt(2.0 * rf)
                elif 1.5 * rf < 2.0:
                    across = 3.0 * max(1.0, rf)
                else:
                    across = math.sqrt(2.0 * rf)
                for r in (0.5 * rf, 1.5 * rf, across):
                    add(law, "mbar_T", T, r * m, KP0, KD0, d0)
        if "gains" in families:
            for KD in (KD0 / 6.0, KD0, 10.0 * KD0) if law == "dtde" else (KD0,):
                g = _first_crossing_factor(_scaled(dataclasses.replace(loop0, K_D=KD), "K_P"))
                if math.isnan(g):
                    continue
                for f in (0.5, 2.0):
                    add(law, "gains", T0, Mb0, KP0 * g * f, KD, d0)
        if "damping" in families:
            dn = min_damping(loop0)
            if math.isfinite(dn):
                for f in (0.0, 0.5, 2.0) if dn > 0 else (0.0,):
                    add(law, "damping", T0, Mb0, KP0, KD0, f * dn)
    return pts


def classify(result, i: int, kick: float) -> tuple[str, float, float]:
    """Bounded or divergent, from the velocity of DOF ``i`` after a kick.

    E_early = max |ξ_i| over the first 1/8 of the samples (it holds the kick),
    E_late over the last 1/8. Divergent iff the run stopped early (non-finite
    or runaway state) or E_late > E_early.

    Parameters
    ----------
    result : :class:`uvms.sim.result.SimResult`
    i : int
        DOF index.
    kick : float
        The initial velocity perturbation, m/s or rad/s.

    Returns
    -------
    outcome : {"bounded", "divergent"}
    growth : float
        E_late / E_early (of the completed part if the run stopped).
    rate : float
        ln(growth) / (7/8 of the completed duration), 1/s.
    """
    v = np.abs(np.asarray(result.xi)[:, i])
    n = v.size
    if n < 2:
        return ("bounded" if result.success else "divergent"), math.nan, math.nan
    w = max(1, n // 8)
    early = max(float(np.max(v[:w])), abs(kick))
    late = float(np.max(v[-w:]))
    with np.errstate(all="ignore"):
        growth = late / early if math.isfinite(late) else math.inf
    span = (n - w) * result.T
    if 0 < growth < math.inf:
        rate = math.log(growth) / span
    else:
        rate = math.inf if growth else -math.inf
    outcome = "divergent" if (not result.success or not growth <= 1.0) else "bounded"
    return outcome, growth, rate


def _point_scenario(report: StabilityReport, p: ValidationPoint) -> dict:
    """The scenario dict of a validation point: the law's controller table, the DOF's damping."""
    data = report.scenario.model_dump(mode="json")
    i = report.dof_names.index(p.dof)
    lg = report.gains[p.law]
    Mbar = np.array(lg.Mbar, float)
    K_P, K_D = np.array(lg.K_P, float), np.array(lg.K_D, float)
    if p.law == "dtde" and p.T != lg.T:
        Mbar *= p.T / lg.T
    Mbar[i], K_P[i], K_D[i] = p.Mbar, p.K_P, p.K_D
    old = data["controller"]
    ctrl = {"kind": p.law, "T": p.T, "K_P": K_P.tolist(), "K_D": K_D.tolist()}
    ctrl["controlled"] = old.get("controlled")
    if p.law == "dtde":
        ctrl["Mbar_prime"] = (Mbar / p.T).tolist()
        if "jinv_prediction" in old and old.get("kind") == "dtde":
            ctrl["jinv_prediction"] = old["jinv_prediction"]
    else:
        ctrl["Mbar"] = Mbar.tolist()
        if p.law == "tde":
            ctrl["accel_cutoff_hz"] = np.asarray(lg.f_c, float).tolist()
    data["controller"] = ctrl
    d_plant = p.d * report.plant.input_gain[i]
    n_veh = report.plant.M.shape[0] - 5
    if i < n_veh:
        lin = list(data["plant"]["vehicle"]["linear_damping"])
        lin[i] = d_plant
        data["plant"]["vehicle"]["linear_damping"] = lin
    else:
        jd = list(data["plant"]["arm"]["joint_damping"])
        jd[i - n_veh] = d_plant
        data["plant"]["arm"]["joint_damping"] = jd
    return data


def available_laws() -> dict[str, str]:
    """Laws whose controllers the scenario loader can build: ``{law: ""}`` or a reason."""
    kinds = controller_kinds()
    return {law: "" if law in kinds else "no controller of this kind is registered" for law in LAWS}


def run_validation(
    report: StabilityReport,
    points: Sequence[ValidationPoint],
    *,
    coupling_points: Sequence[ValidationPoint] = (),
    duration: float = 60.0,
    kick: float = 1e-3,
    integrator: str = "rk4",
    progress: Callable[[int, int, ValidationRun], None] | None = None,
) -> Validation:
    """Simulate the full nonlinear plant at each point and classify it (:func:`classify`).

    Each run is the scenario with the point's law and gains (other DOFs keep
    theirs) and the analysed DOF's linear damping set to the point's d; the
    reference is held at ζ_d(0), there is no disturbance, and the analysed
    DOF starts with velocity ``kick``. Points of a law no registered
    controller implements are skipped and listed in ``skipped``.

    Parameters
    ----------
    report : StabilityReport
    points, coupling_points : sequences of ValidationPoint
        The main set (one DOF) and the coupling check (reported apart).
    duration : float
        Simulated time per run, s.
    kick : float
        Initial velocity of the analysed DOF, m/s or rad/s, > 0.
    integrator : {"rk4", "semi_implicit_euler"}
    progress : callable, optional
        Called as ``progress(k, n, run)`` after each run.

    Returns
    -------
    Validation
    """
    duration = positive("duration", duration)
    kick = positive("kick", kick)
    act = getattr(report.scenario, "actuation", None)
    sens = getattr(report.scenario, "sensing", None)
    if (act is not None and getattr(act, "kind", "direct") != "direct") or (
        sens is not None and getattr(sens, "kind", "perfect") != "perfect"
    ):
        raise ConfigError(
            "validation needs ideal actuation and sensing (as in paper-sim), which the linear "
            f"model assumes; this scenario has actuation {getattr(act, 'kind', None)!r}, "
            f"sensing {getattr(sens, 'kind', None)!r}"
        )
    avail = available_laws()
    skipped = tuple(
        sorted({f"{p.law}: {avail[p.law]}" for p in (*points, *coupling_points) if avail[p.law]})
    )
    todo = [p for p in points if not avail[p.law]]
    todo_c = [p for p in coupling_points if not avail[p.law]]
    zh = np.array(report.plant.zeta0, float)
    hold = WaypointTrajectory(times=np.array([0.0, 1.0]), poses=np.stack([zh, zh]))
    runs: list[ValidationRun] = []
    total = len(todo) + len(todo_c)
    for k, p in enumerate([*todo, *todo_c]):
        i = report.dof_names.index(p.dof)
        scen = validate(_point_scenario(report, p), f"validation point {p.label()}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Eq. (22) warnings are part of the experiment
            setup = build(scen)
        setup = dataclasses.replace(setup, reference=hold, disturbance=NoDisturbance(zh.size))
        xi0 = np.zeros(zh.size)
        xi0[i] = kick
        t0 = time.perf_counter()
        res = run_setup(
            setup, duration=duration, integrator=integrator, substeps=1, zeta0=zh, xi0=xi0
        )
        outcome, growth, rate = classify(res, i, kick)
        run = ValidationRun(
            point=p,
            outcome=outcome,
            growth=growth,
            rate=rate,
            success=bool(res.success),
            message=res.message,
            wall_s=time.perf_counter() - t0,
        )
        runs.append(run)
        if progress is not None:
            progress(k + 1, total, run)
    dof = points[0].dof if points else (coupling_points[0].dof if coupling_points else "")
    return Validation(
        dof=dof,
        runs=tuple(runs[: len(todo)]),
        coupling_runs=tuple(runs[len(todo) :]),
        criterion=CRITERION.format(kick=kick, duration=duration, integrator=integrator),
        skipped=skipped,
        duration=duration,
        kick=kick,
        integrator=integrator,
    )


def plot_validation(validation: Validation, path: str | Path, *, dpi: int = 120) -> Path:
    """Predicted against measured growth rate of every validation run (one PNG).

    x: ln(ρ)/T from the per-DOF model; y: the measured envelope rate of
    :func:`classify` (divergent runs that stopped early are drawn at the top).
    Agreement means the point lies in the lower-left or upper-right quadrant.
    """
    from matplotlib.figure import Figure  # plotting loads only when used

    fig = Figure(figsize=(7.8, 5.6), layout="constrained")
    ax = fig.add_subplot()
    runs = (*validation.runs, *validation.coupling_runs)

    def sl(x):
        return math.copysign(math.log10(1.0 + abs(x) / 1e-3), x)

    colors = {law: f"C{k}" for k, law in enumerate(LAWS)}  # the default colour cycle
    top = 0.0
    for r in runs:
        if math.isfinite(r.rate):
            top = max(top, sl(r.rate))
    top += 0.5
    seen = set()
    for r in runs:
        x = sl(r.point.rate) if math.isfinite(r.point.rate) else top
        y = sl(r.rate) if math.isfinite(r.rate) else top
        coupled = any(r is c for c in validation.coupling_runs)
        key = (r.point.law, coupled)
        lab = None
        if key not in seen:
            seen.add(key)
            lab = f"{r.point.law}, DOF {r.point.dof}" + (" (coupling check)" if coupled else "")
        ax.plot(
            [x],
            [y],
            marker="s" if coupled else "o",
            ms=8,
            color=colors[r.point.law],
            mec="red" if not r.agree else "k",
            mew=2.2 if not r.agree else 0.8,
            ls="none",
            label=lab,
        )
    ax.axhline(0.0, color="k", lw=1)
    ax.axvline(0.0, color="k", lw=1)
    ticks = [-10, -1, -0.1, -0.01, 0, 0.01, 0.1, 1, 10, 100]
    ax.set_xticks([sl(t) for t in ticks], [f"{t:g}" for t in ticks])
    ax.set_yticks([sl(t) for t in ticks], [f"{t:g}" for t in ticks])
    ax.set_xlabel("predicted growth rate ln(ρ)/T  (1/s, symmetric log)")
    ax.set_ylabel("measured envelope growth rate  (1/s, symmetric log)")
    title = (
        f"validation: per-DOF ρ agrees with simulation on {validation.agree}/"
        f"{validation.points} runs, DOF {validation.dof}"
    )
    c = validation.coupling_runs
    if c:
        title += (
            f"\ncoupling check, DOF {c[0].point.dof}: per-DOF ρ {sum(r.agree for r in c)}/"
            f"{len(c)}, coupled ρ {sum(r.agree_coupled for r in c)}/{len(c)}"
        )
    ax.set_title(title + "  (red edge: per-DOF ρ disagrees)", fontsize=9)
    ax.legend(loc="lower right", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_savefig(fig, path, dpi=dpi)
    return path
