"""The closed-loop simulator: sensing → control → actuation → plant.

The controller runs at T under zero-order hold; the plant is integrated with
a fixed-step method (``"rk4"``, ``"semi_implicit_euler"`` or
``"ros2_implicit_damping"``, see docs/integrators.md) and
``substeps`` plant steps per control period. The simulator never inspects
which controller, actuation or sensing it runs: each is a stage with
``reset``/``step`` (or ``apply``/``measure``).

``engine="compiled"`` integrates with the numba kernels; ``"reference"``
integrates the same scheme in Python with Pinocchio dynamics (slow; used to
test the compiled path in closed loop).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np

from ..control.base import Actuation, Controller, DirectActuation
from ..errors import ConfigError, PhysicsError, ResourceError
from ..model import kernels
from ..model.plant import UVMS
from ..sensing.base import PerfectSensing, Sensing
from . import compiled
from .disturbances import Disturbance, NoDisturbance, external_force
from .result import FullRate, SimResult

INTEGRATORS = {"semi_implicit_euler": 0, "rk4": 1, "ros2_implicit_damping": 2}
ENGINES = ("compiled", "reference")
LOOPS = ("auto", "python", "compiled")


def _reference_advance(plant: UVMS, method: int, zeta, xi, tau, dist, h, substeps) -> int:
    """Python twin of :func:`uvms.model.kernels.advance` on Pinocchio dynamics."""
    f = plant.forward_dynamics
    jac = plant.kinematics_jacobian
    for s in range(substeps):
        d = dist[2 * s : 2 * s + 3]
        if method == 1:
            k1z, k1x = jac(zeta) @ xi, f(zeta, xi, tau + d[0])
            z2, x2 = zeta + 0.5 * h * k1z, xi + 0.5 * h * k1x
            k2z, k2x = jac(z2) @ x2, f(z2, x2, tau + d[1])
            z3, x3 = zeta + 0.5 * h * k2z, xi + 0.5 * h * k2x
            k3z, k3x = jac(z3) @ x3, f(z3, x3, tau + d[1])
            z4, x4 = zeta + h * k3z, xi + h * k3x
            k4z, k4x = jac(z4) @ x4, f(z4, x4, tau + d[2])
            zeta += h / 6 * (k1z + 2 * k2z + 2 * k3z + k4z)
            xi += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        elif method == 2:
            _reference_ros2(plant, zeta, xi, tau, d, h)
        else:
            xi += h * f(zeta, xi, tau + d[0])
            zeta += h * (jac(zeta) @ xi)
        if not (np.all(np.isfinite(zeta)) and np.all(np.isfinite(xi))):
            return 1
        plant.apply_joint_stops(zeta, xi)
    return 0


def _reference_ros2(plant: UVMS, zeta, xi, tau, d, h) -> None:
    """One ROS2 step with the joint damping implicit (:func:`kernels._step_ros2_damping`),
    in place, on Pinocchio dynamics: (M_n + γhD) k_ξ = M_n r_ξ, k_ζ = r_ζ + γh J_n k_ξ;
    a joint resting on its stop and pushed into it is held (its rows dropped)."""
    gh = kernels.ROS2_GAMMA * h
    nv = len(plant.vehicle_axes)
    dj = np.array(plant.tree.joint_damp, float)
    dj[:nv] = 0.0
    lo, hi = plant.position_limits()
    m_n = plant.mass_matrix(zeta)
    w = m_n + np.diag(gh * dj)
    j_n = plant.kinematics_jacobian(zeta)
    rhs1 = tau + d[0] + plant.generalized_forces(zeta, xi)
    k1x = np.linalg.solve(w, rhs1)
    held = (xi == 0.0) & (((zeta <= lo) & (k1x < 0.0)) | ((zeta >= hi) & (k1x > 0.0)))
    free = ~held

    def solve(a, b):
        out = np.zeros_like(b)
        out[free] = np.linalg.solve(a[np.ix_(free, free)], b[free])
        return out

    k1x = solve(w, rhs1)
    k1z = j_n @ xi + gh * (j_n @ k1x)
    z2, x2 = zeta + h * k1z, xi + h * k1x
    m2 = plant.mass_matrix(z2)
    r2 = solve(m2, tau + d[2] + plant.generalized_forces(z2, x2)) - 2.0 * k1x
    k2x = solve(w, m_n @ r2)
    k2z = plant.kinematics_jacobian(z2) @ x2 - 2.0 * k1z + gh * (j_n @ k2x)
    zeta += h * (1.5 * k1z + 0.5 * k2z)
    xi += h * (1.5 * k1x + 0.5 * k2x)


def time_grid(T: float, n_steps: int, rng, period_jitter=None) -> tuple[np.ndarray, np.ndarray]:
    """``(periods (N,), t_grid (N,))`` in s: every period T, or ``period_jitter(rng, N)``."""
    if period_jitter is None:
        return np.full(n_steps, T), np.arange(n_steps) * T
    periods = np.asarray(period_jitter(rng, n_steps), float)
    return periods, np.concatenate([[0], np.cumsum(periods)[:-1]])


class ChunkSampler:
    """Reference ζ_d, ζ̇_d, ζ̈_d and plant-side force −τ_d for control steps c0..c1.

    Sampled per chunk of at most :attr:`chunk` steps (never the whole run);
    ``self(c0, c1)`` returns ``(ref (c1-c0, 3, n), dist (c1-c0, 2·substeps+1, n))``,
    the disturbance at every h/2 of each period (Eq. 1: the plant receives
    τ − τ_d). The simulator and the HIL plant server (:mod:`uvms.hil`) both
    sample through this, with the same chunk boundaries.
    """

    def __init__(self, reference, disturbance, t_grid, periods, T, substeps, n):
        self.reference, self.disturbance = reference, disturbance
        self.t_grid, self.periods, self.T, self.n = t_grid, periods, float(T), int(n)
        self.sub_w = 2 * substeps + 1
        self.chunk = int(max(1, min(4096, (1 << 22) // (self.sub_w * n))))
        self.frac = np.arange(self.sub_w) * (0.5 * T / substeps)  # τ_d every h/2 in a period

    def __call__(self, c0: int, c1: int):
        n, t_grid, periods = self.n, self.t_grid, self.periods
        r = np.ascontiguousarray(self.reference.sample(t_grid[c0:c1]))
        if r.shape != (c1 - c0, 3, n):
            raise ConfigError(f"reference.sample gave shape {r.shape}, expected {(c1 - c0, 3, n)}")
        frac = self.frac[None, :] * (periods[c0:c1] / self.T)[:, None]
        dt = (t_grid[c0:c1, None] + frac).ravel()
        d = external_force(self.disturbance, dt).reshape(c1 - c0, self.sub_w, n)
        return r, np.ascontiguousarray(d)


def initial_state(zeta_ref0, zeta0, xi0, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The run's initial (ζ, ξ): ``zeta0``/``xi0`` if given, else ζ_d(0) and ξ = 0."""
    zeta = np.array(zeta_ref0 if zeta0 is None else zeta0, dtype=float)
    xi = np.zeros(n) if xi0 is None else np.array(xi0, dtype=float)
    if zeta.shape != (n,) or xi.shape != (n,):
        raise ConfigError(f"initial state must be ({n},), got {zeta.shape} and {xi.shape}")
    return zeta, xi


