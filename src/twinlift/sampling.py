"""Sampling specifications for batches and sweeps: what varies, how, and the exact samples.

A :class:`SweepSpec` is the ``[sweep]`` table of a scenario TOML. It names what varies between
the scenarios of a batch — the plant's physical parameters (the controller keeps the nominal ones
unless ``target = "both"``: a model-mismatch study), the gains, random initial cable-angle errors
and rod position/velocity offsets, the bounds and seeds of random disturbances — and how the
random inputs are drawn (plain random or Latin hypercube, seeded)::

    [sweep]
    samples = 1000            # default for `twinlift sweep` (--samples overrides)
    seed = 0
    method = "lhs"            # or "random"

    [sweep.params.m_r]        # the plant's rod mass: ±20 % around the nominal value
    distribution = "uniform"
    low = -0.2
    high = 0.2
    relative = true

    [sweep.gains.k_x]
    distribution = "normal"
    std = 1.0
    low = -3.0                # truncation (in units of the perturbation, before `relative`)

    [sweep.initial]
    cable_angle = 0.5         # rad: each q_j(0) tilted by an angle in [0, 0.5] about a random axis
    position_offset = 0.3     # m: x_r(0) moved by a vector uniform in a ball of this radius

    [sweep.disturbance]
    seeds = "per-sample"      # each sample its own realisation of the random channels

    [sweep.vehicle.motor_time_constant]   # any scalar [vehicle] knob, around its value
    distribution = "uniform"
    low = 0.0
    high = 0.04

    [sweep.sensors]
    noise_scale = { distribution = "uniform", low = -1.0, high = 1.0 }  # scale 1 + d: 0 .. 2
    seeds = "per-sample"      # each sample its own measurement noise

:func:`draw_samples` turns a spec, a number of samples and a seed into a
:class:`pandas.DataFrame` of the exact values (one row per sample, columns named below); the same
``(spec, n, seed)`` always gives the same table, bit for bit, on any machine. That table is stored
with the results and is all :func:`twinlift.simulate_batch` needs to rebuild each scenario.

Sample columns
--------------
``params.<name>``
    the plant's value of a physical parameter (kg, m, kg m², m/s²);
``controller.params.<name>``
    the controller's value when it differs from the nominal one (``target = "both"``);
``gains.<name>``
    a gain;
``initial.cable_angle_<j>``, ``initial.cable_azimuth_<j>``
    the tilt (rad) of ``q_j(0)`` away from the scenario's, and the azimuth (rad) of the tilt
    axis in a frame fixed by the nominal ``q_j(0)`` (see :func:`tilt_direction`);
``initial.x_r_offset.{x,y,z}``, ``initial.v_r_offset.{x,y,z}``
    offsets (m, m/s) added to the scenario's ``x_r(0)``, ``v_r(0)``;
``disturbance.<channel>.bound``
    the bound (N) of a random disturbance channel;
``disturbance.seed``
    the seed of the sample's random-disturbance realisation (see :mod:`twinlift.batch`);
``vehicle.<knob>``
    a ``[vehicle]`` knob (:data:`VEHICLE_KNOBS`; ``delay`` rounded to whole plant steps,
    ``control_rate`` to a divisor of the plant rate);
``sensors.<channel>.noise``, ``sensors.<channel>.bias``
    the noise and bias stds of a measured channel: the scenario's times the sample's scale;
``sensors.seed``
    the seed of the sample's measurement noise and bias (with ``[sensors]``, per sample unless
    ``[sweep.sensors] seeds = "shared"``).

Unit draws ``u ∈ [0, 1)`` come from ``numpy.random.default_rng(seed)`` (``method = "random"``) or
from ``scipy.stats.qmc.LatinHypercube`` seeded the same way (``method = "lhs"``); each random
input is one column of the unit design, in the order of the list above. Uniform perturbations map
``u`` linearly onto ``[low, high]``; normal ones through the inverse normal CDF, truncated to
``[low, high]`` when those are given. A plain-random design of ``n`` samples is a prefix of a
design of more samples with the same seed; a Latin hypercube depends on ``n``.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numba import njit
from pydantic import Field, StrictBool, model_validator

from twinlift.disturbances import counter_key, counter_uniform, splitmix64  # noqa: F401
from twinlift.errors import ScenarioError
from twinlift.layout import GAIN_FIELDS, PARAM_FIELDS, SENSOR_CHANNELS
from twinlift.params import Frozen, NonNegativeReal, PositiveReal, Real

#: physical parameters that must stay > 0 (g may be 0)
_POSITIVE_PARAMS = ("m_Q", "m_r", "L_r", "L_c", "J_r")
#: the scalar ``[vehicle]`` fields a batch may vary per sample (``moment_max``, a 3-vector: not)
VEHICLE_KNOBS = ("thrust_min", "thrust_max", "max_tilt", "motor_time_constant", "control_rate",
                 "delay")
#: disturbance channels, in the order of twinlift.disturbances.CHANNELS
DISTURBANCE_CHANNELS = ("rod_force", "rod_torque", "cable_1", "cable_2")
_AXES = ("x", "y", "z")


class Perturbation(Frozen):
    """A random perturbation ``d`` of one scalar: ``value = nominal + d`` (or ``nominal (1 + d)``).

    ``uniform``: ``d ~ U[low, high]`` (both required). ``normal``: ``d ~ N(mean, std²)``,
    truncated to ``[low, high]`` where given (either may be omitted).
    """

    distribution: Literal["uniform", "normal"] = Field(description="uniform or normal")
    low: Real | None = Field(None, description="uniform: lower end; normal: truncation")
    high: Real | None = Field(None, description="uniform: upper end; normal: truncation")
    mean: Real = Field(0.0, description="normal: mean of d")
    std: NonNegativeReal | None = Field(None, description="normal: standard deviation of d")
    relative: StrictBool = Field(False,
                                 description="value = nominal (1 + d) instead of nominal + d")

    @model_validator(mode="after")
    def _consistent(self):
        if self.distribution == "uniform":
            if self.low is None or self.high is None:
                raise ValueError("a uniform perturbation needs both low and high")
            if self.std is not None:
                raise ValueError("std belongs to a normal perturbation, not a uniform one")
        elif self.std is None:
            raise ValueError("a normal perturbation needs std")
        if self.low is not None and self.high is not None and not self.low <= self.high:
            raise ValueError(f"low = {self.low} must not exceed high = {self.high}")
        return self

    def transform(self, u: np.ndarray) -> np.ndarray:
        """Map unit draws ``u`` (n,) in [0, 1) to perturbations ``d`` (n,)."""
        if self.distribution == "uniform":
            return self.low + (self.high - self.low) * u
        from scipy.stats import norm

        if self.std == 0.0:
            return np.full_like(u, self.mean)
        lo = 0.0 if self.low is None else norm.cdf((self.low - self.mean) / self.std)
        hi = 1.0 if self.high is None else norm.cdf((self.high - self.mean) / self.std)
        p = np.clip(lo + (hi - lo) * u, 1e-300, 1.0 - 1e-16)  # keep ppf finite
        d = self.mean + self.std * norm.ppf(p)
        if self.low is not None or self.high is not None:
            d = np.clip(d, -np.inf if self.low is None else self.low,
                        np.inf if self.high is None else self.high)
        return d

    def apply(self, nominal: float, d: np.ndarray) -> np.ndarray:
        return nominal * (1.0 + d) if self.relative else nominal + d


class ParamPerturbation(Perturbation):
    """A perturbation of a physical parameter; ``target`` says who sees it."""

    target: Literal["plant", "both"] = Field(
        "plant", description="plant: the controller keeps the nominal value (mismatch); both")


class ParamVariations(Frozen):
    """Perturbations of the physical parameters (``docs/equations.md`` §1), by name."""

    m_Q: ParamPerturbation | None = None
    m_r: ParamPerturbation | None = None
    L_r: ParamPerturbation | None = None
    L_c: ParamPerturbation | None = None
    J_r: ParamPerturbation | None = None
    g: ParamPerturbation | None = None


class GainVariations(Frozen):
    """Perturbations of the gains (``docs/equations.md`` §4), by name."""

    k_x: Perturbation | None = None
    k_v: Perturbation | None = None
    k_qr: Perturbation | None = None
    k_wr: Perturbation | None = None
    k_q1: Perturbation | None = None
    k_q2: Perturbation | None = None
    k_w1: Perturbation | None = None
    k_w2: Perturbation | None = None


class InitialVariations(Frozen):
    """Random initial-state errors around the scenario's initial state."""

    cable_angle: NonNegativeReal = Field(
        0.0, description="rad; each q_j(0) tilted by an angle uniform in [0, cable_angle]")
    cables: list[Literal[1, 2]] = Field([1, 2], description="which cables are tilted")
    position_offset: NonNegativeReal = Field(
        0.0, description="m; x_r(0) offset uniform in a ball of this radius")
    velocity_offset: NonNegativeReal = Field(
        0.0, description="m/s; v_r(0) offset uniform in a ball of this radius")

    @model_validator(mode="after")
    def _angle_below_pi(self):
        if self.cable_angle > math.pi:
            raise ValueError(f"cable_angle = {self.cable_angle} rad must not exceed pi")
        if len(set(self.cables)) != len(self.cables):
            raise ValueError(f"cables = {self.cables} lists a cable twice")
        return self


