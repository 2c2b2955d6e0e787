"""The geometric controller closed around the reduced plant (docs/equations.md §3, §4).

At random states (cables up to 30° from −e3, random velocities), random parameters (free J_r,
L_r != L_c), random gains, a random sum-of-sines x_d(t) and a rotating, wobbling q̃_r(t):

(a) the plant, driven by the controller's u_j, realises the predicted tensions and rod
    accelerations;
(b) the rod error dynamics of §4 "What the loop guarantees" hold exactly;
(c) the cable error dynamics hold exactly, and ω̃_j, ω̃_j' (via μ̃̇_j, μ̃̈_j and ė_ωj) are the true
    time derivatives along the continuous closed-loop flow (finite differences of a DOP853
    solution);
(d) the paper's printed sign in (mutildeq) (erratum E13) adds exactly 2 (q_r·ω̃_r) q̇_r to ė_ωr;
(e) the feed-forward options drop exactly the terms §4 "Dropping the feed-forward" names.

The rod-side desired forces μ̃_j are recomputed here in NumPy from the formulas of §4 L0, so
(a), (b) and (d) do not take the controller's intermediates on trust.

Tolerances. The algebraic identities are exact up to round-off; the measured worst relative
residuals are ~1e-14, so 1e-12 is tight and still leaves a margin for other parameter draws.
The finite differences sample a DOP853 solution (rtol = 1e-13) of the continuous closed loop at
t + k h, h = 2.5e-4 s. First derivatives use the 5-point stencils at spacings h and 2h with one
Richardson step (truncation O(h^6), integration error ~1e-13/h): measured worst relative error
1.5e-11 over 40 draws, bound 1e-10. The pure second difference (5-point, spacing 4h = 1e-3 s)
is round-off limited at ~1e-13/(4h)^2: measured worst 1.9e-8, bound 1e-7; the second
derivatives are also checked as first differences of the first derivatives, at 1e-10. Any wrong
term in ω̃_j or ω̃_j' is O(1) relative.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import (
    E3,
    closed_loop_rhs,
    controls,
    flow,
    random_gains,
    random_params,
    random_reference,
    random_state,
    sample,
    vector_error,
)
from twinlift import layout as L
from twinlift.models.reduced import reduced_rhs

EXACT_RTOL = 1e-12
FD_RTOL_1 = 1e-10  # first derivatives: Richardson-extrapolated 5-point differences
FD_RTOL_2 = 1e-7  # second differences, spacing 4 H_FD: ~16·1e-13/(4 H_FD)² of round-off
H_FD = 2.5e-4  # s

ALGEBRAIC_SEEDS = range(40)
FD_SEEDS = range(16)

CABLES = ((1, L.Q_1, L.W_1, L.G_K_Q1, L.G_K_W1, -1.0), (2, L.Q_2, L.W_2, L.G_K_Q2, L.G_K_W2, 1.0))


class Case:
    """One random draw: parameters, gains, reference, time, state, controller and plant output."""

    def __init__(self, seed):
        rng = np.random.default_rng(9100 + seed)
        self.p = random_params(rng)
        self.g = random_gains(rng)
        self.ref = random_reference(rng)
        self.t = float(rng.uniform(0.0, 10.0))
        self.xd, self.qd = sample(self.ref, self.t)
        self.x = random_state(rng, x_near=self.xd[0], q_near=self.qd[0])
        self.rng = rng
        self.terms = controls(self.x, self.ref, self.t, self.p, self.g)
        self.dx = np.empty(L.STATE_SIZE)
        self.T = reduced_rhs(self.x, self.terms.C1.u, self.terms.C2.u, self.p, self.dx)

    def v(self, i):
        return self.x[i:i + 3]

    def cable(self, j):
        return self.terms.C1 if j == 1 else self.terms.C2


def desired_rod_forces(x, xd, qd, p, g, paper_sign=False):
    """μ̃_1, μ̃_2 of §4 L0 in NumPy; ``paper_sign`` uses the printed (mutildeq) (E13)."""
    m_r, j_r = p[L.P_M_R], p[L.P_J_R] / p[L.P_L_R]
    q, w = x[L.Q_R:L.Q_R + 3], x[L.W_R:L.W_R + 3]
    e_x = x[L.X_R:L.X_R + 3] - xd[0]
    e_v = x[L.V_R:L.V_R + 3] - xd[1]
    S = m_r * (xd[2] + p[L.P_G] * E3 - g[L.G_K_V] * e_v - g[L.G_K_X] * e_x)
    wt, wt1 = np.cross(qd[0], qd[1]), np.cross(qd[0], qd[2])
    e_qr = np.cross(qd[0], q)
    e_wr = w - wt + (q @ wt) * q
    # corrected: −(q·ω̃) hat(q)²ω̃ + (q·ω̃) e_ωr = +(q·ω̃) ω;  printed: the opposite sign
    ff = -(q @ wt) * w if paper_sign else (q @ wt) * w
    D = j_r * (-np.cross(q, wt1) + ff + g[L.G_K_WR] * np.cross(q, e_wr)
               + g[L.G_K_QR] * np.cross(q, e_qr))
    return 0.5 * (S - D), 0.5 * (S + D)


def predicted_accelerations(x, mt, p):
    """Rod accelerations when the cables deliver μ_j = (q_j·μ̃_j) q_j (§4 L0), and a_j."""
    m_r, L_r, j_r, grav = p[L.P_M_R], p[L.P_L_R], p[L.P_J_R] / p[L.P_L_R], p[L.P_G]
    q, w = x[L.Q_R:L.Q_R + 3], x[L.W_R:L.W_R + 3]
    mu = [(x[iq:iq + 3] @ mt[j - 1]) * x[iq:iq + 3] for j, iq, *_ in CABLES]
    v_dot = (mu[0] + mu[1]) / m_r - grav * E3
    w_dot = np.cross(q, mu[1] - mu[0]) / j_r
    q_ddot = np.cross(w_dot, q) + np.cross(w, np.cross(w, q))
    a = [v_dot + s * L_r * q_ddot + grav * E3 for *_, s in CABLES]
    return mu, v_dot, w_dot, a


def rod_attitude_error_rate(case, w_dot):
    """ė_ωr = ω̇_r − ω̃' + (q̇·ω̃ + q·ω̃') q + (q·ω̃) q̇, from a given rod acceleration ω̇_r."""
    q, w = case.v(L.Q_R), case.v(L.W_R)
    wt, wt1 = np.cross(case.qd[0], case.qd[1]), np.cross(case.qd[0], case.qd[2])
    q_dot = np.cross(w, q)
    return w_dot - wt1 + (q_dot @ wt + q @ wt1) * q + (q @ wt) * q_dot


def rod_attitude_error_law(case, mt):
    """The right-hand side of the ė_ωr law of §4, for desired forces ``mt``."""
    p, g = case.p, case.g
    j_r = p[L.P_J_R] / p[L.P_L_R]
    q, w = case.v(L.Q_R), case.v(L.W_R)
    wt = np.cross(case.qd[0], case.qd[1])
    e_qr = np.cross(case.qd[0], q)
    e_wr = w - wt + (q @ wt) * q
    pull = []
    for j, iq, *_ in CABLES:
        n = np.linalg.norm(mt[j - 1])
        q_j = case.v(iq)
        pull.append(n * np.cross(q_j, np.cross(-mt[j - 1] / n, q_j)))  # n_j q_j × e_qj
    return ((np.cross(w, q) @ wt) * q - g[L.G_K_WR] * e_wr - g[L.G_K_QR] * e_qr
            + np.cross(q, pull[1] - pull[0]) / j_r)


# --------------------------------------------------------------------------------------------
# (a) predicted tensions and rod accelerations
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", ALGEBRAIC_SEEDS)
def test_controller_rod_forces_match_equations(seed):
    """The kernel's μ̃_j equal the NumPy transcription of §4 L0 (corrected E13 sign)."""
    c = Case(seed)
    mt = desired_rod_forces(c.x, c.xd, c.qd, c.p, c.g)
    for j, kernel in ((1, c.terms.L0.mu_tilde_1), (2, c.terms.L0.mu_tilde_2)):
        assert vector_error(kernel, mt[j - 1]) <= EXACT_RTOL * np.linalg.norm(mt[j - 1])


