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
``tension_min.T1/T2``, ``u_peak.u1/u2``, ``u_peak_commanded.u1/u2``
    minimum tension and peak **applied** thrust norm (N; after a vehicle's limits, delay and lag,
    ``|f_j R_j e3|`` with the attitude layer), and the peak commanded ``|u_j|``;
``moment_peak.M1/M2``, ``tilt_max.q1/q2``
    peak applied body moment norm (N m; NaN without the attitude layer) and the largest tilt of
    each quadrotor's thrust axis from the vertical (deg);
``success``, ``failure``, ``failure_time``
    the verdict of :mod:`twinlift.verdict` (``docs/verdict.md``): whether every criterion of the
    scenario's ``[success]`` held, the failed ones joined by ``+`` and the earliest failure time;
    from ``tilt_time`` (first sample beyond ``tilt_max``), ``slack_time`` (first tension ≤ 0 from
    ``taut_after``), ``limit_time`` (last sample with a vehicle limit active), ``thrust_time``
    (first applied thrust above ``thrust_max``) and ``track_time`` (last sample with a judged
    error above the tolerance), all in s, NaN: never;
``status``, ``fatal_event``, ``fatal_time``, ``fatal_index``, ``fatal_value``
    ``completed``/``stopped`` and the event that stopped the run (kind names of
    :mod:`twinlift.events`);
``n_tension_negative``, ``first_tension_negative_time``
    number of onsets of a negative predicted tension (taut-cable model invalid) and the first one;
``n_samples``
    recorded time samples (``n_steps + 1`` for a completed run).
"""

from __future__ import annotations

from twinlift.batch.inputs import (
    BatchArrays,
    BatchProblem,
    arrays_from_samples,
    direct_arrays,
    initial_states_from_samples,
    project_states,
    sample_scenario,
)
from twinlift.batch.run import (
    cable_rows,
    lanes_apply,
    numba_threads,
    plant_initial_states,
    prepare_kernel,
    run_arrays,
    simulate_batch,
)
from twinlift.batch.table import METRIC_COLUMNS, BatchTraces, collect_traces, metrics_table
from twinlift.disturbances import random_disturbance_samples
from twinlift.engine.lanes import LANES, lane_version

# metric slots of the (N, METRIC_SIZE) and (N, IMETRIC_SIZE) outputs (engine/record.py)
from twinlift.engine.record import (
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
from twinlift.metrics import settling_time

__all__ = [
    "IMETRIC_SIZE", "I_FATAL_CODE", "I_FATAL_INDEX", "I_N_EVENTS", "I_N_NEGATIVE", "I_N_SAMPLES",
    "I_STATUS", "LANES", "METRIC_COLUMNS", "METRIC_SIZE", "M_FATAL_TIME", "M_FATAL_VALUE",
    "M_FINAL", "M_FIRST_NEGATIVE", "M_MAX", "M_MEAN", "M_SETTLING", "M_TENSION_MIN",
    "M_THRUST_PEAK", "M_TOLERANCE_TIME", "BatchArrays", "BatchProblem", "BatchTraces",
    "arrays_from_samples", "cable_rows", "collect_traces", "direct_arrays",
    "initial_states_from_samples", "lane_version", "lanes_apply", "metrics_table",
    "numba_threads", "plant_initial_states", "prepare_kernel", "project_states",
    "random_disturbance_samples", "run_arrays", "sample_scenario", "settling_time",
    "simulate_batch",
]
