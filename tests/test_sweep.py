"""`uvms sweep`: the sweep file, its expansion, execution on Dask, the table, resume."""

import os
import shlex
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pyarrow.parquet as pq
import pytest
from _helpers import same_result

from uvms.cli import main
from uvms.scenarios.loader import set_key, validate
from uvms.studies.sweep.engine import run_sweep
from uvms.studies.sweep.spec import SpecError, expand, load_spec, parse_spec

SHORT = """
[set]
"simulation.duration" = 0.3
"trajectory.truncate" = true
"analysis.steady_from" = 0.1
"""


def spec_file(tmp_path, body: str, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return p


def plan_of(tmp_path, body):
    spec, here = load_spec(spec_file(tmp_path, body))
    return expand(spec, here)


# --------------------------------------------------------------------------- spec and expansion


def test_grid_multiplies_out_with_seeds(tmp_path):
    plan = plan_of(tmp_path, """
        scenario = "paper-sim"
        seeds = 2
        [grid]
        "controller.T" = [0.0005, 0.001, 0.002]
        "controller.K_P[0]" = [0.2, 0.4]
    """)  # fmt: skip
    assert len(plan.runs) == 3 * 2 * 2
    got = {(r.values["controller.T"], r.values["controller.K_P[0]"], r.seed) for r in plan.runs}
    want = {(t, k, s) for t in (0.0005, 0.001, 0.002) for k in (0.2, 0.4) for s in (0, 1)}
    assert got == want
    assert [r.run_id for r in plan.runs] == [f"r{i:05d}" for i in range(12)]


def test_indices_address_vector_entries(tmp_path):
    plan = plan_of(tmp_path, """
        scenario = "paper-sim"
        [grid]
        "controller.K_P[3]" = [1.25]
        "trajectory.segments[1].to[4]" = [10.0]
    """)  # fmt: skip
    (run,) = plan.runs
    data = plan.base[None]
    import copy

    d = copy.deepcopy(data)
    for k, v in run.values.items():
        set_key(d, k, v)
    sc = validate(d)
    base = validate(data)
    kp = list(base.controller.K_P)
    kp[3] = 1.25
    assert list(sc.controller.K_P) == kp
    assert sc.trajectory.segments[1].to[4] == 10.0
    assert list(sc.trajectory.segments[1].to[:4]) == list(base.trajectory.segments[1].to[:4])


def test_random_draws_are_replayable_and_follow_their_distribution(tmp_path):
    body = """
        scenario = "paper-sim"
        [random]
        samples = 400
        seed = 7
        "plant.vehicle.mass" = { scale = [0.8, 1.2] }
        "controller.K_P[0]" = { normal = [0.4, 0.05] }
        "controller.K_D[0]" = { uniform = [1.0, 2.0] }
        "plant.arm.masses[4]" = { lognormal = [-1.0, 0.2] }
    """
    a, b = plan_of(tmp_path, body), plan_of(tmp_path, body)
    assert [r.values for r in a.runs] == [r.values for r in b.runs]
    c = plan_of(tmp_path, body.replace("seed = 7", "seed = 8"))
    assert [r.values for r in a.runs] != [r.values for r in c.runs]
    v = {k: np.array([r.values[k] for r in a.runs]) for k in a.runs[0].values}
    f = np.array([r.factors["plant.vehicle.mass"] for r in a.runs])
    np.testing.assert_allclose(v["plant.vehicle.mass"], 220.0 * f)  # scale multiplies the base
    assert 0.8 <= f.min() and f.max() <= 1.2 and abs(f.mean() - 1.0) < 0.02
    assert abs(v["controller.K_P[0]"].mean() - 0.4) < 0.01
    assert abs(v["controller.K_P[0]"].std() - 0.05) < 0.01
    assert 1.0 <= v["controller.K_D[0]"].min() and v["controller.K_D[0]"].max() <= 2.0
    assert abs(np.log(v["plant.arm.masses[4]"]).mean() + 1.0) < 0.03
    # the same draws from numpy's generator, in file order
    rng = np.random.default_rng(7)
    np.testing.assert_allclose(f, rng.uniform(0.8, 1.2, 400))
    np.testing.assert_allclose(v["controller.K_P[0]"], rng.normal(0.4, 0.05, 400))


def test_scale_of_a_vector_multiplies_every_entry(tmp_path):
    plan = plan_of(tmp_path, """
        scenario = "paper-sim"
        [random]
        samples = 3
        "plant.vehicle.added_mass" = { scale = [0.7, 1.3] }
    """)  # fmt: skip
    for r in plan.runs:
        f = r.factors["plant.vehicle.added_mass"]
        np.testing.assert_allclose(r.values["plant.vehicle.added_mass"],
                                   np.array([122.2, 220.0, 268.9, 30.1]) * f)  # fmt: skip


def test_unquoted_dotted_keys_are_the_same_keys(tmp_path):
    a = plan_of(tmp_path, 'scenario = "paper-sim"\n[grid]\n"controller.T" = [0.001, 0.002]\n')
    b = plan_of(tmp_path, 'scenario = "paper-sim"\n[grid]\ncontroller.T = [0.001, 0.002]\n')
    assert [r.values for r in a.runs] == [r.values for r in b.runs]


def test_seeds_without_randomness_warn(tmp_path):
    plan = plan_of(tmp_path, 'scenario = "paper-sim"\nseeds = 3\n')
    assert plan.warnings and "every seed gives the same run" in plan.warnings[0]
    noisy = plan_of(tmp_path, 'scenario = "paper-sim"\nseeds = [4, 9]\n'
                    '[set]\n"sensing.kind" = "scaled_pool"\n')  # fmt: skip
    assert not noisy.warnings and [r.seed for r in noisy.runs] == [4, 9]


@pytest.mark.parametrize(
    "body, named",
    [
        ('[grid]\n"plant.vehicle.mas" = [1.0]\n', "plant.vehicle.mas"),
        ('[grid]\n"controller.K_P[12]" = [1.0]\n', "controller.K_P[12]"),
        ('[grid]\n"plant.vehicle.mass" = [-5.0]\n', "plant.vehicle.mass"),
        ('[grid]\n"controller.T" = 0.001\n', "controller.T"),
        ('[set]\n"simulation.duraton" = 1.0\n', "simulation.duraton"),
        ('[set]\n"plant.vehicle.mass" = -1.0\n', "plant.vehicle.mass"),
        ('[random]\nsamples = 3\n"controller.kind" = { scale = [0.5, 1.5] }\n', "controller.kind"),
        ('[grid]\n"controller.Mbar_prime" = { scale = [0.5, -1.0] }\n', "controller.Mbar_prime"),
        ('[random]\nsamples = 3\n"controller.T" = { normal = [1] }\n', "controller.T"),
        ('[random]\nsamples = 3\n"controller.T" = { gauss = [1, 2] }\n', "controller.T"),
        ('[random]\nsamples = 3\n"controller.T" = { uniform = [2, 1] }\n', "controller.T"),
        ('[random]\nsamples = 3\n"plant.vehicle.masss" = { uniform = [1, 2] }\n',
         "plant.vehicle.masss"),
        ('[random]\n"controller.T" = { uniform = [1, 2] }\n', "samples"),
        ('sedes = 3\n', "sedes"),
        ('keep = "everything"\n', "keep"),
        ('controllers = ["dtde", "nonsense"]\n', "nonsense"),
    ],
)  # fmt: skip
def test_bad_keys_and_values_are_exit_2_naming_the_key(tmp_path, capsys, body, named):
    f = spec_file(tmp_path, 'scenario = "paper-sim"\n' + body)
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert named in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "o" / "results.parquet").exists()


