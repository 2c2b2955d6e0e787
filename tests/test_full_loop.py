"""The full closed loop (the full plant of ``twinlift.engine.plants``): elastic cables, slack,
the attitude layer.

The kernel-level invariants of the elastic plant (energy along RK4 runs, momenta, the unilateral
spring) are in ``test_vectors_elastic_attitude.py``; here:

* static equilibrium of the whole loop: hanging in hover, each cable is stretched by exactly
  ``T/k`` with ``T = m_r g/2`` and stays so over a 20 s run;
* the elastic model against an independent formulation, the implicit minimal-coordinate form
  of ``docs/equations.md`` §2.1, solved with NumPy at random states;
* the power balance ``dE/dt = −c Σ l̇_j² + Σ (applied force)·v_Qj + Σ M_j·Ω_j (+ disturbance
  power)`` as an exact identity of ``engine.plants.plant_rhs`` at random states (no integration),
  for both plants and with the attitude layer;
* tension-only cables: a drop test with slack events and no pushing cable; bit-identical results
  with the bilateral model when the cables stay taut;
* the attitude layer: ``RᵀR = I``, ``det R = 1`` over the whole ``paper-full`` run, tracking, and
  ``desired_rates = "zero"`` much worse;
* the reduced model with the attitude layer and the elastic model without it on the paper
  scenario; ``twinlift run --preset paper-full`` from the command line.

Tolerances quote the measured values they were set from.
"""

from __future__ import annotations

import functools
import json
import warnings

import numpy as np
import pytest

import twinlift as tl
from conftest import random_params, random_state
from twinlift.cli import main
from twinlift.engine.plants import plant_rhs
from twinlift.engine.structs import Model
from twinlift.layout import (
    E_Q_R,
    E_V_Q1,
    E_V_Q2,
    E_V_R,
    E_W_R,
    E_X_Q1,
    E_X_Q2,
    F_OMEGA_1,
    F_R_1,
    FULL_SIZE,
    MODEL_ELASTIC,
    MODEL_REDUCED,
    P_G,
    P_J_R,
    P_L_C,
    P_L_R,
    P_M_Q,
    P_M_R,
    Q_1,
    Q_2,
    Q_R,
    STATE_SIZE,
    V_R,
    VEH_SIZE,
    W_1,
    W_2,
    W_R,
    X_R,
)
from twinlift.models.elastic import cable_quantities, elastic_rhs, elastic_state_from_reduced

E3 = np.array([0.0, 0.0, 1.0])
SEEDS = range(12)


def _simulate(scenario, **overrides):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        return tl.simulate(scenario, **overrides)


@functools.cache
def _paper_full(desired_rates="backward"):
    return _simulate(tl.Scenario.preset("paper-full").replace(
        {"attitude.desired_rates": desired_rates}))


def _hover_scenario(centre=(0.3, -0.2, 1.0), **changes):
    """Hanging in hover: setpoint at the rod centre, rod level along q̃_r, cables vertical."""
    return tl.Scenario.preset("paper-physical").replace({
        "model": "elastic",
        "initial": {"x_r": centre, "q_r": (0.0, 1.0, 0.0), "q_1": (0.0, 0.0, -1.0),
                    "q_2": (0.0, 0.0, -1.0)},
        "reference.position": {"kind": "setpoint", "position": centre},
        "reference.attitude": {"kind": "constant", "direction": (0.0, 1.0, 0.0)},
        "cable.start": "static", "solver.dt": 1e-3, "solver.duration": 20.0, **changes})


def _random_elastic(rng):
    """Random parameters, a random elastic state (cables 0.85–1.15 L_c, any rate), k and c."""
    params = random_params(rng)
    x_red = random_state(rng)
    L_c = params[P_L_C]
    lengths = L_c * rng.uniform(0.85, 1.15, size=2)
    rates = rng.normal(scale=0.5, size=2)
    x = elastic_state_from_reduced(x_red, lengths, rates, params)
    k = float(rng.uniform(50.0, 5000.0))
    c = float(rng.uniform(0.5, 50.0))
    return params, x, k, c


