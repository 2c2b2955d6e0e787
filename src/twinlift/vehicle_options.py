"""The vehicle between the controller and the plant: ``[vehicle]``, ``[sensors]``, ``[estimator]``.

Three validated, frozen tables of a scenario (``docs/vehicle.md``; all off by default, and then
the paper's ideal loop bit for bit), each of which writes its slots of the (VEH_SIZE,) vehicle
array the kernels read (``twinlift.layout``, ``V_*``).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from twinlift.layout import SENSOR_CHANNELS
from twinlift.params import Frozen, NonNegativeReal, PositiveReal


class RotorOptions(Frozen):
    """Four rotors in an X or + layout, with control allocation (``docs/vehicle.md``).

    Rotor ``i`` (i = 0..3) sits at ``l (cos θ_i, sin θ_i, 0)`` in the body frame, θ_i = 45°,
    135°, 225°, 315° (``x``) or 0°, 90°, 180°, 270° (``+``); it pushes ``k_f ω_i² e3`` and,
    spinning clockwise seen from above for even ``i`` and anticlockwise for odd ``i``, turns the
    body by ``σ_i k_m ω_i² e3`` (σ = +1, −1, +1, −1). So ``(f, M) = A (ω_i²)`` with the rows
    ``k_f (1, 1, 1, 1)``, ``k_f l sin θ_i``, ``−k_f l cos θ_i`` and ``k_m σ_i``. Needs the
    attitude layer (the moments are its output). A command beyond the rotors' speeds is
    allocated by ``priority`` (:func:`twinlift.engine.vehicle.allocate`).
    """

    layout: Literal["x", "+"] = Field("x", description="x or +")
    arm_length: PositiveReal = Field(..., description="m; body centre to rotor axis")
    thrust_coefficient: PositiveReal = Field(..., description="N/(rad/s)^2; k_f")
    drag_coefficient: PositiveReal = Field(..., description="N m/(rad/s)^2; k_m")
    speed_min: NonNegativeReal = Field(0.0, description="rad/s; smallest rotor speed")
    speed_max: PositiveReal = Field(..., description="rad/s; largest rotor speed")
    priority: Literal["thrust", "attitude"] = Field(
        "thrust", description="what a saturated allocation keeps first: thrust (then roll and "
                              "pitch) or attitude (roll and pitch, then thrust); yaw is last")

    @model_validator(mode="after")
    def _speeds_fit(self):
        if not self.speed_min < self.speed_max:
            raise ValueError(f"speed_min = {self.speed_min!r} must be below speed_max = "
                             f"{self.speed_max!r}")
        return self

    def angles(self) -> np.ndarray:
        """(4,) rad: the rotors' azimuths θ_i in the body frame."""
        first = math.pi / 4 if self.layout == "x" else 0.0
        return first + np.arange(4) * (math.pi / 2)

    def mixer(self) -> np.ndarray:
        """(4, 4) ``A``: ``(f, M_x, M_y, M_z) = A @ ω²`` (N, N m; ω² in (rad/s)²)."""
        theta = self.angles()
        k_f, k_m, arm = self.thrust_coefficient, self.drag_coefficient, self.arm_length
        spin = np.array([1.0, -1.0, 1.0, -1.0])
        return np.array([k_f * np.ones(4), k_f * arm * np.sin(theta), -k_f * arm * np.cos(theta),
                         k_m * spin])

    def fill(self, out: np.ndarray) -> None:
        """Write the ``V_ROTOR_*`` slots of a (VEH_SIZE,) vehicle array."""
        from twinlift.layout import (
            V_ROTOR_ALLOC,
            V_ROTOR_ATTITUDE_FIRST,
            V_ROTOR_MIX,
            V_ROTOR_ON,
            V_ROTOR_S_MAX,
            V_ROTOR_S_MIN,
        )

        mix = self.mixer()
        out[V_ROTOR_ON] = 1.0
        out[V_ROTOR_S_MIN] = self.speed_min**2
        out[V_ROTOR_S_MAX] = self.speed_max**2
        out[V_ROTOR_MIX:V_ROTOR_MIX + 16] = mix.ravel()
        out[V_ROTOR_ALLOC:V_ROTOR_ALLOC + 16] = np.linalg.inv(mix).ravel()
        out[V_ROTOR_ATTITUDE_FIRST] = 1.0 if self.priority == "attitude" else 0.0


