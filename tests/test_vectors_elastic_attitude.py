"""The elastic plant (docs/equations.md §2) and the attitude layer (§5).

* Conformance: every ``elastic_plant`` output of the 8 cases and every ``attitude`` output of
  case 1, with the comparison rule and tolerances of ``test_vectors.py`` (imported from it).
* Invariants of the elastic model integrated with ``elastic_rk4_step`` (RK4 + retraction):
  energy with ``c = 0`` (gravity and constant thrust as potentials), the energy loss equal to the
  damping work ``∫ c Σ l̇_j² dt`` with ``c > 0``, linear and angular momentum with ``g = 0``,
  ``u = 0``; the unilateral cable (``tension_only``) conserves energy with the one-sided spring.
* Attitude: ``R_jd ∈ SO(3)`` with third column ``b3`` and the paper's printed ``R_jd`` equal to
  ``−R_jd`` (E24); the rigid-body identities of ``attitude_rhs``; ``so3_step`` stays in SO(3);
  the backward-difference desired rates converge at their stated orders and make tracking of a
  rotating ``R_d(t)`` as good as the exact rates.

Tolerances of the integrated checks are set from measured values (quoted at each test): RK4 errors
scale as dt⁴, so the bounds leave a factor ~5–10 over what was measured.
"""

from __future__ import annotations

import numpy as np
import pytest

from test_vectors import CASES, TOL, _check
from twinlift.control.attitude import (
    attitude_control,
    attitude_outputs_dict,
    desired_attitude,
    desired_rates_backward,
    relative_rotation_vector,
)
from twinlift.geometry import hat, so3_exp
from twinlift.layout import (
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
    P_M_Q,
    P_M_R,
    PARAM_FIELDS,
    STATE_FIELDS,
    STATE_SIZE,
)
from twinlift.models.elastic import (
    cable_quantities,
    cable_tension,
    elastic_outputs_dict,
    elastic_rhs,
    elastic_rk4_step,
    elastic_state_from_reduced,
)
from twinlift.models.quadrotor import angular_acceleration, attitude_rhs, so3_step

RTOL = TOL["rtol_algebraic"]
CASE_IDS = [f"{c['id']}-{c['name']}" for c in CASES]
ZERO = (0.0, 0.0, 0.0)


def _params(case):
    p = case["inputs"]["parameters"]
    return np.array([p[name] for name in PARAM_FIELDS])


def _elastic_inputs(case):
    inputs = case["elastic_plant"]["inputs"]
    x = np.empty(ELASTIC_STATE_SIZE)
    for name, start in ELASTIC_STATE_FIELDS.items():
        x[start:start + 3] = inputs[name]
    return x, inputs


# ---------------------------------------------------------------------------------------------
# conformance vectors
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", CASES, ids=CASE_IDS)
def test_elastic_plant_vectors(case):
    x, inputs = _elastic_inputs(case)
    mine = elastic_outputs_dict(x, inputs["u_1"], inputs["u_2"], _params(case), inputs["k"],
                                inputs["c"])
    expected = case["elastic_plant"]["outputs"]
    for field, value in expected.items():
        _check(mine[field], value, RTOL, f"elastic_plant.{field}")
    assert len(expected) == 18


@pytest.mark.parametrize("case", CASES, ids=CASE_IDS)
def test_elastic_state_construction(case):
    """``elastic_state_from_reduced`` rebuilds the vectors' elastic state from the case state."""
    x_reduced = np.empty(STATE_SIZE)
    for name, start in STATE_FIELDS.items():
        x_reduced[start:start + 3] = case["inputs"]["state"][name]
    built = case["elastic_plant"]["construction"]
    x = elastic_state_from_reduced(x_reduced, (built["l_1"], built["l_2"]),
                                   (built["l_dot_1"], built["l_dot_2"]), _params(case))
    _, inputs = _elastic_inputs(case)
    for name, start in ELASTIC_STATE_FIELDS.items():
        _check(x[start:start + 3], inputs[name], RTOL, f"elastic state {name}")


