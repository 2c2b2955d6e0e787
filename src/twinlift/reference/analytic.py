"""Analytic references: Lissajous, sums of sines, setpoint, constant and rotating attitude."""

from __future__ import annotations

from typing import Literal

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
