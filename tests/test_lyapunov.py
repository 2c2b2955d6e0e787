"""The Lyapunov certificate of ``docs/equations.md`` §7 (``twinlift.analysis.lyapunov``).

What is shown, and how each check could fail:

* the closed-form eigenvalues of the 2×2 blocks of W equal ``eigvalsh`` (the corrected square
  of E20; the paper's printed formula is shown to be wrong);
* ``½ zᵀ P_lower z ≤ V ≤ ½ zᵀ P_upper z`` at every recorded step of the paper's run and of a run
  with searched gains; the same check rejects a wrong ``P_upper`` (``k`` for ``2k/(2 − ψ)``);
* the inequality chain ``V̇ ≤ −zᵀ W z`` at random states of random closed loops with the
  constants evaluated at the state (W and the paper's block form), with ``V̇`` a central
  difference along the closed-loop vector field; a W without the cable coupling is violated;
* its ingredients: ``|Y| ≤ β(C + …)(|e_q1| + |e_q2|)`` with C including gravity (E17; without
  it the bound fails) and ``ė_q·e_ω = (q̃·q)|e_ω|² + (ω̃ × e_q)·e_ω`` (E15; the paper's factor 2
  fails); the a-priori bound of ``sup|ω̃_j|`` over a domain holds at random states in it;
* along rk4 trajectories (continuous control: the closed loop is exact), the central difference
  of the recorded V satisfies ``V̇ ≤ −zᵀ W z`` with the constants measured along the run; for
  searched gains started inside their certified level, the run stays in the certified domain,
  ``V(t) ≤ V(0) e^{−rate t}`` and it converges;
* W and the paper's block W differ exactly in the four documented kinds of entries.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

import twinlift as tl
from conftest import (
    closed_loop_rhs,
    paper_run,
    random_gains,
    random_params,
    random_reference,
    random_state,
    sample,
)
from twinlift import layout as L
from twinlift.analysis import lyapunov as ly
from twinlift.analysis.certify import initial_lyapunov, shrink_initial_errors
from twinlift.reference import sample_reference

pytestmark = pytest.mark.filterwarnings("ignore::twinlift.InitialStateProjectedWarning")

EX, EV, EQR, EWR, EQ1, EW1, EQ2, EW2 = range(8)


def random_free(rng, g):
    s = rng.uniform(0.05, 0.95, size=4)
    return ly.FreeConstants(*(s * np.sqrt([g["k_x"], g["k_qr"], g["k_q1"], g["k_q2"]])))


def random_constants(rng, params):
    psi = rng.uniform(0.0, 0.3, size=3)
    dom = ly.Domain(*psi, *rng.uniform(0.0, 1.0, size=3))
    ref = ly.ReferenceBounds(A_bar=rng.uniform(9.0, 12.0), A_min=9.0, jerk_bar=1.0,
                             Omega_r=rng.uniform(0, 1), Omega_r_dot=rng.uniform(0, 1),
                             Omega_r_ddot=1.0)
    return ly.make_constants(params, dom, ref, rng.uniform(0, 5), rng.uniform(0, 5)), dom


def vdot_and_state_terms(x, t, reference, params, gains, free, h=1e-5):
    """``V̇`` by a central difference along the closed-loop vector field, and the terms at x."""
    f = closed_loop_rhs(reference, params, gains)
    xdot = f(t, x)

    def V_at(xx, tt):
        xd, qd = sample_reference(reference, np.array([tt]))
        terms = ly.trajectory_terms_from_states(xx[None], xd, qd, params, gains)
        return ly.lyapunov_function(terms, gains, free)["V"][0], terms, xd, qd

    v_plus = V_at(x + h * xdot, t + h)[0]
    v_minus = V_at(x - h * xdot, t - h)[0]
    _, terms, xd, qd = V_at(x, t)
    return (v_plus - v_minus) / (2 * h), terms, xd, qd


def pointwise_constants(terms, xd, qd, params):
    """The constants of §7 evaluated at one state: α_j = |e_qj|, Ω̄_j = |ω̃_j|, Ā = |x_d''+ge3|…"""
    z = terms.z[0]
    ref = ly.ReferenceBounds.from_samples(xd, qd, params[L.P_G])
    psi = np.minimum(terms.psi[0], 0.999999)
    dom = ly.Domain(*psi, z[EX], z[EV], z[EWR], z[EW1], z[EW2])
    return ly.make_constants(params, dom, ref, *terms.cable_rate[0]), dom


# ----------------------------------------------------------------------------------------------
# closed forms
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(20))
def test_block_eigenvalues_match_closed_forms(seed):
    rng = np.random.default_rng(seed)
    params = random_params(rng)
    g = ly.gains_dict(random_gains(rng))
    free = random_free(rng, g)
    const, _ = random_constants(rng, params)
    W = ly.W_matrix(g, free, const)
    for eq, ew, k_q, k_w, c_q, C_q in ((EQ1, EW1, g["k_q1"], g["k_w1"], free.c_q1, const.C_q1),
                                       (EQ2, EW2, g["k_q2"], g["k_w2"], free.c_q2, const.C_q2)):
        block = W[np.ix_([eq, ew], [eq, ew])]
        exact = np.linalg.eigvalsh(block)[0]
        assert ly.cable_block_lambda_min(k_q, k_w, c_q, C_q) == pytest.approx(exact, abs=1e-10)
    for lo, closed in ((EQR, ly.rod_attitude_block_lambda_min(g, free.c_qr, const)),
                       (EX, ly.rod_position_block_lambda_min(g, free.c_x, const))):
        block = W[lo:lo + 2, lo:lo + 2]
        assert closed == pytest.approx(np.linalg.eigvalsh(block)[0], abs=1e-10)
    a, b, d = rng.normal(size=3)
    np.testing.assert_allclose(ly.symmetric_2x2_eigenvalues(a, b, d),
                               np.linalg.eigvalsh([[a, b], [b, d]]), atol=1e-12)


def test_paper_printed_cable_eigenvalue_lacks_the_square_E20():
    """E20: with the paper's gains (k_q = 36, k_ω = 12) the printed formula is off by O(1)."""
    k_q, k_w, c, C = 36.0, 12.0, 1.0, 3.5
    off = -0.5 * c * (k_w + C)
    exact = np.linalg.eigvalsh([[c * k_q, off], [off, k_w - c]])[0]
    assert ly.cable_block_lambda_min(k_q, k_w, c, C) == pytest.approx(exact, abs=1e-12)
    printed = ly.paper_cable_block_lambda_min(k_q, k_w, c, C)
    assert abs(printed - exact) > 1.0