@pytest.mark.parametrize("case", CASES, ids=CASE_IDS)
def test_elastic_total_force_balance(case):
    """``m_Q (v̇_Q1 + v̇_Q2) + m_r v̇_r = u_1 + u_2 − m_eff g e3``: the cable forces are internal."""
    params = _params(case)
    x, inputs = _elastic_inputs(case)
    out = elastic_outputs_dict(x, inputs["u_1"], inputs["u_2"], params, inputs["k"], inputs["c"])
    m_Q, m_r, g = params[P_M_Q], params[P_M_R], params[P_G]
    lhs = m_Q * (out["v_Q1_dot"] + out["v_Q2_dot"]) + m_r * out["v_r_dot"]
    rhs = np.add(inputs["u_1"], inputs["u_2"]) - (2 * m_Q + m_r) * g * np.array([0.0, 0.0, 1.0])
    _check(lhs, rhs, 1e-14, "total force")


def _attitude_inputs(j):
    case = CASES[0]
    a = case["attitude"]["inputs"]
    return (j, a[f"u_{j}"], a[f"R_{j}"], a[f"Omega_{j}"], a[f"Omega_{j}d"], a[f"Omega_{j}d_dot"],
            a["b1d"], case["inputs"]["parameters"]["J_Q"], a["k_R"], a["k_Omega"], a["eps_R"])


def test_attitude_vectors():
    mine = {}
    for j in (1, 2):
        mine.update(attitude_outputs_dict(*_attitude_inputs(j)))
    expected = CASES[0]["attitude"]["outputs"]
    for field, value in expected.items():
        _check(mine[field], value, RTOL, f"attitude.{field}")
    assert len(expected) == 18


# ---------------------------------------------------------------------------------------------
# desired attitude: a rotation, and the erratum E24
# ---------------------------------------------------------------------------------------------


def _thrusts():
    """The 16 thrusts of the vectors and 20 random ones (all with b1d = e1 not parallel)."""
    rng = np.random.default_rng(7)
    us = [case["reduced_plant"]["inputs"][f"u_{j}"] for case in CASES for j in (1, 2)]
    return [np.asarray(u, float) for u in us] + list(rng.normal(size=(20, 3)) * 10.0)


@pytest.mark.parametrize("b1d", [(1.0, 0.0, 0.0), (0.6, 0.8, 0.0)])
def test_desired_attitude_is_a_rotation(b1d):
    for u in _thrusts():
        R_d = desired_attitude(tuple(u), b1d, np.empty((3, 3)))
        assert np.abs(R_d.T @ R_d - np.eye(3)).max() < 1e-15
        assert abs(np.linalg.det(R_d) - 1.0) < 1e-15
        np.testing.assert_allclose(R_d[:, 2], u / np.linalg.norm(u), rtol=0, atol=3e-16)
        assert abs(R_d[:, 1] @ np.asarray(b1d)) < 1e-15  # b2 ⊥ b1d: b1 is b1d projected


def test_paper_printed_desired_attitude_is_minus_the_rotation():
    """E24: the printed ``[hat(b3)² b1d/|·|, −hat(b3) b1d/|·|, −b3]`` is ``−R_jd``, det −1."""
    b1d = np.array([1.0, 0.0, 0.0])
    for u in _thrusts():
        R_d = desired_attitude(tuple(u), tuple(b1d), np.empty((3, 3)))
        b3 = u / np.linalg.norm(u)
        h = hat(b3)
        printed = np.column_stack([h @ h @ b1d / np.linalg.norm(h @ h @ b1d),
                                   -h @ b1d / np.linalg.norm(h @ b1d), -b3])
        np.testing.assert_allclose(printed, -R_d, rtol=0, atol=1e-15)
        assert np.linalg.det(printed) == pytest.approx(-1.0, abs=1e-14)


# ---------------------------------------------------------------------------------------------
# elastic model: energy and momenta along RK4 runs
# ---------------------------------------------------------------------------------------------


