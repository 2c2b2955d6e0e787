"""The two plants of the one loop, each as the same four parts (``docs/architecture.md``).

A plant is four module-level compiled functions that :func:`twinlift.engine.loop.run_loop`
takes as arguments (Numba specialises the loop once per plant and keeps each in its cache):

``evaluate(model, opts, X, xd_row, qd_row, dist_row, ws) -> Sample``
    the controller at a sample (with the attitude layer: desired attitudes, desired rates by
    backward differences, thrusts and moments), the tensions, the eight error norms into
    ``ws.err`` and the applied forces/moments into ``ws.forces``/``ws.moments``;
``slope(model, opts, X, stage, s, xd, qd, i_stage, dist_row, ws, sample, out)``
    the time derivative for integrator stage ``s`` (0: at the sample itself; 1–3: the RK4
    stages at ``stage``) with what the integrator holds or re-evaluates (``docs/integrators.md``);
``retract(model, X)``
    back onto the manifold after a step (unit vectors, tangent rates, orthonormal rotations);
``separation(model, X, ws)``
    ``|x_Q2 − x_Q1|`` (m).

Plants:

* **reduced** (24 slots, ``docs/equations.md`` §3): the paper's setup, thrust forces applied as
  commanded;
* **full** (48 slots, §2 and §5): the reduced or the elastic plant (maximal coordinates,
  optionally tension-only cables), with or without the attitude layer (``R_j ∈ SO(3)``, the
  applied force ``f_j R_j e3``). The controller sees the measured reduced state (§2, "Cable
  quantities").

The order of floating-point operations is that of the loops these parts replaced, so every
result kept its bits (``tests/golden``).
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
from twinlift.engine.estimator import EST_SIZE, estimate
from twinlift.engine.laws import control_law
from twinlift.engine.sensors import measure_attitude, measure_with_noise
from twinlift.engine.structs import OUTLINED, PART, Options, Plant, Sample, Workspace
from twinlift.engine.vehicle import (
    apply_vehicle,
    control_instant,
    held_thrusts,
    issue_command,
    limit_tilts,
)
from twinlift.events import EV_HEADING_SINGULAR, EV_THRUST_SINGULAR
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
from twinlift.layout import (
    A_B1D,
    A_EPS_R,
    A_K_OMEGA,
    A_K_R,
    A_MIN_THRUST,
    A_RATES_BACKWARD,
    CMD_SIZE,
    E_Q_R,
    E_V_Q1,
    E_V_Q2,
    E_V_R,
    E_W_R,
    E_X_Q1,
    E_X_Q2,
    E_X_R,
    F_R_1,
    FULL_SIZE,
    INT_RK4,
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
    V_DELAY_STEPS,
    V_EST_ON,
    V_ON,
    V_R,
    V_RATE_STEPS,
    V_SENSE_ON,
    W_1,
    W_2,
    W_R,
    X_R,
)
from twinlift.models.elastic import cable_quantities, elastic_rhs
from twinlift.models.quadrotor import angular_acceleration
from twinlift.models.reduced import (
    disturbance_terms,
    quadrotor_separation,
    reduced_rhs_disturbed,
    reduced_rhs_given_tensions,
    solve_tensions_disturbed,
)

#: the control law the plants call: the built-in laws, chosen by ``Model.law`` at run time
#: (``twinlift.engine.controllers`` binds a law registered under another name in copies)
controller_law = control_law


@njit(cache=True, nogil=True)
def new_workspace(n_state, given, n_queue=1):
    """A fresh :data:`Workspace` for a plant state of ``n_state`` slots; ``n_queue``: the
    vehicle's delay steps + 1."""
    return Workspace(np.zeros(STATE_SIZE), np.zeros((2, 2)), np.zeros((2, 3, 3)),
                     np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), np.zeros((2, 2, 3)),
                     np.zeros((2, 2, 3, 3)), np.zeros(1, dtype=np.int64),
                     np.zeros((4, n_state)), np.zeros(n_state), np.zeros(n_state),
                     np.zeros(8), np.zeros((3, 4, 3)), given, np.zeros((2, 3, 3)),
                     np.zeros((max(n_queue, 1), 2, CMD_SIZE)), np.zeros((3, 2, CMD_SIZE)),
                     np.zeros(1, dtype=np.int64), np.zeros(EST_SIZE), np.zeros((2, 3, 3)))


