"""Issue 18: URDF joint position limits act as stops (exact clamp, least-energy impulse)."""

from __future__ import annotations

import numpy as np
import pytest

from uvms.model import kernels, load

H, SUB = 0.0005, 20  # the scenario's plant step and substeps per 10 ms


def _ready():
    z = np.zeros(10)
    z[6:] = [np.pi, 0.8, 1.0, np.pi]
    return z


def _run(plant, z, x, tau, periods):
    dist = np.zeros((2 * SUB + 1, plant.dof))
    out = []
    for _ in range(periods):
        st = kernels.advance(1, z, x, tau, dist, H, SUB, plant.packed, 1e4)
        assert st == 0
        out.append((z.copy(), x.copy()))
    return out


def test_limits_come_from_the_urdf_for_every_model():
    rov = load("bluerov2-heavy-alpha5")
    lo, hi = rov.position_limits()
    np.testing.assert_array_equal(lo[6:], [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(hi[6:], [6.3, 3.8, 3.5, 6.2])  # alpha5.urdf <limit upper>
    assert np.all(np.isinf(lo[:6])) and np.all(np.isinf(hi[:6]))
    paper = load("paper-uvms")  # continuous joints: no stops
    lo, hi = paper.position_limits()
    assert np.all(np.isinf(lo)) and np.all(np.isinf(hi))
    free = load("bluerov2-heavy-alpha5", arm={"position_limits": False})
    assert np.all(np.isinf(free.position_limits()[1]))


def test_a_joint_driven_into_its_stop_holds_there():
    plant = load("bluerov2-heavy-alpha5")
    z, x = _ready(), np.zeros(10)
    tau = np.zeros(10)
    tau[7] = 3.0  # N m on axis_d towards its 3.8 rad stop, held for 3 s
    hist = _run(plant, z, x, tau, 300)
    q = np.array([h[0][7] for h in hist])
    assert q.max() <= 3.8 + 1e-12
    assert np.all(q[-100:] == 3.8)  # on the stop for the last second
    assert abs(hist[-1][1][7]) < 1e-9
    free = load("bluerov2-heavy-alpha5", arm={"position_limits": False})
    zf, xf = _ready(), np.zeros(10)
    qf = np.array([h[0][7] for h in _run(free, zf, xf, tau, 300)])
    assert qf.max() > 4.5  # without the stop the same torque takes it far past 3.8 rad


def test_no_energy_gain_at_the_stop():
    """Bare rigid body (no water, no gravity): energy is conserved but for the stop, which
    may only remove it."""
    plant = load("bluerov2-heavy-alpha5", hydrodynamics=False)
    z, x = _ready(), np.zeros(10)
    x[7] = 2.0  # axis_d flung at its upper stop
    x[8] = -1.5  # axis_c at its lower one
    e = [0.5 * x @ plant.mass_matrix(z) @ x]
    hit = False
    for zk, xk in _run(plant, z, x, np.zeros(10), 200):
        e.append(0.5 * xk @ plant.mass_matrix(zk) @ xk)
        hit = hit or zk[7] == 3.8 or zk[8] == 0.0
    e = np.array(e)
    assert hit
    assert np.all(np.diff(e) <= 1e-9 * e[0])  # never gains (RK4 drift is far smaller)
    assert e[-1] < 0.9 * e[0]  # the inelastic stops took energy
    lo, hi = plant.position_limits()
    assert np.all(z >= lo) and np.all(z <= hi)


def test_python_twin_matches_the_kernel():
    plant = load("bluerov2-heavy-alpha5", hydrodynamics=False)
    z = _ready()
    z[7] = 3.85
    x = np.linspace(-0.3, 0.4, 10)
    x[7] = 1.0
    z1, x1 = z.copy(), x.copy()
    assert plant.apply_joint_stops(z1, x1)
    w = kernels.make_work(10, plant.tree.nb)
    z2, x2 = z.copy(), x.copy()
    kernels._joint_stops(z2, x2, plant.packed[0], plant.packed[1], w)
    np.testing.assert_allclose(z1, z2, atol=1e-14)
    np.testing.assert_allclose(x1, x2, atol=1e-12)
    assert x1[7] == 0.0 and z1[7] == 3.8
    M = plant.mass_matrix(z1)
    assert 0.5 * x1 @ M @ x1 < 0.5 * x @ M @ x


@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_stops_in_both_engines(engine):
    from uvms.sim.simulator import _reference_advance

    plant = load("bluerov2-heavy-alpha5")
    z, x = _ready(), np.zeros(10)
    x[7] = 3.0
    tau = np.zeros(10)
    dist = np.zeros((2 * 4 + 1, 10))
    for _ in range(60):
        if engine == "compiled":
            kernels.advance(1, z, x, tau, dist, 0.0005, 4, plant.packed, 1e4)
        else:
            _reference_advance(plant, 1, z, x, tau, dist, 0.0005, 4)
    assert z[7] <= 3.8


def test_model_show_prints_the_ranges(capsys):
    from uvms.cli import main

    assert main(["model", "show", "bluerov2-heavy-alpha5"]) == 0
    out = capsys.readouterr().out
    assert "joint position ranges" in out
    assert "axis_d       0 .. 3.8 rad (0.0 .. 217.7 deg)" in out
    assert "axis_c       0 .. 3.5 rad (0.0 .. 200.5 deg)" in out