class VehicleOptions(Frozen):
    """The vehicle between the controller and the plant (``docs/vehicle.md``; all off by
    default: the paper's ideal vehicle, bit for bit).

    The path of a command: limits (tilt of the thrust vector, thrust magnitude, body moments) →
    optionally allocation to four rotors, saturated per rotor → the controller's own rate
    (commands held between updates) → a transport delay → a first-order motor lag on the
    thrust magnitude (and, with the attitude layer, the moments). Any of them makes the run
    hold the applied inputs over each plant step, so the integrator must be ``euler`` or
    ``rk4-zoh``.
    """

    thrust_min: NonNegativeReal = Field(0.0, description="N; smallest thrust magnitude")
    thrust_max: PositiveReal | None = Field(None, description="N; largest thrust magnitude")
    max_tilt: PositiveReal | None = Field(
        None, description="rad; largest angle of the commanded thrust from e3 (<= pi/2)")
    moment_max: tuple[PositiveReal, PositiveReal, PositiveReal] | None = Field(
        None, description="N m; body-moment limit per axis (attitude layer)")
    motor_time_constant: NonNegativeReal = Field(
        0.0, description="s; first-order lag of thrust (and moments), 0: none")
    control_rate: PositiveReal | None = Field(
        None, description="Hz; controller update rate, a divisor of 1/solver.dt (none: every "
                          "step)")
    delay: NonNegativeReal = Field(
        0.0, description="s; computation/transport delay, a multiple of solver.dt")
    rotors: RotorOptions | None = Field(
        None, description="four rotors with control allocation (attitude layer); none: the "
                          "thrust and moments are applied as commanded")

    @model_validator(mode="after")
    def _limits_fit(self):
        if self.thrust_max is not None and not self.thrust_min < self.thrust_max:
            raise ValueError(f"thrust_min = {self.thrust_min!r} must be below thrust_max = "
                             f"{self.thrust_max!r}")
        if self.max_tilt is not None and self.max_tilt > math.pi / 2:
            raise ValueError(f"max_tilt = {self.max_tilt!r} rad: allowed (0, pi/2]")
        return self

    @property
    def active(self) -> bool:
        """Whether any option differs from the ideal vehicle."""
        return self != VehicleOptions()

    def control_steps(self, dt: float) -> int:
        """Plant steps per controller update (``1/(control_rate dt)``, checked integer)."""
        if self.control_rate is None:
            return 1
        return _whole_steps(1.0 / self.control_rate, dt, "vehicle.control_rate",
                            self.control_rate, "Hz", "1/solver.dt divided by a whole number")

    def delay_steps(self, dt: float) -> int:
        """Plant steps of the delay (``delay/dt``, checked integer)."""
        return _whole_steps(self.delay, dt, "vehicle.delay", self.delay, "s",
                            "a whole multiple of solver.dt", zero=True)

    def to_array(self, dt: float) -> np.ndarray:
        """(VEH_SIZE,) kernel options for plant step ``dt`` (s) (layout of twinlift.layout)."""
        from twinlift.layout import (
            V_ALPHA,
            V_DELAY_STEPS,
            V_F_MAX,
            V_F_MIN,
            V_LAG_MEAN,
            V_M_MAX,
            V_ON,
            V_RATE_STEPS,
            V_TILT_COS,
            V_TILT_SIN,
            VEH_SIZE,
        )

        out = np.zeros(VEH_SIZE)
        out[V_ON] = 1.0 if self.active else 0.0
        out[V_F_MIN] = self.thrust_min
        out[V_F_MAX] = np.inf if self.thrust_max is None else self.thrust_max
        if self.max_tilt is None:  # cos = -1: every direction is within the "limit"
            out[V_TILT_COS], out[V_TILT_SIN] = -1.0, 0.0
        else:
            out[V_TILT_COS], out[V_TILT_SIN] = math.cos(self.max_tilt), math.sin(self.max_tilt)
        out[V_M_MAX:V_M_MAX + 3] = np.inf if self.moment_max is None else self.moment_max
        tau = self.motor_time_constant
        out[V_ALPHA] = math.exp(-dt / tau) if tau > 0.0 else 0.0
        # (τ/h)(1 − e^{−h/τ}) without cancellation: −expm1(−x)/x, x = h/τ
        out[V_LAG_MEAN] = -math.expm1(-dt / tau) * tau / dt if tau > 0.0 else 0.0
        out[V_RATE_STEPS] = self.control_steps(dt)
        out[V_DELAY_STEPS] = self.delay_steps(dt)
        if self.rotors is not None:
            self.rotors.fill(out)
        return out


class SensorChannel(Frozen):
    """One measured quantity: white noise (a new Gaussian draw at every control instant) and
    a constant bias (one Gaussian draw per run), each given by its standard deviation."""

    noise: NonNegativeReal = Field(0.0, description="std of the white noise per axis")
    bias: NonNegativeReal = Field(0.0, description="std of the constant bias per axis")


