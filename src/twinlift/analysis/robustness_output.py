"""The robustness study's files: JSON, CSV and the figures of one knob at a time and of
two knobs at once (the results of :mod:`twinlift.analysis.robustness`)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the result types, for the annotations only
    from twinlift.analysis.robustness_results import KnobResult, MapResult


# ------------------------------------------------------------------------------------------
# output
# ------------------------------------------------------------------------------------------


def _json(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, (list, tuple)):
        return [_json(u) for u in v]
    if isinstance(v, dict):
        return {k: _json(u) for k, u in v.items()}
    if isinstance(v, np.generic):
        return _json(v.item())
    return v


def study_as_dict(study: dict[str, KnobResult], scenario) -> dict[str, Any]:
    """The study as JSON-ready data (non-finite numbers become null): every field of each
    :class:`KnobResult` plus ``threshold`` and ``spread``."""
    knobs = {}
    for name, r in study.items():
        knobs[name] = {k: _json(v) for k, v in r.__dict__.items()}
        knobs[name].update(threshold=r.threshold, spread=r.spread)
    return {"scenario": scenario.name, "knobs": knobs}


def _set_xscale(ax, values) -> str:
    """Log x when the positive values span more than a decade (symlog, linear below the
    smallest positive value, when 0 is among them); returns the scale."""
    v = np.asarray([u for u in values if u is not None and math.isfinite(u)], dtype=float)
    pos = v[v > 0]
    if pos.size < 2 or pos.max() / pos.min() <= 10.0:
        return "linear"
    if (v == 0).any():  # linear from 0 to the smallest positive value, log above it
        ax.set_xscale("symlog", linthresh=float(pos.min()), linscale=0.5)
        ax.set_xlim(-0.15 * float(pos.min()), 1.3 * float(pos.max()))  # no negative decades
        return "symlog"
    ax.set_xscale("log")
    return "log"


def _fmt(v: float | None, unit: str = "") -> str:
    if v is None:
        return "none"
    return f"{v:.4g}" + (f" {unit}" if unit and unit != "factor" else "")


def _used_threshold(r: KnobResult) -> tuple[float | None, str]:
    """The threshold the figure and the margin use, and its name."""
    if r.level_reachable:
        return r.threshold_level, f"P >= {r.level:g}"
    return r.threshold_all_pass, "every seed passes"


def _probability_panel(ax, r: KnobResult) -> None:
    """Success probability against the knob: the interval band, all-pass points as dots,
    partly failing as squares, all-failing as red crosses; the threshold (solid), the
    scenario's own value (dotted), the non-monotone brackets (orange)."""
    x = np.asarray(r.value_run, dtype=float)
    p = np.asarray(r.probability, dtype=float)
    band = "exact (no randomness)" if r.deterministic else \
        f"{100 * r.confidence:g} % Wilson interval"
    ax.fill_between(x, r.ci_low, r.ci_high, step=None, color="C0", alpha=0.2, label=band)
    ax.plot(x, p, "-", color="C0", lw=0.8)
    for mask, style, text in ((p == 1.0, dict(marker="o", color="C2"), "all seeds succeed"),
                              ((p > 0) & (p < 1), dict(marker="s", color="C1"), "some fail"),
                              (p == 0.0, dict(marker="x", color="C3"), "all fail")):
        if mask.any():
            ax.plot(x[mask], p[mask], ls="", ms=4, label=text, **style)
    if r.level_reachable:
        ax.axhline(r.level, color="0.5", ls="--", lw=0.8, label=f"level {r.level:g}")
    t, what = _used_threshold(r)
    if t is not None:
        ax.axvline(t, color="k", lw=1.0, label=f"threshold ({what})")
    if r.own_value is not None:
        ax.axvline(r.own_value, color="C4", ls=":", lw=1.5, label="the scenario's value")
    for i, region in enumerate(r.non_monotone):
        ax.axvspan(region["easier"], region["harder"], color="C1", alpha=0.35)
        ax.axvline(region["easier"], color="C1", lw=0.8,
                   label="non-monotone (fail → pass)" if i == 0 else None)
    _set_xscale(ax, [*r.value_run, r.own_value])
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(r.label)
    ax.set_ylabel("success probability")
    seeds = "1 run per value (deterministic)" if r.deterministic else \
        f"{len(r.seeds)} seeds per value"
    m = "" if r.margin is None else f", margin {r.margin:.3g}×"
    note = "" if r.level_reachable else f"\nlevel {r.level:g} unreachable with {len(r.seeds)} seeds"
    ax.set_title(f"{r.knob}: threshold {_fmt(t, r.unit)} ({what}){m}\n{seeds}{note}",
                 fontsize=8.5)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, loc="best")


