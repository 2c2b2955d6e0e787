"""The vehicle between the controller and the plant: limits, control rate, delay, motor lag.

A command of quadrotor j is a row of :data:`twinlift.layout.CMD_SIZE` slots: the commanded
thrust vector ``u_j`` after the tilt limit, the thrust magnitude ``f_j`` after its limits, and
either the unit thrust direction (point-mass quadrotors) or the body moment ``M_j`` after its
limits (the attitude layer), with bit flags of the limits that were active. The path of a
command (``docs/vehicle.md``):

1. **limits** when the controller issues it (:func:`limit_tilt`, :func:`issue_command`), and
   with ``[vehicle.rotors]`` the allocation of (f_j, M_j) to four rotor speeds, saturated per
   rotor in a documented priority, yaw last (:func:`allocate`);
2. **control rate**: the controller runs every ``V_RATE_STEPS``-th sample, the latest issued
   command is held in between;
3. **delay**: the command applied at sample k is the one issued at sample ``k − d``
   (``d = V_DELAY_STEPS``; before the first one takes effect, the first one — the vehicle starts
   in the trim it was commanded);
4. **motor lag** ``τ ẏ = c − y`` on ``f_j`` (and ``M_j``) with the command piecewise constant
   over a step, solved exactly: ``y_{k+1} = c_k + (y_k − c_k) α``, ``α = e^{−h/τ}``; the value
   applied over step k is the mean of ``y(t)`` over it, ``c_k + (y_k − c_k) β`` with
   ``β = (τ/h)(1 − α)``, so each step delivers exactly the impulse of the continuous lag
   (:func:`apply_vehicle`; with τ = 0 the command itself).

Limits hold exactly on what is applied: the lag's output is a convex combination of limited
values. The allocation is linear, so the lag on (f_j, M_j) is exactly the same lag on each
rotor's thrust ``k_f ω_i²`` (and the applied rotor speeds stay within their limits). Every
part here works on the workspace in place and allocates nothing.
"""

from __future__ import annotations

import math

from numba import njit

from twinlift.engine.structs import OUTLINED, PART
from twinlift.geometry import column, norm, scale, store, vec
from twinlift.layout import (
    CMD_AUX,
    CMD_F,
    CMD_SATURATED,
    CMD_SIZE,
    CMD_U,
    V_ALPHA,
    V_DELAY_STEPS,
    V_F_MAX,
    V_F_MIN,
    V_LAG_MEAN,
    V_M_MAX,
    V_RATE_STEPS,
    V_ROTOR_ALLOC,
    V_ROTOR_ATTITUDE_FIRST,
    V_ROTOR_MIX,
    V_ROTOR_ON,
    V_ROTOR_S_MAX,
    V_ROTOR_S_MIN,
    V_TILT_COS,
    V_TILT_SIN,
)

#: bit flags of CMD_SATURATED
LIMIT_THRUST, LIMIT_TILT, LIMIT_MOMENT, LIMIT_ROTOR = 1, 2, 4, 8


@njit(**PART)
def control_instant(vehicle, act_count):
    """Whether the controller runs at this sample (every ``V_RATE_STEPS``-th one)."""
    return act_count[0] % int(vehicle[V_RATE_STEPS]) == 0


@njit(**PART)
def limit_tilt(u, vehicle):
    """``(u', limited)``: ``u`` (3-tuple, N) turned towards e3 in its vertical plane until its
    angle from e3 is at most the limit (``|u'| = |u|``); unchanged within the limit."""
    c_max = vehicle[V_TILT_COS]
    if c_max <= -1.0:
        return u, False
    size = norm(u)
    horizontal = math.sqrt(u[0] * u[0] + u[1] * u[1])
    # within the cone: angle(u, e3) <= θ_max  <=>  u_z >= |u| cos θ_max
    if u[2] >= size * c_max:
        return u, False
    s_max = vehicle[V_TILT_SIN]
    if horizontal > 0.0:
        k = size * s_max / horizontal
        return (k * u[0], k * u[1], size * c_max), True
    return (0.0, 0.0, size), True  # straight down: no vertical plane of its own; |u| e3


@njit(**PART)
def limit_tilts(vehicle, u_1, u_2, latest):
    """Both commanded thrust vectors through :func:`limit_tilt`; the tilt flags start the
    limit flags of the issued commands ``latest`` (2, CMD_SIZE). Returns ``(u_1', u_2')``."""
    u_1, tilted_1 = limit_tilt(u_1, vehicle)
    u_2, tilted_2 = limit_tilt(u_2, vehicle)
    latest[0, CMD_SATURATED] = LIMIT_TILT if tilted_1 else 0
    latest[1, CMD_SATURATED] = LIMIT_TILT if tilted_2 else 0
    return u_1, u_2


@njit(**PART)
def _clip(value, low, high):
    """``(clipped value, whether it was clipped)``."""
    if value > high:
        return high, True
    if value < low:
        return low, True
    return value, False


