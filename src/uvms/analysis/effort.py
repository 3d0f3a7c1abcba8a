"""Control effort, smoothness and saturation of a run, and the actuators' limits per DOF.

What ``uvms compare``, the sweeps and the tuning cost measure beyond the
tracking error (:mod:`uvms.analysis.metrics`): the effort RMS, the total
variation Σ_k |τ(k) − τ(k−1)| and how often an actuator sat at its limit.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..actuation.motors import paper_joint_drives
from ..actuation.thrusters import configuration_matrix, pool_vehicle_thrusters
from ..sim.result import SimResult
from .metrics import tracking_metrics

__all__ = ["LIST_KEYS", "SCALAR_KEYS", "controller_metrics", "generalized_limits",
           "scenario_limits"]  # fmt: skip

#: The scalar and the per-DOF entries of :func:`controller_metrics`.
SCALAR_KEYS = (
    "ee_rms_m", "ee_max_m", "effort_rms", "effort_tv", "saturated_frac", "over_limit_frac",
)  # fmt: skip
LIST_KEYS = (
    "rms", "max", "effort_rms_dof", "effort_tv_dof", "saturated_frac_dof", "over_limit_frac_dof",
)  # fmt: skip


@functools.cache
def generalized_limits() -> tuple[np.ndarray, np.ndarray] | None:
    """Per-DOF capacity (lo, hi) of the pool vehicle's actuators, N / N·m, or None.

    For each vehicle axis alone: the range of τ_j whose thrusts u = B⁺τ
    (Eq. 24, 26) stay within [−10, 30] N (X, Z: [−20, 60] N; Y: ±20 N;
    N: [−14.8, 44.4] N·m). For the joints: the drives' stall torque at
    ±5 V (±14.5 N·m for q1..q4, ±1.2 N·m for q5). Computed from
    :mod:`uvms.actuation`; None if that is unavailable.
    """
    try:
        thr = pool_vehicle_thrusters()
        bp = np.linalg.pinv(configuration_matrix(thr))
        f_min = np.array([t.f_min for t in thr])
        f_max = np.array([t.f_max for t in thr])
        lo, hi = np.empty(9), np.empty(9)
        for j in range(4):
            col = bp[:, j]
            nz = np.abs(col) > 1e-12
            up = np.where(col[nz] > 0, f_max[nz] / col[nz], f_min[nz] / col[nz])
            dn = np.where(col[nz] > 0, f_min[nz] / col[nz], f_max[nz] / col[nz])
            lo[j], hi[j] = dn.max(), up.min()
        drives = paper_joint_drives()
        hi[4:] = drives.stall_torque_per_volt * 5.0
        lo[4:] = -hi[4:]
        return lo, hi
    except Exception:  # noqa: BLE001 - the actuation package is optional here
        return None


def scenario_limits(scenario, limits=None) -> tuple:
    """(limits, volt_limit) for :func:`controller_metrics` on a scenario's runs.

    With the pool actuation chain the joint commands are volts, so the joint
    limits are the drives' ±``joint_command_limit``.
    """
    vlim = scenario.actuation.joint_command_limit
    lim = limits
    if lim is None and scenario.actuation.kind == "pool" and generalized_limits() is not None:
        lo, hi = (a.copy() for a in generalized_limits())
        lo[4:], hi[4:] = -vlim, vlim
        lim = (lo, hi)
    return lim, vlim


def _saturation(result: SimResult, mask: np.ndarray, volt_limit: float | None) -> np.ndarray:
    """(N, n) bool: the actuator of that DOF was at its limit in that sample."""
    cmd, app = result.tau_cmd[mask], result.tau_applied[mask]
    ch = result.channels
    if "wrench_deficit" in ch or "volts" in ch:
        sat = np.zeros(cmd.shape, dtype=bool)
        nvv = 4  # the pool vehicle; a model file's vehicle has one deficit per vehicle DOF
        if "wrench_deficit" in ch:
            nvv = ch["wrench_deficit"].shape[1]
            sat[:, :nvv] = np.abs(ch["wrench_deficit"][mask]) > 1e-6
        if "volts" in ch and volt_limit is not None:
            sat[:, 4:9] = np.abs(ch["volts"][mask]) >= volt_limit * (1.0 - 1e-9)
        elif "volts" not in ch:  # model actuation: joint torques clipped at the drives' limits
            sat[:, nvv:] = np.abs(app[:, nvv:] - cmd[:, nvv:]) > 1e-9 * (1.0 + np.abs(cmd[:, nvv:]))
        return sat
    return np.abs(app - cmd) > 1e-9 * (1.0 + np.abs(cmd))


def controller_metrics(
    plant,
    result: SimResult,
    steady_from: float,
    limits=None,
    volt_limit: float | None = None,
    tracking=None,
) -> dict:
    """The comparison's figures for one run, over t ≥ ``steady_from``.

    Returns a dict with

    - ``rms``, ``max``: (n,) lists, tracking error e = ζ_d − ζ per DOF, m / rad;
    - ``ee_rms_m``, ``ee_max_m``: end-effector position error norm, m;
    - ``effort_rms_dof``: RMS of the applied τ_i, N / N·m; ``effort_rms`` =
      √mean‖τ‖² (SI units mixed: dominated by the vehicle forces);
    - ``effort_tv_dof``: Σ_k |τ_i(k) − τ_i(k−1)|, N / N·m; ``effort_tv``:
      their sum over the DOFs (same caveat);
    - ``saturated_frac(_dof)``: fraction of samples in which an actuator was
      at its limit. With the pool actuation chain: the thrusters could not
      produce the commanded vehicle wrench (its ``wrench_deficit`` channel is
      not zero) or a joint drive sat at ±``volt_limit``. Otherwise: the
      applied τ differs from the command (0 for direct actuation);
    - ``over_limit_frac(_dof)``: fraction of samples in which the command
      lies outside ``limits`` = (lo, hi) (default :func:`generalized_limits`,
      the pool actuators' capacity per DOF): how often the pool vehicle would
      have saturated. NaN when no limits are known;
    - ``success``, ``message``, ``seed``, ``steps``.

    Entries are NaN if the run produced no sample in the window.
    """
    n = result.zeta.shape[1] if result.zeta.ndim == 2 else 9
    mask = result.t >= steady_from - 1e-12
    out = {"success": bool(result.success), "message": result.message, "seed": result.seed,
           "steps": int(result.steps)}  # fmt: skip
    if result.steps < 2 or mask.sum() < 2:
        nan = [math.nan] * n
        out.update({k: math.nan for k in SCALAR_KEYS})
        out.update({k: list(nan) for k in LIST_KEYS})
        return out
    stride = max(1, int(mask.sum()) // 20000)
    # ``tracking``: the run's TrackingMetrics if the caller has them (the sweep does)
    tm = tracking or tracking_metrics(plant, result, steady_from, stride=stride)
    tau = result.tau_applied[mask]
    cmd = result.tau_cmd[mask]
    dtau = np.abs(np.diff(tau, axis=0))
    tv_dof = dtau.sum(axis=0)
    sat = _saturation(result, mask, volt_limit)
    lim = generalized_limits() if limits is None else limits
    if lim is not None and len(lim[0]) != n:  # not the paper's plant: its own model's limits
        lim = plant.generalized_limits()
    if lim is not None:
        lo, hi = (np.asarray(a, dtype=float) for a in lim)
        over = (cmd < lo - 1e-12) | (cmd > hi + 1e-12)
        over_dof = over.mean(axis=0).tolist()
        over_any = float(over.any(axis=1).mean())
    else:
        over_dof, over_any = [math.nan] * n, math.nan
    out.update(
        rms=tm.rms.tolist(),
        max=tm.max.tolist(),
        ee_rms_m=tm.ee_rms_m,
        ee_max_m=tm.ee_max_m,
        effort_rms=float(np.sqrt(np.mean(np.sum(tau**2, axis=1)))),
        effort_rms_dof=np.sqrt(np.mean(tau**2, axis=0)).tolist(),
        effort_tv=float(tv_dof.sum()),
        effort_tv_dof=tv_dof.tolist(),
        saturated_frac=float(sat.any(axis=1).mean()),
        saturated_frac_dof=sat.mean(axis=0).tolist(),
        over_limit_frac=over_any,
        over_limit_frac_dof=over_dof,
    )
    return out
