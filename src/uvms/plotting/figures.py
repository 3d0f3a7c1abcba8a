"""Figures in the manner of the paper's Figs. 3–5 (and 8–12).

matplotlib is imported only here, and only when a figure is drawn. Angles
are shown in degrees, positions in m (errors in mm), forces in N / N·m.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import atomic_savefig

_ANGULAR = {"psi", "q1", "q2", "q3", "q4", "q5"}
_LABEL = {
    "x": "x", "y": "y", "z": "z (depth)", "psi": "ψ (yaw)",
    "q1": "q₁", "q2": "q₂", "q3": "q₃", "q4": "q₄", "q5": "q₅",
}  # fmt: skip


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _grid(plt, n: int, title: str):
    cols = 3
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(13, 3.0 * rows), sharex=True, squeeze=False)
    fig.suptitle(title, fontsize=13)
    flat = list(axes.flat)
    for ax in flat[n:]:
        ax.set_visible(False)
    for ax in flat[max(0, n - cols) : n]:
        ax.xaxis.set_tick_params(labelbottom=True)
    return fig, flat[:n]


def _mark_window(ax, steady_from):
    if steady_from and steady_from > 0:
        ax.axvspan(0, steady_from, color="0.92", zorder=0, lw=0)


def tracking_figure(result, path: Path, title: str, steady_from: float = 0.0, dofs=None):
    """Actual vs desired ζ per DOF (Fig. 3 / Fig. 8)."""
    plt = _plt()
    names = list(result.dof_names)
    idx = [names.index(d) for d in (dofs or names)]
    fig, axes = _grid(plt, len(idx), title)
    for ax, i in zip(axes, idx, strict=False):
        name = names[i]
        scale = 180 / np.pi if name in _ANGULAR else 1.0
        unit = "°" if name in _ANGULAR else "m"
        _mark_window(ax, steady_from)
        ax.plot(result.t, result.zeta_d[:, i] * scale, "k--", lw=1.2, label="desired")
        ax.plot(result.t, result.zeta[:, i] * scale, color="C0", lw=1.2, label="actual")
        ax.set_ylabel(f"{_LABEL.get(name, name)} [{unit}]")
        ax.grid(alpha=0.3)
    for ax in axes[-3:]:
        ax.set_xlabel("time [s]")
    axes[0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def errors_figure(result, path: Path, title: str, steady_from: float = 0.0, dofs=None):
    """Tracking error e = ζ_d − ζ per DOF (Fig. 4 / Fig. 9), mm and degrees."""
    plt = _plt()
    names = list(result.dof_names)
    idx = [names.index(d) for d in (dofs or names)]
    e = result.error
    fig, axes = _grid(plt, len(idx), title)
    for ax, i in zip(axes, idx, strict=False):
        name = names[i]
        ang = name in _ANGULAR
        scale, unit = (180 / np.pi, "°") if ang else (1000.0, "mm")
        _mark_window(ax, steady_from)
        ax.plot(result.t, e[:, i] * scale, color="C3", lw=1.0)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylabel(f"e_{_LABEL.get(name, name)} [{unit}]")
        ax.grid(alpha=0.3)
    for ax in axes[-3:]:
        ax.set_xlabel("time [s]")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def effort_figure(result, path: Path, title: str, dofs=None, units=None):
    """Generalized control effort τ per DOF (Fig. 5)."""
    plt = _plt()
    names = list(result.dof_names)
    idx = [names.index(d) for d in (dofs or names)]
    fig, axes = _grid(plt, len(idx), title)
    for ax, i in zip(axes, idx, strict=False):
        name = names[i]
        unit = (units or {}).get(name) or ("N" if i < 3 else "N·m")
        ax.plot(result.t, result.tau_applied[:, i], color="C2", lw=0.8)
        ax.set_ylabel(f"τ_{_LABEL.get(name, name)} [{unit}]")
        ax.grid(alpha=0.3)
    for ax in axes[-3:]:
        ax.set_xlabel("time [s]")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def ee_error_figure(t, e_ee, path: Path, title: str, steady_from: float = 0.0):
    """End-effector position error components and norm (Fig. 10)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4))
    _mark_window(ax, steady_from)
    for j, lab in enumerate(("e_x", "e_y", "e_z")):
        ax.plot(t, e_ee[:, j] * 1000, lw=1.0, label=lab)
    ax.plot(t, np.linalg.norm(e_ee, axis=1) * 1000, "k", lw=1.4, label="‖e_p‖")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("end-effector error [mm]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(ncol=4, fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def actuator_effort_figure(result, path: Path, title: str, thrust_limits, volt_limit):
    """Thruster forces and drive voltages with their limits drawn (Fig. 12)."""
    plt = _plt()
    thrust, volts = result.channels["thrust"], result.channels["volts"]
    n_thr = thrust.shape[1]
    fig, axes = plt.subplots(2, max(n_thr, 5), figsize=(16, 5.6), sharex=True, squeeze=False)
    fig.suptitle(title, fontsize=13)
    lo, hi = thrust_limits
    for j in range(axes.shape[1]):
        ax = axes[0, j]
        if j >= n_thr:
            ax.set_visible(False)
            continue
        ax.plot(result.t, thrust[:, j], color="C0", lw=0.6)
        for lim in (lo, hi):
            ax.axhline(lim, color="C3", ls="--", lw=1.0)
        ax.set_ylim(lo - 3, hi + 3)
        ax.set_title(f"thruster {j + 1}", fontsize=9)
        ax.set_ylabel("thrust [N]" if j == 0 else "")
        ax.grid(alpha=0.3)
    for j in range(axes.shape[1]):
        ax = axes[1, j]
        if j >= volts.shape[1]:
            ax.set_visible(False)
            continue
        ax.plot(result.t, volts[:, j], color="C2", lw=0.6)
        for lim in (-volt_limit, volt_limit):
            ax.axhline(lim, color="C3", ls="--", lw=1.0)
        ax.set_ylim(-volt_limit - 0.7, volt_limit + 0.7)
        ax.set_title(f"joint {j + 1} drive", fontsize=9)
        ax.set_ylabel("command [V]" if j == 0 else "")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def ee_error_3d_figure(t, p, pd, path: Path, title: str):
    """End-effector path, actual vs desired, and the error vector in 3-D (Fig. 11)."""
    plt = _plt()
    fig = plt.figure(figsize=(12, 5.2))
    fig.suptitle(title, fontsize=13)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(pd[:, 0], pd[:, 1], pd[:, 2], "k--", lw=1.2, label="desired")
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="C0", lw=1.0, label="actual")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z (depth) [m]")
    ax.invert_zaxis()
    ax.legend(fontsize=8)
    ax = fig.add_subplot(1, 2, 2, projection="3d")
    e = (pd - p) * 1000
    sc = ax.scatter(e[:, 0], e[:, 1], e[:, 2], c=t, s=2, cmap="viridis")
    ax.set_xlabel("e_x [mm]")
    ax.set_ylabel("e_y [mm]")
    ax.set_zlabel("e_z [mm]", labelpad=8)
    fig.colorbar(sc, ax=ax, shrink=0.7, label="time [s]")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
