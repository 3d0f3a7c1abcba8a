"""Strict config types and per-DOF checks shared by every stage's Config.

A TOML integer is a valid float; a boolean or a string is not. Per-DOF lists
are checked against the plant the scenario runs on, which the scenario
loader passes through pydantic's validation context::

    Config.model_validate(table, context=dof_context(n, names))

Without a context the paper's nine DOFs are assumed.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, StrictBool, ValidationInfo, field_validator

from ..model.params import DOF_NAMES

FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
PosFloat = Annotated[float, Field(strict=True, gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(strict=True, ge=0, allow_inf_nan=False)]
#: a float that may be ``inf`` (e.g. "no limit"), never a boolean or a string
PosFloatOrInf = Annotated[float, Field(strict=True, gt=0)]
Fraction = Annotated[float, Field(strict=True, ge=0, lt=1, allow_inf_nan=False)]
Mask = list[StrictBool]


class Strict(BaseModel):
    """Frozen, unknown keys are errors, defaults validated too."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)


#: the validation-context key holding ``(n, dof names)`` of the plant being validated
DOFS_KEY = "uvms_dofs"


def dof_context(n: int, names) -> dict[str, Any]:
    """The validation context for a plant of ``n`` DOFs named ``names``."""
    return {DOFS_KEY: (int(n), tuple(names))}


def plant_dofs(info: ValidationInfo | None) -> tuple[int, tuple[str, ...]]:
    """``(n, names)`` from a validator's ``info``; the paper's nine DOFs by default."""
    ctx = getattr(info, "context", None)
    if isinstance(ctx, dict) and DOFS_KEY in ctx:
        return ctx[DOFS_KEY]
    return len(DOF_NAMES), DOF_NAMES


def check_length(v, info: ValidationInfo | None, n: int | None = None):
    """``v`` if it has exactly ``n`` entries (None: one per DOF of the plant), else ValueError."""
    m = plant_dofs(info)[0] if n is None else n
    if v is not None and len(v) != m:
        raise ValueError(f"must have exactly {m} entries (one per DOF), got {len(v)}")
    return v


def per_dof(*names: str):
    """A pydantic validator: each named list has one entry per DOF of the plant."""

    def check(v, info: ValidationInfo):
        return check_length(v, info)

    return field_validator(*names)(check)


#: why each gain of a time-delay or model-based law must not be negative
GAIN_REASONS = {
    "K_P": "K_P multiplies the position error (1/s²); a negative K_P pushes the DOF away from "
    "its reference",
    "K_D": "K_D multiplies the velocity error (1/s); a negative K_D feeds energy into the loop",
    "Mbar_prime": "M̄′ = M̄/T estimates the inertia (kg/s, kg·m²/s, V·s/rad for volt-driven "
    "joints), which is positive; a negative M̄′ reverses every command",
    "Mbar": "M̄ estimates the inertia (kg, kg·m²), which is positive; a negative M̄ reverses "
    "every command",
}


def nonnegative_gains(*names: str):
    """A pydantic validator: each named per-DOF gain list has no negative entry.

    The message names the DOFs, the values and why the law needs the gain ≥ 0
    (:data:`GAIN_REASONS`).
    """

    def check(v, info: ValidationInfo):
        bad = [(i, x) for i, x in enumerate(v or ()) if x < 0]
        if bad:
            dof = [DOF_NAMES[i] if len(v) == len(DOF_NAMES) else str(i) for i, _ in bad]
            shown = ", ".join(f"{d} = {x:g}" for d, (_, x) in zip(dof, bad, strict=True))
            raise ValueError(
                f"negative entries ({shown}): {GAIN_REASONS[info.field_name]}; use values >= 0 "
                "(0 on DOFs that are not controlled)"
            )
        return v

    return field_validator(*names)(check)
