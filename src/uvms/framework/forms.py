"""The compiled loop's vocabulary: stage codes, form layouts and their packers.

A stage that the compiled loop (:mod:`uvms.sim.compiled`) can run gives a
*compiled form*, a :class:`Form` ``(code, ints, floats)``: an integer naming
the stage kind and two flat parameter buffers (int64, float64), so one
compiled loop serves every run without a compilation per parameter set.

Controllers share one buffer shape, ``ints = [vt, pred, controlled_0..n-1]``
and ``floats = [T, <one (n,) vector per parameter>]``, and keep their state in
one float array (the arrays of the state ``reset`` returned, laid end to end).
Each law names its slots in a :class:`LawLayout` (:data:`DTDE_LAYOUT`, ...):
the controller packs by name (``LAYOUT.pack(..., K_P=...)``) and the loop reads
by name (``law_vector(floats, n, DTDE_K_P)``), so no slot number is written
twice. The sensing and actuation arrays and ``run_steps``' arguments are named
tuples (:class:`PoolSensingArrays`, :class:`PoolActuationArrays`,
:class:`LoopArgs`, ...), which numba reads by field name.

This module imports no stage and no loop: stages pack their forms with it,
the loop reads them.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

CTRL_DTDE = 1
CTRL_TDC = 2
CTRL_TDE = 3
CTRL_PID = 4
CTRL_CTC = 5
CTRL_SMC = 6
SENS_PERFECT = 0
SENS_POOL = 1
#: the scaled pool sensors on all nine DOFs (:mod:`uvms.sensing.scaled`): the pool
#: kernel on nine channels, then ξ = Jᵀ(ψ_meas) ζ̇
SENS_SCALED = 2
#: the sensors of an ROV-borne arm (:mod:`uvms.sensing.rov`): depth, AHRS, gyro, DVL with
#: inertial aiding and dead reckoning, joint encoders, each at its own rate
SENS_ROV = 3
ACT_DIRECT = 0
ACT_POOL = 1
#: the model file's thrusters and drives (:mod:`uvms.actuation.model_stage`): allocation,
#: thruster lag and deadband, optionally PWM through the thrust curves and their dynamics
ACT_MODEL = 2
#: run_steps status: the pool or ROV sensors need their next noise block (drawn in Python)
NEED_REFILL = -2

#: step status codes, as :func:`uvms.model.kernels.advance` returns them
OK, NONFINITE, RUNAWAY, GIMBAL = 0, 1, 2, 3


class Form(NamedTuple):
    """A stage's compiled form: its kind's code and its parameter buffers."""

    code: int
    ints: np.ndarray
    floats: np.ndarray


def law_form(code: int, vt: int, pred: int, controlled, T: float, *params) -> Form:
    """A controller's form: ``ints = [vt, pred, controlled...]``, ``floats = [T, p...]``."""
    cib = np.concatenate([[vt, pred], np.asarray(controlled, dtype=np.int64)]).astype(np.int64)
    cfb = np.concatenate([[T], *[np.asarray(p, dtype=float) for p in params]]).astype(np.float64)
    return Form(code, cib, cfb)


class LawLayout(NamedTuple):
    """The named slots of a law's compiled form.

    ``params``: one (n,) vector each in ``floats`` after T, in this order;
    ``state``: one (n,) vector each in the state array, in this order.
    """

    code: int
    params: tuple[str, ...]
    state: tuple[str, ...] = ()

    def pack(self, vt: int, pred: int, controlled, T: float, **params) -> Form:
        """The form, with every parameter given by name (exactly those of ``params``)."""
        if set(params) != set(self.params):
            raise TypeError(f"law code {self.code} packs {list(self.params)}, got {sorted(params)}")
        return law_form(self.code, vt, pred, controlled, T, *(params[k] for k in self.params))

    def pack_state(self, **arrays) -> np.ndarray:
        """The state array, every vector given by name (exactly those of ``state``)."""
        if set(arrays) != set(self.state):
            raise TypeError(f"law code {self.code} keeps {list(self.state)}, got {sorted(arrays)}")
        return state_array(*(arrays[k] for k in self.state))

    def slot(self, name: str) -> int:
        """The index of parameter ``name`` (its vector is ``law_vector(floats, n, slot)``)."""
        return self.params.index(name)

    def state_slot(self, name: str) -> int:
        """The index of state vector ``name`` (``state_vector(state, n, slot)``)."""
        return self.state.index(name)


