"""The ``cooperative`` baseline: Lee, Sreenath & Kumar's cooperative controller, for the rod.

Source design: T. Lee, K. Sreenath, V. Kumar, *Geometric control of cooperating multiple
quadrotor UAVs with a suspended payload*, IEEE CDC 2013 (below "LSK"): a rigid-body payload on
rigid massless links. Its controller has three parts (the paper's text was not at hand when
this was written, so they are named by their role, not by equation number):

1. **payload wrench** — a PD with feed-forward on the payload's position and attitude gives the
   desired resultant force ``F_d`` and moment ``M_d``;
2. **distribution** — the desired link forces are the minimum-norm solution of
   ``P [μ_1d; …; μ_nd] = [F_d; M_d]`` (a pseudo-inverse ``Pᵀ(PPᵀ)⁻¹``), and the desired link
   directions ``q_id = −μ_id/|μ_id|``;
3. **link loop** — each quadrotor's thrust ``u_i = u_i^∥ + u_i^⊥``: the parallel part delivers
   the projected desired force ``μ_i = q_i q_iᵀ μ_id`` and cancels the link's centripetal and
   attachment-point acceleration terms, the normal part is a PD on ``S²`` with feed-forward of
   the desired link rates ``ω_id, ω̇_id``.

**Adapted to the rod** (``docs/equations.md`` §1, §3; reduced model, rigid cables of length
``L_c``). The rod's attitude is a direction ``q_r ∈ S²``; its spin about its own axis is neither
actuated nor modelled, so the payload attitude loop is Lee's tracking law on ``S²`` instead of
``SO(3)``, the attachment points ``ρ_j`` become the rod ends ``s_j L_r q_r`` (``L_r`` is the
half length, ``s_1 = −1``, ``s_2 = +1``) and ``P`` has rank 5 (no moment about ``q_r``):

    e_x = x_r − x_d,  e_v = v_r − x_d',  F_d = m_r (x_d'' + g e_3 − k_x e_x − k_v e_v)
    e_qr = q̃_r × q_r,  e_ωr = ω_r − ω̃_r + (q_r·ω̃_r) q_r                       (§0)
    α_d = −k_qr e_qr − k_ωr e_ωr − (q_r·ω̃_r) q̇_r − hat(q_r)² ω̃_r'             (ω̇_r commanded)
    M_d = J_r α_d                          (moment about the rod centre, ⊥ q_r; J_r ω̇_r = M, §2)
    μ_1d + μ_2d = F_d,  Σ_j (s_j L_r q_r) × μ_jd = M_d,  min |μ_1d|² + |μ_2d|²
      ⇒  μ_jd = ½ F_d + s_j (M_d × q_r) / (2 L_r)          (no axial force: (μ_2d − μ_1d)·q_r = 0)

and for each cable j, with ``q_jd = −μ_jd/|μ_jd|``, ``μ_j = (q_j·μ_jd) q_j``:

    a_jd  = F_d/m_r + s_j L_r (α_d × q_r + ω_r × q̇_r)       (commanded endpoint accel. + g e_3)
    e_qj  = q_jd × q_j,   e_ωj = ω_j − ω_jd + (q_j·ω_jd) q_j
    u_j^∥ = μ_j + m_Q L_c |ω_j|² q_j + m_Q (q_j·a_jd) q_j
    u_j^⊥ = m_Q L_c q_j × [−k_qj e_qj − k_ωj e_ωj − (q_j·ω_jd) q̇_j − hat(q_j)² ω̇_jd]
            − m_Q hat(q_j)² a_jd

**Two choices LSK leave open, and how they differ from Goodman & Colombo** (``docs/equations.md``
§4, whose outer loop — ``S``, ``D``, ``μ̃_j = (S ∓ D)/2`` — is exactly this minimum-norm
distribution of this wrench, a check in ``tests/test_cooperative.py``):

* *The attachment acceleration* ``a_j``. LSK write it with the payload's actual accelerations,
  which a memoryless law cannot measure and which depend on ``u_j`` itself. Here it is the one
  the payload loop *commands* (``F_d/m_r``, ``α_d``; the RotorTM simulator's implementation of
  this controller likewise uses the commanded load acceleration); Goodman & Colombo use the
  accelerations the *projected* forces ``μ_j`` will produce, which the plant then realises
  exactly. The two agree when ``q_j = q_jd``.
* *The desired cable rates* ``ω_jd, ω̇_jd``. LSK assume them known. Here they are the rates of
  the desired cable direction **along the reference** — the cable forces the distribution asks
  for when the rod is exactly on its reference (``μ_jr = ½ m_r (x_d'' + g e_3) + s_j (j_r/2)
  ω̃_r' × q̃_r``, ``j_r = J_r/L_r``) differentiated in time with the reference's derivatives
  (``x_d`` to the 4th, ``q̃_r`` to the 4th: the same inputs the geometric controller gets), the
  flatness-based feed-forward of Sreenath & Kumar (RSS 2013). Goodman & Colombo differentiate
  the *actual* ``μ̃_j`` along the closed-loop flow (L1, L2 of §4), so their ``ω̃_j`` is exactly
  the rate of ``q̃_j`` everywhere; here it is only on the reference. Off it, the cable error
  dynamics lose the exact form ``ė_ωj = … − k_qj e_qj − k_ωj e_ωj`` of §4: the feedback terms
  of ``μ_jd`` move ``q_jd`` without feed-forward.

``controller.feedforward`` acts as on the geometric law: ``no-cable-acceleration`` drops
``ω̇_jd``, ``none`` drops ``ω_jd`` as well (the RotorTM implementation sets ``q̇_jd = 0``).

The recorded error norms are those of ``docs/equations.md`` §4, like the other baselines' (the
cable errors against the geometric design's desired directions and exact rates,
:func:`twinlift.control.geometric.control_terms`, for the norms only; ``q_jd`` here *is* that
design's ``q̃_j``, so ``|e_qj|`` is this law's own). ``n_j = |μ_jd|`` (N), the desired cable
force that ``controller.min_cable_force`` guards. The law allocates nothing (3-tuples only), so
its plants run without Numba's reference counting, like the geometric law's.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from twinlift.control.geometric import control_terms, desired_rod_rates, error_norms_into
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

#: the payload loop: errors, the desired wrench and its distribution
LoadTerms = namedtuple("LoadTerms", "e_x e_v F_d e_qr e_wr alpha_d M_d mu_d_1 mu_d_2")
#: one cable: reference feed-forward (``*_ref``: along the reference), desired direction,
#: errors and thrust
CableTerms = namedtuple(
    "CableTerms",
    "n q_d q_ref omega_d omega_d_dot e_q e_w mu a u_parallel u_perp u")
CooperativeTerms = namedtuple("CooperativeTerms", "load C1 C2")

_ZERO = (0.0, 0.0, 0.0)


@njit(cache=True, nogil=True)
def distribute(F_d, M_d, q_r, L_r):
    """The minimum-norm cable forces ``(μ_1d, μ_2d)`` (N) on the rod with resultant ``F_d`` (N)
    and moment ``M_d`` (N m, ⊥ ``q_r``) about the centre: ``½ F_d ∓ (M_d × q_r)/(2 L_r)``."""
    half = scale(0.5 / L_r, cross(M_d, q_r))
    return sub(scale(0.5, F_d), half), add(scale(0.5, F_d), half)


@njit(cache=True, nogil=True)
def load_terms(x, xd, qd, params, gains, wt, wt1):
    """The payload loop at the state ``x`` (24,) with reference rows ``xd``, ``qd`` (≥3, 3) and
    the desired rod rates ``ω̃_r``, ``ω̃_r'`` (rad/s, rad/s²): :data:`LoadTerms`."""
    m_r = params[P_M_R]
    k_x = gains[G_K_X]
    k_v = gains[G_K_V]
    q = vec(x, Q_R)
    w = vec(x, W_R)
    e_x = sub(vec(x, X_R), vec(xd[0], 0))
    e_v = sub(vec(x, V_R), vec(xd[1], 0))
    F_d = scale(m_r, sub(add(vec(xd[2], 0), (0.0, 0.0, params[P_G])),
                         add(scale(k_x, e_x), scale(k_v, e_v))))
    e_qr = cross(vec(qd[0], 0), q)
    q_wt = dot(q, wt)
    e_wr = axpy(q_wt, q, sub(w, wt))
    feedback = add(scale(gains[G_K_QR], e_qr), scale(gains[G_K_WR], e_wr))
    alpha_d = sub(tangent(q, wt1), add(feedback, scale(q_wt, cross(w, q))))
    M_d = scale(params[P_J_R], alpha_d)
    mu_d_1, mu_d_2 = distribute(F_d, M_d, q, params[P_L_R])
    return LoadTerms(e_x, e_v, F_d, e_qr, e_wr, alpha_d, M_d, mu_d_1, mu_d_2)


