"""The sweep engine's batched path (simulate_batch) gives the same rows as one task per run."""

import textwrap

import numpy as np
import pyarrow.parquet as pq
from _helpers import same_result

from uvms.studies.sweep.engine import group_runs, run_sweep
from uvms.studies.sweep.spec import expand, load_spec

#: timing columns: the only ones allowed to differ
TIMES = {"wall_s", "cpu_s", "worker", "sim_wall_s", "steps_per_s"}

GRID = """
scenario = "paper-sim"
seeds = 2
[set]
"simulation.duration" = 0.3
"trajectory.truncate" = true
"analysis.steady_from" = 0.1
[grid]
"simulation.divergence_limit" = [1e4, 0.05]
"disturbance.onset" = [0.05, 0.2]
[random]
samples = 3
seed = 3
"controller.K_P[0]" = { uniform = [-0.3, 0.5] }
"controller.Mbar_prime" = { scale = [0.8, 1.2] }
"""


def _spec(tmp_path, body, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return p


def _table(path):
    return pq.read_table(path).to_pylist()


def _same(a, b):
    return same_result(a, b)


def test_batched_rows_equal_one_task_per_run(tmp_path, monkeypatch):
    import uvms.sim.batch as batch
    import uvms.studies.sweep.execute as execute

    monkeypatch.setattr(execute, "_WARM", set())  # so the first call is the warm-up
    sizes = []
    real = batch.simulate_batch

    def counting(plant, runs, **kw):
        sizes.append(len(runs))
        return real(plant, runs, **kw)

    monkeypatch.setattr(execute, "simulate_batch", counting)
    spec = _spec(tmp_path, GRID)
    plan = expand(*load_spec(spec))
    groups = group_runs(plan.base, plan.runs, 1)
    assert any(len(g) > 1 for g in groups)  # the grid really is batched
    assert sorted(r.run_id for g in groups for r in g) == [r.run_id for r in plan.runs]
    one = run_sweep(spec, tmp_path / "one", in_process=True, quiet=True, figures=False,
                    batch=False)  # fmt: skip
    assert not sizes
    many = run_sweep(spec, tmp_path / "many", in_process=True, quiet=True, figures=False)
    # every run that validates went through simulate_batch (the first call is the warm-up)
    assert sum(sizes[1:]) == sum(r["status"] != "invalid" for r in many.rows)
    a = _table(tmp_path / "one" / "results.parquet")
    b = _table(tmp_path / "many" / "results.parquet")
    assert len(a) == len(b) == 24
    # a 0.05 divergence limit stops runs; a negative K_P is invalid
    assert {r["status"] for r in a} == {"complete", "failed", "invalid"}
    assert one.counts == many.counts
    for ra, rb in zip(a, b, strict=True):
        assert ra.keys() == rb.keys()
        diff = [k for k in ra if k not in TIMES and not _same(ra[k], rb[k])]
        assert not diff, f"{ra['run_id']}: {[(k, ra[k], rb[k]) for k in diff]}"


def test_batch_on_dask_and_non_batchable_runs(tmp_path):
    # pool sensing has no batch form: every run goes through run_task, same rows
    body = GRID.replace("[grid]", '"sensing.kind" = "pool"\n[grid]')
    spec = _spec(tmp_path, body)
    plan = expand(*load_spec(spec))
    assert all(len(g) == 1 for g in group_runs(plan.base, plan.runs, 1))
    out = run_sweep(_spec(tmp_path, GRID, "g.toml"), tmp_path / "dask", workers=2, quiet=True,
                    figures=False, processes=False)  # fmt: skip
    ref = run_sweep(_spec(tmp_path, GRID, "g.toml"), tmp_path / "ref", in_process=True,
                    quiet=True, figures=False, batch=False)  # fmt: skip
    assert out.counts == ref.counts
    a = _table(tmp_path / "dask" / "results.parquet")
    b = _table(tmp_path / "ref" / "results.parquet")
    for ra, rb in zip(a, b, strict=True):
        diff = [k for k in ra if k not in TIMES and not _same(ra[k], rb[k])]
        assert not diff, f"{ra['run_id']}: {diff}"
    assert np.isfinite([r["wall_s"] for r in a]).all()


def test_runs_beyond_the_batch_memory_run_alone(tmp_path, monkeypatch):
    import uvms.studies.sweep.execute as execute

    calls = []
    monkeypatch.setattr(execute, "simulate_batch", lambda *a, **k: calls.append(1))
    monkeypatch.setattr(execute, "BATCH_MEMORY", 1)  # no two runs fit: each runs alone
    spec = _spec(tmp_path, GRID)
    out = run_sweep(spec, tmp_path / "o", in_process=True, quiet=True, figures=False)
    ref = run_sweep(spec, tmp_path / "r", in_process=True, quiet=True, figures=False, batch=False)
    assert not calls
    for ra, rb in zip(out.rows, ref.rows, strict=True):
        assert not [k for k in ra if k not in TIMES and not _same(ra[k], rb[k])]
