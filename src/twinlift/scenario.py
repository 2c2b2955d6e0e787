"""Scenario = parameters + gains + reference + initial state + controller and solver options.

A scenario is an immutable, validated pydantic model. It loads from and saves to TOML
(:func:`load_scenario`, :meth:`Scenario.to_toml`); :meth:`Scenario.preset` gives the named
presets. Any invalid value raises :class:`twinlift.ScenarioError` naming the field.

Presets
-------
``paper``
    ``docs/equations.md`` §8 as printed: the paper's parameters, gains, Lissajous reference, initial
    data, explicit Euler with h = 0.002 s for T = 20 s, and the rod coefficient the paper's
    equations use, ``J_r = (2/3) m_r L_r²`` (errata E1–E3): ``params.J_r_rule = "paper"``.
``paper-physical``
    The same with the inertia of a uniform thin rod about its centre, ``J_r = m_r L_r²/3``
    (``J_r_rule = "uniform"``).

No preset gives ``J_r`` explicitly: it follows ``m_r`` and ``L_r`` by the rule, so a copy with
another rod mass or length (or a sweep of them) keeps a consistent inertia.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, StrictBool, ValidationError, model_validator

from twinlift._toml import dumps_model
from twinlift.disturbances import Disturbance
from twinlift.errors import ScenarioError, did_you_mean, malformed_toml, scenario_error_from
from twinlift.layout import (
    CONTROLLER_KINDS,
    FEEDFORWARD_MODES,
    INTEGRATORS,
    STATE_FIELDS,
    STATE_SIZE,
)
from twinlift.params import (
    ControllerParams,
    Direction,
    Frozen,
    Gains,
    NonNegativeReal,
    PhysicalParams,
    PositiveReal,
    RunName,
    Text,
    Vec3,
)
from twinlift.reference import ConstantAttitude, LissajousPosition, Reference
from twinlift.sampling import SweepSpec
from twinlift.vehicle_options import (  # noqa: F401  (SensorChannel: re-exported)
    EstimatorOptions,
    SensorChannel,
    SensorOptions,
    VehicleOptions,
)
from twinlift.verdict import SuccessCriteria


class InitialState(Frozen):
    """Initial reduced state (m, m/s, unit vectors, rad/s). ``q``'s must be nonzero.

    Values off the manifold (non-unit ``q``, non-tangent ``ω``) are accepted here as given and
    projected by :func:`twinlift.simulate` with a warning saying by how much (E28).
    """

    x_r: Vec3 = Field(description="rod centre, m")
    v_r: Vec3 = Field((0.0, 0.0, 0.0), description="rod centre velocity, m/s")
    q_r: Direction = Field(description="rod direction, endpoint 1 -> 2 (normalised)")
    omega_r: Vec3 = Field((0.0, 0.0, 0.0), description="rod angular velocity, rad/s (made tangent)")
    q_1: Direction = Field(description="cable 1 direction, quadrotor -> rod (normalised)")
    omega_1: Vec3 = Field((0.0, 0.0, 0.0), description="cable 1 angular velocity, rad/s")
    q_2: Direction = Field(description="cable 2 direction, quadrotor -> rod (normalised)")
    omega_2: Vec3 = Field((0.0, 0.0, 0.0), description="cable 2 angular velocity, rad/s")

    def to_array(self) -> np.ndarray:
        """(24,) state array in the layout of :mod:`twinlift.layout`, unprojected."""
        x = np.empty(STATE_SIZE)
        for name, start in STATE_FIELDS.items():
            x[start:start + 3] = getattr(self, name)
        return x


class LqrOptions(Frozen):
    """Bryson weights of the ``lqr`` baseline (``docs/compare.md``): ``Q = diag(1/z_max²)``,
    ``R = I/u_max²``, each scale the deviation one would accept."""

    position: PositiveReal = Field(0.1, description="m; rod-centre position error scale")
    velocity: PositiveReal = Field(0.3, description="m/s; rod-centre velocity error scale")
    rod_angle: PositiveReal = Field(0.1, description="rad; rod direction error scale")
    rod_rate: PositiveReal = Field(0.3, description="rad/s; rod angular velocity error scale")
    cable_angle: PositiveReal = Field(0.2, description="rad; cable angle from vertical scale")
    cable_rate: PositiveReal = Field(1.0, description="rad/s; cable angular velocity scale")
    thrust: PositiveReal = Field(2.0, description="N; thrust deviation from hover scale")
    discrete: bool = Field(False, description="design for the sampled loop: the plant's ZOH "
                                              "discretisation at the control period and the "
                                              "discrete Riccati equation (dlqr)")


class ControllerOptions(Frozen):
    """The control law and its options (the geometric controller: ``docs/equations.md`` §4;
    the baselines ``decoupled``, ``lqr`` and ``cooperative``: ``docs/compare.md``)."""

    kind: Literal[CONTROLLER_KINDS] = Field(  # type: ignore[valid-type]
        "geometric", description="control law: geometric (the paper's), decoupled (per-quadrotor "
                                 "position PD, load-unaware), lqr (LQR about hover) or "
                                 "cooperative (load-wrench PD and cable loops, Lee family)")
    lqr: LqrOptions | None = Field(None, description="kind = lqr: the Bryson weights "
                                                     "(default: LqrOptions())")
    feedforward: Literal["exact", "no-cable-acceleration", "none"] = Field(
        "exact", description="exact ω̃_j and ω̃_j'; drop ω̃_j'; or drop both")
    min_cable_force: PositiveReal = Field(
        1e-6, description="N; |μ̃_j| below this makes q̃_j undefined: the run stops with an event")
    params: ControllerParams | None = Field(
        None, description="the parameters the controller believes (default: the plant's)")

    @property
    def feedforward_code(self) -> int:
        return FEEDFORWARD_MODES[self.feedforward]

    @property
    def lqr_options(self) -> LqrOptions:
        """``[controller.lqr]``, or its defaults when the table is absent."""
        return self.lqr or LqrOptions()


#: the most steps one run may take (a run keeps ~1 kB per step: states, inputs, sampled reference)
MAX_STEPS = 10**8


class SolverOptions(Frozen):
    """Time integration: method, step, horizon, and the divergence guard."""

    integrator: Literal["euler", "rk4-zoh", "rk4", "radau", "lsoda"] = Field(
        "euler", description="euler (paper), rk4-zoh (control held), rk4 (continuous control), "
                             "radau/lsoda (SciPy, adaptive: stiff elastic cables)")
    dt: PositiveReal = Field(0.002, description="time step h, s")
    duration: PositiveReal = Field(20.0, description="final time T, s")
    divergence_limit: PositiveReal = Field(
        1e3, description="the run stops when any error norm exceeds this (SI units of the norm)")
    rtol: PositiveReal = Field(1e-8, description="radau/lsoda: relative tolerance")
    atol: PositiveReal = Field(1e-10, description="radau/lsoda: absolute tolerance")
    min_separation: NonNegativeReal = Field(
        0.0, description="m; the run stops when the quadrotors come closer (0: no check)")

    @model_validator(mode="after")
    def _step_fits_horizon(self):
        if self.dt > self.duration:
            raise ValueError(f"dt = {self.dt} must not exceed duration = {self.duration}")
        steps = self.duration / self.dt
        if steps > MAX_STEPS:
            raise ValueError(f"dt = {self.dt} gives duration/dt = {steps:.3g} steps, more than "
                             f"the {MAX_STEPS:.0e} a run may hold (each step keeps about 1 kB); "
                             "increase dt or shorten duration")
        return self

    @property
    def n_steps(self) -> int:
        """Number of steps: ``ceil(duration/dt)`` (the last sample is at ``n_steps * dt``)."""
        return max(1, math.ceil(self.duration / self.dt - 1e-9))

    @property
    def integrator_code(self) -> int:
        """Kernel code of a fixed-step method; the adaptive ones run in SciPy (-1)."""
        return INTEGRATORS.get(self.integrator, -1)

    @property
    def adaptive(self) -> bool:
        return self.integrator in ("radau", "lsoda")


class CableOptions(Frozen):
    """Elastic cables (``docs/equations.md`` §2, §2.2): ``T = k (l − L_c) + c l̇``.

    Either the singular-perturbation form ``k = kbar/eps²``, ``c = cbar/eps`` (``cbar`` defaults
    to ``2√(kbar m_Q)``), or ``stiffness`` (and ``damping``, default 0) directly, which then
    override ``kbar/cbar/eps``. Used when ``model = "elastic"``.
    """

    stiffness: PositiveReal | None = Field(None, description="k, N/m (overrides kbar/eps)")
    damping: NonNegativeReal | None = Field(None, description="c, N s/m (with stiffness)")
    kbar: PositiveReal = Field(4.0, description="k = kbar/eps^2")
    cbar: NonNegativeReal | None = Field(None, description="c = cbar/eps; default 2 sqrt(kbar m_Q)")
    eps: PositiveReal = Field(0.03, description="singular-perturbation parameter epsilon, -")
    tension_only: StrictBool = Field(False, description="unilateral cables: T = max(0, ...)")
    start: Literal["static", "unstretched"] = Field(
        "static", description="initial cable length: static stretch L_c + T/k, or L_c")

    @model_validator(mode="after")
    def _one_form(self):
        if self.damping is not None and self.stiffness is None:
            raise ValueError("damping needs stiffness (or use kbar/cbar/eps)")
        return self

    def stiffness_and_damping(self, m_Q: float) -> tuple[float, float]:
        """``(k, c)`` in N/m and N s/m."""
        if self.stiffness is not None:
            return self.stiffness, self.damping or 0.0
        cbar = self.cbar if self.cbar is not None else 2.0 * math.sqrt(self.kbar * m_Q)
        return self.kbar / self.eps**2, cbar / self.eps


class AttitudeOptions(Frozen):
    """The quadrotor attitude layer of ``docs/equations.md`` §5 (off by default)."""

    enabled: StrictBool = Field(False, description="simulate R_j, Omega_j and apply f_j R_j e3")
    k_R: PositiveReal = Field(8.81, description="attitude gain")
    k_Omega: PositiveReal = Field(2.54, description="angular-rate gain")
    eps_R: PositiveReal = Field(0.5, description="attitude time scale (not the cable eps)")
    b1d: Direction = Field((1.0, 0.0, 0.0), description="desired heading (normalised)")
    desired_rates: Literal["backward", "zero"] = Field(
        "backward", description="Omega_d, dOmega_d: causal backward differences of R_d, or 0")
    min_thrust: PositiveReal = Field(1e-6, description="N; |u_j| below this stops the run")

    def to_array(self) -> np.ndarray:
        from twinlift.layout import (
            A_B1D,
            A_EPS_R,
            A_K_OMEGA,
            A_K_R,
            A_MIN_THRUST,
            A_RATES_BACKWARD,
            ATT_SIZE,
        )

        out = np.zeros(ATT_SIZE)
        out[A_K_R] = self.k_R
        out[A_K_OMEGA] = self.k_Omega
        out[A_EPS_R] = self.eps_R
        b1d = np.array(self.b1d)
        out[A_B1D:A_B1D + 3] = b1d / np.linalg.norm(b1d)
        out[A_MIN_THRUST] = self.min_thrust
        out[A_RATES_BACKWARD] = 1.0 if self.desired_rates == "backward" else 0.0
        return out


class Scenario(Frozen):
    """Everything that defines one closed-loop simulation. Immutable; use :meth:`replace`."""

    name: RunName = "custom"
    description: Text = ""
    model: Literal["reduced", "elastic"] = Field(
        "reduced", description="plant: reduced (taut cables, §3) or elastic (§2)")
    params: PhysicalParams
    gains: Gains
    reference: Reference
    initial: InitialState
    cable: CableOptions = CableOptions()
    attitude: AttitudeOptions = AttitudeOptions()
    controller: ControllerOptions = ControllerOptions()
    vehicle: VehicleOptions = VehicleOptions()
    sensors: SensorOptions = SensorOptions()
    estimator: EstimatorOptions = EstimatorOptions()
    disturbance: Disturbance = Disturbance()
    solver: SolverOptions = SolverOptions()
    sweep: SweepSpec | None = None
    success: SuccessCriteria = SuccessCriteria()

    @model_validator(mode="after")
    def _options_fit_together(self):
        for channel in ("rod_force", "rod_torque", "cable_1", "cable_2"):
            hold = getattr(self.disturbance, channel).hold
            if getattr(self.disturbance, channel).kind == "random" and hold < 0.5 * self.solver.dt:
                raise ValueError(f"disturbance.{channel}.hold = {hold!r} is shorter than half a "
                                 f"step (solver.dt/2 = {0.5 * self.solver.dt!r}): the integrator "
                                 "would skip most of its values; use hold >= dt/2")
        if self.attitude.enabled and self.solver.integrator in ("radau", "lsoda"):
            raise ValueError(f"solver.integrator = {self.solver.integrator!r} does not support "
                             "the attitude layer (its desired rates are backward differences of "
                             "samples); use rk4, or attitude.enabled = false")
        for table, on in (("vehicle", self.vehicle.active), ("sensors", self.sensors.active),
                          ("estimator", self.estimator.active)):
            if on and self.solver.integrator not in ("euler", "rk4-zoh"):
                raise ValueError(f"solver.integrator = {self.solver.integrator!r} with [{table}]"
                                 ": the vehicle holds its inputs over each step; allowed: "
                                 "'euler', 'rk4-zoh'")
        if self.vehicle.active:
            self.vehicle.to_array(self.solver.dt)  # rate and delay fit the step
        if self.vehicle.rotors is not None and not self.attitude.enabled:
            raise ValueError("vehicle.rotors allocates the attitude layer's thrust and moments "
                             "to rotors; it needs attitude.enabled = true")
        return self

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        """Validate a nested dict (as read from TOML); raises :class:`ScenarioError`."""
        if not isinstance(data, dict):
            raise ScenarioError(f"a scenario must be a table of keys, got {type(data).__name__}")
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise scenario_error_from(exc, cls) from None

    @classmethod
    def preset(cls, name: str) -> Scenario:
        """A named preset (see :data:`PRESETS`)."""
        try:
            factory = PRESETS[name]
        except (KeyError, TypeError):
            raise ScenarioError(unknown_preset_message(name), field="preset") from None
        return factory()

    def replace(self, changes: dict[str, Any] | None = None, **top_level: Any) -> Scenario:
        """A validated copy with fields changed.

        ``changes`` maps dotted paths to values (``{"solver.dt": 1e-3, "params.J_r": 0.2}``);
        keyword arguments replace top-level fields (``name="variant"``).
        """
        data = self.to_dict()
        for path, value in {**(changes or {}), **top_level}.items():
            node = data
            keys = path.split(".")
            for key in keys[:-1]:
                if not isinstance(node.get(key), dict):
                    node[key] = {}
                node = node[key]
            node[keys[-1]] = value.model_dump(mode="json") if isinstance(value, Frozen) else value
        return Scenario.from_dict(data)

    # ---------------------------------------------------------------- serialisation
    @property
    def controller_params(self) -> PhysicalParams:
        """The parameters the controller uses: ``[params]`` with ``[controller.params]`` applied."""
        given = self.controller.params
        return self.params if given is None else given.resolve(self.params)

    @property
    def mismatched(self) -> bool:
        """Whether the controller's parameters differ from the plant's (kernel values)."""
        return bool((self.controller_params.to_array() != self.params.to_array()).any())

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (lists, floats, strings); ``None`` fields are omitted."""
        return self.model_dump(mode="json", exclude_none=True)

    def to_toml(self) -> str:
        """TOML text; :func:`scenario_from_toml` of it gives back an equal scenario.

        When ``params.J_r`` is not given, the value its rule derives is shown as a comment under
        ``J_r_rule`` (a comment: the file keeps following ``m_r`` and ``L_r``).
        """
        text = dumps_model(self)
        if self.params.J_r is not None:
            return text
        lines = text.split("\n")
        at = next(i for i, line in enumerate(lines) if line.startswith("J_r_rule = "))
        lines.insert(at + 1, f"# J_r = {self.params.rod_inertia:.6g} kg m^2 (derived: "
                             f"{self.params.rod_inertia_origin}; set J_r to pin it)")
        return "\n".join(lines)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(self.to_toml(), encoding="utf-8")
        return path

    # ---------------------------------------------------------------- kernel inputs
    def time_grid(self) -> np.ndarray:
        """Sample times ``k dt``, k = 0..n_steps: (n_steps+1,) s."""
        return np.arange(self.solver.n_steps + 1) * self.solver.dt