def make_workspace(n_state, given, n_queue=1):
    """:func:`new_workspace` called from Python: the same arrays and types, built by NumPy.
    Nothing to compile (the compiled function's boxing of a 21-array named tuple took 1.7 s of
    a cold ``twinlift reproduce``); the batch rows call the compiled one."""
    return new_workspace.py_func(n_state, given, n_queue)


def delay_ring(model) -> int:
    """:func:`queue_length` from Python (nothing to compile)."""
    return queue_length.py_func(model)


@njit(cache=True, nogil=True)
def queue_length(model):
    """Length of the vehicle's delay ring: delay steps + 1."""
    return int(model.vehicle[V_DELAY_STEPS]) + 1


# =============================================================================================
# reduced plant (24 slots): the paper's configuration
# =============================================================================================


@njit(**PART)
def reduced_evaluate(model, opts, X, xd_row, qd_row, dist_row, ws):
    """Controller, tensions and error norms at a reduced state ``X`` (24,)."""
    u_1, u_2, n_1, n_2 = controller_law(model, X, xd_row, qd_row, ws.err, True)
    force_r, torque_r, _, _ = disturbance_terms(X, dist_row)
    T_1, T_2 = solve_tensions_disturbed(X, u_1, u_2, model.p_plant, force_r, torque_r)
    store(ws.forces[0], 0, u_1)
    store(ws.forces[1], 0, u_2)
    return Sample(n_1, n_2, u_1, u_2, T_1, T_2, 0, 0, 0.0)


@njit(**PART)
def reduced_slope(model, opts, X, stage, s, xd, qd, i_stage, dist_row, ws, sample, out):
    """Stage ``s`` slope of the reduced plant: the sample's tensions for s = 0; ``rk4``
    re-evaluates the controller at the stage, ``euler``/``rk4-zoh`` hold ``u_j``."""
    if s == 0:
        reduced_rhs_given_tensions(X, sample.u_1, sample.u_2, sample.T_1, sample.T_2,
                                   model.p_plant, dist_row, out)
        return
    u_1 = sample.u_1
    u_2 = sample.u_2
    if opts.method == INT_RK4:
        u_1, u_2, _, _ = controller_law(model, stage, xd[i_stage], qd[i_stage], ws.err, False)
    reduced_rhs_disturbed(stage, u_1, u_2, model.p_plant, dist_row, out)


# --- the reduced plant with a vehicle (point-mass quadrotors; its own compiled loop) ---------


@njit(**PART)
def measurement_for_law(vehicle, ws):
    """``ws.xm`` (the exact reduced state on entry) becomes what the law sees at a control
    instant: the measurement of ``[sensors]``, then the estimate of ``[estimator]``."""
    if vehicle[V_SENSE_ON] != 0.0:
        measure_with_noise(vehicle, ws.act_count[0], ws.xm)
    if vehicle[V_EST_ON] != 0.0:
        estimate(vehicle, ws.est, ws.xm)


@njit(**PART)
def reduced_vehicle_evaluate(model, opts, X, xd_row, qd_row, dist_row, ws):
    """:func:`reduced_evaluate` with the vehicle path of :func:`full_commands` (the
    controller at its rate, on the measurement and the filter with ``[sensors]``, the command
    limited, delayed and lagged into ``ws.forces``); the tensions are those of the applied
    forces, the sample's ``u_j`` the latest issued commands."""
    vehicle = model.vehicle
    held = not control_instant(vehicle, ws.act_count)
    sensed = not held and (vehicle[V_SENSE_ON] != 0.0 or vehicle[V_EST_ON] != 0.0)
    for i in range(STATE_SIZE):
        ws.xm[i] = X[i]
    u_1 = u_2 = (0.0, 0.0, 0.0)
    n_1 = n_2 = 0.0
    # one call site of the law (each call site is an inlined copy of the whole controller):
    # with [sensors] it runs on the exact state (the recorded errors), then on the measurement
    for run in range(2 if sensed else 1):
        if run == 1:
            measurement_for_law(vehicle, ws)
        u_1, u_2, n_1, n_2 = controller_law(model, ws.xm, xd_row, qd_row, ws.err, run == 0)
    if held:
        u_1, u_2 = held_thrusts(ws)
    else:
        u_1, u_2 = limit_tilts(vehicle, u_1, u_2, ws.act_state[0])
        no_moment = (0.0, 0.0, 0.0)
        issue_command(vehicle, False, u_1, 0.0, no_moment, ws.act_state[0, 0])
        issue_command(vehicle, False, u_2, 0.0, no_moment, ws.act_state[0, 1])
    apply_vehicle(model, ws)
    force_r, torque_r, _, _ = disturbance_terms(X, dist_row)
    T_1, T_2 = solve_tensions_disturbed(X, vec(ws.forces[0], 0), vec(ws.forces[1], 0),
                                        model.p_plant, force_r, torque_r)
    return Sample(n_1, n_2, u_1, u_2, T_1, T_2, 0, 0, 0.0)


