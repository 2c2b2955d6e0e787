"""Reduced (inelastic-cable) model with the tension solve (``docs/equations.md`` §3).

With taut cables of length ``L_c`` the quadrotors are not states: ``x_Qj = p_j − L_c q_j``.
Given the state and the thrust forces ``u_j``, the cable tensions solve the 2×2 SPD system
``A T = b``; the accelerations follow from them. A negative ``T_j`` means the taut-cable model is
invalid at that instant (the cable would go slack); the simulation loop records it as an event.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from twinlift.geometry import add, axpy, cross, dot, scale, store, sub, tangent, vec
from twinlift.layout import (
    P_G,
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

_ZERO3 = (0.0, 0.0, 0.0)
_NO_DISTURBANCE = np.zeros((4, 3))  # a frozen constant inside the kernels


@njit(cache=True)
def tension_system(x, u_1, u_2, params):
    """The tension system ``A T = b`` of §3 (no disturbance).

    ``A_jk = δ_jk/m_Q + (q_j·q_k)/m_r + (L_r²/J_r) c_jᵀ Π_r c_k`` with ``c_j = s_j q_j``;
    ``b_j = L_c|q̇_j|² + s_j L_r q_j·(ω_r × q̇_r) − (q_j·u_j)/m_Q``.

    Returns ``(A11, A12, A22, b1, b2)`` (1/kg and m/s²).
    """
    return tension_system_disturbed(x, u_1, u_2, params, _ZERO3, _ZERO3)


@njit(cache=True)
def tension_system_disturbed(x, u_1, u_2, params, force_r, torque_r):
    """``A T = b`` with a rod force ``Δx_r`` and a tangent rod torque ``Δq_r`` (§6), N.

    The disturbance accelerates the rod endpoints by ``Δx_r/m_r + s_j (L_r/j_r) Δq_r × q_r``,
    which adds ``q_j·`` of that to ``b_j`` (from ``T_j = m_Q q_j·a_j + m_Q L_c|ω_j|² − q_j·u_j``).
    """
    m_Q = params[P_M_Q]
    m_r = params[P_M_R]
    L_r = params[P_L_R]
    L_c = params[P_L_C]
    J_r = params[P_J_R]
    q_r = vec(x, Q_R)
    w_r = vec(x, W_R)
    q_1 = vec(x, Q_1)
    q_2 = vec(x, Q_2)
    c_1 = scale(-1.0, q_1)
    c_2 = q_2
    rot = L_r * L_r / J_r
    A11 = 1.0 / m_Q + dot(q_1, q_1) / m_r + rot * dot(c_1, tangent(q_r, c_1))
    A22 = 1.0 / m_Q + dot(q_2, q_2) / m_r + rot * dot(c_2, tangent(q_r, c_2))
    A12 = dot(q_1, q_2) / m_r + rot * dot(c_1, tangent(q_r, c_2))
    q_r_dot = cross(w_r, q_r)
    w_x_qdot = cross(w_r, q_r_dot)
    q_1_dot = cross(vec(x, W_1), q_1)
    q_2_dot = cross(vec(x, W_2), q_2)
    b1 = L_c * dot(q_1_dot, q_1_dot) - L_r * dot(q_1, w_x_qdot) - dot(q_1, u_1) / m_Q
    b2 = L_c * dot(q_2_dot, q_2_dot) + L_r * dot(q_2, w_x_qdot) - dot(q_2, u_2) / m_Q
    push = scale(1.0 / m_r, force_r)
    turn = scale(L_r * L_r / J_r, cross(torque_r, q_r))  # (L_r/j_r) Δq_r × q_r
    b1 += dot(q_1, sub(push, turn))
    b2 += dot(q_2, add(push, turn))
    return A11, A12, A22, b1, b2


@njit(cache=True)
def solve_tensions(x, u_1, u_2, params):
    """Cable tensions ``(T_1, T_2) = A⁻¹ b`` (N), by Cramer's rule on the SPD 2×2 system."""
    return solve_tensions_disturbed(x, u_1, u_2, params, _ZERO3, _ZERO3)


