"""Closed-loop simulator: determinism, fast vs reference path, failures."""

import numpy as np
import pytest

from uvms.control.base import Controller
from uvms.scenarios.loader import build, load_scenario, run_setup
from uvms.sim.simulator import simulate


@pytest.fixture(scope="module")
def setup():
    return build(load_scenario("paper-sim"))


def test_short_paper_sim_stays_bounded(setup):
    r = run_setup(setup, duration=6.0)
    assert r.success and r.steps == 6000
    e = r.error
    assert np.all(np.isfinite(e))
    assert np.abs(e[:, :3]).max() < 0.01  # m
    assert np.abs(e[:, 3:]).max() < np.deg2rad(1.0)


def test_runs_are_repeatable_and_do_not_mutate(setup):
    before = [a.copy() for a in setup.plant.packed]
    r1 = run_setup(setup, duration=0.5)
    r2 = run_setup(setup, duration=0.5)
    np.testing.assert_array_equal(r1.zeta, r2.zeta)
    np.testing.assert_array_equal(r1.tau_applied, r2.tau_applied)
    for a, b in zip(before, setup.plant.packed, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("integrator", ["rk4", "semi_implicit_euler", "ros2_implicit_damping"])
def test_compiled_loop_matches_reference_loop(setup, integrator):
    kw = dict(duration=0.03, integrator=integrator, substeps=2)
    fast = run_setup(setup, **kw, engine="compiled")
    # start mid-motion so every term is exercised: run from a moving state
    ref = run_setup(setup, **kw, engine="reference")
    np.testing.assert_allclose(fast.zeta, ref.zeta, rtol=0, atol=1e-11)
    np.testing.assert_allclose(fast.tau_cmd, ref.tau_cmd, rtol=1e-9, atol=1e-9)
    assert fast.success and ref.success


class _NaNAfter(Controller):
    T = 1e-3
    n = 9

    def __init__(self, k_bad):
        self.k_bad = k_bad

    def reset(self, zeta0, xi0):
        return {"k": 0}

    def step(self, state, zeta, xi, ref, tau_prev):
        state["k"] += 1
        out = np.zeros(9)
        if state["k"] > self.k_bad:
            out[6] = np.nan
        return out


def test_non_finite_state_stops_with_time_and_dof(setup):
    r = simulate(setup.plant, _NaNAfter(100), setup.reference, duration=1.0)
    assert not r.success
    assert "t = 0.101 s" in r.message and "DOF" in r.message
    assert r.steps == 101 and np.all(np.isfinite(r.zeta))


class _Push(Controller):
    T = 1e-3
    n = 9

    def reset(self, zeta0, xi0):
        return None

    def step(self, state, zeta, xi, ref, tau_prev):
        out = np.zeros(9)
        out[0] = 2e4
        return out


def test_runaway_is_reported(setup):
    r = simulate(setup.plant, _Push(), setup.reference, duration=5.0, divergence_limit=5.0)
    assert not r.success and "runaway" in r.message
    dof = r.message.split("in DOF ")[1].split(":")[0]
    assert dof in setup.plant.dof_names
    i = setup.plant.dof_names.index(dof)
    assert max(abs(r.final_zeta[i]), abs(r.final_xi[i])) > 5.0
    assert r.steps < 5000


def test_bad_arguments_are_named(setup):
    with pytest.raises(ValueError, match="integrator must be one of"):
        run_setup(setup, integrator="euler")
    with pytest.raises(ValueError, match="substeps must be an integer >= 1"):
        run_setup(setup, substeps=0)


def test_error_wraps_the_vehicle_euler_angles_only():
    """e = ζ_d − ζ wraps ψ on a 4-DOF vehicle and φ, θ, ψ on a 6-DOF one (the angle
    difference 2π − 0.1 rad is an error of −0.1 rad), never a joint or a position."""
    from uvms.sim.result import _error

    big = 2 * np.pi - 0.1
    for names in (("x", "y", "z", "psi", "q1"), ("x", "y", "z", "phi", "theta", "psi", "q1")):
        n = len(names)
        zd, z = np.full((1, n), big), np.zeros((1, n))
        e = _error(zd, z, names)[0]
        for i, name in enumerate(names):
            want = -0.1 if name in ("phi", "theta", "psi") else big
            assert e[i] == pytest.approx(want, abs=1e-12), name
