"""The one closed-loop time loop, for single runs, batches and the adaptive path's replay.

One step is ``plant.evaluate → guards → recorder → plant.advance``::

    for k in k_start .. k_stop−1:
        sample = evaluate(X at t_k)              controller (+ attitude layer), tensions, norms
        fault_before_record → stop               singular cable force, plant problem, non-finite
        record(out, k, ...)                       series | metrics (+ traces)
        cable transitions → events                slack / taut, negative-tension onsets
        fault_after_record → stop                 divergence, minimum separation
        advance(X)                                integrator stages over plant.slope, retraction
        non-finite next state → stop

The plant (:mod:`twinlift.engine.plants`) and the recorder (:mod:`twinlift.engine.record`) are
module-level compiled functions that the loop calls by global name; :func:`loop_for` compiles
one copy of the loop per plant with those names bound (:mod:`twinlift.engine.specialise`), each
cached on disk, and nothing of the elastic or attitude code enters the paper's reduced run. The
recorder (series or running metrics) and the control law are data of the call (the recording's
mode, ``Model.law``), not copies.
A run is one call over ``[0, n_steps + 1)`` or several consecutive chunks (progress bar,
Ctrl-C): the state, the workspace and the ``carry`` go from one chunk to the next, and the
results are the same bits.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from twinlift.disturbances import hold_interval, random_ball_value
from twinlift.engine.borrow import borrowed
from twinlift.engine.plants import PART, new_workspace, queue_length
from twinlift.engine.record import (
    C_FATAL_CODE,
    C_FATAL_INDEX,
    C_FATAL_STEP,
    C_FATAL_VALUE,
    C_FIRST_NEGATIVE,
    C_LIMITS_1,
    C_N_EVENTS,
    C_N_NEGATIVE,
    C_N_RECORDED,
    C_SLACK_1,
    C_SLACK_2,
    CARRY_SIZE,
    finish_metrics,
    metrics_recording,
    new_accumulator,
    record,
)
from twinlift.engine.specialise import bound_copy
from twinlift.engine.structs import Model, Signals, Workspace
from twinlift.events import (
    EV_CABLE_SLACK,
    EV_CABLE_TAUT,
    EV_LIMIT_ACTIVE,
    EV_LIMIT_RELEASED,
    EV_NON_FINITE,
    EV_TENSION_NEGATIVE,
    EV_TENSION_RESTORED,
    STATUS_COMPLETED,
    STATUS_STOPPED,
    push_event,
)
from twinlift.guards import (
    all_finite,
    cable_state_update,
    fault_after_record,
    fault_before_record,
)
from twinlift.layout import CMD_SATURATED, INT_EULER, INT_REPLAY, V_ON

__all__ = ["run_loop", "loop_for", "advance_for", "disturbance_rows", "run_rows", "rows_call",
           "Workspace"]

# the parts the loop calls by name: bound per plant in each compiled copy
# (loop_for, advance_for, _rows_kernel); the source functions below are never compiled unbound
plant_evaluate = plant_slope = plant_retract = plant_separation = plant_advance = None
recorder = metrics_loop = row_kernel = None


@njit(cache=True, nogil=True, inline="always")
def disturbance_rows(sig, k, i_ref, n_steps, dt, local):
    """The disturbance rows of sample k and its RK4 stages: ``(array, row of t_k)``.

    Shared signals are read on the grid; random channels drawn per sample (batches) are computed
    from the counter hash of ``sig.sample_seed`` into ``local`` (3, 4, 3) — the values
    :func:`twinlift.disturbances.random_disturbance_samples` gives a single run.
    """
    any_random = False
    for c in range(4):
        if sig.random[c] != 0:
            any_random = True
    if not any_random:
        return sig.dist, i_ref
    rows = 1 if (sig.stride == 1 or k == n_steps) else 3
    t_ref_step = dt / sig.stride
    for r in range(rows):
        t_row = np.float64(i_ref + r) * t_ref_step
        for c in range(4):
            if sig.random[c] != 0:
                v = random_ball_value(sig.sample_seed, sig.channel_seed[c], c,
                                      hold_interval(t_row, sig.hold[c]), sig.bound[c])
                local[r, c, 0] = v[0]
                local[r, c, 1] = v[1]
                local[r, c, 2] = v[2]
            else:
                for e in range(3):
                    local[r, c, e] = sig.dist[i_ref + r, c, e]
    return local, 0


def _advance(model, opts, sig, X, k, i_ref, dist, r0, ws, sample):
    """``ws.X_next`` = the state at sample k+1, retracted: explicit Euler, classical RK4 over
    ``slope`` (stage s from ``X + c_s dt k_{s−1}``, c = (1/2, 1/2, 1), reference and
    disturbances at t + h/2 and t + h), or the next given state (a replay)."""
    X_next = ws.X_next
    n_state = X.size
    if opts.method == INT_REPLAY:
        for n in range(n_state):
            X_next[n] = ws.given[k + 1, n]
        return
    slopes = ws.slopes
    dt = opts.dt
    stage = ws.stage
    # one call site of plant_slope: it is inlined, and the full plant's holds the controller
    for s in range(1 if opts.method == INT_EULER else 4):
        at = X
        step = 0
        if s > 0:
            h = dt if s == 3 else 0.5 * dt
            step = 2 if s == 3 else 1
            for n in range(n_state):
                stage[n] = X[n] + h * slopes[s - 1, n]
            at = stage
        plant_slope(model, opts, X, at, s, sig.xd, sig.qd, i_ref + step, dist[r0 + step], ws,
                    sample, slopes[s])
    if opts.method == INT_EULER:
        for n in range(n_state):
            X_next[n] = X[n] + dt * slopes[0, n]
    else:
        sixth = dt / 6.0
        for n in range(n_state):
            X_next[n] = X[n] + sixth * (slopes[0, n] + 2.0 * slopes[1, n] + 2.0 * slopes[2, n]
                                        + slopes[3, n])
    plant_retract(model, X_next)


@njit(cache=True, nogil=True, inline="always")
def stop_run(events, carry, n_events, code, step, index, value):
    """Push the fatal event and keep it in the carry; returns the new event count (also the
    step of engines twinlift does not own, ``twinlift.mujoco``)."""
    carry[C_FATAL_CODE] = code
    carry[C_FATAL_STEP] = step
    carry[C_FATAL_INDEX] = index
    carry[C_FATAL_VALUE] = value
    return push_event(events[0], events[1], events[2], events[3], n_events, code, step, index,
                      value)


@njit(cache=True, nogil=True, inline="always")
def limit_transitions(events, carry, n_events, k, ws):
    """``[vehicle]``: an event per quadrotor when limits become active (``EV_LIMIT_ACTIVE``) or
    inactive (``EV_LIMIT_RELEASED``) in the command applied at sample k, its value the flags
    that changed; returns the new event count (``carry[C_LIMITS_j]`` holds the flags)."""
    for j in range(2):
        now = int(ws.act_state[2, j, CMD_SATURATED])
        before = int(carry[C_LIMITS_1 + j])
        if now == before:
            continue
        carry[C_LIMITS_1 + j] = now
        if now & ~before:
            n_events = push_event(events[0], events[1], events[2], events[3], n_events,
                                  EV_LIMIT_ACTIVE, k, j + 1, float(now & ~before))
        if before & ~now:
            n_events = push_event(events[0], events[1], events[2], events[3], n_events,
                                  EV_LIMIT_RELEASED, k, j + 1, float(before & ~now))
    return n_events


@njit(cache=True, nogil=True, inline="always")
def cable_transition(events, carry, n_events, slot, k, j, T, tension_only):
    """Slack / taut (tension-only) or negative / positive tension events of cable j; returns
    the new event count (``carry[slot]`` holds the cable's state)."""
    now, changed, n_negative, first_negative = cable_state_update(
        True, T, tension_only, carry[slot] != 0.0, np.int64(carry[C_N_NEGATIVE]),
        np.int64(carry[C_FIRST_NEGATIVE]), k)
    if not changed:
        return n_events
    carry[slot] = 1.0 if now else 0.0
    carry[C_N_NEGATIVE] = n_negative
    carry[C_FIRST_NEGATIVE] = first_negative
    on_code = EV_CABLE_SLACK if tension_only else EV_TENSION_NEGATIVE
    off_code = EV_CABLE_TAUT if tension_only else EV_TENSION_RESTORED
    return push_event(events[0], events[1], events[2], events[3], n_events,
                      on_code if now else off_code, k, j, T)


def _run_loop(model, opts, sig, X, k_start, k_stop, ws, out, carry, events):
    """Record samples ``k_start .. k_stop−1``, stepping ``X`` in place (see the module).

    ``carry`` (CARRY_SIZE,) in/out: slack flags, event counts, the fatal event, samples
    recorded; ``events`` = (codes, steps, indices, values) buffers (:func:`push_event`; one slot
    keeps just the fatal event). Returns ``(k_next, status)``: samples ``[:k_next]`` are
    recorded and finite; status is ``STATUS_STOPPED`` after a fatal event.
    """
    # the caller owns every argument for the whole call: no reference counting inside
    # (engine/borrow.py: the paper's Euler run took 1.7x as long with it)
    model, sig, X, ws, out, carry, events = borrowed((model, sig, X, ws, out, carry, events))
    n_events = np.int64(carry[C_N_EVENTS])
    status = STATUS_COMPLETED
    k_next = k_start
    n_steps = opts.n_steps
    for k in range(k_start, k_stop):
        i_ref = k * sig.stride
        dist, r0 = disturbance_rows(sig, k, i_ref, n_steps, opts.dt, ws.dist_local)
        sample = plant_evaluate(model, opts, X, sig.xd[i_ref], sig.qd[i_ref], dist[r0], ws)
        code, index, value = fault_before_record(
            sample.n_1, sample.n_2, sample.problem, sample.index, sample.value, ws.forces,
            ws.moments, sample.T_1, sample.T_2, ws.err, opts.min_cable_force, model.attitude_on)
        if code != 0:
            n_events = stop_run(events, carry, n_events, code, k, index, value)
            status = STATUS_STOPPED
            break
        recorder(out, k, model, X, sample, ws)
        k_next = k + 1
        n_events = cable_transition(events, carry, n_events, C_SLACK_1, k, 1, sample.T_1,
                               model.tension_only)
        n_events = cable_transition(events, carry, n_events, C_SLACK_2, k, 2, sample.T_2,
                               model.tension_only)
        if model.vehicle[V_ON] != 0.0:
            n_events = limit_transitions(events, carry, n_events, k, ws)
        gap = plant_separation(model, X, ws) if opts.min_separation > 0.0 else np.inf
        code, index, value = fault_after_record(ws.err, opts.divergence_limit,
                                                opts.min_separation, gap)
        if code != 0:
            n_events = stop_run(events, carry, n_events, code, k, index, value)
            status = STATUS_STOPPED
            break
        if k == n_steps:
            break
        plant_advance(model, opts, sig, X, k, i_ref, dist, r0, ws, sample)
        if not all_finite(ws.X_next):
            n_events = stop_run(events, carry, n_events, EV_NON_FINITE, k + 1, 0, np.nan)
            status = STATUS_STOPPED
            break
        for n in range(X.size):
            X[n] = ws.X_next[n]
    carry[C_N_EVENTS] = n_events
    if k_next > carry[C_N_RECORDED]:
        carry[C_N_RECORDED] = k_next
    return k_next, status


# =============================================================================================
# batches: one scenario per thread, each through the very loop of a single run
# =============================================================================================


def _row(model0, opts, sig0, i, X0, p_plant, p_ctrl, gains, cable, vehicle, sample_seed,
         bound, settle_fraction, tolerance, criteria, trace_slot, trace_every, tr_state,
         tr_err, tr_tension, tr_thrust, metrics, imetrics):
    m = model0
    model = Model(m.plant, m.attitude_on, m.tension_only, p_plant[i], p_ctrl[i], gains[i],
                  m.ff_mode, cable[i, 0], cable[i, 1], m.att, m.J_Q, m.ctrl, vehicle[i], m.law)
    g = sig0
    sig = Signals(g.xd, g.qd, g.dist, g.stride, g.random, g.hold, bound[i], g.channel_seed,
                  sample_seed[i])
    X = X0[i].copy()
    ws = new_workspace(X.size, np.zeros((0, X.size)), queue_length(model))
    carry = np.zeros(CARRY_SIZE)
    carry[C_FIRST_NEGATIVE] = -1.0
    carry[C_FATAL_VALUE] = np.nan
    events = (np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64),
              np.zeros(1, dtype=np.int64), np.zeros(1))
    slot = trace_slot[i]
    every = trace_every if slot >= 0 else 0
    s = slot if slot >= 0 else 0
    acc = new_accumulator()
    out = metrics_recording(acc, settle_fraction, tolerance, np.int64(every), tr_state[s],
                            tr_err[s], tr_tension[s], tr_thrust[s], criteria)
    # int64 arguments, not the literal 0: the loop has the signature of a single run's call
    # (one compiled copy serves both; tests/test_compiled_copies.py)
    _, status = metrics_loop(model, opts, sig, X, np.int64(0), np.int64(opts.n_steps + 1), ws,
                             out, carry, events)
    finish_metrics(acc, carry, opts.dt, status, metrics[i], imetrics[i])


