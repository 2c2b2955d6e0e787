"""Intervals for numbers estimated from samples: a success fraction (:func:`wilson_interval`)
and a quantile (:func:`quantile_interval`). Every study reports its estimates with one of them
(``docs/verdict.md``)."""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np

from twinlift.errors import ScenarioError


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval ``(low, high)`` of a success probability from ``successes``
    of ``n`` independent trials, at two-sided ``confidence`` (0 < confidence < 1); ``(nan, nan)``
    for no trials.

    ``(c ∓ h)`` with ``c = (k + z²/2)/(n + z²)``, ``h = z/(n + z²) · sqrt(k(n−k)/n + z²/4)``,
    ``z`` the standard normal quantile at ``1 − (1 − confidence)/2``; with every trial a success
    the low end is ``n/(n + z²)``. The same as
    ``scipy.stats.binomtest(k, n).proportion_ci(confidence, method="wilson")`` (tested)."""
    if isinstance(n, bool) or int(n) != n or n < 0:
        raise ScenarioError(f"n = {n!r}: need a whole number of trials >= 0", field="n")
    if isinstance(successes, bool) or int(successes) != successes or not 0 <= successes <= n:
        raise ScenarioError(f"successes = {successes!r}: need a whole number in 0 .. n = {n}",
                            field="successes")
    if not 0.0 < confidence < 1.0:
        raise ScenarioError(f"confidence = {confidence!r}: must lie in (0, 1)",
                            field="confidence")
    if n == 0:
        return math.nan, math.nan
    k, n = int(successes), int(n)
    z = NormalDist().inv_cdf(0.5 + 0.5 * confidence)
    z2 = z * z
    centre = (k + 0.5 * z2) / (n + z2)
    half = z / (n + z2) * math.sqrt(k * (n - k) / n + 0.25 * z2)
    # the exact ends at k = 0 and k = n (round-off would leave them a few ulps inside)
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return low, high


def quantile_interval(values, q: float, confidence: float = 0.95) -> tuple[float, float]:
    """A distribution-free interval ``(low, high)`` for the ``q``-quantile of the population the
    finite ``values`` were drawn from: the order statistics ``x_(l) <= x_(u)`` with
    ``P(l <= B < u) >= confidence`` for ``B ~ Binomial(n, q)`` (the number of samples below the
    quantile), ``l, u`` the binomial quantiles at ``(1 ∓ confidence)/2``. An end beyond the
    samples is ``-inf``/``inf`` (too few samples to bound it); no finite value: ``(nan, nan)``.
    Non-finite values (runs that stopped) are left out."""
    from scipy.stats import binom

    if not 0.0 < q < 1.0:
        raise ScenarioError(f"q = {q!r}: must lie in (0, 1)", field="q")
    if not 0.0 < confidence < 1.0:
        raise ScenarioError(f"confidence = {confidence!r}: must lie in (0, 1)",
                            field="confidence")
    x = np.sort(np.asarray(values, dtype=float).ravel())
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return math.nan, math.nan
    alpha = 1.0 - confidence
    low_rank = int(binom.ppf(alpha / 2.0, n, q))  # x_(l), 1-based: l = low_rank
    high_rank = int(binom.ppf(1.0 - alpha / 2.0, n, q)) + 1  # x_(u)
    low = float(x[low_rank - 1]) if low_rank >= 1 else -math.inf
    high = float(x[high_rank - 1]) if high_rank <= n else math.inf
    return low, high
