"""What a run keeps: the recorder the one loop calls at every recorded sample.

What a run keeps is data, not code (as diffrax's ``SaveAt``): the loop's ``out`` argument is a
*recording* ``(mode, series, metrics)`` and :func:`record` writes sample k into the part
``mode`` names, so one compiled loop per plant serves single runs and batches:

* ``REC_SERIES`` — :func:`record_series`: every sample into time-series arrays
  (:func:`twinlift.simulate`; :func:`series_recording`);
* ``REC_METRICS`` — :func:`record_metrics`: running metrics with memory independent of the
  number of steps, and optionally every ``trace_every``-th sample
  (:func:`twinlift.simulate_batch`; :func:`metrics_recording`); :func:`finish_metrics` turns
  them and the loop's carry into one row of the metrics table.

The part a recording does not use holds arrays with no rows (:func:`no_series`,
:func:`no_metrics`), so both modes have one Numba type. A loop copy per recorder compiled the
whole loop twice; with one copy ``paper-full``'s series-then-batch cold compile went from 101 to
69 s (issue 25), and the branch per sample is not measurable.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from twinlift.engine.plants import attitude_error_norms
from twinlift.engine.vehicle import rotor_squares
from twinlift.geometry import norm, store, vec
from twinlift.guards import largest_error
from twinlift.layout import (
    CMD_SATURATED,
    ERROR_NAMES,
    ERROR_SIZE,
    F_OMEGA_1,
    F_R_1,
    MODEL_ELASTIC,
    STATE_SIZE,
    V_ON,
    V_ROTOR_ON,
)
from twinlift.metrics import error_magnitude, settling_update
from twinlift.verdict import taut_step

# --- the loop's carry: what one chunk hands to the next (float64 slots) ----------------------
C_SLACK_1 = 0  # 1.0 while cable 1 is slack / its predicted tension negative
C_SLACK_2 = 1
C_N_EVENTS = 2  # events so far (stored or dropped)
C_N_NEGATIVE = 3  # onsets of a slack cable / negative tension
C_FIRST_NEGATIVE = 4  # sample of the first onset, -1: none
C_FATAL_CODE = 5  # event code that stopped the run, 0: none
C_FATAL_STEP = 6
C_FATAL_INDEX = 7
C_FATAL_VALUE = 8
C_N_RECORDED = 9  # samples recorded
C_LIMITS_1 = 10  # bit flags of quadrotor 1's active vehicle limits at the last sample
C_LIMITS_2 = 11
CARRY_SIZE = 12


def new_carry() -> np.ndarray:
    carry = np.zeros(CARRY_SIZE)
    carry[C_FIRST_NEGATIVE] = -1.0
    carry[C_FATAL_VALUE] = np.nan
    return carry


@njit(cache=True, nogil=True, inline="always")
def measured_state(model, X, ws):
    """The reduced state the controller saw at the sample: ``X`` itself on the reduced plant
    without the attitude layer, else the measured ``ws.xm``."""
    if X.size == STATE_SIZE:
        return X
    return ws.xm


@njit(cache=True, nogil=True, inline="always")
def record_series(out, k, model, X, sample, ws):
    """Sample k into the series ``out`` = (states (n, 24), plant_states (n, 24), inputs (n, 2, 3),
    applied (n, 2, 3), tensions (n, 2), errors (n, 8), cables (n, 2, 2), attitudes
    (n, 2, 3, 3), body_rates (n, 2, 3), attitude_errors (n, 2, 2), limits (n, 2),
    rotor_speeds (n, 2, 4), moments (n, 2, 3)); the plant states and cables are written for
    the elastic plant only, the applied forces with the attitude layer or a vehicle, the
    attitudes, rates, their errors and the applied body moments (N m) for the attitude layer
    only, the flags of the active vehicle limits with a vehicle only, the rotor speeds (rad/s)
    of the applied thrust and moments with ``[vehicle.rotors]`` only."""
    (states, plant_states, inputs, applied, tensions, errors, cables, attitudes, body_rates,
     attitude_errors, limits, rotor_speeds, moments) = out
    state = measured_state(model, X, ws)
    for n in range(STATE_SIZE):  # element loops: a slice assignment checks for overlap
        states[k, n] = state[n]
    for c in range(3):
        inputs[k, 0, c] = sample.u_1[c]
        inputs[k, 1, c] = sample.u_2[c]
    tensions[k, 0] = sample.T_1
    tensions[k, 1] = sample.T_2
    for i in range(ERROR_SIZE):
        errors[k, i] = ws.err[i]
    if model.plant == MODEL_ELASTIC:
        for n in range(STATE_SIZE):
            plant_states[k, n] = X[n]
        for j in range(2):
            cables[k, j, 0] = ws.cables[j, 0]
            cables[k, j, 1] = ws.cables[j, 1]
    if model.vehicle[V_ON] != 0.0:
        for j in range(2):
            limits[k, j] = ws.act_state[2, j, CMD_SATURATED]
            for c in range(3):
                applied[k, j, c] = ws.forces[j, c]
    if model.attitude_on:
        for j in range(2):
            for c in range(3):
                applied[k, j, c] = ws.forces[j, c]
                moments[k, j, c] = ws.moments[j, c]
            base = F_R_1 + 12 * j
            for r in range(3):  # element copies: no array view, no temporaries
                for c in range(3):
                    attitudes[k, j, r, c] = X[base + 3 * r + c]
            store(body_rates[k, j], 0, vec(X, F_OMEGA_1 + 12 * j))
            e_R, e_W = attitude_error_norms(X, j + 1, ws)
            attitude_errors[k, j, 0] = e_R
            attitude_errors[k, j, 1] = e_W
    if model.vehicle[V_ROTOR_ON] != 0.0:
        for j in range(2):
            s = rotor_squares(model.vehicle, norm(vec(ws.forces[j], 0)), vec(ws.moments[j], 0))
            for i in range(4):
                rotor_speeds[k, j, i] = math.sqrt(max(s[i], 0.0))


# --- running metrics: slots of the accumulator (float64) -------------------------------------
A_FINAL = 0  # 8 error norms at the last recorded sample
A_MAX = 8
A_SUM = 16
A_TENSION_MIN = 24  # 2
A_THRUST_PEAK = 26  # 2
A_Z_MAX = 28  # running max of |z| (settling)
A_LAST_ABOVE = 29  # last sample with |z| above the settling threshold, -1: none
A_LAST_ABOVE_TOL = 30  # last sample with an error norm above the tolerance, -1: none
# the quantities of the success verdict (twinlift.verdict), in the order of running_verdict
A_TILT_COS_MIN = 31  # 2: the smallest cos(tilt) of each quadrotor (largest tilt)
A_TILT_FIRST = 33  # first sample tilted beyond the bound, -1: none
A_SLACK_FIRST = 34  # first sample from the taut-after step with a tension <= 0, -1: none
A_APPLIED_PEAK = 35  # 2: largest applied thrust |f_j| (N)
A_MOMENT_PEAK = 37  # 2: largest applied body moment |M_j| (N m; 0 without the attitude layer)
A_LIMIT_LAST = 39  # last sample with a vehicle limit active, -1: none
A_THRUST_FIRST = 40  # first sample with an applied thrust above the criteria's bound, -1: none
A_TRACK_LAST = 41  # last sample with a judged payload error above the tolerance, -1: none
ACC_SIZE = 42
VERDICT_SLOTS = 11  # A_TILT_COS_MIN .. A_TRACK_LAST

# --- the criteria of the verdict as the kernels read them: a (CRITERIA_SIZE,) float array ----
CR_COS_TILT = 0  # cos of the tilt bound
CR_TAUT_STEP = 1  # first sample at which a cable must be taut
CR_THRUST_MAX = 2  # N; applied thrust bound (inf: none)
CR_TRACK = 3  # 8: 1.0 for each error norm the tracking criterion judges
CRITERIA_SIZE = 11


def criteria_array(criteria, dt: float) -> np.ndarray:
    """The (CRITERIA_SIZE,) array of :class:`twinlift.verdict.SuccessCriteria` ``criteria``
    that the batch kernels read, for the plant step ``dt`` (s)."""
    out = np.zeros(CRITERIA_SIZE)
    out[CR_COS_TILT] = math.cos(math.radians(criteria.tilt_max))
    out[CR_TAUT_STEP] = taut_step(criteria.taut_after, dt)
    out[CR_THRUST_MAX] = math.inf if criteria.thrust_max is None else criteria.thrust_max
    for i, name in enumerate(ERROR_NAMES):
        out[CR_TRACK + i] = 1.0 if name in criteria.errors else 0.0
    return out


@njit(cache=True, nogil=True)
def new_accumulator():
    acc = np.empty(ACC_SIZE)
    for i in range(ERROR_SIZE):
        acc[A_FINAL + i] = np.nan
        acc[A_MAX + i] = -np.inf
        acc[A_SUM + i] = 0.0
    acc[A_TENSION_MIN] = np.inf
    acc[A_TENSION_MIN + 1] = np.inf
    acc[A_THRUST_PEAK] = -np.inf
    acc[A_THRUST_PEAK + 1] = -np.inf
    acc[A_Z_MAX] = 0.0
    acc[A_LAST_ABOVE] = -1.0
    acc[A_LAST_ABOVE_TOL] = -1.0
    acc[A_TILT_COS_MIN] = np.inf
    acc[A_TILT_COS_MIN + 1] = np.inf
    acc[A_TILT_FIRST] = -1.0
    acc[A_SLACK_FIRST] = -1.0
    acc[A_APPLIED_PEAK] = -np.inf
    acc[A_APPLIED_PEAK + 1] = -np.inf
    acc[A_MOMENT_PEAK] = -np.inf
    acc[A_MOMENT_PEAK + 1] = -np.inf
    acc[A_LIMIT_LAST] = -1.0
    acc[A_THRUST_FIRST] = -1.0
    acc[A_TRACK_LAST] = -1.0
    return acc


@njit(cache=True, nogil=True, inline="always")
def running_error(rec, e, final, e_max, e_sum):
    """One error norm ``e`` into its running (final value, maximum, sum), where ``rec``.

    Selects, not branches, so that the lanes kernel (:mod:`twinlift.engine.lanes`, which
    calls this with a mask) vectorises; :func:`record_metrics` calls it with ``True``.
    """
    return (e if rec else final, e if (rec & (e > e_max)) else e_max,
            (e_sum + e) if rec else e_sum)


@njit(cache=True, nogil=True, inline="always")
def running_extremes(rec, k, err, T_1, T_2, u_1, u_2, tension_min_1, tension_min_2,
                     thrust_peak_1, thrust_peak_2, z_max, last_above, last_above_tol,
                     settle_fraction, tolerance):
    """Sample k into the running extremes, where ``rec`` (selects, as :func:`running_error`).

    ``err`` the 8 error norms, ``T_j`` the tensions (N), ``u_j`` the control forces (3,) (N),
    array or tuple; returns the new (tension minima, thrust peaks (N), max of ``|z|``, last
    sample above the settling threshold, last sample with an error norm above ``tolerance``)
    and the two thrusts ``|u_j|`` (N) of this sample.
    """
    thrust_1 = np.sqrt(u_1[0] * u_1[0] + u_1[1] * u_1[1] + u_1[2] * u_1[2])
    thrust_2 = np.sqrt(u_2[0] * u_2[0] + u_2[1] * u_2[1] + u_2[2] * u_2[2])
    new_z_max, new_last_above = settling_update(error_magnitude(err), k, z_max, last_above,
                                                settle_fraction)
    _, largest = largest_error(err)
    return (T_1 if (rec & (T_1 < tension_min_1)) else tension_min_1,
            T_2 if (rec & (T_2 < tension_min_2)) else tension_min_2,
            thrust_1 if (rec & (thrust_1 > thrust_peak_1)) else thrust_peak_1,
            thrust_2 if (rec & (thrust_2 > thrust_peak_2)) else thrust_peak_2,
            new_z_max if rec else z_max, new_last_above if rec else last_above,
            k if (rec & (largest > tolerance)) else last_above_tol, thrust_1, thrust_2)


@njit(cache=True, nogil=True, inline="always")
def thrust_cosine(f_x, f_y, f_z):
    """cos of the angle between a thrust vector (N) and e3 (1.0 for a zero vector)."""
    size = np.sqrt(f_x * f_x + f_y * f_y + f_z * f_z)
    return f_z / size if size > 0.0 else 1.0


@njit(cache=True, nogil=True, inline="always")
def running_verdict(rec, k, criteria, tolerance, err, cos_1, cos_2, T_1, T_2, f_1, f_2, m_1,
                    m_2, limited, cos_min_1, cos_min_2, tilt_first, slack_first, applied_1,
                    applied_2, moment_1, moment_2, limit_last, thrust_first, track_last):
    """Sample k into the running quantities of the success verdict (:mod:`twinlift.verdict`),
    where ``rec`` (selects, as :func:`running_error`).

    ``criteria`` (CRITERIA_SIZE,) the bounds (``CR_*``); ``cos_j`` cos of quadrotor j's tilt
    (its thrust axis from e3); ``T_j`` tensions (N); ``f_j`` applied thrusts (N); ``m_j``
    applied moments (N m); ``limited`` whether a vehicle limit is active. Returns the new
    (cos minima, first tilt beyond the bound, first slack cable from the taut-after step,
    applied thrust and moment peaks, last limited sample, first thrust beyond its bound, last
    sample with a judged error above ``tolerance``); samples are int64, -1: none.
    """
    tilted = (cos_1 < criteria[CR_COS_TILT]) | (cos_2 < criteria[CR_COS_TILT])
    slack = (k >= criteria[CR_TAUT_STEP]) & ((T_1 <= 0.0) | (T_2 <= 0.0))
    over = (f_1 > criteria[CR_THRUST_MAX]) | (f_2 > criteria[CR_THRUST_MAX])
    tracked = 0.0
    for i in range(8):
        e = err[i] if criteria[CR_TRACK + i] != 0.0 else 0.0
        tracked = e if e > tracked else tracked
    return (cos_1 if (rec & (cos_1 < cos_min_1)) else cos_min_1,
            cos_2 if (rec & (cos_2 < cos_min_2)) else cos_min_2,
            k if (rec & tilted & (tilt_first < 0)) else tilt_first,
            k if (rec & slack & (slack_first < 0)) else slack_first,
            f_1 if (rec & (f_1 > applied_1)) else applied_1,
            f_2 if (rec & (f_2 > applied_2)) else applied_2,
            m_1 if (rec & (m_1 > moment_1)) else moment_1,
            m_2 if (rec & (m_2 > moment_2)) else moment_2,
            k if (rec & limited) else limit_last,
            k if (rec & over & (thrust_first < 0)) else thrust_first,
            k if (rec & (tracked > tolerance)) else track_last)


@njit(cache=True, nogil=True, inline="always")
def verdict_inputs(model, X, ws):
    """``(cos_1, cos_2, f_1, f_2, m_1, m_2, limited)`` of the sample for :func:`running_verdict`:
    tilt cosines (of ``R_j e3`` with the attitude layer, else of the applied thrust
    ``ws.forces`` the plant filled), applied thrusts (N), applied moments (N m), any vehicle
    limit active."""
    f1 = ws.forces[0]
    f2 = ws.forces[1]
    cos_1 = thrust_cosine(f1[0], f1[1], f1[2])
    cos_2 = thrust_cosine(f2[0], f2[1], f2[2])
    m_1 = 0.0
    m_2 = 0.0
    if model.attitude_on:  # the body axis R_j e3: (R_j)_33 of the state
        cos_1 = X[F_R_1 + 8]
        cos_2 = X[F_R_1 + 20]
        m_1 = norm(vec(ws.moments[0], 0))
        m_2 = norm(vec(ws.moments[1], 0))
    limited = False
    if model.vehicle[V_ON] != 0.0:
        limited = (ws.act_state[2, 0, CMD_SATURATED] != 0.0) | \
            (ws.act_state[2, 1, CMD_SATURATED] != 0.0)
    return (cos_1, cos_2, norm(vec(f1, 0)), norm(vec(f2, 0)), m_1, m_2, limited)


@njit(cache=True, nogil=True, inline="always")
def record_metrics(out, k, model, X, sample, ws):
    """Sample k into the running metrics ``out`` = (acc (ACC_SIZE,), settle_fraction,
    tolerance, trace_every (0: no traces), trace_state (m, 24), trace_errors (m, 8),
    trace_tensions (m, 2), trace_thrust (m, 2), criteria (CRITERIA_SIZE,))."""
    (acc, settle_fraction, tolerance, trace_every, tr_state, tr_err, tr_tension, tr_thrust,
     criteria) = out
    err = ws.err
    for i in range(ERROR_SIZE):
        acc[A_FINAL + i], acc[A_MAX + i], acc[A_SUM + i] = running_error(
            True, err[i], acc[A_FINAL + i], acc[A_MAX + i], acc[A_SUM + i])
    T_1 = sample.T_1
    T_2 = sample.T_2
    (acc[A_TENSION_MIN], acc[A_TENSION_MIN + 1], acc[A_THRUST_PEAK], acc[A_THRUST_PEAK + 1],
     acc[A_Z_MAX], last_above, last_above_tol, thrust_1, thrust_2) = running_extremes(
        True, k, err, T_1, T_2, sample.u_1, sample.u_2, acc[A_TENSION_MIN],
        acc[A_TENSION_MIN + 1], acc[A_THRUST_PEAK], acc[A_THRUST_PEAK + 1], acc[A_Z_MAX],
        np.int64(acc[A_LAST_ABOVE]), np.int64(acc[A_LAST_ABOVE_TOL]), settle_fraction,
        tolerance)
    acc[A_LAST_ABOVE] = last_above
    acc[A_LAST_ABOVE_TOL] = last_above_tol
    cos_1, cos_2, f_1, f_2, m_1, m_2, limited = verdict_inputs(model, X, ws)
    (acc[A_TILT_COS_MIN], acc[A_TILT_COS_MIN + 1], tilt_first, slack_first,
     acc[A_APPLIED_PEAK], acc[A_APPLIED_PEAK + 1], acc[A_MOMENT_PEAK], acc[A_MOMENT_PEAK + 1],
     limit_last, thrust_first, track_last) = running_verdict(
        True, k, criteria, tolerance, err, cos_1, cos_2, T_1, T_2, f_1, f_2, m_1, m_2, limited,
        acc[A_TILT_COS_MIN], acc[A_TILT_COS_MIN + 1], np.int64(acc[A_TILT_FIRST]),
        np.int64(acc[A_SLACK_FIRST]), acc[A_APPLIED_PEAK], acc[A_APPLIED_PEAK + 1],
        acc[A_MOMENT_PEAK], acc[A_MOMENT_PEAK + 1], np.int64(acc[A_LIMIT_LAST]),
        np.int64(acc[A_THRUST_FIRST]), np.int64(acc[A_TRACK_LAST]))
    acc[A_TILT_FIRST] = tilt_first
    acc[A_SLACK_FIRST] = slack_first
    acc[A_LIMIT_LAST] = limit_last
    acc[A_THRUST_FIRST] = thrust_first
    acc[A_TRACK_LAST] = track_last
    if trace_every > 0 and k % trace_every == 0:
        row = k // trace_every
        state = measured_state(model, X, ws)
        for n in range(STATE_SIZE):
            tr_state[row, n] = state[n]
        for i in range(ERROR_SIZE):
            tr_err[row, i] = err[i]
        tr_tension[row, 0] = T_1
        tr_tension[row, 1] = T_2
        tr_thrust[row, 0] = thrust_1
        tr_thrust[row, 1] = thrust_2


# --- the recording: which of the two recorders a loop runs, with the arrays of both ----------
REC_SERIES = 0
REC_METRICS = 1


@njit(cache=True, nogil=True)
def no_series():
    """The series part of a recording that keeps none (every array with zero rows)."""
    return (np.empty((0, STATE_SIZE)), np.empty((0, STATE_SIZE)), np.empty((0, 2, 3)),
            np.empty((0, 2, 3)), np.empty((0, 2)), np.empty((0, ERROR_SIZE)),
            np.empty((0, 2, 2)), np.empty((0, 2, 3, 3)), np.empty((0, 2, 3)),
            np.empty((0, 2, 2)), np.empty((0, 2)), np.empty((0, 2, 4)), np.empty((0, 2, 3)))


@njit(cache=True, nogil=True)
def no_metrics():
    """The metrics part of a recording that keeps none (no accumulator, no traces)."""
    return (np.empty(0), 0.0, 0.0, np.int64(0), np.empty((0, STATE_SIZE)),
            np.empty((0, ERROR_SIZE)), np.empty((0, 2)), np.empty((0, 2)), np.empty(0))


def series_recording(series: tuple) -> tuple:
    """The recording of a single run: the series arrays of :func:`record_series`."""
    return (np.int64(REC_SERIES), series, no_metrics.py_func())  # from Python: no compile


@njit(cache=True, nogil=True)
def metrics_recording(acc, settle_fraction, tolerance, trace_every, tr_state, tr_err,
                      tr_tension, tr_thrust, criteria):
    """The recording of a batch row: the running metrics of :func:`record_metrics`."""
    # np.int64: a bare global would be typed as a literal, another signature of the loop
    return (np.int64(REC_METRICS), no_series(),
            (acc, settle_fraction, tolerance, trace_every, tr_state, tr_err, tr_tension,
             tr_thrust, criteria))


@njit(cache=True, nogil=True, inline="always")
def record(out, k, model, X, sample, ws):
    """Sample k into the recording ``out`` = (mode, series, metrics): :func:`record_series`
    or :func:`record_metrics` on the part ``mode`` names."""
    if out[0] == REC_SERIES:
        record_series(out[1], k, model, X, sample, ws)
    else:
        record_metrics(out[2], k, model, X, sample, ws)


# --- one row of the metrics table: float slots (METRIC_SIZE,) and integer slots (IMETRIC_SIZE,)
M_FINAL = 0  # 8 error norms at the last recorded sample
M_MAX = 8  # 8 maxima
M_MEAN = 16  # 8 means over the recorded samples
M_TENSION_MIN = 24  # T_1, T_2 minima (N)
M_THRUST_PEAK = 26  # |u_1|, |u_2| maxima (N)
M_SETTLING = 28  # s, NaN if never
M_TOLERANCE_TIME = 29  # s, NaN if never
M_FATAL_TIME = 30  # s, NaN if none
M_FATAL_VALUE = 31
M_FIRST_NEGATIVE = 32  # s, NaN if none
# the verdict's quantities (write_verdict_metrics; times in s, NaN: never)
M_TILT_COS_MIN = 33  # 2: smallest cos(tilt) of each quadrotor
M_TILT_TIME = 35  # first time tilted beyond the bound
M_SLACK_TIME = 36  # first time from taut_after with a tension <= 0
M_APPLIED_PEAK = 37  # 2: largest applied thrust (N)
M_MOMENT_PEAK = 39  # 2: largest applied body moment (N m)
M_LIMIT_TIME = 41  # last time a vehicle limit was active
M_THRUST_TIME = 42  # first time an applied thrust exceeded the criteria's bound
M_TRACK_TIME = 43  # last time a judged payload error was above the tolerance
METRIC_SIZE = 44
I_STATUS = 0
I_N_SAMPLES = 1
I_FATAL_CODE = 2  # 0: none
I_FATAL_INDEX = 3
I_N_NEGATIVE = 4  # onsets of T_j < 0 (tension-only cables: of a slack cable)
I_N_EVENTS = 5  # all events, as simulate() would record them
IMETRIC_SIZE = 6


@njit(cache=True, nogil=True)
def write_metrics(n, final, err_max, err_sum, tension_min_1, tension_min_2, thrust_peak_1,
                  thrust_peak_2, last_above, last_above_tol, dt, fatal_code, fatal_step,
                  fatal_index, fatal_value, first_negative, status, n_negative, n_events, metrics,
                  imetrics):
    """The end of a run: running state -> the metric slots (shared by both batch kernels)."""
    for i in range(ERROR_SIZE):
        metrics[M_FINAL + i] = final[i] if n > 0 else np.nan
        metrics[M_MAX + i] = err_max[i] if n > 0 else np.nan
        metrics[M_MEAN + i] = err_sum[i] / n if n > 0 else np.nan
    metrics[M_TENSION_MIN] = tension_min_1 if n > 0 else np.nan
    metrics[M_TENSION_MIN + 1] = tension_min_2 if n > 0 else np.nan
    metrics[M_THRUST_PEAK] = thrust_peak_1 if n > 0 else np.nan
    metrics[M_THRUST_PEAK + 1] = thrust_peak_2 if n > 0 else np.nan
    # the sample after the last one above the threshold; t = k dt as simulate()'s time grid
    metrics[M_SETTLING] = np.nan
    if n > 0 and last_above + 1 < n:
        metrics[M_SETTLING] = np.float64(last_above + 1) * dt
    metrics[M_TOLERANCE_TIME] = np.nan
    if n > 0 and last_above_tol + 1 < n:
        metrics[M_TOLERANCE_TIME] = np.float64(last_above_tol + 1) * dt
    metrics[M_FATAL_TIME] = np.float64(fatal_step) * dt if fatal_code != 0 else np.nan
    metrics[M_FATAL_VALUE] = fatal_value if fatal_code != 0 else np.nan
    metrics[M_FIRST_NEGATIVE] = first_negative if n_negative > 0 else np.nan
    imetrics[I_STATUS] = status
    imetrics[I_N_SAMPLES] = n
    imetrics[I_FATAL_CODE] = fatal_code
    imetrics[I_FATAL_INDEX] = fatal_index
    imetrics[I_N_NEGATIVE] = n_negative
    imetrics[I_N_EVENTS] = n_events


@njit(cache=True, nogil=True)
def write_verdict_metrics(n, running, dt, metrics):
    """The verdict's running quantities ``running`` (VERDICT_SLOTS,) in the order of
    :func:`running_verdict` -> their metric slots (shared by both batch kernels)."""
    metrics[M_TILT_COS_MIN] = running[0] if n > 0 else np.nan
    metrics[M_TILT_COS_MIN + 1] = running[1] if n > 0 else np.nan
    metrics[M_APPLIED_PEAK] = running[4] if n > 0 else np.nan
    metrics[M_APPLIED_PEAK + 1] = running[5] if n > 0 else np.nan
    metrics[M_MOMENT_PEAK] = running[6] if n > 0 else np.nan
    metrics[M_MOMENT_PEAK + 1] = running[7] if n > 0 else np.nan
    for slot, i in ((M_TILT_TIME, 2), (M_SLACK_TIME, 3), (M_LIMIT_TIME, 8),
                    (M_THRUST_TIME, 9), (M_TRACK_TIME, 10)):
        step = np.int64(running[i])
        metrics[slot] = np.float64(step) * dt if step >= 0 else np.nan


@njit(cache=True, nogil=True)
def finish_metrics(acc, carry, dt, status, metrics, imetrics):
    """The accumulator of :func:`record_metrics` and the loop's carry -> one metrics row."""
    n_negative = np.int64(carry[C_N_NEGATIVE])
    first_negative = np.float64(np.int64(carry[C_FIRST_NEGATIVE])) * dt
    write_metrics(np.int64(carry[C_N_RECORDED]), acc[A_FINAL:A_FINAL + ERROR_SIZE],
                  acc[A_MAX:A_MAX + ERROR_SIZE], acc[A_SUM:A_SUM + ERROR_SIZE],
                  acc[A_TENSION_MIN], acc[A_TENSION_MIN + 1], acc[A_THRUST_PEAK],
                  acc[A_THRUST_PEAK + 1], np.int64(acc[A_LAST_ABOVE]),
                  np.int64(acc[A_LAST_ABOVE_TOL]), dt, np.int64(carry[C_FATAL_CODE]),
                  np.int64(carry[C_FATAL_STEP]), np.int64(carry[C_FATAL_INDEX]),
                  carry[C_FATAL_VALUE], first_negative, status, n_negative,
                  np.int64(carry[C_N_EVENTS]), metrics, imetrics)
    write_verdict_metrics(np.int64(carry[C_N_RECORDED]),
                          acc[A_TILT_COS_MIN:A_TILT_COS_MIN + VERDICT_SLOTS], dt, metrics)
