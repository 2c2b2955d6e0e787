"""Side-by-side comparison of control laws on the same plant (``twinlift compare``,
``docs/compare.md``).

For each scenario × controller (``[controller] kind`` replaced, everything else kept): one
nominal run (:func:`twinlift.simulate`) and a robustness batch (:func:`twinlift.simulate_batch`)
of ``samples`` perturbed copies. The table's columns (one row per pair):

Every column is **design-independent** (issue 26): it measures the payload against the
reference, what the vehicles did, and the verdict (``docs/verdict.md``) — never a controller's
own internal targets (the cable errors are measured against one design's desired cable states,
so they are not compared).

``status``, ``success``, ``failure``
    of the nominal run, and its verdict (the failed criteria joined by ``+``).
``rms.e_x``, ``rms.e_qr``
    root mean square of ``|e_x|`` (m) and ``|e_qr|`` (-) after the stated settling time
    ``settle_after`` (s; the table's ``settle_after`` column), over the rest of the run;
    ``rms.e_x.run`` the same over the whole run (dominated by the start off the reference).
``final.e_x``, ``final.e_qr``
    at the last sample.
``u_peak``, ``M_peak``, ``tilt_max``
    largest applied thrust (N), applied body moment (N m; attitude layer only) and tilt (deg)
    over both quadrotors.
``tension_min``, ``slack_fraction``
    smallest cable tension (N) and the fraction of samples with a tension ``≤ 0`` (either cable).
``effort``
    ``(1/T) ∫ Σ_j |f_j − f_hover e3|² dt`` (N²): the mean squared deviation of the applied
    thrust vectors from each quadrotor's hover share ``(m_Q + m_r/2) g`` (0 for a rig that
    hangs still).
``robust.success``, ``robust.success_lo``, ``robust.success_hi``
    the fraction of the robustness batch that succeeded, with its 95 % Wilson interval;
    ``robust.completed`` the fraction that completed (``_lo``, ``_hi``: its Wilson interval);
    ``robust.final_e_x_p90`` the 90th percentile of final ``|e_x|`` (m) over the runs that
    completed, with its 95 % distribution-free interval (``_lo``, ``_hi``;
    :func:`twinlift.intervals.quantile_interval`). ``robust.converged`` (every error norm within the
    tolerance, the old criterion) is kept for continuity.

Every controller of a scenario runs on the **same** robustness samples (same spec, same seed:
the same sample table), so they are compared as paired differences: :func:`paired_differences`
gives, per scenario and controller against the reference controller (the first), the mean
paired difference of final ``|e_x|`` and of success, each with a 95 % interval
(``compare_paired.csv``).

The default robustness spec (:func:`robustness_spec`): the plant's rod mass off by up to ±30 %
(the controller keeps the nominal value) and both cables tilted by up to 0.2 rad at t = 0.
Same inputs and seed, same table (the batch is counter-based, the nominal runs deterministic).
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twinlift.errors import ScenarioError
from twinlift.intervals import quantile_interval, wilson_interval
from twinlift.layout import CONTROLLER_KINDS

#: the study's default controllers, in table order
DEFAULT_CONTROLLERS: tuple[str, ...] = CONTROLLER_KINDS
#: columns of the comparison table after ``scenario`` and ``controller``
METRICS: tuple[str, ...] = (
    "status", "success", "failure", "settle_after", "rms.e_x", "rms.e_qr", "rms.e_x.run",
    "final.e_x", "final.e_qr", "u_peak", "M_peak", "tilt_max", "tension_min", "slack_fraction",
    "effort", "robust.samples", "robust.success", "robust.success_lo", "robust.success_hi",
    "robust.completed", "robust.completed_lo", "robust.completed_hi", "robust.final_e_x_p90",
    "robust.final_e_x_p90_lo", "robust.final_e_x_p90_hi", "robust.converged")

#: the default settling time after which the windowed metrics are measured (s; at most half
#: the run)
SETTLE_AFTER = 5.0

#: columns of the paired-differences table
PAIRED_COLUMNS: tuple[str, ...] = (
    "scenario", "controller", "reference", "metric", "n", "mean_difference", "ci_lo", "ci_hi")


def parse_controllers(text: str) -> list[str]:
    """``"geometric,lqr"`` -> ``["geometric", "lqr"]``; an unknown or repeated kind raises
    :class:`ScenarioError` naming it and the allowed kinds."""
    kinds = [k.strip() for k in text.split(",") if k.strip()]
    if not kinds:
        raise ScenarioError(f"--controllers = {text!r}: give at least one of "
                            f"{', '.join(CONTROLLER_KINDS)}", field="--controllers")
    for k in kinds:
        if k not in CONTROLLER_KINDS:
            raise ScenarioError(f"--controllers: {k!r} is not a controller; allowed: "
                                f"{', '.join(CONTROLLER_KINDS)}", field="--controllers")
    if len(set(kinds)) != len(kinds):
        raise ScenarioError(f"--controllers = {text!r} lists a controller twice",
                            field="--controllers")
    return kinds


def robustness_spec(samples: int = 256, seed: int = 0):
    """The default robustness batch: rod mass ±30 % on the plant only, cables tilted ≤ 0.2 rad."""
    from twinlift.sampling import SweepSpec

    return SweepSpec.model_validate({
        "samples": max(samples, 1), "seed": seed,
        "params": {"m_r": {"distribution": "uniform", "low": -0.3, "high": 0.3,
                           "relative": True, "target": "plant"}},
        "initial": {"cable_angle": 0.2}})


# ------------------------------------------------------------------------ study scenarios


def _hover_reference() -> dict:
    return {"position": {"kind": "setpoint", "position": [0.0, 0.0, 0.0]},
            "attitude": {"kind": "constant", "direction": [0.0, 1.0, 0.0]}}


def study_scenarios(duration: float = 20.0) -> dict:
    """The four scenarios of ``docs/compare.md`` by name, each ``duration`` s long (euler, the
    paper's h = 0.002 s): ``paper``; ``aggressive`` (the Lissajous at twice the frequency);
    ``gusts`` (hover from an offset with a random rod force ≤ 1 N held 0.25 s); ``heavy-rod``
    (the paper's run with a 0.8 kg rod, the controller designed for the paper's 0.5 kg)."""
    from twinlift.scenario import Scenario

    paper = Scenario.preset("paper").replace({"solver.duration": duration})
    freq = list(paper.reference.position.angular_frequency)
    return {
        "paper": paper,
        "aggressive": paper.replace({"name": "aggressive",
                                     "reference.position.angular_frequency":
                                         [2.0 * w for w in freq]}),
        "gusts": paper.replace({
            "name": "gusts", "reference": _hover_reference(),
            "initial": {"x_r": [0.3, -0.2, 0.2], "q_r": [0.1, 1.0, 0.05],
                        "q_1": [0.2, 0.1, -1.0], "q_2": [-0.1, 0.15, -1.0]},
            "disturbance": {"rod_force": {"kind": "random", "bound": 1.0, "hold": 0.25},
                            "seed": 1}}),
        "heavy-rod": paper.replace({"name": "heavy-rod", "params.m_r": 0.8,
                                    "controller.params": {"m_r": 0.5}}),
    }


# ------------------------------------------------------------------------ the study


@dataclass
class Comparison:
    """The table and the nominal runs' error norms (for the figures)."""

    table: object  # pandas.DataFrame
    traces: dict = field(default_factory=dict)  # (scenario, controller) -> (t (n,), errors (n, 8))
    paired: object = None  # pandas.DataFrame of PAIRED_COLUMNS (paired_differences)


def _nominal_metrics(result, settle_after: float) -> dict:
    from twinlift.verdict import result_verdict, series_quantities, tilt_degrees

    err = result.error_array
    q = series_quantities(result)
    verdict = result_verdict(result, quantities=q)
    head = {"status": result.status, "success": verdict.success, "failure": verdict.failure,
            "settle_after": float(settle_after)}
    if err.shape[0] == 0:
        return dict.fromkeys(METRICS[len(head):METRICS.index("robust.samples")],
                             float("nan")) | head
    late = result.t >= settle_after - 1e-12
    slack = (result.tensions <= 0.0).any(axis=1)
    p = result.scenario.params
    hover = (p.m_Q + 0.5 * p.m_r) * p.g
    applied = result.applied_forces if result.applied_forces is not None else result.inputs
    deviation = applied - np.array([0.0, 0.0, hover])
    duration = float(result.t[-1]) if result.t[-1] > 0 else 1.0
    squared = (deviation ** 2).sum(axis=(1, 2))
    moment = q["moment_peak"]

    def rms(column, mask):
        return float(np.sqrt(np.mean(err[mask, column] ** 2))) if mask.any() else float("nan")

    return head | {
        "rms.e_x": rms(0, late), "rms.e_qr": rms(2, late),
        "rms.e_x.run": rms(0, np.ones(err.shape[0], dtype=bool)),
        "final.e_x": float(err[-1, 0]), "final.e_qr": float(err[-1, 2]),
        "u_peak": float(np.max(q["applied_peak"])),
        "M_peak": float(np.max(moment)) if np.all(np.isfinite(moment)) else float("nan"),
        "tilt_max": float(np.max(tilt_degrees(q["tilt_cos_min"]))),
        "tension_min": float(result.tensions.min()),
        "slack_fraction": float(slack.mean()),
        # the trapezoidal rule (np.trapezoid is NumPy >= 2 only)
        "effort": float(np.sum(0.5 * (squared[1:] + squared[:-1]) * np.diff(result.t))
                        / duration) if err.shape[0] > 1 else float("nan"),
    }


def _settle_after(scenario, given: float | None) -> float:
    if given is not None:
        return float(given)
    return min(SETTLE_AFTER, 0.5 * scenario.solver.n_steps * scenario.solver.dt)


def _robust_batch(scenario, spec, samples: int, seed: int):
    from twinlift.batch import simulate_batch

    if samples == 0:
        return None
    return simulate_batch(scenario, samples, seed=seed, spec=spec, progress=False)


def _robust_metrics(table) -> dict:
    nan = float("nan")
    if table is None:
        return dict.fromkeys(METRICS[METRICS.index("robust.samples"):], nan) | {
            "robust.samples": 0}
    n = len(table)
    k = int(table["success"].sum())
    lo, hi = wilson_interval(k, n)
    done = int((table["status"] == "completed").sum())
    done_lo, done_hi = wilson_interval(done, n)
    final = table["final.e_x"].to_numpy(float)
    p90_lo, p90_hi = quantile_interval(final, 0.9)
    return {"robust.samples": n, "robust.success": k / n, "robust.success_lo": lo,
            "robust.success_hi": hi, "robust.completed": done / n,
            "robust.completed_lo": done_lo, "robust.completed_hi": done_hi,
            "robust.final_e_x_p90": float(np.nanpercentile(final, 90)),
            "robust.final_e_x_p90_lo": p90_lo, "robust.final_e_x_p90_hi": p90_hi,
            "robust.converged": float(table["converged"].mean())}


def paired_differences(batches: dict, reference: str | None = None,
                       confidence: float = 0.95):
    """Paired differences of the robustness batches, per scenario: each controller minus the
    ``reference`` controller (default: the first of each scenario) on the same samples.

    ``batches``: ``{(scenario, controller): batch table}`` whose tables of one scenario have
    the same samples (the same index). Metrics: ``final.e_x`` (m; mean paired difference with a
    Student-t interval over the samples both completed) and ``success`` (difference of paired
    proportions, with the Wald interval of the mean of the paired differences, a normal
    approximation; exact when no sample differs). Returns a DataFrame of
    :data:`PAIRED_COLUMNS`.
    """
    import pandas as pd
    from scipy import stats

    rows = []
    scenarios = list(dict.fromkeys(s for s, _ in batches))
    for name in scenarios:
        kinds = [k for s, k in batches if s == name]
        ref = reference if reference is not None else kinds[0]
        if (name, ref) not in batches:
            continue
        base = batches[(name, ref)]
        for kind in kinds:
            if kind == ref:
                continue
            other = batches[(name, kind)]
            if not other.index.equals(base.index):
                raise ScenarioError(f"scenario {name!r}: the batches of {ref!r} and {kind!r} "
                                    "have different samples; pairing needs the same ones",
                                    field="batches")
            both = ((base["status"] == "completed") & (other["status"] == "completed")).to_numpy()
            d_err = (other["final.e_x"].to_numpy(float) - base["final.e_x"].to_numpy(float))[both]
            d_ok = (other["success"].to_numpy(float) - base["success"].to_numpy(float))
            for metric, d in (("final.e_x", d_err), ("success", d_ok)):
                n = int(d.size)
                mean = float(d.mean()) if n else float("nan")
                if n > 1 and np.std(d) > 0:
                    sem = float(np.std(d, ddof=1) / math.sqrt(n))
                    q = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) if metric != "success" \
                        else float(stats.norm.ppf(0.5 + confidence / 2))
                    lo, hi = mean - q * sem, mean + q * sem
                else:
                    lo = hi = mean
                rows.append({"scenario": name, "controller": kind, "reference": ref,
                             "metric": metric, "n": n, "mean_difference": mean, "ci_lo": lo,
                             "ci_hi": hi})
    return pd.DataFrame(rows, columns=list(PAIRED_COLUMNS))


