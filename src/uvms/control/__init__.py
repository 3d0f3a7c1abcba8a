"""Controllers behind one small interface (:class:`~uvms.control.base.Controller`).

Importing this package registers the shipped controllers with the scenario
schema; each controller module registers itself.
"""

from .base import Actuation, Controller, DirectActuation
from .dtde import DTDE

__all__ = ["Controller", "Actuation", "DirectActuation", "DTDE"]


def _register():
    import importlib
    import pkgutil

    for mod in pkgutil.iter_modules(__path__):
        if mod.name not in ("base",):
            importlib.import_module(f"{__name__}.{mod.name}")


_register()
