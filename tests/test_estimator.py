"""The estimator between the measurement and the law (``[estimator]``, engine/estimator.py)."""

from __future__ import annotations

import numpy as np
import pytest

import twinlift as tl
from conftest import hover_scenario
from twinlift.engine.compile import vehicle_array
from twinlift.engine.estimator import EST_SIZE, estimate
from twinlift.geometry import rotate_about
from twinlift.layout import Q_1, Q_2, Q_R, SENSOR_CHANNELS, V_EST_GAIN, V_R, W_1, W_2, W_R, X_R
from twinlift.vehicle_options import EstimatorOptions, SensorOptions, kalman_gains

pytestmark = pytest.mark.filterwarnings("ignore::twinlift.InitialStateProjectedWarning")


_hover = hover_scenario  # the setpoint hold of conftest.py


def _noise(level: float, seed: int = 3) -> dict:
    return {"sensors": {**{c: {"noise": level} for c in SENSOR_CHANNELS}, "seed": seed}}


def test_the_gains_are_the_limit_of_the_kalman_recursion():
    """K of kalman_gains against the covariance recursion iterated to its fixed point."""
    h, q, s_p, s_r = 0.004, 4.0, 0.003, 0.05
    F = np.array([[1.0, h], [0.0, 1.0]])
    Q = q * np.array([[h**3 / 3, h * h / 2], [h * h / 2, h]])
    R = np.diag([s_p**2, s_r**2])
    P = np.eye(2)
    for _ in range(20000):
        K = P @ np.linalg.inv(P + R)
        P = F @ ((np.eye(2) - K) @ P) @ F.T + Q
    np.testing.assert_allclose(kalman_gains(h, q, s_p, s_r), P @ np.linalg.inv(P + R),
                               rtol=1e-9)
    # an exact channel is trusted: the gain tends to the identity
    np.testing.assert_allclose(kalman_gains(h, q, 0.0, 0.0), np.eye(2), atol=1e-9)


def test_the_gains_solve_the_riccati_equation_and_agree_with_scipy():
    """Random (h, q, σ_p, σ_r) over six decades: the prior covariance behind kalman_gains
    solves its DARE to 1e-14 (relative residual) and the gains equal those of SciPy's
    ``solve_discrete_are`` (whose own residual is up to ~1e-12 here) to 1e-8."""
    from scipy.linalg import solve_discrete_are

    from twinlift.vehicle_options import _riccati_doubling

    rng = np.random.default_rng(11)
    compared = 0
    for _ in range(100):
        h, q = 10 ** rng.uniform(-4, -1), 10 ** rng.uniform(-3, 3)
        s_p, s_r = 10 ** rng.uniform(-6, 0, 2)
        F = np.array([[1.0, h], [0.0, 1.0]])
        Q = q * np.array([[h**3 / 3, h * h / 2], [h * h / 2, h]])
        R = np.diag([s_p**2, s_r**2])
        P = np.array(_riccati_doubling(tuple(F.T.ravel()), tuple(np.linalg.inv(R).ravel()),
                                       tuple(Q.ravel()))).reshape(2, 2)
        residual = F @ P @ F.T - F @ P @ np.linalg.inv(P + R) @ P @ F.T + Q - P
        assert np.abs(residual).max() <= 1e-14 * np.abs(P).max()
        try:
            P_scipy = solve_discrete_are(F.T, np.eye(2), Q, R)
        except ValueError:  # SciPy's QZ reordering gives up on the most ill-conditioned cases
            continue
        compared += 1
        np.testing.assert_allclose(kalman_gains(h, q, s_p, s_r),
                                   P_scipy @ np.linalg.inv(P_scipy + R), rtol=0, atol=1e-8)
    assert compared >= 95


def _kinematic_state(t: float) -> np.ndarray:
    """A reduced state of a rod moving at constant velocity and directions turning at constant
    rates (the estimator's model, exactly): (24,)."""
    x = np.zeros(24)
    v = np.array([0.3, -0.2, 0.1])
    x[X_R:X_R + 3] = np.array([1.0, 2.0, -0.5]) + t * v
    x[V_R:V_R + 3] = v
    for q_slot, w_slot, q0, axis in ((Q_R, W_R, (0, 1, 0), (0.0, 0.0, 0.7)),
                                     (Q_1, W_1, (0, 0, -1), (0.4, 0.0, 0.0)),
                                     (Q_2, W_2, (0, 0, -1), (0.0, -0.5, 0.0))):
        q = np.array(rotate_about(tuple(t * np.array(axis)), tuple(float(c) for c in q0)))
        w = np.array(axis) - np.dot(axis, q) * q  # tangent part: the same motion of q
        assert abs(np.dot(axis, q)) < 1e-12  # axis ⊥ q throughout: a great circle
        x[q_slot:q_slot + 3] = q
        x[w_slot:w_slot + 3] = w
    return x


