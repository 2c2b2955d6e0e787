"""Quadrotor attitude dynamics on SO(3) (``docs/equations.md`` §2, last line; §5).

    Ṙ_j = R_j hat(Ω_j),     J_Q Ω̇_j = M_j − Ω_j × J_Q Ω_j

``R`` (3, 3) maps body to inertial coordinates; ``Ω`` (rad/s) and ``M`` (N m) are body-frame
3-tuples; ``J_Q`` (3, 3) is the body inertia (kg m², SPD). Matrices are float64 arrays passed in
(and written into ``out`` arrays), vectors are 3-tuples, so the kernels allocate nothing.
"""

from __future__ import annotations

from numba import njit

from twinlift.geometry import (
    cross,
    mat_vec,
    rotate_about,
    scale,
    solve3,
    sub,
    tangent,
    unit,
)


@njit(cache=True)
def angular_acceleration(Omega, M, J_Q):
    """``Ω̇ = J_Q⁻¹ (M − Ω × J_Q Ω)`` (rad/s², body frame)."""
    return solve3(J_Q, sub(M, cross(Omega, mat_vec(J_Q, Omega))))


@njit(cache=True)
def attitude_rhs(R, Omega, M, J_Q, R_dot):
    """Attitude dynamics: writes ``Ṙ = R hat(Ω)`` (1/s) into ``R_dot`` (3, 3), returns ``Ω̇``."""
    for i in range(3):
        # row i of R hat(Ω) is (hat(Ω)ᵀ r_i)ᵀ = (r_i × Ω)ᵀ, r_i = row i of R
        r = (R[i, 0], R[i, 1], R[i, 2])
        rxw = cross(r, Omega)
        R_dot[i, 0] = rxw[0]
        R_dot[i, 1] = rxw[1]
        R_dot[i, 2] = rxw[2]
    return angular_acceleration(Omega, M, J_Q)


@njit(cache=True)
def so3_step(R, Omega, h, out):
    """``out = R exp(h hat(Ω))``, the exact flow of ``Ṙ = R hat(Ω)`` for a constant body ``Ω``
    over ``h`` (s), kept in SO(3). ``out`` (3, 3) may be ``R`` (in place); it is returned.

    Row i of ``R exp(hat w)`` is ``(exp(−hat w) r_i)ᵀ`` with ``r_i`` row i of ``R``: three
    Rodrigues rotations. Repeating the same rounded rotation makes ``RᵀR − I`` grow linearly
    (≈1e-11 after 1e5 steps), so the rows are then re-orthonormalised (Gram–Schmidt, third row
    ``r_0 × r_1``); the correction is of the size of that round-off.
    """
    minus_w = scale(-h, Omega)
    r0 = unit(rotate_about(minus_w, (R[0, 0], R[0, 1], R[0, 2])))
    r1 = rotate_about(minus_w, (R[1, 0], R[1, 1], R[1, 2]))
    r1 = unit(tangent(r0, r1))
    r2 = cross(r0, r1)
    for k in range(3):
        out[0, k] = r0[k]
        out[1, k] = r1[k]
        out[2, k] = r2[k]
    return out
