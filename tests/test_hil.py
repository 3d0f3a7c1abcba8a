"""Hardware-in-the-loop equals simulation; faults end in consistent run directories.

The two-process tests start ``uvms hil plant`` and ``uvms hil controller`` as
subprocesses on loopback and synchronise on the lines they print (the port the
plant listens on, "controller: step 100", "went silent", "saved") and the files
they write, never on elapsed time. The long ``timeout=`` on reads only keeps a
broken build from hanging the suite.
"""

import json
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from _helpers import LOOP_FIELDS, assert_close_to_scale

from uvms.hil import ControllerRuntime, PlantServer, Transport
from uvms.runs.run import run_scenario
from uvms.scenarios.loader import build, load_scenario_text, run_setup

SRC = str(Path(__file__).resolve().parents[1] / "src")
PAPER_SHORT = ["simulation.duration=1.5", "analysis.steady_from=0.5",
               "trajectory.truncate=true", "disturbance.onset=0.5"]  # fmt: skip
ROV_SHORT = ["simulation.duration=0.6", "analysis.steady_from=0.2", "trajectory.truncate=true"]
GUARD = 600  # s: only so that a broken build cannot hang the suite


def _setup(name, sets):
    return build(load_scenario_text(name, sets)[2])


class QueueTransport(Transport):
    """A user's own transport (here two in-memory queues) in place of UDP."""

    def __init__(self, inbox, outbox):
        self.inbox, self.outbox = inbox, outbox

    def send(self, data):
        self.outbox.put(bytes(data))

    def recv(self, timeout):
        try:
            return self.inbox.get(timeout=timeout) if timeout > 0 else self.inbox.get_nowait()
        except queue.Empty:
            return None


def _same_as_simulation(res, sim, what):
    assert res.steps == sim.steps and res.final_t == sim.final_t, what
    for f in LOOP_FIELDS:
        assert_close_to_scale(getattr(res, f), getattr(sim, f), f"{what}: {f}")
    for key, arr in sim.channels.items():
        assert_close_to_scale(res.channels[key], arr, f"{what}: {key}")
    assert_close_to_scale(res.final_zeta, sim.final_zeta, f"{what}: final_zeta")
    assert_close_to_scale(res.final_xi, sim.final_xi, f"{what}: final_xi")


@pytest.mark.parametrize(("name", "sets"), [("paper-sim", PAPER_SHORT),
                                            ("bluerov2-alpha5", ROV_SHORT)])  # fmt: skip
def test_python_api_with_own_transport_equals_simulation(name, sets):
    a, b = queue.Queue(), queue.Queue()
    plant_setup, ctrl_setup = _setup(name, sets), _setup(name, sets)
    server = PlantServer(plant_setup, QueueTransport(a, b), mode="lockstep", timeout=30,
                         say=lambda s: None)  # fmt: skip
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("plant", server.serve()), daemon=True)
    th.start()
    rt = ControllerRuntime(ctrl_setup, QueueTransport(b, a), timeout=30, say=lambda s: None)
    ctrl = rt.run()
    th.join(GUARD)
    sim = run_setup(_setup(name, sets))
    assert sim.success and ctrl.status == "complete" and out["plant"].status == "complete"
    assert np.any(sim.tau_d != 0) or name != "paper-sim"
    _same_as_simulation(out["plant"].result, sim, "plant side")
    _same_as_simulation(ctrl.result, sim, "controller side")
    assert ctrl.summary["stale_measurements"] == 0 and ctrl.summary["steps"] == sim.steps


class Child:
    """A ``uvms`` subprocess whose stdout lines are read into a queue."""

    def __init__(self, *args, env=None):
        e = dict(os.environ, PYTHONPATH=SRC, PYTHONUNBUFFERED="1")
        self.p = subprocess.Popen([sys.executable, "-m", "uvms.cli", *args],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  env=e)  # fmt: skip
        self.lines, self.q = [], queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stdout:
            self.q.put(line)
        self.q.put(None)

    def wait_for(self, pattern):
        """The first line (from now on) matching ``pattern``; fails if the child ends first."""
        while True:
            line = self.q.get(timeout=GUARD)
            if line is None:
                raise AssertionError(f"child ended before {pattern!r}:\n{''.join(self.lines)}")
            self.lines.append(line)
            m = re.search(pattern, line)
            if m:
                return m

    def finish(self):
        rc = self.p.wait(GUARD)
        while (line := self.q.get(timeout=GUARD)) is not None:
            self.lines.append(line)
        return rc, "".join(self.lines)


