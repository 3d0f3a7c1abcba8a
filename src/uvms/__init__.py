"""uvms: underwater vehicle-manipulator simulation and DTDE control.

The Python API (see README.md): :func:`load_scenario`, :func:`replace`,
:func:`simulate`, :func:`run`; results are :class:`SimResult` objects.
Everything loads lazily, so ``import uvms`` stays fast.
"""

from ._jit_cache import configure as _configure_jit_cache
from ._version import __version__

# before any kernel module imports numba: a cache keyed by the kernels' source
_configure_jit_cache()

__all__ = ["SimResult", "__version__", "load_scenario", "replace", "run", "simulate"]


def __getattr__(name: str):
    if name in ("load_scenario", "replace", "simulate", "run"):
        from . import api

        return getattr(api, name)
    if name == "SimResult":
        from .sim.result import SimResult

        return SimResult
    raise AttributeError(f"module 'uvms' has no attribute {name!r}")
