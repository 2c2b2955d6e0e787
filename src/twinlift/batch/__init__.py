"""Many scenarios at once: the one loop, parallel over scenarios, metrics only.

:func:`simulate_batch` runs N variants of one scenario — differing in the plant's physical
parameters (the controller may keep the nominal ones: a mismatch study), the controller's
parameters, the gains, the initial state and the random-disturbance realisation — that share the
model (reduced, elastic, tension-only, with or without the attitude layer), the reference
(sampled once), the integrator, the step and the horizon. Each scenario runs the loop of
:func:`twinlift.simulate` (``twinlift.engine.loop``) with the metrics recorder instead of the
series recorder, so the metrics of a sample are **bit-identical** to those of ``simulate`` on
that sample alone (tested for every model), on any number of threads and workers: every
scenario is computed by one thread from its own inputs, and nothing is summed across scenarios.

Instead of time series the kernel keeps, per scenario, running metrics (memory independent of the
number of steps): the final, maximum and time-averaged error norms, the settling time, the minimum
tensions, the peak thrusts, the first fatal event, the number of negative-tension onsets, and the
time after which every error norm stays within a tolerance — from which ``converged`` follows.
Decimated traces can be kept for a chosen few scenarios.

Kernels
-------
The reduced plant with explicit Euler, the exact feed-forward and no per-sample random
disturbance (the paper's setting, and every sweep of it) runs the structure-of-arrays kernel
(``twinlift.engine.lanes``): blocks of :data:`LANES` scenarios stepped together, the same Python
functions recompiled for tuples. Everything else runs the one loop, one scenario per thread
(``twinlift.engine.loop.run_rows``). Both give the same bits (tested);
``run_arrays(..., lanes=False)`` forces the second.

Disturbances
------------
Deterministic channels (``constant``, ``sinusoidal``) are sampled once on the grid and shared. A
``random`` channel is piecewise constant over intervals of ``hold`` seconds. With per-sample seeds
its value on interval ``m`` is computed inside the kernel from a counter-based hash,
``key = counter_key(sample_seed, channel_seed, channel, m)``: three uniforms ``c_i = 2 U_i − 1``
are drawn from the stream of that key until ``|c| ≤ 1`` (uniform in the unit ball; no
transcendental functions, so the bits are the same on every machine), and the value is
``bound · c``. Nothing of size ``n_steps × N`` is stored, and the value depends only on
(seed, channel, interval): not on the chunking, the thread or the worker.
:func:`random_disturbance_samples` gives the same values as an array, and it is the realisation
:func:`twinlift.simulate` draws for a scenario with that ``disturbance.seed``, so a sample's
worst-case TOML (which carries its seed) replays it exactly. With ``seeds = "shared"`` (or
without a ``disturbance.seed`` column) the scenario's own realisation is used for every sample.

Metric definitions (columns)
----------------------------
``final.<e>``, ``max.<e>``, ``mean.<e>``
    error norm at the last recorded sample, its maximum, and its mean over the recorded samples
    (a sequential sum divided by their number; ``<e>`` is one of ``e_x ... e_w2``);
``settling_time``
    :func:`settling_time`: the first time after which ``|z| ≤ f · max|z|`` holds for good, with
    ``z`` the 8-vector of error norms (NaN if never; the definition of
    :meth:`twinlift.Result.settling_time`);
``tolerance_time``
    the first time after which every error norm stays ≤ ``tolerance`` (NaN if never);
``converged``
    the run completed (no fatal event) **and** ``tolerance_time ≤ T − window``: every error norm
    stayed within ``tolerance`` during the final ``window`` seconds;
``tension_min.T1/T2``, ``u_peak.u1/u2``
    minimum tension and peak thrust norm (N) over the recorded samples;
``status``, ``fatal_event``, ``fatal_time``, ``fatal_index``, ``fatal_value``
    ``completed``/``stopped`` and the event that stopped the run (kind names of
    :mod:`twinlift.events`);
``n_tension_negative``, ``first_tension_negative_time``
    number of onsets of a negative predicted tension (taut-cable model invalid) and the first one;
``n_samples``
    recorded time samples (``n_steps + 1`` for a completed run).
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np

from twinlift.disturbances import (
    random_disturbance_samples,  # noqa: F401  (re-exported for tests and users)
)
from twinlift.engine.compile import (
    Compiled,
    compile_scenario,
    initial_full_state,
    project_initial_state,
)
from twinlift.engine.controllers import uses_reduced_plant
from twinlift.engine.lanes import (  # noqa: F401  (LANES, lane_version: re-exported)
    LANES,
    lane_version,
    lanes_kernel_parallel,
    lanes_kernel_serial,
)
from twinlift.engine.loop import run_rows
from twinlift.engine.plants import REDUCED

# metric slots of the (N, METRIC_SIZE) and (N, IMETRIC_SIZE) outputs (engine/record.py)
from twinlift.engine.record import (  # noqa: E402
    I_FATAL_CODE,
    I_FATAL_INDEX,
    I_N_EVENTS,
    I_N_NEGATIVE,
    I_N_SAMPLES,
    I_STATUS,
    IMETRIC_SIZE,
    M_FATAL_TIME,
    M_FATAL_VALUE,
    M_FINAL,
    M_FIRST_NEGATIVE,
    M_MAX,
    M_MEAN,
    M_SETTLING,
    M_TENSION_MIN,
    M_THRUST_PEAK,
    M_TOLERANCE_TIME,
    METRIC_SIZE,
)
from twinlift.engine.series import plant_of
from twinlift.engine.structs import Signals
from twinlift.errors import ScenarioError
from twinlift.events import (
    EVENT_KINDS,
    STATUS_COMPLETED,
)
from twinlift.layout import (
    ERROR_NAMES,
    ERROR_SIZE,
    FF_EXACT,
    GAIN_FIELDS,
    GAIN_SIZE,
    INT_EULER,
    P_L_R,
    P_M_Q,
    PARAM_FIELDS,
    PARAM_SIZE,
    Q_1,
    Q_2,
    STATE_FIELDS,
    STATE_SIZE,
)
from twinlift.sampling import DISTURBANCE_CHANNELS
from twinlift.stability import check_step

#: columns of the metrics table, in order
METRIC_COLUMNS: tuple[str, ...] = (
    *(f"final.{e}" for e in ERROR_NAMES), *(f"max.{e}" for e in ERROR_NAMES),
    *(f"mean.{e}" for e in ERROR_NAMES), "tension_min.T1", "tension_min.T2", "u_peak.u1",
    "u_peak.u2", "settling_time", "tolerance_time", "fatal_time", "fatal_value",
    "first_tension_negative_time", "status", "converged", "fatal_event", "fatal_index",
    "n_tension_negative", "n_events", "n_samples")


# =============================================================================================
# Python side: the shared problem, the per-sample arrays, the table
# =============================================================================================


@dataclass(frozen=True, eq=False)
class BatchProblem:
    """What every scenario of a batch shares: the reference and disturbance grids and options.

    Built once by :meth:`from_scenario` (the reference is sampled once, here) and sent as is to
    every chunk and every Dask worker, so all of them use the same bits.
    """

    n_steps: int
    dt: float
    ref_stride: int
    xd: np.ndarray  # (m, 5, 3)
    qd: np.ndarray  # (m, 5, 3)
    shared_dist: np.ndarray  # (m, 4, 3)
    random_channel: np.ndarray  # (4,) int64: 1 for a random channel drawn per sample
    hold: np.ndarray  # (4,)
    channel_seed: np.ndarray  # (4,) int64
    nominal_bound: np.ndarray  # (4,)
    ff_mode: int
    method: int
    min_cable_force: float
    divergence_limit: float
    min_separation: float
    settle_fraction: float
    tolerance: float
    window: float
    x0: np.ndarray  # (24,) the scenario's initial state, as given (unprojected)
    p_nominal: np.ndarray  # (6,)
    gains_nominal: np.ndarray  # (8,)
    J_r_given: bool  # False: J_r follows m_r, L_r by J_r_rule when they vary
    J_r_rule: str = "uniform"  # params.J_r_rule (twinlift.params.rod_inertia_by_rule)
    #: the controller's nominal parameters ([controller.params] applied; default: the plant's)
    p_ctrl_nominal: np.ndarray | None = None
    ctrl_J_r_given: bool = False
    ctrl_J_r_rule: str = "uniform"
    #: the scenario compiled once (engine/compile.py): static model, options, signals
    compiled: Compiled | None = None
    #: the scenario itself (its cable and attitude options give each row's initial plant state)
    scenario: object = None

    @property
    def duration(self) -> float:
        return self.n_steps * self.dt

    @property
    def controller_nominal(self) -> np.ndarray:
        """(6,) the controller's nominal parameters (the plant's unless [controller.params])."""
        return self.p_nominal if self.p_ctrl_nominal is None else self.p_ctrl_nominal

    @classmethod
    def from_scenario(cls, scenario, *, settle_fraction: float = 0.02, tolerance: float = 0.05,
                      window: float = 1.0, per_sample_disturbance: bool = True) -> BatchProblem:
        from twinlift.scenario import Scenario

        if not isinstance(scenario, Scenario):
            raise ScenarioError(f"scenario: expected a twinlift.Scenario, got "
                                f"{type(scenario).__name__}", field="scenario")
        if scenario.solver.adaptive:
            raise ScenarioError(f"solver.integrator = {scenario.solver.integrator!r}: "
                                "simulate_batch runs the fixed-step integrators (euler, "
                                "rk4-zoh, rk4)", field="solver.integrator")
        for name, value in (("settle_fraction", settle_fraction), ("tolerance", tolerance)):
            if not (np.isfinite(value) and value > 0):
                raise ScenarioError(f"{name} = {value!r}: must be a finite number > 0", field=name)
        if not (np.isfinite(window) and window >= 0):
            raise ScenarioError(f"window = {window!r}: must be a finite number >= 0",
                                field="window")
        solver = scenario.solver
        controller = scenario.controller_params
        n_steps = solver.n_steps
        compiled = compile_scenario(scenario, warn=False)  # the reference, sampled once
        ref_stride, xd, qd, shared = compiled.ref_stride, compiled.xd, compiled.qd, compiled.dist
        random_channel = np.zeros(4, dtype=np.int64)
        hold = np.ones(4)
        channel_seed = np.zeros(4, dtype=np.int64)
        nominal_bound = np.zeros(4)
        for c, name in enumerate(DISTURBANCE_CHANNELS):
            ch = getattr(scenario.disturbance, name)
            hold[c] = ch.hold
            channel_seed[c] = ch.seed
            nominal_bound[c] = ch.bound if ch.kind != "none" else 0.0
            if per_sample_disturbance and ch.kind == "random":
                random_channel[c] = 1
        return cls(
            n_steps=n_steps, dt=solver.dt, ref_stride=ref_stride, xd=xd, qd=qd,
            shared_dist=shared, random_channel=random_channel, hold=hold,
            channel_seed=channel_seed, nominal_bound=nominal_bound,
            ff_mode=scenario.controller.feedforward_code, method=solver.integrator_code,
            min_cable_force=scenario.controller.min_cable_force,
            divergence_limit=solver.divergence_limit, min_separation=solver.min_separation,
            settle_fraction=float(settle_fraction), tolerance=float(tolerance),
            window=float(window), x0=scenario.initial.to_array(),
            p_nominal=scenario.params.to_array(), gains_nominal=scenario.gains.to_array(),
            J_r_given=scenario.params.J_r is not None, J_r_rule=scenario.params.J_r_rule,
            p_ctrl_nominal=controller.to_array(), ctrl_J_r_given=controller.J_r is not None,
            ctrl_J_r_rule=controller.J_r_rule, compiled=compiled, scenario=scenario)


@dataclass(frozen=True, eq=False)
class BatchArrays:
    """Per-sample kernel inputs, each with N rows (C-contiguous float64 unless noted)."""

    x0: np.ndarray  # (N, 24), projected onto the manifold
    p_ctrl: np.ndarray  # (N, 6)
    p_plant: np.ndarray  # (N, 6)
    gains: np.ndarray  # (N, 8)
    sample_seed: np.ndarray  # (N,) int64
    bound: np.ndarray  # (N, 4)

    def __post_init__(self):
        # one array type per field (C-contiguous, writeable, float64 / int64): Numba compiles
        # a kernel once per argument type, and a read-only view (a broadcast, a DataFrame's
        # values) or an int64/uint64 seed would cost another cold compile of the whole kernel
        for name in ("x0", "p_ctrl", "p_plant", "gains", "sample_seed", "bound"):
            dtype = np.int64 if name == "sample_seed" else np.float64
            object.__setattr__(self, name, np.require(getattr(self, name), dtype, ("C", "W")))

    def __len__(self) -> int:
        return self.x0.shape[0]

    def rows(self, start: int, stop: int) -> BatchArrays:
        return BatchArrays(*(np.ascontiguousarray(a[start:stop]) for a in (
            self.x0, self.p_ctrl, self.p_plant, self.gains, self.sample_seed, self.bound)))


_AXES = ("x", "y", "z")


def initial_states_from_samples(problem: BatchProblem, samples) -> np.ndarray:
    """The unprojected (N, 24) initial states of a sample table (cable tilts, offsets)."""
    from twinlift.sampling import tilt_direction

    n = len(samples)
    x0 = np.tile(problem.x0, (n, 1))
    for j, start in ((1, Q_1), (2, Q_2)):
        angle = f"initial.cable_angle_{j}"
        if angle in samples:
            azimuth = f"initial.cable_azimuth_{j}"
            if azimuth not in samples:
                raise ScenarioError(f"samples: column {angle!r} needs {azimuth!r} too",
                                    field=azimuth)
            x0[:, start:start + 3] = tilt_direction(problem.x0[start:start + 3],
                                                    samples[angle].to_numpy(float),
                                                    samples[azimuth].to_numpy(float))
    for name, start in (("x_r", STATE_FIELDS["x_r"]), ("v_r", STATE_FIELDS["v_r"])):
        cols = [f"initial.{name}_offset.{a}" for a in _AXES]
        present = [c in samples for c in cols]
        if any(present):
            if not all(present):
                raise ScenarioError(f"samples: offset columns {cols} must come together",
                                    field=cols[present.index(False)])
            x0[:, start:start + 3] += samples[cols].to_numpy(float)
    return x0


def _known_column(column: str) -> bool:
    import re

    params = "|".join(PARAM_FIELDS)
    gains = "|".join(GAIN_FIELDS)
    channels = "|".join(DISTURBANCE_CHANNELS)
    patterns = (rf"(controller\.)?params\.({params})", rf"gains\.({gains})",
                r"initial\.cable_(angle|azimuth)_[12]", r"initial\.[xv]_r_offset\.[xyz]",
                rf"disturbance\.({channels})\.bound", r"disturbance\.seed")
    return any(re.fullmatch(p, column) for p in patterns)


def arrays_from_samples(problem: BatchProblem, samples) -> BatchArrays:
    """Kernel inputs of a sample table (columns of :mod:`twinlift.sampling`)."""
    from twinlift.sampling import check_samples

    unknown = [c for c in samples.columns if not _known_column(str(c))]
    if unknown:
        raise ScenarioError(
            f"samples: unknown column {unknown[0]!r}; allowed: params.<name>, "
            f"controller.params.<name>, gains.<name>, initial.cable_angle_<j>, "
            f"initial.cable_azimuth_<j>, initial.x_r_offset.<x|y|z>, initial.v_r_offset.<x|y|z>, "
            f"disturbance.<channel>.bound, disturbance.seed", field=str(unknown[0]))
    check_samples(samples)
    n = len(samples)
    p_plant = np.tile(problem.p_nominal, (n, 1))
    p_ctrl = np.tile(problem.controller_nominal, (n, 1))
    for name, index in PARAM_FIELDS.items():
        if f"params.{name}" in samples:
            p_plant[:, index] = samples[f"params.{name}"].to_numpy(float)
        if f"controller.params.{name}" in samples:
            p_ctrl[:, index] = samples[f"controller.params.{name}"].to_numpy(float)
    # J_r omitted (plant or controller): it follows that side's m_r, L_r by its rule
    from twinlift.layout import P_J_R, P_M_R
    from twinlift.params import rod_inertia_by_rule

    for p, prefix, given, rule in (
            (p_plant, "params.", problem.J_r_given, problem.J_r_rule),
            (p_ctrl, "controller.params.", problem.ctrl_J_r_given, problem.ctrl_J_r_rule)):
        if (not given and f"{prefix}J_r" not in samples
                and (f"{prefix}m_r" in samples or f"{prefix}L_r" in samples)):
            p[:, P_J_R] = rod_inertia_by_rule(rule, p[:, P_M_R], p[:, P_L_R])
    gains = np.tile(problem.gains_nominal, (n, 1))
    for name, index in GAIN_FIELDS.items():
        if f"gains.{name}" in samples:
            gains[:, index] = samples[f"gains.{name}"].to_numpy(float)
    bound = np.tile(problem.nominal_bound, (n, 1))
    for c, channel in enumerate(DISTURBANCE_CHANNELS):
        column = f"disturbance.{channel}.bound"
        if column in samples:
            if not problem.random_channel[c]:
                raise ScenarioError(f"samples: {column} varies, but disturbance.{channel} is not "
                                    f"a per-sample random channel", field=column)
            bound[:, c] = samples[column].to_numpy(float)
    if "disturbance.seed" in samples:
        seeds = samples["disturbance.seed"].to_numpy(np.int64)
    else:
        seeds = np.zeros(n, dtype=np.int64)
        if problem.random_channel.any():
            raise ScenarioError("samples: the scenario has random disturbance channels drawn per "
                                "sample but the table has no 'disturbance.seed' column (or build "
                                "the problem with per_sample_disturbance=False)",
                                field="disturbance.seed")
    x0 = project_states(problem, initial_states_from_samples(problem, samples))
    return BatchArrays(x0=x0, p_ctrl=np.ascontiguousarray(p_ctrl),
                       p_plant=np.ascontiguousarray(p_plant), gains=np.ascontiguousarray(gains),
                       sample_seed=np.ascontiguousarray(seeds), bound=np.ascontiguousarray(bound))


def project_states(problem: BatchProblem, x0: np.ndarray) -> np.ndarray:
    """Each row projected exactly as :func:`twinlift.simulate` projects an initial state."""
    x0 = np.asarray(x0, dtype=float)
    out = np.empty_like(x0)
    nominal = problem.x0
    projected_nominal = None
    for i in range(x0.shape[0]):
        if np.array_equal(x0[i], nominal):  # the common case: one projection for all
            if projected_nominal is None:
                projected_nominal = project_initial_state(nominal, warn=False)[0]
            out[i] = projected_nominal
        else:
            out[i] = project_initial_state(x0[i], warn=False)[0]
    return np.ascontiguousarray(out)


@dataclass(frozen=True, eq=False)
class BatchTraces:
    """Decimated time series of the traced samples: every ``every``-th time sample.

    ``t`` (m,) s; ``state`` (k, m, 24); ``errors`` (k, m, 8); ``tensions`` (k, m, 2) N;
    ``thrust`` (k, m, 2) N (``|u_j|``); ``samples`` (k,) the traced sample indices. Rows after a
    run stopped are NaN.
    """

    samples: np.ndarray
    every: int
    t: np.ndarray
    state: np.ndarray
    errors: np.ndarray
    tensions: np.ndarray
    thrust: np.ndarray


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


def lanes_apply(problem: BatchProblem) -> bool:
    """Whether the structure-of-arrays fast path runs this problem (explicit Euler, exact
    feed-forward, no per-sample random disturbance channel); else the scenario-per-thread one."""
    return (plant_of(problem.compiled) is REDUCED and problem.method == INT_EULER
            and problem.ff_mode == FF_EXACT and not problem.random_channel.any())


def run_arrays(problem: BatchProblem, arrays: BatchArrays, *, parallel: bool = True,
               trace_rows: Sequence[int] = (), trace_every: int = 1, lanes: bool | None = None):
    """Run the kernel on ``arrays``; returns ``(metrics (N, 33), imetrics (N, 6), traces)``.

    ``lanes``: force (True) or forbid (False) the structure-of-arrays Euler kernel; by default
    it runs whenever :func:`lanes_apply`. Both give the same bits.
    """
    n = len(arrays)
    metrics = np.empty((n, METRIC_SIZE))
    imetrics = np.zeros((n, IMETRIC_SIZE), dtype=np.int64)
    trace_slot = np.full(n, -1, dtype=np.int64)
    trace_rows = [int(r) for r in trace_rows]
    n_rec = problem.n_steps // trace_every + 1 if trace_rows else 1
    k = max(1, len(trace_rows))
    tr_state = np.full((k, n_rec, STATE_SIZE), np.nan)
    tr_err = np.full((k, n_rec, ERROR_SIZE), np.nan)
    tr_tension = np.full((k, n_rec, 2), np.nan)
    tr_thrust = np.full((k, n_rec, 2), np.nan)
    for slot, row in enumerate(trace_rows):
        trace_slot[row] = slot
    if lanes is None:
        lanes = lanes_apply(problem)
    elif lanes and not lanes_apply(problem):
        raise ScenarioError("the lane kernel runs explicit Euler without per-sample random "
                            "disturbances only", field="lanes")
    if lanes:
        lane_kernel = lanes_kernel_parallel if parallel else lanes_kernel_serial
        lane_kernel(arrays.x0, arrays.p_ctrl, arrays.p_plant, arrays.gains, problem.n_steps,
                    problem.dt, problem.xd, problem.qd, problem.shared_dist, problem.ff_mode,
                    problem.min_cable_force, problem.divergence_limit, problem.min_separation,
                    problem.settle_fraction, problem.tolerance, metrics, imetrics)
        if not trace_rows:
            return metrics, imetrics, None
        # traced rows again through the AoS kernel (the same metrics, bit for bit)
        rows = np.array(trace_rows, dtype=np.int64)
        sub = BatchArrays(*(np.ascontiguousarray(a[rows]) for a in (
            arrays.x0, arrays.p_ctrl, arrays.p_plant, arrays.gains, arrays.sample_seed,
            arrays.bound)))
        m, im, traces = run_arrays(problem, sub, parallel=parallel,
                                   trace_rows=range(len(rows)), trace_every=trace_every,
                                   lanes=False)
        metrics[rows] = m
        imetrics[rows] = im
        return metrics, imetrics, traces
    model0 = problem.compiled.model
    plant = plant_of(problem.compiled)
    sig0 = Signals(problem.xd, problem.qd, problem.shared_dist, problem.ref_stride,
                   problem.random_channel, problem.hold, problem.nominal_bound,
                   problem.channel_seed, np.int64(0))
    run_rows(plant, model0, problem.compiled.options, sig0, plant_initial_states(problem, arrays),
             arrays.p_plant, arrays.p_ctrl, arrays.gains, cable_rows(problem, arrays),
             arrays.sample_seed, np.ascontiguousarray(arrays.bound, dtype=float),
             problem.settle_fraction, problem.tolerance, trace_slot, int(trace_every),
             (tr_state, tr_err, tr_tension, tr_thrust), metrics, imetrics, parallel=parallel)
    traces = (tr_state, tr_err, tr_tension, tr_thrust) if trace_rows else None
    return metrics, imetrics, traces


def plant_initial_states(problem: BatchProblem, arrays: BatchArrays) -> np.ndarray:
    """(N, 24) or (N, 48): each row's initial state of the plant that runs the batch, as
    :func:`twinlift.simulate` would start that row's scenario."""
    if uses_reduced_plant(problem.compiled.model):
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


