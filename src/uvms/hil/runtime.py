"""The real-time controller runtime: the scenario's controller and actuation chain at T
against a plant reached through a :class:`~uvms.hil.transport.Transport`.

The stage objects are the simulator's own (``setup.controller``,
``setup.actuation`` from :func:`uvms.scenarios.loader.build`), called exactly as
the simulator's Python loop calls them: ``controller.step(state, ζ_m, ξ_m,
ref_k, τ_fb)`` then ``actuation.apply(state, τ, t_k)``.

Timing (all on the monotonic clock, per step k):

* release R_k = t_0 + k·T, t_0 the arrival of measurement 0; the loop sleeps
  (in ``select``, still receiving) until ``spin`` s before R_k, then spins;
* ``jitter`` = wake − R_k; ``period`` = wake_k − wake_{k−1};
* a command that leaves later than R_k + T/2 misses its deadline (the plant
  server waits for it until 3/4 T after it sent the measurement);
* an overrun is a step that woke more than one period late;
* a stale step found no measurement newer than the previous step's (the last
  one is held); no measurement for ``timeout`` s stops the run (commands to
  zero, status ``failed``);
* round trip = arrival of measurement k+1 − departure of command k.

With a lock-step plant (its hello says so) the loop does not wait for
releases: it answers each measurement as it arrives.
"""

from __future__ import annotations

import gc
from collections.abc import Callable

import numpy as np

from . import protocol as P
from .common import HilError, Plan, nan_state, now, pin_and_prioritise
from .record import HilRun, StepLog, percentiles
from .transport import Transport


def wait_until(release: float, spin: float, pump: Callable[[float], object]) -> None:
    """Return at the monotonic time ``release`` (s): ``pump(wait)`` (receive, waiting up to
    ``wait`` s) until ``spin`` s before it, then spin on ``pump(0)``.

    The controller's wait for each release; :func:`wakeup_lateness` times it alone.
    """
    while True:
        left = release - now()
        if left <= 0:
            return
        pump(left - spin if left > spin else 0.0)


def wakeup_lateness(
    T: float,
    seconds: float,
    *,
    cpu: int | None = None,
    realtime: bool = False,
    spin: float = 2e-4,
    say: Callable[[str], None] = print,
) -> np.ndarray:
    """How late this machine wakes the controller's wait, with no work and no peer (s).

    The floor under any HIL run here: the same :func:`wait_until` on the same
    clock, CPU and priority as :class:`ControllerRuntime`, receiving on an
    unconnected loopback UDP socket that nothing sends to, for ``seconds`` s of
    releases every ``T`` s. Returns wake − release per step; a step later than
    T/2 is what the runtime counts as a missed deadline (its compute is not in
    here). A machine whose floor misses deadlines cannot run a HIL loop at T
    without misses, whatever the loop does.
    """
    import socket

    from .transport import UdpTransport

    if not (T > 0 and seconds > 0):
        raise ValueError(f"T = {T!r} s and seconds = {seconds!r} must both be > 0")
    pin_and_prioritise(cpu, realtime, say)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    tr = UdpTransport(sock, None, "floor")
    n = max(1, int(round(seconds / T)))
    late = np.empty(n)
    gc_was = gc.isenabled()
    gc.disable()
    try:
        t0 = now() + 0.01
        for k in range(n):
            rel = t0 + k * T
            wait_until(rel, spin, tr.recv)
            late[k] = now() - rel
    finally:
        if gc_was:
            gc.enable()
        tr.close()
    return late


