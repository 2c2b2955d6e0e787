"""The split of reference, analysis.lyapunov and viz.plots into small modules (issue 11, step 8).

The old import paths keep every name, the new modules stay small with a one-line docstring,
the figure modules import nothing from twinlift (as ``viz/plots.py`` always did) and the
compiled functions keep their on-disk cache.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "twinlift"
MAX_LINES = 600

SPLIT_MODULES = [
    *(f"reference.{m}" for m in ("__init__", "_base", "analytic", "splines", "data")),
    *(f"analysis.lyapunov.{m}" for m in ("__init__", "inputs", "constants", "matrices",
                                        "certificate", "trajectory", "search")),
    *(f"viz.{m}" for m in ("plots", "style", "access", "axes", "paper", "models", "compare")),
]
VIZ_SPLIT = [m for m in SPLIT_MODULES if m.startswith("viz.")]


def _path(module: str) -> Path:
    return SRC.joinpath(*module.split(".")).with_suffix(".py")


@pytest.mark.parametrize("module", SPLIT_MODULES)
def test_module_is_small_and_says_its_job_in_one_line(module):
    text = _path(module).read_text()
    assert len(text.splitlines()) <= MAX_LINES, module
    doc = ast.get_docstring(ast.parse(text), clean=False)
    assert doc and doc.splitlines()[0].strip(), f"{module}: no docstring"


@pytest.mark.parametrize("package", ["twinlift.reference", "twinlift.analysis.lyapunov",
                                     "twinlift.viz.plots"])
def test_every_listed_name_resolves_through_the_old_path(package):
    mod = importlib.import_module(package)
    missing = [name for name in mod.__all__ if not hasattr(mod, name)]
    assert missing == []


def test_old_paths_reach_the_same_objects():
    from twinlift import reference
    from twinlift.analysis import lyapunov as ly
    from twinlift.reference import data, splines
    from twinlift.viz import compare, models, paper, plots, style

    assert reference.CsvPosition is data.CsvPosition
    assert reference.WaypointAttitude is splines.WaypointAttitude
    assert ly.GAIN_NAMES == ("k_x", "k_v", "k_qr", "k_wr", "k_q1", "k_q2", "k_w1", "k_w2")
    assert ly.search_gains.__module__ == "twinlift.analysis.lyapunov.search"
    assert plots.paper_figures is paper.paper_figures
    assert plots.model_figures is models.model_figures
    assert plots.compare_runs is compare.compare_runs
    assert plots._close is style._close  # the tests release figures through the facade
    assert plots.MODEL_FIGURES["tensions"][0] is models.tension_plot


@pytest.mark.parametrize("module", VIZ_SPLIT)
def test_figure_modules_import_nothing_from_twinlift_nor_pyplot(module):
    tree = ast.parse(_path(module).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            imported.add(node.module)
    assert not {m for m in imported if m == "twinlift" or m.startswith("twinlift.")}
    assert "matplotlib.pyplot" not in imported


@pytest.mark.parametrize("module, name", [
    ("twinlift.reference.analytic", "_accumulate_sines"),
    ("twinlift.analysis.lyapunov.matrices", "_assemble_W"),
    ("twinlift.analysis.lyapunov.matrices", "lambda_min_theta"),
    ("twinlift.analysis.lyapunov.trajectory", "_dist2"),
    ("twinlift.analysis.lyapunov.trajectory", "_trajectory_kernel"),
])
def test_compiled_functions_keep_their_disk_cache(module, name):
    dispatcher = getattr(importlib.import_module(module), name)
    assert type(dispatcher._cache).__name__ != "NullCache", f"{module}.{name}: cache=False"


def test_no_module_of_the_package_is_over_600_lines():
    """Every module of ``src/twinlift`` (batch, sweep and certify were split for this)."""
    long = {str(p.relative_to(SRC)): n for p in sorted(SRC.rglob("*.py"))
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert long == {}


@pytest.mark.parametrize("package", ["twinlift.batch", "twinlift.analysis"])
def test_every_name_of_a_split_package_resolves(package):
    mod = importlib.import_module(package)
    assert [name for name in mod.__all__ if not hasattr(mod, name)] == []


def test_the_split_batch_sweep_and_certify_keep_their_names():
    from twinlift import batch, sweep
    from twinlift.analysis import certify, disturbance_bound
    from twinlift.batch import inputs, run, table
    from twinlift.sweep import report

    assert batch.simulate_batch is run.simulate_batch
    assert batch.BatchProblem is inputs.BatchProblem
    assert batch.sample_scenario is inputs.sample_scenario
    assert batch.METRIC_COLUMNS is table.METRIC_COLUMNS
    assert sweep.summarize is report.summarize and sweep.worst_order is report.worst_order
    assert callable(sweep.run_sweep) and callable(sweep.run_chunk)
    assert (disturbance_bound.disturbance_study.__module__
            == "twinlift.analysis.disturbance_bound")
    assert certify.__module__ == "twinlift.analysis.certify"  # the function shadows its module