def metrics_table(problem: BatchProblem, metrics: np.ndarray, imetrics: np.ndarray, index=None):
    """The metrics of :func:`run_arrays` as a DataFrame (columns :data:`METRIC_COLUMNS`)."""
    import pandas as pd

    n = metrics.shape[0]
    data: dict[str, object] = {}
    for i, e in enumerate(ERROR_NAMES):
        data[f"final.{e}"] = metrics[:, M_FINAL + i]
    for i, e in enumerate(ERROR_NAMES):
        data[f"max.{e}"] = metrics[:, M_MAX + i]
    for i, e in enumerate(ERROR_NAMES):
        data[f"mean.{e}"] = metrics[:, M_MEAN + i]
    data["tension_min.T1"] = metrics[:, M_TENSION_MIN]
    data["tension_min.T2"] = metrics[:, M_TENSION_MIN + 1]
    data["u_peak.u1"] = metrics[:, M_THRUST_PEAK]
    data["u_peak.u2"] = metrics[:, M_THRUST_PEAK + 1]
    data["settling_time"] = metrics[:, M_SETTLING]
    data["tolerance_time"] = metrics[:, M_TOLERANCE_TIME]
    data["fatal_time"] = metrics[:, M_FATAL_TIME]
    data["fatal_value"] = metrics[:, M_FATAL_VALUE]
    data["first_tension_negative_time"] = metrics[:, M_FIRST_NEGATIVE]
    status = imetrics[:, I_STATUS]
    data["status"] = pd.Categorical.from_codes(status, categories=["completed", "stopped"])
    horizon_end = problem.duration - problem.window
    tol_time = metrics[:, M_TOLERANCE_TIME]
    with np.errstate(invalid="ignore"):
        data["converged"] = (status == STATUS_COMPLETED) & (tol_time <= horizon_end + 1e-12)
    kinds = ["", *(EVENT_KINDS[c][0] for c in sorted(EVENT_KINDS))]
    codes = imetrics[:, I_FATAL_CODE]
    lookup = {c: i + 1 for i, c in enumerate(sorted(EVENT_KINDS))}
    data["fatal_event"] = pd.Categorical.from_codes(
        np.array([lookup.get(int(c), 0) for c in codes], dtype=np.int64) if n else
        np.empty(0, dtype=np.int64), categories=kinds)
    data["fatal_index"] = imetrics[:, I_FATAL_INDEX]
    data["n_tension_negative"] = imetrics[:, I_N_NEGATIVE]
    data["n_events"] = imetrics[:, I_N_EVENTS]
    data["n_samples"] = imetrics[:, I_N_SAMPLES]
    if index is None:
        index = pd.RangeIndex(n, name="sample")
    return pd.DataFrame(data, index=index)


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
        Reduced model, no attitude layer. Shared by all samples: reference, integrator, step,
        horizon, controller options, deterministic disturbances.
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
        The settling fraction, the convergence tolerance and window (defaults: the spec's,
        else 0.02, 0.05, 1.0 s).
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
    import pandas as pd

    from twinlift.sampling import SweepSpec, draw_samples

    spec_given = spec is not None or getattr(scenario, "sweep", None) is not None
    if spec is None:
        spec = getattr(scenario, "sweep", None) or SweepSpec()
    problem = BatchProblem.from_scenario(
        scenario,
        settle_fraction=spec.settle_fraction if settle_fraction is None else settle_fraction,
        tolerance=spec.tolerance if tolerance is None else tolerance,
        window=spec.window if window is None else window,
        per_sample_disturbance=spec.disturbance.seeds == "per-sample")
    direct = any(a is not None for a in (initial_states, params, controller_params, gains))
    if direct and samples is not None:
        raise ScenarioError("give either samples or the arrays initial_states/params/"
                            "controller_params/gains, not both", field="samples")
    if direct:
        arrays = _direct_arrays(problem, initial_states, params, controller_params, gains)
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
    bar = None
    if progress or (progress is None and n > block):
        from tqdm.auto import tqdm

        bar = tqdm(total=n, unit="scenario", desc=getattr(scenario, "name", "batch"),
                   leave=False)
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
    return result, _collect_traces(problem, trace_rows, trace_blocks, int(trace_every))


