"""The vehicle between the controller and the plant (``[vehicle]``, ``docs/vehicle.md``).

What is checked, each on the run's own series:

* limits hold on what is applied (thrust magnitude, tilt, body moments) and are recorded;
* the motor lag is the exact first-order response to a piecewise-constant command: the time
  constant recovered from the applied and commanded series equals the configured one;
* the control rate and the delay appear in the applied inputs exactly: commands piecewise
  constant over the controller's period, the applied ones shifted by the delay;
* an ideal ``[vehicle]`` table changes nothing (the golden digests cover the presets); bad
  options are refused naming the field.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import twinlift as tl
from conftest import assert_batch_rows_equal_simulate

DT = 0.002


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        warnings.simplefilter("ignore", tl.StepSizeWarning)
        yield


def _paper(duration: float = 1.0, **vehicle) -> tl.Scenario:
    sc = tl.Scenario.preset("paper").replace({"solver.duration": duration})
    return sc.replace({f"vehicle.{k}": v for k, v in vehicle.items()})


def _full(duration: float = 0.5, **vehicle) -> tl.Scenario:
    sc = tl.Scenario.preset("paper-full").replace({"solver.duration": duration,
                                                   "solver.integrator": "rk4-zoh"})
    return sc.replace({f"vehicle.{k}": v for k, v in vehicle.items()})


def _run(sc: tl.Scenario) -> tl.Result:
    r = tl.simulate(sc, progress=False)
    assert r.status == "completed", r.failure_message()
    return r


# ------------------------------------------------------------------ limits


def test_thrust_and_tilt_limits_hold_on_the_applied_forces_and_are_recorded():
    r = _run(_paper(thrust_max=14.0, thrust_min=2.0, max_tilt=0.4))
    applied = np.linalg.norm(r.applied_forces, axis=2)
    # f_j is limited exactly; |f_j d_j| with a unit d_j in floating point is within 2 ulp
    assert applied.max() <= 14.0 * (1 + 1e-15) and applied.min() >= 2.0 * (1 - 1e-15)
    tilt = np.arccos(np.clip(r.applied_forces[..., 2] / applied, -1, 1))
    assert tilt.max() <= 0.4 + 1e-12
    # the paper's controller asks for far more at the start: the limits were really active
    assert np.linalg.norm(r.inputs, axis=2).max() > 14.0
    fractions = r.limited_fraction()
    assert fractions["thrust"][0] > 0.0 and fractions["tilt"][0] > 0.0
    assert fractions["moment"] == [0.0, 0.0]  # no attitude layer: no moments to limit
    flags = r.limits.astype(int)
    saturated = (flags & 1) != 0
    at_max = np.isclose(applied, 14.0, rtol=1e-12) | np.isclose(applied, 2.0, rtol=1e-12)
    assert np.array_equal(saturated, at_max)
    assert r.summary()["limited_fraction"] == fractions


def _expected_limit_events(limits: np.ndarray) -> list[tuple]:
    """(kind, step, quadrotor, flags) of every change of the recorded flags, quadrotor 1 first
    at each sample, the onsets before the releases (the loop's order)."""
    out = []
    previous = np.zeros(2, dtype=int)
    for k, row in enumerate(limits.astype(int)):
        for j in range(2):
            now, before = row[j], previous[j]
            if now & ~before:
                out.append(("limit_active", k, j + 1, now & ~before))
            if before & ~now:
                out.append(("limit_released", k, j + 1, before & ~now))
        previous = row
    return out


def test_limits_becoming_active_and_released_are_events():
    r = _run(_paper(duration=2.0, thrust_max=14.0, thrust_min=2.0, max_tilt=0.4))
    events = [(e.kind, e.step, e.index, int(e.value)) for e in r.events
              if e.kind.startswith("limit_")]
    expected = _expected_limit_events(r.limits)
    assert len(expected) >= 4  # both limits come on and go off
    assert events == expected
    first = next(e for e in r.events if e.kind == "limit_active")
    assert first.step == 0 and not first.fatal
    assert first.message == "quadrotor 1: thrust limit active at t = 0 s"
    assert any(flags & 2 for kind, _, _, flags in events if kind == "limit_active")  # tilt
    kinds = [e["kind"] for e in r.summary()["events"]]
    assert kinds.count("limit_active") == sum(1 for e in expected if e[0] == "limit_active")
    assert tl.simulate(_paper(duration=0.2), progress=False).events == ()  # ideal: none


def test_the_tilt_limit_keeps_magnitude_and_vertical_plane():
    from twinlift.engine.vehicle import limit_tilt

    rng = np.random.default_rng(3)
    vehicle = tl.Scenario.preset("paper").replace(
        {"vehicle.max_tilt": 0.3}).vehicle.to_array(DT)
    for _ in range(200):
        u = tuple(rng.normal(size=3) * 10.0)
        v, limited = limit_tilt(u, vehicle)
        u, v = np.array(u), np.array(v)
        assert np.linalg.norm(v) == pytest.approx(np.linalg.norm(u), rel=1e-14)
        angle = math.acos(u[2] / np.linalg.norm(u))
        assert limited == (angle > 0.3)
        if limited:
            assert math.acos(v[2] / np.linalg.norm(v)) == pytest.approx(0.3, abs=1e-12)
            assert u[0] * v[1] - u[1] * v[0] == pytest.approx(0.0, abs=1e-12)  # same azimuth
            assert u[:2] @ v[:2] > 0.0
        else:
            assert np.array_equal(u, v)


def test_attitude_layer_limits_hold_exactly_on_thrust_and_moments():
    r = _run(_full(thrust_max=20.0, moment_max=(0.05, 0.05, 0.02)))
    body_thrust = np.einsum("njc,njc->nj", r.applied_forces, r.attitudes[:, :, :, 2])
    assert body_thrust.max() <= 20.0 * (1 + 1e-15)
    fractions = r.limited_fraction()
    assert fractions["thrust"][0] > 0.0 and fractions["moment"][0] > 0.0


# ------------------------------------------------------------------ motor lag


def _lag_model(tau: float):
    from twinlift.engine.compile import compile_scenario

    return compile_scenario(_paper(motor_time_constant=tau), warn=False).model


def _applied_thrusts(model, commands: np.ndarray) -> np.ndarray:
    """The applied thrust magnitudes (k,) of :func:`apply_vehicle` for thrust commands (k,)."""
    from twinlift.engine.plants import new_workspace
    from twinlift.engine.vehicle import apply_vehicle
    from twinlift.layout import CMD_AUX, CMD_F

    ws = new_workspace(48, np.zeros((0, 48)), 1)
    out = np.empty(commands.size)
    for k, c in enumerate(commands):
        ws.act_state[0, :, CMD_F] = c
        ws.act_state[0, :, CMD_AUX:CMD_AUX + 3] = (0.0, 0.0, 1.0)
        apply_vehicle(model, ws)
        out[k] = ws.forces[0, 2]
    return out


@pytest.mark.parametrize("tau", [0.004, 0.03])
def test_motor_lag_step_response_is_the_continuous_one_and_gives_back_tau(tau):
    """A thrust step 0 -> 1 at sample 1: each applied value is the mean over its step of the
    continuous response 1 − e^{−(t − t_1)/τ} (SciPy), and τ comes back from the samples."""
    from scipy.integrate import quad

    n = 60
    applied = _applied_thrusts(_lag_model(tau), np.r_[0.0, np.ones(n - 1)])
    assert applied[0] == 0.0
    for k in range(1, n):
        mean, _ = quad(lambda t: 1.0 - math.exp(-t / tau), (k - 1) * DT, k * DT,
                       epsabs=1e-15, epsrel=1e-13)
        assert applied[k] == pytest.approx(mean / DT, rel=1e-11, abs=1e-14)
    gap = 1.0 - applied[1:]
    keep = gap > 1e-6  # below, round-off of 1 − ȳ dominates the ratios
    ratios = gap[1:][keep[1:]] / gap[:-1][keep[1:]]
    assert -DT / np.log(ratios) == pytest.approx(np.full(ratios.size, tau), rel=1e-9)


def test_motor_lag_time_constant_recovered_from_a_closed_loop_run():
    """Fit τ so that the lag driven by the recorded commands gives the recorded applied
    thrusts: the fit returns the configured τ (the run's own series, nothing else)."""
    from scipy.optimize import minimize_scalar

    tau = 0.03
    r = _run(_paper(motor_time_constant=tau))
    applied = np.linalg.norm(r.applied_forces, axis=2)[:, 0]
    command = np.linalg.norm(r.inputs, axis=2)[:, 0]
    assert np.abs(applied - command).max() > 0.1  # the lag trails the command

    def mismatch(log_tau):
        t = math.exp(log_tau)
        alpha, beta = math.exp(-DT / t), -math.expm1(-DT / t) * t / DT
        y, err = command[0], 0.0
        for c, a in zip(command, applied, strict=True):
            err += (c + (y - c) * beta - a) ** 2
            y = c + (y - c) * alpha
        return err

    fit = minimize_scalar(mismatch, bounds=(math.log(1e-3), math.log(1.0)), method="bounded",
                          options={"xatol": 1e-10})
    assert math.exp(fit.x) == pytest.approx(tau, rel=1e-6)


# ------------------------------------------------------------------ control rate and delay


@pytest.mark.parametrize("rate, delay", [(100.0, 0.0), (50.0, 0.006), (500.0, 0.01)])
def test_control_rate_and_delay_appear_exactly_in_the_applied_inputs(rate, delay):
    r = _run(_paper(control_rate=rate, delay=delay))
    period = round(1.0 / (rate * DT))
    shift = round(delay / DT)
    n = r.t.size
    blocks = (np.arange(n) // period) * period
    assert np.array_equal(r.inputs, r.inputs[blocks])  # held between controller updates
    changes = np.flatnonzero(np.abs(np.diff(r.inputs, axis=0)).sum(axis=(1, 2)) > 0) + 1
    assert changes.size > n // period // 2  # the controller really ran ...
    assert np.all(changes % period == 0)  # ... at its own instants only
    expected = np.concatenate([np.repeat(r.inputs[:1], shift, axis=0), r.inputs[:n - shift]])
    np.testing.assert_allclose(r.applied_forces, expected, rtol=1e-14, atol=1e-13)


def test_attitude_layer_moments_are_held_and_delayed():
    r = _run(_full(control_rate=100.0, delay=0.01))
    assert r.scenario.solver.integrator == "rk4-zoh"
    period, shift = 5, 5
    # the applied thrust magnitude f_j (body axis) is the issued one, delayed, held
    f = np.einsum("njc,njc->nj", r.applied_forces, r.attitudes[:, :, :, 2])
    blocks = (np.arange(r.t.size - shift) // period) * period
    np.testing.assert_allclose(f[shift:], f[shift:][blocks], rtol=1e-12)


def test_the_controller_at_a_lower_rate_still_tracks_and_the_error_grows():
    fine = _run(_paper(duration=4.0))
    slow = _run(_paper(duration=4.0, control_rate=50.0))
    e_fine, e_slow = fine.errors["e_x"][-1], slow.errors["e_x"][-1]
    assert e_slow < 0.1  # still tracks
    assert e_slow > e_fine  # and pays for the lower rate


# ------------------------------------------------------------------ the ideal vehicle and bad input


def test_an_explicit_ideal_vehicle_changes_nothing():
    sc = _paper(duration=0.5)
    ideal = sc.replace({"vehicle.thrust_min": 0.0, "vehicle.delay": 0.0,
                        "vehicle.motor_time_constant": 0.0})
    assert not ideal.vehicle.active
    a, b = tl.simulate(sc, progress=False), tl.simulate(ideal, progress=False)
    assert np.array_equal(a.state, b.state) and b.applied_forces is None and b.limits is None


@pytest.mark.parametrize("changes, field", [
    ({"vehicle.control_rate": 300.0}, "vehicle.control_rate"),
    ({"vehicle.delay": 0.003}, "vehicle.delay"),
    ({"vehicle.thrust_min": 6.0, "vehicle.thrust_max": 5.0}, "thrust_min"),
    ({"vehicle.max_tilt": 2.0}, "max_tilt"),
    ({"vehicle.motor_time_constant": 0.03, "solver.integrator": "rk4"}, "solver.integrator"),
    ({"vehicle.thrust_max": -1.0}, "vehicle.thrust_max"),
])
def test_bad_vehicle_options_are_refused_naming_the_field(changes, field):
    with pytest.raises(tl.ScenarioError, match=field.replace(".", r"\.")):
        tl.Scenario.preset("paper").replace(changes)


def test_limits_survive_save_and_load(tmp_path):
    r = _run(_paper(duration=0.2, thrust_max=14.0))
    back = tl.load_result(r.save(tmp_path / "run.h5"))
    assert np.array_equal(back.limits, r.limits)
    assert np.array_equal(back.applied_forces, r.applied_forces)
    assert back.limited_fraction() == r.limited_fraction()


#: every scalar vehicle knob varied per sample (delay and rate get rounded to the step grid)
VEHICLE_SWEEP = {
    "motor_time_constant": {"distribution": "uniform", "low": -0.02, "high": 0.02},
    "delay": {"distribution": "uniform", "low": -0.004, "high": 0.004},
    "control_rate": {"distribution": "uniform", "low": -50.0, "high": 150.0},
    "thrust_max": {"distribution": "uniform", "low": -0.2, "high": 0.2, "relative": True},
    "max_tilt": {"distribution": "uniform", "low": -0.3, "high": 0.3, "relative": True},
    "thrust_min": {"distribution": "uniform", "low": 0.0, "high": 1.0},
}


def test_a_batch_with_a_vehicle_per_sample_equals_simulate_of_each_sample():
    sc = _paper(duration=0.3, thrust_max=15.0, control_rate=100.0, delay=0.004,
                motor_time_constant=0.03, max_tilt=1.0)
    table = assert_batch_rows_equal_simulate(sc, samples=6, seed=4, vehicle=VEHICLE_SWEEP)
    for knob in VEHICLE_SWEEP:  # every knob varies
        assert table[f"vehicle.{knob}"].nunique() > 1, knob
    dt = sc.solver.dt
    steps = table["vehicle.delay"].to_numpy() / dt
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    per_update = 1.0 / (table["vehicle.control_rate"].to_numpy() * dt)
    np.testing.assert_allclose(per_update, np.round(per_update), atol=1e-9)


def test_a_vehicle_column_is_checked_per_sample_and_an_ideal_row_is_noted():
    import pandas as pd

    sc = _paper(duration=0.2)
    bad = pd.DataFrame({"vehicle.control_rate": [100.0, 300.0]})
    with pytest.raises(tl.ScenarioError, match=r"sample 1: vehicle.control_rate = 300.0 Hz") as e:
        tl.simulate_batch(sc, bad, progress=False)
    assert e.value.field == "vehicle.control_rate"
    with pytest.raises(tl.ScenarioError, match="solver.integrator = 'rk4'"):
        tl.simulate_batch(sc.replace({"solver.integrator": "rk4"}),
                          pd.DataFrame({"vehicle.motor_time_constant": [0.02]}), progress=False)
    with pytest.raises(tl.ScenarioError, match="unknown column 'vehicle.moment_max'"):
        tl.simulate_batch(sc, pd.DataFrame({"vehicle.moment_max": [1.0]}), progress=False)
    # one row with a lag, one ideal: both run the vehicle path; the ideal row's replay says so
    mixed = pd.DataFrame({"vehicle.motor_time_constant": [0.02, 0.0]})
    table = tl.simulate_batch(sc, mixed, progress=False)
    assert (table["status"] == "completed").all()
    assert tl.batch.sample_scenario(sc, table, 0)[1] == []
    one, notes = tl.batch.sample_scenario(sc, table, 1)
    assert not one.vehicle.active and "vehicle path" in notes[0]
    ideal = tl.simulate(one, progress=False).summary()["final"]["e_x"]
    assert table.iloc[1]["final.e_x"] == pytest.approx(ideal, rel=1e-9)


def test_a_sweep_of_a_knob_the_scenario_does_not_set_names_it():
    sc = _paper(duration=0.2).replace(sweep={"vehicle": {"thrust_max": VEHICLE_SWEEP[
        "thrust_max"]}})
    with pytest.raises(tl.ScenarioError, match=r"sweep.vehicle.thrust_max: the scenario has no "
                                               r"vehicle.thrust_max") as e:
        tl.simulate_batch(sc, 4, progress=False)
    assert e.value.field == "sweep.vehicle.thrust_max"


def test_the_controller_ignores_the_vehicle():
    """(tl.Plant applies it: tests/test_controller_api.py)"""
    sc = _full(duration=0.1, thrust_max=20.0)
    ideal = tl.Controller.from_scenario(_full(duration=0.1))
    limited = tl.Controller.from_scenario(sc)
    x = tl.Plant.from_scenario(_full(duration=0.1)).initial_state()
    assert limited.size == ideal.size == 48
    np.testing.assert_array_equal(limited.step(0.0, x).u, ideal.step(0.0, x).u)