class DisturbanceVariations(Frozen):
    """Per-sample random disturbances: seeds and (random channels only) bounds."""

    seeds: Literal["per-sample", "shared"] = Field(
        "per-sample", description="each sample its own random realisation, or the scenario's")
    rod_force: Perturbation | None = None
    rod_torque: Perturbation | None = None
    cable_1: Perturbation | None = None
    cable_2: Perturbation | None = None


class VehicleVariations(Frozen):
    """Perturbations of the scalar ``[vehicle]`` knobs around the scenario's values.

    ``delay`` is rounded to a whole number of plant steps and ``control_rate`` to the nearest
    rate that divides the plant rate (the values the table holds are the rounded ones); the
    perturbed knob needs a value in the scenario (``thrust_max``, ``max_tilt`` and
    ``control_rate`` have none by default)."""

    thrust_min: Perturbation | None = None
    thrust_max: Perturbation | None = None
    max_tilt: Perturbation | None = None
    motor_time_constant: Perturbation | None = None
    control_rate: Perturbation | None = None
    delay: Perturbation | None = None


class SensorVariations(Frozen):
    """The measurement noise of the samples: a common scale and the seeds."""

    noise_scale: Perturbation | None = Field(
        None, description="every noise and bias std of [sensors] times 1 + d")
    seeds: Literal["per-sample", "shared"] = Field(
        "per-sample", description="each sample its own noise realisation, or the scenario's")


