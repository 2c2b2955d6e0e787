"""The ``cooperative`` baseline (Lee, Sreenath & Kumar's cooperative controller for the rod;
src/twinlift/control/cooperative.py, docs/compare.md): its identities at random states, the
closed loop it produces on the reduced plant, and runs on every runner."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import twinlift as tl
from conftest import near_hover_state
from twinlift.control import geometric
from twinlift.control.cooperative import cooperative_control, cooperative_terms_dict
from twinlift.engine.compile import compile_scenario
from twinlift.layout import (
    FF_NO_CABLE_ACCELERATION,
    FF_NONE,
    Q_1,
    Q_2,
    Q_R,
    STATE_SIZE,
    W_1,
    W_2,
    W_R,
)
from twinlift.models.reduced import reduced_rhs
from twinlift.reference import RotatingAttitude, sample_reference

E3 = np.array([0.0, 0.0, 1.0])


def quiet_simulate(sc):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the printed initial state is projected (E28)
        return tl.simulate(sc)


def hover(model: str = "reduced", duration: float = 20.0) -> tl.Scenario:
    """Hold the rod at the origin along e_2 from an offset, tilted start (tests/test_baselines)."""
    return tl.Scenario.preset("paper").replace({
        "name": f"hover-cooperative-{model}", "model": model, "controller.kind": "cooperative",
        "reference": {"position": {"kind": "setpoint", "position": [0.0, 0.0, 0.0]},
                      "attitude": {"kind": "constant", "direction": [0.0, 1.0, 0.0]}},
        "initial": {"x_r": [0.3, -0.2, 0.2], "q_r": [0.1, 1.0, 0.05],
                    "q_1": [0.2, 0.1, -1.0], "q_2": [-0.1, 0.15, -1.0]},
        "solver.integrator": "rk4", "solver.dt": 0.002 if model == "reduced" else 0.001,
        "solver.duration": duration})


@pytest.fixture(scope="module")
def setup():
    """Parameters (a uniform rod, L_r ≠ L_c so no length is confused), gains, rng."""
    sc = tl.Scenario.preset("paper").replace({"controller.kind": "cooperative",
                                              "params.L_c": 0.8, "params.J_r_rule": "uniform"})
    model = compile_scenario(sc, warn=False).model
    return model, np.random.default_rng(11)


def random_reference(rng):
    """Rows (5, 3) of x_d and of a turning unit q̃_r (derivatives of a rotation about a random
    axis: a genuine curve on the sphere)."""
    xd = rng.normal(size=(5, 3))
    att = RotatingAttitude(axis=tuple(rng.normal(size=3)), initial=(0.1, 1.0, 0.2),
                           rate=float(rng.normal()), wobble_amplitude=0.3,
                           wobble_frequency=1.3, wobble_phase=0.4)
    return xd, np.ascontiguousarray(att.evaluate(np.array([rng.uniform(0, 5)]), 4)[0])


def terms(model, x, xd, qd, ff=None):
    return cooperative_terms_dict(x, xd, qd, model.p_ctrl, model.gains,
                                  model.ff_mode if ff is None else ff)


def tangent(q, v):
    return v - (q @ v) * q


def numpy_law(model, x, xd, qd):
    """The module docstring's equations, evaluated independently with NumPy: (u_1, u_2)."""
    m_Q, m_r, L_r, L_c, J_r, g = model.p_ctrl
    k_x, k_v, k_qr, k_wr, k_q1, k_q2, k_w1, k_w2 = model.gains
    x_r, v_r, q, w = x[0:3], x[3:6], x[Q_R:Q_R + 3], x[W_R:W_R + 3]
    qt, qt1, qt2 = qd[0], qd[1], qd[2]
    wt, wt1 = np.cross(qt, qt1), np.cross(qt, qt2)
    F = m_r * (xd[2] + g * E3 - k_x * (x_r - xd[0]) - k_v * (v_r - xd[1]))
    e_q = np.cross(qt, q)
    e_w = w - wt + (q @ wt) * q
    alpha = -k_qr * e_q - k_wr * e_w - (q @ wt) * np.cross(w, q) + tangent(q, wt1)
    M = J_r * alpha
    j_r = J_r / L_r
    out = []
    for s, iq, iw, kq, kw in ((-1, Q_1, W_1, k_q1, k_w1), (1, Q_2, W_2, k_q2, k_w2)):
        mu_d = 0.5 * F + s * np.cross(M, q) / (2 * L_r)
        q_d = -mu_d / np.linalg.norm(mu_d)
        q_ref, w_d, wd_d = reference_rates_by_taylor(s, xd, qd, m_r, j_r, g)
        q_j, w_j = x[iq:iq + 3], x[iw:iw + 3]
        e_qj = np.cross(q_d, q_j)
        e_wj = w_j - w_d + (q_j @ w_d) * q_j
        a = F / m_r + s * L_r * (np.cross(alpha, q) + np.cross(w, np.cross(w, q)))
        mu = (q_j @ mu_d) * q_j
        u_par = mu + m_Q * L_c * (w_j @ w_j) * q_j + m_Q * (q_j @ a) * q_j
        bracket = (-kq * e_qj - kw * e_wj - (q_j @ w_d) * np.cross(w_j, q_j)
                   + tangent(q_j, wd_d))
        u_perp = m_Q * L_c * np.cross(q_j, bracket) + m_Q * tangent(q_j, a)
        out.append(u_par + u_perp)
    return out