DTDE_LAYOUT = LawLayout(CTRL_DTDE, ("Mbar_prime", "K_P", "K_D"))
TDC_LAYOUT = LawLayout(CTRL_TDC, ("Mbar", "K_P", "K_D"), ("xi_prev",))
TDE_LAYOUT = LawLayout(CTRL_TDE, ("Mbar", "K_P", "K_D", "alpha"), ("xi_prev", "a_hat"))
#: kaw = T/T_t (tracking anti-windup), integral_limit = bound on the integral
PID_LAYOUT = LawLayout(CTRL_PID, ("K_p", "K_i", "K_d", "kaw", "integral_limit"),
                       ("integral", "tau_c"))  # fmt: skip
#: the model-based laws also read their own plant model (:attr:`ControllerArgs.model_ints`);
#: inv_gain = 1 / input_gain (per unit command, e.g. V per N·m of a voltage-driven joint)
CTC_LAYOUT = LawLayout(CTRL_CTC, ("K_P", "K_D", "inv_gain"))
SMC_LAYOUT = LawLayout(CTRL_SMC, ("Lambda", "K", "rho", "c", "inv_gain"))

# slot numbers as module constants: numba freezes them into the compiled loop
DTDE_MBAR_PRIME, DTDE_K_P, DTDE_K_D = (DTDE_LAYOUT.slot(k) for k in DTDE_LAYOUT.params)
TDC_MBAR, TDC_K_P, TDC_K_D = (TDC_LAYOUT.slot(k) for k in TDC_LAYOUT.params)
(TDC_XI_PREV,) = (TDC_LAYOUT.state_slot(k) for k in TDC_LAYOUT.state)
TDE_MBAR, TDE_K_P, TDE_K_D, TDE_ALPHA = (TDE_LAYOUT.slot(k) for k in TDE_LAYOUT.params)
TDE_XI_PREV, TDE_A_HAT = (TDE_LAYOUT.state_slot(k) for k in TDE_LAYOUT.state)
PID_K_P, PID_K_I, PID_K_D, PID_KAW, PID_ILIM = (PID_LAYOUT.slot(k) for k in PID_LAYOUT.params)
PID_INTEGRAL, PID_TAU_C = (PID_LAYOUT.state_slot(k) for k in PID_LAYOUT.state)
CTC_K_P, CTC_K_D, CTC_INV_GAIN = (CTC_LAYOUT.slot(k) for k in CTC_LAYOUT.params)
SMC_LAMBDA, SMC_K, SMC_RHO, SMC_C, SMC_INV_GAIN = (SMC_LAYOUT.slot(k) for k in SMC_LAYOUT.params)


@nb.njit(cache=True)
def law_vector(floats, n, slot):
    """Parameter vector ``slot`` (n,) of a law's ``floats`` (a view)."""
    return floats[1 + slot * n : 1 + (slot + 1) * n]


@nb.njit(cache=True)
def state_vector(state, n, slot):
    """State vector ``slot`` (n,) of a law's state array (a view)."""
    return state[slot * n : (slot + 1) * n]


def dtde_form(vt: int, pred: int, controlled, T: float, mbar_p, kp, kd) -> Form:
    """The DTDE compiled form."""
    return DTDE_LAYOUT.pack(vt, pred, controlled, T, Mbar_prime=mbar_p, K_P=kp, K_D=kd)


def state_array(*arrays) -> np.ndarray:
    """A controller's state arrays laid end to end (float64), for the compiled loop."""
    if not arrays:
        return np.zeros(0)
    return np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays])


_EMPTY_I = np.zeros(0, dtype=np.int64)
_EMPTY_F = np.zeros(0)


def plain_form(code: int) -> Form:
    """The form of a parameter-free stage (perfect sensing, direct actuation)."""
    return Form(code, _EMPTY_I, _EMPTY_F)