def _plant(tmp, name, sets, *extra):
    c = Child("hil", "plant", name, "--listen", "udp://127.0.0.1:0", "--out", str(tmp),
              *[a for s in sets for a in ("--set", s)], *extra)  # fmt: skip
    port = int(c.wait_for(r"server on udp://127\.0\.0\.1:(\d+)").group(1))
    return c, port


def _controller(tmp, name, sets, port, *extra):
    return Child("hil", "controller", name, "--plant", f"udp://127.0.0.1:{port}", "--out",
                 str(tmp), *[a for s in sets for a in ("--set", s)], *extra)  # fmt: skip


def _status(d):
    return json.loads((Path(d) / "manifest.json").read_text())


def _npz(d):
    with np.load(Path(d) / "trajectory.npz") as z:
        return {k: z[k] for k in z.files if k != "meta_json"}


@pytest.mark.parametrize(("name", "sets"), [("paper-sim", PAPER_SHORT),
                                            ("bluerov2-alpha5", ROV_SHORT)])  # fmt: skip
def test_lockstep_on_loopback_equals_uvms_run(tmp_path, name, sets):
    plant, port = _plant(tmp_path / "plant", name, sets, "--lockstep")
    ctrl = _controller(tmp_path / "ctrl", name, sets, port)
    rc_c, out_c = ctrl.finish()
    rc_p, out_p = plant.finish()
    assert rc_c == 0 and rc_p == 0, out_c + out_p
    run_scenario(name, tmp_path / "run", sets, figures=False)
    ref = _npz(tmp_path / "run")
    for side in ("plant", "ctrl"):
        assert _status(tmp_path / side)["status"] == "complete"
        got = _npz(tmp_path / side)
        assert set(got) == set(ref), side
        for key, arr in ref.items():
            if arr.dtype.kind == "f":
                assert_close_to_scale(got[key], arr, f"{side}: {key}")
            else:
                assert np.array_equal(got[key], arr), f"{side}: {key}"
    timing = __import__("pyarrow.parquet").parquet.read_table(tmp_path / "ctrl" / "timing.parquet")
    assert timing.num_rows == len(ref["t"])
    m = json.loads((tmp_path / "ctrl" / "metrics.json").read_text())
    assert m["hil"]["steps"] == len(ref["t"]) and "round_trip_us" in m["hil"]
    assert "round trip" in out_c and "missed deadlines 0" in out_c


LONG = ["simulation.duration=60", "analysis.steady_from=0.5"]


def test_sigkill_controller_plant_zeroes_saves_and_serves_again(tmp_path):
    plant, port = _plant(tmp_path / "plant", "paper-sim", LONG, "--realtime")
    ctrl = _controller(tmp_path / "c1", "paper-sim", LONG, port)
    ctrl.wait_for(r"controller: step 100 of")
    ctrl.p.send_signal(signal.SIGKILL)
    ctrl.finish()
    line = plant.wait_for(r"plant: the controller went silent.*")
    assert "actuators set to zero" in line.group(0) and "--timeout 0.1 s" in line.group(0)
    plant.wait_for(r"plant: saved failed run")
    st = _status(tmp_path / "plant")
    assert st["status"] == "failed" and "went silent" in st["message"]
    traj = _npz(tmp_path / "plant")
    assert len(traj["t"]) >= 100 and np.all(np.isfinite(traj["zeta"]))
    m = json.loads((tmp_path / "plant" / "metrics.json").read_text())
    assert m["hil"]["controller_silent"] and m["hil"]["actuators_zeroed_at_s"] is not None
    names = {f["name"] for f in st["files"]}
    assert {"trajectory.npz", "trajectory.parquet", "metrics.json"} <= names
    # it keeps serving: a restarted controller reconnects; SIGTERM then ends both interrupted
    plant.wait_for(r"waiting for a controller hello")
    ctrl2 = _controller(tmp_path / "c2", "paper-sim", LONG, port)
    ctrl2.wait_for(r"controller: step 100 of")
    ctrl2.p.send_signal(signal.SIGTERM)
    rc2, out2 = ctrl2.finish()
    rc_p, out_p = plant.finish()
    assert rc2 == 130 and rc_p == 130, out2 + out_p
    for d in ("c2", "plant"):
        st = _status(tmp_path / d)
        assert st["status"] == "interrupted", (d, st)
        assert len(_npz(tmp_path / d)["t"]) >= 100