def reference_rates_by_taylor(s, xd, qd, m_r, j_r, g, h=1e-3):
    """q_jr and its ω, ω̇ from μ_jr(t) = ½ m_r (x_d'' + g e3) + s (j_r/2) ω̃' × q̃ evaluated on
    the Taylor expansions of the rows at t ± h, ±2h (5-point stencils; independent of the
    module's closed forms)."""

    def row(rows, k, dt):  # d^k/dt^k of the expansion at dt
        return sum(rows[k + i] * dt**i / math.factorial(i) for i in range(5 - k))

    def mu_at(dt):
        q0, q2 = row(qd, 0, dt), row(qd, 2, dt)
        q0n = q0 / np.linalg.norm(q0)  # the expansion leaves the sphere at O(h^5)
        w1 = np.cross(q0n, q2)
        return 0.5 * m_r * (row(xd, 2, dt) + g * E3) + s * 0.5 * j_r * np.cross(w1, q0n)

    def qref(dt):
        mu = mu_at(dt)
        return -mu / np.linalg.norm(mu)

    st = [qref(k * h) for k in (-2, -1, 0, 1, 2)]
    q_dot = (st[0] - 8 * st[1] + 8 * st[3] - st[4]) / (12 * h)
    q_ddot = (-st[0] + 16 * st[1] - 30 * st[2] + 16 * st[3] - st[4]) / (12 * h * h)
    q0 = st[2]
    return q0, np.cross(q0, q_dot), np.cross(q0, q_ddot)


# ------------------------------------------------------------------------ identities


