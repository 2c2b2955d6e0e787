"""How much of a real vehicle the controller survives: success probabilities, thresholds and
tracking error, knob by knob (and two knobs at once).

:func:`robustness_study` varies one knob of the vehicle at a time around the scenario
(``docs/vehicle.md``), everything else as the scenario has it:

``motor_time_constant`` (s), ``delay`` (s)
    larger is harder;
``control_rate`` (Hz)
    lower is harder (the control period in whole plant steps);
``thrust_max`` (N)
    lower is harder (also given as a multiple of the hover thrust ``(m_Q + m_r/2) g`` of each
    quadrotor);
``noise`` (SI, rad)
    the standard deviation of white noise on every measured channel (or, when the scenario has
    ``[sensors]``, the factor on its deviations); larger is harder.

For each knob:

1. **Scan.** A batch runs the whole grid of ``points`` values (``spacing``: ``"linear"``,
   ``"log"``, or ``"auto"``: log when the range spans more than a decade; a range that starts
   at 0 keeps 0 and spaces the other points geometrically from 1/1000 of the hardest value)
   for every noise seed.
2. **Refine.** Every bracket of neighbouring values whose success differs for some seed is
   bisected (``per_batch`` interior points per bracket, all brackets and seeds in one batch),
   and so are the brackets that this creates, until each is narrower than ``rel_tol`` of the
   value (one plant step for the discrete knobs) or ``max_iterations`` batches ran. A bracket
   in which some seed goes from failure to success in the harder direction is a
   **non-monotone region** (:attr:`KnobResult.non_monotone`). A change of success hidden
   between two values that agree is not seen: the grid sets the resolution of the search.
3. **Probabilities.** At each value run, the success probability over the seeds and its
   Wilson score interval (:func:`wilson_interval`). Without noise nothing in a run is random
   (one run per value, bit for bit repeatable): the probability is exactly 0 or 1 and the
   interval is that point (``deterministic``).
4. **Thresholds.** :attr:`KnobResult.threshold_level` is the hardest value such that at it and
   at every easier value run the interval's lower bound is at least ``level``; its bracket is
   ``[that value, the next harder value run]``. With ``n`` seeds all passing the lower bound is
   ``n / (n + z²)`` (z = 1.96 at 95 %), so a level above that cannot be reached
   (``level_reachable`` False, the threshold None); :attr:`KnobResult.threshold_all_pass` (every
   seed succeeds at it and at every easier value) is always given. The old per-seed
   ``thresholds`` and ``brackets`` (each seed's last success before its first failure) stay;
   :attr:`KnobResult.threshold` is still the easiest of them (= ``threshold_all_pass``).
5. **The scenario's own value** of the knob (:func:`own_value`) and its margin: threshold /
   own value ("larger is harder") or own value / threshold ("smaller is harder"), a factor.

"Success" is the batch's flag, read through :func:`_succeeded`: the ``success`` column of
:func:`twinlift.simulate_batch` when the table has one, else ``converged`` (completed without a
fatal event, and every error norm within ``tolerance`` during the final ``window`` seconds).
The rows of a batch are independent (bit for bit the same in any batch size or thread count),
so nothing depends on how the batches are cut.

:func:`robustness_map` runs two knobs at once on a 2-D grid: the success probability per cell.

The scan, its refinement and the Wilson interval live in :mod:`twinlift.analysis.robustness_scan`
(no simulation), the files and figures in :mod:`twinlift.analysis.robustness_output`; every
name is importable from here.

The scenario's ``[estimator]`` runs in every row (``twinlift robustness --estimator kalman``):
with the filter, the ``noise`` knob's rows get the filter's gains for their own noise.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from twinlift.analysis.robustness_output import (
    map_as_dict,
    study_as_dict,
    write_robustness,
    write_robustness_map,
)
from twinlift.analysis.robustness_results import KnobResult, MapResult  # noqa: F401
from twinlift.analysis.robustness_scan import (
    Evaluate,
    Summary,
    best_lower_bound,
    margin,
    pointwise,
    scan_and_refine,
    summarise,
    wilson_interval,
)
from twinlift.errors import ScenarioError
from twinlift.layout import SENSOR_CHANNELS

#: the knobs, in the order of the study
KNOBS = ("motor_time_constant", "delay", "control_rate", "thrust_max", "noise")

#: default ranges: (easiest, hardest) in the knob's own unit
DEFAULT_RANGES = {"motor_time_constant": (0.0, 1.0), "delay": (0.0, 0.25),
                  "control_rate": (None, 5.0), "thrust_max": (10.0, 0.9), "noise": (0.0, 0.1)}

#: the noise knob's default range when the scenario has [sensors]: a factor on its deviations
NOISE_FACTOR_RANGE = (0.0, 30.0)

#: how grid values are spaced
SPACINGS = ("auto", "linear", "log")

#: a range starting at 0 on a log grid: the first non-zero value is this fraction of the hardest
LOG_FLOOR = 1e-3

_LABELS = {"motor_time_constant": "motor time constant (s)", "delay": "control delay (s)",
           "control_rate": "control rate (Hz)", "thrust_max": "thrust limit per quadrotor (N)",
           "noise": "noise std on every channel (SI, rad)"}

_UNITS = {"motor_time_constant": "s", "delay": "s", "control_rate": "Hz", "thrust_max": "N",
          "noise": "SI, rad"}


#: what a study counts as success: the verdict (docs/verdict.md) or the old all-norm criterion
CRITERIA = ("success", "converged")


def _succeeded(table, criterion: str = "success") -> np.ndarray:
    """The batch's success flag per row, (rows,) bool: the ``success`` column of
    :func:`twinlift.simulate_batch`'s table (the verdict), or with ``criterion="converged"``
    the old criterion (completed, every error norm within the tolerance over the final window;
    blind to a flipped vehicle). The one place this module reads it."""
    column = criterion if criterion in table.columns else "converged"
    return table[column].to_numpy(bool)


def _check_criterion(criterion: str) -> None:
    if criterion not in CRITERIA:
        raise ScenarioError(f"criterion = {criterion!r}: allowed: {', '.join(CRITERIA)}",
                            field="criterion")

# ------------------------------------------------------------------------------------------
# the knobs on the vehicle
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Knob:
    """A knob on an axis ``x`` of growing difficulty: ``values(x)`` gives its sample columns."""

    name: str
    lo: float  # easiest x
    hi: float  # hardest x
    discrete: bool  # x counts plant steps

    def value(self, x: float, scenario) -> float:
        """The knob's value (its own unit) at ``x``."""
        dt = scenario.solver.dt
        if self.name == "delay":
            return x * dt
        if self.name == "control_rate":
            return 1.0 / (x * dt)
        if self.name == "thrust_max":
            return 1.0 / x
        return x

    def columns(self, x: float, scenario) -> dict[str, float]:
        v = self.value(x, scenario)
        if self.name != "noise":
            return {f"vehicle.{self.name}": v}
        if scenario.sensors.active:  # a factor on the scenario's own deviations
            return {f"sensors.{c}.{k}": v * getattr(getattr(scenario.sensors, c), k)
                    for c in SENSOR_CHANNELS for k in ("noise", "bias")}
        return {f"sensors.{c}.noise": v for c in SENSOR_CHANNELS}


