"""``[sensing] kind = "perfect"``: the controller sees the true state (Section IV)."""

from __future__ import annotations

from ..framework.forms import SENS_PERFECT
from ..framework.specs import SensingSpec
from ..framework.stages import PerfectSensing
from .config import SensingConfig

__all__ = ["SPEC", "PerfectSensing"]


def build(cfg, T: float, plant=None):
    """None: the simulator's default stage, :class:`PerfectSensing`."""
    return None


SPEC = SensingSpec(
    kind="perfect",
    config=SensingConfig,
    build=build,
    summary="the true state (the paper's Section IV)",
    compiled_code=SENS_PERFECT,
    ideal=True,
)
