"""The one loop (``twinlift.engine``): how often the controller runs, the compiled copies per plant,
and the guards' order of checks.

The controller count is measured on the loop's own source: the parts are re-bound in plain
Python with a counting control law (the very functions, not a model of them), and the
sample they produce is checked against the compiled part, bit for bit.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import types
import warnings
from pathlib import Path

import numpy as np
import pytest
from numba import njit

import twinlift as tl
from twinlift.control import geometric
from twinlift.engine import loop, plants
from twinlift.engine.compile import compile_scenario, initial_full_state
from twinlift.engine.plants import FULL, REDUCED, new_workspace
from twinlift.engine.record import record, running_error, running_extremes
from twinlift.events import (
    EV_CABLE_FORCE_SINGULAR,
    EV_DIVERGED,
    EV_NON_FINITE,
    EV_THRUST_SINGULAR,
    EV_TOO_CLOSE,
)
from twinlift.guards import cable_state_update, fault_after_record, fault_before_record
from twinlift.layout import FULL_SIZE


def _rebound(compiled, **bindings):
    """The Python source of a compiled part with some of its globals replaced."""
    py = compiled.py_func
    namespace = dict(py.__globals__)
    namespace.update(bindings)
    return types.FunctionType(py.__code__, namespace, py.__name__, py.__defaults__,
                              py.__closure__)


@pytest.fixture
def counted():
    calls = []

    def controller_law(*args):
        calls.append(1)
        return geometric.geometric_control(*args)

    commands = _rebound(plants.full_commands, controller_law=controller_law)
    evaluate = _rebound(plants.full_evaluate, full_commands=commands)
    slope = _rebound(plants.full_slope, full_commands=commands)
    advance = _rebound(loop.advance_for(FULL), plant_slope=slope,
                       plant_retract=plants.full_retract)
    return calls, evaluate, advance


@pytest.mark.parametrize("integrator, per_step", [("rk4", 3), ("rk4-zoh", 0), ("euler", 0)])
def test_paper_full_runs_the_controller_once_per_sample(counted, integrator, per_step):
    """paper-full (elastic + attitude layer): one controller evaluation per sample (the
    attitude layer used to run it twice), plus one per re-evaluating RK4 stage."""
    calls, evaluate, advance = counted
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = tl.Scenario.preset("paper-full").replace({"solver.integrator": integrator})
        prep = compile_scenario(sc)
    model, opts, sig = prep.model, prep.options, prep.signals
    X = initial_full_state(sc, prep)
    ws = new_workspace(FULL_SIZE, np.zeros((0, FULL_SIZE)))
    ws_compiled = new_workspace(FULL_SIZE, np.zeros((0, FULL_SIZE)))
    for k in range(3):
        i_ref = k * sig.stride
        before = len(calls)
        sample = evaluate(model, opts, X, sig.xd[i_ref], sig.qd[i_ref], sig.dist[i_ref], ws)
        assert len(calls) - before == 1
        same = plants.full_evaluate(model, opts, X, sig.xd[i_ref], sig.qd[i_ref],
                                    sig.dist[i_ref], ws_compiled)
        assert sample == same and np.array_equal(ws.forces, ws_compiled.forces)
        assert np.array_equal(ws.moments, ws_compiled.moments)
        before = len(calls)
        advance(model, opts, sig, X, k, i_ref, sig.dist, i_ref, ws, sample)
        assert len(calls) - before == per_step
        X = ws.X_next.copy()


def test_each_plant_gets_one_compiled_copy_for_every_recorder():
    copies = {loop.loop_for(p) for p in (REDUCED, FULL)}
    assert len(copies) == 2
    names = {c.py_func.__qualname__ for c in copies}
    assert names == {"_run_loop__reduced", "_run_loop__full"}
    assert loop.loop_for(REDUCED) is loop.loop_for(REDUCED)
    assert loop.loop_for(REDUCED).py_func.__globals__["recorder"] is record


@pytest.mark.parametrize("plant", ["paper", "paper-full"])
def test_every_built_in_law_runs_its_own_function_through_one_shared_plant(plant):
    """The built-in laws share the plant's compiled loop (``Model.law`` picks the law inside
    it, engine/laws.py): one plant for all four, and the first command of each run is exactly
    its law's output at the initial state."""
    from twinlift.engine.controllers import law_of, plant_for

    chosen = {}
    for kind in ("geometric", "decoupled", "lqr", "cooperative"):
        sc = tl.Scenario.preset(plant).replace({"controller.kind": kind,
                                                "solver.duration": 0.01})
        compiled = compile_scenario(sc, warn=False)
        chosen[kind] = plant_for(compiled.model, kind)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = tl.simulate(sc, progress=False)
        x = np.ascontiguousarray(res.state[0])  # the reduced state the law sees (24,)
        u_1, u_2, _, _ = law_of(kind)(compiled.model, x, compiled.xd[0], compiled.qd[0],
                                      np.zeros(8), False)
        np.testing.assert_array_equal(res.inputs[0], np.array([u_1, u_2]))
    assert len(set(chosen.values())) == 1
    assert chosen["geometric"] is (REDUCED if plant == "paper" else FULL)
    wrong = compile_scenario(tl.Scenario.preset(plant), warn=False).model  # the paper's law
    with pytest.raises(ValueError, match="law code"):
        plant_for(wrong, "lqr")


