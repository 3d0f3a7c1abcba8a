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

import numpy as np

from ..errors import ConfigError
from ..framework.specs import ActuationSpec
from ..framework.stages import Actuation
from .config import ActuationConfig
from .pwm import LinearThrustDynamics, curve_of, dynamics_coefficients
from .thrusters import (
    BoundedLSQAllocator,
    PseudoInverseAllocator,
    ThrusterDynamics,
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
    needs_model=True,
)
