"""Checks every closed-loop kernel applies at each recorded sample (compiled).

One definition of "which error norm is largest" and "which quantity is not finite", shared by
the one loop (:mod:`twinlift.engine.loop`: single runs, batches, the adaptive path's replay), the
lanes kernel (:mod:`twinlift.engine.lanes`, through lane versions for tuples), the Gymnasium
step and the MuJoCo engine, so that their events mean the same thing. The functions take arrays
or tuples alike (``len`` and constant indices, no ``.size`` or ``.flat``), and they use selects
rather than early exits or indices known only at run time, so that the lanes kernel vectorises
them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from twinlift.events import EV_CABLE_FORCE_SINGULAR, EV_DIVERGED, EV_NON_FINITE, EV_TOO_CLOSE

#: what a non-finite check reports (index of EV_NON_FINITE; names in events.py)
FINITE = -1
NON_FINITE_STATE = 0
NON_FINITE_CONTROL = 1
NON_FINITE_TENSION = 2
NON_FINITE_ERROR = 3


@njit(cache=True)
def all_finite(a):
    """True when every entry of the array ``a`` is finite."""
    for v in a.flat:
        if not np.isfinite(v):
            return False
    return True


@njit(cache=True)
def largest_error(err):
    """``(index, value)`` of the largest error norm in ``err`` (8,) — an array or a tuple — (the
    first one on ties). Selects, and no index known only at run time: the lanes kernel
    vectorises it."""
    worst = 0
    value = err[0]
    for i in range(1, len(err)):
        bigger = err[i] > value
        worst = i if bigger else worst
        value = err[i] if bigger else value
    return worst, value


@njit(cache=True)
def entries_finite(v):
    """True when every entry of the 1-D ``v`` (an array or a tuple) is finite, without an early
    exit (a select chain: the lanes kernel vectorises it)."""
    finite = True
    for c in range(len(v)):
        finite &= np.isfinite(v[c])
    return finite


@njit(cache=True)
def non_finite_quantity(u_1, u_2, T_1, T_2, err):
    """``FINITE``, or which of the sample's controls, tensions or error norms is not finite
    (in that order). ``u_j``: 3-vectors, ``err``: the eight error norms (arrays or tuples)."""
    control_ok = (np.isfinite(u_1[0]) & np.isfinite(u_1[1]) & np.isfinite(u_1[2])
                  & np.isfinite(u_2[0]) & np.isfinite(u_2[1]) & np.isfinite(u_2[2]))
    tension_ok = np.isfinite(T_1) & np.isfinite(T_2)
    bad = FINITE
    bad = NON_FINITE_ERROR if not entries_finite(err) else bad
    bad = NON_FINITE_TENSION if not tension_ok else bad
    return NON_FINITE_CONTROL if not control_ok else bad


# --------------------------------------------------------------------------- the loop's guards
# Written as chains of selects (no early returns, no nested conditional expressions): the same
# order of checks as a chain of ``if`` statements, and a form the lanes kernel can vectorise.


@njit(cache=True, nogil=True, inline="always")
def fault_before_record(n_1, n_2, problem, problem_index, problem_value, forces, moments, T_1,
                        T_2, err, min_cable_force, with_moments):
    """The fatal event that keeps a sample from being recorded: ``(code, index, value)``.

    In order: a desired cable force below ``min_cable_force`` (also NaN), a plant problem
    (singular thrust axis or heading; ``problem`` is its event code), a non-finite applied
    force, moment (``with_moments``: the attitude layer's), tension or error norm. ``code`` 0:
    the sample is recorded.
    """
    ok_1 = n_1 >= min_cable_force
    singular = not (ok_1 & (n_2 >= min_cable_force))
    bad = FINITE
    if problem == 0:  # the tensions and norms exist only without a plant problem
        bad = non_finite_quantity(forces[0], forces[1], T_1, T_2, err)
        if with_moments and bad == FINITE and not (entries_finite(moments[0])
                                                   & entries_finite(moments[1])):
            bad = NON_FINITE_CONTROL
    code = 0
    index = 0
    value = 0.0
    code = EV_NON_FINITE if bad != FINITE else code
    index = bad if bad != FINITE else index
    value = np.nan if bad != FINITE else value
    code = problem if problem != 0 else code
    index = problem_index if problem != 0 else index
    value = problem_value if problem != 0 else value
    code = EV_CABLE_FORCE_SINGULAR if singular else code
    index = (2 if ok_1 else 1) if singular else index
    value = (n_2 if ok_1 else n_1) if singular else value
    return code, index, value


@njit(cache=True, nogil=True, inline="always")
def fault_after_record(err, divergence_limit, min_separation, separation):
    """The fatal event after a recorded sample: divergence (an error norm above the limit),
    then quadrotors closer than ``min_separation`` (0: off). Returns ``(code, index, value)``."""
    worst, largest = largest_error(err)
    diverged = largest > divergence_limit
    too_close = (min_separation > 0.0) & (separation < min_separation)
    code = 0
    index = 0
    value = 0.0
    code = EV_TOO_CLOSE if too_close else code
    value = separation if too_close else value
    code = EV_DIVERGED if diverged else code
    index = worst if diverged else index
    value = largest if diverged else value
    return code, index, value


@njit(cache=True, nogil=True, inline="always")
def is_slack(T, tension_only):
    """A tension-only cable is slack at T = 0; otherwise T < 0 means the taut-cable (reduced)
    or bilateral-spring (elastic) model pushes."""
    return T <= 0.0 if tension_only else T < 0.0


@njit(cache=True, nogil=True, inline="always")
def cable_state_update(rec, T, tension_only, slack, n_negative, first_negative, k):
    """Cable state at sample k, where ``rec`` (selects: the lanes kernel passes a mask).

    ``slack`` (bool): the cable was slack (tension-only) or its tension negative at the last
    recorded sample; ``n_negative``: onsets so far; ``first_negative``: the sample of the
    first onset, −1 if none. Returns the new ``(slack, changed, n_negative, first_negative)``;
    ``changed`` means an event (onset or end).
    """
    now = is_slack(T, tension_only)
    changed = rec & (now != slack)
    onset = changed & now
    return (now if changed else slack, changed, n_negative + (1 if onset else 0),
            k if (onset & (first_negative < 0)) else first_negative)
