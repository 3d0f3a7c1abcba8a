"""Run directories never mix or lose results: refusal, --overwrite, lock, manifest, Ctrl-C."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uvms.cli import main
from uvms.runs.rundir import LOCK

KEYS = ["simulation.duration=0.5", "trajectory.truncate=true", "analysis.steady_from=0.1"]
SHORT = ["--set", KEYS[0], "--set", KEYS[1], "--set", KEYS[2], "--quiet", "--no-figures"]


def _manifest(d):
    return json.loads((d / "manifest.json").read_text())


def _err(capsys):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_manifest_lists_every_file_with_size_and_sha256(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "paper-sim", "--out", str(out), *SHORT]) == 0
    m = _manifest(out)
    assert m["status"] == "complete" and m["message"] == "completed"
    on_disk = sorted(p.name for p in out.iterdir() if p.name != "manifest.json")
    assert sorted(f["name"] for f in m["files"]) == on_disk  # nothing missing, no lock left
    assert {"trajectory.npz", "trajectory.parquet", "metrics.json", "scenario.toml"} <= set(on_disk)
    for f in m["files"]:
        data = (out / f["name"]).read_bytes()
        assert f["bytes"] == len(data) and f["sha256"] == hashlib.sha256(data).hexdigest()


def test_non_empty_out_is_refused_and_overwrite_clears_it(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "paper-sim", "--out", str(out), *SHORT]) == 0
    (out / "stale-from-another-run.png").write_bytes(b"old")
    before = (out / "metrics.json").read_bytes()
    capsys.readouterr()
    assert main(["run", "paper-sim", "--out", str(out), *SHORT]) == 2
    err = _err(capsys)
    assert "is not empty" in err and "--overwrite" in err
    assert (out / "metrics.json").read_bytes() == before  # untouched
    # a file the run did not write is never cleared (issue 20): named, and kept
    assert main(["run", "paper-sim", "--out", str(out), "--overwrite", *SHORT]) == 2
    assert "'stale-from-another-run.png' is not a file of this uvms run" in _err(capsys)
    assert (out / "stale-from-another-run.png").read_bytes() == b"old"
    (out / "stale-from-another-run.png").unlink()
    (out / "tracking.png").write_bytes(b"a figure of an earlier run")  # uvms's own name
    assert main(["run", "paper-sim", "--out", str(out), "--overwrite", *SHORT]) == 0
    assert not (out / "tracking.png").exists()  # --no-figures: the old figure is gone
    assert _manifest(out)["status"] == "complete"


def test_overwrite_never_empties_a_folder_that_is_not_a_run(tmp_path, capsys):
    (tmp_path / "thesis.tex").write_text("precious")
    assert main(["run", "paper-sim", "--out", str(tmp_path), "--overwrite", *SHORT]) == 2
    assert "not a uvms run directory" in _err(capsys)
    assert (tmp_path / "thesis.tex").read_text() == "precious"
    assert not (tmp_path / LOCK).exists()


def test_a_second_run_into_a_locked_directory_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys; from uvms.runs.rundir import RunDir; r = RunDir(sys.argv[1]).open(); "
         "print('locked', flush=True); sys.stdin.readline()", str(out)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert main(["run", "paper-sim", "--out", str(out), "--overwrite", *SHORT]) == 2
        err = _err(capsys)
        assert "in use by another uvms run" in err and f"pid {holder.pid}" in err
        assert _manifest(out)["status"] == "running"  # the first run's directory is untouched
    finally:
        holder.kill()
        holder.wait()
    # the holder died without cleaning up: its lock file stays, but the lock is gone with it
    assert (out / LOCK).exists()
    assert main(["run", "paper-sim", "--out", str(out), "--overwrite", *SHORT]) == 0
    assert _manifest(out)["status"] == "complete"


def test_any_exception_after_the_directory_exists_leaves_failed(tmp_path, monkeypatch):
    import uvms.runs.run

    def boom(*a, **k):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(uvms.runs.run, "fault_report", boom)
    with pytest.raises(RuntimeError):
        uvms.runs.run.run_scenario("paper-sim", tmp_path, KEYS)
    m = _manifest(tmp_path)
    assert m["status"] == "failed" and m["message"] == "RuntimeError: disk on fire"
    assert "trajectory.npz" in [f["name"] for f in m["files"]]


def test_memory_error_mid_run_is_exit_2_and_manifest_failed(tmp_path, monkeypatch, capsys):
    import uvms.scenarios.loader as loader

    real = loader.run_setup
    calls = []

    def run_setup(setup, **kw):
        calls.append(kw)
        if len(calls) == 2:  # the real run, after the warm-up
            raise MemoryError
        return real(setup, **kw)

    monkeypatch.setattr("uvms.runs.run.run_setup", run_setup)
    assert main(["run", "paper-sim", "--out", str(tmp_path), *SHORT]) == 2
    assert "out of memory" in _err(capsys)
    m = _manifest(tmp_path)
    assert m["status"] == "failed" and "MemoryError" in m["message"]


@pytest.mark.parametrize("key", ["simulation.duration=1e12", "simulation.substeps=100000"])
def test_huge_runs_are_refused_before_any_directory(tmp_path, capsys, key):
    out = tmp_path / "run"
    assert main(["run", "paper-sim", "--out", str(out), "--set", key, "--quiet"]) == 2
    err = _err(capsys)
    assert key.split("=")[0] in err and "at most" in err
    assert not out.exists()


def test_memory_estimate_refuses_naming_size_free_memory_and_output_every(
    tmp_path, capsys, monkeypatch
):
    from uvms.runs import run
    from uvms.sim import simulator

    for where in (simulator, run):  # a 1 GiB machine
        monkeypatch.setattr(where, "available_memory", lambda: 1 << 30)
    out = tmp_path / "run"
    args = [
        "run",
        "paper-sim",
        "--out",
        str(out),
        "--set",
        "simulation.duration=2000",
        "--set",
        "trajectory.truncate=true",
        "--quiet",
    ]
    assert main(args) == 2
    err = _err(capsys)
    assert "GiB of memory" in err and "1 GiB available" in err and "output.every" in err
    assert not out.exists()
    # the value it suggests does fit
    every = int(err.split("--set output.every=")[1].split(";")[0])
    need = simulator.memory_estimate(2_000_000, 9, 1, 0, every)
    assert need < 1 << 30 < simulator.memory_estimate(2_000_000, 9, 1, 0, 1)


@pytest.mark.parametrize(
    ("out", "needle"),
    [
        ("FILE", "is a file, not a directory"),
        ("FILE/sub", "is a file, so nothing can be created under it"),
        ("/proc/x", "cannot create the directory"),
        ("/proc/self", "cannot write there"),
    ],
)
def test_out_that_cannot_be_used_is_exit_2(tmp_path, capsys, out, needle):
    (tmp_path / "FILE").write_text("x")
    out = out.replace("FILE", str(tmp_path / "FILE"))
    assert main(["run", "paper-sim", "--out", out, *SHORT]) == 2
    assert needle in _err(capsys)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_out_is_exit_2(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert main(["run", "paper-sim", "--out", str(ro / "run"), *SHORT]) == 2
        assert "cannot create the directory" in _err(capsys)
    finally:
        ro.chmod(0o755)


def test_binary_and_non_utf8_scenario_files_are_exit_2(tmp_path, capsys):
    for name, data, needle in [
        ("bin.toml", bytes(range(256)), "binary"),
        ("latin1.toml", 'name = "caf\xe9"'.encode("latin-1"), "not UTF-8"),
    ]:
        f = tmp_path / name
        f.write_bytes(data)
        assert main(["run", str(f), "--quiet"]) == 2
        assert needle in _err(capsys)


def test_second_ctrl_c_while_saving_keeps_the_partial_trajectory(tmp_path, monkeypatch, capsys):
    """First Ctrl-C in the loop; second while saving (inside and after the trajectory write)."""
    import uvms.runs.run as run_mod

    real = run_mod.trajectory_arrays

    def arrays_then_ctrl_c(setup, result):
        os.kill(os.getpid(), signal.SIGINT)  # arrives while the trajectory is being saved
        return real(setup, result)

    monkeypatch.setattr(run_mod, "trajectory_arrays", arrays_then_ctrl_c)
    real_savez = run_mod.atomic_savez

    def slow_savez(*args, **kwargs):  # a loaded machine: the writer thread finishes last
        time.sleep(0.5)
        return real_savez(*args, **kwargs)

    monkeypatch.setattr(run_mod, "atomic_savez", slow_savez)
    calls = []

    def progress(k, n):
        calls.append(k)
        if k > n // 3:
            raise KeyboardInterrupt

    def run():
        from uvms.runs.run import run_scenario

        return run_scenario("paper-sim", tmp_path, KEYS, progress=progress,
                            notify=lambda s: print(s, file=sys.stderr))  # fmt: skip

    with pytest.raises(KeyboardInterrupt):
        run()
    assert "saving partial results… (Ctrl-C again to abort)" in capsys.readouterr().err
    m = _manifest(tmp_path)
    assert m["status"] == "interrupted" and "interrupted at t = " in m["message"]
    with np.load(tmp_path / "trajectory.npz") as z:
        assert not bool(z["complete"])
        assert 0 < z["zeta"].shape[0] < 500 and np.all(np.isfinite(z["zeta"]))
    assert [f["name"] for f in m["files"]] == ["scenario.toml", "trajectory.npz"]


#: `uvms run` as a child that stops at points the test names and waits for the test there
#: (one line on stdin), so that the signals arrive where the test means them, however
#: loaded the machine is: HOLD at the first progress call at or past the given fraction,
#: SAVING inside the shielded save of the trajectory after the interruption
HELD_RUN = """
import sys
import uvms.cli.console as console
import uvms.runs.run as runner
from uvms.cli import main
at = float(sys.argv.pop(1))
real_call, real_save = console.Progress.__call__, runner.atomic_savez
def call(self, k, n):
    real_call(self, k, n)
    if k >= at * n and not getattr(self, "held", False):
        self.held = True
        print("HOLD", flush=True)
        sys.stdin.readline()
