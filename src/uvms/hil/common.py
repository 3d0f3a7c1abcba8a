"""What both HIL sides derive from one built scenario: time grid, sampler, hello."""

from __future__ import annotations

import os
import time

import numpy as np

from ..errors import ConfigError, UVMSError
from ..framework.stages import DirectActuation, PerfectSensing
from ..sim.disturbances import NoDisturbance
from ..sim.simulator import INTEGRATORS, ChunkSampler, initial_state, time_grid
from . import protocol as P


class HilError(UVMSError):
    """A HIL connection failed in a way the user must act on (refused peer, no peer)."""


class Plan:
    """The run both sides agree on: N steps of T, the reference chunks, the initial state."""

    def __init__(self, setup):
        kw = dict(setup.sim_kwargs or {})
        if kw.get("period_jitter") is not None:
            raise ConfigError(
                "simulation.period_jitter is a simulated timing fault; a HIL run has the real "
                "clock's jitter: use --set simulation.period_jitter=0"
            )
        self.setup = setup
        self.plant = setup.plant
        self.n = setup.plant.dof
        self.names = tuple(setup.plant.dof_names)
        self.T = float(setup.controller.T)
        self.n_steps = int(round(kw["duration"] / self.T))
        self.seed = kw.get("seed")
        self.substeps = int(kw.get("substeps", 1))
        self.method = INTEGRATORS[kw.get("integrator", "rk4")]
        self.limit = float(kw.get("divergence_limit", 1e4))
        self.every = int(setup.scenario.output.every)
        # the simulator's defaults for stages a scenario leaves out
        self.actuation = setup.actuation or DirectActuation()
        self.sensing = setup.sensing or PerfectSensing()
        self.disturbance = setup.disturbance or NoDisturbance(self.n)
        self.periods, self.t_grid = time_grid(self.T, self.n_steps, None)
        self.sampler = ChunkSampler(
            setup.reference,
            self.disturbance,
            self.t_grid,
            self.periods,
            self.T,
            self.substeps,
            self.n,
        )
        ref0, _ = self.sampler(0, min(self.sampler.chunk, self.n_steps))
        self.zeta0, self.xi0 = initial_state(ref0[0, 0], kw.get("zeta0"), kw.get("xi0"), self.n)
        act = self.actuation
        self.channels = dict(getattr(act, "channels", {}) or {})
        self.n_act = int(sum(self.channels.values()))
        self.model_hash = P.model_hash(setup.plant)
        self._c0 = self._c1 = -1
        self._ref = self._dist = None

    def at(self, k: int):
        """(ref (3, n), dist (2·substeps+1, n)) of step k, from the same chunks as the simulator."""
        if not (self._c0 <= k < self._c1):
            c = self.sampler.chunk
            self._c0 = (k // c) * c
            self._c1 = min(self.n_steps, self._c0 + c)
            self._ref, self._dist = self.sampler(self._c0, self._c1)
        return self._ref[k - self._c0], self._dist[k - self._c0]

    def hello(self, role: int, mode: int = P.MODE_NONE) -> P.Hello:
        return P.Hello(role, mode, self.T, self.n_steps, self.model_hash, self.names, self.n_act)

    def mismatch(self, peer: P.Hello, mine: str, theirs: str) -> str | None:
        """Why a peer's hello is refused (naming both sides), or None if it matches."""
        why = []
        if peer.dof_names != self.names:
            why.append(
                f"DOFs: {mine} {len(self.names)} {list(self.names)}, {theirs} "
                f"{len(peer.dof_names)} {list(peer.dof_names)}"
            )
        if peer.model_hash != self.model_hash:
            why.append(
                f"model hash: {mine} {self.model_hash.hex()[:16]}, {theirs} "
                f"{peer.model_hash.hex()[:16]} (not the same model or parameters)"
            )
        if peer.T != self.T:
            why.append(f"period T: {mine} {self.T:g} s, {theirs} {peer.T:g} s")
        if peer.n_steps != self.n_steps:
            why.append(f"steps: {mine} {self.n_steps}, {theirs} {peer.n_steps}")
        if peer.n_act != self.n_act:
            why.append(f"actuator commands: {mine} {self.n_act}, {theirs} {peer.n_act}")
        return "; ".join(why) or None


def now() -> float:
    """Monotonic clock, s."""
    return time.perf_counter()


def pin_and_prioritise(cpu: int | None, realtime: bool, say, flag: str = "--realtime") -> dict:
    """Apply ``--cpu N`` (affinity) and ``--realtime`` (SCHED_FIFO); say what was refused."""
    out = {"cpu": None, "sched_fifo": False}
    if cpu is not None:
        ncpu = os.cpu_count() or 1
        if not (0 <= cpu < ncpu):
            raise ConfigError(f"--cpu {cpu}: this machine has CPUs 0..{ncpu - 1}")
        os.sched_setaffinity(0, {cpu})
        out["cpu"] = cpu
    if realtime:
        try:
            prio = min(80, os.sched_get_priority_max(os.SCHED_FIFO))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
            out["sched_fifo"] = True
        except (PermissionError, OSError) as exc:
            say(
                f"{flag}: SCHED_FIFO not permitted ({exc.strerror or exc}; needs root, "
                "CAP_SYS_NICE or an rtprio limit): carrying on at normal priority"
            )
    return out


def nan_state(n: int) -> np.ndarray:
    return np.full(n, np.nan)