def advance_plant(plant, engine, method, zeta, xi, tau_app, dk, h, substeps, packed, limit) -> int:
    """Advance (ζ, ξ) in place over one control period under ZOH τ (``substeps`` steps of h).

    ``dk``: the period's −τ_d samples (:class:`ChunkSampler`); returns the
    :func:`uvms.model.kernels.advance` status (0 ok, 1 non-finite, 2 runaway,
    3 pitch singular). The simulator's Python loop and the HIL plant server
    both step the plant through this.
    """
    if engine == "compiled":
        return kernels.advance(method, zeta, xi, tau_app, dk, h, substeps, packed, limit)
    status = _reference_advance(plant, method, zeta, xi, tau_app, dk, h, substeps)
    if status == 0 and max(np.abs(zeta).max(), np.abs(xi).max()) > limit:
        status = 2
    return status


def _first_bad(names, *arrays) -> str:
    for arr in arrays:
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            return names[bad[0]]
    return "?"


def _failure(status, k, t_grid, periods, n_steps, names, zeta, xi, divergence_limit) -> str:
    """The message of a run stopped by ``status`` (kernels.advance codes) after step k."""
    tk = t_grid[k] + periods[k]
    if status == 1:
        return (
            f"non-finite state at t = {tk:.6g} s in DOF "
            f"{_first_bad(names, zeta, xi)} (step {k + 1} of {n_steps})"
        )
    if status == 3:
        return (
            f"pitch theta reached +-90 deg at t = {tk:.6g} s (step {k + 1} of "
            f"{n_steps}): the ZYX Euler angles of the 6-DOF vehicle are singular there"
        )
    worst = int(np.argmax(np.maximum(np.abs(zeta), np.abs(xi))))
    return (
        f"runaway state at t = {tk:.6g} s in DOF {names[worst]}: |value| > "
        f"{divergence_limit:g} (step {k + 1} of {n_steps})"
    )