@njit(cache=True)
def solve_tensions_disturbed(x, u_1, u_2, params, force_r, torque_r):
    """Tensions (N) with the rod disturbances ``Δx_r``, ``Δq_r`` of §6 (tangent ``Δq_r``)."""
    A11, A12, A22, b1, b2 = tension_system_disturbed(x, u_1, u_2, params, force_r, torque_r)
    det = A11 * A22 - A12 * A12
    return (A22 * b1 - A12 * b2) / det, (A11 * b2 - A12 * b1) / det


@njit(cache=True)
def accelerations(x, u_1, u_2, T_1, T_2, params, force_r, torque_r):
    """Accelerations of §3 for given tensions, plus a rod force/torque disturbance (§6).

    ``force_r`` (N) enters ``m_r v̇_r``; ``torque_r`` (N, i.e. torque/L_r, tangent to q_r) enters
    ``j_r ω̇_r``. Returns ``(v_r_dot, omega_r_dot, q_r_ddot, a_1, a_2, omega_1_dot, omega_2_dot)``.
    """
    m_Q = params[P_M_Q]
    m_r = params[P_M_R]
    L_r = params[P_L_R]
    L_c = params[P_L_C]
    j_r = params[P_J_R] / L_r
    g = params[P_G]
    q_r = vec(x, Q_R)
    w_r = vec(x, W_R)
    q_1 = vec(x, Q_1)
    q_2 = vec(x, Q_2)
    ge3 = (0.0, 0.0, g)
    v_r_dot = sub(scale(1.0 / m_r, sub(force_r, add(scale(T_1, q_1), scale(T_2, q_2)))), ge3)
    w_r_dot = scale(1.0 / j_r, add(cross(q_r, sub(scale(T_1, q_1), scale(T_2, q_2))), torque_r))
    q_r_dot = cross(w_r, q_r)
    q_r_ddot = add(cross(w_r_dot, q_r), cross(w_r, q_r_dot))
    a_1 = add(axpy(-L_r, q_r_ddot, v_r_dot), ge3)
    a_2 = add(axpy(L_r, q_r_ddot, v_r_dot), ge3)
    w_1_dot = scale(1.0 / L_c, cross(q_1, sub(a_1, scale(1.0 / m_Q, u_1))))
    w_2_dot = scale(1.0 / L_c, cross(q_2, sub(a_2, scale(1.0 / m_Q, u_2))))
    return v_r_dot, w_r_dot, q_r_ddot, a_1, a_2, w_1_dot, w_2_dot


@njit(cache=True)
def disturbance_terms(x, dist):
    """The §6 disturbances of one sample ``dist`` (4, 3), made tangent at the state ``x``.

    Returns ``(Δx_r, Δq_r ⊥ q_r, Δq_1 ⊥ q_1, Δq_2 ⊥ q_2)`` as 3-tuples (N).
    """
    return (vec(dist[0], 0), tangent(vec(x, Q_R), vec(dist[1], 0)),
            tangent(vec(x, Q_1), vec(dist[2], 0)), tangent(vec(x, Q_2), vec(dist[3], 0)))


@njit(cache=True)
def reduced_rhs_given_tensions(x, u_1, u_2, T_1, T_2, params, dist, out):
    """Time derivative of the reduced state into ``out`` (24,) for tensions already solved.

    ``dist`` (4, 3) holds the §6 disturbances of this instant (zeros for none); the simulation
    loop solves the tensions once per sample (it records them) and passes them here for the
    first integration stage instead of solving the same system twice.
    """
    force_r, torque_r, d_1, d_2 = disturbance_terms(x, dist)
    v_r_dot, w_r_dot, _, _, _, w_1_dot, w_2_dot = accelerations(x, u_1, u_2, T_1, T_2, params,
                                                                force_r, torque_r)
    cable = 1.0 / (params[P_M_Q] * params[P_L_C])  # m_Q L_c ω̇_j = ... + Δq_j
    store(out, X_R, vec(x, V_R))
    store(out, V_R, v_r_dot)
    store(out, Q_R, cross(vec(x, W_R), vec(x, Q_R)))
    store(out, W_R, w_r_dot)
    store(out, Q_1, cross(vec(x, W_1), vec(x, Q_1)))
    store(out, W_1, axpy(cable, d_1, w_1_dot))
    store(out, Q_2, cross(vec(x, W_2), vec(x, Q_2)))
    store(out, W_2, axpy(cable, d_2, w_2_dot))


