"""The plant integrators converge at the order they promise."""

import numpy as np
import pytest

from uvms.model import kernels, paper_uvms
from uvms.sim.simulator import INTEGRATORS


def _run(p, method, h, seconds=0.4):
    zeta = np.array([0.0, 0.0, 0.0, 0.2, 0.3, -0.4, 0.9, 0.2, 0.0])
    xi = np.array([0.3, -0.2, 0.1, 0.4, 0.5, -0.6, 0.8, 1.0, 2.0])
    tau = np.array([30.0, -20.0, 10.0, 5.0, 1.0, 2.0, -1.0, 0.3, 0.01])
    d = np.zeros((3, 9))
    for _ in range(int(round(seconds / h))):
        assert kernels.advance(method, zeta, xi, tau, d, h, 1, p.packed, 1e9) == 0
    return np.concatenate([zeta, xi])


@pytest.mark.parametrize(("name", "order", "hs"), [
    ("semi_implicit_euler", 1, (4e-3, 2e-3, 1e-3)),
    ("rk4", 4, (2e-3, 1e-3, 5e-4)),
])  # fmt: skip
def test_convergence_order(name, order, hs):
    p = paper_uvms()
    method = INTEGRATORS[name]
    truth = _run(p, 1, 1.25e-4)
    errs = [np.linalg.norm(_run(p, method, h) - truth) for h in hs]
    ratios = [errs[i] / errs[i + 1] for i in range(len(errs) - 1)]
    observed = np.log2(ratios)
    assert np.all(np.abs(observed - order) < 0.35), (errs, observed)


def test_substeps_equal_smaller_steps():
    p = paper_uvms()
    z1, x1 = np.zeros(9), np.full(9, 0.1)
    z2, x2 = z1.copy(), x1.copy()
    tau = np.ones(9)
    d = np.zeros((5, 9))
    kernels.advance(1, z1, x1, tau, d, 1e-3, 2, p.packed, 1e9)
    for _ in range(2):
        kernels.advance(1, z2, x2, tau, d[:3], 1e-3, 1, p.packed, 1e9)
    np.testing.assert_array_equal(z1, z2)
    np.testing.assert_array_equal(x1, x2)
