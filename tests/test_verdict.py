"""The success verdict (twinlift.verdict): what counts as success, its reasons and their times,
one definition for single runs and batch rows, applied (not commanded) inputs."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import twinlift as tl
from twinlift.verdict import REASONS, SuccessCriteria, judge, tilt_degrees, verdict_of

VERDICT_COLUMNS = ("u_peak.u1", "u_peak.u2", "u_peak_commanded.u1", "u_peak_commanded.u2",
                   "tilt_max.q1", "tilt_max.q2", "tilt_time", "slack_time", "limit_time",
                   "thrust_time", "track_time", "failure_time")


def _quiet(func, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return func(*args, progress=False, **kwargs)


def _never(**times):
    q = {k: math.nan for k in ("tilt_time", "slack_time", "limit_time", "thrust_time",
                                "track_time", "fatal_time")}
    q["t_last"] = 10.0
    q.update(times)
    return q


# ------------------------------------------------------------------ judge, without a simulation
def test_a_run_with_nothing_out_of_bounds_succeeds():
    v = verdict_of(judge(_never(), SuccessCriteria(), completed=True, duration=10.0))
    assert v.success and v.failures == () and v.failure == "" and v.failure_time is None
    assert str(v) == "success"


def test_each_reason_is_named_with_its_time():
    q = _never(tilt_time=2.5, slack_time=3.0, thrust_time=0.0, limit_time=9.5, track_time=9.9)
    c = SuccessCriteria(thrust_max=30.0)
    v = verdict_of(judge(q, c, completed=True, duration=10.0))
    assert not v.success
    assert dict(v.failures) == {"tilt": 2.5, "slack": 3.0, "saturated": 9.5, "thrust": 0.0,
                                "tracking": 9.9}
    assert v.failure == "tilt+slack+saturated+thrust+tracking"  # in the order of REASONS
    assert v.failure_time == 0.0


def test_the_final_window_decides_tracking_and_saturation():
    """Out of bounds only before the final window: a success; inside it: a failure."""
    c = SuccessCriteria(window=1.0)
    early = judge(_never(limit_time=8.9, track_time=8.9), c, completed=True, duration=10.0)
    late = judge(_never(limit_time=9.0, track_time=9.0), c, completed=True, duration=10.0)
    assert verdict_of(early).success
    assert verdict_of(late).reasons == ("saturated", "tracking")


def test_a_stopped_run_fails_as_stopped_when_it_stopped_and_is_not_judged_on_tracking():
    v = verdict_of(judge(_never(fatal_time=4.2, track_time=4.2), SuccessCriteria(),
                         completed=False, duration=10.0))
    assert v.failures == (("stopped", 4.2),)


def test_slack_is_no_failure_where_the_scenario_allows_it():
    q = _never(slack_time=1.5)
    assert verdict_of(judge(q, SuccessCriteria(), completed=True, duration=10.0)).reasons == \
        ("slack",)
    assert verdict_of(judge(q, SuccessCriteria(allow_slack=True), completed=True,
                            duration=10.0)).success


def test_judge_is_vectorised_over_rows():
    q = {k: np.array([math.nan, 1.0, math.nan]) for k in ("tilt_time", "slack_time",
                                                          "limit_time", "thrust_time",
                                                          "track_time", "fatal_time")}
    q["t_last"] = np.full(3, 10.0)
    out = judge(q, SuccessCriteria(), completed=np.array([True, True, False]), duration=10.0)
    assert out["success"].tolist() == [True, False, False]
    # limit and track at 1 s are before the final window: no failure of theirs
    assert out["failure"].tolist() == ["", "tilt+slack+thrust", "stopped"]
    assert set(REASONS) <= {k.split(".", 1)[1] for k in out if k.startswith("fail.")}


def test_tilt_degrees_of_the_cosine():
    assert tilt_degrees([1.0, 0.0, -1.0, 1.0 + 1e-15]).tolist() == [0.0, 90.0, 180.0, 0.0]


@pytest.mark.parametrize("changes, field", [
    ({"success.tilt_max": 0.0}, "success.tilt_max"),
    ({"success.tilt_max": 200.0}, "success.tilt_max"),
    ({"success.errors": ["e_z"]}, "success.errors"),
    ({"success.taut_after": -1.0}, "success.taut_after"),
])
def test_bad_criteria_are_refused_naming_the_field(changes, field):
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.preset("paper").replace(changes)
    assert field in str(info.value)


# ------------------------------------------------------------------ one definition: run = row
PAPER_SHORT = {"solver.duration": 4.0}


@pytest.mark.parametrize("integrator, dt", [("euler", 0.002), ("rk4", 0.004)])
def test_a_batch_row_has_the_verdict_of_the_single_run(integrator, dt):
    """Euler runs the lanes kernel, rk4 the one loop's rows: both stream the verdict's
    quantities bit for bit as the single run's series give them."""
    sc = tl.Scenario.preset("paper").replace({**PAPER_SHORT, "solver.integrator": integrator,
                                               "solver.dt": dt, "success.thrust_max": 45.0,
                                               "success.tolerance": 0.2})
    result = _quiet(tl.simulate, sc)
    row = _quiet(tl.simulate_batch, sc).iloc[0]
    summary = result.summary()
    verdict = result.verdict()
    assert not verdict.success and verdict.reasons == ("thrust",)  # the 50 N start
    assert row["failure"] == verdict.failure
    assert bool(row["success"]) == verdict.success
    assert row["failure_time"] == verdict.failure_time
    assert [row["u_peak.u1"], row["u_peak.u2"]] == summary["u_peak"]
    assert [row["u_peak_commanded.u1"], row["u_peak_commanded.u2"]] == \
        summary["u_peak_commanded"]
    assert [row["tilt_max.q1"], row["tilt_max.q2"]] == summary["tilt_max"]
    first_over = np.flatnonzero((result.thrust_norms > 45.0).any(axis=1))[0]
    assert row["thrust_time"] == result.t[first_over]
    assert summary["verdict"]["failure"] == "thrust"