def _energy(x, params, k, u_1, u_2, tension_only=False):
    """KE of the three bodies + ½ J_r |ω_r|² + spring PE + gravity PE − Σ u_j·x_Qj (u_j const)."""
    m_Q, m_r, J_r, L_c, g = (params[i] for i in (P_M_Q, P_M_R, P_J_R, P_L_C, P_G))
    v_1, v_2, v_r, w_r = (x[i:i + 3] for i in (E_V_Q1, E_V_Q2, E_V_R, E_W_R))
    energy = 0.5 * m_Q * (v_1 @ v_1 + v_2 @ v_2) + 0.5 * m_r * v_r @ v_r + 0.5 * J_r * w_r @ w_r
    for j in (1, 2):
        stretch = cable_quantities(x, j, params)[0] - L_c
        energy += 0.5 * k * (max(stretch, 0.0) if tension_only else stretch) ** 2
    energy += g * (m_Q * x[E_X_Q1 + 2] + m_Q * x[E_X_Q2 + 2] + m_r * x[E_X_R + 2])
    return energy - np.dot(u_1, x[E_X_Q1:E_X_Q1 + 3]) - np.dot(u_2, x[E_X_Q2:E_X_Q2 + 3])


def _kinetic(x, params):
    """Kinetic energy alone (the scale of the energy checks; the potentials have no origin)."""
    v_1, v_2, v_r, w_r = (x[i:i + 3] for i in (E_V_Q1, E_V_Q2, E_V_R, E_W_R))
    return 0.5 * (params[P_M_Q] * (v_1 @ v_1 + v_2 @ v_2) + params[P_M_R] * v_r @ v_r
                  + params[P_J_R] * w_r @ w_r)


def _momenta(x, params):
    """Linear momentum and angular momentum about the origin (rod spin ``J_r ω_r``, ω_r ⊥ q_r)."""
    m_Q, m_r, J_r = params[P_M_Q], params[P_M_R], params[P_J_R]
    linear = np.zeros(3)
    angular = J_r * x[E_W_R:E_W_R + 3]
    for i_x, i_v, m in ((E_X_Q1, E_V_Q1, m_Q), (E_X_Q2, E_V_Q2, m_Q), (E_X_R, E_V_R, m_r)):
        linear = linear + m * x[i_v:i_v + 3]
        angular = angular + m * np.cross(x[i_x:i_x + 3], x[i_v:i_v + 3])
    return np.concatenate([linear, angular])


def _run(x0, params, k, c, tension_only, u_1, u_2, dt, duration, observe):
    """``observe(x)`` at every step of an RK4 run of the elastic model (u_j constant)."""
    x = x0.copy()
    x_next = np.empty_like(x)
    work = np.empty((5, ELASTIC_STATE_SIZE))
    samples = [observe(x)]
    for _ in range(int(round(duration / dt))):
        elastic_rk4_step(x, u_1, u_2, params, k, c, tension_only, dt, work, x_next)
        x, x_next = x_next, x
        samples.append(observe(x))
    return np.array(samples)


def _case1_state():
    x, inputs = _elastic_inputs(CASES[0])
    return x, _params(CASES[0]), inputs["k"]


def _hover_thrust(params):
    return (0.0, 0.0, (params[P_M_Q] + 0.5 * params[P_M_R]) * params[P_G])


def test_energy_conserved_without_damping():
    """c = 0, gravity, hover thrust: 20 s (≈ 80 cable periods), dt = 5e-4. Measured drift
    5.2e-9 of the initial kinetic energy (1.7e-7 at dt = 1e-3)."""
    x0, params, k = _case1_state()
    u = _hover_thrust(params)
    energy = _run(x0, params, k, 0.0, False, u, u, 5e-4, 20.0,
                  lambda x: _energy(x, params, k, u, u))
    drift = np.abs(energy - energy[0]).max() / _kinetic(x0, params)
    assert drift < 3e-8


