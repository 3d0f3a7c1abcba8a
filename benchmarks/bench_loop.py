"""Closed-loop rates of uvms beside MuJoCo's on the same rigid UVMS, pool run, batch throughput.

Prints, in one run on one machine:

* control steps per second of ``paper-sim`` (hydrodynamics, DTDE, Eq. 25
  disturbance, logging: the whole simulator loop after JIT warm-up) per
  integrator, one plant step per control step;
* MuJoCo's ``mj_step`` rate (from a Python loop, and through
  ``mujoco.rollout`` if available) on an MJCF of the same 9-DOF UVMS built
  from the plant's parameters, rigid (no water, no controller), T = 1 ms,
  after checking that its mass matrix equals ours (``hydrodynamics=False``);
  and the ratio ours / MuJoCo per integrator;
* the wall time of the 200,000-step pool experiment, and the rates of the
  4,000-step bluerov2-alpha5 and bluerov2-alpha5-pwm runs (10 DOFs) as
  configured in the Python and the compiled loop, and bluerov2-alpha5 with
  RK4 x 20 substeps;
* ``simulate_batch`` throughput with 1 and 2 threads;
* each stage compiled for issue 19 (CTC, SMC, scaled-pool sensing, held
  readings, bounded-LSQ allocation, ROV sensing, the model file's thrusters
  with and without PWM) in the Python and the compiled loop
  (``--stages-only``: just those rows);
* the DTDE step latency from Python (median and p99, µs);
* time to result: ``uvms run paper-sim`` end to end in a fresh process
  (``--no-figures`` and with figures, kernels cached; and once with an empty
  ``NUMBA_CACHE_DIR``, i.e. a first run on a fresh install), ``uvms list`` and
  ``uvms --help``, as medians of repeated runs (with Python's bytecode cached
  as an installed package has it; ``--no-bytecode``: as the environment says);
  and the per-run overhead of a 2-s sweep run beyond its loop (the sweep's own
  task, in one process).

Every rate is given by wall time and by CPU time (``time.process_time``):
the machine may be shared, so the load average is printed too.

    pip install -e ".[bench]"     # mujoco
    python benchmarks/bench_loop.py [--repeats 3] [--scenario paper-sim]
    python benchmarks/bench_loop.py --only time-to-result [--cli-repeats 5] [--no-cold]
                                    [--no-bytecode]
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

from uvms.scenarios.loader import build, load_scenario, run_setup


def _best(fn, repeats):
    """Best (wall, cpu) seconds of ``fn()`` over ``repeats`` calls."""
    wall, cpu = np.inf, np.inf
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - w0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


def loop_rate(scenario: str, integrator: str | None, repeats: int, substeps: int = 1,
              loop: str = "auto"):  # fmt: skip
    """(steps, wall rate, cpu rate) of the scenario's simulator loop (``integrator`` None:
    the scenario's integrator and substeps; ``loop`` as
    :func:`~uvms.sim.simulator.simulate` takes it)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # bluerov2-alpha5: K_P = 0 on sway, roll, yaw
        setup = build(load_scenario(scenario))
    kw = {} if integrator is None else {"integrator": integrator, "substeps": substeps}
    kw["loop"] = loop
    run_setup(setup, **kw, duration=0.05)  # JIT warm-up
    best_w, best_c, steps = np.inf, np.inf, 0
    for _ in range(repeats):
        c0 = time.process_time()
        r = run_setup(setup, **kw)
        cpu = time.process_time() - c0
        assert r.success, r.message
        steps = r.steps
        best_w, best_c = min(best_w, r.wall_s), min(best_c, cpu)
    return steps, steps / best_w, steps / best_c