def test_spec_model_is_frozen_and_strict():
    spec = parse_spec({"scenario": "paper-sim", "grid": {"controller.T": [0.001]}})
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        spec.scenario = "x"
    with pytest.raises(SpecError, match="seeds"):
        parse_spec({"scenario": "paper-sim", "seeds": 0})


# --------------------------------------------------------------------------- execution


NOISY = """
scenario = "paper-sim"
seeds = 2
[set]
"simulation.duration" = 0.3
"trajectory.truncate" = true
"analysis.steady_from" = 0.1
"sensing.kind" = "scaled_pool"
"sensing.velocity_cutoff_hz" = [50.0, 500.0]
"controller.Mbar_prime[8]" = 0.01
[grid]
"sensing.noise_scale" = [0.5, 2.0]
[random]
samples = 2
seed = 3
"plant.vehicle.mass" = { scale = [0.8, 1.2] }
"""

VOLATILE = {"wall_s", "cpu_s", "worker", "sim_wall_s"}


def _table(path):
    t = pq.read_table(path).to_pylist()
    return sorted(t, key=lambda r: r["run_id"])


def _same(a, b):
    assert [r["run_id"] for r in a] == [r["run_id"] for r in b]
    for ra, rb in zip(a, b, strict=True):
        assert set(ra) == set(rb)
        for k in ra:
            if k in VOLATILE:
                continue
            va, vb = ra[k], rb[k]
            assert same_result(va, vb), (ra["run_id"], k, va, vb)


