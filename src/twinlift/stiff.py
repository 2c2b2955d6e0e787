"""Implicit and adaptive integration of the closed loop with SciPy (``radau``, ``lsoda``).

For small cable ε the elastic model is stiff: its fast modes decay at rates ~ c̄ a_i/ε (§2.2), so
an explicit method needs ``dt`` proportional to ε. ``solve_ivp`` with ``Radau`` (implicit,
order 5, L-stable) or ``LSODA`` (switches between Adams and BDF) steps over the boundary layer
with steps set by accuracy instead. The right-hand side is the compiled closed loop
(:func:`twinlift.full_loop.control` + :func:`twinlift.full_loop.plant_rhs`); the reference is
evaluated at each requested time. The attitude layer is not supported here: its desired rates
come from backward differences of samples, which an adaptive method does not have.

Use ``rk4`` with a small step for moderate ε (it is much faster per step); use ``radau`` when
ε is so small that the RK4 step would be tiny, or to cross-check a fixed-step run.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from twinlift.control.geometric import error_norms_into
from twinlift.engine import driver
from twinlift.engine.compile import initial_full_state
from twinlift.errors import ScenarioError
from twinlift.events import (
    EV_CABLE_FORCE_SINGULAR,
    EV_CABLE_SLACK,
    EV_CABLE_TAUT,
    EV_DIVERGED,
    EV_NON_FINITE,
    EV_SOLVER_FAILED,
    EV_TENSION_NEGATIVE,
    EV_TENSION_RESTORED,
    EV_TOO_CLOSE,
    EVENT_KINDS,
    STATUS_COMPLETED,
    STATUS_INTERRUPTED,
    STATUS_NAMES,
    STATUS_STOPPED,
    Event,
    decode_events,
    new_event_arrays,
    push_event,
)
from twinlift.full_loop import _separation, control, plant_rhs, retract_full
from twinlift.geometry import vec
from twinlift.guards import FINITE, non_finite_quantity, worst_error
from twinlift.layout import ERROR_SIZE, FULL_SIZE, MODELS, STATE_SIZE

_NO_ATTITUDE = np.zeros(8)
_NO_J_Q = np.eye(3)


@njit(cache=True)
def closed_loop_derivative(model, X, xd_row, qd_row, dist_row, p_ctrl, p_plant, gains, ff_mode,
                           k, c, tension_only, out):
    """``dX/dt`` (48,) of the closed loop without the attitude layer; returns the tensions."""
    xm = np.empty(STATE_SIZE)
    cables = np.empty((2, 2))
    R_d = np.zeros((2, 3, 3))
    forces = np.zeros((2, 3))
    moments = np.zeros((2, 3))
    rates = np.zeros((2, 2, 3))
    control(model, False, X, xd_row, qd_row, p_ctrl, p_plant, gains, ff_mode, _NO_ATTITUDE,
            _NO_J_Q, rates, xm, cables, R_d, forces, moments)
    return plant_rhs(model, False, X, forces, moments, p_plant, k, c, tension_only, dist_row,
                     _NO_J_Q, out)


@njit(cache=True)
def record_samples(model, Xs, xd, qd, dist, p_ctrl, p_plant, gains, ff_mode, k, c, tension_only,
                   min_cable_force, divergence_limit, min_separation, states, plant_states,
                   inputs, tensions, errors, cables_out, events_code, events_step, events_index,
                   events_value):
    """Controller outputs, tensions and errors at given states ``Xs`` (n, 48); events.

    The same guards as the fixed-step loops: singular cable force, non-finite values,
    divergence and minimum separation stop the record at that sample (a diverged or too-close
    sample is kept, as there). Returns ``(n_valid, n_events, status)``.
    """
    xm = np.empty(STATE_SIZE)
    cables = np.empty((2, 2))
    R_d = np.zeros((2, 3, 3))
    forces = np.zeros((2, 3))
    moments = np.zeros((2, 3))
    rates = np.zeros((2, 2, 3))
    dX = np.empty(FULL_SIZE)
    err = np.empty(ERROR_SIZE)
    n_events = 0
    slack = np.zeros(2, dtype=np.bool_)
    for i in range(Xs.shape[0]):
        X = Xs[i]
        terms, _, _, _ = control(model, False, X, xd[i], qd[i], p_ctrl, p_plant, gains, ff_mode,
                                 _NO_ATTITUDE, _NO_J_Q, rates, xm, cables, R_d, forces, moments)
        if not (terms.C1.n >= min_cable_force and terms.C2.n >= min_cable_force):
            j, n_j = (1, terms.C1.n) if not terms.C1.n >= min_cable_force else (2, terms.C2.n)
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_CABLE_FORCE_SINGULAR, i, j, n_j)
            return i, n_events, STATUS_STOPPED
        T_1, T_2 = plant_rhs(model, False, X, forces, moments, p_plant, k, c, tension_only,
                             dist[i], _NO_J_Q, dX)
        error_norms_into(terms, err)
        bad = non_finite_quantity(vec(forces[0], 0), vec(forces[1], 0), T_1, T_2, err)
        if bad != FINITE:
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_NON_FINITE, i, bad, np.nan)
            return i, n_events, STATUS_STOPPED
        states[i] = xm
        for n in range(STATE_SIZE):
            plant_states[i, n] = X[n]
        for j in range(2):
            for cc in range(3):
                inputs[i, j, cc] = forces[j, cc]
            cables_out[i, j, 0] = cables[j, 0]
            cables_out[i, j, 1] = cables[j, 1]
        tensions[i, 0] = T_1
        tensions[i, 1] = T_2
        errors[i] = err
        for j in range(2):
            T = T_1 if j == 0 else T_2
            now = T <= 0.0 if tension_only else T < 0.0
            if now != slack[j]:
                slack[j] = now
                if tension_only:
                    code = EV_CABLE_SLACK if now else EV_CABLE_TAUT
                else:
                    code = EV_TENSION_NEGATIVE if now else EV_TENSION_RESTORED
                n_events = push_event(events_code, events_step, events_index, events_value,
                                      n_events, code, i, j + 1, T)
        worst = worst_error(err)
        if err[worst] > divergence_limit:
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_DIVERGED, i, worst, err[worst])
            return i + 1, n_events, STATUS_STOPPED
        if min_separation > 0.0:
            separation = _separation(model, X, xm, p_plant)
            if separation < min_separation:
                n_events = push_event(events_code, events_step, events_index, events_value,
                                      n_events, EV_TOO_CLOSE, i, 0, separation)
                return i + 1, n_events, STATUS_STOPPED
    return Xs.shape[0], n_events, STATUS_COMPLETED


def simulate_stiff(sc, prep, progress=None):
    """Integrate with ``solve_ivp`` (``sc.solver.integrator`` = ``radau`` or ``lsoda``).

    Output on the same time grid as the fixed-step methods (``dt`` sets the recording interval,
    not the step); ``solver.rtol`` and ``solver.atol`` set the accuracy.
    """
    from twinlift.result import Result

    if sc.attitude.enabled:
        raise ScenarioError(f"solver.integrator = {sc.solver.integrator!r}: the adaptive "
                            "integrators do not support the attitude layer (its desired rates "
                            "come from backward differences of samples); use rk4",
                            field="solver.integrator")
    solver = sc.solver
    model = MODELS[sc.model]
    k, c = sc.cable.stiffness_and_damping(sc.params.m_Q)
    tension_only = sc.cable.tension_only
    ff = sc.controller.feedforward_code
    X0 = initial_full_state(sc, prep)
    plant = slice(0, STATE_SIZE)
    X_full = np.zeros(FULL_SIZE)
    dX = np.empty(FULL_SIZE)
    position, attitude = sc.reference.position, sc.reference.attitude
    disturbed = sc.disturbance.active

    def fun(t, y):
        X_full[plant] = y
        retract_full(model, False, X_full)  # the rhs assumes unit q_r
        xd_row = position.evaluate(np.array([t]), 4)[0]
        qd_row = attitude.evaluate(np.array([t]), 4)[0]
        dist_row = sc.disturbance.sample(np.array([t]))[0] if disturbed else np.zeros((4, 3))
        closed_loop_derivative(model, X_full, xd_row, qd_row, dist_row, prep.p_ctrl,
                               prep.params, prep.gains, ff, k, c, tension_only, dX)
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
    n = Y.shape[0]
    Xs = np.zeros((n, FULL_SIZE))
    Xs[:, plant] = Y
    for row in Xs:
        retract_full(model, False, row)
    stride = prep.ref_stride
    xd = np.ascontiguousarray(prep.xd[: n * stride: stride])
    qd = np.ascontiguousarray(prep.qd[: n * stride: stride])
    dist = np.ascontiguousarray(prep.dist[: n * stride: stride])
    states = np.empty((n, STATE_SIZE))
    plant_states = np.empty((n, STATE_SIZE))
    inputs = np.empty((n, 2, 3))
    tensions = np.empty((n, 2))
    errors = np.empty((n, ERROR_SIZE))
    cables = np.empty((n, 2, 2))
    events = new_event_arrays()
    n_valid, n_events, record_status = record_samples(
        model, Xs, xd, qd, dist, prep.p_ctrl, prep.params, prep.gains, ff, k, c, tension_only,
        sc.controller.min_cable_force, solver.divergence_limit, solver.min_separation, states,
        plant_states, inputs, tensions, errors, cables, *events)
    decoded = decode_events(*events, n_events, solver.dt)
    if record_status != STATUS_COMPLETED:
        status_code = STATUS_STOPPED
    elif failure is not None:
        step, message = failure
        kind, fatal = EVENT_KINDS[EV_SOLVER_FAILED]
        decoded = (*decoded, Event(kind, step * solver.dt, step, 0, float("nan"), fatal,
                                   f"{solver.integrator} failed at t = "
                                   f"{step * solver.dt:.6g} s: {message}"))
    elastic = sc.model == "elastic"
    return Result(
        scenario=sc, t=prep.t[:n_valid], state=states[:n_valid], inputs=inputs[:n_valid],
        tensions=tensions[:n_valid], error_array=errors[:n_valid],
        reference_array=prep.reference_at_samples(n_valid),
        events=decoded, status=STATUS_NAMES[status_code],
        plant_state=plant_states[:n_valid] if elastic else None,
        cables=cables[:n_valid] if elastic else None)
