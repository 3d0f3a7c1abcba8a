"""The tuning page (``docs/studies/tuning.md``) from the JSON records of :mod:`uvms.studies.tuning`.

:func:`write_report` reads the search records (``tuning-pool.json``,
``tuning.json``, ``tuning-clean.json``) and the held-out evaluation
(``tuning-heldout.json``) from one folder and writes the Markdown page.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..framework import catalog
from ..io import atomic_write_text
from .tuning import DOF_ORDER, search_spaces

_ROW_KIND = {"dtde (paper gains)": "dtde", "dtde-tuned": "dtde"}
_METRIC_HEAD = {
    "cost": "cost J", "e_z_mm": "e_z mm", "e_psi_deg": "e_ψ °", "e_q_deg": "e_q °",
    "thrust_tv_N_per_s": "thrust TV N/s", "volts_tv_V_per_s": "drive TV V/s",
    "saturated_frac": "saturated",
}  # fmt: skip


def _g(x: float, d: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "∞"
    return f"{x:.{d}g}"


def _gain_rows(summary: dict, dofs=range(9), marks=True) -> list[str]:
    lines = []
    for kind, res in summary.items():
        ctrl = res["controller"]
        param_of = catalog.controller(kind).tuning.param_of  # search parameter -> gain key
        bound = res.get("on_bound") or _on_bound_from_theta(res)
        for key, val in ctrl.items():
            if not isinstance(val, list) or key == "controlled":
                continue
            cells = []
            for i in dofs:
                hit = [h for h in bound[i] if param_of.get(h.split()[0]) == key]
                cells.append(_g(val[i]) + (" (b)" if marks and hit else ""))
            lines.append(f"| {kind} | {key} | " + " | ".join(cells) + " |")
    return lines


def _on_bound_from_theta(res: dict, tol: float = 0.01) -> list[list[str]]:
    """:meth:`TuneResult.on_bound` recomputed from a JSON record's ``theta_best`` and bounds."""
    th = np.log10(np.asarray(res["theta_best"], dtype=float))
    lo, hi = (np.log10(np.asarray(b, dtype=float)) for b in res["bounds"])
    u = (th - lo) / (hi - lo)
    return [[f"{n} {'lower' if x <= tol else 'upper'}" for n, x in zip(res["parameters"], row,
             strict=True) if x <= tol or x >= 1 - tol] for row in u]  # fmt: skip


def _eval_table(ev: dict, group: str = "all") -> list[str]:
    cols = list(_METRIC_HEAD)
    lines = [
        "| controller | model | " + " | ".join(_METRIC_HEAD[c] for c in cols) + " | failed |",
        "|---|---|" + "---|" * len(cols) + "---|",
    ]
    for label, row in ev["rows"].items():
        sm = row["summary"][group]
        kind = _ROW_KIND.get(label, label)
        model = "plant model" if catalog.controller(kind).uses_model else "none"
        cells = []
        for c in cols:
            m = sm[c]
            d = 2 if c == "saturated_frac" else 3
            cells.append(f"{_g(m['mean'], d)} ± {_g(m['std'], 2)} ({_g(m['worst'], d)})")
        lines.append(
            f"| {label} | {model} | " + " | ".join(cells) + f" | {sm['failed']}/{sm['runs']} |"
        )
    return lines