class SensorOptions(Frozen):
    """What the controller measures (``docs/vehicle.md``; all exact by default, bit for bit).

    At each control instant the control law sees the reduced state with seeded Gaussian errors
    per axis: rod centre position (m) and velocity (m/s); rod and cable directions, each turned
    by a small random rotation (rad per tangent axis); rod and cable angular velocities (rad/s,
    kept tangent). With the attitude layer its controller sees each quadrotor's attitude turned
    by a small random body-frame rotation (rad per axis) and its body rates with noise (rad/s);
    without the layer these two channels have nothing to act on. The recorded error norms stay
    those of the true state. Needs the held inputs of the vehicle path (``euler`` or
    ``rk4-zoh``).
    """

    position: SensorChannel = Field(SensorChannel(), description="rod centre x_r, m")
    velocity: SensorChannel = Field(SensorChannel(), description="rod centre velocity v_r, m/s")
    rod_direction: SensorChannel = Field(SensorChannel(), description="rod direction q_r, rad")
    rod_rate: SensorChannel = Field(SensorChannel(), description="rod angular velocity, rad/s")
    cable_direction: SensorChannel = Field(SensorChannel(),
                                           description="cable directions q_1, q_2, rad")
    cable_rate: SensorChannel = Field(SensorChannel(),
                                      description="cable angular velocities, rad/s")
    attitude: SensorChannel = Field(SensorChannel(),
                                    description="quadrotor attitudes R_j (attitude layer), rad")
    body_rate: SensorChannel = Field(SensorChannel(),
                                     description="quadrotor body rates Omega_j (attitude layer), "
                                                 "rad/s")
    seed: int = Field(0, ge=0, lt=2**53, description="seed of the measurement noise and bias")

    @property
    def active(self) -> bool:
        """Whether any channel has noise or bias."""
        return any(getattr(self, name) != SensorChannel() for name in SENSOR_CHANNELS)

    def fill(self, out: np.ndarray) -> None:
        """Write the ``V_SENSE_*`` slots of a (VEH_SIZE,) vehicle array."""
        from twinlift.layout import V_BIAS, V_NOISE, V_SENSE_ON, V_SENSE_SEED

        out[V_SENSE_ON] = 1.0 if self.active else 0.0
        for i, name in enumerate(SENSOR_CHANNELS):
            out[V_NOISE + i] = getattr(self, name).noise
            out[V_BIAS + i] = getattr(self, name).bias
        out[V_SENSE_SEED] = float(self.seed)


def _whole_steps(interval: float, dt: float, field: str, value: float, unit: str,
                 allowed: str, zero: bool = False) -> int:
    """``interval/dt`` as an int when it is one to 1e-9 (relative), else ValueError naming
    ``field`` (the scenario's validator reports it as a ScenarioError)."""
    steps = interval / dt
    whole = round(steps)
    if abs(steps - whole) > 1e-9 * max(1.0, steps) or (whole < 1 and not zero):
        raise ValueError(f"{field} = {value!r} {unit} gives {steps:.6g} plant steps (solver.dt "
                         f"= {dt!r} s); allowed: {allowed}")
    return int(whole)


class EstimatorOptions(Frozen):
    """What stands between the measurement and the control law (``docs/vehicle.md``).

    ``none``: the law sees the measurement. ``kalman``: a steady-state Kalman filter at the
    control rate on each (position-like, rate-like) pair of the reduced state: the rod centre
    and its velocity, the rod direction and its angular velocity, each cable direction and its
    angular velocity. The model is kinematic (constant rate between control instants, driven
    by white acceleration of intensity ``acceleration_noise²`` for the rod centre and
    ``angular_acceleration_noise²`` for the directions); the directions are predicted and
    corrected on the sphere (``engine/estimator.py``). The measurement noise is the white
    noise of ``[sensors]`` (a bias is not estimated). The gains are the Riccati solution's.
    """

    kind: Literal["none", "kalman"] = Field("none", description="none or kalman")
    acceleration_noise: PositiveReal = Field(
        0.3, description="m/s^2/sqrt(Hz); the white acceleration the rod centre's model allows")
    angular_acceleration_noise: PositiveReal = Field(
        1.0, description="rad/s^2/sqrt(Hz); the same for the rod and cable directions")

    @property
    def active(self) -> bool:
        """Whether a filter runs."""
        return self.kind != "none"

    def gains(self, sensors: SensorOptions, h: float) -> np.ndarray:
        """(3, 4) steady-state gains ``(k_pp, k_pr, k_rp, k_rr)`` per group of
        ``twinlift.layout.EST_GROUPS`` for control period ``h`` (s)."""
        pairs = (("position", "velocity", self.acceleration_noise),
                 ("rod_direction", "rod_rate", self.angular_acceleration_noise),
                 ("cable_direction", "cable_rate", self.angular_acceleration_noise))
        out = np.empty((3, 4))
        for g, (position, rate, q) in enumerate(pairs):
            out[g] = kalman_gains(h, q * q, getattr(sensors, position).noise,
                                  getattr(sensors, rate).noise).ravel()
        return out

    def fill(self, out: np.ndarray, sensors: SensorOptions, h: float) -> None:
        """Write the ``V_EST_*`` slots of a (VEH_SIZE,) vehicle array (``h``: control period)."""
        from twinlift.layout import V_EST_GAIN, V_EST_H, V_EST_ON

        out[V_EST_ON] = 1.0 if self.active else 0.0
        out[V_EST_H] = h
        out[V_EST_GAIN:V_EST_GAIN + 12] = self.gains(sensors, h).ravel() if self.active else 0.0


