"""Singular and invalid situations of the reduced model, each provoked by a constructed scenario.

Every situation must yield its event (kind, time, cable index, value), stop the run at that
step (or, for the non-fatal tension events, record and go on), keep every sample before it, and
survive ``Result.save`` / ``twinlift.load_result`` with no NaN in any stored array. The CLI exits
1 with the event on one line. The table of events is in ``docs/reliability.md``.
"""

from __future__ import annotations

import importlib
import math
import warnings

import h5py
import numpy as np
import pytest

import twinlift as tl
from twinlift.cli import main
from twinlift.control.geometric import control_terms
from twinlift.events import MAX_EVENTS
from twinlift.layout import ERROR_NAMES
from twinlift.reference import sample_reference

series = importlib.import_module("twinlift.engine.series")  # where simulate gets its buffers


@pytest.fixture(autouse=True)
def _quiet_projection():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        yield


def hover(**changes) -> tl.Scenario:
    """The rod hanging level at the origin under both quadrotors, at rest: an equilibrium."""
    base = tl.Scenario.preset("paper-physical").replace({
        "reference": {"position": {"kind": "setpoint", "position": [0.0, 0.0, 0.0]},
                      "attitude": {"kind": "constant", "direction": [1.0, 0.0, 0.0]}},
        "initial": {"x_r": [0.0, 0.0, 0.0], "q_r": [1.0, 0.0, 0.0], "q_1": [0.0, 0.0, -1.0],
                    "q_2": [0.0, 0.0, -1.0]},
        "solver.integrator": "rk4", "solver.dt": 1e-3, "solver.duration": 1.0}, name="hover")
    return base.replace(changes) if changes else base


#: the reference bobs vertically, z = 0.5 sin(6t): its downward acceleration reaches
#: 0.5·36 = 18 m/s² > g, so the desired cable force passes near zero and the predicted
#: tensions of the taut-cable model go negative
BOBBING = {"reference.position": {"kind": "lissajous", "amplitude": [0.0, 0.0, 0.5],
                                  "angular_frequency": [0.0, 0.0, 6.0]}}
#: both cables swing inwards at 2 rad/s: the quadrotors approach to 1.76 m, then separate
SWINGING = {"initial.omega_1": [0.0, 2.0, 0.0], "initial.omega_2": [0.0, -2.0, 0.0]}


def separation(res: tl.Result) -> np.ndarray:
    quads = res.quad_positions
    return np.linalg.norm(quads[:, 1] - quads[:, 0], axis=1)


def stiff_euler(**changes) -> tl.Scenario:
    """The paper run with k_x = 1e4 under Euler at h = 0.01 s: numerically unstable."""
    return tl.Scenario.preset("paper-physical").replace(
        {"gains.k_x": 1e4, "solver.dt": 0.01, "solver.duration": 5.0, **changes})


# name -> (scenario, kind, index or None, whether the stopping sample is recorded)
FATAL = {
    "cable_force_singular": (lambda: hover(**BOBBING, **{"controller.min_cable_force": 0.5}),
                             "cable_force_singular", 1, False),
    "quadrotors_too_close": (lambda: hover(**SWINGING, **{"solver.min_separation": 1.8}),
                             "quadrotors_too_close", 0, True),
    "diverged": (lambda: stiff_euler(**{"gains.k_x": 1e3}), "diverged", None, True),
    "non_finite_control": (lambda: stiff_euler(**{"solver.divergence_limit": 1e308}),
                           "non_finite", 1, False),
    "non_finite_tension_at_start": (
        lambda: hover(**{"disturbance.rod_force": {"kind": "constant", "bound": 1e308},
                         "solver.divergence_limit": 1e308}), "non_finite", 2, False),
}


@pytest.fixture(scope="module", params=sorted(FATAL))
def stopped(request):
    make, kind, index, recorded = FATAL[request.param]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        sc = make()
        return sc, tl.simulate(sc, progress=False), kind, index, recorded


def test_the_event_stops_the_run_at_its_step(stopped):
    sc, res, kind, index, recorded = stopped
    assert res.status == "stopped" and not res.ok
    fatal = [e for e in res.events if e.fatal]
    assert len(fatal) == 1 and res.events[-1] is fatal[0]
    event = fatal[0]
    assert event.kind == kind
    if index is not None:
        assert event.index == index
    assert event.time == event.step * sc.solver.dt
    # "recorded": the sample at which the event is detected is kept (it is finite and valid);
    # otherwise the sample could not be computed and the run holds the samples before it
    assert res.t.size == (event.step + 1 if recorded else event.step)
    np.testing.assert_array_equal(res.t, np.arange(res.t.size) * sc.solver.dt)
    assert kind.split("_")[0] in event.message.replace("non-finite", "non_finite")
    assert res.failure_message() == event.message and "\n" not in event.message


