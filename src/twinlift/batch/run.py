"""Running a batch: :func:`simulate_batch` and the kernel call under it (:func:`run_arrays`)."""

from __future__ import annotations

import contextlib
from collections.abc import Sequence

import numba
import numpy as np

from twinlift.batch.inputs import BatchArrays, BatchProblem, arrays_from_samples, direct_arrays
from twinlift.batch.table import collect_traces, metrics_table
from twinlift.engine import notice
from twinlift.engine.compile import (
    initial_full_state,
    project_initial_state,
)
from twinlift.engine.controllers import plant_for, uses_reduced_plant
from twinlift.engine.driver import progress_bar
from twinlift.engine.lanes import (
    lanes_kernel_parallel,
    lanes_kernel_serial,
)
from twinlift.engine.loop import rows_call
from twinlift.engine.plants import REDUCED

# metric slots of the (N, METRIC_SIZE) and (N, IMETRIC_SIZE) outputs (engine/record.py)
from twinlift.engine.record import (
    IMETRIC_SIZE,
    METRIC_SIZE,
)
from twinlift.engine.series import announce_loop, plant_name
from twinlift.engine.structs import Signals
from twinlift.errors import ScenarioError
from twinlift.feasibility import warn_if_infeasible
from twinlift.layout import (
    ERROR_SIZE,
    FF_EXACT,
    INT_EULER,
    LAW_GEOMETRIC,
    P_M_Q,
    STATE_SIZE,
    V_ON,
)
from twinlift.stability import check_step


@contextlib.contextmanager
def numba_threads(threads: int | None):
    """Temporarily use ``threads`` Numba threads (None: leave as is)."""
    if threads is None:
        yield
        return
    threads = int(threads)
    if not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:
        raise ScenarioError(f"threads = {threads}: allowed 1 .. {numba.config.NUMBA_NUM_THREADS} "
                            f"(NUMBA_NUM_THREADS)", field="threads")
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        yield
    finally:
        numba.set_num_threads(previous)


def batch_model(problem: BatchProblem, arrays: BatchArrays | None = None):
    """The shared ``Model`` of a batch: the scenario's, on the vehicle path when a row of
    ``arrays`` has a vehicle or sensors (each row then brings its own ``Model.vehicle``)."""
    model = problem.compiled.model
    if arrays is not None and len(arrays) and arrays.vehicle[0, V_ON] != model.vehicle[V_ON]:
        model = model._replace(vehicle=arrays.vehicle[0])
    return model


def lanes_apply(problem: BatchProblem, arrays: BatchArrays | None = None) -> bool:
    """Whether the structure-of-arrays fast path runs this problem (the reduced plant with
    explicit Euler, exact feed-forward, no per-sample random disturbance channel and, in
    ``arrays``, no row with a vehicle); else the scenario-per-thread one."""
    model = batch_model(problem, arrays)
    # the lanes kernel flies the paper's law only (its lane versions are of geometric_control)
    reduced = (plant_for(model, problem.compiled.controller) is REDUCED
               and problem.compiled.controller == "geometric" and model.law == LAW_GEOMETRIC)
    return (reduced and model.vehicle[V_ON] == 0.0 and problem.method == INT_EULER
            and problem.ff_mode == FF_EXACT and not problem.random_channel.any())


def lanes_expected(scenario) -> bool:
    """:func:`lanes_apply` read from the scenario alone, before it is compiled (the nominal
    rows; a sweep's per-sample vehicles or random channels can still send a batch to the
    loop's rows)."""
    return (plant_name(scenario) == "reduced" and scenario.solver.integrator == "euler"
            and scenario.controller.kind == "geometric"
            and scenario.controller.feedforward == "exact")


def _outputs(problem: BatchProblem, n: int, trace_rows: list[int], trace_every: int):
    """The kernel's output arrays for ``n`` rows: metrics, imetrics, trace slots, traces."""
    metrics = np.empty((n, METRIC_SIZE))
    imetrics = np.zeros((n, IMETRIC_SIZE), dtype=np.int64)
    trace_slot = np.full(n, -1, dtype=np.int64)
    n_rec = problem.n_steps // trace_every + 1 if trace_rows else 1
    k = max(1, len(trace_rows))
    traces = (np.full((k, n_rec, STATE_SIZE), np.nan), np.full((k, n_rec, ERROR_SIZE), np.nan),
              np.full((k, n_rec, 2), np.nan), np.full((k, n_rec, 2), np.nan))
    for slot, row in enumerate(trace_rows):
        trace_slot[row] = slot
    return metrics, imetrics, trace_slot, traces


