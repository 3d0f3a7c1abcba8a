"""Many independent closed-loop runs of one plant, in parallel threads.

:func:`simulate_batch` runs every run through the compiled loop of
:mod:`uvms.sim.compiled`, one run per thread at a time (numba ``prange``);
each run gives the same :class:`~uvms.sim.result.SimResult` as
:func:`~uvms.sim.simulator.simulate` would, to 1e-12 (``tests/test_batch.py``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np

from ..control.base import DirectActuation
from ..errors import ConfigError, PhysicsError
from ..sensing.base import PerfectSensing
from . import compiled
from .disturbances import NoDisturbance, external_force
from .result import FullRate, SimResult
from .simulator import INTEGRATORS, _failure


@dataclass(frozen=True)
class BatchRun:
    """One run of a batch: its controller, reference and optional disturbance/initial state.

    ``controller`` needs a compiled form (:func:`uvms.sim.compiled.compiled_forms`)
    and the same sample time T as every other run of the batch.
    """

    controller: Any
    reference: Any
    disturbance: Any = None
    zeta0: Any = None
    xi0: Any = None


def batchable(controller, actuation=None, sensing=None) -> bool:
    """Whether a run with these stages can go through :func:`simulate_batch`.

    True when the controller has a compiled form, actuation is direct and
    sensing perfect (None means those defaults), as :func:`simulate_batch` requires.
    """
    forms = compiled.compiled_forms(
        controller, actuation or DirectActuation(), sensing or PerfectSensing()
    )
    return (
        forms is not None
        and compiled.Form(*forms[1]).code == compiled.ACT_DIRECT
        and compiled.Form(*forms[2]).code == compiled.SENS_PERFECT
    )


@nb.njit(cache=True, parallel=True)
def _batch_steps(k0, k1, plant, active, zeta, xi, tau_fb, done, ref_c, dist_c, c0, periods,
                 t_grid, every, full, logs, full_zeta, ccode, cib, cfb, cst, mib, mfb, k_stop,
                 status, sen, rov, act, lsq, model, ch):  # fmt: skip
    """:func:`uvms.sim.compiled.run_steps` of every active run r (arrays indexed [r]).

    ``act`` is the direct actuation's placeholder arrays without their two LSQ
    tuples, ``lsq`` one of those: a parallel loop takes no nested tuple argument;
    ``rov`` and ``model`` the (flat) placeholders of the ROV sensing and model actuation.
    """
    for r in nb.prange(zeta.shape[0]):
        if active[r]:
            k_stop[r], status[r] = compiled.run_steps(
                k0, k1, plant,
                compiled.LoopState(zeta[r], xi[r], tau_fb[r], done[r]),
                compiled.ChunkInputs(c0, ref_c[r], dist_c[r], periods, t_grid),
                compiled.LogArrays(every, full, logs[0][r], logs[1][r], logs[2][r], logs[3][r],
                                   logs[4][r], logs[5][r], full_zeta[r], ch, ch, ch),
                compiled.ControllerArgs(ccode, cib[r], cfb[r], cst[r], mib[r], mfb[r]),
                compiled.SensingArgs(compiled.SENS_PERFECT, sen, rov),
                compiled.ActuationArgs(compiled.ACT_DIRECT, compiled.PoolActuationArrays(
                    act[0], act[1], act[2], act[3], act[4], act[5], act[6], act[7], act[8],
                    act[9], act[10], act[11], act[12], act[13], act[14], act[15], lsq, lsq),
                    model),
            )  # fmt: skip


def simulate_batch(
    plant,
    runs,
    *,
    duration: float,
    integrator: str = "rk4",
    substeps: int = 1,
    log_every: int = 1,
    divergence_limit: float = 1e4,
    threads: int | None = None,
) -> list[SimResult]:
    """Run independent closed loops of one ``plant`` in parallel; one result per run.

    Parameters
    ----------
    plant : the UVMS shared by every run.
    runs : sequence of :class:`BatchRun`; each controller needs a compiled
        form (e.g. :class:`~uvms.control.dtde.DTDE`); sensing is perfect and
        actuation direct (the paper's Section IV).
    duration, integrator, substeps, log_every, divergence_limit : as for
        :func:`~uvms.sim.simulator.simulate`, shared by all runs.
    threads : numba threads to use (default: numba's default, the core count).

    Returns
    -------
    list of :class:`~uvms.sim.result.SimResult`, in the order of ``runs``;
    ``wall_s`` of each is the wall time of the whole batch.
    """
    runs = list(runs)
    if not runs:
        raise ConfigError("simulate_batch needs at least one run")
    if integrator not in INTEGRATORS:
        raise ConfigError(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
    if not (isinstance(substeps, int | np.integer) and substeps >= 1):
        raise PhysicsError(f"substeps must be an integer >= 1, got {substeps!r}")
    if not (isinstance(log_every, int | np.integer) and log_every >= 1):
        raise ConfigError(f"log_every must be an integer >= 1, got {log_every!r}")
    forms = []
    for i, run in enumerate(runs):
        if not batchable(run.controller):
            raise ConfigError(
                f"run {i}: {type(run.controller).__name__} has no compiled form; "
                "run it with uvms.sim.simulator.simulate instead"
            )
        f = compiled.compiled_forms(run.controller, DirectActuation(), PerfectSensing())
        forms.append(f[0])
    if len({f[0] for f in forms}) != 1 or len({(f[1].size, f[2].size) for f in forms}) != 1:
        raise ConfigError("every run of a batch needs the same kind of controller and DOFs")
    T = float(runs[0].controller.T)
    if any(float(r.controller.T) != T for r in runs):
        raise ConfigError(f"every run of a batch needs the same controller T; run 0 has {T} s")
    if not (np.isfinite(duration) and duration > 0):
        raise PhysicsError(f"duration must be a finite number > 0 s, got {duration!r}")
    n_steps = int(round(duration / T))
    if n_steps < 1:
        raise PhysicsError(f"duration {duration} s is shorter than one period T = {T} s")
    if threads is not None:
        if not (isinstance(threads, int) and 1 <= threads <= nb.config.NUMBA_NUM_THREADS):
            raise ConfigError(
                f"threads must be an integer in 1..{nb.config.NUMBA_NUM_THREADS}, got {threads!r}"
            )
        nb.set_num_threads(threads)

    nr, n = len(runs), plant.dof
    method = INTEGRATORS[integrator]
    periods = np.full(n_steps, T)
    t_grid = np.arange(n_steps) * T
    sub_w = 2 * substeps + 1
    chunk = int(max(1, min(4096, (1 << 22) // (sub_w * n * nr))))
    frac = np.arange(sub_w) * (0.5 * T / substeps)
    dists = [r.disturbance or NoDisturbance(n) for r in runs]

    def sample_chunk(c0, c1):
        ref = np.empty((nr, c1 - c0, 3, n))
        dist = np.empty((nr, c1 - c0, sub_w, n))
        dt = (t_grid[c0:c1, None] + frac[None, :]).ravel()
        for i, run in enumerate(runs):
            r = np.asarray(run.reference.sample(t_grid[c0:c1]))
            if r.shape != (c1 - c0, 3, n):
                raise ConfigError(
                    f"run {i}: reference.sample gave shape {r.shape}, expected {(c1 - c0, 3, n)}"
                )
            ref[i] = r
            # Eq. (1): the plant receives τ − τ_d
            dist[i] = external_force(dists[i], dt).reshape(c1 - c0, sub_w, n)
        return ref, dist

    ref_c, dist_c = sample_chunk(0, min(chunk, n_steps))
    zeta = np.empty((nr, n))
    xi = np.zeros((nr, n))
    for i, run in enumerate(runs):
        zeta[i] = ref_c[i, 0, 0] if run.zeta0 is None else np.asarray(run.zeta0, float)
        if run.xi0 is not None:
            xi[i] = np.asarray(run.xi0, float)
    n_log = -(-n_steps // log_every)
    logs = {k: np.empty((nr, n_log, n)) for k in ("zeta", "xi", "zm", "xm", "cmd", "app")}
    log_ref = np.empty((nr, n_log, 3, n))
    log_dist = np.empty((nr, n_log, n))
    full = log_every > 1
    full_zeta = np.empty((nr, n_steps, n)) if full else logs["zeta"]
    full_zd = np.empty((nr, n_steps, n)) if full else None
    cib = np.stack([f[1] for f in forms])
    cfb = np.stack([f[2] for f in forms])
    cst = np.stack([
        r.controller.compiled_state(r.controller.reset(zeta[i].copy(), xi[i].copy()))
        for i, r in enumerate(runs)
    ])  # fmt: skip
    # each run's packed model (model-based laws; the plant's otherwise), read-only as the
    # plant's buffers are, so the loop has the simulator's argument types
    models = [compiled.controller_model(r.controller, plant) for r in runs]
    if len({(m[0].size, m[1].size) for m in models}) != 1:
        raise ConfigError("every run of a batch needs a controller model of the same plant")
    mib = np.stack([m[0] for m in models])
    mfb = np.stack([m[1] for m in models])
    mib.setflags(write=False)
    mfb.setflags(write=False)
    tau_fb = np.zeros((nr, n))
    done = np.zeros((nr, 1), dtype=np.int64)
    k_stop = np.zeros(nr, dtype=np.int64)
    status = np.zeros(nr, dtype=np.int64)
    active = np.ones(nr, dtype=np.bool_)
    k_done = np.full(nr, n_steps)
    messages = ["completed"] * nr
    ib, fb = plant.packed
    names = plant.dof_names
    plant_args = compiled.PlantArgs(method, substeps, ib, fb, float(divergence_limit))
    log_arrays = tuple(logs[k] for k in ("zeta", "xi", "zm", "xm", "cmd", "app"))

    act_direct = compiled.direct_arrays()
    t0 = time.perf_counter()
    for c0 in range(0, n_steps, chunk):
        c1 = min(n_steps, c0 + chunk)
        if c0 > 0:
            ref_c, dist_c = sample_chunk(c0, c1)
        if full:
            full_zd[:, c0:c1] = ref_c[:, :, 0, :]
        first = -c0 % log_every
        r0 = (c0 + first) // log_every
        n_sel = len(range(first, c1 - c0, log_every))
        log_ref[:, r0 : r0 + n_sel] = ref_c[:, first::log_every]
        log_dist[:, r0 : r0 + n_sel] = -dist_c[:, first::log_every, 0]
        _batch_steps(
            c0, c1, plant_args, active, zeta, xi, tau_fb, done, ref_c, dist_c, c0, periods,
            t_grid, log_every, full, log_arrays, full_zeta, forms[0][0], cib, cfb, cst, mib, mfb,
            k_stop, status, compiled.perfect_arrays(n), compiled.no_rov_arrays(n),
            act_direct[:16], act_direct.lsq, compiled.no_model_arrays(), np.zeros((0, 0)),
        )  # fmt: skip
        for i in np.flatnonzero(active & (status != 0)):
            active[i] = False
            k_done[i] = k_stop[i] + 1
            messages[i] = _failure(
                status[i], k_stop[i], t_grid, periods, n_steps, names, zeta[i], xi[i],
                divergence_limit,
            )  # fmt: skip
        if not active.any():
            break
    wall = time.perf_counter() - t0

    out = []
    for i in range(nr):
        kd = int(k_done[i])
        sl = slice(0, -(-kd // log_every))
        out.append(SimResult(
            t=t_grid[:kd:log_every].copy(), zeta=logs["zeta"][i, sl], xi=logs["xi"][i, sl],
            zeta_meas=logs["zm"][i, sl], xi_meas=logs["xm"][i, sl], ref=log_ref[i, sl],
            tau_cmd=logs["cmd"][i, sl], tau_applied=logs["app"][i, sl], channels={},
            dof_names=tuple(names), dof_units=tuple(plant.dof_units), T=T,
            success=kd == n_steps and messages[i] == "completed", message=messages[i],
            final_zeta=zeta[i].copy(), final_xi=xi[i].copy(), wall_s=wall, seed=None,
            info={"dropouts": 0, "interrupted": False}, tau_d=log_dist[i, sl],
            every=int(log_every), completed=kd, final_t=float(t_grid[kd - 1] + periods[kd - 1]),
            full=None if not full else FullRate(
                t=t_grid[:kd].copy(), zeta=full_zeta[i, :kd], zeta_d=full_zd[i, :kd],
                dof_names=tuple(names), T=T,
            ),
        ))  # fmt: skip
    return out