def test_the_partial_archive_holds_exactly_the_samples_before_it(stopped, tmp_path):
    sc, res, *_ = stopped
    path = res.save(tmp_path / "run.h5")
    back = tl.load_result(path)
    for name in ("t", "state", "inputs", "tensions", "error_array", "reference_array"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
        assert getattr(back, name).shape[0] == res.t.size
    assert same_events(back.events, res.events) and back.status == "stopped"
    with h5py.File(path, "r") as f:
        assert bool(f.attrs["partial"]) is True and f.attrs["status"] == "stopped"
        _assert_every_float_dataset_finite(f)


def test_the_cli_exits_1_with_the_event_on_one_line(stopped, tmp_path, capsys):
    sc, res, *_ = stopped
    if res.t.size == 0:
        pytest.skip("a run stopped at step 0: see test_cli_reports_a_run_stopped_at_step_0")
    path = sc.save(tmp_path / "s.toml")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-figures", "--quiet"]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    # a step-size warning (solver.dt beyond the stability estimate) may come first
    err = [line for line in lines if not line.startswith("twinlift: warning: solver.dt = ")]
    assert len(err) == 1 and err[0].startswith("twinlift: run stopped: "), lines
    assert res.events[-1].message in err[0] and str(out) in err[0]
    back = tl.load_result(out / "run.h5")
    np.testing.assert_array_equal(back.state, res.state)  # the CLI run is the same run


# ------------------------------------------------------------------------------------------
# the value each event reports, checked independently of the kernel's own check
# ------------------------------------------------------------------------------------------


def test_cable_force_event_reports_the_desired_cable_force():
    threshold = 0.5
    sc = hover(**BOBBING, **{"controller.min_cable_force": threshold})
    res = tl.simulate(sc)
    event = res.events[-1]
    k = event.step
    assert k > 100  # the reference's downward acceleration approaches g after ~0.18 s
    # the same trajectory without the check, then |μ̃_j| recomputed at samples k−1 and k
    free = tl.simulate(sc.replace({"controller.min_cable_force": 1e-9}), duration=(k + 1) * 1e-3)
    np.testing.assert_array_equal(free.state[:k], res.state)
    xd, qd = sample_reference(sc.reference, free.t[k - 1:k + 1])
    p, g = sc.params.to_array(), sc.gains.to_array()
    before, at = (control_terms(np.array(free.state[i]), xd[n], qd[n], p, g, 0)
                  for n, i in enumerate((k - 1, k)))
    assert min(before.C1.n, before.C2.n) >= threshold
    assert event.value == pytest.approx(at.C1.n, rel=1e-12) and event.value < threshold


def test_separation_event_reports_the_separation():
    sc = hover(**SWINGING, **{"solver.min_separation": 1.8})
    res = tl.simulate(sc)
    d = separation(res)
    event = res.events[-1]
    assert d[0] == pytest.approx(2.0) and event.step > 10
    assert (d[:-1] >= 1.8).all() and d[-1] < 1.8
    assert event.value == pytest.approx(d[-1], rel=1e-12)


def test_divergence_event_reports_the_error_norm():
    sc = stiff_euler(**{"gains.k_x": 1e3})
    res = tl.simulate(sc)
    event = res.events[-1]
    limit = sc.solver.divergence_limit
    assert (res.error_array[:-1] <= limit).all()
    assert event.value == res.error_array[-1].max() == res.error_array[-1, event.index] > limit
    assert f"|{ERROR_NAMES[event.index]}|" in event.message


def test_non_finite_event_follows_a_finite_blow_up():
    res = tl.simulate(stiff_euler(**{"solver.divergence_limit": 1e308}))
    assert np.isfinite(res.state).all() and res.error_array[-1].max() > 1e30
    assert math.isnan(res.events[-1].value)  # the quantity itself has no value


def test_non_finite_at_step_0_leaves_an_empty_loadable_archive(tmp_path):
    make, *_ = FATAL["non_finite_tension_at_start"]
    res = tl.simulate(make())
    assert res.t.size == 0 and res.events[-1].step == 0
    assert res.summary()["t_final"] is None
    back = tl.load_result(res.save(tmp_path / "run.h5"))
    assert back.t.shape == (0,) and back.state.shape == (0, 24)
    assert same_events(back.events, res.events)


# ------------------------------------------------------------------------------------------
# non-fatal events: negative predicted tension (the taut-cable model is invalid)
# ------------------------------------------------------------------------------------------


def test_negative_tension_is_recorded_at_each_onset_and_end(tmp_path):
    sc = hover(**BOBBING, **{"solver.duration": 3.0})
    res = tl.simulate(sc)
    assert res.status == "completed" and res.t.size == sc.solver.n_steps + 1
    assert all(not e.fatal for e in res.events)
    for j in (1, 2):
        T = res.tensions[:, j - 1]
        negative = T < 0.0
        onsets = np.nonzero(negative & ~np.r_[False, negative[:-1]])[0]
        ends = np.nonzero(~negative & np.r_[False, negative[:-1]])[0]
        assert onsets.size >= 2  # the bobbing takes the cables slack once per period
        got = [(e.kind, e.step) for e in res.events if e.index == j]
        want = sorted([("tension_negative", int(k)) for k in onsets]
                      + [("tension_restored", int(k)) for k in ends], key=lambda x: x[1])
        assert got == want
        for e in res.events:
            if e.index == j:
                assert e.value == T[e.step] and e.time == e.step * sc.solver.dt
    back = tl.load_result(res.save(tmp_path / "run.h5"))
    assert back.events == res.events and back.status == "completed"


def test_the_equilibrium_raises_no_event():
    res = tl.simulate(hover())
    assert res.ok and res.events == ()
    assert np.abs(res.error_array).max() < 1e-12


def test_events_beyond_the_buffer_are_counted(tmp_path):
    # huge cable gains under Euler: the predicted tensions flip sign every few steps
    sc = tl.Scenario.preset("paper-physical").replace(
        {"gains.k_q1": 1e6, "gains.k_q2": 1e6, "solver.dt": 0.01, "solver.duration": 30.0,
         "solver.divergence_limit": 1e300})
    res = tl.simulate(sc)
    # every sign change of a tension is one event: count them independently of the kernel
    negative = res.tensions < 0.0
    total = int((negative[0] != False).sum() + (negative[1:] != negative[:-1]).sum())  # noqa: E712
    assert res.ok and total > MAX_EVENTS
    assert MAX_EVENTS - 1 <= len(res.events) <= MAX_EVENTS  # (one slot may be kept for a stop)
    assert len(res.events) + res.events_dropped == total
    assert res.summary()["events_dropped"] == res.events_dropped
    with h5py.File(res.save(tmp_path / "run.h5"), "r") as f:
        assert f.attrs["events_dropped"] == res.events_dropped


# ------------------------------------------------------------------------------------------
# known gaps (docs/reliability.md): strict xfail, so they fail loudly once fixed
# ------------------------------------------------------------------------------------------


def test_exactly_vanishing_cable_force_is_an_event():
    # no gravity, at rest on the reference: nothing to carry, μ̃_j = 0 exactly
    res = tl.simulate(hover(**{"params.g": 0.0}))
    event = res.events[-1]
    assert (event.kind, event.step, event.index, event.value) == ("cable_force_singular", 0, 1,
                                                                  0.0)
    assert res.t.size == 0


#: both predicted tensions are negative at t = 0 (the reference starts at its fastest downward
#: acceleration, 18 m/s² > g), then the inward swing brings the quadrotors within 1.8 m
EARLY_EVENTS = {**SWINGING, "solver.min_separation": 1.8,
                "reference.position": {"kind": "lissajous", "amplitude": [0.0, 0.0, 0.5],
                                       "angular_frequency": [0.0, 0.0, 6.0],
                                       "phase": [0.0, 0.0, math.pi / 2]}}


class FatalEventLost(AssertionError):
    """The run stopped, but the event that stopped it is not in its events."""


def test_the_small_buffer_case_has_events_before_its_stop():
    """Precondition of the next test: two non-fatal events precede the fatal one."""
    res = tl.simulate(hover(**EARLY_EVENTS))
    *before, stop = res.events
    assert stop.kind == "quadrotors_too_close" and stop.step > 10
    assert len(before) >= 2 and all(not e.fatal and e.step < stop.step for e in before)


def test_the_fatal_event_survives_a_full_event_buffer(monkeypatch):
    real = series.new_event_arrays
    calls = []

    def two_slots():  # a buffer of MAX_EVENTS = 2: full after the two tension events
        calls.append(1)
        return tuple(np.ascontiguousarray(a[:2]) for a in real())

    monkeypatch.setattr(series, "new_event_arrays", two_slots)
    res = tl.simulate(hover(**EARLY_EVENTS))
    assert calls, "simulate no longer takes its buffers from new_event_arrays: update this test"
    assert res.status == "stopped"
    if not res.events or res.events[-1].kind != "quadrotors_too_close":
        raise FatalEventLost(f"stopped, but the events are {[e.kind for e in res.events]}")
    assert res.failure_message() and res.events_dropped >= 1


def test_cli_reports_a_run_stopped_at_step_0(tmp_path, capsys):
    make, *_ = FATAL["non_finite_tension_at_start"]
    path = make().save(tmp_path / "s.toml")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-figures", "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "non-finite tension" in err[0]


def same_events(a, b) -> bool:
    """Events equal field by field, a NaN value (non_finite events) equal to a NaN."""
    def key(e):
        return (*(v for k, v in e.as_dict().items() if k != "value"),
                "nan" if math.isnan(e.value) else e.value)
    return [key(e) for e in a] == [key(e) for e in b]


def _assert_every_float_dataset_finite(f: h5py.File) -> None:
    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and obj.dtype.kind == "f":
            assert np.isfinite(obj[()]).all(), name
    f.visititems(visit)
    events = f["events"][()]
    explained = np.array([k in (b"non_finite", "non_finite") for k in events["kind"]], dtype=bool)
    assert np.isfinite(events["value"][~explained]).all()