def test_energy_loss_equals_damping_work():
    """c = 20 N s/m: E(0) − E(T) = ∫ c Σ l̇_j² dt (Simpson on the step samples), T = 2 s,
    dt = 2.5e-4. Measured relative mismatch 1.5e-8 (2.4e-7 at 5e-4, 3.7e-6 at 1e-3: O(dt⁴)).
    The loss is 2 % of the initial kinetic energy."""
    x0, params, k = _case1_state()
    u = _hover_thrust(params)
    c = 20.0
    dt = 2.5e-4
    samples = _run(x0, params, k, c, False, u, u, dt, 2.0, lambda x: (
        _energy(x, params, k, u, u),
        c * sum(cable_quantities(x, j, params)[1] ** 2 for j in (1, 2))))
    energy, power = samples[:, 0], samples[:, 1]
    assert len(power) % 2 == 1
    work = dt / 3.0 * (power[0] + power[-1] + 4.0 * power[1:-1:2].sum() + 2.0 * power[2:-1:2].sum())
    loss = energy[0] - energy[-1]
    assert loss > 0.01 * _kinetic(x0, params)  # the damping matters over the run
    assert abs(loss - work) < 1e-7 * work


def test_momenta_conserved_without_gravity_and_thrust():
    """g = 0, u = 0, damped cables (internal, central forces): 20 s, dt = 5e-4. Measured drift:
    linear 5.8e-15 (RK4 keeps linear invariants exactly), angular 1.7e-13 (relative)."""
    x0, params, k = _case1_state()
    params[P_G] = 0.0
    momenta = _run(x0, params, k, 20.0, False, ZERO, ZERO, 5e-4, 20.0,
                   lambda x: _momenta(x, params))
    linear, angular = momenta[:, :3], momenta[:, 3:]
    assert np.linalg.norm(linear - linear[0], axis=1).max() < 1e-13 * np.linalg.norm(linear[0])
    assert np.linalg.norm(angular - angular[0], axis=1).max() < 2e-12 * np.linalg.norm(angular[0])


def test_unilateral_cable_conserves_energy_through_slack_phases():
    """``tension_only`` with c = 0, g = 0, u = 0, starting from a compressed cable 1: the
    cables go slack and snap taut repeatedly; the tension never pushes and the energy with the
    one-sided spring ½ k max(0, l − L_c)² is conserved. The force is only C⁰ in l, so RK4 drops
    to second order at the switches: measured drift 2.9e-6 at dt = 5e-4 (8.7e-6 at 1e-3)."""
    x_reduced = np.empty(STATE_SIZE)
    for name, start in STATE_FIELDS.items():
        x_reduced[start:start + 3] = CASES[0]["inputs"]["state"][name]
    params = _params(CASES[0])
    params[P_G] = 0.0
    k = 500.0
    x0 = elastic_state_from_reduced(x_reduced, (0.97, 1.02), (-0.3, 0.2), params)
    rhs = np.empty(ELASTIC_STATE_SIZE)

    def observe(x):
        return (_energy(x, params, k, ZERO, ZERO, tension_only=True),
                *elastic_rhs(x, ZERO, ZERO, params, k, 0.0, True, rhs))

    samples = _run(x0, params, k, 0.0, True, ZERO, ZERO, 5e-4, 10.0, observe)
    energy, tensions = samples[:, 0], samples[:, 1:]
    assert tensions.min() == 0.0
    assert (tensions == 0.0).mean() > 0.1 and (tensions > 0.0).mean() > 0.01
    assert np.abs(energy - energy[0]).max() < 2e-5 * energy[0]


def test_cable_tension_clips_only_pushing():
    L_c, k, c = 1.0, 500.0, 20.0
    for l, l_dot in ((1.01, -0.1), (0.99, 0.3), (0.99, -0.1), (1.02, 0.4)):
        bilateral = k * (l - L_c) + c * l_dot
        assert cable_tension(l, l_dot, L_c, k, c, False) == bilateral
        assert cable_tension(l, l_dot, L_c, k, c, True) == max(0.0, bilateral)


# ---------------------------------------------------------------------------------------------
# quadrotor attitude dynamics
# ---------------------------------------------------------------------------------------------


