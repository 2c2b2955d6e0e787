"""What the controller measures (``[sensors]``, ``docs/vehicle.md``).

Checked: the noise streams are standard normal, independent across channels and instants, with
the configured deviations (compiled helpers at many instants); directions stay unit and rates
tangent; exact sensors change nothing; a seed gives the same bits in ``simulate`` and in every
row of ``simulate_batch``; the ultimate tracking error grows linearly with the noise level
(log–log slope 1); the recorded error norms are those of the true state.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import twinlift as tl
from conftest import assert_batch_rows_equal_simulate, hover_scenario
from twinlift.disturbances import counter_key
from twinlift.engine.compile import vehicle_array
from twinlift.engine.sensors import SENSOR_STREAM, measure_with_noise, standard_normal3
from twinlift.layout import Q_1, Q_2, Q_R, SENSOR_CHANNELS, V_R, W_1, W_2, W_R, X_R


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        yield


def _all_channels(noise: float = 0.0, bias: float = 0.0, seed: int = 7) -> dict:
    return {"sensors": {**{name: {"noise": noise, "bias": bias} for name in SENSOR_CHANNELS},
                        "seed": seed}}


_hover = hover_scenario  # the setpoint hold of conftest.py


def test_the_streams_are_independent_standard_normals():
    draws = np.array([standard_normal3(np.uint64(counter_key(3, SENSOR_STREAM, c, k)))
                      for c in range(4) for k in range(5000)]).reshape(4, 5000, 3)
    flat = draws.reshape(-1, 3)
    assert np.abs(flat.mean(axis=0)).max() < 0.03  # 20000 draws: std of the mean 0.007
    assert np.abs(flat.std(axis=0) - 1.0).max() < 0.03
    corr = np.corrcoef(np.concatenate([draws[c] for c in range(4)], axis=1).T)
    assert np.abs(corr - np.eye(12)).max() < 0.05  # no correlation across axes or channels
    lagged = np.corrcoef(draws[0, :-1, 0], draws[0, 1:, 0])[0, 1]
    assert abs(lagged) < 0.05  # white in time
    # the Gaussian tail (the Box-Muller radius), not a uniform's: P(|g| > 3) = 0.27 %
    assert 0.0015 < np.mean(np.abs(flat) > 3.0) < 0.0045


def test_measurement_errors_have_the_configured_deviations_and_keep_the_manifold():
    sc = _hover().replace({"sensors": {"position": {"noise": 0.01}, "velocity": {"bias": 0.2},
                                       "rod_direction": {"noise": 0.02},
                                       "cable_rate": {"noise": 0.5}, "seed": 11}})
    vehicle = vehicle_array(sc)
    x = sc.initial.to_array()
    x[W_R:W_R + 3] = [0.3, 0.0, -0.1]  # tangent to q_r = e_2
    n = 4000
    out = np.empty((n, x.size))
    for k in range(n):
        out[k] = x
        measure_with_noise(vehicle, k, out[k])
    err = out - x
    assert np.abs(err[:, X_R:X_R + 3].std(axis=0) / 0.01 - 1.0).max() < 0.06
    # a bias: the same offset at every instant, of the size drawn once
    assert np.ptp(err[:, V_R:V_R + 3], axis=0).max() == 0.0
    assert 0.0 < np.abs(err[0, V_R:V_R + 3]).max() < 1.0
    q = out[:, Q_R:Q_R + 3]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    angle_x = np.arcsin(np.clip(q[:, 0], -1, 1))  # turned about the two tangent axes of e_2
    assert abs(angle_x.std() / 0.02 - 1.0) < 0.06 and np.abs(q[:, 1] - 1.0).max() < 1e-2
    for q_slot, w_slot in ((Q_R, W_R), (Q_1, W_1), (Q_2, W_2)):
        dots = np.einsum("ij,ij->i", out[:, q_slot:q_slot + 3], out[:, w_slot:w_slot + 3])
        assert np.abs(dots).max() < 1e-14  # angular velocities tangent
    assert err[:, W_1:W_1 + 3].std() > 0.3 and err[:, W_2:W_2 + 3].std() > 0.3
    c = np.corrcoef(err[:, W_1], err[:, W_2])[0, 1]
    assert abs(c) < 0.1  # each cable draws its own noise
    np.testing.assert_array_equal(err[:, Q_1:Q_1 + 3], 0.0)  # unconfigured channels exact


def test_exact_sensors_change_nothing_and_the_seed_fixes_the_run():
    sc = _hover(duration=2.0).replace({"solver.integrator": "euler"})
    base = tl.simulate(sc, progress=False)
    explicit = tl.simulate(sc.replace(_all_channels(0.0)), progress=False)
    np.testing.assert_array_equal(explicit.state, base.state)
    noisy = sc.replace(_all_channels(1e-3))
    a, b = tl.simulate(noisy, progress=False), tl.simulate(noisy, progress=False)
    np.testing.assert_array_equal(a.state, b.state)
    assert not np.array_equal(a.state, base.state)
    other = tl.simulate(noisy.replace({"sensors.seed": 8}), progress=False)
    assert not np.array_equal(other.state, a.state)


def test_sensors_on_the_elastic_plant_with_the_attitude_layer():
    """paper-full (rk4-zoh): the measurement the law sees comes from the cable geometry of the
    elastic plant, the attitude layer reads its own states; noise changes the run, the recorded
    errors stay smooth functions of the true state (their first samples equal the exact run's:
    the first command is applied only after the first sample is recorded)."""
    sc = tl.Scenario.preset("paper-full").replace({"solver.integrator": "rk4-zoh",
                                                   "solver.duration": 0.5})
    exact = tl.simulate(sc, progress=False)
    noisy = tl.simulate(sc.replace(_all_channels(1e-3)), progress=False)
    assert exact.ok and noisy.ok
    np.testing.assert_array_equal(noisy.error_array[0], exact.error_array[0])
    assert not np.array_equal(noisy.plant_state[-1], exact.plant_state[-1])
    gap = np.abs(noisy.error_array - exact.error_array).max()
    assert 1e-6 < gap < 0.1  # a millimetre of noise moves the rod, but only a little


def test_a_batch_with_sensors_per_sample_equals_simulate_of_each_sample():
    """Each sample its own noise scale and noise seed; a sample replays with ``simulate``."""
    sc = _hover(duration=0.5).replace(_all_channels(2e-3, 1e-3))
    table = assert_batch_rows_equal_simulate(
        sc, samples=4, seed=2,
        sensors={"noise_scale": {"distribution": "uniform", "low": -1.0, "high": 1.0}})
    assert table["sensors.seed"].nunique() == 4
    ratio = table["sensors.position.noise"] / table["sensors.velocity.bias"]
    np.testing.assert_allclose(ratio, 2.0, rtol=1e-15)  # one scale for every channel
    assert table["sensors.position.noise"].nunique() == 4


def test_shared_sensor_seeds_keep_the_scenarios_seed():
    from twinlift.sampling import SweepSpec, draw_samples

    sc = _hover(duration=0.5).replace(_all_channels(2e-3))
    spec = SweepSpec.model_validate({"sensors": {"seeds": "shared"}, **{
        "params": {"m_r": {"distribution": "uniform", "low": -0.1, "high": 0.1}}}})
    assert "sensors.seed" not in draw_samples(spec, 3, scenario=sc)
    per_sample = draw_samples(SweepSpec(), 3, scenario=sc)["sensors.seed"].to_numpy()
    assert len(set(per_sample)) == 3 and (per_sample < 2**53).all()
    with pytest.raises(tl.ScenarioError, match="sweep.sensors.noise_scale"):
        draw_samples(SweepSpec.model_validate({"sensors": {"noise_scale": {
            "distribution": "uniform", "low": 0.0, "high": 1.0}}}), 2, scenario=_hover(0.5))


def test_the_ultimate_error_grows_linearly_with_the_noise_level():
    """rms |e_x| over the last 5 s of a 10-s hover against the noise std on every channel:
    log-log slope 1 from 1e-5 to 1e-3 (measured 1.002; the closed loop is linear at these
    amplitudes: at 1e-2, with angles of 0.01 rad, the error is 35 % above the line), and the
    recorded errors are the true state's (without noise they are exactly zero here)."""
    sc = _hover()
    quiet = tl.simulate(sc, progress=False)
    assert quiet.error_array[:, 0].max() < 1e-12
    levels = np.array([1e-5, 1e-4, 1e-3])
    rms = []
    for level in levels:
        r = tl.simulate(sc.replace(_all_channels(level)), progress=False)
        assert r.ok
        tail = r.error_array[r.t >= 5.0, 0]
        rms.append(np.sqrt(np.mean(tail**2)))
    slope = np.polyfit(np.log(levels), np.log(rms), 1)[0]
    assert slope == pytest.approx(1.0, abs=0.03), (slope, rms)
    assert rms[0] > 1e-7  # the noise reaches the rod


