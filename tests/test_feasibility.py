"""A set-up the vehicle cannot hold is said before it runs; a run that stopped says where."""

from __future__ import annotations

import warnings

import pytest

import twinlift as tl
from twinlift.cli import main
from twinlift.feasibility import hover_margins, hover_thrust, static_problems


def test_the_hover_thrust_is_the_quadrotor_and_half_the_rod():
    sc = tl.Scenario.preset("paper")
    p = sc.params
    assert hover_thrust(sc) == pytest.approx((p.m_Q + 0.5 * p.m_r) * p.g)
    assert hover_thrust(sc) == pytest.approx(9.86, abs=0.01)
    assert static_problems(sc) == [] and hover_margins(sc) == {}


@pytest.mark.parametrize("limit, infeasible", [(5.0, True), (9.85, True), (9.87, False),
                                               (18.5, False)])
def test_a_thrust_limit_below_hover_is_named(limit, infeasible):
    sc = tl.Scenario.preset("paper").replace({"vehicle.thrust_max": limit})
    problems = static_problems(sc)
    assert bool(problems) == infeasible
    if infeasible:
        assert "vehicle.thrust_max" in problems[0] and "cannot hover" in problems[0]
    assert hover_margins(sc)["vehicle.thrust_max"] == pytest.approx(limit / hover_thrust(sc))


def test_rotors_that_cannot_lift_the_share_are_named():
    rotors = {"arm_length": 0.2, "thrust_coefficient": 1e-6, "drag_coefficient": 1e-8,
              "speed_max": 1000.0}  # 4 k_f w^2 = 4 N < 9.86 N
    sc = tl.Scenario.preset("paper-full").replace({"vehicle.rotors": rotors,
                                                   "solver.integrator": "rk4-zoh"})
    problems = static_problems(sc)
    assert len(problems) == 1 and "vehicle.rotors.speed_max" in problems[0]


@pytest.mark.filterwarnings("ignore::twinlift.InitialStateProjectedWarning")
def test_simulate_warns_before_an_infeasible_run():
    sc = tl.Scenario.preset("paper").replace({"vehicle.thrust_max": 5.0,
                                              "solver.duration": 0.2})
    with pytest.warns(tl.InfeasibleSetupWarning, match="vehicle.thrust_max"):
        tl.simulate(sc, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", tl.InfeasibleSetupWarning)
        tl.simulate(tl.Scenario.preset("paper").replace({"solver.duration": 0.2}),
                    progress=False)


def test_cli_run_warns_on_one_line_and_a_stopped_run_says_where(tmp_path, capsys):
    sc = tl.Scenario.preset("paper").replace({"vehicle.thrust_max": 5.0,
                                              "solver.divergence_limit": 5.0})
    path = tmp_path / "weak.toml"
    path.write_text(sc.to_toml())
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--no-figures"])
    out, err = capsys.readouterr()
    assert code == 1  # the rod falls: diverged
    warning = [line for line in err.splitlines() if "vehicle.thrust_max" in line]
    assert len(warning) == 1 and "cannot hover" in warning[0]
    assert "final errors at t = T" not in out
    assert "errors at the last sample" in out and "stopped" in out


def test_scenario_check_reports_the_hover_margin(tmp_path, capsys):
    path = tmp_path / "limited.toml"
    path.write_text(tl.Scenario.preset("paper").replace({"vehicle.thrust_max": 18.5}).to_toml())
    assert main(["scenario", "check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "vehicle.thrust_max: 18.5 N = 1.88 x the hover thrust 9.859 N" in out
