"""``uvms model list | show NAME|FILE [--toml] | check FILE``: the robot model files."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from ..errors import ConfigError

# Start-up time: `uvms` imports every verb module to build its parser, so the
# machinery a verb runs is imported inside its functions (numpy too: it was
# two thirds of `uvms --help`).

HELP = """Models describe a UVMS by files: a TOML model file (vehicle in Fossen/SNAME
notation, thrusters, drives, per-link hydrodynamics) and the arm's URDF. Built-in models
ship inside the package; `uvms model show NAME --toml` prints one to copy and edit, and a
scenario uses a model with [plant] model = "NAME" or a path. Conventions: docs/models.md."""


def register(subparsers) -> None:
    sp = subparsers.add_parser(
        "model", help="list, describe or check robot model files", description=HELP
    )
    sub = sp.add_subparsers(dest="model_command", metavar="ACTION")
    p = sub.add_parser("list", help="name the built-in models")
    p.set_defaults(func=cmd_list)
    p = sub.add_parser(
        "show",
        help="describe a model: DOFs, masses, M at rest, restoring, thrusters, limits",
        description="Describe a built-in model or a model file: its DOFs and joint names, "
        "masses, the diagonal of M at rest (rigid and added), weight minus buoyancy and the "
        "righting arm, the thruster matrix with its rank and wrench limits per axis, and the "
        "joint torque limits and position ranges. --toml prints the file itself.",
    )
    p.add_argument("model", help="built-in name (see `uvms model list`) or a .toml path")
    p.add_argument("--toml", action="store_true", help="print the model file (to copy and edit)")
    p.set_defaults(func=cmd_show)
    p = sub.add_parser(
        "check",
        help="validate a model file (exit 2 with one message if it is bad)",
        description="Load a model file and its URDF and check them: schema, URDF, joints, "
        "inertias, added mass, thrusters. Prints a one-line summary if it is fine.",
    )
    p.add_argument("model", help="a .toml path (or a built-in name)")
    p.set_defaults(func=cmd_check)
    sp.set_defaults(func=lambda args: (sp.print_help(), 2)[1])


def cmd_list(args) -> int:
    from ..model.files import builtin_names, read

    for name in builtin_names():
        spec, _, _ = read(name)
        print(f"{name:<26} {spec.vehicle.dofs}  {spec.description}")
    return 0


def _load(name):
    from ..model import load

    return load(name)


def _check(plant, source) -> None:
    msgs = plant.check()
    if msgs:
        raise ConfigError(f"{source}: " + "; ".join(msgs))


def _authority_notes(plant) -> list[str]:
    """What a run with ``actuation.kind = "thrusters"`` would need (the same test it makes)."""
    lacking = plant.unactuated_dofs()
    if not lacking:
        return []
    return [
        f"the thrusters cannot produce vehicle DOF(s) {', '.join(lacking)} independently; a "
        "scenario with actuation.kind = 'thrusters' must leave them uncontrolled "
        "(controller.controlled false), else `uvms run` refuses it"
    ]


def cmd_check(args) -> int:
    import warnings

    from ..model.files import resolve

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plant = _load(args.model)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    _check(plant, resolve(args.model))
    for m in _authority_notes(plant):
        print(f"warning: {m}", file=sys.stderr)
    n_thr = len(plant.spec.thrusters)
    print(
        f"ok: {plant.spec.name}: {plant.dof} DOFs ({plant.vehicle_dofs} vehicle + "
        f"{plant.dof - len(plant.vehicle_axes)} joints), {n_thr} thrusters"
    )
    return 0


def _fmt(x: float) -> str:
    import numpy as np

    return f"{x:10.4g}" if np.isfinite(x) else "      none"


def describe(plant) -> str:
    """The text of ``uvms model show``."""
    import numpy as np

    spec, t = plant.spec, plant.tree
    nvv = len(plant.vehicle_axes)
    z0 = np.zeros(plant.dof)
    lines = [f"{spec.name}: {spec.description}", ""]
    lines.append(f"DOFs ({plant.dof}; vehicle {plant.vehicle_dofs}):")
    kinds = {1: "revolute", 2: "prismatic"}
    for i, (name, unit) in enumerate(zip(plant.dof_names, plant.dof_units, strict=True)):
        kind = "vehicle" if i < nvv else kinds[int(t.jtype[i - nvv + 1])]
        lines.append(f"  {i:2d} {name:<12} {unit:<4} {kind}")
    masses = t.inertia_rb[:, 0, 0]
    lines.append("")
    lines.append(f"masses, kg: vehicle {masses[0]:.4g} (incl. parts fixed to it), arm "
                 f"{masses[1:].sum():.4g}, total {masses.sum():.4g}")  # fmt: skip
    for b in range(1, t.nb):
        lines.append(f"  body {plant.body_names[b]:<12} {masses[b]:.4g}")
    opts = plant.options
    dry = load_like(plant, hydrodynamics=False)
    m_wet = np.diag(plant.mass_matrix(z0))
    m_dry = np.diag(dry.mass_matrix(z0))
    lines.append("")
    lines.append("M(0) diagonal:      rigid        added        total")
    for i, name in enumerate(plant.dof_names):
        lines.append(f"  {name:<12} {m_dry[i]:12.5g} {m_wet[i] - m_dry[i]:12.5g} {m_wet[i]:12.5g}")
    W, B = float(t.weight.sum()), float(t.buoyancy.sum())
    lines.append("")
    if opts.restoring:
        lines.append(f"weight W = {W:.5g} N, buoyancy B = {B:.5g} N, W - B = {W - B:.4g} N "
                     f"({'sinks' if W > B else 'floats' if W < B else 'neutral'})")  # fmt: skip
    v = spec.vehicle
    bg = np.array(v.r_g) - np.array(v.r_b)
    if bg[2] > 0:
        verdict = "CG below CB: roll and pitch self-righting"
    elif bg[2] == 0:
        verdict = "no righting moment"
    else:
        verdict = "CG above CB: unstable in roll and pitch"
    lines.append(
        f"vehicle righting arm BG = r_g - r_b = [{bg[0]:.4g}, {bg[1]:.4g}, {bg[2]:.4g}] m "
        f"({verdict})"
    )
    if plant.vehicle_dofs == "6dof":
        h = 1e-6
        stiff = []
        for i in (3, 4):
            zp, zm = z0.copy(), z0.copy()
            zp[i], zm[i] = h, -h
            gp = plant.generalized_forces(zp, z0) - dry.generalized_forces(zp, z0)
            gm = plant.generalized_forces(zm, z0) - dry.generalized_forces(zm, z0)
            stiff.append(-(gp[i] - gm[i]) / (2 * h))
        lines.append(f"whole-UVMS restoring stiffness at rest (arm at q = 0): roll "
                     f"{stiff[0]:.4g} N m/rad, pitch {stiff[1]:.4g} N m/rad")  # fmt: skip
    lines.append("")
    if spec.thrusters:
        Bm = plant.thruster_matrix()
        axes = [plant.dof_names[i] for i in range(nvv)]
        lines.append(f"thrusters ({len(spec.thrusters)}), configuration matrix B (tau_v = B f), "
                     f"rank {np.linalg.matrix_rank(Bm)} of {nvv}:")  # fmt: skip
        lines.append("  axis  " + "".join(f"{th.name:>9}" for th in spec.thrusters))
        for i, a in enumerate(axes):
            lines.append(f"  {a:<6}" + "".join(f"{x:9.4f}" for x in Bm[i]))
        lo, hi = plant.thrust_limits()
        lines.append("  f_min " + "".join(f"{x:9.4g}" for x in lo) + "  N")
        lines.append("  f_max " + "".join(f"{x:9.4g}" for x in hi) + "  N")
        wl, wh = plant.wrench_limits()
        lines.append("wrench limits per axis (that axis alone):")
        for i, a in enumerate(axes):
            unit = "N" if plant.vehicle_axes[i] < 3 else "N m"
            lines.append(f"  {a:<6} {wl[i]:10.4g} .. {wh[i]:<10.4g} {unit}")
    else:
        lines.append("thrusters: none in the model file (the scenario's actuation decides)")
    lines.append("")
    lim = plant.torque_limits()
    if len(lim):
        lines.append("joint torque limits ([[drives]] or URDF <limit effort>):")
        for k, name in enumerate(plant.dof_names[nvv:]):
            unit = "N m" if plant.dof_units[nvv + k] == "rad" else "N"
            lines.append(f"  {name:<12} {_fmt(lim[k])} {unit if np.isfinite(lim[k]) else ''}")
        lo, hi = plant.position_limits()
        lines.append("joint position ranges (URDF <limit lower upper>, enforced as stops):")
        for k, name in enumerate(plant.dof_names[nvv:]):
            i = nvv + k
            if not (np.isfinite(lo[i]) or np.isfinite(hi[i])):
                lines.append(f"  {name:<12} unlimited")
            elif plant.dof_units[i] == "rad":
                deg = f"({np.degrees(lo[i]):.1f} .. {np.degrees(hi[i]):.1f} deg)"
                lines.append(f"  {name:<12} {lo[i]:.4g} .. {hi[i]:.4g} rad {deg}")
            else:
                lines.append(f"  {name:<12} {lo[i]:.4g} .. {hi[i]:.4g} m")
    hyd = [name for name, *_ in t.link_hydro]
    lines.append(f"links with hydrodynamics (strip theory): {', '.join(hyd) or 'none'}")
    return "\n".join(lines)


def load_like(plant, **options):
    """The same model file with other plant options."""
    from ..model.plant import from_spec

    src = plant._source
    base = Path(src).parent if Path(src).is_file() else None
    opts = dataclasses.replace(plant.options, **options)
    if base is None:  # built from parameters (paper): regenerate
        from ..model import paper_from_params

        p = dataclasses.replace(plant.params, hydrodynamics=opts.hydrodynamics)
        return paper_from_params(p)
    return from_spec(plant.spec, opts, base_dir=base, source=src)


def cmd_show(args) -> int:
    from ..model.files import model_text, resolve

    if args.toml:
        sys.stdout.write(model_text(args.model))
        return 0
    plant = _load(args.model)
    print(f"file: {resolve(args.model)}")
    print(describe(plant))
    for m in plant.check() + _authority_notes(plant):
        print(f"warning: {m}")
    return 0
