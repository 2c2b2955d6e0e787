"""What a finished (part of a) sweep table says: the summary, the worst cases, the figures.

:func:`summarize` gives fractions converged, quantiles of the final errors, settling times,
tensions and thrusts, and the fatal-event counts (``sweep.json``); :func:`write_worst` writes the
worst samples as scenarios of their own that ``twinlift run`` replays bit for bit
(``worst/*.toml``); :func:`sweep_figures` draws convergence against the initial cable-angle error
and against the parameter errors, and the histogram of settling times.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from twinlift.batch import sample_scenario
from twinlift.intervals import quantile_interval, wilson_interval
from twinlift.layout import ERROR_NAMES
from twinlift.verdict import failure_counts

QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95, 0.99)


def json_default(v):
    """``json.dumps`` of NumPy scalars (a non-finite float becomes null)."""
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return None if not np.isfinite(v) else float(v)
    if isinstance(v, np.bool_):
        return bool(v)
    raise TypeError(type(v).__name__)


def _finite_or_none(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def final_error_magnitude(table) -> np.ndarray:
    """``|z(T)|``: the norm of the 8 final error norms of each row."""
    return np.sqrt(np.sum(table[[f"final.{e}" for e in ERROR_NAMES]].to_numpy() ** 2, axis=1))


def summarize(table, problem, scenario) -> dict:
    """Fractions, quantiles and event counts of a finished (part of a) sweep table."""
    n = len(table)
    out: dict = {"scenario": scenario.name, "n": n}
    if n == 0:
        return out
    converged = table["converged"].to_numpy(bool)
    out["fraction_converged"] = float(converged.mean())
    out["n_converged"] = int(converged.sum())
    out["converged_interval"] = list(wilson_interval(int(converged.sum()), n))
    if "success" in table:  # the verdict (docs/verdict.md), with its 95 % Wilson interval
        success = table["success"].to_numpy(bool)
        out["fraction_success"] = float(success.mean())
        out["n_success"] = int(success.sum())
        out["success_interval"] = list(wilson_interval(int(success.sum()), n))
        out["failures"] = failure_counts(table["failure"])
    out["n_stopped"] = int((table["status"] == "stopped").sum())
    out["fatal_events"] = {str(k): int(v) for k, v in
                           table["fatal_event"].value_counts().items() if str(k) and v}
    out["n_with_negative_tension"] = int((table["n_tension_negative"] > 0).sum())

    def quantiles(values):
        values = np.asarray(values, dtype=float)
        values = values[np.isfinite(values)]
        if values.size == 0:
            return None
        q = {f"q{int(round(100 * p)):02d}": float(np.quantile(values, p)) for p in QUANTILES}
        q["max"] = float(values.max())
        q["n"] = int(values.size)
        # 95 % distribution-free intervals of the median and the 95th percentile (an end that
        # the samples cannot bound is null)
        for p in (0.5, 0.95):
            q[f"q{int(round(100 * p)):02d}_interval"] = [
                v if math.isfinite(v) else None for v in quantile_interval(values, p)]
        return q

    out["final_error_quantiles"] = {e: quantiles(table[f"final.{e}"]) for e in ERROR_NAMES}
    out["final_error_magnitude_quantiles"] = quantiles(final_error_magnitude(table))
    out["settling_time_quantiles"] = quantiles(table["settling_time"])
    out["n_never_settled"] = int(np.isnan(table["settling_time"].to_numpy(float)).sum())
    out["tension_min_quantiles"] = quantiles(
        np.minimum(table["tension_min.T1"], table["tension_min.T2"]))
    out["u_peak_quantiles"] = quantiles(np.maximum(table["u_peak.u1"], table["u_peak.u2"]))
    return out


def worst_order(table) -> np.ndarray:
    """Row positions, worst first: not converged before converged, then by ``|z(T)|``."""
    magnitude = final_error_magnitude(table)
    magnitude = np.where(np.isfinite(magnitude), magnitude, np.inf)
    converged = table["converged"].to_numpy(bool)
    stopped = (table["status"] == "stopped").to_numpy(bool)
    return np.lexsort((-magnitude, ~stopped, converged))


def scenario_without_sweep(scenario):
    if getattr(scenario, "sweep", None) is None:
        return scenario
    from twinlift.scenario import Scenario

    data = scenario.to_dict()
    data.pop("sweep", None)
    return Scenario.from_dict(data)


def write_worst(scenario, table, out: Path, k: int) -> list[dict]:
    folder = out / "worst"
    if folder.is_dir():
        for old in folder.glob("*.toml"):
            old.unlink()
    if k <= 0 or len(table) == 0:
        return []
    folder.mkdir(exist_ok=True)
    sample_columns = [c for c in table.columns if c.startswith(
        ("params.", "controller.params.", "gains.", "initial.", "disturbance.", "vehicle.",
         "sensors."))]
    entries = []
    magnitude = final_error_magnitude(table)
    for pos in worst_order(table)[:k]:
        row = table.iloc[pos]
        index = int(table.index[pos])
        one, notes = sample_scenario(scenario, table[sample_columns], int(pos))
        path = folder / f"sample-{index:06d}.toml"
        path.write_text(one.to_toml())
        entries.append({
            "sample": index, "status": str(row["status"]), "converged": bool(row["converged"]),
            **({"success": bool(row["success"]), "failure": str(row["failure"])}
               if "success" in row else {}),
            "final_error_magnitude": _finite_or_none(magnitude[pos]),
            "fatal_event": str(row["fatal_event"]) or None,
            "fatal_time": _finite_or_none(row["fatal_time"]),
            "final": {e: _finite_or_none(row[f"final.{e}"]) for e in ERROR_NAMES},
            "settling_time": _finite_or_none(row["settling_time"]),
            "sample_values": {c: (int(row[c]) if c.endswith(".seed") else float(row[c]))
                              for c in sample_columns},
            "scenario_toml": str(path.relative_to(out)),
            "rerun": f"twinlift run {path}", "reproducible_with_run": not notes,
            "notes": notes})
    return entries


def sweep_figures(table, problem, scenario, out: Path) -> list[Path]:
    """Success vs initial cable-angle error and vs parameter error (final ``|e_x|`` in m; the
    verdict's success, converged-but-failed and not converged drawn apart; the fraction that
    succeeded per bin with its Wilson interval); settling histogram."""
    from matplotlib.figure import Figure

    paths = []
    converged = table["converged"].to_numpy(bool)
    success = table["success"].to_numpy(bool) if "success" in table else converged
    # the payload's own error (m): design-independent, unlike |z|, which mixes units and holds
    # the cable errors of one design
    final_e_x = table["final.e_x"].to_numpy(float)
    angle_cols = [c for c in table.columns if c.startswith("initial.cable_angle_")]

    def scatter(ax, x, label):
        failed_converged = converged & ~success
        lost = ~converged & ~success
        ax.scatter(x[success], final_e_x[success], s=6, c="tab:blue", label="succeeded")
        ax.scatter(x[failed_converged], final_e_x[failed_converged], s=10, c="tab:orange",
                   marker="^", label="converged but failed (tilt, slack, ...)")
        ax.scatter(x[lost], np.where(np.isfinite(final_e_x[lost]), final_e_x[lost], np.nan),
                   s=10, c="tab:red", marker="x", label="not converged")
        ax.set_xlabel(label)
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        edges = np.linspace(np.nanmin(x), np.nanmax(x), 11)
        if edges[-1] > edges[0]:
            which = np.clip(np.digitize(x, edges) - 1, 0, 9)
            counts = [(int(success[which == b].sum()), int((which == b).sum()))
                      for b in range(10)]
            frac = np.array([k / n if n else np.nan for k, n in counts])
            bounds = np.array([wilson_interval(k, n) for k, n in counts])
            centres = 0.5 * (edges[1:] + edges[:-1])
            twin = ax.twinx()
            twin.errorbar(centres, frac, yerr=[np.maximum(frac - bounds[:, 0], 0.0),
                                               np.maximum(bounds[:, 1] - frac, 0.0)],
                          fmt="k.-", lw=1, capsize=2,
                          label="fraction succeeded, 95 % interval (10 bins, right axis)")
            twin.set_ylim(-0.05, 1.05)
            twin.set_ylabel("fraction succeeded")
            return ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
        return ax.get_legend_handles_labels()[0]

    if angle_cols:
        angle = np.degrees(table[angle_cols].to_numpy(float).max(axis=1))
        fig = Figure(figsize=(6.4, 4.2), layout="constrained")
        ax = fig.add_subplot()
        handles = scatter(ax, angle, "initial cable-angle error, max over cables (deg)")
        ax.set_ylabel("final payload position error |e_x(T)| (m)")
        fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8,
                   frameon=False)
        ax.set_title(f"{scenario.name}: success vs initial cable-angle error")
        paths.append(out / "convergence_vs_cable_angle.png")
        fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    param_cols = [c for c in table.columns if c.startswith(("params.", "gains."))]
    if param_cols:
        from twinlift.layout import GAIN_FIELDS, PARAM_FIELDS

        k = len(param_cols)
        cols = min(3, k)
        rows = math.ceil(k / cols)
        fig = Figure(figsize=(4.2 * cols, 3.4 * rows), layout="constrained")
        for i, column in enumerate(param_cols):
            group, name = column.split(".", 1)
            nominal = (problem.p_nominal[PARAM_FIELDS[name]] if group == "params"
                       else problem.gains_nominal[GAIN_FIELDS[name]])
            ax = fig.add_subplot(rows, cols, i + 1)
            rel = 100.0 * (table[column].to_numpy(float) / nominal - 1.0)
            handles = scatter(ax, rel, f"{column}: error vs nominal (%)")
            if i % cols == 0:
                ax.set_ylabel("final |e_x(T)| (m)")
        fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8,
                   frameon=False)
        # the note on its own line: one panel is narrower than the title
        fig.suptitle(f"{scenario.name}: success vs parameter error"
                     + ("\n(params: plant only, the controller keeps the nominal values)"
                        if any(c.startswith("params.") and f"controller.{c}" not in table
                               for c in param_cols) else ""), fontsize=10)
        paths.append(out / "convergence_vs_parameter.png")
        fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    settling = table["settling_time"].to_numpy(float)
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    finite = settling[np.isfinite(settling)]
    if finite.size:
        ax.hist(finite, bins=min(50, max(10, finite.size // 20)), color="tab:blue")
    ax.set_xlabel(f"settling time (s), |z| <= {problem.settle_fraction:g} max|z|")
    ax.set_ylabel("samples")
    ax.set_title(f"{scenario.name}: settling times ({settling.size - finite.size} of "
                 f"{settling.size} never settle)")
    paths.append(out / "settling_times.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    return paths