def test_distribution_is_the_minimum_norm_solution_of_the_wrench(setup):
    """μ_1d + μ_2d = F_d, Σ s_j L_r q_r × μ_jd = M_d exactly; the same as pinv(P) [F_d; M_d]
    (P: 6×6, rank 5); no axial force along the rod."""
    model, rng = setup
    L_r = model.p_ctrl[2]
    for _ in range(25):
        x = near_hover_state(rng, 0.4)
        xd, qd = random_reference(rng)
        t = terms(model, x, xd, qd)
        q = x[Q_R:Q_R + 3]
        F, M, mu1, mu2 = t["load.F_d"], t["load.M_d"], t["load.mu_d_1"], t["load.mu_d_2"]
        assert abs(M @ q) < 1e-12 * np.linalg.norm(M) + 1e-15  # no moment about the rod axis
        np.testing.assert_allclose(mu1 + mu2, F, rtol=1e-13, atol=1e-12)
        moment = np.cross(-L_r * q, mu1) + np.cross(L_r * q, mu2)
        np.testing.assert_allclose(moment, M, rtol=1e-12, atol=1e-12)
        assert abs((mu2 - mu1) @ q) < 1e-12 * np.linalg.norm(mu2 - mu1)
        hat = np.array([[0, -q[2], q[1]], [q[2], 0, -q[0]], [-q[1], q[0], 0]])
        P = np.block([[np.eye(3), np.eye(3)], [-L_r * hat, L_r * hat]])
        assert np.linalg.matrix_rank(P) == 5
        np.testing.assert_allclose(np.linalg.pinv(P) @ np.r_[F, M], np.r_[mu1, mu2],
                                   rtol=1e-10, atol=1e-10)


def test_rod_loop_commands_lees_s2_law(setup):
    """J_r ω̇_r = M_d: the commanded rod acceleration α_d = M_d/J_r is Lee's tracking law on S²,
    −k_qr e_qr − k_ωr e_ωr − (q_r·ω̃_r) q̇_r − hat(q_r)² ω̃_r', and F_d the load PD."""
    model, rng = setup
    for _ in range(10):
        x = near_hover_state(rng, 0.4)
        xd, qd = random_reference(rng)
        t = terms(model, x, xd, qd)
        u1, u2 = numpy_law(model, x, xd, qd)
        np.testing.assert_allclose(t["load.M_d"] / model.p_ctrl[4], t["load.alpha_d"], rtol=1e-14)
        # the full law against the NumPy evaluation (its reference rates by finite differences)
        scale = np.linalg.norm(t["C1.u"]) + np.linalg.norm(t["C2.u"])
        assert np.linalg.norm(t["C1.u"] - u1) < 1e-6 * scale
        assert np.linalg.norm(t["C2.u"] - u2) < 1e-6 * scale


