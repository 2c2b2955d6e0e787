"""How much of a real vehicle the controller survives: tracking error and limits, knob by knob.

:func:`robustness_study` varies one knob of the vehicle at a time around the scenario
(``docs/vehicle.md``), everything else as the scenario has it:

``motor_time_constant`` (s), ``delay`` (s)
    larger is harder; the threshold is the **largest** value at which the loop converges;
``control_rate`` (Hz)
    lower is harder; the threshold is the **smallest** rate (bisected over the control period
    in whole plant steps);
``thrust_max`` (N)
    lower is harder; the threshold is the **smallest** limit (also given as a multiple of the
    hover thrust ``(m_Q + m_r/2) g`` of each quadrotor);
``noise`` (SI, rad)
    the standard deviation of white noise on every measured channel (or, when the scenario has
    ``[sensors]``, the factor on its deviations); larger is harder.

For each knob a batch runs the grid of ``points`` values for each noise seed (the curve: the
time-averaged, the final and the largest ``|e_x|``, and ``converged``, all columns of
:func:`twinlift.simulate_batch`); then the threshold is bisected from the grid's bracket (the
last converging value before the first one that does not), several points per batch, until
the bracket is narrower than ``rel_tol`` of the value (one plant step for the discrete knobs).
"Converges" is the batch's criterion: completed without a fatal event, and every error norm
within ``tolerance`` during the final ``window`` seconds. Thresholds are found per seed; their
spread over the seeds is reported (and is zero when nothing in the run is random). The rows of
a batch are independent (bit for bit the same in any batch size or thread count), so the
thresholds do not depend on how the batches are cut.

The scenario's ``[estimator]`` runs in every row (``twinlift robustness --estimator kalman``):
with the filter, the ``noise`` knob's rows get the filter's gains for their own noise.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twinlift.errors import ScenarioError
from twinlift.layout import SENSOR_CHANNELS

#: the knobs, in the order of the study
KNOBS = ("motor_time_constant", "delay", "control_rate", "thrust_max", "noise")

#: default ranges: (easiest, hardest) in the knob's own unit
DEFAULT_RANGES = {"motor_time_constant": (0.0, 1.0), "delay": (0.0, 0.25),
                  "control_rate": (None, 5.0), "thrust_max": (10.0, 0.9), "noise": (0.0, 0.1)}

#: the noise knob's default range when the scenario has [sensors]: a factor on its deviations
NOISE_FACTOR_RANGE = (0.0, 30.0)

_LABELS = {"motor_time_constant": "motor time constant (s)", "delay": "control delay (s)",
           "control_rate": "control rate (Hz)", "thrust_max": "thrust limit per quadrotor (N)",
           "noise": "noise std on every channel (SI, rad)"}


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
    lo, hi = rng
    if name == "delay":
        return _Knob(name, round(lo / dt), max(1, round(hi / dt)), True)
    if name == "control_rate":
        k_lo = 1 if lo is None else max(1, round(1.0 / (lo * dt)))
        return _Knob(name, k_lo, max(k_lo + 1, round(1.0 / (hi * dt))), True)
    if name == "thrust_max":  # given as multiples of the hover thrust
        f = hover_thrust(scenario)
        return _Knob(name, 1.0 / (lo * f), 1.0 / (hi * f), False)
    return _Knob(name, float(lo), float(hi), False)


def _grid(knob: _Knob, points: int) -> np.ndarray:
    if knob.discrete:
        return np.unique(np.round(np.linspace(knob.lo, knob.hi, points))).astype(float)
    return np.linspace(knob.lo, knob.hi, points)


@dataclass
class KnobResult:
    """One knob's curve (the grid) and its thresholds per seed."""

    knob: str
    label: str
    harder: str  # "larger" or "smaller"
    values: list[list[float]]  # [seed][point]: every value run (grid and bisection), sorted
    seeds: list[int]
    mean_e_x: list[list[float]]  # [seed][point], m
    final_e_x: list[list[float]]
    max_e_x: list[list[float]]
    converged: list[list[bool]]
    completed: list[list[bool]]  # no fatal event (a run that stops has no meaningful mean)
    thresholds: list[float | None]  # per seed: the hardest converging value (None: none)
    brackets: list[list[float | None]]  # per seed: [converges, does not] (None: off the grid)
    runs: int = 0
    elapsed_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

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


def _batch(scenario, knob: _Knob, pairs, tolerance, window, threads):
    """simulate_batch of the ``(seed, x)`` pairs (seed None: the scenario's); the table."""
    import pandas as pd

    from twinlift.batch import simulate_batch

    rows = []
    for seed, x in pairs:
        row = knob.columns(float(x), scenario)
        if seed is not None:
            row["sensors.seed"] = seed
        rows.append(row)
    table = pd.DataFrame(rows, index=pd.RangeIndex(len(rows), name="sample"))
    return simulate_batch(scenario, table, tolerance=tolerance, window=window, threads=threads,
                          progress=False)


