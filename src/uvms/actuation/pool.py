"""The pool vehicle's actuation chain, Section III.D and V.A, as one Actuation stage.

The controller's command τ (9,) is in *controller units*: N and N·m for the
vehicle DOFs [X, Y, Z, N], volts for the five joint drives (Section V's gains
are in volts). Per sample:

1. ``τ_f = filter(τ)``: first-order low-pass (optional), Section III.D;
2. ``τ_c = τ_f + K_w·sgn(τ_f)``: the sign compensator, Eq. (23);
3. vehicle: thrusts ``f = alloc(τ_c[:4])`` within [f_min, f_max] per thruster
   (u = B⁺τ, Eq. 24, then clip; or bounded least squares), the wrench the
   plant gets is ``B·f``; joints: volts clamped to ±5 V, torque
   ``k_V·V`` (stall torque per volt; the back-EMF part −b·q̇ is carried by
   the plant as joint damping, so it is exact within the step);
4. anti-windup: the controller's τ(k−1) is what was *realised*, minus the
   compensator: ``[B·f, V_clamped] − K_w·sgn(τ_f)``, i.e. τ_f itself while
   nothing saturates and its saturated value when something does. With
   ``anti_windup=False`` the unsaturated τ_f is fed back instead (the
   wind-up the paper warns against; kept for the comparison test).

Channels logged: ``thrust`` (n_thr,) N, ``volts`` (5,) V, ``wrench_deficit``
(4,) N / N·m = commanded minus achieved vehicle wrench.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..errors import ConfigError, ShapeError
from ..framework.forms import (
    ACT_I_FAILED,
    ACT_POOL,
    LSQArrays,
    PoolActuationArrays,
    empty_lsq,
    plain_form,
)
from ..framework.specs import ActuationSpec
from ..framework.stages import Actuation
from ..model.files import read
from .config import ActuationConfig
from .filters import FirstOrderFilter
from .motors import paper_joint_drives
from .thrusters import (
    BoundedLSQAllocator,
    PseudoInverseAllocator,
    _bounded_lsq_one,
    thrusters_from_model,
)


@nb.njit(cache=True)
def _shape_command(tau_cmd, K_w, filt_a, filt_y, use_filter):
    """III.D: first-order filter (state ``filt_y``) and sign compensator K_w sgn(x).
    Returns (x filtered, cmd = x + comp, comp), shape (9,) each."""
    x = np.empty(9)
    cmd = np.empty(9)
    comp = np.empty(9)
    for i in range(9):
        xi = tau_cmd[i]
        if use_filter:
            filt_y[i] = filt_a[i] * filt_y[i] + (1.0 - filt_a[i]) * xi
            xi = filt_y[i]
        x[i] = xi
        sg = 1.0 if xi > 0.0 else (-1.0 if xi < 0.0 else 0.0)
        comp[i] = K_w[i] * sg
        cmd[i] = xi + comp[i]
    return x, cmd, comp


@nb.njit(cache=True)
def _thrusters_and_joints(
    f_cmd, B, x, cmd, comp, deadband, lag, thrust, kv, vlim, anti_windup,
    tau_app, fb, f_out, volts, deficit,
):  # fmt: skip
    """Allocated thrusts f_cmd (N) through deadband and lag to the applied wrench B f;
    joint volts clipped to ±vlim; the anti-windup feedback."""
    n_thr = f_cmd.shape[0]
    for j in range(n_thr):
        s = f_cmd[j]
        if deadband > 0.0 and abs(s) < deadband:
            s = 0.0
        if lag > 0.0:
            thrust[j] = lag * thrust[j] + (1.0 - lag) * s
            s = thrust[j]
        f_out[j] = s
    for c in range(4):
        w = 0.0
        for j in range(n_thr):
            w += B[c, j] * f_out[j]
        tau_app[c] = w
        deficit[c] = cmd[c] - w
        fb[c] = w - comp[c] if anti_windup else x[c]
    for j in range(5):
        v = min(max(cmd[4 + j], -vlim[j]), vlim[j])
        volts[j] = v
        tau_app[4 + j] = kv[j] * v
        fb[4 + j] = v - comp[4 + j] if anti_windup else x[4 + j]


@nb.njit(cache=True)
def _apply_pinv(
    tau_cmd, K_w, filt_a, filt_y, use_filter, P, B, lo, hi, deadband, lag, thrust, kv, vlim,
    anti_windup, tau_app, fb, f_out, volts, deficit,
):  # fmt: skip
    """Compiled twin of :meth:`PoolActuation.apply` for the pseudo-inverse allocator."""
    x, cmd, comp = _shape_command(tau_cmd, K_w, filt_a, filt_y, use_filter)
    n_thr = P.shape[0]
    f_cmd = np.empty(n_thr)
    for j in range(n_thr):
        s = 0.0
        for c in range(4):
            s += P[j, c] * cmd[c]
        f_cmd[j] = min(max(s, lo[j]), hi[j])
    _thrusters_and_joints(f_cmd, B, x, cmd, comp, deadband, lag, thrust, kv, vlim, anti_windup,
                          tau_app, fb, f_out, volts, deficit)  # fmt: skip


@nb.njit(cache=True)
def _apply_lsq(
    tau_cmd, K_w, filt_a, filt_y, use_filter, L, deadband, lag, thrust, kv, vlim, anti_windup,
    tau_app, fb, f_out, volts, deficit,
):  # fmt: skip
    """Compiled twin of :meth:`PoolActuation.apply_reference` for the bounded-LSQ allocator
    (``L``: :class:`~uvms.framework.forms.LSQArrays`)."""
    x, cmd, comp = _shape_command(tau_cmd, K_w, filt_a, filt_y, use_filter)
    f_cmd, _ = _bounded_lsq_one(cmd[:4], L.B, L.A, L.w, L.P, L.eps, L.lo, L.hi, L.group,
                                L.tol[0], L.maxit[0])  # fmt: skip
    _thrusters_and_joints(f_cmd, L.B, x, cmd, comp, deadband, lag, thrust, kv, vlim,
                          anti_windup, tau_app, fb, f_out, volts, deficit)  # fmt: skip


def _lsq_arrays(al) -> LSQArrays:
    """The compiled loop's copy of a :class:`BoundedLSQAllocator`'s reduced problem."""
    c = [np.array(x, dtype=float, order="C") for x in (al._Bc, al._A, al.weights, al._P, al._eps,
                                                      al._glo, al._ghi)]  # fmt: skip
    P = c[3].reshape(c[1].shape[1], c[1].shape[0])
    return LSQArrays(c[0], c[1], c[2], P, c[4], c[5], c[6], np.array(al._group, dtype=np.int64),
                     np.array([al._tol]), np.array([al._maxit], dtype=np.int64))  # fmt: skip


@dataclass
class PoolActuationState:
    filt: object
    allocator: object
    failed_now: bool = False
    thrust: np.ndarray | None = None


class PoolActuation(Actuation):
    """Filter → sign compensator → thrust allocation / drive clamp, with anti-windup.

    Parameters
    ----------
    allocator : a thruster allocator (``allocate(τ_v (4,)) -> (f, τ_achieved)``,
        ``with_failed(mask)``), e.g. :class:`~uvms.actuation.thrusters.PseudoInverseAllocator`.
    drives : :class:`~uvms.actuation.motors.JointDrives` (volts → torque).
    K_w : (9,) sign-compensator gains in controller units.
    filt : optional :class:`~uvms.actuation.filters.FirstOrderFilter` over 9 channels.
    anti_windup : feed back the realised command (True, Section III.D) or the
        unsaturated one (False).
    failure : optional ``(thruster_index, t_fail)``: that thruster is stuck at
        zero from ``t_fail`` s on, and the allocator reallocates over the rest.
    thruster_time_constant : s, first-order lag of each thruster's force
        (0: instant); ``deadband`` N: commands smaller than this give no thrust.
    compiled : use the numba twin of :meth:`apply_reference` for the
        pseudo-inverse allocator (tested equal to it).
    """

    def __init__(
        self,
        allocator,
        drives,
        K_w,
        *,
        filt=None,
        anti_windup: bool = True,
        failure: tuple[int, float] | None = None,
        T: float | None = None,
        thruster_time_constant: float = 0.0,
        deadband: float = 0.0,
        compiled: bool = True,
    ):
        kw = np.asarray(K_w, dtype=float)
        if kw.shape != (9,) or np.any(kw < 0) or not np.all(np.isfinite(kw)):
            raise ShapeError(f"K_w must be 9 finite numbers >= 0, got {K_w!r}")
        self.allocator = allocator
        self.drives = drives
        self.K_w = kw
        self.filt = filt
        self.anti_windup = bool(anti_windup)
        n_thr = allocator.n_thrusters
        if failure is not None:
            idx, t_fail = failure
            if not (0 <= int(idx) < n_thr):
                raise ConfigError(f"failure thruster index must be in [0, {n_thr - 1}], got {idx}")
            mask = np.zeros(n_thr, dtype=bool)
            mask[int(idx)] = True
            self._failed_alloc = allocator.with_failed(mask)
            self._t_fail = float(t_fail)
        else:
            self._failed_alloc = None
            self._t_fail = np.inf
        if thruster_time_constant < 0 or deadband < 0:
            raise ConfigError("thruster_time_constant and deadband must be >= 0")
        if thruster_time_constant > 0 and T is None:
            raise ConfigError("thruster dynamics need the sample time T")
        self._lag = (
            0.0
            if thruster_time_constant == 0
            else float(np.exp(-float(T) / thruster_time_constant))
        )
        self.deadband = float(deadband)
        self._kv = np.asarray(drives.stall_torque_per_volt, dtype=float)
        self._vlim = np.asarray(drives.command_limit, dtype=float)
        self.channels = {"thrust": n_thr, "volts": 5, "wrench_deficit": 4}
        self.compiled = bool(compiled)
        self._filt_a = np.zeros(9) if filt is None else np.asarray(filt.a, float) * np.ones(9)
        self._no_filter = np.zeros(9)

    def compiled_form(self):
        """The form for :mod:`uvms.sim.compiled`, or None (an allocator other than the
        pseudo-inverse and the bounded LSQ, or an overridden ``apply``)."""
        kinds = {type(self.allocator), type(self._failed_alloc or self.allocator)}
        if (not self.compiled or type(self).apply is not PoolActuation.apply
                or not (kinds <= {PseudoInverseAllocator} or kinds <= {BoundedLSQAllocator})
                or type(self).apply_reference is not PoolActuation.apply_reference):  # fmt: skip
            return None
        return plain_form(ACT_POOL)

    def compiled_arrays(self, state):
        """The parameter and state arrays of :func:`_apply_pinv` (state shared with ``state``)."""
        al = self.allocator
        fa = self._failed_alloc or al
        lsq = isinstance(al, BoundedLSQAllocator)
        use_filter = self.filt is not None
        ai = np.array([int(use_filter), int(self.anti_windup), int(state.failed_now), int(lsq)],
                      dtype=np.int64)  # fmt: skip
        af = np.array([self.deadband, self._lag, self._t_fail])
        filt_y = state.filt if use_filter else np.zeros(9)
        if lsq:  # the pseudo-inverse slots only give the thruster count
            z = np.zeros((al.n_thrusters, al.n_wrench))
            pinv = (z, al.B, al.f_min, al.f_max, z, fa.B, fa.f_min, fa.f_max)
        else:
            pinv = (al.B_pinv, al.B, al._lo, al._hi, fa.B_pinv, fa.B, fa._lo, fa._hi)
        c = [np.array(x, dtype=float, order="C") for x in (self.K_w, self._filt_a, *pinv,
                                                          self._kv, self._vlim)]  # fmt: skip
        L = (_lsq_arrays(al), _lsq_arrays(fa)) if lsq else (empty_lsq(), empty_lsq())
        return PoolActuationArrays(ai, af, c[0], c[1], filt_y, *c[2:10], state.thrust, c[10], c[11],
                                   *L)  # fmt: skip

    def compiled_done(self, state, arrays):
        """Write the compiled loop's failure switch back into ``state``."""
        if arrays.ai[ACT_I_FAILED] and not state.failed_now:
            state.allocator = self._failed_alloc
            state.failed_now = True

    def reset(self):
        f = self.filt.reset() if self.filt is not None else None
        return PoolActuationState(
            filt=f, allocator=self.allocator, thrust=np.zeros(self.allocator.n_thrusters)
        )

    def _update_failure(self, state, t: float) -> None:
        if not state.failed_now and t >= self._t_fail:
            state.allocator = self._failed_alloc
            state.failed_now = True

    def apply(self, state, tau_cmd, t):
        self._update_failure(state, t)
        if self.compiled and hasattr(state.allocator, "B_pinv"):
            return self._apply_compiled(state, tau_cmd)
        return self.apply_reference(state, tau_cmd, t)

    def _apply_compiled(self, state, tau_cmd):
        al = state.allocator
        n_thr = al.n_thrusters
        tau_app, fb = np.empty(9), np.empty(9)
        f, volts, deficit = np.empty(n_thr), np.empty(5), np.empty(4)
        use_filter = self.filt is not None
        _apply_pinv(
            tau_cmd, self.K_w, self._filt_a, state.filt if use_filter else self._no_filter,
            use_filter, al.B_pinv, al.B, al._lo, al._hi, self.deadband, self._lag,
            state.thrust, self._kv, self._vlim, self.anti_windup, tau_app, fb, f, volts, deficit,
        )  # fmt: skip
        return tau_app, fb, (f, volts, deficit)

    def apply_reference(self, state, tau_cmd, t):
        """The readable numpy path (and the one for the bounded LSQ allocator)."""
        self._update_failure(state, t)
        x = self.filt.apply(state.filt, tau_cmd) if self.filt is not None else tau_cmd
        comp = self.K_w * np.sign(x)
        cmd = x + comp
        f_cmd, _ = state.allocator.allocate(cmd[:4])
        if self.deadband > 0:
            f_cmd = np.where(np.abs(f_cmd) < self.deadband, 0.0, f_cmd)
        if self._lag > 0:
            state.thrust = self._lag * state.thrust + (1.0 - self._lag) * f_cmd
            f = state.thrust.copy()
        else:
            f = f_cmd
        wrench = state.allocator.B @ f
        volts = np.clip(cmd[4:], -self._vlim, self._vlim)
        tau_app = np.empty(9)
        tau_app[:4] = wrench
        tau_app[4:] = self._kv * volts
        if self.anti_windup:
            fb = np.empty(9)
            fb[:4] = wrench
            fb[4:] = volts
            fb -= comp
        else:
            fb = x
        return tau_app, fb, (f, volts, cmd[:4] - wrench)