def test_the_paper_run_succeeds_and_its_tilt_is_the_thrust_direction():
    sc = tl.Scenario.preset("paper").replace(PAPER_SHORT)
    result = _quiet(tl.simulate, sc)
    assert result.verdict().success
    u = result.inputs
    expected = np.degrees(np.arccos(u[..., 2] / np.linalg.norm(u, axis=2))).max(axis=0)
    np.testing.assert_allclose(result.summary()["tilt_max"], expected, rtol=1e-12)


def test_a_tight_tilt_bound_fails_at_the_first_sample_beyond_it():
    sc = tl.Scenario.preset("paper").replace({**PAPER_SHORT, "success.tilt_max": 30.0})
    result = _quiet(tl.simulate, sc)
    u = result.inputs
    tilt = np.degrees(np.arccos(u[..., 2] / np.linalg.norm(u, axis=2)))
    first = result.t[np.flatnonzero((tilt > 30.0).any(axis=1))[0]]
    assert dict(result.verdict().failures)["tilt"] == pytest.approx(first, abs=1e-12)
    assert _quiet(tl.simulate_batch, sc).iloc[0]["tilt_time"] == pytest.approx(first, abs=1e-12)


def test_a_tracking_tolerance_the_run_does_not_meet_fails_as_tracking():
    sc = tl.Scenario.preset("paper").replace({**PAPER_SHORT, "success.tolerance": 1e-6})
    result = _quiet(tl.simulate, sc)
    v = result.verdict()
    assert v.reasons == ("tracking",)
    assert dict(v.failures)["tracking"] == pytest.approx(result.t[-1])
    row = _quiet(tl.simulate_batch, sc).iloc[0]
    assert row["failure"] == "tracking" and not row["success"]