def _random_rotation(rng):
    return so3_exp(rng.normal(size=3))


def test_attitude_rhs_rigid_body_identities():
    """At random states: ``Ṙ = R hat(Ω)``; ``d/dt (R J Ω) = R M`` (spatial angular momentum,
    catches the sign of the gyroscopic term); ``d/dt ½ Ωᵀ J Ω = Ω·M``."""
    rng = np.random.default_rng(3)
    J = np.array(CASES[0]["inputs"]["parameters"]["J_Q"])
    R_dot = np.empty((3, 3))
    for _ in range(20):
        R = _random_rotation(rng)
        Omega, M = rng.normal(size=3), rng.normal(size=3)
        Omega_dot = np.array(attitude_rhs(R, tuple(Omega), tuple(M), J, R_dot))
        np.testing.assert_allclose(R_dot, R @ hat(Omega), rtol=0, atol=1e-15)
        momentum_rate = R_dot @ J @ Omega + R @ J @ Omega_dot
        np.testing.assert_allclose(momentum_rate, R @ M, rtol=0, atol=1e-14)
        assert Omega @ J @ Omega_dot == pytest.approx(Omega @ M, abs=1e-14)


def test_so3_step_is_the_exponential_and_stays_on_so3():
    rng = np.random.default_rng(4)
    R = _random_rotation(rng)
    Omega = rng.normal(size=3)
    h = 0.01
    np.testing.assert_allclose(so3_step(R, tuple(Omega), h, np.empty((3, 3))),
                               R @ so3_exp(h * Omega), rtol=0, atol=1e-15)
    R_0 = R.copy()
    n = 100_000
    for _ in range(n):  # in place
        so3_step(R, tuple(Omega), h, R)
    assert np.abs(R.T @ R - np.eye(3)).max() < 1e-15
    assert abs(np.linalg.det(R) - 1.0) < 1e-15
    # the exact flow: R_0 exp(n h hat Ω); rounding accumulates in the angle only
    np.testing.assert_allclose(R, R_0 @ so3_exp(n * h * Omega), rtol=0, atol=2e-11)  # 2.0e-12


# ---------------------------------------------------------------------------------------------
# desired rates by backward differences, and tracking a rotating R_d(t)
# ---------------------------------------------------------------------------------------------

_AXIS_A = np.array([0.3, -0.5, 0.8])
_AXIS_B = np.array([0.6, 0.0, 0.8])
_NU = 1.7


def _R_d(t):
    """``R_d(t) = exp(t hat a) exp(sin(ν t) hat b)``."""
    return so3_exp(_AXIS_A * t) @ so3_exp(_AXIS_B * np.sin(_NU * t))


def _exact_rates(t):
    """Body rates of :func:`_R_d`: ``Ω = Bᵀ a + b ν cos νt``, ``Ω̇ = −Ω_B × Bᵀ a − b ν² sin νt``."""
    B = so3_exp(_AXIS_B * np.sin(_NU * t))
    Omega_B = _AXIS_B * _NU * np.cos(_NU * t)
    return (B.T @ _AXIS_A + Omega_B,
            -np.cross(Omega_B, B.T @ _AXIS_A) - _AXIS_B * _NU**2 * np.sin(_NU * t))