# ----------------------------------------------------------------------------------------------
# W against the paper's block form
# ----------------------------------------------------------------------------------------------


def test_W_structure_and_paper_W_differ_only_where_documented():
    rng = np.random.default_rng(7)
    params = random_params(rng)
    g = ly.gains_dict(random_gains(rng))
    free = random_free(rng, g)
    const, dom = random_constants(rng, params)
    W = ly.W_matrix(g, free, const)
    P = ly.paper_W(g, free, const)
    for M in (W, P):
        np.testing.assert_array_equal(M, M.T)
        # no cable–cable coupling and no e_ωj column outside the cable's own block
        for eq, ew in ((EQ1, EW1), (EQ2, EW2)):
            others = [i for i in range(8) if i not in (eq, ew)]
            assert np.all(M[ew, others] == 0.0)
        assert M[EQ1, EQ2] == 0.0 and M[EQ1, EW2] == 0.0
    diff = np.triu(W - P)
    changed = {(EX, EV), (EQR, EWR), (EV, EQ1), (EV, EQ2), (EWR, EQ1), (EWR, EQ2)}
    for i, j in zip(*np.nonzero(diff), strict=True):
        assert (i, j) in changed
    ab = const.alpha * const.beta
    # the moved cross terms: ab k_x |e_x||e_v| → β k_x ē_x |e_v||e_qj|, ab k_qr → β k_qr α_r
    assert W[EX, EV] - P[EX, EV] == pytest.approx(-0.5 * ab * g["k_x"])
    assert W[EQR, EWR] - P[EQR, EWR] == pytest.approx(-0.5 * ab * g["k_qr"])
    assert P[EV, EQ1] - W[EV, EQ1] == pytest.approx(-0.5 * const.beta * g["k_x"] * dom.e_x)
    assert P[EWR, EQ2] - W[EWR, EQ2] == pytest.approx(-0.5 * const.beta * g["k_qr"]
                                                      * const.alpha_r)
    # with nothing to move, the two forms coincide
    zero = dataclasses.replace(const, alpha_1=0.0, alpha_2=0.0, alpha_r=0.0, e_x_bar=0.0)
    np.testing.assert_array_equal(ly.W_matrix(g, free, zero), ly.paper_W(g, free, zero))


