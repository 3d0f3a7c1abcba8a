"""simulate_batch: parallel runs of one plant equal the same runs done one at a time."""

import numba as nb
import numpy as np
import pytest
from _helpers import LOOP_FIELDS, assert_close_to_scale

from uvms.control.dtde import DTDE
from uvms.errors import ConfigError
from uvms.scenarios.loader import build, load_scenario
from uvms.sim.batch import BatchRun, simulate_batch
from uvms.sim.disturbances import SineDisturbance
from uvms.sim.simulator import simulate


def _threads(n):
    """n threads, or as many as numba has (``taskset -c 0`` leaves it one)."""
    return None if n is None else min(n, nb.config.NUMBA_NUM_THREADS)


FIELDS = LOOP_FIELDS


@pytest.fixture(scope="module")
def paper():
    return build(load_scenario("paper-sim"))


def _runs(paper):
    c = paper.controller
    runs = []
    for i, scale in enumerate((1.0, 0.5, 2.0, 1.5, 0.8)):
        ctrl = DTDE(c.T, np.asarray(c.Mbar_prime) * scale, c.K_P, c.K_D, n=9)
        dist = SineDisturbance(tuple(np.full(9, 5.0 * i)), onset=0.3)
        runs.append(BatchRun(ctrl, paper.reference, dist, xi0=np.full(9, 0.01 * i)))
    # a run that runs away: stopped with time and DOF, the others go on
    runs.append(BatchRun(DTDE(c.T, np.full(9, 1e5), c.K_P, c.K_D, n=9), paper.reference,
                         xi0=np.full(9, 0.1)))  # fmt: skip
    return runs


@pytest.mark.parametrize(
    ("integrator", "substeps", "every", "threads"),
    [("rk4", 1, 1, 2), ("semi_implicit_euler", 2, 3, 1), ("rk4", 1, 5, None)],
)
def test_batch_equals_single_runs(paper, integrator, substeps, every, threads):
    runs = _runs(paper)
    kw = dict(duration=0.6, integrator=integrator, substeps=substeps, log_every=every)
    batch = simulate_batch(paper.plant, runs, threads=_threads(threads), **kw,
                           divergence_limit=50.0)  # fmt: skip
    assert len(batch) == len(runs)
    assert not batch[-1].success and "runaway" in batch[-1].message
    assert sum(b.success for b in batch) == len(runs) - 1
    for run, b in zip(runs, batch, strict=True):
        a = simulate(
            paper.plant, run.controller, run.reference, disturbance=run.disturbance,
            zeta0=run.zeta0, xi0=run.xi0, divergence_limit=50.0, **kw,
        )  # fmt: skip
        assert (a.success, a.message, a.completed) == (b.success, b.message, b.completed)
        for f in FIELDS:
            assert_close_to_scale(getattr(a, f), getattr(b, f), f)
        assert_close_to_scale(a.final_zeta, b.final_zeta, "final_zeta")
        if every > 1:
            assert_close_to_scale(a.full.zeta, b.full.zeta, "full.zeta")


def test_batch_rejects_python_controller(paper):
    class Mine(DTDE):
        def step(self, state, zeta, xi, ref, tau_prev):
            return super().step(state, zeta, xi, ref, tau_prev)

    c = paper.controller
    with pytest.raises(ConfigError, match="run 0: Mine has no compiled form"):
        simulate_batch(paper.plant, [BatchRun(Mine(c.T, c.Mbar_prime, c.K_P, c.K_D, n=9),
                                              paper.reference)], duration=0.1)  # fmt: skip
    with pytest.raises(ConfigError, match="threads"):
        simulate_batch(paper.plant, [BatchRun(c, paper.reference)], duration=0.1, threads=0)


def test_batch_of_ctc_with_own_models_equals_single_runs():
    # each run's CTC evaluates its own model (different model-error factors) in the batch
    from uvms.control.ctc import CTC, model_with_error

    setup = build(load_scenario("tuned-ctc"))
    c = setup.controller
    models = [model_with_error(setup.plant, added_mass=f, damping=2 - f) for f in (1, 1.3, 0.7)]
    ctcs = [CTC(c.T, m, c.K_P, c.K_D, n=9) for m in models]
    runs = [BatchRun(x, setup.reference, xi0=np.full(9, 0.02)) for x in ctcs]
    batch = simulate_batch(setup.plant, runs, duration=0.5, integrator="rk4",
                           threads=_threads(2))  # fmt: skip
    finals = []
    for run, b in zip(runs, batch, strict=True):
        a = simulate(setup.plant, run.controller, run.reference, xi0=run.xi0, duration=0.5,
                     integrator="rk4", loop="python")  # fmt: skip
        assert a.success and b.success
        for f in FIELDS:
            assert_close_to_scale(getattr(a, f), getattr(b, f), f)
        finals.append(b.tau_cmd[-1])
    assert not np.allclose(finals[0], finals[1])  # the models did differ