class PoolSensingArrays(NamedTuple):
    """What :func:`uvms.sensing.pool.pool_measure` works on (shared with the stage's state).

    ``si`` = [started, any_gap, block_start, dropouts, has_drop, any_hold, numpy_round]
    (``numpy_round``: a reading that rounds to zero keeps its sign, −0.0, as ``np.round``
    gives it; the pool stage's own fast path gives +0.0); ``block`` the
    noise block (rows from sample ``block_start``); ``res``/``inv_res`` the quantisation steps;
    ``idx`` the measured channels whose velocity is estimated; ``measured`` (9,) 0/1;
    ``last_valid``, ``prev``, ``v``, ``gap`` the held readings and filter state;
    ``a``, ``b`` the filter coefficients; ``drop`` (N, len(idx)) the dropout mask;
    ``xm`` the measured ξ (out); ``hold`` (9,) samples between fresh readings and ``held``
    (9,) the readings held (a sensor slower than the loop, e.g. a 10 Hz depth sensor).
    """

    si: np.ndarray
    block: np.ndarray
    res: np.ndarray
    inv_res: np.ndarray
    idx: np.ndarray
    measured: np.ndarray
    last_valid: np.ndarray
    prev: np.ndarray
    v: np.ndarray
    a: np.ndarray
    b: np.ndarray
    gap: np.ndarray
    drop: np.ndarray
    xm: np.ndarray
    hold: np.ndarray
    held: np.ndarray


class LSQArrays(NamedTuple):
    """A bounded-LSQ allocator's reduced problem and its B.

    From :class:`~uvms.actuation.thrusters.BoundedLSQAllocator`: ``_A``, ``weights``,
    ``_P``, ``_eps``, ``_glo``, ``_ghi`` (N), ``_group``, the tolerance ``tol[0]`` and
    iteration cap ``maxit[0]``; empty for the pseudo-inverse allocator.
    """

    B: np.ndarray
    A: np.ndarray
    w: np.ndarray
    P: np.ndarray
    eps: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    group: np.ndarray
    tol: np.ndarray
    maxit: np.ndarray


def empty_lsq() -> LSQArrays:
    """Placeholder LSQ arrays (same types) for the pseudo-inverse allocator."""
    f0 = np.zeros(0)
    m0 = np.zeros((0, 0))
    return LSQArrays(m0, m0, f0, m0, f0, f0, f0, np.zeros(0, dtype=np.int64), np.zeros(1),
                     np.zeros(1, dtype=np.int64))  # fmt: skip


class PoolActuationArrays(NamedTuple):
    """What :func:`uvms.actuation.pool._apply_pinv` works on (shared with the stage's state).

    ``ai`` = [use_filter, anti_windup, failed_now, lsq] (:data:`ACT_I_FILTER`, ...; ``lsq``:
    the bounded-LSQ allocator, ``lsq``/``failed_lsq`` its problem before and after the
    failure, instead of the pseudo-inverse); ``af`` =
    [deadband N, lag, t_fail s] (:data:`ACT_F_DEADBAND`, ...); the allocator's pseudo-inverse,
    B and thrust bounds (N) before and after the failure; ``thrust`` (n_thr,) N; ``k_v``
    N·m per V and ``v_lim`` V of the joint drives.
    """

    ai: np.ndarray
    af: np.ndarray
    K_w: np.ndarray
    filt_a: np.ndarray
    filt_y: np.ndarray
    B_pinv: np.ndarray
    B: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    failed_B_pinv: np.ndarray
    failed_B: np.ndarray
    failed_lo: np.ndarray
    failed_hi: np.ndarray
    thrust: np.ndarray
    k_v: np.ndarray
    v_lim: np.ndarray
    lsq: LSQArrays
    failed_lsq: LSQArrays


ACT_I_FILTER, ACT_I_ANTI_WINDUP, ACT_I_FAILED, ACT_I_LSQ = 0, 1, 2, 3
ACT_F_DEADBAND, ACT_F_LAG, ACT_F_T_FAIL = 0, 1, 2


