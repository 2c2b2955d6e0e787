"""Property-based tests (hypothesis) of the scenario contract.

* A random *valid* scenario (random parameters, gains, initial state, reference of every kind,
  disturbances, short horizon, every integrator and feed-forward mode) either completes or stops
  with a documented fatal event: never an exception, never a non-finite number in the result or
  in its archive.
* A random *invalid* value anywhere raises ``ScenarioError`` naming the field.
* TOML text round trip: ``scenario_from_toml(sc.to_toml()) == sc``.

Examples are few (hypothesis' ``max_examples`` below) so that the file runs in seconds; the
profile loaded in ``conftest.py`` sets ``deadline=None`` (Numba compiles on the first call).
"""

from __future__ import annotations

import math
import tempfile
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import twinlift as tl
from twinlift.events import EVENT_KINDS, MAX_EVENTS

# ------------------------------------------------------------------------------------------
# strategies: valid scenarios
# ------------------------------------------------------------------------------------------


def real(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def vec3(lo=-1.0, hi=1.0):
    return st.tuples(real(lo, hi), real(lo, hi), real(lo, hi)).map(list)


directions = vec3().filter(lambda v: math.hypot(*v) > 0.05)
#: cable directions: mostly hanging (−e3 within ~60°), sometimes anything
hanging = st.tuples(real(-0.9, 0.9), real(-0.9, 0.9), real(-1.0, -0.5)).map(list)
cable_directions = st.one_of(hanging, hanging, hanging, directions)

# TOML strings hold any Unicode scalar value except DEL, which the writer does not escape yet
# (see test_toml_writer_escapes_del below); surrogates are not Unicode scalar values at all
texts = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x7f"),
                max_size=24)
#: run names are also folder names (params.RunName): no separators, no control characters
names = st.text(st.characters(blacklist_categories=("Cs", "Cc"),
                              blacklist_characters='/\\:*?"<>|\x7f'), min_size=1, max_size=16
                ).filter(lambda s: s == s.strip() and s not in (".", ".."))


@st.composite
def params(draw):
    m_r = draw(real(0.1, 3.0))
    L_r = draw(real(0.2, 2.0))
    out = {"m_Q": draw(real(0.2, 3.0)), "m_r": m_r, "L_r": L_r, "L_c": draw(real(0.2, 2.0)),
           "g": draw(st.one_of(st.just(9.81), real(0.0, 20.0)))}
    if draw(st.booleans()):
        out["J_r"] = m_r * L_r**2 * draw(real(0.05, 1.5))
    if draw(st.booleans()):  # principal moments that form a rigid body (J1 + J2 >= J3)
        a, b = draw(real(0.01, 0.2)), draw(real(0.01, 0.2))
        c = draw(real(max(a, b), a + b))
        out["J_Q"] = [[a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, c]]
    return out


gain_names = ("k_x", "k_v", "k_qr", "k_wr", "k_q1", "k_q2", "k_w1", "k_w2")
gains = st.fixed_dictionaries({k: real(0.5, 50.0) for k in gain_names})

lissajous = st.fixed_dictionaries({
    "kind": st.just("lissajous"), "amplitude": vec3(-2.0, 2.0),
    "angular_frequency": vec3(0.0, 2.0), "phase": vec3(-math.pi, math.pi),
    "offset": vec3(-2.0, 2.0)})


@st.composite
def sines(draw):
    n = draw(st.integers(1, 3))
    terms = st.lists(vec3(-1.0, 1.0), min_size=n, max_size=n)
    return {"kind": "sines", "amplitude": draw(terms),
            "angular_frequency": draw(st.lists(vec3(0.0, 2.0), min_size=n, max_size=n)),
            "phase": draw(terms), "offset": draw(vec3(-2.0, 2.0))}


setpoint = st.fixed_dictionaries({"kind": st.just("setpoint"), "position": vec3(-2.0, 2.0)})
constant_attitude = st.fixed_dictionaries({"kind": st.just("constant"), "direction": directions})
rotating_attitude = st.fixed_dictionaries({
    "kind": st.just("rotating"), "axis": directions, "initial": directions,
    "angle": real(-math.pi, math.pi), "rate": real(-1.0, 1.0),
    "wobble_amplitude": real(0.0, 0.5), "wobble_frequency": real(0.0, 2.0),
    "wobble_phase": real(-math.pi, math.pi)})
references = st.fixed_dictionaries({
    "position": st.one_of(lissajous, sines(), setpoint),
    "attitude": st.one_of(constant_attitude, rotating_attitude)})