@njit(**PART)
def _alloc(vehicle, i, f, M_x, M_y, M_z):
    """Row ``i`` of ``ALLOC @ (f, M)``: rotor i's squared speed, (rad/s)²."""
    b = V_ROTOR_ALLOC + 4 * i
    return vehicle[b] * f + vehicle[b + 1] * M_x + vehicle[b + 2] * M_y + vehicle[b + 3] * M_z


@njit(**PART)
def _mix(vehicle, row, s):
    """Row ``row`` of ``MIX @ s`` (``s``: 4-tuple of squared rotor speeds)."""
    b = V_ROTOR_MIX + 4 * row
    return vehicle[b] * s[0] + vehicle[b + 1] * s[1] + vehicle[b + 2] * s[2] + vehicle[b + 3] * s[3]


@njit(**PART)
def rotor_squares(vehicle, f, M):
    """The squared rotor speeds ``ALLOC @ (f, M)`` (4-tuple, (rad/s)²) of thrust ``f`` (N) and
    body moment ``M`` (3-tuple, N m), without limits."""
    return (_alloc(vehicle, 0, f, M[0], M[1], M[2]), _alloc(vehicle, 1, f, M[0], M[1], M[2]),
            _alloc(vehicle, 2, f, M[0], M[1], M[2]), _alloc(vehicle, 3, f, M[0], M[1], M[2]))


@njit(**PART)
def rotor_wrench(vehicle, s):
    """``(f, M)`` (N, 3-tuple N m) the rotors give at squared speeds ``s`` (4-tuple)."""
    return _mix(vehicle, 0, s), (_mix(vehicle, 1, s), _mix(vehicle, 2, s), _mix(vehicle, 3, s))


@njit(**OUTLINED)
def allocate(vehicle, f, M):
    """``(s, saturated)``: squared rotor speeds (4-tuple, (rad/s)²) within
    ``[V_ROTOR_S_MIN, V_ROTOR_S_MAX]`` for thrust ``f`` (N) and moment ``M`` (3-tuple, N m).

    Unsaturated, ``s = ALLOC @ (f, M)``. Otherwise ``s`` is built from three parts of it: the
    collective part ``c`` (thrust; the same for every rotor in the X and + layouts), the
    roll-pitch part ``r_i`` and the yaw part ``y_i``, in an order of priority
    (``V_ROTOR_ATTITUDE_FIRST``):

    * **thrust first** (0): ``c`` clipped into the range, then ``r`` scaled by the largest
      ``λ ≤ 1`` that keeps ``c + λ r_i`` in range;
    * **attitude first** (1): ``r`` scaled by the largest ``λ ≤ 1`` whose spread fits the
      range, then ``c`` moved to the nearest value that leaves room for it (the thrust gives
      way to roll and pitch, which steer its direction);

    then ``y`` scaled by the largest ``μ ∈ [0, 1]`` that keeps every rotor in range. Scaling
    keeps the direction of the roll-pitch moment.
    """
    s_lo, s_hi = vehicle[V_ROTOR_S_MIN], vehicle[V_ROTOR_S_MAX]
    s = rotor_squares(vehicle, f, M)
    if min(s) >= s_lo and max(s) <= s_hi:
        return s, False
    c = _alloc(vehicle, 0, f, 0.0, 0.0, 0.0)  # collective: column 0 of ALLOC is uniform
    r = (_alloc(vehicle, 0, 0.0, M[0], M[1], 0.0), _alloc(vehicle, 1, 0.0, M[0], M[1], 0.0),
         _alloc(vehicle, 2, 0.0, M[0], M[1], 0.0), _alloc(vehicle, 3, 0.0, M[0], M[1], 0.0))
    y = (_alloc(vehicle, 0, 0.0, 0.0, 0.0, M[2]), _alloc(vehicle, 1, 0.0, 0.0, 0.0, M[2]),
         _alloc(vehicle, 2, 0.0, 0.0, 0.0, M[2]), _alloc(vehicle, 3, 0.0, 0.0, 0.0, M[2]))
    lam = 1.0
    if vehicle[V_ROTOR_ATTITUDE_FIRST] != 0.0:
        r_lo, r_hi = min(r), max(r)
        if r_hi - r_lo > s_hi - s_lo:
            lam = (s_hi - s_lo) / (r_hi - r_lo)
        c = min(max(c, s_lo - lam * r_lo), s_hi - lam * r_hi)
    else:
        c = min(max(c, s_lo), s_hi)
        lam = _largest_scale(c, (0.0, 0.0, 0.0, 0.0), r, s_lo, s_hi)
    base = (c + lam * r[0], c + lam * r[1], c + lam * r[2], c + lam * r[3])
    mu = _largest_scale(0.0, base, y, s_lo, s_hi)
    # the clip only removes round-off: every part above fits the range by construction
    return (min(max(base[0] + mu * y[0], s_lo), s_hi), min(max(base[1] + mu * y[1], s_lo), s_hi),
            min(max(base[2] + mu * y[2], s_lo), s_hi),
            min(max(base[3] + mu * y[3], s_lo), s_hi)), True


