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
    "x": "x", "y": "y", "z": "z (depth)", "phi": "φ (roll)", "theta": "θ (pitch)",
    "psi": "ψ (yaw)",
    "q1": "q₁", "q2": "q₂", "q3": "q₃", "q4": "q₄", "q5": "q₅",
}  # fmt: skip


def _angular(result, i: int) -> bool:
    """DOF i is an angle (rad): by the result's units, else by the paper's DOF names."""
    units = getattr(result, "dof_units", None)
    if units is not None and len(units) > i:
        return units[i] == "rad"
    return result.dof_names[i] in _ANGULAR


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


def _save(fig, path: Path) -> None:
    """Write ``fig`` as a PNG at 110 dpi, atomically, with one draw.

    ``fig.tight_layout()`` leaves a placeholder layout engine on the figure,
    and with any engine set ``savefig`` first draws the whole figure without
    output (to run the engine), then draws it again into the file. The layout
    is already done, so the engine is dropped: the same pixels (compared byte
    for byte), 0.13 of the 0.47 s CPU a 3 × 3 grid figure's savefig took.
    """
    fig.set_layout_engine(None)  # None: no engine (unless rc figure.autolayout asks for one)
    atomic_savefig(fig, path, dpi=110)


_BAND_COLOR = "0.88"


def band_label(steady_from: float, onset: float | None = None) -> str:
    """What the grey band before the steady window means, for a legend.

    ``onset``: the disturbance onset, s, if the scenario has a disturbance;
    when the window starts there the band is also "before disturbance onset".
    """
    if onset is not None and abs(onset - steady_from) < 1e-9:
        return f"t < {steady_from:g} s: before disturbance onset / excluded from metrics"
    return f"t < {steady_from:g} s: excluded from metrics (analysis.steady_from)"


def _mark_window(ax, steady_from):
    if steady_from and steady_from > 0:
        ax.axvspan(0, steady_from, color=_BAND_COLOR, zorder=0, lw=0)


def _band_legend(fig, steady_from, band):
    """One figure-level legend entry that names the grey band drawn on every panel."""
    if not (steady_from and steady_from > 0):
        return
    from matplotlib.patches import Patch

    label = band or band_label(steady_from)
    fig.legend(
        handles=[Patch(color=_BAND_COLOR, label=label)], loc="upper right", fontsize=8,
        frameon=False, bbox_to_anchor=(0.995, 0.995),
    )  # fmt: skip