initial_states = st.fixed_dictionaries({
    "x_r": vec3(-2.0, 2.0), "v_r": vec3(-1.0, 1.0), "q_r": directions,
    "omega_r": vec3(-2.0, 2.0), "q_1": cable_directions, "omega_1": vec3(-2.0, 2.0),
    "q_2": cable_directions, "omega_2": vec3(-2.0, 2.0)})

channels = st.one_of(
    st.just({"kind": "none"}),
    st.fixed_dictionaries({
        "kind": st.sampled_from(["constant", "sinusoidal", "random"]), "bound": real(0.0, 3.0),
        "direction": directions, "frequency": real(-5.0, 5.0), "phase": real(-3.0, 3.0),
        "hold": real(0.01, 1.0), "seed": st.integers(0, 2**63 - 1)}))
disturbances = st.fixed_dictionaries({c: channels for c in ("rod_force", "rod_torque",
                                                             "cable_1", "cable_2")})


FIXED_STEP = ("euler", "rk4-zoh", "rk4")
ADAPTIVE = ("radau", "lsoda")


@st.composite
def solvers(draw, integrators=FIXED_STEP, max_duration=0.3, guards=True):
    dt = draw(real(1e-3, 0.02))
    out = {"integrator": draw(st.sampled_from(integrators)), "dt": dt,
           "duration": draw(real(dt, max(dt, max_duration)))}
    if guards:
        out["divergence_limit"] = draw(st.one_of(st.just(1e3), real(1.0, 1e6)))
        out["min_separation"] = draw(st.one_of(st.just(0.0), real(0.0, 2.0)))
    else:
        out["divergence_limit"] = 1e300
    return out


@st.composite
def scenarios(draw, with_text=False, **solver_options):
    data = {"params": draw(params()), "gains": draw(gains), "reference": draw(references),
            "initial": draw(initial_states), "solver": draw(solvers(**solver_options)),
            "controller": {"feedforward": draw(st.sampled_from(
                ["exact", "no-cable-acceleration", "none"])),
                "min_cable_force": draw(st.one_of(st.just(1e-6), real(1e-9, 1.0)))},
            "disturbance": draw(disturbances)}
    if with_text:
        data["name"] = draw(names)
        data["description"] = draw(texts)
    return tl.Scenario.from_dict(data)


# ------------------------------------------------------------------------------------------
# valid scenarios run or stop with a documented event
# ------------------------------------------------------------------------------------------

FATAL = {name for name, fatal in EVENT_KINDS.values() if fatal}
DOCUMENTED = {name for name, _ in EVENT_KINDS.values()}
#: fatal events whose sample is recorded (the run stops *after* it) and those it is not
RECORDED_AT_STOP = {"diverged", "quadrotors_too_close"}
NOT_RECORDED_AT_STOP = {"cable_force_singular", "non_finite"}
SERIES = ("t", "state", "inputs", "tensions", "error_array", "reference_array")


def check_result(res: tl.Result) -> None:
    """The contract of a finished (completed or stopped) reduced-model run."""
    sc = res.scenario
    n = res.t.size
    assert res.status in ("completed", "stopped"), res.status
    for name in SERIES:
        assert np.isfinite(getattr(res, name)).all(), name
    assert np.isfinite(res.quad_positions).all()
    assert all(e.kind in DOCUMENTED for e in res.events), res.events
    steps = [e.step for e in res.events]
    assert steps == sorted(steps) and len(res.events) <= MAX_EVENTS
    for e in res.events:
        assert e.time == e.step * sc.solver.dt and "\n" not in e.message
        if e.kind != "non_finite":
            assert math.isfinite(e.value), e
    fatal = [e for e in res.events if e.fatal]
    # every sample kept before the stop obeys the guards: they are never passed silently
    kept = slice(0, n - 1) if fatal and fatal[0].kind in RECORDED_AT_STOP else slice(0, n)
    assert (res.error_array[kept] <= sc.solver.divergence_limit).all(), "diverged silently"
    if sc.solver.min_separation > 0.0 and n:
        quads = res.quad_positions[kept]
        gap = np.linalg.norm(quads[:, 1] - quads[:, 0], axis=1)
        assert (gap >= sc.solver.min_separation * (1 - 1e-12)).all(), "too close silently"
    if res.status == "completed":
        assert n == sc.solver.n_steps + 1 and not fatal
        return
    assert len(fatal) == 1 and res.events[-1] is fatal[0], res.events
    stop = fatal[0]
    assert stop.kind in FATAL
    if stop.kind in RECORDED_AT_STOP:
        assert stop.step == n - 1
    else:
        assert stop.kind in NOT_RECORDED_AT_STOP and stop.step == n
    if stop.kind == "cable_force_singular":
        assert stop.index in (1, 2) and 0.0 <= stop.value < sc.controller.min_cable_force
    if stop.kind == "diverged":
        assert stop.value > sc.solver.divergence_limit
        assert stop.value == res.error_array[-1, stop.index]
    if stop.kind == "quadrotors_too_close":
        assert stop.value < sc.solver.min_separation