# ---------------------------------------------------------------------------------------------
# static equilibrium
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("cable", [{"kbar": 4.0, "eps": 0.03},
                                   {"stiffness": 500.0, "damping": 3.0}], ids=["eps-form", "k-c"])
@pytest.mark.parametrize("integrator", ["rk4", "euler"])
@pytest.mark.parametrize("attitude", [False, True], ids=["no-attitude", "attitude"])
def test_hanging_in_hover_stretches_each_cable_by_T_over_k(cable, integrator, attitude):
    """20 s (20 000 steps): stretch = m_r g/(2k) at every sample. Measured worst relative
    deviation 1.5e-13 (eps-form, k = 4444 N/m) and 1.3e-14 (k = 500 N/m); tension within 3.8e-13
    N of m_r g/2; the rod and all error norms stay at round-off (2.4e-15)."""
    sc = _hover_scenario(cable=cable, **{"solver.integrator": integrator,
                                         "attitude.enabled": attitude})
    res = _simulate(sc)
    assert res.ok and res.t[-1] == pytest.approx(20.0)
    k, _ = sc.cable.stiffness_and_damping(sc.params.m_Q)
    T = sc.params.m_r * sc.params.g / 2.0
    stretch = res.cables[:, :, 0] - sc.params.L_c
    assert np.abs(stretch - T / k).max() < 2e-12 * (T / k)
    assert np.abs(res.cables[:, :, 1]).max() < 1e-12
    assert np.abs(res.tensions - T).max() < 5e-12 * T
    assert np.abs(res.state[:, X_R:X_R + 3] - np.array(sc.initial.x_r)).max() < 1e-12
    assert res.error_array.max() < 1e-12
    # the quadrotors hover at x_r ± L_r q_r + (L_c + T/k) e3
    quad = res.quad_positions[-1]
    for j, s in ((0, -1.0), (1, 1.0)):
        expected = (np.array(sc.initial.x_r) + s * sc.params.L_r * np.array([0.0, 1.0, 0.0])
                    + (sc.params.L_c + T / k) * E3)
        np.testing.assert_allclose(quad[j], expected, rtol=0, atol=1e-11)
    if attitude:  # thrust straight up, heading e1: R_j = I throughout
        assert np.abs(res.attitudes - np.eye(3)).max() < 1e-12
        np.testing.assert_allclose(res.applied_forces, res.inputs, rtol=0, atol=1e-11)


# ---------------------------------------------------------------------------------------------
# the elastic model against the minimal-coordinate form (§2.1)
# ---------------------------------------------------------------------------------------------