def hover_thrust(scenario) -> float:
    """(m_Q + m_r/2) g: each quadrotor's share of the weight in hover (N)."""
    p = scenario.params
    return (p.m_Q + 0.5 * p.m_r) * p.g


def _knob(name: str, scenario, rng) -> _Knob:
    dt = scenario.solver.dt
    try:
        lo, hi = rng
    except (TypeError, ValueError):
        raise ScenarioError(f"ranges[{name!r}] = {rng!r}: need (easiest, hardest)",
                            field=f"ranges.{name}") from None
    if hi is None or (lo is not None and not (math.isfinite(lo) and math.isfinite(hi))):
        raise ScenarioError(f"ranges[{name!r}] = {rng!r}: need finite numbers",
                            field=f"ranges.{name}")
    if name == "delay":
        knob = _Knob(name, round(lo / dt), max(1, round(hi / dt)), True)
    elif name == "control_rate":
        k_lo = 1 if lo is None else max(1, round(1.0 / (lo * dt)))
        knob = _Knob(name, k_lo, max(k_lo + 1, round(1.0 / (hi * dt))), True)
    elif name == "thrust_max":  # given as multiples of the hover thrust
        if lo is None or lo <= 0 or hi <= 0:
            raise ScenarioError(f"ranges['thrust_max'] = {rng!r}: multiples of the hover "
                                "thrust must be > 0", field="ranges.thrust_max")
        f = hover_thrust(scenario)
        knob = _Knob(name, 1.0 / (lo * f), 1.0 / (hi * f), False)
    else:
        knob = _Knob(name, float(lo), float(hi), False)
    if not (knob.lo >= 0 and knob.hi > knob.lo):
        word = "smaller" if name in ("control_rate", "thrust_max") else "larger"
        raise ScenarioError(f"ranges[{name!r}] = {rng!r}: the hardest value must be {word} "
                            "than the easiest (and a lag, delay or noise >= 0)",
                            field=f"ranges.{name}")
    return knob