def _rows_parallel(model0, opts, sig0, X0, p_plant, p_ctrl, gains, cable, vehicle, sample_seed,
                   bound, settle_fraction, tolerance, criteria, trace_slot, trace_every, tr_state,
                   tr_err, tr_tension, tr_thrust, metrics, imetrics):
    for i in prange(X0.shape[0]):
        # the row index as int64, as in _rows_serial (a prange index is uint64): one _row
        row_kernel(model0, opts, sig0, np.int64(i), X0, p_plant, p_ctrl, gains, cable, vehicle,
                   sample_seed, bound, settle_fraction, tolerance, criteria, trace_slot,
                   trace_every, tr_state, tr_err, tr_tension, tr_thrust, metrics, imetrics)


def _rows_serial(model0, opts, sig0, X0, p_plant, p_ctrl, gains, cable, vehicle, sample_seed,
                 bound, settle_fraction, tolerance, criteria, trace_slot, trace_every, tr_state,
                 tr_err, tr_tension, tr_thrust, metrics, imetrics):
    for i in range(X0.shape[0]):
        row_kernel(model0, opts, sig0, i, X0, p_plant, p_ctrl, gains, cable, vehicle,
                   sample_seed, bound, settle_fraction, tolerance, criteria, trace_slot,
                   trace_every, tr_state, tr_err, tr_tension, tr_thrust, metrics, imetrics)