@njit(**PART)
def reduced_vehicle_slope(model, opts, X, stage, s, xd, qd, i_stage, dist_row, ws, sample,
                          out):
    """Stage ``s`` slope of the reduced plant holding the applied forces ``ws.forces``
    (``euler``/``rk4-zoh``: a vehicle holds its inputs over the step)."""
    a_1, a_2 = vec(ws.forces[0], 0), vec(ws.forces[1], 0)
    if s == 0:
        reduced_rhs_given_tensions(X, a_1, a_2, sample.T_1, sample.T_2, model.p_plant,
                                   dist_row, out)
        return
    reduced_rhs_disturbed(stage, a_1, a_2, model.p_plant, dist_row, out)


@njit(**PART)
def reduced_retract(model, X):
    """Unit q's and tangent ω's of a reduced state (in place)."""
    retract_sphere_pair(X, Q_R, W_R)
    retract_sphere_pair(X, Q_1, W_1)
    retract_sphere_pair(X, Q_2, W_2)


@njit(**PART)
def reduced_separation(model, X, ws):
    return quadrotor_separation(X, model.p_plant)


# =============================================================================================
# full plant (48 slots): reduced or elastic, with or without the attitude layer
# =============================================================================================


@njit(**PART)
def copy_rotations(X, R):
    """R_1, R_2 out of the full state into ``R`` (2, 3, 3) (row-major)."""
    for j in range(2):
        start = F_R_1 + 12 * j
        for r in range(3):
            for c in range(3):
                R[j, r, c] = X[start + 3 * r + c]


@njit(cache=True, nogil=True, inline="always")
def thrust_axis(X, j):
    """``R_j e3`` (the third column of R_j, row-major in the full state) as a 3-tuple."""
    start = F_R_1 + 12 * (j - 1)
    return X[start + 2], X[start + 5], X[start + 8]


@njit(**PART)
def measure(model, X, xm, cables):
    """Measured reduced state ``xm`` (24,) and cable lengths/rates ``cables`` (2, 2) from ``X``.

    For the reduced plant ``xm`` is the plant state itself and the cables have length ``L_c``.
    """
    p_plant = model.p_plant
    if model.plant == MODEL_ELASTIC:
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


@njit(cache=True, nogil=True)
def plant_rhs(model, X, forces, moments, dist, out):
    """Time derivative of the full state into ``out`` (48,) for applied forces ``forces`` (2, 3)
    (N, inertial) and body moments ``moments`` (2, 3) (N m); returns the tensions ``(T_1, T_2)``.

    ``dist`` (4, 3): the §6 disturbances of this instant; on the elastic plant ``Δx_r`` is a
    force on the rod, ``Δq_r`` the torque ``L_r Δq_r`` (tangent), and ``Δq_j`` the force
    ``q_j × Δq_j`` on quadrotor j — the same effect as in the reduced model.
    """
    p_plant = model.p_plant
    f_1 = vec(forces[0], 0)
    f_2 = vec(forces[1], 0)
    if model.plant == MODEL_ELASTIC:
        T_1, T_2 = elastic_rhs(X, f_1, f_2, p_plant, model.cable_k, model.cable_c,
                               model.tension_only, out)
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
    if model.attitude_on:
        for j in range(1, 3):
            base = F_R_1 + 12 * (j - 1)
            Omega = vec(X, base + 9)
            for i in range(3):
                row = (X[base + 3 * i], X[base + 3 * i + 1], X[base + 3 * i + 2])
                r_x_w = cross(row, Omega)  # row i of R hat(Ω)
                store(out, base + 3 * i, r_x_w)
            store(out, base + 9, angular_acceleration(Omega, vec(moments[j - 1], 0), model.J_Q))
    else:
        for n in range(F_R_1, FULL_SIZE):
            out[n] = 0.0
    return T_1, T_2