@pytest.mark.parametrize("seed", ALGEBRAIC_SEEDS)
def test_plant_realises_predicted_tensions_and_rod_accelerations(seed):
    c = Case(seed)
    mt = desired_rod_forces(c.x, c.xd, c.qd, c.p, c.g)
    mu, v_dot, w_dot, _ = predicted_accelerations(c.x, mt, c.p)
    for j, iq, *_ in CABLES:
        n = np.linalg.norm(mt[j - 1])
        q_tilde = -mt[j - 1] / n
        T_pred = n * (q_tilde @ c.v(iq))
        assert abs(c.T[j - 1] - T_pred) <= EXACT_RTOL * abs(T_pred)
        assert abs(c.T[j - 1] - c.cable(j).T_pred) <= EXACT_RTOL * abs(T_pred)
        assert abs(c.T[j - 1] + c.v(iq) @ mu[j - 1]) <= EXACT_RTOL * abs(T_pred)  # T_j = −q_j·μ_j
    for plant, mine, kernel in ((c.dx[L.V_R:L.V_R + 3], v_dot, c.terms.L0.v_r_dot),
                                (c.dx[L.W_R:L.W_R + 3], w_dot, c.terms.L0.omega_r_dot)):
        scale = np.linalg.norm(mine)
        assert vector_error(plant, mine) <= EXACT_RTOL * scale
        assert vector_error(plant, kernel) <= EXACT_RTOL * scale


