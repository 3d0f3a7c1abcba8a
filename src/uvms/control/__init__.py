"""Controllers behind one small interface (:class:`~uvms.framework.stages.Controller`).

One module per law: its kernel, its class, its ``Config`` and its ``SPEC``
(:class:`~uvms.framework.specs.ControllerSpec`). The catalogue
(:mod:`uvms.framework.catalog`) names them; a module is imported when its kind is
built, so importing this package loads only the paper's DTDE.
"""

from .base import Actuation, Controller, DirectActuation
from .dtde import DTDE, DTDEConfig

__all__ = ["Controller", "Actuation", "DirectActuation", "DTDE", "DTDEConfig"]