def _bracket(xs: np.ndarray, ok: np.ndarray) -> tuple[float | None, float | None]:
    """(last converging x before the first failure, that failure) along ``xs`` (ascending)."""
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return float(xs[-1]), None
    first = int(bad[0])
    return (float(xs[first - 1]) if first > 0 else None), float(xs[first])


def _run_points(scenario, knob: _Knob, points, run_seeds, curve, tolerance, window, threads):
    """Run the ``(seed position, x)`` points in one batch, store their metrics in ``curve``
    and return whether each converged (in the order of ``points``)."""
    table = _batch(scenario, knob, [(run_seeds[s], x) for s, x in points], tolerance, window,
                   threads)
    converged = table["converged"].to_numpy(bool)
    completed = (table["status"] == "completed").to_numpy(bool)
    metrics = table[["mean.e_x", "final.e_x", "max.e_x"]].to_numpy(float)
    for i, (s, x) in enumerate(points):
        curve[s][float(x)] = (*(float(v) for v in metrics[i]), bool(converged[i]),
                              bool(completed[i]))
    return converged


def robustness_study(scenario, knobs=KNOBS, *, points: int = 9, seeds=(0, 1, 2),
                     ranges: dict | None = None, rel_tol: float = 0.01, per_batch: int = 3,
                     max_iterations: int = 12, tolerance: float = 0.05, window: float = 1.0,
                     threads: int | None = None) -> dict[str, KnobResult]:
    """Curves and thresholds of each knob (module docstring); ``{knob: KnobResult}``.

    ``ranges`` overrides :data:`DEFAULT_RANGES` per knob as ``(easiest, hardest)``:
    seconds for the lag and the delay, Hz for the rate (easiest ``None``: every plant step),
    multiples of the hover thrust for ``thrust_max``, the noise std for ``noise`` (with
    ``[sensors]`` in the scenario: the factor on its deviations, default 0 → 30).
    ``seeds`` are the measurement-noise seeds (used when the scenario or the knob has noise).
    """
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
    given = dict(ranges or {})
    ranges = {**DEFAULT_RANGES, **given}
    if scenario.sensors.active and "noise" not in given:
        ranges["noise"] = NOISE_FACTOR_RANGE  # a factor on the scenario's own deviations
    seeds = [int(s) for s in seeds] or [0]
    out: dict[str, KnobResult] = {}
    for name in knobs:
        start = time.perf_counter()
        knob = _knob(name, scenario, ranges[name])
        noisy = name == "noise" or scenario.sensors.active
        run_seeds = seeds if noisy else [None]
        xs = _grid(knob, points)
        curve: list[dict[float, tuple]] = [{} for _ in run_seeds]  # per seed: x -> metrics
        ok = _run_points(scenario, knob, [(s, x) for s in range(len(run_seeds)) for x in xs],
                         run_seeds, curve, tolerance, window, threads)
        brackets = [list(_bracket(xs, ok[s * len(xs):(s + 1) * len(xs)]))
                    for s in range(len(run_seeds))]
        for _ in range(max_iterations):
            # per_batch interior points of every open bracket, every seed in one batch
            trial = {}
            for s, (a, b) in enumerate(brackets):
                if a is None or b is None or _narrow(knob, a, b, rel_tol):
                    continue
                inner = np.linspace(a, b, per_batch + 2)[1:-1]
                if knob.discrete:
                    inner = np.unique(np.round(inner))
                    inner = inner[(inner > a) & (inner < b)]
                trial[s] = inner
            if not trial:
                break
            converged = _run_points(scenario, knob, [(s, x) for s, inner in trial.items()
                                                     for x in inner],
                                    run_seeds, curve, tolerance, window, threads)
            at = 0
            for s, inner in trial.items():
                a, b = brackets[s]
                sub = converged[at:at + inner.size]
                at += inner.size
                grid = np.concatenate([[a], inner, [b]])
                brackets[s] = list(_bracket(grid, np.concatenate([[True], sub, [False]])))
        columns = {name_: [[] for _ in run_seeds] for name_ in (
            "values", "mean", "final", "max", "converged", "completed")}
        for s, points_of_seed in enumerate(curve):
            for x in sorted(points_of_seed):
                mean, final, largest, conv, done = points_of_seed[x]
                for key, v in zip(("values", "mean", "final", "max", "converged", "completed"),
                                  (knob.value(x, scenario), mean, final, largest, conv, done),
                                  strict=True):
                    columns[key][s].append(v)
        as_value = [[None if v is None else knob.value(v, scenario) for v in b]
                    for b in brackets]
        result = KnobResult(
            knob=name, label=("factor on the scenario's noise deviations"
                              if name == "noise" and scenario.sensors.active else _LABELS[name]),
            harder="smaller" if name in ("control_rate", "thrust_max") else "larger",
            values=columns["values"], seeds=[s for s in run_seeds if s is not None],
            mean_e_x=columns["mean"], final_e_x=columns["final"], max_e_x=columns["max"],
            converged=columns["converged"], completed=columns["completed"],
            thresholds=[b[0] for b in as_value], brackets=as_value,
            runs=sum(len(c) for c in curve), elapsed_s=time.perf_counter() - start)
        if name == "thrust_max":
            f = hover_thrust(scenario)
            result.extra = {"hover_thrust_N": f, "thresholds_over_hover": [
                None if t is None else t / f for t in result.thresholds]}
        out[name] = result
    return out


