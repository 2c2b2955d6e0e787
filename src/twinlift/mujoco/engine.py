"""twinlift's controller on MuJoCo's plant: :class:`MujocoSystem` and :func:`simulate_mujoco`.

The closed loop is the native loop's per-sample sequence (``docs/architecture.md``, "one step
= evaluate → guards → recorder → advance") with MuJoCo as the plant:

* **evaluate**: the state ``X_k`` (48 slots) is read from MuJoCo's ``qpos``/``qvel``
  (:class:`twinlift.mujoco.model.StateMap`), :meth:`twinlift.Controller.step` computes the
  command at ``t_k = k·dt`` (``data.time`` is set from the step index: MuJoCo's clock adds ``dt``
  at every step and drifts by round-off), ``mj_forward`` gives the tendon lengths and rates, from
  which the tensions are formed by the law MuJoCo applies;
* **guards and events**: the engine's own compiled checks (``twinlift.guards``) and event
  buffers (``twinlift.events``), the same order and codes;
* **record**: the series of :func:`twinlift.engine.series.series_arrays`, wrapped in the same
  :class:`twinlift.Result`;
* **advance**: one ``mj_step`` with MuJoCo's ``RK4``. ``data.ctrl`` is held over the step, which
  *is* ``rk4-zoh``: without the attitude layer the thrust vectors ``u_j`` (world-axis motors),
  with it the thrust magnitudes ``f_j`` (a motor along the body z axis, so the force turns with
  the body) and the body moments ``M_j``. For ``rk4`` the controller is re-evaluated at every
  RK4 stage from MuJoCo's control callback (``mujoco.set_mjcb_control``, installed for the run
  and restored after it) with :meth:`twinlift.Controller.evaluate` (memory not advanced), at
  the stage times ``t_k + (0, ½, ½, 1)·dt``. The §6 disturbances are written into
  ``xfrc_applied`` from the same callback at each stage, with the values twinlift samples.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from twinlift.control.attitude import attitude_errors, desired_rates_backward
from twinlift.controller import Controller
from twinlift.engine import driver
from twinlift.engine.compile import compile_scenario
from twinlift.engine.loop import cable_transition, limit_transitions, stop_run
from twinlift.engine.plants import measure
from twinlift.engine.record import (
    C_N_EVENTS,
    C_SLACK_1,
    C_SLACK_2,
    new_carry,
)
from twinlift.engine.series import (
    has_vehicle,
    initial_plant_state,
    series_arrays,
    series_result,
)
from twinlift.errors import ScenarioError
from twinlift.events import (
    EV_HEADING_SINGULAR,
    EV_NON_FINITE,
    EV_THRUST_SINGULAR,
    STATUS_COMPLETED,
    STATUS_NAMES,
    STATUS_STOPPED,
    new_event_arrays,
)
from twinlift.geometry import norm, vec
from twinlift.guards import fault_after_record, fault_before_record
from twinlift.layout import ERROR_NAMES, F_R_1, INT_RK4
from twinlift.mujoco.model import StateMap, check_supported, model_xml, require_mujoco
from twinlift.mujoco.vehicle_path import NativeCommands
from twinlift.result import Result

__all__ = ["MujocoSystem", "simulate_mujoco", "INTEGRATORS"]

#: the twinlift integrators MuJoCo's RK4 reproduces (MuJoCo's Euler is semi-implicit, not
#: twinlift's explicit Euler; radau/lsoda are SciPy's)
INTEGRATORS = ("rk4-zoh", "rk4")
#: RK4 stage offsets as fractions of the step, in MuJoCo's order
_STAGE_FRACTION = (0.0, 0.5, 0.5, 1.0)


def check_integrator(sc) -> None:
    """Raise :class:`ScenarioError` unless ``solver.integrator`` is one MuJoCo reproduces."""
    if sc.solver.integrator not in INTEGRATORS:
        raise ScenarioError(f"solver.integrator = {sc.solver.integrator!r}: engine = 'mujoco' "
                            f"runs MuJoCo's RK4; allowed: {', '.join(map(repr, INTEGRATORS))}",
                            field="solver.integrator")


class MujocoSystem:
    """The MuJoCo model and data of a scenario (``model = "elastic"``), with the state map.

    ``set_state(X)`` / ``state()`` move twinlift's full state (48,) in and out;
    ``set_inputs(f=…, M=…)`` (attitude layer: thrust magnitudes (2,) N, body moments (2, 3)
    N m) or ``set_inputs(u=…)`` (thrust vectors (2, 3) N, world frame) write ``data.ctrl``;
    ``step(t)`` is one ``mj_step`` from time ``t`` (s); ``cables()`` the tendon lengths and
    rates and ``tensions()`` the tensions after an ``mj_forward``. ``xml``: an MJCF to use
    instead of ``model_xml(sc)`` — that model with additions (a floor, obstacles, sensors);
    the bodies, joints, sites, tendons and actuators of :func:`model_xml` must stay.
    """

    def __init__(self, sc, *, xml: str | None = None):
        mujoco = require_mujoco()
        check_supported(sc)
        self.mujoco = mujoco
        self.scenario = sc
        self.xml = model_xml(sc) if xml is None else xml
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.attitude = bool(sc.attitude.enabled)
        self.tension_only = bool(sc.cable.tension_only)
        self.dt = float(sc.solver.dt)
        self.map = StateMap(self.model, self.attitude)
        name = lambda kind, n: mujoco.mj_name2id(self.model, kind, n)  # noqa: E731
        act = mujoco.mjtObj.mjOBJ_ACTUATOR
        if self.attitude:
            names = [f"{a}{j}" for j in (1, 2) for a in ("f", "Mx", "My", "Mz")]
        else:
            names = [f"u{a}{j}" for j in (1, 2) for a in "xyz"]
        self._inputs = np.array([name(act, n) for n in names])
        if self.attitude:
            self._thrusts, self._moments = self._inputs[[0, 4]], self._inputs[[1, 2, 3, 5, 6, 7]]
        self._tendons = np.array([name(mujoco.mjtObj.mjOBJ_TENDON, f"cable{j}") for j in (1, 2)])
        self._cable_actuators = np.array([name(act, f"cable{j}") for j in (1, 2)]) \
            if self.tension_only else None
        m = self.model  # MuJoCo's own tendon constants (the spring it applies)
        self._stiffness = np.array(m.tendon_stiffness[self._tendons])
        self._rest = np.array(m.tendon_lengthspring[self._tendons, 0])
        self._damping = np.array(m.tendon_damping[self._tendons])
        self._bodies = np.array([name(mujoco.mjtObj.mjOBJ_BODY, b)
                                 for b in ("quad1", "quad2", "rod")])
        self._sites = np.array([[name(mujoco.mjtObj.mjOBJ_SITE, f"quad{j}"),
                                 name(mujoco.mjtObj.mjOBJ_SITE, f"rod_end{j}")] for j in (1, 2)])

    # ------------------------------------------------------------------ state and inputs
    def set_state(self, X: np.ndarray) -> None:
        """Write twinlift's full state ``X`` (48,) into ``qpos``, ``qvel``."""
        self.map.to_mujoco(X, self.data.qpos, self.data.qvel)

    def state(self, out: np.ndarray | None = None) -> np.ndarray:
        """Twinlift's full state (48,) of the current ``qpos``, ``qvel``."""
        return self.map.from_mujoco(self.data.qpos, self.data.qvel, out)

    def set_inputs(self, *, u=None, f=None, M=None) -> None:
        """``data.ctrl`` of the input motors: ``u`` (2, 3) N without the attitude layer,
        ``f`` (2,) N and ``M`` (2, 3) N m with it (see the class)."""
        ctrl = self.data.ctrl
        if self.attitude:
            ctrl[self._thrusts] = np.asarray(f, dtype=float).reshape(2)
            ctrl[self._moments] = np.asarray(M, dtype=float).reshape(6)
        else:
            ctrl[self._inputs] = np.asarray(u, dtype=float).reshape(6)

    def set_command(self, command) -> None:
        """``data.ctrl`` from a :class:`twinlift.Command` (``f``, ``M`` or ``u``)."""
        if self.attitude:
            self.set_inputs(f=command.f, M=command.M)
        else:
            self.set_inputs(u=command.u)

    # ------------------------------------------------------------------ dynamics
    def forward(self, t: float) -> None:
        """``mj_forward`` at time ``t`` (s): every derived quantity of the current state."""
        self.data.time = t
        self.mujoco.mj_forward(self.model, self.data)

    def step(self, t: float) -> None:
        """One ``mj_step`` (MuJoCo's RK4, ``data.ctrl`` held) from time ``t`` (s)."""
        self.data.time = t
        self.mujoco.mj_step(self.model, self.data)

    def cables(self) -> np.ndarray:
        """(2, 2): lengths ``l_j`` (m) and rates ``l̇_j`` (m/s) of the tendons (after a forward
        pass)."""
        d, ids = self.data, self._tendons
        out = np.empty((2, 2))
        out[:, 0] = d.ten_length[ids]
        out[:, 1] = d.ten_velocity[ids]
        return out

    def tensions(self) -> np.ndarray:
        """(2,) N: the pull of each cable as MuJoCo applies it (after a forward pass): minus the
        tension-only actuator's clamped force, or the tendon spring-damper
        ``k (l − L_c) + c l̇`` with MuJoCo's own tendon constants."""
        if self.tension_only:
            return -np.asarray(self.data.actuator_force[self._cable_actuators], dtype=float)
        d, ids = self.data, self._tendons
        return (self._stiffness * (d.ten_length[ids] - self._rest)
                + self._damping * d.ten_velocity[ids])

    def apply_disturbance(self, dist: np.ndarray) -> None:
        """``xfrc_applied`` from one row (4, 3) of §6 disturbances at the current positions
        (after the position stage): the force ``Δx_r`` and the torque ``L_r Π_{q_r} Δq_r`` on
        the rod, the force ``q_j × Π_{q_j} Δq_j`` on quadrotor j (as ``plant_rhs``)."""
        d = self.data
        L_r = float(self.scenario.params.L_r)
        xfrc = d.xfrc_applied
        q_r = d.xmat[self._bodies[2]].reshape(3, 3)[:, 0]
        xfrc[self._bodies[2], :3] = dist[0]
        xfrc[self._bodies[2], 3:] = L_r * (dist[1] - (dist[1] @ q_r) * q_r)
        for j in range(2):
            q_j = d.site_xpos[self._sites[j, 1]] - d.site_xpos[self._sites[j, 0]]
            q_j = q_j / np.linalg.norm(q_j)
            push = np.cross(q_j, dist[2 + j] - (dist[2 + j] @ q_j) * q_j)
            xfrc[self._bodies[j], :3] = push
            xfrc[self._bodies[j], 3:] = 0.0