@njit(**PART)
def _largest_scale(c, base, part, s_lo, s_hi):
    """The largest ``k ∈ [0, 1]`` with ``s_lo ≤ c + base_i + k part_i ≤ s_hi`` for every rotor
    (``c + base_i`` in range)."""
    k = 1.0
    for i in range(4):
        start = c + base[i]
        if part[i] > 0.0:
            k = min(k, (s_hi - start) / part[i])
        elif part[i] < 0.0:
            k = min(k, (s_lo - start) / part[i])
    return max(k, 0.0)


@njit(**OUTLINED)
def issue_command(vehicle, attitude_on, u, f, M, row):
    """A quadrotor's command into ``row`` (CMD_SIZE,): ``u`` (already tilt-limited) and,
    with the attitude layer, the attitude controller's thrust ``f`` and moment ``M``; limits
    of f and M applied, their flags or-ed into ``row[CMD_SATURATED]`` (which holds the tilt
    flag on entry)."""
    flags = int(row[CMD_SATURATED])
    store(row, CMD_U, u)
    thrust = f if attitude_on else norm(u)
    thrust, clipped = _clip(thrust, vehicle[V_F_MIN], vehicle[V_F_MAX])
    if clipped:
        flags |= LIMIT_THRUST
    row[CMD_F] = thrust
    if attitude_on:
        for c in range(3):
            limit = vehicle[V_M_MAX + c]
            value, clipped = _clip(M[c], -limit, limit)
            if clipped:
                flags |= LIMIT_MOMENT
            row[CMD_AUX + c] = value
        if vehicle[V_ROTOR_ON] != 0.0:  # what the rotors give, within their speeds
            s, saturated = allocate(vehicle, thrust, vec(row, CMD_AUX))
            if saturated:
                flags |= LIMIT_ROTOR
            thrust, moment = rotor_wrench(vehicle, s)
            row[CMD_F] = thrust
            store(row, CMD_AUX, moment)
    else:
        size = norm(u)
        direction = scale(1.0 / size, u) if size > 0.0 else (0.0, 0.0, 1.0)
        store(row, CMD_AUX, direction)
    row[CMD_SATURATED] = flags


@njit(**PART)
def _copy_row(src, dst):
    for c in range(CMD_SIZE):
        dst[c] = src[c]


@njit(**PART)
def apply_vehicle(model, ws):
    """The applied forces ``ws.forces`` (2, 3) N and moments ``ws.moments`` (2, 3) N m of this
    sample from the latest issued commands ``ws.act_state[0]``: through the delay ring
    ``ws.act_queue`` and the motor lag ``ws.act_state[2]``; then one sample on. (Inlined: it
    passes only the arrays it needs to the compiled part, since every array of a named tuple
    argument is reference-counted at each call.)"""
    _apply_vehicle(model.vehicle, model.attitude_on, ws.act_count, ws.act_queue, ws.act_state,
                   ws.R, ws.forces, ws.moments)


@njit(**OUTLINED)
def _apply_vehicle(vehicle, attitude_on, act_count, queue, act_state, R, forces, moments):
    """:func:`apply_vehicle` on the workspace's arrays."""
    k = act_count[0]
    latest = act_state[0]
    first = act_state[1]
    lag = act_state[2]
    n_queue = queue.shape[0]
    delay = int(vehicle[V_DELAY_STEPS])
    alpha = vehicle[V_ALPHA]
    mean = vehicle[V_LAG_MEAN]
    slot = k % n_queue
    for j in range(2):
        if k == 0:
            _copy_row(latest[j], first[j])
        _copy_row(latest[j], queue[slot, j])
        effective = queue[(k - delay) % n_queue, j] if k >= delay else first[j]
        top = CMD_AUX + 3 if attitude_on else CMD_AUX
        if k == 0:
            for c in range(CMD_F, top):
                lag[j, c] = effective[c]
        lag[j, CMD_SATURATED] = effective[CMD_SATURATED]
        # over the step: the mean of the exact response y(t) (the impulse of the lag, exactly)
        thrust = effective[CMD_F] + (lag[j, CMD_F] - effective[CMD_F]) * mean
        if attitude_on:
            store(forces[j], 0, scale(thrust, column(R[j], 2)))
            for c in range(3):
                i = CMD_AUX + c
                moments[j, c] = effective[i] + (lag[j, i] - effective[i]) * mean
        else:
            store(forces[j], 0, scale(thrust, vec(effective, CMD_AUX)))
        for c in range(CMD_F, top):  # y at the next sample: one exact step of τ ẏ = c − y
            lag[j, c] = effective[c] + (lag[j, c] - effective[c]) * alpha
    act_count[0] = k + 1


@njit(**PART)
def held_thrusts(ws):
    """The latest issued thrust vectors ``(u_1, u_2)`` (3-tuples, N)."""
    latest = ws.act_state[0]
    return vec(latest[0], CMD_U), vec(latest[1], CMD_U)
