"""``twinlift compare`` and :func:`twinlift.analysis.compare.compare` (docs/compare.md)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from twinlift.analysis.compare import METRICS, compare, parse_controllers, study_scenarios
from twinlift.cli import main
from twinlift.errors import ScenarioError


@pytest.fixture(scope="module")
def small():
    study = study_scenarios(duration=1.0)
    return {"paper": study["paper"], "gusts": study["gusts"]}


def test_compare_is_reproducible_and_complete(small):
    first = compare(small, ["geometric", "lqr"], samples=4, seed=5)
    again = compare(small, ["geometric", "lqr"], samples=4, seed=5)
    pd.testing.assert_frame_equal(first, again)
    assert list(first.columns) == ["scenario", "controller", *METRICS]
    assert list(zip(first["scenario"], first["controller"], strict=True)) == [
        ("paper", "geometric"), ("paper", "lqr"), ("gusts", "geometric"), ("gusts", "lqr")]
    assert (first["robust.samples"] == 4).all()
    # every estimate from the batch carries its interval
    for name in ("robust.success", "robust.completed", "robust.final_e_x_p90"):
        assert (first[f"{name}_lo"] <= first[name]).all() and \
            (first[name] <= first[f"{name}_hi"]).all(), name
    assert first["robust.completed"].between(0, 1).all()
    other = compare(small, ["geometric"], samples=4, seed=6)
    assert not np.array_equal(other["robust.final_e_x_p90"], first["robust.final_e_x_p90"][::2])


def test_compare_metrics_are_those_of_the_nominal_run(small):
    import warnings

    import twinlift as tl

    table = compare({"paper": small["paper"]}, ["decoupled"], samples=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = tl.simulate(small["paper"].replace({"controller.kind": "decoupled"}))
    row = table.iloc[0]
    late = r.t >= row["settle_after"] - 1e-12
    assert row["settle_after"] == 0.5  # half the 1-s run: shorter than the 5 s default
    assert row["rms.e_x"] == pytest.approx(np.sqrt(np.mean(r.errors["e_x"][late] ** 2)))
    assert row["rms.e_x.run"] == pytest.approx(np.sqrt(np.mean(r.errors["e_x"] ** 2)))
    assert row["u_peak"] == pytest.approx(r.thrust_norms.max())  # applied = commanded here
    assert row["tension_min"] == pytest.approx(r.tensions.min())
    assert bool(row["success"]) == r.verdict().success and row["failure"] == r.verdict().failure
    hover = (r.scenario.params.m_Q + 0.5 * r.scenario.params.m_r) * r.scenario.params.g
    squared = ((r.inputs - np.array([0.0, 0.0, hover])) ** 2).sum(axis=(1, 2))
    assert row["effort"] == pytest.approx(
        np.sum(0.5 * (squared[1:] + squared[:-1]) * np.diff(r.t)) / r.t[-1])
    assert np.isnan(row["M_peak"])  # no attitude layer, no moments
    assert row["robust.samples"] == 0 and np.isnan(row["robust.success"])


def test_every_column_is_design_independent():
    """No column measures a controller's own targets: neither the cable errors (against one
    design's desired cable states) nor |z| (which holds them)."""
    for column in METRICS:
        assert not any(key in column for key in ("e_q1", "e_q2", "e_w1", "e_w2", "final.max",
                                                 "settling_time")), column


def test_paired_differences_pair_the_same_samples():
    from twinlift.analysis.compare import paired_differences

    index = pd.RangeIndex(6, name="sample")
    base = pd.DataFrame({"status": ["completed"] * 6, "final.e_x": [1.0, 2, 3, 4, 5, 6],
                         "success": [True, True, False, True, False, True]}, index=index)
    other = base.assign(**{"final.e_x": base["final.e_x"] + [0.1, 0.3, 0.2, 0.1, 0.3, 0.2],
                           "success": [True, False, False, True, True, True]})
    paired = paired_differences({("s", "a"): base, ("s", "b"): other}).set_index("metric")
    e = paired.loc["final.e_x"]
    d = np.array([0.1, 0.3, 0.2, 0.1, 0.3, 0.2])
    assert e["controller"] == "b" and e["reference"] == "a" and e["n"] == 6
    assert e["mean_difference"] == pytest.approx(d.mean())
    from scipy import stats

    half = stats.t.ppf(0.975, 5) * d.std(ddof=1) / np.sqrt(6)
    assert (e["ci_lo"], e["ci_hi"]) == pytest.approx((d.mean() - half, d.mean() + half))
    # an unpaired comparison of the same numbers would be far wider: the pairing matters
    assert e["ci_hi"] - e["ci_lo"] < 0.1 * np.ptp(base["final.e_x"])
    assert paired.loc["success", "mean_difference"] == pytest.approx(0.0)
    shuffled = other.set_axis(pd.RangeIndex(1, 7, name="sample"))
    with pytest.raises(ScenarioError, match="different samples"):
        paired_differences({("s", "a"): base, ("s", "b"): shuffled})


@pytest.mark.parametrize("text, message", [
    ("geometric,pid", "'pid' is not a controller; allowed: geometric, decoupled, lqr"),
    ("lqr,lqr", "lists a controller twice"), (" , ", "give at least one")])
def test_bad_controller_lists_are_refused(text, message):
    with pytest.raises(ScenarioError, match=message):
        parse_controllers(text)


def test_cli_writes_the_tables_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", "paper", "--controllers", "geometric,decoupled", "--samples", "2",
            "--duration", "0.5", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("| scenario | controller |")
    for name in ("compare.csv", "compare.md", "compare.json", "compare_errors.png",
                 "compare_bars.png", "compare_pareto.png", "compare_paired.csv"):
        assert (out / name).stat().st_size > 0, name
    data = json.loads((out / "compare.json").read_text())
    assert data["controllers"] == ["geometric", "decoupled"] and len(data["rows"]) == 2
    assert [p["controller"] for p in data["paired"]] == ["decoupled", "decoupled"]
    assert "paired differences on the same 2 samples" in printed
    assert pd.read_csv(out / "compare.csv")["controller"].tolist() == ["geometric", "decoupled"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--force" in err[0] and "compare.json" in err[0]
    assert main([*argv, "--force"]) == 0


@pytest.mark.parametrize("argv, message", [
    (["compare", "nowhere", "--out", "{out}"], "SCENARIO = 'nowhere': not a file; allowed"),
    (["compare", "paper", "--controllers", "pid", "--out", "{out}"], "'pid' is not a controller"),
])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, message):
    argv = [a.replace("{out}", str(tmp_path / "x")) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "x").exists()


def test_the_robustness_batch_runs_the_elastic_and_attitude_models():
    """Batches cover every model: the robustness columns of paper-full are numbers, not NaN."""
    import twinlift as tl

    full = tl.Scenario.preset("paper-full").replace({"solver.duration": 0.2})
    row = compare({"paper-full": full}, ["geometric"], samples=3, seed=2).iloc[0]
    assert row["robust.samples"] == 3
    assert 0.0 <= row["robust.completed"] <= 1.0 and np.isfinite(row["robust.final_e_x_p90"])
