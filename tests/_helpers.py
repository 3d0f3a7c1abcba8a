"""Shared test helpers."""

import numpy as np


def random_state(rng, scale=1.0):
    """A random (ζ, ξ): positions ~N(0, 2) m, angles uniform, velocities ~N(0, scale)."""
    zeta = rng.uniform(-np.pi, np.pi, 9)
    zeta[:3] = rng.normal(0, 2, 3)
    xi = rng.normal(0, scale, 9)
    return zeta, xi


def assert_close_to_scale(a, b, what):
    """Equal to 1e-12 of the array's scale.

    Both loops run the same kernels, but numba compiles a kernel into each
    caller, and under fast-math (reassociation, FMA contraction) the
    instruction order may differ by context: the last bits can differ.
    """
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, what
    fin = np.isfinite(a)
    assert np.array_equal(fin, np.isfinite(b)), what
    assert np.array_equal(a[~fin], b[~fin], equal_nan=True), what
    scale = max(1.0, float(np.abs(a[fin]).max())) if fin.any() else 1.0
    np.testing.assert_allclose(a[fin], b[fin], rtol=0, atol=1e-12 * scale, err_msg=what)


#: the SimResult arrays the loop-equality tests compare
LOOP_FIELDS = ("t", "zeta", "xi", "zeta_meas", "xi_meas", "ref", "tau_cmd", "tau_applied", "tau_d")


#: relative tolerance for results that cross processes or compiled functions: the same
#: source compiled fresh and loaded from numba's cache (or inlined into the batch kernel)
#: can differ in the last bits (~1e-12 relative measured), never by more
CROSS_PROCESS_RTOL = 1e-9


def same_result(a, b, rtol: float = CROSS_PROCESS_RTOL) -> bool:
    """a equals b: floats to ``rtol`` (NaN equals NaN), containers element by element,
    anything else exactly."""
    import math

    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return a == b or abs(a - b) <= rtol * max(abs(a), abs(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_result(a[k], b[k], rtol) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(same_result(x, y, rtol) for x, y in zip(a, b, strict=True))
    return a == b