def save(*a, **k):
    print("SAVING", flush=True)
    sys.stdin.readline()
    return real_save(*a, **k)
console.Progress.__call__ = call
runner.atomic_savez = save
sys.exit(main(sys.argv[1:]))
"""


def _held_run(out, at):
    return subprocess.Popen(
        [sys.executable, "-c", HELD_RUN, str(at), "run", "pool-experiment", "--out", str(out),
         "--no-figures"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _until(proc, marker):
    for line in proc.stdout:
        if line.strip() == marker:
            return
    raise AssertionError(f"the child ended before {marker}: {proc.stderr.read()}")


def test_ctrl_c_twice_on_the_command_line(tmp_path):
    """Real SIGINTs to a real `uvms run`: exit 130, the trajectory so far on disk, incomplete.

    The first arrives while the run is held at 25 %, the second while it is saving the
    trajectory (both points reported by the child, never guessed from the clock)."""
    out = tmp_path / "run"
    proc = _held_run(out, 0.25)
    try:
        _until(proc, "HOLD")
        proc.send_signal(signal.SIGINT)  # interrupts the held run
        _until(proc, "SAVING")
        proc.send_signal(signal.SIGINT)  # the second Ctrl-C, while the save is shielded
        proc.stdin.write("\n")
        proc.stdin.flush()
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "saving partial results… (Ctrl-C again to abort)" in err and "Traceback" not in err
    assert _manifest(out)["status"] == "interrupted"
    with np.load(out / "trajectory.npz") as z:
        assert not bool(z["complete"]) and 50_000 <= z["t"].size < 200_000


def test_read_only_file_system_is_exit_2(tmp_path, capsys, monkeypatch):
    """What a read-only mount answers (EROFS), for mkdir and for writing into an existing dir."""
    import builtins
    import errno
    import pathlib

    def erofs(*a, **k):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    with monkeypatch.context() as m:
        m.setattr(pathlib.Path, "mkdir", erofs)
        assert main(["run", "paper-sim", "--out", str(tmp_path / "new"), *SHORT]) == 2
        assert "cannot create the directory (Read-only file system)" in _err(capsys)
    real_open = builtins.open

    def ro_open(path, mode="r", *a, **k):
        if str(path).startswith(str(tmp_path)) and any(c in mode for c in "wax+"):
            erofs()
        return real_open(path, mode, *a, **k)

    monkeypatch.setattr(builtins, "open", ro_open)
    assert main(["run", "paper-sim", "--out", str(tmp_path), *SHORT]) == 2
    assert "cannot write there (Read-only file system)" in _err(capsys)


def test_default_directories_of_runs_in_the_same_second_differ(tmp_path, monkeypatch):
    from uvms.runs.rundir import default_dir

    monkeypatch.chdir(tmp_path)
    first = default_dir("paper-sim")
    first.mkdir(parents=True)
    second = default_dir("paper-sim")
    assert second != first and not second.exists()


def test_a_failed_run_says_it_is_not_a_result(tmp_path, capsys):
    assert main(["run", "divergence", "--out", str(tmp_path), "--quiet", "--no-figures"]) == 1
    out = capsys.readouterr().out
    assert "(not a complete result: manifest status 'failed')" in out
    assert _manifest(tmp_path)["status"] == "failed"


def test_sigterm_ends_a_run_like_ctrl_c(tmp_path):
    out = tmp_path / "run"
    proc = _held_run(out, 0.0)  # held at its first progress call
    try:
        _until(proc, "HOLD")
        proc.send_signal(signal.SIGTERM)
        _until(proc, "SAVING")
        proc.stdin.write("\n")
        proc.stdin.flush()
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    m = _manifest(out)
    assert m["status"] == "interrupted" and "interrupted at t = " in m["message"]
    with np.load(out / "trajectory.npz") as z:
        assert not bool(z["complete"]) and z["t"].size < 200_000


def test_ctrl_c_before_the_first_step_completes(tmp_path, capsys):
    def progress(k, n):
        raise KeyboardInterrupt

    from uvms.runs.run import run_scenario

    out = run_scenario("pool-experiment", tmp_path, KEYS, progress=progress, figures=False)
    assert out.result.steps == 0 and out.metrics["steps"] == 0
    assert _manifest(tmp_path)["status"] == "interrupted"
    with np.load(tmp_path / "trajectory.npz") as z:
        assert z["t"].size == 0 and not bool(z["complete"])


@settings(max_examples=15, deadline=None, derandomize=True)
@given(
    scenario=st.sampled_from(["paper-sim", "pool-experiment", "timing-jitter"]),
    every=st.sampled_from([1, 2, 3, 7]),
    stop=st.integers(0, 100),
)
def test_an_interrupt_at_any_step_leaves_a_consistent_directory(scenario, every, stop):
    import tempfile

    import pyarrow.parquet as pq

    from uvms.runs.run import run_scenario

    def progress(k, n):
        if k >= stop * n / 100:  # a Ctrl-C while the loop runs, or just after it
            raise KeyboardInterrupt

    keys = [
        "simulation.duration=0.05",
        "trajectory.truncate=true",
        "analysis.steady_from=0",
        f"output.every={every}",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        out = run_scenario(scenario, d, keys, progress=progress, figures=False)
        steps = out.result.steps
        m = _manifest(d)
        stopped = out.result.info["interrupted"]
        assert m["status"] == ("interrupted" if stopped else "complete") and m["steps"] == steps
        with np.load(d / "trajectory.npz") as z:
            assert z["t"].size == -(-steps // every) and bool(z["complete"]) is not stopped
        assert pq.read_table(d / "trajectory.parquet").num_rows == -(-steps // every)
        metrics = json.loads((d / "metrics.json").read_text())
        assert metrics["steps"] == steps and metrics["logged_rows"] == -(-steps // every)
        assert sorted(f["name"] for f in m["files"]) == sorted(
            p.name for p in d.iterdir() if p.name != "manifest.json"
        )
