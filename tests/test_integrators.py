"""The three closed-loop integrators: order of convergence, the manifold, and a cross-check of
``rk4`` against an independent adaptive integrator (SciPy DOP853) of the continuous closed loop.

Measured on the paper scenario (T = 2 s, projected initial state; reference rk4 at h = 1e-4,
itself converged to 2e-14):

=========  ==================================  ============================  =====
method     h (s)                               max-norm state error at T     slope
=========  ==================================  ============================  =====
euler      0.004, 0.002, 0.001, 0.0005         3.9e-3 ... 4.8e-4             1.002
rk4-zoh    0.004, 0.002, 0.001, 0.0005         3.3e-4 ... 4.1e-5             1.002
rk4        0.02, 0.01, 0.005, 0.0025           9.9e-7 ... 2.3e-10            4.020
=========  ==================================  ============================  =====

The local slopes between neighbouring step sizes are 1.000–1.006 and 4.009–4.034. The bands
below (0.97–1.03, 3.9–4.1) are a few times those deviations.

Manifold: |q| − 1 and ω·q stay below 4.5e-16 over the 20 s paper runs of every method.
rk4 (h = 5e-4) against DOP853 (rtol 1e-12) over 1 s: 1.2e-11 (paper), 7e-12 to 8.2e-11 (random
scenarios with a rotating q̃_r); the difference shrinks by 16 when h is halved, as the rk4 error
should.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import twinlift as tl
from conftest import (
    closed_loop_rhs,
    paper_run,
    random_gains,
    random_params,
    random_reference,
    random_state,
    random_tangent,
    sample,
    unit,
)
from twinlift import layout as L
from twinlift.control.geometric import control_terms

pytestmark = pytest.mark.filterwarnings("ignore::twinlift.InitialStateProjectedWarning")

ORDER_HORIZON = 2.0  # s
REFERENCE_STEP = 1e-4  # s, rk4
STEPS = {
    "euler": (0.004, 0.002, 0.001, 0.0005),
    "rk4-zoh": (0.004, 0.002, 0.001, 0.0005),
    "rk4": (0.02, 0.01, 0.005, 0.0025),
}
ORDER_BANDS = {"euler": (0.97, 1.03), "rk4-zoh": (0.97, 1.03), "rk4": (3.9, 4.1)}


@pytest.fixture(scope="module", params=["paper", "paper-physical"])
def reference_final_state(request):
    run = paper_run(request.param, integrator="rk4", dt=REFERENCE_STEP, duration=ORDER_HORIZON)
    assert run.ok and abs(run.t[-1] - ORDER_HORIZON) < 1e-12
    return request.param, run.state[-1]


@pytest.mark.parametrize("method", ["euler", "rk4-zoh", "rk4"])
def test_order_of_convergence(method, reference_final_state):
    preset, x_ref = reference_final_state
    steps = np.array(STEPS[method])
    errors = []
    for h in steps:
        run = paper_run(preset, integrator=method, dt=float(h), duration=ORDER_HORIZON)
        assert run.ok and abs(run.t[-1] - ORDER_HORIZON) < 1e-12
        errors.append(np.abs(run.state[-1] - x_ref).max())
    errors = np.array(errors)
    # the reference must be far more accurate than the finest run
    assert errors.min() > 100 * 2e-14
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    local = np.diff(np.log(errors)) / np.diff(np.log(steps))
    lo, hi = ORDER_BANDS[method]
    assert lo <= slope <= hi, (slope, errors)
    assert np.all((lo <= local) & (local <= hi)), (local, errors)


def test_held_control_is_more_accurate_than_euler_but_same_order():
    """rk4-zoh integrates the plant exactly to O(h^4); only the held input is O(h): its error
    constant is much smaller than Euler's (measured 12x at every h)."""
    for h in STEPS["euler"]:
        e = paper_run("paper", integrator="euler", dt=h, duration=ORDER_HORIZON).state[-1]
        z = paper_run("paper", integrator="rk4-zoh", dt=h, duration=ORDER_HORIZON).state[-1]
        x = paper_run("paper", integrator="rk4", dt=REFERENCE_STEP,
                      duration=ORDER_HORIZON).state[-1]
        assert np.abs(z - x).max() < np.abs(e - x).max() / 5