@njit(cache=True)
def reduced_rhs_disturbed(x, u_1, u_2, params, dist, out):
    """Time derivative (24,) into ``out`` with the disturbances ``dist`` (4, 3); returns
    tensions."""
    force_r, torque_r, _, _ = disturbance_terms(x, dist)
    T_1, T_2 = solve_tensions_disturbed(x, u_1, u_2, params, force_r, torque_r)
    reduced_rhs_given_tensions(x, u_1, u_2, T_1, T_2, params, dist, out)
    return T_1, T_2


@njit(cache=True)
def reduced_rhs(x, u_1, u_2, params, out):
    """Time derivative of the reduced state into ``out`` (24,); returns the tensions ``(T_1, T_2)``.

    ``x``: (24,) state (:mod:`twinlift.layout`); ``u_j``: thrust force 3-tuples (N, inertial).
    """
    return reduced_rhs_disturbed(x, u_1, u_2, params, _NO_DISTURBANCE, out)


def quadrotor_positions(states: np.ndarray, params: np.ndarray) -> np.ndarray:
    """``x_Qj = p_j − L_c q_j`` with ``p_j = x_r + s_j L_r q_r``: (n, 24) states -> (n, 2, 3)
    (m)."""
    L_r, L_c = params[P_L_R], params[P_L_C]
    x_r = states[:, X_R:X_R + 3]
    q_r = states[:, Q_R:Q_R + 3]
    p_1 = x_r - L_r * q_r
    p_2 = x_r + L_r * q_r
    return np.stack([p_1 - L_c * states[:, Q_1:Q_1 + 3], p_2 - L_c * states[:, Q_2:Q_2 + 3]],
                    axis=1)


def reduced_outputs_dict(x, u_1, u_2, params) -> dict[str, object]:
    """Every output of the reduced plant keyed like the conformance vectors (tests, inspection)."""
    x = np.ascontiguousarray(x, dtype=float)
    params = np.asarray(params, dtype=float)
    u_1 = tuple(float(v) for v in u_1)
    u_2 = tuple(float(v) for v in u_2)
    A11, A12, A22, b1, b2 = tension_system(x, u_1, u_2, params)
    T_1, T_2 = solve_tensions(x, u_1, u_2, params)
    zero = (0.0, 0.0, 0.0)
    v_r_dot, w_r_dot, q_r_ddot, a_1, a_2, w_1_dot, w_2_dot = accelerations(
        x, u_1, u_2, T_1, T_2, params, zero, zero)
    dx = np.empty(STATE_SIZE)
    reduced_rhs(x, u_1, u_2, params, dx)
    return {
        "A": np.array([[A11, A12], [A12, A22]]), "b": np.array([b1, b2]), "T_1": T_1, "T_2": T_2,
        "x_r_dot": dx[X_R:X_R + 3], "v_r_dot": np.array(v_r_dot), "q_r_dot": dx[Q_R:Q_R + 3],
        "omega_r_dot": np.array(w_r_dot), "q_r_ddot": np.array(q_r_ddot), "a_1": np.array(a_1),
        "a_2": np.array(a_2), "q_1_dot": dx[Q_1:Q_1 + 3], "omega_1_dot": np.array(w_1_dot),
        "q_2_dot": dx[Q_2:Q_2 + 3], "omega_2_dot": np.array(w_2_dot),
    }


@njit(cache=True)
def quadrotor_separation(x, params):
    """|x_Q2 − x_Q1| (m) for a reduced state, with ``x_Qj = p_j − L_c q_j``."""
    L_r = params[P_L_R]
    L_c = params[P_L_C]
    d = 0.0
    for c in range(3):
        diff = 2.0 * L_r * x[Q_R + c] - L_c * (x[Q_2 + c] - x[Q_1 + c])
        d += diff * diff
    return np.sqrt(d)
