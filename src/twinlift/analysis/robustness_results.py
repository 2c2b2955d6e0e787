"""The results of the robustness study (:mod:`twinlift.analysis.robustness`): one knob's curve,
probabilities and thresholds (:class:`KnobResult`) and a two-knob map (:class:`MapResult`); kept
apart so that the files and figures (:mod:`twinlift.analysis.robustness_output`) read them
without importing the study."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class KnobResult:
    """One knob: the curve, the success probability per value, the thresholds.

    Per-seed fields (``[seed][point]``, every value run, ascending in difficulty):
    ``values`` (the knob's unit), ``mean_e_x``/``final_e_x``/``max_e_x`` (m), ``converged``
    (the study's success flag, ``twinlift.analysis.robustness._succeeded``: the verdict, or
    the old ``converged`` with ``criterion="converged"``), ``completed`` (no fatal event).
    ``thresholds``/``brackets`` per seed: that seed's last success before its first failure
    and that failure (None: off the grid).

    Per value (``value_run`` ascending in difficulty, the knob's unit): ``successes`` of
    ``trials`` seeds, ``probability``, ``ci_low``/``ci_high`` (the Wilson interval at
    ``confidence``; the point itself when ``deterministic``).

    Thresholds (the knob's unit): ``threshold_level`` (None when ``level_reachable`` is False
    or the easiest value already misses the level) with ``threshold_level_bracket``
    ``[last value meeting the level, first not]``, ``threshold_all_pass`` with its bracket;
    a bracket's second entry None: every value run meets it (the threshold is ``>=`` it).
    ``non_monotone``: the brackets where some seed fails at the easier and succeeds at the
    harder value (``{"easier", "harder", "seeds"}``). ``own_value`` (None: no such limit),
    ``own_note``, and ``margin`` (a factor, :func:`margin`) of ``margin_of``'s threshold.
    """

    knob: str
    label: str
    harder: str  # "larger" or "smaller"
    values: list[list[float]]  # [seed][point]: every value run (grid and bisection), sorted
    seeds: list[int]
    mean_e_x: list[list[float]]  # [seed][point], m
    final_e_x: list[list[float]]
    max_e_x: list[list[float]]
    converged: list[list[bool]]  # the success flag (see the class docstring)
    completed: list[list[bool]]  # no fatal event (a run that stops has no meaningful mean)
    thresholds: list[float | None]  # per seed: the hardest value before its first failure
    brackets: list[list[float | None]]  # per seed: [succeeds, does not] (None: off the grid)
    runs: int = 0
    elapsed_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)
    unit: str = ""
    spacing: str = "linear"  # of the scan grid
    grid: list[float] = field(default_factory=list)  # the scan grid, easiest first
    value_run: list[float] = field(default_factory=list)  # every value run, easiest first
    successes: list[int] = field(default_factory=list)
    trials: list[int] = field(default_factory=list)
    probability: list[float] = field(default_factory=list)
    ci_low: list[float] = field(default_factory=list)
    ci_high: list[float] = field(default_factory=list)
    deterministic: bool = True
    confidence: float = 0.95
    level: float = 0.95
    level_reachable: bool = True
    best_lower_bound: float = 1.0
    threshold_level: float | None = None
    threshold_level_bracket: list[float | None] = field(default_factory=lambda: [None, None])
    threshold_all_pass: float | None = None
    threshold_all_pass_bracket: list[float | None] = field(
        default_factory=lambda: [None, None])
    non_monotone: list[dict[str, Any]] = field(default_factory=list)
    own_value: float | None = None
    own_note: str = ""
    margin: float | None = None
    margin_of: str = ""  # "level" or "all seeds pass"
    batches: int = 0

    @property
    def threshold(self) -> float | None:
        """The threshold that holds for every seed (the easiest of the per-seed ones)."""
        t = self.thresholds
        if not t or any(v is None for v in t):
            return None
        return min(t) if self.harder == "larger" else max(t)

    @property
    def spread(self) -> float | None:
        """max − min of the thresholds over the seeds (None if one is missing)."""
        t = self.thresholds
        return None if any(v is None for v in t) else float(max(t) - min(t))


@dataclass
class MapResult:
    """Two knobs on a 2-D grid: the success probability per cell.

    ``x_values`` (``knob_x``'s unit, easiest first), ``y_values`` (``knob_y``'s); per cell
    ``[iy][ix]``: ``successes`` of ``trials`` seeds, ``probability``, and the Wilson interval
    ``ci_low``/``ci_high`` at ``confidence`` (the point itself when ``deterministic``)."""

    knob_x: str
    knob_y: str
    label_x: str
    label_y: str
    x_values: list[float]
    y_values: list[float]
    seeds: list[int]
    successes: list[list[int]]
    trials: int
    probability: list[list[float]]
    ci_low: list[list[float]]
    ci_high: list[list[float]]
    deterministic: bool
    confidence: float = 0.95
    own_x: float | None = None
    own_y: float | None = None
    runs: int = 0
    elapsed_s: float = 0.0