def _kernel_call(problem: BatchProblem, arrays: BatchArrays, lanes: bool, parallel: bool,
                 outputs: tuple, trace_every: int):
    """``(kernel, args)``: the compiled kernel that runs ``arrays`` and its arguments."""
    metrics, imetrics, trace_slot, traces = outputs
    if lanes:
        kernel = lanes_kernel_parallel if parallel else lanes_kernel_serial
        return kernel, (arrays.x0, arrays.p_ctrl, arrays.p_plant, arrays.gains, problem.n_steps,
                        problem.dt, problem.xd, problem.qd, problem.shared_dist, problem.ff_mode,
                        problem.min_cable_force, problem.divergence_limit,
                        problem.min_separation, problem.settle_fraction, problem.tolerance,
                        problem.criteria, metrics, imetrics)
    model0 = batch_model(problem, arrays)
    plant = plant_for(model0, problem.compiled.controller)
    sig0 = Signals(problem.xd, problem.qd, problem.shared_dist, problem.ref_stride,
                   problem.random_channel, problem.hold, problem.nominal_bound,
                   problem.channel_seed, np.int64(0))
    return rows_call(plant, model0, problem.compiled.options, sig0,
                     plant_initial_states(problem, arrays), arrays.p_plant, arrays.p_ctrl,
                     arrays.gains, cable_rows(problem, arrays), arrays.vehicle,
                     arrays.sample_seed, np.ascontiguousarray(arrays.bound, dtype=float),
                     problem.settle_fraction, problem.tolerance, problem.criteria, trace_slot,
                     int(trace_every),
                     traces, metrics, imetrics, parallel=parallel)


def prepare_kernel(problem: BatchProblem, arrays: BatchArrays, *, parallel: bool = True,
                   progress: bool | None = None) -> float:
    """Compile (or load from the cache) the kernel :func:`run_arrays` runs ``arrays`` with,
    without running it, saying so when it compiles (:mod:`twinlift.engine.notice`); returns
    the seconds spent compiling. A rate computed after it counts no compile."""
    if not len(arrays):
        return 0.0
    one = arrays.rows(0, 1)
    lanes = lanes_apply(problem, one)
    kernel, args = _kernel_call(problem, one, lanes, parallel, _outputs(problem, 1, [], 1), 1)
    plant = plant_for(batch_model(problem, one), problem.compiled.controller)
    name = "the batch kernel" if lanes else f"the batch kernels of the {plant.name} plant"
    return notice.prepare([(kernel, args)], progress, name, notice.ESTIMATES["batch"])


def run_arrays(problem: BatchProblem, arrays: BatchArrays, *, parallel: bool = True,
               trace_rows: Sequence[int] = (), trace_every: int = 1, lanes: bool | None = None):
    """Run the kernel on ``arrays``; returns ``(metrics (N, 33), imetrics (N, 6), traces)``.

    ``lanes``: force (True) or forbid (False) the structure-of-arrays Euler kernel; by default
    it runs whenever :func:`lanes_apply`. Both give the same bits.
    """
    trace_rows = [int(r) for r in trace_rows]
    outputs = _outputs(problem, len(arrays), trace_rows, trace_every)
    metrics, imetrics, _, traces = outputs
    if lanes is None:
        lanes = lanes_apply(problem, arrays)
    elif lanes and not lanes_apply(problem, arrays):
        raise ScenarioError("the lane kernel runs the reduced plant with explicit Euler, without "
                            "per-sample random disturbances or vehicles only", field="lanes")
    kernel, args = _kernel_call(problem, arrays, lanes, parallel, outputs, trace_every)
    kernel(*args)
    if lanes:
        if not trace_rows:
            return metrics, imetrics, None
        # traced rows again through the AoS kernel (the same metrics, bit for bit)
        rows = np.array(trace_rows, dtype=np.int64)
        m, im, traces = run_arrays(problem, arrays.take(rows), parallel=parallel,
                                   trace_rows=range(len(rows)), trace_every=trace_every,
                                   lanes=False)
        metrics[rows] = m
        imetrics[rows] = im
        return metrics, imetrics, traces
    return metrics, imetrics, (traces if trace_rows else None)


