"""Bad input, table-driven: every scenario field, wrong types, out of range, NaN/inf, missing
keys, unknown keys, malformed TOML.

Each case is a TOML file a user could write. Loading it must raise ``twinlift.ScenarioError``
(a ``ValueError``) whose ``field`` is the path of the culprit and whose one-line message starts
with that path; ``twinlift run FILE`` must print that line on stderr and exit 2. The cases extend
those of ``test_scenario.py`` and ``test_io_cli.py`` (no case is repeated here).
"""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
import warnings

import pytest

import twinlift as tl
from twinlift.cli import main

NAN = float("nan")
INF = float("inf")


# ------------------------------------------------------------------------------------------
# a TOML writer that can also write what a scenario must reject (nan, inf, wrong types)
# ------------------------------------------------------------------------------------------


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(data: dict, path: tuple[str, ...] = ()) -> str:
    scalars = {k: v for k, v in data.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    lines = [f"[{'.'.join(path)}]"] if path and (scalars or not tables) else []
    lines += [f"{k} = {_toml_value(v)}" for k, v in scalars.items()]
    text = "\n".join(lines) + ("\n" if lines else "")
    for k, v in tables.items():
        text += "\n" + to_toml(v, (*path, k))
    return text


def paper_data() -> dict:
    return tl.Scenario.preset("paper").to_dict()


def _set(path: str, value):
    def edit(data):
        keys = path.split(".")
        node = data
        for key in keys[:-1]:
            node = node.setdefault(key, {})
        node[keys[-1]] = value
    return edit


def _delete(path: str):
    def edit(data):
        keys = path.split(".")
        node = data
        for key in keys[:-1]:
            node = node[key]
        del node[keys[-1]]
    return edit


def _text(old: str, new: str, count: int = 1):
    """An edit of the TOML text itself (for malformed files)."""
    return ("text", old, new, count)


ROTATING = {"kind": "rotating", "axis": [0.0, 0.0, 1.0], "initial": [0.0, 1.0, 0.0], "rate": 0.5}
SINES = {"kind": "sines", "amplitude": [[1.0, 0.0, 0.0]], "angular_frequency": [[1.0, 1.0, 1.0]],
         "phase": [[0.0, 0.0, 0.0]]}

# (id, edit, expected field, a phrase the message must contain)
CASES = [
    # ---- params: wrong type, out of range, non-finite, wrong shape, missing
    ("m_Q-string", _set("params.m_Q", "0.755"), "params.m_Q", "valid number, got str"),
    ("m_Q-bool", _set("params.m_Q", True), "params.m_Q", "valid number, got bool"),
    ("m_r-nan", _set("params.m_r", NAN), "params.m_r", "finite"),
    ("L_c-zero", _set("params.L_c", 0.0), "params.L_c", "greater than 0"),
    ("L_c-inf", _set("params.L_c", INF), "params.L_c", "finite"),
    ("L_r-nan", _set("params.L_r", NAN), "params.L_r", "finite"),
    ("J_r-negative", _set("params.J_r", -0.1), "params.J_r", "greater than 0"),
    ("J_r-string", _set("params.J_r", "thin rod"), "params.J_r", "valid number"),
    ("J_Q-two-rows", _set("params.J_Q", [[1.0, 0, 0], [0, 1.0, 0]]), "params.J_Q",
     "too few elements"),
    ("J_Q-four-rows", _set("params.J_Q", [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, 0, 1.0]]),
     "params.J_Q", "too many elements"),
    ("J_Q-scalar", _set("params.J_Q", 0.1), "params.J_Q", "3×3 array"),
    ("J_Q-not-a-body", _set("params.J_Q", [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.3]]), "params.J_Q",
     "triangle inequality"),
    ("J_Q-nan-entry", _set("params.J_Q", [[0.1, 0, 0], [0, 0.1, 0], [0, 0, NAN]]),
     "params.J_Q[2][2]", "finite"),
    ("g-inf", _set("params.g", INF), "params.g", "finite"),
    ("m_Q-missing", _delete("params.m_Q"), "params.m_Q", "required field is missing"),
    ("params-scalar", _set("params", 3), "params", "must be a table"),
    ("params-missing", _delete("params"), "params", "required field is missing"),
    # ---- gains
    ("k_v-negative", _set("gains.k_v", -6.0), "gains.k_v", "only for positive gains"),
    ("k_qr-nan", _set("gains.k_qr", NAN), "gains.k_qr", "finite"),
    ("k_wr-string", _set("gains.k_wr", "fast"), "gains.k_wr", "valid number"),
    ("k_q2-int-zero", _set("gains.k_q2", 0), "gains.k_q2", "greater than 0"),
    ("k_w1-missing", _delete("gains.k_w1"), "gains.k_w1", "required field is missing"),
    ("gains-unknown", _set("gains.k_z", 1.0), "gains.k_z", "did you mean 'k_x'"),
    # ---- solver
    ("duration-zero", _set("solver.duration", 0.0), "solver.duration", "greater than 0"),
    ("duration-negative", _set("solver.duration", -20.0), "solver.duration", "greater than 0"),
    ("duration-inf", _set("solver.duration", INF), "solver.duration", "finite"),
    ("dt-nan", _set("solver.dt", NAN), "solver.dt", "finite"),
    ("dt-string", _set("solver.dt", "0.002"), "solver.dt", "valid number"),
    ("divergence-negative", _set("solver.divergence_limit", -1.0), "solver.divergence_limit",
     "greater than 0"),
    ("separation-negative", _set("solver.min_separation", -0.1), "solver.min_separation",
     "greater than or equal to 0"),
    ("integrator-case", _set("solver.integrator", "RK4"), "solver.integrator",
     "did you mean 'rk4'"),
    ("integrator-number", _set("solver.integrator", 4), "solver.integrator", "'euler'"),
    ("dt-above-duration", _set("solver.duration", 0.001), "solver.dt", "must not exceed duration"),
    # ---- initial state
    ("x_r-nan-entry", _set("initial.x_r", [1.0, NAN, -1.0]), "initial.x_r[1]", "finite"),
    ("v_r-four", _set("initial.v_r", [1.0, 2.0, 3.0, 4.0]), "initial.v_r", "too many elements"),
    ("omega_1-string", _set("initial.omega_1", "0"), "initial.omega_1", "array of 3 numbers"),
    ("q_2-zero", _set("initial.q_2", [0.0, 0.0, 0.0]), "initial.q_2", "must be nonzero"),
    ("q_r-overflow", _set("initial.q_r", [1e300, 1e300, 0.0]), "initial.q_r", "overflows"),
    ("q_r-bool-entry", _set("initial.q_r", [True, 0.0, 0.0]), "initial.q_r[0]", "valid number"),
    ("x_r-missing", _delete("initial.x_r"), "initial.x_r", "required field is missing"),
    # ---- controller
    ("min_cable_force-zero", _set("controller.min_cable_force", 0.0), "controller.min_cable_force",
     "greater than 0"),
    ("feedforward-typo", _set("controller.feedforward", "exact "), "controller.feedforward",
     "did you mean 'exact'"),
    ("controller-unknown", _set("controller.gain", 1.0), "controller.gain", "unknown key"),
    # ---- reference (discriminated unions: the path is the user's, without pydantic's tag)
    ("position-kind", _set("reference.position.kind", "spline"), "reference.position.kind",
     "unknown kind"),
    ("position-kind-missing", _delete("reference.position.kind"), "reference.position.kind",
     "required field is missing"),
    ("amplitude-two", _set("reference.position.amplitude", [1.0, 2.0]),
     "reference.position.amplitude", "too few elements"),
    ("frequency-inf", _set("reference.position.angular_frequency", [INF, 0.0, 0.0]),
     "reference.position.angular_frequency[0]", "finite"),
    ("setpoint-missing", _set("reference.position", {"kind": "setpoint"}),
     "reference.position.position", "required field is missing"),
    ("sines-ragged", _set("reference.position", {**SINES, "phase": [[0, 0, 0], [0, 0, 0]]}),
     "reference.position", "same number of terms"),
    ("sines-empty", _set("reference.position", {**SINES, "amplitude": []}),
     "reference.position.amplitude", "at least 1 item"),
    ("attitude-kind", _set("reference.attitude.kind", "rotate"), "reference.attitude.kind",
     "did you mean 'rotating'"),
    ("rotating-axis-zero", _set("reference.attitude", {**ROTATING, "axis": [0.0, 0.0, 0.0]}),
     "reference.attitude.axis", "must be nonzero"),
    ("rotating-rate-nan", _set("reference.attitude", {**ROTATING, "rate": NAN}),
     "reference.attitude.rate", "finite"),
    ("attitude-direction-two", _set("reference.attitude.direction", [0.0, 1.0]),
     "reference.attitude.direction", "too few elements"),
    ("attitude-unknown", _set("reference.attitude.directon", [0.0, 1.0, 0.0]),
     "reference.attitude.directon", "did you mean 'direction'"),
    # ---- disturbance
    ("disturbance-kind", _set("disturbance.rod_force", {"kind": "gust"}),
     "disturbance.rod_force.kind", "'sinusoidal'"),
    ("bound-negative", _set("disturbance.rod_force", {"kind": "constant", "bound": -1.0}),
     "disturbance.rod_force.bound", "greater than or equal to 0"),
    ("seed-fraction", _set("disturbance.cable_1", {"kind": "random", "seed": 1.5}),
     "disturbance.cable_1.seed", "valid integer"),
    ("seed-bool", _set("disturbance.cable_2", {"kind": "random", "seed": True}),
     "disturbance.cable_2.seed", "valid integer, got bool"),
    ("seed-too-big", _set("disturbance.cable_2", {"kind": "random", "seed": 2**63}),
     "disturbance.cable_2.seed", "less than or equal to 9223372036854775807"),
    ("hold-zero", _set("disturbance.rod_torque", {"kind": "random", "hold": 0.0}),
     "disturbance.rod_torque.hold", "greater than 0"),
    ("disturbance-direction-zero",
     _set("disturbance.cable_1", {"kind": "constant", "bound": 1.0, "direction": [0, 0, 0]}),
     "disturbance.cable_1.direction", "must be nonzero"),
    ("frequency-nan", _set("disturbance.rod_force", {"kind": "sinusoidal", "frequency": NAN}),
     "disturbance.rod_force.frequency", "finite"),
    ("disturbance-unknown", _set("disturbance.cable_3", {"kind": "constant"}),
     "disturbance.cable_3", "did you mean 'cable_2'"),
    # ---- elastic cables and the attitude layer
    ("eps-zero", _set("cable.eps", 0.0), "cable.eps", "greater than 0"),
    ("kbar-negative", _set("cable.kbar", -4.0), "cable.kbar", "greater than 0"),
    ("tension_only-string", _set("cable.tension_only", "yes"), "cable.tension_only",
     "valid boolean"),
    ("damping-alone", _set("cable.damping", 1.0), "cable", "damping needs stiffness"),
    ("attitude-enabled-int", _set("attitude.enabled", 1), "attitude.enabled", "valid boolean"),
    ("b1d-zero", _set("attitude.b1d", [0.0, 0.0, 0.0]), "attitude.b1d", "must be nonzero"),
    ("min_thrust-zero", _set("attitude.min_thrust", 0.0), "attitude.min_thrust", "greater than 0"),
    ("desired_rates", _set("attitude.desired_rates", "forward"), "attitude.desired_rates",
     "'backward'"),
    # ---- top level
    ("model", _set("model", "rigid"), "model", "'reduced'"),
    ("name-number", _set("name", 3), "name", "valid string"),
    ("description-array", _set("description", ["a"]), "description", "valid string"),
    ("top-unknown", _set("solvr", {"dt": 0.01}), "solvr", "did you mean 'solver'"),
    # ---- malformed TOML (the field is "<toml>"; the message names line and column)
    ("toml-unclosed-table", _text("[params]", "[params"), "<toml>", "line"),
    ("toml-duplicate-key", _text("m_Q = 0.755", "m_Q = 0.755\nm_Q = 0.8"), "<toml>", "line"),
    ("toml-missing-value", _text("m_Q = 0.755", "m_Q ="), "<toml>", "line"),
    ("toml-bare-word", _text('integrator = "euler"', "integrator = euler"), "<toml>", "line"),
    ("toml-duplicate-table", _text("[gains]", "[params]\n[gains]"), "<toml>", "line"),
    ("toml-array-of-tables", _text("[gains]", "[[gains]]"), "gains", "must be a table"),
]


