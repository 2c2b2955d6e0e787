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


def test_the_papers_inertia_is_not_a_0755_kg_frames():
    """E32: the paper's J_Q with m_Q = 0.755 kg puts the mass 0.33-0.43 m from the axes (radii
    of gyration); the same J_Q with the 4.34 kg of Lee, Leok & McClamroch (2010) has its yaw
    radius 0.178 m, inside their 0.315-m arms."""
    from twinlift.feasibility import radii_of_gyration

    paper = tl.Scenario.preset("paper").params
    radii = radii_of_gyration(paper)
    assert [round(r, 3) for r in radii] == [0.33, 0.335, 0.427]
    assert radii[-1] == pytest.approx((0.1377 / 0.755) ** 0.5, rel=1e-12)
    heavy = paper.model_copy(update={"m_Q": 4.34})
    yaw = radii_of_gyration(heavy)[-1]
    assert yaw == pytest.approx(0.178, abs=5e-4) and yaw < 0.315


def test_an_inertia_beyond_the_rotor_arms_is_reported(tmp_path, capsys):
    from twinlift.feasibility import inertia_problems

    rotors = {"arm_length": 0.17, "thrust_coefficient": 3e-6, "drag_coefficient": 5e-8,
              "speed_max": 2500.0}
    sc = tl.Scenario.preset("paper-full").replace({"solver.integrator": "rk4-zoh",
                                                    "vehicle.rotors": rotors})
    (problem,) = inertia_problems(sc)
    assert "params.J_Q" in problem and "vehicle.rotors.arm_length = 0.17 m" in problem
    small = sc.replace({"params.J_Q": [[0.004, 0, 0], [0, 0.004, 0], [0, 0, 0.007]]})
    assert inertia_problems(small) == []  # sqrt(0.007/0.755) = 0.096 m < 0.17 m
    path = tmp_path / "s.toml"
    path.write_text(sc.to_toml())
    assert main(["scenario", "check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "radii of gyration sqrt(J/m_Q) = 0.33, 0.335, 0.427 m" in out
    assert "exceeds vehicle.rotors.arm_length" in out
