"""The log's end-effector pass equals the per-state kinematics, bit for bit.

``UVMS.end_effector_positions`` (work arrays allocated once for all rows) is
held to ``UVMS.end_effector_position`` (one state at a time; itself held to
Pinocchio in test_model_generic.py) exactly, at every logged step of real runs
and on random trees with revolute, continuous, prismatic and fixed joints under
4- and 6-DOF vehicles: the run records of test_behaviour_golden.py hash them.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_model_generic import build as random_plant

from uvms.errors import ShapeError
from uvms.model.build import Options
from uvms.scenarios.loader import build, load_scenario, run_setup


def per_row(plant, zetas):
    return np.array([plant.end_effector_position(z) for z in zetas])


@pytest.mark.filterwarnings("ignore:controller.K_P is 0")  # bluerov2-alpha5's gains, on purpose
@pytest.mark.parametrize(
    ("scenario", "duration"),
    [("paper-sim", 6.0), ("pool-experiment", 0.5), ("bluerov2-alpha5", 3.0)],
)
def test_every_logged_step_equals_end_effector_position(scenario, duration):
    setup = build(load_scenario(scenario))
    r = run_setup(setup, duration=duration)
    assert r.success, r.message
    assert r.rows > 100
    for zetas in (r.zeta, r.zeta_d):
        fast = setup.plant.end_effector_positions(zetas)
        assert fast.shape == (r.rows, 3)
        np.testing.assert_array_equal(fast, per_row(setup.plant, zetas))


cases = st.tuples(st.integers(0, 2**31), st.sampled_from(["4dof", "6dof"]), st.integers(1, 6))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases)
def test_random_trees_equal_end_effector_position(case):
    seed, dofs, n_links = case
    rng = np.random.default_rng(seed)
    plant, _, _ = random_plant(rng, dofs, n_links, Options(hydrodynamics=False))
    zetas = rng.uniform(-1.5, 1.5, (50, plant.dof))
    zetas[:, :3] *= 10.0  # vehicle positions of metres
    np.testing.assert_array_equal(plant.end_effector_positions(zetas), per_row(plant, zetas))


def test_shapes(plant):
    assert plant.end_effector_positions(np.empty((0, plant.dof))).shape == (0, 3)
    with pytest.raises(ShapeError, match=r"\(N, 9\)"):
        plant.end_effector_positions(np.zeros((5, 8)))
    with pytest.raises(ShapeError):
        plant.end_effector_positions(np.zeros(9))
