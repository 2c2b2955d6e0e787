"""The baseline controllers (``decoupled``, ``lqr``; docs/compare.md) on the engine's plants."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import twinlift as tl
from conftest import near_hover_state
from twinlift.control import geometric
from twinlift.control.decoupled import decoupled_control
from twinlift.control.lqr import (
    CTRL_SIZE,
    _to_chart,
    from_chart,
    lqr_control,
    lqr_design,
)
from twinlift.engine.compile import compile_scenario
from twinlift.errors import ScenarioError
from twinlift.layout import Q_1, Q_2, Q_R, STATE_SIZE, W_1, W_2, W_R, X_R
from twinlift.models.reduced import reduced_rhs

BASELINES = ("decoupled", "lqr", "cooperative")


def hover(kind: str, model: str = "reduced", duration: float = 20.0) -> tl.Scenario:
    """Hold the rod at the origin along e_2 from an offset, tilted start (cables ~12 deg off)."""
    return tl.Scenario.preset("paper").replace({
        "name": f"hover-{kind}", "model": model, "controller.kind": kind,
        "reference": {"position": {"kind": "setpoint", "position": [0.0, 0.0, 0.0]},
                      "attitude": {"kind": "constant", "direction": [0.0, 1.0, 0.0]}},
        "initial": {"x_r": [0.3, -0.2, 0.2], "q_r": [0.1, 1.0, 0.05],
                    "q_1": [0.2, 0.1, -1.0], "q_2": [-0.1, 0.15, -1.0]},
        "solver.integrator": "rk4", "solver.dt": 0.002 if model == "reduced" else 0.001,
        "solver.duration": duration})


def run(sc):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the initial state is projected (E28)
        return tl.simulate(sc)


def setpoint_rows(position=(0.0, 0.0, 0.0), direction=(0.0, 1.0, 0.0)):
    xd = np.zeros((5, 3))
    qd = np.zeros((5, 3))
    xd[0] = position
    qd[0] = direction
    return xd, qd


@pytest.mark.parametrize("kind", BASELINES)
@pytest.mark.parametrize("model", ["reduced", "elastic"])
def test_baseline_stabilises_hover(kind, model):
    result = run(hover(kind, model))
    assert result.ok, result.failure_message()
    start = result.error_array[0]
    final = result.error_array[-1]
    assert start[0] > 0.3 and np.all(final < 0.05), final  # from |e_x| = 0.4 m
    assert final[0] < 0.01 and result.tensions.min() > 0.0


def test_decoupled_is_a_slot_pd_at_random_states():
    """u_j = (m_Q + m_r/2)(ẍ_Qjd + g e_3 − k_x e_Qj − k_v ė_Qj), with the slot above p_jd."""
    rng = np.random.default_rng(7)
    prep = compile_scenario(hover("decoupled"), warn=False)
    p = prep.model.p_ctrl
    m_Q, m_r, L_r, L_c, g = p[0], p[1], p[2], p[3], p[5]
    k_x, k_v = prep.model.gains[0], prep.model.gains[1]
    for _ in range(20):
        x = near_hover_state(rng, 0.3)
        xd = rng.normal(size=(5, 3))
        qd = rng.normal(size=(5, 3))
        qd[0] /= np.linalg.norm(qd[0])
        err = np.zeros(8)
        u_1, u_2, n_1, n_2 = decoupled_control(prep.model, x, xd, qd, err, True)
        for s, iq, iw, u, n in ((-1, Q_1, W_1, u_1, n_1), (1, Q_2, W_2, u_2, n_2)):
            q_r, w_r = x[Q_R:Q_R + 3], x[W_R:W_R + 3]
            x_q = x[X_R:X_R + 3] + s * L_r * q_r - L_c * x[iq:iq + 3]
            v_q = x[3:6] + s * L_r * np.cross(w_r, q_r) - L_c * np.cross(x[iw:iw + 3], x[iq:iq + 3])
            e = x_q - (xd[0] + s * L_r * qd[0] + [0, 0, L_c])
            de = v_q - (xd[1] + s * L_r * qd[1])
            a = xd[2] + s * L_r * qd[2]
            expected = (m_Q + 0.5 * m_r) * (a + [0, 0, g] - k_x * e - k_v * de)
            assert np.allclose(u, expected, rtol=1e-13, atol=1e-12)
            assert n == pytest.approx(np.linalg.norm(expected))
        reference = np.zeros(8)
        geometric.geometric_control(prep.model, x, xd, qd, reference, True)
        assert np.array_equal(err, reference)  # the §4 norms, the geometric design's definitions


@pytest.fixture(scope="module")
def lqr_case():
    sc = hover("lqr")
    return sc, compile_scenario(sc, warn=False), lqr_design(sc, reduced_rhs)


def test_lqr_gain_is_python_controls(lqr_case):
    import control

    sc, prep, design = lqr_case
    K, _, poles = control.lqr(design.A, design.B, design.Q, design.R)
    stored = prep.model.ctrl
    assert stored.shape == (CTRL_SIZE,)
    assert np.array_equal(stored[9:].reshape(6, 18), np.asarray(K))
    # the Riccati solution is stationary: A'P + PA - PBR^-1B'P + Q = 0 for K = R^-1 B'P
    assert np.allclose(np.sort_complex(np.linalg.eigvals(design.A - design.B @ K)),
                       np.sort_complex(poles), atol=1e-9)
    assert np.all(poles.real < 0.0)


def test_lqr_linearisation_matches_the_hover_physics(lqr_case):
    """Spot checks of A, B: ẋ_r = v_r; a vertical thrust on both lifts the rod at 1/(2m_Q+m_r)."""
    _, prep, design = lqr_case
    p = prep.model.p_ctrl
    A, B = design.A, design.B
    assert np.allclose(A[0:3, 3:6], np.eye(3), atol=1e-9)
    assert np.allclose(A[0:3, np.r_[0:3, 6:18]], 0.0, atol=1e-9)
    lift = B[5, 2] + B[5, 5]
    assert lift == pytest.approx(2.0 / (2 * p[0] + p[1]), rel=1e-8)


def test_lqr_closed_loop_linearisation_has_the_designed_poles(lqr_case):
    """Linearise the reduced plant with the compiled law in the loop (chart, central
    differences): its eigenvalues are eig(A − B K)."""
    _, prep, design = lqr_case
    rod = design.basis
    x_r0 = np.array([0.4, -1.0, 2.0])  # hover anywhere: the reference's setpoint
    xd, qd = setpoint_rows(x_r0, rod[0])
    dx = np.empty(STATE_SIZE)
    err = np.zeros(8)

    def zdot(z):
        x = from_chart(z, x_r0, rod)
        u_1, u_2, _, _ = lqr_control(prep.model, x, xd, qd, err, False)
        reduced_rhs(x, u_1, u_2, prep.model.p_ctrl, dx)
        return _to_chart(x, dx, rod)

    h = 1e-6
    closed = np.column_stack([(zdot(h * e) - zdot(-h * e)) / (2 * h) for e in np.eye(18)])
    got = np.sort_complex(np.linalg.eigvals(closed))
    want = np.sort_complex(np.linalg.eigvals(design.A - design.B @ design.K))
    assert np.allclose(got, want, atol=1e-6)


def test_lqr_law_is_hover_minus_k_z_in_the_chart(lqr_case):
    """At random chart points about a setpoint, u = u_h − K z exactly (the law's deviation is
    the chart's inverse)."""
    _, prep, design = lqr_case
    rng = np.random.default_rng(3)
    p = prep.model.p_ctrl
    u_h = np.array([0.0, 0.0, (p[0] + 0.5 * p[1]) * p[5]] * 2)
    x_r0 = np.array([1.0, 2.0, -0.5])
    xd, qd = setpoint_rows(x_r0, design.q_r0)
    for _ in range(20):
        z = rng.normal(size=18) * 0.2
        u_1, u_2, n_1, _ = lqr_control(prep.model, from_chart(z, x_r0, design.basis), xd, qd,
                                       np.zeros(8), False)
        assert np.allclose(np.r_[u_1, u_2], u_h - design.K @ z, rtol=1e-12, atol=1e-10)
        assert n_1 == pytest.approx(np.linalg.norm(u_1))


def test_lqr_refuses_a_vertical_rod_reference():
    sc = hover("lqr").replace({"reference.attitude.direction": [0.0, 0.0, 1.0]})
    with pytest.raises(ScenarioError, match="reference.attitude.*vertical"):
        compile_scenario(sc, warn=False)


def test_lqr_weights_are_validated_and_change_the_gain(lqr_case):
    _, prep, _ = lqr_case
    with pytest.raises(ScenarioError, match="controller.lqr.thrust"):
        hover("lqr").replace({"controller.lqr": {"thrust": -1.0}})
    # accepting 10x the thrust deviation makes thrust 100x cheaper: a stiffer gain
    bold = compile_scenario(hover("lqr").replace({"controller.lqr": {"thrust": 20.0}}),
                            warn=False)
    assert np.abs(bold.model.ctrl[9:]).max() > 2.0 * np.abs(prep.model.ctrl[9:]).max()


def _discrete(sc, period):
    return lqr_design(sc.replace({"solver.dt": period, "controller.lqr": {"discrete": True}}),
                      reduced_rhs)


def test_discrete_lqr_is_dlqr_of_the_zoh_plant(lqr_case):
    """[controller.lqr] discrete: the gain is python-control's dlqr of its c2d (zoh) plant with
    the weights times T, its poles inside the unit circle, and it is what the law runs."""
    import control

    sc, _, continuous = lqr_case
    period = 0.05
    design = _discrete(sc, period)
    plant = control.c2d(control.ss(continuous.A, continuous.B, np.eye(18), 0.0), period, "zoh")
    np.testing.assert_allclose(design.A_d, plant.A, rtol=0, atol=1e-12)
    np.testing.assert_allclose(design.B_d, plant.B, rtol=0, atol=1e-12)
    K, _, poles = control.dlqr(plant.A, plant.B, design.Q * period, design.R * period)
    np.testing.assert_allclose(design.K, K, rtol=1e-9, atol=1e-9)
    assert design.period == period and np.all(np.abs(design.poles) < 1.0)
    closed = design.A_d - design.B_d @ design.K
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(closed)),
                               np.sort_complex(poles), atol=1e-9)
    sampled = sc.replace({"solver.dt": period, "controller.lqr": {"discrete": True}})
    prep = compile_scenario(sampled, warn=False)
    assert np.array_equal(prep.model.ctrl[9:].reshape(6, 18), design.K)


