"""The paper's simulation (docs/equations.md §8), both presets: "paper" (J_r = 2/3 m_r L_r², what
the
paper's equations use) and "paper-physical" (J_r = m_r L_r²/3).

Measured (both presets agree to the digits shown unless stated):

* euler, h = 0.002, T = 20: final e_x 1.69e-3, e_v 2.57e-3, e_qj 6.1e-4, e_ωj 1.7e-3,
  e_qr, e_ωr ~1e-11; final |z| = 3.994e-3; minimum tension 2.30 N; no events.
* h = 0.001: final |z| = 1.996e-3, ratio 2.001; every O(h) component halves (ratio 2.00).
* rk4 (continuous control), h = 0.002: largest final error e_ωj = 1.6e-10.
* feedforward "none": final e_x = 1.11 m, e_v = 2.62 m/s; e_x never below 0.216 m after
  t = 2 s; max e_x over [15, 20] s is 1.67x that over [4, 6] s, max e_v 1.47x; tensions stay
  positive (min 1.88 N).
* feedforward "no-cable-acceleration": converges to a neighbourhood: largest final error
  e_ωj = 1.01e-2; final e_x 6.06e-3 (3.6x exact), e_qj 3.4e-3 (5.6x), max |z| over [10, 20] s
  1.85e-2 (4.3x exact).
* initial data: ω_r·q̂_r = −0.07269, |q_r| − 1 = +0.004241, |q_1| − 1 = −0.004309,
  |q_2| − 1 = −0.003556.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import twinlift as tl
from conftest import closed_loop_rhs, paper_run, unit
from twinlift import layout as L

PRESETS = ["paper", "paper-physical"]
O_H_ERRORS = ("e_x", "e_v", "e_q1", "e_w1", "e_q2", "e_w2")  # the ones Euler leaves at O(h)

pytestmark = pytest.mark.filterwarnings("ignore::twinlift.InitialStateProjectedWarning")


def final_norm(run):
    return float(np.linalg.norm(run.error_array[-1]))


def window(run, name, start, stop):
    """Largest value of an error norm over ``start <= t <= stop``."""
    mask = (run.t >= start - 1e-9) & (run.t <= stop + 1e-9)
    return float(run.errors[name][mask].max())


@pytest.mark.parametrize("preset", PRESETS)
def test_paper_run_converges(preset):
    run = paper_run(preset)
    summary = run.summary()
    assert run.ok and summary["status"] == "completed" and run.events == ()
    assert summary["integrator"] == "euler" and summary["dt"] == 0.002
    assert summary["t_final"] == pytest.approx(20.0)
    for name, value in summary["final"].items():
        assert value < 5e-3, name
        assert value == run.errors[name][-1]
    assert run.tensions.min() > 0.0
    assert min(summary["tension_min"]) > 0.0


@pytest.mark.parametrize("preset", PRESETS)
def test_halving_the_step_halves_the_final_errors(preset):
    coarse = paper_run(preset)
    fine = paper_run(preset, dt=0.001)
    assert fine.ok and fine.t[-1] == pytest.approx(20.0)
    assert 1.9 < final_norm(coarse) / final_norm(fine) < 2.1
    for name in O_H_ERRORS:
        assert 1.9 < coarse.errors[name][-1] / fine.errors[name][-1] < 2.1, name


@pytest.mark.parametrize("preset", PRESETS)
def test_continuous_control_converges_to_round_off(preset):
    run = paper_run(preset, integrator="rk4")
    assert run.ok and run.tensions.min() > 0.0
    for name, values in run.errors.items():
        assert values[-1] < 1e-8, name


@pytest.mark.parametrize("preset", PRESETS)
def test_without_cable_feedforward_the_loop_does_not_converge(preset):
    """ω̃_j := 0 and ω̃_j' := 0: the rod position error stays O(1 m) and grows after t = 5 s."""
    run = paper_run(preset, feedforward="none")
    assert run.ok and run.tensions.min() > 0.0
    e_x, e_v = run.errors["e_x"], run.errors["e_v"]
    assert e_x[-1] > 0.1
    assert run.errors["e_x"][run.t >= 2.0].min() > 0.1  # never comes near the reference
    i5 = int(np.argmin(np.abs(run.t - 5.0)))
    assert e_x[-1] > e_x[i5] and e_v[-1] > e_v[i5]
    assert window(run, "e_x", 15, 20) > 1.3 * window(run, "e_x", 4, 6)
    assert window(run, "e_v", 15, 20) > 1.3 * window(run, "e_v", 4, 6)


@pytest.mark.parametrize("preset", PRESETS)
def test_without_cable_acceleration_feedforward_a_neighbourhood_is_reached(preset):
    """ω̃_j' := 0, ω̃_j kept: bounded errors, clearly larger than with the exact feed-forward."""
    run = paper_run(preset, feedforward="no-cable-acceleration")
    exact = paper_run(preset)
    assert run.ok and run.tensions.min() > 0.0
    for name, values in run.errors.items():
        assert values[-1] < 0.05, name
        assert window(run, name, 10, 20) < 0.05, name
    for name in ("e_x", "e_q1", "e_w1", "e_q2", "e_w2"):
        assert run.errors[name][-1] > 3.0 * exact.errors[name][-1], name
    z_run = np.linalg.norm(run.error_array[run.t >= 10.0], axis=1).max()
    z_exact = np.linalg.norm(exact.error_array[exact.t >= 10.0], axis=1).max()
    assert z_run > 3.0 * z_exact


