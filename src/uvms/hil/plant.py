"""The plant server: a scenario's plant, disturbance and sensing, stepped per command.

The plant is stepped exactly as the simulator's loop steps it (same
:class:`~uvms.sim.simulator.ChunkSampler` chunks for ζ_d and τ_d, same
:func:`~uvms.sim.simulator.advance_plant` under zero-order hold with the
scenario's integrator and substeps, the same seeded generator feeding
``sensing.reset``/``measure``), so a lock-step run reproduces ``uvms run``.

Modes:

* ``lockstep``: step k is integrated when command k arrives; measurement k is
  re-sent every ``resend`` s while waiting (a lost datagram does not stall
  the run; the controller drops the duplicates);
* ``realtime``: command k is awaited until 3/4 T after measurement k left
  (wall clock); if it is late the previous command stays applied (counted)
  and the plant steps anyway.

No command for ``timeout`` s: all actuators go to zero (``on_zero`` is
called, e.g. to stop real thrusters), the run so far is saved as ``failed``
naming the silent controller, and the server waits for a new hello. A hello
from a controller after commands have arrived starts the run again.
"""

from __future__ import annotations

import gc
from collections.abc import Callable

import numpy as np

from ..sim.simulator import _failure, advance_plant
from . import protocol as P
from .common import HilError, Plan, now
from .record import HilRun, StepLog

_RESTART = object()


