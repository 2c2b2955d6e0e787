"""Four rotors with control allocation (``[vehicle.rotors]``, ``docs/vehicle.md``).

What is checked:

* the mixer ``(f, M) = A ω²`` against an independent sum of the rotors' forces and moments
  (``r_i × k_f ω_i² e3 + σ_i k_m ω_i² e3``), for both layouts;
* the allocation round trip (f, M) → rotor speeds → (f, M) to round-off when unsaturated;
* saturation: every rotor within its speeds, and the two documented priorities — thrust
  first (roll and pitch scaled, their direction kept) or attitude first (the thrust moved to
  keep roll and pitch) — with yaw last (scaled by the largest feasible factor, so some rotor
  sits on a bound);
* closed-loop runs: recorded speeds within the limits, the rotor flag where a rotor is on a
  bound, rotors that never saturate change the run by round-off only, a batch row equals
  ``simulate`` bit for bit, the series survive save and load, bad options are refused.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import twinlift as tl
from conftest import hover_scenario
from twinlift.engine.compile import vehicle_array_of
from twinlift.engine.vehicle import allocate, rotor_squares, rotor_wrench
from twinlift.vehicle_options import RotorOptions

#: a 0.315 m arm (Lee et al.'s quadrotor, whose inertia J_Q the paper uses), 5 N per rotor at
#: 1100 rad/s, drag-to-thrust ratio 8.004e-4 m (the same vehicle)
K_F = 5.0 / 1100.0**2
ROTORS = {"layout": "x", "arm_length": 0.315, "thrust_coefficient": K_F,
          "drag_coefficient": 8.004e-4 * K_F, "speed_max": 1100.0}


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        yield


def _vehicle(**rotors) -> tuple[RotorOptions, np.ndarray]:
    options = RotorOptions(**{**ROTORS, **rotors})
    vehicle = tl.Scenario.preset("paper").vehicle.model_copy(update={"rotors": options})
    sc = tl.Scenario.preset("paper")
    return options, vehicle_array_of(vehicle, sc.sensors, sc.estimator, sc.solver.dt)


def _wrench_by_forces(options: RotorOptions, squares: np.ndarray) -> np.ndarray:
    """(f, M_x, M_y, M_z) of rotor thrusts k_f ω² e3 at their arms, plus their drag torques."""
    total = np.zeros(4)
    spin = (1.0, -1.0, 1.0, -1.0)
    for theta, s, sigma in zip(options.angles(), squares, spin, strict=True):
        thrust = np.array([0.0, 0.0, options.thrust_coefficient * s])
        arm = options.arm_length * np.array([math.cos(theta), math.sin(theta), 0.0])
        total[0] += thrust[2]
        total[1:] += np.cross(arm, thrust) + np.array([0.0, 0.0, sigma *
                                                       options.drag_coefficient * s])
    return total


def _split(wrench) -> tuple[float, np.ndarray]:
    f, M = wrench
    return f, np.array(M)


@pytest.mark.parametrize("layout", ["x", "+"])
def test_the_mixer_is_the_sum_of_the_rotors_forces_and_moments(layout):
    options, vehicle = _vehicle(layout=layout)
    rng = np.random.default_rng(3)
    for _ in range(20):
        squares = rng.uniform(0.0, 1100.0**2, 4)
        f, M = _split(rotor_wrench(vehicle, tuple(squares)))
        expected = _wrench_by_forces(options, squares)
        np.testing.assert_allclose(np.r_[f, M], expected, rtol=1e-13, atol=1e-13 * expected[0])
    np.testing.assert_allclose(options.mixer() @ squares, expected, rtol=1e-13,
                               atol=1e-13 * expected[0])


@pytest.mark.parametrize("layout", ["x", "+"])
def test_allocation_round_trip_is_exact_to_round_off_when_unsaturated(layout):
    _, vehicle = _vehicle(layout=layout)
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(200):
        f = rng.uniform(4.0, 12.0)
        M = tuple(rng.uniform(-1.0, 1.0, 3) * (0.25, 0.25, 0.002))
        squares, saturated = allocate(vehicle, f, M)
        if saturated:
            continue
        checked += 1
        np.testing.assert_array_equal(squares, rotor_squares(vehicle, f, M))
        f_back, M_back = _split(rotor_wrench(vehicle, squares))
        assert f_back == pytest.approx(f, rel=1e-14)
        np.testing.assert_allclose(M_back, M, rtol=0, atol=1e-14 * f)
        speeds = np.sqrt(squares)
        assert speeds.min() >= 0.0 and speeds.max() <= 1100.0
    assert checked > 150  # the draw is mostly within the rotors' range


def _direction_kept(M_out, M) -> float:
    """cos of the angle between the roll-pitch parts of two moments."""
    return np.dot(M_out[:2], M[:2]) / (np.hypot(*M_out[:2]) * np.hypot(*M[:2]))


@pytest.mark.parametrize("priority", ["thrust", "attitude"])
def test_yaw_gives_way_first(priority):
    _, vehicle = _vehicle(priority=priority)
    f, M = 10.0, (0.2, -0.1, 0.5)  # yaw alone is beyond the rotors' range
    squares, saturated = allocate(vehicle, f, M)
    f_out, M_out = _split(rotor_wrench(vehicle, squares))
    assert saturated
    assert f_out == pytest.approx(f, rel=1e-13)
    np.testing.assert_allclose(M_out[:2], M[:2], rtol=1e-12)
    assert 0.0 < M_out[2] < M[2]
    s_max = 1100.0**2
    assert min(squares) == pytest.approx(0.0, abs=1e-9 * s_max) or \
        max(squares) == pytest.approx(s_max, rel=1e-12)  # the largest yaw that fits


def test_thrust_first_keeps_the_thrust_and_scales_roll_and_pitch():
    _, vehicle = _vehicle(priority="thrust")
    f, M = 6.0, (1.2, -0.8, 0.0)  # roll and pitch beyond what this thrust leaves
    squares, saturated = allocate(vehicle, f, M)
    f_out, M_out = _split(rotor_wrench(vehicle, squares))
    assert saturated
    assert f_out == pytest.approx(f, rel=1e-13)
    assert np.hypot(*M_out[:2]) < np.hypot(*M[:2])
    assert _direction_kept(M_out, M) == pytest.approx(1.0, abs=1e-14)
    assert min(squares) == pytest.approx(0.0, abs=1e-9)


def test_attitude_first_moves_the_thrust_to_keep_roll_and_pitch():
    _, vehicle = _vehicle(priority="attitude")
    s_max = 1100.0**2
    f, M = 6.0, (1.2, -0.8, 0.0)
    squares, saturated = allocate(vehicle, f, M)
    f_out, M_out = _split(rotor_wrench(vehicle, squares))
    assert saturated and f_out > f
    np.testing.assert_allclose(M_out[:2], M[:2], rtol=1e-12)
    # beyond the rotors' whole range: scaled down, the direction kept, both bounds touched
    f, M = 10.0, (6.0, 3.0, 0.05)
    squares, saturated = allocate(vehicle, f, M)
    _, M_out = _split(rotor_wrench(vehicle, squares))
    assert saturated and np.hypot(*M_out[:2]) < np.hypot(*M[:2])
    assert _direction_kept(M_out, M) == pytest.approx(1.0, abs=1e-14)
    assert min(squares) == pytest.approx(0.0, abs=1e-9 * s_max)
    assert max(squares) == pytest.approx(s_max, rel=1e-12)


@pytest.mark.parametrize("priority", ["thrust", "attitude"])
def test_every_allocation_stays_within_the_rotor_speeds(priority):
    _, vehicle = _vehicle(speed_min=200.0, priority=priority)
    rng = np.random.default_rng(7)
    lo, hi = 200.0**2, 1100.0**2
    for _ in range(500):
        f = rng.uniform(0.0, 30.0)
        M = tuple(rng.normal(0.0, (3.0, 3.0, 0.3)))
        squares, saturated = allocate(vehicle, f, M)
        assert min(squares) >= lo and max(squares) <= hi
        inside = lo <= min(rotor_squares(vehicle, f, M)) and max(rotor_squares(vehicle, f, M)) <= hi
        assert saturated == (not inside)


def _hover(offset: float, duration: float = 2.0, **vehicle) -> tl.Scenario:
    sc = hover_scenario(duration).replace({"attitude.enabled": True,
                                           "initial.x_r": [offset, 0.0, 0.0]})
    return sc.replace({f"vehicle.{k}": v for k, v in vehicle.items()})


def test_a_run_keeps_the_rotor_speeds_in_range_flags_saturation_and_still_converges():
    r = tl.simulate(_hover(0.05, rotors=ROTORS), progress=False)
    assert r.ok and r.errors["e_x"][-1] < 1e-3
    speeds = r.rotor_speeds
    assert speeds.shape == (r.t.size, 2, 4)
    assert speeds.min() >= 0.0
    assert speeds.max() <= 1100.0 * (1.0 + 1e-12)  # recomputed from the applied wrench
    at_bound = (speeds.max(axis=2) > 1100.0 * (1.0 - 1e-9)) | (speeds.min(axis=2) < 1e-3)
    flagged = (r.limits.astype(int) & tl.Result.LIMIT_FLAGS["rotor"]) != 0
    assert flagged.any()
    np.testing.assert_array_equal(flagged, at_bound)
    fraction = r.summary()["limited_fraction"]["rotor"]
    assert fraction == pytest.approx(flagged.mean(axis=0).tolist())


def test_rotors_that_never_saturate_change_the_run_by_round_off_only():
    base = _hover(0.005, duration=1.0, motor_time_constant=0.02)  # moments within reach
    plain = tl.simulate(base, progress=False)
    rotors = tl.simulate(base.replace({"vehicle.rotors": ROTORS}), progress=False)
    assert "rotor" not in plain.limited_fraction()
    assert rotors.limited_fraction()["rotor"] == [0.0, 0.0]
    np.testing.assert_allclose(rotors.state, plain.state, rtol=0, atol=1e-10)
    np.testing.assert_allclose(rotors.attitudes, plain.attitudes, rtol=0, atol=1e-10)
    np.testing.assert_allclose(np.linalg.norm(rotors.applied_forces, axis=2),
                               np.linalg.norm(plain.applied_forces, axis=2), rtol=1e-12)


def test_a_batch_with_rotors_equals_simulate_and_the_series_survive_save_and_load(tmp_path):
    sc = _hover(0.05, duration=0.5, rotors=ROTORS)
    r = tl.simulate(sc, progress=False)
    table = tl.simulate_batch(sc, 1, progress=False)
    assert table.iloc[0]["final.e_x"] == r.summary()["final"]["e_x"]
    assert table.iloc[0]["max.e_qr"] == r.summary()["max"]["e_qr"]
    back = tl.load_result(r.save(tmp_path / "rotors.h5"))
    np.testing.assert_array_equal(back.rotor_speeds, r.rotor_speeds)
    np.testing.assert_array_equal(back.limits, r.limits)
    again = tl.scenario_from_toml(sc.to_toml())
    assert again.vehicle.rotors == sc.vehicle.rotors


@pytest.mark.parametrize("changes, message", [
    ({"attitude.enabled": False}, "vehicle.rotors .* needs attitude.enabled = true"),
    ({"vehicle.rotors.speed_min": 1200.0}, "speed_min = 1200.0 must be below speed_max"),
    ({"vehicle.rotors.layout": "h"}, "vehicle.rotors.layout"),
    ({"vehicle.rotors.arm_length": -0.1}, "vehicle.rotors.arm_length"),
])
def test_bad_rotor_options_are_refused_naming_the_field(changes, message):
    with pytest.raises(tl.ScenarioError, match=message):
        _hover(0.05, rotors=ROTORS).replace(changes)