def test_discrete_gain_tends_to_the_continuous_one_at_first_order(lqr_case):
    """K_d(T) = K + O(T): halving the period halves the difference (ratios within 2 ± 0.1)."""
    sc, _, continuous = lqr_case
    gaps = [np.abs(_discrete(sc, T).K - continuous.K).max() for T in (4e-3, 2e-3, 1e-3)]
    assert gaps[0] / gaps[1] == pytest.approx(2.0, abs=0.1)
    assert gaps[1] / gaps[2] == pytest.approx(2.0, abs=0.1)


def test_discrete_lqr_holds_hover_where_the_continuous_gain_diverges():
    """A command held 0.3 s ([vehicle] control_rate = 1/0.3 Hz): the continuous gain's
    sampled loop is unstable (|z| = 3.2, linear) and the run diverges near 1 s; the dlqr gain's
    (|z| <= 0.55) converges to 1e-8 m in 10 s."""
    base = hover("lqr", duration=10.0).replace({"solver.integrator": "euler", "solver.dt": 0.005,
                                                "vehicle.control_rate": 1.0 / 0.3})
    continuous = run(base)
    assert continuous.status == "stopped" and "diverged" in continuous.failure_message()
    discrete = run(base.replace({"controller.lqr": {"discrete": True}}))
    assert discrete.ok, discrete.failure_message()
    assert discrete.error_array[0, 0] > 0.3 and discrete.error_array[-1, 0] < 1e-8