# --------------------------------------------------------------------------------------------
# the printed initial data are off the manifold (E28)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", PRESETS)
def test_initial_state_projection_is_reported(preset):
    scenario = tl.Scenario.preset(preset)
    with pytest.warns(tl.InitialStateProjectedWarning) as record:
        run = tl.simulate(scenario, duration=0.01)
    assert len(record) == 1
    message = str(record[0].message)
    for text in ("omega_r.q_r = -0.0727", "|q_r| - 1 = +0.00424", "|q_1| - 1 = -0.00431",
                 "|q_2| - 1 = -0.00356"):
        assert text in message, message
    assert "omega_1" not in message and "omega_2" not in message  # those were tangent already
    # the run starts from the normalised q's and the tangent part of ω_r
    printed = scenario.initial
    x0 = run.state[0]
    q_r = unit(printed.q_r)
    assert np.linalg.norm(q_r) * np.linalg.norm(printed.q_r) - 1.0 == pytest.approx(0.0042410,
                                                                                    abs=1e-7)
    assert np.asarray(printed.omega_r) @ q_r == pytest.approx(-0.072692, abs=1e-6)
    np.testing.assert_allclose(x0[L.Q_R:L.Q_R + 3], q_r, rtol=0, atol=1e-15)
    np.testing.assert_allclose(x0[L.Q_1:L.Q_1 + 3], unit(printed.q_1), rtol=0, atol=1e-15)
    np.testing.assert_allclose(x0[L.Q_2:L.Q_2 + 3], unit(printed.q_2), rtol=0, atol=1e-15)
    w = np.asarray(printed.omega_r)
    np.testing.assert_allclose(x0[L.W_R:L.W_R + 3], w - (w @ q_r) * q_r, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(x0[L.X_R:L.X_R + 3], printed.x_r)


def test_projected_initial_state_is_not_reported_again():
    run = paper_run("paper", duration=0.01)
    on_manifold = tl.Scenario.preset("paper").replace(
        {f"initial.{k}": run.state[0, i:i + 3].tolist() for k, i in L.STATE_FIELDS.items()})
    with warnings.catch_warnings():
        warnings.simplefilter("error", tl.InitialStateProjectedWarning)
        again = tl.simulate(on_manifold, duration=0.01)
    # re-normalising a unit vector may move its last bit; nothing more
    np.testing.assert_allclose(again.state, run.state, rtol=1e-14, atol=1e-15)


def test_unprojected_normal_angular_velocity_is_conserved():
    """§8: without the projection, (ω_r·q_r) q_r is conserved by the continuous closed loop and
    |e_ωr| tends to |ω_r·q_r| = 0.0727 instead of 0 (measured: conserved to 1e-12 over 10 s,
    tangential part 1.2e-5 at t = 10 s; the projected run's |e_ωr| is 8.8e-6 there).

    Measured as well: the rod direction q_r(t) of the two runs is not the same, it differs by up
    to 3e-3 (t ≈ 3 s) before both converge. The normal component is constant, but through
    q̈_r = ω̇_r × q_r + ω_r × q̇_r it adds (ω_r·q_r) q_r × q̇_r to the rod's acceleration, so §8's
    "q̇_r is unaffected" holds at t = 0 only.
    """
    scenario = tl.Scenario.preset("paper")
    projected = paper_run("paper", duration=0.01).state[0]
    unprojected = projected.copy()
    unprojected[L.W_R:L.W_R + 3] = scenario.initial.omega_r  # q's normalised, ω_r as printed
    normal = unprojected[L.W_R:L.W_R + 3] @ unprojected[L.Q_R:L.Q_R + 3]
    assert normal == pytest.approx(-0.072692, abs=1e-6)
    f = closed_loop_rhs(scenario.reference, scenario.params.to_array(),
                        scenario.gains.to_array())
    t_eval = np.linspace(0.0, 10.0, 21)
    sols = [solve_ivp(f, (0.0, 10.0), x0, method="DOP853", rtol=1e-10, atol=1e-12,
                      t_eval=t_eval) for x0 in (projected, unprojected)]
    assert all(sol.success for sol in sols)
    proj, unproj = sols[0].y.T, sols[1].y.T
    q, w = unproj[:, L.Q_R:L.Q_R + 3], unproj[:, L.W_R:L.W_R + 3]
    np.testing.assert_allclose(np.sum(q * w, axis=1), normal, rtol=0, atol=1e-9)
    tangential = w - np.sum(q * w, axis=1)[:, None] * q
    assert np.linalg.norm(tangential[-1]) < 1e-4
    assert abs(np.linalg.norm(w[-1]) - abs(normal)) < 1e-6  # |e_ωr| -> 0.0727 (q̃_r constant)
    assert np.linalg.norm(proj[-1, L.W_R:L.W_R + 3]) < 1e-4  # the projected run: -> 0
    q_gap = np.linalg.norm(proj[:, L.Q_R:L.Q_R + 3] - q, axis=1)
    assert q_gap.max() > 1e-3 and q_gap[-1] < 1e-4
