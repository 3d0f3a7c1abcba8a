"""Actuation from a model file: its ``[[thrusters]]`` and ``[[drives]]``, 4- or 6-DOF.

The controller's vehicle command τ_v (the model's vehicle DOFs, body frame) is
allocated over the model's thrusters with their configuration matrix B
(``UVMS.thruster_matrix``: column [d; r × d] on the vehicle axes), each thrust
kept within [f_min, f_max] (bounded least squares, or the pseudo-inverse then
clipped, Eq. 24), passed through each thruster's optional deadband and
first-order lag; the plant receives ``B f``. Joint commands (N·m, N) are
clipped to the drives' torque limits. With anti-windup the controller gets
back what was applied as τ(k−1) (Section III.D).

Channels logged: ``thrust`` (n_thr,) N and ``wrench_deficit`` (vehicle DOFs,)
commanded minus realised vehicle force.

Thrusters with a ``curve`` (issue 18, :mod:`uvms.actuation.pwm`) are run as a
real deployment runs them when ``thruster_model = "pwm"`` (the default): the
allocated newtons go through the inverse curve to an integer pulse width
(µs, logged as the channel ``pwm``), the plant side applies the forward curve
at the battery voltage (its deadband included) and the thruster dynamics; the
thrust limits are the curve's at that voltage. ``thruster_model = "ideal"``
applies the allocated newtons at once, within the same limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..errors import ConfigError
from ..framework.forms import (
    ACT_MODEL,
    MOD_I_ANTI_WINDUP,
    MOD_I_LSQ,
    MOD_I_NVV,
    MOD_I_PWM,
    ModelActuationArrays,
    plain_form,
)
from ..framework.specs import ActuationSpec
from ..framework.stages import Actuation
from .config import ActuationConfig
from .pwm import NEUTRAL_US, LinearThrustDynamics, curve_of, dynamics_coefficients
from .thrusters import (
    BoundedLSQAllocator,
    PseudoInverseAllocator,
    ThrusterDynamics,
    _bounded_lsq_one,
    thrusters_from_model,
)

ALLOCATORS = {"pinv": PseudoInverseAllocator, "bounded_lsq": BoundedLSQAllocator}


THRUSTER_MODELS = ("pwm", "ideal")


@dataclass
class ModelActuationState:
    thrust: np.ndarray  # (n_thr,) N, the thrust at the end of the last period
    lag: list | None = None  # per dynamics group, its filter state (n_group, nx)


class ModelActuation(Actuation):
    """Thruster allocation and drive limits read from the plant's model file.

    Parameters
    ----------
    plant : UVMS
        Its ``spec.thrusters`` (geometry, limits, lags, deadbands) and
        ``torque_limits()`` are used.
    T : float
        Control period, s (for the thruster lag).
    allocator : ``"bounded_lsq"`` (default) or ``"pinv"``.
    anti_windup : feed the applied command back as τ(k−1) (default True).
    f_max, f_min : optional overrides of every thruster's limits, N.
    thruster_model : ``"pwm"`` (curve thrusters commanded in µs, with their
        dynamics) or ``"ideal"`` (newtons applied at once); plain thrusters
        are the same in both.
    """

    def __init__(self, plant, T: float, *, allocator: str = "bounded_lsq",
                 anti_windup: bool = True, f_max=None, f_min=None,
                 thruster_model: str = "pwm"):  # fmt: skip
        if allocator not in ALLOCATORS:
            raise ConfigError(f"allocator must be one of {sorted(ALLOCATORS)}, got {allocator!r}")
        if thruster_model not in THRUSTER_MODELS:
            raise ConfigError(
                f"thruster_model must be one of {list(THRUSTER_MODELS)}, got {thruster_model!r}"
            )
        thr = thrusters_from_model(plant, f_max=f_max, f_min=f_min)
        self.nvv = len(plant.vehicle_axes)
        self.n = plant.dof
        B = plant.thruster_matrix()
        self.allocator = ALLOCATORS[allocator].from_matrix(
            B, [t.f_min for t in thr], [t.f_max for t in thr], names=[t.name for t in thr]
        )
        self.B = self.allocator.B
        self.dynamics = ThrusterDynamics(thr, T)
        self.torque_limit = np.asarray(plant.torque_limits(), dtype=float)
        self.anti_windup = bool(anti_windup)
        spec = plant.spec
        self.thruster_model = thruster_model
        self.curves = [None] * len(thr)
        self.lag_groups: list[tuple[np.ndarray, LinearThrustDynamics]] = []
        if thruster_model == "pwm":
            groups: dict = {}
            for j, t in enumerate(spec.thrusters):
                if t.curve is None:
                    continue
                self.curves[j] = curve_of(spec, t)
                nd = dynamics_coefficients(t.dynamics)
                if nd is not None:
                    groups.setdefault((tuple(nd[0]), tuple(nd[1])), []).append(j)
            for (num, den), idx in groups.items():
                self.lag_groups.append(
                    (np.array(idx, int), LinearThrustDynamics(list(num), list(den), T, len(idx)))
                )
        self.pwm_mode = any(c is not None for c in self.curves)
        self.channels = {"thrust": len(thr), "wrench_deficit": self.nvv}
        if self.pwm_mode:
            self.channels = {"thrust": len(thr), "pwm": len(thr), "wrench_deficit": self.nvv}

    def reset(self) -> ModelActuationState:
        lag = [dyn.reset() for _, dyn in self.lag_groups] if self.lag_groups else None
        return ModelActuationState(thrust=self.dynamics.reset(), lag=lag)

    # --- the compiled loop's form ------------------------------------------------------

    def compiled_form(self):
        """The form for :mod:`uvms.sim.compiled` (:data:`ACT_MODEL`), or None for a subclass
        that overrides ``apply`` or the PWM chain (it runs in the Python loop), or an
        allocator other than the two built-in ones."""
        cls = type(self)
        lags = [d for _, d in self.lag_groups]
        if (cls.apply is not ModelActuation.apply
                or cls.thrust_from_pwm is not ModelActuation.thrust_from_pwm
                or cls.pwm_command is not ModelActuation.pwm_command
                or type(self.allocator) not in (PseudoInverseAllocator, BoundedLSQAllocator)
                or type(self.dynamics) is not ThrusterDynamics
                or any(type(d) is not LinearThrustDynamics for d in lags)):  # fmt: skip
            return None
        return plain_form(ACT_MODEL)

    def compiled_arrays(self, state: ModelActuationState) -> ModelActuationArrays:
        """The arrays :func:`model_apply` works on: ``state.thrust`` shared, the thrust
        dynamics' state copied (written back by :meth:`compiled_done`)."""
        al, n_thr, nvv = self.allocator, len(self.curves), self.nvv
        lsq = isinstance(al, BoundedLSQAllocator)
        mi = np.array([int(self.anti_windup), int(self.pwm_mode), int(lsq), nvv], dtype=np.int64)

        def f64(x):
            return np.array(x, dtype=float, order="C")

        if lsq:
            L = (f64(al._Bc), f64(al._A), f64(al.weights), f64(al._P), f64(al._eps),
                 f64(al._glo), f64(al._ghi), np.array(al._group, dtype=np.int64),
                 np.array([al._tol]), np.array([al._maxit], dtype=np.int64))  # fmt: skip
            pinv = (np.zeros((n_thr, nvv)), f64(al.f_min), f64(al.f_max))
        else:
            m0, f0 = np.zeros((0, 0)), np.zeros(0)
            L = (m0, m0, f0, m0, f0, f0, f0, np.zeros(0, dtype=np.int64), np.zeros(1),
                 np.zeros(1, dtype=np.int64))  # fmt: skip
            pinv = (f64(al.B_pinv), f64(al._lo), f64(al._hi))
        has = np.array([c is not None for c in self.curves], dtype=np.int64)
        grids = [np.zeros(0) if c is None else c.grid for c in self.curves]
        tables = [np.zeros(0) if c is None else c.table for c in self.curves]
        start = np.concatenate([[0], np.cumsum([g.size for g in grids])]).astype(np.int64)
        nx = max([d.nx for _, d in self.lag_groups], default=0)
        lag_nx = np.zeros(n_thr, dtype=np.int64)
        phi, gam = np.zeros((n_thr, nx, nx)), np.zeros((n_thr, nx))
        c_avg, d_avg, lag_x = np.zeros((n_thr, nx)), np.zeros(n_thr), np.zeros((n_thr, nx))
        for (idx, d), st in zip(self.lag_groups, state.lag or [], strict=True):
            for r, j in enumerate(idx):
                lag_nx[j] = d.nx
                phi[j, : d.nx, : d.nx] = d.phi
                gam[j, : d.nx], c_avg[j, : d.nx], d_avg[j] = d.gamma, d.c_avg, d.d_avg
                lag_x[j, : d.nx] = st[r]
        dyn = self.dynamics
        return ModelActuationArrays(
            mi, f64(self.B), pinv[0], pinv[1], pinv[2], f64(al.f_min), f64(al.f_max), *L,
            f64(dyn._decay), f64(dyn._mean), f64(dyn.deadband), state.thrust,
            f64(self.torque_limit), has, start, f64(np.concatenate(grids)),
            f64(np.concatenate(tables)), lag_nx, phi, gam, c_avg, d_avg, lag_x,
            np.zeros(n_thr), np.full(n_thr, np.nan), np.zeros(nvv),
        )  # fmt: skip

    def compiled_done(self, state: ModelActuationState, arrays: ModelActuationArrays) -> None:
        """Write the compiled loop's thrust dynamics state back into ``state``."""
        for (idx, d), st in zip(self.lag_groups, state.lag or [], strict=True):
            st[:] = arrays.lag_x[idx, : d.nx]

    def thrust_from_pwm(self, state, pwm) -> np.ndarray:
        """The plant side: forward curves at the battery voltage, then the thruster
        dynamics; ``pwm`` (n_thr,) µs (NaN for a plain thruster, which is not lagged
        here). Returns the period-average thrust, N (NaN where no curve)."""
        f = np.full(len(self.curves), np.nan)
        for j, c in enumerate(self.curves):
            if c is not None:
                f[j] = c.thrust(pwm[j])
        for (idx, dyn), st in zip(self.lag_groups, state.lag or [], strict=True):
            f[idx] = dyn.apply(st, f[idx])
        return f

    def pwm_command(self, f_cmd) -> np.ndarray:
        """Inverse curves: the integer pulse widths (µs) for thrusts ``f_cmd`` (N); NaN
        for plain thrusters."""
        out = np.full(len(self.curves), np.nan)
        for j, c in enumerate(self.curves):
            if c is not None:
                out[j] = c.pwm(f_cmd[j])[0]
        return out

    def apply(self, state, tau_cmd, t):
        nvv = self.nvv
        tau_cmd = np.asarray(tau_cmd, dtype=float)
        f_cmd, _ = self.allocator.allocate(tau_cmd[:nvv])
        f_cmd = np.clip(f_cmd, self.allocator.f_min, self.allocator.f_max)
        f = self.dynamics.apply(state.thrust, f_cmd)
        pwm = None
        if self.pwm_mode:
            pwm = self.pwm_command(f_cmd)
            fp = self.thrust_from_pwm(state, pwm)
            f = np.where(np.isnan(fp), f, fp)
        tau_app = np.empty(self.n)
        tau_app[:nvv] = self.B @ f
        tau_app[nvv:] = np.clip(tau_cmd[nvv:], -self.torque_limit, self.torque_limit)
        fb = tau_app.copy() if self.anti_windup else tau_cmd.copy()
        if pwm is not None:
            # Anti-windup with PWM thrusters feeds back the allocated, limited newtons, not the
            # quantised and lagged thrust: the DTDE's increments (~1e-3 N per period when
            # holding station) are far below one 1 µs step of thrust near neutral, and
            # feeding back the rounded thrust would cancel them every period, stalling the
            # law's integral action until the error grew past the quantum.
            if self.anti_windup:
                fb[:nvv] = self.B @ f_cmd
            return tau_app, fb, (f, pwm, tau_cmd[:nvv] - tau_app[:nvv])
        return tau_app, fb, (f, tau_cmd[:nvv] - tau_app[:nvv])


