"""The closed-loop time loop: one compiled kernel, one Python entry point.

:func:`simulate` validates overrides, projects the initial state onto the manifold (warning by
how much, E28), samples the reference on the time grid, runs :func:`run_closed_loop` and wraps
the arrays in a :class:`twinlift.Result`. Failures are data: a fatal event stops the run at that
sample, everything before it is kept, and ``Result.status`` says ``"stopped"``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numba import njit

from twinlift.control.geometric import control_terms, error_norms_into
from twinlift.engine import driver
from twinlift.engine.compile import Compiled, compile_scenario, project_initial_state
from twinlift.errors import ScenarioError
from twinlift.events import (
    EV_CABLE_FORCE_SINGULAR,
    EV_DIVERGED,
    EV_NON_FINITE,
    EV_TENSION_NEGATIVE,
    EV_TENSION_RESTORED,
    EV_TOO_CLOSE,
    STATUS_COMPLETED,
    STATUS_NAMES,
    STATUS_STOPPED,
    decode_events,
    new_event_arrays,
    push_event,
)
from twinlift.guards import FINITE, all_finite, non_finite_quantity, worst_error
from twinlift.integrators import closed_loop_step
from twinlift.layout import (
    ERROR_SIZE,
    STATE_SIZE,
)
from twinlift.models.reduced import disturbance_terms, solve_tensions_disturbed
from twinlift.models.reduced import quadrotor_separation as _quad_distance
from twinlift.result import Result
from twinlift.scenario import Scenario

# old names, kept for imports from before the moves to events.py and engine/compile.py
_push_event = push_event
Prepared = Compiled
_prepare = compile_scenario
__all__ = ["simulate", "project_initial_state", "run_closed_loop", "OVERRIDES"]

#: slots of the carry array that a chunked run hands from one kernel call to the next
CARRY_SLACK_1 = 0
CARRY_SLACK_2 = 1
CARRY_N_EVENTS = 2
CARRY_SIZE = 3


@njit(cache=True)
def run_closed_loop(k_start, k_stop, n_steps, x, carry, dt, xd, qd, dist, ref_stride, p_ctrl,
                    p_plant, gains, ff_mode, method, min_cable_force, divergence_limit,
                    min_separation, states, inputs, tensions, errors, events_code, events_step,
                    events_index, events_value):
    """Record samples ``k_start .. k_stop−1`` of the reduced closed loop, stepping ``x`` in place.

    Sample k (time ``k dt``) records the state, the control ``u_j`` computed from it (applied over
    the step by ``euler``/``rk4-zoh``; the first-stage value for ``rk4``), the tensions of the
    tension solve with that control, and the eight error norms; then, unless ``k == n_steps``,
    the state is advanced to sample k+1. A run is one call with ``(0, n_steps + 1)`` or several
    consecutive chunks (progress bars, Ctrl-C) — the results are identical.

    Shapes: ``x`` (24,) in/out; ``carry`` (3,) in/out (slack flags, event count); ``xd, qd``
    (m, 5, 3) and ``dist`` (m, 4, 3) with sample k at row ``k * ref_stride``; outputs ``states``
    (n_steps+1, 24), ``inputs`` (n_steps+1, 2, 3), ``tensions`` (n_steps+1, 2), ``errors``
    (n_steps+1, 8); event arrays (MAX_EVENTS,).

    Returns ``(k_next, status)``: samples ``[:k_next]`` are recorded and finite; status is
    ``STATUS_STOPPED`` after a fatal event.
    """
    x_next = np.empty(STATE_SIZE)
    work = np.empty((5, STATE_SIZE))
    err = np.empty(ERROR_SIZE)
    n_events = int(carry[CARRY_N_EVENTS])
    slack_1 = carry[CARRY_SLACK_1] != 0.0
    slack_2 = carry[CARRY_SLACK_2] != 0.0
    status = STATUS_COMPLETED
    k_next = k_start
    for k in range(k_start, k_stop):
        i_ref = k * ref_stride
        terms = control_terms(x, xd[i_ref], qd[i_ref], p_ctrl, gains, ff_mode)
        n_1 = terms.C1.n
        n_2 = terms.C2.n
        if not (n_1 >= min_cable_force and n_2 >= min_cable_force):  # also catches NaN
            j, n_j = (1, n_1) if not n_1 >= min_cable_force else (2, n_2)
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_CABLE_FORCE_SINGULAR, k, j, n_j)
            status = STATUS_STOPPED
            break
        u_1 = terms.C1.u
        u_2 = terms.C2.u
        force_r, torque_r, _, _ = disturbance_terms(x, dist[i_ref])
        T_1, T_2 = solve_tensions_disturbed(x, u_1, u_2, p_plant, force_r, torque_r)
        error_norms_into(terms, err)
        bad = non_finite_quantity(u_1, u_2, T_1, T_2, err)
        if bad != FINITE:
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_NON_FINITE, k, bad, np.nan)
            status = STATUS_STOPPED
            break

        states[k] = x
        for c in range(3):
            inputs[k, 0, c] = u_1[c]
            inputs[k, 1, c] = u_2[c]
        tensions[k, 0] = T_1
        tensions[k, 1] = T_2
        errors[k] = err
        k_next = k + 1

        # taut-cable validity (reduced model): record each onset and end of T_j < 0
        if (T_1 < 0.0) != slack_1:
            slack_1 = T_1 < 0.0
            code = EV_TENSION_NEGATIVE if slack_1 else EV_TENSION_RESTORED
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, code, k, 1, T_1)
        if (T_2 < 0.0) != slack_2:
            slack_2 = T_2 < 0.0
            code = EV_TENSION_NEGATIVE if slack_2 else EV_TENSION_RESTORED
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, code, k, 2, T_2)

        worst = worst_error(err)
        if err[worst] > divergence_limit:
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_DIVERGED, k, worst, err[worst])
            status = STATUS_STOPPED
            break
        if min_separation > 0.0:
            separation = _quad_distance(x, p_plant)
            if separation < min_separation:
                n_events = push_event(events_code, events_step, events_index, events_value,
                                      n_events, EV_TOO_CLOSE, k, 0, separation)
                status = STATUS_STOPPED
                break
        if k == n_steps:
            break

        closed_loop_step(method, x, i_ref, dt, xd, qd, dist, p_ctrl, p_plant, gains, ff_mode,
                         u_1, u_2, T_1, T_2, work, x_next)
        if not all_finite(x_next):
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_NON_FINITE, k + 1, 0, np.nan)
            status = STATUS_STOPPED
            break
        x[:] = x_next
    carry[CARRY_SLACK_1] = 1.0 if slack_1 else 0.0
    carry[CARRY_SLACK_2] = 1.0 if slack_2 else 0.0
    carry[CARRY_N_EVENTS] = n_events
    return k_next, status


#: keyword overrides of simulate() -> dotted scenario path
OVERRIDES = {
    "integrator": "solver.integrator",
    "dt": "solver.dt",
    "duration": "solver.duration",
    "divergence_limit": "solver.divergence_limit",
    "feedforward": "controller.feedforward",
}


def simulate(scenario: Scenario, *, integrator: str | None = None, dt: float | None = None,
             duration: float | None = None, divergence_limit: float | None = None,
             feedforward: str | None = None, progress: bool | None = None,
             raise_on_failure: bool = False) -> Result:
    """Simulate the closed loop of a scenario; keyword options override the scenario's own.

    Parameters
    ----------
    scenario : Scenario
    integrator : {"euler", "rk4-zoh", "rk4"}, optional
    dt, duration : float, optional
        Step and horizon (s).
    divergence_limit : float, optional
        The run stops when any error norm exceeds it.
    feedforward : {"exact", "no-cable-acceleration", "none"}, optional
    progress : bool, optional
        Show a tqdm progress bar; by default only for runs expected to last over ~2 s.
    raise_on_failure : bool
        Raise ``RuntimeError`` (with the event message) instead of returning a stopped Result.

    Returns
    -------
    Result
        Time series, events and status: ``"completed"``; ``"stopped"`` when a fatal event ended
        the run (the samples before it are kept); ``"interrupted"`` after Ctrl-C (the samples
        computed so far are kept).
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"scenario: expected a twinlift.Scenario, got {type(scenario).__name__}")
    given = {"integrator": integrator, "dt": dt, "duration": duration,
             "divergence_limit": divergence_limit, "feedforward": feedforward}
    changes = {OVERRIDES[k]: v for k, v in given.items() if v is not None}
    sc = scenario.replace(changes) if changes else scenario
    from twinlift.stability import check_step

    step_hint = check_step(sc)  # warns (StepSizeWarning) when dt exceeds the stability estimate

    if sc.solver.adaptive:
        from twinlift.stiff import simulate_stiff

        result = simulate_stiff(sc, compile_scenario(sc), progress)
    elif sc.model != "reduced" or sc.attitude.enabled:
        from twinlift.full_loop import simulate_full

        result = simulate_full(sc, compile_scenario(sc), progress)
    else:
        result = _simulate_reduced(sc, compile_scenario(sc), progress)
    if step_hint is not None:
        result = _with_hint(result, step_hint)
    if raise_on_failure and not result.ok:
        raise RuntimeError(result.failure_message() or f"run {result.status}")
    return result