# --------------------------------------------------------------------------------------------
# (b) rod error dynamics
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", ALGEBRAIC_SEEDS)
def test_rod_position_error_dynamics(seed):
    """ė_x = e_v and ė_v = −k_v e_v − k_x e_x + (1/m_r) Σ n_j q_j × e_qj, from the plant."""
    c = Case(seed)
    e_x = c.v(L.X_R) - c.xd[0]
    e_v = c.v(L.V_R) - c.xd[1]
    assert vector_error(c.dx[L.X_R:L.X_R + 3] - c.xd[1], e_v) <= EXACT_RTOL * np.linalg.norm(e_v)
    e_v_dot = c.dx[L.V_R:L.V_R + 3] - c.xd[2]
    terms = [-c.g[L.G_K_V] * e_v, -c.g[L.G_K_X] * e_x]
    for j, iq, *_ in CABLES:
        cab = c.cable(j)
        assert vector_error(cab.e_q, np.cross(cab.q_tilde, c.v(iq))) <= 1e-15
        terms.append(cab.n * np.cross(c.v(iq), cab.e_q) / c.p[L.P_M_R])
    scale = sum(np.linalg.norm(term) for term in terms)
    assert vector_error(e_v_dot, sum(terms)) <= EXACT_RTOL * scale


@pytest.mark.parametrize("seed", ALGEBRAIC_SEEDS)
def test_rod_attitude_error_dynamics(seed):
    """ė_ωr = (q̇_r·ω̃_r) q_r − k_ωr e_ωr − k_qr e_qr
    + (1/j_r) q_r × (n_2 q_2×e_q2 − n_1 q_1×e_q1)."""
    c = Case(seed)
    mt = desired_rod_forces(c.x, c.xd, c.qd, c.p, c.g)
    lhs = rod_attitude_error_rate(c, c.dx[L.W_R:L.W_R + 3])
    rhs = rod_attitude_error_law(c, mt)
    # the desired attitude really moves: ω̃_r and ω̃_r' are O(1), so the feed-forward is exercised
    assert np.linalg.norm(np.cross(c.qd[0], c.qd[1])) > 0.1
    scale = max(np.linalg.norm(lhs), np.linalg.norm(rhs), 1.0)
    assert vector_error(lhs, rhs) <= EXACT_RTOL * scale


# --------------------------------------------------------------------------------------------
# (c) cable error dynamics: exact, and by finite differences along the flow
# --------------------------------------------------------------------------------------------


