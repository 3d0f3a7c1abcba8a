"""The closed loop as one numba function: sensing → control → actuation → plant → log.

The simulator uses it when every stage has a *compiled form* (see
:func:`uvms.framework.forms.compiled_forms`); otherwise it runs the Python loop of
:mod:`uvms.sim.simulator`, which calls each stage's ``reset``/``step``. Both
loops call the same numba kernels in the same order, so they give the same
trajectory; numba compiles a kernel into each caller, and fast-math
(reassociation, FMA contraction) may order its arithmetic differently in
each, so the last bits can differ: ``tests/test_compiled_loop.py`` holds
them equal to 1e-12 of each array's scale.

A compiled form is a :class:`~uvms.framework.forms.Form` ``(code, ints,
floats)``: an integer naming the law and two flat parameter buffers (int64,
float64), so one compiled loop serves every run without a compilation per
parameter set. Each law's slots are named by its
:class:`~uvms.framework.forms.LawLayout`, packed by name in the controller and
read by name here (``law_vector(floats, n, DTDE_K_P)``):

* ``CTRL_DTDE`` — Eq. (11), :func:`uvms.control.dtde.dtde_law`: M̄', K_P,
  K_D; no state.
* ``CTRL_TDC`` — :func:`uvms.control.tdc.tdc_law`: M̄, K_P, K_D; state ξ(k−1).
* ``CTRL_TDE`` — :func:`uvms.control.tde.tde_law`: M̄, K_P, K_D, α; state
  ξ(k−1), â(k−1).
* ``CTRL_PID`` — :func:`uvms.control.pid.pid_law`: K_p, K_i, K_d, T/T_t,
  I limit; state I(k−1), τ_c(k−1).
* ``CTRL_CTC`` — :func:`uvms.control.ctc.ctc_law`: K_P, K_D, 1/input_gain; no
  state; M̂(ζ) and f̂(ζ, ξ) from the controller's own model
  (``ControllerArgs.model_ints``/``model_floats``, its ``compiled_model()``).
* ``CTRL_SMC`` — :func:`uvms.control.smc.smc_law`: Λ, K, ρ, c, 1/input_gain; no
  state; the same model arguments.

Sensing: ``SENS_PERFECT`` (the true state) or ``SENS_POOL``
(:func:`uvms.sensing.pool.pool_measure`: noisy, quantised z, ψ, q with
dropouts, held readings and filtered-difference velocities; the noise blocks are
still drawn by the stage's generator in Python) or ``SENS_SCALED`` (the scaled
pool sensors on nine DOFs, :mod:`uvms.sensing.scaled`: the same kernel on nine
channels, then ξ = Jᵀ(ψ_meas) ζ̇). Actuation: ``ACT_DIRECT`` (the plant
receives the command; it is also τ(k−1)) or ``ACT_POOL`` (Section III.D:
filter, sign compensator, pseudo-inverse allocation with a thruster failure
switch, drive clamp, anti-windup; :func:`uvms.actuation.pool._apply_pinv`, or
with the bounded-LSQ allocator :func:`uvms.actuation.pool._apply_lsq`).
``SENS_ROV`` (the sensors of an ROV-borne arm, :func:`uvms.sensing.rov.rov_measure`:
depth, AHRS, gyro, DVL and encoders each at its own rate, sample-and-hold, DVL aiding
and dead reckoning, filtered joint rates; its standard normals are drawn by the stage's
generator in Python in blocks, read in the order the Python stage draws them, and a block
that runs short stops the call with ``NEED_REFILL``, as for the pool sensors).
``ACT_MODEL`` (the model file's thrusters and drives,
:func:`uvms.actuation.model_stage.model_apply`: bounded-LSQ or clipped pseudo-inverse
allocation, thruster lag and deadband, drive torque limits, and with PWM thrusters the
inverse thrust curve to an integer µs, the forward curve and the exact ZOH thrust
dynamics; its ``pwm`` channel is logged in the ``volts`` slot of :class:`LogArrays`).
A stage with a compiled form provides ``compiled_arrays(state)`` (the named
arrays the compiled step works on, :class:`~uvms.framework.forms.PoolSensingArrays`,
:class:`~uvms.framework.forms.RovSensingArrays`,
:class:`~uvms.framework.forms.PoolActuationArrays` or
:class:`~uvms.framework.forms.ModelActuationArrays`, sharing or copying the state
``reset`` gave) and ``compiled_done(state, arrays)`` (writes counters and copied state
back); a sensing stage with noise blocks also ``compiled_refill(state, arrays, k)``.

The loop runs a bounded range of steps per call (the simulator calls it in
chunks), so Ctrl-C and progress reports still work: a KeyboardInterrupt is
raised between two calls.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..actuation.model_stage import model_apply
from ..actuation.pool import _apply_lsq, _apply_pinv
from ..control.ctc import ctc_law
from ..control.dtde import dtde_law
from ..control.pid import pid_law
from ..control.smc import smc_law
from ..control.tdc import tdc_law
from ..control.tde import tde_law

# the vocabulary lives in the framework floor; re-exported for old import paths
from ..framework.forms import (  # noqa: F401
    ACT_DIRECT,
    ACT_F_DEADBAND,
    ACT_F_LAG,
    ACT_F_T_FAIL,
    ACT_I_ANTI_WINDUP,
    ACT_I_FAILED,
    ACT_I_FILTER,
    ACT_I_LSQ,
    ACT_MODEL,
    ACT_POOL,
    CTC_INV_GAIN,
    CTC_K_D,
    CTC_K_P,
    CTRL_CTC,
    CTRL_DTDE,
    CTRL_PID,
    CTRL_SMC,
    CTRL_TDC,
    CTRL_TDE,
    DTDE_K_D,
    DTDE_K_P,
    DTDE_MBAR_PRIME,
    GIMBAL,
    NEED_REFILL,
    NONFINITE,
    OK,
    PID_ILIM,
    PID_INTEGRAL,
    PID_K_D,
    PID_K_I,
    PID_K_P,
    PID_KAW,
    PID_TAU_C,
    RUNAWAY,
    SENS_PERFECT,
    SENS_POOL,
    SENS_ROV,
    SENS_SCALED,
    SMC_C,
    SMC_INV_GAIN,
    SMC_K,
    SMC_LAMBDA,
    SMC_RHO,
    TDC_K_D,
    TDC_K_P,
    TDC_MBAR,
    TDC_XI_PREV,
    TDE_A_HAT,
    TDE_ALPHA,
    TDE_K_D,
    TDE_K_P,
    TDE_MBAR,
    TDE_XI_PREV,
    ActuationArgs,
    ChunkInputs,
    ControllerArgs,
    Form,
    LogArrays,
    LoopState,
    ModelActuationArrays,
    PlantArgs,
    PoolActuationArrays,
    PoolSensingArrays,
    RovSensingArrays,
    SensingArgs,
    actuation_args,
    compiled_forms,
    controller_model,
    direct_arrays,
    dtde_form,
    law_form,
    law_vector,
    no_model_arrays,
    no_rov_arrays,
    perfect_arrays,
    plain_form,
    sensing_args,
    state_array,
    state_vector,
)
from ..model import kernels
from ..sensing.pool import pool_measure
from ..sensing.rov import rov_measure
from ..sensing.scaled import body_velocity_from_rates


@nb.njit(cache=True)
def run_steps(k0, k1, plant, state, chunk, log, ctrl, sens, act):
    """Run control steps k0 ≤ k < k1 in place; return ``(k, status)``.

    Arguments are the named tuples of :mod:`uvms.framework.forms`: ``plant``
    (:class:`PlantArgs`), ``state`` (:class:`LoopState`: ζ, ξ and τ(k−1) as fed
    back, updated in place), ``chunk`` (:class:`ChunkInputs`: the sampled
    reference and external force −τ_d of the chunk starting at step ``c0``),
    ``log`` (:class:`LogArrays`: rows k // every for k % every == 0), ``ctrl``
    (:class:`ControllerArgs`), ``sens`` (:class:`SensingArgs`), ``act``
    (:class:`ActuationArgs`). On a non-finite, runaway or gimbal-lock state it
    stops after that step and returns ``(k, status)`` with status ≠ 0 (the codes
    of :func:`uvms.model.kernels.advance`); ``(k, NEED_REFILL)`` before step k if
    the pool sensors need a new noise block; else ``(k1, 0)``. ``state.done[0]``
    is the number of steps completed so far (what a Ctrl-C keeps).
    """
    zeta = state.zeta
    xi = state.xi
    tau_fb = state.tau_fb
    n = zeta.shape[0]
    tau = np.empty(n)
    zm = np.empty(n)
    sa = sens.arrays
    xm = sa.xm
    tau_app = np.empty(n)
    fbk = np.empty(n)
    aa = act.arrays
    n_thr = aa.B_pinv.shape[0]
    f_out = np.empty(n_thr)
    volts = np.empty(5)
    deficit = np.empty(4)
    ai = aa.ai
    af = aa.af
    w = kernels.make_work(n, plant.ints[2])
    ccode = ctrl.code
    if ccode < CTRL_DTDE or ccode > CTRL_SMC:
        return k0, -1
    vt = ctrl.ints[0]
    pred = ctrl.ints[1]
    controlled = ctrl.ints[2 : 2 + n]
    cf = ctrl.floats
    cs = ctrl.state
    T = cf[0]
    # each law's parameters and state by name (views, made once per call)
    d_mbar_p = law_vector(cf, n, DTDE_MBAR_PRIME)
    d_kp = law_vector(cf, n, DTDE_K_P)
    d_kd = law_vector(cf, n, DTDE_K_D)
    c_mbar = law_vector(cf, n, TDC_MBAR)
    c_kp = law_vector(cf, n, TDC_K_P)
    c_kd = law_vector(cf, n, TDC_K_D)
    c_xi_prev = state_vector(cs, n, TDC_XI_PREV)
    e_mbar = law_vector(cf, n, TDE_MBAR)
    e_kp = law_vector(cf, n, TDE_K_P)
    e_kd = law_vector(cf, n, TDE_K_D)
    e_alpha = law_vector(cf, n, TDE_ALPHA)
    e_xi_prev = state_vector(cs, n, TDE_XI_PREV)
    e_a_hat = state_vector(cs, n, TDE_A_HAT)
    p_kp = law_vector(cf, n, PID_K_P)
    p_ki = law_vector(cf, n, PID_K_I)
    p_kd = law_vector(cf, n, PID_K_D)
    p_kaw = law_vector(cf, n, PID_KAW)
    p_ilim = law_vector(cf, n, PID_ILIM)
    p_integral = state_vector(cs, n, PID_INTEGRAL)
    p_tau_c = state_vector(cs, n, PID_TAU_C)
    m_kp = law_vector(cf, n, CTC_K_P)
    m_kd = law_vector(cf, n, CTC_K_D)
    m_inv_gain = law_vector(cf, n, CTC_INV_GAIN)
    s_lam = law_vector(cf, n, SMC_LAMBDA)
    s_k = law_vector(cf, n, SMC_K)
    s_rho = law_vector(cf, n, SMC_RHO)
    s_c = law_vector(cf, n, SMC_C)
    s_inv_gain = law_vector(cf, n, SMC_INV_GAIN)
    model = (ctrl.model_ints, ctrl.model_floats)
    every = log.every
    for k in range(k0, k1):
        j = k - chunk.c0
        r = k // every
        logged = k % every == 0
        if log.full:
            log.full_zeta[k, :] = zeta
        if logged:
            log.zeta[r, :] = zeta
            log.xi[r, :] = xi
        if sens.code == SENS_POOL or sens.code == SENS_SCALED:
            if not pool_measure(
                k, zeta, sa.si, sa.block, sa.res, sa.inv_res, sa.idx, sa.measured,
                sa.last_valid, sa.prev, sa.v, sa.a, sa.b, sa.gap, sa.drop, zm, xm, sa.hold,
                sa.held,
            ):  # fmt: skip
                return k, NEED_REFILL
            if sens.code == SENS_SCALED:
                body_velocity_from_rates(zm, xm)
            zs = zm
            xs = xm
        elif sens.code == SENS_ROV:
            if not rov_measure(k, zeta, xi, sens.rov):
                return k, NEED_REFILL
            zs = sens.rov.zm
            xs = sens.rov.xm
        else:  # SENS_PERFECT: the controller sees the true state
            zs = zeta
            xs = xi
        rk = chunk.ref[j]
        if ccode == CTRL_DTDE:
            dtde_law(vt, d_mbar_p, d_kp, d_kd, T, controlled, pred, zs, xs, rk, tau_fb, tau)
        elif ccode == CTRL_TDC:
            tdc_law(vt, c_mbar, c_kp, c_kd, T, controlled, zs, xs, rk, tau_fb, c_xi_prev, tau)
        elif ccode == CTRL_TDE:
            tde_law(vt, e_mbar, e_kp, e_kd, e_alpha, T, controlled, zs, xs, rk, tau_fb,
                    e_xi_prev, e_a_hat, tau)  # fmt: skip
        elif ccode == CTRL_PID:
            pid_law(vt, p_kp, p_ki, p_kd, p_kaw, p_ilim, T, controlled, zs, xs, rk, tau_fb,
                    p_integral, p_tau_c, tau)  # fmt: skip
        elif ccode == CTRL_CTC:
            ctc_law(vt, model, m_kp, m_kd, controlled, m_inv_gain, zs, xs, rk, tau)
        else:
            smc_law(vt, model, s_lam, s_k, s_rho, s_c, controlled, s_inv_gain, zs, xs, rk, tau)
        if act.code == ACT_POOL:
            if ai[ACT_I_FAILED] == 0 and chunk.t_grid[k] >= af[ACT_F_T_FAIL]:
                ai[ACT_I_FAILED] = 1  # the failed thruster is stuck at zero from now on
            if ai[ACT_I_LSQ] != 0:  # the bounded-LSQ allocator
                _apply_lsq(tau, aa.K_w, aa.filt_a, aa.filt_y, ai[ACT_I_FILTER] != 0,
                           aa.lsq if ai[ACT_I_FAILED] == 0 else aa.failed_lsq, af[ACT_F_DEADBAND],
                           af[ACT_F_LAG], aa.thrust, aa.k_v, aa.v_lim, ai[ACT_I_ANTI_WINDUP] != 0,
                           tau_app, fbk, f_out, volts, deficit)  # fmt: skip
            elif ai[ACT_I_FAILED] == 0:
                _apply_pinv(tau, aa.K_w, aa.filt_a, aa.filt_y, ai[ACT_I_FILTER] != 0, aa.B_pinv,
                            aa.B, aa.lo, aa.hi, af[ACT_F_DEADBAND], af[ACT_F_LAG], aa.thrust,
                            aa.k_v, aa.v_lim, ai[ACT_I_ANTI_WINDUP] != 0, tau_app, fbk, f_out,
                            volts, deficit)  # fmt: skip
            else:
                _apply_pinv(tau, aa.K_w, aa.filt_a, aa.filt_y, ai[ACT_I_FILTER] != 0,
                            aa.failed_B_pinv, aa.failed_B, aa.failed_lo, aa.failed_hi,
                            af[ACT_F_DEADBAND], af[ACT_F_LAG], aa.thrust, aa.k_v, aa.v_lim,
                            ai[ACT_I_ANTI_WINDUP] != 0, tau_app, fbk, f_out, volts,
                            deficit)  # fmt: skip
            ta = tau_app
        elif act.code == ACT_MODEL:
            model_apply(tau, act.model, tau_app, fbk)
            ta = tau_app
        else:  # ACT_DIRECT: applied = fed back = commanded
            ta = tau
        if logged:
            log.zeta_meas[r, :] = zs
            log.xi_meas[r, :] = xs
            log.tau_cmd[r, :] = tau
            log.tau_applied[r, :] = ta
            if act.code == ACT_POOL:
                log.thrust[r, :] = f_out
                log.volts[r, :] = volts
                log.deficit[r, :] = deficit
            elif act.code == ACT_MODEL:
                log.thrust[r, :] = act.model.f
                if log.volts.shape[1] != 0:  # the pwm channel (µs)
                    log.volts[r, :] = act.model.pwm
                log.deficit[r, :] = act.model.deficit
        if act.code == ACT_POOL or act.code == ACT_MODEL:
            tau_fb[:] = fbk
        else:
            tau_fb[:] = tau
        h = chunk.periods[k] / plant.substeps
        status = kernels.advance_w(plant.method, zeta, xi, ta, chunk.dist[j], h, plant.substeps,
                                   plant.ints, plant.floats, plant.limit, w)  # fmt: skip
        if status != 0:
            return k, status
        state.done[0] = k + 1
    return k1, 0
