"""The reduced (inelastic-cable) model with its tension solve (docs/equations.md §3).

At random states (cables up to 30° from −e3, random velocities), random parameters (free J_r,
L_r != L_c) and arbitrary thrusts u_j:

* the tension solve satisfies the implicit form T_j = m_Q q_j·a_j + m_Q L_c|ω_j|² − q_j·u_j;
* the tension matrix A is the one of §3, symmetric positive definite (A ⪰ I/m_Q);
* the balance laws of the three-body system hold: linear momentum, angular momentum about the
  origin (with the rod's J_r) and power (cable forces do no net work);
* the accelerations agree with an independent Newton–Euler formulation of the three bodies
  with the two cable-length constraints enforced by unknown tensions (one 14×14 linear solve);
* hover is an exact equilibrium, also over 10^4 open-loop RK4 steps of the stepping kernel.

Tolerances: every identity is exact up to round-off; the measured worst relative residuals are
~1e-15 to 1e-14, the bounds 1e-12. The hover run stays at its initial state to ~1e-15.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import E3, random_params, random_state, random_tangent, unit, vector_error
from twinlift import layout as L
from twinlift.engine.compile import shared_signals
from twinlift.engine.loop import advance_for
from twinlift.engine.plants import REDUCED, new_workspace
from twinlift.engine.structs import Model, Options, Sample
from twinlift.models.reduced import (
    accelerations,
    quadrotor_positions,
    reduced_rhs,
    solve_tensions,
    tension_system,
)

RTOL = 1e-12
SEEDS = range(40)
ZERO = (0.0, 0.0, 0.0)
CABLES = ((1, L.Q_1, L.W_1, -1.0), (2, L.Q_2, L.W_2, 1.0))


class Plant:
    """A random state, parameters and thrusts, and everything the plant computes from them."""

    def __init__(self, seed):
        rng = np.random.default_rng(7300 + seed)
        self.rng = rng
        self.p = random_params(rng)
        self.x = random_state(rng)
        hover = (self.p[L.P_M_Q] + 0.5 * self.p[L.P_M_R]) * self.p[L.P_G] * E3
        self.u = [hover + rng.normal(scale=3.0, size=3) for _ in range(2)]
        self.evaluate()

    def evaluate(self):
        u1, u2 = (tuple(float(c) for c in u) for u in self.u)
        self.T = np.array(solve_tensions(self.x, u1, u2, self.p))
        (self.v_dot, self.w_dot, self.q_ddot, a1, a2, w1_dot, w2_dot) = (
            np.array(v) for v in accelerations(self.x, u1, u2, self.T[0], self.T[1], self.p,
                                               ZERO, ZERO))
        self.a = [a1, a2]
        self.wj_dot = [w1_dot, w2_dot]
        self.dx = np.empty(L.STATE_SIZE)
        self.T_rhs = np.array(reduced_rhs(self.x, u1, u2, self.p, self.dx))

    def v(self, i):
        return self.x[i:i + 3]

    def quad_kinematics(self):
        """Positions, velocities and accelerations of the quadrotors, x_Qj = p_j − L_c q_j."""
        L_r, L_c = self.p[L.P_L_R], self.p[L.P_L_C]
        q, w = self.v(L.Q_R), self.v(L.W_R)
        out = []
        for j, iq, iw, s in CABLES:
            q_j, w_j = self.v(iq), self.v(iw)
            q_j_dot = np.cross(w_j, q_j)
            q_j_ddot = np.cross(self.wj_dot[j - 1], q_j) + np.cross(w_j, q_j_dot)
            pos = self.v(L.X_R) + s * L_r * q - L_c * q_j
            vel = self.v(L.V_R) + s * L_r * np.cross(w, q) - L_c * q_j_dot
            acc = self.v_dot + s * L_r * self.q_ddot - L_c * q_j_ddot
            out.append((pos, vel, acc))
        return out


def test_quadrotor_positions_helper():
    plant = Plant(0)
    states = np.stack([plant.x, Plant(1).x])
    got = quadrotor_positions(states, plant.p)
    for j, (pos, _, _) in enumerate(plant.quad_kinematics()):
        assert vector_error(got[0, j], pos) <= 1e-15 * max(1.0, np.linalg.norm(pos))


@pytest.mark.parametrize("seed", SEEDS)
def test_tension_solve_satisfies_implicit_form(seed):
    c = Plant(seed)
    m_Q, L_c = c.p[L.P_M_Q], c.p[L.P_L_C]
    np.testing.assert_array_equal(c.T_rhs, c.T)
    for j, iq, iw, _ in CABLES:
        q_j, w_j = c.v(iq), c.v(iw)
        terms = (m_Q * q_j @ c.a[j - 1], m_Q * L_c * w_j @ w_j, -q_j @ c.u[j - 1])
        assert abs(c.T[j - 1] - sum(terms)) <= RTOL * sum(abs(t) for t in terms)


@pytest.mark.parametrize("seed", SEEDS)
def test_tension_system_is_the_spd_matrix_of_section_3(seed):
    """A and b from the formulas of §3 (b in its ω_r ⊥ q_r form); λ_min(A) ≥ 1/m_Q."""
    c = Plant(seed)
    m_Q, m_r, L_r, L_c, J_r = (c.p[i] for i in (L.P_M_Q, L.P_M_R, L.P_L_R, L.P_L_C, L.P_J_R))
    q_r, w_r = c.v(L.Q_R), c.v(L.W_R)
    Pi_r = np.eye(3) - np.outer(q_r, q_r)
    cs = [s * c.v(iq) for _, iq, _, s in CABLES]
    A = np.array([[(j == k) / m_Q + c.v(CABLES[j][1]) @ c.v(CABLES[k][1]) / m_r
                   + L_r**2 / J_r * cs[j] @ Pi_r @ cs[k] for k in range(2)] for j in range(2)])
    b = np.array([L_c * np.sum(np.cross(c.v(iw), c.v(iq)) ** 2)
                  - s * L_r * (w_r @ w_r) * (c.v(iq) @ q_r) - c.v(iq) @ c.u[j - 1] / m_Q
                  for j, iq, iw, s in CABLES])
    A11, A12, A22, b1, b2 = tension_system(c.x, tuple(c.u[0]), tuple(c.u[1]), c.p)
    got_A = np.array([[A11, A12], [A12, A22]])
    assert np.abs(got_A - A).max() <= RTOL * np.abs(A).max()
    assert np.abs(np.array([b1, b2]) - b).max() <= RTOL * np.abs(b).max()
    eig = np.linalg.eigvalsh(got_A)
    assert eig.min() >= (1.0 - 1e-14) / m_Q
    np.testing.assert_allclose(got_A @ c.T, [b1, b2], rtol=0, atol=RTOL * np.abs(b).max())


@pytest.mark.parametrize("seed", SEEDS)
def test_state_derivative_and_tangency(seed):
    """reduced_rhs writes v_r, the accelerations and q̇ = ω × q; every ω̇ is tangent."""
    c = Plant(seed)
    np.testing.assert_array_equal(c.dx[L.X_R:L.X_R + 3], c.v(L.V_R))
    np.testing.assert_array_equal(c.dx[L.V_R:L.V_R + 3], c.v_dot)
    np.testing.assert_array_equal(c.dx[L.W_R:L.W_R + 3], c.w_dot)
    for j, _, iw, _ in CABLES:
        np.testing.assert_array_equal(c.dx[iw:iw + 3], c.wj_dot[j - 1])
    for iq, iw in L.SPHERE_PAIRS:
        q, w = c.v(iq), c.v(iw)
        assert vector_error(c.dx[iq:iq + 3], np.cross(w, q)) <= 1e-15 * max(1, np.linalg.norm(w))
        w_dot = c.dx[iw:iw + 3]
        assert abs(q @ w_dot) <= 1e-14 * np.linalg.norm(w_dot)


@pytest.mark.parametrize("seed", SEEDS)
def test_perpendicular_thrust_does_not_reach_the_rod(seed):
    """Only q_j·u_j enters the tension solve: changing u_j^⊥ leaves T and the rod unchanged."""
    c = Plant(seed)
    T, v_dot, w_dot = c.T.copy(), c.v_dot.copy(), c.w_dot.copy()
    c.u = [u + random_tangent(c.rng, c.v(iq), 5.0)
           for u, (_, iq, _, _) in zip(c.u, CABLES, strict=True)]
    c.evaluate()
    np.testing.assert_allclose(c.T, T, rtol=RTOL)
    assert vector_error(c.v_dot, v_dot) <= RTOL * np.linalg.norm(v_dot)
    assert vector_error(c.w_dot, w_dot) <= RTOL * max(np.linalg.norm(w_dot), 1.0)


# --------------------------------------------------------------------------------------------
# balance laws of the three-body system
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_linear_momentum_balance(seed):
    """m_Q (ẍ_Q1 + ẍ_Q2) + m_r v̇_r = u_1 + u_2 − (2 m_Q + m_r) g e3."""
    c = Plant(seed)
    m_Q, m_r, g = c.p[L.P_M_Q], c.p[L.P_M_R], c.p[L.P_G]
    (_, _, acc1), (_, _, acc2) = c.quad_kinematics()
    lhs = m_Q * (acc1 + acc2) + m_r * c.v_dot
    rhs = c.u[0] + c.u[1] - (2 * m_Q + m_r) * g * E3
    scale = m_Q * (np.linalg.norm(acc1) + np.linalg.norm(acc2)) + m_r * np.linalg.norm(c.v_dot)
    assert vector_error(lhs, rhs) <= RTOL * scale


@pytest.mark.parametrize("seed", SEEDS)
def test_angular_momentum_balance(seed):
    """dH/dt about the origin equals the moment of thrust and gravity; the cable forces act
    along the cables and cancel. H = Σ m_Q x_Qj × v_Qj + m_r x_r × v_r + J_r q_r × q̇_r."""
    c = Plant(seed)
    m_Q, m_r, J_r, g = c.p[L.P_M_Q], c.p[L.P_M_R], c.p[L.P_J_R], c.p[L.P_G]
    x_r, q = c.v(L.X_R), c.v(L.Q_R)
    quads = c.quad_kinematics()
    H_dot = (sum(m_Q * np.cross(pos, acc) for pos, _, acc in quads)
             + m_r * np.cross(x_r, c.v_dot) + J_r * np.cross(q, c.q_ddot))
    moment = (sum(np.cross(pos, u - m_Q * g * E3)
                  for (pos, _, _), u in zip(quads, c.u, strict=True))
              - m_r * g * np.cross(x_r, E3))
    scale = (sum(m_Q * np.linalg.norm(pos) * np.linalg.norm(acc) for pos, _, acc in quads)
             + m_r * np.linalg.norm(x_r) * np.linalg.norm(c.v_dot)
             + J_r * np.linalg.norm(c.q_ddot))
    assert vector_error(H_dot, moment) <= RTOL * scale


@pytest.mark.parametrize("seed", SEEDS)
def test_power_balance(seed):
    """dE/dt = Σ u_j·v_Qj for E = kinetic + gravitational energy (taut cables do no work)."""
    c = Plant(seed)
    m_Q, m_r, J_r, g = c.p[L.P_M_Q], c.p[L.P_M_R], c.p[L.P_J_R], c.p[L.P_G]
    v_r, q_dot = c.v(L.V_R), np.cross(c.v(L.W_R), c.v(L.Q_R))
    quads = c.quad_kinematics()
    terms = ([m_Q * vel @ acc for _, vel, acc in quads] + [m_r * v_r @ c.v_dot]
             + [J_r * q_dot @ c.q_ddot] + [m_Q * g * vel[2] for _, vel, _ in quads]
             + [m_r * g * v_r[2]])
    power = sum(u @ vel for u, (_, vel, _) in zip(c.u, quads, strict=True))
    assert abs(sum(terms) - power) <= RTOL * sum(abs(t) for t in terms)


# --------------------------------------------------------------------------------------------
# independent Newton–Euler formulation with constraint forces
# --------------------------------------------------------------------------------------------


def newton_euler_accelerations(x, u, p):
    """Solve the three-body Newton–Euler equations with unknown cable tensions.

    Unknowns z = (ẍ_Q1, ẍ_Q2, v̇_r, ω̇_r, T_1, T_2) (14). Equations:
      m_Q ẍ_Qj − T_j q_j                     = u_j − m_Q g e3                    (6)
      m_r v̇_r + T_1 q_1 + T_2 q_2             = −m_r g e3                        (3)
      J_r ω̇_r − L_r q_r × (T_1 q_1 − T_2 q_2) = 0   (thin rod, torque Σ r_j × F_j) (3)
      d_j·d̈_j + |ḋ_j|² = 0,  d_j = p_j − x_Qj  (second derivative of |d_j|² = L_c²) (2)
    with p̈_j = v̇_r + s_j L_r (ω̇_r × q_r + ω_r × (ω_r × q_r)). Cable rates follow from
    d_j = L_c q_j: q̈_j = d̈_j / L_c and ω̇_j = q_j × q̈_j.
    """
    m_Q, m_r, L_r, L_c, J_r, g = (p[i] for i in (L.P_M_Q, L.P_M_R, L.P_L_R, L.P_L_C, L.P_J_R,
                                                 L.P_G))
    q_r, w_r = x[L.Q_R:L.Q_R + 3], x[L.W_R:L.W_R + 3]
    q_r_dot = np.cross(w_r, q_r)
    I3 = np.eye(3)

    def hat(a):
        return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])

    M = np.zeros((14, 14))
    rhs = np.zeros(14)
    iQ = (0, 3)
    iV, iW, iT = 6, 9, 12
    for j, (_, iq, iw, s) in enumerate(CABLES):
        q_j = x[iq:iq + 3]
        d = L_c * q_j
        d_dot = L_c * np.cross(x[iw:iw + 3], q_j)
        rows = slice(iQ[j], iQ[j] + 3)
        M[rows, iQ[j]:iQ[j] + 3] = m_Q * I3
        M[rows, iT + j] = -q_j
        rhs[rows] = u[j] - m_Q * g * E3
        M[iV:iV + 3, iT + j] = q_j
        # −L_r q_r × (T_1 q_1 − T_2 q_2) = Σ_j s_j L_r T_j q_r × q_j   (s_1 = −1, s_2 = +1)
        M[iW:iW + 3, iT + j] = s * L_r * hat(q_r) @ q_j
        # constraint: d·(p̈_j − ẍ_Qj) = −|ḋ|²; p̈_j = v̇_r + s L_r (−hat(q_r) ω̇_r + ω×q̇_r)
        row = 12 + j
        M[row, iV:iV + 3] = d
        M[row, iW:iW + 3] = -s * L_r * d @ hat(q_r)
        M[row, iQ[j]:iQ[j] + 3] = -d
        rhs[row] = -d_dot @ d_dot - s * L_r * d @ np.cross(w_r, q_r_dot)
    M[iV:iV + 3, iV:iV + 3] = m_r * I3
    rhs[iV:iV + 3] = -m_r * g * E3
    M[iW:iW + 3, iW:iW + 3] = J_r * I3
    z = np.linalg.solve(M, rhs)
    acc_Q = (z[0:3], z[3:6])
    v_dot, w_dot, T = z[iV:iV + 3], z[iW:iW + 3], z[iT:iT + 2]
    p_ddot = [v_dot + s * L_r * (np.cross(w_dot, q_r) + np.cross(w_r, q_r_dot))
              for _, _, _, s in CABLES]
    wj_dot = [np.cross(x[iq:iq + 3], (p_ddot[j] - acc_Q[j]) / L_c)
              for j, (_, iq, _, _) in enumerate(CABLES)]
    return T, v_dot, w_dot, wj_dot


@pytest.mark.parametrize("seed", SEEDS)
def test_matches_newton_euler_with_constraint_forces(seed):
    c = Plant(seed)
    T, v_dot, w_dot, wj_dot = newton_euler_accelerations(c.x, c.u, c.p)
    np.testing.assert_allclose(c.T, T, rtol=RTOL, atol=RTOL * np.abs(T).max())
    assert vector_error(c.v_dot, v_dot) <= RTOL * np.linalg.norm(v_dot)
    assert vector_error(c.w_dot, w_dot) <= RTOL * max(np.linalg.norm(w_dot), 1.0)
    for j in range(2):
        assert vector_error(c.wj_dot[j], wj_dot[j]) <= RTOL * max(np.linalg.norm(wj_dot[j]), 1.0)


# --------------------------------------------------------------------------------------------
# hover
# --------------------------------------------------------------------------------------------


def hover_case(seed):
    rng = np.random.default_rng(5100 + seed)
    p = random_params(rng)
    x = np.zeros(L.STATE_SIZE)
    x[L.X_R:L.X_R + 3] = rng.normal(size=3)
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    x[L.Q_R:L.Q_R + 3] = [np.cos(azimuth), np.sin(azimuth), 0.0]
    x[L.Q_1:L.Q_1 + 3] = -E3
    x[L.Q_2:L.Q_2 + 3] = -E3
    u = tuple((p[L.P_M_Q] + 0.5 * p[L.P_M_R]) * p[L.P_G] * E3)
    return p, x, u


@pytest.mark.parametrize("seed", range(10))
def test_hover_is_an_equilibrium(seed):
    p, x, u = hover_case(seed)
    dx = np.empty(L.STATE_SIZE)
    T = reduced_rhs(x, u, u, p, dx)
    np.testing.assert_allclose(T, 0.5 * p[L.P_M_R] * p[L.P_G], rtol=1e-15)
    assert np.abs(dx).max() <= 1e-15 * p[L.P_G]


@pytest.mark.parametrize("method", [L.INT_RK4_ZOH, L.INT_EULER])
def test_hover_stays_put_over_a_long_open_loop_run(method):
    """10^4 steps of h = 0.002 s with the hover thrust held: the state does not move."""
    p, x0, u = hover_case(0)
    gains = np.ones(L.GAIN_SIZE)
    ref = np.zeros((3, 5, 3))
    ref[:, 0] = x0[L.X_R:L.X_R + 3]
    qd = np.zeros((3, 5, 3))
    qd[:, 0] = x0[L.Q_R:L.Q_R + 3]
    no_disturbance = np.zeros((3, 4, 3))
    ws = new_workspace(L.STATE_SIZE, np.zeros((0, L.STATE_SIZE)))
    model = Model(L.MODEL_REDUCED, False, False, p, p, gains, L.FF_EXACT, 0.0, 0.0,
                  np.zeros(L.ATT_SIZE), np.eye(3), np.zeros(0), np.zeros(L.VEH_SIZE))
    opts = Options(method, 0.002, 10_000, 0.0, np.inf, 0.0)
    sig = shared_signals(ref, qd, no_disturbance, 1)
    x = x0.copy()
    deviation = 0.0
    for _ in range(10_000):
        T_1, T_2 = solve_tensions(x, u, u, p)
        held = Sample(1.0, 1.0, tuple(u), tuple(u), T_1, T_2, 0, 0, 0.0)
        advance_for(REDUCED)(model, opts, sig, x, 0, 0, no_disturbance, 0, ws, held)
        x[:] = ws.X_next
        deviation = max(deviation, np.abs(x - x0).max())
    assert deviation <= 1e-12
    assert unit(x[L.Q_R:L.Q_R + 3]) @ x0[L.Q_R:L.Q_R + 3] >= 1.0 - 1e-15
