"""simulate_batch: the same numbers as simulate, sample by sample; sampling; shared metrics.

Equality is asserted bit for bit (``==``, not a tolerance): each scenario of a batch runs the
same compiled functions in the same order as ``simulate`` (control_terms, the tension solve,
closed_loop_step), on one thread, from the same inputs. The one exception is ``mean.*``, which
is a sequential sum that is compared with NumPy's (also sequential) ``cumsum``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest

import twinlift as tl
from twinlift import batch, metrics
from twinlift.layout import ERROR_NAMES, P_M_R, STATE_SIZE
from twinlift.sampling import (
    InitialVariations,
    ParamPerturbation,
    ParamVariations,
    Perturbation,
    SweepSpec,
    draw_samples,
    sample_seed,
    tilt_direction,
)


@pytest.fixture(autouse=True)
def _quiet_projection():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        yield


def _short(duration=0.4, **changes):
    return tl.Scenario.preset("paper").replace({"solver.duration": duration, **changes})


def _spec(**kw):
    base = dict(
        params=ParamVariations(m_r=ParamPerturbation(distribution="uniform", low=-0.3, high=0.3,
                                                     relative=True, target="both")),
        gains={"k_x": Perturbation(distribution="normal", std=1.0, low=-3.0),
               "k_q1": Perturbation(distribution="uniform", low=-5.0, high=5.0)},
        initial=InitialVariations(cable_angle=0.7, position_offset=0.4, velocity_offset=0.2))
    base.update(kw)
    return SweepSpec(**base)


def _assert_same_as_simulate(row: pd.Series, result: tl.Result):
    s = result.summary()
    assert row["status"] == s["status"]
    assert row["n_samples"] == s["n_samples"]
    for e in ERROR_NAMES:
        assert row[f"final.{e}"] == s["final"][e], e
        assert row[f"max.{e}"] == s["max"][e], e
        mean = np.cumsum(result.errors[e])[-1] / result.t.size
        assert row[f"mean.{e}"] == mean, e
    assert [row["u_peak.u1"], row["u_peak.u2"]] == s["u_peak"]
    assert [row["tension_min.T1"], row["tension_min.T2"]] == s["tension_min"]
    settling = s["settling_time"]
    assert (math.isnan(row["settling_time"]) if settling is None
            else row["settling_time"] == settling)
    negative = [e for e in result.events if e.kind == "tension_negative"]
    assert row["n_tension_negative"] == len(negative)
    assert row["n_events"] == len(result.events)
    fatal = [e for e in result.events if e.fatal]
    if fatal:
        assert row["fatal_event"] == fatal[0].kind
        assert row["fatal_time"] == fatal[0].time
        assert row["fatal_index"] == fatal[0].index
    else:
        assert row["fatal_event"] == "" and math.isnan(row["fatal_time"])


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_each_sample_equals_simulate_alone(integrator):
    sc = _short(**{"solver.integrator": integrator, "solver.duration": 0.6})
    table = batch.simulate_batch(sc, 6, seed=11, spec=_spec())
    assert len(table) == 6 and table.index.name == "sample"
    for row in (0, 3, 5):
        one, notes = batch.sample_scenario(sc, table, row)
        assert notes == []  # target = "both": no mismatch, one scenario reproduces it
        _assert_same_as_simulate(table.iloc[row], tl.simulate(one))


def test_stopped_runs_report_the_same_event_as_simulate():
    sc = _short(0.6, **{"solver.divergence_limit": 1.5})
    table = batch.simulate_batch(sc, 5, seed=2, spec=_spec())
    assert (table["status"] == "stopped").any()
    for row in range(5):
        one, _ = batch.sample_scenario(sc, table, row)
        _assert_same_as_simulate(table.iloc[row], tl.simulate(one))
    assert not table.loc[table["status"] == "stopped", "converged"].any()


def _kernel_series(sc, x0, p_ctrl, p_plant, gains, dist):
    """The time series of simulate's own loop (series recorder) with separate controller and
    plant params."""
    from twinlift.engine.compile import compile_scenario, shared_signals
    from twinlift.engine.loop import run_loop
    from twinlift.engine.plants import REDUCED, new_workspace
    from twinlift.engine.record import new_carry, series_recording
    from twinlift.engine.series import series_arrays
    from twinlift.events import new_event_arrays

    prep = compile_scenario(sc, warn=False)
    n = sc.solver.n_steps
    model = prep.model._replace(p_plant=p_plant, p_ctrl=p_ctrl, gains=gains)
    sig = shared_signals(prep.xd, prep.qd, np.ascontiguousarray(dist), prep.ref_stride)
    out = series_arrays(model, n + 1)
    k, _ = run_loop(REDUCED, model, prep.options, sig, x0.copy(), 0, n + 1,
                    new_workspace(STATE_SIZE, np.zeros((0, STATE_SIZE))), series_recording(out),
                    new_carry(), new_event_arrays())
    states, _, inputs, _, tensions, errors = out[:6]
    return inputs[:k], tensions[:k], errors[:k]


def test_plant_controller_mismatch_equals_the_simulate_kernel():
    sc = _short(0.5)
    spec = _spec(params=ParamVariations(m_r=ParamPerturbation(
        distribution="uniform", low=-0.4, high=0.4, relative=True)))  # plant only
    samples = draw_samples(spec, 3, 5, scenario=sc)
    table = batch.simulate_batch(sc, samples, spec=spec)
    assert "controller.params.m_r" not in table
    problem = batch.BatchProblem.from_scenario(sc)
    arrays = batch.arrays_from_samples(problem, samples)
    assert np.all(arrays.p_ctrl[:, P_M_R] == sc.params.to_array()[P_M_R])
    assert np.all(arrays.p_plant[:, P_M_R] == table["params.m_r"].to_numpy())
    dist = np.zeros((sc.solver.n_steps + 1, 4, 3))
    for i in range(3):
        inputs, tensions, errors = _kernel_series(sc, arrays.x0[i], arrays.p_ctrl[i],
                                                  arrays.p_plant[i], arrays.gains[i], dist)
        row = table.iloc[i]
        assert [row[f"final.{e}"] for e in ERROR_NAMES] == errors[-1].tolist()
        assert [row[f"max.{e}"] for e in ERROR_NAMES] == errors.max(axis=0).tolist()
        assert [row["tension_min.T1"], row["tension_min.T2"]] == tensions.min(axis=0).tolist()
        assert row["u_peak.u1"] == np.linalg.norm(inputs[:, 0], axis=1).max()
    # the mismatch is written as [controller.params]: simulate replays the row exactly
    one, notes = batch.sample_scenario(sc, table, 0)
    assert not notes and one.mismatched
    assert (one.controller_params.to_array() == arrays.p_ctrl[0]).all()
    assert (one.params.to_array() == arrays.p_plant[0]).all()
    res = tl.simulate(one)
    assert [table.iloc[0][f"final.{e}"] for e in ERROR_NAMES] == [
        res.errors[e][-1] for e in ERROR_NAMES]


def test_per_sample_random_disturbances_match_the_kernel_with_the_same_values():
    sc = _short(0.5, **{"disturbance.rod_force": {"kind": "random", "bound": 0.8, "hold": 0.05,
                                                  "seed": 4},
                        "disturbance.cable_1": {"kind": "sinusoidal", "bound": 0.3,
                                                "frequency": 7.0}})
    table = batch.simulate_batch(sc, 4, seed=9, spec=SweepSpec())
    seeds = table["disturbance.seed"].to_numpy()
    assert len(set(seeds.tolist())) == 4 and seeds[2] == sample_seed(9, 2)
    assert len(set(table["final.e_x"].tolist())) == 4  # different realisations
    problem = batch.BatchProblem.from_scenario(sc)
    t = np.arange(sc.solver.n_steps + 1) * sc.solver.dt
    for i in (0, 3):
        dist = sc.disturbance.sample(t)  # the deterministic channel as simulate samples it
        dist[:, 0] = batch.random_disturbance_samples(seeds[i], 4, 0, t, 0.05, 0.8)
        assert np.all(np.linalg.norm(dist[:, 0], axis=1) <= 0.8)
        x0 = batch.project_states(problem, problem.x0[None])[0]
        _, tensions, errors = _kernel_series(sc, x0, problem.p_nominal, problem.p_nominal,
                                             problem.gains_nominal, dist)
        assert table.iloc[i]["final.e_x"] == errors[-1, 0]
        assert table.iloc[i]["tension_min.T2"] == tensions[:, 1].min()
    # "shared" seeds: every sample sees the scenario's own realisation, as simulate draws it
    shared = batch.simulate_batch(sc, 2, spec=SweepSpec(disturbance={"seeds": "shared"}))
    _assert_same_as_simulate(shared.iloc[1], tl.simulate(sc))
    # one realisation everywhere: simulate of a sample's scenario (its disturbance.seed
    # written) draws the same values and reproduces the row bit for bit
    for i in range(4):
        one, notes = batch.sample_scenario(sc, table, i)
        assert not notes and one.disturbance.seed == seeds[i]
        _assert_same_as_simulate(table.iloc[i], tl.simulate(one))
    np.testing.assert_array_equal(
        sc.replace({"disturbance.seed": int(seeds[1])}).disturbance.sample(t)[:, 0],
        batch.random_disturbance_samples(seeds[1], 4, 0, t, 0.05, 0.8))


def test_results_do_not_depend_on_threads_blocks_or_the_serial_kernel():
    sc = _short(0.3)
    spec = _spec()
    a = batch.simulate_batch(sc, 9, seed=1, spec=spec, threads=1, block=4)
    b = batch.simulate_batch(sc, 9, seed=1, spec=spec, threads=2, block=1024)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    problem = batch.BatchProblem.from_scenario(sc)
    arrays = batch.arrays_from_samples(problem, draw_samples(spec, 9, 1, scenario=sc))
    m_par, i_par, _ = batch.run_arrays(problem, arrays, parallel=True)
    m_ser, i_ser, _ = batch.run_arrays(problem, arrays, parallel=False)
    np.testing.assert_array_equal(m_par, m_ser)
    np.testing.assert_array_equal(i_par, i_ser)
    # a sample's result does not depend on the samples around it
    alone = batch.simulate_batch(sc, draw_samples(spec, 9, 1, scenario=sc).iloc[[4]], spec=spec)
    pd.testing.assert_frame_equal(alone, a.iloc[[4]], check_exact=True)


def test_direct_arrays_and_traces():
    sc = _short(0.3)
    x0 = np.tile(sc.initial.to_array(), (3, 1))
    x0[1, 0] += 0.2
    gains = np.tile(sc.gains.to_array(), (3, 1))
    gains[2, 0] = 4.0
    table, traces = batch.simulate_batch(sc, initial_states=x0, gains=gains, traces=[1, 2],
                                         trace_every=7)
    assert traces.state.shape == (2, sc.solver.n_steps // 7 + 1, STATE_SIZE)
    one = sc.replace({"initial.x_r": x0[1, :3].tolist()})
    res = tl.simulate(one)
    _assert_same_as_simulate(table.iloc[1], res)
    np.testing.assert_array_equal(traces.state[0], res.state[::7])
    np.testing.assert_array_equal(traces.errors[0], res.error_array[::7])
    np.testing.assert_array_equal(traces.tensions[0], res.tensions[::7])
    np.testing.assert_array_equal(traces.t, res.t[::7])
    _assert_same_as_simulate(table.iloc[2], tl.simulate(sc.replace({"gains.k_x": 4.0})))
    with pytest.raises(tl.ScenarioError, match="gains"):
        batch.simulate_batch(sc, gains=-gains)
    with pytest.raises(tl.ScenarioError, match="initial_states"):
        batch.simulate_batch(sc, initial_states=np.zeros((2, 5)))


def test_settling_time_has_one_definition():
    for changes in ({}, {"solver.duration": 2.0}, {"gains.k_x": 3.0}):
        res = tl.simulate(_short(6.0, **changes))
        z = np.linalg.norm(res.error_array, axis=1)
        for k in range(0, res.t.size, 97):
            assert metrics.error_magnitude(res.error_array[k]) == z[k]
        for fraction in (0.02, 0.1, 0.5):
            assert metrics.settling_time(res.error_array, res.t, fraction) == \
                res.settling_time(fraction)
    assert metrics.settling_time(np.zeros((0, 8)), np.zeros(0)) is None


def test_convergence_criterion():
    sc = tl.Scenario.preset("paper").replace({"solver.duration": 8.0})
    table = batch.simulate_batch(sc, tolerance=0.05, window=1.0)
    row = table.iloc[0]
    res = tl.simulate(sc)
    above = np.nonzero(res.error_array.max(axis=1) > 0.05)[0]
    assert row["tolerance_time"] == res.t[above[-1] + 1]
    assert row["converged"] == (row["tolerance_time"] <= 7.0)
    assert bool(row["converged"])
    strict = batch.simulate_batch(sc, tolerance=1e-6)
    assert not strict["converged"].iloc[0] and math.isnan(strict["tolerance_time"].iloc[0])


# ---------------------------------------------------------------------------------------------
# sampling
# ---------------------------------------------------------------------------------------------


def test_same_seed_same_samples_different_seed_different():
    sc = _short()
    for method in ("random", "lhs"):
        spec = _spec(method=method)
        a = draw_samples(spec, 50, 7, scenario=sc)
        b = draw_samples(spec, 50, 7, scenario=sc)
        c = draw_samples(spec, 50, 8, scenario=sc)
        pd.testing.assert_frame_equal(a, b, check_exact=True)
        assert not np.any(a.to_numpy() == c.to_numpy())
    # plain random: a prefix of a longer design
    spec = _spec()
    pd.testing.assert_frame_equal(draw_samples(spec, 10, 3, scenario=sc),
                                  draw_samples(spec, 40, 3, scenario=sc).iloc[:10],
                                  check_exact=True)


def test_latin_hypercube_is_stratified_and_ranges_hold():
    sc = _short()
    n = 64
    spec = _spec(method="lhs")
    table = draw_samples(spec, n, 1, scenario=sc)
    m_r = sc.params.m_r
    strata = np.floor((table["params.m_r"] / m_r - 1.0 + 0.3) / 0.6 * n).astype(int)
    assert sorted(strata.tolist()) == list(range(n))  # one sample per stratum
    assert table["gains.k_x"].min() >= sc.gains.k_x - 3.0
    for j in (1, 2):
        assert table[f"initial.cable_angle_{j}"].between(0, 0.7).all()
    offset = table[[f"initial.x_r_offset.{a}" for a in "xyz"]].to_numpy()
    assert np.all(np.linalg.norm(offset, axis=1) <= 0.4 + 1e-15)
    assert table["params.m_r"].equals(table["controller.params.m_r"])


def test_cable_tilt_has_the_sampled_angle():
    q = np.array([0.53, 0.63, -0.56])
    angle = np.array([0.0, 0.3, 1.2, 3.0])
    tilted = tilt_direction(q, angle, np.array([0.0, 1.0, 2.0, 5.0]))
    q_unit = q / np.linalg.norm(q)
    np.testing.assert_allclose(np.linalg.norm(tilted, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.arccos(np.clip(tilted @ q_unit, -1, 1)), angle, atol=1e-7)


def test_bad_samples_are_reported():
    sc = _short()
    wide = SweepSpec(params={"m_r": {"distribution": "normal", "std": 5.0, "relative": True}})
    with pytest.raises(tl.ScenarioError, match=r"sample \d+: params.m_r"):
        draw_samples(wide, 200, 0, scenario=sc)
    with pytest.raises(tl.ScenarioError, match="unknown column 'params.mass'"):
        batch.simulate_batch(sc, pd.DataFrame({"params.mass": [1.0]}))
    with pytest.raises(tl.ScenarioError, match="only a random channel"):
        draw_samples(SweepSpec(disturbance={"rod_force": {"distribution": "uniform", "low": 0,
                                                          "high": 1}}), 3, scenario=sc)
    with pytest.raises(tl.ScenarioError, match="solver.integrator = 'radau'.*fixed-step"):
        batch.simulate_batch(sc.replace({"solver.integrator": "radau"}))


@pytest.mark.parametrize("bad, field", [
    ({"method": "sobol"}, "sweep.method"),
    ({"params": {"m_R": {"distribution": "uniform", "low": 0, "high": 1}}}, "sweep.params.m_R"),
    ({"gains": {"k_x": {"distribution": "uniform", "low": 1}}}, "sweep.gains.k_x"),
    ({"gains": {"k_x": {"distribution": "normal"}}}, "sweep.gains.k_x"),
    ({"initial": {"cable_angle": 4.0}}, "sweep.initial"),
    ({"samples": 0}, "sweep.samples"),
    ({"chunk_size": -1}, "sweep.chunk_size"),
])
def test_bad_sweep_tables_name_the_field(bad, field):
    data = tl.Scenario.preset("paper").to_dict()
    data["sweep"] = bad
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.from_dict(data)
    assert info.value.field.startswith(field)


def test_sweep_table_round_trips_through_toml():
    sc = tl.Scenario.preset("paper").replace(sweep=_spec(method="lhs").model_dump(mode="json"))
    again = tl.scenario_from_toml(sc.to_toml())
    assert again == sc and again.sweep.method == "lhs"
    assert again.sweep.params.m_r.target == "both"


def test_lane_kernel_equals_the_scenario_per_thread_kernel():
    """The structure-of-arrays Euler kernel gives the AoS kernel's bits, for every outcome."""
    sc = _short(1.0, **{"solver.divergence_limit": 4.0, "solver.min_separation": 1.6})
    spec = SweepSpec(initial={"cable_angle": 1.4, "position_offset": 0.5},
                     gains={"k_q1": {"distribution": "uniform", "low": -30.0, "high": 20.0}})
    samples = draw_samples(spec, batch.LANES + 6, 3, scenario=sc)  # a full and a partial block
    problem = batch.BatchProblem.from_scenario(sc)
    assert batch.lanes_apply(problem)
    arrays = batch.arrays_from_samples(problem, samples)
    m_lanes, i_lanes, _ = batch.run_arrays(problem, arrays, lanes=True)
    m_aos, i_aos, _ = batch.run_arrays(problem, arrays, lanes=False)
    np.testing.assert_array_equal(m_lanes, m_aos)
    np.testing.assert_array_equal(i_lanes, i_aos)
    from twinlift.events import EV_DIVERGED, EV_TOO_CLOSE

    codes = set(i_aos[:, batch.I_FATAL_CODE].tolist())
    assert {0, EV_DIVERGED, EV_TOO_CLOSE} <= codes  # completed, diverged, too close
    assert (i_aos[:, batch.I_N_NEGATIVE] > 0).any()  # negative-tension onsets
    for other in ({"solver.integrator": "rk4"}, {"controller.feedforward": "none"}):
        assert not batch.lanes_apply(batch.BatchProblem.from_scenario(sc.replace(other)))