def test_killed_plant_stops_controller_failed_with_trajectory(tmp_path):
    plant, port = _plant(tmp_path / "plant", "paper-sim", LONG, "--realtime")
    ctrl = _controller(tmp_path / "ctrl", "paper-sim", LONG, port)
    ctrl.wait_for(r"controller: step 100 of")
    plant.p.send_signal(signal.SIGKILL)
    plant.finish()
    rc, out = ctrl.finish()
    assert rc == 1, out
    st = _status(tmp_path / "ctrl")
    assert st["status"] == "failed" and "went silent" in st["message"], st
    assert "--timeout 0.1 s" in st["message"]
    traj = _npz(tmp_path / "ctrl")
    assert len(traj["t"]) >= 100 and not bool(traj["complete"])


def test_sigint_plant_ends_both_interrupted(tmp_path):
    plant, port = _plant(tmp_path / "plant", "paper-sim", LONG, "--realtime")
    ctrl = _controller(tmp_path / "ctrl", "paper-sim", LONG, port)
    ctrl.wait_for(r"controller: step 100 of")
    plant.p.send_signal(signal.SIGINT)
    rc_p, out_p = plant.finish()
    rc_c, out_c = ctrl.finish()
    assert rc_p == 130 and rc_c == 130, out_p + out_c
    # the controller printed its step 100, so it logged 100 rows; the plant had sent the
    # 100th measurement, whose row it logs with the next command: at least 99 rows
    for d, rows in (("ctrl", 100), ("plant", 99)):
        assert _status(tmp_path / d)["status"] == "interrupted"
        assert len(_npz(tmp_path / d)["t"]) >= rows


def _run(*args):
    e = dict(os.environ, PYTHONPATH=SRC)
    return subprocess.run([sys.executable, "-m", "uvms.cli", *args], capture_output=True,
                          text=True, env=e, timeout=GUARD)  # fmt: skip


def test_port_in_use_and_bad_addresses_exit_2(tmp_path):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    try:
        r = _run("hil", "plant", "paper-sim", "--listen", f"udp://127.0.0.1:{port}")
    finally:
        s.close()
    assert r.returncode == 2 and "port is in use" in r.stderr and "Traceback" not in r.stderr
    r = _run("hil", "controller", "paper-sim", "--plant", "udp://no-such-host.invalid:9870")
    assert r.returncode == 2 and "does not resolve" in r.stderr, r.stderr
    r = _run("hil", "controller", "paper-sim", "--plant", "tcp://127.0.0.1:1")
    assert r.returncode == 2 and "udp://HOST:PORT" in r.stderr
    r = _run("hil", "controller", "paper-sim", "--plant", "udp://127.0.0.1:1",
             "--connect-timeout", "0.5", "--out", str(tmp_path / "c"))  # fmt: skip
    assert r.returncode == 2 and "no hello from a plant" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert _status(tmp_path / "c")["status"] == "failed"


def test_other_model_is_refused_naming_both_sides(tmp_path):
    plant, port = _plant(tmp_path / "plant", "paper-sim", PAPER_SHORT)
    r = _run(
        "hil",
        "controller",
        "bluerov2-alpha5",
        "--plant",
        f"udp://127.0.0.1:{port}",
        "--out",
        str(tmp_path / "c"),
        *[a for s in ROV_SHORT for a in ("--set", s)],
    )
    plant.p.send_signal(signal.SIGINT)
    plant.finish()
    assert r.returncode == 2, r.stderr
    assert "refused" in r.stderr and "controller 10" in r.stderr and "plant 9" in r.stderr