@njit(**PART)
def _attitude_command(model, X, j, u, ws, sensed):
    """Thrust f_j R_j e3 and moment M_j of quadrotor j (§5) into ``ws.forces``/``ws.moments``,
    from ``u`` and the desired attitude and rates already in ``ws``; returns ``(f_j, M_j)``.
    ``sensed`` (a control instant with ``[sensors]``): the controller sees the measured
    attitude and body rates; the applied force turns with the true attitude."""
    att = model.att
    R = ws.R[j - 1]
    Omega = vec(X, F_R_1 + 12 * (j - 1) + 9)
    R_seen = R
    if sensed:
        Omega = measure_attitude(model.vehicle, ws.act_count[0], j, R, Omega, ws.R_meas[j - 1])
        R_seen = ws.R_meas[j - 1]
    _, _, f, M = attitude_control(u, R_seen, Omega, ws.R_d[j - 1], vec(ws.rates[j - 1, 0], 0),
                                  vec(ws.rates[j - 1, 1], 0), model.J_Q, att[A_K_R],
                                  att[A_K_OMEGA], att[A_EPS_R])
    store(ws.forces[j - 1], 0, scale(f, column(R, 2)))
    store(ws.moments[j - 1], 0, M)
    return f, M


@njit(**OUTLINED)
def take_command(model, X, u, f, M, ws):
    """The vehicle of :class:`twinlift.Plant`: the command ``u`` (2, 3) N, ``f`` (2,) N and
    ``M`` (2, 3) N m (the attitude layer's) is issued at a control instant (the tilt limit
    flags ``u``; thrust, moment and rotor limits as in the loop) and ignored in between; then
    one sample of delay and lag into ``ws.forces``/``ws.moments`` at the full state ``X``."""
    vehicle = model.vehicle
    if model.attitude_on:  # the current attitudes: the applied force is f_j R_j e3
        copy_rotations(X, ws.R)
    if control_instant(vehicle, ws.act_count):
        latest = ws.act_state[0]
        u_1, u_2 = limit_tilts(vehicle, vec(u[0], 0), vec(u[1], 0), latest)
        issue_command(vehicle, model.attitude_on, u_1, f[0], vec(M[0], 0), latest[0])
        issue_command(vehicle, model.attitude_on, u_2, f[1], vec(M[1], 0), latest[1])
    apply_vehicle(model, ws)


@njit(**OUTLINED)
def _update_rates(model, opts, ws):
    """Desired rates Ω_jd, Ω̇_jd of this sample (backward differences of the last three desired
    attitudes, or zero), then the history moves on by one sample."""
    backward = model.att[A_RATES_BACKWARD] != 0.0
    n_history = ws.n_history[0]
    for j in range(2):
        if backward and n_history >= 2:
            w, w_dot = desired_rates_backward(ws.history[1, j], ws.history[0, j], ws.R_d[j],
                                              opts.dt)
            store(ws.rates[j, 0], 0, w)
            store(ws.rates[j, 1], 0, w_dot)
        else:
            for c in range(3):
                ws.rates[j, 0, c] = 0.0
                ws.rates[j, 1, c] = 0.0
    for j in range(2):  # element copies: no temporaries
        for r in range(3):
            for c in range(3):
                ws.history[1, j, r, c] = ws.history[0, j, r, c]
                ws.history[0, j, r, c] = ws.R_d[j, r, c]
    ws.n_history[0] = min(n_history + 1, 2)


