"""Scenario -> kernel arrays: the one place a scenario becomes the inputs of a time loop.

:func:`compile_scenario` projects the initial state onto the manifold (E28), builds the time
grid and samples the reference and the disturbances on it; :func:`initial_full_state` gives the
(48,) state of the elastic / attitude-layer loop from it. Batches build their per-row arrays
on top of the same projection.
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from twinlift.control.attitude import desired_attitude
from twinlift.engine.controllers import controller_data, law_of
from twinlift.engine.structs import Model, Options, Signals
from twinlift.errors import InitialStateProjectedWarning
from twinlift.layout import (
    F_R_1,
    FULL_SIZE,
    INT_EULER,
    LAW_CODES,
    MODEL_ELASTIC,
    MODELS,
    P_L_C,
    P_M_Q,
    SPHERE_PAIRS,
    STATE_SIZE,
    V_ON,
)
from twinlift.models.elastic import elastic_state_from_reduced
from twinlift.models.reduced import solve_tensions
from twinlift.reference import sample_reference
from twinlift.scenario import Scenario


def project_initial_state(x0: np.ndarray, warn: bool = True,
                          stacklevel: int = 3) -> tuple[np.ndarray, dict[str, float]]:
    """Normalise the unit vectors of a (24,) state and project each ω onto its tangent plane.

    Returns the projected copy and the deviations that were removed: ``|q| − 1`` and ``ω·q̂``
    for ``q_r, q_1, q_2``. Warns (:class:`InitialStateProjectedWarning`) when any exceeds 1e-12.
    """
    x = np.array(x0, dtype=float)
    names = ("q_r", "q_1", "q_2")
    omegas = ("omega_r", "omega_1", "omega_2")
    removed: dict[str, float] = {}
    for (iq, iw), qname, wname in zip(SPHERE_PAIRS, names, omegas, strict=True):
        q = x[iq:iq + 3]
        length = float(np.linalg.norm(q))
        q_unit = q / length
        normal = float(x[iw:iw + 3] @ q_unit)
        removed[f"|{qname}| - 1"] = length - 1.0
        removed[f"{wname}.{qname}"] = normal
        x[iq:iq + 3] = q_unit
        x[iw:iw + 3] -= normal * q_unit
    off = {k: v for k, v in removed.items() if abs(v) > 1e-12}
    if warn and off:
        detail = ", ".join(f"{k} = {v:+.3g}" for k, v in off.items())
        warnings.warn(f"initial state was off the manifold and has been projected: {detail}",
                      InitialStateProjectedWarning, stacklevel=stacklevel)
    return x, removed


def vehicle_array(sc: Scenario) -> np.ndarray:
    """``Model.vehicle`` (VEH_SIZE,): ``[vehicle]``, ``[sensors]`` and ``[estimator]`` for the
    step of ``sc``; ``V_ON`` when any differs from the ideal (the held-input path of the
    vehicle)."""
    return vehicle_array_of(sc.vehicle, sc.sensors, sc.estimator, sc.solver.dt)


def vehicle_array_of(vehicle, sensors, estimator, dt: float) -> np.ndarray:
    """``Model.vehicle`` (VEH_SIZE,) of the three tables for plant step ``dt`` (s)."""
    out = vehicle.to_array(dt)
    sensors.fill(out)
    estimator.fill(out, sensors, dt * vehicle.control_steps(dt))
    out[V_ON] = 1.0 if (vehicle.active or sensors.active or estimator.active) else 0.0
    return out


@dataclass(frozen=True)
class Compiled:
    """Kernel inputs shared by every model: projected initial state, grids, sampled signals."""

    x0: np.ndarray  # (24,) projected reduced initial state
    t: np.ndarray  # (n_steps+1,) s
    ref_stride: int  # 1 (Euler) or 2 (RK4 stages need t + h/2)
    xd: np.ndarray  # (m, 5, 3)
    qd: np.ndarray  # (m, 5, 3)
    dist: np.ndarray  # (m, 4, 3)
    params: np.ndarray  # (6,) the plant's parameters
    gains: np.ndarray  # (8,)
    p_ctrl: np.ndarray  # (6,) the parameters the controller believes ([controller.params])
    model: Model | None = None
    options: Options | None = None
    signals: Signals | None = None
    controller: str = "geometric"  # the control law ([controller] kind)

    @property
    def n_steps(self) -> int:
        return self.t.size - 1

    def reference_at_samples(self, n_samples: int) -> np.ndarray:
        """(n_samples, 2, 3): x_d and q̃_r at the recorded samples."""
        rows = slice(0, n_samples * self.ref_stride, self.ref_stride)
        out = np.empty((n_samples, 2, 3))
        out[:, 0] = self.xd[rows, 0]
        out[:, 1] = self.qd[rows, 0]
        return out


def compile_scenario(sc: Scenario, *, warn: bool = True) -> Compiled:
    """The kernel inputs of a scenario: the one place a scenario becomes arrays.

    Projects the initial state (warning once by how much, E28, unless ``warn`` is false),
    builds the time grid and samples the reference and the disturbances on it (at half steps
    too for the RK4 stages).
    """
    x0, _ = project_initial_state(sc.initial.to_array(), warn=warn, stacklevel=4)
    solver = sc.solver
    n_steps = solver.n_steps
    t = np.arange(n_steps + 1) * solver.dt
    # RK4 stages need the reference and the disturbances at t + h/2 too
    ref_stride = 1 if solver.integrator_code == INT_EULER else 2
    xd, qd, dist = sampled_signals(sc.reference, sc.disturbance, ref_stride, int(n_steps),
                                   float(solver.dt))
    params, gains = sc.params.to_array(), sc.gains.to_array()
    p_ctrl = sc.controller_params.to_array()
    plant = MODELS[sc.model]
    cable_k, cable_c = sc.cable.stiffness_and_damping(sc.params.m_Q)
    model = Model(plant, bool(sc.attitude.enabled),
                  bool(sc.cable.tension_only and plant == MODEL_ELASTIC), params, p_ctrl, gains,
                  sc.controller.feedforward_code, float(cable_k), float(cable_c),
                  sc.attitude.to_array(), np.array(sc.params.J_Q, dtype=float),
                  controller_data(sc), vehicle_array(sc), LAW_CODES[sc.controller.kind])
    options = Options(solver.integrator_code, float(solver.dt), int(n_steps),
                      float(sc.controller.min_cable_force), float(solver.divergence_limit),
                      float(solver.min_separation))
    signals = shared_signals(xd, qd, dist, ref_stride)
    return Compiled(x0, t, ref_stride, xd, qd, dist, params, gains, p_ctrl, model, options,
                    signals, sc.controller.kind)


#: the signals of the last few (reference, disturbance, grid) sampled: a run of the same
#: scenario again (other gains, another law, another recorder) reads them instead of sampling
#: 10^4-10^5 rows again (about a quarter of a 20-s paper run outside its loop); the kernels only
#: read them. Entries over SIGNAL_CACHE_BYTES are not kept.
_SIGNALS: OrderedDict = OrderedDict()
SIGNAL_CACHE_ENTRIES = 4
SIGNAL_CACHE_BYTES = 32 * 2**20


def sampled_signals(reference, disturbance, stride: int, n_steps: int,
                    dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(xd, qd, dist)``: the reference (m, 5, 3) and the disturbances (m, 4, 3) on the grid
    ``t = i dt / stride``, i = 0 .. stride n_steps (the same arrays for the same arguments,
    from a small cache; a reference that cannot be hashed is sampled every time)."""
    try:
        key = (reference, disturbance, stride, n_steps, dt)
        hash(key)
    except TypeError:
        key = None
    if key is not None and key in _SIGNALS:
        _SIGNALS.move_to_end(key)
        return _SIGNALS[key]
    t_ref = np.arange(stride * n_steps + 1) * (dt / stride)
    xd, qd = sample_reference(reference, t_ref)
    dist = np.ascontiguousarray(disturbance.sample(t_ref), dtype=float)
    if key is not None and xd.nbytes + qd.nbytes + dist.nbytes <= SIGNAL_CACHE_BYTES:
        _SIGNALS[key] = (xd, qd, dist)
        while len(_SIGNALS) > SIGNAL_CACHE_ENTRIES:
            _SIGNALS.popitem(last=False)
    return xd, qd, dist


