"""Attitude tracking layer (``docs/equations.md`` §5): from the commanded thrust force ``u_j`` to
the
thrust magnitude ``f_j`` and body moment ``M_j`` of quadrotor j (Lee et al.'s geometric controller).

    b3 = u_j/|u_j|,   b2 = (b3 × b1d)/|b3 × b1d|,   R_jd = [b2 × b3, b2, b3] ∈ SO(3)
    e_Rj = ½ vee(R_jdᵀ R_j − R_jᵀ R_jd),   e_Ωj = Ω_j − R_jᵀ R_jd Ω_jd
    f_j  = u_j · R_j e3                                                             (eqn:fi)
    M_j  = −(k_R/ε_R²) e_Rj − (k_Ω/ε_R) e_Ωj + Ω_j × J_Q Ω_j
           − J_Q (hat(Ω_j) R_jᵀ R_jd Ω_jd − R_jᵀ R_jd Ω̇_jd)                       (eqn:Mi)

``R_jd`` is the corrected form (E24): the paper's printed matrix is ``−R_jd`` (det −1). The plant
receives the force ``f_j R_j e3``, not ``u_j``. Matrices are (3, 3) float64 arrays, vectors
3-tuples; body-frame quantities (``Ω``, ``M``, ``e_R``, ``e_Ω``) are in the body frame of ``R_j``.

**Desired rates.** Exact ``Ω_jd, Ω̇_jd`` need ``u̇_j, ü_j``, i.e. ``μ̃_j'''`` and ``μ̃_j''''``:
``x_d`` and ``q̃_r`` up to the 6th derivative and two more orders of the L1/L2 recursion of §4,
which the paper does not provide (E29). :func:`desired_rates_backward` instead differentiates
the history of ``R_jd`` causally; setting ``Ω_jd = Ω̇_jd = 0`` degrades tracking (§5).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from twinlift.geometry import (
    add,
    column,
    cross,
    dot,
    mat_t_vec,
    mat_vec,
    norm,
    scale,
    solve3,
    sub,
    unit,
)


@njit(cache=True)
def desired_attitude(u, b1d, out):
    """``R_jd = [b2 × b3, b2, b3]`` into ``out`` (3, 3) and returned; ``u`` (N), ``b1d`` 3-tuples.

    Needs ``u ≠ 0`` and ``b1d`` not parallel to ``u`` (else ``b2`` is undefined).
    """
    b3 = unit(u)
    b2 = unit(cross(b3, b1d))
    b1 = cross(b2, b3)
    for i in range(3):
        out[i, 0] = b1[i]
        out[i, 1] = b2[i]
        out[i, 2] = b3[i]
    return out


@njit(cache=True)
def attitude_errors(R, Omega, R_d, Omega_d):
    """``e_R = ½ vee(R_dᵀR − RᵀR_d)`` (-), ``e_Ω = Ω − RᵀR_d Ω_d`` (rad/s) and ``RᵀR_d Ω_d``."""
    d0 = column(R_d, 0)
    d1 = column(R_d, 1)
    d2 = column(R_d, 2)
    r0 = column(R, 0)
    r1 = column(R, 1)
    r2 = column(R, 2)
    # (R_dᵀR)_ab = d_a·r_b; vee of the skew part A − Aᵀ is (A21 − A12, A02 − A20, A10 − A01)
    e_R = (0.5 * (dot(d2, r1) - dot(d1, r2)), 0.5 * (dot(d0, r2) - dot(d2, r0)),
           0.5 * (dot(d1, r0) - dot(d0, r1)))
    Omega_d_body = mat_t_vec(R, mat_vec(R_d, Omega_d))
    return e_R, sub(Omega, Omega_d_body), Omega_d_body


@njit(cache=True)
def attitude_control(u, R, Omega, R_d, Omega_d, Omega_d_dot, J_Q, k_R, k_Omega, eps_R):
    """The attitude layer of §5 for one quadrotor; returns ``(e_R, e_Omega, f, M)``.

    ``u``: commanded thrust force (N, inertial); ``R``, ``R_d``: (3, 3) actual and desired
    attitudes; ``Omega`` (rad/s, body), ``Omega_d`` and ``Omega_d_dot`` (rad/s, rad/s², body frame
    of ``R_d``); ``J_Q`` (3, 3) kg m²; gains ``k_R``, ``k_Omega``; time-scale ``eps_R`` (-, not the
    cable ε). ``f`` = ``u·R e3`` (N), ``M`` (N m, body). The applied force is ``f R e3``.
    """
    e_R, e_Omega, Omega_d_body = attitude_errors(R, Omega, R_d, Omega_d)
    f = dot(u, column(R, 2))
    feedforward = sub(cross(Omega, Omega_d_body), mat_t_vec(R, mat_vec(R_d, Omega_d_dot)))
    M = add(scale(-k_R / (eps_R * eps_R), e_R), scale(-k_Omega / eps_R, e_Omega))
    M = add(M, sub(cross(Omega, mat_vec(J_Q, Omega)), mat_vec(J_Q, feedforward)))
    return e_R, e_Omega, f, M


@njit(cache=True)
def relative_rotation_vector(A, B):
    """``vee(log(Aᵀ B))`` (rad) for rotations ``A``, ``B`` (3, 3) less than π apart.

    The angle is ``atan2(|s|, (tr − 1)/2)`` with ``s`` the vee of the skew part: accurate near 0,
    where the small relative rotations between successive samples live.
    """
    m00 = dot(column(A, 0), column(B, 0))
    m11 = dot(column(A, 1), column(B, 1))
    m22 = dot(column(A, 2), column(B, 2))
    s = (0.5 * (dot(column(A, 2), column(B, 1)) - dot(column(A, 1), column(B, 2))),
         0.5 * (dot(column(A, 0), column(B, 2)) - dot(column(A, 2), column(B, 0))),
         0.5 * (dot(column(A, 1), column(B, 0)) - dot(column(A, 0), column(B, 1))))
    sin_theta = norm(s)
    theta = np.arctan2(sin_theta, 0.5 * (m00 + m11 + m22 - 1.0))
    if theta < 1e-4:
        t2 = theta * theta
        return scale(1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0, s)
    if sin_theta < 1e-9:
        # θ = π: the skew part vanishes; the axis is the unit column of (AᵀB + I)/2 of largest
        # norm (its sign is arbitrary at exactly π)
        best = 0
        diagonal = (m00, m11, m22)
        for i in range(1, 3):
            if diagonal[i] > diagonal[best]:
                best = i
        col = (dot(column(A, 0), column(B, best)), dot(column(A, 1), column(B, best)),
               dot(column(A, 2), column(B, best)))
        col = (col[0] + (1.0 if best == 0 else 0.0), col[1] + (1.0 if best == 1 else 0.0),
               col[2] + (1.0 if best == 2 else 0.0))
        return scale(theta, unit(col))
    return scale(theta / sin_theta, s)


@njit(cache=True)
def desired_rates_backward(R_prev2, R_prev, R_now, dt):
    """Causal ``(Ω_d, Ω̇_d)`` (rad/s, rad/s², body) at ``R_now`` from three samples ``dt`` apart.

    In the chart ``R(t_now + s) = R_now exp(hat φ(s))`` one has ``φ(0) = 0``, ``Ω = φ'(0)`` and
    ``Ω̇ = φ''(0)`` (the ``−½ φ × φ'`` term of the right Jacobian vanishes at 0). With
    ``φ_1 = log(R_nowᵀ R_prev)``, ``φ_2 = log(R_nowᵀ R_prev2)`` the backward differences are

        Ω_d = (φ_2 − 4 φ_1)/(2 dt)    (error O(dt²)),     Ω̇_d = (φ_2 − 2 φ_1)/dt²    (error O(dt)).

    Requires ``|Ω| 2dt < π``.
    """
    phi_1 = relative_rotation_vector(R_now, R_prev)
    phi_2 = relative_rotation_vector(R_now, R_prev2)
    Omega_d = scale(0.5 / dt, sub(phi_2, scale(4.0, phi_1)))
    Omega_d_dot = scale(1.0 / (dt * dt), sub(phi_2, scale(2.0, phi_1)))
    return Omega_d, Omega_d_dot


def attitude_outputs_dict(j, u, R, Omega, Omega_d, Omega_d_dot, b1d, J_Q, k_R, k_Omega,
                          eps_R) -> dict[str, object]:
    """Outputs of the attitude layer for quadrotor ``j`` keyed like the vectors'
    ``attitude.outputs`` (``b3_j``, ``R_jd``, ``e_Rj``, ``e_Omegaj``, ``f_j``, ``M_j``,
    ``applied_force_j``, ``Omega_j_dot``, ``angle_R_j_to_R_jd_deg``). ``R_jd`` is computed from
    ``u`` and ``b1d``."""
    u, Omega, Omega_d, Omega_d_dot, b1d = (tuple(float(a) for a in v)
                                           for v in (u, Omega, Omega_d, Omega_d_dot, b1d))
    R = np.ascontiguousarray(R, dtype=float)
    J_Q = np.ascontiguousarray(J_Q, dtype=float)
    R_d = desired_attitude(u, b1d, np.empty((3, 3)))
    e_R, e_Omega, f, M = attitude_control(u, R, Omega, R_d, Omega_d, Omega_d_dot, J_Q,
                                          float(k_R), float(k_Omega), float(eps_R))
    angle = norm(relative_rotation_vector(R_d, R))
    return {
        f"b3_{j}": R_d[:, 2].copy(), f"R_{j}d": R_d, f"e_R{j}": np.array(e_R),
        f"e_Omega{j}": np.array(e_Omega), f"f_{j}": f, f"M_{j}": np.array(M),
        f"applied_force_{j}": f * R[:, 2],
        # the rigid-body equation J_Q Ω̇ = M − Ω × J_Q Ω (models.quadrotor.angular_acceleration)
        f"Omega_{j}_dot": np.array(solve3(J_Q, sub(M, cross(Omega, mat_vec(J_Q, Omega))))),
        f"angle_R_{j}_to_R_{j}d_deg": float(np.degrees(angle)),
    }