def _minimal_form_accelerations(x, u_1, u_2, params, k, c, I_eff=None):
    """Solve the implicit §2.1 system for (v̇_r, ω̇_r, l̈_1, l̈_2, ω̇_1, ω̇_2) with NumPy.

    The residual is affine in the 14 unknowns: its matrix is read off column by column.
    """
    m_Q, m_r, L_r, L_c, J_r, g = (params[i] for i in (P_M_Q, P_M_R, P_L_R, P_L_C, P_J_R, P_G))
    m_eff = 2.0 * m_Q + m_r
    if I_eff is None:
        I_eff = 2.0 * m_Q * L_r + J_r / L_r
    q_r = x[E_Q_R:E_Q_R + 3]
    w_r = x[E_W_R:E_W_R + 3]
    q_r_dot = np.cross(w_r, q_r)
    cab = []
    for j in (1, 2):
        l, l_dot, q, w = cable_quantities(x, j, params)
        q, w = np.array(q), np.array(w)
        cab.append((l, l_dot, q, w, np.cross(w, q), k * (l - L_c) + c * l_dot))
    u = (np.asarray(u_1, float), np.asarray(u_2, float))
    ge3 = g * E3

    def residual(z):
        v_r_dot, w_r_dot = z[0:3], z[3:6]
        l_ddot = z[6:8]
        w_dot = (z[8:11], z[11:14])
        q_r_ddot = np.cross(w_r_dot, q_r) + np.cross(w_r, q_r_dot)
        zeta_ddot, a, res = [], [], []
        for j, s in ((0, -1.0), (1, 1.0)):
            l, l_dot, q, w, q_dot, _ = cab[j]
            a.append(v_r_dot + s * L_r * q_r_ddot + ge3)
            q_ddot = np.cross(w_dot[j], q) - (w @ w) * q
            zeta_ddot.append(l_ddot[j] * q + 2.0 * l_dot * q_dot + l * q_ddot)
        res.append(m_eff * (v_r_dot + ge3) - u[0] - u[1] - m_Q * (zeta_ddot[0] + zeta_ddot[1]))
        res.append(I_eff * w_r_dot - np.cross(q_r, u[1] - u[0]
                                              + m_Q * (zeta_ddot[1] - zeta_ddot[0])))
        for j in (0, 1):
            l, l_dot, q, w, _, T = cab[j]
            res.append(np.atleast_1d(l_ddot[j] - (l * (w @ w) + q @ a[j] - (q @ u[j] + T) / m_Q)))
        for j in (0, 1):
            l, l_dot, q, w, _, _ = cab[j]
            res.append(l * w_dot[j] + 2.0 * l_dot * w - np.cross(q, a[j] - u[j] / m_Q))
        return np.concatenate(res)

    r0 = residual(np.zeros(14))
    M = np.column_stack([residual(e) - r0 for e in np.eye(14)])
    return np.linalg.solve(M, -r0)


def _elastic_accelerations_mapped(x, u_1, u_2, params, k, c):
    """elastic_rhs's accelerations mapped to (v̇_r, ω̇_r, l̈_1, l̈_2, ω̇_1, ω̇_2).

    ``ζ_j = l_j q_j = p_j − x_Qj``: ``ζ̈_j = p̈_j − v̇_Qj``; ``l̈_j = q_j·ζ̈_j + l_j|q̇_j|²``;
    ``ω̇_j = (q_j × ζ̈_j − 2 l̇_j ω_j)/l_j``.
    """
    dx = np.empty(STATE_SIZE)
    elastic_rhs(x, tuple(u_1), tuple(u_2), params, k, c, False, dx)
    L_r = params[P_L_R]
    q_r, w_r = x[E_Q_R:E_Q_R + 3], x[E_W_R:E_W_R + 3]
    v_r_dot, w_r_dot = dx[E_V_R:E_V_R + 3], dx[E_W_R:E_W_R + 3]
    q_r_ddot = np.cross(w_r_dot, q_r) + np.cross(w_r, np.cross(w_r, q_r))
    l_ddot, w_dot = [], []
    for j, s, i_v in ((1, -1.0, E_V_Q1), (2, 1.0, E_V_Q2)):
        l, l_dot, q, w = cable_quantities(x, j, params)
        q, w = np.array(q), np.array(w)
        zeta_ddot = v_r_dot + s * L_r * q_r_ddot - dx[i_v:i_v + 3]
        q_dot = np.cross(w, q)
        l_ddot.append(q @ zeta_ddot + l * (q_dot @ q_dot))
        w_dot.append((np.cross(q, zeta_ddot) - 2.0 * l_dot * w) / l)
    return np.concatenate([v_r_dot, w_r_dot, l_ddot, *w_dot])


@pytest.mark.parametrize("seed", SEEDS)
def test_elastic_model_agrees_with_minimal_form(seed):
    """Random parameters (free J_r, L_r ≠ L_c), states, thrusts, k, c. Measured worst relative
    difference 4e-15 over the seeds; with the paper's ``I_eff = (2 m_Q + 2/3 m_r) L_r`` the
    rod angular acceleration is off by O(1) (the test can fail)."""
    rng = np.random.default_rng(1000 + seed)
    params, x, k, c = _random_elastic(rng)
    u_1, u_2 = rng.normal(scale=8.0, size=(2, 3)) + 10.0 * E3
    minimal = _minimal_form_accelerations(x, u_1, u_2, params, k, c)
    elastic = _elastic_accelerations_mapped(x, u_1, u_2, params, k, c)
    scale = np.abs(minimal).max()
    assert np.abs(elastic - minimal).max() < 1e-12 * scale
    # ω̇_r ⊥ q_r and ω̇_j ⊥ q_j come out of the solve
    assert abs(minimal[3:6] @ x[E_Q_R:E_Q_R + 3]) < 1e-12 * scale

    paper_I_eff = (2.0 * params[P_M_Q] + 2.0 / 3.0 * params[P_M_R]) * params[P_L_R]
    wrong = _minimal_form_accelerations(x, u_1, u_2, params, k, c, I_eff=paper_I_eff)
    assert np.abs(wrong - elastic).max() > 1e-3 * scale