def check_archive(res: tl.Result) -> None:
    """Save, load back: identical arrays and events; every stored number finite."""
    with tempfile.TemporaryDirectory() as folder:
        path = res.save(Path(folder) / "run.h5")
        back = tl.load_result(path)
        for name in SERIES:
            np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
        assert same_events(back.events, res.events) and back.status == res.status
        with h5py.File(path, "r") as f:
            assert bool(f.attrs["partial"]) == (res.status != "completed")
            for name, values in _numeric_datasets(f):
                assert np.isfinite(values).all(), name
            events = f["events"][()]
            explained = events["kind"] == b"non_finite"
            assert np.isfinite(events["value"][~explained]).all()


def same_events(a, b) -> bool:
    """Events equal field by field, a NaN value (non_finite events) equal to a NaN."""
    def key(e):
        return (*(v for k, v in e.as_dict().items() if k != "value"),
                "nan" if math.isnan(e.value) else e.value)
    return [key(e) for e in a] == [key(e) for e in b]


def _numeric_datasets(f):
    out = []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and obj.dtype.kind == "f":
            out.append((name, obj[()]))
    f.visititems(visit)
    return out


@settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(sc=scenarios())
def test_random_valid_scenarios_complete_or_stop_with_an_event(sc):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(sc, progress=False)
    check_result(res)
    check_archive(res)


@settings(max_examples=6, suppress_health_check=[HealthCheck.too_slow])
@given(sc=scenarios(integrators=ADAPTIVE, max_duration=0.1, guards=False))
def test_random_valid_scenarios_with_adaptive_integrators(sc):
    """radau/lsoda (SciPy over the compiled right-hand side): few, short examples, since each
    costs up to a second. The guards are exercised by the test below."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(sc, progress=False)
    check_result(res)


@pytest.mark.parametrize("integrator", ADAPTIVE)
def test_adaptive_integrators_honour_the_guards(integrator):
    sc = tl.Scenario.preset("paper").replace(
        {"solver.integrator": integrator, "solver.duration": 0.05, "solver.divergence_limit": 1.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(sc, progress=False)
    assert res.status == "stopped" and res.events[-1].kind == "diverged"


@pytest.mark.parametrize("integrator", [*FIXED_STEP, *ADAPTIVE])
def test_contract_checker_accepts_the_paper_run(integrator):
    """Control for the property above: the paper scenario passes the same checks."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(tl.Scenario.preset("paper"), integrator=integrator, duration=0.2,
                          progress=False)
    check_result(res)
    assert res.status == "completed"


# ------------------------------------------------------------------------------------------
# invalid values always raise ScenarioError naming the field
# ------------------------------------------------------------------------------------------

non_finite = st.sampled_from([math.nan, math.inf, -math.inf])
not_numbers = st.one_of(st.text(max_size=5), st.booleans(), st.none(), st.lists(real(0, 1),
                                                                              max_size=2),
                        st.dictionaries(st.text(max_size=3), st.integers(), max_size=1))
not_positive = st.one_of(real(-1e6, 0.0), non_finite, not_numbers)
negative = st.one_of(st.floats(max_value=-5e-324, allow_nan=False, allow_infinity=False),
                     non_finite, not_numbers)
not_real = st.one_of(non_finite, not_numbers)
bad_vectors = st.one_of(
    st.lists(real(-1, 1), max_size=2), st.lists(real(-1, 1), min_size=4, max_size=6),
    st.tuples(non_finite, real(-1, 1), real(-1, 1)).map(list),
    st.tuples(real(-1, 1), not_numbers, real(-1, 1)).map(list),
    st.text(max_size=3), st.floats(allow_nan=False, allow_infinity=False))
bad_directions = st.one_of(bad_vectors, st.just([0.0, 0.0, 0.0]), st.just([1e200, 0.0, 0.0]),
                           st.just([1e-200, 0.0, 0.0]))


def bad_choice(allowed):
    return st.one_of(st.text(max_size=12).filter(lambda s: s not in allowed), st.integers(),
                     st.booleans(), st.none())