# =============================================================================================
# the closed loop
# =============================================================================================


#: the fields of the engine's Model that ``engine.plants.measure`` reads
_MeasureModel = namedtuple("_MeasureModel", "plant p_plant")
#: the plant problems a Command reports, by event kind
_PROBLEM_CODES = {"thrust_singular": EV_THRUST_SINGULAR, "heading_singular": EV_HEADING_SINGULAR}


def _problem(command) -> tuple[int, int, float]:
    """The plant problem of a command (thrust or heading singular) as (code, index, value)."""

    for event in command.events:
        if event.kind in _PROBLEM_CODES:
            return _PROBLEM_CODES[event.kind], int(event.index), float(event.value)
    return 0, 0, 0.0


class _Rates:
    """The desired rates ``Ω_jd`` of the attitude errors the native recorder stores: backward
    differences of the last three desired attitudes (``docs/equations.md`` §5), as the
    controller forms them."""

    def __init__(self, backward: bool, dt: float):
        self.backward, self.dt = backward, dt
        self.history: list[np.ndarray] = []

    def update(self, R_d: np.ndarray) -> np.ndarray:
        """(2, 3) rad/s at this sample; ``R_d`` (2, 3, 3) joins the history."""

        rates = np.zeros((2, 3))
        if self.backward and len(self.history) == 2:
            for j in range(2):
                rates[j] = desired_rates_backward(self.history[0][j], self.history[1][j],
                                                  R_d[j], self.dt)[0]
        self.history = [*self.history[-1:], np.array(R_d)]
        return rates