def plant_initial_states(problem: BatchProblem, arrays: BatchArrays) -> np.ndarray:
    """(N, 24) or (N, 48): each row's initial state of the plant that runs the batch, as
    :func:`twinlift.simulate` would start that row's scenario."""
    if uses_reduced_plant(batch_model(problem, arrays)):
        return arrays.x0
    sc, prep = problem.scenario, problem.compiled
    return np.ascontiguousarray([
        initial_full_state(sc, prep, x0=arrays.x0[i], params=arrays.p_plant[i],
                           p_ctrl=arrays.p_ctrl[i], gains=arrays.gains[i])
        for i in range(len(arrays))]).reshape(len(arrays), -1)


def cable_rows(problem: BatchProblem, arrays: BatchArrays) -> np.ndarray:
    """(N, 2): each row's cable stiffness (N/m) and damping (N s/m); they follow m_Q when the
    scenario gives the cable by its time scale (``cable.eps``)."""
    cable = problem.scenario.cable
    m_Q = arrays.p_plant[:, P_M_Q]
    values = {float(m): cable.stiffness_and_damping(float(m)) for m in np.unique(m_Q)}
    return np.ascontiguousarray([values[float(m)] for m in m_Q], dtype=float).reshape(-1, 2)


def simulate_batch(scenario, samples=None, *, seed: int | None = None, spec=None,
                   initial_states: np.ndarray | None = None, params: np.ndarray | None = None,
                   controller_params: np.ndarray | None = None, gains: np.ndarray | None = None,
                   threads: int | None = None, traces: Sequence[int] | None = None,
                   trace_every: int = 10, settle_fraction: float | None = None,
                   tolerance: float | None = None, window: float | None = None,
                   progress: bool | None = None, block: int = 1024):
    """Simulate many variants of a scenario in one compiled, parallel kernel; metrics only.

    Parameters
    ----------
    scenario : Scenario
        Any model (reduced, elastic, tension-only, attitude layer, vehicle), a fixed-step
        integrator. Shared by all samples: reference, integrator, step, horizon, controller
        options, deterministic disturbances.
    samples : int or pandas.DataFrame, optional
        A number of samples to draw from ``spec`` (default: the scenario's ``[sweep]`` table)
        with ``seed``, or a table of samples (columns of :mod:`twinlift.sampling`), e.g. the one
        a sweep stored. Omitted: the arrays below, or the scenario itself once.
    seed : int, optional
        Seed of the design (default: the spec's).
    spec : SweepSpec, optional
        Overrides the scenario's ``[sweep]`` table.
    initial_states, params, controller_params, gains : arrays, optional
        Direct per-sample inputs instead of a table: (N, 24) initial states (projected like
        :func:`twinlift.simulate` does), (N, 6) plant parameters, (N, 6) controller parameters
        (default: the nominal ones — a mismatch study when ``params`` differ), (N, 8) gains,
        in the layouts of :mod:`twinlift.layout`. A (24,), (6,) or (8,) array is shared.
    threads : int, optional
        Numba threads for this call (default: all).
    traces : sequence of int, optional
        Sample rows (positions) to keep decimated time series for; then returns
        ``(table, BatchTraces)``.
    trace_every : int
        Keep every ``trace_every``-th time sample in the traces.
    settle_fraction, tolerance, window : float, optional
        The settling fraction, the convergence tolerance and window of ``converged`` and of the
        verdict's tracking criterion (defaults: the spec's, else 0.02 and the scenario's
        ``[success]`` tolerance and window, 0.05 and 1.0 s by default).
    progress : bool, optional
        A tqdm progress bar over blocks of scenarios (default: when there are several blocks).
    block : int
        Scenarios per kernel call (progress and Ctrl-C granularity; results do not depend on it).

    Returns
    -------
    pandas.DataFrame
        One row per sample (index ``sample``): the sample's columns, then
        :data:`METRIC_COLUMNS` (definitions in the module docstring). With ``traces``, the tuple
        ``(table, BatchTraces)``.
    """
    # a cold loop says so now, before the smaller compiles on its way (the batch's rows call the
    # same loop as a single run; the paper's Euler set-up takes the lanes kernel instead, which
    # prepare_kernel announces)
    if not lanes_expected(scenario):
        announce_loop(scenario, progress)
    try:
        return _simulate_batch(scenario, samples, seed, spec, initial_states, params,
                               controller_params, gains, threads, traces, trace_every,
                               settle_fraction, tolerance, window, progress, block)
    finally:
        notice.end()


