"""The worker plugin that compiles the kernels once per worker (imports distributed)."""

from __future__ import annotations

from distributed import WorkerPlugin

from ...scenarios.loader import build, validate
from .execute import warm_up


class WarmUp(WorkerPlugin):
    """At worker start: import uvms and run two control steps of the base scenario."""

    name = "uvms-warm-up"

    def __init__(self, base: dict):
        self.base = base

    def setup(self, worker):
        import warnings

        try:
            with warnings.catch_warnings():  # each run reports its own warnings in its row
                warnings.simplefilter("ignore")
                warm_up(build(validate(self.base, "warm-up")))
        except Exception:  # noqa: BLE001 - the runs report their own problems
            pass