# ---------------------------------------------------------------------------------------------
# power balance of engine.plants.plant_rhs (exact identity at random states)
# ---------------------------------------------------------------------------------------------


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def _quad_kinematics(model, X, params):
    """Quadrotor positions and velocities (2, 3) each, for either plant."""
    if model == MODEL_ELASTIC:
        return (np.stack([X[E_X_Q1:E_X_Q1 + 3], X[E_X_Q2:E_X_Q2 + 3]]),
                np.stack([X[E_V_Q1:E_V_Q1 + 3], X[E_V_Q2:E_V_Q2 + 3]]))
    L_r, L_c = params[P_L_R], params[P_L_C]
    x_r, v_r, q_r, w_r = (X[i:i + 3] for i in (X_R, V_R, Q_R, W_R))
    pos, vel = [], []
    for s, iq, iw in ((-1.0, Q_1, W_1), (1.0, Q_2, W_2)):
        q, w = X[iq:iq + 3], X[iw:iw + 3]
        pos.append(x_r + s * L_r * q_r - L_c * q)
        vel.append(v_r + s * L_r * np.cross(w_r, q_r) - L_c * np.cross(w, q))
    return np.stack(pos), np.stack(vel)


def _power_terms(model, X, dX, params, k, c, J_Q):
    """(dE/dt, damping power −c Σ l̇²) with E = kinetic (rod, quads, quad spin) + gravity +
    elastic. dE/dt is differentiated along ``dX`` exactly (chain rule, no finite differences)."""
    m_Q, m_r, J_r, L_c, g = (params[i] for i in (P_M_Q, P_M_R, P_J_R, P_L_C, P_G))
    _, v_Q = _quad_kinematics(model, X, params)
    if model == MODEL_ELASTIC:
        a_Q = np.stack([dX[E_V_Q1:E_V_Q1 + 3], dX[E_V_Q2:E_V_Q2 + 3]])
        v_r, w_r = X[E_V_R:E_V_R + 3], X[E_W_R:E_W_R + 3]
        a_r, w_r_dot = dX[E_V_R:E_V_R + 3], dX[E_W_R:E_W_R + 3]
        damping = 0.0
        elastic = 0.0
        for j in (1, 2):
            l, l_dot, _, _ = cable_quantities(X, j, params)
            damping -= c * l_dot**2
            elastic += k * (l - L_c) * l_dot
    else:
        L_r = params[P_L_R]
        v_r, w_r = X[V_R:V_R + 3], X[W_R:W_R + 3]
        a_r, w_r_dot = dX[V_R:V_R + 3], dX[W_R:W_R + 3]
        q_r = X[Q_R:Q_R + 3]
        q_r_dot = np.cross(w_r, q_r)
        q_r_ddot = np.cross(w_r_dot, q_r) + np.cross(w_r, q_r_dot)
        a_Q = []
        for s, iq, iw in ((-1.0, Q_1, W_1), (1.0, Q_2, W_2)):
            q, w, w_dot = X[iq:iq + 3], X[iw:iw + 3], dX[iw:iw + 3]
            q_dot = np.cross(w, q)
            a_Q.append(a_r + s * L_r * q_r_ddot - L_c * (np.cross(w_dot, q) + np.cross(w, q_dot)))
        a_Q = np.stack(a_Q)
        damping = elastic = 0.0
    kinetic = (m_Q * np.einsum("ij,ij->", v_Q, a_Q) + m_r * v_r @ a_r + J_r * w_r @ w_r_dot)
    gravity = g * (m_Q * (v_Q[0, 2] + v_Q[1, 2]) + m_r * v_r[2])
    spin = 0.0
    for j in range(2):
        Omega = X[F_OMEGA_1 + 12 * j:F_OMEGA_1 + 12 * j + 3]
        spin += Omega @ J_Q @ dX[F_OMEGA_1 + 12 * j:F_OMEGA_1 + 12 * j + 3]
    return kinetic + gravity + elastic + spin, damping, v_Q


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("model", [MODEL_ELASTIC, MODEL_REDUCED], ids=["elastic", "reduced"])
@pytest.mark.parametrize("case", ["free", "forced", "disturbed"])
def test_power_balance_of_plant_rhs(seed, model, case):
    """``dE/dt = −c Σ l̇_j² + Σ F_j·v_Qj + Σ M_j·Ω_j + P_dist`` at random states, exactly:
    ``free`` is ``F = M = 0`` (only damping), ``forced`` random applied forces and moments (the
    attitude layer's slots), ``disturbed`` adds the §6 disturbances (a force on the rod, a rod
    torque ``L_r Π Δq_r``, a force ``q_j × Π_j Δq_j`` on quadrotor j; for the reduced plant the
    cable disturbance enters ``m_Q L_c ω̇_j``, the same force at the quadrotor). Measured
    relative residual ≤ 3e-15."""
    rng = np.random.default_rng(2000 + seed)
    params, x_el, k, c = _random_elastic(rng)
    J_Q = np.diag(rng.uniform(0.05, 0.2, size=3))
    X = np.zeros(FULL_SIZE)
    X[:STATE_SIZE] = x_el if model == MODEL_ELASTIC else random_state(rng)
    for j in range(2):
        X[F_R_1 + 12 * j:F_R_1 + 12 * j + 9] = _random_rotation(rng).ravel()
        X[F_OMEGA_1 + 12 * j:F_OMEGA_1 + 12 * j + 3] = rng.normal(size=3)
    forces = np.zeros((2, 3))
    moments = np.zeros((2, 3))
    dist = np.zeros((4, 3))
    if case != "free":
        forces = rng.normal(scale=10.0, size=(2, 3))
        moments = rng.normal(scale=0.5, size=(2, 3))
    if case == "disturbed":
        dist = rng.normal(scale=2.0, size=(4, 3))
    dX = np.empty(FULL_SIZE)
    plant_rhs(Model(model, True, False, params, params, np.ones(8), 0, k, c, np.zeros(8), J_Q,
                    np.zeros(0), np.zeros(VEH_SIZE)), X, forces, moments, dist, dX)
    dE, damping, v_Q = _power_terms(model, X, dX, params, k, c, J_Q)
    if model == MODEL_REDUCED:
        damping = 0.0  # inextensible cables: no damping work
    supplied = np.einsum("ij,ij->", forces, v_Q)
    for j in range(2):
        supplied += moments[j] @ X[F_OMEGA_1 + 12 * j:F_OMEGA_1 + 12 * j + 3]
    if case == "disturbed":
        # the same interpretation as the plant: rod force, tangent rod torque L_r Π Δq_r, and a
        # force q_j × Π_j Δq_j at quadrotor j
        iq_r, iw_r = (E_Q_R, E_W_R) if model == MODEL_ELASTIC else (Q_R, W_R)
        iv_r = E_V_R if model == MODEL_ELASTIC else V_R
        q_r = X[iq_r:iq_r + 3]
        supplied += dist[0] @ X[iv_r:iv_r + 3]
        torque = params[P_L_R] * (dist[1] - (dist[1] @ q_r) * q_r)
        supplied += torque @ X[iw_r:iw_r + 3]
        for j in (1, 2):
            if model == MODEL_ELASTIC:
                _, _, q, _ = cable_quantities(X, j, params)
                q = np.array(q)
            else:
                q = X[(Q_1, Q_2)[j - 1]:(Q_1, Q_2)[j - 1] + 3]
            d = dist[1 + j] - (dist[1 + j] @ q) * q
            supplied += np.cross(q, d) @ v_Q[j - 1]
    scale = abs(dE) + abs(damping) + abs(supplied) + 1.0
    assert abs(dE - damping - supplied) < 1e-12 * scale
    if case == "free" and model == MODEL_ELASTIC:
        assert dE < 0.0 or damping == 0.0  # the energy decreases at rate c Σ l̇²


