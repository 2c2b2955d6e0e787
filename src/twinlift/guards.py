"""Checks every closed-loop kernel applies at each recorded sample (compiled).

One definition of "which error norm is largest" and "which quantity is not finite", shared by
the reduced loop (:mod:`twinlift.simulate`), the full loop (:mod:`twinlift.full_loop`) and the
adaptive path (:mod:`twinlift.stiff`), so that their events mean the same thing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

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
def worst_error(err):
    """Index of the largest error norm in ``err`` (8,) (the first one on ties)."""
    worst = 0
    for i in range(err.size):
        if err[i] > err[worst]:
            worst = i
    return worst


@njit(cache=True)
def non_finite_quantity(u_1, u_2, T_1, T_2, err):
    """``FINITE``, or which of the sample's controls, tensions or error norms is not finite."""
    if not (np.isfinite(u_1[0]) and np.isfinite(u_1[1]) and np.isfinite(u_1[2])
            and np.isfinite(u_2[0]) and np.isfinite(u_2[1]) and np.isfinite(u_2[2])):
        return NON_FINITE_CONTROL
    if not (np.isfinite(T_1) and np.isfinite(T_2)):
        return NON_FINITE_TENSION
    if not all_finite(err):
        return NON_FINITE_ERROR
    return FINITE