def cable_error_law(c, j):
    """(q̇_j·ω̃_j) q_j − k_qj e_qj − k_ωj e_ωj at the case's state."""
    _, iq, iw, ikq, ikw, _ = CABLES[j - 1]
    cab = c.cable(j)
    q_j, w_j = c.v(iq), c.v(iw)
    return ((np.cross(w_j, q_j) @ np.array(cab.omega_tilde)) * q_j - c.g[ikq] * np.array(cab.e_q)
            - c.g[ikw] * np.array(cab.e_w))


@pytest.mark.parametrize("seed", ALGEBRAIC_SEEDS)
def test_cable_error_dynamics_exact(seed):
    """ė_ωj from the plant's ω̇_j and the controller's ω̃_j, ω̃_j' equals the law of §4."""
    c = Case(seed)
    for j, iq, iw, *_ in CABLES:
        cab = c.cable(j)
        q_j, w_j = c.v(iq), c.v(iw)
        wt, wt1 = np.array(cab.omega_tilde), np.array(cab.omega_tilde_dot)
        q_dot = c.dx[iq:iq + 3]
        assert vector_error(q_dot, np.cross(w_j, q_j)) <= 1e-15 * max(1.0, np.linalg.norm(w_j))
        assert vector_error(cab.e_w, w_j - wt + (q_j @ wt) * q_j) <= 1e-14 * np.linalg.norm(wt)
        lhs = c.dx[iw:iw + 3] - wt1 + (q_dot @ wt + q_j @ wt1) * q_j + (q_j @ wt) * q_dot
        rhs = cable_error_law(c, j)
        assert vector_error(lhs, rhs) <= EXACT_RTOL * max(np.linalg.norm(rhs), 1.0)


def stencil_1(f, h, k=1):
    """5-point first derivative at 0 from samples ``f[±k], f[±2k]`` spaced ``k h``."""
    return (f[-2 * k] - 8.0 * f[-k] + 8.0 * f[k] - f[2 * k]) / (12.0 * k * h)


def derivative(f, h):
    """Richardson extrapolation of the 5-point stencils at spacings h and 2h: error O(h^6)."""
    return (16.0 * stencil_1(f, h) - stencil_1(f, h, k=2)) / 15.0


def stencil_2(f, h, k=1):
    """5-point second derivative at 0 from samples ``f[0], f[±k], f[±2k]`` spaced ``k h``."""
    numerator = -f[-2 * k] + 16.0 * f[-k] - 30.0 * f[0] + 16.0 * f[k] - f[2 * k]
    return numerator / (12.0 * (k * h) ** 2)


@pytest.fixture(scope="module")
def flows():
    """Controller terms along the continuous closed-loop flow at t + k h, k = 0, ±1, ±2, ±4, ±8."""
    cache = {}

    def get(seed):
        if seed not in cache:
            c = Case(seed)
            f = closed_loop_rhs(c.ref, c.p, c.g)
            along = {0: c.terms}
            for k in (-8, -4, -2, -1, 1, 2, 4, 8):
                x_k = flow(f, c.x, c.t, c.t + k * H_FD)
                along[k] = controls(x_k, c.ref, c.t + k * H_FD, c.p, c.g)
            cache[seed] = (c, along)
        return cache[seed]

    return get


def series(along, stage, name):
    return {k: np.array(getattr(getattr(t, stage), name)) for k, t in along.items()}


@pytest.mark.parametrize("seed", FD_SEEDS)
def test_cable_error_dynamics_along_flow(seed, flows):
    """d/dt e_ωj along the flow = (q̇_j·ω̃_j) q_j − k_qj e_qj − k_ωj e_ωj."""
    c, along = flows(seed)
    for j in (1, 2):
        fd = derivative(series(along, f"C{j}", "e_w"), H_FD)
        rhs = cable_error_law(c, j)
        assert vector_error(fd, rhs) <= FD_RTOL_1 * np.linalg.norm(rhs)