# ---------------------------------------------------------------------------------------------
# tension-only cables
# ---------------------------------------------------------------------------------------------


def _drop_scenario(**changes):
    """Hover at the origin, then a setpoint 5 m below: the controller drives the quadrotors down
    faster than free fall (desired rod force downward) and the cables must go slack."""
    return _hover_scenario(centre=(0.0, 0.0, 0.0)).replace({
        "reference.position": {"kind": "setpoint", "position": (0.0, 0.0, -5.0)},
        "cable.tension_only": True, "cable.start": "unstretched", "solver.integrator": "rk4",
        "solver.dt": 5e-4, "solver.duration": 4.0, **changes})


def test_drop_test_goes_slack_and_never_pushes():
    """Measured: slack at t = 0 (T = 0 at rest length), taut at 0.302 s, slack again at 0.361 s,
    taut at 0.615 s; the bilateral law would push with −5.8 kN; the quadrotors accelerate down at
    up to 83 m/s² while the slack-hung rod falls freely (−g); the loop recovers (e_x 6.8e-4 m
    at 4 s)."""
    sc = _drop_scenario()
    res = _simulate(sc)
    assert res.ok
    k, c = sc.cable.stiffness_and_damping(sc.params.m_Q)
    slack = [e for e in res.events if e.kind == "cable_slack"]
    taut = [e for e in res.events if e.kind == "cable_taut"]
    assert {e.index for e in slack} == {1, 2} and taut
    assert any(e.time > 0.1 for e in slack)  # slack again after having been taut
    assert not any(e.kind == "tension_negative" for e in res.events)
    assert res.tensions.min() == 0.0 and (res.tensions >= 0.0).all()
    bilateral = k * (res.cables[:, :, 0] - sc.params.L_c) + c * res.cables[:, :, 1]
    assert bilateral.min() < -100.0  # a bilateral spring would push hard here
    np.testing.assert_allclose(res.tensions, np.maximum(bilateral, 0.0), rtol=1e-12, atol=1e-9)
    # the quadrotors out-accelerate the falling rod
    dt = sc.solver.dt
    quad_az = np.diff(res.plant_state[:, [E_V_Q1 + 2, E_V_Q2 + 2]], axis=0) / dt
    rod_az = np.diff(res.plant_state[:, E_V_R + 2]) / dt
    both_slack = (res.tensions[:-1] == 0.0).all(axis=1) & (res.tensions[1:] == 0.0).all(axis=1)
    assert quad_az.min() < -2.0 * sc.params.g
    np.testing.assert_allclose(rod_az[both_slack], -sc.params.g, rtol=1e-9)
    assert res.errors["e_x"][-1] < 1e-2

    # the same drop with bilateral cables pushes (negative tension recorded as events)
    pushing = _simulate(sc.replace({"cable.tension_only": False}))
    assert pushing.tensions.min() < -1.0
    assert any(e.kind == "tension_negative" for e in pushing.events)