@njit(cache=True, nogil=True)
def reference_cable_rates(s_j, xd, qd, d0, params):
    """Desired direction of cable j along the reference and its rates: ``(q_jr, ω_jd, ω̇_jd)``
    (-, rad/s, rad/s²) from ``μ_jr = ½ m_r (x_d'' + g e_3) + s_j (j_r/2) ω̃_r' × q̃_r`` and its
    first two time derivatives (``d0``: the desired rod rates of D0, §4)."""
    m_r = params[P_M_R]
    half_j = 0.5 * params[P_J_R] / params[P_L_R]
    q0 = vec(qd[0], 0)
    q1 = vec(qd[1], 0)
    q2 = vec(qd[2], 0)
    wt1 = d0.omega_tilde_r_dot
    wt2 = d0.omega_tilde_r_ddot
    wt3 = d0.omega_tilde_r_dddot
    mu = add(scale(0.5 * m_r, add(vec(xd[2], 0), (0.0, 0.0, params[P_G]))),
             scale(s_j * half_j, cross(wt1, q0)))
    mu_dot = add(scale(0.5 * m_r, vec(xd[3], 0)),
                 scale(s_j * half_j, add(cross(wt2, q0), cross(wt1, q1))))
    mu_ddot = add(scale(0.5 * m_r, vec(xd[4], 0)),
                  scale(s_j * half_j, add(add(cross(wt3, q0), scale(2.0, cross(wt2, q1))),
                                          cross(wt1, q2))))
    n = norm(mu)
    inv_n = 1.0 / n if n > 0.0 else np.nan  # a reference in free fall: undefined, NaN
    q_ref = scale(-inv_n, mu)
    omega = scale(-inv_n, cross(q_ref, mu_dot))
    omega_dot = scale(-inv_n, sub(cross(q_ref, mu_ddot), scale(2.0 * dot(q_ref, mu_dot), omega)))
    return q_ref, omega, omega_dot


