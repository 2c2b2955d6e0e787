"""The steady-state Kalman filter between the measurement and the control law (``[estimator]``).

At each control instant :func:`estimate` replaces the measurement ``xm`` (24,) by the filter's
estimate, in place, and keeps the estimate in ``est`` (EST_SIZE,) for the next instant. Each
(position-like ``p``, rate-like ``r``) pair of the reduced state has the constant-rate model of
``twinlift.vehicle_options.EstimatorOptions`` and its own gains ``K`` (``V_EST_GAIN``):

* rod centre ``(x_r, v_r)``, Euclidean: predict ``p⁻ = p + h r``, ``r⁻ = r``; correct
  ``(p, r) = (p⁻, r⁻) + K (z − (p⁻, r⁻))``;
* directions ``(q, ω)`` (rod and cables, ``q̇ = ω × q``, ``ω ⊥ q``), on the sphere: predict
  ``q⁻ = exp(h ω̂) q`` (``ω`` is unchanged by that rotation); the direction innovation is the
  rotation vector ``δ`` that turns ``q⁻`` onto the measured direction (tangent at ``q⁻``), the
  rate innovation ``ε`` the tangent part of ``z_ω − ω``; correct
  ``q = exp(k_pp δ + k_pr ε) q⁻`` (normalised) and ``ω = ω + k_rp δ + k_rr ε``, made tangent
  to the new ``q``.

The first instant takes the measurement (directions normalised, rates made tangent) as the
estimate. ``h`` (``V_EST_H``) is the control
period. For a rod that moves at constant velocity and turns at constant rates the model is exact
and the estimate equals the state (``tests/test_estimator.py``).
"""

from __future__ import annotations

import math

from numba import njit

from twinlift.engine.structs import OUTLINED
from twinlift.geometry import (
    add,
    axpy,
    cross,
    dot,
    norm,
    rotate_about,
    scale,
    store,
    sub,
    tangent,
    unit,
    vec,
)
from twinlift.layout import Q_1, Q_2, Q_R, V_EST_GAIN, V_EST_H, V_R, W_1, W_2, W_R, X_R

#: the estimate (24 slots of the reduced state) and a flag: 1.0 once initialised
EST_SIZE = 25
_EST_READY = 24


@njit(cache=True, nogil=True)
def _rotation_onto(a, b):
    """The rotation vector (tangent at unit ``a``) that turns ``a`` onto unit ``b``."""
    c = cross(a, b)
    s = norm(c)
    if s == 0.0:
        return (0.0, 0.0, 0.0)
    return scale(math.atan2(s, dot(a, b)) / s, c)


@njit(**OUTLINED)
def estimate(vehicle, est, xm):
    """Filter the measurement ``xm`` (24,) in place; ``est`` (EST_SIZE,) the filter's memory."""
    if est[_EST_READY] == 0.0:  # the first measurement, on the sphere, is the estimate
        for i in range(24):
            est[i] = xm[i]
        for q_slot, w_slot in ((Q_R, W_R), (Q_1, W_1), (Q_2, W_2)):
            q = unit(vec(est, q_slot))
            store(est, q_slot, q)
            store(est, w_slot, tangent(q, vec(est, w_slot)))
        est[_EST_READY] = 1.0
        for i in range(24):
            xm[i] = est[i]
        return
    h = vehicle[V_EST_H]
    g = V_EST_GAIN
    k_pp, k_pr, k_rp, k_rr = vehicle[g], vehicle[g + 1], vehicle[g + 2], vehicle[g + 3]
    p = axpy(h, vec(est, V_R), vec(est, X_R))
    r = vec(est, V_R)
    e_p = sub(vec(xm, X_R), p)
    e_r = sub(vec(xm, V_R), r)
    store(est, X_R, add(p, add(scale(k_pp, e_p), scale(k_pr, e_r))))
    store(est, V_R, add(r, add(scale(k_rp, e_p), scale(k_rr, e_r))))
    for q_slot, w_slot, group in ((Q_R, W_R, 1), (Q_1, W_1, 2), (Q_2, W_2, 2)):
        b = V_EST_GAIN + 4 * group
        k_pp, k_pr, k_rp, k_rr = vehicle[b], vehicle[b + 1], vehicle[b + 2], vehicle[b + 3]
        w = vec(est, w_slot)
        q = unit(rotate_about(scale(h, w), vec(est, q_slot)))
        delta = _rotation_onto(q, unit(vec(xm, q_slot)))
        eps = tangent(q, sub(vec(xm, w_slot), w))
        q_new = unit(rotate_about(add(scale(k_pp, delta), scale(k_pr, eps)), q))
        w_new = add(w, add(scale(k_rp, delta), scale(k_rr, eps)))
        store(est, q_slot, q_new)
        store(est, w_slot, tangent(q_new, w_new))
    for i in range(24):
        xm[i] = est[i]