class Mangler(QueueTransport):
    """Sends every datagram twice, with garbage and a truncated copy in between."""

    def send(self, data):
        super().send(data)
        super().send(b"\x00garbage")
        super().send(data[:-3])
        super().send(data)


def test_duplicated_and_malformed_datagrams_are_dropped_and_counted():
    sets = ["simulation.duration=0.3", "analysis.steady_from=0.1", "trajectory.truncate=true"]
    a, b = queue.Queue(), queue.Queue()
    server = PlantServer(_setup("paper-sim", sets), Mangler(a, b), mode="lockstep", timeout=30,
                         say=lambda s: None)  # fmt: skip
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("plant", server.serve()), daemon=True)
    th.start()
    ctrl = ControllerRuntime(_setup("paper-sim", sets), Mangler(b, a), timeout=30,
                             say=lambda s: None).run()  # fmt: skip
    th.join(GUARD)
    sim = run_setup(_setup("paper-sim", sets))
    _same_as_simulation(ctrl.result, sim, "controller side")
    _same_as_simulation(out["plant"].result, sim, "plant side")
    d = ctrl.summary["dropped"]
    assert d["duplicate"] >= sim.steps and d["malformed"] >= 2 * sim.steps
    assert out["plant"].summary["dropped"]["malformed"] >= 2 * sim.steps


class Dropper(QueueTransport):
    """Loses the measurements of the given steps."""

    def __init__(self, inbox, outbox, lose):
        super().__init__(inbox, outbox)
        self.lose = lose

    def send(self, data):
        from uvms.hil import protocol as P

        msg, _ = P.try_decode(data)
        if isinstance(msg, P.Measurement) and msg.seq in self.lose:
            return
        super().send(data)


def test_realtime_lost_measurement_is_stale_and_the_last_one_held():
    # T = 10 ms (bluerov2-alpha5): measurement k+1 cannot come before release k
    sets = ROV_SHORT
    lose = {20, 35}
    a, b = queue.Queue(), queue.Queue()
    server = PlantServer(_setup("bluerov2-alpha5", sets), Dropper(a, b, lose), mode="realtime",
                         timeout=5, say=lambda s: None)  # fmt: skip
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("plant", server.serve()), daemon=True)
    th.start()
    ctrl = ControllerRuntime(_setup("bluerov2-alpha5", sets), QueueTransport(b, a), timeout=5,
                             say=lambda s: None).run()  # fmt: skip
    th.join(GUARD)
    tm = ctrl.timing
    for k in lose:
        assert tm["stale"][k] and tm["measurement_seq"][k] < k
        assert np.array_equal(ctrl.result.zeta_meas[k], ctrl.result.zeta_meas[k - 1])
    assert ctrl.summary["stale_measurements"] >= len(lose)
    assert ctrl.status == "complete" and out["plant"].status == "complete"


def test_sched_fifo_refused_says_so_and_carries_on(monkeypatch):
    from uvms.errors import ConfigError
    from uvms.hil import common

    def refuse(*a):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(common.os, "sched_setscheduler", refuse)
    said = []
    out = common.pin_and_prioritise(None, True, said.append)
    assert out == {"cpu": None, "sched_fifo": False}
    assert "SCHED_FIFO not permitted" in said[0] and "normal priority" in said[0]
    with pytest.raises(ConfigError, match="--cpu 99"):
        common.pin_and_prioritise(99, False, said.append)


def test_wakeup_lateness_never_early_and_rejects_bad_periods():
    """The floor measurement waits with the runtime's own wait: it never returns before
    a release (lateness ≥ 0 at every step), and a non-positive T or duration is refused."""
    from uvms.hil import wakeup_lateness

    late = wakeup_lateness(2e-3, 0.05, say=lambda m: None)
    assert late.shape == (25,)
    assert np.all(np.isfinite(late)) and late.min() >= 0.0
    for T, secs in ((0.0, 1.0), (1e-3, -1.0)):
        with pytest.raises(ValueError, match="must both be > 0"):
            wakeup_lateness(T, secs)