def block_stats(t, x, window_s: float):
    """(t_mid, mean, min, max) of ``x`` over consecutive blocks of ``window_s`` seconds.

    ``t`` (N,) s, ``x`` (N,). A block holds at least one sample; the last,
    partial block is dropped unless it is the only one.
    """
    t, x = np.asarray(t, float), np.asarray(x, float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    w = max(1, int(round(window_s / dt)))
    nb = max(1, t.size // w)
    xb = x[: nb * w].reshape(nb, -1)
    tb = t[: nb * w].reshape(nb, -1)
    return tb.mean(axis=1), xb.mean(axis=1), xb.min(axis=1), xb.max(axis=1)


def tracking_figure(
    result, path: Path, title: str, steady_from: float = 0.0, dofs=None, band: str | None = None
):
    """Actual vs desired ζ per DOF (Fig. 3 / Fig. 8).

    The grey band on every panel is t < ``steady_from``, named in the
    figure's legend by ``band`` (default :func:`band_label`).
    """
    plt = _plt()
    names = list(result.dof_names)
    idx = [names.index(d) for d in (dofs or names)]
    fig, axes = _grid(plt, len(idx), title)
    for ax, i in zip(axes, idx, strict=False):
        name = names[i]
        scale = 180 / np.pi if _angular(result, i) else 1.0
        unit = "°" if _angular(result, i) else "m"
        _mark_window(ax, steady_from)
        ax.plot(result.t, result.zeta_d[:, i] * scale, "k--", lw=1.2, label="desired")
        ax.plot(result.t, result.zeta[:, i] * scale, color="C0", lw=1.2, label="actual")
        ax.set_ylabel(f"{_LABEL.get(name, name)} [{unit}]")
        ax.grid(alpha=0.3)
    for ax in axes[-3:]:
        ax.set_xlabel("time [s]")
    axes[0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    _band_legend(fig, steady_from, band)
    _save(fig, path)
    plt.close(fig)


def errors_figure(
    result, path: Path, title: str, steady_from: float = 0.0, dofs=None, band: str | None = None
):
    """Tracking error e = ζ_d − ζ per DOF (Fig. 4 / Fig. 9), mm and degrees (band as above)."""
    plt = _plt()
    names = list(result.dof_names)
    idx = [names.index(d) for d in (dofs or names)]
    e = result.error
    fig, axes = _grid(plt, len(idx), title)
    for ax, i in zip(axes, idx, strict=False):
        name = names[i]
        ang = _angular(result, i)
        scale, unit = (180 / np.pi, "°") if ang else (1000.0, "mm")
        _mark_window(ax, steady_from)
        ax.plot(result.t, e[:, i] * scale, color="C3", lw=1.0)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylabel(f"e_{_LABEL.get(name, name)} [{unit}]")
        ax.grid(alpha=0.3)
    for ax in axes[-3:]:
        ax.set_xlabel("time [s]")
    fig.tight_layout()
    _band_legend(fig, steady_from, band)
    _save(fig, path)
    plt.close(fig)


def effort_figure(
    result, path: Path, title: str, dofs=None, units=None, steady_from: float = 0.0,
    band: str | None = None,
):  # fmt: skip
    """Generalized control effort τ per DOF (Fig. 5), band as in :func:`tracking_figure`."""
    plt = _plt()
    names = list(result.dof_names)
    idx = [names.index(d) for d in (dofs or names)]
    fig, axes = _grid(plt, len(idx), title)
    for ax, i in zip(axes, idx, strict=False):
        name = names[i]
        unit = (units or {}).get(name) or ("N" if i < 3 else "N·m")
        _mark_window(ax, steady_from)
        ax.plot(result.t, result.tau_applied[:, i], color="C2", lw=0.8)
        ax.set_ylabel(f"τ_{_LABEL.get(name, name)} [{unit}]")
        ax.grid(alpha=0.3)
    for ax in axes[-3:]:
        ax.set_xlabel("time [s]")
    fig.tight_layout()
    _band_legend(fig, steady_from, band)
    _save(fig, path)
    plt.close(fig)


def ee_error_figure(
    t, e_ee, path: Path, title: str, steady_from: float = 0.0, band: str | None = None
):
    """End-effector position error components and norm (Fig. 10), band in the legend."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4.4))
    if steady_from and steady_from > 0:
        ax.axvspan(0, steady_from, color=_BAND_COLOR, zorder=0, lw=0,
                   label=band or band_label(steady_from))  # fmt: skip
    for j, lab in enumerate(("e_x", "e_y", "e_z")):
        ax.plot(t, e_ee[:, j] * 1000, lw=1.0, label=lab)
    ax.plot(t, np.linalg.norm(e_ee, axis=1) * 1000, "k", lw=1.4, label="‖e_p‖")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("end-effector error [mm]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(ncol=5, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def actuator_effort_figure(
    result, path: Path, title: str, thrust_limits, volt_limit, steady_from: float = 0.0,
    band: str | None = None, window_s: float = 0.25, zoom_s: float = 0.1,
):  # fmt: skip
    """Thruster forces and drive voltages with their limits drawn (Fig. 12).

    The drive commands chatter between the limits at the sample rate, which a
    plain trace shows as a solid block; each joint panel therefore shows the
    raw command faintly, its mean and its min–max envelope over consecutive
    ``window_s`` blocks, and an inset with ``zoom_s`` of the raw samples at
    the middle of the steady window (the inset's black line is its mean).
    """
    plt = _plt()
    thrust, volts = result.channels["thrust"], result.channels["volts"]
    n_thr = thrust.shape[1]
    cols = max(n_thr, 5)
    fig, axes = plt.subplots(
        2, cols, figsize=(16, 7.2), sharex=True, squeeze=False,
        gridspec_kw={"height_ratios": [1.0, 1.45]},
    )  # fmt: skip
    fig.suptitle(title, fontsize=13)
    lo, hi = thrust_limits
    t = result.t
    for j in range(cols):
        ax = axes[0, j]
        if j >= n_thr:
            ax.set_visible(False)
            continue
        _mark_window(ax, steady_from)
        ax.plot(t, thrust[:, j], color="C0", lw=0.6)
        for lim in (lo, hi):
            ax.axhline(lim, color="C3", ls="--", lw=1.0)
        ax.set_ylim(lo - 3, hi + 3)
        ax.set_title(f"thruster {j + 1}", fontsize=9)
        ax.set_ylabel("thrust [N]" if j == 0 else "")
        ax.grid(alpha=0.3)
    v = volt_limit
    # the zoom: zoom_s of raw samples in the middle of the steady window
    t_mid = 0.5 * (max(steady_from, t[0]) + t[-1]) if t.size else 0.0
    z = (t >= t_mid) & (t <= t_mid + zoom_s)
    for j in range(cols):
        ax = axes[1, j]
        if j >= volts.shape[1]:
            ax.set_visible(False)
            continue
        _mark_window(ax, steady_from)
        ax.plot(t, volts[:, j], color="C2", lw=0.3, alpha=0.25, label="command (every sample)")
        tb, mean, vmin, vmax = block_stats(t, volts[:, j], window_s)
        ax.fill_between(tb, vmin, vmax, color="C2", alpha=0.25, lw=0,
                        label=f"min–max over {window_s * 1e3:g} ms")  # fmt: skip
        ax.plot(tb, mean, color="k", lw=1.1, label=f"mean over {window_s * 1e3:g} ms")
        for lim in (-v, v):
            ax.axhline(lim, color="C3", ls="--", lw=1.0)
        # headroom above +limit for the inset
        ax.set_ylim(-v - 0.7, v + 0.7 + 0.45 * (2 * v + 1.4))
        ax.set_yticks(np.linspace(-v, v, 5))
        ax.set_title(f"joint {j + 1} drive", fontsize=9)
        ax.set_ylabel("command [V]" if j == 0 else "")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
        if np.count_nonzero(z) > 1:
            ins = ax.inset_axes([0.06, 0.70, 0.9, 0.27])
            ins.step((t[z] - t_mid) * 1e3, volts[z, j], where="post", color="C2", lw=0.7)
            ins.axhline(float(np.mean(volts[z, j])), color="k", lw=0.9)
            ins.set_ylim(-v * 1.15, v * 1.15)
            ins.set_yticks([-v, 0, v])
            ins.tick_params(labelsize=6, pad=1)
            ins.set_title(f"every sample, t = {t_mid:.4g} s + [ms]", fontsize=7, pad=2)
            ins.patch.set_alpha(0.92)
    axes[1, 0].legend(loc="lower left", fontsize=6.5, framealpha=0.9)
    fig.tight_layout()
    _band_legend(fig, steady_from, band)
    _save(fig, path)
    plt.close(fig)


def thruster_torque_figure(
    result, path: Path, title: str, thrust_min, thrust_max, torque_limit, joint_names,
    steady_from: float = 0.0, band: str | None = None,
):  # fmt: skip
    """Thrusts and joint torques of a model-file actuation stage, with their limits.

    Top row: each thruster's force (N) against its ``thrust_min``/``thrust_max``
    (dashed when inside the shown range; the range covers the data and, if the
    thrusts come within half of them, the limits). Bottom row: each joint's
    applied torque or force against ±``torque_limit``, drawn the same way.
    """
    plt = _plt()
    thrust = result.channels["thrust"]
    n_thr = thrust.shape[1]
    lim = np.asarray(torque_limit, dtype=float)
    nj = lim.size
    joints = result.tau_applied[:, result.tau_applied.shape[1] - nj :]
    cols = max(n_thr, nj, 1)
    fig, axes = plt.subplots(2, cols, figsize=(2.1 * cols + 1.5, 6.4), sharex=True,
                             squeeze=False)  # fmt: skip
    fig.suptitle(title, fontsize=13)
    t = result.t
    f_lo = np.broadcast_to(np.asarray(thrust_min, float), (n_thr,))
    f_hi = np.broadcast_to(np.asarray(thrust_max, float), (n_thr,))

    def panel(ax, y, lo, hi, name, unit, first):
        _mark_window(ax, steady_from)
        ax.plot(t, y, color="C0", lw=0.6)
        span = float(np.max(np.abs(y))) if y.size else 0.0
        top = max(1.2 * span, 1e-3)
        if span > 0.5 * min(abs(lo), abs(hi)):
            top = 1.08 * max(abs(lo), abs(hi))
        for v in (lo, hi):
            if abs(v) <= top:
                ax.axhline(v, color="C3", ls="--", lw=1.0)
        ax.set_ylim(-top, top)
        ax.set_title(f"{name}\nlimits {lo:.3g} … {hi:.3g} {unit}", fontsize=8)
        ax.grid(alpha=0.3)
        if first:
            ax.set_ylabel(f"[{unit}]")

    for j in range(cols):
        if j < n_thr:
            panel(axes[0, j], thrust[:, j], f_lo[j], f_hi[j], f"thruster {j + 1}", "N", j == 0)
        else:
            axes[0, j].set_visible(False)
        if j < nj:
            panel(axes[1, j], joints[:, j], -lim[j], lim[j], f"joint {joint_names[j]}", "N·m",
                  j == 0)  # fmt: skip
            axes[1, j].set_xlabel("time [s]")
        else:
            axes[1, j].set_visible(False)
    fig.tight_layout()
    _band_legend(fig, steady_from, band)
    _save(fig, path)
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
    _save(fig, path)
    plt.close(fig)
