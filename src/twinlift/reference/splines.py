"""References through waypoints: minimum-snap/jerk positions and waypoint attitudes."""

from __future__ import annotations

import functools
import math
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from twinlift.params import Direction, Frozen, Real, Vec3
from twinlift.reference._base import normalised_derivatives, strictly_increasing

#: minimised derivative -> its order r (the pieces have degree 2r − 1 and are C^(2r−2))
_MINIMISED_ORDER = {"jerk": 3, "snap": 4}


def _falling_factorials(degree: int, order: int) -> np.ndarray:
    """``F[k, m] = m!/(m−k)!`` (0 for m < k), k = 0..order, m = 0..degree."""
    f = np.zeros((order + 1, degree + 1))
    for k in range(order + 1):
        for m in range(k, degree + 1):
            f[k, m] = math.perm(m, k)
    return f


@functools.lru_cache(maxsize=64)
def _minimum_derivative_spline(times: tuple, points: tuple, start: tuple, end: tuple,
                               r: int) -> np.ndarray:
    """Coefficients of the minimiser of ``∫ |x^(r)|² dt`` through ``points`` at ``times``.

    The minimiser is a piecewise polynomial of degree ``D = 2r − 1`` (its Euler–Lagrange
    equation is ``x^(2r) = 0`` on each segment) with continuous derivatives up to ``2r − 2`` at
    the interior waypoints (the natural conditions of the free interior derivatives), and the
    boundary derivatives 1..r−1 prescribed (``start``, ``end``; zero when not given). Each
    segment ``i`` is written in its local time ``s = (t − t_i)/Δ_i ∈ [0, 1]``:
    ``p_i(s) = Σ_m a_im s^m``, so ``d^k x/dt^k = Δ_i^(−k) p_i^(k)(s)``. The conditions
    (2 interpolation rows per segment, ``2r − 2`` continuity rows per interior waypoint,
    ``r − 1`` rows per end) make a square system of size ``2r M`` that is solved once for the
    three axes. Returns ``a`` (M, D+1, 3).
    """
    t = np.asarray(times, dtype=float)
    w = np.asarray(points, dtype=float)
    n_seg = t.size - 1
    degree = 2 * r - 1
    n_coef = degree + 1
    dt = np.diff(t)
    fact = _falling_factorials(degree, 2 * r - 2)
    at_zero = np.zeros((2 * r - 1, n_coef))  # row k: p^(k)(0) = k! a_k
    for k in range(2 * r - 1):
        at_zero[k, k] = fact[k, k]
    at_one = fact  # row k: p^(k)(1) = Σ_m m!/(m−k)! a_m

    size = n_coef * n_seg
    A = np.zeros((size, size))
    b = np.zeros((size, 3))
    row = 0

    def block(i):
        return slice(i * n_coef, (i + 1) * n_coef)

    for i in range(n_seg):  # interpolation
        A[row, block(i)] = at_zero[0]
        b[row] = w[i]
        A[row + 1, block(i)] = at_one[0]
        b[row + 1] = w[i + 1]
        row += 2
    for i in range(1, n_seg):  # continuity of derivatives 1..2r−2, rows scaled by Δ_{i−1}^k
        for k in range(1, 2 * r - 1):
            A[row, block(i - 1)] = at_one[k]
            A[row, block(i)] = -((dt[i - 1] / dt[i]) ** k) * at_zero[k]
            row += 1
    for k in range(1, r):  # boundary derivatives
        A[row, block(0)] = at_zero[k]
        b[row] = dt[0] ** k * np.asarray(start[k - 1] if k <= len(start) else (0.0, 0.0, 0.0))
        row += 1
        A[row, block(n_seg - 1)] = at_one[k]
        b[row] = dt[-1] ** k * np.asarray(end[k - 1] if k <= len(end) else (0.0, 0.0, 0.0))
        row += 1
    assert row == size
    from scipy.linalg import solve

    coefficients = solve(A, b)
    coefficients.flags.writeable = False
    return coefficients.reshape(n_seg, n_coef, 3)


