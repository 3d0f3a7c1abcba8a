"""Moved to :mod:`uvms.actuation.filters` (the Section III.D filter and sign compensator)."""

from ..actuation.filters import FirstOrderFilter, Saturation, SignCompensator

__all__ = ["FirstOrderFilter", "Saturation", "SignCompensator"]
