"""Side-by-side comparison of control laws on the same plant (``twinlift compare``,
``docs/compare.md``).

For each scenario × controller (``[controller] kind`` replaced, everything else kept): one
nominal run (:func:`twinlift.simulate`) and a robustness batch (:func:`twinlift.simulate_batch`)
of ``samples`` perturbed copies. The table's columns (one row per pair):

``status``
    of the nominal run (``completed``, ``stopped``).
``rms.e_x``, ``rms.e_qr``
    root mean square over the run of ``|e_x|`` (m) and ``|e_qr|`` (-).
``final.e_x``, ``final.e_qr``, ``final.max``
    at the last sample: ``|e_x|``, ``|e_qr|`` and the largest of the eight norms of §4.
``u_peak``
    largest thrust ``max_t,j |u_j|`` (N).
``tension_min``, ``slack_fraction``
    smallest cable tension (N) and the fraction of samples with a tension ``≤ 0`` (either cable).
``settling_time``
    :meth:`twinlift.Result.settling_time` (s; NaN: never settles).
``robust.converged``, ``robust.completed``
    fractions of the batch that converged (every norm below the spec's tolerance over its final
    window) and that completed; ``robust.final_e_x_p90``: the 90th percentile of final ``|e_x|``.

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
from twinlift.layout import CONTROLLER_KINDS

#: the study's default controllers, in table order
DEFAULT_CONTROLLERS: tuple[str, ...] = CONTROLLER_KINDS
#: columns of the comparison table after ``scenario`` and ``controller``
METRICS: tuple[str, ...] = (
    "status", "rms.e_x", "rms.e_qr", "final.e_x", "final.e_qr", "final.max", "u_peak",
    "tension_min", "slack_fraction", "settling_time", "robust.samples", "robust.converged",
    "robust.completed", "robust.final_e_x_p90")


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


def _nominal_metrics(result) -> dict:
    err = result.error_array
    if err.shape[0] == 0:
        nan = float("nan")
        return dict.fromkeys(METRICS[1:10], nan) | {"status": result.status}
    slack = (result.tensions <= 0.0).any(axis=1)
    settle = result.settling_time()
    return {
        "status": result.status,
        "rms.e_x": float(np.sqrt(np.mean(err[:, 0] ** 2))),
        "rms.e_qr": float(np.sqrt(np.mean(err[:, 2] ** 2))),
        "final.e_x": float(err[-1, 0]), "final.e_qr": float(err[-1, 2]),
        "final.max": float(err[-1].max()),
        "u_peak": float(result.thrust_norms.max()),
        "tension_min": float(result.tensions.min()),
        "slack_fraction": float(slack.mean()),
        "settling_time": float("nan") if settle is None else float(settle),
    }


def _robust_metrics(scenario, spec, samples: int, seed: int) -> dict:
    from twinlift.batch import simulate_batch

    if samples == 0:
        nan = float("nan")
        return {"robust.samples": 0, "robust.converged": nan, "robust.completed": nan,
                "robust.final_e_x_p90": nan}
    table = simulate_batch(scenario, samples, seed=seed, spec=spec, progress=False)
    return {"robust.samples": int(samples),
            "robust.converged": float(table["converged"].mean()),
            "robust.completed": float((table["status"] == "completed").mean()),
            "robust.final_e_x_p90": float(np.nanpercentile(table["final.e_x"], 90))}


def run_comparison(scenarios, controllers: Sequence[str] = DEFAULT_CONTROLLERS, *,
                   samples: int = 256, seed: int = 0, spec=None, progress=None) -> Comparison:
    """The study behind :func:`compare`; also keeps each nominal run's ``(t, error_array)``.

    ``scenarios``: Scenario objects or a ``{name: Scenario}`` dict (rows are named by the dict
    key, else by ``Scenario.name``); ``progress``: called with one line per pair.
    """
    import pandas as pd

    from twinlift.simulate import simulate

    if samples < 0:
        raise ScenarioError(f"samples = {samples}: must be >= 0", field="samples")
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
    rows, traces = [], {}
    for name, base in named.items():
        for kind in kinds:
            sc = base.replace({"controller.kind": kind})
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # projected initial states, step estimates
                result = simulate(sc)
                robust = _robust_metrics(sc, spec, samples, seed)
            rows.append({"scenario": name, "controller": kind, **_nominal_metrics(result),
                         **robust})
            traces[(name, kind)] = (np.asarray(result.t), np.asarray(result.error_array))
            if progress is not None:
                progress(f"{name} / {kind}: {result.status}")
    table = pd.DataFrame(rows, columns=["scenario", "controller", *METRICS])
    return Comparison(table, traces)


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


def plot_errors(comparison: Comparison, path: Path) -> None:
    """One panel per scenario: ``‖z‖`` (the 8 error norms' Euclidean norm) of every controller
    against time, log scale."""
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(s for s, _ in comparison.traces))
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.4 * len(names)), squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=True):
        for (s, kind), (t, err) in comparison.traces.items():
            if s == name and t.size:
                ax.semilogy(t, np.maximum(np.linalg.norm(err, axis=1), 1e-12), label=kind)
        ax.set_title(name)
        ax.set_ylabel("‖z‖")
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_bars(table, path: Path) -> None:
    """Bars of rms.e_x, u_peak, settling_time and robust.converged per scenario × controller."""
    import matplotlib.pyplot as plt

    metrics = ("rms.e_x", "u_peak", "settling_time", "robust.converged")
    scen = list(dict.fromkeys(table["scenario"]))
    kinds = list(dict.fromkeys(table["controller"]))
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics), 3), squeeze=False)
    width = 0.8 / max(len(kinds), 1)
    for ax, metric in zip(axes[0], metrics, strict=True):
        for i, kind in enumerate(kinds):
            rows = table[table["controller"] == kind].set_index("scenario")
            values = [float(rows[metric].get(s, np.nan)) for s in scen]
            ax.bar(np.arange(len(scen)) + i * width, np.nan_to_num(values), width, label=kind)
        ax.set_xticks(np.arange(len(scen)) + 0.4 - width / 2, scen, rotation=30, fontsize=7)
        ax.set_title(metric, fontsize=9)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_comparison(comparison: Comparison, out: Path, meta: dict | None = None) -> dict:
    """``compare.csv``, ``compare.md``, ``compare.json`` (last: the completion marker), and the
    figures ``compare_errors.png``, ``compare_bars.png`` into ``out``; returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = comparison.table
    paths = {"csv": out / "compare.csv", "md": out / "compare.md", "json": out / "compare.json",
             "errors": out / "compare_errors.png", "bars": out / "compare_bars.png"}
    table.to_csv(paths["csv"], index=False)
    paths["md"].write_text(markdown_table(table), encoding="utf-8")
    plot_errors(comparison, paths["errors"])
    plot_bars(table, paths["bars"])
    records = json.loads(table.to_json(orient="records"))
    paths["json"].write_text(json.dumps({**(meta or {}), "rows": records}, indent=1),
                             encoding="utf-8")
    return paths
