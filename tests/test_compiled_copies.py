"""One compiled copy per plant, and one signature per compiled loop and row kernel.

The control law (``Model.law``) and the recorder (the recording's mode) are data of a call, not
compiled copies (``docs/architecture.md``, "How many compiled loops exist"). This test drives
every runner over every plant and law, then reads what Numba compiled in this process and what
its on-disk cache index holds: a second signature of any loop or row kernel (a signed against an
unsigned row index, a read-only array, a literal bool) would compile that kernel again.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import twinlift as tl
from twinlift.engine import specialise

PRESET_PLANTS = {"paper": "reduced", "paper-full": "full"}
SWEEP = {"samples": 2, "params": {"m_r": {"distribution": "uniform", "low": -0.1, "high": 0.1,
                                          "relative": True}}}
VEHICLE = {"vehicle.thrust_max": 40.0, "vehicle.control_rate": 250.0}


def _quiet(function, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return function(*args, **kwargs)


@pytest.fixture(scope="module")
def exercised():
    """Every runner on the three plants with every built-in law."""
    import gymnasium

    import twinlift.gym  # noqa: F401  (registers the environment)

    short = {"solver.duration": 0.02}
    for preset in PRESET_PLANTS:
        for kind in ("geometric", "decoupled", "lqr", "cooperative"):
            sc = tl.Scenario.preset(preset).replace({**short, "controller.kind": kind})
            _quiet(tl.simulate, sc, progress=False)
            _quiet(tl.simulate_batch, sc.replace({"sweep": SWEEP}), progress=False)
        controller = _quiet(tl.Controller.from_scenario, tl.Scenario.preset(preset))
        plant = _quiet(tl.Plant.from_scenario, tl.Scenario.preset(preset))
        x = plant.initial_state()
        controller.step(0.0, x)
        controller.step(0.002, x)
        controller.evaluate(0.003, x)
        two = tl.Controller.from_scenario(tl.Scenario.preset(preset))
        two.step(0.0, np.stack([x.to_array(), x.to_array()]))
    vehicle = tl.Scenario.preset("paper").replace({**short, **VEHICLE})
    _quiet(tl.simulate, vehicle, progress=False)
    _quiet(tl.simulate, vehicle.replace({"controller.kind": "lqr"}), progress=False)
    # the reduced plant's AoS rows (rk4: not the lanes kernel), parallel and serial
    from twinlift.batch.inputs import BatchProblem, direct_arrays
    from twinlift.batch.run import run_arrays

    rk4 = tl.Scenario.preset("paper").replace({**short, "solver.integrator": "rk4"})
    problem = _quiet(BatchProblem.from_scenario, rk4)
    arrays = direct_arrays(problem, np.tile(problem.x0, (3, 1)), None, None, None)
    run_arrays(problem, arrays, parallel=False)
    run_arrays(problem, arrays, parallel=True)
    _quiet(tl.simulate, rk4.replace({"solver.integrator": "radau"}), progress=False)
    envs = gymnasium.make_vec("twinlift/TwinLift-v0", num_envs=3)
    envs.reset(seed=0)
    for _ in range(2):
        envs.step(np.zeros(envs.action_space.shape, dtype=envs.action_space.dtype))
    envs.close()
    return True


def _differences(dispatcher) -> list:
    """The argument types in which the signatures of ``dispatcher`` differ."""
    signatures = list(dispatcher.overloads)
    return [str(types) for types in zip(*signatures, strict=True)
            if len(set(types)) > 1]


def _index_entries(dispatcher) -> list:
    cache = getattr(dispatcher, "_cache", None)
    load = getattr(getattr(cache, "_cache_file", None), "_load_index", None)
    return list(load()) if load is not None else []


def test_one_compiled_loop_per_plant(exercised):
    """Every built-in law and both recorders ran on each plant: three loops, none per law or
    recorder (a law registered under a new name, as tests/test_engine.py does, adds its own)."""
    from twinlift.layout import CONTROLLER_KINDS

    plants = {"reduced", "reduced_vehicle", "full"}
    loops = {suffix for source, suffix in specialise._COPIES if source.__name__ == "_run_loop"}
    assert plants <= loops
    per_law = {f"{plant}_{kind}" for plant in plants for kind in (*CONTROLLER_KINDS, "baseline")}
    per_recorder = {f"{plant}__record_{r}" for plant in plants for r in ("series", "metrics")}
    assert not loops & (per_law | per_recorder)


def test_one_signature_per_compiled_loop_and_row_kernel(exercised):
    from twinlift.controller import _control_rows
    from twinlift.engine.lanes import lanes_kernel_parallel, lanes_kernel_serial
    from twinlift.gym import _kernel as gym_kernel

    kernels = {c.py_func.__qualname__: c for c in specialise._COPIES.values()}
    kernels.update({"_control_rows": _control_rows,
                    "lanes_kernel_parallel": lanes_kernel_parallel,
                    "lanes_kernel_serial": lanes_kernel_serial,
                    "gym._step_row": gym_kernel._step_row,
                    "gym.step_rows": gym_kernel.step_rows,
                    "gym.step_rows_serial": gym_kernel.step_rows_serial})
    called = {name: k for name, k in kernels.items() if k.overloads}
    assert {"_run_loop__reduced", "_run_loop__full", "_run_loop__reduced_vehicle",
            "_rows_parallel__full", "_rows_serial__reduced", "_control_rows"} <= set(called)
    in_process = {name: _differences(k) for name, k in called.items() if len(k.overloads) != 1}
    assert in_process == {}, "kernels compiled for more than one signature in this process"
    on_disk = {name: len(_index_entries(k)) for name, k in called.items()
               if len(_index_entries(k)) > 1}
    assert on_disk == {}, "cache indices holding more than one signature"


@pytest.mark.parametrize("changes", [{}, {"solver.integrator": "rk4"}, {"controller.kind": "lqr"},
                                     {"controller.feedforward": "none"},
                                     {"vehicle.thrust_max": 40.0}, {"model": "elastic"}])
def test_the_batch_knows_its_kernel_before_it_compiles(changes):
    """``lanes_expected`` (from the scenario, for the early compile notice) agrees with
    ``lanes_apply`` (from the compiled problem) on the nominal rows."""
    from twinlift.batch.inputs import BatchProblem
    from twinlift.batch.run import lanes_apply, lanes_expected

    sc = tl.Scenario.preset("paper").replace({"solver.duration": 0.1, **changes})
    assert lanes_expected(sc) == lanes_apply(_quiet(BatchProblem.from_scenario, sc))


@pytest.mark.parametrize("changes", [{}, {"vehicle.thrust_max": 40.0}, {"model": "elastic"},
                                     {"attitude.enabled": True, "solver.integrator": "rk4"},
                                     {"solver.integrator": "radau"}])
def test_the_scenario_names_the_plant_its_compiled_model_runs(changes):
    """The early compile notice picks the plant from the scenario; the run from its model."""
    from twinlift.engine.compile import compile_scenario
    from twinlift.engine.controllers import plant_for
    from twinlift.engine.series import plant_of_scenario

    sc = tl.Scenario.preset("paper").replace({"solver.duration": 0.1, **changes})
    prep = compile_scenario(sc, warn=False)
    assert plant_of_scenario(sc) is plant_for(prep.model, full=sc.solver.adaptive)
