"""uvms as ArduSub's SITL physics: ArduPilot's JSON SITL interface over UDP (issue 18).

ArduPilot's SITL with ``--model JSON:<ip>`` sends its servo outputs to a physics
backend and takes the vehicle state back (ArduPilot, ``libraries/SITL/examples/JSON/
readme.md``). This module is such a backend for a uvms scenario whose model has
thrusters numbered as ArduSub's frame (``bluerov2-heavy-alpha5``: Vectored-6DOF).

Protocol, as the readme gives it:

* SITL → physics, binary little-endian: ``uint16 magic, uint16 frame_rate,
  uint32 frame_count, uint16 pwm[16]`` with magic 18458, or ``pwm[32]`` with magic
  29569 (``SERVO_32_ENABLE``). Anything else is ignored and counted (``bad``).
* physics → SITL: one JSON object per reply, preceded and terminated by ``"\\n"``,
  sent to the address the packet came from: ``timestamp`` (s, physics time),
  ``imu.gyro`` (rad/s, body), ``imu.accel_body`` (m/s², body: the specific force
  a − g, so (0, 0, −g) at rest and level), ``position`` (m, NED), ``velocity``
  (m/s, NED) and ``attitude`` (roll, pitch, yaw, rad).
* ``frame_rate`` (Hz) sets the step: one physics step of 1/frame_rate per *new*
  frame count. A repeated count (SITL re-sends after 10 s without input) is
  answered with the current state and not stepped; a count that goes back
  (SITL restarted) resets the vehicle to the scenario's start and the log; a jump
  counts the frames in between as ``lost`` and steps once.

Depth: ArduSub's SITL barometer is a water barometer (``AP_Baro_SITL``): it turns
the SITL altitude, home altitude minus the ``position`` down component we send,
into water pressure with ``AP_Baro::SimpleUnderWaterAtmosphere(-altitude)``. Our
NED z is therefore ArduSub's depth when its home altitude is 0 m (start
``sim_vehicle.py`` with ``-l lat,lon,0,heading``; see docs/ardusub.md).

Thrusters: servo channel i (1-based) drives the model's i-th thruster, which the
model numbers as ArduSub's motor i; each pulse width goes through the thruster's
curve at the battery voltage and its dynamics (:mod:`uvms.actuation.pwm`). A
channel at 0 µs (no pulse) is neutral. The arm is not ArduSub's: its joints follow
the scenario's joint trajectory under the scenario's own controller (joint rows of
its law, on the true state, at the controller's period), so ArduSub's depth and
attitude hold must reject the arm's reaction, as on the real robot.

Every exchange is logged; :func:`serve` writes a normal run directory
(``trajectory.parquet`` with ``pwm_T1_us`` …), so ``uvms report`` works on a flight.
"""

from __future__ import annotations

import json
import math
import socket
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from ..actuation.model_stage import ModelActuation
from ..errors import ConfigError
from ..model import kernels
from ..model.build import rpy_matrix
from ..sim.simulator import INTEGRATORS

MAGIC_16 = 18458
MAGIC_32 = 29569
_HEAD = struct.Struct("<HHI")
#: µs below which a channel is taken as "no pulse" (neutral)
NO_PULSE_US = 900.0


def parse_servo_packet(data: bytes):
    """(magic, frame_rate, frame_count, pwm (n,) float) of a SITL servo packet, or None."""
    if len(data) < _HEAD.size:
        return None
    magic, rate, count = _HEAD.unpack_from(data)
    n = {MAGIC_16: 16, MAGIC_32: 32}.get(magic)
    if n is None or len(data) != _HEAD.size + 2 * n or rate == 0:
        return None
    pwm = np.array(struct.unpack_from(f"<{n}H", data, _HEAD.size), float)
    return magic, rate, count, pwm


