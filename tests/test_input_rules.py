"""Inputs that cannot quietly mislead (issue 10), through the CLI (exit code, message) and the
library:

1. a sweep of a scenario without a ``[sweep]`` table (or one that varies nothing) is refused
   unless identical replicates are asked for (``--replicates``, ``replicates=True``);
2. the rod inertia follows ``m_r`` and ``L_r`` by ``params.J_r_rule`` unless ``J_r`` is given
   (the presets' values unchanged to the bit);
3. a step beyond the integrator's stability estimate warns, and a run it ends says so;
4. no command overwrites a completed result without ``--force``.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

import twinlift as tl
from twinlift import stability
from twinlift.cli import main
from twinlift.errors import StepSizeWarning, TwinliftWarning
from twinlift.layout import P_J_R
from twinlift.scenario import scenario_from_toml


@pytest.fixture(autouse=True)
def _quiet_projection():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        yield


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    return err[-1] if err else ""


def _short(name="short", duration=0.02, **changes):
    return tl.Scenario.preset("paper").replace({"solver.duration": duration, **changes},
                                               name=name)


# ------------------------------------------------------------------------------------------------
# 1. sweep without [sweep]
# ------------------------------------------------------------------------------------------------


def test_cli_sweep_without_sweep_table_exits_2_naming_the_table(tmp_path, capsys):
    path = _short().save(tmp_path / "plain.toml")
    out = tmp_path / "sw"
    assert main(["sweep", str(path), "--samples", "3", "--out", str(out), "--quiet"]) == 2
    line = _err_line(capsys)
    assert "the scenario has no [sweep] table" in line
    assert "nothing varies between samples" in line and "--replicates" in line
    assert "docs/sweeps.md" in line
    assert not out.exists()  # refused before anything is written


def test_cli_sweep_of_a_table_that_varies_nothing_exits_2(tmp_path, capsys):
    path = _short().replace(sweep={"samples": 3}).save(tmp_path / "empty.toml")
    assert main(["sweep", str(path), "--out", str(tmp_path / "sw"), "--quiet"]) == 2
    line = _err_line(capsys)
    assert "[sweep] table perturbs no parameter" in line and "--replicates" in line


def test_cli_sweep_replicates_runs_identical_copies(tmp_path, capsys):
    path = _short().save(tmp_path / "plain.toml")
    out = tmp_path / "rep"
    assert main(["sweep", str(path), "--samples", "2", "--out", str(out), "--replicates",
                 "--quiet", "--no-figures"]) == 0
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["samples"] == 2


def test_library_run_sweep_refuses_without_table_unless_replicates(tmp_path):
    sc = _short()
    with pytest.raises(tl.ScenarioError, match=r"no \[sweep\] table") as info:
        tl.run_sweep(sc, samples=2, out=tmp_path / "a", progress=False)
    assert info.value.field == "sweep"
    assert not (tmp_path / "a").exists()


def test_sweep_spec_of_rules():
    from twinlift.sampling import SweepSpec, sweep_spec_of

    sc = _short()
    assert sweep_spec_of(sc, replicates=True) == SweepSpec()
    varied = SweepSpec(gains={"k_x": {"distribution": "uniform", "low": -1.0, "high": 1.0}})
    assert sweep_spec_of(sc, varied) is varied
    with pytest.raises(tl.ScenarioError, match="perturbs no parameter"):
        sweep_spec_of(sc, SweepSpec())
    # per-sample seeds of a random disturbance make samples differ: that is a study
    noisy = sc.replace({"disturbance.cable_1.kind": "random", "disturbance.cable_1.bound": 0.1,
                        "disturbance.cable_1.hold": 0.01})
    assert sweep_spec_of(noisy, SweepSpec()) == SweepSpec()


# ------------------------------------------------------------------------------------------------
# 2. the rod inertia follows m_r and L_r
# ------------------------------------------------------------------------------------------------


def test_preset_rod_inertia_is_bit_identical_to_the_old_stored_values():
    # the literal expressions the presets stored as J_r before the rule existed
    old_paper = (2.0 / 3.0) * 0.5 * 1.0**2
    old_uniform = 0.5 * 1.0**2 / 3.0
    for name, old in (("paper", old_paper), ("paper-physical", old_uniform),
                      ("paper-full", old_uniform)):
        params = tl.Scenario.preset(name).params
        assert params.J_r is None  # derived, not pinned
        assert params.rod_inertia == old
        assert params.to_array()[P_J_R] == old
        assert params.j_r == old / 1.0
    assert tl.Scenario.preset("paper").params.J_r_rule == "paper"
    assert tl.Scenario.preset("paper-physical").params.J_r_rule == "uniform"


def test_changing_m_r_or_L_r_moves_J_r_by_the_rule():
    paper = tl.Scenario.preset("paper")
    physical = tl.Scenario.preset("paper-physical")
    assert paper.replace({"params.m_r": 1.0}).params.rod_inertia == (2.0 / 3.0) * 1.0
    assert physical.replace({"params.m_r": 1.0}).params.rod_inertia == 1.0 / 3.0
    assert paper.replace({"params.L_r": 2.0}).params.rod_inertia == (2.0 / 3.0) * 0.5 * 4.0
    assert physical.replace({"params.L_r": 2.0}).params.rod_inertia == 0.5 * 4.0 / 3.0


def test_explicit_J_r_wins_and_round_trips_through_toml(tmp_path):
    sc = tl.Scenario.preset("paper").replace({"params.J_r": 0.2, "params.m_r": 1.0})
    assert sc.params.rod_inertia == 0.2 and sc.params.rod_inertia_origin == "given"
    text = sc.to_toml()
    assert "J_r = 0.2" in text and "derived" not in text
    assert scenario_from_toml(text) == sc
    assert tl.load_scenario(sc.save(tmp_path / "s.toml")) == sc


def test_toml_shows_the_derived_value_as_a_comment():
    text = tl.Scenario.preset("paper").to_toml()
    assert ("# J_r = 0.333333 kg m^2 (derived: paper coefficient (2/3) m_r L_r^2"
            in text)
    assert scenario_from_toml(text) == tl.Scenario.preset("paper")
    physical = tl.Scenario.preset("paper-physical").to_toml()
    assert "# J_r = 0.166667 kg m^2 (derived: uniform thin rod m_r L_r^2/3" in physical


def test_old_toml_with_explicit_J_r_still_loads():
    text = tl.Scenario.preset("paper").to_toml()
    lines = [line for line in text.splitlines()
             if not line.startswith(("J_r_rule = ", "# J_r = "))]
    at = next(i for i, line in enumerate(lines) if line.startswith("L_c = "))
    lines.insert(at + 1, "J_r = 0.3333333333333333  # rod inertia about its centre, kg m^2")
    sc = scenario_from_toml("\n".join(lines))
    assert sc.params.J_r == 0.3333333333333333
    assert sc.params.rod_inertia == tl.Scenario.preset("paper").params.rod_inertia
    assert sc.replace({"params.m_r": 1.0}).params.rod_inertia == 0.3333333333333333  # pinned


def test_unknown_rule_names_field_value_and_allowed(tmp_path, capsys):
    data = tl.Scenario.preset("paper").to_dict()
    data["params"]["J_r_rule"] = "thin"
    with pytest.raises(tl.ScenarioError) as info:
        tl.Scenario.from_dict(data)
    assert info.value.field == "params.J_r_rule"
    message = str(info.value)
    assert "params.J_r_rule = 'thin'" in message and "'uniform'" in message
    assert "'paper'" in message
    text = tl.Scenario.preset("paper").to_toml().replace('J_r_rule = "paper"',
                                                         'J_r_rule = "thin"')
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    assert main(["scenario", "check", str(path)]) == 2
    line = _err_line(capsys)
    assert "params.J_r_rule = 'thin'" in line and "'uniform'" in line


def test_cli_scenario_show_paper_prints_the_rule(capsys):
    assert main(["scenario", "show", "paper"]) == 0
    out = capsys.readouterr().out
    assert 'J_r_rule = "paper"' in out and "# J_r = 0.333333 kg m^2 (derived:" in out
    assert "\nJ_r = " not in out


def _m_r_sweep(sc, **extra):
    from twinlift.sampling import SweepSpec, draw_samples

    spec = SweepSpec(params={"m_r": {"distribution": "uniform", "low": -0.3, "high": 0.3,
                                     "relative": True, "target": "both"}, **extra})
    return draw_samples(spec, 5, 3, scenario=sc)


@pytest.mark.parametrize("preset", ["paper", "paper-physical"])
def test_sweep_rows_move_J_r_with_m_r_by_the_rule(preset):
    from twinlift.batch import BatchProblem, arrays_from_samples, sample_scenario
    from twinlift.params import rod_inertia_by_rule

    sc = _short().replace({"params.J_r_rule": tl.Scenario.preset(preset).params.J_r_rule})
    table = _m_r_sweep(sc)
    arrays = arrays_from_samples(BatchProblem.from_scenario(sc), table)
    m_r = table["params.m_r"].to_numpy()
    expected = rod_inertia_by_rule(sc.params.J_r_rule, m_r, 1.0)
    assert np.array_equal(arrays.p_plant[:, P_J_R], expected)
    assert np.array_equal(arrays.p_ctrl[:, P_J_R], expected)
    assert len(set(expected)) == 5  # it moved
    # the scenario of one sample resolves J_r the same way, to the bit
    one, _ = sample_scenario(sc, table, 2)
    assert one.params.rod_inertia == arrays.p_plant[2, P_J_R]


def test_sweep_rows_keep_an_explicit_J_r_and_a_swept_one():
    from twinlift.batch import BatchProblem, arrays_from_samples

    pinned = _short(**{"params.J_r": 0.25})
    arrays = arrays_from_samples(BatchProblem.from_scenario(pinned), _m_r_sweep(pinned))
    assert np.all(arrays.p_plant[:, P_J_R] == 0.25)
    sc = _short()
    table = _m_r_sweep(sc, J_r={"distribution": "uniform", "low": 0.0, "high": 0.1})
    arrays = arrays_from_samples(BatchProblem.from_scenario(sc), table)
    assert np.array_equal(arrays.p_plant[:, P_J_R], table["params.J_r"].to_numpy())


# ------------------------------------------------------------------------------------------------
# 3. a step size beyond the stability estimate
# ------------------------------------------------------------------------------------------------


def test_rk4_real_axis_limit():
    x = stability.rk4_real_axis_limit()
    assert x == pytest.approx(2.785293563405282, rel=1e-12)
    assert stability.rk4_polynomial(-x) == pytest.approx(1.0, abs=1e-12)


MODES = [stability.Mode(("a",), 36.0, 12.0),  # the paper's cable loops: a double root
         stability.Mode(("b",), 2.0, 2.0 * math.sqrt(2.0)),
         stability.Mode(("c",), 100.0, 1.0),  # lightly damped: complex roots
         stability.Mode(("d",), 77000.0, 2007.0, held=False)]  # an elastic-cable-like mode


@pytest.mark.parametrize("method", ["euler", "rk4", "rk4-zoh"])
@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.fields[0])
def test_limit_is_the_exact_boundary_of_the_linear_test_problem(method, mode):
    """Iterate the linear test problem: just below the limit it decays, just above it grows."""
    h = stability.mode_step_limit(method, mode)
    assert 0.0 < h < math.inf
    assert _log_growth(stability.step_matrix(method, mode, h * (1 - 1e-3))) < -5.0
    assert _log_growth(stability.step_matrix(method, mode, h * (1 + 1e-3))) > 5.0


def _log_growth(step: np.ndarray, squarings: int = 26) -> float:
    """``log |S^n z0|`` for n = 2^squarings steps, z0 = (1, 0): repeated squaring, rescaled
    after each product so that neither overflow nor underflow hides the answer."""
    m, log_scale = step.copy(), 0.0
    for _ in range(squarings):
        m = m @ m
        log_scale *= 2.0
        norm = np.abs(m).max()
        m /= norm
        log_scale += math.log(norm)
    return log_scale + math.log(np.linalg.norm(m @ np.array([1.0, 0.0])))


def _rk4_step(f, z, h):
    k1 = f(z)
    k2 = f(z + h / 2 * k1)
    k3 = f(z + h / 2 * k2)
    k4 = f(z + h * k3)
    return z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_step_maps_are_the_integrators():
    mode = stability.Mode(("a",), 36.0, 12.0)
    A, h = mode.matrix(), 0.05
    z = np.array([0.3, -0.7])
    assert np.allclose(stability.step_matrix("euler", mode, h) @ z, z + h * A @ z, rtol=1e-14)
    assert np.allclose(stability.step_matrix("rk4", mode, h) @ z,
                       _rk4_step(lambda y: A @ y, z, h), rtol=1e-13)
    v = -mode.k_q * z[0] - mode.k_w * z[1]  # held over the step (zero-order hold)
    held = _rk4_step(lambda y: np.array([y[1], v]), z, h)
    assert np.allclose(stability.step_matrix("rk4-zoh", mode, h) @ z, held, rtol=1e-13)


def test_closed_forms_of_the_limits():
    mode = stability.Mode(("a",), 36.0, 12.0)  # double root -6
    assert stability.mode_step_limit("euler", mode) == pytest.approx(2.0 / 6.0, rel=1e-11)
    assert stability.mode_step_limit("rk4", mode) == pytest.approx(
        stability.rk4_real_axis_limit() / 6.0, rel=1e-11)
    # zero-order hold on a double integrator: Jury's test gives h < min(2/k_w, 2 k_w/k_q)
    assert stability.mode_step_limit("rk4-zoh", mode) == pytest.approx(2.0 / 12.0, rel=1e-11)
    # euler on an undamped mode: no step is stable
    assert stability.mode_step_limit("euler", stability.Mode(("u",), 4.0, 0.0)) == 0.0


@pytest.mark.parametrize("name", sorted(tl.PRESETS))
def test_presets_do_not_warn(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error", TwinliftWarning)
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        assert stability.check_step(tl.Scenario.preset(name)) is None


def test_estimates_of_the_presets_and_the_layers():
    paper = stability.step_estimate(tl.Scenario.preset("paper"))
    assert paper.limit == pytest.approx(1.0 / 3.0, rel=1e-11)
    assert paper.mode.fields in (("gains.k_q1", "gains.k_w1"), ("gains.k_q2", "gains.k_w2"))
    full = stability.step_estimate(tl.Scenario.preset("paper-full"))
    assert full.mode.fields == ("cable.kbar", "cable.cbar", "cable.eps")
    assert 1e-3 < full.limit < 1.5e-3  # the preset's dt = 1 ms is inside, 2 ms would not be
    fields = [m.fields for m in stability.closed_loop_modes(tl.Scenario.preset("paper-full"))]
    assert ("attitude.k_R", "attitude.k_Omega", "attitude.eps_R", "params.J_Q") in fields
    stiff = tl.Scenario.preset("paper-full").replace({"solver.integrator": "radau",
                                                      "attitude.enabled": False})
    assert stability.step_estimate(stiff) is None


def test_simulate_warns_and_the_fatal_event_carries_the_hint():
    sc = tl.Scenario.preset("paper").replace({"solver.duration": 20.0})
    with pytest.warns(StepSizeWarning) as caught:
        result = tl.simulate(sc, dt=0.5)
    message = str(caught[0].message)
    assert message.startswith("solver.dt = 0.5 s exceeds the stability estimate 0.333 s of euler")
    assert "gains.k_q" in message
    assert not result.ok
    assert result.failure_message().endswith(
        "(solver.dt = 0.5 s is beyond the stability estimate 0.333 s)")


def test_cli_run_with_a_huge_dt_says_so(tmp_path, capsys):
    out = tmp_path / "big"
    assert main(["run", "--preset", "paper", "--dt", "0.5", "--out", str(out), "--no-figures",
                 "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "twinlift: warning: solver.dt = 0.5 s exceeds the stability estimate 0.333 s" in err
    assert "(solver.dt = 0.5 s is beyond the stability estimate 0.333 s)" in err.splitlines()[-1]
    summary = json.loads((out / "summary.json").read_text())
    assert any("beyond the stability estimate" in e["message"] for e in summary["events"])


# ------------------------------------------------------------------------------------------------
# 4. no overwrite
# ------------------------------------------------------------------------------------------------


def test_cli_run_refuses_to_overwrite_a_completed_run_unless_force(tmp_path, capsys):
    path = _short().save(tmp_path / "s.toml")
    out = tmp_path / "o"
    argv = ["run", str(path), "--out", str(out), "--no-figures", "--quiet"]
    assert main(argv) == 0
    before = (out / "run.h5").read_bytes()
    capsys.readouterr()
    assert main([*argv, "--duration", "0.04"]) == 2
    line = _err_line(capsys)
    assert line == (f"twinlift: error: run: {out}/ already holds a completed run (run.h5); pass "
                    f"--force to overwrite or --out another folder")
    assert (out / "run.h5").read_bytes() == before  # untouched
    assert main([*argv, "--duration", "0.04", "--force"]) == 0
    assert (out / "run.h5").read_bytes() != before


def test_cli_reproduce_disturb_perturbation_refuse_before_working(tmp_path, capsys):
    (tmp_path / "r" / "paper-physical").mkdir(parents=True)
    (tmp_path / "r" / "paper-physical" / "run.h5").write_bytes(b"x")
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--quiet"]) == 2
    line = _err_line(capsys)
    assert line == (f"twinlift: error: reproduce: {tmp_path / 'r' / 'paper-physical'}/ already "
                    f"holds a run (run.h5); pass --force to overwrite or --out another folder")
    assert not (tmp_path / "r" / "paper").exists()  # refused before the first simulation
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "disturbance_study.json").write_text("{}")
    assert main(["disturb", "--preset", "paper", "--levels", "0.1", "--out",
                 str(tmp_path / "d")]) == 2
    line = _err_line(capsys)
    assert "disturb:" in line and "disturbance_study.json" in line and "--force" in line
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "perturbation.json").write_text("{}")
    assert main(["perturbation", "--eps", "0.1", "--out", str(tmp_path / "p"), "--quiet"]) == 2
    line = _err_line(capsys)
    assert "perturbation:" in line and "perturbation.json" in line and "--force" in line
    assert (tmp_path / "p" / "perturbation.json").read_text() == "{}"


def test_a_batch_warns_about_the_step_size_like_simulate():
    sc = tl.Scenario.preset("paper").replace({"solver.dt": 0.5, "solver.duration": 1.0})
    with pytest.warns(StepSizeWarning, match=r"solver\.dt = 0\.5 s exceeds the stability"):
        tl.simulate_batch(sc, initial_states=sc.initial.to_array()[None, :], progress=False)


@pytest.mark.parametrize("method", ["euler", "rk4", "rk4-zoh"])
def test_the_vectorised_scan_equals_the_scalar_spectral_radius(method):
    from twinlift.stability import Mode, spectral_radii, spectral_radius

    for mode in (Mode(("a",), 6.0, 5.0), Mode(("b",), 2.0, 0.5), Mode(("c",), 9e4, 3.0, False)):
        h = np.logspace(-4, 1, 101) / mode.rate
        scalar = np.array([spectral_radius(method, mode, x) for x in h])
        np.testing.assert_allclose(spectral_radii(method, mode, h), scalar, rtol=1e-13,
                                   atol=0.0)