def test_two_worker_processes_give_the_same_table_as_one_worker(tmp_path):
    f = spec_file(tmp_path, NOISY)
    one = run_sweep(f, tmp_path / "one", workers=1, processes=False, quiet=True, figures=False)
    two = run_sweep(f, tmp_path / "two", workers=2, processes=True, quiet=True)
    assert one.counts == two.counts == {"complete": 8}
    a = _table(tmp_path / "one" / "results.parquet")
    b = _table(tmp_path / "two" / "results.parquet")
    _same(a, b)
    assert len({r["worker"] for r in b}) == 2  # both processes ran something
    # seeds and noise scales changed the outcome (the table is not trivially equal)
    assert len({r["ee_rms_m"] for r in a}) == 8
    assert {
        "rms_psi",
        "max_q5",
        "ee_axis_rms_m_z",
        "effort_tv_dof_x",
        "plant.vehicle.mass:scale",
        "sensing.noise_scale",
        "seed",
        "status",
        "message",
        "wall_s",
        "worker",
    } <= set(a[0])
    assert all(r["wall_s"] > 0 for r in b)
    for name in ("vs_sensing_noise_scale.png", "vs_plant_vehicle_mass.png", "hist_ee_rms_m.png"):
        assert (tmp_path / "two" / name).stat().st_size > 0


def test_a_row_replays_with_uvms_run(tmp_path, capsys):
    import json

    f = spec_file(tmp_path, NOISY)
    run_sweep(f, tmp_path / "o", in_process=True, quiet=True, figures=False)
    row = _table(tmp_path / "o" / "results.parquet")[5]
    args = shlex.split(row["replay"])
    assert main(["run", "paper-sim", *args, "--out", str(tmp_path / "r"), "--quiet",
                 "--no-figures"]) == 0  # fmt: skip
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert same_result(m["ee_rms_m"], row["ee_rms_m"]) and same_result(m["rms"][3], row["rms_psi"])