def _knob_panel(ax, name: str, r: KnobResult) -> None:
    """One knob: time-averaged |e_x| of the completed runs against the knob, per seed (log);
    runs that succeed as dots, completed runs that do not as crosses, stopped (diverged) runs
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
    _set_xscale(ax, [v for vs in r.values for v in vs])
    ax.set_xlabel(r.label)
    ax.set_ylabel("time-averaged |e_x| (m)")
    ax.set_title(f"{name}: tracking error per seed\n(dashed: each seed's last success before "
                 "its first failure)", fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    from matplotlib.lines import Line2D

    keys = [Line2D([], [], ls="", marker=m, color="0.3", label=t) for m, t in (
        ("o", "succeeds"), ("x", "completes, but fails (tilt, slack, tracking, ...)"),
        ("^", "stopped (diverged), drawn at the top"))]
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + keys, fontsize=6.5)


def write_robustness(study: dict[str, KnobResult], scenario, out: str | Path,
                     formats=("png",)) -> dict[str, Path]:
    """``robustness.json`` (every field), ``robustness.csv`` (every run) and
    ``robustness.<fmt>`` into ``out``: per knob the success probability with its interval,
    the threshold, the scenario's own value and the non-monotone brackets (top), and the
    time-averaged |e_x| per seed (below; log axes where the values span more than a decade)."""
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
    fig = Figure(figsize=(5.0 * cols, 7.4 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    for i, (name, r) in enumerate(study.items()):
        row, col = divmod(i, cols)
        _probability_panel(fig.add_subplot(2 * nrows, cols, 2 * row * cols + col + 1), r)
        _knob_panel(fig.add_subplot(2 * nrows, cols, (2 * row + 1) * cols + col + 1), name, r)
    fig.suptitle(f"{scenario.name}: success probability and tracking error, one knob at a "
                 "time", fontsize=10)
    for ext in formats:
        paths[ext] = out / f"robustness.{ext}"
        fig.savefig(paths[ext], dpi=120, bbox_inches="tight")
    return paths


def map_as_dict(result: MapResult, scenario) -> dict[str, Any]:
    """The map as JSON-ready data (non-finite numbers become null)."""
    return {"scenario": scenario.name, **{k: _json(v) for k, v in result.__dict__.items()}}


def write_robustness_map(result: MapResult, scenario, out: str | Path,
                         formats=("png",)) -> dict[str, Path]:
    """``robustness_map.json``, ``robustness_map.csv`` (one row per cell) and
    ``robustness_map.<fmt>`` (a heatmap of the success probability, one cell per grid point,
    axes labelled with the knobs' values and units) into ``out``."""
    import pandas as pd
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "robustness_map.json", "csv": out / "robustness_map.csv"}
    paths["json"].write_text(json.dumps(map_as_dict(result, scenario), indent=2,
                                        allow_nan=False) + "\n")
    rows = [{result.knob_x: x, result.knob_y: y, "successes": result.successes[j][i],
             "trials": result.trials, "probability": result.probability[j][i],
             "ci_low": result.ci_low[j][i], "ci_high": result.ci_high[j][i]}
            for j, y in enumerate(result.y_values) for i, x in enumerate(result.x_values)]
    pd.DataFrame(rows).to_csv(paths["csv"], index=False)
    fig = Figure(figsize=(6.4, 5.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    p = np.asarray(result.probability, dtype=float)
    mesh = ax.pcolormesh(np.arange(p.shape[1] + 1) - 0.5, np.arange(p.shape[0] + 1) - 0.5, p,
                         cmap="RdYlGn", vmin=0.0, vmax=1.0)
    for j in range(p.shape[0]):
        for i in range(p.shape[1]):
            ax.text(i, j, f"{p[j, i]:.2g}", ha="center", va="center", fontsize=6.5)
    ax.set_xticks(range(p.shape[1]), [f"{v:.3g}" for v in result.x_values], rotation=45,
                  fontsize=7)
    ax.set_yticks(range(p.shape[0]), [f"{v:.3g}" for v in result.y_values], fontsize=7)
    ax.set_xlabel(result.label_x + " (one cell per grid value)")
    ax.set_ylabel(result.label_y + " (one cell per grid value)")
    fig.colorbar(mesh, ax=ax, label="success probability")
    runs = "1 run per cell (deterministic)" if result.deterministic else \
        f"{result.trials} seeds per cell"
    ax.set_title(f"{scenario.name}: {result.knob_x} × {result.knob_y}, {runs}\n"
                 f"the scenario: {result.knob_x} = {_fmt(result.own_x)}, "
                 f"{result.knob_y} = {_fmt(result.own_y)}", fontsize=8.5)
    for ext in formats:
        paths[ext] = out / f"robustness_map.{ext}"
        fig.savefig(paths[ext], dpi=120, bbox_inches="tight")
    return paths