# =============================================================================================
# the compiled copies: one per plant (and recorder)
# =============================================================================================


#: Numba options of the loop copies. Not ``_nrt=False`` (the loop borrows its arguments
#: instead, :mod:`twinlift.engine.borrow`): Numba compiles the non-inlined callees of such a
#: loop without NRT too and caches them under the same key as their NRT versions, and NRT code
#: that later links such a copy from the cache (``tl.Controller``, any NRT caller) corrupts the
#: heap ("malloc(): unaligned tcache chunk detected"; reproduced by running ``simulate`` and
#: then ``Controller.step`` in two fresh processes; ``tests/test_engine.py``).
LOOP = {"cache": True, "nogil": True}


def advance_for(plant):
    """The compiled :func:`_advance` of ``plant`` (a :data:`twinlift.engine.plants.Plant`)."""
    return bound_copy(_advance, plant.name, PART, plant_slope=plant.slope,
                      plant_retract=plant.retract)


def loop_for(plant):
    """The compiled loop of ``plant``: one copy serves every recorder
    (:func:`twinlift.engine.record.record` reads the recording's mode) and every built-in law
    (:mod:`twinlift.engine.laws`)."""
    return bound_copy(_run_loop, plant.name, LOOP, plant_evaluate=plant.evaluate,
                      plant_separation=plant.separation, plant_advance=advance_for(plant),
                      recorder=record)


