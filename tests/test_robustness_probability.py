"""Robustness as probabilities (twinlift/analysis/robustness.py): the scan and its refinement on
synthetic responses (no simulation), the Wilson interval against SciPy, and one small real
study with its JSON."""

from __future__ import annotations

import json
import math
import warnings

import pytest

from twinlift.analysis.robustness import (
    best_lower_bound,
    margin,
    pointwise,
    scan_and_refine,
    summarise,
    wilson_interval,
)
from twinlift.errors import ScenarioError

# ------------------------------------------------------------------------------------------
# the Wilson interval
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("k, n", [(0, 1), (1, 1), (0, 3), (2, 3), (3, 3), (7, 10), (0, 50),
                                  (49, 50), (50, 50), (13, 200)])
@pytest.mark.parametrize("confidence", [0.95, 0.8, 0.99])
def test_wilson_interval_matches_scipy(k, n, confidence):
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    low, high = wilson_interval(k, n, confidence)
    assert low == pytest.approx(ci.low, abs=1e-12)
    assert high == pytest.approx(ci.high, abs=1e-12)
    assert 0.0 <= low <= k / n <= high <= 1.0


def test_all_passing_lower_bound_is_n_over_n_plus_z2():
    z2 = 1.959963984540054 ** 2
    for n in (1, 2, 3, 10, 73, 74):
        assert best_lower_bound(n) == pytest.approx(n / (n + z2), rel=1e-12)
    # 0.95 is first reachable with 73 seeds all passing
    assert best_lower_bound(72) < 0.95 <= best_lower_bound(73)


def test_wilson_interval_of_no_trials_is_undefined():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


@pytest.mark.parametrize("args, name", [((0, -1), "n"), ((1, 2.5), "n"), ((4, 3), "successes"),
                                        ((-1, 3), "successes"), ((1.5, 3), "successes"),
                                        ((1, 3, 1.0), "confidence")])
def test_wilson_interval_bad_input_names_the_argument(args, name):
    with pytest.raises(ScenarioError) as e:
        wilson_interval(*args)
    assert e.value.field == name and name in str(e.value)


# ------------------------------------------------------------------------------------------
# scan and refine on synthetic responses
# ------------------------------------------------------------------------------------------


def _island(x: float) -> bool:
    """Succeeds below 0.30, fails on [0.30, 0.32), succeeds again on [0.32, 0.45), fails
    beyond: a non-monotone response with its real edge at 0.45."""
    return x < 0.30 or 0.32 <= x < 0.45


def test_every_bracket_is_refined_and_the_island_is_reported():
    calls = []

    def evaluate(pairs):
        calls.append(len(pairs))
        return [_island(x) for _, x in pairs]

    grid = [i / 20 for i in range(13)]  # 0 .. 0.6: 0.30 fails, 0.35 and 0.40 succeed
    state, batches = scan_and_refine(evaluate, grid, 1, rel_tol=0.01)
    assert batches == len(calls) and calls[0] == len(grid)
    s = summarise(state, deterministic=True)
    # the three brackets where success changes are all refined to rel_tol
    edges = [(a, b) for a, b in zip(s.xs[:-1], s.xs[1:], strict=True)
             if state[a] != state[b]]
    assert len(edges) == 3
    for a, b in edges:
        assert b - a <= 0.01 * b
    (lo1, hi1), (lo2, hi2), (lo3, hi3) = edges
    assert lo1 < 0.30 <= hi1 and lo2 < 0.32 <= hi2 and lo3 < 0.45 <= hi3
    # the fail -> pass bracket is reported as non-monotone, with the seed that does it
    assert s.non_monotone == [{"easier": lo2, "harder": hi2, "seeds": [0]}]
    # the threshold sits before the first failure: not at the real edge 0.45 nor in the island
    lo, hi = s.level_bracket
    assert (lo, hi) == (lo1, hi1) and lo < 0.30 <= hi
    assert s.all_pass_bracket == s.level_bracket
    assert s.level_reachable and s.best_lower_bound == 1.0


def test_the_threshold_is_not_placed_inside_a_fail_to_pass_bracket():
    """A response that fails at its easiest values and succeeds at harder ones: the first
    bracket is fail -> pass, and no threshold is placed inside it."""
    state, _ = scan_and_refine(pointwise(lambda s, x: 0.2 <= x < 0.7),
                               [i / 10 for i in range(11)], 1)
    s = summarise(state, deterministic=True)
    assert s.level_bracket == (None, 0.0) and s.all_pass_bracket == (None, 0.0)
    assert len(s.non_monotone) == 1
    region = s.non_monotone[0]
    assert region["easier"] < 0.2 <= region["harder"] and region["harder"] - region["easier"] \
        <= 0.01 * region["harder"]


