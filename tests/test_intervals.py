"""Intervals of numbers estimated from samples (twinlift.intervals): Wilson for fractions, order
statistics for quantiles; checked against SciPy and by their coverage on known populations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from twinlift.errors import ScenarioError
from twinlift.intervals import quantile_interval, wilson_interval


@pytest.mark.parametrize("k, n", [(0, 32), (22, 32), (32, 32), (1, 3), (7, 256), (128, 256)])
def test_wilson_is_scipys(k, n):
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_the_quantile_interval_covers_the_true_quantile_at_its_level():
    """2000 samples of n = 64 from N(0, 1): the interval of the 90th percentile holds the true
    one (1.2816) in at least 95 % of them (order-statistic intervals are conservative), and
    never in all of them (an interval that always covers would be too wide to mean anything)."""
    rng = np.random.default_rng(7)
    truth = stats.norm.ppf(0.9)
    hits = 0
    for _ in range(2000):
        lo, hi = quantile_interval(rng.normal(size=64), 0.9)
        hits += lo <= truth <= hi
    assert 0.95 <= hits / 2000 < 0.995


def test_the_quantile_interval_brackets_the_sample_quantile_and_leaves_out_stopped_runs():
    values = np.concatenate([np.linspace(0.0, 1.0, 101), [np.nan, np.inf]])
    lo, hi = quantile_interval(values, 0.5)
    assert lo < 0.5 < hi and lo >= 0.0 and hi <= 1.0
    # with 5 samples the 95th percentile cannot be bounded above
    assert quantile_interval([1.0, 2.0, 3.0, 4.0, 5.0], 0.95)[1] == math.inf
    assert all(math.isnan(v) for v in quantile_interval([np.nan], 0.5))


@pytest.mark.parametrize("args, field", [((np.ones(3), 0.0), "q"), ((np.ones(3), 1.0), "q"),
                                         ((np.ones(3), 0.5, 1.0), "confidence")])
def test_bad_arguments_name_the_field(args, field):
    with pytest.raises(ScenarioError) as info:
        quantile_interval(*args)
    assert info.value.field == field