@njit(**PART)
def full_commands(model, opts, X, xd_row, qd_row, ws, at_sample):
    """Measure, run the controller once and (attitude layer) the attitude controller.

    Fills ``ws.xm``, ``ws.cables``, ``ws.R_d``, ``ws.forces``, ``ws.moments``. At a sample
    (``at_sample``) the desired rates are updated from the desired-attitude history first; at an
    RK4 stage they are used as given (and the error norms are not computed). Returns
    ``(u_1, u_2, n_1, n_2, problem, index, value)``: the control law's thrust forces and desired
    cable-force magnitudes; ``problem`` is 0 or the event code of a singular thrust axis /
    heading, with the quadrotor and quantity.

    With a vehicle (``model.vehicle[V_ON]``, samples only: the vehicle holds its inputs over
    each step) the controller runs at its own rate (between updates only the error norms of the
    sample are computed and the latest command is returned), its command is limited, and the
    applied forces and moments come out of the delay and the motor lag
    (:mod:`twinlift.engine.vehicle`).
    """
    measure(model, X, ws.xm, ws.cables)
    if model.attitude_on:
        copy_rotations(X, ws.R)
    vehicle = model.vehicle
    with_vehicle = at_sample and vehicle[V_ON] != 0.0
    held = with_vehicle and not control_instant(vehicle, ws.act_count)
    sensed = (with_vehicle and not held
              and (vehicle[V_SENSE_ON] != 0.0 or vehicle[V_EST_ON] != 0.0))
    u_1 = u_2 = (0.0, 0.0, 0.0)
    n_1 = n_2 = 0.0
    # one call site of the law (each call site is an inlined copy of the whole controller):
    # with [sensors] it runs on the exact state (the recorded errors), then on the measurement
    for run in range(2 if sensed else 1):
        if run == 1:
            measurement_for_law(vehicle, ws)
        u_1, u_2, n_1, n_2 = controller_law(model, ws.xm, xd_row, qd_row, ws.err,
                                            at_sample and run == 0)
    if held:  # between control instants: the error norms only, the latest command held
        u_1, u_2 = held_thrusts(ws)
        apply_vehicle(model, ws)
        return u_1, u_2, n_1, n_2, 0, 0, 0.0
    if sensed:  # the exact state again for the guards and the recorder
        measure(model, X, ws.xm, ws.cables)
    if with_vehicle:
        u_1, u_2 = limit_tilts(vehicle, u_1, u_2, ws.act_state[0])
    problem = 0
    index = 0
    value = 0.0
    att = model.att
    for j in range(1, 3):
        u = u_1 if j == 1 else u_2
        if not model.attitude_on:
            store(ws.forces[j - 1], 0, u)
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
        desired_attitude(u, b1d, ws.R_d[j - 1])
    f_1 = f_2 = 0.0
    M_1 = M_2 = (0.0, 0.0, 0.0)
    if model.attitude_on:
        # the quadrotors with a desired attitude: both, or at an RK4 stage those before a
        # singular one (a sample with a problem stops the run)
        n_commanded = 2 if problem == 0 else (0 if at_sample else index - 1)
        noisy = False
        if at_sample and problem == 0:
            if with_vehicle:  # the desired rates difference the controller's own period
                period = opts.dt * vehicle[V_RATE_STEPS]
                _update_rates(model, Options(opts.method, period, opts.n_steps,
                                             opts.min_cable_force, opts.divergence_limit,
                                             opts.min_separation), ws)
            else:
                _update_rates(model, opts, ws)
            noisy = sensed and vehicle[V_SENSE_ON] != 0.0
        for j in range(1, n_commanded + 1):  # one call site, as for the law
            f, M = _attitude_command(model, X, j, u_1 if j == 1 else u_2, ws, noisy)
            if j == 1:
                f_1, M_1 = f, M
            else:
                f_2, M_2 = f, M
    if with_vehicle and problem == 0:
        issue_command(vehicle, model.attitude_on, u_1, f_1, M_1, ws.act_state[0, 0])
        issue_command(vehicle, model.attitude_on, u_2, f_2, M_2, ws.act_state[0, 1])
        apply_vehicle(model, ws)
    return u_1, u_2, n_1, n_2, problem, index, value


