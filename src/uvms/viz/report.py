"""``uvms report``: one self-contained HTML file for a run (or a sweep) directory.

Plotly draws everything: its pip wheel ships plotly.js, which is inlined
once, so the file opens with no network; the same library gives the
zoom/pan/legend-toggle time series and the WebGL 3-D view with frames, a
time slider and play/pause, without hand-written JavaScript (three.js would
need a renderer, controls and a player written here).

The 3-D view uses the shapes of :mod:`uvms.viz.geometry` (the plant's own
kinematics), like ``uvms animate``.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .geometry import box_mesh, cylinder_mesh, drawing_geometry, pose
from .rundata import RunData, RunDirError, frame_indices, load_run

_DEG = 180.0 / np.pi
#: Names of the vehicle's DOFs (4- or 6-DOF vehicles); every other DOF is an arm joint.
_VEHICLE_ANGLES = ("phi", "theta", "psi")
_VEHICLE_DOFS = ("x", "y", "z", *_VEHICLE_ANGLES)
_PLOT_CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": True}
_COLORS = [
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;
max-width:1200px;padding:0 1.2em 3em;color:#222}
h1{font-size:1.5em;margin:.8em 0 .2em}
h2{font-size:1.2em;border-bottom:1px solid #ddd;margin-top:1.6em}
table{border-collapse:collapse;font-size:.88em;margin:.5em 0}
td,th{border:1px solid #ccc;padding:2px 7px;text-align:right}
th{background:#f3f3f3} td.l,th.l{text-align:left}
pre{background:#f7f7f7;padding:.6em;overflow:auto;max-height:30em;font-size:.8em}
.note{color:#555;font-size:.9em} .bad{color:#b00} .flex{display:flex;gap:2em;flex-wrap:wrap}
.plot{width:100%;height:480px} #view3d{width:100%;height:640px}
"""


# Plotly rejects the promise of an animation that pause or the slider interrupts, with no
# reason; that is the player working, not an error, so it should not reach the console.
_QUIET_INTERRUPTS = (
    'window.addEventListener("unhandledrejection", function (e) {'
    " if (e.reason === undefined) { e.preventDefault(); } });"
)


def _escaped(v):
    """``v`` with HTML special characters escaped (strings, and tuples/lists of them)."""
    if isinstance(v, str):
        return html.escape(v, quote=False)
    if isinstance(v, list | tuple) and v and all(isinstance(x, str) for x in v):
        return [html.escape(x, quote=False) for x in v]
    return v


def escape_labels(fig):
    """Escape every label Plotly renders as (its subset of) HTML: trace names (legend and
    hover), hover text, titles, axis titles and annotations, in the figure and its frames.
    A DOF, thruster or key name like ``<a href=...>`` then shows as text, never as a link.
    """
    traces = list(fig.data) + [t for fr in (fig.frames or ()) for t in fr.data]
    for tr in traces:
        for attr in ("name", "text", "hovertext", "legendgroup"):
            if attr in tr and tr[attr] is not None:
                tr[attr] = _escaped(tr[attr])
    lay = fig.layout
    if lay.title and lay.title.text:
        lay.title.text = _escaped(lay.title.text)
    for key in list(lay.to_plotly_json()):
        if key.startswith(("xaxis", "yaxis")) and lay[key].title and lay[key].title.text:
            lay[key].title.text = _escaped(lay[key].title.text)
    for ann in lay.annotations or ():
        if ann.text:
            ann.text = _escaped(ann.text)
    return fig


def _fig_html(fig, div_id: str) -> str:
    import plotly.io as pio

    escape_labels(fig)
    return pio.to_html(
        fig,
        include_plotlyjs=False,
        full_html=False,
        div_id=div_id,
        config=_PLOT_CONFIG,
        auto_play=False,
        include_mathjax=False,
    )


def _page(title: str, body: str) -> str:
    from plotly.offline import get_plotlyjs

    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<title>{html.escape(title)}</title><style>{_CSS}</style>"
        f"<script type='text/javascript'>{get_plotlyjs()}</script>"
        f"<script type='text/javascript'>{_QUIET_INTERRUPTS}</script></head>"
        f"<body>{body}</body></html>\n"
    )