@pytest.mark.parametrize("seed", FD_SEEDS)
def test_desired_cable_force_derivatives_along_flow(seed, flows):
    """L1's μ̃̇_j and L2's μ̃̈_j are the time derivatives of μ̃_j along the closed-loop flow:
    d/dt μ̃_j = μ̃̇_j and d/dt μ̃̇_j = μ̃̈_j (5-point, spacing h), and d²/dt² μ̃_j = μ̃̈_j
    (5-point second difference, spacing 4h; round-off limited, see FD_RTOL_2)."""
    c, along = flows(seed)
    for j in (1, 2):
        mt = series(along, "L0", f"mu_tilde_{j}")
        mtd = series(along, "L1", f"mu_tilde_dot_{j}")
        d1, d2 = mtd[0], np.array(getattr(c.terms.L2, f"mu_tilde_ddot_{j}"))
        assert vector_error(derivative(mt, H_FD), d1) <= FD_RTOL_1 * np.linalg.norm(d1)
        assert vector_error(derivative(mtd, H_FD), d2) <= FD_RTOL_1 * np.linalg.norm(d2)
        assert vector_error(stencil_2(mt, H_FD, k=4), d2) <= FD_RTOL_2 * np.linalg.norm(d2)


@pytest.mark.parametrize("seed", FD_SEEDS)
def test_desired_cable_rates_along_flow(seed, flows):
    """ω̃_j = q̃_j × d/dt q̃_j and ω̃_j' = d/dt ω̃_j along the flow (finite differences)."""
    c, along = flows(seed)
    for j in (1, 2):
        cab = c.cable(j)
        w_fd = np.cross(cab.q_tilde, derivative(series(along, f"C{j}", "q_tilde"), H_FD))
        assert vector_error(w_fd, cab.omega_tilde) <= FD_RTOL_1 * np.linalg.norm(cab.omega_tilde)
        wd_fd = derivative(series(along, f"C{j}", "omega_tilde"), H_FD)
        assert (vector_error(wd_fd, cab.omega_tilde_dot)
                <= FD_RTOL_1 * np.linalg.norm(cab.omega_tilde_dot))


# --------------------------------------------------------------------------------------------
# (d) the paper's printed sign in (mutildeq) (E13)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("paper_sign", [False, True])
@pytest.mark.parametrize("seed", range(20))
def test_printed_mutildeq_sign_adds_a_term(seed, paper_sign):
    """Drive the plant with thrusts realising μ̃_j of the printed or the corrected (mutildeq).

    u_j^∥ = μ_j + m_Q (q_j·a_j + L_c|ω_j|²) q_j fixes the tension; u_j^⊥ is arbitrary here
    (it does not enter the rod). The printed sign leaves ė_ωr − law = 2 (q_r·ω̃_r) q̇_r.
    """
    c = Case(seed)
    m_Q, L_c = c.p[L.P_M_Q], c.p[L.P_L_C]
    mt = desired_rod_forces(c.x, c.xd, c.qd, c.p, c.g, paper_sign=paper_sign)
    mu, _, _, a = predicted_accelerations(c.x, mt, c.p)
    u = []
    for j, iq, iw, *_ in CABLES:
        q_j, w_j = c.v(iq), c.v(iw)
        u_par = mu[j - 1] + m_Q * (q_j @ a[j - 1] + L_c * w_j @ w_j) * q_j
        u_perp = np.cross(q_j, c.rng.normal(size=3))
        u.append(tuple(u_par + u_perp))
    dx = np.empty(L.STATE_SIZE)
    reduced_rhs(c.x, u[0], u[1], c.p, dx)
    residual = rod_attitude_error_rate(c, dx[L.W_R:L.W_R + 3]) - rod_attitude_error_law(c, mt)
    q, w = c.v(L.Q_R), c.v(L.W_R)
    extra = 2.0 * (q @ np.cross(c.qd[0], c.qd[1])) * np.cross(w, q)
    expected = extra if paper_sign else np.zeros(3)
    scale = max(np.linalg.norm(rod_attitude_error_law(c, mt)), 1.0)
    assert vector_error(residual, expected) <= EXACT_RTOL * scale
    if paper_sign:
        assert np.linalg.norm(extra) > 1e-6 * scale  # the test can tell the two signs apart


