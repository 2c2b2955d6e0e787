"""``certify`` and ``twinlift certify`` (``twinlift.analysis.certify``).

* The paper's own gains are NOT certified on the domain their simulation visits (λ_W < 0 at the
  best free constants, with W and with the paper's block W), as ``docs/equations.md`` §7 reports; a
  smaller scaling of that domain is certified a priori, with a level far below the paper's V(0).
* A user domain is evaluated a priori, with the reasons (and margins) of each failing condition.
* ``search=True`` finds gains that the same code certifies on a larger domain; their run from
  inside the certified level stays in the domain, decays at the certified rate and converges.
* The JSON has the documented keys; the command's exit codes are 0 / 1 / 2.
"""

from __future__ import annotations

import argparse
import json
import re
import warnings

import numpy as np
import pytest

import twinlift as tl
from twinlift.analysis import certify
from twinlift.analysis import lyapunov as ly
from twinlift.analysis.certify import (
    CONDITION_MEANINGS,
    initial_lyapunov,
    shrink_initial_errors,
)
from twinlift.analysis.disturbance_bound import disturbance_study
from twinlift.cli.certify import add_certify_parser, add_disturb_parser, cmd_certify, cmd_disturb

pytestmark = pytest.mark.filterwarnings("ignore::twinlift.InitialStateProjectedWarning")

REQUIRED_KEYS = {"certified", "lambda_W", "lambda_P_lower_min", "lambda_P_upper_max", "rate",
                 "domain", "gains", "reasons"}


@pytest.fixture(scope="module")
def paper_report():
    return certify(tl.Scenario.preset("paper"))


def test_paper_gains_are_not_certified_on_the_visited_domain(paper_report):
    r = paper_report
    assert r.status == "completed"
    assert not r.certified
    v = r.visited
    assert v.mode == "trajectory" and v.constants.source == "measured"
    assert v.lambda_W < -1.0  # measured: -2.71 at the best (c_x, c_qr, c_q1, c_q2)
    assert r.visited_paper.lambda_W < -1.0  # the paper's block form: -2.23
    names = [c.name for c in v.failing()]
    assert names == ["2: lambda_min(W) > 0"]
    # the visited domain is what the run measures
    run_max = r.measured
    assert run_max["V0"] > 1.0
    d = v.domain
    assert 0.0 < d.psi_r < d.psi_1 < 0.1 and 1.0 < d.e_x < 1.5
    # free constants admissible: P_lower ≻ 0
    assert v.lambda_P_lower_min > 0.0


def test_a_smaller_domain_is_certified_a_priori_but_not_the_paper_start(paper_report):
    region = paper_report.region
    assert 0.1 < region.scale < 0.5
    cert = region.certificate
    assert cert.certified and cert.mode == "domain" and cert.constants.source == "bound"
    assert cert.lambda_W > 0.0 and cert.level > 0.0
    assert paper_report.region_V0 > 1e3 * cert.level
    assert paper_report.as_dict()["region"]["initial_state_certified"] is False


def test_summary_names_the_conditions_in_words_and_prints_one_V0(paper_report):
    text = paper_report.summary_text()
    # every condition of Theorem 4.1 is explained, in words, before it is used
    for number in ("1", "2", "3", "3b"):
        assert f"condition {number:<2}  {CONDITION_MEANINGS[number]}" in text
    assert "V decreases" in text and "stay in the domain" in text
    # a failing condition is named with its meaning, never as shorthand
    assert "condition 2 (V decreases, lambda_min(W) > 0) fails: lambda_min(W) = -2.7" in text
    for shorthand in ("fails 2", "fails 1", "c's", "x template", "x visited"):
        assert shorthand not in text
    assert "the free constants c_x, c_qr, c_qj" in text
    # one V(0), defined: the region certificate's constants (the JSON's measured.V0 uses the
    # a-posteriori constants and is a different number)
    values = re.findall(r"V\(0\) = ([0-9.e+-]+)", text)
    assert values == [f"{paper_report.region_V0:.4g}"]
    assert "V(0) = 19.95 (with this certificate's free constants)" in text
    assert f"{paper_report.region.scale:.3g} × the visited domain is certified" in text
    assert "does not cover this run's start" in text


