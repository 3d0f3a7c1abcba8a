"""The simulator floor: the Python and compiled closed loops, batches, results, references.

``uvms.sim.simulate`` (:func:`uvms.sim.simulator.simulate`), ``simulate_batch`` and
``SimResult`` load on first use: the compiled loop imports numba and every compiled law.
"""

__all__ = ["SimResult", "simulate", "simulate_batch"]


def __getattr__(name: str):
    if name == "simulate":
        from .simulator import simulate

        return simulate
    if name == "simulate_batch":
        from .batch import simulate_batch

        return simulate_batch
    if name == "SimResult":
        from .result import SimResult

        return SimResult
    raise AttributeError(f"module 'uvms.sim' has no attribute {name!r}")
