"""The geometric controller of Goodman & Colombo for the reduced model (``docs/equations.md`` §4).

The computation follows the order of ``docs/equations.md`` §4 exactly:

* **D0** desired rod-attitude rates ``ω̃_r, ω̃_r', ω̃_r'', ω̃_r'''`` from ``q̃_r`` and its derivatives;
* **L0** errors, desired cable forces ``μ̃_j`` (mutilde, mutildeq with the corrected sign E13),
  actual cable forces ``μ_j = (q_j·μ̃_j) q_j`` and the predicted rod accelerations;
* **L1**, **L2** the first and second time derivatives of ``μ̃_j`` along the closed-loop reduced
  flow (they need only rod accelerations, never ``ω̇_j`` or ``u_j``: no algebraic loop);
* **C** per cable: ``q̃_j = −μ̃_j/|μ̃_j|`` (E14), the exact ``ω̃_j``, ``ω̃_j'``, the errors and the
  thrust ``u_j = u_j^∥ + u_j^⊥`` (uparallel, ujperp).

Everything is a pure function of 3-tuples (see :mod:`twinlift.geometry`); the stage results are
namedtuples whose field names are those of the conformance vectors (``vectors/README.md``).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from twinlift.geometry import add, axpy, cross, dot, norm, scale, sub, tangent, vec
from twinlift.layout import (
    FF_EXACT,
    FF_NONE,
    G_K_Q1,
    G_K_Q2,
    G_K_QR,
    G_K_V,
    G_K_W1,
    G_K_W2,
    G_K_WR,
    G_K_X,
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

D0Terms = namedtuple("D0Terms", "omega_tilde_r omega_tilde_r_dot omega_tilde_r_ddot "
                                 "omega_tilde_r_dddot")
L0Terms = namedtuple(
    "L0Terms",
    "e_x e_v S e_qr e_wr D mu_tilde_1 mu_tilde_2 mu_1 mu_2 v_r_dot omega_r_dot q_r_dot q_r_ddot",
)
L1Terms = namedtuple(
    "L1Terms",
    "e_v_dot S_dot e_qr_dot sigma_1 e_wr_dot D_dot mu_tilde_dot_1 mu_tilde_dot_2 q_1_dot q_2_dot "
    "mu_dot_1 mu_dot_2 v_r_ddot omega_r_ddot",
)
L2Terms = namedtuple(
    "L2Terms",
    "e_v_ddot S_ddot e_qr_ddot sigma_2 e_wr_ddot D_ddot mu_tilde_ddot_1 mu_tilde_ddot_2",
)
#: step C for one cable. ``e_w`` is the error against the exact ``ω̃_j`` (what is reported);
#: ``u`` uses the feed-forward actually selected.
CableTerms = namedtuple(
    "CableTerms", "n q_tilde omega_tilde omega_tilde_dot e_q e_w a u_parallel u_perp u T_pred"
)
ControlTerms = namedtuple("ControlTerms", "D0 L0 L1 L2 C1 C2")


@njit(cache=True)
def desired_rod_rates(qd0, qd1, qd2, qd3, qd4):
    """D0: ``ω̃ = q̃×q̃'``, ``ω̃' = q̃×q̃''``, ``ω̃'' = q̃'×q̃'' + q̃×q̃'''``,
    ``ω̃''' = 2q̃'×q̃''' + q̃×q̃''''`` (rad/s^k)."""
    w = cross(qd0, qd1)
    w1 = cross(qd0, qd2)
    w2 = add(cross(qd1, qd2), cross(qd0, qd3))
    w3 = add(scale(2.0, cross(qd1, qd3)), cross(qd0, qd4))
    return D0Terms(w, w1, w2, w3)


@njit(cache=True)
def _cable_step(s_j, q_j, w_j, mt, mtd, mtdd, mu, v_r_dot, q_r_ddot, k_q, k_w, m_Q, L_r, L_c, g,
                ff_mode):
    """Step C for cable j (``s_j = ∓1``): desired direction, its exact rates, errors, thrust
    u_j (N)."""
    n = norm(mt)
    # |μ̃_j| = 0: q̃_j is undefined; NaN (not ZeroDivisionError) lets the loop report the event
    inv_n = 1.0 / n if n > 0.0 else np.nan
    q_tilde = scale(-inv_n, mt)  # E14: divide by |μ̃_j|, not |μ_j|
    omega_tilde = scale(-inv_n, cross(q_tilde, mtd))
    omega_tilde_dot = scale(
        -inv_n, sub(cross(q_tilde, mtdd), scale(2.0 * dot(q_tilde, mtd), omega_tilde))
    )
    e_q = cross(q_tilde, q_j)
    e_w = axpy(dot(q_j, omega_tilde), q_j, sub(w_j, omega_tilde))

    # feed-forward actually used by the cable loop ("Dropping the feed-forward", §4)
    w_ff = omega_tilde
    wd_ff = omega_tilde_dot
    if ff_mode != FF_EXACT:
        wd_ff = (0.0, 0.0, 0.0)
    if ff_mode == FF_NONE:
        w_ff = (0.0, 0.0, 0.0)
    e_w_ff = axpy(dot(q_j, w_ff), q_j, sub(w_j, w_ff))

    a = add(axpy(s_j * L_r, q_r_ddot, v_r_dot), (0.0, 0.0, g))  # a_j, predicted from L0
    u_parallel = axpy(m_Q * (dot(q_j, a) + L_c * dot(w_j, w_j)), q_j, mu)  # (uparallel)
    inner = add(a, sub(scale(L_c, cross(q_j, wd_ff)), scale(L_c * dot(q_j, w_ff), w_j)))
    feedback = add(scale(k_q, e_q), scale(k_w, e_w_ff))
    u_perp = sub(scale(m_Q, tangent(q_j, inner)),  # (ujperp)
                 scale(m_Q * L_c, cross(q_j, feedback)))
    u = add(u_parallel, u_perp)
    T_pred = n * dot(q_tilde, q_j)
    return CableTerms(n, q_tilde, omega_tilde, omega_tilde_dot, e_q, e_w, a, u_parallel, u_perp, u,
                      T_pred)


@njit(cache=True)
def control_terms(x, xd, qd, params, gains, ff_mode):
    """Every intermediate of the controller at one instant (``docs/equations.md`` §4, D0–L2, C).

    Parameters
    ----------
    x : (24,) float64
        Reduced state (layout in :mod:`twinlift.layout`); on the elastic system the measured
        ``q_j, ω_j`` of §2 "Cable quantities".
    xd, qd : (≥5, 3) float64
        Desired rod position ``x_d`` (m) and direction ``q̃_r`` (unit) with their 1st–4th time
        derivatives, one derivative order per row.
    params : (6,) float64
        The controller's model parameters (layout ``P_*``): ``m_Q, m_r, L_r, L_c, J_r, g``.
    gains : (8,) float64
        ``k_x, k_v, k_qr, k_wr, k_q1, k_q2, k_w1, k_w2``.
    ff_mode : int
        ``FF_EXACT``, ``FF_NO_CABLE_ACCELERATION`` or ``FF_NONE``.

    Returns
    -------
    ControlTerms
        ``(D0, L0, L1, L2, C1, C2)`` namedtuples of 3-tuples and floats; ``C1.u``, ``C2.u`` are
        the thrust forces (N, inertial frame).
    """
    m_Q = params[P_M_Q]
    m_r = params[P_M_R]
    L_r = params[P_L_R]
    L_c = params[P_L_C]
    g = params[P_G]
    j_r = params[P_J_R] / L_r  # E2/E3: the reduced rod equation uses J_r / L_r
    k_x = gains[G_K_X]
    k_v = gains[G_K_V]
    k_qr = gains[G_K_QR]
    k_wr = gains[G_K_WR]

    x_r = vec(x, X_R)
    v_r = vec(x, V_R)
    q = vec(x, Q_R)
    w = vec(x, W_R)
    q_1 = vec(x, Q_1)
    w_1 = vec(x, W_1)
    q_2 = vec(x, Q_2)
    w_2 = vec(x, W_2)
    xd0 = vec(xd[0], 0)
    xd1 = vec(xd[1], 0)
    xd2 = vec(xd[2], 0)
    xd3 = vec(xd[3], 0)
    xd4 = vec(xd[4], 0)
    qd0 = vec(qd[0], 0)
    qd1 = vec(qd[1], 0)
    qd2 = vec(qd[2], 0)

    d0 = desired_rod_rates(qd0, qd1, qd2, vec(qd[3], 0), vec(qd[4], 0))
    wt = d0.omega_tilde_r
    wt1 = d0.omega_tilde_r_dot
    wt2 = d0.omega_tilde_r_ddot
    wt3 = d0.omega_tilde_r_dddot
    ge3 = (0.0, 0.0, g)

    # ---- L0 ------------------------------------------------------------------------------
    e_x = sub(x_r, xd0)
    e_v = sub(v_r, xd1)
    S = scale(m_r, sub(add(xd2, ge3), add(scale(k_v, e_v), scale(k_x, e_x))))  # (mutilde)
    e_qr = cross(qd0, q)
    q_wt = dot(q, wt)
    e_wr = axpy(q_wt, q, sub(w, wt))
    D = scale(j_r, add(add(scale(-1.0, cross(q, wt1)), scale(q_wt, w)),  # (mutildeq), E13 sign
                       add(scale(k_wr, cross(q, e_wr)), scale(k_qr, cross(q, e_qr)))))
    mt1 = scale(0.5, sub(S, D))
    mt2 = scale(0.5, add(S, D))
    mu_1 = scale(dot(q_1, mt1), q_1)
    mu_2 = scale(dot(q_2, mt2), q_2)
    v_r_dot = sub(scale(1.0 / m_r, add(mu_1, mu_2)), ge3)
    w_dot = scale(1.0 / j_r, cross(q, sub(mu_2, mu_1)))
    q_dot = cross(w, q)
    q_ddot = add(cross(w_dot, q), cross(w, q_dot))
    l0 = L0Terms(e_x, e_v, S, e_qr, e_wr, D, mt1, mt2, mu_1, mu_2, v_r_dot, w_dot, q_dot, q_ddot)

    # ---- L1 ------------------------------------------------------------------------------
    e_v_dot = sub(v_r_dot, xd2)
    S_dot = scale(m_r, sub(xd3, add(scale(k_v, e_v_dot), scale(k_x, e_v))))
    e_qr_dot = add(cross(qd1, q), cross(qd0, q_dot))
    sigma_1 = dot(q_dot, wt) + dot(q, wt1)
    e_wr_dot = add(axpy(sigma_1, q, sub(w_dot, wt1)), scale(q_wt, q_dot))
    D_dot = scale(j_r, add(
        add(sub(scale(-1.0, cross(q_dot, wt1)), cross(q, wt2)), add(scale(sigma_1, w),
                                                                     scale(q_wt, w_dot))),
        add(scale(k_wr, add(cross(q_dot, e_wr), cross(q, e_wr_dot))),
            scale(k_qr, add(cross(q_dot, e_qr), cross(q, e_qr_dot))))))
    mtd1 = scale(0.5, sub(S_dot, D_dot))
    mtd2 = scale(0.5, add(S_dot, D_dot))
    q_1_dot = cross(w_1, q_1)
    q_2_dot = cross(w_2, q_2)
    mu_dot_1 = axpy(dot(q_1_dot, mt1) + dot(q_1, mtd1), q_1, scale(dot(q_1, mt1), q_1_dot))
    mu_dot_2 = axpy(dot(q_2_dot, mt2) + dot(q_2, mtd2), q_2, scale(dot(q_2, mt2), q_2_dot))
    v_r_ddot = scale(1.0 / m_r, add(mu_dot_1, mu_dot_2))
    w_ddot = scale(1.0 / j_r, add(cross(q_dot, sub(mu_2, mu_1)),
                                  cross(q, sub(mu_dot_2, mu_dot_1))))
    l1 = L1Terms(e_v_dot, S_dot, e_qr_dot, sigma_1, e_wr_dot, D_dot, mtd1, mtd2, q_1_dot, q_2_dot,
                 mu_dot_1, mu_dot_2, v_r_ddot, w_ddot)

    # ---- L2 ------------------------------------------------------------------------------
    e_v_ddot = sub(v_r_ddot, xd3)
    S_ddot = scale(m_r, sub(xd4, add(scale(k_v, e_v_ddot), scale(k_x, e_v_dot))))
    e_qr_ddot = add(add(cross(qd2, q), scale(2.0, cross(qd1, q_dot))), cross(qd0, q_ddot))
    sigma_2 = dot(q_ddot, wt) + 2.0 * dot(q_dot, wt1) + dot(q, wt2)
    e_wr_ddot = add(add(axpy(sigma_2, q, sub(w_ddot, wt2)), scale(2.0 * sigma_1, q_dot)),
                    scale(q_wt, q_ddot))
    feedforward_part = add(
        add(scale(-1.0, cross(q_ddot, wt1)), scale(-2.0, cross(q_dot, wt2))),
        add(sub(scale(sigma_2, w), cross(q, wt3)),
            add(scale(2.0 * sigma_1, w_dot), scale(q_wt, w_ddot))))
    feedback_part = add(
        scale(k_wr, add(add(cross(q_ddot, e_wr), scale(2.0, cross(q_dot, e_wr_dot))),
                        cross(q, e_wr_ddot))),
        scale(k_qr, add(add(cross(q_ddot, e_qr), scale(2.0, cross(q_dot, e_qr_dot))),
                        cross(q, e_qr_ddot))))
    D_ddot = scale(j_r, add(feedforward_part, feedback_part))
    mtdd1 = scale(0.5, sub(S_ddot, D_ddot))
    mtdd2 = scale(0.5, add(S_ddot, D_ddot))
    l2 = L2Terms(e_v_ddot, S_ddot, e_qr_ddot, sigma_2, e_wr_ddot, D_ddot, mtdd1, mtdd2)

    # ---- C -------------------------------------------------------------------------------
    c1 = _cable_step(-1.0, q_1, w_1, mt1, mtd1, mtdd1, mu_1, v_r_dot, q_ddot, gains[G_K_Q1],
                     gains[G_K_W1], m_Q, L_r, L_c, g, ff_mode)
    c2 = _cable_step(1.0, q_2, w_2, mt2, mtd2, mtdd2, mu_2, v_r_dot, q_ddot, gains[G_K_Q2],
                     gains[G_K_W2], m_Q, L_r, L_c, g, ff_mode)
    return ControlTerms(d0, l0, l1, l2, c1, c2)


@njit(cache=True)
def error_norms_into(terms, out):
    """Write ``|e_x|, |e_v|, |e_qr|, |e_wr|, |e_q1|, |e_w1|, |e_q2|, |e_w2|`` into ``out`` (8,)."""
    out[0] = norm(terms.L0.e_x)
    out[1] = norm(terms.L0.e_v)
    out[2] = norm(terms.L0.e_qr)
    out[3] = norm(terms.L0.e_wr)
    out[4] = norm(terms.C1.e_q)
    out[5] = norm(terms.C1.e_w)
    out[6] = norm(terms.C2.e_q)
    out[7] = norm(terms.C2.e_w)


@njit(cache=True, nogil=True, inline="always")
def geometric_control(model, x, xd, qd, err, with_errors):
    """The paper's controller as a control law of the engine (``twinlift.engine.controllers``):
    ``(u_1, u_2, n_1, n_2)`` — the thrust forces (N) and the desired cable-force magnitudes
    ``|μ̃_j|`` (N) — from the measured reduced state ``x`` (24,) and the reference rows ``xd``,
    ``qd`` (5, 3), with the parameters, gains and feed-forward mode of ``model``; the eight error
    norms go into ``err`` (8,) when ``with_errors``."""
    terms = control_terms(x, xd, qd, model.p_ctrl, model.gains, model.ff_mode)
    if with_errors:
        error_norms_into(terms, err)
    return terms.C1.u, terms.C2.u, terms.C1.n, terms.C2.n


def control_terms_dict(x, xd, qd, params, gains, ff_mode=FF_EXACT) -> dict[str, object]:
    """All intermediates as a flat dict keyed like the conformance vectors (``"L0.e_x"``,
    ``"C.u_1"``, ...): 3-vectors as (3,) arrays, scalars as floats. For tests and inspection."""
    terms = control_terms(np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(xd, float),
                          np.ascontiguousarray(qd, float), np.asarray(params, float),
                          np.asarray(gains, float), int(ff_mode))
    out: dict[str, object] = {}

    def put(key, value):
        out[key] = np.array(value) if isinstance(value, tuple) else float(value)

    for stage in ("D0", "L0", "L1", "L2"):
        for name, value in getattr(terms, stage)._asdict().items():
            put(f"{stage}.{name}", value)
    for j, cable in ((1, terms.C1), (2, terms.C2)):
        for name, value in cable._asdict().items():
            key = {"e_q": f"e_q{j}", "e_w": f"e_w{j}"}.get(name, f"{name}_{j}")
            put(f"C.{key}", value)
    return out