def _with_hint(result: Result, hint: str) -> Result:
    """``result`` with ``hint`` appended to the message of each fatal event."""
    if not any(e.fatal for e in result.events):
        return result
    events = tuple(dataclasses.replace(e, message=f"{e.message} {hint}") if e.fatal else e
                   for e in result.events)
    return dataclasses.replace(result, events=events, _cache={})


def _simulate_reduced(sc: Scenario, prep: Compiled, progress: bool | None) -> Result:
    """The paper's configuration: reduced plant, thrust forces applied as commanded."""
    solver = sc.solver
    n_steps = prep.n_steps
    x = prep.x0.copy()
    t, ref_stride, xd, qd, dist = prep.t, prep.ref_stride, prep.xd, prep.qd, prep.dist
    p_ctrl, params, gains = prep.p_ctrl, prep.params, prep.gains
    states = np.empty((n_steps + 1, STATE_SIZE))
    inputs = np.empty((n_steps + 1, 2, 3))
    tensions = np.empty((n_steps + 1, 2))
    errors = np.empty((n_steps + 1, ERROR_SIZE))
    ev_code, ev_step, ev_index, ev_value = new_event_arrays()
    carry = np.zeros(CARRY_SIZE)

    def run_chunk(k_start, k_stop):
        return run_closed_loop(
            k_start, k_stop, n_steps, x, carry, solver.dt, xd, qd, dist, ref_stride, p_ctrl,
            params, gains, sc.controller.feedforward_code, solver.integrator_code,
            sc.controller.min_cable_force, solver.divergence_limit, solver.min_separation,
            states, inputs, tensions, errors, ev_code, ev_step, ev_index, ev_value)

    n_samples, status_code = driver.run_in_chunks(run_chunk, n_steps + 1, progress, sc.name)
    n_events = int(carry[CARRY_N_EVENTS])
    return Result(
        scenario=sc,
        t=t[:n_samples],
        state=states[:n_samples],
        inputs=inputs[:n_samples],
        tensions=tensions[:n_samples],
        error_array=errors[:n_samples],
        reference_array=prep.reference_at_samples(n_samples),
        events=(events := decode_events(ev_code, ev_step, ev_index, ev_value, n_events,
                                        solver.dt)),
        status=STATUS_NAMES[status_code],
        events_dropped=n_events - len(events),
    )