#: the stages compiled for issue 19: (label, scenario, changes, duration s)
STAGE_CASES = (
    ("CTC", "tuned-ctc", {}, 2.0),
    ("SMC", "tuned-smc", {}, 2.0),
    ("scaled-pool sensing (TDC)", "tuned-tdc", {"sensing.kind": "scaled_pool"}, 2.0),
    ("held readings (10 Hz depth)", "pool-experiment", {"sensing.depth_rate_hz": 10.0}, 0.5),
    ("bounded-LSQ allocation", "pool-experiment", {"actuation.allocator": "bounded_lsq"}, 0.5),
    # BlueROV2 Heavy + Alpha 5, 10 DOFs, ros2_implicit_damping x 8 (as configured), 1,000 steps
    ("ROV sensing (direct actuation)", "bluerov2-alpha5", {"actuation": {"kind": "direct"}},
     10.0),
    ("ROV sensing + model thrusters", "bluerov2-alpha5", {}, 10.0),
    ("ROV sensing + PWM thrusters", "bluerov2-alpha5-pwm", {}, 10.0),
)  # fmt: skip


def stage_rates(repeats: int):
    """Per newly compiled stage: (label, steps, python rate, compiled rate) by wall time."""
    import warnings

    import uvms

    rows = []
    for label, name, changes, duration in STAGE_CASES:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            setup = build(uvms.replace(load_scenario(name), changes))
        rates = []
        for loop in ("python", "compiled"):
            run_setup(setup, duration=0.01, loop=loop)  # JIT warm-up
            best = min(run_setup(setup, duration=duration, loop=loop).wall_s
                       for _ in range(repeats))  # fmt: skip
            rates.append(round(duration / setup.controller.T) / best)
        rows.append((label, round(duration / setup.controller.T), *rates))
    return rows


def print_stage_rates(repeats: int) -> None:
    print("newly compiled stages, control steps/s by wall time: Python loop -> compiled loop")
    for label, steps, py, co in stage_rates(repeats):
        print(f"  {label:>28} [{steps} steps]: {py:>9,.0f} -> {co:>9,.0f}  ({co / py:.1f}x)")


# --- MuJoCo --------------------------------------------------------------------------


def _f(v) -> str:
    return repr(float(v))


def mjcf(plant, timestep: float = 1e-3) -> str:
    """MJCF of the rigid UVMS of ``plant`` (4-DOF vehicle + arm tree), gravity off.

    The vehicle is three world slides and a yaw hinge; each arm body sits at
    its joint frame (``plc_p``, ``plc_R``) with a hinge or slide about its
    axis, and carries the body's mass, CG and inertia about the CG from the
    plant's rigid spatial inertia.
    """
    import mujoco

    t = plant.tree
    if t.vtype != 4:
        raise ValueError("the MuJoCo row is built for a 4-DOF vehicle")

    def inertial(b):
        inertia = t.inertia_rb[b]
        m = inertia[0, 0]
        cx = inertia[3:, :3] / m  # [c]x
        c = (cx[2, 1], cx[0, 2], cx[1, 0])
        ic = inertia[3:, 3:] + m * cx @ cx  # about the CG
        full = (ic[0, 0], ic[1, 1], ic[2, 2], ic[0, 1], ic[0, 2], ic[1, 2])
        return (f'<inertial pos="{" ".join(map(_f, c))}" mass="{_f(m)}" '
                f'fullinertia="{" ".join(map(_f, full))}"/>')  # fmt: skip

    def joint(name, kind, axis, k):
        return (f'<joint name="{name}" type="{kind}" axis="{" ".join(map(_f, axis))}" '
                f'armature="{_f(t.armature[k])}"/>')  # fmt: skip

    def body(b, pad):
        kids = [c for c in range(1, t.nb) if t.parent[c] == b]
        if b == 0:
            head = f'{pad}<body name="vehicle">\n'
            axes = ((1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 1))
            kinds = ("slide", "slide", "slide", "hinge")
            joints = [joint(t.names[i], kinds[i], axes[i], i) for i in range(4)]
        else:
            q = np.empty(4)
            mujoco.mju_mat2Quat(q, np.ascontiguousarray(t.plc_R[b], dtype=float).ravel())
            head = (f'{pad}<body name="{t.body_names[b]}" pos="{" ".join(map(_f, t.plc_p[b]))}" '
                    f'quat="{" ".join(map(_f, q))}">\n')  # fmt: skip
            kind = "hinge" if t.jtype[b] == 1 else "slide"
            joints = [joint(t.names[t.dof[b]], kind, t.axis[b], t.dof[b])]
        inner = "".join(f"{pad}  {j}\n" for j in joints) + f"{pad}  {inertial(b)}\n"
        return head + inner + "".join(body(c, pad + "  ") for c in kids) + f"{pad}</body>\n"

    return (f'<mujoco model="{plant.spec.name if hasattr(plant.spec, "name") else "uvms"}">\n'
            f'  <option timestep="{_f(timestep)}" gravity="0 0 0"/>\n'
            f"  <worldbody>\n{body(0, '    ')}  </worldbody>\n</mujoco>\n")  # fmt: skip