def shared_signals(xd: np.ndarray, qd: np.ndarray, dist: np.ndarray, stride: int) -> Signals:
    """Signals sampled on the grid, the same for every sample (no per-sample random channel)."""
    return Signals(xd, qd, dist, int(stride), np.zeros(4, dtype=np.int64), np.ones(4),
                   np.zeros(4), np.zeros(4, dtype=np.int64), np.int64(0))


def initial_full_state(sc: Scenario, prep: Compiled, *, x0: np.ndarray | None = None,
                       params: np.ndarray | None = None, p_ctrl: np.ndarray | None = None,
                       gains: np.ndarray | None = None) -> np.ndarray:
    """The (48,) initial state of the full plant from the projected reduced initial state.

    Elastic cables start at their static stretch ``l_j = L_c + T_j/k`` — ``T_j`` the reduced
    model's tension under the initial command, i.e. on the slow manifold of §2.2 — or
    unstretched (``l_j = L_c``), with ``l̇_j = 0``. Quadrotors start aligned with their first
    desired attitude ``R_jd(0)``, at rest (``Ω_j = 0``). ``x0``, ``params``, ``p_ctrl`` and
    ``gains`` replace the compiled ones (one row of a batch).
    """
    x0 = prep.x0 if x0 is None else x0
    params = prep.params if params is None else params
    p_ctrl = prep.p_ctrl if p_ctrl is None else p_ctrl
    gains = prep.gains if gains is None else gains
    law = law_of(prep.controller)
    u_1, u_2, _, _ = law(prep.model._replace(p_ctrl=np.asarray(p_ctrl, dtype=float),
                                             gains=np.asarray(gains, dtype=float)),
                         x0, prep.xd[0], prep.qd[0], np.empty(8), False)
    X = np.zeros(FULL_SIZE)
    if sc.model == "elastic":
        k, _ = sc.cable.stiffness_and_damping(float(params[P_M_Q]))
        L_c = float(params[P_L_C])
        if sc.cable.start == "static":
            T = solve_tensions(x0, u_1, u_2, params)
            if sc.cable.tension_only:  # a unilateral cable cannot start compressed
                T = (max(T[0], 0.0), max(T[1], 0.0))
            lengths = (L_c + T[0] / k, L_c + T[1] / k)
        else:
            lengths = (L_c, L_c)
        X[:STATE_SIZE] = elastic_state_from_reduced(x0, lengths, (0.0, 0.0), params)
    else:
        X[:STATE_SIZE] = x0
    if sc.attitude.enabled:
        b1d = np.array(sc.attitude.b1d) / np.linalg.norm(sc.attitude.b1d)
        for j, u in ((1, u_1), (2, u_2)):
            R = np.empty((3, 3))
            desired_attitude(u, (b1d[0], b1d[1], b1d[2]), R)
            start = F_R_1 + 12 * (j - 1)
            X[start:start + 9] = R.ravel()
    return X
