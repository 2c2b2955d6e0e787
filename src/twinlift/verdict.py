"""What counts as success: one verdict, with reasons, for single runs, batches and studies.

A run **succeeds** when every criterion of its scenario's ``[success]`` table holds
(``docs/verdict.md``):

``stopped``
    the run reached its final time (no fatal event);
``tilt``
    no quadrotor tilted beyond ``tilt_max`` (deg) — its thrust axis from the vertical: the body
    axis ``R_j e3`` with the attitude layer, else the direction of the applied thrust (the
    attitude a quadrotor must have to produce it);
``slack``
    both cables taut (tension > 0) from ``taut_after`` seconds on, unless ``allow_slack``;
``saturated``
    no vehicle limit (thrust, tilt, moment, rotor speed) active during the final ``window``
    seconds: a payload that is held only by saturated commands is not under control;
``thrust``
    no applied thrust above ``thrust_max`` (N), when that bound is given (for runs without a
    ``[vehicle]``, whose commands are applied as computed);
``tracking``
    the judged error norms (``errors``, default the payload's position and direction errors,
    which do not depend on a controller's design) within ``tolerance`` over the final
    ``window`` seconds.

Each failed criterion is reported by name with the time it failed: the first time for
``stopped``, ``tilt``, ``slack`` and ``thrust``, the last time for ``saturated`` and
``tracking`` (the last sample out of bounds). The batch kernels stream the same quantities
(``twinlift.engine.record.running_verdict``) that :func:`series_quantities` computes from a
recorded run, and :func:`judge` turns either into the verdict, so a batch row and the
single run agree (``tests/test_verdict.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import Field, StrictBool, field_validator

from twinlift.intervals import wilson_interval  # noqa: F401  (re-exported)
from twinlift.layout import ERROR_NAMES
from twinlift.params import Frozen, NonNegativeReal, PositiveReal

#: the criteria, in the order a failure message lists them
REASONS = ("stopped", "tilt", "slack", "saturated", "thrust", "tracking")

#: every value a ``failure`` column can hold ("" and each +-join of REASONS in their order): the
#: fixed categories of the batch tables' categorical column (the same dtype for any rows)
FAILURE_CATEGORIES: tuple[str, ...] = tuple(
    "+".join(r for i, r in enumerate(REASONS) if mask >> i & 1)
    for mask in range(2 ** len(REASONS)))

#: what each reason means, for tables and messages
REASON_TEXT = {
    "stopped": "a fatal event stopped the run",
    "tilt": "a quadrotor tilted beyond tilt_max",
    "slack": "a cable went slack (tension <= 0) after taut_after",
    "saturated": "a vehicle limit was active in the final window",
    "thrust": "an applied thrust exceeded thrust_max",
    "tracking": "a judged error was above the tolerance in the final window",
}


class SuccessCriteria(Frozen):
    """``[success]``: what a run must do to count as a success (module docstring)."""

    tilt_max: float = Field(90.0, gt=0.0, le=180.0,
                            description="deg; largest tilt of a quadrotor's thrust axis")
    taut_after: NonNegativeReal = Field(
        1.0, description="s; cables must be taut (tension > 0) from this time on")
    allow_slack: StrictBool = Field(False, description="slack cables are not a failure")
    thrust_max: PositiveReal | None = Field(
        None, description="N; largest applied thrust per quadrotor (none: no bound)")
    errors: tuple[str, ...] = Field(
        ("e_x", "e_qr"), description="error norms judged for tracking (of docs/equations.md §4)")
    tolerance: PositiveReal = Field(
        0.05, description="tracking: every judged error norm <= tolerance over the final window")
    window: NonNegativeReal = Field(1.0, description="s; the final window")

    @field_validator("errors")
    @classmethod
    def _known_errors(cls, value):
        unknown = [e for e in value if e not in ERROR_NAMES]
        if unknown or not value:
            raise ValueError(f"errors = {list(value)!r}: each must be one of "
                             f"{', '.join(ERROR_NAMES)} (at least one)")
        return tuple(value)


def taut_step(taut_after: float, dt: float) -> int:
    """The first sample k with ``k dt >= taut_after`` (a round-off below a whole step counts)."""
    return int(math.ceil(taut_after / dt - 1e-9))


@dataclass(frozen=True)
class Verdict:
    """The verdict of one run: ``success`` and each failed criterion with the time (s)."""

    success: bool
    failures: tuple[tuple[str, float], ...] = ()

    @property
    def reasons(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.failures)

    @property
    def failure(self) -> str:
        """The failed criteria joined by ``+`` (``""`` on success), as in batch tables."""
        return "+".join(self.reasons)

    @property
    def failure_time(self) -> float | None:
        """The earliest of the failure times (s), None on success."""
        return min(t for _, t in self.failures) if self.failures else None

    def as_dict(self) -> dict:
        return {"success": self.success, "failure": self.failure,
                "failure_time": self.failure_time,
                "failures": [{"criterion": n, "time": t, "meaning": REASON_TEXT[n]}
                             for n, t in self.failures]}

    def __str__(self) -> str:
        if self.success:
            return "success"
        return "failure: " + ", ".join(f"{n} at t = {t:.3f} s" for n, t in self.failures)


def judge(q: dict, criteria: SuccessCriteria, *, completed,
          duration: float) -> dict[str, np.ndarray]:
    """The verdict columns of runs from their verdict quantities (arrays of one length, or
    scalars).

    ``q`` holds ``tilt_time``, ``slack_time``, ``limit_time``, ``thrust_time``,
    ``track_time`` (s, NaN: never; as :func:`series_quantities` or the batch table),
    ``fatal_time`` (s, NaN: none) and ``t_last`` (s, time of the last recorded sample);
    ``completed`` whether each run reached its final time; ``duration`` the final time (s).
    Returns ``{"success": bool, "failure": str, "failure_time": s, "fail.<reason>": s}``
    (NaN where a criterion held).
    """
    completed = np.atleast_1d(np.asarray(completed, dtype=bool))
    n = completed.size

    def col(name):
        return np.broadcast_to(np.atleast_1d(np.asarray(q[name], dtype=float)), (n,))

    window_start = duration - criteria.window
    nan = np.full(n, np.nan)
    with np.errstate(invalid="ignore"):
        tilt = col("tilt_time")
        slack = nan if criteria.allow_slack else col("slack_time")
        limit = col("limit_time")
        saturated = np.where(limit >= window_start - 1e-12, limit, np.nan)
        thrust = col("thrust_time")
        track = col("track_time")
        # tracking is judged on runs that reached the final window
        tracking = np.where(completed & (track >= window_start - 1e-12), track, np.nan)
        stopped = np.where(completed, np.nan, col("fatal_time"))
        stopped = np.where(~completed & np.isnan(stopped), col("t_last"), stopped)
    times = {"stopped": stopped, "tilt": tilt, "slack": slack, "saturated": saturated,
             "thrust": thrust, "tracking": tracking}
    failed = np.stack([np.isfinite(times[r]) for r in REASONS], axis=1)
    success = ~failed.any(axis=1)
    failure = np.array(["+".join(r for r, f in zip(REASONS, row, strict=True) if f)
                        for row in failed], dtype=object)
    stacked = np.stack([times[r] for r in REASONS], axis=1)
    # a failed criterion's time is finite: the earliest of them, NaN on success
    first = np.where(success, np.nan, np.min(np.where(failed, stacked, np.inf), axis=1,
                                             initial=np.inf))
    out = {"success": success, "failure": failure, "failure_time": first}
    for r in REASONS:
        out[f"fail.{r}"] = times[r]
    return out


def verdict_of(columns: dict, i: int = 0) -> Verdict:
    """Row ``i`` of :func:`judge`'s columns as a :class:`Verdict`."""
    fails = tuple((r, float(columns[f"fail.{r}"][i])) for r in REASONS
                  if np.isfinite(columns[f"fail.{r}"][i]))
    return Verdict(bool(columns["success"][i]), fails)


