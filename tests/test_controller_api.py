"""tl.Controller, tl.Plant and tl.State: the controller and the plant as a library (issue 12).

A Python loop of ``Controller.step`` + ``Plant.step`` takes the very steps of ``tl.simulate``
(bit for bit: the same compiled parts in the same order); ``Controller.step`` reproduces the
conformance vectors; ``State`` is a zero-copy view; bad input is a one-line ScenarioError.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import twinlift as tl
from _vectors import vectors_path
from twinlift.layout import ERROR_NAMES, GAIN_FIELDS, PARAM_FIELDS, STATE_FIELDS, STATE_SIZE

VECTORS = json.loads(vectors_path().read_text())


def _quiet(sc):
    """Controller and Plant of ``sc`` (the paper's printed initial state is projected: quiet)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        return tl.Controller.from_scenario(sc), tl.Plant.from_scenario(sc)


def _fly(sc):
    """The Python loop of docs/controller.md over the scenario's grid: states, commands."""
    ctrl, plant = _quiet(sc)
    state = plant.initial_state()
    t = np.arange(sc.solver.n_steps + 1) * sc.solver.dt  # the grid simulate uses
    states, commands = [], []
    for k, t_k in enumerate(t):
        command = ctrl.step(t_k, state)
        states.append(state.to_array().copy())
        commands.append(command)
        if k < t.size - 1:
            state = plant.step(state, command, sc.solver.dt, t=t_k)
    return np.array(states), commands


@pytest.mark.parametrize("name, integrator, duration",
                         [("paper", "euler", 2.0), ("paper-full", "rk4-zoh", 1.0)])
def test_loop_equals_simulate_bit_for_bit(name, integrator, duration):
    sc = tl.Scenario.preset(name).replace({"solver.integrator": integrator,
                                           "solver.duration": duration})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(sc)
    assert res.status == "completed"
    states, commands = _fly(sc)
    assert states.shape[0] == res.t.size
    plant_part = res.plant_state if res.plant_state is not None else res.state
    np.testing.assert_array_equal(states[:, :STATE_SIZE], plant_part)
    np.testing.assert_array_equal(np.array([c.u for c in commands]), res.inputs)
    errors = np.array([[c.errors[n] for n in ERROR_NAMES] for c in commands])
    np.testing.assert_array_equal(errors, res.error_array)
    if res.attitudes is not None:
        view = [tl.State.from_array(x, "full", sc.model) for x in states]
        np.testing.assert_array_equal(np.array([s.R for s in view]), res.attitudes)
        np.testing.assert_array_equal(np.array([s.Omega for s in view]), res.body_rates)
        np.testing.assert_array_equal(np.array([c.force for c in commands]),
                                      res.applied_forces)


def _vector_inputs(case):
    """(scenario, state (24,), reference rows (2, 5, 3)) of one conformance case."""
    inputs = case["inputs"]
    x = np.empty(STATE_SIZE)
    for field, start in STATE_FIELDS.items():
        x[start:start + 3] = inputs["state"][field]
    desired = inputs["desired"]
    ref = np.array([[desired[key][f"d{k}"] for k in range(5)] for key in ("x_d", "q_r_d")])
    changes = {f"params.{p}": inputs["parameters"][p] for p in PARAM_FIELDS}
    changes.update({f"gains.{g}": inputs["gains"][g] for g in GAIN_FIELDS})
    return tl.Scenario.preset("paper").replace(changes), x, ref


@pytest.mark.parametrize("case", VECTORS["cases"], ids=lambda c: f"{c['id']}-{c['name']}")
def test_step_reproduces_the_conformance_vectors(case):
    tol = VECTORS["tolerances"]
    sc, x, ref = _vector_inputs(case)
    ctrl, _ = _quiet(sc)
    command = ctrl.step(float(case["inputs"]["t"]), x, reference=ref)
    expected = case["controller"]
    for j in (1, 2):
        u = np.array(expected["C"][f"u_{j}"])
        err = np.linalg.norm(command.u[j - 1] - u)
        assert err <= tol["rtol_derivative_chain"] * np.linalg.norm(u) + tol["atol"], (j, err)
    sources = {"e_x": ("L0", "e_x"), "e_v": ("L0", "e_v"), "e_qr": ("L0", "e_qr"),
               "e_wr": ("L0", "e_wr"), "e_q1": ("C", "e_q1"), "e_w1": ("C", "e_w1"),
               "e_q2": ("C", "e_q2"), "e_w2": ("C", "e_w2")}
    chain = set(tol["derivative_chain_fields"])
    for name, (stage, field) in sources.items():
        want = float(np.linalg.norm(expected[stage][field]))
        rtol = (tol["rtol_derivative_chain"] if f"controller.{stage}.{field}" in chain
                else tol["rtol_algebraic"])
        assert abs(command.errors[name] - want) <= rtol * want + tol["atol"], name


def test_state_is_a_zero_copy_view():
    a = np.arange(48, dtype=float)
    s = tl.State.from_array(a, "full", "elastic")
    assert s.to_array() is a
    for name in s.fields:
        assert np.shares_memory(getattr(s, name), a), name
    np.testing.assert_array_equal(s.x_Q2, a[6:9])
    np.testing.assert_array_equal(s.R[1], a[36:45].reshape(3, 3))
    np.testing.assert_array_equal(s.Omega[0], a[33:36])
    s.v_r = (1.0, 2.0, 3.0)
    s.R[0] = np.eye(3)
    assert a[15:18].tolist() == [1.0, 2.0, 3.0]
    assert a[24:33].tolist() == np.eye(3).ravel().tolist()
    batch = np.zeros((5, 24))
    r = tl.State.from_array(batch, "reduced")
    assert r.q_1.shape == (5, 3) and np.shares_memory(r.q_1, batch)
    r.omega_2[:] = 7.0
    assert (batch[:, 21:24] == 7.0).all()


def test_evaluate_leaves_the_memory_alone_and_batches_equal_rows():
    sc = tl.Scenario.preset("paper-full").replace({"solver.integrator": "rk4-zoh"})
    ctrl, plant = _quiet(sc)
    twin, _ = _quiet(sc)
    s = plant.initial_state()
    dt = sc.solver.dt
    for k in range(4):
        a = ctrl.step(k * dt, s)
        ctrl.evaluate(k * dt + 0.5 * dt, s.to_array() * 1.0001)  # a what-if in between
        b = twin.step(k * dt, s)
        np.testing.assert_array_equal(a.M, b.M)
        s = plant.step(s, a, dt, t=k * dt)
    rows = np.stack([plant.initial_state().to_array(), s.to_array()])
    many, one_a, one_b = _quiet(sc)[0], _quiet(sc)[0], _quiet(sc)[0]
    for k in range(3):
        batch = many.step(k * dt, rows)
        np.testing.assert_array_equal(batch.M[0], one_a.step(k * dt, rows[0]).M)
        np.testing.assert_array_equal(batch.u[1], one_b.step(k * dt, rows[1]).u)
    assert batch.events == ((), ()) and batch.ok


def test_a_vanishing_cable_force_is_an_event():
    ctrl, plant = _quiet(tl.Scenario.preset("paper"))
    x = plant.initial_state()
    ref = np.zeros((2, 5, 3))
    ref[0, 0] = x.x_r
    ref[0, 1] = x.v_r
    ref[0, 2] = (0.0, 0.0, -9.81)  # x_d'' = -g e3: no desired rod force
    ref[1, 0] = x.q_r
    x.omega_r = 0.0
    command = ctrl.step(0.0, x, reference=ref)
    assert [e.kind for e in command.events] == ["cable_force_singular"]
    assert command.events[0].fatal and not command.ok


def test_rk4_stages_with_evaluate_equal_simulate():
    """The rk4 integrator written by hand: Plant.rhs at every stage under Controller.evaluate
    (the memory advanced at the sample only), as docs/integrators.md describes."""
    sc = tl.Scenario.preset("paper").replace({"solver.integrator": "rk4",
                                              "solver.duration": 0.5})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(sc)
        ctrl = tl.Controller.from_scenario(sc)
        plant = tl.Plant.from_scenario(sc, integrator="euler")
    h = sc.solver.dt
    x = plant.initial_state().to_array().copy()
    for k in range(res.t.size - 1):
        t = res.t[k]
        k1 = plant.rhs(t, x, ctrl.step(t, x))
        s2 = x + 0.5 * h * k1
        k2 = plant.rhs(t + 0.5 * h, s2, ctrl.evaluate(t + 0.5 * h, s2))
        s3 = x + 0.5 * h * k2
        k3 = plant.rhs(t + 0.5 * h, s3, ctrl.evaluate(t + 0.5 * h, s3))
        s4 = x + h * k3
        k4 = plant.rhs(t + h, s4, ctrl.evaluate(t + h, s4))
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        for q, w in ((6, 9), (12, 15), (18, 21)):  # the retraction: unit q, tangent ω
            x[q:q + 3] /= np.linalg.norm(x[q:q + 3])
            x[w:w + 3] -= (x[w:w + 3] @ x[q:q + 3]) * x[q:q + 3]
    assert np.abs(x - res.state[-1]).max() <= 1e-12


@pytest.mark.parametrize("name", ["paper", "paper-full"])
def test_from_parts_is_the_scenario_controller(name):
    """Controller.from_parts(params, gains, reference, ...) gives the same commands, bit for
    bit, as from_scenario of the scenario with those tables (reduced; elastic + attitude)."""
    sc = tl.Scenario.preset(name).replace({"solver.integrator": "euler"})  # Plant.step's
    ctrl, plant = _quiet(sc)
    parts = tl.Controller.from_parts(
        sc.params.model_dump(), sc.gains, sc.reference.model_dump(), dt=sc.solver.dt,
        model=sc.model, attitude=sc.attitude, cable=sc.cable,
        controller={"feedforward": sc.controller.feedforward})
    assert (parts.size, parts.kind, parts.plant) == (ctrl.size, ctrl.kind, ctrl.plant)
    state = plant.initial_state()
    for k in range(4):  # the memory too: the desired rates difference the last three steps
        a, b = ctrl.step(k * sc.solver.dt, state), parts.step(k * sc.solver.dt, state)
        for field in ("u", "f", "M", "R_d", "cable_force"):
            np.testing.assert_array_equal(getattr(b, field), getattr(a, field), err_msg=field)
        assert b.errors == a.errors


def test_a_plant_of_an_rk4_scenario_gives_its_start_and_rhs_but_no_step():
    """Plant.step cannot express rk4 (the controller runs at every stage); the plant of such a
    scenario still gives initial_state and rhs, and step names the integrator."""
    sc = tl.Scenario.preset("paper-full")
    assert sc.solver.integrator == "rk4"
    ctrl, plant = _quiet(sc)
    reference = tl.Plant.from_scenario(sc, integrator="rk4-zoh")
    x = plant.initial_state()
    np.testing.assert_array_equal(x.to_array(), reference.initial_state().to_array())
    command = ctrl.step(0.0, x)
    np.testing.assert_array_equal(plant.rhs(0.0, x, command), reference.rhs(0.0, x, command))
    assert plant.integrator is None
    with pytest.raises(tl.ScenarioError) as info:
        plant.step(x, command, sc.solver.dt)
    assert info.value.field == "integrator" and "'rk4'" in str(info.value)


def test_from_parts_names_a_bad_part():
    sc = tl.Scenario.preset("paper")
    cases = [
        (lambda: tl.Controller.from_parts({**sc.params.model_dump(), "m_Q": -1.0}, sc.gains,
                                          sc.reference, dt=0.01), "params.m_Q"),
        (lambda: tl.Controller.from_parts(sc.params, {"k_x": 1.0}, sc.reference, dt=0.01),
         "gains.k_v"),
        (lambda: tl.Controller.from_parts(sc.params, sc.gains, sc.reference, dt=0.01,
                                          kind="pid"), "controller.kind"),
        (lambda: tl.Controller.from_parts(sc.params, sc.gains, [1, 2], dt=0.01), "reference"),
        (lambda: tl.Controller.from_parts(sc.params, sc.gains, sc.reference, dt=-1.0),
         "solver.dt"),
    ]
    for call, field in cases:
        with pytest.raises(tl.ScenarioError) as info:
            call()
        assert info.value.field == field and "\n" not in str(info.value), (field, info.value)


@pytest.mark.parametrize("make, field", [
    (lambda: tl.State.from_array(np.zeros(23)), "state"),
    (lambda: tl.State.from_array(np.zeros((48, 2))[:, 0], "full"), "state"),
    (lambda: tl.State.from_array(np.zeros(24), "tiny"), "kind"),
    (lambda: tl.State.from_array(np.zeros(48), "full", "rigid"), "plant"),
])
def test_bad_states_name_the_field(make, field):
    with pytest.raises(tl.ScenarioError) as info:
        make()
    assert info.value.field == field and "\n" not in str(info.value)


def test_bad_calls_name_the_field():
    ctrl, plant = _quiet(tl.Scenario.preset("paper"))
    x = plant.initial_state()
    cases = [
        (lambda: ctrl.step(0.0, np.zeros(48)), "state"),
        (lambda: ctrl.step(0.0, x, reference=np.zeros((5, 3))), "reference"),
        (lambda: plant.step(x, ctrl.step(0.0, x), -1.0), "dt"),
        (lambda: ctrl.step(0.0, x), "t"),  # not after the previous instant
        (lambda: tl.Plant.from_scenario(tl.Scenario.preset("paper"), integrator="rk4"),
         "integrator"),
        (lambda: tl.Controller.from_scenario("paper"), "scenario"),
        (lambda: tl.State.from_array(np.zeros(24)).__setattr__("v_r", np.zeros(4)),
         "state.v_r"),
    ]
    for call, field in cases:
        with pytest.raises(tl.ScenarioError) as info:
            call()
        assert info.value.field == field and "\n" not in str(info.value), field
    with pytest.raises(AttributeError, match="no field 'x_Q1'"):
        _ = x.x_Q1


def test_the_package_exports_the_names():
    for name in ("Controller", "Command", "Plant", "State"):
        assert name in dir(tl) and name in tl.__all__
    assert tl.Controller.__module__ == "twinlift.controller"


def _fly_with_vehicle(sc):
    """The loop of docs/controller.md with ``[vehicle]``: the controller at its control
    instants only (its nominal period the vehicle's), the plant applying the vehicle."""
    h = sc.solver.dt
    every = sc.vehicle.control_steps(h)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        ctrl = tl.Controller.from_scenario(sc, dt=h * every)
        plant = tl.Plant.from_scenario(sc)
    state = plant.initial_state()
    states, applied, limits = [], [], []
    for k in range(sc.solver.n_steps + 1):
        if k % every == 0:
            command = ctrl.step(k * h, state)
        states.append(state.to_array().copy())
        if k < sc.solver.n_steps:
            state = plant.step(state, command, h, t=k * h)
            applied.append(plant.applied["forces"])
            limits.append(plant.applied["limits"])
    return np.array(states), np.array(applied), np.array(limits)


@pytest.mark.parametrize("changes", [
    {"attitude.enabled": True},
    {"attitude.enabled": False, "vehicle.max_tilt": 0.5},
], ids=["attitude-layer", "point-mass"])
def test_a_plant_with_a_vehicle_in_a_python_loop_equals_simulate(changes):
    sc = tl.Scenario.preset("paper-full").replace({
        "solver.integrator": "rk4-zoh", "solver.duration": 0.5,
        "vehicle": {"thrust_max": 18.5, "motor_time_constant": 0.02, "control_rate": 250.0,
                    "delay": 0.005}, **changes})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(sc)
    assert res.ok
    states, applied, limits = _fly_with_vehicle(sc)
    np.testing.assert_array_equal(states[:, :STATE_SIZE], res.plant_state)
    np.testing.assert_array_equal(applied, res.applied_forces[:-1])
    np.testing.assert_array_equal(limits, res.limits[:-1])
    assert (limits.astype(int) & tl.Result.LIMIT_FLAGS["thrust"]).any()  # the limit is met


def test_a_plant_with_a_vehicle_names_what_it_cannot_take():
    sc = tl.Scenario.preset("paper-full").replace({
        "solver.integrator": "rk4-zoh", "vehicle.motor_time_constant": 0.02})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        plant = tl.Plant.from_scenario(sc)
        command = tl.Controller.from_scenario(sc).step(0.0, plant.initial_state())
        with pytest.raises(tl.ScenarioError, match=r"dt = 0\.002: with \[vehicle\]") as e:
            plant.step(plant.initial_state(), command, 0.002)
        assert e.value.field == "dt"
        with pytest.raises(tl.ScenarioError, match="vehicle.max_tilt") as e:
            tl.Plant.from_scenario(sc.replace({"vehicle.max_tilt": 0.5}))
        assert e.value.field == "vehicle.max_tilt"
    assert plant.applied is None
    plant.step(plant.initial_state(), command, sc.solver.dt)
    assert plant.applied["forces"].shape == (2, 3)
    plant.reset()
    assert plant.applied is None


def test_read_only_inputs_compile_no_second_signature():
    """Numba's array type includes the read-only flag: a read-only state (a Result's series)
    or a Command's (read-only) fields would compile the controller's and the plant's kernels a
    second time. Controller and Plant take them as the writeable arrays they already saw."""
    from twinlift.controller import _control_rows
    from twinlift.engine.plants import plant_rhs

    sc = tl.Scenario.preset("paper-full").replace({"solver.duration": 0.01,
                                                   "solver.integrator": "rk4-zoh"})
    ctrl, plant = _quiet(sc)
    state = plant.initial_state()
    command = ctrl.evaluate(0.0, state)
    plant.rhs(0.0, state, command)
    plant.step(state, command, sc.solver.dt)
    seen = (len(_control_rows.signatures), len(plant_rhs.signatures))
    frozen = state.to_array().copy()
    frozen.flags.writeable = False
    command = ctrl.evaluate(0.0, frozen)
    assert not command.u.flags.writeable and not command.M.flags.writeable
    np.testing.assert_array_equal(plant.rhs(0.0, frozen, command),
                                  plant.rhs(0.0, state, command))
    plant.step(frozen, command, sc.solver.dt)
    assert (len(_control_rows.signatures), len(plant_rhs.signatures)) == seen