def _log_spaced(lo: float, hi: float, spacing: str) -> bool:
    """Whether an axis from ``lo`` to ``hi`` (x, ``0 <= lo < hi``) gets a log grid."""
    if spacing not in SPACINGS:
        raise ScenarioError(f"spacing = {spacing!r}: allowed {', '.join(SPACINGS)}",
                            field="spacing")
    if spacing == "auto":
        return lo == 0.0 or hi / lo > 10.0
    return spacing == "log"


def _axis_grid(lo: float, hi: float, points: int, log: bool, discrete: bool) -> np.ndarray:
    """``points`` values from ``lo`` to ``hi`` (x); on a log grid a zero ``lo`` stays and the
    other values run geometrically from ``LOG_FLOOR·hi`` (at least one step if discrete)."""
    if not log:
        xs = np.linspace(lo, hi, points)
    elif lo == 0.0:
        floor = max(1.0, LOG_FLOOR * hi) if discrete else LOG_FLOOR * hi
        xs = np.concatenate([[0.0], np.geomspace(floor, hi, points - 1)])
    else:
        xs = np.geomspace(lo, hi, points)
    if discrete:
        xs = np.round(xs)
    return np.unique(xs).astype(float)


def _grid(knob: _Knob, points: int, spacing: str = "linear") -> np.ndarray:
    return _axis_grid(knob.lo, knob.hi, points, _log_spaced(knob.lo, knob.hi, spacing),
                      knob.discrete)


def own_value(name: str, scenario) -> tuple[float | None, str]:
    """The scenario's own value of a knob (its unit) and a note: the lag and the delay as set
    (0: an ideal vehicle), the control rate (every plant step: the plant rate ``1/dt``), the
    thrust limit (None: no limit), the noise (with ``[sensors]``: the factor 1 on its own
    deviations, else 0)."""
    v, dt = scenario.vehicle, scenario.solver.dt
    if name == "motor_time_constant":
        tau = float(v.motor_time_constant)
        return tau, "no motor lag" if tau == 0 else "vehicle.motor_time_constant"
    if name == "delay":
        d = float(v.delay)
        return d, "no delay" if d == 0 else "vehicle.delay"
    if name == "control_rate":
        rate = 1.0 / (v.control_steps(dt) * dt)
        return rate, ("every plant step" if v.control_rate is None else "vehicle.control_rate")
    if name == "thrust_max":
        if v.thrust_max is None:
            return None, "no thrust limit"
        return float(v.thrust_max), "vehicle.thrust_max"
    if scenario.sensors.active:
        return 1.0, "the scenario's own [sensors] deviations"
    return 0.0, "exact measurements"


# ------------------------------------------------------------------------------------------
# the study
# ------------------------------------------------------------------------------------------




