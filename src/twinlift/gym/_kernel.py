"""Compiled parts of the Gymnasium environments: observation, reward, one control period,
initial perturbation, and the vector environment's batched step (``docs/gym.md``).

Everything physical is the engine's own code: the controller is
:func:`twinlift.control.geometric.control_terms` (the law the engine's reduced plant calls, with
the same arguments, ``docs/equations.md`` §4), the tensions and slopes are
:mod:`twinlift.models.reduced` (§3, §6), the step mirrors :func:`twinlift.engine.loop._advance`
operation for operation (explicit Euler or RK4 with the thrusts held, then the retraction), and
the guards are :mod:`twinlift.guards`. Only the episode bookkeeping is written here.

Row layouts (per environment): state ``X`` (24,) in the reduced layout; observation (48,) = the
state, then the error vectors ``e_x, e_v, e_qr, e_wr, e_q1, e_w1, e_q2, e_w2`` (3 each); the
controller's command ``U`` (2, 3) N and desired cable-force magnitudes ``n`` (2,) N at the
current sample; the error norms ``err`` (8,).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from twinlift.control.geometric import control_terms, error_norms_into
from twinlift.disturbances import counter_key, counter_uniform
from twinlift.engine.borrow import borrowed
from twinlift.engine.lanes import lane_version
from twinlift.events import EV_CABLE_SLACK, EV_NON_FINITE, EV_TENSION_NEGATIVE
from twinlift.geometry import retract_sphere_pair
from twinlift.guards import all_finite, fault_after_record, fault_before_record, is_slack
from twinlift.layout import INT_EULER, Q_1, Q_2, Q_R, STATE_SIZE, W_1, W_2, W_R
from twinlift.models.reduced import (
    disturbance_terms,
    quadrotor_separation,
    reduced_rhs_disturbed,
    reduced_rhs_given_tensions,
    solve_tensions_disturbed,
)

# The engine's functions as the lanes kernel recompiles them (twinlift.engine.lanes): the same
# source, inlined, error_model="numpy".
_control = lane_version(control_terms)
_norms_into = lane_version(error_norms_into)
_disturbance = lane_version(disturbance_terms)
_solve_tensions = lane_version(solve_tensions_disturbed)
_rhs_given_tensions = lane_version(reduced_rhs_given_tensions)
_rhs = lane_version(reduced_rhs_disturbed)
_retract = lane_version(retract_sphere_pair)
_separation = lane_version(quadrotor_separation)
_counter_key = lane_version(counter_key)
_counter_uniform = lane_version(counter_uniform)
_fault_before = lane_version(fault_before_record)
_fault_after = lane_version(fault_after_record)
_all_finite = lane_version(all_finite)
_is_slack = lane_version(is_slack)

#: observation size: the state (24) and the eight error vectors (24)
OBS_SIZE = 2 * STATE_SIZE
#: reward weights, in this order (``docs/gym.md``, "Reward")
W_X, W_V, W_QR, W_WR, W_QJ, W_WJ, W_U = range(7)
N_WEIGHTS = 7
#: perturbation scales, in this order: position (m), velocity (m/s), angle (rad), rate (rad/s)
N_SCALES = 4
#: which scale perturbs each 3-slot block of the reduced state
_BLOCK_SCALE = (0, 1, 2, 3, 2, 3, 2, 3)

#: the parts: inlined into the row bodies, also callable from Python (the single environment)
_OPTS = {"cache": True, "nogil": True, "inline": "always", "error_model": "numpy"}
#: one row's body (and the controller): a real call from the loops (inlined into a parallel
#: loop, Numba's parfor analysis fails on the inlined tuples); it borrows its arguments
#: (twinlift.engine.borrow) rather than turning reference counting off (_nrt=False corrupts
#: the heap of NRT code that links the cached callees: twinlift.engine.loop.LOOP)
_ROW = {"cache": True, "nogil": True, "error_model": "numpy"}
_KERNEL = {"cache": True, "nogil": True, "parallel": True, "error_model": "numpy"}
_SERIAL = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_ROW)  # a real call: one compiled copy of the controller serves every caller
def evaluate_into(x, xd_row, qd_row, p_ctrl, gains, ff_mode, obs, u, err):
    """The controller at the reduced state ``x`` (24,) against the reference rows ``xd_row``,
    ``qd_row`` (5, 3): the observation ``obs`` (48,), the command ``u`` (2, 3) N and the eight
    error norms ``err`` (8,). Returns ``(n_1, n_2)``, the desired cable-force magnitudes (N)."""
    terms = _control(x, xd_row, qd_row, p_ctrl, gains, ff_mode)
    for n in range(STATE_SIZE):
        obs[n] = x[n]
    vectors = (terms.L0.e_x, terms.L0.e_v, terms.L0.e_qr, terms.L0.e_wr, terms.C1.e_q,
               terms.C1.e_w, terms.C2.e_q, terms.C2.e_w)
    for b in range(8):
        e = vectors[b]
        for c in range(3):
            obs[STATE_SIZE + 3 * b + c] = e[c]
    for c in range(3):
        u[0, c] = terms.C1.u[c]
        u[1, c] = terms.C2.u[c]
    _norms_into(terms, err)
    return terms.C1.n, terms.C2.n


@njit(**_OPTS)
def _squared(obs, start):
    s = 0.0
    for c in range(3):
        s += obs[start + c] * obs[start + c]
    return s


@njit(**_OPTS)
def step_cost(obs, action, action_ref, weights):
    """Tracking cost of one step: weighted squared error norms of ``obs`` (48,) plus the control
    penalty ``w_u |a − a_ref|²`` (``action``, ``action_ref`` (6,) N); see ``docs/gym.md``."""
    b = STATE_SIZE
    cost = (weights[W_X] * _squared(obs, b) + weights[W_V] * _squared(obs, b + 3)
            + weights[W_QR] * _squared(obs, b + 6) + weights[W_WR] * _squared(obs, b + 9)
            + weights[W_QJ] * (_squared(obs, b + 12) + _squared(obs, b + 18))
            + weights[W_WJ] * (_squared(obs, b + 15) + _squared(obs, b + 21)))
    du = 0.0
    for c in range(6):
        d = action[c] - action_ref[c]
        du += d * d
    return cost + weights[W_U] * du


@njit(**_OPTS)
def initial_into(x0, scales, key, episode, out):
    """Initial state of episode ``episode`` of the stream ``key`` into ``out`` (24,): ``x0``
    plus independent uniform offsets in ``[−s, s]`` per slot (``scales`` (4,): position m,
    velocity m/s, unit-vector offsets (≈ rad), angular velocity rad/s), then the retraction
    (unit ``q``'s, tangent ``ω``'s). All scales zero: ``x0`` itself, bit for bit."""
    any_scale = False
    for s in range(N_SCALES):
        if scales[s] != 0.0:
            any_scale = True
    if not any_scale:
        for n in range(STATE_SIZE):
            out[n] = x0[n]
        return
    stream = _counter_key(key, episode, 0, 0)
    for n in range(STATE_SIZE):
        scale = scales[_BLOCK_SCALE[n // 3]]
        out[n] = x0[n] + scale * (2.0 * _counter_uniform(stream, n) - 1.0)
    _retract(out, Q_R, W_R)
    _retract(out, Q_1, W_1)
    _retract(out, Q_2, W_2)


@njit(**_OPTS)
def tensions(x, u, p_plant, dist_row):
    """Cable tensions ``(T_1, T_2)`` (N) at ``x`` under the applied thrusts ``u`` (2, 3) N and
    the disturbances ``dist_row`` (4, 3) (§3, §6), as the engine's reduced plant solves them."""
    force_r, torque_r, _, _ = _disturbance(x, dist_row)
    return _solve_tensions(x, (u[0, 0], u[0, 1], u[0, 2]), (u[1, 0], u[1, 1], u[1, 2]), p_plant,
                           force_r, torque_r)