def test_bad_sensor_options_and_unsupported_engines_name_the_field():
    sc = _hover(duration=0.2)
    with pytest.raises(tl.ScenarioError) as info:
        sc.replace({"sensors.position.noise": -1.0})
    assert info.value.field == "sensors.position.noise"
    with pytest.raises(tl.ScenarioError, match="rk4") as info:
        sc.replace({"solver.integrator": "rk4", "sensors.position.noise": 0.01})
    noisy = sc.replace({"sensors.position.noise": 0.01})
    with pytest.raises(tl.ScenarioError) as info:
        tl.Plant.from_scenario(noisy)
    assert info.value.field == "sensors"
    # the controller alone reads the state it is given
    x = tl.Plant.from_scenario(sc).initial_state()
    np.testing.assert_array_equal(tl.Controller.from_scenario(noisy).step(0.0, x).u,
                                  tl.Controller.from_scenario(sc).step(0.0, x).u)


def test_the_gym_environment_refuses_a_vehicle_and_sensors():
    pytest.importorskip("gymnasium")
    from twinlift.gym.env import _check_supported

    sc = tl.Scenario.preset("paper")
    _check_supported(sc)
    for changes, field in (({"sensors.position.noise": 0.01}, "sensors"),
                           ({"vehicle.thrust_max": 30.0}, "vehicle")):
        with pytest.raises(tl.ScenarioError) as info:
            _check_supported(sc.replace(changes))
        assert info.value.field == field


