"""The measurement the control law sees with ``[sensors]`` (``docs/vehicle.md``).

At a control instant, :func:`measure_with_noise` turns the exact reduced state ``xm`` (24,)
into a measurement, in place, axis by axis (standard deviations from ``Model.vehicle``,
``V_NOISE`` / ``V_BIAS`` in :data:`twinlift.layout.SENSOR_CHANNELS` order):

* rod centre position and velocity: ``x + σ g + β b``;
* rod and cable directions: ``q`` turned by the rotation vector ``σ g⊥ + β b⊥`` (the parts of
  the draws normal to ``q``), i.e. a small random rotation of ``σ`` rad per tangent axis;
* rod and cable angular velocities: ``ω + σ g + β b``, then made tangent to the measured
  direction (the reduced state's constraint);
* with the attitude layer, each quadrotor's attitude ``R exp(hat(σ g + β b))`` and body rates
  ``Ω + σ g + β b`` (:func:`measure_attitude`), read by the attitude controller only.

``g`` is a fresh standard-normal 3-vector per channel and instant, ``b`` one per channel and
run. Both come from the counter-based streams of :mod:`twinlift.disturbances` (SplitMix64 of
``(seed, SENSOR_STREAM, channel, instant)``, Box–Muller), so a run, a batch row and a replay
draw the same numbers whatever the order of evaluation or the thread.
"""

from __future__ import annotations

import math

from numba import njit

from twinlift.disturbances import counter_key, counter_uniform
from twinlift.engine.structs import OUTLINED, PART
from twinlift.geometry import add, cross, dot, norm, rotate_about, scale, store, sub, unit, vec
from twinlift.layout import (
    Q_1,
    Q_2,
    Q_R,
    V_BIAS,
    V_NOISE,
    V_R,
    V_SENSE_SEED,
    W_1,
    W_2,
    W_R,
    X_R,
)

#: the stream id of the sensors (random disturbances use their channel seeds)
SENSOR_STREAM = 0x5E45
#: channel ids: (slot of the state, kind in SENSOR_CHANNELS); bias streams are id + 16
_BIAS_OFFSET = 16


@njit(**PART)
def standard_normal3(key):
    """Three independent standard-normal draws from the stream ``key`` (Box–Muller on four
    uniforms; ``1 − U`` keeps the logarithm finite)."""
    r_1 = math.sqrt(-2.0 * math.log(1.0 - counter_uniform(key, 0)))
    a_1 = 2.0 * math.pi * counter_uniform(key, 1)
    r_2 = math.sqrt(-2.0 * math.log(1.0 - counter_uniform(key, 2)))
    a_2 = 2.0 * math.pi * counter_uniform(key, 3)
    return r_1 * math.cos(a_1), r_1 * math.sin(a_1), r_2 * math.cos(a_2)


@njit(**PART)
def channel_error(vehicle, channel, kind, instant):
    """``σ g + β b`` (3-tuple) of ``channel`` (its stream id) of ``kind`` at ``instant``."""
    seed = int(vehicle[V_SENSE_SEED])
    sigma = vehicle[V_NOISE + kind]
    beta = vehicle[V_BIAS + kind]
    out = (0.0, 0.0, 0.0)
    if sigma > 0.0:
        out = scale(sigma, standard_normal3(counter_key(seed, SENSOR_STREAM, channel, instant)))
    if beta > 0.0:
        out = add(out, scale(beta, standard_normal3(
            counter_key(seed, SENSOR_STREAM, channel + _BIAS_OFFSET, 0))))
    return out


@njit(**PART)
def _turned(q, v):
    """``q`` turned by the rotation vector ``v⊥`` (the part of ``v`` normal to ``q``), exactly
    (Rodrigues: ``cos|v⊥| q + sin|v⊥| (v⊥ × q)/|v⊥|``, a unit vector)."""
    v_n = sub(v, scale(dot(v, q), q))
    angle = norm(v_n)
    if angle == 0.0:
        return q
    return unit(add(scale(math.cos(angle), q), scale(math.sin(angle) / angle, cross(v_n, q))))


@njit(**OUTLINED)
def measure_with_noise(vehicle, instant, xm):
    """The measurement at control instant ``instant`` (int >= 0) of the exact reduced state
    ``xm`` (24,), in place (module docstring)."""
    for slot, kind in ((X_R, 0), (V_R, 1)):
        store(xm, slot, add(vec(xm, slot), channel_error(vehicle, slot, kind, instant)))
    for q_slot, w_slot, kind in ((Q_R, W_R, 2), (Q_1, W_1, 4), (Q_2, W_2, 4)):
        q = _turned(vec(xm, q_slot), channel_error(vehicle, q_slot, kind, instant))
        w = add(vec(xm, w_slot), channel_error(vehicle, w_slot, kind + 1, instant))
        store(xm, q_slot, q)
        store(xm, w_slot, sub(w, scale(dot(w, q), q)))


#: stream ids of quadrotor j's attitude and body-rate channels (beyond the state's 24 slots;
#: their bias ids, + 16, stay clear of every other channel's)
_ATTITUDE_CHANNEL = 40
_BODY_RATE_CHANNEL = 44


@njit(**OUTLINED)
def measure_attitude(vehicle, instant, j, R, Omega, R_out):
    """Quadrotor ``j``'s measured attitude into ``R_out`` (3, 3) and its measured body rates
    (returned): ``R exp(hat(e))`` with ``e`` the attitude channel's error (body frame, rad) and
    ``Omega + e_Ω`` (rad/s), at control instant ``instant``. Row i of ``R exp(hat e)`` is
    ``(exp(−hat e) r_i)ᵀ`` with ``r_i`` row i of ``R``."""
    e = channel_error(vehicle, _ATTITUDE_CHANNEL + j, 6, instant)
    minus_e = scale(-1.0, e)
    for i in range(3):
        row = rotate_about(minus_e, (R[i, 0], R[i, 1], R[i, 2]))
        for c in range(3):
            R_out[i, c] = row[c]
    return add(Omega, channel_error(vehicle, _BODY_RATE_CHANNEL + j, 7, instant))