# ----------------------------------------------------------------------------------------------
# V̇ ≤ −zᵀWz at random states, and its ingredients
# ----------------------------------------------------------------------------------------------


def _random_case(seed):
    rng = np.random.default_rng(1000 + seed)
    params = random_params(rng)
    gains = random_gains(rng)
    reference = random_reference(rng)
    t = float(rng.uniform(0.0, 5.0))
    xd, qd = sample(reference, t)
    x = random_state(rng, x_near=xd[0], q_near=qd[0])
    return rng, params, gains, reference, t, x


def test_lyapunov_derivative_bound_at_random_states():
    """``V̇ ≤ −zᵀWz`` (and with the paper's block W) with the constants at the state, at 120
    random states of random closed loops (time-varying q̃_r, free J_r, L_r ≠ L_c). A W without
    the cable coupling (β = 0) is violated at some of them: the check has teeth."""
    worst = {"W": -np.inf, "paper": -np.inf, "uncoupled": -np.inf}
    for seed in range(120):
        rng, params, gains, reference, t, x = _random_case(seed)
        g = ly.gains_dict(gains)
        free = random_free(rng, g)
        vdot, terms, xd, qd = vdot_and_state_terms(x, t, reference, params, gains, free)
        const, _ = pointwise_constants(terms, xd, qd, params)
        z = terms.z[0]
        for name, W in (("W", ly.W_matrix(g, free, const)), ("paper", ly.paper_W(g, free, const)),
                        ("uncoupled", ly.W_matrix(g, free, dataclasses.replace(const, beta=0.0)))):
            q = float(z @ W @ z)
            worst[name] = max(worst[name], (vdot + q) / max(1.0, abs(q)))
    # FD error of V̇ with h = 1e-5 is ~1e-9 relative; the bound must hold with that margin
    assert worst["W"] < 1e-7
    assert worst["paper"] < 1e-7
    assert worst["uncoupled"] > 1e-2