class SweepSpec(Frozen):
    """What varies across the scenarios of a batch or sweep, and how it is drawn."""

    samples: int = Field(100, gt=0, description="default number of samples")
    seed: int = Field(0, ge=0, description="seed of the design")
    method: Literal["random", "lhs"] = Field("random",
                                             description="plain random or Latin hypercube")
    chunk_size: int = Field(256, gt=0, description="samples per chunk (unit of work and of resume)")
    params: ParamVariations = ParamVariations()
    gains: GainVariations = GainVariations()
    initial: InitialVariations = InitialVariations()
    disturbance: DisturbanceVariations = DisturbanceVariations()
    vehicle: VehicleVariations = VehicleVariations()
    sensors: SensorVariations = SensorVariations()
    settle_fraction: PositiveReal = Field(
        0.02, description="settling: |z| <= settle_fraction * max |z| for good")
    tolerance: PositiveReal = Field(
        0.05, description="converged: every error norm <= tolerance over the final window")
    window: NonNegativeReal = Field(1.0, description="s; the final window of the convergence test")

    def random_inputs(self) -> list[tuple[str, int]]:
        """``(name, dimensions)`` of each random input, in the order of the unit design."""
        out: list[tuple[str, int]] = []
        for name in PARAM_FIELDS:
            if getattr(self.params, name) is not None:
                out.append((f"params.{name}", 1))
        for name in GAIN_FIELDS:
            if getattr(self.gains, name) is not None:
                out.append((f"gains.{name}", 1))
        if self.initial.cable_angle > 0.0:
            for j in sorted(self.initial.cables):
                out.append((f"initial.cable_{j}", 2))
        if self.initial.position_offset > 0.0:
            out.append(("initial.x_r_offset", 3))
        if self.initial.velocity_offset > 0.0:
            out.append(("initial.v_r_offset", 3))
        for channel in DISTURBANCE_CHANNELS:
            if getattr(self.disturbance, channel) is not None:
                out.append((f"disturbance.{channel}.bound", 1))
        for knob in VEHICLE_KNOBS:
            if getattr(self.vehicle, knob) is not None:
                out.append((f"vehicle.{knob}", 1))
        if self.sensors.noise_scale is not None:
            out.append(("sensors.noise_scale", 1))
        return out