def _collect_traces(problem, trace_rows, blocks, every) -> BatchTraces:
    n_rec = problem.n_steps // every + 1
    k = len(trace_rows)
    out = [np.full((k, n_rec, w), np.nan) for w in (STATE_SIZE, ERROR_SIZE, 2, 2)]
    position = {r: i for i, r in enumerate(trace_rows)}
    for rows, arrays in blocks:
        for slot, r in enumerate(rows):
            for target, source in zip(out, arrays, strict=True):
                target[position[r]] = source[slot]
    t = np.arange(n_rec) * every * problem.dt
    return BatchTraces(np.array(trace_rows, dtype=np.int64), every, t, *out)


def _per_sample(value, width, n_default, name):
    a = np.asarray(value, dtype=float)
    if a.ndim == 1:
        if a.shape[0] != width:
            raise ScenarioError(f"{name}: expected shape (N, {width}) or ({width},), got "
                                f"{a.shape}", field=name)
        return None, a
    if a.ndim != 2 or a.shape[1] != width:
        raise ScenarioError(f"{name}: expected shape (N, {width}) or ({width},), got {a.shape}",
                            field=name)
    if not np.all(np.isfinite(a)):
        raise ScenarioError(f"{name}: non-finite values", field=name)
    return a.shape[0], a


