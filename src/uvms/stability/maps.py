"""Maps of ρ(A_cl) over (M̄/m, T) and (K_P, K_D), and their PNG figures.

matplotlib is imported inside the drawing functions only: the analysis
itself must not pay for it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io import atomic_savefig
from .gains import LAWS
from .linear import spectral_radius
from .loop import Loop, finite, gain_units
from .paper import eq14_roots
from .report import StabilityReport

__all__ = [
    "draw_eq14_boundary",
    "gain_map",
    "plot_maps",
    "plot_stability_maps",
    "spectral_radius_map",
]


def spectral_radius_map(loop: Loop, ratios: Sequence[float], Ts: Sequence[float]) -> np.ndarray:
    """ρ(A_cl) over a grid of M̄/m and sample time T, the other numbers of ``loop`` fixed.

    M̄ = ratio·m is held physical: for dtde M̄' = ratio·m/T changes with T.
    The Eq. (22) boundary is ratio = 2.

    Parameters
    ----------
    loop : Loop
        Its ``Mbar`` and ``T`` are not used.
    ratios : (nr,) array_like
        M̄/m, dimensionless.
    Ts : (nT,) array_like
        Sample times, s.

    Returns
    -------
    (nr, nT) ndarray
        ``out[i, j] = ρ`` at ``ratios[i]``, ``Ts[j]`` (``inf`` where A_cl overflows).
    """
    ratios = np.asarray(ratios, dtype=float).ravel()
    Ts = np.asarray(Ts, dtype=float).ravel()
    out = np.empty((ratios.size, Ts.size))
    for j, T in enumerate(Ts):
        p = replace(loop, Mbar=loop.m, T=T)
        for i, r in enumerate(ratios):
            out[i, j] = spectral_radius(replace(p, Mbar=finite("ratio", r) * p.m))
    return out


def gain_map(loop: Loop, K_Ps: Sequence[float], K_Ds: Sequence[float]) -> np.ndarray:
    """ρ(A_cl) over a grid of K_P and K_D, the other numbers of ``loop`` fixed.

    Parameters
    ----------
    loop : Loop
        Its ``K_P`` and ``K_D`` are not used.
    K_Ps : (nP,) array_like
        dtde: 1/s; tdc/tde: 1/s².
    K_Ds : (nD,) array_like
        dtde: dimensionless; tdc/tde: 1/s.

    Returns
    -------
    (nP, nD) ndarray
        ``out[i, j] = ρ`` at ``K_Ps[i]``, ``K_Ds[j]``.
    """
    K_Ps = np.asarray(K_Ps, dtype=float).ravel()
    K_Ds = np.asarray(K_Ds, dtype=float).ravel()
    p = replace(loop, K_P=0.0, K_D=0.0)
    out = np.empty((K_Ps.size, K_Ds.size))
    for i, kp in enumerate(K_Ps):
        for j, kd in enumerate(K_Ds):
            out[i, j] = spectral_radius(replace(p, K_P=finite("K_P", kp), K_D=finite("K_D", kd)))
    return out


_RHO_LEVELS = (
    0.0,
    0.5,
    0.9,
    0.99,
    0.999,
    0.9999,
    0.99999,
    0.999999,
    1.0,
    1.000001,
    1.00001,
    1.0001,
    1.001,
    1.01,
    1.1,
    2.0,
    10.0,
)


def _draw_rho(fig, ax, X, Y, rho):
    from matplotlib.colors import BoundaryNorm  # plotting loads only when used

    levels = list(_RHO_LEVELS)
    cmap = _rho_cmap(len(levels) - 1)
    z = np.where(np.isfinite(rho), np.minimum(rho, 1e300), 1e300)
    cs = ax.contourf(
        X, Y, z, levels=levels, cmap=cmap, norm=BoundaryNorm(levels, cmap.N), extend="max"
    )
    if np.nanmin(z) < 1.0 < np.nanmax(z):
        ax.contour(X, Y, z, levels=[1.0], colors="k", linewidths=2.5)
    cb = fig.colorbar(cs, ax=ax, spacing="uniform", ticks=levels)
    cb.ax.set_yticklabels([f"{lv:.10g}" for lv in levels])
    cb.set_label("spectral radius ρ(A_cl)  (bold: ρ = 1)")
    ax.set_xscale("log")
    ax.set_yscale("log")


def _rho_cmap(n: int):
    from matplotlib import colormaps  # plotting loads only when used
    from matplotlib.colors import ListedColormap

    # Blues below ρ = 1, reds above, so the stability boundary is the colour change.
    n_below = _RHO_LEVELS.index(1.0)
    blues = colormaps["Blues_r"](np.linspace(0.15, 0.85, n_below))
    reds = colormaps["Reds"](np.linspace(0.25, 0.9, n - n_below + 1))
    return ListedColormap(np.vstack([blues, reds[:-1]])).with_extremes(over=reds[-1])


def draw_eq14_boundary(ax, K_Ps, K_Ds, T: float) -> None:
    """Draw where Eq. (14)'s larger root has |z| = 1 on a (K_P, K_D) map, if it crosses."""
    KP, KD = np.meshgrid(K_Ps, K_Ds)
    r14 = np.abs(eq14_roots(KP, KD, T)[..., 0])
    if r14.min() < 1.0 < r14.max():
        ax.contour(KP, KD, r14, levels=[1.0], colors="tab:orange", linestyles="--", linewidths=1.8)
        ax.plot(
            [], [], color="tab:orange", ls="--", label="Eq. (14): roots on |z| = 1 (inside below)"
        )


