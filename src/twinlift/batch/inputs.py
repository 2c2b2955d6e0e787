"""A batch's inputs: what its scenarios share, and each scenario's own arrays.

:class:`BatchProblem` holds what every scenario of a batch shares (the reference and disturbance
grids, sampled once, and the options); :class:`BatchArrays` holds each scenario's own kernel
inputs (initial state, plant and controller parameters, gains, disturbance seed and bounds), built
from a sample table (:func:`arrays_from_samples`, columns of :mod:`twinlift.sampling`) or from
arrays (:func:`direct_arrays`). :func:`sample_scenario` goes the other way: one row of a table
as a scenario of its own, which :func:`twinlift.simulate` runs to the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twinlift.batch.vehicle_rows import is_vehicle_column, vehicle_changes, vehicle_rows
from twinlift.engine.compile import (
    Compiled,
    compile_scenario,
    project_initial_state,
)
from twinlift.errors import ScenarioError
from twinlift.layout import (
    GAIN_FIELDS,
    GAIN_SIZE,
    P_L_R,
    PARAM_FIELDS,
    PARAM_SIZE,
    Q_1,
    Q_2,
    STATE_FIELDS,
    STATE_SIZE,
    V_ON,
)
from twinlift.sampling import DISTURBANCE_CHANNELS
from twinlift.state import writable


@dataclass(frozen=True, eq=False)
class BatchProblem:
    """What every scenario of a batch shares: the reference and disturbance grids and options.

    Built once by :meth:`from_scenario` (the reference is sampled once, here) and sent as is to
    every chunk and every Dask worker, so all of them use the same bits.
    """

    n_steps: int
    dt: float
    ref_stride: int
    xd: np.ndarray  # (m, 5, 3)
    qd: np.ndarray  # (m, 5, 3)
    shared_dist: np.ndarray  # (m, 4, 3)
    random_channel: np.ndarray  # (4,) int64: 1 for a random channel drawn per sample
    hold: np.ndarray  # (4,)
    channel_seed: np.ndarray  # (4,) int64
    nominal_bound: np.ndarray  # (4,)
    ff_mode: int
    method: int
    min_cable_force: float
    divergence_limit: float
    min_separation: float
    settle_fraction: float
    tolerance: float
    window: float
    #: the success criteria (the scenario's [success], tolerance and window as above)
    success: object
    #: (CRITERIA_SIZE,) the criteria as the kernels read them (engine/record.py, CR_*)
    criteria: np.ndarray
    x0: np.ndarray  # (24,) the scenario's initial state, as given (unprojected)
    p_nominal: np.ndarray  # (6,)
    gains_nominal: np.ndarray  # (8,)
    J_r_given: bool  # False: J_r follows m_r, L_r by J_r_rule when they vary
    J_r_rule: str = "uniform"  # params.J_r_rule (twinlift.params.rod_inertia_by_rule)
    #: the controller's nominal parameters ([controller.params] applied; default: the plant's)
    p_ctrl_nominal: np.ndarray | None = None
    ctrl_J_r_given: bool = False
    ctrl_J_r_rule: str = "uniform"
    #: the scenario compiled once (engine/compile.py): static model, options, signals
    compiled: Compiled | None = None
    #: the scenario itself (its cable and attitude options give each row's initial plant state)
    scenario: object = None

    @property
    def duration(self) -> float:
        return self.n_steps * self.dt

    @property
    def controller_nominal(self) -> np.ndarray:
        """(6,) the controller's nominal parameters (the plant's unless [controller.params])."""
        return self.p_nominal if self.p_ctrl_nominal is None else self.p_ctrl_nominal

    @classmethod
    def from_scenario(cls, scenario, *, settle_fraction: float = 0.02,
                      tolerance: float | None = None, window: float | None = None,
                      per_sample_disturbance: bool = True) -> BatchProblem:
        """``tolerance`` and ``window`` (None: the scenario's ``[success]``) decide both
        ``converged`` and the verdict's tracking criterion."""
        from twinlift.engine.record import criteria_array
        from twinlift.scenario import Scenario

        if not isinstance(scenario, Scenario):
            raise ScenarioError(f"scenario: expected a twinlift.Scenario, got "
                                f"{type(scenario).__name__}", field="scenario")
        tolerance = scenario.success.tolerance if tolerance is None else tolerance
        window = scenario.success.window if window is None else window
        if scenario.solver.adaptive:
            raise ScenarioError(f"solver.integrator = {scenario.solver.integrator!r}: "
                                "simulate_batch runs the fixed-step integrators (euler, "
                                "rk4-zoh, rk4)", field="solver.integrator")
        for name, value in (("settle_fraction", settle_fraction), ("tolerance", tolerance)):
            if not (np.isfinite(value) and value > 0):
                raise ScenarioError(f"{name} = {value!r}: must be a finite number > 0", field=name)
        if not (np.isfinite(window) and window >= 0):
            raise ScenarioError(f"window = {window!r}: must be a finite number >= 0",
                                field="window")
        solver = scenario.solver
        controller = scenario.controller_params
        n_steps = solver.n_steps
        compiled = compile_scenario(scenario, warn=False)  # the reference, sampled once
        ref_stride, xd, qd, shared = compiled.ref_stride, compiled.xd, compiled.qd, compiled.dist
        random_channel = np.zeros(4, dtype=np.int64)
        hold = np.ones(4)
        channel_seed = np.zeros(4, dtype=np.int64)
        nominal_bound = np.zeros(4)
        for c, name in enumerate(DISTURBANCE_CHANNELS):
            ch = getattr(scenario.disturbance, name)
            hold[c] = ch.hold
            channel_seed[c] = ch.seed
            nominal_bound[c] = ch.bound if ch.kind != "none" else 0.0
            if per_sample_disturbance and ch.kind == "random":
                random_channel[c] = 1
        return cls(
            n_steps=n_steps, dt=solver.dt, ref_stride=ref_stride, xd=xd, qd=qd,
            shared_dist=shared, random_channel=random_channel, hold=hold,
            channel_seed=channel_seed, nominal_bound=nominal_bound,
            ff_mode=scenario.controller.feedforward_code, method=solver.integrator_code,
            min_cable_force=scenario.controller.min_cable_force,
            divergence_limit=solver.divergence_limit, min_separation=solver.min_separation,
            settle_fraction=float(settle_fraction), tolerance=float(tolerance),
            window=float(window),
            success=scenario.success.model_copy(update={"tolerance": float(tolerance),
                                                        "window": float(window)}),
            criteria=criteria_array(scenario.success, solver.dt), x0=scenario.initial.to_array(),
            p_nominal=scenario.params.to_array(), gains_nominal=scenario.gains.to_array(),
            J_r_given=scenario.params.J_r is not None, J_r_rule=scenario.params.J_r_rule,
            p_ctrl_nominal=controller.to_array(), ctrl_J_r_given=controller.J_r is not None,
            ctrl_J_r_rule=controller.J_r_rule, compiled=compiled, scenario=scenario)


@dataclass(frozen=True, eq=False)
class BatchArrays:
    """Per-sample kernel inputs, each with N rows (C-contiguous float64 unless noted)."""

    x0: np.ndarray  # (N, 24), projected onto the manifold
    p_ctrl: np.ndarray  # (N, 6)
    p_plant: np.ndarray  # (N, 6)
    gains: np.ndarray  # (N, 8)
    sample_seed: np.ndarray  # (N,) int64
    bound: np.ndarray  # (N, 4)
    vehicle: np.ndarray  # (N, VEH_SIZE) vehicle and sensor options (batch/vehicle_rows.py)

    def __post_init__(self):
        # one array type per field (C-contiguous, writeable, float64 / int64): Numba compiles
        # a kernel once per argument type, and a read-only view (a broadcast, a DataFrame's
        # values) or an int64/uint64 seed would cost another cold compile of the whole kernel
        for name in _FIELDS:
            dtype = np.int64 if name == "sample_seed" else np.float64
            object.__setattr__(self, name, writable(getattr(self, name), dtype))

    def __len__(self) -> int:
        return self.x0.shape[0]

    def rows(self, start: int, stop: int) -> BatchArrays:
        """Rows ``start .. stop-1``."""
        return self.take(slice(start, stop))

    def take(self, rows) -> BatchArrays:
        """The rows ``rows`` (a slice or an index array), copied."""
        return BatchArrays(*(np.ascontiguousarray(getattr(self, name)[rows])
                             for name in _FIELDS))


_FIELDS = ("x0", "p_ctrl", "p_plant", "gains", "sample_seed", "bound", "vehicle")


_AXES = ("x", "y", "z")


def initial_states_from_samples(problem: BatchProblem, samples) -> np.ndarray:
    """The unprojected (N, 24) initial states of a sample table (cable tilts, offsets)."""
    from twinlift.sampling import tilt_direction

    n = len(samples)
    x0 = np.tile(problem.x0, (n, 1))
    for j, start in ((1, Q_1), (2, Q_2)):
        angle = f"initial.cable_angle_{j}"
        if angle in samples:
            azimuth = f"initial.cable_azimuth_{j}"
            if azimuth not in samples:
                raise ScenarioError(f"samples: column {angle!r} needs {azimuth!r} too",
                                    field=azimuth)
            x0[:, start:start + 3] = tilt_direction(problem.x0[start:start + 3],
                                                    samples[angle].to_numpy(float),
                                                    samples[azimuth].to_numpy(float))
    for name, start in (("x_r", STATE_FIELDS["x_r"]), ("v_r", STATE_FIELDS["v_r"])):
        cols = [f"initial.{name}_offset.{a}" for a in _AXES]
        present = [c in samples for c in cols]
        if any(present):
            if not all(present):
                raise ScenarioError(f"samples: offset columns {cols} must come together",
                                    field=cols[present.index(False)])
            x0[:, start:start + 3] += samples[cols].to_numpy(float)
    return x0


def _known_column(column: str) -> bool:
    import re

    params = "|".join(PARAM_FIELDS)
    gains = "|".join(GAIN_FIELDS)
    channels = "|".join(DISTURBANCE_CHANNELS)
    patterns = (rf"(controller\.)?params\.({params})", rf"gains\.({gains})",
                r"initial\.cable_(angle|azimuth)_[12]", r"initial\.[xv]_r_offset\.[xyz]",
                rf"disturbance\.({channels})\.bound", r"disturbance\.seed")
    return any(re.fullmatch(p, column) for p in patterns) or is_vehicle_column(column)


def arrays_from_samples(problem: BatchProblem, samples) -> BatchArrays:
    """Kernel inputs of a sample table (columns of :mod:`twinlift.sampling`)."""
    from twinlift.sampling import check_samples

    unknown = [c for c in samples.columns if not _known_column(str(c))]
    if unknown:
        raise ScenarioError(
            f"samples: unknown column {unknown[0]!r}; allowed: params.<name>, "
            f"controller.params.<name>, gains.<name>, initial.cable_angle_<j>, "
            f"initial.cable_azimuth_<j>, initial.x_r_offset.<x|y|z>, initial.v_r_offset.<x|y|z>, "
            f"disturbance.<channel>.bound, disturbance.seed, vehicle.<knob>, "
            f"sensors.<channel>.noise|bias, sensors.seed", field=str(unknown[0]))
    check_samples(samples)
    n = len(samples)
    p_plant = np.tile(problem.p_nominal, (n, 1))
    p_ctrl = np.tile(problem.controller_nominal, (n, 1))
    for name, index in PARAM_FIELDS.items():
        if f"params.{name}" in samples:
            p_plant[:, index] = samples[f"params.{name}"].to_numpy(float)
        if f"controller.params.{name}" in samples:
            p_ctrl[:, index] = samples[f"controller.params.{name}"].to_numpy(float)
    # J_r omitted (plant or controller): it follows that side's m_r, L_r by its rule
    from twinlift.layout import P_J_R, P_M_R
    from twinlift.params import rod_inertia_by_rule

    for p, prefix, given, rule in (
            (p_plant, "params.", problem.J_r_given, problem.J_r_rule),
            (p_ctrl, "controller.params.", problem.ctrl_J_r_given, problem.ctrl_J_r_rule)):
        if (not given and f"{prefix}J_r" not in samples
                and (f"{prefix}m_r" in samples or f"{prefix}L_r" in samples)):
            p[:, P_J_R] = rod_inertia_by_rule(rule, p[:, P_M_R], p[:, P_L_R])
    gains = np.tile(problem.gains_nominal, (n, 1))
    for name, index in GAIN_FIELDS.items():
        if f"gains.{name}" in samples:
            gains[:, index] = samples[f"gains.{name}"].to_numpy(float)
    bound = np.tile(problem.nominal_bound, (n, 1))
    for c, channel in enumerate(DISTURBANCE_CHANNELS):
        column = f"disturbance.{channel}.bound"
        if column in samples:
            if not problem.random_channel[c]:
                raise ScenarioError(f"samples: {column} varies, but disturbance.{channel} is not "
                                    f"a per-sample random channel", field=column)
            bound[:, c] = samples[column].to_numpy(float)
    if "disturbance.seed" in samples:
        seeds = samples["disturbance.seed"].to_numpy(np.int64)
    else:
        seeds = np.zeros(n, dtype=np.int64)
        if problem.random_channel.any():
            raise ScenarioError("samples: the scenario has random disturbance channels drawn per "
                                "sample but the table has no 'disturbance.seed' column (or build "
                                "the problem with per_sample_disturbance=False)",
                                field="disturbance.seed")
    x0 = project_states(problem, initial_states_from_samples(problem, samples))
    return BatchArrays(x0=x0, p_ctrl=np.ascontiguousarray(p_ctrl),
                       p_plant=np.ascontiguousarray(p_plant), gains=np.ascontiguousarray(gains),
                       sample_seed=np.ascontiguousarray(seeds), bound=np.ascontiguousarray(bound),
                       vehicle=vehicle_rows(problem.scenario, samples))


def project_states(problem: BatchProblem, x0: np.ndarray) -> np.ndarray:
    """Each row projected exactly as :func:`twinlift.simulate` projects an initial state."""
    x0 = np.asarray(x0, dtype=float)
    out = np.empty_like(x0)
    nominal = problem.x0
    projected_nominal = None
    for i in range(x0.shape[0]):
        if np.array_equal(x0[i], nominal):  # the common case: one projection for all
            if projected_nominal is None:
                projected_nominal = project_initial_state(nominal, warn=False)[0]
            out[i] = projected_nominal
        else:
            out[i] = project_initial_state(x0[i], warn=False)[0]
    return np.ascontiguousarray(out)


def _per_sample(value, width, n_default, name):
    a = np.asarray(value, dtype=float)
    if a.ndim == 1:
        if a.shape[0] != width:
            raise ScenarioError(f"{name}: expected shape (N, {width}) or ({width},), got "
                                f"{a.shape}", field=name)
        return None, a
    if a.ndim != 2 or a.shape[1] != width:
        raise ScenarioError(f"{name}: expected shape (N, {width}) or ({width},), got {a.shape}",
                            field=name)
    if not np.all(np.isfinite(a)):
        raise ScenarioError(f"{name}: non-finite values", field=name)
    return a.shape[0], a


def direct_arrays(problem, initial_states, params, controller_params, gains) -> BatchArrays:
    given = {"initial_states": (initial_states, STATE_SIZE, problem.x0),
             "params": (params, PARAM_SIZE, problem.p_nominal),
             "controller_params": (controller_params, PARAM_SIZE, problem.controller_nominal),
             "gains": (gains, GAIN_SIZE, problem.gains_nominal)}
    sizes = {}
    values = {}
    for name, (value, width, default) in given.items():
        if value is None:
            values[name] = default
            continue
        rows, values[name] = _per_sample(value, width, None, name)
        if rows is not None:
            sizes[name] = rows
    if len(set(sizes.values())) > 1:
        raise ScenarioError(f"per-sample arrays disagree on N: {sizes}", field=next(iter(sizes)))
    n = next(iter(sizes.values())) if sizes else 1

    def rows(a):
        return np.ascontiguousarray(np.broadcast_to(a, (n, a.shape[-1])), dtype=float)

    p_plant, p_ctrl, g = rows(values["params"]), rows(values["controller_params"]), rows(
        values["gains"])
    for name, a in (("params", p_plant), ("controller_params", p_ctrl)):
        if np.any(a[:, [0, 1, 2, 3, 4]] <= 0) or np.any(a[:, 5] < 0):
            i = int(np.argmax(np.any(a[:, :5] <= 0, axis=1) | (a[:, 5] < 0)))
            raise ScenarioError(f"{name}[{i}] = {a[i].tolist()}: masses, lengths and J_r must be "
                                f"> 0 and g >= 0", field=name)
    if np.any(g <= 0):
        i = int(np.argmax(np.any(g <= 0, axis=1)))
        raise ScenarioError(f"gains[{i}] = {g[i].tolist()}: every gain must be > 0",
                            field="gains")
    x0 = project_states(problem, rows(values["initial_states"]))
    if problem.random_channel.any():
        raise ScenarioError("random disturbance channels need per-sample seeds: use a samples "
                            "table with a 'disturbance.seed' column", field="disturbance")
    return BatchArrays(x0=x0, p_ctrl=p_ctrl, p_plant=p_plant, gains=g,
                       sample_seed=np.zeros(n, dtype=np.int64),
                       bound=np.tile(problem.nominal_bound, (n, 1)),
                       vehicle=np.tile(problem.compiled.model.vehicle, (n, 1)))


def sample_scenario(scenario, samples, row: int):
    """The scenario of sample ``row`` (position) of a table, for :func:`twinlift.simulate`.

    Returns ``(scenario, notes)``; ``notes`` says why ``simulate`` of the returned scenario
    would not reproduce the sample exactly, and is empty but for one case: a plant-controller
    mismatch is written as ``[controller.params]`` (every field, ``J_r`` explicit), a per-sample
    random disturbance as ``disturbance.seed`` (``simulate`` draws the same counter-based
    realisation) and the sample's vehicle and sensors as ``[vehicle]`` and ``[sensors]``; only
    an ideal-vehicle row of a batch whose other rows have a vehicle ran on another plant
    (:mod:`twinlift.batch.vehicle_rows`).
    """
    from twinlift.sampling import DISTURBANCE_CHANNELS as channels

    problem = BatchProblem.from_scenario(scenario)
    one = samples.iloc[[row]]
    x0 = initial_states_from_samples(problem, one)[0]
    changes: dict[str, object] = {}
    notes: list[str] = []
    for name in PARAM_FIELDS:
        column = f"params.{name}"
        if column in one:
            changes[column] = float(one[column].iloc[0])
    # an omitted J_r stays omitted: the scenario resolves it by J_r_rule, as the batch does
    for name in GAIN_FIELDS:
        if f"gains.{name}" in one:
            changes[f"gains.{name}"] = float(one[f"gains.{name}"].iloc[0])
    for name, start in STATE_FIELDS.items():
        changes[f"initial.{name}"] = [float(v) for v in x0[start:start + 3]]
    for channel in channels:
        column = f"disturbance.{channel}.bound"
        if column in one:
            changes[column] = float(one[column].iloc[0])
    if "disturbance.seed" in one and any(
            getattr(scenario.disturbance, ch).kind == "random" for ch in channels):
        # the per-sample realisation: simulate draws the same one from disturbance.seed
        changes["disturbance.seed"] = int(one["disturbance.seed"].iloc[0])
    changes.update(vehicle_changes(scenario, one))
    vehicle_columns = [c for c in samples.columns if is_vehicle_column(str(c))]
    if vehicle_columns and not vehicle_rows(scenario, one)[0, V_ON] \
            and vehicle_rows(scenario, samples[vehicle_columns])[0, V_ON]:
        notes.append("this sample has the ideal vehicle, but others of its batch do not: the "
                     "batch ran it on the held-input vehicle path, `twinlift run` takes the "
                     "reduced plant (the same model, not the same bits)")
    index = samples.index[row]
    changes["name"] = f"{scenario.name}-sample-{index}"
    changes["description"] = (f"sample {index} of a sweep of {scenario.name!r}"
                              + ("; " + "; ".join(notes) if notes else ""))
    data = scenario.to_dict()
    data.pop("sweep", None)
    from twinlift.scenario import Scenario

    replay = Scenario.from_dict(data).replace(changes)
    # the controller's parameters of this row, exactly: [controller.params] when they differ
    # from what the replayed scenario gives its controller (a plant-controller mismatch)
    rows = arrays_from_samples(problem, one[[c for c in one.columns if _known_column(str(c))]])
    p_plant, p_ctrl = rows.p_plant[0], rows.p_ctrl[0]
    if (replay.params.to_array() != p_plant).any():  # not expected: the same rule, the same ops
        replay = replay.replace({f"params.{name}": float(p_plant[index])
                                 for name, index in PARAM_FIELDS.items()})
    if (replay.controller_params.to_array() != p_ctrl).any():
        replay = replay.replace({"controller.params": {
            name: float(p_ctrl[index]) for name, index in PARAM_FIELDS.items()}})
    return replay, notes
