"""The sensing stage interface (it lives in :mod:`uvms.framework.stages`)."""

from ..framework.stages import PerfectSensing, Sensing

__all__ = ["PerfectSensing", "Sensing"]