def check_mass_matrix(plant, model, n_check: int = 5) -> float:
    """Largest relative difference of MuJoCo's M(q) and ours at random states.

    Ours is in ξ (body-frame vehicle velocities), MuJoCo's in q̇ = ζ̇ = J ξ,
    so we compare MuJoCo's with J⁻ᵀ M J⁻¹.
    """
    import mujoco

    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(n_check):
        zeta = rng.uniform(-1.0, 1.0, plant.dof)
        data.qpos[:] = zeta
        mujoco.mj_forward(model, data)
        m_mj = np.zeros((plant.dof, plant.dof))
        mujoco.mj_fullM(model, data, m_mj)
        jinv = np.linalg.inv(plant.kinematics_jacobian(zeta))
        ours = jinv.T @ plant.mass_matrix(zeta) @ jinv
        worst = max(worst, float(np.abs(m_mj - ours).max() / np.abs(ours).max()))
    return worst


def mujoco_rates(plant, n_steps: int, repeats: int) -> dict:
    """{integrator: (python-loop wall, cpu, rollout wall, cpu)} steps/s, plus the M check."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mjcf(plant))
    err = check_mass_matrix(plant, model)
    if not err < 1e-10:
        raise SystemExit(f"MuJoCo's mass matrix differs from ours by {err:.3g} (relative)")
    try:
        from mujoco import rollout
    except ImportError:  # pragma: no cover - older mujoco
        rollout = None
    out = {"mass_check": err, "version": mujoco.__version__}
    q0 = np.zeros(plant.dof)
    q0[4:] = np.radians([0.0, -30.0, 110.0, 30.0, 0.0])
    for name, integ in (("semi_implicit_euler", mujoco.mjtIntegrator.mjINT_EULER),
                        ("rk4", mujoco.mjtIntegrator.mjINT_RK4)):  # fmt: skip
        model.opt.integrator = integ
        data = mujoco.MjData(model)
        step = mujoco.mj_step

        def loop(data=data, step=step):
            data.qpos[:] = q0
            data.qvel[:] = 0.1
            for _ in range(n_steps):
                step(model, data)

        wall, cpu = _best(loop, repeats)
        row = [n_steps / wall, n_steps / cpu, None, None]
        if rollout is not None:
            spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
            state0 = np.empty(mujoco.mj_stateSize(model, spec))
            data.qpos[:] = q0
            data.qvel[:] = 0.1
            mujoco.mj_getState(model, data, state0, spec)
            ctrl = None  # no actuators: nothing to control
            rollout.rollout(model, data, state0[None], ctrl, nstep=100)

            def roll(data=data, s0=state0[None], ctrl=ctrl):
                rollout.rollout(model, data, s0, ctrl, nstep=n_steps)

            wall, cpu = _best(roll, repeats)
            row[2], row[3] = n_steps / wall, n_steps / cpu
        out[name] = row
    return out


# --- batch ---------------------------------------------------------------------------


def batch_rates(scenario: str, n_runs: int, duration: float, repeats: int) -> dict:
    """{threads: (total steps/s wall, steps/s per CPU-second)} of simulate_batch."""
    import numba

    from uvms.control.dtde import DTDE
    from uvms.sim.batch import BatchRun, simulate_batch

    setup = build(load_scenario(scenario))
    c = setup.controller
    runs = [BatchRun(DTDE(c.T, np.asarray(c.Mbar_prime) * (0.8 + 0.05 * i), c.K_P, c.K_D,
                          n=setup.plant.dof, vehicle_dofs=setup.plant.vehicle_dofs),
                     setup.reference, setup.disturbance) for i in range(n_runs)]  # fmt: skip
    integ = setup.sim_kwargs.get("integrator", "rk4")
    simulate_batch(setup.plant, runs[:2], duration=0.01, integrator=integ)  # JIT warm-up
    steps = n_runs * int(round(duration / c.T))
    out = {}
    for threads in (1, 2):
        if threads > numba.config.NUMBA_NUM_THREADS:
            continue

        def run(t=threads):
            simulate_batch(setup.plant, runs, duration=duration, integrator=integ, threads=t)

        wall, cpu = _best(run, repeats)
        out[threads] = (steps / wall, steps / cpu)
    return out


def dtde_latency(scenario: str, n: int = 200_000) -> tuple[float, float]:
    setup = build(load_scenario(scenario))
    c = setup.controller
    state = c.reset(np.zeros(9), np.zeros(9))
    rng = np.random.default_rng(0)
    zeta, xi = rng.normal(size=9), rng.normal(size=9)
    ref, tau = rng.normal(size=(3, 9)), rng.normal(size=9)
    for _ in range(1000):
        c.step(state, zeta, xi, ref, tau)
    lat = np.empty(n)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        c.step(state, zeta, xi, ref, tau)
        lat[i] = clock() - t0
    return float(np.median(lat) / 1e3), float(np.percentile(lat, 99) / 1e3)


# --- time to result ------------------------------------------------------------------


def _child_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def cli_time(args: list[str], env: dict | None = None) -> tuple[float, float]:
    """(wall, CPU) seconds of ``python -m uvms.cli ARGS`` in a fresh process."""
    c0, w0 = _child_cpu(), time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "uvms.cli", *args], env=env,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)  # fmt: skip
    wall, cpu = time.perf_counter() - w0, _child_cpu() - c0
    if done.returncode != 0:
        raise SystemExit(f"uvms {' '.join(args)} failed ({done.returncode}): {done.stderr}")
    return wall, cpu


def _median(rows) -> tuple[float, float]:
    return float(np.median([r[0] for r in rows])), float(np.median([r[1] for r in rows]))


def child_env(tmp: str, bytecode: bool) -> dict:
    """The environment of the timed processes. ``bytecode``: Python's compiled modules
    cached (in ``tmp``, not beside the sources) as a pip install has them, even where
    ``PYTHONDONTWRITEBYTECODE`` is set: without it every start compiles uvms's ~80
    modules from source again (about 0.15 s CPU measured)."""
    env = dict(os.environ)
    if bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = f"{tmp}/pycache"
    return env


def time_to_result(scenario: str, repeats: int, cold: bool, bytecode: bool = True) -> dict:
    """Medians (wall, CPU) of end-to-end CLI commands, and one cold-cache run."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = child_env(tmp, bytecode)
        run = ["run", scenario, "--out", f"{tmp}/r", "--overwrite", "--quiet"]
        cli_time(run, env=env)  # the kernels (and bytecode) cached before the cached rows
        out["help"] = _median([cli_time(["--help"], env=env) for _ in range(repeats)])
        out["list"] = _median([cli_time(["list"], env=env) for _ in range(repeats)])
        out["run"] = _median([cli_time([*run, "--no-figures"], env=env) for _ in range(repeats)])
        out["run_figures"] = _median([cli_time(run, env=env) for _ in range(repeats)])
        if cold:  # a fresh install: numba's cache empty
            env = dict(env, NUMBA_CACHE_DIR=f"{tmp}/numba-cache")
            out["cold"] = cli_time([*run, "--no-figures"], env=env)
    return out