def plot_stability_maps(
    loop: Loop,
    *,
    out_dir: str | Path,
    name: str = "dof",
    rotational: bool = False,
    ratios: Sequence[float] | None = None,
    Ts: Sequence[float] | None = None,
    K_Ps: Sequence[float] | None = None,
    K_Ds: Sequence[float] | None = None,
    dpi: int = 150,
) -> tuple[Path, Path]:
    """Write two PNG stability maps of one DOF: (M̄/m, T) and (K_P, K_D).

    Filled contours of ρ(A_cl) with ρ = 1 drawn bold, log axes, the operating
    point (the given M̄/M̄', K_P, K_D, T) marked, and for comparison the
    Eq. (22) boundary M̄ = 2m (first map) and, for dtde, the boundary where
    the Eq. (14) polynomial's largest root has modulus 1 (second map).
    matplotlib is imported here only.

    Parameters
    ----------
    loop : Loop
        The operating point.
    out_dir : str or Path
        Created if missing.
    name : str
        DOF label used in titles and file names (e.g. ``"x"``, ``"q2"``).
    rotational : bool
        Label units kg·m², N·m·s/rad instead of kg, N·s/m.
    ratios, Ts, K_Ps, K_Ds : array_like, optional
        Grid axes; default: log ranges around the operating point.
    dpi : int

    Returns
    -------
    (Path, Path)
        ``<out_dir>/stability_<law>_<name>_mbar_T.png`` and ``..._gains.png``.
    """
    from matplotlib.figure import Figure  # plotting loads only when used

    p = loop
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    r0 = p.Mbar / p.m
    if ratios is None:
        lo = min(r0, 1.0) if r0 > 0 else 1e-3
        ratios = np.logspace(math.log10(lo) - 2.0, math.log10(max(r0, 2.0)) + 1.0, 90)
    if Ts is None:
        Ts = np.logspace(math.log10(p.T) - 2.0, math.log10(p.T) + 2.0, 70)
    if K_Ps is None:
        c = abs(p.K_P) if p.K_P != 0 else 1.0
        K_Ps = np.logspace(math.log10(c) - 3.0, math.log10(c) + 3.0, 80)
    if K_Ds is None:
        c = abs(p.K_D) if p.K_D != 0 else 1.0
        K_Ds = np.logspace(math.log10(c) - 3.0, math.log10(c) + 3.0, 80)
    ratios, Ts = np.asarray(ratios, float), np.asarray(Ts, float)
    K_Ps, K_Ds = np.asarray(K_Ps, float), np.asarray(K_Ds, float)

    mu, du = ("kg·m²", "N·m·s/rad") if rotational else ("kg", "N·s/m")
    kp_u, kd_u = gain_units(p.law)
    kd_v = f"{p.K_D:g}" if p.law == "dtde" else f"{p.K_D:g} {kd_u}"
    extra = f", f_c = {p.f_c:g} Hz" if p.f_c is not None else ""
    head = f"{p.law} law, DOF {name}: m = {p.m:g} {mu}, d = {p.d:g} {du}{extra}"
    op_label = (
        f"operating point (M̄' = {p.Mbar / p.T:g} {mu}/s)"
        if p.law == "dtde"
        else f"operating point (M̄ = {p.Mbar:g} {mu})"
    )
    paths = (
        out_dir / f"stability_{p.law}_{name}_mbar_T.png",
        out_dir / f"stability_{p.law}_{name}_gains.png",
    )

    rho = spectral_radius_map(p, ratios, Ts)
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    ax = fig.add_subplot()
    _draw_rho(fig, ax, ratios, Ts, rho.T)
    ax.axvline(2.0, color="tab:orange", ls="--", lw=1.8, label="Eq. (22) boundary M̄ = 2m")
    ax.plot([r0], [p.T], marker="*", ms=14, color="gold", mec="k", ls="none", label=op_label)
    ax.set_xlabel("M̄ / m  (–)")
    ax.set_ylabel("sample time T  (s)")
    ax.set_title(f"{head}\nK_P = {p.K_P:g} {kp_u}, K_D = {kd_v}", fontsize=10)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)
    fig.savefig(paths[0], dpi=dpi)

    rho = gain_map(p, K_Ps, K_Ds)
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    ax = fig.add_subplot()
    _draw_rho(fig, ax, K_Ps, K_Ds, rho.T)
    if p.law == "dtde":
        draw_eq14_boundary(ax, K_Ps, K_Ds, p.T)
    ax.plot(
        [p.K_P],
        [p.K_D],
        marker="*",
        ms=14,
        color="gold",
        mec="k",
        ls="none",
        label="operating point",
    )
    ax.set_xlabel(f"K_P  ({kp_u})")
    ax.set_ylabel(f"K_D  ({kd_u})")
    ax.set_title(f"{head}\nM̄/m = {r0:.3g}, T = {p.T:g} s", fontsize=10)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)
    fig.savefig(paths[1], dpi=dpi)
    return paths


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
    from matplotlib.figure import Figure  # plotting loads only when used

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
        loop = lg.loop(i, m, d)
        T0, Mb0, KP0, KD0 = loop.T, loop.Mbar, loop.K_P, loop.K_D
        ratios, Ts, K_Ps, K_Ds = _map_axes(report, law, i, resolution)
        kp_u, kd_u = gain_units(law)
        extra = f", f_c = {loop.f_c:g} Hz" if loop.f_c is not None else ""
        head = f"{law} law, DOF {dd.name}: M_ii = {m:.4g} {mu}, d = {d:.4g} {du}{extra}"
        pts = []
        if validation is not None:
            pts = [
                r
                for r in (*validation.runs, *validation.coupling_runs)
                if r.point.law == law and r.point.dof == dd.name
            ]

        rho = spectral_radius_map(loop, ratios, Ts)
        fig = Figure(figsize=(7.8, 5.6), layout="constrained")
        ax = fig.add_subplot()
        _draw_rho(fig, ax, ratios, Ts, rho.T)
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

        rho = gain_map(loop, K_Ps, K_Ds)
        fig = Figure(figsize=(7.8, 5.6), layout="constrained")
        ax = fig.add_subplot()
        _draw_rho(fig, ax, K_Ps, K_Ds, rho.T)
        if law == "dtde":
            draw_eq14_boundary(ax, K_Ps, K_Ds, T0)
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