#: the refusal of a sweep whose samples would all be the same scenario
NOTHING_VARIES = ("nothing varies between samples; add {what} (see docs/sweeps.md) or pass "
                  "--replicates (replicates=True in Python) to run N identical copies")


def varies(spec: SweepSpec, scenario=None) -> bool:
    """Whether two samples of ``spec`` can differ: a random input, or per-sample disturbance
    seeds on a scenario with a random disturbance channel."""
    if spec.random_inputs():
        return True
    return scenario is not None and (_per_sample_disturbance(spec, scenario)
                                     or _per_sample_sensors(spec, scenario))


def _per_sample_disturbance(spec: SweepSpec, scenario) -> bool:
    return spec.disturbance.seeds == "per-sample" and any(
        getattr(scenario.disturbance, c).kind == "random" for c in DISTURBANCE_CHANNELS)


def _per_sample_sensors(spec: SweepSpec, scenario) -> bool:
    return spec.sensors.seeds == "per-sample" and (scenario.sensors.active
                                                   or spec.sensors.noise_scale is not None)


def sweep_spec_of(scenario, spec: SweepSpec | None = None,
                  replicates: bool = False) -> SweepSpec:
    """The spec a sweep draws: ``spec``, else the scenario's ``[sweep]`` table.

    Without a table, or with one that varies nothing, every sample would be the same scenario
    and the sweep would report N identical results as if they were a study: that raises
    :class:`ScenarioError` unless ``replicates`` (then a spec without a table is the default
    :class:`SweepSpec`).
    """
    if spec is None:
        spec = getattr(scenario, "sweep", None)
        if spec is None:
            if not replicates:
                raise ScenarioError("sweep: the scenario has no [sweep] table: "
                                    + NOTHING_VARIES.format(what="one"),
                                    field="sweep")
            return SweepSpec()
    if not replicates and not varies(spec, scenario):
        raise ScenarioError("sweep: the [sweep] table perturbs no parameter, gain, initial state "
                            "or random disturbance: "
                            + NOTHING_VARIES.format(what="a perturbation"), field="sweep")
    return spec


#: stream tags of the per-sample seeds (disturbance realisation, measurement noise)
DISTURBANCE_SEEDS = 0x5EED
SENSOR_SEEDS = 0x5E45


def sample_seed(seed: int, index: int, stream: int = DISTURBANCE_SEEDS) -> int:
    """The per-sample disturbance (or, with ``stream = SENSOR_SEEDS``, measurement-noise) seed
    of sample ``index`` in a design seeded ``seed`` (< 2⁵³: a sensors seed is stored as a
    float64 of the vehicle array)."""
    value = int(counter_key(seed, index, stream, 0) >> np.uint64(1))
    return value if stream == DISTURBANCE_SEEDS else value >> 11


# ------------------------------------------------------------------------------------------------
# drawing a design
# ------------------------------------------------------------------------------------------------


def unit_design(n: int, dims: int, seed: int, method: str) -> np.ndarray:
    """``(n, dims)`` unit draws in [0, 1): plain random or a Latin hypercube, seeded."""
    rng = np.random.default_rng(seed)
    if dims == 0:
        return np.empty((n, 0))
    if method == "lhs":
        from scipy.stats import qmc

        return qmc.LatinHypercube(d=dims, rng=rng).random(n)
    return rng.random((n, dims))


def elementwise(function, values: np.ndarray) -> np.ndarray:
    """``function`` (a :mod:`math` function) applied element by element.

    Used for every transcendental function of a design (cos, sin, cbrt): NumPy's vectorised
    versions may pick SIMD or scalar code by array length and CPU, and the value of one sample
    must not depend on how many were drawn with it.
    """
    return np.array([function(float(v)) for v in np.asarray(values).ravel()],
                    dtype=float).reshape(np.shape(values))


def _ball(u: np.ndarray, radius: float) -> np.ndarray:
    """Points uniform in a ball from (n, 3) unit draws: direction (z, azimuth), r ∝ u^{1/3}."""
    z = 2.0 * u[:, 0] - 1.0
    phi = 2.0 * np.pi * u[:, 1]
    s = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    r = radius * elementwise(math.cbrt, u[:, 2])
    return r[:, None] * np.stack([s * elementwise(math.cos, phi), s * elementwise(math.sin, phi),
                                  z], axis=1)


