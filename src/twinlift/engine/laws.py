"""The control law of a run, chosen at run time: one compiled loop flies every built-in law.

:func:`control_law` has the signature of every law of ``[controller] kind``,
``law(model, x, xd, qd, err, with_errors) -> (u_1, u_2, n_1, n_2)`` (thrust forces in N, world
frame, and the magnitudes whose fall below ``controller.min_cable_force`` stops the run), and
branches on ``model.law`` (``layout.LAW_*``). The plants (:mod:`twinlift.engine.plants`) call it,
so the loop of a plant, its batch rows, the adaptive path's right-hand side
(:func:`twinlift.engine.plants.closed_loop_derivative`) and ``tl.Controller`` run whichever law
the scenario names through one compiled copy.

Why a branch and not a copy per law: a copy of the loop per law compiled the whole loop again
(10-40 s each, and the suite compiled 19 copies before, 13 after the baselines shared one). The
laws themselves are thin wrappers around out-of-line functions (``control_terms``,
``cooperative_terms``, ``decoupled_control``, ``lqr_control``), each compiled once per process
and cached on disk for every loop, so the branch adds a few call sites to each loop, not a law's
body. The paper's law stays inlined (its wrapper is a handful of lines); called out of line it
cost the paper's run +47-55 % (issue 25's measurement).
"""

from __future__ import annotations

from numba import njit

from twinlift.control.cooperative import cooperative_control
from twinlift.control.decoupled import decoupled_control
from twinlift.control.geometric import geometric_control
from twinlift.control.lqr import lqr_control
from twinlift.engine.structs import PART
from twinlift.layout import LAW_COOPERATIVE, LAW_DECOUPLED, LAW_GEOMETRIC, LAW_LQR

#: the codes :func:`control_law` knows (``layout.LAW_*``)
BUILT_IN_LAWS = (LAW_GEOMETRIC, LAW_DECOUPLED, LAW_LQR, LAW_COOPERATIVE)


@njit(**PART)
def control_law(model, x, xd, qd, err, with_errors):
    """The law of ``model.law`` at the measured reduced state ``x`` (24,) and the reference rows
    ``xd``, ``qd`` (5, 3): ``(u_1, u_2, n_1, n_2)``; the eight §4 error norms into ``err`` (8,)
    when ``with_errors``."""
    # bool(): the call sites pass literal True/False or a bool, and Numba would compile the
    # laws that are calls once for each of the three types
    if model.law == LAW_DECOUPLED:
        return decoupled_control(model, x, xd, qd, err, bool(with_errors))
    if model.law == LAW_LQR:
        return lqr_control(model, x, xd, qd, err, bool(with_errors))
    if model.law == LAW_COOPERATIVE:
        return cooperative_control(model, x, xd, qd, err, bool(with_errors))
    return geometric_control(model, x, xd, qd, err, with_errors)