@dataclass
class Counters:
    """What the server saw: frames stepped, repeated, lost (skipped counts), resets, bad."""

    frames: int = 0
    repeated: int = 0
    lost: int = 0
    resets: int = 0
    bad: int = 0
    replies: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class _Log:
    rows: dict = field(default_factory=lambda: {k: [] for k in _Log.KEYS})
    KEYS = ("t", "zeta", "xi", "ref", "tau_cmd", "tau_app", "thrust", "pwm")

    def add(self, **kw):
        for k, v in kw.items():
            self.rows[k].append(np.array(v, float))

    def clear(self):
        for v in self.rows.values():
            v.clear()


class ArduSubPhysics:
    """The scenario's plant stepped by ArduSub's PWM, frame by frame.

    Parameters
    ----------
    setup : :class:`uvms.scenarios.loader.RunSetup` of a scenario with a 6-DOF model
        whose thrusters have curves (``[actuation] kind = "thrusters"``).
    """

    def __init__(self, setup):
        plant = setup.plant
        if plant.vehicle_dofs != "6dof":
            raise ConfigError(
                f"uvms hil ardusub needs a 6-DOF vehicle; {plant.spec.name!r} is "
                f"{plant.vehicle_dofs}: use a 6-DOF model such as bluerov2-heavy-alpha5"
            )
        if not plant.spec.thrusters or any(t.curve is None for t in plant.spec.thrusters):
            raise ConfigError(
                f"uvms hil ardusub needs thrusters commanded by PWM (a curve on every "
                f"[[thrusters]]); {plant.spec.name!r} has none or plain newton thrusters"
            )
        self.setup = setup
        self.plant = plant
        self.n = plant.dof
        self.n_thr = len(plant.spec.thrusters)
        self.B = plant.thruster_matrix()
        self.g = float(plant.spec.gravity)
        sim = setup.sim_kwargs or {}
        self.h_max = float(setup.controller.T) / int(sim.get("substeps", 1))
        self.method = INTEGRATORS[sim.get("integrator", "rk4")]
        self.limit = float(sim.get("divergence_limit", 1e4))
        self.T_ctrl = float(setup.controller.T)
        self.tau_limit = np.asarray(plant.torque_limits(), float)
        self._act: dict[int, ModelActuation] = {}
        self.counters = Counters()
        self.log = _Log()
        self.reset()

    def actuation(self, rate: int) -> ModelActuation:
        """The PWM path (curves + dynamics) discretised at 1/rate s, one per frame rate."""
        if rate not in self._act:
            self._act[rate] = ModelActuation(self.plant, 1.0 / rate)
        return self._act[rate]

    def reset(self) -> None:
        """The scenario's start: ζ = ζ_d(0), ξ = 0, thrusters at rest, controller reset."""
        ref0 = self.setup.reference.sample(np.array([0.0]))[0]
        self.zeta = np.array(ref0[0], float)
        self.xi = np.zeros(self.n)
        self.t = 0.0
        self._lag = None  # thruster dynamics state, shared across frame rates
        self._c_state = self.setup.controller.reset(self.zeta.copy(), self.xi.copy())
        self._tau_fb = np.zeros(self.n)
        self._tau_joint = np.zeros(self.n - 6)
        self._next_ctrl = 0.0
        self._v_ned = np.zeros(3)
        self._accel = np.array([0.0, 0.0, -self.g])  # at rest, level
        self.thrust = np.zeros(self.n_thr)
        self.pwm = np.full(self.n_thr, 1500.0)
        self.log.clear()

    def _rotation(self) -> np.ndarray:
        return rpy_matrix(self.zeta[3:6])

    def step(self, rate: int, pwm_channels) -> None:
        """One physics step of 1/rate s under the given servo pulse widths (µs)."""
        dt = 1.0 / float(rate)
        act = self.actuation(rate)
        pwm = np.array(pwm_channels[: self.n_thr], float)
        pwm = np.where(pwm < NO_PULSE_US, 1500.0, pwm)
        if self._lag is None:
            self._lag = act.reset()
        f = act.thrust_from_pwm(self._lag, pwm)  # curves clip to their pwm range
        self.thrust, self.pwm = f, pwm
        # the arm: the scenario's own controller on the true state, at its period
        if self.t + 1e-12 >= self._next_ctrl:
            ref = self.setup.reference.sample(np.array([self.t]))[0]
            tau = self.setup.controller.step(self._c_state, self.zeta, self.xi, ref, self._tau_fb)
            self._tau_joint = np.clip(tau[6:], -self.tau_limit, self.tau_limit)
            self._next_ctrl += self.T_ctrl
        tau_app = np.empty(self.n)
        tau_app[:6] = self.B @ f
        tau_app[6:] = self._tau_joint
        self._tau_fb = tau_app.copy()  # anti-windup: what the plant received
        sub = max(1, math.ceil(dt / self.h_max - 1e-9))
        dist = np.zeros((2 * sub + 1, self.n))
        status = kernels.advance(
            self.method, self.zeta, self.xi, tau_app, dist, dt / sub, sub, self.plant.packed,
            self.limit,
        )  # fmt: skip
        if status != 0:
            raise ConfigError(f"the plant diverged at t = {self.t + dt:.4f} s (status {status})")
        self.t += dt
        v_ned = self._rotation() @ self.xi[:3]
        a_ned = (v_ned - self._v_ned) / dt
        self._v_ned = v_ned
        self._accel = self._rotation().T @ (a_ned - np.array([0.0, 0.0, self.g]))
        ref = self.setup.reference.sample(np.array([self.t]))[0]
        self.log.add(t=self.t, zeta=self.zeta, xi=self.xi, ref=ref, tau_cmd=tau_app,
                     tau_app=tau_app, thrust=f, pwm=pwm)  # fmt: skip

    def state_json(self) -> dict:
        """The reply's fields (readme: timestamp, imu.gyro, imu.accel_body, position,
        velocity, attitude), SI units, NED / body frame."""
        return {
            "timestamp": self.t,
            "imu": {"gyro": self.xi[3:6].tolist(), "accel_body": self._accel.tolist()},
            "position": self.zeta[:3].tolist(),
            "attitude": self.zeta[3:6].tolist(),
            "velocity": (self._rotation() @ self.xi[:3]).tolist(),
        }

    def result(self, message: str = "completed"):
        """The flight as a :class:`~uvms.sim.result.SimResult` (one row per physics step)."""
        from ..sim.result import SimResult

        r = self.log.rows
        N = len(r["t"])
        n = self.n
        stack = lambda k, shape: np.array(r[k]) if N else np.zeros((0, *shape))  # noqa: E731
        t = stack("t", ())
        dt = float(np.median(np.diff(t))) if N > 1 else float(self.T_ctrl)
        zeta = stack("zeta", (n,))
        xi = stack("xi", (n,))
        return SimResult(
            t=t, zeta=zeta, xi=xi, zeta_meas=zeta.copy(), xi_meas=xi.copy(),
            ref=stack("ref", (3, n)), tau_cmd=stack("tau_cmd", (n,)),
            tau_applied=stack("tau_app", (n,)),
            channels={"thrust": stack("thrust", (self.n_thr,)), "pwm": stack("pwm", (self.n_thr,)),
                      "wrench_deficit": np.zeros((N, 6))},
            dof_names=tuple(self.plant.dof_names), dof_units=tuple(self.plant.dof_units),
            T=dt, success=True, message=message, final_zeta=self.zeta.copy(),
            final_xi=self.xi.copy(), wall_s=0.0, seed=None, info=self.counters.as_dict(),
            tau_d=np.zeros((N, n)),
        )  # fmt: skip


