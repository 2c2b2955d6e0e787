"""The ``decoupled`` baseline: each quadrotor flies a position PD to its own slot, load-unaware.

What a practitioner flies first (``docs/compare.md``): quadrotor j tracks the point above the
desired rod endpoint at the cable length, as if the cable hung straight down,

    p_jd = x_d + s_j L_r q̃_r,      x_Qjd = p_jd + L_c e_3,      s_1 = −1, s_2 = +1,

with ``ẋ_Qjd = ẋ_d + s_j L_r q̃_r'``, ``ẍ_Qjd = ẍ_d + s_j L_r q̃_r''``, by a translational PD with a
static feed-forward of half the rod weight:

    u_j = (m_Q + m_r/2) (ẍ_Qjd + g e_3) − (m_Q + m_r/2) (k_x e_Qj + k_v ė_Qj),
    e_Qj = x_Qj − x_Qjd,   x_Qj = x_r + s_j L_r q_r − L_c q_j,
    ė_Qj = v_Qj − ẋ_Qjd,   v_Qj = v_r + s_j L_r ω_r × q_r − L_c ω_j × q_j.

Units: m, m/s, N; the gains are the scenario's ``k_x`` (1/s²) and ``k_v`` (1/s), scaled by the
supported mass so that the quadrotor-plus-half-rod position error obeys ``ë + k_v ė + k_x e = 0``
while the cables stay vertical. The law never uses the cable tensions, the rod attitude error or
the cable directions except through the measured quadrotor position: no load feedback.

The recorded error norms are those of ``docs/equations.md`` §4 — the rod errors do not depend on
the controller; the cable errors use the geometric design's desired directions, computed by
:func:`twinlift.control.geometric.control_terms` for the norms only. ``n_j = |u_j|`` (N): the
law is defined whenever it is evaluated; ``min_cable_force`` guards a vanishing thrust.
"""

from __future__ import annotations

from numba import njit

from twinlift.control.geometric import control_terms, error_norms_into
from twinlift.geometry import add, axpy, cross, norm, scale, sub, vec
from twinlift.layout import (
    G_K_V,
    G_K_X,
    P_G,
    P_L_C,
    P_L_R,
    P_M_Q,
    P_M_R,
    Q_1,
    Q_2,
    Q_R,
    V_R,
    W_1,
    W_2,
    W_R,
    X_R,
)


@njit(cache=True, nogil=True)
def slot_thrust(x, xd, qd, params, gains, s_j, iq, iw):
    """``u_j`` (N) of quadrotor j (``s_j = ∓1``; cable slots ``iq``, ``iw``) from the state
    ``x`` (24,) and the reference rows ``xd``, ``qd`` (≥3, 3)."""
    m = params[P_M_Q] + 0.5 * params[P_M_R]
    L_r = params[P_L_R]
    L_c = params[P_L_C]
    q_r = vec(x, Q_R)
    q_j = vec(x, iq)
    x_q = sub(axpy(s_j * L_r, q_r, vec(x, X_R)), scale(L_c, q_j))
    v_q = sub(axpy(s_j * L_r, cross(vec(x, W_R), q_r), vec(x, V_R)),
              scale(L_c, cross(vec(x, iw), q_j)))
    x_qd = add(axpy(s_j * L_r, vec(qd[0], 0), vec(xd[0], 0)), (0.0, 0.0, L_c))
    v_qd = axpy(s_j * L_r, vec(qd[1], 0), vec(xd[1], 0))
    a_qd = axpy(s_j * L_r, vec(qd[2], 0), vec(xd[2], 0))
    feedback = add(scale(gains[G_K_X], sub(x_q, x_qd)), scale(gains[G_K_V], sub(v_q, v_qd)))
    return scale(m, sub(add(a_qd, (0.0, 0.0, params[P_G])), feedback))


@njit(cache=True, nogil=True)
def decoupled_control(model, x, xd, qd, err, with_errors):
    """The decoupled law of the engine: ``(u_1, u_2, |u_1|, |u_2|)`` (N) from the reduced state
    ``x`` (24,) and the reference rows ``xd``, ``qd`` (5, 3); the §4 error norms into ``err`` (8,)
    when ``with_errors``."""
    p = model.p_ctrl
    u_1 = slot_thrust(x, xd, qd, p, model.gains, -1.0, Q_1, W_1)
    u_2 = slot_thrust(x, xd, qd, p, model.gains, 1.0, Q_2, W_2)
    if with_errors:
        error_norms_into(control_terms(x, xd, qd, p, model.gains, model.ff_mode), err)
    return u_1, u_2, norm(u_1), norm(u_2)