def _verdict(ev: dict) -> list[str]:
    """Data-driven sentences: where the tuned DTDE ranks on each headline metric."""
    rows = {k: v["summary"]["all"] for k, v in ev["rows"].items()}
    if "dtde-tuned" not in rows:
        return []
    others = [k for k in rows if k not in ("dtde-tuned", "dtde (paper gains)")]
    if not others:  # nothing to rank against (an evaluation of the DTDE rows only)
        return []
    out = []
    for c, what in (("cost", "total cost J (tracking + smoothness)"),
                    ("cost_error", "tracking part of J"), ("cost_smooth", "smoothness part of J"),
                    ("e_z_mm", "depth error"), ("e_psi_deg", "heading error"),
                    ("e_q_deg", "joint error"), ("thrust_tv_N_per_s", "thrust total variation"),
                    ("volts_tv_V_per_s", "drive-voltage total variation")):  # fmt: skip
        mine = rows["dtde-tuned"][c]["mean"]
        order = sorted(others + ["dtde-tuned"], key=lambda k: rows[k][c]["mean"])
        rank = order.index("dtde-tuned") + 1
        best = next(k for k in order if k != "dtde-tuned")
        b = rows[best][c]["mean"]
        rel = f"{mine / b:.2g}× {best}'s {_g(b)}" if b > 0 else f"vs {best}'s {_g(b)}"
        out.append(f"- {what}: dtde-tuned {_g(mine)}, rank {rank} of {len(order)} ({rel})")
    return out