def test_force_deviation_bound_needs_gravity_E17():
    """``|Y| = |Σ_j (μ_j − μ̃_j)| ≤ β[C + m_r(k_v|e_v| + k_x|e_x|) + j_r((k_ωr + Ω̄_r)|e_ωr|
    + k_qr|e_qr|)](|e_q1| + |e_q2|)`` with ``C = m_r|x_d'' + g e3| + j_r(|ω̃_r'| + |ω̃_r|²)``;
    the paper's C (no gravity) fails."""
    from conftest import controls

    ratio_ok, ratio_paper = 0.0, 0.0
    for seed in range(60):
        rng, params, gains, reference, t, x = _random_case(seed)
        terms = controls(x, reference, t, params, gains)
        l0 = terms.L0
        Y = (np.array(l0.mu_1) - np.array(l0.mu_tilde_1)) + (np.array(l0.mu_2)
                                                             - np.array(l0.mu_tilde_2))
        xd, qd = sample(reference, t)
        m_r = params[L.P_M_R]
        j_r = params[L.P_J_R] / params[L.P_L_R]
        w = np.linalg.norm(np.cross(qd[0], qd[1]))
        w1 = np.linalg.norm(np.cross(qd[0], qd[2]))
        g = ly.gains_dict(gains)
        e = {k: np.linalg.norm(getattr(l0, k)) for k in ("e_x", "e_v", "e_qr", "e_wr")}
        sum_eq = np.linalg.norm(terms.C1.e_q) + np.linalg.norm(terms.C2.e_q)
        rest = m_r * (g["k_v"] * e["e_v"] + g["k_x"] * e["e_x"]) + j_r * (
            (g["k_wr"] + w) * e["e_wr"] + g["k_qr"] * e["e_qr"])
        C = m_r * np.linalg.norm(xd[2] + [0, 0, params[L.P_G]]) + j_r * (w1 + w**2)
        C_paper = m_r * np.linalg.norm(xd[2]) + j_r * w1
        ratio_ok = max(ratio_ok, np.linalg.norm(Y) / (ly.BETA * (C + rest) * sum_eq))
        ratio_paper = max(ratio_paper, np.linalg.norm(Y) / (ly.BETA * (C_paper + rest) * sum_eq))
    assert ratio_ok <= 1.0
    assert ratio_paper > 1.0


def test_eq_dot_ew_identity_E15():
    """``ė_qj·e_ωj = (q̃_j·q_j)|e_ωj|² + (ω̃_j × e_qj)·e_ωj`` along the closed-loop flow (central
    differences of e_qj); the paper's ``2(ω̃_j × e_qj)·e_ωj`` is off."""
    from conftest import controls

    worst, worst_paper = 0.0, 0.0
    for seed in range(10):
        rng, params, gains, reference, t, x = _random_case(seed)
        f = closed_loop_rhs(reference, params, gains)
        xdot = f(t, x)
        h = 1e-6
        plus = controls(x + h * xdot, reference, t + h, params, gains)
        minus = controls(x - h * xdot, reference, t - h, params, gains)
        here = controls(x, reference, t, params, gains)
        iq = (L.Q_1, L.Q_2)
        for j, (cp, cm, c0) in enumerate(((plus.C1, minus.C1, here.C1),
                                          (plus.C2, minus.C2, here.C2))):
            eq_dot = (np.array(cp.e_q) - np.array(cm.e_q)) / (2 * h)
            ew = np.array(c0.e_w)
            lhs = eq_dot @ ew
            q_j = x[iq[j]:iq[j] + 3]
            cross_term = np.cross(c0.omega_tilde, c0.e_q) @ ew
            rhs = (np.array(c0.q_tilde) @ q_j) * (ew @ ew) + cross_term
            scale = 1.0 + abs(lhs)
            worst = max(worst, abs(lhs - rhs) / scale)
            worst_paper = max(worst_paper, abs(lhs - rhs - cross_term) / scale)
    assert worst < 1e-6
    assert worst_paper > 1e-2