class ArduSubServer:
    """UDP server of the JSON SITL protocol around an :class:`ArduSubPhysics`.

    ``host``/``port``: where to listen (port 0: any free port; see :attr:`address`).
    """

    def __init__(self, physics: ArduSubPhysics, host: str = "127.0.0.1", port: int = 9002):
        self.physics = physics
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise ConfigError(
                f"--port {port}: cannot listen on UDP {host}:{port} ({exc.strerror}); is another "
                "physics backend running? Choose another port"
            ) from None
        self.address = self.sock.getsockname()
        self.last_count: int | None = None

    def handle(self, data: bytes, addr) -> bool:
        """Process one datagram; True if it was a servo packet (and was answered)."""
        pkt = parse_servo_packet(data)
        c = self.physics.counters
        if pkt is None:
            c.bad += 1
            return False
        _, rate, count, pwm = pkt
        last = self.last_count
        if last is not None and count == last:
            c.repeated += 1
        else:
            if last is not None and count < last:
                c.resets += 1
                self.physics.reset()
            elif last is not None and count > last + 1:
                c.lost += count - last - 1
            self.physics.step(rate, pwm)
            c.frames += 1
        self.last_count = count
        reply = "\n" + json.dumps(self.physics.state_json(), separators=(",", ":")) + "\n"
        self.sock.sendto(reply.encode("ascii"), addr)
        c.replies += 1
        return True

    def serve(self, *, max_frames: int | None = None, idle_timeout: float | None = None,
              stop=None) -> None:  # fmt: skip
        """Answer packets until ``max_frames`` new frames, ``idle_timeout`` s without a
        packet after the first, ``stop()`` returns True, or Ctrl-C / SIGTERM."""
        self.sock.settimeout(0.2)
        last_rx = None
        while True:
            if stop is not None and stop():
                return
            if max_frames is not None and self.physics.counters.frames >= max_frames:
                return
            try:
                data, addr = self.sock.recvfrom(4096)
            except TimeoutError:
                if idle_timeout is not None and last_rx is not None:
                    if time.monotonic() - last_rx > idle_timeout:
                        return
                continue
            last_rx = time.monotonic()
            self.handle(data, addr)

    def close(self) -> None:
        self.sock.close()