def run_comparison(scenarios, controllers: Sequence[str] = DEFAULT_CONTROLLERS, *,
                   samples: int = 256, seed: int = 0, spec=None, progress=None,
                   settle_after: float | None = None) -> Comparison:
    """The study behind :func:`compare`; also keeps each nominal run's ``(t, error_array)``.

    ``scenarios``: Scenario objects or a ``{name: Scenario}`` dict (rows are named by the dict
    key, else by ``Scenario.name``); ``progress``: called with one line per pair;
    ``settle_after`` (s): where the windowed metrics start (default: :data:`SETTLE_AFTER`,
    or half the run when that is shorter).
    """
    import pandas as pd

    from twinlift.simulate import simulate

    if samples < 0:
        raise ScenarioError(f"samples = {samples}: must be >= 0", field="samples")
    if settle_after is not None and not (math.isfinite(settle_after) and settle_after >= 0):
        raise ScenarioError(f"settle_after = {settle_after!r}: must be a finite number >= 0 (s)",
                            field="settle_after")
    kinds = parse_controllers(",".join(controllers))
    if isinstance(scenarios, dict):
        named = dict(scenarios)
    else:
        scenarios = list(scenarios)
        named = {s.name: s for s in scenarios}
        if len(named) != len(scenarios):
            raise ScenarioError("two scenarios share a name; give a {name: scenario} dict",
                                field="scenarios")
    spec = robustness_spec(samples, seed) if spec is None else spec
    rows, traces, batches = [], {}, {}
    for name, base in named.items():
        for kind in kinds:
            sc = base.replace({"controller.kind": kind})
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # projected initial states, step estimates
                result = simulate(sc)
                batch = _robust_batch(sc, spec, samples, seed)
            if batch is not None:
                batches[(name, kind)] = batch
            rows.append({"scenario": name, "controller": kind,
                         **_nominal_metrics(result, _settle_after(sc, settle_after)),
                         **_robust_metrics(batch)})
            traces[(name, kind)] = (np.asarray(result.t), np.asarray(result.error_array))
            if progress is not None:
                progress(f"{name} / {kind}: {result.status}")
    table = pd.DataFrame(rows, columns=["scenario", "controller", *METRICS])
    return Comparison(table, traces, paired_differences(batches))