@njit(cache=True, nogil=True)
def cable_terms(s_j, q_j, w_j, mu_d, load, q_r, w_r, q_ref, omega_d, omega_d_dot, k_q, k_w,
                params, ff_mode):
    """The cable loop of cable j (``s_j = ∓1``; measured ``q_j``, ``ω_j``; desired force
    ``μ_jd`` (N)) with the feed-forward rates ``ω_jd``, ``ω̇_jd``: :data:`CableTerms`."""
    m_Q = params[P_M_Q]
    L_c = params[P_L_C]
    n = norm(mu_d)
    # |μ_jd| = 0: q_jd is undefined; NaN lets the loop report the event (as the geometric law)
    inv_n = 1.0 / n if n > 0.0 else np.nan
    q_d = scale(-inv_n, mu_d)
    if ff_mode != FF_EXACT:  # "Dropping the feed-forward", as on the geometric law (§4)
        omega_d_dot = _ZERO
    if ff_mode == FF_NONE:
        omega_d = _ZERO
    e_q = cross(q_d, q_j)
    e_w = axpy(dot(q_j, omega_d), q_j, sub(w_j, omega_d))
    mu = scale(dot(q_j, mu_d), q_j)
    q_r_ddot = add(cross(load.alpha_d, q_r), cross(w_r, cross(w_r, q_r)))
    a = axpy(s_j * params[P_L_R], q_r_ddot, scale(1.0 / params[P_M_R], load.F_d))  # a_jd
    u_parallel = axpy(m_Q * (L_c * dot(w_j, w_j) + dot(q_j, a)), q_j, mu)
    q_j_dot = cross(w_j, q_j)
    inner = add(add(scale(k_q, e_q), scale(k_w, e_w)),
                sub(scale(dot(q_j, omega_d), q_j_dot), tangent(q_j, omega_d_dot)))
    u_perp = add(scale(-m_Q * L_c, cross(q_j, inner)), scale(m_Q, tangent(q_j, a)))
    return CableTerms(n, q_d, q_ref, omega_d, omega_d_dot, e_q, e_w, mu, a, u_parallel, u_perp,
                      add(u_parallel, u_perp))


