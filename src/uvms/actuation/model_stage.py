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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..framework.specs import ActuationSpec
from ..framework.stages import Actuation
from .config import ActuationConfig
from .thrusters import (
    BoundedLSQAllocator,
    PseudoInverseAllocator,
    ThrusterDynamics,
    thrusters_from_model,
)

ALLOCATORS = {"pinv": PseudoInverseAllocator, "bounded_lsq": BoundedLSQAllocator}


@dataclass
class ModelActuationState:
    thrust: np.ndarray  # (n_thr,) N, the thrust at the end of the last period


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
    """

    def __init__(self, plant, T: float, *, allocator: str = "bounded_lsq",
                 anti_windup: bool = True, f_max=None, f_min=None):  # fmt: skip
        if allocator not in ALLOCATORS:
            raise ConfigError(f"allocator must be one of {sorted(ALLOCATORS)}, got {allocator!r}")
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
        self.channels = {"thrust": len(thr), "wrench_deficit": self.nvv}

    def reset(self) -> ModelActuationState:
        return ModelActuationState(thrust=self.dynamics.reset())

    def apply(self, state, tau_cmd, t):
        nvv = self.nvv
        tau_cmd = np.asarray(tau_cmd, dtype=float)
        f_cmd, _ = self.allocator.allocate(tau_cmd[:nvv])
        f = self.dynamics.apply(state.thrust, np.clip(f_cmd, self.allocator.f_min,
                                                      self.allocator.f_max))  # fmt: skip
        tau_app = np.empty(self.n)
        tau_app[:nvv] = self.B @ f
        tau_app[nvv:] = np.clip(tau_cmd[nvv:], -self.torque_limit, self.torque_limit)
        fb = tau_app.copy() if self.anti_windup else tau_cmd.copy()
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
    if B.shape[0] and np.linalg.matrix_rank(B) < B.shape[0]:
        names = [plant.dof_names[i] for i in np.flatnonzero(ctrl)]
        rank = np.linalg.matrix_rank(B)
        bad = next(i for i in range(len(names))
                   if np.linalg.matrix_rank(np.delete(B, i, axis=0)) == rank)  # fmt: skip
        name = names[bad]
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
    )  # fmt: skip


SPEC = ActuationSpec(
    kind="thrusters",
    config=ActuationConfig,
    build=build,
    summary="the model file's [[thrusters]] and [[drives]]",
    needs_model=True,
)
