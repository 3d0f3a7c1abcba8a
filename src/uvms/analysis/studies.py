"""The baseline studies of ``docs/studies/``: measurement noise, model error, sample time.

Each study runs :func:`uvms.analysis.compare.run_comparison` on ``paper-sim``
and writes ``<study>.json`` (every number), ``<study>.md`` (the tables used
in the write-up) and its figures into ``--out``::

    python -m uvms.analysis.studies noise --out docs/studies/figures        # ~5 min
    python -m uvms.analysis.studies model-error --out docs/studies/figures  # ~2 min
    python -m uvms.analysis.studies sample-time --out docs/studies/figures  # ~4 min
    python -m uvms.analysis.studies all --out docs/studies/figures

Controllers carry the gains of :mod:`uvms.tuning` (``tuned-<kind>``) except
``dtde``, which has the paper's Section IV gains.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from .compare import ControllerEntry, comparison_dict, run_comparison

NOISE_SCALES = (0.0, 0.25, 0.5, 1.0, 2.0, 3.0, 4.0)
NOISE_CONTROLLERS = ("dtde", "dtde-tuned-robust", "tdc-robust", "tde-robust", "pid-robust",
                     "ctc-robust")  # fmt: skip
SAMPLE_TIMES = (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2)
VEHICLE, ARM = slice(0, 4), slice(4, 9)


def _clean_rows(comp) -> list[dict]:
    return comparison_dict(comp)["results"]


def _fmt(v, scale=1.0, digits=3) -> str:
    if v is None or not np.isfinite(v):
        return "—"
    return f"{v * scale:.{digits}g}"


def _status(row) -> str:
    return "" if row["success"] else f" ✗ ({row['message']})"


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- noise


def _paper_dtde_q5(mbar_q5: float) -> ControllerEntry:
    from ..scenarios.loader import load_scenario

    cfg = load_scenario("paper-sim").controller
    mp = list(cfg.Mbar_prime)
    mp[8] = mbar_q5
    label = f"dtde (paper, q5 M̄'={mbar_q5:g})"
    return ControllerEntry(label, cfg.model_copy(update={"Mbar_prime": mp}), "paper-sim")


#: Velocity filters the paper's Section IV gains need (vehicle, joints), Hz: see noise.py.
FAST_CUTOFFS = (50.0, 500.0)


def noise_study(out: Path, *, seeds: int = 3, scales=NOISE_SCALES, controllers=None,
                velocity_cutoff_hz=None, name: str = "noise") -> dict:  # fmt: skip
    """Sensor noise from 0 to 4× the pool accuracy, velocities from the noisy positions.

    ``velocity_cutoff_hz`` None: the pool module's filters (1 Hz vehicle, 5 Hz
    joints); ``name = "noise_fast"`` runs the 50 / 500 Hz filters the paper's
    gains need, with the paper's q5 gain also lowered to 0.01 (else q5 diverges).
    """
    if controllers is None:
        controllers = list(NOISE_CONTROLLERS)
        if velocity_cutoff_hz is not None:
            controllers = ["dtde", _paper_dtde_q5(0.01), "dtde-tuned-robust", "tdc-robust",
                           "tde-robust", "dtde-tuned-clean", "tdc-clean", "tde-clean"]  # fmt: skip
    labels = [c if isinstance(c, str) else c.label for c in controllers]
    data = {"scenario": "paper-sim", "seeds": seeds, "scales": list(scales),
            "controllers": labels, "by_scale": [], "perfect": None,
            "velocity_cutoff_hz": velocity_cutoff_hz}  # fmt: skip
    t0 = time.perf_counter()
    comp = run_comparison("paper-sim", list(controllers))
    data["perfect"] = _clean_rows(comp)
    for s in scales:
        comp = run_comparison("paper-sim", list(controllers), seeds=seeds, noise=s,
                              velocity_cutoff_hz=velocity_cutoff_hz)  # fmt: skip
        data["by_scale"].append(_clean_rows(comp))
        data["velocity_cutoff_hz"] = comp.velocity_cutoff_hz
        _say(f"{name} {s:g}x done ({time.perf_counter() - t0:.0f} s)")
    data["wall_s"] = time.perf_counter() - t0
    _noise_figure(data, out / f"{name}.png")
    (out / f"{name}.md").write_text(_noise_md(data), encoding="utf-8")
    return data


def _series(data, label, fn):
    ys = []
    for rows in data["by_scale"]:
        r = next(r for r in rows if r["controller"] == label)
        ys.append(fn(r) if r["success"] else math.nan)
    return np.array(ys, dtype=float)


def _tv(r, part):
    return float(np.sum(r["effort_tv_dof"][part]))


def _noise_figure(data, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 8), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    x = np.array(data["scales"])
    panels = (
        ("end-effector RMS error (mm)", lambda r: r["ee_rms_m"] * 1e3),
        ("ψ RMS error (deg)", lambda r: math.degrees(r["rms"][3])),
        ("vehicle control TV Σ|Δτ| (N, N·m)", lambda r: _tv(r, VEHICLE)),
        ("arm control TV Σ|Δτ| (N·m)", lambda r: _tv(r, ARM)),
    )
    for ax, (title, fn) in zip(axes, panels, strict=True):
        for label in data["controllers"]:
            y = _series(data, label, fn)
            ok = np.isfinite(y)
            name = label if ok.any() else f"{label} (diverged at every scale)"
            ax.semilogy(x[ok], y[ok], marker="o", lw=1.2, label=name)
        ax.set_xlabel("sensor noise (× pool accuracy)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    cut = data.get("velocity_cutoff_hz") or []
    vf = f", velocity filters {cut[0]:g} Hz vehicle / {cut[-1]:g} Hz joints" if cut else ""
    fig.suptitle(
        f"paper-sim under pool-sensor noise on all DOFs{vf} (mean of {data['seeds']} seeds)"
    )
    fig.savefig(path, dpi=110)


def _noise_md(data) -> str:
    labels = data["controllers"]
    lines = ["| noise | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    rows = [("perfect", data["perfect"])] + [
        (f"{s:g}×", r) for s, r in zip(data["scales"], data["by_scale"], strict=True)
    ]

    def cell(r, fn):
        return fn(r) if r["success"] else "diverged"

    lines.insert(0, "End-effector RMS error, mm (t ≥ 4 s):\n")
    for name, rs in rows:
        by = {r["controller"]: r for r in rs}
        lines.append(f"| {name} | " + " | ".join(
            cell(by[c], lambda r: _fmt(r["ee_rms_m"], 1e3)) for c in labels) + " |")  # fmt: skip
    lines += ["", "Control total variation, vehicle Σ|Δτ| (N, N·m) / arm Σ|Δτ| (N·m):", "",
              "| noise | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]  # fmt: skip
    for name, rs in rows:
        by = {r["controller"]: r for r in rs}
        lines.append(f"| {name} | " + " | ".join(
            cell(by[c], lambda r: f"{_fmt(_tv(r, VEHICLE))} / {_fmt(_tv(r, ARM))}")
            for c in labels) + " |")  # fmt: skip
    fails = {r["controller"]: r["message"] for rs in data["by_scale"] for r in rs
             if not r["success"]}  # fmt: skip
    if fails:
        lines += ["", "Diverged: " + "; ".join(f"{k}: {v}" for k, v in fails.items())]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- model error


def _ctc_entry(kind: str, label: str, files: str = "-clean", **factors) -> ControllerEntry:
    from ..scenarios.loader import load_scenario
    from ..scenarios.schema import controller_kinds

    table = load_scenario(f"tuned-{kind}{files}").controller.model_dump()
    me = dict(added_mass=1.0, damping=1.0, link_mass=1.0)
    me.update(factors)
    table["model_error"] = me
    cfg = controller_kinds()[kind][0].model_validate(table)
    return ControllerEntry(label, cfg, f"tuned-{kind}{files}, model factors {me}")


def _model_entries(files: str) -> list:
    entries = ["dtde", f"dtde-tuned{files or '-robust'}", f"tdc{files or '-robust'}"]
    for f in (0.7, 0.85, 1.0, 1.15, 1.3):
        pct = round((f - 1) * 100)
        entries.append(_ctc_entry("ctc", f"ctc {pct:+d}%" if pct else "ctc exact", files,
                                  added_mass=f, damping=f, link_mass=f))  # fmt: skip
    for key in ("added_mass", "damping", "link_mass"):
        for f in (0.7, 1.3):
            label = f"ctc {key} {round((f - 1) * 100):+d}%"
            entries.append(_ctc_entry("ctc", label, files, **{key: f}))
    for f in (0.7, 1.0, 1.3):
        pct = round((f - 1) * 100)
        entries.append(_ctc_entry("smc", f"smc {pct:+d}%" if pct else "smc exact", files,
                                  added_mass=f, damping=f, link_mass=f))  # fmt: skip
    return entries


def model_error_study(out: Path, *, seeds: int = 3) -> dict:
    """ctc (and smc) at 0, ±15 %, ±30 % model error beside dtde and tdc, perfect and noisy.

    With perfect sensing every tuned row has its clean gains, under 1× noise its
    robust gains (:func:`uvms.analysis.compare.resolve_controllers`).
    """
    t0 = time.perf_counter()
    data = {"scenario": "paper-sim", "seeds": seeds}
    data["perfect"] = _clean_rows(run_comparison("paper-sim", _model_entries("-clean")))
    _say(f"model error, perfect sensing done ({time.perf_counter() - t0:.0f} s)")
    data["noise_1x"] = _clean_rows(
        run_comparison("paper-sim", _model_entries(""), seeds=seeds, noise=1.0)
    )
    data["wall_s"] = time.perf_counter() - t0
    _model_figure(data, out / "model_error.png")
    (out / "model_error.md").write_text(_model_md(data), encoding="utf-8")
    return data


def _model_figure(data, path: Path) -> None:
    from matplotlib.figure import Figure

    labels = [r["controller"].removesuffix("-clean") for r in data["perfect"]]
    fig = Figure(figsize=(13, 7), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    x = np.arange(len(labels))
    for k, (key, title) in enumerate((("perfect", "perfect sensing"), ("noise_1x", "1× noise"))):
        rows = data[key]
        ee = [r["ee_rms_m"] * 1e3 if r["success"] else np.nan for r in rows]
        tv = [r["effort_tv"] if r["success"] else np.nan for r in rows]
        axes[0].bar(x + (k - 0.5) * 0.4, ee, 0.4, label=title)
        axes[1].bar(x + (k - 0.5) * 0.4, tv, 0.4, label=title)
    axes[0].set_yscale("log")
    axes[1].set_yscale("log")
    axes[0].set_ylabel("end-effector RMS error (mm)")
    axes[1].set_ylabel("control TV Σ|Δτ| (SI, all DOFs)")
    axes[1].set_xticks(x, labels, rotation=40, ha="right", fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3, axis="y", which="both")
        ax.legend(fontsize=8)
    fig.suptitle("paper-sim: model-based control under model error, beside the model-free laws")
    fig.savefig(path, dpi=110)


def _model_md(data) -> str:
    lines = ["| controller | e_p RMS (mm), perfect | e_p max (mm), perfect | TV, perfect | "
             "e_p RMS (mm), 1× noise | TV, 1× noise |", "|---|---|---|---|---|---|"]  # fmt: skip
    for rp, rn in zip(data["perfect"], data["noise_1x"], strict=True):
        rp = {**rp, "controller": rp["controller"].removesuffix("-clean")}

        def c(r, key, sc=1.0):
            return _fmt(r[key], sc) if r["success"] else "diverged"

        lines.append(
            f"| {rp['controller']} | {c(rp, 'ee_rms_m', 1e3)} | {c(rp, 'ee_max_m', 1e3)} | "
            f"{c(rp, 'effort_tv')} | {c(rn, 'ee_rms_m', 1e3)} | {c(rn, 'effort_tv')} |"
        )
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- sample time


def _dtde_entry(label: str, table: dict, T: float, scale_mbar: float) -> ControllerEntry:
    from ..scenarios.schema import controller_kinds

    t = dict(table)
    t["T"] = T
    t["Mbar_prime"] = (np.asarray(t["Mbar_prime"], dtype=float) * scale_mbar).tolist()
    return ControllerEntry(label, controller_kinds()["dtde"][0].model_validate(t), "")


def _predicted_rho(law: str, table: dict, T: float, m: np.ndarray, d: np.ndarray):
    """max over DOFs of ρ(A_cl) of the 1-DOF linear loop (uvms.analysis.stability)."""
    from .stability import spectral_radius

    rho = []
    for i in range(9):
        kw = dict(K_P=table["K_P"][i], K_D=table["K_D"][i], T=T)
        if law == "dtde":
            kw["Mbar_prime"] = table["Mbar_prime"][i]
        else:
            kw["Mbar"] = table["Mbar"][i]
        if law == "tde":
            kw["f_c"] = table["accel_cutoff_hz"][i]
        rho.append(spectral_radius(law, m[i], d[i], **kw))
    rho = np.array(rho)
    return float(rho.max()), int(np.argmax(rho))


def coupled_eq22_radius(plant, reference, mbar: np.ndarray, n: int = 41) -> float:
    """max over the reference of ρ(I − M(ζ_d)⁻¹ M̄): Eq. (20)–(22) without Assumption 1.

    Eq. (22) is the per-DOF form of |eig(I − M⁻¹M̄)| < 1 for a diagonal M; the
    arm's M is far from diagonal, so the coupled radius can exceed 1 while
    every 0 < M̄_ii < 2M_ii holds.
    """
    zs = reference.sample(np.linspace(0.0, 20.0, n))[:, 0]
    out = 0.0
    for z in zs:
        M = plant.mass_matrix(z)
        mu = np.eye(9) - np.linalg.solve(M, np.diag(mbar))
        out = max(out, float(np.max(np.abs(np.linalg.eigvals(mu)))))
    return out


def sample_time_study(out: Path, *, Ts=SAMPLE_TIMES) -> dict:
    """Each TDE variant (and pid, ctc for reference) from T = 0.1 ms to 10 ms, perfect sensing.

    The tuned rows have their clean gains (tuned at T = 1 ms, perfect sensing),
    held fixed as T changes (they are continuous-time gains); the paper's DTDE
    runs with M̄' as printed, with M̄ = T·M̄' held, and with its PI-equivalent
    gains M̄'(1 + K_D)/T, M̄'K_P/T held.
    """
    from ..scenarios.loader import build, load_scenario

    paper = load_scenario("paper-sim").controller.model_dump()
    tuned = {k: load_scenario(f"tuned-{k}-clean").controller.model_dump()
             for k in ("dtde", "tdc", "tde")}  # fmt: skip
    base = build(load_scenario("paper-sim"))
    m = base.plant.diagonal_inertia(base.reference.sample([0.0])[0, 0])
    p = base.plant.params
    d = np.concatenate([p.vehicle.linear_damping, p.arm.joint_damping])
    names = base.plant.dof_names
    T0 = paper["T"]
    data = {"scenario": "paper-sim", "Ts": list(Ts), "by_T": [], "predicted": []}
    t0 = time.perf_counter()
    for T in Ts:
        entries = [
            _dtde_entry("dtde (M̄' as printed)", paper, T, 1.0),
            _dtde_entry("dtde (M̄ held)", paper, T, T0 / T),
            _dtde_entry("dtde (PI gains held)", paper, T, T / T0),
            _dtde_entry("dtde-tuned-clean", tuned["dtde"], T, 1.0),
            "tdc-clean", "tde-clean", "pid-clean", "ctc-clean",
        ]  # fmt: skip
        comp = run_comparison("paper-sim", entries, overrides=[f"controller.T={T}"])
        data["by_T"].append(_clean_rows(comp))
        pred = {}
        for label, law, table, sc in (
            ("dtde (M̄' as printed)", "dtde", paper, 1.0),
            ("dtde (M̄ held)", "dtde", paper, T0 / T),
            ("dtde (PI gains held)", "dtde", paper, T / T0),
            ("dtde-tuned-clean", "dtde", tuned["dtde"], 1.0),
            ("tdc-clean", "tdc", tuned["tdc"], 1.0),
            ("tde-clean", "tde", tuned["tde"], 1.0),
        ):
            t = dict(table)
            if law == "dtde":
                t["Mbar_prime"] = (np.asarray(t["Mbar_prime"]) * sc).tolist()
            rho, i = _predicted_rho(law, t, T, m, d)
            mbar = np.asarray(t["Mbar_prime"]) * T if law == "dtde" else np.asarray(t["Mbar"])
            pred[label] = {
                "rho_max": rho,
                "dof": names[i],
                "coupled_eq22": coupled_eq22_radius(base.plant, base.reference, mbar),
            }
        data["predicted"].append(pred)
        _say(f"T = {T * 1e3:g} ms done ({time.perf_counter() - t0:.0f} s)")
    data["wall_s"] = time.perf_counter() - t0
    _sample_figure(data, out / "sample_time.png")
    (out / "sample_time.md").write_text(_sample_md(data), encoding="utf-8")
    return data


def _sample_figure(data, path: Path) -> None:
    from matplotlib.figure import Figure

    Ts = np.array(data["Ts"]) * 1e3
    labels = [r["controller"] for r in data["by_T"][0]]
    fig = Figure(figsize=(12, 5), layout="constrained")
    ax, ax2 = fig.subplots(1, 2)
    for label in labels:
        y = []
        for rows in data["by_T"]:
            r = next(r for r in rows if r["controller"] == label)
            y.append(r["ee_rms_m"] * 1e3 if r["success"] else np.nan)
        y = np.array(y)
        (line,) = ax.loglog(Ts, y, marker="o", label=label)
        bad = ~np.isfinite(y)
        if bad.any():
            top = np.nanmax(y) if np.isfinite(y).any() else 1.0
            ax.plot(Ts[bad], np.full(bad.sum(), top * 3), "x", color=line.get_color(), ms=9)
    ax.set_xlabel("sample time T (ms)")
    ax.set_ylabel("end-effector RMS error (mm); × = diverged")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("simulated (paper-sim, perfect sensing)", fontsize=10)
    for label in data["predicted"][0]:
        ax2.semilogx(Ts, [p[label]["rho_max"] for p in data["predicted"]], marker="o", label=label)
    ax2.axhline(1.0, color="k", lw=1)
    ax2.set_xlabel("sample time T (ms)")
    ax2.set_ylabel("max over DOFs of ρ(A_cl), 1-DOF linear loop")
    ax2.set_ylim(0.9, 1.1)
    ax2.grid(alpha=0.3, which="both")
    ax2.legend(fontsize=7)
    ax2.set_title("predicted (uvms.analysis.stability, diagonal m, linear d)", fontsize=10)
    fig.savefig(path, dpi=110)


def _sample_md(data) -> str:
    labels = [r["controller"] for r in data["by_T"][0]]
    lines = ["End-effector RMS error, mm (t ≥ 4 s); ✗ = diverged. In brackets: the largest "
             "spectral radius of the nine 1-DOF linear loops and its DOF (> 1: unstable), and "
             "the coupled estimator radius max ρ(I − M⁻¹M̄) (> 1: Eq. (20) grows):", "",
             "| T (ms) | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]  # fmt: skip
    for T, rows, pred in zip(data["Ts"], data["by_T"], data["predicted"], strict=True):
        cells = []
        for label in labels:
            r = next(r for r in rows if r["controller"] == label)
            c = _fmt(r["ee_rms_m"], 1e3) if r["success"] else "✗"
            if label in pred:
                rho = pred[label]["rho_max"]
                rs = f"{rho:.6f}" if rho < 1.1 else f"{rho:.3g}"
                c += f" [{rs} {pred[label]['dof']}; {pred[label]['coupled_eq22']:.3g}]"
            cells.append(c)
        lines.append(f"| {T * 1e3:g} | " + " | ".join(cells) + " |")
    fails = [f"T = {T * 1e3:g} ms {r['controller']}: {r['message']}"
             for T, rows in zip(data["Ts"], data["by_T"], strict=True) for r in rows
             if not r["success"]]  # fmt: skip
    if fails:
        lines += ["", "Divergence messages:", ""] + [f"- {f}" for f in fails]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- CLI


def noise_fast_study(out: Path, *, seeds: int = 3) -> dict:
    """The noise sweep with the fast velocity filters the paper's gains need."""
    return noise_study(out, seeds=seeds, velocity_cutoff_hz=FAST_CUTOFFS, name="noise_fast")


STUDIES = {"noise": noise_study, "noise-fast": noise_fast_study,
           "model-error": model_error_study, "sample-time": sample_time_study}  # fmt: skip


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m uvms.analysis.studies",
                                description=__doc__.split("\n\n")[0])  # fmt: skip
    p.add_argument("study", choices=[*STUDIES, "all"])
    p.add_argument("--out", default="docs/studies/figures")
    p.add_argument("--seeds", type=int, default=3, help="noise seeds (noise, model-error)")
    args = p.parse_args(argv)
    from ..io import atomic_write_json

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in STUDIES if args.study == "all" else [args.study]:
        kw = {} if name == "sample-time" else {"seeds": args.seeds}
        data = STUDIES[name](out, **kw)
        atomic_write_json(out / f"{name.replace('-', '_')}.json", data)
        print((out / f"{name.replace('-', '_')}.md").read_text())
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