def _direct_arrays(problem, initial_states, params, controller_params, gains) -> BatchArrays:
    given = {"initial_states": (initial_states, STATE_SIZE, problem.x0),
             "params": (params, PARAM_SIZE, problem.p_nominal),
             "controller_params": (controller_params, PARAM_SIZE, problem.controller_nominal),
             "gains": (gains, GAIN_SIZE, problem.gains_nominal)}
    sizes = {}
    values = {}
    for name, (value, width, default) in given.items():
        if value is None:
            values[name] = default
            continue
        rows, values[name] = _per_sample(value, width, None, name)
        if rows is not None:
            sizes[name] = rows
    if len(set(sizes.values())) > 1:
        raise ScenarioError(f"per-sample arrays disagree on N: {sizes}", field=next(iter(sizes)))
    n = next(iter(sizes.values())) if sizes else 1

    def rows(a):
        return np.ascontiguousarray(np.broadcast_to(a, (n, a.shape[-1])), dtype=float)

    p_plant, p_ctrl, g = rows(values["params"]), rows(values["controller_params"]), rows(
        values["gains"])
    for name, a in (("params", p_plant), ("controller_params", p_ctrl)):
        if np.any(a[:, [0, 1, 2, 3, 4]] <= 0) or np.any(a[:, 5] < 0):
            i = int(np.argmax(np.any(a[:, :5] <= 0, axis=1) | (a[:, 5] < 0)))
            raise ScenarioError(f"{name}[{i}] = {a[i].tolist()}: masses, lengths and J_r must be "
                                f"> 0 and g >= 0", field=name)
    if np.any(g <= 0):
        i = int(np.argmax(np.any(g <= 0, axis=1)))
        raise ScenarioError(f"gains[{i}] = {g[i].tolist()}: every gain must be > 0",
                            field="gains")
    x0 = project_states(problem, rows(values["initial_states"]))
    if problem.random_channel.any():
        raise ScenarioError("random disturbance channels need per-sample seeds: use a samples "
                            "table with a 'disturbance.seed' column", field="disturbance")
    return BatchArrays(x0=x0, p_ctrl=p_ctrl, p_plant=p_plant, gains=g,
                       sample_seed=np.zeros(n, dtype=np.int64),
                       bound=np.tile(problem.nominal_bound, (n, 1)))