@njit(cache=True)
def _sample_seeds(seed, n, stream, shift):
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        out[i] = np.int64((counter_key(seed, i, stream, 0) >> np.uint64(1)) >> np.uint64(shift))
    return out


def draw_samples(spec: SweepSpec, n: int | None = None, seed: int | None = None, *,
                 scenario=None):
    """The exact samples of a design: a DataFrame with one row per sample (index ``sample``).

    ``n`` and ``seed`` default to ``spec.samples`` and ``spec.seed``. Given the ``scenario``, the
    nominal values come from it (needed for parameter and gain perturbations and for the
    ``disturbance.seed`` column, written only when the scenario has random disturbances);
    the values are checked (masses, lengths, inertia and gains > 0, g ≥ 0) and a bad one raises
    :class:`twinlift.ScenarioError` naming the sample and the column.
    """
    import pandas as pd

    n = spec.samples if n is None else int(n)
    seed = spec.seed if seed is None else int(seed)
    if n <= 0:
        raise ScenarioError(f"samples = {n}: must be a positive integer", field="samples")
    if seed < 0:
        raise ScenarioError(f"seed = {seed}: must be >= 0", field="seed")
    inputs = spec.random_inputs()
    dims = sum(d for _, d in inputs)
    u = unit_design(n, dims, seed, spec.method)
    columns: dict[str, np.ndarray] = {}
    col = 0
    nominal_params = scenario.params.to_array() if scenario is not None else None
    nominal_gains = scenario.gains.to_array() if scenario is not None else None
    for name, width in inputs:
        block = u[:, col:col + width]
        col += width
        group, _, rest = name.partition(".")
        if group == "params":
            pert = getattr(spec.params, rest)
            nominal = _nominal(nominal_params, PARAM_FIELDS[rest], name)
            value = pert.apply(nominal, pert.transform(block[:, 0]))
            columns[f"params.{rest}"] = value
            if pert.target == "both":
                columns[f"controller.params.{rest}"] = value
        elif group == "gains":
            pert = getattr(spec.gains, rest)
            nominal = _nominal(nominal_gains, GAIN_FIELDS[rest], name)
            columns[name] = pert.apply(nominal, pert.transform(block[:, 0]))
        elif name.startswith("initial.cable_"):
            j = name[-1]
            columns[f"initial.cable_angle_{j}"] = spec.initial.cable_angle * block[:, 0]
            columns[f"initial.cable_azimuth_{j}"] = 2.0 * np.pi * block[:, 1]
        elif name.endswith("_offset"):
            radius = (spec.initial.position_offset if name == "initial.x_r_offset"
                      else spec.initial.velocity_offset)
            offset = _ball(block, radius)
            for c, axis in enumerate(_AXES):
                columns[f"{name}.{axis}"] = offset[:, c]
        elif group == "vehicle":
            columns[name] = _vehicle_values(spec, scenario, rest, block[:, 0])
        elif group == "sensors":  # sensors.noise_scale
            columns.update(_sensor_values(spec, scenario, block[:, 0]))
        else:  # disturbance.<channel>.bound
            channel = rest.split(".")[0]
            pert = getattr(spec.disturbance, channel)
            nominal = 0.0
            if scenario is not None:
                ch = getattr(scenario.disturbance, channel)
                if ch.kind != "random":
                    raise ScenarioError(
                        f"sweep.disturbance.{channel}: only a random channel's bound can vary "
                        f"(disturbance.{channel}.kind = {ch.kind!r}); set kind = \"random\"",
                        field=f"sweep.disturbance.{channel}")
                nominal = ch.bound
            columns[name] = np.maximum(0.0, pert.apply(nominal, pert.transform(block[:, 0])))
    if scenario is not None and _per_sample_disturbance(spec, scenario):
        columns["disturbance.seed"] = _sample_seeds(seed, n, DISTURBANCE_SEEDS, 0)
    if scenario is not None and _per_sample_sensors(spec, scenario):
        columns["sensors.seed"] = _sample_seeds(seed, n, SENSOR_SEEDS, 11)
    table = pd.DataFrame(columns, index=pd.RangeIndex(n, name="sample"))
    if scenario is not None:
        check_samples(table)
    return table


