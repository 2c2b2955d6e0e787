"""The adaptive integrators (``radau``, ``lsoda``) fly the scenario's control law.

They integrate ``plants.closed_loop_derivative``, which calls the run-time law switch
(``engine/laws.py``); before it, they integrated the geometric law whatever
``controller.kind`` said, while the replay recorded the baseline's inputs on those states.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import twinlift as tl

DURATION = 1.0


def _run(kind: str, integrator: str, dt: float | None = None) -> tl.Result:
    sc = tl.Scenario.preset("paper").replace({"controller.kind": kind,
                                              "solver.duration": DURATION})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return tl.simulate(sc, integrator=integrator, dt=dt, progress=False)


@pytest.fixture(scope="module")
def geometric_radau() -> tl.Result:
    return _run("geometric", "radau")


@pytest.mark.parametrize("kind", ["decoupled", "lqr", "cooperative"])
def test_radau_flies_the_chosen_law_and_agrees_with_rk4(kind, geometric_radau):
    adaptive = _run(kind, "radau")
    assert adaptive.status == "completed"
    # not the paper's law: the states part within the first second
    assert np.max(np.abs(adaptive.state - geometric_radau.state)) > 1e-3
    # the same closed loop as rk4 at a small step (rk4's samples on radau's 2-ms grid)
    fine = _run(kind, "rk4", dt=5e-4)
    on_grid = fine.state[::4]
    assert on_grid.shape == adaptive.state.shape
    np.testing.assert_allclose(adaptive.state, on_grid, rtol=0, atol=1e-6)
    # and the recorded inputs are the law's at the integrated states
    np.testing.assert_allclose(adaptive.inputs, fine.inputs[::4], rtol=0, atol=1e-5)


def test_lsoda_flies_the_chosen_law():
    lqr = _run("lqr", "lsoda")
    fine = _run("lqr", "rk4", dt=5e-4)
    np.testing.assert_allclose(lqr.state, fine.state[::4], rtol=0, atol=1e-5)


def test_a_registered_law_is_refused_by_the_adaptive_path(monkeypatch):
    import dataclasses

    from twinlift.engine import controllers
    from twinlift.engine.adaptive import simulate_stiff
    from twinlift.engine.compile import compile_scenario

    monkeypatch.setitem(controllers.CONTROLLERS, "my-law", (controllers.law_of("lqr"), None))
    sc = tl.Scenario.preset("paper").replace({"solver.integrator": "radau",
                                              "solver.duration": 0.01})
    prep = dataclasses.replace(compile_scenario(sc, warn=False), controller="my-law")
    with pytest.raises(tl.ScenarioError, match="controller.kind"):
        simulate_stiff(sc, prep)