def test_the_reduced_run_compiles_no_elastic_or_attitude_code():
    """The paper's run binds the reduced plant only: its loop's globals name no full part."""
    reduced = loop.loop_for(REDUCED).py_func.__globals__
    assert reduced["plant_evaluate"] is plants.reduced_evaluate
    assert reduced["plant_advance"].py_func.__globals__["plant_slope"] is plants.reduced_slope


@pytest.mark.parametrize("n_1, n_2, problem, forces, T, err, expected", [
    (0.0, 5.0, EV_THRUST_SINGULAR, 0.0, 1.0, 0.0, (EV_CABLE_FORCE_SINGULAR, 1, 0.0)),
    (5.0, np.nan, 0, np.nan, 1.0, 0.0, (EV_CABLE_FORCE_SINGULAR, 2, np.nan)),
    (5.0, 5.0, EV_THRUST_SINGULAR, np.nan, 1.0, 0.0, (EV_THRUST_SINGULAR, 2, 0.25)),
    (5.0, 5.0, 0, np.nan, 1.0, 0.0, (EV_NON_FINITE, 1, np.nan)),
    (5.0, 5.0, 0, 0.0, np.inf, 0.0, (EV_NON_FINITE, 2, np.nan)),
    (5.0, 5.0, 0, 0.0, 1.0, np.nan, (EV_NON_FINITE, 3, np.nan)),
    (5.0, 5.0, 0, 0.0, 1.0, 0.0, (0, 0, 0.0)),
])
def test_fault_before_record_checks_in_order(n_1, n_2, problem, forces, T, err, expected):
    f = np.full((2, 3), forces)
    code, index, value = fault_before_record(n_1, n_2, problem, 2, 0.25, f, np.zeros((2, 3)), T,
                                             T, np.full(8, err), 1e-6, True)
    assert (code, index) == expected[:2]
    assert value == expected[2] or (np.isnan(value) and np.isnan(expected[2]))


def test_fault_after_record_divergence_wins_over_separation():
    err = np.array([0.0, 0.0, 7.0, 0.0, 9.0, 0.0, 0.0, 0.0])
    assert fault_after_record(err, 8.0, 1.0, 0.5) == (EV_DIVERGED, 4, 9.0)
    assert fault_after_record(err, 10.0, 1.0, 0.5) == (EV_TOO_CLOSE, 0, 0.5)
    assert fault_after_record(err, 10.0, 0.0, 0.5) == (0, 0, 0.0)  # 0: no separation guard


def test_running_metrics_update_under_the_mask_only():
    """The updates record_metrics makes (mask True) and the lanes kernel makes (its mask)."""
    assert running_error(True, 2.0, 1.0, 3.0, 10.0) == (2.0, 3.0, 12.0)
    assert running_error(True, 4.0, 1.0, 3.0, 10.0) == (4.0, 4.0, 14.0)
    assert running_error(False, 4.0, 1.0, 3.0, 10.0) == (1.0, 3.0, 10.0)
    final, e_max, e_sum = running_error(True, np.nan, 1.0, 3.0, 10.0)  # NaN never is a max
    assert np.isnan(final) and e_max == 3.0 and np.isnan(e_sum)
    err = np.array([0.1, 0.0, 0.0, 0.0, 0.7, 0.0, 0.0, 0.0])
    u_1, u_2 = np.array([3.0, 0.0, 4.0]), np.array([0.0, 0.0, 2.0])
    old = (8.0, 1.0, 4.0, 9.0, 0.5, 3, 2)  # T mins, thrust peaks, |z| max, last above (2)
    new = running_extremes(True, 7, err, 6.0, 2.0, u_1, u_2, *old, 0.02, 0.5)
    z = np.linalg.norm(err)
    assert new == (6.0, 1.0, 5.0, 9.0, z, 7, 7, 5.0, 2.0)
    assert running_extremes(False, 7, err, 6.0, 2.0, u_1, u_2, *old, 0.02, 0.5) == (
        *old, 5.0, 2.0)
    below = running_extremes(True, 7, 0.01 * err, 9.0, 2.0, u_1, u_2, *old, 0.02, 0.5)
    assert below[4:7] == (0.5, 3, 2)  # |z| under 2 % of the max so far, every norm under 0.5
    # arrays and tuples give the same numbers (the lanes kernel passes tuples)
    assert running_extremes(True, 7, tuple(err), 6.0, 2.0, tuple(u_1), tuple(u_2), *old, 0.02,
                            0.5) == new