def drives(cfg):
    """The pool arm's Maxon drives, clamped to ±``joint_command_limit`` V."""
    return paper_joint_drives(command_limit=cfg.joint_command_limit)


def build(cfg, T: float, plant=None, controlled=None) -> PoolActuation:
    """The Section III.D chain of an ``[actuation] kind = "pool"`` table (:class:`ActuationConfig`).

    The pool vehicle's thruster geometry comes from its model file (Eq. 26 follows from it).
    """
    thrusters = thrusters_from_model(
        read("paper-uvms")[0], f_max=cfg.thrust_max, f_min=cfg.thrust_min
    )
    cls = PseudoInverseAllocator if cfg.allocator == "pinv" else BoundedLSQAllocator
    allocator = cls(thrusters)
    if cfg.failure is not None and cfg.failure.thruster >= allocator.n_thrusters:
        raise ConfigError(
            f"actuation.failure.thruster = {cfg.failure.thruster}: the pool vehicle has "
            f"thrusters 0..{allocator.n_thrusters - 1}"
        )
    filt = None
    if cfg.filter_cutoff_hz > 0 and np.isfinite(cfg.filter_cutoff_hz):
        filt = FirstOrderFilter(T, cfg.filter_cutoff_hz, 9)
    failure = None if cfg.failure is None else (cfg.failure.thruster, cfg.failure.at)
    return PoolActuation(
        allocator,
        drives(cfg),
        cfg.K_w if cfg.K_w is not None else [0.0] * 9,
        filt=filt,
        anti_windup=cfg.anti_windup,
        failure=failure,
        T=T,
        thruster_time_constant=cfg.thruster_time_constant,
        deadband=cfg.thruster_deadband,
    )


SPEC = ActuationSpec(
    kind="pool",
    config=ActuationConfig,
    build=build,
    summary="the pool vehicle's chain (Section III.D, V.A): filter, sign compensator, "
    "six thrusters, volt drives",
    drives=drives,
    compiled_code=ACT_POOL,
    joint_volts=True,
    paper_plant_only=True,
)