def perfect_arrays(n: int) -> PoolSensingArrays:
    """Placeholder sensing arrays (same types as the pool's) for SENS_PERFECT."""
    z_i = np.zeros(7, dtype=np.int64)
    f0 = np.zeros(0)
    i0 = np.zeros(0, dtype=np.int64)
    return PoolSensingArrays(z_i, np.zeros((0, 9)), f0, f0, i0, i0, f0, f0, f0, f0, f0, f0,
                             np.zeros((0, 0), dtype=np.bool_), np.zeros(n), i0, f0)  # fmt: skip


def direct_arrays() -> PoolActuationArrays:
    """Placeholder actuation arrays (same types as the pool's) for ACT_DIRECT."""
    f0 = np.zeros(0)
    m0 = np.zeros((0, 4))
    return PoolActuationArrays(np.zeros(4, dtype=np.int64), np.array([0.0, 0.0, np.inf]), f0, f0,
                               f0, m0, m0.T.copy(), f0, f0, m0, m0.T.copy(), f0, f0, f0, f0,
                               f0, empty_lsq(), empty_lsq())  # fmt: skip


class RovSensingArrays(NamedTuple):
    """What :func:`uvms.sensing.rov.rov_measure` works on (copied from and back to the state).

    ``ri`` = [started, dvl_seen, enc_seen, cursor, inertial, nv]: the stage has delivered
    its first sample, the DVL and encoder update counts already used, the next unread entry
    of ``noise``, DVL aiding (1 inertial, 0 hold) and the vehicle DOFs (6 or 4).
    ``rf`` = [T s, noise_scale, dvl_gain, accel_noise m/s²/√Hz, joint cutoff Hz, dvl_t s,
    q_prev_t s]. Per sensor c (depth, attitude, gyro, dvl, encoders, in that order):
    ``c_kind`` 0 reads ζ, 1 reads ξ; its components are ``c_idx[c_start[c]:c_start[c+1]]``
    (indices in ζ or ξ) with ``c_sigma`` (noise-scaled σ), ``c_a`` (Gauss–Markov pole),
    ``c_err`` (error state) and ``c_held`` (held reading) per component; ``c_period`` s,
    ``c_res`` output step, ``c_corr`` correlation time s, ``c_prop`` noise-scaled
    proportional error, ``c_last`` last update instant and ``c_updates`` update count per
    sensor. ``noise`` the block of standard normals drawn by the stage's generator (read
    in order from ``ri[3]``); ``pos_xy``, ``xi_prev``, ``v_est``, ``q_prev``, ``qd_est``,
    ``joint_idx`` the dead-reckoning, aiding and joint-rate state; ``zm``, ``xm`` the
    measured ζ, ξ (out, holding readings between updates).
    """

    ri: np.ndarray
    rf: np.ndarray
    c_kind: np.ndarray
    c_start: np.ndarray
    c_idx: np.ndarray
    c_sigma: np.ndarray
    c_a: np.ndarray
    c_err: np.ndarray
    c_held: np.ndarray
    c_period: np.ndarray
    c_res: np.ndarray
    c_corr: np.ndarray
    c_prop: np.ndarray
    c_last: np.ndarray
    c_updates: np.ndarray
    noise: np.ndarray
    pos_xy: np.ndarray
    xi_prev: np.ndarray
    v_est: np.ndarray
    q_prev: np.ndarray
    qd_est: np.ndarray
    joint_idx: np.ndarray
    zm: np.ndarray
    xm: np.ndarray


ROV_I_STARTED, ROV_I_DVL_SEEN, ROV_I_ENC_SEEN, ROV_I_CURSOR, ROV_I_INERTIAL, ROV_I_NV = range(6)
ROV_F_T, ROV_F_NOISE, ROV_F_DVL_GAIN, ROV_F_ACCEL, ROV_F_CUTOFF, ROV_F_DVL_T, ROV_F_Q_T = range(7)


def no_rov_arrays(n: int) -> RovSensingArrays:
    """Placeholder ROV sensing arrays (same types) for every other sensing code."""
    i0 = np.zeros(0, dtype=np.int64)
    f0 = np.zeros(0)
    return RovSensingArrays(np.zeros(6, dtype=np.int64), np.zeros(7), i0, np.zeros(1, np.int64),
                            i0, f0, f0, f0, f0, f0, f0, f0, f0, i0, i0, f0, np.zeros(2), f0,
                            np.zeros(3), f0, f0, i0, np.zeros(n), np.zeros(n))  # fmt: skip


