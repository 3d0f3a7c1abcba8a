"""The controller and actuation interfaces (they live in :mod:`uvms.framework.stages`)."""

from ..framework.stages import Actuation, Controller, DirectActuation

__all__ = ["Actuation", "Controller", "DirectActuation"]