def _table(scenario, rows: list[dict], tolerance, window, threads):
    """simulate_batch of the sample columns ``rows``; the table."""
    import pandas as pd

    from twinlift.batch import simulate_batch

    table = pd.DataFrame(rows, index=pd.RangeIndex(len(rows), name="sample"))
    return simulate_batch(scenario, table, tolerance=tolerance, window=window, threads=threads,
                          progress=False)


def _row(columns: dict[str, float], seed) -> dict[str, float]:
    if seed is not None:
        columns["sensors.seed"] = seed
    return columns


def _simulated(scenario, knob: _Knob, run_seeds, curve, tolerance, window, threads,
               criterion: str = "success") -> Evaluate:
    """An :data:`Evaluate` that runs the ``(seed position, x)`` pairs in one batch and keeps
    each run's metrics in ``curve[seed position][x]``."""

    def evaluate(pairs):
        table = _table(scenario, [_row(knob.columns(float(x), scenario), run_seeds[s])
                                  for s, x in pairs], tolerance, window, threads)
        ok = _succeeded(table, criterion)
        completed = (table["status"] == "completed").to_numpy(bool)
        metrics = table[["mean.e_x", "final.e_x", "max.e_x"]].to_numpy(float)
        for i, (s, x) in enumerate(pairs):
            curve[s][float(x)] = (*(float(v) for v in metrics[i]), bool(ok[i]),
                                  bool(completed[i]))
        return ok

    return evaluate


def _check_study_args(scenario, knobs, points, rel_tol, level, confidence):
    from twinlift.scenario import Scenario

    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"scenario: expected a twinlift.Scenario, got "
                            f"{type(scenario).__name__}", field="scenario")
    if scenario.solver.integrator not in ("euler", "rk4-zoh"):
        raise ScenarioError(f"solver.integrator = {scenario.solver.integrator!r}: the vehicle "
                            "holds its inputs over each step; allowed: 'euler', 'rk4-zoh'",
                            field="solver.integrator")
    unknown = [k for k in knobs if k not in KNOBS]
    if unknown or not knobs:
        raise ScenarioError(f"knobs = {list(knobs)!r}: allowed {', '.join(KNOBS)}",
                            field="knobs")
    if points < 3:
        raise ScenarioError(f"points = {points}: need at least 3", field="points")
    if not 0.0 < rel_tol < 1.0:
        raise ScenarioError(f"rel_tol = {rel_tol!r}: must lie in (0, 1)", field="rel_tol")
    if not 0.0 < level <= 1.0:
        raise ScenarioError(f"level = {level!r}: must lie in (0, 1]", field="level")
    if not 0.0 < confidence < 1.0:
        raise ScenarioError(f"confidence = {confidence!r}: must lie in (0, 1)",
                            field="confidence")


def _ranges(scenario, given: dict | None) -> dict:
    given = dict(given or {})
    unknown = [k for k in given if k not in KNOBS]
    if unknown:
        raise ScenarioError(f"ranges: unknown knob {unknown[0]!r}; allowed {', '.join(KNOBS)}",
                            field="ranges")
    ranges = {**DEFAULT_RANGES, **given}
    if scenario.sensors.active and "noise" not in given:
        ranges["noise"] = NOISE_FACTOR_RANGE  # a factor on the scenario's own deviations
    return ranges


def _label(name: str, scenario) -> str:
    if name == "noise" and scenario.sensors.active:
        return "factor on the scenario's noise deviations"
    return _LABELS[name]