class ModelActuationArrays(NamedTuple):
    """What :func:`uvms.actuation.model_stage.model_apply` works on (flat: no nested tuple).

    ``mi`` = [anti_windup, pwm_mode, lsq, nvv] (:data:`MOD_I_ANTI_WINDUP`, ...): ``lsq`` the
    bounded-LSQ allocator (its reduced problem in the ``lsq_*`` fields, as
    :class:`LSQArrays`), else the clipped pseudo-inverse ``B_pinv`` within
    ``p_lo``..``p_hi``; ``B`` (nvv, n_thr); ``f_min``, ``f_max`` the thrust limits, N;
    ``decay``, ``mean``, ``deadband`` the first-order lag and deadband of each thruster
    (:class:`~uvms.actuation.thrusters.ThrusterDynamics`) and ``thrust`` its state, N;
    ``torque_limit`` the drives', N·m or N. PWM: thruster j with ``has_curve[j]`` has the
    curve ``cv_grid``/``cv_table`` [``cv_start[j]``:``cv_start[j+1]``] (µs, N at the
    battery voltage) and, if ``lag_nx[j]`` > 0, the exact ZOH thrust dynamics
    ``lag_phi[j]``, ``lag_gamma[j]``, ``lag_c[j]``, ``lag_d[j]`` with state ``lag_x[j]``
    (:class:`~uvms.actuation.pwm.LinearThrustDynamics`). Outputs: ``f`` thrust (N),
    ``pwm`` pulse widths (µs, NaN for a plain thruster), ``deficit`` (nvv,).
    """

    mi: np.ndarray
    B: np.ndarray
    B_pinv: np.ndarray
    p_lo: np.ndarray
    p_hi: np.ndarray
    f_min: np.ndarray
    f_max: np.ndarray
    lsq_B: np.ndarray
    lsq_A: np.ndarray
    lsq_w: np.ndarray
    lsq_P: np.ndarray
    lsq_eps: np.ndarray
    lsq_lo: np.ndarray
    lsq_hi: np.ndarray
    lsq_group: np.ndarray
    lsq_tol: np.ndarray
    lsq_maxit: np.ndarray
    decay: np.ndarray
    mean: np.ndarray
    deadband: np.ndarray
    thrust: np.ndarray
    torque_limit: np.ndarray
    has_curve: np.ndarray
    cv_start: np.ndarray
    cv_grid: np.ndarray
    cv_table: np.ndarray
    lag_nx: np.ndarray
    lag_phi: np.ndarray
    lag_gamma: np.ndarray
    lag_c: np.ndarray
    lag_d: np.ndarray
    lag_x: np.ndarray
    f: np.ndarray
    pwm: np.ndarray
    deficit: np.ndarray


MOD_I_ANTI_WINDUP, MOD_I_PWM, MOD_I_LSQ, MOD_I_NVV = range(4)


def no_model_arrays() -> ModelActuationArrays:
    """Placeholder model actuation arrays (same types) for every other actuation code."""
    i0 = np.zeros(0, dtype=np.int64)
    f0 = np.zeros(0)
    m0 = np.zeros((0, 0))
    return ModelActuationArrays(np.zeros(4, dtype=np.int64), m0, m0, f0, f0, f0, f0, m0, m0, f0,
                                m0, f0, f0, f0, i0, np.zeros(1), np.zeros(1, np.int64), f0, f0,
                                f0, f0, f0, i0, np.zeros(1, np.int64), f0, f0, i0,
                                np.zeros((0, 0, 0)), m0, m0, f0, m0, f0, f0, f0)  # fmt: skip


class PlantArgs(NamedTuple):
    """The plant step: integrator code, substeps, packed plant (``UVMS.packed``), limit."""

    method: int
    substeps: int
    ints: np.ndarray
    floats: np.ndarray
    limit: float


class LoopState(NamedTuple):
    """The true state ζ, ξ (n,), τ(k−1) as fed back (n,), ``done[0]`` = steps completed."""

    zeta: np.ndarray
    xi: np.ndarray
    tau_fb: np.ndarray
    done: np.ndarray


