"""A single run through the one loop with the series recorder: compiled inputs -> Result.

:func:`run_series` chooses the plant (reduced without the attitude layer, else full), allocates
the series the plant has, drives :func:`twinlift.engine.loop.run_loop` in chunks (progress bar,
Ctrl-C keeps the samples) and wraps the arrays in a :class:`twinlift.Result`. The adaptive path
(:mod:`twinlift.stiff`) calls it with ``given`` states: the loop then replays them through the
same evaluate, guards and recorder instead of stepping.
"""

from __future__ import annotations

import numpy as np

from twinlift.engine import driver, notice
from twinlift.engine.compile import Compiled, initial_full_state
from twinlift.engine.controllers import base_plant, plant_for, uses_reduced_plant
from twinlift.engine.heap import keep_freed_memory
from twinlift.engine.loop import loop_for, run_loop
from twinlift.engine.plants import delay_ring, make_workspace
from twinlift.engine.record import C_N_EVENTS, new_carry, series_recording
from twinlift.events import STATUS_NAMES, decode_events, new_event_arrays
from twinlift.layout import ERROR_SIZE, INT_REPLAY, MODEL_ELASTIC, STATE_SIZE, V_ON, V_ROTOR_ON
from twinlift.result import Result


def plant_of_scenario(sc):
    """The plant a run of ``sc`` takes (:func:`twinlift.engine.controllers.base_plant`), read
    from the scenario alone, before it is compiled (the adaptive path replays on the full
    plant)."""
    reduced = sc.model == "reduced" and not sc.attitude.enabled and not sc.solver.adaptive
    return base_plant(reduced, sc.vehicle.active or sc.sensors.active or sc.estimator.active)


def plant_name(sc) -> str:
    """``reduced``, ``reduced_vehicle`` or ``full``: the name of :func:`plant_of_scenario`."""
    return plant_of_scenario(sc).name


def announce_loop(sc, progress) -> bool:
    """Before anything of a run of ``sc`` compiles: say so if its loop is not in the cache
    (``notice.begin_early``; :func:`run_series` ends the announcement); True if it did."""
    plant = plant_of_scenario(sc)
    return notice.begin_early(loop_for(plant), f"the simulation kernels of the {plant.name} "
                              "plant", notice.ESTIMATES[plant.name], progress is not False)


def plant_of(prep: Compiled):
    """The plant that runs a compiled scenario (its model and control law)."""
    return plant_for(prep.model, prep.controller)


def initial_plant_state(sc, prep: Compiled) -> np.ndarray:
    """The initial state of the plant that runs ``sc``: (24,) or (48,)."""
    if uses_reduced_plant(prep.model):
        return prep.x0.copy()
    return initial_full_state(sc, prep)


def series_arrays(model, n: int) -> tuple:
    """The recorder's output arrays for ``n`` samples (zero rows for what the plant lacks)."""
    elastic = n if model.plant == MODEL_ELASTIC else 0
    attitude = n if model.attitude_on else 0
    vehicle = n if has_vehicle(model) else 0
    applied = max(attitude, vehicle)
    rotors = n if has_rotors(model) else 0
    return (np.empty((n, STATE_SIZE)), np.empty((elastic, STATE_SIZE)), np.empty((n, 2, 3)),
            np.empty((applied, 2, 3)), np.empty((n, 2)), np.empty((n, ERROR_SIZE)),
            np.empty((elastic, 2, 2)), np.empty((attitude, 2, 3, 3)), np.empty((attitude, 2, 3)),
            np.empty((attitude, 2, 2)), np.empty((vehicle, 2)), np.empty((rotors, 2, 4)),
            np.empty((attitude, 2, 3)))


def has_vehicle(model) -> bool:
    """Whether ``model`` runs a vehicle (``[vehicle]`` differs from the ideal one)."""
    return bool(model.vehicle[V_ON] != 0.0)