def simulate(
    plant: UVMS,
    controller: Controller,
    reference,
    *,
    duration: float,
    integrator: str = "rk4",
    substeps: int = 1,
    disturbance: Disturbance | None = None,
    actuation: Actuation | None = None,
    sensing: Sensing | None = None,
    zeta0=None,
    xi0=None,
    seed: int | None = None,
    engine: str = "compiled",
    divergence_limit: float = 1e4,
    progress: Callable[[int, int], None] | None = None,
    period_jitter: Callable[[np.random.Generator, int], np.ndarray] | None = None,
    log_every: int = 1,
    memory_limit: float | None = None,
    loop: str = "auto",
) -> SimResult:
    """Run one closed loop and return a :class:`SimResult`.

    Parameters
    ----------
    plant : the UVMS (not modified).
    controller : any :class:`~uvms.control.base.Controller`; its ``T`` is the
        control period.
    reference : object with ``sample(t (N,)) -> (N, 3, n)``.
    duration : s; the run has round(duration / T) control steps.
    integrator : ``"rk4"``, ``"semi_implicit_euler"`` or ``"ros2_implicit_damping"``
        (ROS2 with the joint damping implicit: few substeps on stiff wrists).
    substeps : plant steps per control period (≥ 1).
    disturbance : τ_d(t) of Eq. (1), default none; the plant receives τ − τ_d.
    actuation, sensing : stages; default ideal (Section IV).
    zeta0, xi0 : initial state; default ζ_d(0) and ξ = 0.
    seed : seeds the run's ``np.random.Generator`` (sensor noise etc.).
    engine : ``"compiled"`` or ``"reference"``.
    divergence_limit : a |state| entry above this (m, rad, m/s, rad/s) is
        reported as runaway divergence.
    progress : called as ``progress(k, N)`` about 100 times.
    period_jitter : optional ``f(rng, N) -> (N,)`` actual control periods, s
        (timing jitter); default every period is exactly T.
    log_every : log every N-th control step (rows k = 0, N, 2N, ...); t, ζ
        and ζ_d are still kept at every step for the metrics
        (:meth:`SimResult.full_rate`).
    memory_limit : bytes the run may use; default the machine's available
        memory. A run whose :func:`memory_estimate` exceeds it raises
        :class:`~uvms.errors.ResourceError` before anything is allocated.
    loop : ``"auto"`` (default) runs the whole loop compiled
        (:mod:`uvms.sim.compiled`) when every stage has a compiled form and
        ``engine="compiled"``, else the Python loop; ``"python"`` forces the
        Python loop; ``"compiled"`` requires the compiled one. Both give the
        same trajectory.

    A non-finite or runaway state stops the run with ``success=False``; the
    message names the time and the DOF, and the arrays hold what was
    completed.
    """
    if integrator not in INTEGRATORS:
        raise ConfigError(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {list(ENGINES)}, got {engine!r}")
    if loop not in LOOPS:
        raise ConfigError(f"loop must be one of {list(LOOPS)}, got {loop!r}")
    if not (isinstance(substeps, int | np.integer) and substeps >= 1):
        raise PhysicsError(f"substeps must be an integer >= 1, got {substeps!r}")
    T = float(controller.T)
    if not (np.isfinite(duration) and duration > 0):
        raise PhysicsError(f"duration must be a finite number > 0 s, got {duration!r}")
    n_steps = int(round(duration / T))
    if n_steps < 1:
        raise PhysicsError(f"duration {duration} s is shorter than one period T = {T} s")
    if not (isinstance(log_every, int | np.integer) and log_every >= 1):
        raise ConfigError(f"log_every must be an integer >= 1, got {log_every!r}")
    n = plant.dof
    method = INTEGRATORS[integrator]
    disturbance = disturbance or NoDisturbance(n)
    actuation = actuation or DirectActuation()
    sensing = sensing or PerfectSensing()
    need = memory_estimate(n_steps, n, substeps, sum(actuation.channels.values()), log_every)
    limit_b = available_memory() if memory_limit is None else memory_limit
    if limit_b is not None and need > limit_b:
        raise ResourceError(
            f"this run needs about {format_bytes(need)} of memory ({n_steps:,} control steps) "
            f"but {format_bytes(limit_b)} is available; log fewer steps (log_every, now "
            f"{log_every}) or shorten the run"
        )
    forms = None
    if loop != "python" and engine == "compiled":
        forms = compiled.compiled_forms(controller, actuation, sensing)
    if loop == "compiled" and forms is None:
        raise ConfigError(
            "loop='compiled' needs a compiled form of every stage; "
            f"{type(controller).__name__}, {type(actuation).__name__} or "
            f"{type(sensing).__name__} has none (and engine must be 'compiled'): use loop='auto'"
        )
    rng = np.random.default_rng(seed)

    periods, t_grid = time_grid(T, n_steps, rng, period_jitter)
    sample_chunk = ChunkSampler(reference, disturbance, t_grid, periods, T, substeps, n)
    chunk = sample_chunk.chunk

    ref_c, dist_c = sample_chunk(0, min(chunk, n_steps))
    zeta, xi = initial_state(ref_c[0, 0], zeta0, xi0, n)

    n_log = -(-n_steps // log_every)
    log_zeta = np.empty((n_log, n))
    log_xi = np.empty((n_log, n))
    log_zm = np.empty((n_log, n))
    log_xm = np.empty((n_log, n))
    log_cmd = np.empty((n_log, n))
    log_app = np.empty((n_log, n))
    log_ref = np.empty((n_log, 3, n))
    log_dist = np.empty((n_log, n))
    channels = {k: np.empty((n_log, w)) for k, w in actuation.channels.items()}
    ch_arrays = list(channels.values())
    full = log_every > 1
    full_zeta = np.empty((n_steps, n)) if full else log_zeta
    full_zd = np.empty((n_steps, n)) if full else None

    c_state = controller.reset(zeta.copy(), xi.copy())
    a_state = actuation.reset()
    s_state = sensing.reset(rng, n_steps)
    tau_fb = np.zeros(n)
    packed = plant.packed
    names = plant.dof_names
    ctrl_step = controller.step
    act_apply = actuation.apply
    measure = sensing.measure
    report_every = max(1, n_steps // 100)
    if forms is not None:
        fc, fa, fs = (compiled.Form(*f) for f in forms)
        cst = controller.compiled_state(c_state)
        sen = sensing.compiled_arrays(s_state) if fs.code else None
        act = actuation.compiled_arrays(a_state) if fa.code else None
        sens_args = compiled.sensing_args(fs.code, sen, n)
        # the loop's three channel slots: thrust, volts (or pwm), wrench deficit
        none = np.zeros((0, 0))
        ch_logs = [channels.get("thrust", none), channels.get("volts", channels.get("pwm", none)),
                   channels.get("wrench_deficit", none)] if fa.code else [none] * 3  # fmt: skip
        sub = report_every if progress is not None else chunk
        done = np.zeros(1, dtype=np.int64)  # steps completed, read after a Ctrl-C
    limit = float(divergence_limit)
    if forms is not None:
        plant_args = compiled.PlantArgs(method, substeps, packed[0], packed[1], limit)
        loop_state = compiled.LoopState(zeta, xi, tau_fb, done)
        logs = compiled.LogArrays(log_every, full, log_zeta, log_xi, log_zm, log_xm, log_cmd,
                                  log_app, full_zeta, *ch_logs)  # fmt: skip
        ctrl_args = compiled.ControllerArgs(
            fc.code, fc.ints, fc.floats, cst, *compiled.controller_model(controller, plant)
        )
        act_args = compiled.actuation_args(fa.code, act)

    success, message = True, "completed"
    k_done = n_steps
    interrupted = False
    t0 = time.perf_counter()
    k = -1
    try:
        for c0 in range(0, n_steps, chunk):
            c1 = min(n_steps, c0 + chunk)
            if c0 > 0:
                ref_c, dist_c = sample_chunk(c0, c1)
            if full:
                full_zd[c0:c1] = ref_c[:, 0, :]
            # reference and τ_d of the logged rows are known before the chunk runs
            first = -c0 % log_every
            r0 = (c0 + first) // log_every
            sel = slice(first, None, log_every)
            n_sel = len(range(first, c1 - c0, log_every))
            log_ref[r0 : r0 + n_sel] = ref_c[sel]
            log_dist[r0 : r0 + n_sel] = -dist_c[sel, 0]  # τ_d itself
            if forms is not None:
                k = c0
                while k < c1:
                    if progress is not None:  # before the steps: a Ctrl-C here keeps k steps
                        progress(k, n_steps)
                    k1 = min(c1, k + sub)
                    k_stop, status = compiled.run_steps(
                        k, k1, plant_args, loop_state,
                        compiled.ChunkInputs(c0, ref_c, dist_c, periods, t_grid), logs,
                        ctrl_args, sens_args, act_args,
                    )  # fmt: skip
                    if status == compiled.NEED_REFILL:
                        sen = sensing.compiled_refill(s_state, sen, k_stop)
                        sens_args = compiled.sensing_args(fs.code, sen, n)
                        k = k_stop
                        continue
                    if status != 0:
                        success, message = False, _failure(
                            status, k_stop, t_grid, periods, n_steps, names, zeta, xi,
                            divergence_limit,
                        )  # fmt: skip
                        k_done = k_stop + 1
                        break
                    k = k_stop
                if not success:
                    break
                continue
            for k in range(c0, c1):  # noqa: B007 (k is read after an interrupt)
                j = k - c0
                rk = ref_c[j]
                logged = k % log_every == 0
                r = k // log_every
                if full:
                    full_zeta[k] = zeta
                if logged:
                    log_zeta[r] = zeta
                    log_xi[r] = xi
                zm, xm = measure(s_state, k, zeta, xi)
                tau = ctrl_step(c_state, zm, xm, rk, tau_fb)
                tau_app, tau_fb, ch = act_apply(a_state, tau, t_grid[k])
                if logged:
                    log_zm[r] = zm
                    log_xm[r] = xm
                    log_cmd[r] = tau
                    log_app[r] = tau_app
                    for arr, val in zip(ch_arrays, ch, strict=False):
                        arr[r] = val
                h = periods[k] / substeps
                dk = dist_c[j]
                status = advance_plant(
                    plant, engine, method, zeta, xi, tau_app, dk, h, substeps, packed, limit
                )
                if status != 0:
                    success = False
                    message = _failure(
                        status, k, t_grid, periods, n_steps, names, zeta, xi, divergence_limit
                    )
                    k_done = k + 1
                    break
                if progress is not None and k % report_every == 0:
                    progress(k, n_steps)
            if not success:
                break
    except KeyboardInterrupt:
        interrupted = True
        success = False
        k_done = int(done[0]) if forms is not None else max(k, 0)
        message = f"interrupted at t = {k_done * T:.6g} s (step {k_done} of {n_steps})"
    wall = time.perf_counter() - t0
    if forms is not None:
        if fs.code:
            sensing.compiled_done(s_state, sen)
        if fa.code:
            actuation.compiled_done(a_state, act)
    if progress is not None and not interrupted:
        try:
            progress(k_done, n_steps)
        except KeyboardInterrupt:  # a Ctrl-C just after the last step: keep every step
            interrupted, success = True, False
            message = f"interrupted after step {k_done} of {n_steps}"

    sl = slice(0, -(-k_done // log_every))
    info = {"dropouts": int(sensing.n_dropouts(s_state)), "interrupted": interrupted}
    return SimResult(
        t=t_grid[: k_done : log_every].copy(),
        zeta=log_zeta[sl],
        xi=log_xi[sl],
        zeta_meas=log_zm[sl],
        xi_meas=log_xm[sl],
        ref=log_ref[sl],
        tau_cmd=log_cmd[sl],
        tau_applied=log_app[sl],
        channels={k: v[sl] for k, v in channels.items()},
        dof_names=tuple(names),
        dof_units=tuple(plant.dof_units),
        T=T,
        success=success,
        message=message,
        final_zeta=zeta.copy(),
        final_xi=xi.copy(),
        wall_s=wall,
        seed=seed,
        info=info,
        tau_d=log_dist[sl],
        every=int(log_every),
        completed=int(k_done),
        final_t=float(t_grid[k_done - 1] + periods[k_done - 1]) if k_done else 0.0,
        full=None if not full else FullRate(
            t=t_grid[:k_done].copy(), zeta=full_zeta[:k_done], zeta_d=full_zd[:k_done],
            dof_names=tuple(names), T=T,
        ),
    )  # fmt: skip


def memory_estimate(
    n_steps: int, n: int = 9, substeps: int = 1, channel_width: int = 0, log_every: int = 1
) -> int:
    """Bytes a run of ``n_steps`` needs: logs, full-rate arrays, chunks, result handling.

    Per logged row: ζ, ξ, measured ζ and ξ, τ, τ applied, τ_d (7n), the reference
    (3n) and actuator channels, float64, three times over (the logs, the
    table the files are written from, metrics and figures). Per control step:
    t and the period, plus ζ and ζ_d when ``log_every > 1``.
    """
    rows = -(-int(n_steps) // int(log_every))
    per_row = 8 * (10 * n + channel_width + 1)
    per_step = 24 + (16 * n if log_every > 1 else 0)
    chunk = 4096 * 8 * ((2 * substeps + 1) * n * 3 + 3 * n)
    return int(3 * rows * per_row + 2 * n_steps * per_step + chunk)


def available_memory() -> int | None:
    """The machine's available memory in bytes (``MemAvailable``), or None if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def format_bytes(b: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(b) < 1024 or unit == "PiB":
            return f"{b:.3g} {unit}" if unit != "B" else f"{int(b)} B"
        b /= 1024
    return f"{b:.3g} EiB"  # pragma: no cover
