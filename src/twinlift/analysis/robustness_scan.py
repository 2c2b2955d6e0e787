"""Robustness as probabilities, the part without a simulation: the Wilson score interval,
the scan of a grid and the refinement of every bracket where success changes, and what a
scan says (probabilities, thresholds at a level, non-monotone brackets) (used by
:mod:`twinlift.analysis.robustness`; fed any callable, so its logic is tested on plain
functions)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from twinlift.errors import ScenarioError
from twinlift.verdict import wilson_interval  # noqa: F401  (re-exported: the one definition)


def best_lower_bound(n: int, confidence: float = 0.95) -> float:
    """The largest Wilson lower bound ``n`` trials can give (all succeed): ``n/(n + z²)``."""
    return wilson_interval(n, n, confidence)[0]


# ------------------------------------------------------------------------------------------
# the scan and its refinement, on a plain axis of growing difficulty (no simulation)
# ------------------------------------------------------------------------------------------

#: evaluate(pairs) -> success of each (seed index, x) pair, in order
Evaluate = Callable[[list[tuple[int, float]]], Sequence[bool]]


def pointwise(success: Callable[[int, float], bool]) -> Evaluate:
    """An :data:`Evaluate` from a plain ``success(seed_index, x) -> bool``."""
    return lambda pairs: [bool(success(s, x)) for s, x in pairs]


def _interior(a: float, b: float, per_batch: int, discrete: bool) -> np.ndarray:
    """``per_batch`` evenly spaced points strictly inside ``(a, b)`` (whole numbers if
    ``discrete``; fewer where the bracket holds fewer)."""
    inner = np.linspace(a, b, per_batch + 2)[1:-1]
    if discrete:
        inner = np.unique(np.round(inner))
        inner = inner[(inner > a) & (inner < b)]
    return inner


def _is_narrow(a: float, b: float, rel_tol: float, discrete: bool) -> bool:
    if discrete:
        return b - a <= 1.0
    return b - a <= rel_tol * max(abs(a), abs(b))


def scan_and_refine(evaluate: Evaluate, grid, n_seeds: int, *, rel_tol: float = 0.01,
                    per_batch: int = 3, max_iterations: int = 12, discrete: bool = False
                    ) -> tuple[dict[float, tuple[bool, ...]], int]:
    """Scan ``grid`` (x, ascending = harder) for every seed, then refine every bracket of
    neighbouring values whose successes differ for some seed, until each is narrow
    (``rel_tol`` of the value, or one unit when ``discrete``) or ``max_iterations`` batches
    ran. Each batch is one call of ``evaluate`` with every seed at every new point.

    Returns ``({x: (success of seed 0, seed 1, ...)}, batches)``."""
    xs = sorted({float(x) for x in grid})
    state: dict[float, tuple[bool, ...]] = {}

    def run(points) -> None:
        pairs = [(s, x) for x in points for s in range(n_seeds)]
        ok = list(evaluate(pairs))
        if len(ok) != len(pairs):
            raise ValueError(f"evaluate returned {len(ok)} flags for {len(pairs)} pairs")
        for i, x in enumerate(points):
            state[float(x)] = tuple(bool(v) for v in ok[i * n_seeds:(i + 1) * n_seeds])

    run(xs)
    batches = 1
    for _ in range(max_iterations):
        xs = sorted(state)
        trial: list[float] = []
        for a, b in zip(xs[:-1], xs[1:], strict=True):
            if state[a] != state[b] and not _is_narrow(a, b, rel_tol, discrete):
                trial += [float(x) for x in _interior(a, b, per_batch, discrete)
                          if float(x) not in state]
        if not trial:
            break
        run(trial)
        batches += 1
    return state, batches


@dataclass(frozen=True)
class Summary:
    """What :func:`summarise` makes of a scan: everything on the difficulty axis ``x``."""

    xs: list[float]  # every value run, ascending (easiest first)
    successes: list[int]  # per x
    trials: list[int]
    ci: list[tuple[float, float]]  # per x: the interval (the point when deterministic)
    level: float
    level_reachable: bool
    best_lower_bound: float  # with every seed passing
    level_bracket: tuple[float | None, float | None]  # [last meeting the level, first not]
    all_pass_bracket: tuple[float | None, float | None]  # [last all-pass, first not]
    seed_brackets: list[tuple[float | None, float | None]]  # per seed: [last pass, first fail]
    non_monotone: list[dict]  # {"easier": x, "harder": x, "seeds": [seed index, ...]}


def _first_bracket(xs: list[float], ok: list[bool]) -> tuple[float | None, float | None]:
    """(the last x before the first False, that x); (last x, None) when all are True."""
    for i, good in enumerate(ok):
        if not good:
            return (xs[i - 1] if i > 0 else None), xs[i]
    return xs[-1], None


def summarise(state: dict[float, tuple[bool, ...]], *, level: float = 0.95,
              confidence: float = 0.95, deterministic: bool = False) -> Summary:
    """Probabilities, intervals, thresholds and non-monotone regions of a scan
    (:func:`scan_and_refine`'s ``state``)."""
    if not 0.0 < level <= 1.0:
        raise ScenarioError(f"level = {level!r}: must lie in (0, 1]", field="level")
    xs = sorted(state)
    n = len(state[xs[0]])
    successes = [sum(state[x]) for x in xs]
    if deterministic:
        ci = [(k / n, k / n) for k in successes]
        best = 1.0
    else:
        ci = [wilson_interval(k, n, confidence) for k in successes]
        best = best_lower_bound(n, confidence)
    reachable = best >= level
    level_bracket = (_first_bracket(xs, [lo >= level for lo, _ in ci]) if reachable
                     else (None, None))
    regions = []
    for a, b in zip(xs[:-1], xs[1:], strict=True):
        gains = [s for s in range(n) if not state[a][s] and state[b][s]]
        if gains:
            regions.append({"easier": a, "harder": b, "seeds": gains})
    return Summary(
        xs=xs, successes=successes, trials=[n] * len(xs), ci=ci, level=level,
        level_reachable=reachable, best_lower_bound=best, level_bracket=level_bracket,
        all_pass_bracket=_first_bracket(xs, [k == n for k in successes]),
        seed_brackets=[_first_bracket(xs, [state[x][s] for x in xs]) for s in range(n)],
        non_monotone=regions)


def margin(threshold: float | None, own: float | None, harder: str) -> float | None:
    """How far the scenario sits from the threshold, a factor (> 1: inside): threshold / own
    when larger is harder, own / threshold when smaller is harder; None when either is
    missing or the scenario's value is 0 (an ideal vehicle: no finite factor)."""
    if threshold is None or own is None or own == 0 or threshold == 0:
        return None
    return threshold / own if harder == "larger" else own / threshold


__all__ = ["Evaluate", "Summary", "best_lower_bound", "margin", "pointwise",
           "scan_and_refine", "summarise", "wilson_interval"]
