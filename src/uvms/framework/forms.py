"""The compiled loop's vocabulary: stage codes, form layouts and their packers.

A stage that the compiled loop (:mod:`uvms.sim.compiled`) can run gives a
*compiled form*, a :class:`Form` ``(code, ints, floats)``: an integer naming
the stage kind and two flat parameter buffers (int64, float64), so one
compiled loop serves every run without a compilation per parameter set.

Controllers share one layout, ``ints = [vt, pred, controlled_0..n-1]`` and
``floats = [T, p0(n), p1(n), ...]`` (:func:`law_form`), and keep their state in
one float array (:func:`state_array`: the arrays of the state ``reset``
returned, laid end to end).

This module imports no stage and no loop: stages pack their forms with it,
the loop reads them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

CTRL_DTDE = 1
CTRL_TDC = 2
CTRL_TDE = 3
CTRL_PID = 4
SENS_PERFECT = 0
SENS_POOL = 1
ACT_DIRECT = 0
ACT_POOL = 1
#: run_steps status: the pool sensors need their next noise block (drawn in Python)
NEED_REFILL = -2

#: step status codes, as :func:`uvms.model.kernels.advance` returns them
OK, NONFINITE, RUNAWAY, GIMBAL = 0, 1, 2, 3


class Form(NamedTuple):
    """A stage's compiled form: its kind's code and its parameter buffers."""

    code: int
    ints: np.ndarray
    floats: np.ndarray


def law_form(code: int, vt: int, pred: int, controlled, T: float, *params) -> Form:
    """A controller's form: ``ints = [vt, pred, controlled...]``, ``floats = [T, p...]``."""
    cib = np.concatenate([[vt, pred], np.asarray(controlled, dtype=np.int64)]).astype(np.int64)
    cfb = np.concatenate([[T], *[np.asarray(p, dtype=float) for p in params]]).astype(np.float64)
    return Form(code, cib, cfb)


def dtde_form(vt: int, pred: int, controlled, T: float, mbar_p, kp, kd) -> Form:
    """The DTDE compiled form."""
    return law_form(CTRL_DTDE, vt, pred, controlled, T, mbar_p, kp, kd)


def state_array(*arrays) -> np.ndarray:
    """A controller's state arrays laid end to end (float64), for the compiled loop."""
    if not arrays:
        return np.zeros(0)
    return np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays])


_EMPTY_I = np.zeros(0, dtype=np.int64)
_EMPTY_F = np.zeros(0)


def plain_form(code: int) -> Form:
    """The form of a parameter-free stage (perfect sensing, direct actuation)."""
    return Form(code, _EMPTY_I, _EMPTY_F)


def perfect_arrays(n: int):
    """Placeholder sensing arrays (same types as the pool's) for SENS_PERFECT."""
    z_i = np.zeros(5, dtype=np.int64)
    f0 = np.zeros(0)
    i0 = np.zeros(0, dtype=np.int64)
    return (z_i, np.zeros((0, 9)), f0, f0, i0, i0, f0, f0, f0, f0, f0, f0,
            np.zeros((0, 0), dtype=np.bool_), np.zeros(n))  # fmt: skip


def direct_arrays():
    """Placeholder actuation arrays (same types as the pool's) for ACT_DIRECT."""
    f0 = np.zeros(0)
    m0 = np.zeros((0, 4))
    return (np.zeros(3, dtype=np.int64), np.array([0.0, 0.0, np.inf]), f0, f0, f0, m0,
            m0.T.copy(), f0, f0, m0, m0.T.copy(), f0, f0, f0, f0, f0)  # fmt: skip


def compiled_forms(controller, actuation, sensing):
    """The ``(controller, actuation, sensing)`` compiled forms, or None if any stage has none.

    A stage has a compiled form when its class provides ``compiled_form()``
    returning one and does not override the Python ``step``/``apply``/``measure``
    the form stands for (so a user's subclass runs through the Python loop).
    """
    forms = []
    for stage in (controller, actuation, sensing):
        get = getattr(stage, "compiled_form", None)
        form = get() if callable(get) else None
        if stage is controller and not callable(getattr(stage, "compiled_state", None)):
            form = None
        if form is None:
            return None
        forms.append(form)
    return tuple(forms)
