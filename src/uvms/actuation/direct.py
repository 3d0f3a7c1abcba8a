"""``[actuation] kind = "direct"``: the plant receives the command (Section IV)."""

from __future__ import annotations

from ..framework.forms import ACT_DIRECT
from ..framework.specs import ActuationSpec
from ..framework.stages import DirectActuation
from .config import ActuationConfig

__all__ = ["SPEC", "DirectActuation"]


def build(cfg, T: float, plant=None, controlled=None):
    """None: the simulator's default stage, :class:`DirectActuation`."""
    return None


SPEC = ActuationSpec(
    kind="direct",
    config=ActuationConfig,
    build=build,
    summary="the plant receives the command unchanged (the paper's Section IV)",
    compiled_code=ACT_DIRECT,
    ideal=True,
)
