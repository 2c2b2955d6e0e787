"""The structure-of-arrays fast path of :func:`twinlift.simulate_batch`: explicit Euler on the
reduced plant, blocks of :data:`LANES` scenarios stepped together.

Everything it computes per lane comes from the same Python functions as the one loop
(``control_terms``, ``disturbance_terms``, ``solve_tensions_disturbed``, ``accelerations``, the
geometry helpers, the guards ``fault_before_record``, ``fault_after_record`` and
``cable_state_update``, the running metrics ``running_error`` and ``running_extremes`` of
``record_metrics``), recompiled for tuples by :func:`lane_version`; only the skeleton (masks
instead of ``break``, the per-lane state in two arrays, the order in which the guards' events
win) is its own. Its metrics equal those of the one loop bit for bit (``tests/test_batch.py``,
``tests/golden``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from twinlift.control.geometric import control_terms
from twinlift.engine.record import (
    running_error,
    running_extremes,
    running_verdict,
    write_metrics,
    write_verdict_metrics,
)
from twinlift.events import EV_NON_FINITE, STATUS_COMPLETED, STATUS_STOPPED
from twinlift.geometry import axpy as _axpy_s
from twinlift.geometry import cross as _cross_s
from twinlift.geometry import norm as _norm_s
from twinlift.geometry import tangent as _tangent_s
from twinlift.geometry import unit as _unit_s
from twinlift.geometry import vec as _vec_s
from twinlift.guards import cable_state_update, fault_after_record, fault_before_record
from twinlift.layout import (
    FF_EXACT,
    P_L_C,
    P_M_Q,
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
from twinlift.models.reduced import accelerations as _accelerations_s
from twinlift.models.reduced import disturbance_terms, solve_tensions_disturbed
from twinlift.models.reduced import quadrotor_separation as _quad_distance

# =============================================================================================
# structure-of-arrays fast path (explicit Euler): the same functions, vectorised across lanes
# =============================================================================================
#
# The AoS kernel above runs one scenario per thread, scalar code at ~75 % of the scalar
# floating-point bound. To use the SIMD units, scenarios are processed in blocks of LANES
# "lanes" with the state stored across lanes (X[n, lane]) and one loop over the lanes at every
# step, which LLVM vectorises. The loop body calls the *same* Python functions as the AoS kernel
# (control_terms, disturbance_terms, solve_tensions_disturbed, accelerations, the geometry
# helpers, settling_update), recompiled by :func:`lane_version` with two differences that do not
# change any value: inputs are tuples instead of arrays (so no array views, no reference counting
# in the loop), and ``error_model="numpy"`` (a division by zero gives inf/NaN instead of raising;
# such values are caught by the non-finite checks, as they would be in simulate()). IEEE
# operations on each lane in the same order give the same bits as the scalar code (tested).
# Events and stops become per-lane masks: a stopped lane keeps its state and stops updating.

LANES = 64

_LANE_FUNCTIONS: dict = {}


def lane_version(func):
    """``func`` (a Numba function) recompiled for the lane loop, with all its Numba callees.

    Same Python source; ``error_model="numpy"``, ``inline="always"``; distinct qualified names,
    so that the on-disk cache keeps both versions apart.
    """
    import types

    from numba.core.registry import CPUDispatcher

    if func in _LANE_FUNCTIONS:
        return _LANE_FUNCTIONS[func]
    py = func.py_func
    namespace = dict(py.__globals__)
    copy = types.FunctionType(py.__code__, namespace, py.__name__, py.__defaults__,
                              py.__closure__)
    copy.__qualname__ = py.__qualname__ + "__lanes"
    copy.__module__ = py.__module__
    compiled = njit(error_model="numpy", inline="always", cache=True, nogil=True)(copy)
    _LANE_FUNCTIONS[func] = compiled
    for name in py.__code__.co_names:
        value = namespace.get(name)
        if isinstance(value, CPUDispatcher):
            namespace[name] = lane_version(value)
    return compiled



_control_l = lane_version(control_terms)
_disturbance_l = lane_version(disturbance_terms)
_tensions_l = lane_version(solve_tensions_disturbed)
_accelerations_l = lane_version(_accelerations_s)
_error_l = lane_version(running_error)
_extremes_l = lane_version(running_extremes)
_verdict_l = lane_version(running_verdict)
_separation_l = lane_version(_quad_distance)
_vec_l = lane_version(_vec_s)
_cross_l = lane_version(_cross_s)
_axpy_l = lane_version(_axpy_s)
_unit_l = lane_version(_unit_s)
_tangent_l = lane_version(_tangent_s)
_norm_l = lane_version(_norm_s)
_before_l = lane_version(fault_before_record)
_after_l = lane_version(fault_after_record)
_cable_l = lane_version(cable_state_update)


@njit(error_model="numpy", inline="always", cache=True, nogil=True)
def _euler_lane(x, u_1, u_2, T_1, T_2, p, dist, dt):
    """``closed_loop_step`` for ``euler`` on a 24-tuple: x + dt f(x), then ``retract``.

    Mirrors ``reduced_rhs_given_tensions`` + ``x_next[n] = x[n] + dt slope[n]`` + the three
    ``retract_sphere_pair`` calls, operation for operation (tested bit-identical).
    """
    force_r, torque_r, d_1, d_2 = _disturbance_l(x, dist)
    v_r_dot, w_r_dot, _, _, _, w_1_dot, w_2_dot = _accelerations_l(x, u_1, u_2, T_1, T_2, p,
                                                                   force_r, torque_r)
    cable = 1.0 / (p[P_M_Q] * p[P_L_C])
    x_r = _vec_l(x, X_R)
    v_r = _vec_l(x, V_R)
    q_r = _vec_l(x, Q_R)
    w_r = _vec_l(x, W_R)
    q_1 = _vec_l(x, Q_1)
    w_1 = _vec_l(x, W_1)
    q_2 = _vec_l(x, Q_2)
    w_2 = _vec_l(x, W_2)
    n_x_r = _axpy_l(dt, v_r, x_r)
    n_v_r = _axpy_l(dt, v_r_dot, v_r)
    n_q_r = _axpy_l(dt, _cross_l(w_r, q_r), q_r)
    n_w_r = _axpy_l(dt, w_r_dot, w_r)
    n_q_1 = _axpy_l(dt, _cross_l(w_1, q_1), q_1)
    n_w_1 = _axpy_l(dt, _axpy_l(cable, d_1, w_1_dot), w_1)
    n_q_2 = _axpy_l(dt, _cross_l(w_2, q_2), q_2)
    n_w_2 = _axpy_l(dt, _axpy_l(cable, d_2, w_2_dot), w_2)
    q_r_u = _unit_l(n_q_r)
    q_1_u = _unit_l(n_q_1)
    q_2_u = _unit_l(n_q_2)
    return (n_x_r, n_v_r, q_r_u, _tangent_l(q_r_u, n_w_r), q_1_u, _tangent_l(q_1_u, n_w_1),
            q_2_u, _tangent_l(q_2_u, n_w_2))


@njit(cache=True, nogil=True)
def _row5(a, k):
    return ((a[k, 0, 0], a[k, 0, 1], a[k, 0, 2]), (a[k, 1, 0], a[k, 1, 1], a[k, 1, 2]),
            (a[k, 2, 0], a[k, 2, 1], a[k, 2, 2]), (a[k, 3, 0], a[k, 3, 1], a[k, 3, 2]),
            (a[k, 4, 0], a[k, 4, 1], a[k, 4, 2]))


@njit(cache=True, nogil=True)
def _row4(a, k):
    return ((a[k, 0, 0], a[k, 0, 1], a[k, 0, 2]), (a[k, 1, 0], a[k, 1, 1], a[k, 1, 2]),
            (a[k, 2, 0], a[k, 2, 1], a[k, 2, 2]), (a[k, 3, 0], a[k, 3, 1], a[k, 3, 2]))


@njit(inline="always", nogil=True)
def _finite3(v):
    return np.isfinite(v[0]) & np.isfinite(v[1]) & np.isfinite(v[2])


@njit(inline="always", nogil=True)
def _state_column(F, i):
    """The 24-tuple state of lane i (rows _F_X .. _F_X + 23)."""
    return (F[0, i], F[1, i], F[2, i], F[3, i], F[4, i], F[5, i], F[6, i], F[7, i], F[8, i],
            F[9, i], F[10, i], F[11, i], F[12, i], F[13, i], F[14, i], F[15, i], F[16, i],
            F[17, i], F[18, i], F[19, i], F[20, i], F[21, i], F[22, i], F[23, i])


@njit(inline="always", nogil=True)
def _put_state(F, i, x):
    """Store the state (a tuple of eight 3-tuples) of lane i."""
    F[0, i] = x[0][0]
    F[1, i] = x[0][1]
    F[2, i] = x[0][2]
    F[3, i] = x[1][0]
    F[4, i] = x[1][1]
    F[5, i] = x[1][2]
    F[6, i] = x[2][0]
    F[7, i] = x[2][1]
    F[8, i] = x[2][2]
    F[9, i] = x[3][0]
    F[10, i] = x[3][1]
    F[11, i] = x[3][2]
    F[12, i] = x[4][0]
    F[13, i] = x[4][1]
    F[14, i] = x[4][2]
    F[15, i] = x[5][0]
    F[16, i] = x[5][1]
    F[17, i] = x[5][2]
    F[18, i] = x[6][0]
    F[19, i] = x[6][1]
    F[20, i] = x[6][2]
    F[21, i] = x[7][0]
    F[22, i] = x[7][1]
    F[23, i] = x[7][2]


@njit(inline="always", nogil=True)
def _column6(F, r, i):
    return (F[r, i], F[r + 1, i], F[r + 2, i], F[r + 3, i], F[r + 4, i], F[r + 5, i])


@njit(inline="always", nogil=True)
def _column8(F, r, i):
    return (F[r, i], F[r + 1, i], F[r + 2, i], F[r + 3, i], F[r + 4, i], F[r + 5, i],
            F[r + 6, i], F[r + 7, i])


# rows of the lane kernel's two state arrays
_F_X = 0
_F_PC = 24
_F_PP = 30
_F_G = 36
_F_FIN = 44
_F_EMAX = 52
_F_ESUM = 60
_F_TMIN1 = 68
_F_TMIN2 = 69
_F_UPK1 = 70
_F_UPK2 = 71
_F_ZMAX = 72
_F_FVALUE = 73
_F_COS1 = 74  # the verdict's running floats (running_verdict): cos minima, applied peaks
_F_COS2 = 75
_F_APK1 = 76
_F_APK2 = 77
_F_MPK1 = 78
_F_MPK2 = 79
_F_ROWS = 80
_I_LAST = 0
_I_LASTTOL = 1
_I_NEV = 2
_I_NNEG = 3
_I_FCODE = 4
_I_FSTEP = 5
_I_FINDEX = 6
_I_SL1 = 7
_I_SL2 = 8
_I_ALIVE = 9
_I_NREC = 10
_I_FIRSTNEG = 11
_I_TILT = 12  # the verdict's running samples: first tilt, first slack, last limited, ...
_I_SLACK = 13
_I_LIMIT = 14
_I_OVER = 15
_I_TRACK = 16
_I_ROWS = 17


@njit(error_model="numpy", cache=True, nogil=True)
def _lanes_block(start, stop, x0, p_ctrl, p_plant, gains, n_steps, dt, xd, qd, shared_dist,
                 ff_mode, min_cable_force, divergence_limit, min_separation, settle_fraction,
                 tolerance, criteria, metrics, imetrics):
    """Scenarios ``start .. stop−1`` (at most LANES), explicit Euler, metrics out."""
    # all per-lane state in two arrays of LANES columns (rows: _F_*, _I_*); columns beyond
    # the block's n_lanes repeat its first scenario and are never stepped
    n_lanes = stop - start
    F = np.empty((_F_ROWS, LANES))
    I = np.zeros((_I_ROWS, LANES), dtype=np.int64)
    for i in range(LANES):
        r = start + i if start + i < stop else start
        for n in range(STATE_SIZE):
            F[_F_X + n, i] = x0[r, n]
        for n in range(6):
            F[_F_PC + n, i] = p_ctrl[r, n]
            F[_F_PP + n, i] = p_plant[r, n]
        for n in range(8):
            F[_F_G + n, i] = gains[r, n]
            F[_F_FIN + n, i] = np.nan
            F[_F_EMAX + n, i] = -np.inf
            F[_F_ESUM + n, i] = 0.0
        F[_F_TMIN1, i] = np.inf
        F[_F_TMIN2, i] = np.inf
        F[_F_UPK1, i] = -np.inf
        F[_F_UPK2, i] = -np.inf
        F[_F_ZMAX, i] = 0.0
        F[_F_FVALUE, i] = np.nan
        I[_I_LAST, i] = -1
        I[_I_LASTTOL, i] = -1
        I[_I_FSTEP, i] = -1
        I[_I_FIRSTNEG, i] = -1
        I[_I_ALIVE, i] = 1
        F[_F_COS1, i] = np.inf
        F[_F_COS2, i] = np.inf
        F[_F_APK1, i] = -np.inf
        F[_F_APK2, i] = -np.inf
        F[_F_MPK1, i] = -np.inf
        F[_F_MPK2, i] = -np.inf
        I[_I_TILT, i] = -1
        I[_I_SLACK, i] = -1
        I[_I_LIMIT, i] = -1
        I[_I_OVER, i] = -1
        I[_I_TRACK, i] = -1
    # the criteria (CRITERIA_SIZE = 11) as a tuple: registers in the lane loop, not array loads
    crit = (criteria[0], criteria[1], criteria[2], criteria[3], criteria[4], criteria[5],
            criteria[6], criteria[7], criteria[8], criteria[9], criteria[10])
    for k in range(n_steps + 1):
        xdk = _row5(xd, k)
        qdk = _row5(qd, k)
        distk = _row4(shared_dist, k)
        last = k == n_steps
        for i in range(n_lanes):
            x = _state_column(F, i)
            pc = _column6(F, _F_PC, i)
            pp = _column6(F, _F_PP, i)
            g = _column8(F, _F_G, i)
            terms = _control_l(x, xdk, qdk, pc, g, FF_EXACT)  # literal: folded
            n_1 = terms.C1.n
            n_2 = terms.C2.n
            u_1 = terms.C1.u
            u_2 = terms.C2.u
            force_r, torque_r, _, _ = _disturbance_l(x, distk)
            T_1, T_2 = _tensions_l(x, u_1, u_2, pp, force_r, torque_r)
            # error_norms_into, in its order
            e = (_norm_l(terms.L0.e_x), _norm_l(terms.L0.e_v), _norm_l(terms.L0.e_qr),
                 _norm_l(terms.L0.e_wr), _norm_l(terms.C1.e_q), _norm_l(terms.C1.e_w),
                 _norm_l(terms.C2.e_q), _norm_l(terms.C2.e_w))
            alive = I[_I_ALIVE, i] != 0
            # the loop's guards (twinlift.guards), lane versions: no plant problem here
            code_b, index_b, value_b = _before_l(n_1, n_2, 0, 0, 0.0, (u_1, u_2), (u_1, u_2),
                                                 T_1, T_2, e, min_cable_force, False)
            faulted = code_b != 0
            rec = alive & (not faulted)
            F[_F_FIN + 0, i], F[_F_EMAX + 0, i], F[_F_ESUM + 0, i] = _error_l(
                rec, e[0], F[_F_FIN + 0, i], F[_F_EMAX + 0, i], F[_F_ESUM + 0, i])
            F[_F_FIN + 1, i], F[_F_EMAX + 1, i], F[_F_ESUM + 1, i] = _error_l(
                rec, e[1], F[_F_FIN + 1, i], F[_F_EMAX + 1, i], F[_F_ESUM + 1, i])
            F[_F_FIN + 2, i], F[_F_EMAX + 2, i], F[_F_ESUM + 2, i] = _error_l(
                rec, e[2], F[_F_FIN + 2, i], F[_F_EMAX + 2, i], F[_F_ESUM + 2, i])
            F[_F_FIN + 3, i], F[_F_EMAX + 3, i], F[_F_ESUM + 3, i] = _error_l(
                rec, e[3], F[_F_FIN + 3, i], F[_F_EMAX + 3, i], F[_F_ESUM + 3, i])
            F[_F_FIN + 4, i], F[_F_EMAX + 4, i], F[_F_ESUM + 4, i] = _error_l(
                rec, e[4], F[_F_FIN + 4, i], F[_F_EMAX + 4, i], F[_F_ESUM + 4, i])
            F[_F_FIN + 5, i], F[_F_EMAX + 5, i], F[_F_ESUM + 5, i] = _error_l(
                rec, e[5], F[_F_FIN + 5, i], F[_F_EMAX + 5, i], F[_F_ESUM + 5, i])
            F[_F_FIN + 6, i], F[_F_EMAX + 6, i], F[_F_ESUM + 6, i] = _error_l(
                rec, e[6], F[_F_FIN + 6, i], F[_F_EMAX + 6, i], F[_F_ESUM + 6, i])
            F[_F_FIN + 7, i], F[_F_EMAX + 7, i], F[_F_ESUM + 7, i] = _error_l(
                rec, e[7], F[_F_FIN + 7, i], F[_F_EMAX + 7, i], F[_F_ESUM + 7, i])
            (F[_F_TMIN1, i], F[_F_TMIN2, i], F[_F_UPK1, i], F[_F_UPK2, i], F[_F_ZMAX, i],
             I[_I_LAST, i], I[_I_LASTTOL, i], thrust_1, thrust_2) = _extremes_l(
                rec, k, e, T_1, T_2, u_1, u_2, F[_F_TMIN1, i], F[_F_TMIN2, i], F[_F_UPK1, i],
                F[_F_UPK2, i], F[_F_ZMAX, i], I[_I_LAST, i], I[_I_LASTTOL, i], settle_fraction,
                tolerance)
            # the verdict (record.verdict_inputs on the reduced plant: the thrust is applied as
            # commanded, no moments, no vehicle limits); |u_j| of running_extremes, the same
            # operations as record.thrust_cosine and geometry.norm (the same bits)
            (F[_F_COS1, i], F[_F_COS2, i], I[_I_TILT, i], I[_I_SLACK, i], F[_F_APK1, i],
             F[_F_APK2, i], F[_F_MPK1, i], F[_F_MPK2, i], I[_I_LIMIT, i], I[_I_OVER, i],
             I[_I_TRACK, i]) = _verdict_l(
                rec, k, crit, tolerance, e, u_1[2] / thrust_1 if thrust_1 > 0.0 else 1.0,
                u_2[2] / thrust_2 if thrust_2 > 0.0 else 1.0, T_1, T_2, thrust_1, thrust_2,
                0.0, 0.0, False, F[_F_COS1, i], F[_F_COS2, i], I[_I_TILT, i], I[_I_SLACK, i],
                F[_F_APK1, i], F[_F_APK2, i], F[_F_MPK1, i], F[_F_MPK2, i], I[_I_LIMIT, i],
                I[_I_OVER, i], I[_I_TRACK, i])
            old_nrec = I[_I_NREC, i]
            I[_I_NREC, i] = (k + 1) if rec else old_nrec
            # taut-cable validity: onsets and ends of T_j < 0 (the one loop's events)
            slack_1, flip_1, n_negative, first_negative = _cable_l(
                rec, T_1, False, I[_I_SL1, i] != 0, I[_I_NNEG, i], I[_I_FIRSTNEG, i], k)
            slack_2, flip_2, n_negative, first_negative = _cable_l(
                rec, T_2, False, I[_I_SL2, i] != 0, n_negative, first_negative, k)
            I[_I_SL1, i] = 1 if slack_1 else 0
            I[_I_SL2, i] = 1 if slack_2 else 0
            I[_I_NNEG, i] = n_negative
            I[_I_FIRSTNEG, i] = first_negative
            I[_I_NEV, i] += (1 if flip_1 else 0) + (1 if flip_2 else 0)
            separation = _separation_l(x, pp)  # unconditionally: no branch in the loop
            code_a, index_a, value_a = _after_l(e, divergence_limit, min_separation, separation)
            after = rec & (code_a != 0)
            x_next = _euler_lane(x, u_1, u_2, T_1, T_2, pp, distk, dt)
            finite_next = (_finite3(x_next[0]) & _finite3(x_next[1]) & _finite3(x_next[2])
                           & _finite3(x_next[3]) & _finite3(x_next[4]) & _finite3(x_next[5])
                           & _finite3(x_next[6]) & _finite3(x_next[7]))
            next_bad = rec & (code_a == 0) & (not last) & (not finite_next)
            halt = (alive & faulted) | after | next_bad
            # the fatal event, in the scalar loop's order: before record, after, next state
            # (chains of selects: a nested conditional expression would become branches)
            code = code_a if after else EV_NON_FINITE
            code = code_b if faulted else code
            index = index_a if after else 0
            index = index_b if faulted else index
            value = value_a if after else np.nan
            value = value_b if faulted else value
            step = k + 1 if next_bad else k
            old_fcode = I[_I_FCODE, i]
            I[_I_FCODE, i] = code if halt else old_fcode
            old_fstep = I[_I_FSTEP, i]
            I[_I_FSTEP, i] = step if halt else old_fstep
            old_findex = I[_I_FINDEX, i]
            I[_I_FINDEX, i] = index if halt else old_findex
            old_fvalue = F[_F_FVALUE, i]
            F[_F_FVALUE, i] = value if halt else old_fvalue
            I[_I_NEV, i] += 1 if halt else 0
            I[_I_ALIVE, i] = 1 if (alive & (not halt)) else 0
            _put_state(F, i, x_next)  # also for stopped lanes: never read again
        any_alive = 0
        for i in range(stop - start):
            any_alive |= I[_I_ALIVE, i]
        if any_alive == 0:
            break
    for i in range(stop - start):
        status = STATUS_COMPLETED if I[_I_FCODE, i] == 0 else STATUS_STOPPED
        write_metrics(I[_I_NREC, i], F[_F_FIN:_F_FIN + 8, i], F[_F_EMAX:_F_EMAX + 8, i],
                      F[_F_ESUM:_F_ESUM + 8, i], F[_F_TMIN1, i], F[_F_TMIN2, i], F[_F_UPK1, i],
                      F[_F_UPK2, i], I[_I_LAST, i], I[_I_LASTTOL, i], dt, I[_I_FCODE, i],
                      I[_I_FSTEP, i], I[_I_FINDEX, i], F[_F_FVALUE, i],
                      np.float64(I[_I_FIRSTNEG, i]) * dt, status, I[_I_NNEG, i], I[_I_NEV, i],
                      metrics[start + i], imetrics[start + i])
        running = np.array((F[_F_COS1, i], F[_F_COS2, i], np.float64(I[_I_TILT, i]),
                            np.float64(I[_I_SLACK, i]), F[_F_APK1, i], F[_F_APK2, i],
                            F[_F_MPK1, i], F[_F_MPK2, i], np.float64(I[_I_LIMIT, i]),
                            np.float64(I[_I_OVER, i]), np.float64(I[_I_TRACK, i])))
        write_verdict_metrics(I[_I_NREC, i], running, dt, metrics[start + i])


@njit(cache=True, nogil=True, parallel=True)
def lanes_kernel_parallel(x0, p_ctrl, p_plant, gains, n_steps, dt, xd, qd, shared_dist, ff_mode,
                          min_cable_force, divergence_limit, min_separation, settle_fraction,
                          tolerance, criteria, metrics, imetrics):
    """The Euler fast path over all (N, ·) inputs: blocks of LANES scenarios, in parallel."""
    n = x0.shape[0]
    n_blocks = (n + LANES - 1) // LANES
    for b in prange(n_blocks):
        _lanes_block(b * LANES, min(n, (b + 1) * LANES), x0, p_ctrl, p_plant, gains, n_steps, dt,
                     xd, qd, shared_dist, ff_mode, min_cable_force, divergence_limit,
                     min_separation, settle_fraction, tolerance, criteria, metrics, imetrics)


@njit(cache=True, nogil=True)
def lanes_kernel_serial(x0, p_ctrl, p_plant, gains, n_steps, dt, xd, qd, shared_dist, ff_mode,
                        min_cable_force, divergence_limit, min_separation, settle_fraction,
                        tolerance, criteria, metrics, imetrics):
    """The same on the calling thread."""
    n = x0.shape[0]
    n_blocks = (n + LANES - 1) // LANES
    for b in range(n_blocks):
        _lanes_block(b * LANES, min(n, (b + 1) * LANES), x0, p_ctrl, p_plant, gains, n_steps, dt,
                     xd, qd, shared_dist, ff_mode, min_cable_force, divergence_limit,
                     min_separation, settle_fraction, tolerance, criteria, metrics, imetrics)