@pytest.mark.parametrize("tension_only", [False, True])
def test_cable_state_counts_onsets_and_ends_under_the_mask(tension_only):
    """The one loop's slack / negative-tension events and the lanes kernel's counts."""
    slack, n_neg, first = False, 0, -1
    changes = []
    for k, T in enumerate([3.0, 0.0, -1.0, 2.0, -0.5, -0.5, 1.0]):
        slack, changed, n_neg, first = cable_state_update(True, T, tension_only, slack, n_neg,
                                                          first, k)
        changes.append(changed)
    # T = 0 is slack for a tension-only cable; for a taut cable only T < 0 is an onset
    if tension_only:
        assert changes == [False, True, False, True, True, False, True]
        assert (n_neg, first) == (2, 1)
    else:
        assert changes == [False, False, True, True, True, False, True]
        assert (n_neg, first) == (2, 2)
    assert cable_state_update(False, -1.0, tension_only, False, 0, -1, 5) == (False, False, 0,
                                                                            -1)


@njit(cache=True)
def _geometric_or_hover(model, x, xd, qd, err, with_errors):
    """The plumbing test's control law: without law data the geometric law through another
    entry point; with ``model.ctrl`` non-empty each quadrotor holds (m_Q + m_r/2) g straight up
    and every error norm reads 0 (one registered law: one compiled copy of the plant)."""
    if model.ctrl.size == 0:
        return geometric.geometric_control(model, x, xd, qd, err, with_errors)
    p = model.p_ctrl
    up = (p[0] + 0.5 * p[1]) * p[5]
    if with_errors:
        for i in range(8):
            err[i] = 0.0
    return (0.0, 0.0, up), (0.0, 0.0, up), 1.0, 1.0


def test_a_registered_control_law_runs_through_the_loop(monkeypatch):
    """A law registered in engine.controllers under a new name runs through the same loop
    (bound copies of the plant): the geometric law under another name gives the same bits; a
    hover law gives its own thrust at every sample. On the reduced plant: the full plant binds
    a law the same way (controllers.plant_for)."""
    import dataclasses

    from twinlift.engine import controllers
    from twinlift.engine.series import run_series

    monkeypatch.setitem(controllers.CONTROLLERS, "geometric-or-hover",
                        (_geometric_or_hover, None))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = tl.Scenario.preset("paper").replace({"solver.duration": 0.5})
        prep = compile_scenario(sc)
    reference = run_series(sc, prep, False)
    registered = dataclasses.replace(prep, controller="geometric-or-hover")
    same = run_series(sc, registered, False)
    for name in ("state", "inputs", "tensions", "error_array"):
        assert np.array_equal(getattr(same, name), getattr(reference, name)), name
    hover = run_series(sc, dataclasses.replace(
        registered, model=prep.model._replace(ctrl=np.ones(1))), False)
    p = sc.controller_params.to_array()
    assert np.all(hover.inputs[:, :, 2] == (p[0] + 0.5 * p[1]) * p[5])
    assert np.all(hover.inputs[:, :, :2] == 0.0) and not np.array_equal(hover.state,
                                                                         reference.state)
    assert controllers.plant_for(prep.model, "geometric-or-hover").name == \
        "reduced_geometric_or_hover"


# ------------------------------------------------------------------ reference counting stays on

ROOT = Path(__file__).resolve().parents[1]
_NRT_OPTION = re.compile(r"""["']_nrt["']\s*:|\b_nrt\s*=""")


def test_no_compiled_function_turns_reference_counting_off():
    """``_nrt=False`` on a loop makes Numba compile its non-inlined callees without NRT too and
    cache them under the key of their NRT versions; NRT code that later links such a cached
    copy corrupts the heap (``docs/architecture.md``; the slow test below reproduces it)."""
    offenders = []
    for path in sorted((ROOT / "src" / "twinlift").rglob("*.py")):
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            code = line.split("#", 1)[0]
            if _NRT_OPTION.search(code):
                offenders.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert offenders == []


@pytest.mark.slow
def test_controller_after_simulate_in_fresh_processes_keeps_the_heap(tmp_path):
    """The sequence that crashed with ``_nrt=False`` loops: a fresh Numba cache, ``simulate``
    of the paper and of paper-full in one process, then ``Controller.step`` in two more (the
    second loads everything from the cache)."""
    run = ("import warnings, twinlift as tl; warnings.simplefilter('ignore');"
           "[tl.simulate(tl.Scenario.preset(n).replace({'solver.duration': 0.05}),"
           " progress=False) for n in ('paper', 'paper-full')]")
    step = ("import warnings, numpy as np, twinlift as tl; warnings.simplefilter('ignore');"
            "sc = tl.Scenario.preset('paper'); c = tl.Controller.from_scenario(sc);"
            "x = tl.Plant.from_scenario(sc).initial_state();"
            "[(c.step(k * 0.002, x), [np.zeros(i) for i in range(1, 200)]) for k in range(5)];"
            "print('ok')")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    for code in (run, step, step):
        proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                              text=True, timeout=1800)
        assert proc.returncode == 0, proc.stderr[-2000:]
