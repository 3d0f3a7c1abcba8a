"""What each stage kind declares about itself: one frozen record per kind.

A controller module holds its law, its class, its Config and a
:class:`ControllerSpec` named ``SPEC``; sensing and actuation modules hold a
:class:`SensingSpec` / :class:`ActuationSpec`. The catalogue
(:mod:`uvms.framework.catalog`) names where each ``SPEC`` lives; the scenario
schema, the comparison, the tuning and the stability analysis read these
records instead of keeping their own tables of kinds.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class TuningSpace:
    """A law's per-DOF gain search space (searched in log10 of each parameter).

    Attributes
    ----------
    names : the search parameters, e.g. ``("Mbar/m", "K_P", "K_D")``.
    lo, hi : their bounds for the sets tuned on the paper's plant (``tuning``).
    to_table : ``to_table(theta (n, dim), m (n,), T) -> dict``, the ``[controller]``
        table of one parameter point; ``m`` is each DOF's inertia (kg, kg·m², per
        unit of command if ``command_units``), T the sample time, s.
    doc : one line: how the parameters map to the gains.
    command_units : the law's force-like gains are in command units (V on volt-driven
        joints), so m_i is taken per unit of command; False for laws that divide by
        the drives' gain themselves.
    pool_lo, pool_hi : the bounds of the like-for-like (pool) set (None: ``lo``/``hi``).
    param_of : which table entry each search parameter mostly sets (to mark gains
        whose parameter sits on a bound).
    """

    names: tuple[str, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    to_table: Callable[..., dict]
    doc: str
    command_units: bool = True
    pool_lo: tuple[float, ...] | None = None
    pool_hi: tuple[float, ...] | None = None
    param_of: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class LinearSpec:
    """A law on one DOF of a linear plant ``m ẍ + d ẋ = τ`` (the sampled-loop analysis).

    Attributes
    ----------
    state_names : the closed-loop state at sample k, in the order of ``A_cl``
        (``"x"``, ``"v"``, ``"tau_prev"``, then the law's own memory).
    law_kw : names of the law's extra keyword arguments (e.g. ``("f_c",)``).
    gain_units : units of (K_P, K_D) in this law.
    scalar_step : ``scalar_step(Mbar, K_P, K_D, T, **law_kw)`` returns
        ``step(c, x, v, xd, vd, ad) -> (tau, c_next)``, the law with J = 1; ``c``
        holds the law's memory, ``c[0]`` = τ(k−1). Mbar in kg, T in s.
    """

    state_names: tuple[str, ...]
    law_kw: tuple[str, ...]
    gain_units: tuple[str, str]
    scalar_step: Callable[..., Callable]


@dataclass(frozen=True)
class ControllerSpec:
    """What a controller kind declares.

    Attributes
    ----------
    kind : the ``[controller] kind`` string.
    config : the pydantic model of its ``[controller]`` table.
    build : ``build(cfg, plant, reference, strict=False, input_gain=None)`` -> the
        controller; ``input_gain`` (n,) is the drives' N·m per command unit.
    summary : one line for listings.
    compiled_code : its code in the compiled loop (:mod:`uvms.framework.forms`), or None.
    baseline : a comparison baseline (every kind but the paper's DTDE).
    uses_model : needs a plant model (ctc, smc); its table has ``model_error``.
    units : unit text of each gain key, for tables and reports.
    force_unit_keys : gain keys in command units (scaled by the drives' N·m per V).
    tuning : its search space, or None if it is not tuned.
    linear : its single-DOF sampled form, or None if it has none.
    """

    kind: str
    config: type
    build: Callable[..., Any]
    summary: str
    compiled_code: int | None = None
    baseline: bool = True
    uses_model: bool = False
    units: Mapping[str, str] = field(default_factory=dict)
    force_unit_keys: tuple[str, ...] = ()
    tuning: TuningSpace | None = None
    linear: LinearSpec | None = None


@dataclass(frozen=True)
class SensingSpec:
    """What a sensing kind declares.

    ``config`` is the pydantic model of its ``[sensing]`` table (or a zero-argument
    callable returning it, for a schema built on first use); ``build(cfg, T,
    plant)`` gives the stage (None: the true state). ``ideal``: measures the
    true state; ``paper_plant_only``: measures the paper's nine DOFs only.
    """

    kind: str
    config: Any
    build: Callable[..., Any]
    summary: str
    compiled_code: int | None = None
    ideal: bool = False
    paper_plant_only: bool = False

    def schema(self) -> type:
        """The pydantic model of the table."""
        return self.config if isinstance(self.config, type) else self.config()


@dataclass(frozen=True)
class ActuationSpec:
    """What an actuation kind declares.

    ``build(cfg, T, plant, controlled)`` gives the stage (None: the plant receives
    the command); ``drives(cfg)`` the joint drives whose back-EMF damping and
    rotor inertia join the plant before it is built (None: none). ``joint_volts``:
    joint commands are volts; ``paper_plant_only``: the paper's pool vehicle only;
    ``needs_model``: needs ``[plant] model`` (thrusters from the model file).
    """

    kind: str
    config: type
    build: Callable[..., Any]
    summary: str
    drives: Callable[..., Any] | None = None
    compiled_code: int | None = None
    ideal: bool = False
    joint_volts: bool = False
    paper_plant_only: bool = False
    needs_model: bool = False