class ChunkInputs(NamedTuple):
    """One chunk's reference (m, 3, n) and external force (m, 2·substeps + 1, n) from step
    ``c0``; every step's period (N,) and start time (N,), s."""

    c0: int
    ref: np.ndarray
    dist: np.ndarray
    periods: np.ndarray
    t_grid: np.ndarray


class LogArrays(NamedTuple):
    """The log: rows k // every for k % every == 0; ``full_zeta`` every step if ``full``;
    ``channels`` the actuation's (thrust, volts, wrench deficit) or empty."""

    every: int
    full: bool
    zeta: np.ndarray
    xi: np.ndarray
    zeta_meas: np.ndarray
    xi_meas: np.ndarray
    tau_cmd: np.ndarray
    tau_applied: np.ndarray
    full_zeta: np.ndarray
    thrust: np.ndarray
    volts: np.ndarray
    deficit: np.ndarray


class ControllerArgs(NamedTuple):
    """A controller's form, its state array and the plant model it evaluates.

    ``model_ints``, ``model_floats``: the packed model (``UVMS.packed``) of a
    model-based law (CTC, SMC: the plant with its model-error factors, from the
    controller's ``compiled_model()``); the true plant's for every other law,
    which does not read them (same array types: one compiled loop).
    """

    code: int
    ints: np.ndarray
    floats: np.ndarray
    state: np.ndarray
    model_ints: np.ndarray
    model_floats: np.ndarray


def controller_model(controller, plant) -> tuple[np.ndarray, np.ndarray]:
    """The packed model the compiled loop gives ``controller``: its ``compiled_model()``
    if it has one (a model-based law), else the plant's (unread)."""
    get = getattr(controller, "compiled_model", None)
    return get() if callable(get) else plant.packed


class SensingArgs(NamedTuple):
    """A sensing code and its arrays: ``arrays`` those of the pool kinds (placeholders
    otherwise), ``rov`` those of :data:`SENS_ROV` (placeholders otherwise)."""

    code: int
    arrays: PoolSensingArrays
    rov: RovSensingArrays


class ActuationArgs(NamedTuple):
    """An actuation code and its arrays: ``arrays`` those of :data:`ACT_POOL`
    (placeholders otherwise), ``model`` those of :data:`ACT_MODEL` (placeholders otherwise)."""

    code: int
    arrays: PoolActuationArrays
    model: ModelActuationArrays


def sensing_args(code: int, arrays, n: int) -> SensingArgs:
    """The :class:`SensingArgs` of a stage whose ``compiled_arrays`` gave ``arrays``
    (None for :data:`SENS_PERFECT`), with placeholders in the other slot."""
    if isinstance(arrays, RovSensingArrays):
        return SensingArgs(code, perfect_arrays(n), arrays)
    pool = perfect_arrays(n) if arrays is None else PoolSensingArrays(*arrays)
    return SensingArgs(code, pool, no_rov_arrays(n))


def actuation_args(code: int, arrays) -> ActuationArgs:
    """The :class:`ActuationArgs` of a stage whose ``compiled_arrays`` gave ``arrays``
    (None for :data:`ACT_DIRECT`), with placeholders in the other slot."""
    if isinstance(arrays, ModelActuationArrays):
        return ActuationArgs(code, direct_arrays(), arrays)
    pool = direct_arrays() if arrays is None else PoolActuationArrays(*arrays)
    return ActuationArgs(code, pool, no_model_arrays())


def compiled_forms(controller, actuation, sensing):
    """The ``(controller, actuation, sensing)`` compiled forms, or None if any stage has none.

    A stage has a compiled form when its class provides ``compiled_form()``
    returning one and does not override the Python ``step``/``apply``/``measure``
    the form stands for (so a user's subclass runs through the Python loop).
    """
    forms = []
    for stage in (controller, actuation, sensing):
        get = getattr(stage, "compiled_form", None)
        form = get() if callable(get) else None
        if stage is controller and not callable(getattr(stage, "compiled_state", None)):
            form = None
        if form is None:
            return None
        forms.append(form)
    return tuple(forms)