def run_loop(plant, model, opts, sig, X, k_start, k_stop, ws, out, carry, events):
    """Record samples ``k_start .. k_stop−1`` of ``plant`` into the recording ``out``
    (:func:`twinlift.engine.record.series_recording`, ``metrics_recording``), stepping ``X`` in
    place (see the module). ``carry`` (CARRY_SIZE,) in/out: slack flags, event counts, the
    fatal event, samples recorded; ``events`` = (codes, steps, indices, values) buffers
    (:func:`push_event`; a single slot keeps just the fatal event). Returns
    ``(k_next, status)``: samples ``[:k_next]`` are recorded and finite; status is
    ``STATUS_STOPPED`` after a fatal event."""
    return loop_for(plant)(model, opts, sig, X, k_start, k_stop, ws, out, carry, events)


def _rows_kernel(plant, parallel):
    row = bound_copy(_row, plant.name, metrics_loop=loop_for(plant))
    if parallel:
        return bound_copy(_rows_parallel, plant.name,
                          {"cache": True, "nogil": True, "parallel": True}, row_kernel=row)
    return bound_copy(_rows_serial, plant.name, row_kernel=row)


def rows_call(plant, model0, opts, sig0, X0, p_plant, p_ctrl, gains, cable, vehicle,
              sample_seed, bound, settle_fraction, tolerance, criteria, trace_slot, trace_every,
              traces, metrics, imetrics, *, parallel=True):
    """``(kernel, args)``: the compiled rows kernel of :func:`run_rows` and the arguments it
    is called with (``twinlift.engine.notice.prepare`` compiles it for them first)."""
    return _rows_kernel(plant, parallel), (
        model0, opts, sig0, X0, p_plant, p_ctrl, gains, cable, vehicle, sample_seed, bound,
        float(settle_fraction), float(tolerance), criteria, trace_slot, int(trace_every),
        *traces, metrics, imetrics)