@njit(**PART)
def full_evaluate(model, opts, X, xd_row, qd_row, dist_row, ws):
    """Controller (once), attitude layer, tensions and error norms at a full state ``X`` (48,);
    the plant's slope at ``X`` goes into ``ws.slopes[0]`` (its tensions are the sample's)."""
    u_1, u_2, n_1, n_2, problem, index, value = full_commands(model, opts, X, xd_row, qd_row,
                                                              ws, True)
    T_1 = 0.0
    T_2 = 0.0
    if problem == 0:
        T_1, T_2 = plant_rhs(model, X, ws.forces, ws.moments, dist_row, ws.slopes[0])
    return Sample(n_1, n_2, u_1, u_2, T_1, T_2, problem, index, value)


@njit(**PART)
def full_slope(model, opts, X, stage, s, xd, qd, i_stage, dist_row, ws, sample, out):
    """Stage ``s`` slope of the full plant. s = 0 was computed by :func:`full_evaluate`.

    ``rk4`` re-evaluates the whole controller at every stage (desired rates from the sample);
    ``rk4-zoh`` holds what a digital flight controller holds: without the attitude layer the
    thrust vectors, with it the thrust magnitudes f_j and the moments M_j (the applied force
    f_j R_j e3 turns with the body inside the step).
    """
    if s == 0:
        return
    hold_thrust = opts.method == INT_RK4_ZOH and model.attitude_on
    if hold_thrust and s == 1:  # f_j from the sample's applied force and attitude
        for j in range(2):
            ws.f_held[j] = dot(vec(ws.forces[j], 0), thrust_axis(X, j + 1))
    if opts.method == INT_RK4:
        full_commands(model, opts, stage, xd[i_stage], qd[i_stage], ws, False)
    elif hold_thrust:
        for j in range(2):
            store(ws.forces[j], 0, scale(ws.f_held[j], thrust_axis(stage, j + 1)))
    plant_rhs(model, stage, ws.forces, ws.moments, dist_row, out)


@njit(**PART)
def full_retract(model, X):
    """Unit vectors unit, angular velocities tangent, rotations orthonormal (in place)."""
    if model.plant == MODEL_ELASTIC:
        retract_sphere_pair(X, E_Q_R, E_W_R)
    else:
        retract_sphere_pair(X, Q_R, W_R)
        retract_sphere_pair(X, Q_1, W_1)
        retract_sphere_pair(X, Q_2, W_2)
    if model.attitude_on:
        for j in range(1, 3):
            base = F_R_1 + 12 * (j - 1)
            r0 = unit(vec(X, base))
            r1 = unit(tangent(r0, vec(X, base + 3)))
            store(X, base, r0)
            store(X, base + 3, r1)
            store(X, base + 6, cross(r0, r1))


@njit(**PART)
def full_separation(model, X, ws):
    """|x_Q2 − x_Q1| (m): from the plant state (elastic) or the measured state (reduced)."""
    if model.plant == MODEL_ELASTIC:
        return norm(sub(vec(X, E_X_Q2), vec(X, E_X_Q1)))
    return quadrotor_separation(ws.xm, model.p_plant)


@njit(cache=True, nogil=True)
def attitude_error_norms(X, j, ws):
    """``(|e_R|, |e_Ω|)`` of quadrotor j at the sample (§5; ``ws.R`` holds its attitudes)."""
    R = ws.R[j - 1]
    Omega = vec(X, F_R_1 + 12 * (j - 1) + 9)
    e_R, e_W, _ = attitude_errors(R, Omega, ws.R_d[j - 1], vec(ws.rates[j - 1, 0], 0))
    return norm(e_R), norm(e_W)


@njit(cache=True)
def closed_loop_derivative(model, opts, X, xd_row, qd_row, dist_row, ws, out):
    """``dX/dt`` (48,) of the closed loop without the attitude layer (the adaptive path's
    right-hand side); returns the tensions."""
    full_commands(model, opts, X, xd_row, qd_row, ws, False)
    return plant_rhs(model, X, ws.forces, ws.moments, dist_row, out)


#: the two plants, as the loop takes them
REDUCED = Plant("reduced", reduced_evaluate, reduced_slope, reduced_retract, reduced_separation)
REDUCED_VEHICLE = Plant("reduced_vehicle", reduced_vehicle_evaluate, reduced_vehicle_slope,
                        reduced_retract, reduced_separation)
FULL = Plant("full", full_evaluate, full_slope, full_retract, full_separation)