def test_its_distribution_is_goodman_colombos_mu_tilde(setup):
    """With the same gains the geometric controller's μ̃_j = (S ∓ D)/2 is this minimum-norm
    distribution, q̃_j = q_jd, and S = F_d: the two designs differ in the cable loop only."""
    model, rng = setup
    for _ in range(25):
        x = near_hover_state(rng, 0.4)
        xd, qd = random_reference(rng)
        t = terms(model, x, xd, qd)
        g = geometric.control_terms_dict(x, xd, qd, model.p_ctrl, model.gains)
        np.testing.assert_allclose(t["load.F_d"], g["L0.S"], rtol=1e-13, atol=1e-12)
        for j in (1, 2):
            np.testing.assert_allclose(t[f"load.mu_d_{j}"], g[f"L0.mu_tilde_{j}"], rtol=1e-12,
                                       atol=1e-12)
            np.testing.assert_allclose(t[f"C{j}.q_d"], g[f"C.q_tilde_{j}"], rtol=1e-12,
                                       atol=1e-13)
            np.testing.assert_allclose(t[f"C{j}.e_q"], g[f"C.e_q{j}"], rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("direction", [(0.0, 1.0, 0.0), (0.6, -0.8, 0.0), (0.3, 0.4, 0.5)])
def test_hover_at_rest_commands_the_static_feedforward(setup, direction):
    """Zero errors, reference at rest: u_j = (m_Q + m_r/2) g e3, |μ_jd| = m_r g/2, cables
    vertical, no feed-forward rates (any rod direction)."""
    model, _ = setup
    m_Q, m_r, g = model.p_ctrl[0], model.p_ctrl[1], model.p_ctrl[5]
    q = np.array(direction) / np.linalg.norm(direction)
    x = np.zeros(STATE_SIZE)
    x[0:3] = [1.0, -2.0, 0.5]
    x[Q_R:Q_R + 3] = q
    x[Q_1:Q_1 + 3] = x[Q_2:Q_2 + 3] = -E3
    xd, qd = np.zeros((5, 3)), np.zeros((5, 3))
    xd[0], qd[0] = x[0:3], q
    err = np.zeros(8)
    u_1, u_2, n_1, n_2 = cooperative_control(model, x, xd, qd, err, True)
    for u, n in ((u_1, n_1), (u_2, n_2)):
        np.testing.assert_allclose(u, (m_Q + 0.5 * m_r) * g * E3, rtol=1e-15, atol=1e-14)
        assert n == pytest.approx(0.5 * m_r * g, rel=1e-15)
    assert np.all(err < 1e-14)
    t = terms(model, x, xd, qd)
    for j in (1, 2):
        assert np.array_equal(t[f"C{j}.omega_d"], np.zeros(3))
        np.testing.assert_allclose(t[f"C{j}.q_d"], -E3, atol=1e-16)


def test_cable_errors_vanish_on_the_desired_cable_state(setup):
    """q_j = q_jd and ω_j = Π_{q_jd} ω_jd give e_qj = e_ωj = 0 and μ_j = μ_jd; a tilted cable
    gives |e_qj| = sin(angle to q_jd)."""
    model, rng = setup
    for _ in range(10):
        x = near_hover_state(rng, 0.4)
        xd, qd = random_reference(rng)
        t = terms(model, x, xd, qd)
        for j, iq, iw in ((1, Q_1, W_1), (2, Q_2, W_2)):
            q_d = t[f"C{j}.q_d"]
            x[iq:iq + 3] = q_d
            x[iw:iw + 3] = tangent(q_d, t[f"C{j}.omega_d"])
        t = terms(model, x, xd, qd)
        for j in (1, 2):
            assert np.linalg.norm(t[f"C{j}.e_q"]) < 1e-15
            assert np.linalg.norm(t[f"C{j}.e_w"]) < 1e-13
            np.testing.assert_allclose(t[f"C{j}.mu"], t[f"load.mu_d_{j}"], rtol=1e-14,
                                       atol=1e-13)
        axis = np.cross(x[Q_1:Q_1 + 3], [1.0, 0.0, 0.0])
        axis /= np.linalg.norm(axis)
        angle = 0.3
        q = x[Q_1:Q_1 + 3]
        x[Q_1:Q_1 + 3] = q * np.cos(angle) + np.cross(axis, q) * np.sin(angle)
        assert np.linalg.norm(terms(model, x, xd, qd)["C1.e_q"]) == pytest.approx(np.sin(angle))


def test_plant_realises_the_commanded_wrench_when_the_cables_point_as_desired(setup):
    """On the reduced plant (§3) with q_j = q_jd and any ω_j ⊥ q_j: the tensions are |μ_jd|,
    m_r (v̇_r + g e3) = F_d, ω̇_r = α_d, and each cable obeys the designed S² loop
    ω̇_j = −k_ωj e_ωj − (q_j·ω_jd) q̇_j − hat(q_j)² ω̇_jd (e_qj = 0)."""
    model, rng = setup
    p = model.p_ctrl
    m_r, g = p[1], p[5]
    dx = np.empty(STATE_SIZE)
    for _ in range(25):
        x = near_hover_state(rng, 0.4)
        xd, qd = random_reference(rng)
        t = terms(model, x, xd, qd)
        for j, iq, iw in ((1, Q_1, W_1), (2, Q_2, W_2)):
            x[iq:iq + 3] = t[f"C{j}.q_d"]
            x[iw:iw + 3] = tangent(t[f"C{j}.q_d"], rng.normal(size=3))
        t = terms(model, x, xd, qd)
        T = reduced_rhs(x, tuple(t["C1.u"]), tuple(t["C2.u"]), p, dx)
        np.testing.assert_allclose(T, [t["C1.n"], t["C2.n"]], rtol=1e-11)
        np.testing.assert_allclose(m_r * (dx[3:6] + g * E3), t["load.F_d"], rtol=1e-11,
                                   atol=1e-10)
        np.testing.assert_allclose(dx[W_R:W_R + 3], t["load.alpha_d"], rtol=1e-10, atol=1e-10)
        for j, iq, iw, k_w in ((1, Q_1, W_1, model.gains[6]), (2, Q_2, W_2, model.gains[7])):
            q_j, w_j, w_d = x[iq:iq + 3], x[iw:iw + 3], t[f"C{j}.omega_d"]
            designed = (-k_w * t[f"C{j}.e_w"] - (q_j @ w_d) * np.cross(w_j, q_j)
                        + tangent(q_j, t[f"C{j}.omega_d_dot"]))
            np.testing.assert_allclose(dx[iw:iw + 3], designed, rtol=1e-9, atol=1e-9)


def test_reference_feedforward_is_the_rate_of_the_desired_cable_direction(setup):
    """On the reference (x_r = x_d, v_r = x_d', q_r = q̃_r, ω_r = ω̃_r) q_jd is the reference's
    cable direction, and ω_jd, ω̇_jd are its angular velocity and acceleration: central
    differences of q_jd(t) and ω_jd(t) over a sampled turning reference."""
    model, _ = setup
    ref = tl.Scenario.preset("paper").reference.model_copy(update={
        "attitude": RotatingAttitude(axis=(0.2, 0.1, 1.0), initial=(0.0, 1.0, 0.0), rate=0.4,
                                     wobble_amplitude=0.2, wobble_frequency=1.1)})
    h = 1e-4
    t0 = 1.7
    xd, qd = sample_reference(ref, np.array([t0 - h, t0, t0 + h]))
    seen = []
    for k in range(3):
        x = np.zeros(STATE_SIZE)
        x[0:3], x[3:6] = xd[k, 0], xd[k, 1]
        x[Q_R:Q_R + 3] = qd[k, 0]
        x[W_R:W_R + 3] = np.cross(qd[k, 0], qd[k, 1])
        x[Q_1:Q_1 + 3] = x[Q_2:Q_2 + 3] = -E3
        seen.append(terms(model, x, xd[k], qd[k]))
    for j in (1, 2):
        mid = seen[1]
        np.testing.assert_allclose(mid[f"C{j}.q_d"], mid[f"C{j}.q_ref"], rtol=1e-13, atol=1e-14)
        q_dot = (seen[2][f"C{j}.q_d"] - seen[0][f"C{j}.q_d"]) / (2 * h)
        np.testing.assert_allclose(np.cross(mid[f"C{j}.omega_d"], mid[f"C{j}.q_d"]), q_dot,
                                   rtol=1e-6, atol=1e-7)
        assert abs(mid[f"C{j}.omega_d"] @ mid[f"C{j}.q_d"]) < 1e-14
        w_dot = (seen[2][f"C{j}.omega_d"] - seen[0][f"C{j}.omega_d"]) / (2 * h)
        np.testing.assert_allclose(mid[f"C{j}.omega_d_dot"], w_dot, rtol=1e-5, atol=1e-6)
        assert np.linalg.norm(mid[f"C{j}.omega_d_dot"]) > 0.1  # the check is not vacuous


def test_feedforward_options_drop_their_terms(setup):
    model, rng = setup
    x = near_hover_state(rng, 0.4)
    xd, qd = random_reference(rng)
    exact = terms(model, x, xd, qd)
    no_acc = terms(model, x, xd, qd, FF_NO_CABLE_ACCELERATION)
    none = terms(model, x, xd, qd, FF_NONE)
    for j in (1, 2):
        assert np.array_equal(no_acc[f"C{j}.omega_d"], exact[f"C{j}.omega_d"])
        assert np.array_equal(no_acc[f"C{j}.omega_d_dot"], np.zeros(3))
        assert np.array_equal(none[f"C{j}.omega_d"], np.zeros(3))
        assert np.linalg.norm(exact[f"C{j}.omega_d_dot"]) > 0.0
        assert not np.allclose(none[f"C{j}.u"], exact[f"C{j}.u"])
        assert np.array_equal(none[f"C{j}.u_parallel"], exact[f"C{j}.u_parallel"])


# ------------------------------------------------------------------------ closed loop


def window_peaks(e, parts=4):
    """The largest value of each norm in each of ``parts`` equal windows: (parts, 8)."""
    n = len(e) // parts
    return np.array([e[k * n:(k + 1) * n].max(axis=0) for k in range(parts)])


@pytest.mark.parametrize("model", ["reduced", "elastic"])
def test_stabilises_hover(model):
    """From 0.4 m off and cables ~12 deg off vertical: after 20 s every norm below 0.05, |e_x|
    below 5e-3 (measured 1.6e-3 on both plants), the 15–20 s peaks below 0.47 of the 10–15 s
    ones (decay faster than 0.15 1/s; the slowest linearised pair is −0.21 ± 4.8j)."""
    r = quiet_simulate(hover(model))
    assert r.ok, r.failure_message()
    e = r.error_array
    assert e[0, 0] > 0.3 and r.tensions.min() > 1.0
    assert np.all(e[-1] < 0.05) and e[-1, 0] < 5e-3, e[-1]
    peaks = window_peaks(e)
    assert np.all(peaks[3, [0, 1, 4, 5, 6, 7]] < 0.47 * peaks[2, [0, 1, 4, 5, 6, 7]]), peaks


def closed_loop_poles(law, model):
    """Eigenvalues (1/s) of the reduced closed loop with ``law`` linearised about hover at a
    setpoint (the lqr baseline's chart, central differences)."""
    from twinlift.control.lqr import _to_chart, from_chart, tangent_basis

    rod = tangent_basis(np.array([0.0, 1.0, 0.0]))
    xd, qd = np.zeros((5, 3)), np.zeros((5, 3))
    qd[0] = rod[0]
    dx = np.empty(STATE_SIZE)

    def zdot(z):
        x = from_chart(z, np.zeros(3), rod)
        u_1, u_2, _, _ = law(model, x, xd, qd, np.zeros(8), False)
        reduced_rhs(x, u_1, u_2, model.p_ctrl, dx)
        return _to_chart(x, dx, rod)

    h = 1e-6
    A = np.column_stack([(zdot(h * e) - zdot(-h * e)) / (2 * h) for e in np.eye(18)])
    return np.linalg.eigvals(A)


def test_linearised_hover_is_stable_with_a_lightly_damped_cascade_pair():
    """About hover (paper parameters and gains) the geometric loop has exactly its design
    poles, double roots of s² + k_v s + k_x (3 axes: −3), s² + k_ωr s + k_qr (2: −√2) and
    s² + k_ωj s + k_qj (2 per cable: −6); the cooperative one, with the same gains, has a pair
    −0.21 ± 4.8j twice (once per horizontal axis): the cable loops lag the moving q_jd that the
    reference feed-forward does not see (docs/compare.md)."""
    model = compile_scenario(tl.Scenario.preset("paper").replace(
        {"controller.kind": "cooperative"}), warn=False).model
    geo = np.sort(closed_loop_poles(geometric.geometric_control, model).real)
    want = np.sort([-6.0] * 8 + [-3.0] * 6 + [-np.sqrt(2.0)] * 4)
    np.testing.assert_allclose(geo, want, atol=1e-4)
    poles = closed_loop_poles(cooperative_control, model)
    assert np.all(poles.real < 0.0)
    slow = poles[np.argsort(poles.real)[-4:]]
    np.testing.assert_allclose(slow.real, -0.21, atol=0.01)
    np.testing.assert_allclose(np.abs(slow.imag), 4.8, atol=0.05)


def test_tracks_the_papers_trajectory():
    """The paper's run (§8, explicit Euler, 20 s): final |e_x| < 1e-2 m, rod attitude
    converged, cables within 0.1 rad/s of the geometric design's exact rates, taut throughout;
    still decaying (the last 5 s below the 10–15 s window)."""
    r = quiet_simulate(tl.Scenario.preset("paper").replace({"controller.kind": "cooperative"}))
    assert r.ok, r.failure_message()
    e = r.error_array
    final = e[-1]
    assert final[0] < 1e-2 and final[1] < 3e-2
    assert final[2] < 1e-7 and final[3] < 1e-7
    assert np.all(final[4:] < 0.15)
    assert r.tensions.min() > 1.0
    peaks = window_peaks(e)
    assert np.all(peaks[3, [0, 1, 4, 5]] < 0.6 * peaks[2, [0, 1, 4, 5]]), peaks


def test_starting_on_the_reference_stays_on_it():
    """The reference feed-forward is exact along the reference: started on it (rod on x_d, q̃_r;
    cables at q_jr with ω_jd), the rk4 run stays within 1e-6 of it for 2 s; without the
    cable feed-forward (``none``) the same start leaves it by more than 1e-2."""
    paper = tl.Scenario.preset("paper")
    xd, qd = sample_reference(paper.reference, np.zeros(1))
    sc0 = paper.replace({"controller.kind": "cooperative"})
    model = compile_scenario(sc0, warn=False).model
    x = np.zeros(STATE_SIZE)
    x[0:3], x[3:6], x[Q_R:Q_R + 3] = xd[0, 0], xd[0, 1], qd[0, 0]
    x[Q_1:Q_1 + 3] = x[Q_2:Q_2 + 3] = -E3
    t = terms(model, x, xd[0], qd[0])
    initial = {"x_r": xd[0, 0].tolist(), "v_r": xd[0, 1].tolist(), "q_r": qd[0, 0].tolist(),
               "omega_r": [0.0, 0.0, 0.0],
               "q_1": t["C1.q_d"].tolist(), "omega_1": t["C1.omega_d"].tolist(),
               "q_2": t["C2.q_d"].tolist(), "omega_2": t["C2.omega_d"].tolist()}
    base = sc0.replace({"initial": initial, "solver.integrator": "rk4", "solver.duration": 2.0})
    on = quiet_simulate(base)
    assert on.ok and on.error_array.max() < 1e-6, on.error_array.max(axis=0)
    off = quiet_simulate(base.replace({"controller.feedforward": "none"}))
    assert off.error_array.max() > 1e-2


def test_batch_and_controller_run_the_law():
    """simulate_batch (elastic plant, one thread per row) gives simulate's final errors, and
    tl.Controller commands exactly the compiled law."""
    sc = hover("elastic", duration=1.0)
    x0 = np.tile(sc.initial.to_array(), (2, 1))
    x0[1, 0] += 0.1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = tl.simulate_batch(sc, initial_states=x0, progress=False)
    for i in range(2):
        one = quiet_simulate(sc.replace({"initial.x_r": x0[i, 0:3].tolist()}))
        assert table["final.e_x"].iloc[i] == pytest.approx(one.error_array[-1, 0], rel=1e-9)
    paper = tl.Scenario.preset("paper").replace({"controller.kind": "cooperative"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = tl.Controller.from_scenario(paper)
    model = compile_scenario(paper, warn=False).model
    rng = np.random.default_rng(5)
    x = near_hover_state(rng, 0.4)
    xd, qd = random_reference(rng)
    command = ctrl.evaluate(0.3, x, reference=np.stack([xd, qd]))
    u_1, u_2, n_1, n_2 = cooperative_control(model, x, xd, qd, np.zeros(8), False)
    np.testing.assert_array_equal(command.u, np.array([u_1, u_2]))
    np.testing.assert_array_equal(command.cable_force, [n_1, n_2])