def scenario_from_toml(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate TOML text; malformed TOML is a :class:`ScenarioError` too."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise malformed_toml(source, text, exc) from None
    return Scenario.from_dict(data)


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (a TOML file must be UTF-8): byte "
                            f"{exc.object[exc.start]:#04x} at offset {exc.start}",
                            field="<file>") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read scenario file: {exc.strerror}",
                            field="<file>") from None
    return scenario_from_toml(text, source=str(path))


# ------------------------------------------------------------------------------------------------
# presets
# ------------------------------------------------------------------------------------------------

PAPER_M_Q = 0.755
PAPER_M_R = 0.5
PAPER_L_R = 1.0
PAPER_L_C = 1.0


def _paper(J_r_rule: str, name: str, description: str) -> Scenario:
    """``docs/equations.md`` §8 with a rod-inertia rule (``J_r`` follows ``m_r``, ``L_r``)."""
    return Scenario(
        name=name,
        description=description,
        params=PhysicalParams(m_Q=PAPER_M_Q, m_r=PAPER_M_R, L_r=PAPER_L_R, L_c=PAPER_L_C,
                              J_r_rule=J_r_rule, g=9.81),
        gains=Gains(k_x=9.0, k_v=6.0, k_qr=2.0, k_wr=2.0 * math.sqrt(2.0), k_q1=36.0, k_q2=36.0,
                    k_w1=12.0, k_w2=12.0),
        reference=Reference(
            position=LissajousPosition(amplitude=(1.2, 4.2, 0.0),
                                       angular_frequency=(0.4 * math.pi, 0.2 * math.pi, 0.0),
                                       phase=(0.0, 0.5 * math.pi, 0.0), offset=(0.0, 0.0, -0.5)),
            attitude=ConstantAttitude(direction=(0.0, 1.0, 0.0)),
        ),
        # printed values, off the manifold (E28): simulate() projects them with a warning
        initial=InitialState(x_r=(1.0, 4.9, -1.0), v_r=(1.2, 0.55, 0.15), q_r=(0.24, 0.97, -0.1),
                             omega_r=(0.1, -0.1, 0.0), q_1=(0.53, 0.63, -0.56),
                             omega_1=(0.0, 0.0, 0.0), q_2=(0.48, 0.67, -0.56),
                             omega_2=(0.0, 0.0, 0.0)),
        solver=SolverOptions(integrator="euler", dt=0.002, duration=20.0),
    )


