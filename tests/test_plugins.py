"""One test over every catalogued stage kind (controllers, sensing, actuation).

Each kind is built from a scenario through its SPEC, run a few steps in the
Python loop and, where it has a compiled form, in the compiled loop (equal to
1e-12 of each array's scale), round-tripped through TOML, and, for
controllers, run through ``uvms compare``'s machinery. The list of kinds is
the catalogue's: a new kind is tested without editing this file.
"""

from __future__ import annotations

import json
import tomllib
import warnings

import numpy as np
import pytest
from _helpers import LOOP_FIELDS, assert_close_to_scale

from uvms.framework import catalog, specs
from uvms.framework.forms import compiled_forms
from uvms.framework.stages import DirectActuation, PerfectSensing
from uvms.scenarios.loader import build, gain_set_file, load_scenario, run_setup, validate
from uvms.scenarios.toml import to_toml

try:  # the comparison moves to uvms.studies with the upper floors
    from uvms.studies.compare import resolve_controllers, run_comparison
except ImportError:  # pragma: no cover - before that move
    from uvms.studies.compare import run_comparison
    from uvms.studies.controllers import resolve_controllers

STEPS = 12


def _short(sc, *, steps=STEPS):
    """The scenario cut to a few control steps."""
    data = json.loads(sc.model_dump_json())
    T = data["controller"]["T"]
    data["simulation"]["duration"] = steps * T
    data["analysis"]["steady_from"] = 0.0
    data["trajectory"]["truncate"] = True
    if data["disturbance"]["kind"] != "none":
        data["disturbance"]["onset"] = 0.0
    return data


def _base_for(stage: str, spec):
    """A built-in scenario this kind runs in: the ROV's for model-only kinds, else the pool's."""
    if getattr(spec, "needs_model", False):
        return load_scenario("bluerov2-alpha5")
    return load_scenario("pool-tuning")


def _example_controller(kind: str) -> dict:
    """The controller table of ``kind``'s shipped gain set (tuned on the paper's plant)."""
    path = gain_set_file(f"tuned-{kind}")
    assert path is not None, (
        f"controller kind {kind!r} ships no gain set tuned-{kind}.toml: add one (uvms tune) so "
        "that it can be compared and tested"
    )
    return load_scenario(path).controller.model_dump()


def _scenario(stage: str, kind: str):
    spec = getattr(catalog, stage)(kind)
    if stage == "controller":
        data = _short(load_scenario("tuning"))
        data["controller"] = _example_controller(kind)
    else:
        data = _short(_base_for(stage, spec))
        data[stage] = {"kind": kind}
        if stage == "actuation" and spec.needs_model:
            data["sensing"] = {"kind": "perfect"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return spec, validate(data, f"{stage}:{kind}")


CASES = [(stage, kind) for stage in ("controller", "sensing", "actuation")
         for kind in catalog.kinds(stage)]  # fmt: skip


@pytest.mark.parametrize(("stage", "kind"), CASES, ids=[f"{s}-{k}" for s, k in CASES])
def test_plugin(stage, kind):
    spec, sc = _scenario(stage, kind)
    want = {"controller": specs.ControllerSpec, "sensing": specs.SensingSpec,
            "actuation": specs.ActuationSpec}[stage]  # fmt: skip
    assert isinstance(spec, want) and spec.kind == kind
    assert getattr(sc, stage).kind == kind
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(sc)
    stage_obj = getattr(setup, stage)
    if stage_obj is None:  # the simulator's default: the ideal stage
        assert spec.ideal
        stage_obj = PerfectSensing() if stage == "sensing" else DirectActuation()

    # its compiled form, if any, carries the code its SPEC declares
    form = stage_obj.compiled_form() if hasattr(stage_obj, "compiled_form") else None
    assert (form.code if form is not None else None) == spec.compiled_code

    # a few steps in the Python loop, and in the compiled loop where there is one
    a = run_setup(setup, loop="python")
    assert a.success, a.message
    assert a.steps == STEPS
    assert np.all(np.isfinite(a.tau_cmd))
    forms = compiled_forms(
        setup.controller,
        setup.actuation or DirectActuation(),
        setup.sensing or PerfectSensing(),
    )
    if forms is not None:
        b = run_setup(setup, loop="compiled")
        assert a.info == b.info
        for f in LOOP_FIELDS:
            assert_close_to_scale(getattr(a, f), getattr(b, f), f"{kind}: {f}")
    else:
        assert spec.compiled_code is None or stage != "controller"

    # TOML round trip: the written table loads back to the same scenario
    text = to_toml(json.loads(sc.model_dump_json()))
    back = validate(tomllib.loads(text), "round trip")
    assert back == sc

    if stage == "controller":  # the comparison takes every kind
        entries = resolve_controllers([kind if spec.baseline else "dtde"], sc)
        assert entries[0].config.kind == kind


def test_catalogue_lists_every_spec():
    for stage in ("controller", "sensing", "actuation"):
        got = catalog.specs(stage)
        assert list(got) == catalog.kinds(stage)
        assert all(s.kind == k for k, s in got.items())


def test_unknown_kind_names_the_valid_ones():
    with pytest.raises(Exception, match="valid: .*'dtde'"):
        catalog.controller("dtdee")


def test_comparison_runs_every_controller_kind():
    kinds = [k for k, s in catalog.specs("controller").items() if s.baseline]
    comp = run_comparison(
        "tuning", ["dtde", *kinds],
        overrides=["simulation.duration=0.02", "analysis.steady_from=0",
                   "trajectory.truncate=true"],
    )  # fmt: skip
    assert [r["kind"] for r in comp.rows] == ["dtde", *kinds]
    for r in comp.rows:
        assert r["success"], (r["controller"], r["message"])
        assert np.all(np.isfinite(r["rms"])), r["controller"]