@njit(cache=True)
def _attitude_error_norms(X, R_d, rates, out):
    """``out`` (2, 2): ``|e_Rj|``, ``|e_Ωj|`` at a sample (§5) from the full state ``X`` (48,),
    the desired attitudes ``R_d`` (2, 3, 3) and desired rates ``rates`` (2, 3)."""
    R = np.empty((3, 3))
    for j in range(2):
        base = F_R_1 + 12 * j
        for r in range(3):
            for c in range(3):
                R[r, c] = X[base + 3 * r + c]
        e_R, e_W, _ = attitude_errors(R, vec(X, base + 9), R_d[j], vec(rates[j], 0))
        out[j, 0] = norm(e_R)
        out[j, 1] = norm(e_W)


class _StageControl:
    """MuJoCo's control callback for one run: at each RK4 stage of an ``mj_step``, the
    controller re-evaluated at the stage state (``rk4``) and the disturbances of the stage
    time. Stage 0 keeps the command of the sample."""

    def __init__(self, system: MujocoSystem, controller, stagewise: bool, dist):
        self.system, self.controller = system, controller
        self.stagewise, self.dist = stagewise, dist
        self.k = 0
        self.stage = 0
        self.X = np.zeros(48)

    def start(self, k: int) -> None:
        self.k, self.stage = k, 0

    def __call__(self, model, data) -> None:
        s, self.stage = self.stage, self.stage + 1
        system = self.system
        if self.dist is not None:
            system.apply_disturbance(self.dist[2 * self.k + (0, 1, 1, 2)[s]])
        if self.stagewise and s > 0:
            t = (self.k + _STAGE_FRACTION[s]) * system.dt
            system.set_command(self.controller.evaluate(t, system.state(self.X)))


