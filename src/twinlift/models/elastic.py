"""Full elastic-cable model in maximal coordinates (``docs/equations.md`` §2).

The quadrotors are point masses with their own states ``x_Qj, v_Qj``; each cable is a spring–damper
between quadrotor j and rod endpoint ``p_j = x_r + s_j L_r q_r`` (``s_1 = −1``, ``s_2 = +1``):

    T_j = k (l_j − L_c) + c l̇_j                    (bilateral: the paper's model, T_j < 0 pushes)
    T_j = max(0, k (l_j − L_c) + c l̇_j)            (``tension_only``: a cable that can go slack)

The force on quadrotor j is ``+T_j q_j``, the force on the rod at ``p_j`` is ``−T_j q_j``.
State layout ``E_*`` in :mod:`twinlift.layout`; physical parameters ``P_*`` (6,); the cable
stiffness ``k`` (N/m) and damping ``c`` (N s/m) are separate scalars. The attitudes ``R_j, Ω_j``
of §2 are not part of this state: :mod:`twinlift.models.quadrotor` integrates them, and the
plant takes the resulting thrust forces ``u_j = f_j R_j e3``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from twinlift.geometry import (
    add,
    axpy,
    cross,
    dot,
    norm,
    retract_sphere_pair,
    scale,
    store,
    sub,
    vec,
)
from twinlift.layout import (
    E_Q_R,
    E_V_Q1,
    E_V_Q2,
    E_V_R,
    E_W_R,
    E_X_Q1,
    E_X_Q2,
    E_X_R,
    ELASTIC_STATE_FIELDS,
    ELASTIC_STATE_SIZE,
    P_G,
    P_J_R,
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


@njit(cache=True)
def cable_quantities(x, j, params):
    """§2 "Cable quantities" of cable ``j`` (1 or 2) from the elastic state ``x`` (24,).

    ``d_j = p_j − x_Qj``, ``l_j = |d_j|``, ``q_j = d_j/l_j``; ``ṗ_j = v_r + s_j L_r ω_r × q_r``,
    ``ḋ_j = ṗ_j − v_Qj``, ``l̇_j = q_j·ḋ_j``, ``q̇_j = (ḋ_j − l̇_j q_j)/l_j``, ``ω_j = q_j × q̇_j``.

    Returns ``(l_j, l_dot_j, q_j, omega_j)``: m, m/s, unit 3-tuple, rad/s 3-tuple (``ω_j ⊥ q_j``).
    """
    if j == 1:
        s_j, i_x, i_v = -1.0, E_X_Q1, E_V_Q1
    else:
        s_j, i_x, i_v = 1.0, E_X_Q2, E_V_Q2
    arm = s_j * params[P_L_R]
    q_r = vec(x, E_Q_R)
    p = axpy(arm, q_r, vec(x, E_X_R))
    p_dot = axpy(arm, cross(vec(x, E_W_R), q_r), vec(x, E_V_R))
    d = sub(p, vec(x, i_x))
    d_dot = sub(p_dot, vec(x, i_v))
    l = norm(d)
    q = scale(1.0 / l, d)
    l_dot = dot(q, d_dot)
    q_dot = scale(1.0 / l, axpy(-l_dot, q, d_dot))
    return l, l_dot, q, cross(q, q_dot)


@njit(cache=True)
def cable_tension(l, l_dot, L_c, k, c, tension_only):
    """``T = k (l − L_c) + c l̇`` (N), clipped at 0 when ``tension_only`` (a slack cable)."""
    T = k * (l - L_c) + c * l_dot
    if tension_only and T < 0.0:
        return 0.0
    return T


@njit(cache=True)
def elastic_rhs(x, u_1, u_2, params, k, c, tension_only, out):
    """Time derivative of the elastic state into ``out`` (24,); returns ``(T_1, T_2)`` (N).

    ``x``: (24,) elastic state; ``u_j``: thrust-force 3-tuples (N, inertial frame), applied at the
    quadrotors; ``params``: (6,) ``P_*``; ``k`` (N/m), ``c`` (N s/m); ``tension_only``: bool.

        ẋ_Qj = v_Qj,     m_Q v̇_Qj = u_j − m_Q g e3 + T_j q_j
        ẋ_r  = v_r,      m_r v̇_r  = −m_r g e3 − T_1 q_1 − T_2 q_2
        q̇_r  = ω_r × q_r,  J_r ω̇_r = L_r q_r × (T_1 q_1 − T_2 q_2)
    """
    m_Q = params[P_M_Q]
    m_r = params[P_M_R]
    L_r = params[P_L_R]
    L_c = params[P_L_C]
    J_r = params[P_J_R]
    ge3 = (0.0, 0.0, params[P_G])
    l_1, l_dot_1, q_1, _ = cable_quantities(x, 1, params)
    l_2, l_dot_2, q_2, _ = cable_quantities(x, 2, params)
    T_1 = cable_tension(l_1, l_dot_1, L_c, k, c, tension_only)
    T_2 = cable_tension(l_2, l_dot_2, L_c, k, c, tension_only)
    pull_1 = scale(T_1, q_1)  # force of cable 1 on quadrotor 1 (the rod gets −pull_1)
    pull_2 = scale(T_2, q_2)
    q_r = vec(x, E_Q_R)
    w_r = vec(x, E_W_R)
    store(out, E_X_Q1, vec(x, E_V_Q1))
    store(out, E_V_Q1, sub(scale(1.0 / m_Q, add(u_1, pull_1)), ge3))
    store(out, E_X_Q2, vec(x, E_V_Q2))
    store(out, E_V_Q2, sub(scale(1.0 / m_Q, add(u_2, pull_2)), ge3))
    store(out, E_X_R, vec(x, E_V_R))
    store(out, E_V_R, sub(scale(-1.0 / m_r, add(pull_1, pull_2)), ge3))
    store(out, E_Q_R, cross(w_r, q_r))
    store(out, E_W_R, scale(L_r / J_r, cross(q_r, sub(pull_1, pull_2))))
    return T_1, T_2


@njit(cache=True)
def elastic_rk4_step(x, u_1, u_2, params, k, c, tension_only, dt, work, x_next):
    """One classical RK4 step of :func:`elastic_rhs` (``u_j`` held over the step) into
    ``x_next``, then the retraction ``q_r ← q_r/|q_r|``, ``ω_r ← Π_{q_r} ω_r`` (§2).

    ``dt`` (s); ``work``: (5, 24) scratch (four stage slopes and one stage state)."""
    slopes = work[:4]
    stage = work[4]
    elastic_rhs(x, u_1, u_2, params, k, c, tension_only, slopes[0])
    for s in range(1, 4):
        h = dt if s == 3 else 0.5 * dt
        for n in range(ELASTIC_STATE_SIZE):
            stage[n] = x[n] + h * slopes[s - 1, n]
        elastic_rhs(stage, u_1, u_2, params, k, c, tension_only, slopes[s])
    sixth = dt / 6.0
    for n in range(ELASTIC_STATE_SIZE):
        x_next[n] = x[n] + sixth * (slopes[0, n] + 2.0 * slopes[1, n] + 2.0 * slopes[2, n]
                                    + slopes[3, n])
    retract_sphere_pair(x_next, E_Q_R, E_W_R)


def elastic_state_from_reduced(x_reduced, l, l_dot, params) -> np.ndarray:
    """Elastic state (24,) from a reduced state (24,) (§3 layout) and the cable lengths and rates.

    ``x_Qj = p_j − l_j q_j`` and ``v_Qj = ṗ_j − l̇_j q_j − l_j ω_j × q_j`` with
    ``p_j = x_r + s_j L_r q_r``, ``ṗ_j = v_r + s_j L_r ω_r × q_r`` (the vectors' construction).
    ``l = (l_1, l_2)`` (m), ``l_dot = (l̇_1, l̇_2)`` (m/s). The rod state is copied.
    """
    xr = np.asarray(x_reduced, dtype=float)
    L_r = float(params[P_L_R])
    x_r, v_r = xr[X_R:X_R + 3], xr[V_R:V_R + 3]
    q_r, w_r = xr[Q_R:Q_R + 3], xr[W_R:W_R + 3]
    x = np.empty(ELASTIC_STATE_SIZE)
    x[E_X_R:E_X_R + 3] = x_r
    x[E_V_R:E_V_R + 3] = v_r
    x[E_Q_R:E_Q_R + 3] = q_r
    x[E_W_R:E_W_R + 3] = w_r
    for s_j, i_q, i_w, i_x, i_v, l_j, l_dot_j in (
            (-1.0, Q_1, W_1, E_X_Q1, E_V_Q1, l[0], l_dot[0]),
            (1.0, Q_2, W_2, E_X_Q2, E_V_Q2, l[1], l_dot[1])):
        q_j, w_j = xr[i_q:i_q + 3], xr[i_w:i_w + 3]
        p_j = x_r + s_j * L_r * q_r
        p_dot_j = v_r + s_j * L_r * np.cross(w_r, q_r)
        x[i_x:i_x + 3] = p_j - l_j * q_j
        x[i_v:i_v + 3] = p_dot_j - l_dot_j * q_j - l_j * np.cross(w_j, q_j)
    return x


def elastic_outputs_dict(x, u_1, u_2, params, k, c, tension_only=False) -> dict[str, object]:
    """Every output of the elastic plant keyed like the vectors' ``elastic_plant.outputs``."""
    x = np.ascontiguousarray(x, dtype=float)
    params = np.asarray(params, dtype=float)
    u_1 = tuple(float(v) for v in u_1)
    u_2 = tuple(float(v) for v in u_2)
    dx = np.empty(ELASTIC_STATE_SIZE)
    T_1, T_2 = elastic_rhs(x, u_1, u_2, params, float(k), float(c), bool(tension_only), dx)
    out: dict[str, object] = {"T_1": T_1, "T_2": T_2}
    for j in (1, 2):
        l_j, l_dot_j, q_j, w_j = cable_quantities(x, j, params)
        out.update({f"l_{j}": l_j, f"l_dot_{j}": l_dot_j, f"q_{j}": np.array(q_j),
                    f"omega_{j}": np.array(w_j)})
    for name, start in ELASTIC_STATE_FIELDS.items():
        out[f"{name}_dot"] = dx[start:start + 3]  # x_Q1_dot, v_Q1_dot, ..., omega_r_dot
    return out