def test_discrete_axes_stop_at_one_step():
    state, _ = scan_and_refine(pointwise(lambda s, x: x <= 37), [1, 20, 40, 60], 1,
                               discrete=True)
    s = summarise(state, deterministic=True)
    assert s.level_bracket == (37.0, 38.0)
    assert all(float(x).is_integer() for x in state)


def _seeded(seed: int, x: float) -> bool:
    """Seed 3 fails from 0.2 on; every other seed from 0.5 + 0.001·seed on."""
    return x < (0.2 if seed == 3 else 0.5 + 0.001 * seed)


def test_probabilities_and_an_unreachable_level_with_few_seeds():
    state, _ = scan_and_refine(pointwise(_seeded), [i / 10 for i in range(11)], 5)
    s = summarise(state, level=0.95)
    assert not s.level_reachable and s.level_bracket == (None, None)
    assert s.best_lower_bound == pytest.approx(5 / (5 + 1.959963984540054 ** 2))
    lo, hi = s.all_pass_bracket  # seed 3 fails first
    assert lo < 0.2 <= hi
    i = s.xs.index(0.3)
    assert (s.successes[i], s.trials[i]) == (4, 5)
    assert s.ci[i] == pytest.approx(wilson_interval(4, 5))
    assert [b[1] for b in s.seed_brackets][3] == hi


def test_the_level_threshold_with_enough_seeds():
    """With 80 seeds the 95 % lower bound of 79/80 is 0.933: a level of 0.9 holds past seed 3's
    failure at 0.2, up to where the other seeds fail (0.5 .. 0.579)."""
    state, _ = scan_and_refine(pointwise(_seeded), [i / 10 for i in range(11)], 80,
                               max_iterations=3)
    s = summarise(state, level=0.9)
    assert s.level_reachable
    lo, hi = s.level_bracket
    assert 0.45 < lo < hi <= 0.6
    assert s.all_pass_bracket[0] < 0.2
    k = {x: s.successes[i] for i, x in enumerate(s.xs)}
    assert k[lo] < 80 and wilson_interval(k[lo], 80)[0] >= 0.9 > wilson_interval(k[hi], 80)[0]


def test_summarise_rejects_a_bad_level():
    with pytest.raises(ScenarioError) as e:
        summarise({0.0: (True,)}, level=1.5)
    assert e.value.field == "level"


def test_margin_directions():
    assert margin(0.04, 0.02, "larger") == 2.0
    assert margin(10.0, 18.5, "smaller") == 1.85
    assert margin(0.04, 0.0, "larger") is None  # an ideal vehicle: no finite factor
    assert margin(10.0, None, "smaller") is None  # no limit at all
    assert margin(None, 1.0, "larger") is None


# ------------------------------------------------------------------------------------------
# one small real study (the paper's reduced plant, 5 s)
# ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    from twinlift.cli import main

    out = tmp_path_factory.mktemp("rob") / "paper"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(["robustness", "--preset", "paper", "--duration", "5", "--knobs",
                     "delay,noise", "--points", "5", "--seeds", "2", "--out", str(out)])
    return code, out


def test_a_real_study_writes_the_new_fields(small, capsys):
    code, out = small
    assert code == 0
    data = json.loads((out / "robustness.json").read_text())
    for name in ("delay", "noise"):
        r = data["knobs"][name]
        n = len(r["value_run"])
        assert n >= 5 and r["value_run"] == sorted(r["value_run"])
        for key in ("successes", "trials", "probability", "ci_low", "ci_high"):
            assert len(r[key]) == n
        for k, t, p, lo, hi in zip(r["successes"], r["trials"], r["probability"], r["ci_low"],
                                   r["ci_high"], strict=True):
            assert p == k / t and lo <= p <= hi
        assert r["spacing"] == "log" and r["grid"][0] == 0.0
        assert {"threshold_level", "threshold_level_bracket", "threshold_all_pass",
                "threshold_all_pass_bracket", "non_monotone", "own_value", "margin",
                "level", "level_reachable", "deterministic"} <= set(r)
        # the old fields keep their meaning: threshold = the easiest per-seed threshold
        assert r["threshold"] == r["threshold_all_pass"]
    delay, noise = data["knobs"]["delay"], data["knobs"]["noise"]
    assert delay["deterministic"] and delay["trials"][0] == 1 and delay["level_reachable"]
    assert delay["own_value"] == 0.0 and delay["margin"] is None
    assert delay["threshold_level"] == delay["threshold_all_pass"]
    lo, hi = delay["threshold_level_bracket"]
    assert hi is None or hi - lo == pytest.approx(0.002)  # one plant step
    # 2 seeds: the level 0.95 cannot be reached (lower bound 2/(2 + z^2) = 0.342)
    assert not noise["deterministic"] and noise["trials"][0] == 2
    assert not noise["level_reachable"] and noise["threshold_level"] is None
    assert noise["best_lower_bound"] == pytest.approx(2 / (2 + 1.959963984540054 ** 2))
    assert (out / "robustness.png").stat().st_size > 0