def test_diverging_and_invalid_runs_are_rows_not_stops(tmp_path):
    f = spec_file(tmp_path, """
        scenario = "paper-sim"
        [set]
        "simulation.duration" = 0.5
        "trajectory.truncate" = true
        "analysis.steady_from" = 0.1
        "sensing.kind" = "scaled_pool"
        "sensing.velocity_cutoff_hz" = [50.0, 500.0]
        [grid]
        "controller.Mbar_prime[8]" = [0.01, 0.06]
        [random]
        samples = 6
        seed = 1
        "simulation.divergence_limit" = { uniform = [-1e4, 1e4] }
    """)  # fmt: skip
    out = run_sweep(f, tmp_path / "o", in_process=True, quiet=True)
    rows = _table(tmp_path / "o" / "results.parquet")
    assert len(rows) == 12
    good = [r for r in rows if r["simulation.divergence_limit"] > 100]
    bad = [r for r in rows if r["simulation.divergence_limit"] <= 0]
    assert len(good) + len(bad) == 12
    assert bad and all(r["status"] == "invalid" and "divergence_limit" in r["message"] for r in bad)
    # the paper's q5 gain (0.06) diverges with any estimated velocity (docs/studies/noise.md)
    failed = [r for r in good if r["controller.Mbar_prime[8]"] == 0.06]
    assert failed and all(r["status"] == "failed" and "q5" in r["message"] for r in failed)
    ok = [r for r in good if r["controller.Mbar_prime[8]"] == 0.01]
    assert ok and all(r["status"] == "complete" for r in ok)
    assert out.counts == {"complete": len(ok), "failed": len(failed), "invalid": len(bad)}


def test_stopped_sweep_resumes_to_the_full_table(tmp_path):
    f = spec_file(tmp_path, NOISY)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(f, tmp_path / "o", in_process=True, quiet=True, figures=False, stop_after=3,
                  flush_s=0.0)  # fmt: skip
    assert len(_table(tmp_path / "o" / "results.parquet")) == 3
    res = run_sweep(f, tmp_path / "o", in_process=True, quiet=True, figures=False)
    assert (res.skipped, res.ran) == (3, 5)
    rows = _table(tmp_path / "o" / "results.parquet")
    assert [r["run_id"] for r in rows] == [f"r{i:05d}" for i in range(8)]
    full = run_sweep(f, tmp_path / "ref", in_process=True, quiet=True, figures=False)
    assert full.ran == 8
    _same(rows, _table(tmp_path / "ref" / "results.parquet"))