def test_report_json_has_the_keys(paper_report):
    d = paper_report.as_dict()
    assert REQUIRED_KEYS <= set(d)
    text = json.dumps(d, allow_nan=False)  # strict JSON: no NaN/inf
    back = json.loads(text)
    assert back["certified"] is False
    assert back["lambda_W"] == pytest.approx(paper_report.visited.lambda_W)
    assert set(back["gains"]) == set(ly.GAIN_NAMES)
    assert {"psi_r", "psi_1", "psi_2", "e_x", "e_v", "e_wr"} <= set(back["domain"])
    reason = back["reasons"][0]
    assert reason["name"].startswith("2") and reason["margin"] < 0
    assert back["rate"] is None  # no rate without a certificate
    assert back["region"]["certificate"]["rate"] > 0
    assert "summary" not in back
    assert "NOT certified" in paper_report.summary_text()


def test_user_domain_reports_failing_condition_and_margin():
    report = certify(tl.Scenario.preset("paper"), domain="0.005,0.005,0.05,0.05,0.05",
                     region=False)
    u = report.user
    assert u.mode == "domain" and u.lambda_W > 0.0  # the paper's gains certify this box ...
    failing = {c.name: c for c in u.failing()}
    # ... but the paper's initial state is far outside its certified sublevel set
    assert "3: V(0) < (k_qi - c_qi^2) psi_i" in failing
    c3 = failing["3: V(0) < (k_qi - c_qi^2) psi_i"]
    assert c3.margin < 0 and c3.threshold == pytest.approx(u.V0)
    assert report.as_dict()["user_domain"]["certified"] is False


def test_search_finds_certified_gains_whose_run_converges(paper_report):
    report = certify(tl.Scenario.preset("paper"), search=True, tol=0.1)
    s = report.search
    region = paper_report.region
    assert s.certificate is not None and s.certificate.certified
    assert s.scale.scale >= region.scale  # at least as large a domain as the paper's gains
    # the same code certifies the gains again
    cert = s.certificate
    again = ly.evaluate_certificate(s.scale.gains, cert.free, cert.domain, cert.constants)
    assert again.certified
    # from the scenario's own (uncertified) start the searched gains still converge
    assert s.own_start["status"] == "completed" and s.own_start["converged"]
    # from inside the certified level: stays in the domain, obeys the envelope, converges
    cs = s.certified_start
    assert cs["status"] == "completed" and cs["converged"]
    assert cs["fraction_in_domain"] == 1.0
    assert cs["V_over_envelope_max"] <= 1.0 + 1e-9
    assert cs["V0_over_level"] < 0.5
    d = report.as_dict()["search"]
    assert d["certificate"]["certified"] is True and set(d["gains"]) == set(ly.GAIN_NAMES)
    # what the searched gains certify, in one sentence without shorthand
    text = report.summary_text()
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("the searched gains"))
    assert f"certify {s.scale.scale:.3g} × the domain the 'paper' run visits" in line
    assert f"(the scenario's own gains: {report.region.scale:.3g} ×)" in line
    assert "every state with V <" in line and "1/s" in line
    assert "template" not in line