def simulate_mujoco(sc, progress: bool | None = None) -> Result:
    """Fly twinlift's controller on MuJoCo's plant of ``sc``; the same :class:`twinlift.Result`
    as :func:`twinlift.simulate` (series, units, events, status).

    Requires ``model = "elastic"`` and ``solver.integrator`` ``"rk4-zoh"`` or ``"rk4"``
    (:class:`ScenarioError` otherwise) and the ``mujoco`` package (``ImportError`` naming
    ``pip install 'twinlift[mujoco]'``).
    """
    require_mujoco()
    check_supported(sc)
    check_integrator(sc)

    prep = compile_scenario(sc)
    system = MujocoSystem(sc)
    controller = Controller.from_scenario(sc)
    n = prep.options.n_steps + 1
    out = series_arrays(prep.model, n)
    carry = new_carry()
    events = new_event_arrays()
    system.set_state(initial_plant_state(sc, prep))
    loop = _Loop(sc, prep, system, controller, out, carry, events)
    mujoco = system.mujoco
    previous = mujoco.get_mjcb_control() if hasattr(mujoco, "get_mjcb_control") else None
    if loop.callback is not None:
        mujoco.set_mjcb_control(loop.callback)
    try:
        _, status = driver.run_in_chunks(loop.run, n, progress, sc.name)
    finally:
        if loop.callback is not None:
            mujoco.set_mjcb_control(previous)
    # every recorded sample is kept, also those of a chunk that Ctrl-C cut short
    return series_result(sc, prep, out, loop.recorded, STATUS_NAMES[status], carry, events)