def test_the_filter_is_exact_on_its_own_model():
    """Exact measurements of a constant-rate motion: every innovation is zero to round-off,
    so the estimate stays on the state (the prediction step is exact)."""
    h = 0.01
    sc = _hover().replace(_noise(0.01)).replace({"estimator": {"kind": "kalman"},
                                                 "vehicle": {"control_rate": 100.0}})
    vehicle = vehicle_array(sc)
    assert vehicle[V_EST_GAIN] > 0.0
    est = np.zeros(EST_SIZE)
    worst = 0.0
    for k in range(200):
        xm = _kinematic_state(k * h)
        estimate(vehicle, est, xm)
        worst = max(worst, np.abs(xm - _kinematic_state(k * h)).max())
    assert worst < 1e-12


def test_the_filter_keeps_directions_unit_and_rates_tangent():
    sc = _hover().replace(_noise(0.05)).replace({"estimator": {"kind": "kalman"}})
    vehicle = vehicle_array(sc)
    rng = np.random.default_rng(0)
    est = np.zeros(EST_SIZE)
    for k in range(100):
        xm = _kinematic_state(0.002 * k)
        xm += 0.05 * rng.standard_normal(24)
        for q_slot, _ in ((Q_R, W_R), (Q_1, W_1), (Q_2, W_2)):
            xm[q_slot:q_slot + 3] /= np.linalg.norm(xm[q_slot:q_slot + 3])
        estimate(vehicle, est, xm)
        for q_slot, w_slot in ((Q_R, W_R), (Q_1, W_1), (Q_2, W_2)):
            q, w = xm[q_slot:q_slot + 3], xm[w_slot:w_slot + 3]
            assert abs(np.linalg.norm(q) - 1.0) < 1e-14 and abs(np.dot(q, w)) < 1e-13


def test_the_estimator_lowers_the_tracking_error_under_noise():
    """Hover with 0.01 of noise on every channel: the rms |e_x| of the last 5 s with the
    filter against without (measured 1.16 mm against 1.53 mm; docs/vehicle.md)."""
    sc = _hover().replace(_noise(0.01))
    raw = tl.simulate(sc, progress=False)
    filtered = tl.simulate(sc.replace({"estimator": {"kind": "kalman"}}), progress=False)
    assert raw.ok and filtered.ok

    def rms(r):
        return np.sqrt(np.mean(r.error_array[r.t >= 5.0, 0] ** 2))

    assert rms(filtered) < rms(raw) / 1.25, (rms(filtered), rms(raw))


def test_options_off_change_nothing_and_bad_options_name_the_field():
    sc = _hover(duration=1.0).replace(_noise(0.01))
    base = tl.simulate(sc, progress=False)
    explicit = tl.simulate(sc.replace({"estimator": {"kind": "none"}}), progress=False)
    np.testing.assert_array_equal(base.state, explicit.state)
    with pytest.raises(tl.ScenarioError, match="estimator.kind"):
        sc.replace({"estimator": {"kind": "ekf"}})
    with pytest.raises(tl.ScenarioError, match="estimator.acceleration_noise"):
        sc.replace({"estimator": {"kind": "kalman", "acceleration_noise": -1.0}})
    with pytest.raises(tl.ScenarioError, match="solver.integrator = 'rk4' with \\[estimator\\]"):
        sc.replace({"solver.integrator": "rk4", "sensors": {}, "estimator": {"kind": "kalman"}})
    with pytest.raises(tl.ScenarioError, match="estimator"):
        tl.Plant.from_scenario(sc.replace({"sensors": {}, "estimator": {"kind": "kalman"}}))
    kalman = sc.replace({"estimator": {"kind": "kalman", "acceleration_noise": 2.5}})
    assert tl.scenario_from_toml(kalman.to_toml()) == kalman
    assert EstimatorOptions().gains(SensorOptions(), 0.002).shape == (3, 4)


def test_a_batch_with_the_estimator_equals_simulate_of_each_sample():
    from conftest import assert_batch_rows_equal_simulate

    sc = _hover(duration=0.5).replace(_noise(2e-3)).replace({"estimator": {"kind": "kalman"}})
    assert_batch_rows_equal_simulate(
        sc, samples=3, seed=5,
        sensors={"noise_scale": {"distribution": "uniform", "low": -0.5, "high": 0.5}})
