"""Desired rod trajectories with analytic derivatives (``docs/equations.md`` §4, "Desired inputs").

A position reference gives ``x_d(t)`` and its derivatives up to any order (the controller needs
the 4th, the snap; the 6th stays available for an exact attitude-layer feed-forward). An attitude
reference gives the unit curve ``q̃_r(t)`` and its derivatives up to the 4th.

Every reference is a frozen, validated model with ``evaluate(t, order) -> (n, order+1, 3)``;
:func:`sample_reference` samples both on the simulation's time grid *before* the loop
(DESIGN.md, data flow), so any source runs at full speed inside the kernel.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from numba import njit
from pydantic import Field, model_validator

from twinlift.params import Direction, Frozen, Real, Vec3

# --------------------------------------------------------------------------------------------
# position references
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _accumulate_sines(amplitude, omega, phase, t, out):
    """``out[i, k, a] += d^k/dt^k A_a sin(ω_a t_i + φ_a)`` for k < out.shape[1] (compiled loop).

    The k-th derivative is ``A ω^k sin(ω t + φ + kπ/2)``; the quarter-turn shifts are applied by
    cycling through (sin, cos, −sin, −cos) so that no rounding is added.
    """
    n_orders = out.shape[1]
    for a in range(amplitude.size):
        if amplitude[a] == 0.0:
            continue
        for i in range(t.size):
            arg = omega[a] * t[i] + phase[a]
            s = np.sin(arg)
            c = np.cos(arg)
            coefficient = amplitude[a]
            for k in range(n_orders):
                sign = 1.0 if k % 4 < 2 else -1.0
                out[i, k, a] += sign * coefficient * (s if k % 2 == 0 else c)
                coefficient *= omega[a]


def _sine_derivatives(amplitude, omega, phase, t, order, out=None):
    """Derivatives 0..order of ``A sin(ω t + φ)`` per component: (n, order+1, m).

    ``amplitude``, ``omega``, ``phase``: (m,); ``t``: (n,). Accumulates into ``out`` when given.
    """
    amplitude, omega, phase = (np.ascontiguousarray(v, dtype=float) for v in
                               (amplitude, omega, phase))
    t = np.ascontiguousarray(t, dtype=float)
    if out is None:
        out = np.zeros((t.size, order + 1, amplitude.size))
    _accumulate_sines(amplitude, omega, phase, t, out)
    return out


class LissajousPosition(Frozen):
    """``x_d,i(t) = offset_i + amplitude_i sin(angular_frequency_i t + phase_i)`` per axis i.

    The paper's curve ``(1.2 sin 0.4πt, 4.2 cos 0.2πt, −0.5)`` is amplitude (1.2, 4.2, 0),
    angular_frequency (0.4π, 0.2π, 0) rad/s, phase (0, π/2, 0) rad, offset (0, 0, −0.5) m.
    """

    kind: Literal["lissajous"] = "lissajous"
    amplitude: Vec3 = Field(description="m")
    angular_frequency: Vec3 = Field(description="rad/s")
    phase: Vec3 = Field((0.0, 0.0, 0.0), description="rad")
    offset: Vec3 = Field((0.0, 0.0, 0.0), description="m")

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        """``x_d`` and its derivatives at times ``t`` (n,): (n, order+1, 3), m/s^k."""
        t = np.asarray(t, dtype=float)
        out = _sine_derivatives(np.array(self.amplitude), np.array(self.angular_frequency),
                                np.array(self.phase), t, order)
        out[:, 0] += np.array(self.offset)
        return out


class SinesPosition(Frozen):
    """A sum of sines per axis: ``x_d,i(t) = offset_i + Σ_k A_ki sin(ω_ki t + φ_ki)``."""

    kind: Literal["sines"] = "sines"
    amplitude: list[Vec3] = Field(min_length=1, description="(K, 3) m")
    angular_frequency: list[Vec3] = Field(min_length=1, description="(K, 3) rad/s")
    phase: list[Vec3] = Field(min_length=1, description="(K, 3) rad")
    offset: Vec3 = Field((0.0, 0.0, 0.0), description="m")

    @model_validator(mode="after")
    def _same_number_of_terms(self):
        if not len(self.amplitude) == len(self.angular_frequency) == len(self.phase):
            raise ValueError("amplitude, angular_frequency and phase need the same number of terms "
                             f"(got {len(self.amplitude)}, {len(self.angular_frequency)}, "
                             f"{len(self.phase)})")
        return self

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        """``x_d`` and its derivatives at times ``t`` (n,): (n, order+1, 3)."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, order + 1, 3))
        for a, w, p in zip(self.amplitude, self.angular_frequency, self.phase, strict=True):
            _sine_derivatives(np.array(a), np.array(w), np.array(p), t, order, out)
        out[:, 0] += np.array(self.offset)
        return out


