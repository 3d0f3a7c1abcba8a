"""Issue 18: `uvms hil ardusub` against a client written from ArduPilot's JSON SITL readme
(libraries/SITL/examples/JSON/readme.md), not from the server's code.

The readme: SITL sends ``uint16 magic = 18458, uint16 frame_rate, uint32 frame_count,
uint16 pwm[16]`` (or magic 29569 with pwm[32]); the backend replies to the sender with a
JSON object preceded and terminated by a newline, holding timestamp, imu.gyro,
imu.accel_body, position, velocity and attitude (or quaternion).
"""

from __future__ import annotations

import json
import socket
import struct
import threading

import numpy as np
import pytest

G = 9.82  # the model's gravity
# a reply that should come: generous, as the first step may compile kernels on a loaded machine
REPLY_TIMEOUT = 120.0


class Client:
    """What ArduPilot's SITL does on the wire, per the readme."""

    def __init__(self, addr):
        self.addr = addr
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(REPLY_TIMEOUT)

    def send(self, count, pwm=(1500,) * 16, rate=400, magic=18458):
        n = 16 if magic == 18458 else 32
        pwm = list(pwm) + [1500] * (n - len(pwm))
        self.sock.sendto(struct.pack(f"<HHI{n}H", magic, rate, count, *pwm), self.addr)

    def receive(self):
        data, _ = self.sock.recvfrom(65536)
        text = data.decode("ascii")
        assert text.startswith("\n") and text.endswith("\n")
        return json.loads(text.strip())

    def exchange(self, count, **kw):
        self.send(count, **kw)
        return self.receive()

    def close(self):
        self.sock.close()


@pytest.fixture()
def flight(tmp_path):
    """A server on a free port in a thread; yields (client, physics-counter getter, out)."""
    from uvms.hil import ardusub

    lines, ready, done = [], threading.Event(), threading.Event()
    holder = {}

    def say(text):
        lines.append(text)
        if text.startswith("listening"):
            ready.set()

    orig = ardusub.ArduSubServer

    class Spy(orig):  # keep a handle on the server to read its counters
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            holder["server"] = self

    ardusub.ArduSubServer = Spy
    out = tmp_path / "flight"

    def run():
        try:
            holder["output"] = ardusub.fly(
                "bluerov2-alpha5-pwm",
                out,
                ["plant.current=[0.0, 0.0, 0.0]"],
                port=0,
                say=say,
                stop=done.is_set,
            )
        except BaseException as exc:  # surfaced by the test
            holder["error"] = exc
            ready.set()

    th = threading.Thread(target=run, daemon=True)
    th.start()
    try:
        assert ready.wait(120), "server did not start"
        assert "error" not in holder, holder.get("error")
        host_port = lines[0].split("UDP ")[1].split(" ")[0]
        host, port = host_port.rsplit(":", 1)
        client = Client((host, int(port)))
        yield client, holder, out, done, th
    finally:
        ardusub.ArduSubServer = orig
        done.set()
        th.join(60)


def test_reply_parses_and_rest_is_gravity(flight):
    client, holder, *_ = flight
    r = client.exchange(1)
    assert set(r) >= {"timestamp", "imu", "position", "velocity", "attitude"}
    assert set(r["imu"]) >= {"gyro", "accel_body"}
    assert r["timestamp"] == pytest.approx(1 / 400)
    np.testing.assert_allclose(r["position"], [0.0, 0.0, 2.0], atol=1e-4)  # the scenario's start
    # at rest and level (still water) the accelerometer reads the specific force of gravity,
    # (0, 0, -g); the trimmed vehicle's 2 N of buoyancy accelerates it by < 0.1 m/s^2
    np.testing.assert_allclose(r["imu"]["accel_body"], [0.0, 0.0, -G], atol=0.1)
    np.testing.assert_allclose(r["imu"]["gyro"], 0.0, atol=1e-2)  # the arm's residual moment