@njit(**_OPTS)
def advance_into(x, u, T_1, T_2, p_plant, dist, r0, method, dt, slopes, stage, out):
    """One control period of the reduced plant from ``x`` (24,) with the thrusts ``u`` (2, 3)
    held, into ``out`` (24,), retracted: explicit Euler (``method`` INT_EULER) or RK4 with the
    thrusts held (rk4-zoh); the disturbance rows ``dist[r0]`` (t), ``dist[r0 + 1]`` (t + dt/2),
    ``dist[r0 + 2]`` (t + dt). Mirrors :func:`twinlift.engine.loop._advance` and the reduced
    plant's slope (``docs/integrators.md``). ``slopes`` (4, 24), ``stage`` (24,): scratch."""
    u_1 = (u[0, 0], u[0, 1], u[0, 2])
    u_2 = (u[1, 0], u[1, 1], u[1, 2])
    _rhs_given_tensions(x, u_1, u_2, T_1, T_2, p_plant, dist[r0], slopes[0])
    if method == INT_EULER:
        for n in range(STATE_SIZE):
            out[n] = x[n] + dt * slopes[0, n]
    else:
        for s in range(1, 4):
            h = dt if s == 3 else 0.5 * dt
            step = 2 if s == 3 else 1
            for n in range(STATE_SIZE):
                stage[n] = x[n] + h * slopes[s - 1, n]
            _rhs(stage, u_1, u_2, p_plant, dist[r0 + step], slopes[s])
        sixth = dt / 6.0
        for n in range(STATE_SIZE):
            out[n] = x[n] + sixth * (slopes[0, n] + 2.0 * slopes[1, n] + 2.0 * slopes[2, n]
                                     + slopes[3, n])
    _retract(out, Q_R, W_R)
    _retract(out, Q_1, W_1)
    _retract(out, Q_2, W_2)