def test_a_cable_that_goes_slack_fails_unless_the_scenario_allows_slack():
    """A tension-only rig dropped from rest: the cables go slack (tension 0)."""
    centre = (0.0, 0.0, 0.0)
    sc = tl.Scenario.preset("paper-physical").replace({
        "model": "elastic",
        "initial": {"x_r": centre, "q_r": (0.0, 1.0, 0.0), "q_1": (0.0, 0.0, -1.0),
                    "q_2": (0.0, 0.0, -1.0)},
        "reference.position": {"kind": "setpoint", "position": (0.0, 0.0, -5.0)},
        "reference.attitude": {"kind": "constant", "direction": (0.0, 1.0, 0.0)},
        "cable.tension_only": True, "cable.start": "unstretched", "solver.integrator": "rk4",
        "solver.dt": 5e-4, "solver.duration": 2.0, "success.taut_after": 0.0,
        "success.tolerance": 100.0})
    result = _quiet(tl.simulate, sc)
    slack = np.flatnonzero((result.tensions <= 0.0).any(axis=1))
    assert slack.size, "the drop must go slack for this test to mean anything"
    v = result.verdict()
    assert "slack" in v.reasons
    assert dict(v.failures)["slack"] == pytest.approx(result.t[slack[0]], abs=1e-12)
    assert "slack" not in result.verdict(sc.success.model_copy(
        update={"allow_slack": True})).reasons


# ------------------------------------------------------------------ a flipped vehicle
@pytest.fixture(scope="module")
def flipped():
    """paper-full with a 35 ms motor lag: the quadrotors turn past 90 degrees and the payload
    still ends within the tolerance (issue 26)."""
    sc = tl.Scenario.preset("paper-full").replace({"vehicle.motor_time_constant": 0.035,
                                                    "solver.integrator": "rk4-zoh"})
    return sc, _quiet(tl.simulate, sc)


def test_a_flipped_vehicle_is_a_failure_with_reason_tilt_at_the_time_it_flipped(flipped):
    sc, result = flipped
    assert result.ok
    # the old criterion: every error norm within the tolerance over the final window
    window = result.t >= sc.solver.duration - sc.success.window - 1e-12
    assert (result.error_array[window] <= sc.success.tolerance).all()
    cos = result.attitudes[:, :, 2, 2]
    flips = np.flatnonzero((cos < 0.0).any(axis=1))
    assert flips.size and np.degrees(np.arccos(cos.min())) > 90.0
    v = result.verdict()
    assert not v.success and "tilt" in v.reasons
    assert dict(v.failures)["tilt"] == pytest.approx(result.t[flips[0]], abs=1e-12)


def test_the_batch_sees_the_flip_as_the_single_run_does(flipped):
    sc, result = flipped
    row = _quiet(tl.simulate_batch, sc).iloc[0]
    assert bool(row["converged"])  # what the old verdict called it
    assert not row["success"] and row["failure"] == result.verdict().failure
    assert row["tilt_time"] == dict(result.verdict().failures)["tilt"]
    summary = result.summary()
    assert [row["tilt_max.q1"], row["tilt_max.q2"]] == summary["tilt_max"]
    assert [row["moment_peak.M1"], row["moment_peak.M2"]] == summary["moment_peak"]
    assert [row["u_peak.u1"], row["u_peak.u2"]] == summary["u_peak"]