bad_seeds = st.one_of(st.integers(max_value=-1), st.integers(min_value=2**63),
                      real(0.1, 10.0).filter(lambda x: x != int(x)), st.booleans(), st.text(
                          max_size=3), non_finite)

#: field path -> strategy of values that path must reject (base: the paper preset)
INVALID = {
    **{f"params.{k}": not_positive for k in ("m_Q", "m_r", "L_r", "L_c")},
    "params.J_r": st.one_of(real(-1e6, 0.0), non_finite, st.text(max_size=3), st.booleans()),
    "params.g": negative,
    "params.J_Q": st.one_of(bad_vectors, st.just([[1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]]),
                            st.just([[1.0, 0.2, 0], [0, 1.0, 0], [0, 0, 1.0]]),
                            st.just([[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.5]])),
    **{f"gains.{k}": not_positive for k in gain_names},
    "solver.dt": not_positive,
    "solver.duration": not_positive,
    "solver.divergence_limit": not_positive,
    "solver.min_separation": negative,
    "solver.integrator": bad_choice({"euler", "rk4-zoh", "rk4"}),
    "controller.feedforward": bad_choice({"exact", "no-cable-acceleration", "none"}),
    "controller.min_cable_force": not_positive,
    **{f"initial.{k}": bad_vectors for k in ("x_r", "v_r", "omega_r", "omega_1", "omega_2")},
    **{f"initial.{k}": bad_directions for k in ("q_r", "q_1", "q_2")},
    "reference.position.amplitude": bad_vectors,
    "reference.position.angular_frequency": bad_vectors,
    "reference.position.phase": bad_vectors,
    "reference.position.offset": bad_vectors,
    "reference.attitude.direction": bad_directions,
    "disturbance.rod_force.bound": negative,
    "disturbance.rod_torque.hold": not_positive,
    "disturbance.cable_1.seed": bad_seeds,
    "disturbance.cable_2.frequency": not_real,
    "disturbance.cable_2.direction": bad_directions,
    "disturbance.rod_force.kind": bad_choice({"none", "constant", "sinusoidal", "random"}),
    "model": bad_choice({"reduced", "elastic"}),
    "name": st.one_of(st.integers(), st.booleans(), st.none(), st.lists(st.text(), max_size=1)),
}


@st.composite
def invalid_changes(draw):
    path = draw(st.sampled_from(sorted(INVALID)))
    return path, draw(INVALID[path])


identifiers = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,11}", fullmatch=True)
TABLES = ("", "params", "gains", "solver", "controller", "initial", "reference.position",
          "reference.attitude", "disturbance", "disturbance.cable_1", "cable", "attitude")


@settings(max_examples=150)
@given(change=invalid_changes())
def test_random_invalid_values_raise_scenario_error(change):
    path, value = change
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.preset("paper").replace({path: value})
    field = info.value.field
    message = str(info.value)
    assert field is not None and field.startswith(path), (path, message)
    assert message.startswith(field) and "\n" not in message, message


@settings(max_examples=60)
@given(table=st.sampled_from(TABLES), key=identifiers)
def test_random_unknown_keys_raise_scenario_error(table, key):
    sc = tl.Scenario.preset("paper")
    data = sc.to_dict()
    node = data
    for part in filter(None, table.split(".")):
        node = node.setdefault(part, {})
    known = set(node) | (set(type(_model_at(sc, table)).model_fields))
    if key in known:
        return
    node[key] = 1.0
    path = f"{table}.{key}" if table else key
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.from_dict(data)
    assert info.value.field == path
    assert str(info.value).startswith(f"{path}: unknown key")


def _model_at(sc, table):
    node = sc
    for part in filter(None, table.split(".")):
        node = getattr(node, part)
    return node


# ------------------------------------------------------------------------------------------
# TOML round trip
# ------------------------------------------------------------------------------------------


@settings(max_examples=60)
@given(sc=scenarios(with_text=True))
def test_toml_save_load_is_the_identity(sc):
    text = sc.to_toml()
    back = tl.scenario_from_toml(text)
    assert back == sc
    assert back.to_dict() == sc.to_dict()
    assert back.to_toml() == text  # and the text is a fixed point


@settings(max_examples=20)
@given(sc=scenarios(with_text=True))
def test_toml_file_round_trip(sc):
    with tempfile.TemporaryDirectory() as folder:
        assert tl.load_scenario(sc.save(Path(folder) / "s.toml")) == sc


def test_toml_writer_escapes_del():
    sc = tl.Scenario.preset("paper").replace(description="rubout\x7f")
    assert tl.scenario_from_toml(sc.to_toml()) == sc