@pytest.mark.parametrize("method", ["euler", "rk4-zoh", "rk4"])
def test_unit_vectors_and_tangency_kept_over_the_paper_run(method):
    run = paper_run("paper", integrator=method)
    assert run.ok and run.t[-1] == pytest.approx(20.0)
    for iq, iw in L.SPHERE_PAIRS:
        q, w = run.state[:, iq:iq + 3], run.state[:, iw:iw + 3]
        assert np.abs(np.linalg.norm(q, axis=1) - 1.0).max() < 1e-13
        assert np.abs(np.sum(q * w, axis=1)).max() < 1e-13


# --------------------------------------------------------------------------------------------
# rk4 (continuous control) against DOP853 on the same closed loop
# --------------------------------------------------------------------------------------------


def random_scenario(seed):
    """Random parameters, gains, a sum-of-sines x_d and a rotating q̃_r; start near them."""
    rng = np.random.default_rng(4400 + seed)
    p, g, ref = random_params(rng), random_gains(rng), random_reference(rng)
    xd, qd = sample(ref, 0.0)
    x0 = random_state(rng, x_near=xd[0], q_near=qd[0])
    # cables within ~11° of their desired directions, so that they start taut
    terms = control_terms(x0, xd, qd, p, g, L.FF_EXACT)
    for (iq, iw), cable in (((L.Q_1, L.W_1), terms.C1), ((L.Q_2, L.W_2), terms.C2)):
        q_tilde = np.array(cable.q_tilde)
        x0[iq:iq + 3] = unit(q_tilde + random_tangent(rng, q_tilde, 0.2))
        x0[iw:iw + 3] -= (x0[iw:iw + 3] @ x0[iq:iq + 3]) * x0[iq:iq + 3]
    changes = {"reference": ref, "solver.integrator": "rk4"}
    changes.update({f"params.{k}": float(p[i]) for k, i in L.PARAM_FIELDS.items()})
    changes.update({f"gains.{k}": float(g[i]) for k, i in L.GAIN_FIELDS.items()})
    changes.update({f"initial.{k}": x0[i:i + 3].tolist() for k, i in L.STATE_FIELDS.items()})
    return tl.Scenario.preset("paper").replace(changes, name=f"random-{seed}")


def dop853_states(scenario, x0, t_eval):
    f = closed_loop_rhs(scenario.reference, scenario.params.to_array(),
                        scenario.gains.to_array())
    sol = solve_ivp(f, (0.0, t_eval[-1]), x0, method="DOP853", rtol=1e-12, atol=1e-14,
                    t_eval=t_eval)
    assert sol.success, sol.message
    return sol.y.T


@pytest.mark.parametrize("which", ["paper", "random-0", "random-1", "random-2"])
def test_rk4_matches_dop853(which):
    """Over 1 s: rk4 at h = 5e-4 agrees with DOP853 to < 3e-10 at every 0.05 s (measured
    1.2e-11 paper, up to 8.2e-11 random), and the difference at h = 1e-3 is 16x larger
    (measured 15.6-16.5): 4th order against an independent integrator."""
    if which == "paper":
        scenario = tl.Scenario.preset("paper")
    else:
        scenario = random_scenario(int(which.split("-")[1]))
    diffs = []
    for h in (1e-3, 5e-4):
        run = tl.simulate(scenario, integrator="rk4", dt=h, duration=1.0)
        assert run.ok and run.tensions.min() > 0.0
        stride = int(round(0.05 / h))
        exact = dop853_states(scenario, run.state[0], run.t[::stride])
        diffs.append(np.abs(exact - run.state[::stride]).max())
    assert diffs[1] < 3e-10, diffs
    assert 14.0 < diffs[0] / diffs[1] < 18.0, diffs