SWEEP_SHORT = """
scenario = "{scenario}"
[set]
"simulation.duration" = 2.0
"trajectory.truncate" = true
"analysis.steady_from" = 1.0
"disturbance.onset" = 0.5
[random]
samples = {n}
seed = 0
"plant.vehicle.mass" = {{ scale = [0.9, 1.1] }}
"""


def sweep_overhead(scenario: str, n: int) -> tuple[float, float, float]:
    """Medians over ``n`` 2-s sweep runs (one process, after a warm-up run) of the task's
    wall time beyond its loop's, the task's CPU time, and the loop's wall time, s."""
    from uvms.studies.sweep import execute
    from uvms.studies.sweep.spec import expand, load_spec

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "short.toml"
        path.write_text(textwrap.dedent(SWEEP_SHORT.format(scenario=scenario, n=n + 1)))
        spec, here = load_spec(path)
        plan = expand(spec, here, str(path))
        options = {"keep": spec.keep, "out": tmp}
        execute.run_task(plan.base, plan.runs[0], options)  # kernels loaded in this process
        rows = []
        for run in plan.runs[1:]:
            res = execute.run_task(plan.base, run, options)
            assert res["status"] == "complete", res["message"]
            loop = res["metrics"]["sim_wall_s"]
            rows.append((res["wall_s"] - loop, res["cpu_s"], loop))
    return tuple(float(np.median([r[k] for r in rows])) for k in range(3))