class PlantServer:
    """Serve a built scenario's plant side over ``transport``.

    Parameters
    ----------
    setup : :class:`uvms.scenarios.loader.RunSetup` (its plant, disturbance and sensing run here).
    transport : a listening transport (e.g. :meth:`UdpTransport.listen`).
    mode : ``"lockstep"`` or ``"realtime"``.
    timeout : s without a command before the actuators go to zero (default 0.1).
    on_zero : called with no argument when the actuators are zeroed.
    say : where status lines go.
    """

    def __init__(
        self,
        setup,
        transport,
        *,
        mode: str = "lockstep",
        timeout: float = 0.1,
        resend: float = 0.02,
        on_zero: Callable[[], None] | None = None,
        say: Callable[[str], None] = print,
        engine: str = "compiled",
    ):
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be 'lockstep' or 'realtime', got {mode!r}")
        self.plan = Plan(setup)
        self.setup, self.tr = setup, transport
        self.mode = P.MODE_LOCKSTEP if mode == "lockstep" else P.MODE_REALTIME
        self.timeout, self.resend = float(timeout), float(resend)
        self.on_zero, self.say, self.engine = on_zero, say, engine
        self.counters = P.Counters()
        self.refused = 0

    def _hello_ok(self, msg: P.Hello) -> bool:
        bad = self.plan.mismatch(msg, "plant", "controller")
        if msg.role != P.ROLE_CONTROLLER:
            bad = "the peer's hello says it is not a controller"
        if bad:
            self.refused += 1
            self.say(
                f"plant: refused a controller from {getattr(self.tr, 'last_from', None)}: {bad}"
            )
            self.tr.answer_last()
            self.tr.send(P.encode_refuse(bad))
            return False
        self.tr.answer_last()
        self.tr.send(P.encode_hello(self.plan.hello(P.ROLE_PLANT, self.mode)))
        return True

    def await_hello(self, wait: float | None = None) -> bool:
        """Wait for an acceptable controller hello (forever by default); True when one came."""
        t_end = None if wait is None else now() + wait
        while t_end is None or now() < t_end:
            data = self.tr.recv(0.5)
            if data is None:
                continue
            msg, why = P.try_decode(data)
            if msg is None:
                self.counters.drop("malformed", why)
            elif isinstance(msg, P.Hello):
                if self._hello_ok(msg):
                    return True
            else:
                self.counters.drop("unexpected", f"{type(msg).__name__} before a hello")
        return False

    def serve(self, on_end: Callable[[HilRun], None] | None = None) -> HilRun:
        """Serve runs until one completes, fails other than by a silent controller, or is
        interrupted; ``on_end(run)`` is called after each (the CLI saves it there)."""
        last = None
        while True:
            try:
                self.say(
                    f"plant: {P.MODE_NAMES[self.mode]} server on {self.tr.describe()}, "
                    "waiting for a controller hello"
                )
                self.await_hello()
            except KeyboardInterrupt:
                if last is not None:
                    raise
                last = self._empty("interrupted", "interrupted before a controller connected")
                if on_end:
                    on_end(last)
                return last
            run = self.run_once()
            while run is _RESTART:
                self.say("plant: a controller said hello again: the run starts over")
                run = self.run_once()
            last = run
            if on_end:
                on_end(run)
            if not run.summary.get("controller_silent"):
                return run

    def _empty(self, status, message) -> HilRun:
        log = StepLog(0, self.plan.n, self.plan.channels)
        plan = self.plan
        res = log.result(
            T=plan.T,
            t_grid=plan.t_grid,
            periods=plan.periods,
            names=plan.names,
            units=self.setup.plant.dof_units,
            success=False,
            message=message,
            final_zeta=plan.zeta0,
            final_xi=plan.xi0,
            wall_s=0.0,
            seed=plan.seed,
            info={"dropouts": 0, "interrupted": status == "interrupted"},
            every=plan.every,
        )
        return HilRun(res, status, message, {"side": "plant", "steps": 0})

    def run_once(self):
        """One run from the initial state, after a hello was accepted."""
        plan, setup = self.plan, self.setup
        N, n, T = plan.n_steps, plan.n, plan.T
        sensing, plant = plan.sensing, setup.plant
        measure = sensing.measure
        rng = np.random.default_rng(plan.seed)
        zeta, xi = plan.zeta0.copy(), plan.xi0.copy()
        s_state = sensing.reset(rng, N)
        packed = plant.packed
        log = StepLog(N, n, plan.channels)
        u_app, u_cmd, u_act = np.zeros(n), np.zeros(n), np.zeros(plan.n_act)
        lockstep = self.mode == P.MODE_LOCKSTEP
        late = commands = late_arrivals = 0
        last_seq = -1
        status, message, silent, zeroed_at = "complete", "completed", False, None
        k = 0
        got_any = False

        def meas_packet(k, zm, xm, prev):
            return P.encode_measurement(
                k, plan.t_grid[k], zm, xm, P.validity(zm, xm, prev), (zeta, xi)
            )

        zm, xm = measure(s_state, 0, zeta, xi)
        prev = np.concatenate([zm, xm])
        pkt = meas_packet(0, zm, xm, None)
        self.tr.send(pkt)
        p0 = t_sent = last_cmd = now()
        wall0 = p0
        gc_was = gc.isenabled()
        gc.disable()
        try:
            while k < N:
                deadline = p0 + (k + 0.75) * T
                got = None
                while True:
                    t = now()
                    if lockstep:
                        wait = self.resend - (t - t_sent)
                        if wait <= 0:
                            self.tr.send(pkt)
                            t_sent = t
                            wait = self.resend
                    else:
                        wait = max(0.0, deadline - t)
                    if t - last_cmd > self.timeout:
                        break
                    data = self.tr.recv(min(wait, self.timeout))
                    if data is None:
                        if not lockstep and wait <= 0:
                            break  # past the deadline and nothing more queued: late
                        continue
                    msg, why = P.try_decode(data)
                    if msg is None:
                        self.counters.drop("malformed", why)
                    elif isinstance(msg, P.Command):
                        if len(msg.tau) != n or len(msg.actuators) != plan.n_act:
                            self.counters.drop("malformed", "command: wrong counts")
                        elif msg.seq == k:
                            got = msg
                            break
                        elif msg.seq <= last_seq:
                            self.counters.drop(
                                "duplicate" if msg.seq == last_seq else "out_of_order"
                            )
                        elif msg.seq < k:  # real time: late, but the newest: applied from now on
                            u_app, u_cmd, u_act = msg.tau, msg.tau_cmd, msg.actuators
                            last_cmd, last_seq = now(), msg.seq
                            late_arrivals += 1
                        else:
                            self.counters.drop("unexpected", "command from the future")
                    elif isinstance(msg, P.Hello):
                        if not got_any:  # the controller's resent hello: answer again
                            self._hello_ok(msg)
                            self.tr.send(pkt)
                        elif msg.role == P.ROLE_CONTROLLER:
                            if self._hello_ok(msg):
                                return _RESTART
                    elif isinstance(msg, P.Bye):
                        status = P.BYE_STATUS.get(msg.status, "failed")
                        if status == "complete":
                            status = "failed"
                        message = f"the controller ended the run at step {k}: {msg.text}"
                        raise _Stop
                    else:
                        self.counters.drop("unexpected", type(msg).__name__)
                t = now()
                if got is None and t - last_cmd > self.timeout:
                    u_app, u_cmd, u_act = np.zeros(n), np.zeros(n), np.zeros(plan.n_act)
                    zeroed_at = k * T
                    if self.on_zero:
                        self.on_zero()
                    silent = True
                    status = "failed"
                    message = (
                        f"the controller went silent: no command for {t - last_cmd:.3g} s "
                        f"(--timeout {self.timeout:g} s) at step {k} of {N} (t = {k * T:.6g} s); "
                        "all actuators set to zero"
                    )
                    self.say(f"plant: {message}")
                    break
                if got is not None:
                    u_app, u_cmd, u_act = got.tau, got.tau_cmd, got.actuators
                    last_cmd, last_seq = t, got.seq
                    got_any = True
                    commands += 1
                else:
                    late += 1
                rk, dk = plan.at(k)
                log.zeta[k], log.xi[k], log.zm[k], log.xm[k] = zeta, xi, zm, xm
                log.ref[k], log.dist[k] = rk, -dk[0]
                log.cmd[k], log.app[k] = u_cmd, u_app
                for arr, val in zip(log.channels.values(), log.channel_values(u_act), strict=False):
                    arr[k] = val
                h = plan.periods[k] / plan.substeps
                st = advance_plant(
                    plant,
                    self.engine,
                    plan.method,
                    zeta,
                    xi,
                    u_app,
                    dk,
                    h,
                    plan.substeps,
                    packed,
                    plan.limit,
                )
                log.done = k + 1
                if st != 0:
                    status = "failed"
                    message = _failure(
                        st, k, plan.t_grid, plan.periods, N, plan.names, zeta, xi, plan.limit
                    )
                    self.tr.send(P.encode_bye(P.BYE_FAILED, message))
                    break
                k += 1
                if k < N:
                    zm, xm = measure(s_state, k, zeta, xi)
                    pkt = meas_packet(k, zm, xm, prev)
                    prev = np.concatenate([zm, xm])
                    self.tr.send(pkt)
                    t_sent = now()
            else:
                nan = np.full(n, np.nan)
                fin = P.encode_measurement(
                    N,
                    plan.t_grid[-1] + plan.periods[-1],
                    nan,
                    nan,
                    np.zeros(2 * n, np.uint8),
                    (zeta, xi),
                    final=True,
                )
                for _ in range(2):
                    self.tr.send(fin)
                    self.tr.send(P.encode_bye(P.BYE_COMPLETE, "completed"))
        except _Stop:
            pass
        except KeyboardInterrupt:
            status = "interrupted"
            message = f"interrupted at t = {log.done * T:.6g} s (step {log.done} of {N})"
            self.tr.send(P.encode_bye(P.BYE_INTERRUPTED, "the plant was interrupted"))
        finally:
            if gc_was:
                gc.enable()
        wall = now() - wall0
        res = log.result(
            T=T,
            t_grid=plan.t_grid,
            periods=plan.periods,
            names=plan.names,
            units=plant.dof_units,
            success=status == "complete",
            message=message,
            final_zeta=zeta,
            final_xi=xi,
            wall_s=wall,
            seed=plan.seed,
            info={
                "dropouts": int(sensing.n_dropouts(s_state)),
                "interrupted": status == "interrupted",
            },
            every=plan.every,
        )
        summary = {
            "side": "plant",
            "mode": P.MODE_NAMES[self.mode],
            "transport": self.tr.describe(),
            "steps": int(log.done),
            "commands": int(commands),
            "late_commands": int(late),
            "late_arrivals_applied": int(late_arrivals),
            "controller_silent": silent,
            "actuators_zeroed_at_s": zeroed_at,
            "refused_hellos": self.refused,
            "dropped": self.counters.as_dict(),
        }
        return HilRun(res, status, message, summary)


class _Stop(Exception):
    pass


__all__ = ["PlantServer", "HilError"]