#: `uvms sweep` writing the table after every run and stopping, to wait for the test, once
#: the table holds two rows (so the test kills it at a known point, not after a delay)
HELD_SWEEP = """
import sys
import uvms.studies.sweep.engine as e
import uvms.studies.sweep.table as t
e.run_sweep.__kwdefaults__["flush_s"] = 0.0
real = t.write_table
def write_table(path, rows, meta, **kw):
    real(path, rows, meta, **kw)
    if len(rows) == 2:
        print("TWO ROWS", flush=True)
        sys.stdin.readline()
t.write_table = write_table
from uvms.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_killed_sweep_process_resumes_without_duplicates(tmp_path):
    body = NOISY.replace("samples = 2", "samples = 6").replace(
        '"simulation.duration" = 0.3', '"simulation.duration" = 4.0'
    )
    f = spec_file(tmp_path, body)
    out = tmp_path / "o"
    p = subprocess.Popen([sys.executable, "-c", HELD_SWEEP, "sweep", str(f), "--out", str(out),
                          "--workers", "1", "--quiet", "--no-figures"],
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, text=True,
                         start_new_session=True)  # fmt: skip
    table = out / "results.parquet"
    try:
        assert p.stdout.readline().strip() == "TWO ROWS"
    finally:
        os.killpg(p.pid, signal.SIGKILL)  # the whole group: the cluster's worker too
        p.wait()
    kept = pq.read_metadata(table).num_rows
    assert kept == 2, kept
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1", "--quiet",
                 "--no-figures"]) == 0  # fmt: skip
    rows = _table(table)
    assert [r["run_id"] for r in rows] == [f"r{i:05d}" for i in range(24)]


def test_a_changed_sweep_file_is_refused(tmp_path, capsys):
    f = spec_file(tmp_path, 'scenario = "paper-sim"\n' + SHORT)
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--workers", "1", "--quiet",
                 "--no-figures"]) == 0  # fmt: skip
    f.write_text(f.read_text().replace("0.3", "0.4"))
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "different sweep" in err and "--out" in err and "delete" in err


def test_scheduler_address_joins_an_existing_cluster(tmp_path, capsys):
    from distributed import LocalCluster

    f = spec_file(tmp_path, NOISY)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:  # fmt: skip
        assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--scheduler",
                     cluster.scheduler_address, "--quiet", "--no-figures"]) == 0  # fmt: skip
        workers = set(cluster.scheduler_info["workers"])
    rows = _table(tmp_path / "o" / "results.parquet")
    assert len(rows) == 8 and {r["worker"] for r in rows} <= workers
    out = capsys.readouterr().out
    assert "runs: 8 complete" in out


def test_bad_scheduler_address_is_exit_2(tmp_path, capsys):
    f = spec_file(tmp_path, 'scenario = "paper-sim"\n' + SHORT)
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--scheduler",
                 "tcp://127.0.0.1:9", "--quiet"]) == 2  # fmt: skip
    assert "--scheduler" in capsys.readouterr().err


def test_show_prints_the_summary(tmp_path, capsys):
    f = spec_file(tmp_path, NOISY)
    run_sweep(f, tmp_path / "o", in_process=True, quiet=True, figures=False)
    assert main(["sweep", "show", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "sensing.noise_scale" in out and "ee_rms_m median" in out and "8 complete" in out
    assert main(["sweep", "show", str(tmp_path / "nothing")]) == 2
    assert main(["sweep", "show", str(tmp_path / "o"), "--metrics", "ee_rms"]) == 2
    assert "ee_rms_m" in capsys.readouterr().err  # the near miss


def test_keep_trajectories_writes_each_run_directory(tmp_path):
    f = spec_file(tmp_path, 'scenario = "paper-sim"\nkeep = "trajectories"\n' + SHORT
                  + '[grid]\n"controller.T" = [0.001, 0.002]\n')  # fmt: skip
    run_sweep(f, tmp_path / "o", in_process=True, quiet=True, figures=False)
    for rid in ("r00000", "r00001"):
        d = tmp_path / "o" / "runs" / rid
        assert {"metrics.json", "trajectory.npz", "scenario.toml", "manifest.json"} <= {
            p.name for p in d.iterdir()
        }
    rows = _table(tmp_path / "o" / "results.parquet")
    assert all(np.isfinite(r["effort_tv"]) for r in rows)  # the same columns as keep = "metrics"
    # the written scenario runs as it is
    assert main(["run", str(tmp_path / "o" / "runs" / "r00001" / "scenario.toml"), "--out",
                 str(tmp_path / "again"), "--quiet", "--no-figures"]) == 0  # fmt: skip


def test_controllers_list_runs_each_table(tmp_path):
    f = spec_file(tmp_path, 'scenario = "paper-sim"\ncontrollers = ["dtde", "pid"]\n' + SHORT
                  + '"disturbance.onset" = 0.0\n')  # fmt: skip
    run_sweep(f, tmp_path / "o", in_process=True, quiet=True, figures=False)
    rows = _table(tmp_path / "o" / "results.parquet")
    assert [r["controller"] for r in rows] == ["dtde", "pid"]
    assert rows[0]["ee_rms_m"] != rows[1]["ee_rms_m"]
    # the replay column carries the controller table too
    import json

    out = tmp_path / "pid"
    assert main(["run", "paper-sim", *shlex.split(rows[1]["replay"]), "--out", str(out), "--quiet",
                 "--no-figures"]) == 0  # fmt: skip
    assert same_result(
        json.loads((out / "metrics.json").read_text())["ee_rms_m"], rows[1]["ee_rms_m"]
    )


def test_grid_scale_multiplies_the_base_value(tmp_path):
    plan = plan_of(tmp_path, """
        scenario = "paper-sim"
        [grid]
        "controller.T" = [0.0005, 0.002]
        "controller.Mbar_prime" = { scale = [0.5, 2.0] }
    """)  # fmt: skip
    base = np.array([6, 6, 6, 6, 2, 2, 1, 0.8, 0.06])
    assert len(plan.runs) == 4
    for r in plan.runs:
        f = r.factors["controller.Mbar_prime"]
        assert f in (0.5, 2.0)
        np.testing.assert_allclose(r.values["controller.Mbar_prime"], base * f)