def paper() -> Scenario:
    return _paper("paper", "paper",
                  "Goodman & Colombo, Simulation Results, as printed: J_r = (2/3) m_r L_r^2 "
                  "(the coefficient the paper's equations use), Euler, h = 0.002 s, T = 20 s.")


def paper_physical() -> Scenario:
    return _paper("uniform", "paper-physical",
                  "The paper's simulation with the uniform-rod inertia about the centre, "
                  "J_r = m_r L_r^2 / 3 (errata E1-E3).")


def paper_full() -> Scenario:
    """The whole system: elastic cables and the attitude layer (``docs/equations.md`` §8)."""
    base = _paper("uniform", "paper-full",
                  "The paper's trajectory and initial data on the full system: elastic cables "
                  "(kbar = 4, cbar = 2 sqrt(kbar m_Q), eps = 0.03, static initial stretch) and the "
                  "attitude layer (k_R = 8.81, k_Omega = 2.54, eps_R = 0.5, b1d = e1), RK4 with "
                  "h = 0.001 s.")
    return base.replace({"model": "elastic", "attitude.enabled": True,
                         "solver.integrator": "rk4", "solver.dt": 0.001})


#: the vehicle of ``paper-realistic`` (docs/robustness.md gives the sources): a thrust-to-weight
#: ratio of 2.5 for the 0.755 kg quadrotor, a 20 ms motor lag, a 250 Hz controller 5 ms late
REALISTIC_VEHICLE = {"thrust_max": 18.5, "motor_time_constant": 0.02, "control_rate": 250.0,
                     "delay": 0.005}
