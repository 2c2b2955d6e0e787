"""twinlift — two quadrotors carrying a rigid rod on cables (Goodman & Colombo), done right.

Public API::

    import twinlift as tl
    sc = tl.Scenario.preset("paper")          # or tl.load_scenario("my.toml"); sc.replace({...})
    res = tl.simulate(sc)                     # -> tl.Result
    res.t, res.errors["e_x"], res.tensions, res.inputs, res.events, res.summary()
    res.save("run.h5"); tl.load_result("run.h5")
    tl.plots.paper_figures(res, "out/")
    tl.certify(sc)                            # Theorem 4.1 / 6.1 quantities (analysis.certify)
    tl.simulate_batch(sc, samples=10_000, seed=1)   # metrics of many scenarios (pandas table)

Equations: ``docs/equations.md`` (corrected re-derivation of the paper); errata in ``docs/errata.md``.
"""

from __future__ import annotations

__version__ = "0.1.0"

from twinlift.errors import InitialStateProjectedWarning, ScenarioError
from twinlift.events import Event
from twinlift.io import load_result
from twinlift.reference import (
    ConstantAttitude,
    LissajousPosition,
    Reference,
    RotatingAttitude,
    SetpointPosition,
    SinesPosition,
)
from twinlift.result import Result
from twinlift.scenario import PRESETS, Scenario, load_scenario, scenario_from_toml
from twinlift.simulate import simulate


def __getattr__(name: str):
    # matplotlib is imported only when plotting is asked for
    if name == "plots":
        from twinlift.viz import plots

        return plots
    if name in ("simulate_batch", "run_sweep", "load_sweep"):  # Dask/pandas load on first use
        from twinlift import batch, sweep

        return getattr(batch, name, None) or getattr(sweep, name)
    if name in ("certify", "disturbance_study"):  # SciPy's optimisers load on first use
        from twinlift import analysis

        return getattr(analysis, name)
    raise AttributeError(f"module 'twinlift' has no attribute {name!r}")


__all__ = [
    "PRESETS",
    "ConstantAttitude",
    "Event",
    "InitialStateProjectedWarning",
    "LissajousPosition",
    "Reference",
    "Result",
    "RotatingAttitude",
    "Scenario",
    "ScenarioError",
    "SetpointPosition",
    "SinesPosition",
    "__version__",
    "load_result",
    "load_scenario",
    "scenario_from_toml",
    "simulate",
]