@njit(**_OPTS)
def applied_into(u_ctrl, action, residual, limit, applied, clipped):
    """The thrusts applied (2, 3) N: the clipped action (``|a_c| ≤ limit``, into ``clipped``
    (6,)), added to the controller's command ``u_ctrl`` (2, 3) when ``residual``."""
    for c in range(6):
        a = min(max(action[c], -limit), limit)
        clipped[c] = a
        applied[c // 3, c % 3] = u_ctrl[c // 3, c % 3] + a if residual else a


@njit(**_OPTS)
def sample_fault(x, n_1, n_2, u, T_1, T_2, err, min_cable_force, divergence_limit,
                 min_separation, p_plant):
    """The engine's fatal event of a sample reached by a step
    (:func:`twinlift.guards.fault_before_record`, then
    :func:`twinlift.guards.fault_after_record`): ``(code, index, value)``, code 0 for none.
    ``u`` is the controller's command there and ``T_1, T_2`` the step's tensions: the sample's
    own tensions depend on the next action, and :func:`step_fault` checks them then."""
    code, index, value = _fault_before(n_1, n_2, 0, 0, 0.0, u, u, T_1, T_2, err,
                                       min_cable_force, False)
    if code != 0:
        return code, index, value
    gap = _separation(x, p_plant) if min_separation > 0.0 else np.inf
    return _fault_after(err, divergence_limit, min_separation, gap)


@njit(**_OPTS)
def step_fault(n_1, n_2, u, T_1, T_2, err, min_cable_force, slack_mode, tension_only):
    """The fatal event of a sample under the applied thrusts ``u`` (2, 3) N and their tensions
    (:func:`twinlift.guards.fault_before_record`: singular cable force, non-finite thrust,
    tension or error norm); with ``slack_mode`` also a slack (tension-only) or negative
    (taut-cable model) tension, :func:`twinlift.guards.is_slack`. ``(code, index, value)``."""
    code, index, value = _fault_before(n_1, n_2, 0, 0, 0.0, u, u, T_1, T_2, err,
                                       min_cable_force, False)
    if code != 0 or not slack_mode:
        return code, index, value
    slack = EV_CABLE_SLACK if tension_only else EV_TENSION_NEGATIVE
    if _is_slack(T_1, tension_only):
        return slack, 1, T_1
    if _is_slack(T_2, tension_only):
        return slack, 2, T_2
    return 0, 0, 0.0


@njit(**_ROW)
def _reset_row(i, X, OBS, U, NC, ERR, K, keys, episodes, x0, scales, xd, qd, p_ctrl, gains,
               ff_mode):
    initial_into(x0, scales, keys[i], episodes[i], X[i])
    n_1, n_2 = evaluate_into(X[i], xd[0], qd[0], p_ctrl, gains, ff_mode, OBS[i], U[i], ERR[i])
    NC[i, 0] = n_1
    NC[i, 1] = n_2
    K[i] = 0


@njit(**_SERIAL)
def reset_rows(mask, X, OBS, U, NC, ERR, K, keys, episodes, x0, scales, xd, qd, p_ctrl, gains,
               ff_mode):
    """Reset every row ``i`` with ``mask[i]``: episode ``episodes[i]`` of stream ``keys[i]``
    (on the calling thread: about a microsecond per row; a parallel copy would add ~15 s of
    compilation for a call made once per episode)."""
    for i in range(X.shape[0]):
        if mask[i]:
            _reset_row(i, X, OBS, U, NC, ERR, K, keys, episodes, x0, scales, xd, qd, p_ctrl,
                       gains, ff_mode)


@njit(**_ROW)
def _step_row(i, actions, autoreset, X, OBS, U, NC, ERR, K, keys, episodes, x0, scales, xd, qd,
              dist, stride, p_plant, p_ctrl, gains, ff_mode, method, dt, n_steps, residual,
              limit, action_ref, weights, penalty, min_cable_force, divergence_limit,
              min_separation, slack_mode, tension_only, applied, clipped, slopes, stage, x_next,
              reward, terminated, truncated, event):
    """Row ``i`` of :func:`step_rows`."""
    # the arguments without their owners: no reference counting of their row views
    actions, autoreset, X, OBS, U, NC, ERR, K, keys, episodes = borrowed(
        (actions, autoreset, X, OBS, U, NC, ERR, K, keys, episodes))
    x0, scales, xd, qd, dist, p_plant, p_ctrl, gains = borrowed(
        (x0, scales, xd, qd, dist, p_plant, p_ctrl, gains))
    action_ref, weights, applied, clipped, slopes, stage, x_next = borrowed(
        (action_ref, weights, applied, clipped, slopes, stage, x_next))
    reward, terminated, truncated, event = borrowed((reward, terminated, truncated, event))
    if autoreset[i]:
        episodes[i] += 1
        _reset_row(i, X, OBS, U, NC, ERR, K, keys, episodes, x0, scales, xd, qd, p_ctrl,
                   gains, ff_mode)
        reward[i] = 0.0
        terminated[i] = False
        truncated[i] = False
        event[i] = 0
        return
    applied_into(U[i], actions[i], residual, limit, applied[i], clipped[i])
    k = K[i]
    r0 = k * stride
    T_1, T_2 = tensions(X[i], applied[i], p_plant, dist[r0])
    code, _, _ = step_fault(NC[i, 0], NC[i, 1], applied[i], T_1, T_2, ERR[i],
                            min_cable_force, slack_mode, tension_only)
    if code == 0:
        advance_into(X[i], applied[i], T_1, T_2, p_plant, dist, r0, method, dt, slopes[i],
                     stage[i], x_next[i])
        if not _all_finite(x_next[i]):
            code = EV_NON_FINITE
    if code == 0:
        for n in range(STATE_SIZE):
            X[i, n] = x_next[i, n]
        k += 1
        K[i] = k
        n_1, n_2 = evaluate_into(X[i], xd[k * stride], qd[k * stride], p_ctrl, gains,
                                 ff_mode, OBS[i], U[i], ERR[i])
        NC[i, 0] = n_1
        NC[i, 1] = n_2
        code, _, _ = sample_fault(X[i], n_1, n_2, U[i], T_1, T_2, ERR[i], min_cable_force,
                                  divergence_limit, min_separation, p_plant)
    done = code != 0
    reward[i] = -step_cost(OBS[i], clipped[i], action_ref, weights) - (penalty if done else 0.0)
    terminated[i] = done
    truncated[i] = (not done) and k >= n_steps
    event[i] = code


@njit(**_KERNEL)
def step_rows(actions, autoreset, X, OBS, U, NC, ERR, K, keys, episodes, x0, scales, xd, qd,
              dist, stride, p_plant, p_ctrl, gains, ff_mode, method, dt, n_steps, residual,
              limit, action_ref, weights, penalty, min_cable_force, divergence_limit,
              min_separation, slack_mode, tension_only, applied, clipped, slopes, stage, x_next,
              reward, terminated, truncated, event):
    """One step of every row (N rows, one thread per row; ``docs/gym.md``).

    A row with ``autoreset[i]`` starts episode ``episodes[i] + 1`` instead (its action is
    ignored; reward 0, not terminated or truncated: gymnasium's next-step autoreset). Otherwise:
    the applied thrusts from the action; the sample's fatal checks with them (non-finite
    thrust or tension; with ``slack_mode`` a slack cable) end the episode there; else one
    control period, the controller at the new sample, and that sample's fatal checks (cable
    force singular, non-finite, divergence, separation). ``event[i]``: the event code (0 none).
    ``applied`` (N, 2, 3), ``clipped`` (N, 6), ``slopes`` (N, 4, 24), ``stage`` and ``x_next``
    (N, 24): per-row work space.
    """
    for i in prange(X.shape[0]):
        # the row index as int64, as in step_rows_serial (a prange index is uint64): one
        # compiled _step_row serves both kernels
        _step_row(np.int64(i), actions, autoreset, X, OBS, U, NC, ERR, K, keys, episodes, x0,
                  scales, xd, qd, dist, stride, p_plant, p_ctrl, gains, ff_mode, method, dt,
                  n_steps, residual, limit, action_ref, weights, penalty, min_cable_force,
                  divergence_limit, min_separation, slack_mode, tension_only, applied, clipped,
                  slopes, stage, x_next, reward, terminated, truncated, event)


@njit(**_SERIAL)
def step_rows_serial(actions, autoreset, X, OBS, U, NC, ERR, K, keys, episodes, x0, scales,
                     xd, qd, dist, stride, p_plant, p_ctrl, gains, ff_mode, method, dt, n_steps,
                     residual, limit, action_ref, weights, penalty, min_cable_force,
                     divergence_limit, min_separation, slack_mode, tension_only, applied, clipped,
                     slopes, stage, x_next, reward, terminated, truncated, event):
    """:func:`step_rows` on the calling thread (few rows: no thread wake-ups)."""
    for i in range(X.shape[0]):
        _step_row(i, actions, autoreset, X, OBS, U, NC, ERR, K, keys, episodes, x0, scales, xd,
                  qd, dist, stride, p_plant, p_ctrl, gains, ff_mode, method, dt, n_steps,
                  residual, limit, action_ref, weights, penalty, min_cable_force,
                  divergence_limit, min_separation, slack_mode, tension_only, applied, clipped,
                  slopes, stage, x_next, reward, terminated, truncated, event)
