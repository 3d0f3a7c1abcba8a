"""Shared test helpers."""

import numpy as np


def random_state(rng, scale=1.0):
    """A random (ζ, ξ): positions ~N(0, 2) m, angles uniform, velocities ~N(0, scale)."""
    zeta = rng.uniform(-np.pi, np.pi, 9)
    zeta[:3] = rng.normal(0, 2, 3)
    xi = rng.normal(0, scale, 9)
    return zeta, xi