def test_shrink_initial_errors_scales_the_errors():
    sc = tl.Scenario.preset("paper")
    g = sc.gains
    free = ly.FreeConstants.fraction_of_sqrt_k(g, 0.3)

    def z0(s):
        from twinlift.engine.compile import project_initial_state
        from twinlift.reference import sample_reference

        x0, _ = project_initial_state(s.initial.to_array(), warn=False)
        xd, qd = sample_reference(s.reference, np.array([0.0]))
        return ly.trajectory_terms_from_states(x0[None], xd, qd, s.params.to_array(), g).z[0]

    full = z0(sc)
    np.testing.assert_allclose(z0(shrink_initial_errors(sc, 1.0)), full, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(z0(shrink_initial_errors(sc, 0.0)), 0.0, atol=1e-12)
    half = z0(shrink_initial_errors(sc, 0.5))
    np.testing.assert_allclose(half[:2], 0.5 * full[:2], rtol=1e-12)  # e_x, e_v exactly
    assert np.all(half[2:] < 0.75 * full[2:] + 1e-12)
    assert initial_lyapunov(shrink_initial_errors(sc, 0.1), g, free) < \
        0.05 * initial_lyapunov(sc, g, free)
    with pytest.raises(tl.ScenarioError):
        shrink_initial_errors(sc, 1.5)


# ----------------------------------------------------------------------------------------------
# command line
# ----------------------------------------------------------------------------------------------


def parse(argv):
    parser = argparse.ArgumentParser(prog="twinlift")
    sub = parser.add_subparsers(dest="command")
    add_certify_parser(sub)
    return parser.parse_args(["certify", *argv])


def test_cli_writes_json_and_exits_0(tmp_path, capsys):
    sc = tl.Scenario.preset("paper").replace({"solver.duration": 5.0}, name="short")
    path = sc.save(tmp_path / "short.toml")
    out = tmp_path / "report" / "cert.json"
    assert cmd_certify(parse([str(path), "--json", str(out),
                              "--domain", "0.005,0.005,0.05,0.05,0.05"])) == 0
    text = capsys.readouterr().out
    assert "NOT certified" in text and "user domain given with --domain" in text
    # condition 3 fails there (the start is far outside the level), named in words
    assert "condition 3 (rod and cable direction errors stay in the domain) fails" in text
    data = json.loads(out.read_text())
    assert REQUIRED_KEYS <= set(data) and data["scenario"] == "short"
    assert data["user_domain"]["domain"]["psi_r"] == 0.005


@pytest.mark.parametrize("argv, field", [
    (["--preset", "paper", "--domain", "1.5,0,0,0,0"], "domain.psi_r"),
    (["--preset", "paper", "--domain", "0.1,0.1,a,0,0"], "domain"),
    (["--preset", "paper", "--domain", "0.1,0.1"], "domain"),
    (["--preset", "nope"], "preset"),
    ([], "scenario"),
    (["x.toml", "--preset", "paper"], "scenario"),
    (["/nonexistent/x.toml"], "<file>"),
])
def test_cli_bad_input_exits_2_with_one_line(argv, field, capsys):
    assert cmd_certify(parse(argv)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("twinlift: error:") and "\n" not in err
    assert field.split(".")[0] in err or field == "<file>"


def test_cli_failed_simulation_exits_1(tmp_path, capsys):
    sc = tl.Scenario.preset("paper").replace({"solver.divergence_limit": 0.5}, name="diverges")
    path = sc.save(tmp_path / "bad.toml")
    out = tmp_path / "bad.json"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert cmd_certify(parse([str(path), "--json", str(out)])) == 1
    data = json.loads(out.read_text())
    assert data["status"] == "stopped" and data["certified"] is False
    assert "stopped" in capsys.readouterr().err


# ----------------------------------------------------------------------------------------------
# Theorem 6.1 against simulation
# ----------------------------------------------------------------------------------------------


def test_cable_disturbance_ultimate_error_is_below_the_bound_and_linear():
    """Cable disturbances (random piecewise-constant, |Δq_j| ≤ δ) on the reduced plant are the
    §6 model exactly: the measured ultimate |z| is below the Theorem 6.1 bound and scales
    linearly with δ (measured, docs/certificates.md: bound/measured 990–1290 on the cables,
    slope 1.001)."""
    sc = tl.Scenario.preset("paper").replace({"solver.duration": 10.0})
    study = disturbance_study(sc, [0.05, 0.2], "cables")
    a, b = study["levels"]
    for row in (a, b):
        assert row["status"] == "completed" and row["lambda_W"] > 0
        assert row["holds"] and row["ultimate_z"] < row["bound_z"]
        assert row["V_tail_start_over_d_1"] < 1.0  # the tail starts inside {V <= d_1}
    assert b["ultimate_z"] / a["ultimate_z"] == pytest.approx(4.0, rel=0.1)
    assert study["slope"] == pytest.approx(1.0, abs=0.1)
    assert b["bound_z"] / a["bound_z"] == pytest.approx(4.0, rel=0.2)


def parse_disturb(argv):
    parser = argparse.ArgumentParser(prog="twinlift")
    sub = parser.add_subparsers(dest="command")
    add_disturb_parser(sub)
    return parser.parse_args(["disturb", *argv])


def test_cli_disturb_writes_figure_and_json(tmp_path, capsys):
    sc = tl.Scenario.preset("paper").replace({"solver.duration": 6.0}, name="short")
    path = sc.save(tmp_path / "short.toml")
    out = tmp_path / "study"
    assert cmd_disturb(parse_disturb([str(path), "--levels", "0.02,0.1", "--out",
                                      str(out)])) == 0
    data = json.loads((out / "disturbance_study.json").read_text())
    assert [r["level"] for r in data["levels"]] == [0.02, 0.1]
    assert (out / "disturbance_study.png").stat().st_size > 1000
    assert "slope" in capsys.readouterr().out
    assert cmd_disturb(parse_disturb(["--preset", "paper", "--levels", "a,b"])) == 2
    assert cmd_disturb(parse_disturb(["--preset", "paper", "--levels", "-1"])) == 2