def fly(
    scenario: str,
    out_dir=None,
    overrides: list[str] | None = None,
    *,
    host: str = "127.0.0.1",
    port: int = 9002,
    overwrite: bool = False,
    max_frames: int | None = None,
    idle_timeout: float | None = None,
    say=print,
    stop=None,
):
    """Serve ArduSub's SITL for one flight and write it as a run directory.

    ``say`` receives status lines: first ``listening on UDP HOST:PORT ...`` (once the
    socket is bound, so a client may start), last the directory written. Ends on
    ``max_frames``, ``idle_timeout``, ``stop()``, Ctrl-C or SIGTERM; the flight so
    far is always written. Returns the :class:`uvms.runs.run.RunOutput`.
    """
    import warnings
    from pathlib import Path

    from ..io import atomic_write_text
    from ..runs.run import _dump_overrides, _manifest_meta, default_out_dir, write_result
    from ..runs.rundir import RunDir
    from ..scenarios.loader import build, load_scenario_text

    text, data, sc = load_scenario_text(str(scenario), overrides)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        setup = build(sc)
    warn_msgs = [str(w.message) for w in caught]
    physics = ArduSubPhysics(setup)
    out = Path(out_dir) if out_dir is not None else default_out_dir(f"{sc.name}-ardusub")
    as_run = text if not overrides else _dump_overrides(text, overrides)
    meta = _manifest_meta(as_run, sc, {"overrides": list(overrides or []),
                                       "scenario_resolved": data, "hil": "ardusub"})  # fmt: skip
    server = ArduSubServer(physics, host, port)
    rd = RunDir(out, overwrite=overwrite, meta=meta)
    try:
        with rd:
            atomic_write_text(out / "scenario.toml", as_run)
            h, p = server.address[:2]
            say(f"listening on UDP {h}:{p} for ArduPilot's JSON SITL ({sc.name}); Ctrl-C ends")
            message = "completed"
            try:
                server.serve(max_frames=max_frames, idle_timeout=idle_timeout, stop=stop)
            except KeyboardInterrupt:
                message = "ended by Ctrl-C / SIGTERM"
            c = physics.counters
            say(f"frames {c.frames}, repeated {c.repeated}, lost {c.lost}, resets {c.resets}, "
                f"ignored {c.bad}")  # fmt: skip
            result = physics.result(message)
            output = write_result(setup, rd, result, warn_msgs, figures=result.rows > 1,
                                  say=say)  # fmt: skip
    finally:
        server.close()
    say(f"flight in {out}/")
    return output