def write_report(
    path: Path | str, fig_dir: Path | str | None = None, *, records: dict | None = None
) -> Path:
    """Write the tuning page to ``path`` from the JSON records.

    The records (``tuning-pool.json``, ``tuning-heldout.json``, ``tuning-clean.json``,
    ``tuning.json``) are read from the folder ``fig_dir``, or given parsed in
    ``records`` (file name -> content or None); a missing one leaves its section out.
    """

    def load(name):
        if records is not None:
            return records.get(name)
        f = Path(fig_dir) / name if fig_dir is not None else None
        return json.loads(f.read_text()) if f is not None and f.is_file() else None

    pool, ev = load("tuning-pool.json"), load("tuning-heldout.json")
    clean, robust = load("tuning-clean.json"), load("tuning.json")
    L = [
        "# How every controller got its gains",
        "",
        "<!-- generated by `uvms tune` (uvms.studies.tuning_report.write_report); do not edit -->",
        "",
        "One procedure tunes every controller (`dtde`, `tdc`, `tde`, `pid`, `ctc`, `smc`);",
        "[`src/uvms/studies/tuning.py`](../../src/uvms/studies/tuning.py) implements it and its",
        "docstring is the reference. The README's headline comparison is the **pool set**",
        "below: gains tuned under the constraints the pool vehicle flies with, then evaluated on",
        "conditions the tuning never saw. The sets tuned on paper-sim's plant without",
        "actuator limits are kept at the end as **limit cases**.",
        "",
        "## The procedure (pool set)",
        "",
        "1. **Tuning scenario** `pool-tuning` (`uvms show pool-tuning --toml`): the pool",
        "   experiment's plant (5 N net buoyancy), actuators and sensors, T = 0.1 ms, but a",
        "   4 s motion of its own (0.1 m dive, −10° yaw, an arm move through other",
        "   postures, each in 3 s: about the pool experiment's speeds), no Eq. (25)",
        "   disturbance, noise seed 1000, nominal plant.",
        "2. **Constraints** (the same for every law): thrusters +30/−10 N through",
        "   u = B⁺τ and clipping, joint drives ±5 V (joint commands in volts), the",
        "   sign compensator and anti-windup of `pool-experiment`; depth 1 cm, compass",
        "   0.5°, encoders 0.03° (`uvms.sensing.sensors`), fresh readings every sample as",
        "   in `pool-experiment`, velocities from filtered differences (3 Hz z, 5 Hz ψ,",
        "   20 Hz joints). Only z, ψ, q1..q5 are measured and controlled.",
        "3. **Cost** per controlled DOF, one run, over t ≥ 0.25 s:",
        "   J_i = RMS(e_i)/a_i + RMS(τ_i(k) − τ_i(k−1)) / (r_i·T/0.1 s), with a_i the",
        "   sensor accuracy (1 cm, 0.5°, 0.03°), τ the *applied* force or torque",
        "   (after the actuator limits) and r_i the actuator's range on that DOF (Z 80 N,",
        "   N 59 N·m, q1..q4 29 N·m, q5 2.4 N·m): one sensor accuracy of error costs as",
        "   much as a command that sweeps the actuator's full range in 0.1 s. J = Σ_i J_i.",
        "4. **Search** per DOF, log-uniform in the bounds below (force-like parameters",
        "   normalised by m_i = M_ii(ζ_d(0)) per unit of command, only to place the box):",
        "   a scrambled-Sobol global stage shared by all DOFs, then 4 rounds of local",
        "   search (half-width 0.15 → 0.02 of the unit box) perturbing one inertial",
        "   coupling group at a time; the result is the best whole run.",
        "",
        "| controller | parameters per DOF (bounds) | map to gains |",
        "|---|---|---|",
    ]
    for kind, sp in search_spaces(pool=True).items():
        b = ", ".join(f"{n} ∈ [{lo:g}, {hi:g}]" for n, lo, hi in zip(sp.names, sp.lo, sp.hi,
                                                                  strict=True))  # fmt: skip
        L.append(f"| {kind} | {b} | {sp.doc} |")
    if pool:
        n = {k: v["evaluations"] for k, v in pool.items()}
        w = sum(v["wall_s"] for v in pool.values())
        L += ["", f"Candidates per controller: {', '.join(f'{k} {v}' for k, v in n.items())}; "
              f"wall time {w / 60:.0f} min for all six with 2 worker processes on a shared "
              "2-core machine.", "",
              "## The gains (pool set)", "",
              "Controller units: M̄' V·s/rad on the joints (N·s/m, N·m·s/rad on z, ψ), M̄ V·s²/rad "
              "(kg, kg·m²), PID in V per rad (N per m) and per s; ctc and smc in 1/s², 1/s, "
              "N / N·m. x and y are not controlled (their entries are unused and not shown). "
              "(b): the parameter behind this gain ended within 1 % of its search bound.", "",
              "| controller | gain | z | ψ | q1 | q2 | q3 | q4 | q5 |",
              "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        L += _gain_rows(pool, dofs=range(2, 9))
        bounds = [f"{k}: " + "; ".join(f"{DOF_ORDER[i]} {', '.join(h)}"
                                        for i, h in enumerate(v.get("on_bound", [])) if h)
                  for k, v in pool.items() if any(v.get("on_bound", []))]  # fmt: skip
        L += ["", "On a search bound: " + (" — ".join(bounds) if bounds else "none") + ". "
              "The tdc, tde, pid and ctc boxes were widened once (M̄/m from 1e-6 to 1e-8, κ "
              "from 1e-3 to 1e-5, ζ from 0.1 to 0.01) after a first search ended on those "
              "bounds, and searched again; pid's vehicle loops still end on κ's lower and β's "
              "upper bound (tiny proportional and derivative gains, an integral loop) and tdc's "
              "on the smallest M̄ (z) and largest ω (ψ), a ridge along which only M̄ω² "
              "matters; those are left as found and marked (b)."]  # fmt: skip
    if ev:
        cond = ev["conditions"]
        L += ["", "## Held-out evaluation", "",
              f"Every row runs on `{ev['scenario']}` (its own 20 s trajectory, never used in "
              "tuning; metrics over t ≥ 1 s) under three held-out conditions, the same draws "
              "for every row:", "",
              f"- **seeds**: nominal plant, noise seeds {cond['seeds'][0]['seed']}.."
              f"{cond['seeds'][-1]['seed']} ({len(cond['seeds'])} runs);",
              f"- **model**: Monte Carlo model error, {len(cond['model'])} runs: every entry of "
              "the vehicle's mass, added mass, linear and quadratic damping and the link masses "
              f"scaled by its own factor uniform in 1 ± {ev['model_error_range']:g} "
              f"(`np.random.default_rng({ev['seed']})`); the controllers keep the nominal "
              "model and gains;",
              f"- **eq25**: the Eq. (25) disturbance (ω = π/2 rad/s, onset 4 s, K_dis on z, ψ, "
              f"q1..q5 = {ev['eq25_gain'][2:]}; x, y are not controlled), {len(cond['eq25'])} "
              "seeds.", "",
              "Each cell: mean ± std over all "
              f"{sum(len(v) for v in cond.values())} held-out runs, (worst case). Cost J as in "
              "tuning (the cost of the pool experiment's trajectory); e_q is the RMS over the "
              "five joints; TV = Σ|Δ| per second, summed over the six thrusters or the five "
              "drives; saturated = share of samples with a thruster or drive at its limit.",
              ""]  # fmt: skip
        L += _eval_table(ev)
        for g, title in (("seeds", "other seeds"), ("model", "model error"),
                         ("eq25", "Eq. (25) disturbance")):  # fmt: skip
            L += ["", f"### {title} only", ""] + _eval_table(ev, g)
        L += ["", "## Where the tuned DTDE stands (held-out, all runs)", ""] + _verdict(ev)
        L += ["", "DTDE, TDC, TDE and PID use no plant model; CTC and SMC evaluate the nominal "
              "plant model every sample (and got the true model while tuning)."]  # fmt: skip
        cpu = sum(r.get("wall_s", 0.0) for row in ev["rows"].values()
                  for runs in row["runs"].values() for r in runs)  # fmt: skip
        L += ["", f"Evaluation: {cpu / 60:.0f} min of simulation loop in total (run in 2 "
              "worker processes)."]  # fmt: skip
    L += ["", "## Regenerate", "", "```bash",
          "uvms tune                    # pool set: tune, evaluate, write this page, all into",
          "                             # a run directory (--out, default runs/tune-TIMESTAMP)",
          "uvms tune --update-package   # the same, then copy the gain sets, the JSON records",
          "                             # and this page into the source checkout",
          "uvms tune --stage evaluate   # re-evaluate the shipped gains (rerun to resume)",
          "uvms tune --stage report     # only this page, from the JSON records",
          "uvms tune --set clean        # the limit-case sets (below)",
          "uvms tune --set robust",
          "```", "",
          "`uvms list --gains` lists the gain sets; `uvms compare pool-experiment "
          "--controllers dtde,dtde-tuned,tdc,tde,pid,ctc,smc` picks the pool set on a scenario "
          "with the pool actuators. The JSON files record every candidate (unit-box point, "
          "cost, per-DOF RMS error and control change), so any point can be re-run."]  # fmt: skip
    if clean or robust:
        L += ["", "## Limit cases: paper-sim's plant, unlimited actuators", "",
              "Tuned on the `tuning` scenario (paper-sim's plant, T = 1 ms, a faster 15 s "
              "motion, Eq. (25) amplitudes at another frequency and onset), with the same cost "
              "at T = 1 ms and the bounds in each law's `SPEC.tuning`. **Not** gains anyone "
              "could fly: the actuators there take any force, and the *clean* set (perfect "
              "sensing) ran to the top of its bounds (ctc ω = 1000 rad/s, smc Λ = 1000, PID K_p "
              "up to 2.4e8 N/m), the limit of sampled-data stability. The *robust* set adds a run "
              "with pool-accuracy noise on all nine DOFs. `uvms compare` uses them on "
              "scenarios without the pool actuators (clean without noise, robust with); the "
              "noise, model-error and sample-time studies use them.", "",
              "Units: M̄' kg/s (kg·m²/s); M̄ kg (kg·m²); K_P 1/s (dtde) or 1/s² (tdc, tde, "
              "ctc); K_D – (dtde) or 1/s; PID in N/m, N/(m·s), N·s/m; SMC Λ 1/s, K N·s/m, "
              "ρ N, c s/m. (b): on a search bound.", ""]  # fmt: skip
        for title, d in (("Robust (perfect sensing + 1× pool noise)", robust),
                         ("Clean (perfect sensing): the limit case", clean)):  # fmt: skip
            if d:
                L += [f"### {title}", "",
                      "| controller | gain | x | y | z | ψ | q1 | q2 | q3 | q4 | q5 |",
                      "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
                L += _gain_rows(d) + [""]
    path = Path(path)
    atomic_write_text(path, "\n".join(L).rstrip() + "\n")
    return path