@pytest.mark.parametrize("preset_changes", [
    {"model": "elastic", "solver.integrator": "rk4", "solver.dt": 1e-3},
    {"preset": "paper-full"},
], ids=["elastic", "paper-full"])
def test_tension_only_equals_bilateral_when_taut(preset_changes):
    """Cables taut throughout (min tension 2.3 N): every recorded array is bit-identical."""
    changes = dict(preset_changes)
    preset = changes.pop("preset", "paper-physical")
    sc = tl.Scenario.preset(preset).replace({**changes, "solver.duration": 8.0})
    plain = _simulate(sc)
    unilateral = _simulate(sc.replace({"cable.tension_only": True}))
    assert plain.ok and unilateral.ok and plain.tensions.min() > 1.0
    for name in tl.Result.SERIES + tl.Result.OPTIONAL_SERIES:
        a, b = getattr(plain, name), getattr(unilateral, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert np.array_equal(a, b), name
    assert plain.events == unilateral.events == ()


# ---------------------------------------------------------------------------------------------
# the attitude layer
# ---------------------------------------------------------------------------------------------


def test_attitude_layer_stays_on_SO3_over_paper_full():
    """Measured max |RᵀR − I| = 1.1e-15 and max |det R − 1| = 1.1e-15 over 20 001 samples."""
    res = _paper_full()
    assert res.ok and res.attitudes.shape == (res.t.size, 2, 3, 3)
    R = res.attitudes
    gram = np.einsum("nkji,nkjl->nkil", R, R) - np.eye(3)
    assert np.abs(gram).max() < 1e-14
    assert np.abs(np.linalg.det(R) - 1.0).max() < 1e-14
    # the applied force is f R e3 with f = u·R e3 (eqn:fi), not u
    b3 = R[:, :, :, 2]
    f = np.einsum("nkc,nkc->nk", res.inputs, b3)
    np.testing.assert_allclose(res.applied_forces, f[:, :, None] * b3, rtol=0, atol=1e-12)
    assert np.abs(res.applied_forces - res.inputs).max() > 1e-3  # the layer does something


def test_paper_full_tracks():
    """Measured final e_x = 1.05e-5 m at t = 20 s; attitude errors settle too."""
    res = _paper_full()
    assert res.ok and res.t[-1] == pytest.approx(20.0)
    assert res.errors["e_x"][-1] < 1e-3
    assert res.errors["e_qr"][-1] < 1e-3
    assert res.attitude_errors[-1].max() < 1e-2
    assert res.tensions.min() > 0.0


def test_zero_desired_rates_are_much_worse():
    """desired_rates = "zero" with eps_R = 0.5: measured final e_x = 30 m (docs/elastic.md
    asserts it; vs 1.05e-5 m)."""
    good = _paper_full()
    bad = _paper_full("zero")
    worse = (not bad.ok) or bad.errors["e_x"][-1] > 1.0
    assert worse
    assert bad.errors["e_x"].max() > 1e4 * good.errors["e_x"][-1]


# ---------------------------------------------------------------------------------------------
# the other two combinations on the paper scenario
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("changes", [
    {"attitude.enabled": True},
    {"model": "elastic"},
], ids=["reduced+attitude", "elastic"])
def test_paper_scenario_converges_on_both_combinations(changes):
    """Measured final e_x: 6.3e-6 m (reduced + attitude), 4.4e-6 m (elastic, eps = 0.03)."""
    sc = tl.Scenario.preset("paper-physical").replace(
        {**changes, "solver.integrator": "rk4", "solver.dt": 1e-3})
    res = _simulate(sc)
    assert res.ok and res.t[-1] == pytest.approx(20.0)
    assert res.errors["e_x"][-1] < 1e-3
    assert res.errors["e_qr"][-1] < 1e-3
    assert max(res.errors["e_q1"][-1], res.errors["e_q2"][-1]) < 1e-3
    assert (res.plant_state is not None) == (sc.model == "elastic")
    assert (res.attitudes is not None) == sc.attitude.enabled


# ---------------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------------


def test_cli_run_paper_full(tmp_path, capsys):
    out = tmp_path / "full"
    assert main(["run", "--preset", "paper-full", "--out", str(out), "--quiet"]) == 0
    for name in ("run.h5", "summary.json", "figure2_errors.png", "figure3_paths.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["model"] == "elastic" and summary["attitude_layer"] is True
    assert summary["status"] == "completed" and summary["final"]["e_x"] < 1e-3
    back = tl.load_result(out / "run.h5")
    assert back.scenario == tl.Scenario.preset("paper-full")
    assert "paper-full" in capsys.readouterr().out