# ------------------------------------------------------------------ applied moments
def test_applied_moments_are_the_rigid_body_moments_of_the_recorded_rates():
    """Euler on paper-full: Ω_{k+1} = Ω_k + dt J⁻¹ (M_k − Ω_k × J Ω_k), so the recorded moments
    equal J (Ω_{k+1} − Ω_k)/dt + Ω_k × J Ω_k of the recorded rates (to round-off)."""
    sc = tl.Scenario.preset("paper-full").replace({"solver.integrator": "euler",
                                                    "solver.duration": 2.0})
    result = _quiet(tl.simulate, sc)
    J = np.asarray(sc.params.J_Q)
    W = result.body_rates
    dt = sc.solver.dt
    rebuilt = (np.einsum("ab,kjb->kja", J, W[1:] - W[:-1]) / dt
               + np.cross(W[:-1], np.einsum("ab,kjb->kja", J, W[:-1])))
    M = result.applied_moments[:-1]
    scale = np.abs(M).max()
    assert scale > 0.0
    np.testing.assert_allclose(rebuilt, M, atol=1e-9 * scale / dt)
    peak = np.linalg.norm(M, axis=2).max(axis=0)
    np.testing.assert_allclose(np.linalg.norm(rebuilt, axis=2).max(axis=0), peak, rtol=1e-6)
    assert result.summary()["moment_peak"] == pytest.approx(
        np.linalg.norm(result.applied_moments, axis=2).max(axis=0).tolist())


def test_applied_moments_survive_the_archive(tmp_path):
    sc = tl.Scenario.preset("paper-full").replace({"solver.duration": 0.2})
    result = _quiet(tl.simulate, sc)
    back = tl.load_result(result.save(tmp_path / "run.h5"))
    np.testing.assert_array_equal(back.applied_moments, result.applied_moments)
    assert back.summary()["moment_peak"] == result.summary()["moment_peak"]


def test_runs_without_the_attitude_layer_have_no_moments():
    result = _quiet(tl.simulate, tl.Scenario.preset("paper").replace({"solver.duration": 0.1}))
    assert result.applied_moments is None
    assert result.summary()["moment_peak"] == [None, None]


@pytest.mark.parametrize("integrator, rtol", [("rk4-zoh", 5e-3), ("rk4", 3e-2)])
def test_paper_full_peak_moments_are_those_of_the_recorded_rates(integrator, rtol):
    """The paper-full preset: the peak applied moment per quadrotor equals the peak of
    J (Ω_{k+1} − Ω_k)/h + Ω_k × J Ω_k of the recorded rates within the integrator's error.
    rk4-zoh holds M_k over the step (the gap is the gyroscopic term's change, 0.2 %); rk4
    re-evaluates the controller at every stage, so M varies inside the step (2 % at h = 1 ms)."""
    sc = tl.Scenario.preset("paper-full").replace({"solver.integrator": integrator})
    result = _quiet(tl.simulate, sc)
    J = np.asarray(sc.params.J_Q)
    W = result.body_rates
    rebuilt = (np.einsum("ab,kjb->kja", J, W[1:] - W[:-1]) / sc.solver.dt
               + np.cross(W[:-1], np.einsum("ab,kjb->kja", J, W[:-1])))
    peak = np.asarray(result.summary()["moment_peak"])
    np.testing.assert_allclose(np.linalg.norm(rebuilt, axis=2).max(axis=0), peak, rtol=rtol)
    assert peak.min() > 10.0  # a real transient, not a comparison of zeros


def test_every_failure_text_is_one_of_the_fixed_categories():
    """The batch column is a categorical with fixed categories, so any two batch tables (rows
    of one sweep, subsets, threads) have the same dtype and concatenate."""
    from twinlift.verdict import FAILURE_CATEGORIES

    assert len(set(FAILURE_CATEGORIES)) == 2 ** len(REASONS) and FAILURE_CATEGORIES[0] == ""
    times = ("tilt_time", "slack_time", "limit_time", "thrust_time", "track_time")
    rng = np.random.default_rng(0)
    q = {k: np.where(rng.random(200) < 0.5, 9.5, np.nan) for k in times}
    q["fatal_time"] = np.full(200, 3.0)
    q["t_last"] = np.full(200, 10.0)
    out = judge(q, SuccessCriteria(thrust_max=1.0), completed=rng.random(200) < 0.7,
                duration=10.0)
    assert set(out["failure"]) <= set(FAILURE_CATEGORIES)
    assert len(set(out["failure"])) > 10
