"""Tracking metrics of a run: RMS and max error per DOF and of the end effector."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sim.result import SimResult


@dataclass(frozen=True)
class TrackingMetrics:
    """Errors over the window actually used.

    rms, max : (n,) per DOF, SI (m or rad). ee_rms_m, ee_max_m : end-effector
    position error norm, m. ee_axis_rms, ee_axis_max : (3,) per NED axis, m.
    steady_from_s : the window's start, s: the requested ``steady_from``, or 0
    if the run stopped before it (``fallback``; the errors then cover the
    whole run). window_end_s : end of the last control period in it, s.
    samples : control steps in the window. ee_samples : samples of the
    end-effector error (every ``stride``-th step). requested_from_s : the
    ``steady_from`` asked for, s.
    """

    dof_names: tuple[str, ...]
    rms: np.ndarray
    max: np.ndarray
    ee_rms_m: float
    ee_max_m: float
    ee_axis_rms: np.ndarray
    ee_axis_max: np.ndarray
    steady_from_s: float
    samples: int
    window_end_s: float = float("nan")
    ee_samples: int = 0
    requested_from_s: float = float("nan")
    fallback: bool = False


def end_effector_error(
    plant, result: SimResult, stride: int = 1, unmeasured=None, ee=None
) -> tuple[np.ndarray, np.ndarray]:
    """(t, e_ee) with e_ee = p_ee(ζ_d) − p_ee(ζ), (N, 3) m, every ``stride`` samples.

    ``unmeasured`` (n,) bool: those DOFs of ζ are replaced by the reference
    before the forward kinematics, i.e. the end-effector error as a system
    that cannot measure them would compute it (the pool experiment has no x, y).

    ``ee``: ``(p, p_d)``, the end-effector positions (N, 3) m of every row of
    ``result.zeta`` and ``result.zeta_d`` if the caller has them already (a run's
    ``trajectory.npz`` keys ``ee``, ``ee_d``): their rows are used instead of
    the forward kinematics, which is row by row, so the values are the same.
    """
    sl = slice(None, None, stride)
    zeta = result.zeta[sl]
    measured_all = unmeasured is None or not np.any(unmeasured)
    if not measured_all:
        zeta = zeta.copy()
        zeta[:, unmeasured] = result.zeta_d[sl][:, unmeasured]
    if ee is not None and measured_all:
        p = ee[0][sl]
    else:
        p = plant.end_effector_positions(zeta)
    pd = ee[1][sl] if ee is not None else plant.end_effector_positions(result.zeta_d[sl])
    return result.t[sl], pd - p


def ee_stride(steps: int, max_samples: int = 50_000) -> int:
    """Sample stride for end-effector metrics (forward kinematics per sample is slow)."""
    return max(1, int(np.ceil(steps / max_samples)))


def tracking_metrics(
    plant,
    result: SimResult,
    steady_from: float,
    stride: int | None = None,
    unmeasured=None,
    ee=None,
) -> TrackingMetrics:
    """RMS and max of e = ζ_d − ζ and of the end-effector error for t ≥ steady_from.

    If the run stopped before ``steady_from`` (no sample in the window), the
    whole run is used and the result says so (``fallback``, ``steady_from_s``
    = 0, ``window_end_s``); :func:`window_text` describes the window.

    The end-effector error is evaluated every ``stride`` samples (default:
    :func:`ee_stride`, at most 50,000 samples per run); see
    :func:`end_effector_error` for ``unmeasured`` and ``ee``.
    """
    stride = ee_stride(result.steps) if stride is None else stride
    mask = result.t >= steady_from - 1e-12
    fallback = not np.any(mask)
    if fallback:  # the run stopped before the window: report the whole run, and say so
        mask = np.ones_like(result.t, dtype=bool)
    e = result.error[mask]
    t_ee, e_ee = end_effector_error(plant, result, stride, unmeasured, ee)
    m_ee = t_ee >= (0.0 if fallback else steady_from) - 1e-12
    if not np.any(m_ee):
        m_ee = np.ones_like(t_ee, dtype=bool)
    e_ee = e_ee[m_ee]
    norm = np.linalg.norm(e_ee, axis=1)
    return TrackingMetrics(
        dof_names=result.dof_names,
        rms=np.sqrt(np.mean(e**2, axis=0)),
        max=np.max(np.abs(e), axis=0),
        ee_rms_m=float(np.sqrt(np.mean(norm**2))),
        ee_max_m=float(norm.max()),
        ee_axis_rms=np.sqrt(np.mean(e_ee**2, axis=0)),
        ee_axis_max=np.max(np.abs(e_ee), axis=0),
        steady_from_s=float(result.t[mask][0]) if fallback else float(steady_from),
        samples=int(mask.sum()),
        window_end_s=float(result.t[mask][-1] + result.T),
        ee_samples=int(m_ee.sum()),
        requested_from_s=float(steady_from),
        fallback=bool(fallback),
    )


def window_text(tm: TrackingMetrics, steps: int) -> str:
    """One line naming the window the errors cover, its sample count and any fallback."""
    span = (
        f"t = {tm.steady_from_s:g}–{tm.window_end_s:.6g} s "
        f"({tm.samples:,} of {steps:,} control steps)"
    )
    if tm.fallback:
        return (
            f"{span}: the run stopped at {tm.window_end_s:.6g} s, before the steady window "
            f"t >= {tm.requested_from_s:g} s, so the errors cover the whole run"
        )
    return span