def print_time_to_result(args) -> None:
    tr = time_to_result(args.scenario, args.cli_repeats, not args.no_cold, not args.no_bytecode)
    load = "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())
    pyc = "no bytecode cache" if args.no_bytecode else "bytecode cached as installed"
    print(f"time to result (fresh processes, median of {args.cli_repeats}; wall s (CPU s, "
          f"children included); {pyc}), {load}:")  # fmt: skip
    for key, label in (("help", "uvms --help"), ("list", "uvms list"),
                       ("run", f"uvms run {args.scenario} --no-figures, kernels cached"),
                       ("run_figures", f"uvms run {args.scenario} (figures), kernels cached"),
                       ("cold", f"uvms run {args.scenario} --no-figures, empty NUMBA_CACHE_DIR "
                                "(first run, 1 run)")):  # fmt: skip
        if key in tr:
            print(f"  {label:<68} {tr[key][0]:7.2f}  ({tr[key][1]:6.2f})")
    ow, oc, loop = sweep_overhead(args.scenario, args.sweep_runs)
    print(f"sweep: per 2-s {args.scenario} run beyond its loop (median of {args.sweep_runs}): "
          f"{ow * 1e3:.0f} ms wall; loop {loop * 1e3:.0f} ms wall; whole task "
          f"{oc * 1e3:.0f} ms CPU")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenario", default="paper-sim")
    ap.add_argument("--batch-runs", type=int, default=8, help="runs per batch (default 8)")
    ap.add_argument("--stages-only", action="store_true",
                    help="only the rows of the newly compiled stages")  # fmt: skip
    ap.add_argument("--cli-repeats", type=int, default=5, help="fresh processes per CLI row")
    ap.add_argument("--sweep-runs", type=int, default=10, help="2-s runs for the sweep row")
    ap.add_argument("--no-cold", action="store_true", help="skip the empty-cache first run")
    ap.add_argument("--no-bytecode", action="store_true",
                    help="time-to-result rows with no bytecode cache (with "
                         "PYTHONDONTWRITEBYTECODE, each start compiles sources)")  # fmt: skip
    ap.add_argument("--only", choices=["time-to-result"], help="print only these rows")
    args = ap.parse_args()
    if args.stages_only:
        print("load average at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
        print_stage_rates(args.repeats)
        print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
        return
    cpu_name = "?"
    try:
        with open("/proc/cpuinfo") as fh:
            cpu_name = next(ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    print(f"machine: {platform.machine()}, {cpu_name}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")  # fmt: skip
    print("load average at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    if args.only == "time-to-result":
        print_time_to_result(args)
        print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
        return
    print("rates: steps/s by wall time  (by CPU time)")
    ours = {}
    for integ in ("semi_implicit_euler", "rk4"):
        steps, rw, rc = loop_rate(args.scenario, integ, args.repeats)
        ours[integ] = (rw, rc)
        print(f"uvms {args.scenario} {integ:>20}: {rw:>9,.0f}  ({rc:>9,.0f})  "
              f"[{steps} steps, hydrodynamics + DTDE + logging]")  # fmt: skip
    try:
        import mujoco  # noqa: F401
    except ImportError:
        print('MuJoCo: not installed (pip install -e ".[bench]"): no MuJoCo row')
    else:
        from uvms.model import paper_uvms

        mj = mujoco_rates(paper_uvms(hydrodynamics=False), 20_000, args.repeats)
        print(f"MuJoCo {mj['version']} on the same rigid 9-DOF UVMS (no water, no controller), "
              f"T = 1 ms; M(q) equals ours to {mj['mass_check']:.1e} relative")  # fmt: skip
        for integ in ("semi_implicit_euler", "rk4"):
            sw, sc, rw_, rc_ = mj[integ]
            label = "Euler" if integ != "rk4" else "RK4"
            print(f"MuJoCo {label:>5} mj_step (Python loop): {sw:>9,.0f}  ({sc:>9,.0f})")
            if rw_ is not None:
                print(f"MuJoCo {label:>5} mujoco.rollout:         {rw_:>9,.0f}  ({rc_:>9,.0f})")
            ow, oc = ours[integ]
            print(f"  ratio uvms / MuJoCo mj_step, {label}: {ow / sw:.2f}  ({oc / sc:.2f} by CPU)")
    steps, rw, rc = loop_rate("pool-experiment", None, args.repeats)
    print(f"pool-experiment ({steps} steps at 0.1 ms, sensing + DTDE + III.D chain + "
          f"allocation + plant): {steps / rw:.2f} s  ({steps / rc:.2f} s CPU)")  # fmt: skip
    # BlueROV2 Heavy + Alpha 5: 10 DOFs, ROV sensors, 8-thruster allocation; the plant as
    # configured (ros2_implicit_damping x 8 since issue 19) and as before (RK4 x 20);
    # -pwm: T200 curves at 14.8 V, 1 µs commands, K(s) thrust dynamics
    for name in ("bluerov2-alpha5", "bluerov2-alpha5-pwm"):
        sim = load_scenario(name).simulation
        for loop in ("python", "compiled"):
            steps, rw, rc = loop_rate(name, None, args.repeats, loop=loop)
            print(f"{name + ' (as configured), ' + loop + ' loop:':>52} {rw:>9,.0f}  "
                  f"({rc:>9,.0f}) control steps/s [{steps} steps; {sim.integrator} x "
                  f"{sim.substeps}]")  # fmt: skip
    steps, rw, rc = loop_rate("bluerov2-alpha5", "rk4", args.repeats, substeps=20)
    print(
        f"{'bluerov2-alpha5 (rk4 x 20), compiled loop:':>52} {rw:>9,.0f}  ({rc:>9,.0f}) "
        "control steps/s"
    )
    br = batch_rates(args.scenario, args.batch_runs, 2.0, args.repeats)
    for threads, (bw, bc) in br.items():
        # CPU time / wall time: the cores the threads actually got on a shared machine
        speed = f", {bw / br[1][0]:.2f}x one thread, on {bw / bc:.2f} cores" if threads > 1 else ""
        print(f"simulate_batch {args.batch_runs} x 2 s {args.scenario}, {threads} thread(s): "
              f"{bw:>9,.0f} steps/s  ({bc:>9,.0f} per CPU-second){speed}")  # fmt: skip
    print_stage_rates(args.repeats)
    med, p99 = dtde_latency(args.scenario)
    print(f"DTDE step latency from Python: median {med:.2f} µs, p99 {p99:.2f} µs")
    print_time_to_result(args)
    print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