def test_cable_rate_bound_holds_in_the_domain():
    """The a-priori bound of ``sup_D |ω̃_j|`` is above ``|ω̃_j|`` at states sampled in D."""
    sc = tl.Scenario.preset("paper")
    params = sc.params.to_array()
    gains = sc.gains.to_array()
    t = np.linspace(0.0, 20.0, 201)
    ref = ly.ReferenceBounds.from_reference(sc.reference, t, 9.81)
    dom = ly.Domain(0.01, 0.02, 0.02, 0.2, 0.3, 0.1)  # ω̃_j does not depend on ω_j
    bound = ly.cable_rate_bound(params, gains, dom, ref)
    assert math.isfinite(bound.omega_bar_j) and bound.n_min > 0
    rng = np.random.default_rng(3)
    xd_all, qd_all = sample_reference(sc.reference, t)
    seen = []
    for k in rng.integers(0, t.size, size=300):
        xd, qd = xd_all[k], qd_all[k]
        x = np.empty(L.STATE_SIZE)
        x[L.X_R:L.X_R + 3] = xd[0] + dom.e_x * rng.uniform() * _unit(rng.normal(size=3))
        x[L.V_R:L.V_R + 3] = xd[1] + dom.e_v * rng.uniform() * _unit(rng.normal(size=3))
        q_r = _turn(rng, qd[0], dom.psi_r)
        x[L.Q_R:L.Q_R + 3] = q_r
        e_w = _tangent(rng, q_r, dom.e_wr * rng.uniform())
        x[L.W_R:L.W_R + 3] = e_w  # ω̃_r = 0 for the paper's constant q̃_r
        # cable directions within ψ_j of q̃_j (which depends on the rod state only)
        x[L.Q_1:L.Q_1 + 3] = x[L.Q_2:L.Q_2 + 3] = (0.0, 0.0, -1.0)
        x[L.W_1:L.W_1 + 3] = x[L.W_2:L.W_2 + 3] = 0.0
        terms = ly.trajectory_terms_from_states(x[None], xd[None], qd[None], params, gains)
        for iq, j in ((L.Q_1, 0), (L.Q_2, 1)):
            q_t = _unit(_q_tilde(x, xd, qd, params, gains, j))
            x[iq:iq + 3] = _turn(rng, q_t, dom.psi_1)
        terms = ly.trajectory_terms_from_states(x[None], xd[None], qd[None], params, gains)
        assert dom.contains(terms.z, terms.psi, rtol=1e-9)[0]
        seen.append(terms.cable_rate.max())
    assert max(seen) <= bound.omega_bar_j
    assert min(terms.cable_force[0]) >= bound.n_min


def _unit(v):
    return v / np.linalg.norm(v)


def _tangent(rng, q, size):
    w = rng.normal(size=3)
    w -= (w @ q) * q
    return size * _unit(w)


def _turn(rng, q, psi):
    """A unit vector with Ψ = 1 − q·out uniformly in [0, psi]."""
    angle = math.acos(1.0 - rng.uniform(0.0, psi))
    axis = _tangent(rng, q, 1.0)
    return math.cos(angle) * q + math.sin(angle) * np.cross(axis, q)


def _q_tilde(x, xd, qd, params, gains, j):
    from twinlift.control.geometric import control_terms

    t = control_terms(np.ascontiguousarray(x), xd, qd, params, gains, L.FF_EXACT)
    return np.array((t.C1, t.C2)[j].q_tilde)


# ----------------------------------------------------------------------------------------------
# along simulated runs
# ----------------------------------------------------------------------------------------------


def fd_derivative_and_tolerance(V, h):
    """Central difference of V at the interior samples and a tolerance for its error.

    The truncation error of the central difference is ``h²/6 V'''(ξ)``; V''' is estimated from
    the third differences of the record (maximum over ±2 samples, ×2 for safety). Round-off in
    V (|ΔV| ≲ 1e-15 max V; Ψ is computed as ½|q̃ − q|² without cancellation) adds
    ``1e-15 max V / h``. The RK4 global error is O(h⁴) and smooth in t, so it differentiates to
    O(h⁴) too (negligible at h = 2e-3).
    """
    Vd = (V[2:] - V[:-2]) / (2 * h)
    d3 = np.zeros_like(V)
    d3[2:-2] = (V[4:] - 2 * V[3:-1] + 2 * V[1:-3] - V[:-4]) / (2 * h**3)
    d3m = np.max([np.abs(np.roll(d3, k)) for k in (-2, -1, 0, 1, 2)], axis=0)[1:-1]
    return Vd, 2.0 * h**2 / 6.0 * d3m + 1e-15 * np.abs(V).max() / h