def _warn_if_projected(problem: BatchProblem) -> None:
    project_initial_state(problem.x0, warn=True)  # the scenario's own data, once per call


# =============================================================================================
# one sample as a scenario of its own (re-run alone with `twinlift run`)
# =============================================================================================


def sample_scenario(scenario, samples, row: int):
    """The scenario of sample ``row`` (position) of a table, for :func:`twinlift.simulate`.

    Returns ``(scenario, notes)``; ``notes`` would say why ``simulate`` of the returned scenario
    does not reproduce the sample exactly, and is empty: a plant-controller mismatch is written
    as ``[controller.params]`` (every field, ``J_r`` explicit) and a per-sample random
    disturbance as ``disturbance.seed`` (``simulate`` draws the same counter-based realisation).
    """
    from twinlift.sampling import DISTURBANCE_CHANNELS as channels

    problem = BatchProblem.from_scenario(scenario)
    one = samples.iloc[[row]]
    x0 = initial_states_from_samples(problem, one)[0]
    changes: dict[str, object] = {}
    notes: list[str] = []
    for name in PARAM_FIELDS:
        column = f"params.{name}"
        if column in one:
            changes[column] = float(one[column].iloc[0])
    # an omitted J_r stays omitted: the scenario resolves it by J_r_rule, as the batch does
    for name in GAIN_FIELDS:
        if f"gains.{name}" in one:
            changes[f"gains.{name}"] = float(one[f"gains.{name}"].iloc[0])
    for name, start in STATE_FIELDS.items():
        changes[f"initial.{name}"] = [float(v) for v in x0[start:start + 3]]
    for channel in channels:
        column = f"disturbance.{channel}.bound"
        if column in one:
            changes[column] = float(one[column].iloc[0])
    if "disturbance.seed" in one and any(
            getattr(scenario.disturbance, ch).kind == "random" for ch in channels):
        # the per-sample realisation: simulate draws the same one from disturbance.seed
        changes["disturbance.seed"] = int(one["disturbance.seed"].iloc[0])
    index = samples.index[row]
    changes["name"] = f"{scenario.name}-sample-{index}"
    changes["description"] = (f"sample {index} of a sweep of {scenario.name!r}"
                              + ("; " + "; ".join(notes) if notes else ""))
    data = scenario.to_dict()
    data.pop("sweep", None)
    from twinlift.scenario import Scenario

    replay = Scenario.from_dict(data).replace(changes)
    # the controller's parameters of this row, exactly: [controller.params] when they differ
    # from what the replayed scenario gives its controller (a plant-controller mismatch)
    rows = arrays_from_samples(problem, one[[c for c in one.columns if _known_column(str(c))]])
    p_plant, p_ctrl = rows.p_plant[0], rows.p_ctrl[0]
    if (replay.params.to_array() != p_plant).any():  # not expected: the same rule, the same ops
        replay = replay.replace({f"params.{name}": float(p_plant[index])
                                 for name, index in PARAM_FIELDS.items()})
    if (replay.controller_params.to_array() != p_ctrl).any():
        replay = replay.replace({"controller.params": {
            name: float(p_ctrl[index]) for name, index in PARAM_FIELDS.items()}})
    return replay, notes