def robustness_study(scenario, knobs=KNOBS, *, points: int = 9, seeds=(0, 1, 2),
                     ranges: dict | None = None, rel_tol: float = 0.01, per_batch: int = 3,
                     max_iterations: int = 12, tolerance: float = 0.05, window: float = 1.0,
                     threads: int | None = None, spacing: str = "auto", level: float = 0.95,
                     confidence: float = 0.95, criterion: str = "success"
                     ) -> dict[str, KnobResult]:
    """Curves, success probabilities and thresholds of each knob (module docstring);
    ``{knob: KnobResult}``.

    ``ranges`` overrides :data:`DEFAULT_RANGES` per knob as ``(easiest, hardest)``:
    seconds for the lag and the delay, Hz for the rate (easiest ``None``: every plant step),
    multiples of the hover thrust for ``thrust_max``, the noise std for ``noise`` (with
    ``[sensors]`` in the scenario: the factor on its deviations, default 0 → 30).
    ``seeds`` are the measurement-noise seeds (used when the scenario or the knob has noise).
    ``spacing`` of the grid: ``"auto"`` (log when the range spans more than a decade or starts
    at 0), ``"linear"``, ``"log"``. ``level``: the success probability whose Wilson lower bound
    (at ``confidence``) the threshold must reach. ``criterion``: ``"success"`` (the verdict of
    ``docs/verdict.md``: a flipped vehicle fails) or ``"converged"`` (the old all-norm
    criterion, for comparison).
    """
    _check_study_args(scenario, knobs, points, rel_tol, level, confidence)
    _check_criterion(criterion)
    ranges = _ranges(scenario, ranges)
    seeds = [int(s) for s in seeds] or [0]
    out: dict[str, KnobResult] = {}
    for name in knobs:
        start = time.perf_counter()
        knob = _knob(name, scenario, ranges[name])
        noisy = name == "noise" or scenario.sensors.active
        run_seeds = seeds if noisy else [None]
        xs = _grid(knob, points, spacing)
        curve: list[dict[float, tuple]] = [{} for _ in run_seeds]  # per seed: x -> metrics
        state, batches = scan_and_refine(
            _simulated(scenario, knob, run_seeds, curve, tolerance, window, threads, criterion),
            xs,
            len(run_seeds), rel_tol=rel_tol, per_batch=per_batch,
            max_iterations=max_iterations, discrete=knob.discrete)
        summary = summarise(state, level=level, confidence=confidence,
                            deterministic=not noisy)
        result = _knob_result(name, knob, scenario, curve, run_seeds, summary, xs)
        result.spacing = "log" if _log_spaced(knob.lo, knob.hi, spacing) else "linear"
        result.batches = batches
        result.elapsed_s = time.perf_counter() - start
        out[name] = result
    return out


def _knob_result(name, knob, scenario, curve, run_seeds, summary: Summary, grid) -> KnobResult:
    """The :class:`KnobResult` of a scan (values in the knob's own unit)."""
    def val(x):
        return None if x is None else knob.value(x, scenario)

    columns = {k: [[] for _ in run_seeds] for k in (
        "values", "mean", "final", "max", "converged", "completed")}
    for s, points_of_seed in enumerate(curve):
        for x in sorted(points_of_seed):
            mean, final, largest, conv, done = points_of_seed[x]
            for key, v in zip(("values", "mean", "final", "max", "converged", "completed"),
                              (knob.value(x, scenario), mean, final, largest, conv, done),
                              strict=True):
                columns[key][s].append(v)
    seeds = [s for s in run_seeds if s is not None]
    brackets = [[val(a), val(b)] for a, b in summary.seed_brackets]
    harder = "smaller" if name in ("control_rate", "thrust_max") else "larger"
    result = KnobResult(
        knob=name, label=_label(name, scenario), harder=harder,
        values=columns["values"], seeds=seeds, mean_e_x=columns["mean"],
        final_e_x=columns["final"], max_e_x=columns["max"], converged=columns["converged"],
        completed=columns["completed"], thresholds=[b[0] for b in brackets],
        brackets=brackets, runs=sum(len(c) for c in curve),
        unit="factor" if name == "noise" and scenario.sensors.active else _UNITS[name],
        grid=[knob.value(x, scenario) for x in grid],
        value_run=[knob.value(x, scenario) for x in summary.xs],
        successes=summary.successes, trials=summary.trials,
        probability=[k / n for k, n in zip(summary.successes, summary.trials, strict=True)],
        ci_low=[lo for lo, _ in summary.ci], ci_high=[hi for _, hi in summary.ci],
        deterministic=len(run_seeds) == 1 and run_seeds[0] is None,
        level=summary.level, level_reachable=summary.level_reachable,
        best_lower_bound=summary.best_lower_bound,
        threshold_level=val(summary.level_bracket[0]),
        threshold_level_bracket=[val(x) for x in summary.level_bracket],
        threshold_all_pass=val(summary.all_pass_bracket[0]),
        threshold_all_pass_bracket=[val(x) for x in summary.all_pass_bracket],
        non_monotone=[{"easier": val(r["easier"]), "harder": val(r["harder"]),
                       "seeds": [run_seeds[s] for s in r["seeds"]]}
                      for r in summary.non_monotone])
    result.own_value, result.own_note = own_value(name, scenario)
    best = result.threshold_level if result.level_reachable else result.threshold_all_pass
    result.margin_of = "level" if result.level_reachable else "all seeds pass"
    result.margin = margin(best, result.own_value, harder)
    if name == "thrust_max":
        f = hover_thrust(scenario)
        result.extra = {"hover_thrust_N": f, "thresholds_over_hover": [
            None if t is None else t / f for t in result.thresholds]}
    return result


