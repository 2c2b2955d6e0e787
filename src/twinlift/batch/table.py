"""The metrics table of a batch and its decimated traces.

The column definitions are in the docstring of :mod:`twinlift.batch`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

# metric slots of the (N, METRIC_SIZE) and (N, IMETRIC_SIZE) outputs (engine/record.py)
from twinlift.engine.record import (
    I_FATAL_CODE,
    I_FATAL_INDEX,
    I_N_EVENTS,
    I_N_NEGATIVE,
    I_N_SAMPLES,
    I_STATUS,
    M_APPLIED_PEAK,
    M_FATAL_TIME,
    M_FATAL_VALUE,
    M_FINAL,
    M_FIRST_NEGATIVE,
    M_LIMIT_TIME,
    M_MAX,
    M_MEAN,
    M_MOMENT_PEAK,
    M_SETTLING,
    M_SLACK_TIME,
    M_TENSION_MIN,
    M_THRUST_PEAK,
    M_THRUST_TIME,
    M_TILT_COS_MIN,
    M_TILT_TIME,
    M_TOLERANCE_TIME,
    M_TRACK_TIME,
)
from twinlift.events import (
    EVENT_KINDS,
    STATUS_COMPLETED,
)
from twinlift.layout import (
    ERROR_NAMES,
    ERROR_SIZE,
    STATE_SIZE,
)
from twinlift.verdict import FAILURE_CATEGORIES, judge, tilt_degrees

if TYPE_CHECKING:
    from twinlift.batch.inputs import BatchProblem

#: columns of the metrics table, in order
METRIC_COLUMNS: tuple[str, ...] = (
    *(f"final.{e}" for e in ERROR_NAMES), *(f"max.{e}" for e in ERROR_NAMES),
    *(f"mean.{e}" for e in ERROR_NAMES), "tension_min.T1", "tension_min.T2", "u_peak.u1",
    "u_peak.u2", "settling_time", "tolerance_time", "fatal_time", "fatal_value",
    "first_tension_negative_time", "status", "converged", "fatal_event", "fatal_index",
    "n_tension_negative", "n_events", "n_samples",
    # the verdict (twinlift.verdict): applied and commanded peaks, tilt, the criteria's times
    "u_peak_commanded.u1", "u_peak_commanded.u2", "moment_peak.M1", "moment_peak.M2",
    "tilt_max.q1", "tilt_max.q2", "tilt_time", "slack_time", "limit_time", "thrust_time",
    "track_time", "success", "failure", "failure_time")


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
    # applied thrust (after a vehicle's limits; the commanded one without a vehicle)
    data["u_peak.u1"] = metrics[:, M_APPLIED_PEAK]
    data["u_peak.u2"] = metrics[:, M_APPLIED_PEAK + 1]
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
    data.update(verdict_columns(problem, metrics, status == STATUS_COMPLETED,
                                imetrics[:, I_N_SAMPLES]))
    if index is None:
        index = pd.RangeIndex(n, name="sample")
    return pd.DataFrame(data, index=index)


def verdict_columns(problem: BatchProblem, metrics: np.ndarray, completed: np.ndarray,
                    n_samples: np.ndarray) -> dict[str, np.ndarray]:
    """The verdict's columns of the metrics table (:mod:`twinlift.verdict`)."""
    attitude = bool(problem.compiled.model.attitude_on)
    data: dict[str, np.ndarray] = {
        "u_peak_commanded.u1": metrics[:, M_THRUST_PEAK],
        "u_peak_commanded.u2": metrics[:, M_THRUST_PEAK + 1],
        "moment_peak.M1": metrics[:, M_MOMENT_PEAK] if attitude else np.full(len(metrics), np.nan),
        "moment_peak.M2": metrics[:, M_MOMENT_PEAK + 1] if attitude else
        np.full(len(metrics), np.nan),
        "tilt_max.q1": tilt_degrees(metrics[:, M_TILT_COS_MIN]),
        "tilt_max.q2": tilt_degrees(metrics[:, M_TILT_COS_MIN + 1]),
        "tilt_time": metrics[:, M_TILT_TIME], "slack_time": metrics[:, M_SLACK_TIME],
        "limit_time": metrics[:, M_LIMIT_TIME], "thrust_time": metrics[:, M_THRUST_TIME],
        "track_time": metrics[:, M_TRACK_TIME]}
    quantities = {**data, "fatal_time": metrics[:, M_FATAL_TIME],
                  "t_last": np.maximum(n_samples - 1, 0) * problem.dt}
    verdict = judge(quantities, problem.success, completed=completed,
                    duration=problem.duration)
    data["success"] = verdict["success"]
    # categorical, as status: the same dtype in memory and read back from sweep.h5
    import pandas as pd

    data["failure"] = pd.Categorical(verdict["failure"], categories=list(FAILURE_CATEGORIES))
    data["failure_time"] = verdict["failure_time"]
    return data


def collect_traces(problem, trace_rows, blocks, every) -> BatchTraces:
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