def test_P_bounds_along_the_paper_run():
    run = paper_run("paper")
    terms = ly.trajectory_terms(run)
    np.testing.assert_allclose(terms.z, run.error_array, rtol=0, atol=1e-12)
    dom = terms.visited_domain()
    g = run.scenario.gains
    const = terms.measured_constants(run.scenario.params.to_array())
    best = ly.optimise_free_constants(g, const, restarts=1).free
    rng = np.random.default_rng(0)
    for free in [best] + [random_free(rng, ly.gains_dict(g)) for _ in range(3)]:
        V = ly.lyapunov_function(terms, g, free)["V"]
        lower = 0.5 * ly.quadratic_form(ly.P_lower(g, free), terms.z)
        upper = 0.5 * ly.quadratic_form(ly.P_upper(g, free, dom), terms.z)
        assert np.all(V - lower >= -1e-12 * np.maximum(1.0, V))
        assert np.all(upper - V >= -1e-12 * np.maximum(1.0, V))
    # the same check rejects a P_upper with k_qi in place of 2k_qi/(2 − ψ_i)
    V = ly.lyapunov_function(terms, g, best)["V"]
    wrong = ly.P_upper(g, best, ly.Domain(0.0, 0.0, 0.0, dom.e_x, dom.e_v, dom.e_wr))
    assert np.any(0.5 * ly.quadratic_form(wrong, terms.z) - V < -1e-6)


def test_V_dot_bound_along_an_rk4_paper_run():
    """Central differences of the recorded V (continuous control, rk4) satisfy V̇ ≤ −zᵀWz with
    the constants measured along the run (W and the paper's block form), although the paper's
    gains are not certified there (λ_W < 0): the inequality chain holds regardless."""
    run = paper_run("paper", integrator="rk4", duration=6.0)
    terms = ly.trajectory_terms(run)
    g = run.scenario.gains
    const = terms.measured_constants(run.scenario.params.to_array())
    h = run.scenario.solver.dt
    for free in (ly.optimise_free_constants(g, const, restarts=1).free,
                 ly.FreeConstants.fraction_of_sqrt_k(g, 0.3)):
        V = ly.lyapunov_function(terms, g, free)["V"]
        Vd, tol = fd_derivative_and_tolerance(V, h)
        for W in (ly.W_matrix(g, free, const), ly.paper_W(g, free, const)):
            assert np.linalg.eigvalsh(W)[0] < 0.0  # not a certificate here
            bound = -ly.quadratic_form(W, terms.z)[1:-1]
            assert np.all(Vd <= bound + tol)


# ----------------------------------------------------------------------------------------------
# searched gains: certified by the same code, and their run obeys the certificate
# ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def searched():
    """Gains searched for 0.2 × the domain the paper's run visits, and an rk4 run of them from
    the paper's initial errors shrunk until V(0) is below half the certified level."""
    base = tl.Scenario.preset("paper")
    terms = ly.trajectory_terms(paper_run("paper"))
    domain = terms.visited_domain().scaled(0.2)
    params = base.params.to_array()
    found = ly.search_gains(params, domain, terms.reference, base.gains, maxiter=1500)
    cert = found.certificate
    scenario = base.replace({"gains": found.gains, "solver.integrator": "rk4",
                             "solver.duration": 10.0})
    sigma, start = 1.0, scenario
    V0 = initial_lyapunov(start, found.gains, cert.free)
    while V0 >= 0.5 * cert.level:
        sigma *= 0.5
        start = shrink_initial_errors(scenario, sigma)
        V0 = initial_lyapunov(start, found.gains, cert.free)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        run = tl.simulate(start)
    return found, cert, run, sigma, terms.reference


def test_searched_gains_are_certified_by_the_same_code(searched):
    found, cert, run, _, ref = searched
    assert cert.certified and cert.lambda_W > 0.0
    # re-evaluated from scratch: same verdict, same numbers
    params = run.scenario.params.to_array()
    const = ly.domain_constants(params, found.gains, cert.domain, ref)
    again = ly.evaluate_certificate(found.gains, found.free, cert.domain, const)
    assert again.certified
    assert again.lambda_W == pytest.approx(cert.lambda_W, rel=1e-12)
    assert found.objective == pytest.approx(cert.rate_z, rel=1e-9)