def _vehicle_values(spec: SweepSpec, scenario, knob: str, u: np.ndarray) -> np.ndarray:
    """The column ``vehicle.<knob>`` from unit draws ``u``, rounded to what the step allows."""
    field = f"sweep.vehicle.{knob}"
    if scenario is None:
        raise ScenarioError(f"sweep: vehicle.{knob} is perturbed around the scenario's value; "
                            f"pass the scenario to draw_samples", field=field)
    nominal = getattr(scenario.vehicle, knob)
    if nominal is None:
        raise ScenarioError(f"{field}: the scenario has no vehicle.{knob} to perturb; set one "
                            f"in [vehicle]", field=field)
    pert = getattr(spec.vehicle, knob)
    value = np.maximum(0.0, pert.apply(float(nominal), pert.transform(u)))
    dt = scenario.solver.dt
    if knob == "delay":
        value = np.round(value / dt) * dt
    elif knob == "control_rate":
        steps = np.maximum(1.0, np.round(1.0 / (np.maximum(value, 1e-300) * dt)))
        value = 1.0 / (steps * dt)
    return value


def _sensor_values(spec: SweepSpec, scenario, u: np.ndarray) -> dict[str, np.ndarray]:
    """The ``sensors.<channel>.noise|bias`` columns: the scenario's stds times a drawn scale."""
    field = "sweep.sensors.noise_scale"
    if scenario is None or not scenario.sensors.active:
        raise ScenarioError(f"{field}: the scenario's [sensors] has no noise or bias to scale "
                            "(pass the scenario, and give a channel a std)", field=field)
    pert = spec.sensors.noise_scale
    scale = np.maximum(0.0, pert.apply(1.0, pert.transform(u)))
    out = {}
    for channel in SENSOR_CHANNELS:
        for kind in ("noise", "bias"):
            std = getattr(getattr(scenario.sensors, channel), kind)
            if std > 0.0:
                out[f"sensors.{channel}.{kind}"] = std * scale
    return out


def _nominal(array, index, name):
    if array is None:
        raise ScenarioError(f"sweep: {name} is perturbed around its nominal value; pass the "
                            f"scenario to draw_samples", field=f"sweep.{name}")
    return float(array[index])


def check_samples(table) -> None:
    """Raise :class:`ScenarioError` at the first sample whose values are not admissible."""
    for column in table.columns:
        values = table[column].to_numpy()
        name = column.rsplit(".", 1)[-1]
        if column.startswith(("params.", "controller.params.")):
            bad = ~(values > 0.0) if name in _POSITIVE_PARAMS else ~(values >= 0.0)
            allowed = "> 0" if name in _POSITIVE_PARAMS else ">= 0"
        elif column.startswith("gains."):
            bad, allowed = ~(values > 0.0), "> 0"
        elif column == "disturbance.seed":
            bad, allowed = values < 0, ">= 0"
        else:
            bad, allowed = ~np.isfinite(values), "finite"
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ScenarioError(
                f"sample {table.index[i]}: {column} = {values[i]!r}, allowed {allowed} (the "
                f"perturbation is too wide: narrow it, or truncate it with low/high)",
                field=column)


def tilt_direction(q_nominal: np.ndarray, angle: np.ndarray, azimuth: np.ndarray) -> np.ndarray:
    """Unit directions at ``angle`` (n,) from the unit ``q_nominal`` (3,), rad.

    The tilt axis is ``cos(azimuth) a + sin(azimuth) b``, with ``a`` the unit projection of the
    first coordinate axis least aligned with ``q_nominal`` onto its normal plane and
    ``b = q_nominal × a``; ``q`` is rotated about that axis (Rodrigues), so the angle between the
    result and ``q_nominal`` is exactly ``angle``. Returns (n, 3).
    """
    q = np.asarray(q_nominal, dtype=float)
    q = q / np.linalg.norm(q)
    e = np.eye(3)[int(np.argmin(np.abs(q)))]
    a = e - (e @ q) * q
    a /= np.linalg.norm(a)
    b = np.cross(q, a)
    azimuth = np.asarray(azimuth, dtype=float)
    angle = np.asarray(angle, dtype=float)
    axis = (elementwise(math.cos, azimuth)[:, None] * a
            + elementwise(math.sin, azimuth)[:, None] * b)  # ⊥ q
    # Rodrigues with axis ⊥ q: q cos θ + (axis × q) sin θ
    return (elementwise(math.cos, angle)[:, None] * q
            + elementwise(math.sin, angle)[:, None] * np.cross(axis, q))