#: motion-capture-like white noise on what the controller measures (SI units, rad), and an
#: onboard attitude estimate and gyro for the attitude layer
REALISTIC_SENSORS = {"position": {"noise": 5e-4}, "velocity": {"noise": 0.01},
                     "rod_direction": {"noise": 2e-3}, "rod_rate": {"noise": 0.02},
                     "cable_direction": {"noise": 2e-3}, "cable_rate": {"noise": 0.02},
                     "attitude": {"noise": 1e-3}, "body_rate": {"noise": 5e-3}, "seed": 1}


def paper_realistic() -> Scenario:
    """``paper-full`` on a vehicle a lab could fly (``docs/robustness.md``), with the gains that
    track there: the paper's cable gains halved."""
    sc = paper_full().replace({
        "solver.integrator": "rk4-zoh", "vehicle": REALISTIC_VEHICLE,
        "sensors": REALISTIC_SENSORS,
        "estimator": {"kind": "kalman", "acceleration_noise": 3.0,
                      "angular_acceleration_noise": 30.0},
        "gains.k_q1": 18.0, "gains.k_q2": 18.0, "gains.k_w1": 6.0, "gains.k_w2": 6.0})
    return sc.replace({
        "name": "paper-realistic",
        "description": "paper-full (rk4-zoh) on a realistic vehicle: thrust <= 18.5 N "
                       "(thrust-to-weight 2.5), 20 ms motor lag, 250 Hz control, 5 ms delay, "
                       "motion-capture-like noise, a Kalman filter; cable gains halved (the "
                       "paper's do not track here)."})


#: preset name -> factory
PRESETS = {"paper": paper, "paper-physical": paper_physical, "paper-full": paper_full,
           "paper-realistic": paper_realistic}


def unknown_preset_message(name: object) -> str:
    """``unknown preset 'papr' (did you mean 'paper'?); allowed: paper, paper-full, ...``: the
    one line every place that takes a preset name gives for a name that is not one."""
    hint = did_you_mean(name, list(PRESETS)) if isinstance(name, str) else ""
    return f"unknown preset {name!r}{hint}; allowed: {', '.join(sorted(PRESETS))}"