def _table(head: list[str], rows: list[list], left: int = 1) -> str:
    def cell(tag, i, v):
        cls = " class='l'" if i < left else ""
        return f"<{tag}{cls}>{html.escape(str(v))}</{tag}>"

    h = "".join(cell("th", i, v) for i, v in enumerate(head))
    b = "".join("<tr>" + "".join(cell("td", i, v) for i, v in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table>"


def _fmt(v, angle: bool = False) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "—"
    return f"{v * _DEG:.4g}°" if angle else f"{v:.4g}"


# --------------------------------------------------------------------------- tables


def metrics_section(m: dict | None) -> str:
    if not m:
        return "<p class='note'>no metrics.json in this run directory</p>"
    names, units = m["dof_names"], m["units"]
    ctrl = m.get("controlled") or [True] * len(names)
    rows = []
    for i, n in enumerate(names):
        ang = units[i] == "rad"
        unit = "°" if ang else "m"
        sc = _DEG if ang else 1.0
        note = "" if ctrl[i] else "not controlled (drift)"
        rows.append([n, f"{m['rms'][i] * sc:.4g} {unit}", f"{m['max'][i] * sc:.4g} {unit}", note])
    rows.append(["‖e_p‖ end effector", f"{m['ee_rms_m']:.4g} m", f"{m['ee_max_m']:.4g} m", ""])
    head = (
        f"<p>Tracking error over the steady window <b>t ≥ {m['steady_from_s']:g} s</b> "
        f"({m['steps']} control steps, T = {m['T_s']:g} s); success: {m['success']} "
        f"({html.escape(str(m['message']))}); simulation loop {m['sim_wall_s']:.2f} s.</p>"
    )
    return head + _table(["DOF", "RMS", "max", ""], rows, left=1)


def paper_tables_section(m: dict | None) -> str:
    """Table 2 and Table 3 of the paper beside ours, where metrics.json has them."""
    if not m or "table2" not in m:
        return ""
    out = ["<h2>The paper's tables beside ours</h2><div class='flex'>"]
    for key, title in (
        ("table2", "Table 2: tracking errors"),
        ("table3", "Table 3: end-effector errors"),
    ):
        tab = m.get(key) or {}
        rows = []
        for name, r in tab.items():
            ang = key == "table2" and name != "e_z"
            rows.append(
                [
                    name,
                    _fmt(r.get("rms"), ang),
                    _fmt(r.get("paper_rms"), ang),
                    _fmt(r.get("max"), ang),
                    _fmt(r.get("paper_max"), ang),
                ]
            )
        unit = "m, °" if key == "table2" else "m"
        out.append(
            f"<div><h3>{title} ({unit})</h3>"
            + _table(["", "RMS ours", "RMS paper", "max ours", "max paper"], rows)
            + "</div>"
        )
    out.append("</div>")
    if m.get("table3_note"):
        out.append(f"<p class='note'>{html.escape(m['table3_note'])}</p>")
    return "".join(out)


def manifest_section(man: dict) -> str:
    skip = {"scenario_toml", "scenario_resolved"}
    rows = [
        [k, json.dumps(v) if not isinstance(v, str) else v] for k, v in man.items() if k not in skip
    ]
    res = html.escape(json.dumps(man.get("scenario_resolved", {}), indent=1))
    return (
        _table(["key", "value"], rows, left=2)
        + f"<details><summary>resolved scenario (JSON)</summary><pre>{res}</pre></details>"
    )


# --------------------------------------------------------------------------- time series


def _f4(a) -> np.ndarray:
    """float32 copy: plotly stores it in half the bytes, and 7 digits are plenty for a picture."""
    return np.asarray(a, dtype=np.float32)


def _line(x, y, **kw):
    import plotly.graph_objects as go

    return go.Scatter(x=_f4(x), y=_f4(y), **kw)


def _stride(n: int, target: int = 1500) -> int:
    return max(1, int(np.ceil(n / target)))


def time_series_figures(run: RunData) -> list[tuple[str, object]]:
    """(title, plotly figure) for tracking, errors, effort and end-effector error."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    s = _stride(run.t.size)
    t = run.t[::s]
    names = list(run.plant.dof_names)
    units = list(run.plant.dof_units)
    lin = [i for i, u in enumerate(units) if u == "m"]
    ang = [i for i, u in enumerate(units) if u != "m"]
    steady = None if not run.metrics else run.metrics.get("steady_from_s")
    figs = []

    def two_rows(title, y_lin, y_ang):
        fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.07)
        fig.update_layout(
            title=title, height=560, hovermode="x unified", legend={"groupclick": "togglegroup"}
        )
        fig.update_yaxes(title_text=y_lin, row=1, col=1)
        fig.update_yaxes(title_text=y_ang, row=2, col=1)
        fig.update_xaxes(title_text="t [s]", row=2, col=1)
        if steady is not None:
            for r in (1, 2):
                fig.add_vrect(
                    x0=steady,
                    x1=float(run.t[-1]),
                    fillcolor="#2ca02c",
                    opacity=0.06,
                    layer="below",
                    line_width=0,
                    row=r,
                    col=1,
                )
        return fig

    fig = two_rows(
        "Tracking: desired (dashed) and actual (solid); click a legend entry to toggle a DOF",
        "position [m]",
        "angle [°]",
    )
    for i, n in enumerate(names):
        row, sc = (1, 1.0) if i in lin else (2, _DEG)
        c = _COLORS[i % len(_COLORS)]
        fig.add_trace(
            _line(t, run.zeta[::s, i] * sc, name=n, legendgroup=n, line={"color": c}),
            row=row,
            col=1,
        )
        fig.add_trace(
            _line(
                t,
                run.zeta_d[::s, i] * sc,
                name=f"{n} desired",
                legendgroup=n,
                showlegend=False,
                line={"color": c, "dash": "dash"},
            ),
            row=row,
            col=1,
        )
    figs.append(("tracking", fig))

    err = run.zeta_d[::s] - run.zeta[::s]
    for i, n in enumerate(names):
        if n in _VEHICLE_ANGLES:  # wrapped to (-pi, pi], as the metrics do
            err[:, i] = np.angle(np.exp(1j * err[:, i]))
    fig = two_rows(
        "Tracking error e = ζ_d − ζ (shaded: the steady window of the metrics)",
        "error [mm]",
        "error [°]",
    )
    for i, n in enumerate(names):
        row, sc = (1, 1e3) if i in lin else (2, _DEG)
        fig.add_trace(
            _line(t, err[:, i] * sc, name=n, line={"color": _COLORS[i % len(_COLORS)]}),
            row=row,
            col=1,
        )
    figs.append(("errors", fig))

    figs.append(("effort", _effort_figure(run, s, names, lin, ang)))

    ee = run.plant.end_effector_positions(run.zeta[::s])
    ee_d = run.plant.end_effector_positions(run.zeta_d[::s])
    e = ee_d - ee
    fig = go.Figure()
    for a, ax in enumerate("xyz"):
        fig.add_trace(_line(t, e[:, a] * 1e3, name=f"e_{ax}"))
    fig.add_trace(_line(t, np.linalg.norm(e, axis=1) * 1e3, name="‖e_p‖", line={"color": "black"}))
    fig.update_layout(
        title="End-effector position error (NED)",
        xaxis_title="t [s]",
        yaxis_title="error [mm]",
        height=420,
        hovermode="x unified",
    )
    figs.append(("ee_error", fig))
    return figs


def envelope(t: np.ndarray, y: np.ndarray, s: int):
    """Min and max of each block of ``s`` samples, in time order: (t, y) of 2·ceil(N/s) points.

    Striding would alias an actuator that chatters faster than the plotted
    resolution (the pool drives switch ±5 V every few steps); the envelope
    keeps its extremes, so limits and saturation show as they are.
    """
    if s <= 1:
        return t, y
    n = (len(y) + s - 1) // s
    pad = n * s - len(y)
    yb = np.concatenate([y, np.full(pad, y[-1])]).reshape(n, s)
    tb = np.concatenate([t, np.full(pad, t[-1])]).reshape(n, s)
    lo, hi = yb.argmin(axis=1), yb.argmax(axis=1)
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    rows = np.arange(n)
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return tt, yy


def _effort_figure(run: RunData, s: int, names, lin, ang):
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.07)
    fig.update_layout(height=560, hovermode="x unified")
    fig.update_xaxes(title_text="t [s]", row=2, col=1)
    act = getattr(run.scenario, "actuation", None)

    def limit(y, row, label):
        fig.add_hline(
            y=y,
            line={"color": "red", "dash": "dot", "width": 1},
            row=row,
            col=1,
            annotation_text=label,
            annotation_position="top left",
        )

    if "thrust" in run.channels and run.thrusters is not None:
        thr = run.channels["thrust"]
        for j, n in enumerate(run.thrusters["names"] or range(thr.shape[1])):
            fig.add_trace(_line(*envelope(run.t, thr[:, j], s), name=str(n)), row=1, col=1)
        limit(float(np.max(run.thrusters["f_max"])), 1, "f_max")
        limit(float(np.min(run.thrusters["f_min"])), 1, "f_min")
        fig.update_yaxes(title_text="thrust [N]", row=1, col=1)
        title = "Control effort: thrusts and joint drive commands, with their limits (red)"
    else:
        for i in [k for k, n in enumerate(names) if n in _VEHICLE_DOFS]:
            tr = _line(*envelope(run.t, run.tau[:, i], s), name=f"τ_{names[i]}")
            fig.add_trace(tr, row=1, col=1)
        fig.update_yaxes(title_text="vehicle force [N], moment [N·m]", row=1, col=1)
        title = "Control effort τ applied (direct actuation: no actuator limits in this scenario)"
    if "volts" in run.channels:
        v = run.channels["volts"]
        for j in range(v.shape[1]):
            fig.add_trace(_line(*envelope(run.t, v[:, j], s), name=f"V{j + 1}"), row=2, col=1)
        lim = float(getattr(act, "joint_command_limit", np.nan))
        if np.isfinite(lim):
            limit(lim, 2, "+limit")
            limit(-lim, 2, "−limit")
        fig.update_yaxes(title_text="drive command [V]", row=2, col=1)
    elif run.tau is not None:
        for i, n in enumerate(names):
            if n not in _VEHICLE_DOFS:
                tr = _line(*envelope(run.t, run.tau[:, i], s), name=f"τ_{n}")
                fig.add_trace(tr, row=2, col=1)
        fig.update_yaxes(title_text="joint torque [N·m]", row=2, col=1)
    fig.update_layout(title=title)
    return fig


# --------------------------------------------------------------------------- 3-D view


def _robot_meshes(p):
    """(hull vertices, faces), (all links' vertices, faces) of one pose."""
    hv, hf = box_mesh(p.box)
    vs, fs, off = [], [], 0
    for a, b, r in zip(p.link_start, p.link_end, p.link_radius, strict=True):
        v, f = cylinder_mesh(a, b, r, 12)
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return (hv, hf), (np.vstack(vs), np.vstack(fs))


def _mesh(v, f, color, opacity, name, showlegend=True):
    import plotly.graph_objects as go

    v = _f4(v)
    return go.Mesh3d(
        x=v[:, 0],
        y=v[:, 1],
        z=v[:, 2],
        i=f[:, 0],
        j=f[:, 1],
        k=f[:, 2],
        color=color,
        opacity=opacity,
        name=name,
        showlegend=showlegend,
        flatshading=True,
        hoverinfo="skip",
    )


def view3d_figure(run: RunData, fps: float = 5.0):
    """The 3-D robot with a time slider and play/pause (plotly frames at ``fps`` per sim s)."""
    import plotly.graph_objects as go

    from .animate import _limits, _thrust_scale, effort_arrows

    idx = frame_indices(run.t, run.duration, fps, 1.0)
    g = drawing_geometry(run.plant)
    poses = [pose(run.plant, run.zeta[i], g) for i in idx]
    ghosts = [pose(run.plant, run.zeta_d[i], g) for i in idx]
    lo, hi = _limits(poses + ghosts, margin=0.15)
    scale = _thrust_scale(run)
    ee = np.array([p.ee for p in poses])
    ee_d_all = run.plant.end_effector_positions(run.zeta_d[:: _stride(run.t.size, 1500)])
    err = np.linalg.norm(ee - np.array([q.ee for q in ghosts]), axis=1)

    def traces(k):
        p, q = poses[k], ghosts[k]
        (hv, hf), (lv, lf) = _robot_meshes(p)
        (ghv, ghf), (glv, glf) = _robot_meshes(q)
        f = effort_arrows(run, idx[k], p, scale)
        ax, ay, az = [], [], []
        if f is not None:
            for b, v in zip(*f, strict=True):
                for arr, c in ((ax, 0), (ay, 1), (az, 2)):
                    arr += [b[c], b[c] + v[c], None]
        return [
            _mesh(hv, hf, "#f2b134", 0.25, "vehicle hull"),
            _mesh(lv, lf, "#4a6fa5", 1.0, "arm links"),
            go.Scatter3d(
                x=p.joints[:, 0],
                y=p.joints[:, 1],
                z=p.joints[:, 2],
                mode="markers",
                marker={"size": 4, "color": "black"},
                name="joints",
            ),
            _mesh(ghv, ghf, "#888888", 0.08, "desired posture (ghost)"),
            _mesh(glv, glf, "#888888", 0.3, "desired arm", showlegend=False),
            go.Scatter3d(
                x=_f4(ee[: k + 1, 0]),
                y=_f4(ee[: k + 1, 1]),
                z=_f4(ee[: k + 1, 2]),
                mode="lines",
                line={"color": "#d62728", "width": 5},
                name="end-effector trail",
            ),
            go.Scatter3d(
                x=ax or [None],
                y=ay or [None],
                z=az or [None],
                mode="lines",
                line={"color": "#2ca02c", "width": 6},
                name="thrust" if "thrust" in run.channels else "vehicle force",
            ),
        ]

    def label(k):
        return f"t = {run.t[idx[k]]:.2f} s, end-effector error {1e3 * err[k]:.2f} mm"

    fig = go.Figure(
        data=traces(0)
        + [
            go.Scatter3d(
                x=ee_d_all[:, 0],
                y=ee_d_all[:, 1],
                z=ee_d_all[:, 2],
                mode="lines",
                line={"color": "black", "width": 2, "dash": "dash"},
                name="end effector, desired path",
            ),
        ]
    )
    n_dyn = len(fig.data) - 1
    fig.frames = [
        go.Frame(
            data=traces(k),
            traces=list(range(n_dyn)),
            name=str(k),
            layout={"title": {"text": label(k)}},
        )
        for k in range(len(idx))
    ]
    span = hi - lo
    scene = {
        "xaxis": {"title": "x north [m]", "range": [lo[0], hi[0]]},
        # y and z both reversed: NED with depth downward, and not a mirror image
        "yaxis": {"title": "y east [m]", "range": [hi[1], lo[1]]},
        "zaxis": {"title": "z depth [m]", "range": [hi[2], lo[2]]},
        "aspectmode": "manual",
        "aspectratio": dict(zip("xyz", (span / span.max()).tolist(), strict=True)),
        "camera": {"eye": {"x": 1.0, "y": 1.1, "z": 0.65}},  # front, starboard, above
    }
    anim = {
        "mode": "immediate",
        "frame": {"duration": 0, "redraw": True},
        "transition": {"duration": 0},
    }
    steps = [
        {"method": "animate", "label": f"{run.t[i]:.1f}", "args": [[str(k)], anim]}
        for k, i in enumerate(idx)
    ]
    play = {
        "frame": {"duration": 1000.0 / fps, "redraw": True},
        "fromcurrent": True,
        "transition": {"duration": 0},
        "mode": "immediate",
    }
    fig.update_layout(
        title={"text": label(0)},
        scene=scene,
        height=640,
        margin={"l": 0, "r": 0, "t": 40, "b": 0},
        uirevision="keep",
        sliders=[
            {
                "active": 0,
                "steps": steps,
                "currentvalue": {"prefix": "t [s] = "},
                "pad": {"t": 10},
                "len": 0.88,
                "x": 0.12,
                "ticklen": 3,
                "minorticklen": 0,
                "font": {"size": 9},
            }
        ],
        updatemenus=[
            {
                "type": "buttons",
                "direction": "left",
                "x": 0.0,
                "y": 0.0,
                "xanchor": "left",
                "yanchor": "top",
                "pad": {"t": 30},
                "buttons": [
                    {"label": "▶ play", "method": "animate", "args": [None, play]},
                    {
                        "label": "❚❚ pause",
                        "method": "animate",
                        "args": [
                            [None],
                            {
                                "mode": "immediate",
                                "frame": {"duration": 0},
                                "transition": {"duration": 0},
                            },
                        ],
                    },
                ],
            }
        ],
    )
    return fig


# --------------------------------------------------------------------------- pages


def run_report(run: RunData) -> str:
    """The HTML text of a run's report."""
    m = run.metrics
    status = run.status
    cls = "" if status == "complete" else " class='bad'"
    body = [
        f"<h1>uvms run report: {html.escape(run.name)}</h1>",
        f"<p>{html.escape(str(run.path))} — status <b{cls}>{html.escape(status)}</b>, "
        f"{run.t.size} samples, {run.duration:g} s simulated. "
        f"{html.escape(getattr(run.scenario, 'description', ''))}</p>",
        "<h2>Metrics</h2>",
        metrics_section(m),
        paper_tables_section(m),
        "<h2>3-D view</h2><p class='note'>Drag to rotate, scroll to zoom; the slider sets the "
        "time, ▶ plays. Hull as its box, links as cylinders, the desired posture as a grey "
        "ghost, the end-effector trail in red, thrusts in green. NED: depth increases "
        "downward.</p>",
        _fig_html(view3d_figure(run), "view3d"),
        "<h2>Time series</h2><p class='note'>Zoom by dragging, pan with shift-drag, "
        "double-click to reset; click legend entries to toggle DOFs.</p>",
    ]
    for name, fig in time_series_figures(run):
        body.append(_fig_html(fig, f"ts_{name}"))
    body += [
        "<h2>Scenario as run</h2>",
        f"<pre>{html.escape(run.scenario_text)}</pre>",
        "<h2>Manifest</h2>",
        manifest_section(run.manifest),
    ]
    return _page(f"uvms report: {run.name}", "\n".join(body))


def _read_parquet(path: Path):
    try:
        from ..studies.sweep.table import _read

        tab = _read(path)
        return {c: tab.column(c).to_pylist() for c in tab.column_names}
    except ImportError:
        pass
    try:
        import pandas as pd

        df = pd.read_parquet(path)
        return {c: df[c].tolist() for c in df.columns}
    except ImportError:
        raise RunDirError(
            f"{path}: reading a sweep table needs pyarrow (pip install pyarrow)"
        ) from None


def _is_key(col: str) -> bool:
    return "." in col or col == "controller"


def sweep_report(d: Path) -> str:
    """The HTML text of a sweep directory's report (``DIR/results.parquet``)."""
    import plotly.graph_objects as go

    try:
        cols = _read_parquet(d / "results.parquet")
    except (OSError, ValueError) as exc:
        raise RunDirError(f"{d / 'results.parquet'} cannot be read ({exc})") from None
    n = len(next(iter(cols.values()), []))
    varied = [
        c for c in cols if _is_key(c) and len({json.dumps(v, default=str) for v in cols[c]}) > 1
    ]
    metrics = [c for c in ("ee_rms_m", "ee_max_m") if c in cols]
    body = [
        f"<h1>uvms sweep report: {html.escape(d.name)}</h1>",
        f"<p>{n} runs; varied keys: {html.escape(', '.join(varied) or 'none')}.</p>",
    ]
    for key in varied:
        fig = go.Figure()
        for mname in metrics:
            fig.add_trace(
                go.Scatter(
                    x=cols[key],
                    y=cols[mname],
                    mode="markers",
                    name=mname,
                    text=[str(r) for r in cols.get("run_id", range(n))],
                )
            )
        fig.update_layout(
            title=f"{', '.join(metrics)} against {key}",
            xaxis_title=key,
            yaxis_title="m",
            height=420,
        )
        body.append(_fig_html(fig, f"sweep_{len(body)}"))
    shown = list(cols)[:40]
    rows = [[_cell(cols[c][r]) for c in shown] for r in range(min(n, 500))]
    body += ["<h2>Results table</h2>", _table(shown, rows)]
    if n > 500 or len(cols) > 40:
        body.append(
            f"<p class='note'>first {min(n, 500)} rows and {len(shown)} of "
            f"{len(cols)} columns; the whole table is results.parquet</p>"
        )
    return _page(f"uvms sweep report: {d.name}", "\n".join(body))


def _cell(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def write_report(directory, out=None) -> Path:
    """Write ``DIR/report.html`` (or ``out``) for a run or a sweep directory."""
    from ..io import atomic_write_text

    d = Path(directory)
    if not d.is_dir():
        raise RunDirError(f"directory {str(d)!r} does not exist (give a `uvms run` --out DIR)")
    if (d / "results.parquet").is_file() and not (d / "manifest.json").is_file():
        text = sweep_report(d)
    else:
        text = run_report(load_run(d))
    path = Path(out) if out else d / "report.html"
    if path.suffix.lower() not in (".html", ".htm"):
        raise ConfigError(f"--out {str(path)!r}: the report is an .html file")
    atomic_write_text(path, text)
    return path