def run_rows(plant, model0, opts, sig0, X0, p_plant, p_ctrl, gains, cable, vehicle, sample_seed,
             bound, settle_fraction, tolerance, criteria, trace_slot, trace_every, traces, metrics,
             imetrics, *, parallel=True):
    """Every row ``i`` of the (N, ·) inputs through the loop of ``plant`` with the metrics
    recorder (parallel over rows on Numba threads, or on the calling thread).

    Per row: the initial plant state ``X0`` (N, 24 or 48), plant and controller parameters
    (N, 6), gains (N, 8), cable stiffness and damping ``cable`` (N, 2), the vehicle and sensor
    options ``vehicle`` (N, VEH_SIZE), the random-disturbance seed (N,) and bounds (N, 4); the
    rest of ``model0`` and ``sig0`` is shared (``model0`` decides the plant: a vehicle row
    needs ``model0.vehicle[V_ON] = 1``). Each row is computed by one thread from its own
    inputs, so the bits do not depend on the threads."""
    kernel, args = rows_call(plant, model0, opts, sig0, X0, p_plant, p_ctrl, gains, cable,
                             vehicle, sample_seed, bound, settle_fraction, tolerance, criteria,
                             trace_slot, trace_every, traces, metrics, imetrics,
                             parallel=parallel)
    kernel(*args)
