"""Implicit and adaptive integration of the closed loop with SciPy (``radau``, ``lsoda``).

For small cable ε the elastic model is stiff: its fast modes decay at rates ~ c̄ a_i/ε (§2.2), so
an explicit method needs ``dt`` proportional to ε. ``solve_ivp`` with ``Radau`` (implicit,
order 5, L-stable) or ``LSODA`` (switches between Adams and BDF) steps over the boundary layer
with steps set by accuracy instead. The right-hand side is the compiled closed loop
(:func:`twinlift.engine.plants.closed_loop_derivative`) with the scenario's control law
(``Model.law``, :mod:`twinlift.engine.laws`); the reference is evaluated at each
requested time. The samples on the time grid then go through the one loop in replay mode: the
same evaluate, guards and recorder as the fixed-step methods. The attitude layer is not
supported here: its desired rates come from backward differences of samples, which an adaptive
method does not have.

Use ``rk4`` with a small step for moderate ε (it is much faster per step); use ``radau`` when
ε is so small that the RK4 step would be tiny, or to cross-check a fixed-step run.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.integrate import solve_ivp

from twinlift.engine import driver
from twinlift.engine.compile import initial_full_state
from twinlift.engine.controllers import bound_law
from twinlift.engine.plants import closed_loop_derivative, full_retract, make_workspace
from twinlift.engine.series import run_series
from twinlift.errors import ScenarioError
from twinlift.events import (
    EV_SOLVER_FAILED,
    EVENT_KINDS,
    STATUS_COMPLETED,
    STATUS_INTERRUPTED,
    STATUS_STOPPED,
    Event,
)
from twinlift.layout import FULL_SIZE, STATE_SIZE


def simulate_stiff(sc, prep, progress=None):
    """Integrate with ``solve_ivp`` (``sc.solver.integrator`` = ``radau`` or ``lsoda``).

    Output on the same time grid as the fixed-step methods (``dt`` sets the recording interval,
    not the step); ``solver.rtol`` and ``solver.atol`` set the accuracy.
    """
    if sc.attitude.enabled:
        raise ScenarioError(f"solver.integrator = {sc.solver.integrator!r}: the adaptive "
                            "integrators do not support the attitude layer (its desired rates "
                            "come from backward differences of samples); use rk4",
                            field="solver.integrator")
    if bound_law(prep.controller) is not None:
        raise ScenarioError(f"controller.kind = {prep.controller!r}: the adaptive integrators "
                            "fly the built-in laws only (a registered law runs in compiled "
                            "copies of the fixed-step loops); use rk4",
                            field="controller.kind")
    solver = sc.solver
    model, opts = prep.model, prep.options
    ws = make_workspace(FULL_SIZE, np.zeros((0, FULL_SIZE)))
    X0 = initial_full_state(sc, prep)
    plant = slice(0, STATE_SIZE)
    X_full = np.zeros(FULL_SIZE)
    dX = np.empty(FULL_SIZE)
    position, attitude = sc.reference.position, sc.reference.attitude
    disturbed = sc.disturbance.active

    def fun(t, y):
        X_full[plant] = y
        full_retract(model, X_full)  # the rhs assumes unit q_r
        xd_row = position.evaluate(np.array([t]), 4)[0]
        qd_row = attitude.evaluate(np.array([t]), 4)[0]
        dist_row = sc.disturbance.sample(np.array([t]))[0] if disturbed else np.zeros((4, 3))
        closed_loop_derivative(model, opts, X_full, xd_row, qd_row, dist_row, ws, dX)
        return dX[plant].copy()

    method = {"radau": "Radau", "lsoda": "LSODA"}[solver.integrator]
    # integrate segment by segment (CHUNK samples each): Ctrl-C keeps the finished segments
    segments = []
    status_code = STATUS_COMPLETED
    failure = None
    y0 = X0[plant]
    start = 0
    try:
        while start < prep.t.size - 1:
            stop = min(prep.t.size - 1, start + driver.CHUNK)
            t_eval = prep.t[start:stop + 1]
            sol = solve_ivp(fun, (t_eval[0], t_eval[-1]), y0, method=method, t_eval=t_eval,
                            rtol=solver.rtol, atol=solver.atol)
            if not sol.success:
                status_code = STATUS_STOPPED
                failure = (start + sol.y.shape[1], sol.message)
                segments.append(sol.y.T if not segments else sol.y.T[1:])
                break
            segments.append(sol.y.T if not segments else sol.y.T[1:])
            y0 = sol.y[:, -1]
            start = stop
    except KeyboardInterrupt:
        status_code = STATUS_INTERRUPTED
    Y = np.concatenate(segments) if segments else np.empty((0, STATE_SIZE))
    Xs = np.zeros((Y.shape[0], FULL_SIZE))
    Xs[:, plant] = Y
    for row in Xs:
        full_retract(model, row)
    result = run_series(sc, prep, False, given=Xs)
    if result.status != "completed" or status_code == STATUS_INTERRUPTED:
        status = result.status if result.status != "completed" else "interrupted"
        return dataclasses.replace(result, status=status, _cache={})
    if status_code == STATUS_STOPPED and failure is not None:
        step, message = failure
        kind, fatal = EVENT_KINDS[EV_SOLVER_FAILED]
        event = Event(kind, step * solver.dt, step, 0, float("nan"), fatal,
                      f"{solver.integrator} failed at t = {step * solver.dt:.6g} s: {message}")
        return dataclasses.replace(result, events=(*result.events, event), status="stopped",
                                   _cache={})
    return result