def test_sensors_survive_toml():
    sc = _hover(duration=0.2).replace(_all_channels(0.01, 0.002, seed=5))
    back = tl.scenario_from_toml(sc.to_toml())
    assert back.sensors == sc.sensors and back.sensors.active


def test_a_noisy_run_that_loses_a_direction_stops_with_an_event():
    """paper-full (rk4-zoh) with 0.0175 of noise on every channel, seed 0: on this machine at
    t = 10.445 s a desired direction is the unit vector of a zero vector. The run (and the same
    row of a batch) must end with an event and keep its samples, not raise out of the kernel."""
    import pandas as pd

    sc = tl.Scenario.preset("paper-full").replace({"solver.integrator": "rk4-zoh"})
    noisy = sc.replace(_all_channels(0.0175, seed=0))
    r = tl.simulate(noisy, progress=False)
    assert r.status in ("completed", "stopped")
    assert np.isfinite(r.state).all() and r.t[-1] > 1.0
    if r.status == "stopped":
        from twinlift.events import EVENT_KINDS

        assert r.events[-1].kind in {kind for kind, fatal in EVENT_KINDS.values() if fatal}
    row = pd.DataFrame({**{f"sensors.{c}.noise": [0.0175] for c in SENSOR_CHANNELS},
                        "sensors.seed": [0]})
    table = tl.simulate_batch(sc, row, progress=False)
    assert table["status"].iloc[0] == r.status
    assert table["n_samples"].iloc[0] == r.t.size


def test_the_attitude_measurement_is_a_body_frame_rotation_and_noisy_rates():
    """measure_attitude: R exp(hat e) (SciPy's rotation) and Ω + e_Ω, with e, e_Ω the streams of
    quadrotor j's channels; other quadrotors and instants draw other numbers."""
    from scipy.spatial.transform import Rotation as Rot

    from twinlift.engine.sensors import channel_error, measure_attitude

    sc = tl.Scenario.preset("paper-full").replace({
        "solver.integrator": "rk4-zoh",
        "sensors": {"attitude": {"noise": 0.02, "bias": 0.01}, "body_rate": {"noise": 0.1}}})
    vehicle = vehicle_array(sc)
    R = Rot.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    Omega = (0.4, -1.0, 0.2)
    out = np.empty((3, 3))
    for j, instant in ((1, 0), (2, 0), (1, 7)):
        rates = measure_attitude(vehicle, instant, j, R, Omega, out)
        e = np.array(channel_error(vehicle, 40 + j, 6, instant))
        np.testing.assert_allclose(out, R @ Rot.from_rotvec(e).as_matrix(), atol=1e-14)
        e_w = np.array(channel_error(vehicle, 44 + j, 7, instant))
        np.testing.assert_allclose(rates, np.array(Omega) + e_w, atol=0.0)
        assert 0.0 < np.linalg.norm(e) < 0.2 and 0.0 < np.linalg.norm(e_w)
    assert not np.allclose(channel_error(vehicle, 41, 6, 0), channel_error(vehicle, 42, 6, 0))


def test_attitude_noise_reaches_the_moments_but_the_thrust_turns_with_the_true_attitude():
    sc = tl.Scenario.preset("paper-full").replace({"solver.integrator": "rk4-zoh",
                                                   "solver.duration": 0.5})
    quiet = tl.simulate(sc.replace({"vehicle.control_rate": 1000.0}), progress=False)
    noisy = tl.simulate(sc.replace({"sensors": {"attitude": {"noise": 0.01},
                                                "body_rate": {"noise": 0.05}}}), progress=False)
    assert quiet.ok and noisy.ok
    assert not np.array_equal(quiet.body_rates, noisy.body_rates)
    # the applied force is f_j R_j e3 with the true attitude of the record
    axis = noisy.attitudes[:, :, :, 2]
    f = noisy.applied_forces
    cos = np.sum(f * axis, axis=-1) / np.linalg.norm(f, axis=-1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)
    # the recorded errors are the true state's: they stay near the quiet run's
    assert np.abs(noisy.error_array - quiet.error_array).max() < 0.05
    # without the attitude layer the two channels act on nothing
    reduced = tl.Scenario.preset("paper").replace({"solver.duration": 0.3,
                                                   "sensors.position.noise": 1e-3})
    a = tl.simulate(reduced, progress=False)
    b = tl.simulate(reduced.replace({"sensors.attitude.noise": 0.05}), progress=False)
    np.testing.assert_array_equal(a.state, b.state)