def failure_counts(failure) -> dict[str, int]:
    """How many rows failed each criterion (a row can fail several), from a ``failure``
    column of ``+``-joined reasons; the criteria in the order of :data:`REASONS`."""
    counts = dict.fromkeys(REASONS, 0)
    for text in failure:
        for reason in str(text).split("+") if text else ():
            counts[reason] += 1
    return {k: v for k, v in counts.items() if v}


def tilt_degrees(cos_min) -> np.ndarray:
    """Largest tilt (deg) from the smallest cos(tilt) (NaN stays NaN)."""
    return np.degrees(np.arccos(np.clip(np.asarray(cos_min, dtype=float), -1.0, 1.0)))


def _norm3(a: np.ndarray) -> np.ndarray:
    # geometry.norm, elementwise in its order of operations (the same bits as the kernels)
    return np.sqrt(a[..., 0] * a[..., 0] + a[..., 1] * a[..., 1] + a[..., 2] * a[..., 2])


def _thrust_cosine(f: np.ndarray) -> np.ndarray:
    # record.thrust_cosine, elementwise in its order of operations (the same bits)
    size = np.sqrt(f[..., 0] * f[..., 0] + f[..., 1] * f[..., 1] + f[..., 2] * f[..., 2])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(size > 0.0, f[..., 2] / np.where(size > 0.0, size, 1.0), 1.0)