def compare(scenarios, controllers: Sequence[str] = DEFAULT_CONTROLLERS, *, samples: int = 256,
            seed: int = 0, spec=None):
    """The comparison table (pandas.DataFrame; columns in the module docstring) of every
    scenario × controller, with a ``samples``-sample robustness batch each (seed ``seed``;
    ``spec``: a :class:`twinlift.sampling.SweepSpec` instead of :func:`robustness_spec`)."""
    return run_comparison(scenarios, controllers, samples=samples, seed=seed, spec=spec).table


# ------------------------------------------------------------------------ output


def _fmt(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, float) and math.isnan(value):
        return "-"
    if isinstance(value, int | np.integer):
        return str(int(value))
    return f"{float(value):.3g}"


def markdown_table(table) -> str:
    """The table as GitHub Markdown (3 significant digits; NaN as ``-``)."""
    cols = list(table.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in table.itertuples(index=False):
        lines.append("| " + " | ".join(_fmt(v) for v in row) + " |")
    return "\n".join(lines) + "\n"


#: the bar chart's metrics: (column, axis label, log scale)
BAR_METRICS = (("rms.e_x", "RMS |e_x| after settle_after (m)", True),
               ("u_peak", "peak applied thrust (N)", False),
               ("tilt_max", "peak tilt (deg)", False),
               ("robust.success", "robust success (95 % CI)", False))


def plot_errors(comparison: Comparison, path: Path) -> None:
    """One panel per scenario: the payload position error ``|e_x|`` (m) of every controller
    against time, log scale; a run that stopped ends with a cross."""
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(s for s, _ in comparison.traces))
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.4 * len(names)), squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=True):
        for (s, kind), (t, err) in comparison.traces.items():
            if s == name and t.size:
                line, = ax.semilogy(t, np.maximum(err[:, 0], 1e-12), label=kind)
                row = comparison.table[(comparison.table["scenario"] == s)
                                       & (comparison.table["controller"] == kind)]
                if len(row) and row["status"].iloc[0] != "completed":
                    ax.plot(t[-1], max(err[-1, 0], 1e-12), "x", color=line.get_color(),
                            markersize=8)
        ax.set_title(f"{name}: payload position error")
        ax.set_ylabel("|e_x| (m)")
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_bars(table, path: Path) -> None:
    """Bars of :data:`BAR_METRICS` per scenario × controller, each axis with its unit; a
    nominal run that failed its verdict is hatched and marked ×, a missing value is marked
    "n/a" (never an empty bar that reads as 0)."""
    import matplotlib.pyplot as plt

    scen = list(dict.fromkeys(table["scenario"]))
    kinds = list(dict.fromkeys(table["controller"]))
    fig, axes = plt.subplots(1, len(BAR_METRICS), figsize=(3.4 * len(BAR_METRICS), 3.2),
                             squeeze=False)
    width = 0.8 / max(len(kinds), 1)
    for ax, (metric, label, log) in zip(axes[0], BAR_METRICS, strict=True):
        for i, kind in enumerate(kinds):
            rows = table[table["controller"] == kind].set_index("scenario")
            values = np.array([float(rows[metric].get(s, np.nan)) for s in scen])
            failed = np.array([not bool(rows["success"].get(s, False)) for s in scen])
            x = np.arange(len(scen)) + i * width
            finite = np.isfinite(values)
            bars = ax.bar(x[finite], values[finite], width, label=kind)
            for bar, bad in zip(bars, failed[finite], strict=True):
                if bad:
                    bar.set_hatch("//")
            if metric == "robust.success":
                lo = np.array([float(rows["robust.success_lo"].get(s, np.nan)) for s in scen])
                hi = np.array([float(rows["robust.success_hi"].get(s, np.nan)) for s in scen])
                ok = finite & np.isfinite(lo)
                ax.errorbar(x[ok], values[ok], yerr=[np.maximum(values[ok] - lo[ok], 0.0),
                                                     np.maximum(hi[ok] - values[ok], 0.0)],
                            fmt="none", ecolor="k", capsize=2, lw=0.8)
            bottom = ax.get_ylim()[0] if log else 0.0
            for xi in x[~finite]:
                ax.text(xi, bottom, "n/a", ha="center", va="bottom", fontsize=6, rotation=90)
            for xi, v in zip(x[finite & failed], values[finite & failed], strict=True):
                ax.plot(xi, v, "x", color="k", markersize=5)
        if log and np.any(table[metric].to_numpy(float) > 0):
            ax.set_yscale("log")
        if metric == "robust.success":
            ax.set_ylim(0.0, 1.05)
        ax.set_xticks(np.arange(len(scen)) + 0.4 - width / 2, scen, rotation=30, fontsize=7)
        ax.set_ylabel(label, fontsize=8)
    axes[0, 0].legend(fontsize=7, title="hatched ×: nominal run failed", title_fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_pareto(table, path: Path) -> None:
    """Tracking against effort: RMS ``|e_x|`` after the settling time (m, log) against the
    mean squared thrust deviation ``effort`` (N², log), one marker per scenario × controller;
    a failed nominal run is drawn as ×, and the non-dominated points of each scenario are
    joined (its Pareto front)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    markers = "osD^v<>p*h"
    kinds = list(dict.fromkeys(table["controller"]))
    colors = {k: f"C{i}" for i, k in enumerate(kinds)}
    for si, name in enumerate(dict.fromkeys(table["scenario"])):
        rows = table[table["scenario"] == name]
        x = rows["effort"].to_numpy(float)
        y = rows["rms.e_x"].to_numpy(float)
        ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
        for (_, row), xi, yi, good in zip(rows.iterrows(), x, y, ok, strict=True):
            if not good:
                continue
            marker = "x" if not bool(row["success"]) else markers[si % len(markers)]
            ax.plot(xi, yi, marker, color=colors[row["controller"]], markersize=7,
                    markerfacecolor="none")
        front = [(xi, yi) for xi, yi, good in zip(x, y, ok, strict=True) if good
                 and not any((xj <= xi and yj <= yi and (xj, yj) != (xi, yi))
                             for xj, yj, gj in zip(x, y, ok, strict=True) if gj)]
        if len(front) > 1:
            fx, fy = zip(*sorted(front), strict=True)
            ax.plot(fx, fy, "-", color="0.6", lw=0.8, zorder=0)
        ax.plot([], [], markers[si % len(markers)], color="0.3", markerfacecolor="none",
                label=f"scenario {name}")
    for kind, color in colors.items():
        ax.plot([], [], "s", color=color, label=kind)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("effort: mean squared thrust deviation from hover (N²)")
    ax.set_ylabel("RMS |e_x| after the settling time (m)")
    ax.set_title("tracking against effort (× : nominal run failed)")
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_comparison(comparison: Comparison, out: Path, meta: dict | None = None) -> dict:
    """``compare.csv``, ``compare.md``, ``compare_paired.csv``, ``compare.json`` (last: the
    completion marker), and the figures ``compare_errors.png``, ``compare_bars.png``,
    ``compare_pareto.png`` into ``out``; returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = comparison.table
    paths = {"csv": out / "compare.csv", "md": out / "compare.md",
             "paired": out / "compare_paired.csv", "json": out / "compare.json",
             "errors": out / "compare_errors.png", "bars": out / "compare_bars.png",
             "pareto": out / "compare_pareto.png"}
    table.to_csv(paths["csv"], index=False)
    paths["md"].write_text(markdown_table(table), encoding="utf-8")
    paired = comparison.paired
    if paired is None:
        paired = paired_differences({})
    paired.to_csv(paths["paired"], index=False)
    plot_errors(comparison, paths["errors"])
    plot_bars(table, paths["bars"])
    plot_pareto(table, paths["pareto"])
    records = json.loads(table.to_json(orient="records"))
    paired_records = json.loads(paired.to_json(orient="records"))
    paths["json"].write_text(json.dumps({**(meta or {}), "rows": records,
                                         "paired": paired_records}, indent=1),
                             encoding="utf-8")
    return paths