class _Loop:
    """The per-sample sequence over a chunk of samples (see the module)."""

    def __init__(self, sc, prep, system, controller, out, carry, events):
        self.sc, self.prep, self.system, self.controller = sc, prep, system, controller
        self.out, self.carry, self.events = out, carry, events
        self.model, self.opts = prep.model, prep.options
        # measure() reads model.plant and model.p_plant only: a two-field record is unboxed
        # ~10x faster from Python than the full Model (the same compiled code, by duck typing)
        self.measure_model = _MeasureModel(prep.model.plant, prep.model.p_plant)
        self.rates = _Rates(sc.attitude.desired_rates == "backward", prep.options.dt)
        dist = prep.dist if sc.disturbance.active else None
        stagewise = prep.options.method == INT_RK4
        self.callback = _StageControl(system, controller, stagewise, dist) \
            if (stagewise or dist is not None) else None
        self.X = system.state()
        # a vehicle, sensors or an estimator: the native vehicle path (mujoco/vehicle_path.py)
        self.native = NativeCommands(prep) if has_vehicle(prep.model) else None
        self.xm = np.zeros(24)
        self.cables = np.zeros((2, 2))
        self.recorded = 0

    def run(self, k_start: int, k_stop: int) -> tuple[int, int]:
        """Samples ``k_start .. k_stop−1``; returns ``(k_next, status)`` (as the native loop)."""

        for k in range(k_start, k_stop):
            if not self._sample(k):
                return self.recorded, STATUS_STOPPED
            if k == self.opts.n_steps:
                break
            if not self._advance(k):
                return self.recorded, STATUS_STOPPED
        return self.recorded, STATUS_COMPLETED

    def _stop(self, code: int, step: int, index: int, value: float) -> None:
        """The fatal event, into the events and the carry (the native loop's own part)."""
        carry = self.carry
        carry[C_N_EVENTS] = stop_run(self.events, carry, np.int64(carry[C_N_EVENTS]), code, step,
                                     index, value)

    def _transition(self, slot: int, k: int, j: int, T: float) -> None:
        """Slack / taut or negative / positive tension events of cable j (the native loop's)."""
        carry = self.carry
        carry[C_N_EVENTS] = cable_transition(self.events, carry, np.int64(carry[C_N_EVENTS]),
                                             slot, k, j, T, self.model.tension_only)

    def _sample(self, k: int) -> bool:
        """Evaluate, guard and record sample k; False when a fatal event stops the run."""

        system, X, opts = self.system, self.X, self.opts
        t = k * opts.dt
        if self.native is not None:  # the native vehicle path (mujoco/vehicle_path.py)
            sample = self.native.evaluate(k, X)
            n_1, n_2 = sample.n_1, sample.n_2
            problem, index, value = sample.problem, sample.index, sample.value
            forces, moments, err = self.native.forces, self.native.moments, self.native.errors
        else:
            command = self.controller.step(t, X)
            self.command = command
            err = np.fromiter(command.errors.values(), dtype=float, count=len(ERROR_NAMES))
            problem, index, value = _problem(command)
            n_1, n_2 = (float(v) for v in command.cable_force)
            forces = np.ascontiguousarray(command.force)
            moments = np.ascontiguousarray(command.M)
        if self.callback is not None:  # mj_forward calls it: stage 0 of this sample
            self.callback.start(k)
        system.forward(t)
        T = system.tensions()
        code, index, value = fault_before_record(n_1, n_2, problem, index, value, forces,
                                                 moments, float(T[0]), float(T[1]), err,
                                                 opts.min_cable_force, self.model.attitude_on)
        if code != 0:
            self._stop(code, k, index, value)
            return False
        if self.native is not None:
            self.native.record(self.out, k, X, sample, T)
        else:
            self._record(k, command, T, err)
        self.recorded = k + 1
        self._transition(C_SLACK_1, k, 1, float(T[0]))
        self._transition(C_SLACK_2, k, 2, float(T[1]))
        if self.native is not None:  # the vehicle's limit events, as the native loop's
            carry = self.carry
            carry[C_N_EVENTS] = limit_transitions(self.events, carry, np.int64(carry[C_N_EVENTS]),
                                                  k, self.native.ws)
        gap = float(np.linalg.norm(X[6:9] - X[0:3])) if opts.min_separation > 0.0 else np.inf
        code, index, value = fault_after_record(err, opts.divergence_limit, opts.min_separation,
                                                gap)
        if code != 0:
            self._stop(code, k, index, value)
            return False
        return True

    def _record(self, k: int, command, T: np.ndarray, err: np.ndarray) -> None:
        """Sample k into the series (the layout of ``engine.record.record_series``)."""

        (states, plant_states, inputs, applied, tensions, errors, cables, attitudes, body_rates,
         attitude_errors, _, _, moments) = self.out  # no vehicle here: no limits, no rotors
        X = self.X
        measure(self.measure_model, X, self.xm, self.cables)
        states[k] = self.xm
        inputs[k] = command.u
        tensions[k] = T
        errors[k] = err
        plant_states[k] = X[:24]
        cables[k] = self.system.cables()
        if self.model.attitude_on:
            applied[k] = command.force
            moments[k] = command.M
            for j in range(2):
                base = F_R_1 + 12 * j
                attitudes[k, j] = X[base:base + 9].reshape(3, 3)
                body_rates[k, j] = X[base + 9:base + 12]
            R_d = np.ascontiguousarray(command.R_d)
            _attitude_error_norms(X, R_d, self.rates.update(R_d), attitude_errors[k])

    def _advance(self, k: int) -> bool:
        """One ``mj_step`` from sample k; False (with an event) on a non-finite state."""

        system = self.system
        if self.native is None:
            system.set_command(self.command)
        elif self.model.attitude_on:  # the applied thrust f_j R_j e3: its magnitude and M_j
            system.set_inputs(f=np.linalg.norm(self.native.forces, axis=1),
                              M=self.native.moments)
        else:
            system.set_inputs(u=self.native.forces)
        if self.callback is not None:
            self.callback.start(k)
        system.step(k * self.opts.dt)
        system.state(self.X)
        if not np.all(np.isfinite(self.X)):
            self._stop(EV_NON_FINITE, k + 1, 0, np.nan)
            return False
        return True