def series_quantities(result, criteria: SuccessCriteria | None = None) -> dict:
    """The verdict's quantities of a recorded run (what the batch kernels stream).

    Returns ``tilt_cos_min`` (2,), ``tilt_time``, ``slack_time``, ``applied_peak`` (2,) N,
    ``moment_peak`` (2,) N m (NaN without the attitude layer), ``limit_time``,
    ``thrust_time``, ``track_time`` (s, NaN: never), ``fatal_time``, ``t_last``.
    """
    sc = result.scenario
    criteria = sc.success if criteria is None else criteria
    t = result.t
    n = t.size
    dt = sc.solver.dt
    applied = result.applied_forces if result.applied_forces is not None else result.inputs
    if result.attitudes is not None:
        cos = result.attitudes[:, :, 2, 2]
    else:
        cos = _thrust_cosine(applied)
    thrust = _norm3(applied)

    def first(mask):
        idx = np.flatnonzero(mask)
        return float(idx[0] * dt) if idx.size else math.nan

    def last(mask):
        idx = np.flatnonzero(mask)
        return float(idx[-1] * dt) if idx.size else math.nan

    k = np.arange(n)
    tensions = result.tensions
    slack = (k >= taut_step(criteria.taut_after, dt)) & (tensions <= 0.0).any(axis=1)
    bound = math.cos(math.radians(criteria.tilt_max))
    mask = np.array([name in criteria.errors for name in ERROR_NAMES])
    judged = result.error_array[:, mask] if n else np.zeros((0, mask.sum()))
    limited = (result.limits != 0).any(axis=1) if result.limits is not None else \
        np.zeros(n, dtype=bool)
    thrust_max = math.inf if criteria.thrust_max is None else criteria.thrust_max
    moments = getattr(result, "applied_moments", None)
    fatal = [e for e in result.events if e.fatal]
    empty = n == 0
    return {
        "tilt_cos_min": np.full(2, np.nan) if empty else cos.min(axis=0),
        "tilt_time": first((cos < bound).any(axis=1)),
        "slack_time": first(slack),
        "applied_peak": np.full(2, np.nan) if empty else thrust.max(axis=0),
        "moment_peak": np.full(2, np.nan) if (empty or moments is None) else
        _norm3(moments).max(axis=0),
        "limit_time": last(limited),
        "thrust_time": first((thrust > thrust_max).any(axis=1)),
        "track_time": last((judged > criteria.tolerance).any(axis=1)) if n else math.nan,
        "fatal_time": float(fatal[-1].step * dt) if fatal else math.nan,
        "t_last": float(t[-1]) if n else 0.0,
    }


def result_verdict(result, criteria: SuccessCriteria | None = None,
                   quantities: dict | None = None) -> Verdict:
    """The :class:`Verdict` of a recorded run (``Result.verdict``); ``quantities``: its
    :func:`series_quantities` for these criteria, when the caller has them already."""
    sc = result.scenario
    criteria = sc.success if criteria is None else criteria
    q = series_quantities(result, criteria) if quantities is None else quantities
    columns = judge(q, criteria, completed=result.status == "completed",
                    duration=sc.solver.n_steps * sc.solver.dt)
    return verdict_of(columns)
