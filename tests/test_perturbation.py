"""The elastic → reduced study (``twinlift.analysis.perturbation``, ``twinlift perturbation``).

* the measured deviation of the elastic closed loop from the reduced one shrinks with ε with a
  fitted slope ≥ 1 for the rod position (Proposition 4.3 claims O(ε); E27 reports O(ε²), which
  is what is measured: 2.1 with the static start, 1.8 with the unstretched one over the default
  ε list and 20 s); the unstretched start's rod velocity is O(ε) (the initial layer);
* the step rule: the fast scale is really ε/s_max — steps within RK4's stability bound are
  stable, a few times beyond it diverge; the deviations are converged in dt;
* the helpers (angles, slopes, the bound on the eigenvalues of A) on exact data;
* the command: ``perturbation.json`` with its fields, the PNG/PDF figure, exit codes.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import warnings

import numpy as np
import pytest

import twinlift as tl
from conftest import random_params, random_state
from twinlift.analysis.perturbation import (
    QUANTITIES,
    a_max_bound,
    boundary_layer_roots,
    build_perturbation_figure,
    deviations,
    fast_rate_bound,
    fit_slope,
    run_perturbation_study,
    stable_step,
)
from twinlift.cli.perturbation import add_perturbation_parser, cmd_perturbation
from twinlift.layout import Q_1, Q_2, Q_R, STATE_SIZE, X_R
from twinlift.models.reduced import tension_system

EPS = (0.1, 0.05, 0.025)


@functools.cache
def _study(start, duration=3.0):
    return run_perturbation_study(eps_list=EPS, start=start, duration=duration)


# ---------------------------------------------------------------------------------------------
# ε → 0
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("start", ["static", "unstretched"])
def test_elastic_loop_converges_to_reduced_loop(start):
    """3 s, ε = 0.1, 0.05, 0.025. Measured slopes (position, attitude, cables, velocity):
    static 2.15, 2.31, 2.21, 1.65; unstretched 1.70, 1.74, 1.71, 0.96."""
    study = _study(start)
    assert study["all_completed"]
    assert study["eps"] == list(EPS)
    for key in ("position", "attitude", "cables"):
        values = study[f"max_{key}"]
        assert all(a > b > 0 for a, b in zip(values[:-1], values[1:], strict=True)), (key, values)
    assert study["slope_position"] >= 1.0
    # what is measured, not only what the paper claims (E27): second order in the position
    assert study["slope_position"] > 1.5
    assert study["slope_attitude"] > 1.5 and study["slope_cables"] > 1.5
    if start == "unstretched":  # the rod velocity is O(ε) in the initial layer
        assert 0.8 < study["slope_velocity"] < 1.2
    else:
        assert study["slope_velocity"] > 1.4
    # the largest deviation is small already at ε = 0.1 (k = 400 N/m)
    assert study["max_position"][0] < 1e-2


def test_deviations_are_converged_in_dt():
    """Re-run at twice the step: the change is ≤ 5.3e-5 of each deviation (measured; RK4 makes
    the error at the step used ~1/15 of that); the reduced reference changes by 2.4e-10 m."""
    study = _study("static")
    for run in study["runs"]:
        check = run["dt_check"]
        assert check["status"] == "completed"
        assert check["relative_to_deviation"] < 1e-3
        assert run["h_lambda_max_bound"] <= 0.5 + 1e-12
        assert run["dt"] * run["lambda_max_initial"] <= run["h_lambda_max_bound"]
    assert study["reduced"]["dt_check"]["difference"]["position"] < 1e-3 * min(
        study["max_position"])


def test_step_rule_is_the_stability_bound():
    """At ε = 0.05: κ = h s_max/ε = 2.5 (inside RK4's region for every mode) runs; κ = 6 (beyond
    it even for the actual, smaller eigenvalues of A; measured threshold ≈ 3.7) diverges."""
    base = tl.Scenario.preset("paper-physical").replace(
        {"model": "elastic", "cable.eps": 0.05, "solver.integrator": "rk4",
         "solver.duration": 3.0})
    params = base.params.to_array()
    k, c = base.cable.stiffness_and_damping(base.params.m_Q)
    kbar, cbar = k * 0.05**2, c * 0.05
    runs = {}
    for kappa in (2.5, 6.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
            runs[kappa] = tl.simulate(base, dt=stable_step(0.05, kbar, cbar, params, kappa))
    assert runs[2.5].ok and runs[2.5].errors["e_x"][-1] < 0.1
    assert not runs[6.0].ok


# ---------------------------------------------------------------------------------------------
# helpers on exact data
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
def test_a_max_bounds_the_eigenvalues_of_A(seed):
    """At random states and parameters (cables anywhere), λ_max(A) ≤ 1/m_Q + 2/m_r + 2 L_r²/J_r;
    with both cables along one line perpendicular to the rod, λ_max = 1/m_Q + max(2/m_r,
    2 L_r²/J_r): each half of the bound is attained (by the (1, 1) and the (1, −1) mode)."""
    rng = np.random.default_rng(seed)
    params = random_params(rng)
    bound = a_max_bound(params)
    for _ in range(20):
        x = random_state(rng, max_cable_angle=math.pi)
        A11, A12, A22, _, _ = tension_system(x, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), params)
        assert np.linalg.eigvalsh([[A11, A12], [A12, A22]]).max() <= bound * (1 + 1e-12)
    x = np.zeros(STATE_SIZE)
    x[Q_R:Q_R + 3] = (0.0, 1.0, 0.0)
    x[Q_1:Q_1 + 3] = x[Q_2:Q_2 + 3] = (0.0, 0.0, -1.0)
    A11, A12, A22, _, _ = tension_system(x, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), params)
    top = np.linalg.eigvalsh([[A11, A12], [A12, A22]]).max()
    m_Q, m_r, L_r, J_r = params[0], params[1], params[2], params[4]
    assert top == pytest.approx(1.0 / m_Q + max(2.0 / m_r, 2.0 * L_r**2 / J_r), rel=1e-12)


def test_boundary_layer_roots_and_rate():
    kbar, cbar, a = 4.0, 2.0 * math.sqrt(4.0 * 0.755), 1.0 / 0.755
    s = boundary_layer_roots(kbar, cbar, a)  # critical damping of one cable at a = 1/m_Q
    np.testing.assert_allclose(s, [-cbar * a / 2] * 2, rtol=1e-6)
    assert all(abs(r**2 + cbar * a * r + kbar * a) < 1e-9 for r in s)
    params = tl.Scenario.preset("paper-physical").params.to_array()
    a_max = a_max_bound(params)
    assert a_max == pytest.approx(1 / 0.755 + 2 / 0.5 + 2 * 1.0 / (0.5 / 3))
    rate = fast_rate_bound(kbar, cbar, params)
    assert rate == pytest.approx(np.abs(boundary_layer_roots(kbar, cbar, a_max)).max())
    assert stable_step(0.1, kbar, cbar, params, 0.5) == pytest.approx(0.05 / rate)


def test_deviations_and_slopes_on_exact_data():
    n = 50
    t = np.linspace(0.0, 1.0, n)
    red = np.zeros((n, STATE_SIZE))
    red[:, Q_R + 1] = red[:, Q_1 + 2] = 1.0
    red[:, Q_2 + 2] = -1.0
    el = red.copy()
    el[:, X_R] = 3e-3 * t
    angle = 2e-4 * t
    el[:, Q_R:Q_R + 3] = np.stack([np.sin(angle), np.cos(angle), 0 * t], axis=1)
    el[:, Q_2:Q_2 + 3] = np.stack([np.sin(5 * angle), 0 * t, -np.cos(5 * angle)], axis=1)
    fine = np.repeat(el, 3, axis=0)  # stride 3 picks the original rows
    d = deviations(fine, red, 3)
    assert d["position"] == pytest.approx(3e-3, rel=1e-12)
    assert d["attitude"] == pytest.approx(2e-4, rel=1e-9)
    assert d["cables"] == pytest.approx(1e-3, rel=1e-9)
    assert d["velocity"] == 0.0
    eps = [0.1, 0.05, 0.025]
    assert fit_slope(eps, [3.0 * e**2 for e in eps]) == pytest.approx(2.0, abs=1e-12)
    assert fit_slope(eps, [1.0, math.nan, 1.0 / 16.0]) == pytest.approx(2.0)
    assert fit_slope([0.1], [1.0]) is None


# ---------------------------------------------------------------------------------------------
# the command line
# ---------------------------------------------------------------------------------------------


def _parse(argv):
    parser = argparse.ArgumentParser(prog="twinlift")
    add_perturbation_parser(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


def test_perturbation_command_writes_json_and_figure(tmp_path, capsys):
    out = tmp_path / "study"
    args = _parse(["perturbation", "--eps", "0.1,0.05", "--kbar", "4", "--start", "unstretched",
                   "--duration", "0.5", "--out", str(out), "--quiet"])
    assert cmd_perturbation(args) == 0
    data = json.loads((out / "perturbation.json").read_text())
    assert data["eps"] == [0.1, 0.05] and data["start"] == "unstretched" and data["kbar"] == 4.0
    assert data["cbar"] == pytest.approx(2 * math.sqrt(4 * 0.755))
    for key in QUANTITIES:
        assert len(data[f"max_{key}"]) == 2 and all(v > 0 for v in data[f"max_{key}"])
        assert isinstance(data[f"slope_{key}"], float)
    for key in ("slope_position", "slope_attitude", "slope_cables"):
        assert data[key] > 0.5
    assert [r["eps"] for r in data["runs"]] == [0.1, 0.05]
    assert all(r["status"] == "completed" for r in data["runs"])
    for name in ("perturbation.png", "perturbation.pdf"):
        assert (out / name).stat().st_size > 1000
    assert (out / "perturbation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = capsys.readouterr().out
    assert "fitted slopes" in text and "0.05" in text


@pytest.mark.parametrize("argv", [["--eps", "0.1,-0.05"], ["--eps", "abc"], ["--kbar", "0"],
                                  ["--start", "loose"], ["--duration", "-1"]])
def test_perturbation_command_rejects_bad_input(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        _parse(["perturbation", *argv])
    assert exc.value.code == 2


def test_perturbation_wired_into_twinlift_cli(tmp_path):
    """``twinlift perturbation`` through :func:`twinlift.cli.main`."""
    from twinlift import cli

    assert "perturbation" in {command.name for command in cli.COMMAND_TABLE}
    out = tmp_path / "p"
    assert cli.main(["perturbation", "--eps", "0.1,0.05", "--duration", "0.3", "--out", str(out),
                     "--quiet", "--no-dt-check"]) == 0
    assert (out / "perturbation.json").is_file() and (out / "perturbation.png").is_file()


def test_figure_has_log_axes_and_slopes():
    study = _study("static")
    fig = build_perturbation_figure(study)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any(f"slope {study['slope_position']:.2f}" in s for s in labels)
    fig.clear()


def test_undamped_cables_destabilise_the_loop_and_exit_1(tmp_path, capsys):
    """c̄ = 0 (the boundary layer only marginally stable, outside the theory): the reduced-model
    controller on undamped elastic cables diverges (measured at t = 1.45 s for ε = 0.1, with
    h|λ| = 0.08, far inside RK4's region: not a numerical instability). The command still writes
    its files, reports the stopped run and exits 1."""
    out = tmp_path / "undamped"
    args = _parse(["perturbation", "--eps", "0.1", "--cbar", "0", "--duration", "3",
                   "--out", str(out), "--quiet", "--no-dt-check"])
    assert cmd_perturbation(args) == 1
    data = json.loads((out / "perturbation.json").read_text())
    assert not data["all_completed"] and data["runs"][0]["status"] == "stopped"
    assert "diverged" in data["runs"][0]["failure"]
    assert data["runs"][0]["h_lambda_max_bound"] < 0.2
    assert data["slope_position"] is None
    assert (out / "perturbation.png").is_file()
    assert "a run stopped" in capsys.readouterr().err


def test_study_with_an_adaptive_integrator_agrees_with_rk4():
    """LSODA for the elastic runs (recorded every 1 ms; the reduced run stays RK4): the same
    deviations as the RK4 study to 1e-4 relative (measured 3e-5 at ε = 0.1, 0.05 over 0.5 s)."""
    rk4 = run_perturbation_study(eps_list=(0.1, 0.05), duration=0.5, check_dt=False)
    lsoda = run_perturbation_study(eps_list=(0.1, 0.05), duration=0.5, integrator="lsoda")
    assert lsoda["adaptive"] and lsoda["all_completed"]
    assert lsoda["reduced"]["status"] == "completed"
    assert [r["dt"] for r in lsoda["runs"]] == [1e-3, 1e-3]
    assert all(r["h_lambda_max_bound"] is None for r in lsoda["runs"])
    assert all(r["dt_check"]["rtol"] == pytest.approx(1e-10) for r in lsoda["runs"])
    for key in QUANTITIES:
        np.testing.assert_allclose(lsoda[f"max_{key}"], rk4[f"max_{key}"], rtol=1e-4)
