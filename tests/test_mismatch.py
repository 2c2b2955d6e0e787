"""Plant-controller mismatch in single runs: ``[controller.params]``.

A field not given is the plant's; ``J_r`` follows the merged ``m_r, L_r`` by the rule unless
given. Without a real difference the run is bit-identical to one without the table; with one,
the controller's gravity feed-forward is wrong and a hovering rod settles off the setpoint by
the amount its model predicts (to 1e-9).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import twinlift as tl


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        yield


def _hover(model="reduced", **changes):
    centre = (0.0, 0.0, 1.0)
    return tl.Scenario.preset("paper").replace({
        "model": model,
        "initial": {"x_r": centre, "q_r": (0.0, 1.0, 0.0), "q_1": (0.0, 0.0, -1.0),
                    "q_2": (0.0, 0.0, -1.0)},
        "reference.position": {"kind": "setpoint", "position": centre},
        "reference.attitude": {"kind": "constant", "direction": (0.0, 1.0, 0.0)},
        "solver.duration": 20.0, **changes})


def test_a_field_not_given_is_the_plants():
    sc = tl.Scenario.preset("paper").replace({"controller.params": {"m_r": 0.6}})
    ctrl, plant = sc.controller_params, sc.params
    assert ctrl.m_r == 0.6 and ctrl.m_Q == plant.m_Q and ctrl.L_c == plant.L_c
    assert ctrl.J_r_rule == plant.J_r_rule == "paper"
    assert ctrl.rod_inertia == (2.0 / 3.0) * 0.6 * plant.L_r**2  # follows the merged m_r
    assert sc.mismatched and not tl.Scenario.preset("paper").mismatched
    pinned = sc.replace({"controller.params.J_r": 0.25})
    assert pinned.controller_params.rod_inertia == 0.25


def test_toml_round_trip_keeps_the_table(tmp_path):
    sc = tl.Scenario.preset("paper").replace({"controller.params": {"m_r": 0.6, "L_c": 1.1}})
    text = sc.to_toml()
    assert "[controller.params]" in text
    back = tl.scenario_from_toml(text)
    assert back == sc and back.controller_params == sc.controller_params


def test_bad_controller_params_name_the_field():
    with pytest.raises(tl.ScenarioError, match=r"controller\.params\.m_r"):
        tl.Scenario.preset("paper").replace({"controller.params": {"m_r": -1.0}})
    with pytest.raises(tl.ScenarioError, match=r"controller\.params\.J_Q"):
        tl.Scenario.preset("paper").replace({"controller.params": {"J_Q": [[1, 0, 0]] * 3}})


@pytest.mark.parametrize("preset", ["paper", "paper-full"])
def test_the_plants_own_values_change_no_bit(preset):
    sc = tl.Scenario.preset(preset).replace({"solver.duration": 1.0})
    p = sc.params
    same = sc.replace({"controller.params": {"m_Q": p.m_Q, "m_r": p.m_r, "L_r": p.L_r,
                                             "L_c": p.L_c, "J_r": p.rod_inertia, "g": p.g}})
    assert not same.mismatched
    a, b = tl.simulate(sc, progress=False), tl.simulate(same, progress=False)
    for name in ("state", "inputs", "tensions", "error_array"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


@pytest.mark.parametrize("model", ["reduced", "elastic"])
@pytest.mark.parametrize("believed", [0.3, 0.8])
def test_a_wrong_rod_mass_leaves_the_hover_off_by_the_predicted_amount(model, believed):
    """At rest the controller commands the vertical force its model needs,
    (2 m_Q + m_r,c)(g − k_x e_z), and the plant holds its true weight (2 m_Q + m_r) g, so
    the rod settles at e_z = g (m_r,c − m_r) / (k_x (2 m_Q + m_r,c)): below the setpoint for a
    lighter rod in the controller's model, above for a heavier one. The horizontal position
    and the rod's attitude stay on target."""
    changes = {"solver.integrator": "rk4", "solver.dt": 1e-3} if model == "elastic" else {}
    nominal = tl.simulate(_hover(model, **changes), progress=False)
    sc = _hover(model, **changes, **{"controller.params": {"m_r": believed}})
    res = tl.simulate(sc, progress=False)
    assert nominal.ok and res.ok
    p, k_x = sc.params, sc.gains.k_x
    predicted = p.g * (believed - p.m_r) / (k_x * (2.0 * p.m_Q + believed))
    assert abs(nominal.states["x_r"][-1, 2] - 1.0) < 1e-9
    assert res.states["x_r"][-1, 2] - 1.0 == pytest.approx(predicted, rel=1e-9)
    assert np.abs(res.states["x_r"][-1, :2]).max() < 1e-9
    assert res.errors["e_qr"][-1] < 1e-9