#: measurement variances below this are treated as this (an exact channel: the gain tends to 1)
_EXACT_VARIANCE = 1e-24


def kalman_gains(h: float, q: float, sigma_position: float, sigma_rate: float) -> np.ndarray:
    """(2, 2) steady-state Kalman gain of ``p' = r, r' = w`` (``w`` white, intensity ``q``),
    sampled every ``h`` s, with ``p`` and ``r`` both measured (stds ``sigma_*``).

    The discrete model is ``F = [[1, h], [0, 1]]``, ``Q = q [[h³/3, h²/2], [h²/2, h]]``; the
    prior covariance ``P`` solves the discrete algebraic Riccati equation
    ``P = F P Fᵀ − F P (P + R)⁻¹ P Fᵀ + Q`` and ``K = P (P + R)⁻¹`` with
    ``R = diag(σ_p², σ_r²)``. The update is ``x ← x⁻ + K (z − x⁻)``.

    ``P`` comes from the structure-preserving doubling algorithm (Chu, Fan, Lin, Wang 2004),
    quadratically convergent (5–8 iterations here), in plain float arithmetic: about 30 µs
    against 25 ms for SciPy's ``solve_discrete_are`` (a sweep computes gains per sample and a
    run per compile); ``tests/test_estimator.py`` checks it against both that and the
    recursion iterated to its fixed point.
    """
    r_p = max(sigma_position**2, _EXACT_VARIANCE)
    r_r = max(sigma_rate**2, _EXACT_VARIANCE)
    Q = (q * h**3 / 3.0, q * h * h / 2.0, q * h * h / 2.0, q * h)
    P = _riccati_doubling((1.0, 0.0, h, 1.0), (1.0 / r_p, 0.0, 0.0, 1.0 / r_r), Q)
    S_inv = _inverse(_add(P, (r_p, 0.0, 0.0, r_r)))
    return np.array(_matmul(P, S_inv)).reshape(2, 2)


# 2 x 2 matrices as row-major 4-tuples (numpy costs microseconds per call at this size)
def _matmul(a, b):
    return (a[0] * b[0] + a[1] * b[2], a[0] * b[1] + a[1] * b[3],
            a[2] * b[0] + a[3] * b[2], a[2] * b[1] + a[3] * b[3])


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3])


def _transpose(a):
    return (a[0], a[2], a[1], a[3])


def _inverse(a):
    det = a[0] * a[3] - a[1] * a[2]
    return (a[3] / det, -a[1] / det, -a[2] / det, a[0] / det)


def _symmetric(a):
    off = 0.5 * (a[1] + a[2])
    return (a[0], off, off, a[3])


def _riccati_doubling(A, G, H, max_iterations: int = 100):
    """The stabilising solution ``X`` of ``X = Aᵀ X (I + G X)⁻¹ A + H`` (``G``, ``H``
    symmetric positive semidefinite; all 2 x 2, row-major 4-tuples) by doubling:
    ``A ← A W⁻¹ A``, ``G ← G + A W⁻¹ G Aᵀ``, ``H ← H + Aᵀ H W⁻¹ A`` with ``W = I + G H``,
    until ``H`` stops changing."""
    for _ in range(max_iterations):
        W_inv = _inverse(_add((1.0, 0.0, 0.0, 1.0), _matmul(G, H)))
        WA = _matmul(W_inv, A)
        H_next = _symmetric(_add(H, _matmul(_matmul(_transpose(A), H), WA)))
        G = _symmetric(_add(G, _matmul(_matmul(A, _matmul(W_inv, G)), _transpose(A))))
        A = _matmul(A, WA)
        change = max(abs(x - y) for x, y in zip(H_next, H, strict=True))
        if change <= 1e-15 * max(abs(x) for x in H_next):
            return H_next
        H = H_next
    raise ArithmeticError("the Riccati doubling did not converge")
