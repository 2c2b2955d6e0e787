"""Events a run records: what happened, when, to which cable, and how large it was.

The kernels write events as integer codes into preallocated arrays; :func:`decode_events` turns
them into :class:`Event` objects with a one-line message. ``fatal`` events stop the run at that
sample; everything computed before it is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from twinlift.layout import ERROR_NAMES, LIMIT_NAMES

EV_TENSION_NEGATIVE = 1  # reduced model: predicted T_j < 0 (taut-cable model invalid); run goes on
EV_TENSION_RESTORED = 2  # T_j >= 0 again after EV_TENSION_NEGATIVE
EV_CABLE_FORCE_SINGULAR = 3  # |μ̃_j| below min_cable_force: q̃_j undefined; fatal
EV_NON_FINITE = 4  # a non-finite state, control or tension; fatal
EV_DIVERGED = 5  # an error norm beyond divergence_limit; fatal
EV_TOO_CLOSE = 6  # quadrotors closer than solver.min_separation; fatal
EV_THRUST_SINGULAR = 7  # attitude layer: |u_j| below min_thrust, thrust axis undefined; fatal
EV_HEADING_SINGULAR = 8  # attitude layer: heading b1d parallel to the thrust axis; fatal
EV_CABLE_SLACK = 9  # tension-only elastic cable went slack (T = 0); run goes on
EV_CABLE_TAUT = 10  # it pulls again
EV_SOLVER_FAILED = 11  # the adaptive integrator (SciPy) gave up; fatal
EV_LIMIT_ACTIVE = 12  # [vehicle]: limits (value: their bit flags) became active on quadrotor j
EV_LIMIT_RELEASED = 13  # they are inactive again

MAX_EVENTS = 1024

#: run status, one enumeration for every loop (single runs, batches, the adaptive path)
STATUS_COMPLETED = 0
STATUS_STOPPED = 1  # a fatal event stopped the run; the samples before it are kept
STATUS_INTERRUPTED = 2  # Ctrl-C / SIGTERM; the samples computed are kept
STATUS_NAMES = {STATUS_COMPLETED: "completed", STATUS_STOPPED: "stopped",
                STATUS_INTERRUPTED: "interrupted"}

#: code -> (kind, fatal)
EVENT_KINDS: dict[int, tuple[str, bool]] = {
    EV_TENSION_NEGATIVE: ("tension_negative", False),
    EV_TENSION_RESTORED: ("tension_restored", False),
    EV_CABLE_FORCE_SINGULAR: ("cable_force_singular", True),
    EV_NON_FINITE: ("non_finite", True),
    EV_DIVERGED: ("diverged", True),
    EV_TOO_CLOSE: ("quadrotors_too_close", True),
    EV_THRUST_SINGULAR: ("thrust_singular", True),
    EV_HEADING_SINGULAR: ("heading_singular", True),
    EV_CABLE_SLACK: ("cable_slack", False),
    EV_CABLE_TAUT: ("cable_taut", False),
    EV_SOLVER_FAILED: ("solver_failed", True),
    EV_LIMIT_ACTIVE: ("limit_active", False),
    EV_LIMIT_RELEASED: ("limit_released", False),
}

#: fatal[code], for the kernels (numba reads a global array as a constant)
EVENT_IS_FATAL = np.zeros(max(EVENT_KINDS) + 1, dtype=np.bool_)
for _code, (_kind, _fatal) in EVENT_KINDS.items():
    EVENT_IS_FATAL[_code] = _fatal

#: what EV_NON_FINITE's index names
NON_FINITE_QUANTITIES = ("state", "control u_j", "tension T_j", "error norm")


def new_event_arrays():
    """Empty kernel event buffers ``(codes, steps, indices, values)``, each (MAX_EVENTS,)."""
    return (np.zeros(MAX_EVENTS, dtype=np.int64), np.zeros(MAX_EVENTS, dtype=np.int64),
            np.zeros(MAX_EVENTS, dtype=np.int64), np.zeros(MAX_EVENTS))


@njit(cache=True)
def push_event(events_code, events_step, events_index, events_value, n_events, code, step,
               index, value):
    """Store event ``n_events``; the last slot is kept for a fatal event (never dropped).

    Returns the new event count (events beyond the buffer are counted, not stored).
    """
    last = events_code.size - 1
    slot = n_events
    if n_events >= last:
        if not EVENT_IS_FATAL[code]:
            return n_events + 1  # dropped (counted)
        slot = last
    events_code[slot] = code
    events_step[slot] = step
    events_index[slot] = index
    events_value[slot] = value
    return n_events + 1


@dataclass(frozen=True)
class Event:
    """One event. ``index`` is the cable or quadrotor (1, 2), an error-norm index, or a quantity
    code; ``value`` its size (a limit event: the bit flags of the limits, ``LIMIT_NAMES``)."""

    kind: str
    time: float  # s
    step: int
    index: int
    value: float
    fatal: bool
    message: str

    def as_dict(self) -> dict:
        return {"kind": self.kind, "time": self.time, "step": self.step, "index": self.index,
                "value": self.value, "fatal": self.fatal, "message": self.message}


def _message(code: int, time: float, index: int, value: float) -> str:
    at = f"at t = {time:.6g} s"
    if code == EV_TENSION_NEGATIVE:
        return (f"taut-cable model invalid {at}: predicted tension T_{index} = {value:.6g} N < 0 "
                f"(cable {index} would go slack)")
    if code == EV_TENSION_RESTORED:
        return f"tension T_{index} = {value:.6g} N is positive again {at}"
    if code == EV_CABLE_FORCE_SINGULAR:
        return (f"desired cable force |mu_tilde_{index}| = {value:.3g} N below min_cable_force "
                f"{at}: the desired cable direction is undefined")
    if code == EV_NON_FINITE:
        return f"non-finite {NON_FINITE_QUANTITIES[index]} {at}"
    if code == EV_DIVERGED:
        return (f"diverged {at}: |{ERROR_NAMES[index]}| = {value:.6g} exceeds "
                f"solver.divergence_limit")
    if code == EV_TOO_CLOSE:
        return (f"quadrotors too close {at}: separation {value:.4g} m below "
                f"solver.min_separation")
    if code == EV_CABLE_SLACK:
        return f"cable {index} went slack {at}"
    if code == EV_CABLE_TAUT:
        return f"cable {index} is taut again {at} (T_{index} = {value:.6g} N)"
    if code == EV_THRUST_SINGULAR:
        return (f"thrust |u_{index}| = {value:.3g} N below attitude.min_thrust {at}: "
                f"the thrust axis of quadrotor {index} is undefined")
    if code == EV_HEADING_SINGULAR:
        return (f"heading b1d parallel to the thrust axis of quadrotor {index} {at} "
                f"(|b3 x b1d| = {value:.3g}): the desired attitude is undefined")
    if code == EV_SOLVER_FAILED:
        return f"the adaptive integrator failed {at}"
    if code in (EV_LIMIT_ACTIVE, EV_LIMIT_RELEASED):
        names = ", ".join(name for bit, name in enumerate(LIMIT_NAMES) if int(value) & (1 << bit))
        state = "active" if code == EV_LIMIT_ACTIVE else "released"
        return f"quadrotor {index}: {names} limit {state} {at}"
    return f"event code {code} {at}"


def event_from_code(code: int, time: float, step: int, index: int, value: float) -> Event:
    """The :class:`Event` of an engine event code (``EV_*``) at ``time`` (s), sample ``step``,
    with its kind, fatality and one-line message; an unknown code gets the kind ``code_<n>``."""
    kind, fatal = EVENT_KINDS.get(code, (f"code_{code}", False))
    return Event(kind, time, step, index, value, fatal, _message(code, time, index, value))


def decode_events(codes, steps, indices, values, n_events: int, dt: float) -> tuple[Event, ...]:
    """Events from the kernel's arrays (the first ``n_events`` rows); times are ``step·dt``."""
    out = []
    for n in range(min(n_events, len(codes))):
        code, step, index, value = int(codes[n]), int(steps[n]), int(indices[n]), float(values[n])
        if code == 0:  # a slot never written (events were dropped before it)
            continue
        out.append(event_from_code(code, step * dt, step, index, value))
    return tuple(out)
