r"""One tuning procedure for every controller: a bounded per-DOF search on the tuning trajectory.

The procedure, the same for all controllers (``dtde``, ``tdc``, ``tde``,
``pid``, ``ctc``, ``smc``):

1. **Plant, trajectory, sensing.** The built-in scenario ``tuning`` (paper-sim's
   plant, T = 1 ms and disturbance amplitudes, but another, faster motion and
   a disturbance of another frequency and onset). Every candidate runs twice:
   with perfect sensing (paper-sim's condition) and with pool-accuracy sensor
   noise on all nine DOFs and velocities estimated from the noisy positions
   (:class:`~uvms.analysis.noise.ScaledPoolSensing`, scale 1, seed 1000, the
   pool module's velocity filters). Gains must work in both: tuned under
   noise alone, several laws came out unstable with the true velocity.
2. **Parameters.** Each controller has 2–4 parameters per DOF (:data:`SPACES`),
   each searched log-uniformly inside fixed bounds. Parameters with force
   units are normalised by the DOF's diagonal inertia m_i = M_ii(ζ_d(0)),
   only to place the box; the model-free laws never see m_i.
3. **Cost.** Per DOF, the mean over the two runs of

   .. math::

       J_i = \frac{\mathrm{RMS}(e_i)}{a_i}
             + \frac{\mathrm{RMS}(τ_i(k) - τ_i(k-1))}{0.01\, r_i}

   over t ≥ 0.5 s: the tracking error in units of the sensor accuracy a_i
   (:data:`ERROR_UNIT`: 1 cm, 0.5°, 0.03°) plus the per-sample control change
   in units of 1 % of the pool actuators' range r_i (:data:`SLEW_FRACTION`;
   X, Z 80 N, Y 40 N, N 59 N·m, q1..q4 29 N·m, q5 2.4 N·m): one sensor
   accuracy of error costs as much as a command that moves by 1 % of the
   actuator's range every sample (full range in 0.1 s, a small thruster's
   response time). Without the second term the search trades any amount of
   chatter under noise for a little tracking, because the massive vehicle
   filters it: tuned on tracking alone the baselines' vehicle commands moved
   by ~3 kN per millisecond at 1× noise. A run that diverges costs ∞ for
   every DOF. DOFs are tuned simultaneously: each simulation evaluates one
   candidate for every DOF, and each DOF keeps the candidate with its
   lowest J_i.
4. **Search.** ``n_global`` scrambled-Sobol points of the unit box, the same
   point for every DOF (so that a stable region common to coupled DOFs is
   found), then ``rounds`` rounds of local search: candidates drawn uniformly
   in a box of half-width 0.15, 0.08, 0.04, 0.02 (unit-box units) around the
   current combination, independently per DOF, for one *coupling group* of
   DOFs at a time (:func:`coupling_groups`: DOFs whose normalised inertial
   coupling |M_ij|/√(M_ii M_jj) exceeds 0.05 are never perturbed together,
   e.g. q2, q3, q4, or ψ and q1), so that a candidate is judged with the
   DOFs it couples to held at the current combination. Each round first re-runs the
   current combination and takes its J_i as the bar, so a DOF adopts a
   candidate only if it beats the combination as it actually runs (coupled
   DOFs make a record from another run optimistic). Total budget ``budget``
   candidates (each is two simulations).
5. **Result.** The final combination is re-run; the result is the best
   *verified* run (a whole simulation that succeeded) by Σ_i J_i / J_i,ref,
   J_i,ref the best cost of DOF i in the global stage.
   The gains are written as the built-in scenario ``tuned-<kind>`` (the
   tuning scenario with that controller), which ``uvms compare`` reads.

Run ``python -m uvms.tuning --write`` (about 7 minutes on two cores) to
regenerate every ``tuned-<kind>.toml`` and ``docs/studies/figures/tuning.json``;
``--clean`` tunes with perfect sensing only (one run per candidate) and
writes ``tuned-<kind>-clean.toml``, the gains for the paper's noise-free
setting.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ConfigError


@dataclass(frozen=True)
class Space:
    """Per-DOF search space: names, log10 bounds and the map to a controller table."""

    names: tuple[str, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    to_table: Callable[[np.ndarray, np.ndarray, float], dict]
    doc: str

    @property
    def dim(self) -> int:
        return len(self.names)


def _dtde(th, m, T):
    return dict(kind="dtde", T=T, Mbar_prime=(th[:, 0] * m / T).tolist(), K_P=th[:, 1].tolist(),
                K_D=th[:, 2].tolist())  # fmt: skip


def _tdc(th, m, T):
    w = th[:, 1]
    return dict(kind="tdc", T=T, Mbar=(th[:, 0] * m).tolist(), K_P=(w**2).tolist(),
                K_D=(2 * w).tolist())  # fmt: skip


def _tde(th, m, T):
    d = _tdc(th, m, T)
    d.update(kind="tde", accel_cutoff_hz=th[:, 2].tolist())
    return d


def _pid(th, m, T):
    k, w, b = th[:, 0] * m, th[:, 1], th[:, 2]
    return dict(kind="pid", T=T, K_p=(3 * k * w**2).tolist(), K_i=(b * k * w**3).tolist(),
                K_d=(3 * k * w).tolist())  # fmt: skip


def _ctc(th, m, T):
    w, z = th[:, 0], th[:, 1]
    return dict(kind="ctc", T=T, K_P=(w**2).tolist(), K_D=(2 * z * w).tolist())


def _smc(th, m, T):
    return dict(kind="smc", T=T, Lambda=th[:, 0].tolist(), K=(th[:, 1] * m).tolist(),
                rho=(th[:, 2] * m).tolist(), c=th[:, 3].tolist())  # fmt: skip


#: The search space of each controller (bounds are on the parameter itself; searched in log10).
SPACES: dict[str, Space] = {
    "dtde": Space(("Mbar/m", "K_P", "K_D"), (1e-6, 1e-3, 1e-3), (2.0, 1e2, 1e1), _dtde,
                  "M̄' = (M̄/m)·m/T, K_P (1/s), K_D (–)"),
    "tdc": Space(("Mbar/m", "omega"), (1e-5, 0.3), (2.0, 1e3), _tdc,
                 "M̄ = (M̄/m)·m, K_P = ω², K_D = 2ω (critically damped error)"),
    "tde": Space(("Mbar/m", "omega", "f_c"), (1e-5, 0.3, 0.5), (2.0, 1e3, 500.0), _tde,
                 "as tdc, plus the acceleration filter cutoff f_c (Hz)"),
    "pid": Space(("kappa", "omega", "beta"), (1e-2, 0.3, 1e-2), (1e2, 1e3, 1e1), _pid,
                 "K_d = 3κmω, K_p = 3κmω², K_i = βκmω³ (κ = β = 1: triple pole at −ω on m)"),
    "ctc": Space(("omega", "zeta"), (0.3, 0.3), (1e3, 3.0), _ctc,
                 "K_P = ω², K_D = 2ζω (perfect model while tuning)"),
    "smc": Space(("Lambda", "K/m", "rho/m", "c"), (0.1, 0.1, 1e-3, 1.0),
                 (1e3, 1e3, 1e2, 1e4), _smc,
                 "Λ (1/s), K = (K/m)·m, ρ = (ρ/m)·m, boundary-layer slope c"),
}  # fmt: skip

WIDTHS = (0.15, 0.08, 0.04, 0.02)


def coupling_groups(M: np.ndarray, threshold: float = 0.05) -> list[list[int]]:
    """Greedy colouring of the DOFs so that no two in a group couple by more than ``threshold``.

    Coupling is |M_ij| / √(M_ii M_jj). Most-coupled DOFs are coloured first.
    """
    d = np.sqrt(np.diag(M))
    C = np.abs(M) / np.outer(d, d)
    np.fill_diagonal(C, 0.0)
    adj = C > threshold
    order = sorted(range(len(M)), key=lambda i: (-adj[i].sum(), -C[i].sum(), i))
    colour: dict[int, int] = {}
    for i in order:
        used = {colour[j] for j in colour if adj[i, j]}
        colour[i] = next(c for c in range(len(M)) if c not in used)
    groups = [
        sorted(i for i, c in colour.items() if c == g) for g in range(max(colour.values()) + 1)
    ]
    return groups


def _theta(space: Space, U: np.ndarray) -> np.ndarray:
    lo, hi = np.log10(space.lo), np.log10(space.hi)
    return 10.0 ** (lo + np.clip(U, 0.0, 1.0) * (hi - lo))


@dataclass
class TuneResult:
    """Outcome of :func:`tune` for one controller kind."""

    kind: str
    space: Space
    m: np.ndarray
    T: float
    U_best: np.ndarray
    J_best: np.ndarray
    J_final: np.ndarray
    final_ok: bool
    table: dict
    history: list = field(default_factory=list)
    wall_s: float = 0.0
    note: str = ""
    final_parts: dict = field(default_factory=dict)

    def summary(self) -> dict:
        th = _theta(self.space, self.U_best)
        return {
            "kind": self.kind,
            "parameters": list(self.space.names),
            "bounds": [list(self.space.lo), list(self.space.hi)],
            "map": self.space.doc,
            "m_ii": self.m.tolist(),
            "theta_best": th.tolist(),
            "cost_best": self.J_best.tolist(),
            "cost_final": self.J_final.tolist(),
            "final_parts": self.final_parts,
            "final_ok": self.final_ok,
            "note": self.note,
            "controller": self.table,
            "evaluations": len(self.history),
            "wall_s": self.wall_s,
            "history": self.history,
        }


#: Per-DOF unit of tracking error in the cost: the pool sensors' stated accuracy (m, rad);
#: x and y get the depth sensor's (uvms.analysis.noise).
ERROR_UNIT = (0.01, 0.01, 0.01, math.radians(0.5)) + (math.radians(0.03),) * 5
#: Per-DOF unit of the control change per sample, as a fraction of the pool actuators' range
#: (uvms.analysis.compare.generalized_limits).
SLEW_FRACTION = 0.01
#: The sensing conditions every candidate runs under: perfect sensing, and 1× pool noise.
CONDITIONS = (None, 1.0)


def _slew_unit() -> np.ndarray:
    from .analysis.compare import generalized_limits

    lim = generalized_limits()
    if lim is None:  # pragma: no cover - uvms.actuation missing
        raise ConfigError("the tuning cost needs uvms.actuation for the actuator ranges")
    return SLEW_FRACTION * (lim[1] - lim[0])


def _evaluate(args) -> tuple[list[float], bool, str, dict]:
    """Worker: run the tuning scenario under every condition; per-DOF cost and its parts."""
    scenario_name, table, conditions, seed = args
    from .analysis.noise import ScaledPoolSensing
    from .scenarios.loader import build, load_scenario, run_setup
    from .scenarios.schema import controller_kinds

    sc = load_scenario(scenario_name)
    cfg = controller_kinds()[table["kind"]][0].model_validate(table)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(sc.model_copy(update={"controller": cfg}))
    err_unit = np.asarray(ERROR_UNIT)
    slew_unit = _slew_unit()
    cost = np.zeros(9)
    parts = {}
    for c in conditions:
        s = setup if c is None else dataclasses.replace(setup, sensing=ScaledPoolSensing(cfg.T, c))
        r = run_setup(s, seed=seed)
        name = "perfect" if c is None else f"noise{c:g}"
        if not r.success:
            return [math.inf] * 9, False, f"{name}: {r.message}", parts
        mask = r.t >= sc.analysis.steady_from - 1e-12
        rms = np.sqrt(np.mean(r.error[mask] ** 2, axis=0))
        slew = np.sqrt(np.mean(np.diff(r.tau_applied[mask], axis=0) ** 2, axis=0))
        if not (np.all(np.isfinite(rms)) and np.all(np.isfinite(slew))):
            return [math.inf] * 9, False, f"{name}: non-finite error or effort", parts
        parts[name] = {"rms": rms.tolist(), "slew_rms": slew.tolist()}
        cost += (rms / err_unit + slew / slew_unit) / len(conditions)
    return cost.tolist(), True, "completed", parts


def tune(
    kind: str,
    *,
    scenario: str = "tuning",
    budget: int = 64,
    n_global: int = 32,
    rounds: int = 4,
    conditions=CONDITIONS,
    seed: int | None = None,
    search_seed: int = 0,
    jobs: int = 1,
    log: Callable[[str], None] | None = None,
) -> TuneResult:
    """Tune one controller kind by the procedure of the module docstring.

    Parameters
    ----------
    kind : a key of :data:`SPACES`.
    scenario : the tuning scenario (default the built-in ``tuning``).
    budget : total simulations of the search (the final check is extra).
    n_global : how many of them are the global Sobol stage.
    rounds : local rounds sharing the rest of the budget.
    conditions : sensing conditions each candidate runs under (None: the scenario's
        own sensing; a number: :class:`~uvms.analysis.noise.ScaledPoolSensing` at that scale).
    seed : noise seed, default the scenario's ``simulation.seed``.
    search_seed : seeds the Sobol scrambling and the local draws.
    jobs : worker processes.
    """
    from scipy.stats import qmc

    from .scenarios.loader import build, load_scenario

    if kind not in SPACES:
        raise ConfigError(f"no search space for {kind!r}; valid: {sorted(SPACES)}")
    if not (isinstance(budget, int) and budget > n_global >= 2 and rounds >= 1):
        raise ConfigError(
            f"need budget > n_global >= 2 and rounds >= 1, got {budget}, {n_global}, {rounds}"
        )
    space = SPACES[kind]
    sc = load_scenario(scenario)
    T = float(sc.controller.T)
    seed = sc.simulation.seed if seed is None else seed
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(sc)
    zeta0 = setup.reference.sample([0.0])[0, 0]
    m = setup.plant.diagonal_inertia(zeta0)
    groups = coupling_groups(setup.plant.mass_matrix(zeta0))
    rng = np.random.default_rng(search_seed)
    sob = qmc.Sobol(space.dim, scramble=True, seed=rng)
    t0 = time.perf_counter()
    say = log or (lambda s: None)

    pool = None
    if jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=jobs)

    def run_batch(Us):
        args = [(scenario, space.to_table(_theta(space, U), m, T), conditions, seed) for U in Us]
        res = list(pool.map(_evaluate, args)) if pool else [_evaluate(a) for a in args]
        return [(U, np.asarray(r[0]), r[1], r[2], r[3]) for U, r in zip(Us, res, strict=True)]

    history = []
    U_best = np.full((9, space.dim), 0.5)
    J_best = np.full(9, math.inf)
    verified: list[tuple] = []  # (U, J, parts) of whole runs that succeeded

    def record(runs, stage, adopt=True):
        for U, J, ok, msg, parts in runs:
            history.append({"stage": stage, "U": U.tolist(), "cost": J.tolist(), "ok": ok,
                            "message": msg, **parts})  # fmt: skip
            if ok:
                verified.append((U, J, parts))
            if adopt:
                better = J < J_best
                U_best[better] = U[better]
                J_best[better] = J[better]

    def best_verified(J_ref):
        return min(verified, key=lambda v: float(np.sum(v[1] / J_ref)))

    try:
        pts = sob.random(n_global)
        runs = run_batch([np.tile(p, (9, 1)) for p in pts])
        record(runs, "global")
        if not verified:
            raise ConfigError(f"{kind}: no stable point in the {n_global}-point global stage")
        say(f"{kind}: global stage {sum(r[2] for r in runs)}/{len(runs)} stable")
        left = budget - n_global
        per = [left // rounds + (1 if r < left % rounds else 0) for r in range(rounds)]
        J_ref = J_best.copy()  # per-DOF scale for comparing whole runs
        for r in range(rounds):
            w = WIDTHS[min(r, len(WIDTHS) - 1)]
            center = U_best.copy()
            Us = [center]
            for j in range(per[r] - 1):
                U = center.copy()
                g = groups[j % len(groups)]
                U[g] = np.clip(center[g] + rng.uniform(-w, w, center[g].shape), 0.0, 1.0)
                Us.append(U)
            runs = run_batch(Us)
            record(runs[:1], f"local{r + 1}-centre", adopt=False)
            # re-baseline on the centre as actually run, so that a DOF keeps a candidate
            # only if it beats the current combination (not a stale record from another run)
            if runs[0][2]:
                U_best[:], J_best[:] = center, runs[0][1]
            else:
                U_best[:], J_best[:] = best_verified(J_ref)[:2]
            record(runs[1:], f"local{r + 1}")
            c_ok, c_J = runs[0][2], runs[0][1]
            say(f"{kind}: round {r + 1} {sum(x[2] for x in runs)}/{len(runs)} stable, centre "
                f"Σ cost/ref = {np.sum(c_J / J_ref) if c_ok else math.inf:.4g}")  # fmt: skip
        final = run_batch([U_best.copy()])
        record(final, "final", adopt=False)
        ok_fin, msg_fin = final[0][2], final[0][3]
    finally:
        if pool is not None:
            pool.shutdown()
    U_out, J_fin, parts_fin = best_verified(J_ref)
    note = ""
    if not ok_fin:
        note = f"the last per-DOF combination failed ({msg_fin}); best verified run used"
    ok_fin = True
    table = space.to_table(_theta(space, U_out), m, T)
    table = {k: (_round(v) if isinstance(v, list) else v) for k, v in table.items()}
    say(f"{kind}: coupling groups {[[setup.plant.dof_names[i] for i in g] for g in groups]}")
    return TuneResult(
        kind=kind, space=space, m=m, T=T, U_best=U_out, J_best=J_best, J_final=np.asarray(J_fin),
        final_ok=bool(ok_fin), table=table, history=history,
        wall_s=time.perf_counter() - t0, note=note, final_parts=parts_fin,
    )  # fmt: skip


def _round(v: list) -> list:
    return [float(f"{x:.6g}") for x in v]


# --------------------------------------------------------------------------- files


def _toml_list(v) -> str:
    return "[" + ", ".join(f"{x:.6g}" if isinstance(x, float) else repr(x) for x in v) + "]"


def controller_toml(table: dict, comments: dict | None = None) -> str:
    """The ``[controller]`` table as TOML text (lists of numbers, a model_error subtable)."""
    comments = comments or {}
    lines = ["[controller]"]
    sub = {}
    for k, v in table.items():
        if isinstance(v, dict):
            sub[k] = v
            continue
        text = _toml_list(v) if isinstance(v, list) else (f'"{v}"' if isinstance(v, str) else
                                                          repr(v))  # fmt: skip
        c = f"   # {comments[k]}" if k in comments else ""
        lines.append(f"{k} = {text}{c}")
    for k, v in sub.items():
        lines.append(f"\n[controller.{k}]")
        lines += [f"{kk} = {vv!r}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


_UNITS = {
    "dtde": {"Mbar_prime": "kg/s, kg m²/s (M' = M/T)", "K_P": "1/s", "K_D": "-"},
    "tdc": {"Mbar": "kg, kg m²", "K_P": "1/s²", "K_D": "1/s"},
    "tde": {"Mbar": "kg, kg m²", "K_P": "1/s²", "K_D": "1/s", "accel_cutoff_hz": "Hz"},
    "pid": {"K_p": "N/m, N m/rad", "K_i": "N/(m s), N m/(rad s)", "K_d": "N s/m, N m s/rad"},
    "ctc": {"K_P": "1/s²", "K_D": "1/s"},
    "smc": {"Lambda": "1/s", "K": "N s/m, N m s/rad", "rho": "N, N m", "c": "s/m, s/rad"},
}


def tuned_scenario_text(res: TuneResult, base_text: str, suffix: str = "") -> str:
    """The tuning scenario's text with its ``[controller]`` replaced by ``res``'s gains."""
    table = dict(res.table)
    if res.kind in ("ctc", "smc"):
        table["model_error"] = {"added_mass": 1.0, "damping": 1.0, "link_mass": 1.0}
    row = ("dtde-tuned" if res.kind == "dtde" else res.kind) + suffix
    sensing = (
        "perfect sensing only (the noise-free setting of paper-sim)"
        if len(res.final_parts) == 1
        else "mean of a perfect-sensing run and a run with pool-accuracy sensor noise"
    )
    lines = [
        f"# tuned-{res.kind}{suffix}: the {res.kind} gains found by "
        f"`python -m uvms.tuning{' --clean' if suffix else ''}`",
        "# (procedure: uvms/tuning.py, docs/studies/tuning.md) on the `tuning` trajectory;",
        "# per-DOF cost = RMS error / sensor accuracy + RMS control change per sample /",
        f"# 1 % of the actuator range, {sensing}.",
        f"# Search space per DOF: {res.space.doc}.",
        f"# {len(res.history)} candidates; per-DOF cost of the result: "
        f"{_toml_list(_round(res.J_final.tolist()))}",
    ]
    lines += [
        f"# RMS error (m, rad), {k}: {_toml_list(_round(v['rms']))}"
        for k, v in res.final_parts.items()
    ]
    if res.note:
        lines.append(f"# Note: {res.note}.")
    lines.append(f"# `uvms compare` takes this file's [controller] table for the row '{row}'.")
    head = "\n".join(lines) + "\n\n"
    body = re.sub(
        r'^name = ".*"$', f'name = "tuned-{res.kind}{suffix}"', base_text, count=1, flags=re.M
    )
    body = re.sub(
        r'^description = ".*"$',
        f'description = "{res.kind} with gains tuned on the tuning trajectory (uvms.tuning'
        f'{" --clean: perfect sensing" if suffix else ": perfect and noisy sensing"})"',
        body, count=1, flags=re.M,
    )  # fmt: skip
    ctrl = controller_toml(table, _UNITS.get(res.kind))
    pat = re.compile(r"^\[controller\].*?(?=^\[(?!controller)[^\]]+\]\s*$)", re.M | re.S)
    if not pat.search(body):
        raise ConfigError("tuning scenario text has no [controller] table followed by another")
    body = pat.sub(lambda _: ctrl + "\n", body, count=1)
    # the tuning scenario's header comment is replaced by the one above
    body = re.sub(r"\A(#.*\n)+\n?", "", body)
    return head + body


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m uvms.tuning", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    p.add_argument("--kinds", default=",".join(SPACES), help="comma-separated controller kinds")
    p.add_argument("--budget", type=int, default=160)
    p.add_argument("--global", dest="n_global", type=int, default=32)
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--noise", type=float, default=1.0, help="noise scale of the second run")
    p.add_argument(
        "--clean", action="store_true",
        help="tune with perfect sensing only and write tuned-<kind>-clean.toml (the gains "
        "for the paper's noise-free setting)",
    )  # fmt: skip
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--write", action="store_true",
                   help="write src/uvms/scenarios/builtin/tuned-<kind>.toml")  # fmt: skip
    p.add_argument("--log", default=None,
                   help="where to write the search record (JSON); default "
                   "docs/studies/figures/tuning[-clean].json")  # fmt: skip
    args = p.parse_args(argv)
    from importlib import resources

    from .io import atomic_write_json, atomic_write_text

    base_text = resources.files("uvms.scenarios.builtin").joinpath("tuning.toml").read_text()
    builtin = Path(__file__).resolve().parent / "scenarios" / "builtin"
    summary = {}
    for kind in [k.strip() for k in args.kinds.split(",") if k.strip()]:
        res = tune(kind, budget=args.budget, n_global=args.n_global, rounds=args.rounds,
                   conditions=(None,) if args.clean else (None, args.noise), jobs=args.jobs,
                   log=lambda s: print(s, file=sys.stderr, flush=True))  # fmt: skip
        summary[kind] = res.summary()
        print(f"{kind}: final per-DOF cost {np.round(res.J_final, 4).tolist()} "
              f"({res.wall_s:.0f} s){' ' + res.note if res.note else ''}")  # fmt: skip
        print(controller_toml(res.table))
        if args.write:
            suffix = "-clean" if args.clean else ""
            path = builtin / f"tuned-{kind}{suffix}.toml"
            atomic_write_text(path, tuned_scenario_text(res, base_text, suffix))
            path.chmod(0o644)
    log = args.log or f"docs/studies/figures/tuning{'-clean' if args.clean else ''}.json"
    if log:
        path = Path(log)
        path.parent.mkdir(parents=True, exist_ok=True)
        old = json.loads(path.read_text()) if path.is_file() else {}
        old.update(summary)
        atomic_write_json(path, old)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