def _simulate_batch(scenario, samples, seed, spec, initial_states, params, controller_params,
                    gains, threads, traces, trace_every, settle_fraction, tolerance, window,
                    progress, block):
    """:func:`simulate_batch` inside its compile announcement (the same arguments)."""
    import pandas as pd

    from twinlift.sampling import SweepSpec, draw_samples

    spec_given = spec is not None or getattr(scenario, "sweep", None) is not None
    if spec is None:
        spec = getattr(scenario, "sweep", None) or SweepSpec()
    problem = BatchProblem.from_scenario(
        scenario,
        settle_fraction=spec.settle_fraction if settle_fraction is None else settle_fraction,
        # without a [sweep] table (or spec) of its own, the scenario's [success] decides
        tolerance=(spec.tolerance if spec_given else None) if tolerance is None else tolerance,
        window=(spec.window if spec_given else None) if window is None else window,
        per_sample_disturbance=spec.disturbance.seeds == "per-sample")
    direct = any(a is not None for a in (initial_states, params, controller_params, gains))
    if direct and samples is not None:
        raise ScenarioError("give either samples or the arrays initial_states/params/"
                            "controller_params/gains, not both", field="samples")
    if direct:
        arrays = direct_arrays(problem, initial_states, params, controller_params, gains)
        table = pd.DataFrame(index=pd.RangeIndex(len(arrays), name="sample"))
    else:
        if samples is None:  # the spec's number, or the scenario itself once
            samples = spec.samples if spec_given else 1
        if isinstance(samples, int | np.integer):
            table = draw_samples(spec, int(samples), seed, scenario=scenario)
        elif isinstance(samples, pd.DataFrame):
            table = samples
        else:
            raise ScenarioError(f"samples: expected a number or a pandas DataFrame, got "
                                f"{type(samples).__name__}", field="samples")
        if problem.random_channel.any() and "disturbance.seed" not in table:
            problem = BatchProblem.from_scenario(
                scenario, settle_fraction=problem.settle_fraction, tolerance=problem.tolerance,
                window=problem.window, per_sample_disturbance=False)
        arrays = arrays_from_samples(problem, table)
    _warn_if_projected(problem)
    check_step(scenario)  # the nominal closed loop's step-size estimate, as simulate() warns
    warn_if_infeasible(scenario)  # the nominal vehicle's hover, as simulate() warns
    n = len(arrays)
    trace_rows = [] if traces is None else [int(r) for r in traces]
    for r in trace_rows:
        if not 0 <= r < n:
            raise ScenarioError(f"traces: row {r} out of range 0 .. {n - 1}", field="traces")
    if int(trace_every) < 1:
        raise ScenarioError(f"trace_every = {trace_every}: must be >= 1", field="trace_every")
    metrics = np.empty((n, METRIC_SIZE))
    imetrics = np.empty((n, IMETRIC_SIZE), dtype=np.int64)
    trace_blocks = []
    prepare_kernel(problem, arrays, progress=progress)  # says so when it compiles
    bar = None
    if progress or (progress is None and n > block):
        bar = progress_bar(progress, total=n, unit="scenario",
                           desc=getattr(scenario, "name", "batch"), leave=False)
    try:
        with numba_threads(threads):
            for start in range(0, n, block):
                stop = min(n, start + block)
                rows = [r - start for r in trace_rows if start <= r < stop]
                m, im, tr = run_arrays(problem, arrays.rows(start, stop), trace_rows=rows,
                                       trace_every=int(trace_every))
                metrics[start:stop] = m
                imetrics[start:stop] = im
                if tr is not None:
                    trace_blocks.append(([start + r for r in rows], tr))
                if bar is not None:
                    bar.update(stop - start)
    finally:
        if bar is not None:
            bar.close()
    result = table.join(metrics_table(problem, metrics, imetrics, index=table.index)) \
        if len(table.columns) else metrics_table(problem, metrics, imetrics, index=table.index)
    if traces is None:
        return result
    return result, collect_traces(problem, trace_rows, trace_blocks, int(trace_every))


def _warn_if_projected(problem: BatchProblem) -> None:
    # stacklevel 4: the warning names the caller of simulate_batch, not this module
    project_initial_state(problem.x0, warn=True, stacklevel=4)  # once per call