def test_lane_kernel_stops_on_the_guards_of_the_one_loop():
    """The lanes kernel calls lane versions of ``twinlift.guards``: singular cable forces (of
    either quadrotor, at t = 0 and later) and non-finite controls and error norms stop each lane
    with the AoS kernel's event, index, step and value, bit for bit."""
    from twinlift.events import EV_CABLE_FORCE_SINGULAR, EV_NON_FINITE
    from twinlift.guards import NON_FINITE_CONTROL, NON_FINITE_ERROR

    sc = _short(0.4, **{"controller.min_cable_force": 3.5})
    spec = SweepSpec(params={"m_r": {"distribution": "uniform", "low": -0.6, "high": 0.6,
                                     "relative": True, "target": "both"}})
    problem = batch.BatchProblem.from_scenario(sc)
    arrays = batch.arrays_from_samples(problem, draw_samples(spec, 20, 5, scenario=sc))
    arrays.gains[3, 0] = 1e200  # k_x: a thrust that overflows
    arrays.gains[4, 0] = np.inf
    arrays.gains[5, 1] = 1e300
    arrays.x0[6, 3] = 1e160  # v_r: its error norm overflows
    assert batch.lanes_apply(problem, arrays)
    m_lanes, i_lanes, _ = batch.run_arrays(problem, arrays, lanes=True)
    m_aos, i_aos, _ = batch.run_arrays(problem, arrays, lanes=False)
    np.testing.assert_array_equal(m_lanes, m_aos)
    np.testing.assert_array_equal(i_lanes, i_aos)
    fatal = {(int(c), int(j)) for c, j in i_aos[:, [batch.I_FATAL_CODE, batch.I_FATAL_INDEX]]}
    assert {(0, 0), (EV_CABLE_FORCE_SINGULAR, 1), (EV_CABLE_FORCE_SINGULAR, 2),
            (EV_NON_FINITE, NON_FINITE_CONTROL), (EV_NON_FINITE, NON_FINITE_ERROR)} <= fatal
    singular = i_aos[:, batch.I_FATAL_CODE] == EV_CABLE_FORCE_SINGULAR
    assert (i_aos[singular, batch.I_N_SAMPLES] > 0).any()  # some only after recorded samples
