"""The closed loop with elastic cables and/or the quadrotor attitude layer (``docs/equations.md``
§2, §5).

The paper's own setup (reduced model, thrust forces applied directly) runs in the lean kernel of
:mod:`twinlift.simulate`. This module runs every other combination in one kernel:

* plant ``reduced`` (§3) or ``elastic`` (§2, maximal coordinates, optionally tension-only cables);
* attitude layer off (the thrust force ``u_j`` is applied as commanded) or on (§5: the force
  ``f_j R_j e3`` with ``f_j = u_j·R_j e3`` is applied and the body moment ``M_j`` drives
  ``R_j ∈ SO(3)``; ``Ω_jd, Ω̇_jd`` by causal backward differences of ``R_jd`` or zero).

The controller always sees the measured reduced state: on the elastic plant
``q_j = (p_j − x_Qj)/l_j`` and ``ω_j = q_j × q̇_j`` (§2, "Cable quantities").

Full state layout (:mod:`twinlift.layout`, ``F_*``): plant (24) | R_1 (9) | Ω_1 | R_2 (9) | Ω_2.
After every step the unit vectors are renormalised, the angular velocities projected and the
rotation matrices re-orthonormalised (Gram–Schmidt on the rows), so ``|q| − 1``, ``ω·q`` and
``RᵀR − I`` stay at round-off and ``det R = 1``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from twinlift.control.attitude import (
    attitude_control,
    attitude_errors,
    desired_attitude,
    desired_rates_backward,
)
from twinlift.control.geometric import control_terms, error_norms_into
from twinlift.engine import driver
from twinlift.engine.compile import initial_full_state
from twinlift.events import (
    EV_CABLE_FORCE_SINGULAR,
    EV_CABLE_SLACK,
    EV_CABLE_TAUT,
    EV_DIVERGED,
    EV_HEADING_SINGULAR,
    EV_NON_FINITE,
    EV_TENSION_NEGATIVE,
    EV_TENSION_RESTORED,
    EV_THRUST_SINGULAR,
    EV_TOO_CLOSE,
    STATUS_COMPLETED,
    STATUS_STOPPED,
    push_event,
)
from twinlift.geometry import (
    axpy,
    column,
    cross,
    dot,
    norm,
    retract_sphere_pair,
    scale,
    store,
    sub,
    tangent,
    unit,
    vec,
)
from twinlift.guards import (
    FINITE,
    NON_FINITE_CONTROL,
    all_finite,
    non_finite_quantity,
    worst_error,
)
from twinlift.layout import (
    A_B1D,
    A_EPS_R,
    A_K_OMEGA,
    A_K_R,
    A_MIN_THRUST,
    A_RATES_BACKWARD,
    E_Q_R,
    E_V_Q1,
    E_V_Q2,
    E_V_R,
    E_W_R,
    E_X_Q1,
    E_X_Q2,
    E_X_R,
    ERROR_SIZE,
    F_OMEGA_1,
    F_R_1,
    FULL_SIZE,
    INT_EULER,
    INT_RK4_ZOH,
    MODEL_ELASTIC,
    P_J_R,
    P_L_C,
    P_L_R,
    P_M_Q,
    P_M_R,
    Q_1,
    Q_2,
    Q_R,
    STATE_SIZE,
    V_R,
    W_1,
    W_2,
    W_R,
    X_R,
)
from twinlift.models.elastic import cable_quantities, elastic_rhs
from twinlift.models.quadrotor import angular_acceleration
from twinlift.models.reduced import (
    disturbance_terms,
    reduced_rhs_given_tensions,
    solve_tensions_disturbed,
)

# carry slots handed from one chunk to the next
FC_SLACK_1 = 0
FC_SLACK_2 = 1
FC_N_EVENTS = 2
FC_HISTORY = 3  # number of R_jd samples stored so far (0, 1, 2)
FC_SIZE = 4


@njit(cache=True)
def _rotation_slot(X, j):
    """The (3, 3) view of R_j inside the full state (row-major)."""
    start = F_R_1 + 12 * (j - 1)
    return X[start:start + 9].reshape((3, 3))


@njit(cache=True)
def measure(model, X, p_plant, xm, cables):
    """Measured reduced state ``xm`` (24,) and cable lengths/rates ``cables`` (2, 2) from ``X``.

    For the reduced plant ``xm`` is the plant state itself and the cables have length ``L_c``.
    """
    if model == MODEL_ELASTIC:
        store(xm, X_R, vec(X, E_X_R))
        store(xm, V_R, vec(X, E_V_R))
        store(xm, Q_R, vec(X, E_Q_R))
        store(xm, W_R, vec(X, E_W_R))
        for j in range(1, 3):
            l_j, l_dot_j, q_j, w_j = cable_quantities(X, j, p_plant)
            store(xm, Q_1 if j == 1 else Q_2, q_j)
            store(xm, W_1 if j == 1 else W_2, w_j)
            cables[j - 1, 0] = l_j
            cables[j - 1, 1] = l_dot_j
    else:
        for n in range(STATE_SIZE):
            xm[n] = X[n]
        for j in range(2):
            cables[j, 0] = p_plant[P_L_C]
            cables[j, 1] = 0.0


@njit(cache=True)
def plant_rhs(model, attitude_on, X, forces, moments, p_plant, k, c, tension_only, dist, J_Q,
              out):
    """Time derivative of the full state into ``out`` (48,) for applied forces ``forces`` (2, 3)
    (N, inertial) and body moments ``moments`` (2, 3) (N m); returns the tensions ``(T_1, T_2)``.

    ``dist`` (4, 3): the §6 disturbances of this instant; on the elastic plant ``Δx_r`` is a
    force on the rod, ``Δq_r`` the torque ``L_r Δq_r`` (tangent), and ``Δq_j`` the force
    ``q_j × Δq_j`` on quadrotor j — the same effect as in the reduced model.
    """
    f_1 = vec(forces[0], 0)
    f_2 = vec(forces[1], 0)
    if model == MODEL_ELASTIC:
        T_1, T_2 = elastic_rhs(X, f_1, f_2, p_plant, k, c, tension_only, out)
        q_r = vec(X, E_Q_R)
        force_r = vec(dist[0], 0)
        torque_r = tangent(q_r, vec(dist[1], 0))
        m_Q = p_plant[P_M_Q]
        store(out, E_V_R, axpy(1.0 / p_plant[P_M_R], force_r, vec(out, E_V_R)))
        store(out, E_W_R, axpy(p_plant[P_L_R] / p_plant[P_J_R], torque_r, vec(out, E_W_R)))
        for j in range(1, 3):
            _, _, q_j, _ = cable_quantities(X, j, p_plant)
            push = cross(q_j, tangent(q_j, vec(dist[1 + j], 0)))
            i_v = E_V_Q1 if j == 1 else E_V_Q2
            store(out, i_v, axpy(1.0 / m_Q, push, vec(out, i_v)))
    else:
        force_r, torque_r, _, _ = disturbance_terms(X, dist)
        T_1, T_2 = solve_tensions_disturbed(X, f_1, f_2, p_plant, force_r, torque_r)
        reduced_rhs_given_tensions(X, f_1, f_2, T_1, T_2, p_plant, dist, out)
    if attitude_on:
        for j in range(1, 3):
            R = _rotation_slot(X, j)
            base = F_R_1 + 12 * (j - 1)
            Omega = vec(X, base + 9)
            for i in range(3):
                r_x_w = cross((R[i, 0], R[i, 1], R[i, 2]), Omega)  # row i of R hat(Ω)
                store(out, base + 3 * i, r_x_w)
            store(out, base + 9, angular_acceleration(Omega, vec(moments[j - 1], 0), J_Q))
    else:
        for n in range(F_R_1, FULL_SIZE):
            out[n] = 0.0
    return T_1, T_2


@njit(cache=True)
def retract_full(model, attitude_on, X):
    """Unit vectors unit, angular velocities tangent, rotations orthonormal (in place)."""
    if model == MODEL_ELASTIC:
        retract_sphere_pair(X, E_Q_R, E_W_R)
    else:
        retract_sphere_pair(X, Q_R, W_R)
        retract_sphere_pair(X, Q_1, W_1)
        retract_sphere_pair(X, Q_2, W_2)
    if attitude_on:
        for j in range(1, 3):
            base = F_R_1 + 12 * (j - 1)
            r0 = unit(vec(X, base))
            r1 = unit(tangent(r0, vec(X, base + 3)))
            store(X, base, r0)
            store(X, base + 3, r1)
            store(X, base + 6, cross(r0, r1))


@njit(cache=True)
def control(model, attitude_on, X, xd_row, qd_row, p_ctrl, p_plant, gains, ff_mode, att, J_Q,
            rates, xm, cables, R_d, forces, moments):
    """Controller from the full state: returns ``(terms, problem, index, value)``.

    Fills ``xm`` (24) and ``cables`` (2, 2) (:func:`measure`), the desired attitudes ``R_d``
    (2, 3, 3), the applied forces ``forces`` (2, 3) and body moments ``moments`` (2, 3).
    ``rates`` (2, 2, 3) holds ``Ω_jd, Ω̇_jd`` (used as given). ``problem`` is 0, or the event code
    of a singular thrust axis / heading (fatal), with the quadrotor index and the quantity.
    """
    measure(model, X, p_plant, xm, cables)
    terms = control_terms(xm, xd_row, qd_row, p_ctrl, gains, ff_mode)
    problem = 0
    index = 0
    value = 0.0
    for j in range(1, 3):
        u = terms.C1.u if j == 1 else terms.C2.u
        if not attitude_on:
            store(forces[j - 1], 0, u)
            continue
        thrust = norm(u)
        b1d = vec(att, A_B1D)
        if not thrust >= att[A_MIN_THRUST]:
            problem, index, value = EV_THRUST_SINGULAR, j, thrust
            break
        heading = norm(cross(scale(1.0 / thrust, u), unit(b1d)))
        if not heading >= 1e-6:
            problem, index, value = EV_HEADING_SINGULAR, j, heading
            break
        desired_attitude(u, b1d, R_d[j - 1])
        R = _rotation_slot(X, j)
        Omega = vec(X, F_R_1 + 12 * (j - 1) + 9)
        _, _, f, M = attitude_control(u, R, Omega, R_d[j - 1], vec(rates[j - 1, 0], 0),
                                      vec(rates[j - 1, 1], 0), J_Q, att[A_K_R],
                                      att[A_K_OMEGA], att[A_EPS_R])
        store(forces[j - 1], 0, scale(f, column(R, 2)))
        store(moments[j - 1], 0, M)
    return terms, problem, index, value


@njit(cache=True)
def run_full_loop(k_start, k_stop, n_steps, X, carry, history, model, attitude_on, dt, xd, qd,
                  dist, ref_stride, p_ctrl, p_plant, gains, ff_mode, method, att, J_Q, k, c,
                  tension_only, min_cable_force, divergence_limit, min_separation,
                  states, plant_states, inputs, applied, tensions, errors, cables_out,
                  attitudes, body_rates, attitude_error_norms, events_code, events_step,
                  events_index, events_value):
    """Record samples ``k_start .. k_stop−1`` of the full closed loop, stepping ``X`` (48,).

    Same contract as :func:`twinlift.simulate.run_closed_loop` (chunks, events, status), plus:
    ``history`` (2, 2, 3, 3) the two previous desired attitudes (backward differences, carried
    between chunks with the count in ``carry``); outputs ``plant_states`` (n, 24), ``applied``
    (n, 2, 3) forces actually applied (N), ``cables_out`` (n, 2, 2) lengths (m) and rates (m/s),
    ``attitudes`` (n, 2, 3, 3), ``body_rates`` (n, 2, 3) rad/s, ``attitude_error_norms`` (n, 2, 2)
    ``|e_R|`` and ``|e_Ω|``.

    Integrators: ``euler`` holds the applied forces and the moments over the step; ``rk4-zoh``
    holds what a digital flight controller holds: without the attitude layer the thrust vectors
    ``u_j``, with it the thrust magnitudes ``f_j`` and the body moments ``M_j`` (the applied
    force ``f_j R_j e3`` turns with the body inside the step); ``rk4`` re-evaluates the whole
    controller at every stage (``Ω_jd, Ω̇_jd`` from the sample). See ``docs/integrators.md``.
    Rotations advance in the embedding R^9 and are re-orthonormalised after the step.
    """
    xm = np.empty(STATE_SIZE)
    cables = np.empty((2, 2))
    R_d = np.zeros((2, 3, 3))
    forces = np.zeros((2, 3))
    moments = np.zeros((2, 3))
    f_held = np.zeros(2)
    rates = np.zeros((2, 2, 3))
    slopes = np.empty((4, FULL_SIZE))
    stage = np.empty(FULL_SIZE)
    X_next = np.empty(FULL_SIZE)
    err = np.empty(ERROR_SIZE)
    n_events = int(carry[FC_N_EVENTS])
    slack_1 = carry[FC_SLACK_1] != 0.0
    slack_2 = carry[FC_SLACK_2] != 0.0
    n_history = int(carry[FC_HISTORY])
    backward = att[A_RATES_BACKWARD] != 0.0
    status = STATUS_COMPLETED
    k_next = k_start
    for kk in range(k_start, k_stop):
        i_ref = kk * ref_stride
        if attitude_on:
            # desired attitude at this sample (needs u, hence a first controller pass with the
            # previous rates; the moment is recomputed below with the new rates)
            terms, problem, index, value = control(model, attitude_on, X, xd[i_ref], qd[i_ref],
                                                   p_ctrl, p_plant, gains, ff_mode, att, J_Q,
                                                   rates, xm, cables, R_d, forces, moments)
            if problem == 0:
                for j in range(2):
                    if backward and n_history >= 2:
                        w, w_dot = desired_rates_backward(history[1, j], history[0, j], R_d[j],
                                                          dt)
                        store(rates[j, 0], 0, w)
                        store(rates[j, 1], 0, w_dot)
                    else:
                        for cc in range(3):
                            rates[j, 0, cc] = 0.0
                            rates[j, 1, cc] = 0.0
                terms, problem, index, value = control(model, attitude_on, X, xd[i_ref],
                                                       qd[i_ref], p_ctrl, p_plant, gains,
                                                       ff_mode, att, J_Q, rates, xm, cables,
                                                       R_d, forces, moments)
        else:
            terms, problem, index, value = control(model, attitude_on, X, xd[i_ref], qd[i_ref],
                                                   p_ctrl, p_plant, gains, ff_mode, att, J_Q,
                                                   rates, xm, cables, R_d, forces, moments)
        n_1 = terms.C1.n
        n_2 = terms.C2.n
        if not (n_1 >= min_cable_force and n_2 >= min_cable_force):
            j, n_j = (1, n_1) if not n_1 >= min_cable_force else (2, n_2)
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_CABLE_FORCE_SINGULAR, kk, j, n_j)
            status = STATUS_STOPPED
            break
        if problem != 0:
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, problem, kk, index, value)
            status = STATUS_STOPPED
            break
        T_1, T_2 = plant_rhs(model, attitude_on, X, forces, moments, p_plant, k, c, tension_only,
                             dist[i_ref], J_Q, slopes[0])
        error_norms_into(terms, err)
        bad = non_finite_quantity(vec(forces[0], 0), vec(forces[1], 0), T_1, T_2, err)
        if bad == FINITE and not all_finite(moments):
            bad = NON_FINITE_CONTROL
        if bad != FINITE:
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_NON_FINITE, kk, bad, np.nan)
            status = STATUS_STOPPED
            break

        # ---- record sample kk
        states[kk] = xm
        for n in range(STATE_SIZE):
            plant_states[kk, n] = X[n]
        for j in range(2):
            u = terms.C1.u if j == 0 else terms.C2.u
            store(inputs[kk, j], 0, u)
            for cc in range(3):
                applied[kk, j, cc] = forces[j, cc]
            cables_out[kk, j, 0] = cables[j, 0]
            cables_out[kk, j, 1] = cables[j, 1]
            if attitude_on:
                R = _rotation_slot(X, j + 1)
                Omega = vec(X, F_OMEGA_1 + 12 * j)
                attitudes[kk, j] = R
                store(body_rates[kk, j], 0, Omega)
                e_R, e_W, _ = attitude_errors(R, Omega, R_d[j], vec(rates[j, 0], 0))
                attitude_error_norms[kk, j, 0] = norm(e_R)
                attitude_error_norms[kk, j, 1] = norm(e_W)
        tensions[kk, 0] = T_1
        tensions[kk, 1] = T_2
        errors[kk] = err
        k_next = kk + 1

        # slack / taut transitions: a tension-only cable is slack at T = 0; otherwise T < 0
        # means the taut-cable (reduced) or bilateral-spring (elastic) model pushes
        is_slack_1 = T_1 <= 0.0 if tension_only else T_1 < 0.0
        is_slack_2 = T_2 <= 0.0 if tension_only else T_2 < 0.0
        on_code = EV_CABLE_SLACK if tension_only else EV_TENSION_NEGATIVE
        off_code = EV_CABLE_TAUT if tension_only else EV_TENSION_RESTORED
        if is_slack_1 != slack_1:
            slack_1 = is_slack_1
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, on_code if slack_1 else off_code, kk, 1, T_1)
        if is_slack_2 != slack_2:
            slack_2 = is_slack_2
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, on_code if slack_2 else off_code, kk, 2, T_2)
        worst = worst_error(err)
        if err[worst] > divergence_limit:
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_DIVERGED, kk, worst, err[worst])
            status = STATUS_STOPPED
            break
        if min_separation > 0.0:
            separation = _separation(model, X, xm, p_plant)
            if separation < min_separation:
                n_events = push_event(events_code, events_step, events_index, events_value,
                                      n_events, EV_TOO_CLOSE, kk, 0, separation)
                status = STATUS_STOPPED
                break
        if attitude_on:
            history[1] = history[0]
            history[0] = R_d
            n_history = min(n_history + 1, 2)
        if kk == n_steps:
            break

        # ---- step
        if method == INT_EULER:
            for n in range(FULL_SIZE):
                X_next[n] = X[n] + dt * slopes[0, n]
        else:
            hold_thrust = method == INT_RK4_ZOH and attitude_on
            if hold_thrust:  # a digital flight controller holds f_j and M_j, not f_j R_j e3
                for j in range(2):
                    f_held[j] = dot(vec(forces[j], 0), column(_rotation_slot(X, j + 1), 2))
            for s in range(1, 4):
                h = dt if s == 3 else 0.5 * dt
                i_stage = i_ref + (2 if s == 3 else 1)
                for n in range(FULL_SIZE):
                    stage[n] = X[n] + h * slopes[s - 1, n]
                if method != INT_RK4_ZOH:
                    control(model, attitude_on, stage, xd[i_stage], qd[i_stage], p_ctrl, p_plant,
                            gains, ff_mode, att, J_Q, rates, xm, cables, R_d, forces, moments)
                elif hold_thrust:  # the held thrust turns with the body inside the step
                    for j in range(2):
                        store(forces[j], 0, scale(f_held[j],
                                                  column(_rotation_slot(stage, j + 1), 2)))
                plant_rhs(model, attitude_on, stage, forces, moments, p_plant, k, c,
                          tension_only, dist[i_stage], J_Q, slopes[s])
            sixth = dt / 6.0
            for n in range(FULL_SIZE):
                X_next[n] = X[n] + sixth * (slopes[0, n] + 2.0 * slopes[1, n]
                                            + 2.0 * slopes[2, n] + slopes[3, n])
        retract_full(model, attitude_on, X_next)
        if not all_finite(X_next):
            n_events = push_event(events_code, events_step, events_index, events_value,
                                  n_events, EV_NON_FINITE, kk + 1, 0, np.nan)
            status = STATUS_STOPPED
            break
        X[:] = X_next
    carry[FC_SLACK_1] = 1.0 if slack_1 else 0.0
    carry[FC_SLACK_2] = 1.0 if slack_2 else 0.0
    carry[FC_N_EVENTS] = n_events
    carry[FC_HISTORY] = n_history
    return k_next, status


@njit(cache=True)
def _separation(model, X, xm, p_plant):
    """|x_Q2 − x_Q1| (m)."""
    if model == MODEL_ELASTIC:
        return norm(sub(vec(X, E_X_Q2), vec(X, E_X_Q1)))
    L_r = p_plant[P_L_R]
    L_c = p_plant[P_L_C]
    return norm(sub(scale(2.0 * L_r, vec(xm, Q_R)),
                    scale(L_c, sub(vec(xm, Q_2), vec(xm, Q_1)))))


def simulate_full(sc, prep, progress):
    """Run :func:`run_full_loop` for a scenario (called by :func:`twinlift.simulate`)."""
    from twinlift.events import STATUS_NAMES, decode_events, new_event_arrays
    from twinlift.layout import MODELS
    from twinlift.result import Result

    solver = sc.solver
    n = prep.n_steps + 1
    X = initial_full_state(sc, prep)
    carry = np.zeros(FC_SIZE)
    history = np.zeros((2, 2, 3, 3))
    model = MODELS[sc.model]
    attitude_on = sc.attitude.enabled
    k, c = sc.cable.stiffness_and_damping(sc.params.m_Q)
    J_Q = np.array(sc.params.J_Q, dtype=float)
    att = sc.attitude.to_array()
    out = {
        "states": np.empty((n, STATE_SIZE)), "plant_states": np.empty((n, STATE_SIZE)),
        "inputs": np.empty((n, 2, 3)), "applied": np.empty((n, 2, 3)),
        "tensions": np.empty((n, 2)), "errors": np.empty((n, ERROR_SIZE)),
        "cables": np.empty((n, 2, 2)), "attitudes": np.zeros((n, 2, 3, 3)),
        "body_rates": np.zeros((n, 2, 3)), "attitude_errors": np.zeros((n, 2, 2)),
    }
    events = new_event_arrays()

    def run_chunk(k_start, k_stop):
        return run_full_loop(
            k_start, k_stop, prep.n_steps, X, carry, history, model, attitude_on, solver.dt,
            prep.xd, prep.qd, prep.dist, prep.ref_stride, prep.p_ctrl, prep.params, prep.gains,
            sc.controller.feedforward_code, solver.integrator_code, att, J_Q, k, c,
            sc.cable.tension_only, sc.controller.min_cable_force, solver.divergence_limit,
            solver.min_separation, out["states"], out["plant_states"], out["inputs"],
            out["applied"], out["tensions"], out["errors"], out["cables"], out["attitudes"],
            out["body_rates"], out["attitude_errors"], *events)

    n_samples, status_code = driver.run_in_chunks(run_chunk, n, progress, sc.name)
    n_events = int(carry[FC_N_EVENTS])
    elastic = sc.model == "elastic"
    return Result(
        scenario=sc,
        t=prep.t[:n_samples],
        state=out["states"][:n_samples],
        inputs=out["inputs"][:n_samples],
        tensions=out["tensions"][:n_samples],
        error_array=out["errors"][:n_samples],
        reference_array=prep.reference_at_samples(n_samples),
        events=(decoded := decode_events(*events, n_events, solver.dt)),
        status=STATUS_NAMES[status_code],
        events_dropped=n_events - len(decoded),
        plant_state=out["plant_states"][:n_samples] if elastic else None,
        applied_forces=out["applied"][:n_samples] if attitude_on else None,
        cables=out["cables"][:n_samples] if elastic else None,
        attitudes=out["attitudes"][:n_samples] if attitude_on else None,
        body_rates=out["body_rates"][:n_samples] if attitude_on else None,
        attitude_errors=out["attitude_errors"][:n_samples] if attitude_on else None,
    )