def has_rotors(model) -> bool:
    """Whether ``model`` allocates its commands to rotors (``[vehicle.rotors]``)."""
    return bool(model.vehicle[V_ROTOR_ON] != 0.0)


def run_series(sc, prep: Compiled, progress: bool | None, *,
               given: np.ndarray | None = None) -> Result:
    """Run ``sc`` (compiled as ``prep``) and return its Result; ``given`` (n, 48): replay those
    states (one per sample) instead of integrating."""
    keep_freed_memory()  # the next run reuses this one's pages (engine/heap.py)
    model, opts, sig = prep.model, prep.options, prep.signals
    plant = plant_of(prep)
    if given is None:
        X = initial_plant_state(sc, prep)
        n = opts.n_steps + 1
        ws = make_workspace(X.size, np.zeros((0, X.size)), delay_ring(model))
    else:
        plant = plant_for(model, prep.controller, full=True)
        given = np.ascontiguousarray(given, dtype=float)
        n = given.shape[0]
        X = given[0].copy() if n else np.zeros(given.shape[1])
        opts = opts._replace(method=INT_REPLAY, n_steps=max(n - 1, 0))
        ws = make_workspace(X.size, given)
    out = series_arrays(model, n)
    recording = series_recording(out)
    carry = new_carry()
    events = new_event_arrays()

    kernel = loop_for(plant)
    # compile (or load) before the run: a cold compile says so, and takes no part in the
    # progress bar's estimate
    notice.prepare([(kernel, (model, opts, sig, X, 0, 0, ws, recording, carry, events))],
                   progress, f"the simulation kernels of the {plant.name} plant",
                   notice.ESTIMATES.get(plant.name, notice.ESTIMATES["full"]))

    def run_chunk(k_start, k_stop):
        return run_loop(plant, model, opts, sig, X, k_start, k_stop, ws, recording, carry,
                        events)

    n_samples, status_code = driver.run_in_chunks(run_chunk, n, progress, sc.name) if n else \
        (0, 0)
    return series_result(sc, prep, out, n_samples, STATUS_NAMES[status_code], carry, events)


def series_result(sc, prep: Compiled, out: tuple, n_samples: int, status: str,
                  carry: np.ndarray, events: tuple) -> Result:
    """The :class:`twinlift.Result` of the first ``n_samples`` rows of the recorder's series
    ``out`` (:func:`series_arrays`), with the events of ``carry``/``events`` and ``status``
    (``"completed"``, ``"stopped"``, ``"interrupted"``); any engine that fills the series
    (the native loop, ``twinlift.mujoco``) returns its run through it."""
    model = prep.model
    n_events = int(carry[C_N_EVENTS])
    decoded = decode_events(*events, n_events, prep.options.dt)
    (states, plant_states, inputs, applied, tensions, errors, cables, attitudes, body_rates,
     attitude_errors, limits, rotor_speeds, moments) = out
    elastic = model.plant == MODEL_ELASTIC
    attitude = model.attitude_on
    vehicle = has_vehicle(model)
    return Result(
        scenario=sc,
        t=prep.t[:n_samples],
        state=states[:n_samples],
        inputs=inputs[:n_samples],
        tensions=tensions[:n_samples],
        error_array=errors[:n_samples],
        reference_array=prep.reference_at_samples(n_samples),
        events=decoded,
        status=status,
        events_dropped=n_events - len(decoded),
        plant_state=plant_states[:n_samples] if elastic else None,
        applied_forces=applied[:n_samples] if attitude or vehicle else None,
        cables=cables[:n_samples] if elastic else None,
        attitudes=attitudes[:n_samples] if attitude else None,
        body_rates=body_rates[:n_samples] if attitude else None,
        attitude_errors=attitude_errors[:n_samples] if attitude else None,
        limits=limits[:n_samples] if vehicle else None,
        rotor_speeds=rotor_speeds[:n_samples] if has_rotors(model) else None,
        applied_moments=moments[:n_samples] if attitude else None,
    )
