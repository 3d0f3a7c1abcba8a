"""Figures and the summary table of a sweep, chosen by its shape.

* every varied key: each metric against it, the median with a 5–95 % band
  across seeds and samples (and the other keys), one line per controller
  (``<metric>_vs_<key>.png`` panels in ``vs_<key>.png``); a key drawn at
  random is binned into quantiles;
* a grid of exactly two numeric keys: a heatmap of each metric's median
  (``heatmap_<metric>.png``);
* Monte Carlo (``[random]``): histograms of each metric
  (``hist_<metric>.png``).

Failed and invalid runs are left out of medians and counted in the titles.
"""

from __future__ import annotations

import difflib
import json
import math
from pathlib import Path

import numpy as np

from ...errors import ConfigError
from ...io import atomic_savefig
from .table import read_table

# Start-up time: matplotlib loads only when a figure is drawn.

__all__ = ["DEFAULT_METRICS", "summary_rows", "format_summary", "sweep_figures"]

#: Headline metrics when the sweep file names none: end effector, effort smoothness.
DEFAULT_METRICS = ("ee_rms_m", "ee_max_m", "effort_tv", "effort_rms")
_LABELS = {
    "ee_rms_m": "end-effector RMS error (m)",
    "ee_max_m": "end-effector max error (m)",
    "effort_tv": "control TV Σ|Δτ| (SI, all DOFs)",
    "effort_rms": "control effort RMS (SI)",
}


def _label(m: str) -> str:
    if m in _LABELS:
        return _LABELS[m]
    for stat, word in (("rms_", "RMS"), ("max_", "max")):
        if m.startswith(stat) and m[len(stat) :] in ("x", "y", "z"):
            return f"{word} error {m[len(stat) :]} (m)"
        if m.startswith(stat):
            return f"{word} error {m[len(stat) :]} (rad)"
    return m


def _load(out: Path):
    cols, _ = read_table(Path(out) / "results.parquet")
    meta = json.loads((Path(out) / "sweep.json").read_text(encoding="utf-8"))
    return cols, meta


def _metrics(cols: dict, meta: dict) -> list[str]:
    want = meta.get("metrics") or list(DEFAULT_METRICS)
    return [m for m in want if m in cols]


def _key_columns(cols: dict, key: str) -> tuple[str, str]:
    """(column, label) to plot a varied key against: the factor of a scale draw, else the value."""
    if f"{key}:scale" in cols:
        return f"{key}:scale", f"{key} (× base)"
    if key in cols:
        return key, key
    vec = sorted(c for c in cols if c.startswith(f"{key}["))
    return (vec[0], vec[0]) if vec else (None, key)


def _ok(cols) -> np.ndarray:
    return np.asarray(cols["status"]) == "complete"


def _groups(cols) -> list[tuple[str | None, np.ndarray]]:
    n = len(cols["run_id"])
    if "controller" not in cols:
        return [(None, np.ones(n, bool))]
    ctl = np.asarray(cols["controller"])
    order = list(dict.fromkeys(ctl.tolist()))
    return [(c, ctl == c) for c in order]


def _band(x: np.ndarray, y: np.ndarray, numeric: bool, bins: int | None):
    """(xs, median, p5, p95, n) of y grouped by x (or by quantile bins of x)."""
    if bins:
        edges = np.unique(np.quantile(x, np.linspace(0, 1, bins + 1)))
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
        xs = [0.5 * (edges[i] + edges[i + 1]) for i in range(len(edges) - 1)]
        groups = [y[idx == i] for i in range(len(edges) - 1)]
    else:
        keys = sorted(set(x.tolist())) if numeric else list(dict.fromkeys(x.tolist()))
        xs = keys
        groups = [y[x == k] for k in keys]
    med, lo, hi, cnt = [], [], [], []
    for g in groups:
        g = g[np.isfinite(g)]
        cnt.append(len(g))
        if len(g):
            med.append(np.median(g))
            lo.append(np.percentile(g, 5))
            hi.append(np.percentile(g, 95))
        else:
            med.append(math.nan)
            lo.append(math.nan)
            hi.append(math.nan)
    return np.array(xs), np.array(med), np.array(lo), np.array(hi), np.array(cnt)


def _logy(ax, y) -> None:
    y = y[np.isfinite(y)]
    if len(y) and (y > 0).all() and y.max() / max(y.min(), 1e-300) > 30:
        ax.set_yscale("log")


def _is_num(a) -> bool:
    return np.asarray(a).dtype.kind in "fiu"


