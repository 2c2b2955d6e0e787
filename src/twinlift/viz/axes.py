"""Shared axis helpers: log-axis floors, event markers, unit and norm labels."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .access import _short
from .style import (
    _ERROR_TEX,
    _LOG_FLOOR_DECADES,
    ERROR_UNITS,
    EVENT_COLOR,
)

# --------------------------------------------------------------------------- helpers


def _positive(y: np.ndarray) -> np.ndarray:
    """Values for a log axis: non-positive entries become NaN (gaps, not -inf)."""
    y = np.array(y, dtype=float)
    y[~(y > 0)] = np.nan
    return y


def _log_floor(ax: Any, arrays: Iterable[np.ndarray], quantile: float = 0.0) -> None:
    """Limit a log axis to ``_LOG_FLOOR_DECADES`` below the peak so round-off noise
    near zero does not flatten the convergence curve. ``quantile > 0`` takes the lower
    end from that quantile of each curve instead of its minimum (a few round-off samples,
    e.g. an exactly aligned start, then do not stretch the axis)."""
    peaks, mins = [], []
    for a in arrays:
        a = a[np.isfinite(a) & (a > 0)]
        if a.size:
            peaks.append(a.max())
            mins.append(np.quantile(a, quantile) if quantile > 0 else a.min())
    if not peaks:
        return
    peak, lo = max(peaks), min(mins)
    bottom = max(lo / 2.0, peak * 10.0 ** (-_LOG_FLOOR_DECADES))
    ax.set_ylim(bottom=bottom, top=peak * 2.0)


def _floor_of(arrays: Iterable[np.ndarray]) -> float | None:
    """The floor of a log error axis: :data:`_LOG_FLOOR_DECADES` below the largest finite
    positive value of ``arrays`` (None when there is none)."""
    peaks = [float(a[np.isfinite(a) & (a > 0)].max()) for a in arrays
             if np.any(np.isfinite(a) & (a > 0))]
    return max(peaks) * 10.0 ** (-_LOG_FLOOR_DECADES) if peaks else None


def _at_floor(y: np.ndarray, floor: float | None) -> tuple[np.ndarray, bool]:
    """``y`` for a log axis: finite values below ``floor`` (exact zeros included) are drawn at
    the floor, non-finite ones stay NaN (gaps); also whether any value was raised."""
    y = np.array(y, dtype=float)
    if floor is None:
        return _positive(y), False
    low = np.isfinite(y) & (y < floor)
    y[low] = floor
    return y, bool(low.any())


def _floor_note(ax: Any, floor: float) -> None:
    """Lower the axis so values drawn at ``floor`` show as a flat line, and say so."""
    ax.set_ylim(bottom=floor / 3.0)
    ax.text(0.02, 0.04, f"values < {floor:.0e} (and zeros) drawn at {floor:.0e}",
            transform=ax.transAxes, ha="left", va="bottom", fontsize=6.5, color="0.35",
            gid="log_floor_note",
            bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 0.8})


#: beyond this many events, only the first of each kind and every fatal one get a line
MAX_EVENT_LINES = 40


def _select_events(events: Sequence[Any]) -> tuple[list[Any], int]:
    """Events to draw and how many were left out (long runs may record hundreds of
    tension sign changes; a line for each would bury the curves)."""
    if len(events) <= MAX_EVENT_LINES:
        return list(events), 0
    seen: set[str] = set()
    keep = []
    for ev in events:
        kind = str(getattr(ev, "kind", ""))
        if kind not in seen or bool(getattr(ev, "fatal", False)):
            seen.add(kind)
            keep.append(ev)
    keep = keep[:MAX_EVENT_LINES]
    return keep, len(events) - len(keep)


#: event kinds that mean a cable stopped pulling (drawn in :data:`SLACK_EVENT_COLOR`)
SLACK_EVENT_KINDS = frozenset({"cable_slack", "tension_negative"})
SLACK_EVENT_COLOR = "#b5413a"
#: room a rotated event label takes, as a fraction of the time span
_EVENT_LABEL_WIDTH = 0.022


def _merge_simultaneous(events: Sequence[Any]) -> list[Any]:
    """One entry per (kind, time): both cables going slack at the same sample is one marker."""
    out: list[Any] = []
    seen: set[tuple[str, float]] = set()
    for ev in events:
        key = (str(getattr(ev, "kind", "")), float(ev.time))
        if key in seen and not bool(getattr(ev, "fatal", False)):
            continue
        seen.add(key)
        out.append(ev)
    return out


def _event_color(ev: Any) -> str:
    if bool(getattr(ev, "fatal", False)):
        return "black"
    if str(getattr(ev, "kind", "")) in SLACK_EVENT_KINDS:
        return SLACK_EVENT_COLOR
    return EVENT_COLOR


def _draw_events(ax: Any, events: Sequence[Any], *, label: bool, t_span: float) -> None:
    """Vertical dashed lines at event times; short text labels on request.

    Lines carry ``gid="event"`` so they can be found programmatically; fatal events
    (``ev.fatal`` true, when present) are drawn in black and thicker, events where a cable
    stops pulling (:data:`SLACK_EVENT_KINDS`) in a muted red, all others in grey. Events
    of the same kind at the same time (e.g. both cables) share one line. A label sits left
    of its line (right of it at the left edge); when that side is taken by an earlier label
    it goes to the other side, or is left out when both are (the line is still drawn). With
    more than :data:`MAX_EVENT_LINES` events only the first of each kind and the fatal ones
    are drawn, and a note says how many were left out.
    """
    shown, left_out = _select_events(_merge_simultaneous(events))
    # data range of the curves already on the axes: labels at the left edge go right of their line
    x_lo = float(ax.dataLim.x0) if np.isfinite(ax.dataLim.x0) else -math.inf
    width = _EVENT_LABEL_WIDTH * t_span
    taken: list[tuple[float, float]] = []  # time intervals occupied by labels so far
    for ev in shown:
        et = float(ev.time)
        fatal = bool(getattr(ev, "fatal", False))
        color = _event_color(ev)
        line = ax.axvline(et, color=color, linestyle=(0, (4, 2.5)),
                          linewidth=1.1 if fatal else 0.9, alpha=0.9, zorder=1.5)
        line.set_gid("event")
        line.set_label(f"_event:{ev.kind}")
        if not label:
            continue
        sides = ("left", "right") if (et - x_lo) < width else ("right", "left")
        for ha in sides:
            box = (et, et + width) if ha == "left" else (et - width, et)
            if all(box[1] <= a or box[0] >= b for a, b in taken):
                break
        else:
            continue
        taken.append(box)
        ax.text(et, 0.97, " " + _short(getattr(ev, "kind", "event")) + " ", rotation=90,
                transform=ax.get_xaxis_transform(), ha=ha, va="top", fontsize=6.5,
                color=color, gid="event_label", clip_on=False, zorder=5,
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.85, "pad": 0.6})
    if label and left_out:
        ax.text(0.01, 0.01, f"+{left_out} more events not marked", transform=ax.transAxes,
                ha="left", va="bottom", fontsize=6.5, color=EVENT_COLOR, gid="event_note")


def _unit(key: str) -> str:
    return ERROR_UNITS.get(key, "-")


def _norm_tex(key: str) -> str:
    return r"$\Vert " + _ERROR_TEX.get(key, key.replace("_", r"\_")) + r"\Vert$"
