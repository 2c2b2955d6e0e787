"""Scenarios: presets, TOML round trip, and bad input named precisely."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from pydantic import ValidationError

import twinlift as tl
from twinlift.scenario import load_scenario, scenario_from_toml


def test_presets_follow_equations_section_8():
    paper = tl.Scenario.preset("paper")
    physical = tl.Scenario.preset("paper-physical")
    assert paper.params.rod_inertia == pytest.approx(2 / 3 * 0.5 * 1.0**2, rel=1e-15)
    assert physical.params.rod_inertia == pytest.approx(0.5 * 1.0**2 / 3, rel=1e-15)
    assert paper.gains.k_wr == pytest.approx(2 * math.sqrt(2), rel=1e-15)
    assert (paper.solver.integrator, paper.solver.dt, paper.solver.duration) == ("euler", 0.002,
                                                                                  20.0)
    assert paper.solver.n_steps == 10_000
    # both presets differ in the rod-inertia rule only
    assert paper.replace({"params.J_r_rule": "uniform"}, name=physical.name,
                         description=physical.description) == physical


def test_unknown_preset_is_named():
    with pytest.raises(tl.ScenarioError, match="unknown preset.*paper"):
        tl.Scenario.preset("papr")


@pytest.mark.parametrize("name", sorted(tl.PRESETS))
def test_toml_round_trip_is_identity(name, tmp_path):
    sc = tl.Scenario.preset(name)
    text = sc.to_toml()
    assert tomllib.loads(text) == sc.to_dict()  # the writer emits exactly the model's data
    assert scenario_from_toml(text) == sc
    assert load_scenario(sc.save(tmp_path / "s.toml")) == sc


def test_uniform_rod_default_when_J_r_omitted():
    data = tl.Scenario.preset("paper").to_dict()
    del data["params"]["J_r_rule"]
    sc = tl.Scenario.from_dict(data)
    assert sc.params.rod_inertia == pytest.approx(0.5 / 3)
    assert sc.params.j_r == pytest.approx(0.5 / 3)


def test_scenario_is_immutable():
    sc = tl.Scenario.preset("paper")
    with pytest.raises(ValidationError):
        sc.solver.dt = 1.0  # type: ignore[misc]


BAD = [
    ({"params.m_Q": -0.755}, "params.m_Q", "greater than 0"),
    ({"params.m_r": 0.0}, "params.m_r", "greater than 0"),
    ({"params.L_r": -1.0}, "params.L_r", "greater than 0"),
    ({"params.J_r": float("nan")}, "params.J_r", "finite"),
    ({"params.g": -9.81}, "params.g", "greater than or equal to 0"),
    ({"params.m_Q": "heavy"}, "params.m_Q", "valid number"),
    ({"params.J_Q": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}, "params.J_Q", "positive definite"),
    ({"params.J_Q": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]}, "params.J_Q", "symmetric"),
    ({"gains.k_x": 0.0}, "gains.k_x", "greater than 0"),
    ({"gains.k_w2": float("inf")}, "gains.k_w2", "finite"),
    ({"solver.dt": 0.0}, "solver.dt", "greater than 0"),
    ({"solver.dt": -0.002}, "solver.dt", "greater than 0"),
    ({"solver.dt": 30.0}, "solver", "must not exceed duration"),
    ({"solver.integrator": "rk45"}, "solver.integrator", "euler"),
    ({"controller.feedforward": "some"}, "controller.feedforward", "exact"),
    ({"initial.q_1": [0.0, 0.0, 0.0]}, "initial.q_1", "direction is required"),
    ({"initial.q_r": [0.0, 1.0]}, "initial.q_r", "missing"),
    ({"reference.attitude.direction": [0, 0, 0]}, "reference.attitude", "direction is required"),
    ({"params.mass": 1.0}, "params.mass", "unknown key"),
    ({"solver.step": 0.1}, "solver.step", "unknown key"),
    ({"model": "elastic-ish"}, "model", "reduced"),
]


@pytest.mark.parametrize(("change", "field", "reason"), BAD, ids=[b[1] + "-" + b[2] for b in BAD])
def test_bad_values_name_the_field(change, field, reason):
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.preset("paper").replace(change)
    message = str(info.value)
    assert message.startswith(field), message
    assert reason in message, message
    assert isinstance(info.value, ValueError)
    assert "\n" not in message


def test_unknown_key_suggests_the_closest():
    with pytest.raises(tl.ScenarioError, match=r"params\.mQ: unknown key \(did you mean 'm_Q'\?\)"):
        tl.Scenario.preset("paper").replace({"params.mQ": 1.0})
    with pytest.raises(tl.ScenarioError, match=r"did you mean 'amplitude'"):
        tl.Scenario.preset("paper").replace({"reference.position.amplitud": [1, 2, 3]})


def test_malformed_toml_and_missing_file(tmp_path):
    with pytest.raises(tl.ScenarioError, match="malformed TOML"):
        scenario_from_toml("[params\nm_Q = 1")
    with pytest.raises(tl.ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "absent.toml")


def test_missing_table_is_named():
    data = tl.Scenario.preset("paper").to_dict()
    del data["gains"]
    with pytest.raises(tl.ScenarioError, match="^gains: required field is missing"):
        tl.Scenario.from_dict(data)


def test_time_grid_covers_duration():
    sc = tl.Scenario.preset("paper").replace({"solver.dt": 0.3, "solver.duration": 1.0})
    t = sc.time_grid()
    assert sc.solver.n_steps == 4 and t[-1] >= 1.0 and np.allclose(np.diff(t), 0.3)