def test_searched_run_stays_in_domain_decays_at_rate_and_converges(searched):
    found, cert, run, sigma, _ = searched
    assert run.ok and 0.0 < sigma < 1.0
    terms = ly.trajectory_terms(run)
    assert np.all(cert.domain.contains(terms.z, terms.psi))
    V = ly.lyapunov_function(terms, found.gains, cert.free)["V"]
    h = run.scenario.solver.dt
    assert V[0] < cert.level
    # V̇ ≤ −zᵀWz with the a-priori constants of the certified domain
    Vd, tol = fd_derivative_and_tolerance(V, h)
    assert np.all(Vd <= -ly.quadratic_form(cert.W, terms.z)[1:-1] + tol)
    # V(t) ≤ V(0) exp(−rate t), sample to sample (so on every interval)
    log_env = np.log(V) + cert.rate_V * run.t
    assert np.all(np.diff(log_env) <= 1e-9)
    z = np.linalg.norm(terms.z, axis=1)
    assert np.all(z <= cert.transient_bound(z[0], run.t) * (1 + 1e-9))
    assert z[-1] < 1e-3 * z[0]
    # P bounds along this run too
    lower = 0.5 * ly.quadratic_form(cert.P_lower, terms.z)
    upper = 0.5 * ly.quadratic_form(cert.P_upper, terms.z)
    assert np.all(V - lower >= -1e-12) and np.all(upper - V >= -1e-12)


def test_largest_scale_is_monotone_and_bracketed():
    """The scale search returns a certified scale and an uncertified one just above it."""
    terms = ly.trajectory_terms(paper_run("paper"))
    sc = tl.Scenario.preset("paper")
    params = sc.params.to_array()
    template = terms.visited_domain()
    found = ly.largest_certifiable_scale(params, template, terms.reference, sc.gains, tol=0.05)
    lo, hi = found.bracket
    assert 0.0 < lo == found.scale < hi <= 1.0 and hi / lo <= 1.05 + 1e-12
    assert found.certificate.certified
    above = template.scaled(hi)
    const = ly.domain_constants(params, sc.gains, above, terms.reference)
    best = ly.optimise_free_constants(sc.gains, const)
    assert best.lambda_W <= 0.0


# ----------------------------------------------------------------------------------------------
# Theorem 6.1 arithmetic
# ----------------------------------------------------------------------------------------------


def test_ultimate_bound_formulas(searched):
    _, cert, run, _, _ = searched
    params = run.scenario.params.to_array()
    ub = ly.ultimate_bound(cert, params, 0.1, 0.05, 0.2, 0.3)
    e2 = float(ub.E @ ub.E)
    lam = cert.lambda_W
    assert ub.epsilon_Y == pytest.approx(lam / 2)
    assert ub.d_1 == pytest.approx(cert.lambda_P_upper_max * e2 / (2 * lam**2))
    assert ub.z_limsup == pytest.approx(math.sqrt(e2) / lam * cert.transient_gain)
    assert ub.paper_d_1 == pytest.approx(2 * ub.d_1)
    # the optimal ε_Y is optimal
    for eps in (0.1 * lam, 0.3 * lam, 0.7 * lam):
        assert ly.ultimate_bound(cert, params, 0.1, 0.05, 0.2, 0.3, epsilon_Y=eps).d_1 > ub.d_1
    m_r, j_r = params[L.P_M_R], params[L.P_J_R] / params[L.P_L_R]
    mL = params[L.P_M_Q] * params[L.P_L_C]
    f = cert.free
    np.testing.assert_allclose(ub.E, [f.c_x * 0.1 / m_r, 0.1 / m_r, f.c_qr * 0.05 / j_r,
                                      0.05 / j_r, f.c_q1 * 0.2 / mL, 0.2 / mL, f.c_q2 * 0.3 / mL,
                                      0.3 / mL])
