"""The ``[actuation]`` table shared by the ``direct``, ``pool`` and ``thrusters`` kinds."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, StrictBool, StrictInt

from ..framework.config import NonNegFloat, PosFloat, Strict, per_dof


class FailureConfig(Strict):
    """One thruster stuck at zero from time ``at`` (s) on."""

    thruster: Annotated[StrictInt, Field(ge=0)]
    at: NonNegFloat


class ActuationConfig(Strict):
    """``direct``: the plant receives τ (Section IV). ``pool``: Section III.D + V.A.

    For ``pool``: vehicle commands in N / N·m go through the filter and sign
    compensator to the six thrusters (limits ``thrust_min``..``thrust_max`` N);
    joint commands are volts, clamped to ±``joint_command_limit``, into the
    Maxon drives. ``add_drive_to_plant`` adds each drive's back-EMF damping
    and reflected rotor inertia to the plant's joints.

    ``thrusters`` (with ``[plant] model``): the model file's ``[[thrusters]]``
    and ``[[drives]]`` (:class:`uvms.actuation.model_stage.ModelActuation`);
    uses ``allocator``, ``anti_windup`` and, if given, ``thrust_min``/``thrust_max``.
    """

    kind: Literal["direct", "pool", "thrusters"] = "direct"
    allocator: Literal["pinv", "bounded_lsq"] = "pinv"
    thrust_max: PosFloat = 30.0
    thrust_min: Annotated[float, Field(strict=True, lt=0, allow_inf_nan=False)] = -10.0
    thruster_time_constant: NonNegFloat = 0.0
    thruster_deadband: NonNegFloat = 0.0
    joint_command_limit: PosFloat = 5.0
    filter_cutoff_hz: Annotated[float, Field(strict=True, ge=0, allow_inf_nan=True)] = 0.0
    K_w: list[NonNegFloat] | None = None  # default: zeros
    anti_windup: StrictBool = True
    add_drive_to_plant: StrictBool = True
    failure: FailureConfig | None = None
    #: ``kind = "thrusters"`` with curve thrusters (issue 18): ``"pwm"`` commands them in µs
    #: through their curve and dynamics, ``"ideal"`` applies the allocated newtons at once
    thruster_model: Literal["pwm", "ideal"] = "pwm"

    _n = per_dof("K_w")
