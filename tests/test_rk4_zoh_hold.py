"""``rk4-zoh`` with the attitude layer holds the thrust magnitudes f_j and the body moments M_j.

A digital flight controller holds f_j and M_j over a control period; the applied force
``f_j R_j(t) e3`` then turns with the body inside the step. The kernel's step is checked against
an independent step written here: the reduced plant of the plain-NumPy baseline
(``benchmarks/numpy_baseline.py``) plus the rigid-body equations Ṙ = R hat(Ω),
J Ω̇ = M − Ω × J Ω, with classical RK4 and f_j, M_j held. Holding the world-frame force instead
(the old behaviour) misses it by orders of magnitude more than round-off. As h → 0 the loop
converges to the continuous closed loop (``rk4`` at a fine step) at first order.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import twinlift as tl
from twinlift.control.attitude import attitude_control, desired_attitude, desired_rates_backward
from twinlift.layout import STATE_FIELDS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import numpy_baseline as nb  # noqa: E402

DT = 1e-3


@pytest.fixture(scope="module")
def scenario():
    """The paper's rod trajectory, reduced plant, attitude layer on (f_j R_j e3 applied)."""
    return tl.Scenario.preset("paper-full").replace({"model": "reduced", "solver.dt": DT})


def _simulate(sc, **overrides):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        return tl.simulate(sc, progress=False, **overrides)


def _hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _state(x):
    v = {name: x[i:i + 3] for name, i in STATE_FIELDS.items()}
    return nb.State(v["x_r"], v["v_r"], v["q_r"], v["omega_r"], [v["q_1"], v["q_2"]],
                    [v["omega_1"], v["omega_2"]])


def _rhs(y, f, M, p, J):
    """y = (reduced state (24,), R (2, 3, 3), Ω (2, 3)) -> its time derivative."""
    x, R, W = y
    u = [f[j] * R[j][:, 2] for j in range(2)]  # the held thrust along the current body axis
    d = nb.reduced_plant(_state(x), u, p)
    dx = np.concatenate([d["x_r_dot"], d["v_r_dot"], d["q_r_dot"], d["omega_r_dot"],
                         d["q_1_dot"], d["omega_1_dot"], d["q_2_dot"], d["omega_2_dot"]])
    dR = np.stack([R[j] @ _hat(W[j]) for j in range(2)])
    dW = np.stack([np.linalg.solve(J, M[j] - np.cross(W[j], J @ W[j])) for j in range(2)])
    return dx, dR, dW


def _rk4(y, f, M, p, J, h, hold_world_force=False):
    R0 = y[1].copy()

    def rhs(z):
        if not hold_world_force:
            return _rhs(z, f, M, p, J)
        # the old hold: the world-frame force f_j R_j(t_k) e3 over the whole step
        dx, _, _ = _rhs((z[0], R0, z[2]), f, M, p, J)
        return (dx, *_rhs(z, f, M, p, J)[1:])

    def add(z, k, a):
        return tuple(zi + a * ki for zi, ki in zip(z, k, strict=True))

    k1 = rhs(y)
    k2 = rhs(add(y, k1, h / 2))
    k3 = rhs(add(y, k2, h / 2))
    k4 = rhs(add(y, k3, h))
    return tuple(yi + h / 6 * (a + 2 * b + 2 * c + d)
                 for yi, a, b, c, d in zip(y, k1, k2, k3, k4, strict=True))


def _retract(y):
    """The kernel's retraction: unit vectors, tangent rates, Gram-Schmidt on the rows of R."""
    x, R, W = (a.copy() for a in y)
    for iq, iw in ((6, 9), (12, 15), (18, 21)):
        x[iq:iq + 3] /= np.linalg.norm(x[iq:iq + 3])
        x[iw:iw + 3] -= (x[iw:iw + 3] @ x[iq:iq + 3]) * x[iq:iq + 3]
    for j in range(2):
        r0 = R[j, 0] / np.linalg.norm(R[j, 0])
        r1 = R[j, 1] - (R[j, 1] @ r0) * r0
        r1 /= np.linalg.norm(r1)
        R[j] = np.stack([r0, r1, np.cross(r0, r1)])
    return x, R, W


def _held_controls(sc, res, k):
    """f_j (from the recorded applied force) and M_j (the attitude law at sample k, with the
    backward-difference desired rates of the desired attitudes at samples k-2, k-1, k)."""
    att = sc.attitude
    b1d = tuple(np.array(att.b1d) / np.linalg.norm(att.b1d))
    J = np.array(sc.params.J_Q, dtype=float)
    f, M = np.empty(2), np.empty((2, 3))
    for j in range(2):
        R_d = [desired_attitude(tuple(res.inputs[i, j]), b1d, np.empty((3, 3)))
               for i in (k - 2, k - 1, k)]
        W_d, W_d_dot = desired_rates_backward(R_d[0], R_d[1], R_d[2], sc.solver.dt)
        R = np.ascontiguousarray(res.attitudes[k, j])
        _, _, f_law, M_j = attitude_control(tuple(res.inputs[k, j]), R,
                                            tuple(res.body_rates[k, j]), R_d[2], W_d, W_d_dot,
                                            J, att.k_R, att.k_Omega, att.eps_R)
        f[j] = res.applied_forces[k, j] @ R[:, 2]
        assert f[j] == pytest.approx(f_law, rel=1e-14)
        M[j] = M_j
    return f, M, J


@pytest.mark.parametrize("k", [2, 40, 150])
def test_a_step_holds_f_and_M_as_an_independent_step_does(scenario, k):
    res = _simulate(scenario, integrator="rk4-zoh", duration=(k + 1) * DT)
    p = nb.Parameters(**{n: getattr(scenario.params, n) for n in ("m_Q", "m_r", "L_r", "L_c",
                                                                     "g")},
                      J_r=scenario.params.rod_inertia)
    f, M, J = _held_controls(scenario, res, k)
    y = (res.state[k].copy(), res.attitudes[k].copy(), res.body_rates[k].copy())
    mine = _retract(_rk4(y, f, M, p, J, DT))
    kernel = (res.state[k + 1], res.attitudes[k + 1], res.body_rates[k + 1])
    deviation = max(np.abs(a - b).max() for a, b in zip(mine, kernel, strict=True))
    assert deviation < 1e-12, deviation
    # the world-frame hold is a different step, far beyond round-off
    old = _retract(_rk4(y, f, M, p, J, DT, hold_world_force=True))
    assert max(np.abs(a - b).max() for a, b in zip(old, kernel, strict=True)) > 1e3 * max(
        deviation, 1e-15)


def test_rk4_zoh_converges_at_first_order_to_the_continuous_loop(scenario):
    sc = scenario.replace({"solver.duration": 0.5})
    fine = _simulate(sc, integrator="rk4", dt=DT / 32)
    errors = []
    for h in (DT, DT / 2, DT / 4):
        res = _simulate(sc, integrator="rk4-zoh", dt=h)
        stride = round(h / (DT / 32))
        errors.append(np.abs(res.state - fine.state[::stride]).max())
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    assert all(1.7 < r < 2.3 for r in ratios), (errors, ratios)