@nb.njit(cache=True)
def _clip(x, lo, hi):
    """``np.clip(x, lo, hi)`` of one number (NaN stays NaN)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@nb.njit(cache=True)
def _interp(p, grid, table):
    """``np.interp(p, grid, table)`` (``grid`` increasing): the end values outside it."""
    m = grid.shape[0]
    if p <= grid[0]:
        return table[0]
    if p >= grid[m - 1]:
        return table[m - 1]
    lo, hi = 0, m - 1  # grid[lo] < p < grid[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if grid[mid] <= p:
            lo = mid
        else:
            hi = mid
    slope = (table[lo + 1] - table[lo]) / (grid[lo + 1] - grid[lo])
    return slope * (p - grid[lo]) + table[lo]


@nb.njit(cache=True)
def _pwm_of(f, grid, table):
    """:meth:`~uvms.actuation.pwm.CurveAtVoltage.pwm` of one thrust ``f`` (N): the pulse
    width (µs) of the nearest thrust on the side of neutral ``f`` is on, ties towards it."""
    if not (f > 0.0 or f < 0.0):
        return NEUTRAL_US
    best = np.inf
    out = NEUTRAL_US
    for i in range(grid.shape[0]):
        g = grid[i]
        if (f > 0.0 and g >= NEUTRAL_US) or (f < 0.0 and g <= NEUTRAL_US):
            d = abs(table[i] - f) + 1e-12 * abs(g - NEUTRAL_US)
            if d < best:
                best = d
                out = g
    return out


@nb.njit(cache=True)
def model_apply(tau_cmd, a, tau_app, fb):
    """:meth:`ModelActuation.apply` for the compiled loop: τ applied and τ fed back (n,)
    into ``tau_app`` and ``fb``; thrust, pulse widths and the wrench deficit into ``a.f``,
    ``a.pwm``, ``a.deficit`` (``a``: :class:`~uvms.framework.forms.ModelActuationArrays`).
    The same operations in the same order as the Python stage."""
    nvv = a.mi[MOD_I_NVV]
    n = tau_cmd.shape[0]
    n_thr = a.f_min.shape[0]
    if a.mi[MOD_I_LSQ] != 0:
        f_cmd, _ = _bounded_lsq_one(tau_cmd[:nvv], a.lsq_B, a.lsq_A, a.lsq_w, a.lsq_P,
                                    a.lsq_eps, a.lsq_lo, a.lsq_hi, a.lsq_group, a.lsq_tol[0],
                                    a.lsq_maxit[0])  # fmt: skip
    else:
        f_cmd = np.empty(n_thr)
        for j in range(n_thr):
            s = 0.0
            for r in range(nvv):
                s += a.B_pinv[j, r] * tau_cmd[r]
            f_cmd[j] = _clip(s, a.p_lo[j], a.p_hi[j])
    for j in range(n_thr):  # np.clip(f_cmd, f_min, f_max)
        f_cmd[j] = _clip(f_cmd[j], a.f_min[j], a.f_max[j])
    f = a.f
    for j in range(n_thr):  # ThrusterDynamics.apply
        fc = 0.0 if abs(f_cmd[j]) < a.deadband[j] else f_cmd[j]
        diff = a.thrust[j] - fc
        f[j] = fc + diff * a.mean[j]
        a.thrust[j] = fc + diff * a.decay[j]
    pwm_mode = a.mi[MOD_I_PWM] != 0
    if pwm_mode:
        for j in range(n_thr):
            if a.has_curve[j] == 0:
                a.pwm[j] = np.nan
                continue
            grid = a.cv_grid[a.cv_start[j] : a.cv_start[j + 1]]
            table = a.cv_table[a.cv_start[j] : a.cv_start[j + 1]]
            p = _pwm_of(f_cmd[j], grid, table)
            a.pwm[j] = p
            u = _interp(p, grid, table)
            nx = a.lag_nx[j]
            if nx > 0:  # LinearThrustDynamics.apply: period average, then the state
                x = a.lag_x[j]
                y = 0.0
                for i in range(nx):
                    y += x[i] * a.lag_c[j, i]
                u_avg = y + a.lag_d[j] * u
                x_new = np.empty(nx)
                for i in range(nx):
                    s = 0.0
                    for q in range(nx):
                        s += x[q] * a.lag_phi[j, i, q]
                    x_new[i] = s + u * a.lag_gamma[j, i]
                x[:nx] = x_new
                u = u_avg
            f[j] = u
    for r in range(nvv):
        s = 0.0
        for j in range(n_thr):
            s += a.B[r, j] * f[j]
        tau_app[r] = s
    for i in range(nvv, n):
        lim = a.torque_limit[i - nvv]
        tau_app[i] = _clip(tau_cmd[i], -lim, lim)
    anti_windup = a.mi[MOD_I_ANTI_WINDUP] != 0
    if anti_windup:
        fb[:] = tau_app
    else:
        fb[:] = tau_cmd
    if pwm_mode and anti_windup:  # the allocated, limited newtons (see ModelActuation.apply)
        for r in range(nvv):
            s = 0.0
            for j in range(n_thr):
                s += a.B[r, j] * f_cmd[j]
            fb[r] = s
    for r in range(nvv):
        a.deficit[r] = tau_cmd[r] - tau_app[r]


def build(cfg, T: float, plant, controlled=None) -> ModelActuation:
    """``[actuation] kind = "thrusters"``: the model file's thrusters and drives.

    The thrusters must produce every controlled vehicle DOF independently:
    the rows of B for those DOFs must have full rank.
    """
    if not plant.spec.thrusters:
        raise ConfigError(
            f"actuation.kind = 'thrusters': model {plant.spec.name!r} has no [[thrusters]]; add "
            "them to the model file or use actuation.kind = 'direct'"
        )
    nvv = len(plant.vehicle_axes)
    ctrl = np.ones(nvv, bool) if controlled is None else np.asarray(controlled, bool)[:nvv]
    B = plant.thruster_matrix()[ctrl]
    lacking = plant.unactuated_dofs(ctrl)  # the test `uvms model check` makes too
    if lacking:
        names = [plant.dof_names[i] for i in np.flatnonzero(ctrl)]
        name = lacking[0]
        raise ConfigError(
            f"actuation.kind = 'thrusters': the thrusters of {plant.spec.name!r} cannot produce "
            f"controlled DOF {name} independently of {', '.join(n for n in names if n != name)} "
            f"(rank {np.linalg.matrix_rank(B)} < {len(names)}); set controller.controlled false "
            "for it, or add or re-orient [[thrusters]]"
        )
    given = cfg.model_fields_set
    return ModelActuation(
        plant, T, allocator=cfg.allocator, anti_windup=cfg.anti_windup,
        f_max=cfg.thrust_max if "thrust_max" in given else None,
        f_min=cfg.thrust_min if "thrust_min" in given else None,
        thruster_model=cfg.thruster_model,
    )  # fmt: skip


SPEC = ActuationSpec(
    kind="thrusters",
    config=ActuationConfig,
    build=build,
    summary="the model file's [[thrusters]] and [[drives]]",
    compiled_code=ACT_MODEL,
    needs_model=True,
)
