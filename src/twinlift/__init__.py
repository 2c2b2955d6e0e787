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
    ctrl, plant = tl.Controller.from_scenario(sc), tl.Plant.from_scenario(sc)  # docs/controller.md

Equations: ``docs/equations.md`` (corrected re-derivation of the paper); errata in
``docs/errata.md``.

Every public name is loaded on first access (PEP 562), so ``import twinlift`` and the CLI's
argument parsing import no NumPy, Numba, pydantic or matplotlib; ``dir(twinlift)`` and
``__all__`` list them all.
"""

from __future__ import annotations

import importlib
import sys
import types

from twinlift._version import __version__ as __version__

#: public name -> module that defines it (imported on first access)
_LAZY: dict[str, str] = {
    "InitialStateProjectedWarning": "twinlift.errors",
    "ScenarioError": "twinlift.errors",
    "StepSizeWarning": "twinlift.errors",
    "InfeasibleSetupWarning": "twinlift.errors",
    "TwinliftWarning": "twinlift.errors",
    "Event": "twinlift.events",
    "load_result": "twinlift.result",
    "ConstantAttitude": "twinlift.reference",
    "LissajousPosition": "twinlift.reference",
    "Reference": "twinlift.reference",
    "RotatingAttitude": "twinlift.reference",
    "SetpointPosition": "twinlift.reference",
    "SinesPosition": "twinlift.reference",
    "Result": "twinlift.result",
    "PRESETS": "twinlift.scenario",
    "Scenario": "twinlift.scenario",
    "load_scenario": "twinlift.scenario",
    "scenario_from_toml": "twinlift.scenario",
    "simulate": "twinlift.simulate",
    "Controller": "twinlift.controller",
    "Command": "twinlift.controller",
    "Plant": "twinlift.plant",
    "State": "twinlift.state",
    "simulate_batch": "twinlift.batch",  # Dask/pandas
    "run_sweep": "twinlift.sweep",
    "load_sweep": "twinlift.sweep",
    "certify": "twinlift.analysis",  # SciPy's optimisers
    "disturbance_study": "twinlift.analysis",
    "robustness_study": "twinlift.analysis",
}
#: public submodules reached as attributes (matplotlib)
_LAZY_MODULES: dict[str, str] = {"plots": "twinlift.viz.plots"}


def __getattr__(name: str):
    if name in _LAZY_MODULES:
        value = importlib.import_module(_LAZY_MODULES[name])
    elif name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    else:
        raise AttributeError(f"module 'twinlift' has no attribute {name!r}")
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_LAZY_MODULES))


class _Package(types.ModuleType):
    """The package module: keeps ``twinlift.simulate`` the function.

    Importing the submodule ``twinlift.simulate`` makes the import system set the package
    attribute of the same name to the submodule; the eager package rebound it to the function
    afterwards, and so does this hook, whichever of the two is imported first.
    """

    def __setattr__(self, name: str, value) -> None:
        if (isinstance(value, types.ModuleType) and name in _LAZY
                and value.__name__ == f"{__name__}.{name}"):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

__all__ = sorted(["__version__", *_LAZY, *_LAZY_MODULES])
