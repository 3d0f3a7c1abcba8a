"""The closed loop as one numba function: sensing → control → actuation → plant → log.

The simulator uses it when every stage has a *compiled form* (see
:func:`uvms.framework.forms.compiled_forms`); otherwise it runs the Python loop of
:mod:`uvms.sim.simulator`, which calls each stage's ``reset``/``step``. Both
loops call the same numba kernels in the same order, so they give the same
trajectory; numba compiles a kernel into each caller, and fast-math
(reassociation, FMA contraction) may order its arithmetic differently in
each, so the last bits can differ: ``tests/test_compiled_loop.py`` holds
them equal to 1e-12 of each array's scale.

A compiled form is ``(code, ibuf, fbuf)``: an integer naming the law and two
flat parameter buffers (int64, float64), so one compiled loop serves every
run without a compilation per parameter set.

Controllers (``Controller.compiled_form()``) share one layout,
``ibuf = [vt, pred, controlled_0..n-1]`` and ``fbuf = [T, p0(n), p1(n), ...]``,
and keep their state in one float array, ``Controller.compiled_state(state)``
(a copy of the arrays of the state ``reset`` returned, laid end to end):

* ``CTRL_DTDE`` — Eq. (11), :func:`uvms.control.dtde.dtde_law`: p = M̄', K_P,
  K_D; no state.
* ``CTRL_TDC`` — :func:`uvms.control.tdc.tdc_law`: p = M̄, K_P, K_D; state ξ(k−1).
* ``CTRL_TDE`` — :func:`uvms.control.tde.tde_law`: p = M̄, K_P, K_D, α; state
  ξ(k−1), â(k−1).
* ``CTRL_PID`` — :func:`uvms.control.pid.pid_law`: p = K_p, K_i, K_d, T/T_t,
  I limit; state I(k−1), τ_c(k−1).

Sensing: ``SENS_PERFECT`` (the true state) or ``SENS_POOL``
(:func:`uvms.sensing.pool.pool_measure`: noisy, quantised z, ψ, q with
dropouts and filtered-difference velocities; the noise blocks are still drawn
by the stage's generator in Python). Actuation: ``ACT_DIRECT`` (the plant
receives the command; it is also τ(k−1)) or ``ACT_POOL`` (Section III.D:
filter, sign compensator, pseudo-inverse allocation with a thruster failure
switch, drive clamp, anti-windup; :func:`uvms.actuation.pool._apply_pinv`).
A stage with a compiled form provides ``compiled_arrays(state)`` (the arrays
the compiled step works on, sharing the state ``reset`` gave) and
``compiled_done(state, arrays)`` (writes counters back).

The loop runs a bounded range of steps per call (the simulator calls it in
chunks), so Ctrl-C and progress reports still work: a KeyboardInterrupt is
raised between two calls.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..actuation.pool import _apply_pinv
from ..control.dtde import dtde_law
from ..control.pid import pid_law
from ..control.tdc import tdc_law
from ..control.tde import tde_law

# the vocabulary lives in the framework floor; re-exported for old import paths
from ..framework.forms import (  # noqa: F401
    ACT_DIRECT,
    ACT_POOL,
    CTRL_DTDE,
    CTRL_PID,
    CTRL_TDC,
    CTRL_TDE,
    GIMBAL,
    NEED_REFILL,
    NONFINITE,
    OK,
    RUNAWAY,
    SENS_PERFECT,
    SENS_POOL,
    Form,
    compiled_forms,
    direct_arrays,
    dtde_form,
    law_form,
    perfect_arrays,
    plain_form,
    state_array,
)
from ..model import kernels
from ..sensing.pool import pool_measure


@nb.njit(cache=True)
def run_steps(
    k0, k1, c0, method, substeps, ib, fb, limit, zeta, xi, tau_fb,
    ref_c, dist_c, periods, log_every, full,
    log_zeta, log_xi, log_zm, log_xm, log_cmd, log_app, full_zeta,
    ccode, cib, cfb, cst, acode, scode, done, t_grid, sen, act, log_c0, log_c1, log_c2,
):  # fmt: skip
    """Run control steps k0 ≤ k < k1 in place; return ``(k, status)``.

    ``ref_c`` (m, 3, n) and ``dist_c`` (m, 2·substeps + 1, n) are the sampled
    reference and external force (−τ_d) of the chunk starting at step c0.
    ``zeta``, ``xi`` (the true state) and ``tau_fb`` (τ(k−1) as fed back)
    are updated in place; the log arrays get rows k // log_every for
    k % log_every == 0. On a non-finite, runaway or gimbal-lock state it
    stops after that step and returns ``(k, status)`` with status ≠ 0 (the
    codes of :func:`uvms.model.kernels.advance`); ``(k, NEED_REFILL)`` before
    step k if the pool sensors need a new noise block; else ``(k1, 0)``. ``done[0]``
    is the number of steps completed so far (what a Ctrl-C keeps).
    """
    n = zeta.shape[0]
    tau = np.empty(n)
    zm = np.empty(n)
    xm = sen[13]
    tau_app = np.empty(n)
    fbk = np.empty(n)
    n_thr = act[5].shape[0]
    f_out = np.empty(n_thr)
    volts = np.empty(5)
    deficit = np.empty(4)
    ai = act[0]
    af = act[1]
    w = kernels.make_work(n, ib[2])
    if ccode < CTRL_DTDE or ccode > CTRL_PID:
        return k0, -1
    vt = cib[0]
    pred = cib[1]
    controlled = cib[2 : 2 + n]
    T = cfb[0]
    p0 = cfb[1 : 1 + n]
    p1 = cfb[1 + n : 1 + 2 * n]
    p2 = cfb[1 + 2 * n : 1 + 3 * n]
    p3 = cfb[1 + 3 * n : 1 + 4 * n]
    p4 = cfb[1 + 4 * n : 1 + 5 * n]
    s0 = cst[0:n]
    s1 = cst[n : 2 * n]
    for k in range(k0, k1):
        j = k - c0
        r = k // log_every
        logged = k % log_every == 0
        if full:
            full_zeta[k, :] = zeta
        if logged:
            log_zeta[r, :] = zeta
            log_xi[r, :] = xi
        if scode == SENS_POOL:
            if not pool_measure(
                k, zeta, sen[0], sen[1], sen[2], sen[3], sen[4], sen[5], sen[6], sen[7], sen[8],
                sen[9], sen[10], sen[11], sen[12], zm, xm,
            ):  # fmt: skip
                return k, NEED_REFILL
            zs = zm
            xs = xm
        else:  # SENS_PERFECT: the controller sees the true state
            zs = zeta
            xs = xi
        rk = ref_c[j]
        if ccode == CTRL_DTDE:
            dtde_law(vt, p0, p1, p2, T, controlled, pred, zs, xs, rk, tau_fb, tau)
        elif ccode == CTRL_TDC:
            tdc_law(vt, p0, p1, p2, T, controlled, zs, xs, rk, tau_fb, s0, tau)
        elif ccode == CTRL_TDE:
            tde_law(vt, p0, p1, p2, p3, T, controlled, zs, xs, rk, tau_fb, s0, s1, tau)
        else:
            pid_law(vt, p0, p1, p2, p3, p4, T, controlled, zs, xs, rk, tau_fb, s0, s1, tau)
        if acode == ACT_POOL:
            if ai[2] == 0 and t_grid[k] >= af[2]:
                ai[2] = 1  # the failed thruster is stuck at zero from now on
            if ai[2] == 0:
                _apply_pinv(tau, act[2], act[3], act[4], ai[0] != 0, act[5], act[6], act[7],
                            act[8], af[0], af[1], act[13], act[14], act[15], ai[1] != 0,
                            tau_app, fbk, f_out, volts, deficit)  # fmt: skip
            else:
                _apply_pinv(tau, act[2], act[3], act[4], ai[0] != 0, act[9], act[10], act[11],
                            act[12], af[0], af[1], act[13], act[14], act[15], ai[1] != 0,
                            tau_app, fbk, f_out, volts, deficit)  # fmt: skip
            ta = tau_app
        else:  # ACT_DIRECT: applied = fed back = commanded
            ta = tau
        if logged:
            log_zm[r, :] = zs
            log_xm[r, :] = xs
            log_cmd[r, :] = tau
            log_app[r, :] = ta
            if acode == ACT_POOL:
                log_c0[r, :] = f_out
                log_c1[r, :] = volts
                log_c2[r, :] = deficit
        if acode == ACT_POOL:
            tau_fb[:] = fbk
        else:
            tau_fb[:] = tau
        h = periods[k] / substeps
        status = kernels.advance_w(method, zeta, xi, ta, dist_c[j], h, substeps, ib, fb, limit, w)
        if status != 0:
            return k, status
        done[0] = k + 1
    return k1, 0