def test_exact_rates_of_the_test_curve():
    t, h = 0.7, 1e-5
    R_dot = (_R_d(t + h) - _R_d(t - h)) / (2 * h)
    Omega, _ = _exact_rates(t)
    np.testing.assert_allclose(_R_d(t).T @ R_dot, hat(Omega), rtol=0, atol=1e-9)
    Omega_dot_fd = (_exact_rates(t + h)[0] - _exact_rates(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(_exact_rates(t)[1], Omega_dot_fd, rtol=0, atol=1e-9)


def test_desired_rates_backward_orders():
    """Ω_d error O(dt²), Ω̇_d error O(dt). Measured relative errors at dt = 1e-2 … 2.5e-3:
    Ω_d 6.4e-5, 1.6e-5, 4.0e-6; Ω̇_d 1.1e-2, 5.5e-3, 2.7e-3."""
    t = 0.7
    Omega, Omega_dot = _exact_rates(t)
    errors = []
    for dt in (1e-2, 5e-3, 2.5e-3):
        W, W_dot = desired_rates_backward(_R_d(t - 2 * dt), _R_d(t - dt), _R_d(t), dt)
        errors.append((np.linalg.norm(np.subtract(W, Omega)) / np.linalg.norm(Omega),
                       np.linalg.norm(np.subtract(W_dot, Omega_dot)) / np.linalg.norm(Omega_dot)))
    errors = np.array(errors)
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios[:, 0] > 3.6) & (ratios[:, 0] < 4.4))  # second order
    assert np.all((ratios[:, 1] > 1.8) & (ratios[:, 1] < 2.2))  # first order
    assert errors[-1, 0] < 1e-5 and errors[-1, 1] < 5e-3


def _track(rates, h=1e-3, duration=6.0):
    """Attitude loop (§5) on ``R_d(t)``, Lie–Euler: ``R ← R exp(h hat Ω)``, ``Ω ← Ω + h Ω̇``.
    Returns the worst angle (deg) between R and R_d over the last 40 % of the run."""
    J = np.array(CASES[0]["inputs"]["parameters"]["J_Q"])
    R = so3_exp(np.array([0.5, 0.4, -0.3])) @ _R_d(0.0)
    Omega = ZERO
    R_prev2, R_prev = _R_d(-2 * h), _R_d(-h)
    angles = []
    for n in range(int(round(duration / h))):
        t = n * h
        R_d = _R_d(t)
        if rates == "exact":
            W, W_dot = (tuple(v) for v in _exact_rates(t))
        elif rates == "backward":
            W, W_dot = desired_rates_backward(R_prev2, R_prev, R_d, h)
        else:
            W, W_dot = ZERO, ZERO
        _, _, _, M = attitude_control((0.0, 0.0, 10.0), R, Omega, R_d, W, W_dot, J, 8.81, 2.54,
                                      0.5)
        Omega_dot = angular_acceleration(Omega, M, J)
        so3_step(R, Omega, h, R)
        Omega = tuple(np.add(Omega, h * np.array(Omega_dot)))
        R_prev2, R_prev = R_prev, R_d
        angles.append(np.degrees(np.linalg.norm(relative_rotation_vector(R_d, R))))
    return max(angles[int(0.6 * len(angles)):])


def test_tracking_with_backward_rates_matches_exact_rates():
    """Measured worst angle in the last 40 %: exact rates 0.147° (the O(h) Lie–Euler error),
    backward rates 0.148°, Ω_d = Ω̇_d = 0: 21°."""
    exact, backward, zero = (_track(r) for r in ("exact", "backward", "zero"))
    assert exact < 0.3
    assert abs(backward - exact) < 0.02 * exact
    assert zero > 50 * backward


@pytest.mark.parametrize("rotvec", [(np.pi, 0.0, 0.0), (0.0, np.pi, 0.0), (0.0, 0.0, np.pi),
                                    (np.pi / np.sqrt(2), -np.pi / np.sqrt(2), 0.0)])
def test_relative_rotation_vector_at_half_turn(rotvec):
    """At θ = π the skew part vanishes; the axis comes from the symmetric part (no 0/0)."""
    from scipy.spatial.transform import Rotation

    from twinlift.control.attitude import relative_rotation_vector

    A = Rotation.from_rotvec([0.2, -0.1, 0.4]).as_matrix()
    B = A @ Rotation.from_rotvec(rotvec).as_matrix()
    phi = np.array(relative_rotation_vector(A, B))
    assert np.linalg.norm(phi) == pytest.approx(np.pi, abs=1e-7)
    # exp(±phi) is the same half turn: A exp(hat phi) = B
    np.testing.assert_allclose(A @ Rotation.from_rotvec(phi).as_matrix(), B, atol=1e-7)