def test_the_cli_says_when_the_level_is_unreachable(small, capsys):
    code, out = small
    # the printer, fed the study back from its JSON (which so round-trips into KnobResult)
    from twinlift.analysis.robustness import KnobResult
    from twinlift.cli.robustness import _print_study

    data = json.loads((out / "robustness.json").read_text())
    fields = set(KnobResult.__dataclass_fields__)
    study = {k: KnobResult(**{f: v for f, v in r.items() if f in fields})
             for k, r in data["knobs"].items()}
    _print_study(study, out)
    text = capsys.readouterr().out
    assert "unreachable: with 2 seeds" in text and "0.342 < 0.95" in text
    assert "every seed passes" in text and "delay (max)" in text
    assert "no delay" in text


def test_bad_cli_input_exits_2(tmp_path, capsys):
    from twinlift.cli import main

    base = ["robustness", "--preset", "paper", "--duration", "1", "--out", str(tmp_path / "x")]
    for extra, word in ((["--map", "delay"], "map"), (["--map", "delay,delay"], "map"),
                        (["--map", "delay,lag"], "map"), (["--range", "delay=0"], "--range"),
                        (["--range", "lag=0,1"], "--range"), (["--level", "0"], "level"),
                        (["--spacing", "cubic"], "spacing")):
        try:
            code = main(base + extra)
        except SystemExit as exc:  # argparse's own choices: exit 2 too
            code = exc.code
        assert code == 2, extra
        assert word in capsys.readouterr().err, extra


def test_a_small_map(tmp_path):
    from twinlift import Scenario
    from twinlift.analysis.robustness import robustness_map, write_robustness_map

    sc = Scenario.preset("paper").replace({"solver.duration": 5.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = robustness_map(sc, "delay", "thrust_max", points=3)
    assert m.deterministic and m.trials == 1 and m.runs == 9
    assert len(m.probability) == 3 and all(len(row) == 3 for row in m.probability)
    assert m.x_values[0] == 0.0 and m.y_values == sorted(m.y_values, reverse=True)
    assert all(p in (0.0, 1.0) for row in m.probability for p in row)
    assert m.probability[0][0] == 1.0  # the easiest corner: no delay, 10x hover thrust
    paths = write_robustness_map(m, sc, tmp_path)
    data = json.loads(paths["json"].read_text())
    assert data["knob_x"] == "delay" and data["probability"] == m.probability
    assert paths["png"].stat().st_size > 0
    assert not math.isnan(data["ci_low"][0][0])


# ------------------------------------------------------------------------------------------
# the reviewer's finding on paper-full (slow: the full model's compile and ~80 runs)
# ------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_paper_full_motor_lag_is_non_monotone_near_30_ms(tmp_path, capsys):
    """paper-full (rk4-zoh). Judged by the old all-norm criterion (``--criterion converged``)
    the lag passes at 29.9 ms, diverges at exactly 30 ms (a knife edge: 29.99 and 30.01 ms
    pass) and passes again up to ~41 ms: on the reviewer's 0.5-ms grid the study reports the
    fail -> pass bracket at 30 ms and puts the threshold below it. Those passes flip the
    quadrotors (tilt > 90 deg): by the verdict (the default) the threshold is below 10 ms and
    monotone. Neither reports the old 31.1 ms, which came from bisecting [0, 0.125] s across
    the knife edge at 31.25 ms."""
    from twinlift.cli import main

    base = ["robustness", "--preset", "paper-full", "--integrator", "rk4-zoh", "--knobs",
            "motor_time_constant"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main([*base, "--criterion", "converged", "--spacing", "linear", "--range",
                     "motor_time_constant=0.02,0.045", "--points", "51", "--out",
                     str(tmp_path / "fine")]) == 0
        assert main([*base, "--out", str(tmp_path / "default")]) == 0
    text = capsys.readouterr().out
    fine = json.loads((tmp_path / "fine" / "robustness.json").read_text())
    r = fine["knobs"]["motor_time_constant"]
    assert any(g["easier"] <= 0.030 < g["harder"] <= 0.0305 for g in r["non_monotone"])
    lo, hi = r["threshold_level_bracket"]
    assert lo < 0.030 and hi == pytest.approx(0.030)
    assert "fails then passes in 1 bracket(s): [0.03," in text
    default = json.loads((tmp_path / "default" / "robustness.json").read_text())
    verdict = default["knobs"]["motor_time_constant"]
    t = verdict["threshold_level"]
    assert 0.005 < t < 0.010 and not verdict["non_monotone"]
    for threshold in (t, r["threshold_level"]):
        assert not 0.0305 <= threshold <= 0.0315