def test_batch_runs_a_baseline_like_simulate():
    """The batch takes any law through the same bound copies as simulate (engine.controllers):
    shown here for lqr (a law with its own data, Model.ctrl) on the reduced plant, and in
    test_cooperative.py for the cooperative law on the elastic plant. Each further law would
    only add ~40 s of cold compile (its metrics loop and row kernels) for the same plumbing."""
    sc = hover("lqr", duration=4.0)
    x0 = np.tile(sc.initial.to_array(), (3, 1))
    x0[:, X_R] += [0.0, 0.2, -0.3]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = tl.simulate_batch(sc, initial_states=x0, progress=False)
    for i in range(3):
        one = run(sc.replace({"initial.x_r": x0[i, X_R:X_R + 3].tolist()}))
        assert table["final.e_x"].iloc[i] == pytest.approx(one.error_array[-1, 0], rel=1e-9,
                                                           abs=1e-12)


@pytest.mark.parametrize("kind", BASELINES)
def test_a_baseline_batch_on_the_paper_setup_flies_the_baseline(kind):
    """Euler on the reduced plant is the lanes kernel's territory, but that kernel flies the
    paper's law only: a baseline's batch runs the shared loop's rows, row for row equal to
    simulate (it once took the lanes kernel and reported the geometric law's metrics)."""
    from conftest import assert_batch_rows_equal_simulate
    from twinlift import batch

    sc = tl.Scenario.preset("paper").replace({"controller.kind": kind, "solver.duration": 2.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        problem = batch.BatchProblem.from_scenario(sc)
    assert not batch.lanes_apply(problem)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert_batch_rows_equal_simulate(sc, samples=2, seed=1)