def test_frame_counts_new_repeated_lost_and_reset(flight):
    client, holder, *_ = flight
    r1 = client.exchange(1)
    r2 = client.exchange(2)
    assert r2["timestamp"] == pytest.approx(2 / 400)
    r2b = client.exchange(2)  # repeated: answered, not stepped
    assert r2b["timestamp"] == r2["timestamp"]
    r5 = client.exchange(5)  # frames 3 and 4 lost: one step
    assert r5["timestamp"] == pytest.approx(3 / 400)
    c = holder["server"].physics.counters
    assert (c.frames, c.repeated, c.lost) == (3, 1, 2)
    r0 = client.exchange(1)  # goes back: SITL restarted, the vehicle is reset
    assert r0["timestamp"] == pytest.approx(r1["timestamp"])
    assert c.resets == 1


def test_bad_magic_is_ignored_and_counted(flight):
    client, holder, *_ = flight
    client.sock.sendto(struct.pack("<HHI16H", 1234, 400, 1, *([1500] * 16)), client.addr)
    client.sock.sendto(b"\x1aH", client.addr)  # too short
    client.sock.settimeout(0.5)
    with pytest.raises(TimeoutError):
        client.receive()
    client.sock.settimeout(REPLY_TIMEOUT)
    assert holder["server"].physics.counters.bad == 2
    assert client.exchange(1)["timestamp"] == pytest.approx(1 / 400)  # still serving


def test_32_channel_packets(flight):
    client, holder, *_ = flight
    r = client.exchange(1, magic=29569, pwm=(1500,) * 32)
    assert r["timestamp"] == pytest.approx(1 / 400)


def _fly(client, pwm, frames, start=1):
    r = None
    for k in range(start, start + frames):
        r = client.exchange(k, pwm=pwm)
    return r


def test_neutral_pwm_gives_zero_thrust(flight):
    client, holder, *_ = flight
    _fly(client, (1500,) * 16, 40)
    phys = holder["server"].physics
    np.testing.assert_array_equal(phys.thrust, 0.0)


def test_vertical_channels_push_as_ardusub_expects(flight):
    """ArduSub's Vectored-6DOF motors 5-8 have throttle factor -1; ArduPilot's SITL turns
    factors into a body force (forward, lateral, -throttle): positive output pushes +z (down)."""
    client, holder, *_ = flight
    rn = _fly(client, (1500,) * 16, 200)
    z_neutral = rn["position"][2]
    rd = client.exchange(1, pwm=(1500,) * 16)  # reset
    pwm = [1500] * 4 + [1650] * 4
    r = _fly(client, pwm, 200, start=2)
    assert r["position"][2] > z_neutral + 0.02  # deeper than with neutral PWM
    assert r["velocity"][2] > 0.0
    # motor 1 alone (yaw factor +1): the vehicle yaws right (positive r)
    client.exchange(1)  # reset
    r = _fly(client, [1650] + [1500] * 15, 100, start=2)
    assert r["imu"]["gyro"][2] > 0.0
    assert rd["timestamp"] == pytest.approx(1 / 400)


def test_flight_is_a_run_directory(flight):
    import pyarrow.parquet as pq

    client, holder, out, done, th = flight
    _fly(client, [1500] * 4 + [1550] * 4, 120)
    done.set()
    th.join(120)
    assert "error" not in holder, holder.get("error")
    cols = pq.read_table(out / "trajectory.parquet").column_names
    assert {"pwm_T1_us", "pwm_T8_us", "thrust_T5_N", "axis_d_rad", "t_s"} <= set(cols)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete"
    from uvms.viz.rundata import load_run

    run = load_run(out)
    assert run.t.size == 120


def test_cli_verb(tmp_path):
    """`uvms hil ardusub` as a process: synchronised on its "listening" line."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "src"
    env = dict(os.environ, PYTHONPATH=str(src))
    out = tmp_path / "cli-flight"
    cmd = [sys.executable, "-m", "uvms.cli", "hil", "ardusub", "bluerov2-alpha5-pwm", "--port",
           "0", "--max-frames", "5", "--out", str(out), "--seed", "3"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert line.startswith("listening on UDP"), line
        host, port = line.split("UDP ")[1].split(" ")[0].rsplit(":", 1)
        client = Client((host, int(port)))
        for k in range(1, 6):
            assert client.exchange(k)["timestamp"] == pytest.approx(k / 400)
        client.close()
        assert proc.wait(120) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert (out / "trajectory.parquet").is_file()
    bad = subprocess.run(cmd[:6] + ["--port", "70000"], capture_output=True, text=True, env=env)
    assert bad.returncode == 2 and "--port 70000" in bad.stderr