def sweep_figures(out: str | Path) -> list[Path]:
    """Write the figures of the sweep in ``out`` (from its results.parquet); returns the paths."""
    from matplotlib.figure import Figure

    out = Path(out)
    cols, meta = _load(out)
    metrics = _metrics(cols, meta)
    ok = _ok(cols)
    n_bad = int((~ok).sum())
    keys = [k for k in meta.get("grid", []) + meta.get("random", [])]
    random_keys = set(meta.get("random", []))
    paths: list[Path] = []
    bad = f"; {n_bad} of {len(ok)} runs failed/invalid, left out" if n_bad else ""
    for key in keys:
        col, label = _key_columns(cols, key)
        if col is None:
            continue
        x = np.asarray(cols[col])
        numeric = _is_num(x)
        ncols = min(2, len(metrics))
        nrows = math.ceil(len(metrics) / max(ncols, 1))
        fig = Figure(figsize=(6 * ncols, 3.8 * nrows), layout="constrained")
        axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
        for ax, m in zip(axes, metrics, strict=False):
            y_all = np.asarray(cols[m], dtype=float)
            for name, sel in _groups(cols):
                s = sel & ok
                if not s.any():
                    continue
                bins = 8 if key in random_keys else None
                xs, med, lo, hi, _ = _band(x[s], y_all[s], numeric, bins)
                xp = xs if numeric else np.arange(len(xs))
                (line,) = ax.plot(xp, med, marker="o", ms=3, label=name or "median")
                ax.fill_between(xp, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
                if key in random_keys:
                    ax.plot(x[s], y_all[s], ".", ms=2, alpha=0.3, color=line.get_color())
                if not numeric:
                    ax.set_xticks(xp, [str(v) for v in xs], rotation=30, ha="right")
            if numeric and x[np.isfinite(x.astype(float))].size:
                xv = x.astype(float)
                xv = xv[np.isfinite(xv) & (xv > 0)]
                if xv.size and xv.max() / xv.min() > 30:
                    ax.set_xscale("log")
            _logy(ax, y_all[ok])
            ax.set_xlabel(label)
            ax.set_ylabel(_label(m), fontsize=9)
            ax.grid(alpha=0.3, which="both")
        for ax in axes[len(metrics) :]:
            ax.set_visible(False)
        if axes[0].get_legend_handles_labels()[0]:
            axes[0].legend(fontsize=7)
        fig.suptitle(f"{meta.get('scenario')}: metrics vs {key} (median, 5–95 % band){bad}",
                     fontsize=10)  # fmt: skip
        path = out / f"vs_{_slug(key)}.png"
        atomic_savefig(fig, path, dpi=100)
        paths.append(path)
    grid = meta.get("grid", [])
    if len(grid) == 2:
        paths += _heatmaps(out, cols, meta, metrics, grid, ok, bad)
    if random_keys:
        paths += _histograms(out, cols, meta, metrics, ok, bad)
    return paths


def _slug(s: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in s).strip("_")


def _heatmaps(out, cols, meta, metrics, grid, ok, bad) -> list[Path]:
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    (ca, la), (cb, lb) = (_key_columns(cols, k) for k in grid)
    if ca is None or cb is None:
        return []
    xa, xb = np.asarray(cols[ca]), np.asarray(cols[cb])
    va = list(dict.fromkeys(sorted(xa.tolist()) if _is_num(xa) else xa.tolist()))
    vb = list(dict.fromkeys(sorted(xb.tolist()) if _is_num(xb) else xb.tolist()))
    groups = _groups(cols)
    paths = []
    for m in metrics:
        y = np.asarray(cols[m], dtype=float)
        fig = Figure(figsize=(5.5 * len(groups), 4.5), layout="constrained")
        axes = np.atleast_1d(fig.subplots(1, len(groups), squeeze=False)).ravel()
        for ax, (name, sel) in zip(axes, groups, strict=True):
            z = np.full((len(vb), len(va)), np.nan)
            for i, a in enumerate(va):
                for j, b in enumerate(vb):
                    s = sel & ok & (xa == a) & (xb == b)
                    if s.any():
                        z[j, i] = np.median(y[s])
            fin = z[np.isfinite(z)]
            norm = None
            if fin.size and (fin > 0).all() and fin.max() / fin.min() > 30:
                norm = LogNorm(fin.min(), fin.max())
            im = ax.imshow(z, origin="lower", aspect="auto", norm=norm, cmap="viridis")
            for i in range(len(va)):
                for j in range(len(vb)):
                    txt = "✗" if not np.isfinite(z[j, i]) else f"{z[j, i]:.3g}"
                    ax.text(i, j, txt, ha="center", va="center", fontsize=7, color="w")
            ax.set_xticks(range(len(va)), [f"{v:g}" if _is_num(xa) else v for v in va],
                          rotation=30)  # fmt: skip
            ax.set_yticks(range(len(vb)), [f"{v:g}" if _is_num(xb) else v for v in vb])
            ax.set_xlabel(la)
            ax.set_ylabel(lb)
            ax.set_title(name or m, fontsize=9)
            fig.colorbar(im, ax=ax, label=_label(m))
        fig.suptitle(f"{meta.get('scenario')}: median {m}\n(✗ = no successful run{bad})",
                     fontsize=9)  # fmt: skip
        path = out / f"heatmap_{_slug(m)}.png"
        atomic_savefig(fig, path, dpi=100)
        paths.append(path)
    return paths


def _histograms(out, cols, meta, metrics, ok, bad) -> list[Path]:
    from matplotlib.figure import Figure

    paths = []
    groups = _groups(cols)
    for m in metrics:
        y = np.asarray(cols[m], dtype=float)
        fig = Figure(figsize=(7, 4.2), layout="constrained")
        ax = fig.add_subplot()
        fin = y[ok & np.isfinite(y)]
        if not fin.size:
            continue
        logx = (fin > 0).all() and fin.max() / fin.min() > 30
        edges = (np.geomspace(fin.min(), fin.max(), 31) if logx
                 else np.linspace(fin.min(), fin.max(), 31))  # fmt: skip
        for name, sel in groups:
            s = sel & ok & np.isfinite(y)
            nf = int((sel & ~ok).sum())
            lab = (name or m) + (f" ({nf} failed)" if nf else "")
            ax.hist(y[s], bins=edges, histtype="step", lw=1.4, label=lab)
        if logx:
            ax.set_xscale("log")
        ax.set_xlabel(_label(m))
        ax.set_ylabel("runs")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_title(f"{meta.get('scenario')}: Monte Carlo, {m}{bad}", fontsize=10)
        path = out / f"hist_{_slug(m)}.png"
        atomic_savefig(fig, path, dpi=100)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------- summary


def summary_rows(out: str | Path, metrics: list[str] | None = None) -> tuple[list[str], list[list]]:
    """(header, rows): per controller and grid point, runs, failures and metric statistics.

    Each metric cell is ``median [p5, p95]`` over the successful seeds and
    samples; a Monte Carlo sweep adds ``mean ± std`` and the worst case (max).
    """
    cols, meta = _load(Path(out))
    if metrics:
        for m in metrics:
            if m not in cols:
                close = difflib.get_close_matches(m, list(cols), n=3)
                hint = f"; did you mean {', '.join(close)}?" if close else ""
                raise ConfigError(f"no column {m!r} in {out}/results.parquet{hint}")
    metrics = metrics or _metrics(cols, meta)
    ok = _ok(cols)
    grid = meta.get("grid", [])
    gcols = [_key_columns(cols, k)[0] for k in grid]
    gcols = [c for c in gcols if c is not None]
    lead = (["controller"] if "controller" in cols else []) + gcols
    n = len(cols["run_id"])
    keys = [tuple(np.asarray(cols[c])[i].item() if hasattr(np.asarray(cols[c])[i], "item")
                  else cols[c][i] for c in lead) for i in range(n)]  # fmt: skip
    order = list(dict.fromkeys(keys))
    mc = bool(meta.get("random"))
    header = lead + ["runs", "not ok"]
    for m in metrics:
        header += [f"{m} median [p5, p95]"] + ([f"{m} mean ± std", f"{m} worst"] if mc else [])
    rows = []
    karr = np.empty(n, dtype=object)
    karr[:] = keys
    for k in order:
        sel = np.array([kk == k for kk in keys])
        s = sel & ok
        row = list(k) + [int(sel.sum()), int((sel & ~ok).sum())]
        for m in metrics:
            y = np.asarray(cols[m], dtype=float)[s]
            y = y[np.isfinite(y)]
            if not y.size:
                row += ["—"] + (["—", "—"] if mc else [])
                continue
            row.append(f"{np.median(y):.3g} [{np.percentile(y, 5):.3g}, "
                       f"{np.percentile(y, 95):.3g}]")  # fmt: skip
            if mc:
                row += [f"{y.mean():.3g} ± {y.std():.2g}", f"{y.max():.3g}"]
        rows.append(row)
    return header, rows


def format_summary(out: str | Path, metrics: list[str] | None = None, markdown=False) -> str:
    """The summary table as text (aligned columns) or Markdown."""
    header, rows = summary_rows(out, metrics)
    cells = [[_cell(c) for c in r] for r in rows]
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in cells]
        return "\n".join(lines)
    w = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h)
         for i, h in enumerate(header)]  # fmt: skip
    lines = ["  ".join(h.ljust(w[i]) for i, h in enumerate(header))]
    lines += ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)) for r in cells]
    cols, _ = read_table(Path(out) / "results.parquet")
    status = np.asarray(cols["status"])
    bad = [(cols["run_id"][i], status[i], cols["message"][i]) for i in range(len(status))
           if status[i] != "complete"]  # fmt: skip
    counts = {s: int((status == s).sum()) for s in dict.fromkeys(status.tolist())}
    lines.append("")
    lines.append("runs: " + ", ".join(f"{v} {k}" for k, v in counts.items()))
    for rid, st, msg in bad[:10]:
        lines.append(f"  {rid} {st}: {msg}")
    if len(bad) > 10:
        lines.append(f"  ... and {len(bad) - 10} more (see the status and message columns)")
    return "\n".join(lines)


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)