def _narrow(knob: _Knob, a: float, b: float, rel_tol: float) -> bool:
    if knob.discrete:
        return b - a <= 1.0
    return b - a <= rel_tol * max(abs(a), abs(b))


def _json(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, list):
        return [_json(u) for u in v]
    return v


def study_as_dict(study: dict[str, KnobResult], scenario) -> dict[str, Any]:
    """The study as JSON-ready data (non-finite numbers become null)."""
    knobs = {}
    for name, r in study.items():
        knobs[name] = {k: _json(v) for k, v in r.__dict__.items()}
        knobs[name].update(threshold=r.threshold, spread=r.spread)
    return {"scenario": scenario.name, "knobs": knobs}


def _knob_panel(ax, name: str, r: KnobResult) -> None:
    """One knob: time-averaged |e_x| of the completed runs against the knob, per seed (log);
    runs that converge as dots, completed runs that do not as crosses, stopped (diverged) runs
    as triangles on the top edge; the per-seed thresholds dashed."""
    finite = [v for s in range(len(r.values)) for v, done in
              zip(r.mean_e_x[s], r.completed[s], strict=True) if done and v > 0]
    top = 3.0 * max(finite) if finite else 1.0
    for s, seed in enumerate(r.seeds or [None]):
        x = np.asarray(r.values[s])
        y = np.asarray(r.mean_e_x[s], dtype=float)
        ok = np.asarray(r.converged[s], dtype=bool)
        done = np.asarray(r.completed[s], dtype=bool)
        line, = ax.plot(x[done], y[done], "-", lw=1,
                        label="seed " + str(seed) if seed is not None else None)
        ax.plot(x[ok], y[ok], "o", ms=3, color=line.get_color())
        ax.plot(x[done & ~ok], y[done & ~ok], "x", ms=6, color=line.get_color())
        ax.plot(x[~done], np.full((~done).sum(), top), "^", ms=5, color=line.get_color())
    for t in {t for t in r.thresholds if t is not None}:
        ax.axvline(t, color="k", ls="--", lw=0.8)
    ax.set_yscale("log")
    if name in ("control_rate", "thrust_max"):
        ax.set_xscale("log")
    ax.set_xlabel(r.label)
    ax.set_ylabel("time-averaged |e_x| (m)")
    limit = r.threshold
    word = "largest" if r.harder == "larger" else "smallest"
    ax.set_title(f"{name}: {word} converging value "
                 + (f"{limit:.4g}" if limit is not None else "none"), fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    from matplotlib.lines import Line2D

    keys = [Line2D([], [], ls="", marker=m, color="0.3", label=t) for m, t in (
        ("o", "converges"), ("x", "completes, not within tolerance"),
        ("^", "stopped (diverged), drawn at the top"))]
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + keys, fontsize=6.5)


def write_robustness(study: dict[str, KnobResult], scenario, out: str | Path,
                     formats=("png",)) -> dict[str, Path]:
    """``robustness.json``, ``robustness.csv`` (every curve point) and ``robustness.<fmt>``
    (one panel per knob: time-averaged |e_x| per seed on a log axis, the points that do not
    converge crossed, the thresholds dashed) into ``out``."""
    import pandas as pd
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "robustness.json", "csv": out / "robustness.csv"}
    paths["json"].write_text(json.dumps(study_as_dict(study, scenario), indent=2,
                                        allow_nan=False) + "\n")
    rows = []
    for name, r in study.items():
        for s, seed in enumerate(r.seeds or [None]):
            for i, v in enumerate(r.values[s]):
                rows.append({"knob": name, "value": v, "seed": seed,
                             "mean.e_x": r.mean_e_x[s][i], "final.e_x": r.final_e_x[s][i],
                             "max.e_x": r.max_e_x[s][i], "converged": r.converged[s][i],
                             "completed": r.completed[s][i]})
    pd.DataFrame(rows).to_csv(paths["csv"], index=False)
    k = len(study)
    cols = min(3, k)
    nrows = math.ceil(k / cols)
    fig = Figure(figsize=(4.6 * cols, 3.6 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    for i, (name, r) in enumerate(study.items()):
        _knob_panel(fig.add_subplot(nrows, cols, i + 1), name, r)
    fig.suptitle(f"{scenario.name}: tracking error and convergence, one knob at a time",
                 fontsize=10)
    for ext in formats:
        paths[ext] = out / f"robustness.{ext}"
        fig.savefig(paths[ext], dpi=120, bbox_inches="tight")
    return paths


__all__ = ["DEFAULT_RANGES", "KNOBS", "KnobResult", "hover_thrust", "robustness_study",
           "study_as_dict", "write_robustness"]
