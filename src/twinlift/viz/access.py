"""Reading the series of a duck-typed result: arrays, time, errors, events, titles."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

# --------------------------------------------------------------------------- data access


def _arr(x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(a)):
        a = np.where(np.isfinite(a), a, np.nan)
    return a


def _time(result: Any) -> np.ndarray:
    return _arr(result.t).reshape(-1)


def _scenario_name(result: Any) -> str:
    sc = getattr(result, "scenario", None)
    name = getattr(sc, "name", None) if sc is not None else None
    if name is None and isinstance(sc, str):
        name = sc
    return str(name) if name else "unnamed"


def _xlim(t: np.ndarray, t_max: float | None) -> tuple[float, float]:
    lo, hi = float(np.nanmin(t)), float(np.nanmax(t))
    if t_max is not None and lo < t_max < hi:
        hi = float(t_max)
    return lo, hi


def _titled(text: str, result: Any) -> str:
    return f"{text} \u2014 scenario \u201c{_scenario_name(result)}\u201d"


def _error(result: Any, key: str, n: int) -> np.ndarray | None:
    errors = getattr(result, "errors", None) or {}
    if key not in errors:
        return None
    e = _arr(errors[key])
    if e.ndim > 1:  # tolerate vector errors: plot their norm
        e = np.linalg.norm(e.reshape(e.shape[0], -1), axis=1)
    return e[:n]


def _thrust_norms(result: Any) -> np.ndarray:
    u = _arr(result.inputs)
    return np.linalg.norm(u, axis=-1)  # (n, 2)


def _events(result: Any, t: np.ndarray) -> list[Any]:
    evs = list(getattr(result, "events", None) or [])
    if t.size == 0:
        return []
    lo, hi = float(np.nanmin(t)), float(np.nanmax(t))
    out = []
    for ev in evs:
        try:
            et = float(ev.time)
        except (AttributeError, TypeError, ValueError):
            continue
        if math.isfinite(et) and lo <= et <= hi:
            out.append(ev)
    return sorted(out, key=lambda e: float(e.time))


def _short(kind: Any, width: int = 16) -> str:
    s = str(kind if kind is not None else "event").replace("_", " ").strip() or "event"
    return s if len(s) <= width else s[: width - 1] + "\u2026"
