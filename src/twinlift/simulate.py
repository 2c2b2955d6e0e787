"""The closed-loop time loop: one compiled kernel, one Python entry point.

:func:`simulate` validates overrides, projects the initial state onto the manifold (warning by
how much, E28), samples the reference on the time grid, runs :func:`run_closed_loop` and wraps
the arrays in a :class:`twinlift.Result`. Failures are data: a fatal event stops the run at that
sample, everything before it is kept, and ``Result.status`` says ``"stopped"``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numba import njit

from twinlift.control.geometric import control_terms, error_norms_into
from twinlift.errors import InitialStateProjectedWarning, ScenarioError
from twinlift.events import (
    EV_CABLE_FORCE_SINGULAR,
    EV_DIVERGED,
    EV_NON_FINITE,
    EV_TENSION_NEGATIVE,
    EV_TENSION_RESTORED,
    EV_TOO_CLOSE,
    EVENT_IS_FATAL,
    decode_events,
    new_event_arrays,
)
from twinlift.guards import FINITE, all_finite, non_finite_quantity, worst_error
from twinlift.integrators import closed_loop_step
from twinlift.layout import (
    ERROR_SIZE,
    INT_EULER,
    P_L_C,
    P_L_R,
    Q_1,
    Q_2,
    Q_R,
    SPHERE_PAIRS,
    STATE_SIZE,
)
from twinlift.models.reduced import disturbance_terms, solve_tensions_disturbed
from twinlift.reference import sample_reference
from twinlift.result import Result
from twinlift.scenario import Scenario

STATUS_COMPLETED = 0
STATUS_STOPPED = 1
STATUS_INTERRUPTED = 2
STATUS_NAMES = {STATUS_COMPLETED: "completed", STATUS_STOPPED: "stopped",
                STATUS_INTERRUPTED: "interrupted"}

#: samples per kernel call: small enough for a live progress bar and a prompt Ctrl-C
CHUNK = 4096
#: runs expected to take longer than this (s) show a progress bar when progress is "auto"
PROGRESS_AFTER = 2.0


@njit(cache=True)
def _push_event(events_code, events_step, events_index, events_value, n_events, code, step,
                index, value):
    """Store event ``n_events``; the last slot is kept for a fatal event (never dropped)."""
    last = events_code.size - 1
    slot = n_events
    if n_events >= last:
        if not EVENT_IS_FATAL[code]:
            return n_events + 1  # dropped (counted)
        slot = last
    events_code[slot] = code
    events_step[slot] = step
    events_index[slot] = index
    events_value[slot] = value
    return n_events + 1


#: slots of the carry array that a chunked run hands from one kernel call to the next
CARRY_SLACK_1 = 0
CARRY_SLACK_2 = 1
CARRY_N_EVENTS = 2
CARRY_SIZE = 3


@njit(cache=True)
def _quad_distance(x, params):
    """|x_Q2 − x_Q1| (m) for a reduced state, with ``x_Qj = p_j − L_c q_j``."""
    L_r = params[P_L_R]
    L_c = params[P_L_C]
    d = 0.0
    for c in range(3):
        diff = 2.0 * L_r * x[Q_R + c] - L_c * (x[Q_2 + c] - x[Q_1 + c])
        d += diff * diff
    return np.sqrt(d)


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
            n_events = _push_event(events_code, events_step, events_index, events_value,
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
            n_events = _push_event(events_code, events_step, events_index, events_value,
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
            n_events = _push_event(events_code, events_step, events_index, events_value,
                                   n_events, code, k, 1, T_1)
        if (T_2 < 0.0) != slack_2:
            slack_2 = T_2 < 0.0
            code = EV_TENSION_NEGATIVE if slack_2 else EV_TENSION_RESTORED
            n_events = _push_event(events_code, events_step, events_index, events_value,
                                   n_events, code, k, 2, T_2)

        worst = worst_error(err)
        if err[worst] > divergence_limit:
            n_events = _push_event(events_code, events_step, events_index, events_value,
                                   n_events, EV_DIVERGED, k, worst, err[worst])
            status = STATUS_STOPPED
            break
        if min_separation > 0.0:
            separation = _quad_distance(x, p_plant)
            if separation < min_separation:
                n_events = _push_event(events_code, events_step, events_index, events_value,
                                       n_events, EV_TOO_CLOSE, k, 0, separation)
                status = STATUS_STOPPED
                break
        if k == n_steps:
            break

        closed_loop_step(method, x, i_ref, dt, xd, qd, dist, p_ctrl, p_plant, gains, ff_mode,
                         u_1, u_2, T_1, T_2, work, x_next)
        if not all_finite(x_next):
            n_events = _push_event(events_code, events_step, events_index, events_value,
                                   n_events, EV_NON_FINITE, k + 1, 0, np.nan)
            status = STATUS_STOPPED
            break
        x[:] = x_next
    carry[CARRY_SLACK_1] = 1.0 if slack_1 else 0.0
    carry[CARRY_SLACK_2] = 1.0 if slack_2 else 0.0
    carry[CARRY_N_EVENTS] = n_events
    return k_next, status


def project_initial_state(x0: np.ndarray, warn: bool = True,
                          stacklevel: int = 3) -> tuple[np.ndarray, dict[str, float]]:
    """Normalise the unit vectors of a (24,) state and project each ω onto its tangent plane.

    Returns the projected copy and the deviations that were removed: ``|q| − 1`` and ``ω·q̂``
    for ``q_r, q_1, q_2``. Warns (:class:`InitialStateProjectedWarning`) when any exceeds 1e-12.
    """
    x = np.array(x0, dtype=float)
    names = ("q_r", "q_1", "q_2")
    omegas = ("omega_r", "omega_1", "omega_2")
    removed: dict[str, float] = {}
    for (iq, iw), qname, wname in zip(SPHERE_PAIRS, names, omegas, strict=True):
        q = x[iq:iq + 3]
        length = float(np.linalg.norm(q))
        q_unit = q / length
        normal = float(x[iw:iw + 3] @ q_unit)
        removed[f"|{qname}| - 1"] = length - 1.0
        removed[f"{wname}.{qname}"] = normal
        x[iq:iq + 3] = q_unit
        x[iw:iw + 3] -= normal * q_unit
    off = {k: v for k, v in removed.items() if abs(v) > 1e-12}
    if warn and off:
        detail = ", ".join(f"{k} = {v:+.3g}" for k, v in off.items())
        warnings.warn(f"initial state was off the manifold and has been projected: {detail}",
                      InitialStateProjectedWarning, stacklevel=stacklevel)
    return x, removed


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

    if sc.solver.adaptive:
        from twinlift.stiff import simulate_stiff

        result = simulate_stiff(sc, _prepare(sc), progress)
    elif sc.model != "reduced" or sc.attitude.enabled:
        from twinlift.full_loop import simulate_full

        result = simulate_full(sc, _prepare(sc), progress)
    else:
        result = _simulate_reduced(sc, _prepare(sc), progress)
    if raise_on_failure and not result.ok:
        raise RuntimeError(result.failure_message() or f"run {result.status}")
    return result


@dataclass(frozen=True)
class Prepared:
    """Kernel inputs shared by every model: projected initial state, grids, sampled signals."""

    x0: np.ndarray  # (24,) projected reduced initial state
    t: np.ndarray  # (n_steps+1,) s
    ref_stride: int  # 1 (Euler) or 2 (RK4 stages need t + h/2)
    xd: np.ndarray  # (m, 5, 3)
    qd: np.ndarray  # (m, 5, 3)
    dist: np.ndarray  # (m, 4, 3)
    params: np.ndarray  # (6,)
    gains: np.ndarray  # (8,)

    @property
    def n_steps(self) -> int:
        return self.t.size - 1

    def reference_at_samples(self, n_samples: int) -> np.ndarray:
        """(n_samples, 2, 3): x_d and q̃_r at the recorded samples."""
        rows = slice(0, n_samples * self.ref_stride, self.ref_stride)
        return np.stack([self.xd[rows, 0], self.qd[rows, 0]], axis=1)


def _prepare(sc: Scenario) -> Prepared:
    x0, _ = project_initial_state(sc.initial.to_array(), stacklevel=4)
    solver = sc.solver
    n_steps = solver.n_steps
    t = np.arange(n_steps + 1) * solver.dt
    # RK4 stages need the reference and the disturbances at t + h/2 too
    ref_stride = 1 if solver.integrator_code == INT_EULER else 2
    t_ref = np.arange(ref_stride * n_steps + 1) * (solver.dt / ref_stride)
    xd, qd = sample_reference(sc.reference, t_ref)
    return Prepared(x0, t, ref_stride, xd, qd, sc.disturbance.sample(t_ref),
                    sc.params.to_array(), sc.gains.to_array())


def _simulate_reduced(sc: Scenario, prep: Prepared, progress: bool | None) -> Result:
    """The paper's configuration: reduced plant, thrust forces applied as commanded."""
    solver = sc.solver
    n_steps = prep.n_steps
    x = prep.x0.copy()
    t, ref_stride, xd, qd, dist = prep.t, prep.ref_stride, prep.xd, prep.qd, prep.dist
    params, gains = prep.params, prep.gains
    states = np.empty((n_steps + 1, STATE_SIZE))
    inputs = np.empty((n_steps + 1, 2, 3))
    tensions = np.empty((n_steps + 1, 2))
    errors = np.empty((n_steps + 1, ERROR_SIZE))
    ev_code, ev_step, ev_index, ev_value = new_event_arrays()
    carry = np.zeros(CARRY_SIZE)

    def run_chunk(k_start, k_stop):
        return run_closed_loop(
            k_start, k_stop, n_steps, x, carry, solver.dt, xd, qd, dist, ref_stride, params,
            params, gains, sc.controller.feedforward_code, solver.integrator_code,
            sc.controller.min_cable_force, solver.divergence_limit, solver.min_separation,
            states, inputs, tensions, errors, ev_code, ev_step, ev_index, ev_value)

    n_samples, status_code = _run_in_chunks(run_chunk, n_steps + 1, progress, sc.name)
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