@njit(cache=True, nogil=True)
def cooperative_terms(x, xd, qd, params, gains, ff_mode):
    """Every intermediate of the cooperative law at one instant (module docstring).

    ``x`` (24,): the measured reduced state; ``xd``, ``qd`` (5, 3): ``x_d`` (m) and ``q̃_r``
    (unit) with their 1st–4th derivatives; ``params`` (6,), ``gains`` (8,): the controller's
    (layouts ``P_*``, ``G_*``); ``ff_mode``: ``FF_*``. Returns :data:`CooperativeTerms`; ``C1.u``,
    ``C2.u`` are the thrust forces (N, inertial frame).
    """
    d0 = desired_rod_rates(vec(qd[0], 0), vec(qd[1], 0), vec(qd[2], 0), vec(qd[3], 0),
                           vec(qd[4], 0))
    load = load_terms(x, xd, qd, params, gains, d0.omega_tilde_r, d0.omega_tilde_r_dot)
    q_r = vec(x, Q_R)
    w_r = vec(x, W_R)
    r1, w1, wd1 = reference_cable_rates(-1.0, xd, qd, d0, params)
    r2, w2, wd2 = reference_cable_rates(1.0, xd, qd, d0, params)
    c1 = cable_terms(-1.0, vec(x, Q_1), vec(x, W_1), load.mu_d_1, load, q_r, w_r, r1, w1, wd1,
                     gains[G_K_Q1], gains[G_K_W1], params, ff_mode)
    c2 = cable_terms(1.0, vec(x, Q_2), vec(x, W_2), load.mu_d_2, load, q_r, w_r, r2, w2, wd2,
                     gains[G_K_Q2], gains[G_K_W2], params, ff_mode)
    return CooperativeTerms(load, c1, c2)


@njit(cache=True, nogil=True, inline="always")
def cooperative_control(model, x, xd, qd, err, with_errors):
    """The cooperative law of the engine: ``(u_1, u_2, |μ_1d|, |μ_2d|)`` (N) from the reduced
    state ``x`` (24,) and the reference rows ``xd``, ``qd`` (5, 3); the §4 error norms into
    ``err`` (8,) when ``with_errors``."""
    terms = cooperative_terms(x, xd, qd, model.p_ctrl, model.gains, model.ff_mode)
    if with_errors:
        error_norms_into(control_terms(x, xd, qd, model.p_ctrl, model.gains, model.ff_mode), err)
    return terms.C1.u, terms.C2.u, terms.C1.n, terms.C2.n


def cooperative_terms_dict(x, xd, qd, params, gains, ff_mode=FF_EXACT) -> dict[str, object]:
    """All intermediates as a flat dict (``"load.F_d"``, ``"C1.u"``, …): 3-vectors as (3,)
    arrays, scalars as floats. For tests and inspection."""
    terms = cooperative_terms(np.ascontiguousarray(x, dtype=float),
                              np.ascontiguousarray(xd, dtype=float),
                              np.ascontiguousarray(qd, dtype=float),
                              np.asarray(params, dtype=float), np.asarray(gains, dtype=float),
                              int(ff_mode))
    out: dict[str, object] = {}
    for stage in ("load", "C1", "C2"):
        for name, value in getattr(terms, stage)._asdict().items():
            out[f"{stage}.{name}"] = np.array(value) if isinstance(value, tuple) else float(value)
    return out