# --------------------------------------------------------------------------------------------
# (e) the thrust formula and the feed-forward options
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", ALGEBRAIC_SEEDS)
def test_thrust_compact_form(seed):
    """u_j = μ_j + m_Q a_j + m_Q L_c [|ω_j|² q_j + q_j × (ω̃_j' − k_qj e_qj − k_ωj e_ωj)
    − (q_j·ω̃_j) ω_j], with μ_j and a_j from the NumPy L0."""
    c = Case(seed)
    m_Q, L_c = c.p[L.P_M_Q], c.p[L.P_L_C]
    mt = desired_rod_forces(c.x, c.xd, c.qd, c.p, c.g)
    mu, _, _, a = predicted_accelerations(c.x, mt, c.p)
    for j, iq, iw, ikq, ikw, _ in CABLES:
        cab = c.cable(j)
        q_j, w_j = c.v(iq), c.v(iw)
        wt, wt1 = np.array(cab.omega_tilde), np.array(cab.omega_tilde_dot)
        u = (mu[j - 1] + m_Q * a[j - 1] + m_Q * L_c * (
            (w_j @ w_j) * q_j + np.cross(q_j, wt1 - c.g[ikq] * np.array(cab.e_q)
                                         - c.g[ikw] * np.array(cab.e_w)) - (q_j @ wt) * w_j))
        assert vector_error(cab.u, u) <= EXACT_RTOL * np.linalg.norm(u)
        assert vector_error(np.add(cab.u_parallel, cab.u_perp), cab.u) <= 1e-15 * np.linalg.norm(u)
        assert abs(q_j @ np.array(cab.u_perp)) <= 1e-14 * np.linalg.norm(u)


@pytest.mark.parametrize("seed", ALGEBRAIC_SEEDS)
def test_feedforward_options_drop_exactly_their_terms(seed):
    """exact − no-cable-acceleration = m_Q L_c q_j × ω̃_j';
    no-cable-acceleration − none = m_Q L_c [k_ωj q_j × ω̃_j − (q_j·ω̃_j) ω_j].

    The reported errors, desired directions and predicted tensions do not depend on the mode,
    and neither do the plant's tensions (only u_j^⊥ changes)."""
    c = Case(seed)
    m_Q, L_c = c.p[L.P_M_Q], c.p[L.P_L_C]
    nca = controls(c.x, c.ref, c.t, c.p, c.g, L.FF_NO_CABLE_ACCELERATION)
    none = controls(c.x, c.ref, c.t, c.p, c.g, L.FF_NONE)
    for j, iq, iw, _, ikw, _ in CABLES:
        ex, nc, no = (t.C1 if j == 1 else t.C2 for t in (c.terms, nca, none))
        q_j, w_j = c.v(iq), c.v(iw)
        wt, wt1 = np.array(ex.omega_tilde), np.array(ex.omega_tilde_dot)
        scale = np.linalg.norm(ex.u)
        d_acc = m_Q * L_c * np.cross(q_j, wt1)
        d_vel = m_Q * L_c * (c.g[ikw] * np.cross(q_j, wt) - (q_j @ wt) * w_j)
        assert vector_error(np.subtract(ex.u, nc.u), d_acc) <= EXACT_RTOL * scale
        assert vector_error(np.subtract(nc.u, no.u), d_vel) <= EXACT_RTOL * scale
        assert np.linalg.norm(d_acc) > 1e-3 * scale and np.linalg.norm(d_vel) > 1e-3 * scale
        for other in (nc, no):
            for name in ("n", "q_tilde", "omega_tilde", "omega_tilde_dot", "e_q", "e_w", "a",
                         "u_parallel", "T_pred"):
                np.testing.assert_array_equal(getattr(other, name), getattr(ex, name), name)
    for terms in (nca, none):
        dx = np.empty(L.STATE_SIZE)
        T = reduced_rhs(c.x, terms.C1.u, terms.C2.u, c.p, dx)
        np.testing.assert_allclose(T, c.T, rtol=EXACT_RTOL)
        for i in (L.V_R, L.W_R):  # rod accelerations v̇_r, ω̇_r
            ref = c.dx[i:i + 3]
            assert vector_error(dx[i:i + 3], ref) <= EXACT_RTOL * np.linalg.norm(ref)