def _evaluate_piecewise(coefficients: np.ndarray, times: np.ndarray, t: np.ndarray, order: int,
                        start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Derivatives 0..order of the piecewise polynomial at ``t``: (n, order+1, 3).

    Before ``times[0]`` (after ``times[-1]``) the curve continues as the Taylor polynomial of its
    boundary values ``start`` (``end``), (r, 3): position and the prescribed derivatives.
    """
    n_seg, n_coef, _ = coefficients.shape
    degree = n_coef - 1
    out = np.zeros((t.size, order + 1, 3))
    segment = np.clip(np.searchsorted(times, t, side="right") - 1, 0, n_seg - 1)
    dt = np.diff(times)[segment]
    s = (t - times[segment]) / dt
    fact = _falling_factorials(degree, max(order, 0))
    powers = s[:, None] ** np.arange(n_coef)[None, :]  # (n, D+1)
    a = coefficients[segment]  # (n, D+1, 3)
    for k in range(min(order, degree) + 1):
        # p^(k)(s) = Σ_{m≥k} m!/(m−k)! a_m s^(m−k)
        weights = np.zeros((t.size, n_coef))
        weights[:, k:] = fact[k, k:] * powers[:, : n_coef - k]
        out[:, k] = np.einsum("nm,nmc->nc", weights, a) / dt[:, None] ** k
    for mask, origin, values in ((t < times[0], times[0], start), (t > times[-1], times[-1], end)):
        if not mask.any():
            continue
        tau = t[mask] - origin
        out[mask] = 0.0
        for k in range(min(order, values.shape[0] - 1) + 1):
            for j in range(k, values.shape[0]):  # d^k/dτ^k Σ_j v_j τ^j / j!
                out[mask, k] += values[j] * (tau ** (j - k) / math.factorial(j - k))[:, None]
    return out


def _boundary_values(point, derivatives, r: int) -> np.ndarray:
    """(r, 3): the point and its derivatives 1..r−1 (zero where not given)."""
    values = np.zeros((r, 3))
    values[0] = point
    for k, d in enumerate(derivatives[: r - 1], start=1):
        values[k] = d
    return values


class MinimumSnapPosition(Frozen):
    """Minimum-snap (or minimum-jerk) piecewise polynomial through rod-centre waypoints.

    ``x_d`` minimises ``∫ |x_d^(r)|² dt`` over ``[times[0], times[-1]]`` subject to
    ``x_d(times[i]) = waypoints[i]`` and the boundary derivatives 1..r−1 (velocity,
    acceleration and, for snap, jerk; zero unless given), with ``r = 4`` (snap) or ``3`` (jerk).
    The minimiser is a polynomial of degree ``2r − 1`` on each segment with continuous
    derivatives up to ``2r − 2`` at the waypoints: for snap, degree 7 and C⁶ (so the controller's
    snap and the 6th derivative of an exact attitude-layer feed-forward are continuous); for jerk,
    degree 5 and C⁴. Coefficients come from one linear solve (``scipy.linalg.solve``). Before the
    first and after the last time the curve continues as the Taylor polynomial of the boundary
    values (with zero boundary derivatives: it holds the end waypoint).
    """

    kind: Literal["minimum-snap"] = "minimum-snap"
    times: list[Real] = Field(min_length=2, description="waypoint times, s, strictly increasing")
    waypoints: list[Vec3] = Field(min_length=2, description="rod-centre positions, m")
    minimize: Literal["snap", "jerk"] = Field("snap", description="the derivative minimised")
    start_derivatives: list[Vec3] = Field(
        [], max_length=3, description="velocity m/s, acceleration m/s^2, jerk m/s^3 at times[0] "
        "(omitted ones are zero)")
    end_derivatives: list[Vec3] = Field(
        [], max_length=3, description="the same at times[-1]")

    @field_validator("times")
    @classmethod
    def _times_increase(cls, v):
        strictly_increasing("times", v)
        return v

    @model_validator(mode="after")
    def _consistent(self):
        if len(self.waypoints) != len(self.times):
            raise ValueError(f"waypoints and times need the same length (got {len(self.waypoints)} "
                             f"waypoints and {len(self.times)} times)")
        r = _MINIMISED_ORDER[self.minimize]
        for name in ("start_derivatives", "end_derivatives"):
            if len(getattr(self, name)) > r - 1:
                raise ValueError(f"{name}: minimum-{self.minimize} takes at most {r - 1} boundary "
                                 f"derivatives (got {len(getattr(self, name))})")
        return self

    @property
    def order(self) -> int:
        """``r``: 4 for snap, 3 for jerk."""
        return _MINIMISED_ORDER[self.minimize]

    def coefficients(self) -> np.ndarray:
        """(M, 2r, 3): coefficients of each segment in its local time ``s ∈ [0, 1]``."""
        return _minimum_derivative_spline(
            tuple(self.times), tuple(self.waypoints), tuple(self.start_derivatives),
            tuple(self.end_derivatives), self.order)

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        """``x_d`` and its derivatives 0..order at times ``t`` (n,): (n, order+1, 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        r = self.order
        return _evaluate_piecewise(
            self.coefficients(), np.asarray(self.times, dtype=float), t, order,
            _boundary_values(self.waypoints[0], self.start_derivatives, r),
            _boundary_values(self.waypoints[-1], self.end_derivatives, r))


#: the interpolating curve in R³ must stay this far from the origin for q̃ = c/|c| to be tame
_MIN_CHORD_NORM = 0.25


class WaypointAttitude(Frozen):
    """A desired rod direction through waypoints on S², smooth to the 6th derivative.

    ``q̃_r(t) = c(t)/|c(t)|``, where ``c`` is the minimum-snap curve in R³ (degree 7, C⁶, see
    :class:`MinimumSnapPosition`) through the unit ``directions`` at ``times``, with
    ``c'(times[0]) = start_angular_velocity × directions[0]`` (likewise at the end) and the
    higher boundary derivatives zero. The radial projection keeps ``q̃_r`` exactly unit, passes
    the waypoints exactly and is as smooth as ``c``: ω̃_r, ω̃_r', ω̃_r'', ω̃_r''' are continuous.
    Its derivatives are exact (Leibniz recursion for ``c = |c| q̃``). The rate between waypoints
    is not uniform (it is fastest where the chord is shortest); consecutive directions must be
    less than ~140° apart (the curve must stay away from the centre of the sphere) — add
    waypoints for larger turns. Before the first and after the last time the direction holds, or
    rotates uniformly at a given end angular velocity (matched up to the 3rd derivative; the 4th
    may jump there, as the snap of :class:`MinimumSnapPosition` may at its ends).
    """

    kind: Literal["waypoints"] = "waypoints"
    times: list[Real] = Field(min_length=2, description="waypoint times, s, strictly increasing")
    directions: list[Direction] = Field(min_length=2, description="rod directions (normalised)")
    start_angular_velocity: Vec3 = Field(
        (0.0, 0.0, 0.0), description="rad/s at times[0] (its part along the direction is dropped)")
    end_angular_velocity: Vec3 = Field((0.0, 0.0, 0.0), description="rad/s at times[-1]")

    @field_validator("times")
    @classmethod
    def _times_increase(cls, v):
        strictly_increasing("times", v)
        return v

    @model_validator(mode="after")
    def _consistent(self):
        if len(self.directions) != len(self.times):
            raise ValueError(f"directions and times need the same length (got "
                             f"{len(self.directions)} directions and {len(self.times)} times)")
        t = np.asarray(self.times, dtype=float)
        grid = np.concatenate([np.linspace(a, b, 65) for a, b in zip(t[:-1], t[1:], strict=True)])
        chord = np.linalg.norm(self._chord(grid, 0)[:, 0], axis=1)
        if chord.min() < _MIN_CHORD_NORM:
            k = int(np.searchsorted(t, grid[int(np.argmin(chord))], side="right")) - 1
            k = min(max(k, 0), t.size - 2)
            raise ValueError(f"directions[{k}] and directions[{k + 1}] are too far apart to "
                             f"interpolate smoothly (the turn between t = {t[k]} and t = "
                             f"{t[k + 1]} s nearly reverses the rod): add intermediate waypoints")
        return self

    def _units(self) -> np.ndarray:
        d = np.asarray(self.directions, dtype=float)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def _chord(self, t: np.ndarray, order: int) -> np.ndarray:
        """The curve ``c`` in R³ and its derivatives: (n, order+1, 3).

        At an end with angular velocity ``w`` (normal part ``w⊥``): ``c' = w⊥ × d``,
        ``c'' = 0``, ``c''' = 2|w⊥|² w⊥ × d``, so that ``c/|c|`` matches the uniform rotation
        that continues it up to the 3rd derivative.
        """
        d = self._units()
        ends = []
        for q0, w in ((d[0], self.start_angular_velocity), (d[-1], self.end_angular_velocity)):
            w = np.asarray(w, dtype=float)
            w = w - (w @ q0) * q0
            velocity = np.cross(w, q0)
            ends.append([velocity, np.zeros(3), 2.0 * (w @ w) * velocity])
        times = tuple(self.times)
        coefficients = _minimum_derivative_spline(
            times, tuple(map(tuple, d)), tuple(map(tuple, ends[0])), tuple(map(tuple, ends[1])), 4)
        return _evaluate_piecewise(coefficients, np.asarray(times, dtype=float), t, order,
                                   _boundary_values(d[0], ends[0], 4),
                                   _boundary_values(d[-1], ends[1], 4))

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        """``q̃_r`` and its derivatives 0..order at times ``t`` (n,): (n, order+1, 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = normalised_derivatives(self._chord(t, order))
        # outside [times[0], times[-1]]: uniform rotation at the end angular velocity (exact)
        for mask, origin, q0, w in ((t < self.times[0], self.times[0], self._units()[0],
                                     self.start_angular_velocity),
                                    (t > self.times[-1], self.times[-1], self._units()[-1],
                                     self.end_angular_velocity)):
            if mask.any():
                out[mask] = _uniform_rotation(q0, np.asarray(w, dtype=float), t[mask] - origin,
                                              order)
        return out


def _uniform_rotation(q0: np.ndarray, w: np.ndarray, tau: np.ndarray, order: int) -> np.ndarray:
    """``Rot(ŵ, |w⊥| τ) q0`` and its derivatives, with ``w⊥`` the part of ``w`` normal to ``q0``."""
    w = w - (w @ q0) * q0
    rate = float(np.linalg.norm(w))
    out = np.zeros((tau.size, order + 1, 3))
    if rate == 0.0:
        out[:, 0] = q0
        return out
    axis = w / rate
    sin_part = np.cross(axis, q0)  # q0 ⟂ axis: q(τ) = q0 cos(ωτ) + (a × q0) sin(ωτ)
    for k in range(order + 1):
        phase = rate * tau + k * math.pi / 2
        out[:, k] = rate**k * (np.cos(phase)[:, None] * q0 + np.sin(phase)[:, None] * sin_part)
    return out