# ------------------------------------------------------------------------------------------
# two knobs at once
# ------------------------------------------------------------------------------------------




def robustness_map(scenario, knob_x: str, knob_y: str, *, points: int = 7, seeds=(0, 1, 2),
                   ranges: dict | None = None, spacing: str = "auto",
                   tolerance: float = 0.05, window: float = 1.0, confidence: float = 0.95,
                   threads: int | None = None, criterion: str = "success") -> MapResult:
    """The success probability on a ``points × points`` grid of two knobs (each spaced as in
    :func:`robustness_study`, ranges likewise), every seed in every cell, one batch."""
    _check_study_args(scenario, (knob_x, knob_y), points, 0.5, 0.5, confidence)
    _check_criterion(criterion)
    if knob_x == knob_y:
        raise ScenarioError(f"map = {knob_x},{knob_y}: need two different knobs", field="map")
    ranges = _ranges(scenario, ranges)
    start = time.perf_counter()
    kx, ky = (_knob(k, scenario, ranges[k]) for k in (knob_x, knob_y))
    gx, gy = _grid(kx, points, spacing), _grid(ky, points, spacing)
    noisy = "noise" in (knob_x, knob_y) or scenario.sensors.active
    run_seeds = ([int(s) for s in seeds] or [0]) if noisy else [None]
    rows = [_row({**kx.columns(float(x), scenario), **ky.columns(float(y), scenario)}, seed)
            for y in gy for x in gx for seed in run_seeds]
    ok = _succeeded(_table(scenario, rows, tolerance, window, threads), criterion)
    n = len(run_seeds)
    k = ok.reshape(len(gy), len(gx), n).sum(axis=2)
    if noisy:
        ci = [[wilson_interval(int(c), n, confidence) for c in row] for row in k]
    else:
        ci = [[(float(c), float(c)) for c in row] for row in k]
    return MapResult(
        knob_x=knob_x, knob_y=knob_y, label_x=_label(knob_x, scenario),
        label_y=_label(knob_y, scenario),
        x_values=[kx.value(x, scenario) for x in gx], y_values=[ky.value(y, scenario) for y in gy],
        seeds=[s for s in run_seeds if s is not None], successes=k.tolist(), trials=n,
        probability=(k / n).tolist(), ci_low=[[lo for lo, _ in r] for r in ci],
        ci_high=[[hi for _, hi in r] for r in ci], deterministic=not noisy,
        confidence=confidence, own_x=own_value(knob_x, scenario)[0],
        own_y=own_value(knob_y, scenario)[0], runs=len(rows),
        elapsed_s=time.perf_counter() - start)


__all__ = ["DEFAULT_RANGES", "KNOBS", "SPACINGS", "KnobResult", "MapResult", "Summary",
           "best_lower_bound", "hover_thrust", "margin", "map_as_dict", "own_value",
           "pointwise", "robustness_map", "robustness_study", "scan_and_refine", "study_as_dict",
           "summarise", "wilson_interval", "write_robustness", "write_robustness_map"]
