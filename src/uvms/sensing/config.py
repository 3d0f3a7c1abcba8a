"""The ``[sensing]`` table shared by the ``perfect``, ``pool`` and ``scaled_pool`` kinds."""

from __future__ import annotations

from typing import Literal

from pydantic import field_validator, model_validator

from ..framework.config import Fraction, NonNegFloat, PosFloat, Strict, check_length
from .sensors import POOL_VELOCITY_CUTOFF_HZ


class SensingConfig(Strict):
    """``perfect``: the true state (Section IV). ``pool``: Section V.A sensors.

    ``pool`` measures z (1 cm), ψ (0.5°) and q1..q5 (0.03°) only; velocities
    are filtered differences of those measurements (cutoffs in Hz for
    [z, ψ, q1..q5]). ``noise_scale`` multiplies the noise (not the
    quantisation); ``dropout_rate`` is the chance a sample is missing.

    ``scaled_pool``: the same sensors on all nine DOFs (x, y get the depth
    sensor's model) with every accuracy *and* resolution multiplied by
    ``noise_scale`` (0 = exact positions), velocities always estimated
    (:class:`uvms.sensing.scaled.ScaledPoolSensing`); ``velocity_cutoff_hz``
    holds 9, 7 ([z, ψ, q1..q5], x and y take z's) or 2 (vehicle, joints)
    numbers, default 1 Hz vehicle / 5 Hz joints.

    ``rov``: depth, AHRS, gyro, DVL and joint encoders of an ROV, for any plant
    (:class:`uvms.sensing.rov.RovSensing`); its keys are those of
    :func:`uvms.sensing.rov.rov_sensing_schema`, not this table's.
    """

    kind: Literal["perfect", "pool", "scaled_pool", "rov"] = "perfect"
    depth_accuracy: PosFloat = 0.01
    compass_accuracy_deg: PosFloat = 0.5
    encoder_resolution_deg: PosFloat = 0.03
    noise_scale: NonNegFloat = 1.0
    #: None = the kind's default (pool: POOL_VELOCITY_CUTOFF_HZ; scaled_pool: 1 Hz / 5 Hz)
    velocity_cutoff_hz: list[PosFloat] | None = None
    dropout_rate: Fraction = 0.0
    #: sensor update rates, Hz (sample-and-hold); None = a fresh reading every sample
    depth_rate_hz: PosFloat | None = None
    compass_rate_hz: PosFloat | None = None

    @field_validator("velocity_cutoff_hz")
    @classmethod
    def _cutoffs(cls, v, info):
        kind = info.data.get("kind", "perfect")
        if kind == "scaled_pool":
            if v is None:
                return None
            if len(v) not in (2, 7, 9):
                raise ValueError(
                    f"with kind = 'scaled_pool' give 9, 7 ([z, psi, q1..q5]) or 2 (vehicle, "
                    f"joints) cutoffs, got {len(v)}"
                )
            return v
        if v is None:
            return list(POOL_VELOCITY_CUTOFF_HZ)
        return check_length(v, info, 7)

    @model_validator(mode="after")
    def _scaled_pool_options(self):
        if self.kind == "rov":  # the Scenario validates such a table with the ROV schema
            raise ValueError("kind = 'rov' tables follow uvms.sensing.rov.rov_sensing_schema")
        if self.kind == "scaled_pool":
            bad = [k for k in ("dropout_rate", "depth_rate_hz", "compass_rate_hz")
                   if getattr(self, k)]  # fmt: skip
            if bad:
                raise ValueError(
                    f"kind = 'scaled_pool' has no {', '.join(bad)}; use kind = 'pool' for those"
                )
        return self