def _run_in_chunks(run_chunk, n_samples_total: int, progress: bool | None, label: str):
    """Call ``run_chunk(k0, k1)`` over consecutive chunks; a progress bar; Ctrl-C keeps the rest.

    Returns ``(n_samples, status)``. Ctrl-C arrives between chunks (a compiled chunk cannot be
    interrupted), i.e. within milliseconds; the samples recorded so far are kept.
    """
    import time

    k = 0
    status = STATUS_COMPLETED
    bar = None
    started = time.perf_counter()
    try:
        while k < n_samples_total:
            k_stop = min(n_samples_total, k + CHUNK)
            k_next, status = run_chunk(k, k_stop)
            k = k_next
            if status != STATUS_COMPLETED or k < k_stop:
                break
            if bar is None and progress is not False and k < n_samples_total:
                elapsed = time.perf_counter() - started
                expected = elapsed * n_samples_total / max(k, 1)
                if progress or expected > PROGRESS_AFTER:
                    from tqdm.auto import tqdm

                    bar = tqdm(total=n_samples_total, initial=k, desc=label, unit="step",
                               leave=False)
            elif bar is not None:
                bar.update(k - bar.n)
    except KeyboardInterrupt:
        status = STATUS_INTERRUPTED
    finally:
        if bar is not None:
            bar.close()
    return k, status