class ControllerRuntime:
    """Run a built scenario's controller side against a plant.

    Parameters
    ----------
    setup : :class:`uvms.scenarios.loader.RunSetup` (its controller and actuation run here).
    transport : reaches the plant (e.g. :meth:`UdpTransport.connect`, or your own).
    timeout : s without a measurement that stops the run (default 0.1).
    connect_timeout : s to wait for the plant's hello and first measurement (default 60).
    cpu, realtime : CPU affinity and SCHED_FIFO (see :func:`pin_and_prioritise`).
    spin : s before each release spent spinning instead of sleeping (default 200 µs).
    progress : called as ``progress(k, N)`` after step 100 and every tenth of the run.
    say : where status lines go.
    """

    def __init__(
        self,
        setup,
        transport: Transport,
        *,
        timeout: float = 0.1,
        connect_timeout: float = 60.0,
        cpu: int | None = None,
        realtime: bool = False,
        spin: float = 2e-4,
        say: Callable[[str], None] = print,
        progress: Callable[[int, int], None] | None = None,
    ):
        self.plan = Plan(setup)
        self.setup, self.tr = setup, transport
        self.timeout, self.connect_timeout = float(timeout), float(connect_timeout)
        self.cpu, self.realtime, self.spin, self.say = cpu, realtime, float(spin), say
        self.progress = progress
        self.counters = P.Counters()
        self.mode = P.MODE_NONE

    # --- receiving ---------------------------------------------------------

    def _pump(self, wait: float) -> bool:
        """Receive one datagram (waiting up to ``wait`` s) and file it; True if one came."""
        data = self.tr.recv(wait)
        if data is None:
            return False
        t_arr = now()
        msg, why = P.try_decode(data)
        if msg is None:
            self.counters.drop("malformed", why)
        elif isinstance(msg, P.Measurement):
            if msg.final:
                if msg.truth is not None:
                    self.final_truth = msg.truth
                return True
            if len(msg.zeta) != self.plan.n:
                self.counters.drop("malformed", "measurement: wrong DOF count")
            elif msg.seq > self.last_seq:
                self.latest, self.last_seq, self.last_arrival = msg, msg.seq, t_arr
                if msg.seq < self.plan.n_steps:
                    self.arrival[msg.seq] = t_arr
            elif msg.seq == self.last_seq:
                self.counters.drop("duplicate")
            else:
                self.counters.drop("out_of_order")
        elif isinstance(msg, P.Bye):
            self.bye = msg
        elif isinstance(msg, P.Refuse):
            self.refused = msg
        else:
            self.counters.drop("unexpected", f"unexpected {type(msg).__name__}")
        return True

    def _connect(self) -> None:
        plan = self.plan
        hello = P.encode_hello(plan.hello(P.ROLE_CONTROLLER))
        t_end = now() + self.connect_timeout
        next_send = 0.0
        while True:
            t = now()
            if t >= t_end:
                raise HilError(
                    f"no hello from a plant at {self.tr.describe()} within --connect-timeout "
                    f"{self.connect_timeout:g} s; is `uvms hil plant` running and listening there?"
                )
            if t >= next_send:
                self.tr.send(hello)
                next_send = t + 0.25
            data = self.tr.recv(min(0.05, t_end - t))
            if data is None:
                continue
            msg, why = P.try_decode(data)
            if isinstance(msg, P.Refuse):
                raise HilError(
                    f"the plant at {self.tr.describe()} refused this controller: {msg.text}"
                )
            if isinstance(msg, P.Hello) and msg.role == P.ROLE_PLANT:
                bad = plan.mismatch(msg, "controller", "plant")
                if bad:
                    raise HilError(f"the plant at {self.tr.describe()} runs another model: {bad}")
                self.mode = msg.mode
                return
            self.counters.drop("malformed" if msg is None else "unexpected", why)

    # --- the loop ----------------------------------------------------------

    def run(self) -> HilRun:
        """Connect, run every step (or until a fault or Ctrl-C), return the logged run."""
        plan, setup = self.plan, self.setup
        N, n, T = plan.n_steps, plan.n, plan.T
        self.sched = pin_and_prioritise(self.cpu, self.realtime, self.say)
        self.latest, self.last_seq, self.last_arrival = None, -1, None
        self.bye = self.refused = None
        self.final_truth = None
        self.arrival = np.full(N, np.nan)
        log = StepLog(N, n, plan.channels)
        wake_a, sent_a, comp_a, rel_a = (np.full(N, np.nan) for _ in range(4))
        used_a = np.full(N, -1, dtype=np.int64)
        stale_a = np.zeros(N, dtype=bool)
        ctrl, act = setup.controller, plan.actuation
        ctrl_step, act_apply = ctrl.step, act.apply
        c_state = ctrl.reset(plan.zeta0.copy(), plan.xi0.copy())
        a_state = act.reset()
        tau_fb = np.zeros(n)
        status, message = "complete", "completed"
        k = 0
        self._connect()
        lockstep = self.mode == P.MODE_LOCKSTEP
        self.say(
            f"controller: connected to a {P.MODE_NAMES[self.mode]} plant at "
            f"{self.tr.describe()}; {N} steps of T = {T:g} s"
        )
        t_end = now() + self.connect_timeout
        while self.latest is None and self.bye is None and now() < t_end:
            self._pump(0.05)
        if self.latest is None:
            raise HilError(
                f"the plant at {self.tr.describe()} said hello but sent no "
                f"measurement within {self.connect_timeout:g} s"
            )
        t0 = self.last_arrival
        tenth = max(1, N // 10)
        held = self.latest
        stale = 0
        wall0 = now()
        gc_was = gc.isenabled()
        gc.disable()
        try:
            for k in range(N):  # noqa: B007 (k is read after an interrupt)
                if lockstep:
                    rel = now()
                    while self.last_seq < k and self.bye is None:
                        if (
                            not self._pump(self.timeout)
                            and now() - self.last_arrival > self.timeout
                        ):
                            break
                else:
                    rel = t0 + k * T
                    wait_until(rel, self.spin, self._pump)
                    while self._pump(0.0):  # take everything that is there
                        pass
                wake = now()
                if self.bye is not None:
                    status = P.BYE_STATUS.get(self.bye.status, "failed")
                    message = f"the plant ended the run at step {k}: {self.bye.text}"
                    break
                if self.last_seq < k:
                    if wake - self.last_arrival > self.timeout:
                        status = "failed"
                        message = (
                            f"the plant at {self.tr.describe()} went silent: no measurement "
                            f"for {wake - self.last_arrival:.3g} s (--timeout {self.timeout:g} s) "
                            f"at step {k} of {N} (t = {k * T:.6g} s); commands set to zero"
                        )
                        z = np.zeros(n)
                        self.tr.send(P.encode_command(k, k * T, z, z, np.zeros(plan.n_act)))
                        break
                    stale += 1
                    stale_a[k] = True
                m = self.latest
                held = m
                zm, xm = held.zeta, held.xi
                rk, dk = plan.at(k)
                tk = plan.t_grid[k]
                tau = ctrl_step(c_state, zm, xm, rk, tau_fb)
                tau_app, tau_fb, ch = act_apply(a_state, tau, tk)
                flat = np.concatenate([np.ravel(c) for c in ch]) if ch else np.zeros(0)
                done = now()
                self.tr.send(P.encode_command(k, tk, tau_app, tau, flat))
                sent = now()
                rel_a[k], wake_a[k], comp_a[k], sent_a[k] = rel, wake, done - wake, sent
                used_a[k] = m.seq
                if m.truth is not None:
                    log.zeta[k], log.xi[k] = m.truth
                else:
                    log.zeta[k], log.xi[k] = zm, xm
                log.zm[k], log.xm[k], log.cmd[k], log.app[k] = zm, xm, tau, tau_app
                log.ref[k], log.dist[k] = rk, -dk[0]
                for arr, val in zip(log.channels.values(), ch, strict=False):
                    arr[k] = val
                log.done = k + 1
                if self.progress is not None and (k + 1 == 100 or (k + 1) % tenth == 0):
                    self.progress(k + 1, N)
            else:
                # the state after the last step, and the plant's goodbye
                t_end = now() + max(self.timeout, 1.0)
                while self.bye is None and now() < t_end:
                    self._pump(0.01)
                if self.bye is not None and self.bye.status != P.BYE_COMPLETE:
                    status = P.BYE_STATUS.get(self.bye.status, "failed")
                    message = f"the plant: {self.bye.text}"
        except KeyboardInterrupt:
            status = "interrupted"
            message = f"interrupted at t = {log.done * T:.6g} s (step {log.done} of {N})"
            self.tr.send(P.encode_bye(P.BYE_INTERRUPTED, "the controller was interrupted"))
        finally:
            if gc_was:
                gc.enable()
        wall = now() - wall0
        if status == "failed" and self.bye is None:
            self.tr.send(P.encode_bye(P.BYE_FAILED, message))
        k_done = log.done
        if self.final_truth is not None and k_done == N:
            fz, fx = self.final_truth
        elif k_done < N and self.latest is not None and self.latest.truth is not None:
            fz, fx = self.latest.truth if self.latest.seq == k_done else (nan_state(n),) * 2
        else:
            fz, fx = nan_state(n), nan_state(n)
        res = log.result(
            T=T,
            t_grid=plan.t_grid,
            periods=plan.periods,
            names=plan.names,
            units=setup.plant.dof_units,
            success=status == "complete",
            message=message,
            final_zeta=fz,
            final_xi=fx,
            wall_s=wall,
            seed=plan.seed,
            info={"dropouts": 0, "interrupted": status == "interrupted"},
            every=plan.every,
        )
        timing = self._timing(k_done, rel_a, wake_a, comp_a, sent_a, used_a, stale_a, lockstep)
        summary = self._summary(timing, k_done, stale, lockstep)
        return HilRun(res, status, message, summary, timing)

    def _timing(self, k, rel, wake, comp, sent, used, stale, lockstep) -> dict:
        T = self.plan.T
        t0 = rel[0] if k else 0.0
        arr = self.arrival[:k]
        nxt = np.full(k, np.nan)
        nxt[: max(0, k - 1)] = self.arrival[1:k]
        if k == self.plan.n_steps and k:
            nxt[-1] = np.nan
        period = np.full(k, np.nan)
        period[1:] = np.diff(wake[:k])
        deadline = rel[:k] + T / 2
        return {
            "step": np.arange(k),
            "t_s": self.plan.t_grid[:k],
            "release_s": rel[:k] - t0,
            "meas_arrival_s": arr - t0,
            "wake_s": wake[:k] - t0,
            "compute_s": comp[:k],
            "command_sent_s": sent[:k] - t0,
            "jitter_s": wake[:k] - rel[:k],
            "period_s": period,
            "period_jitter_s": np.abs(period - T),
            "round_trip_s": nxt - sent[:k],
            "measurement_seq": used[:k],
            "stale": stale[:k],
            "missed_deadline": (sent[:k] > deadline) if not lockstep else np.zeros(k, bool),
            "overrun": (wake[:k] > rel[:k] + T) if not lockstep else np.zeros(k, bool),
        }

    def _summary(self, tm: dict, k: int, stale: int, lockstep: bool) -> dict:
        us = 1e6
        out = {
            "side": "controller",
            "plant_mode": P.MODE_NAMES[self.mode],
            "transport": self.tr.describe(),
            "steps": int(k),
            "T_s": self.plan.T,
            "stale_measurements": int(stale),
            "missed_deadlines": int(np.sum(tm["missed_deadline"])),
            "overruns": int(np.sum(tm["overrun"])),
            "dropped": self.counters.as_dict(),
            "sched": self.sched,
            "wall_s": float(tm["command_sent_s"][-1]) if k else 0.0,
        }
        for key in ("period_jitter_s", "jitter_s", "compute_s", "round_trip_s"):
            out[key.replace("_s", "_us")] = {
                a: (None if b is None else (b * us if a != "count" else b))
                for a, b in percentiles(tm[key]).items()
            }
        return out


def summary_lines(s: dict) -> list[str]:
    """The printed timing summary (µs)."""

    def f(d):
        if d.get("p50") is None:
            return "n/a"
        return f"p50 {d['p50']:.1f}, p99 {d['p99']:.1f}, max {d['max']:.1f} µs"

    lines = [
        f"steps {s['steps']} at T = {s['T_s'] * 1e3:g} ms against a {s['plant_mode']} plant "
        f"({s['wall_s']:.2f} s wall)",
        f"period jitter: {f(s['period_jitter_us'])}",
        f"release lateness: {f(s['jitter_us'])}",
        f"compute: {f(s['compute_us'])}",
        f"round trip (command -> next measurement): {f(s['round_trip_us'])}",
        f"missed deadlines {s['missed_deadlines']}, overruns {s['overruns']}, stale "
        f"measurements {s['stale_measurements']}, dropped datagrams "
        f"{sum(v for kk, v in s['dropped'].items() if kk != 'reasons')}",
    ]
    return lines
