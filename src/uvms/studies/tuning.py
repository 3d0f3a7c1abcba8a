r"""One tuning procedure for every controller: a bounded per-DOF search, then a held-out test.

The procedure, the same for all controllers (``dtde``, ``tdc``, ``tde``,
``pid``, ``ctc``, ``smc``), DTDE included. Three gain sets come out of it
(:data:`SETS`), differing only in the tuning scenario, the sensing and the bounds:

``pool`` (``gains/tuned-<kind>-pool.toml``, the README's headline comparison)
    tuned on the built-in scenario ``pool-tuning``: the pool experiment's
    plant, actuators (thrusters +30/−10 N through u = B⁺τ and clipping,
    joint drives ±5 V, sign compensator, anti-windup) and sensors (1 cm
    depth, 0.5° compass, 0.03° encoders, filtered-difference velocities),
    T = 0.1 ms, with a short motion of its own (4 s) and noise seed 1000;
    then evaluated (:func:`evaluate`) on conditions the search never saw.
``robust`` (``tuned-<kind>``) and ``clean`` (``tuned-<kind>-clean``)
    the limit cases: the built-in scenario ``tuning`` (paper-sim's plant,
    unlimited actuators, T = 1 ms), with perfect sensing and 1× pool noise
    on all nine DOFs (robust) or perfect sensing only (clean).

1. **Runs.** Every candidate runs the tuning scenario once per sensing
   condition (pool: once, with the scenario's own sensors; robust: perfect
   and :class:`~uvms.analysis.noise.ScaledPoolSensing` at 1×; clean: perfect).
2. **Parameters.** Each controller has 2–4 parameters per DOF (its SPEC's
   ``tuning``, :func:`search_spaces`), each searched log-uniformly inside fixed bounds.
   Parameters with force units are normalised by the DOF's diagonal inertia
   m_i = M_ii(ζ_d(0)) (per volt on volt-driven joints for the laws whose
   gains are in command units), only to place the box; the model-free laws
   never see m_i.
3. **Cost** (:func:`run_cost`). Per controlled DOF, the mean over the runs of

   .. math::

       J_i = \frac{\mathrm{RMS}(e_i)}{a_i}
             + \frac{\mathrm{RMS}(τ_i(k) - τ_i(k-1))}{r_i T / 0.1\,\mathrm{s}}

   over the scenario's steady window: the tracking error in units of the
   sensor accuracy a_i (:data:`ERROR_UNIT`: 1 cm, 0.5°, 0.03°) plus the
   change of the *applied* force per sample in units of the pool actuators'
   range r_i (X, Z 80 N, Y 40 N, N 59 N·m, q1..q4 29 N·m, q5 2.4 N·m) swept
   in :data:`SLEW_TIME` = 0.1 s (a small thruster's response time; 1 % per
   sample at T = 1 ms): one sensor accuracy of error costs as much as a
   command sweeping the actuator's range in 0.1 s. Without the second term
   the search trades any amount of chatter under noise for a little
   tracking. A run that diverges costs ∞.
4. **Search.** ``n_global`` scrambled-Sobol points of the unit box, the same
   point for every DOF, then ``rounds`` rounds of local search: candidates
   uniform in a box of half-width 0.15, 0.08, 0.04, 0.02 (unit-box units)
   around the current combination, for one *coupling group* of DOFs at a
   time (:func:`coupling_groups`: DOFs whose normalised inertial coupling
   |M_ij|/√(M_ii M_jj) exceeds 0.05 are never perturbed together). Each
   round first re-runs the current combination and takes its J_i as the
   bar. Each DOF keeps the candidate with its lowest J_i.
5. **Result.** The best *verified* whole run by Σ_i J_i / J_i,ref (J_i,ref the
   best cost of DOF i in the global stage). Parameters within 1 % of a bound
   are reported (:meth:`TuneResult.on_bound`) in the gain file and the page.
6. **Held-out evaluation** (pool set, :func:`evaluate`): the ``pool-experiment``
   scenario (its 20 s trajectory), other noise seeds, Monte Carlo model error
   (±25 % on every entry of the vehicle's mass, added mass and damping and the
   link masses, the controllers keeping the nominal model) and the Eq. (25)
   disturbance; mean ± std and the worst case (:func:`write_report`).

``uvms tune`` (:mod:`uvms.cli.tune`) tunes the pool set (~70 min on a shared
2-core machine) into a run directory: the gain files
``gains/tuned-<kind>-pool.toml``, the search record ``tuning-pool.json``, the
held-out evaluation ``tuning-heldout.json`` and the page; ``--update-package``
copies them into the source checkout (``uvms/scenarios/gains/``,
``docs/studies/``). See ``uvms tune --help`` for the stages and ``--set clean|robust``.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..actuation.motors import paper_joint_drives
from ..analysis.effort import generalized_limits
from ..analysis.noise import ScaledPoolSensing
from ..errors import ConfigError
from ..framework import catalog
from ..scenarios.loader import build, load_scenario, run_setup
from .gainsets import gain_table


@dataclass(frozen=True)
class Space:
    """Per-DOF search space: names, bounds and the map to a controller table.

    One view of a law's :class:`~uvms.framework.specs.TuningSpace` with the bounds of
    one gain set (:func:`search_spaces`).
    """

    names: tuple[str, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    to_table: Callable[[np.ndarray, np.ndarray, float], dict]
    doc: str
    #: the law's force-like gains are in command units (V on volt-driven joints), so m_i is
    #: taken per unit of command; False for laws that divide by the drives' gain themselves
    command_units: bool = True

    @property
    def dim(self) -> int:
        return len(self.names)


def search_spaces(pool: bool = False) -> dict[str, Space]:
    """The search space of every catalogued controller that declares one (``SPEC.tuning``).

    ``pool``: the like-for-like (pool) set's bounds (``pool_lo``/``pool_hi``, boxes widened
    so that no result sits on a bound; the pool experiment's own DTDE gains lie inside,
    e.g. z at M̄/m = 3e-8 with T = 0.1 ms), else those of the sets tuned on the paper's plant.
    """
    out = {}
    for kind, spec in catalog.specs("controller").items():
        ts = spec.tuning
        if ts is None:
            continue
        lo, hi = ts.lo, ts.hi
        if pool:
            lo, hi = ts.pool_lo or ts.lo, ts.pool_hi or ts.hi
        out[kind] = Space(ts.names, lo, hi, ts.to_table, ts.doc, ts.command_units)
    return out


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
    controlled: np.ndarray | None = None

    def on_bound(self, tol: float = 0.01) -> list[list[str]]:
        """Per DOF, the parameters within ``tol`` (unit-box units) of a search bound."""
        ctrl = np.ones(9, dtype=bool) if self.controlled is None else self.controlled
        out = []
        for i in range(len(self.U_best)):
            hits = []
            for j, name in enumerate(self.space.names):
                u = self.U_best[i, j]
                if ctrl[i] and (u <= tol or u >= 1.0 - tol):
                    hits.append(f"{name} {'lower' if u <= tol else 'upper'}")
            out.append(hits)
        return out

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
            "on_bound": self.on_bound(),
            "U_best": np.asarray(self.U_best).tolist(),
            "note": self.note,
            "controller": self.table,
            "evaluations": len(self.history),
            "wall_s": self.wall_s,
            "history": self.history,
        }


#: Per-DOF unit of tracking error in the cost: the pool sensors' stated accuracy (m, rad);
#: x and y get the depth sensor's (uvms.analysis.noise).
ERROR_UNIT = (0.01, 0.01, 0.01, math.radians(0.5)) + (math.radians(0.03),) * 5
#: Unit of the control rate in the cost: the pool actuators' full range
#: (uvms.analysis.effort.generalized_limits) in this time, s. Per sample of T the unit is
#: range·T/SLEW_TIME: 1 % of the range per sample at T = 1 ms, 0.1 % at T = 0.1 ms.
SLEW_TIME = 0.1
#: The sensing conditions every candidate runs under: perfect sensing, and 1× pool noise.
CONDITIONS = (None, 1.0)


def slew_unit(T: float) -> np.ndarray:
    """(9,) unit of |τ(k) − τ(k−1)| in the cost, N / N·m: actuator range · T / SLEW_TIME."""
    lim = generalized_limits()
    if lim is None:  # pragma: no cover - uvms.actuation missing
        raise ConfigError("the tuning cost needs uvms.actuation for the actuator ranges")
    return (lim[1] - lim[0]) * float(T) / SLEW_TIME


def run_cost(result, steady_from: float, T: float, controlled=None) -> tuple[np.ndarray, dict]:
    """Per-DOF cost of one run and its parts (module docstring, step 3).

    J_i = RMS(e_i)/a_i + RMS(τ_i(k) − τ_i(k−1))/(r_i T / SLEW_TIME) over t ≥ ``steady_from``,
    τ the *applied* generalized force (after the actuators' limits); 0 for a DOF that is not
    ``controlled``. Returns (J (9,), {"rms": ..., "slew_rms": ...}); J is ∞ if the run failed
    or produced a non-finite error or effort.
    """
    ctrl = np.ones(9, dtype=bool) if controlled is None else np.asarray(controlled, dtype=bool)
    if not result.success:
        return np.full(9, math.inf), {}
    mask = result.t >= steady_from - 1e-12
    rms = np.sqrt(np.mean(result.error[mask] ** 2, axis=0))
    slew = np.sqrt(np.mean(np.diff(result.tau_applied[mask], axis=0) ** 2, axis=0))
    rms, slew = np.where(ctrl, rms, 0.0), np.where(ctrl, slew, 0.0)
    if not (np.all(np.isfinite(rms)) and np.all(np.isfinite(slew))):
        return np.full(9, math.inf), {}
    J = rms / np.asarray(ERROR_UNIT) + slew / slew_unit(T)
    return J, {"rms": rms.tolist(), "slew_rms": slew.tolist()}


def _evaluate(args) -> tuple[list[float], bool, str, dict]:
    """Worker: run the tuning scenario under every condition; per-DOF cost and its parts."""
    scenario_name, table, conditions, seed = args
    sc = load_scenario(scenario_name)
    cfg = catalog.controller(table["kind"]).config.model_validate(table)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(sc.model_copy(update={"controller": cfg}))
    cost = np.zeros(9)
    parts = {}
    for c in conditions:
        s = setup if c is None else dataclasses.replace(setup, sensing=ScaledPoolSensing(cfg.T, c))
        r = run_setup(s, seed=seed)
        name = (
            ("own" if sc.sensing.kind != "perfect" else "perfect") if c is None else f"noise{c:g}"
        )
        J, p = run_cost(r, sc.analysis.steady_from, cfg.T, getattr(cfg, "controlled", None))
        if not np.all(np.isfinite(J)):
            msg = r.message if not r.success else "non-finite error or effort"
            return [math.inf] * 9, False, f"{name}: {msg}", parts
        parts[name] = p
        cost += J / len(conditions)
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
    spaces: dict[str, Space] | None = None,
) -> TuneResult:
    """Tune one controller kind by the procedure of the module docstring.

    Parameters
    ----------
    kind : a controller kind whose SPEC has a ``tuning`` space.
    scenario : the tuning scenario (default the built-in ``tuning``).
    budget : total simulations of the search (the final check is extra).
    n_global : how many of them are the global Sobol stage.
    rounds : local rounds sharing the rest of the budget.
    conditions : sensing conditions each candidate runs under (None: the scenario's
        own sensing; a number: :class:`~uvms.analysis.noise.ScaledPoolSensing` at that scale).
    seed : noise seed, default the scenario's ``simulation.seed``.
    search_seed : seeds the Sobol scrambling and the local draws.
    jobs : worker processes.
    spaces : the search spaces (default :func:`search_spaces`; ``search_spaces(pool=True)``
        for the pool set).
    """
    from scipy.stats import qmc  # scipy.stats takes ~0.5 s to import; only a search needs it

    spaces = search_spaces() if spaces is None else spaces
    if kind not in spaces:
        raise ConfigError(f"no search space for {kind!r}; valid: {sorted(spaces)}")
    if not (isinstance(budget, int) and budget > n_global >= 2 and rounds >= 1):
        raise ConfigError(
            f"need budget > n_global >= 2 and rounds >= 1, got {budget}, {n_global}, {rounds}"
        )
    space = spaces[kind]
    sc = load_scenario(scenario)
    T = float(sc.controller.T)
    seed = sc.simulation.seed if seed is None else seed
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(sc)
    zeta0 = setup.reference.sample([0.0])[0, 0]
    m = setup.plant.diagonal_inertia(zeta0)
    if space.command_units and sc.actuation.kind == "pool":
        # joint commands are volts: m_i per unit of command, M_ii / (N·m per V)
        m = m / np.concatenate([np.ones(4), paper_joint_drives().stall_torque_per_volt])
    mask = getattr(sc.controller, "controlled", None)
    ctrl = np.ones(9, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    groups = [g for g in coupling_groups(setup.plant.mass_matrix(zeta0)) if ctrl[g].any()]
    groups = [[i for i in g if ctrl[i]] for g in groups]

    def to_table(th):
        table = space.to_table(th, m, T)
        if mask is not None:
            table["controlled"] = list(mask)
        return table

    rng = np.random.default_rng(search_seed)
    sob = qmc.Sobol(space.dim, scramble=True, seed=rng)
    t0 = time.perf_counter()
    say = log or (lambda s: None)

    pool = None
    if jobs > 1:
        pool = ProcessPoolExecutor(max_workers=jobs)

    def run_batch(Us):
        args = [(scenario, to_table(_theta(space, U)), conditions, seed) for U in Us]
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
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # n_global need not be a power of 2
            pts = sob.random(n_global)
        runs = run_batch([np.tile(p, (9, 1)) for p in pts])
        record(runs, "global")
        if not verified:
            raise ConfigError(f"{kind}: no stable point in the {n_global}-point global stage")
        say(f"{kind}: global stage {sum(r[2] for r in runs)}/{len(runs)} stable")
        left = budget - n_global
        per = [left // rounds + (1 if r < left % rounds else 0) for r in range(rounds)]
        J_ref = np.where(ctrl, J_best, 1.0)  # per-DOF scale for comparing whole runs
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
    table = to_table(_theta(space, U_out))
    table = {k: (_round(v) if isinstance(v, list) and k != "controlled" else v)
             for k, v in table.items()}  # fmt: skip
    say(f"{kind}: coupling groups {[[setup.plant.dof_names[i] for i in g] for g in groups]}")
    return TuneResult(
        kind=kind, space=space, m=m, T=T, U_best=U_out, J_best=J_best, J_final=np.asarray(J_fin),
        final_ok=bool(ok_fin), table=table, history=history,
        wall_s=time.perf_counter() - t0, note=note, final_parts=parts_fin, controlled=ctrl,
    )  # fmt: skip


def compact(x, digits: int = 5):
    """``x`` with every float rounded to ``digits`` significant digits (smaller JSON records)."""
    if isinstance(x, dict):
        return {k: compact(v, digits) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [compact(v, digits) for v in x]
    if isinstance(x, float) and math.isfinite(x):
        return float(f"{x:.{digits}g}")
    return x


def _round(v: list) -> list:
    return [float(f"{x:.6g}") for x in v]


# --------------------------------------------------------------------------- files


def _toml_value(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    return f"{x:.6g}" if isinstance(x, float) else repr(x)


def _toml_list(v) -> str:
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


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


#: The gain sets this module tunes: tuning scenario, which bounds (:func:`search_spaces`),
#: sensing conditions,
#: file suffix (``gains/tuned-<kind><suffix>.toml``) and what the set is for.
SETS = {
    "pool": dict(scenario="pool-tuning", pool_bounds=True, conditions=(None,), suffix="-pool",
                 doc="the like-for-like set: tuned on `pool-tuning` with the pool vehicle's "
                     "actuators and sensors"),
    "robust": dict(scenario="tuning", pool_bounds=False, conditions=(None, 1.0), suffix="",
                   doc="paper-sim's plant, unlimited actuators, perfect sensing + 1x pool noise"),
    "clean": dict(scenario="tuning", pool_bounds=False, conditions=(None,), suffix="-clean",
                  doc="limit case: paper-sim's plant, unlimited actuators, perfect sensing"),
}  # fmt: skip


def tuned_scenario_text(
    res: TuneResult, base_text: str, suffix: str = "", set_doc: str = ""
) -> str:
    """The tuning scenario's text with its ``[controller]`` replaced by ``res``'s gains."""
    table = dict(res.table)
    if catalog.controller(res.kind).uses_model:
        table["model_error"] = {"added_mass": 1.0, "damping": 1.0, "link_mass": 1.0}
    row = ("dtde-tuned" if res.kind == "dtde" else res.kind) + suffix
    sensing = {
        "": "mean of a perfect-sensing run and a run with pool-accuracy sensor noise",
        "-clean": "perfect sensing only (the noise-free setting of paper-sim)",
    }.get(suffix, "one run with this scenario's own actuators and sensors")
    flag = {"": " --set robust", "-clean": " --set clean"}.get(suffix, "")
    lines = [
        f"# tuned-{res.kind}{suffix}: the {res.kind} gains found by `uvms tune{flag}`",
        f"# ({set_doc})" if set_doc else "#",
        "# (procedure: uvms/studies/tuning.py, docs/studies/tuning.md);",
        "# per-DOF cost = RMS error / sensor accuracy + RMS control change per sample /",
        f"# (actuator range x T / {SLEW_TIME:g} s), {sensing}.",
        f"# Search space per DOF: {res.space.doc}.",
        f"# {len(res.history)} candidates; per-DOF cost of the result: "
        f"{_toml_list(_round(res.J_final.tolist()))}",
    ]
    lines += [
        f"# RMS error (m, rad), {k}: {_toml_list(_round(v['rms']))}"
        for k, v in res.final_parts.items()
    ]
    bound = [f"{n}: {', '.join(h)}" for n, h in zip(DOF_ORDER, res.on_bound(), strict=True) if h]
    if bound:
        lines.append(f"# On a search bound: {'; '.join(bound)}.")
    if res.note:
        lines.append(f"# Note: {res.note}.")
    lines.append(f"# `uvms compare` takes this file's [controller] table for the row '{row}'.")
    head = "\n".join(lines) + "\n\n"
    body = re.sub(
        r'^name = ".*"$', f'name = "tuned-{res.kind}{suffix}"', base_text, count=1, flags=re.M
    )
    body = re.sub(
        r'^description = ".*"$',
        f'description = "{res.kind} with gains tuned by uvms tune '
        f'({suffix.strip("-") or "robust"}'
        ' set)"',
        body, count=1, flags=re.M,
    )  # fmt: skip
    ctrl = controller_toml(table, dict(catalog.controller(res.kind).units))
    pat = re.compile(r"^\[controller\].*?(?=^\[(?!controller)[^\]]+\][ \t]*(#.*)?$)", re.M | re.S)
    if not pat.search(body):
        raise ConfigError("tuning scenario text has no [controller] table followed by another")
    body = pat.sub(lambda _: ctrl + "\n", body, count=1)
    # the tuning scenario's header comment is replaced by the one above
    body = re.sub(r"\A(#.*\n)+\n?", "", body)
    return head + body


DOF_ORDER = ("x", "y", "z", "psi", "q1", "q2", "q3", "q4", "q5")


# --------------------------------------------------------------------------- held-out evaluation

#: The scenario the like-for-like gains are evaluated on (never seen while tuning).
EVAL_SCENARIO = "pool-experiment"
#: Monte Carlo model error: each factor uniform in 1 ± this.
MODEL_ERROR_RANGE = 0.25
#: Eq. (25) on the controlled DOFs (x and y are neither measured nor controlled in the pool).
EQ25_GAIN = (0.0, 0.0, 20.0, 20.0, 1.0, 1.0, 1.0, 0.5, 0.05)
#: The held-out conditions: name -> (number of runs, first seed).
EVAL_CONDITIONS = {"seeds": (4, 0), "model": (6, 100), "eq25": (4, 200)}


def eval_rows() -> dict[str, str | None]:
    """The rows of the held-out comparison: label -> gain set (None: the scenario's own DTDE).

    The paper's DTDE gains, the tuned DTDE, and every baseline law with a search space
    (``SPEC.baseline`` and ``SPEC.tuning``) with its pool set ``tuned-<kind>-pool``.
    """
    rows: dict[str, str | None] = {"dtde (paper gains)": None, "dtde-tuned": "tuned-dtde-pool"}
    for kind, spec in catalog.specs("controller").items():
        if spec.baseline and spec.tuning is not None:
            rows[kind] = f"tuned-{kind}-pool"
    return rows


def model_error_overrides(rng: np.random.Generator, spread: float = MODEL_ERROR_RANGE) -> list[str]:
    """``--set`` overrides that scale the pool plant's mass, added mass, damping and link masses.

    Every entry gets its own factor, uniform in [1 − spread, 1 + spread]; the controller keeps
    the nominal model (see :func:`evaluate_run`).
    """
    v = load_scenario(EVAL_SCENARIO).plant
    out = []
    for key, val in (
        ("plant.vehicle.mass", v.vehicle.mass),
        ("plant.vehicle.added_mass", v.vehicle.added_mass),
        ("plant.vehicle.linear_damping", v.vehicle.linear_damping),
        ("plant.vehicle.quadratic_damping", v.vehicle.quadratic_damping),
        ("plant.arm.masses", v.arm.masses),
    ):
        a = np.atleast_1d(np.asarray(val, dtype=float))
        f = rng.uniform(1.0 - spread, 1.0 + spread, a.shape)
        x = (a * f).tolist()
        out.append(f"{key}={x[0]!r}" if np.ndim(val) == 0 else f"{key}={x!r}")
    return out


def held_out_setup(table: dict, overrides: list[str], base: list[str] = ()):
    """(setup, controller config, nominal scenario) of one held-out run.

    The plant, disturbance and stages come from :data:`EVAL_SCENARIO` with ``base`` and
    ``overrides``; the controller is built on the scenario with ``base`` only, so a
    model-based law keeps the *nominal* model when ``overrides`` change the plant.
    """
    nominal = load_scenario(EVAL_SCENARIO, list(base))
    cfg = catalog.controller(table["kind"]).config.model_validate(table)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(nominal.model_copy(update={"controller": cfg}))
        if overrides:
            true = load_scenario(EVAL_SCENARIO, [*base, *overrides])
            real = build(true.model_copy(update={"controller": cfg}))
            setup = dataclasses.replace(real, controller=setup.controller)
    return setup, cfg, nominal


def evaluate_run(args) -> dict:
    """Worker: one held-out run of one gain table; its metrics (over t ≥ steady_from)."""
    table, overrides, seed, base = args
    setup, cfg, nominal = held_out_setup(table, overrides, base)
    t0 = time.perf_counter()
    r = run_setup(setup, seed=seed)
    wall = time.perf_counter() - t0
    ctrl = np.asarray(cfg.controlled if cfg.controlled is not None else [True] * 9)
    steady = nominal.analysis.steady_from
    J, parts = run_cost(r, steady, cfg.T, ctrl)
    out = {"seed": seed, "success": bool(r.success), "message": r.message, "wall_s": wall}
    if not np.all(np.isfinite(J)):
        return out | {"cost": math.inf}
    mask = r.t >= steady - 1e-12
    dur = float(r.t[mask][-1] - r.t[mask][0])
    err = np.asarray(parts["rms"])
    err_unit = np.asarray(ERROR_UNIT)
    slew = np.asarray(parts["slew_rms"]) / slew_unit(cfg.T)
    th = r.channels["thrust"][mask]
    vo = r.channels["volts"][mask]
    sat = np.abs(r.channels["wrench_deficit"][mask]).max(axis=1) > 1e-6
    sat |= np.abs(vo).max(axis=1) >= nominal.actuation.joint_command_limit * (1 - 1e-9)
    return out | {
        "cost": float(J.sum()),
        "cost_error": float(np.sum(np.where(ctrl, err / err_unit, 0.0))),
        "cost_smooth": float(np.sum(np.where(ctrl, slew, 0.0))),
        "rms": err.tolist(),
        "e_z_mm": float(err[2] * 1e3),
        "e_psi_deg": float(np.degrees(err[3])),
        "e_q_deg": float(np.degrees(np.sqrt(np.mean(err[4:] ** 2)))),
        "thrust_tv_N_per_s": float(np.abs(np.diff(th, axis=0)).sum() / dur),
        "volts_tv_V_per_s": float(np.abs(np.diff(vo, axis=0)).sum() / dur),
        "saturated_frac": float(sat.mean()),
    }


EVAL_METRICS = ("cost", "cost_error", "cost_smooth", "e_z_mm", "e_psi_deg", "e_q_deg",
                "thrust_tv_N_per_s", "volts_tv_V_per_s", "saturated_frac")  # fmt: skip


def evaluate(
    rows: dict | None = None,
    *,
    conditions: dict | None = None,
    seed: int = 2026,
    jobs: int = 1,
    log: Callable[[str], None] | None = None,
    base_overrides: list[str] | None = None,
    on_row: Callable[[dict], None] | None = None,
    gain_dir: Path | None = None,
) -> dict:
    """Run every row's gains on the held-out conditions; per-run metrics and their summary.

    Conditions (:data:`EVAL_CONDITIONS`), all on :data:`EVAL_SCENARIO` (its 20 s trajectory,
    not the tuning one): ``seeds`` other noise seeds; ``model`` Monte Carlo model error
    (:func:`model_error_overrides`, drawn from ``np.random.default_rng(seed)``, the same
    draws for every row); ``eq25`` the Eq. (25) disturbance (:data:`EQ25_GAIN`, ω = π/2,
    onset 4 s). ``on_row(out)`` is called after each row (to save partial results).
    ``base_overrides`` (``--set`` syntax) change the scenario for every run
    (e.g. a shorter duration in tests). A row's gain set ``NAME`` is read from
    ``gain_dir/NAME.toml`` if that exists (gains just tuned into a run directory), else
    from the shipped sets. Returns ``{"rows": {label: {"gains": ...,
    "runs": {cond: [...]}, "summary": {cond|"all": {metric: {mean, std, worst}}}}}, ...}``.
    """
    rows = eval_rows() if rows is None else rows
    conditions = EVAL_CONDITIONS if conditions is None else conditions
    say = log or (lambda s: None)
    rng = np.random.default_rng(seed)
    plan: dict[str, list[tuple[list[str], int]]] = {}
    for cond, (n, s0) in conditions.items():
        if cond == "model":
            plan[cond] = [(model_error_overrides(rng), s0 + j) for j in range(n)]
        elif cond == "eq25":
            dist = ["disturbance.kind=sine", f"disturbance.gain={list(EQ25_GAIN)!r}",
                    f"disturbance.omega={math.pi / 2!r}", "disturbance.onset=4.0"]  # fmt: skip
            plan[cond] = [(dist, s0 + j) for j in range(n)]
        else:
            plan[cond] = [([], s0 + j) for j in range(n)]
    pool = None
    if jobs > 1:
        pool = ProcessPoolExecutor(max_workers=jobs)
    out = {"scenario": EVAL_SCENARIO, "model_error_range": MODEL_ERROR_RANGE,
           "eq25_gain": list(EQ25_GAIN), "seed": seed, "base_overrides": list(base_overrides or []),
           "conditions": {c: [{"overrides": o, "seed": s} for o, s in v] for c, v in plan.items()},
           "rows": {}}  # fmt: skip
    t0 = time.perf_counter()
    try:
        for label, name in rows.items():
            fresh = None if name is None or gain_dir is None else Path(gain_dir) / f"{name}.toml"
            if name is None:
                table = load_scenario(EVAL_SCENARIO).controller.model_dump()
            elif fresh is not None and fresh.is_file():
                table = load_scenario(str(fresh)).controller.model_dump()
            else:
                table = gain_table(name)
            base = list(base_overrides or [])
            jobs_ = [(table, o, s, base) for c in plan for o, s in plan[c]]
            res = list(pool.map(evaluate_run, jobs_)) if pool else [evaluate_run(a) for a in jobs_]
            it = iter(res)
            runs = {c: [next(it) for _ in plan[c]] for c in plan}
            out["rows"][label] = {"gains": name or f"{EVAL_SCENARIO} (paper gains)",
                                  "runs": runs, "summary": _summarise(runs)}  # fmt: skip
            a = out["rows"][label]["summary"]["all"]
            if on_row is not None:
                on_row(out)
            say(f"{label}: cost {a['cost']['mean']:.4g} ± {a['cost']['std']:.2g} "
                f"(worst {a['cost']['worst']:.4g}), {a['failed']} failed "
                f"[{time.perf_counter() - t0:.0f} s]")  # fmt: skip
    finally:
        if pool is not None:
            pool.shutdown()
    out["wall_s"] = time.perf_counter() - t0
    return out


def _summarise(runs: dict) -> dict:
    """Per condition and over all runs: mean, std and worst case of :data:`EVAL_METRICS`."""
    groups = dict(runs)
    groups["all"] = [r for v in runs.values() for r in v]
    summary = {}
    for g, rs in groups.items():
        ok = [r for r in rs if r["success"] and math.isfinite(r.get("cost", math.inf))]
        d = {"runs": len(rs), "failed": len(rs) - len(ok)}
        for k in EVAL_METRICS:
            v = np.array([r[k] for r in ok], dtype=float)
            worst = float(v.max()) if len(v) else math.nan
            if len(ok) < len(rs):
                worst = math.inf
            d[k] = {"mean": float(v.mean()) if len(v) else math.nan,
                    "std": float(v.std()) if len(v) else math.nan, "worst": worst}  # fmt: skip
        summary[g] = d
    return summary