def _scenario_text(edit) -> str:
    if isinstance(edit, tuple) and edit[0] == "text":
        _, old, new, count = edit
        text = tl.Scenario.preset("paper").to_toml()
        assert old in text, old
        return text.replace(old, new, count)
    data = copy.deepcopy(paper_data())
    edit(data)
    return to_toml(data)


def names_field(message: str, field: str) -> bool:
    """The message names ``field``: as its path, or (a rule across the fields of one table) as
    ``<table>: <key> = ...``, e.g. ``solver: dt = 0.002 must not exceed duration = 0.001``."""
    table, _, key = field.rpartition(".")
    return field in message or bool(table and f"{table}: {key} = " in message)


def test_there_are_at_least_forty_distinct_cases():
    assert len(CASES) >= 40
    assert len({c[0] for c in CASES}) == len(CASES)
    assert len({_scenario_text(c[1]) for c in CASES}) == len(CASES)  # distinct files


def test_the_toml_writer_of_this_file_is_faithful():
    """Control: the unedited preset written by this file's writer loads back unchanged."""
    assert tl.scenario_from_toml(to_toml(paper_data())) == tl.Scenario.preset("paper")


@pytest.mark.parametrize(("edit", "field", "phrase"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_input_raises_scenario_error_naming_the_field(edit, field, phrase):
    text = _scenario_text(edit)
    with pytest.raises(tl.ScenarioError) as info:
        tl.scenario_from_toml(text, source="case.toml")
    error = info.value
    message = str(error)
    assert isinstance(error, ValueError)
    assert error.field == field, message
    assert "\n" not in message
    assert phrase in message, message
    if field == "<toml>":
        assert message.startswith("case.toml: malformed TOML"), message
    else:
        table, _, key = field.rpartition(".")
        assert message.startswith((field, f"{table}: {key} = ")), message


@pytest.mark.parametrize(("edit", "field", "phrase"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_cli_run_exits_2_with_the_field_on_one_line(edit, field, phrase, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(_scenario_text(edit))
    out = tmp_path / "out"
    code = _exit_code(["run", str(path), "--out", str(out), "--no-figures"])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, captured.err
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("twinlift: error: "), lines[0]
    assert str(path) in lines[0] if field == "<toml>" else names_field(lines[0], field)
    assert phrase in lines[0]
    assert not out.exists()  # nothing is written for bad input


def test_check_subcommand_reports_the_same_line(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(_scenario_text(_set("gains.k_v", -6.0)))
    assert _exit_code(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("twinlift: error: gains.k_v = -6.0: Input should be greater than 0")


def test_console_script_exits_2_with_one_line(tmp_path):
    """The installed entry point (a real process), not only ``main()``."""
    path = tmp_path / "bad.toml"
    path.write_text(_scenario_text(_set("solver.integrator", "RK4")))
    proc = subprocess.run([sys.executable, "-m", "twinlift", "run", str(path), "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, check=False,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert "\n" not in line, line
    assert line.startswith("twinlift: error: solver.integrator = 'RK4': Input should be 'euler'")
    assert line.endswith("(did you mean 'rk4'?)")


# waypoint references (minimum-snap position, waypoint attitude): times strictly increasing
SNAP = {"kind": "minimum-snap", "times": [0.0, 1.0, 2.0],
        "waypoints": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 1.0, 0.0]]}
TURNS = {"kind": "waypoints", "times": [0.0, 1.0, 2.0],
         "directions": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]}
WAYPOINT_CASES = [
    ("snap-times-decreasing", _set("reference.position", {**SNAP, "times": [0.0, 2.0, 1.0]}),
     "reference.position.times", "strictly increasing"),
    ("snap-times-repeated", _set("reference.position", {**SNAP, "times": [0.0, 1.0, 1.0]}),
     "reference.position.times", "strictly increasing"),
    ("snap-lengths", _set("reference.position", {**SNAP, "times": [0.0, 1.0]}),
     "reference.position", "same length"),
    ("snap-time-nan", _set("reference.position", {**SNAP, "times": [0.0, 1.0, NAN]}),
     "reference.position.times[2]", "finite"),
    ("turns-times-repeated", _set("reference.attitude", {**TURNS, "times": [0.0, 1.0, 1.0]}),
     "reference.attitude.times", "strictly increasing"),
    ("turns-direction-zero",
     _set("reference.attitude", {**TURNS, "directions": [[1.0, 0, 0], [0, 0, 0], [1.0, 0, 0]]}),
     "reference.attitude.directions[1]", "must be nonzero"),
]


def _waypoint_kinds_available() -> bool:
    try:
        tl.Scenario.preset("paper").replace({"reference.position": SNAP,
                                             "reference.attitude": TURNS})
    except tl.ScenarioError:
        return False
    return True


@pytest.mark.skipif(not _waypoint_kinds_available(), reason="no waypoint references yet")
@pytest.mark.parametrize(("edit", "field", "phrase"), [c[1:] for c in WAYPOINT_CASES],
                         ids=[c[0] for c in WAYPOINT_CASES])
def test_waypoint_times_and_shapes_are_validated(edit, field, phrase, tmp_path, capsys):
    text = _scenario_text(edit)
    with pytest.raises(tl.ScenarioError) as info:
        tl.scenario_from_toml(text)
    assert info.value.field == field and str(info.value).startswith(field), str(info.value)
    assert phrase in str(info.value)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert _exit_code(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]


# ------------------------------------------------------------------------------------------
# other entry points of bad input: overrides, files, the message format
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("override", "field"), [
    ({"dt": -1.0}, "solver.dt"),
    ({"dt": NAN}, "solver.dt"),
    ({"duration": INF}, "solver.duration"),
    ({"integrator": "rk45"}, "solver.integrator"),
    ({"feedforward": "full"}, "controller.feedforward"),
    ({"divergence_limit": 0.0}, "solver.divergence_limit"),
    ({"dt": 1.0, "duration": 0.5}, "solver.dt"),
])
def test_simulate_overrides_are_validated(override, field):
    with pytest.raises(tl.ScenarioError) as info:
        tl.simulate(tl.Scenario.preset("paper"), **override)
    assert info.value.field == field and names_field(str(info.value), field)


def test_simulate_rejects_what_is_not_a_scenario():
    with pytest.raises(tl.ScenarioError, match="expected a twinlift.Scenario, got dict"):
        tl.simulate(paper_data())


@pytest.mark.parametrize(("argv", "needle"), [
    (["--duration", "nan"], "--duration"),
    (["--dt", "inf"], "--dt"),
    (["--dt", "fast"], "--dt"),
    (["--feedforward", "full"], "--feedforward"),
    (["--dt", "1.0", "--duration", "0.5"], "must not exceed duration"),
])
def test_cli_overrides_exit_2_with_one_line(argv, needle, capsys):
    code = _exit_code(["run", "--preset", "paper", "--no-figures", *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and needle in err and len(err.splitlines()) == 1, err


def test_cli_directory_instead_of_file(tmp_path, capsys):
    assert _exit_code(["run", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "cannot read scenario file" in err and len(err.splitlines()) == 1


def test_empty_file_names_the_first_missing_table():
    with pytest.raises(tl.ScenarioError) as info:
        tl.scenario_from_toml("")
    assert info.value.field == "params"
    assert str(info.value).startswith("params: required field is missing (and 3 more errors)")


def test_long_values_are_shortened_and_the_message_stays_one_line():
    bad = {"kind": "sines", "amplitude": [[1.0, 2.0, 3.0]] * 50,
           "angular_frequency": [[1.0, 1.0, 1.0]] * 49, "phase": [[0.0, 0.0, 0.0]] * 50}
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.preset("paper").replace({"reference.position": bad})
    message = str(info.value)
    assert "\n" not in message and len(message) < 300, message
    assert "(got 50, 49, 50)" in message


def test_the_error_names_the_value_and_what_is_allowed():
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.preset("paper").replace({"solver.integrator": "rk45"})
    message = str(info.value)
    assert message.startswith("solver.integrator = 'rk45': Input should be 'euler', 'rk4-zoh'")
    assert message.endswith("(did you mean 'rk4'?)")
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.preset("paper").replace({"reference.position.kind": "spline"})
    assert str(info.value).startswith("reference.position.kind = 'spline': unknown kind (did you "
                                      "mean 'sines'?); allowed: 'lissajous', ")


def test_inertia_messages_say_what_is_wrong():
    sc = tl.Scenario.preset("paper")
    with pytest.raises(tl.ScenarioError, match=r"symmetric: \[0\]\[1\] = 0.5 but \[1\]\[0\] = 0.0"):
        sc.replace({"params.J_Q": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]})
    with pytest.raises(tl.ScenarioError, match="smallest eigenvalue is -1"):
        sc.replace({"params.J_Q": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]})
    # a flat plate (J1 + J2 = J3 exactly) is a rigid body: accepted
    sc.replace({"params.J_Q": [[0.1, 0, 0], [0, 0.2, 0], [0, 0, 0.3]]})


# ------------------------------------------------------------------------------------------
# known gaps (see docs/reliability.md, "Known gaps"): these document the required behaviour
# and fail loudly (strict xfail) once it is implemented, so that the marker is removed
# ------------------------------------------------------------------------------------------


def test_non_utf8_file_is_a_scenario_error(tmp_path):
    path = tmp_path / "latin1.toml"
    text = tl.Scenario.preset("paper").to_toml().encode()
    path.write_bytes(text.replace(b'name = "paper"', b'name = "caf\xe9"'))  # latin-1 é
    with pytest.raises(tl.ScenarioError) as info:
        tl.load_scenario(path)
    assert info.value.field == "<file>" and "UTF-8" in str(info.value)


@pytest.mark.parametrize("change", [{"solver.duration": 1e12}, {"solver.dt": 1e-300}])
def test_a_grid_too_large_to_allocate_is_rejected_up_front(change):
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.preset("paper").replace(change)
    assert info.value.field.startswith("solver")


def test_random_hold_far_below_the_step_is_rejected():
    with pytest.raises(tl.ScenarioError):
        tl.Scenario.preset("paper").replace(
            {"disturbance.rod_force": {"kind": "random", "bound": 1.0, "hold": 1e-12}})


@pytest.mark.parametrize("name", ["/etc", "../outside", "a/b", "", "."])
def test_name_must_be_a_plain_folder_name(name):
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.preset("paper").replace(name=name)
    assert info.value.field == "name" and "plain folder name" in str(info.value)


def test_description_must_be_writable_text():
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.preset("paper").replace(description="half a pair \ud800")
    assert info.value.field == "description"


def _exit_code(argv):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        try:
            return main(argv)
        except SystemExit as exc:  # argparse errors
            return exc.code
