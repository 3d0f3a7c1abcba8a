"""Short run directories shared by the visualisation tests (built once per session)."""

from __future__ import annotations

from uvms.runs.run import run_scenario

#: Short versions of the two studies: paper-sim (direct actuation) and the pool
#: experiment (thrusters and drives logged), long enough for the vehicle and arm to move.
SHORT = {
    "paper-sim": ["simulation.duration=8.0", "trajectory.truncate=true"],
    "pool-experiment": ["simulation.duration=2.5", "trajectory.truncate=true"],
}


def make_run(name: str, out) -> object:
    return run_scenario(name, out, SHORT[name], figures=False).out_dir