class SetpointPosition(Frozen):
    """Hover at a fixed point: ``x_d(t) = position``, all derivatives zero."""

    kind: Literal["setpoint"] = "setpoint"
    position: Vec3 = Field(description="m")

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, order + 1, 3))
        out[:, 0] = np.array(self.position)
        return out


# PositionReference: the discriminated union is at the end of this module (after every kind)

# --------------------------------------------------------------------------------------------
# attitude references (unit curves on S²)
# --------------------------------------------------------------------------------------------


class ConstantAttitude(Frozen):
    """A constant desired rod direction (normalised); ``ω̃_r`` and its derivatives vanish."""

    kind: Literal["constant"] = "constant"
    direction: Direction

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, order + 1, 3))
        d = np.array(self.direction)
        out[:, 0] = d / np.linalg.norm(d)
        return out


def _angle_power_derivatives(theta_derivs: np.ndarray) -> np.ndarray:
    """Derivatives 0..4 of ``exp(i θ(t))`` divided by ``exp(i θ)``: complex (n, 5).

    With ``x_k = i θ^(k)``: ``P1 = x1``, ``P2 = x2 + x1²``, ``P3 = x3 + 3x1x2 + x1³``,
    ``P4 = x4 + 4x1x3 + 3x2² + 6x1²x2 + x1⁴`` (complete Bell polynomials, Faà di Bruno).
    """
    x1, x2, x3, x4 = (1j * theta_derivs[:, k] for k in range(1, 5))
    ones = np.ones_like(x1)
    return np.stack([
        ones,
        x1,
        x2 + x1**2,
        x3 + 3 * x1 * x2 + x1**3,
        x4 + 4 * x1 * x3 + 3 * x2**2 + 6 * x1**2 * x2 + x1**4,
    ], axis=1)


class RotatingAttitude(Frozen):
    """``q̃_r(t) = Rot(axis, θ(t)) initial`` with ``θ(t) = angle + rate t + A sin(ν t + φ)``.

    Rodrigues: ``q̃ = a(a·q0) + (q0 − a(a·q0)) cos θ + (a × q0) sin θ`` for the unit axis ``a``
    and unit ``q0`` (both normalised here). A uniform rotation has ``wobble_amplitude = 0``.
    """

    kind: Literal["rotating"] = "rotating"
    axis: Direction
    initial: Direction = Field(description="q̃_r at θ = 0 (normalised)")
    angle: Real = Field(0.0, description="θ at t = 0, rad")
    rate: Real = Field(0.0, description="rad/s")
    wobble_amplitude: Real = Field(0.0, description="A, rad")
    wobble_frequency: Real = Field(0.0, description="ν, rad/s")
    wobble_phase: Real = Field(0.0, description="φ, rad")

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        if order > 4:
            raise ValueError("attitude references provide derivatives up to the 4th")
        t = np.asarray(t, dtype=float)
        a = np.array(self.axis) / np.linalg.norm(self.axis)
        q0 = np.array(self.initial) / np.linalg.norm(self.initial)
        along = a * (a @ q0)
        cos_part = q0 - along
        sin_part = np.cross(a, q0)
        wobble = _sine_derivatives(np.array([self.wobble_amplitude]),
                                   np.array([self.wobble_frequency]),
                                   np.array([self.wobble_phase]), t, 4)[:, :, 0]
        theta = wobble.copy()
        theta[:, 0] += self.angle + self.rate * t
        theta[:, 1] += self.rate
        rotor = _angle_power_derivatives(theta) * np.exp(1j * theta[:, :1])  # d^k e^{iθ}
        out = rotor.real[:, :, None] * cos_part + rotor.imag[:, :, None] * sin_part
        out[:, 0] += along
        return out[:, : order + 1]


# AttitudeReference and Reference: at the end of this module (after every kind)


