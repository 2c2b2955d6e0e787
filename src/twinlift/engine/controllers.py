"""The control laws a scenario selects with ``[controller] kind``, and the plants that run them.

A control law is one compiled function ``law(model, x, xd, qd, err, with_errors) ->
(u_1, u_2, n_1, n_2)``: the thrust forces (N, world frame) and a magnitude each whose fall below
``controller.min_cable_force`` stops the run (the geometric law: the desired cable forces
``|μ̃_j|``), from the measured reduced state ``x`` (24,) and the reference rows ``xd``, ``qd``
(5, 3) at that instant; with ``with_errors`` it writes the eight error norms of §4 into ``err``.
Its parameters are ``model.p_ctrl`` (what the controller believes), ``model.gains`` and
``model.ctrl`` (the law's own data, e.g. a gain matrix), which :func:`controller_data` builds
from the scenario once.

The built-in laws (``layout.CONTROLLER_KINDS``) run through one compiled copy of each plant's
loop: the plants call :func:`twinlift.engine.laws.control_law`, which branches on ``Model.law``.
A law registered in :data:`CONTROLLERS` under another name (an extension point; the tests
register two) gets compiled copies of the plant with that law bound as ``controller_law``
(:mod:`twinlift.engine.specialise`); a call of the law belongs in the plant functions that bind
it, not in a helper they share (a helper would keep the default law).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from twinlift.control.cooperative import cooperative_control
from twinlift.control.decoupled import decoupled_control
from twinlift.control.geometric import geometric_control
from twinlift.control.lqr import lqr_control, lqr_data
from twinlift.engine import plants
from twinlift.engine.specialise import bound_copy
from twinlift.engine.structs import PART, Plant
from twinlift.layout import CONTROLLER_KINDS, LAW_CODES, MODEL_REDUCED, V_ON
from twinlift.models.reduced import reduced_rhs

#: kind -> (compiled law, data builder ``scenario -> 1-D array`` or None for no data)
CONTROLLERS: dict[str, tuple[Callable, Callable | None]] = {
    "geometric": (geometric_control, None),
    "decoupled": (decoupled_control, None),
    "lqr": (lqr_control, lambda scenario: lqr_data(scenario, reduced_rhs)),
    "cooperative": (cooperative_control, None),
}
assert set(CONTROLLERS) == set(CONTROLLER_KINDS), "layout.CONTROLLER_KINDS and CONTROLLERS"


def bound_law(kind: str) -> tuple[str, Callable] | None:
    """``None`` for a built-in law (the plants' run-time switch flies it); for a law registered
    in :data:`CONTROLLERS` under another name, ``(suffix, law)``: the name of the compiled
    copies that run it and the function they bind as ``controller_law``."""
    if kind in LAW_CODES:
        return None
    return kind.replace("-", "_"), CONTROLLERS[kind][0]


def controller_data(scenario) -> np.ndarray:
    """The law's own data for ``scenario`` (``Model.ctrl``); empty when it has none."""
    _, build = CONTROLLERS[scenario.controller.kind]
    if build is None:
        return np.zeros(0)
    return np.ascontiguousarray(build(scenario), dtype=float).ravel()


def uses_reduced_plant(model) -> bool:
    """Whether ``model`` runs on the 24-slot reduced plant: the paper's setup (reduced model,
    point-mass quadrotors, with or without a vehicle); everything else runs the 48-slot full
    plant."""
    return model.plant == MODEL_REDUCED and not model.attitude_on


def base_plant(reduced: bool, vehicle: bool) -> Plant:
    """The plant of the built-in laws: the 24-slot reduced plant (``reduced``: the reduced model
    without the attitude layer), with the vehicle path when ``vehicle``, else the full plant."""
    if reduced:
        return plants.REDUCED_VEHICLE if vehicle else plants.REDUCED
    return plants.FULL


def plant_for(model, kind: str = "geometric", *, full: bool = False) -> Plant:
    """The plant that runs ``model`` with the control law ``kind`` (see
    :func:`uses_reduced_plant`); ``full``: the 48-slot plant in any case (the adaptive path).

    A built-in ``kind`` must be the model's own law (``Model.law``): the plant flies the law the
    model names."""
    reduced = uses_reduced_plant(model) and not full
    base = base_plant(reduced, bool(model.vehicle[V_ON] != 0.0))
    bound = bound_law(kind)
    if bound is None:
        if model.law != LAW_CODES[kind]:
            raise ValueError(f"controller {kind!r}: the model's law code is {model.law}, "
                             f"not {LAW_CODES[kind]}")
        return base
    suffix, law = bound
    if reduced:
        return Plant(f"{base.name}_{suffix}",
                     bound_copy(base.evaluate.py_func, suffix, PART, controller_law=law),
                     bound_copy(base.slope.py_func, suffix, PART, controller_law=law),
                     plants.reduced_retract, plants.reduced_separation)
    commands = bound_copy(plants.full_commands.py_func, suffix, PART, controller_law=law)
    return Plant(f"full_{suffix}",
                 bound_copy(plants.full_evaluate.py_func, suffix, PART, full_commands=commands),
                 bound_copy(plants.full_slope.py_func, suffix, PART, full_commands=commands),
                 plants.full_retract, plants.full_separation)


def law_of(kind: str) -> Callable:
    """The compiled control law of ``kind``."""
    return CONTROLLERS[kind][0]