def sample_reference(reference: Reference, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sample ``x_d`` and ``q̃_r`` with derivatives 0..4 on the grid ``t`` (n,).

    Returns ``(xd, qd)``, each (n, 5, 3) C-contiguous float64, the layout the kernels read.
    """
    xd = np.ascontiguousarray(reference.position.evaluate(t, 4))
    qd = np.ascontiguousarray(reference.attitude.evaluate(t, 4))
    return xd, qd


# ============================================================================================
# references through waypoints and from data (issue 6)
# ============================================================================================
# Imports of this section stay here, beside the code that needs them (the head of the module
# belongs to the analytic references).
import functools  # noqa: E402
import math  # noqa: E402
from pathlib import Path  # noqa: E402

from pydantic import field_validator  # noqa: E402

from twinlift.params import NonNegativeReal  # noqa: E402

#: minimised derivative -> its order r (the pieces have degree 2r − 1 and are C^(2r−2))
_MINIMISED_ORDER = {"jerk": 3, "snap": 4}


def _strictly_increasing(name: str, times) -> None:
    steps = np.diff(np.asarray(times, dtype=float))
    if steps.size and not np.all(steps > 0.0):
        k = int(np.argmax(~(steps > 0.0)))
        raise ValueError(f"{name} must be strictly increasing: {name}[{k}] = {times[k]} is "
                         f"followed by {name}[{k + 1}] = {times[k + 1]}")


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
        _strictly_increasing("times", v)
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


def _normalised_derivatives(c: np.ndarray) -> np.ndarray:
    """Derivatives 0..K of ``n = c/|c|`` from those of ``c`` (n, K+1, 3), exactly.

    With ``ρ = |c|``: ``(ρ²)^(k) = Σ_j C(k,j) c^(j)·c^(k−j)`` gives
    ``ρ^(k) = [(c·c)^(k) − Σ_{j=1}^{k−1} C(k,j) ρ^(j) ρ^(k−j)] / (2ρ)``, and ``c = ρ n`` gives
    ``n^(k) = [c^(k) − Σ_{j=1}^{k} C(k,j) ρ^(j) n^(k−j)] / ρ`` (Leibniz).
    """
    K = c.shape[1] - 1
    rho = np.zeros(c.shape[:2])
    rho[:, 0] = np.linalg.norm(c[:, 0], axis=1)
    n = np.zeros_like(c)
    n[:, 0] = c[:, 0] / rho[:, :1]
    for k in range(1, K + 1):
        cc = sum(math.comb(k, j) * np.einsum("ni,ni->n", c[:, j], c[:, k - j])
                 for j in range(k + 1))
        cross = sum((math.comb(k, j) * rho[:, j] * rho[:, k - j] for j in range(1, k)),
                    np.zeros(c.shape[0]))
        rho[:, k] = (cc - cross) / (2.0 * rho[:, 0])
        acc = c[:, k].copy()
        for j in range(1, k + 1):
            acc -= math.comb(k, j) * rho[:, j, None] * n[:, k - j]
        n[:, k] = acc / rho[:, :1]
    return n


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
        _strictly_increasing("times", v)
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
        out = _normalised_derivatives(self._chord(t, order))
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


# --------------------------------------------------------------------------------------------
# references read from a CSV file
# --------------------------------------------------------------------------------------------

_CSV_ALIASES = {"time": "t", "t": "t", "x": "x", "y": "y", "z": "z", "qx": "qx", "qy": "qy",
                "qz": "qz"}
#: degree of the smoothing splines (FITPACK's highest): derivatives 0..4 continuous
_SPLINE_DEGREE = 5


def _column_key(name: str) -> str:
    """``"x (m)"``, ``"X [m]"``, ``" x "`` -> ``"x"``: the name without its unit."""
    key = name.strip().lower()
    for opener in ("(", "["):
        if opener in key:
            key = key[: key.index(opener)].strip()
    return _CSV_ALIASES.get(key, key)


def read_trajectory_csv(path: str | Path, columns: tuple[str, ...]) -> np.ndarray:
    """Rows ``(t, *columns)`` of a CSV file with a header row: (n, 1+len(columns)).

    The header names the columns; a unit in parentheses or brackets is ignored
    (``t (s), x (m), y (m), z (m), qx, qy, qz``), ``time`` is accepted for ``t``, and lines
    starting with ``#`` are comments. Times must be strictly increasing. Errors are
    ``ValueError`` naming the file, the line or the column.
    """
    import csv

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path = '{path}': no such file (relative paths are resolved against the "
                         f"working directory, {Path.cwd()})")
    with path.open(newline="") as f:
        lines = [(i, row) for i, row in enumerate(csv.reader(f), start=1)
                 if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"path = '{path}': the file is empty (a header row t, x, y, z, ... and "
                         "data rows are expected)")
    header_line, header = lines[0]
    keys = [_column_key(c) for c in header]
    index = {}
    for name in ("t", *columns):
        if name not in keys:
            raise ValueError(f"path = '{path}': no column '{name}' in the header (line "
                             f"{header_line}: {', '.join(c.strip() for c in header)}); expected "
                             f"t, {', '.join(columns)}")
        index[name] = keys.index(name)
    rows = []
    for number, row in lines[1:]:
        try:
            rows.append([float(row[index[name]]) for name in ("t", *columns)])
        except (ValueError, IndexError):
            raise ValueError(f"path = '{path}', line {number}: expected numbers in the columns "
                             f"t, {', '.join(columns)}; got {','.join(row)!r}") from None
    data = np.array(rows, dtype=float).reshape(-1, 1 + len(columns))
    if data.shape[0] < _SPLINE_DEGREE + 3:
        raise ValueError(f"path = '{path}': {data.shape[0]} data rows; at least "
                         f"{_SPLINE_DEGREE + 3} are needed to fit a smoothing spline")
    if not np.all(np.isfinite(data)):
        bad = int(np.argmax(~np.all(np.isfinite(data), axis=1)))
        raise ValueError(f"path = '{path}', line {lines[1 + bad][0]}: non-finite value")
    steps = np.diff(data[:, 0])
    if not np.all(steps > 0.0):
        k = int(np.argmax(~(steps > 0.0)))
        raise ValueError(f"path = '{path}', line {lines[2 + k][0]}: time {data[k + 1, 0]} does not "
                         f"increase (previous {data[k, 0]}); times must be strictly increasing")
    return data


def _noise_estimate(y: np.ndarray) -> float:
    """Robust standard deviation of the noise in smooth, finely sampled data.

    For white noise of deviation σ, 6th differences have deviation σ √924 (``C(12, 6)``), while
    those of the smooth part scale with h⁶; the median absolute deviation makes the estimate
    robust to outliers.
    """
    d6 = np.diff(y, 6)
    if d6.size == 0:
        return 0.0
    return float(np.median(np.abs(d6 - np.median(d6))) / 0.6745 / math.sqrt(924.0))


@functools.lru_cache(maxsize=16)
def _smoothing_splines(samples: tuple, noise: float | None) -> tuple:
    """One quintic smoothing spline per data column (``scipy.interpolate.UnivariateSpline``)."""
    from scipy.interpolate import UnivariateSpline

    data = np.asarray(samples, dtype=float)
    t = data[:, 0]
    splines = []
    for column in data[:, 1:].T:
        sigma = _noise_estimate(column) if noise is None else noise
        if sigma <= 1e-10 * max(1.0, float(np.abs(column).max())):
            sigma = 0.0  # exact to rounding (e.g. exported from a run): interpolate
        splines.append(UnivariateSpline(t, column, k=_SPLINE_DEGREE, s=t.size * sigma**2))
    return tuple(splines)


def _evaluate_splines(splines, t_data_range, t: np.ndarray, order: int) -> np.ndarray:
    """Spline values and derivatives (n, order+1, m); held constant outside the data's range."""
    t0, t1 = t_data_range
    inside = (t >= t0) & (t <= t1)
    tc = np.clip(t, t0, t1)
    out = np.zeros((t.size, order + 1, len(splines)))
    for i, spline in enumerate(splines):
        out[:, 0, i] = spline(tc)
        for k in range(1, min(order, _SPLINE_DEGREE) + 1):
            out[:, k, i] = np.where(inside, spline(tc, nu=k), 0.0)
    return out


def _with_samples(data, columns: tuple[str, ...]):
    """Before-validator: read ``path`` into ``samples`` unless the samples are already there."""
    if isinstance(data, dict) and data.get("samples") is None and isinstance(data.get("path"), str):
        data = {**data, "samples": read_trajectory_csv(data["path"], columns).tolist()}
    return data


_CSV_NOISE_DOC = ("m (position) or 1 (direction): standard deviation of the measurement noise; "
                  "the spline's residual sum of squares is n noise^2; 0 interpolates; omitted: "
                  "estimated from 6th differences")


class CsvPosition(Frozen):
    """A rod-centre trajectory read from a CSV file (columns ``t, x, y, z``), **approximate**.

    Each coordinate is fitted by a quintic smoothing spline (SciPy ``UnivariateSpline``, k = 5)
    and differentiated: derivatives up to the 4th are continuous (the 5th is piecewise constant,
    higher ones zero). Derivatives of fitted data are estimates: their accuracy depends on the
    sampling rate and the noise, so the exact error dynamics of the controller hold only up to
    the fit's error. Outside the data's time range the trajectory holds the end point.

    The rows are read when the reference is validated and kept in ``samples``, so a scenario
    written back (and a run archive) carries its data and no longer needs the file.
    """

    kind: Literal["csv"] = "csv"
    path: str = Field(description="CSV file with a header row t, x, y, z (units in brackets "
                      "ignored); relative to the working directory")
    noise: NonNegativeReal | None = Field(None, description=_CSV_NOISE_DOC)
    samples: list[tuple[Real, Real, Real, Real]] | None = Field(
        None, description="rows (t s, x m, y m, z m) read from path")

    @model_validator(mode="before")
    @classmethod
    def _read(cls, data):
        return _with_samples(data, ("x", "y", "z"))

    @model_validator(mode="after")
    def _check_samples(self):
        _check_rows("samples", self.samples)
        return self

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        """``x_d`` and its derivatives (fitted) at times ``t`` (n,): (n, order+1, 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        splines = _smoothing_splines(tuple(self.samples), self.noise)
        return _evaluate_splines(splines, (self.samples[0][0], self.samples[-1][0]), t, order)


class CsvAttitude(Frozen):
    """A desired rod direction read from a CSV file (columns ``t, qx, qy, qz``), **approximate**.

    Each component of the (normalised) direction is fitted by a quintic smoothing spline and the
    fit is projected back onto the sphere, ``q̃_r = c/|c|``, with exact derivatives of the
    projection (as in :class:`WaypointAttitude`): ``q̃_r`` is exactly unit, its derivatives up to
    the 4th are continuous, and they are estimates of the data's. The same file may hold the
    position columns (see :class:`CsvPosition`).
    """

    kind: Literal["csv"] = "csv"
    path: str = Field(description="CSV file with a header row t, qx, qy, qz; relative to the "
                      "working directory")
    noise: NonNegativeReal | None = Field(None, description=_CSV_NOISE_DOC)
    samples: list[tuple[Real, Real, Real, Real]] | None = Field(
        None, description="rows (t s, qx, qy, qz) read from path")

    @model_validator(mode="before")
    @classmethod
    def _read(cls, data):
        return _with_samples(data, ("qx", "qy", "qz"))

    @model_validator(mode="after")
    def _check_samples(self):
        _check_rows("samples", self.samples)
        norms = np.linalg.norm(np.asarray(self.samples, dtype=float)[:, 1:], axis=1)
        if norms.min() == 0.0:
            raise ValueError(f"samples[{int(np.argmin(norms))}]: the direction (qx, qy, qz) is "
                             "zero")
        return self

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        """``q̃_r`` and its derivatives (fitted, exactly unit) at times ``t`` (n,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        data = np.asarray(self.samples, dtype=float)
        data[:, 1:] /= np.linalg.norm(data[:, 1:], axis=1, keepdims=True)
        splines = _smoothing_splines(tuple(map(tuple, data)), self.noise)
        chord = _evaluate_splines(splines, (data[0, 0], data[-1, 0]), t, order)
        return _normalised_derivatives(chord)


def _check_rows(name: str, rows) -> None:
    if rows is None:
        raise ValueError(f"{name}: give path (a CSV file) or the samples themselves")
    if len(rows) < _SPLINE_DEGREE + 3:
        raise ValueError(f"{name}: {len(rows)} rows; at least {_SPLINE_DEGREE + 3} are needed")
    _strictly_increasing(f"{name} times", [row[0] for row in rows])


# --------------------------------------------------------------------------------------------
# the discriminated unions: the key ``kind`` selects the class
# --------------------------------------------------------------------------------------------

PositionReference = Annotated[LissajousPosition | SinesPosition | SetpointPosition
                              | MinimumSnapPosition | CsvPosition, Field(discriminator="kind")]

AttitudeReference = Annotated[ConstantAttitude | RotatingAttitude | WaypointAttitude | CsvAttitude,
                              Field(discriminator="kind")]


class Reference(Frozen):
    """The desired rod motion: centre position and direction."""

    position: PositionReference
    attitude: AttitudeReference
