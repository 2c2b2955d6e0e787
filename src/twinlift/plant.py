"""The plant of a scenario as a library object: :class:`Plant` (``rhs``, ``step``).

Built on the engine's compiled parts (:func:`twinlift.engine.plants.plant_rhs`, the compiled
integrator step :func:`twinlift.engine.loop.advance_for` with the plant's retraction), so a
Python loop of :meth:`twinlift.Controller.step` and :meth:`Plant.step` takes the very steps of
:func:`twinlift.simulate` (``docs/controller.md``, ``docs/integrators.md``).
"""

from __future__ import annotations

import numpy as np

from twinlift.engine.structs import Options, Sample, Signals
from twinlift.errors import ScenarioError
from twinlift.layout import F_R_1, FULL_SIZE, INTEGRATORS
from twinlift.state import State, writable

__all__ = ["Plant"]

#: the integrators Plant.step expresses with a held command
STEP_METHODS = ("euler", "rk4-zoh")


def _check_step_method(integrator: str) -> None:
    if integrator not in STEP_METHODS:
        raise ScenarioError(
            f"integrator = {integrator!r}: Plant.step holds the command over the step; "
            f"allowed: {', '.join(map(repr, STEP_METHODS))} (for 'rk4' write the stages "
            "with Plant.rhs and Controller.evaluate, docs/controller.md)",
            field="integrator")


class Plant:
    """The plant of a scenario: reduced (24 slots) for the paper's setup, else full (48 slots,
    reduced or elastic plant part, with or without the attitude layer).

    **Inputs.** A :class:`twinlift.Command` (or anything with ``u`` (2, 3) N, ``f`` (2,) N and
    ``M`` (2, 3) N m). Without the attitude layer the force on quadrotor j is ``u_j`` (world
    frame). With it, the force is ``f_j R_j e3`` with ``R_j`` the attitude *of the state being
    differentiated* (the thrust turns with the body) and the body moment is ``M_j``.

    **Vehicle.** With ``[vehicle]`` the command passes the vehicle of ``docs/vehicle.md`` in
    :meth:`step` (not in :meth:`rhs`, which takes applied inputs): it is taken at the control
    instants only (every ``1/(control_rate dt)``-th step; call the controller there), limited
    (thrust, moments, rotors; the tilt of ``u_j`` without the attitude layer), delayed and
    lagged, by the engine's own compiled code. The plant then has a memory: one
    :meth:`step` per time step, in order (:meth:`reset` starts again); :attr:`applied` is what
    the last step applied.
    """

    def __init__(self, scenario, *, integrator: str | None = None):
        from twinlift.engine.compile import compile_scenario
        from twinlift.engine.controllers import plant_for, uses_reduced_plant
        from twinlift.engine.series import initial_plant_state

        if scenario.vehicle.max_tilt is not None and scenario.attitude.enabled:
            raise ScenarioError(
                f"vehicle.max_tilt = {scenario.vehicle.max_tilt!r}: with the attitude layer the "
                "tilt limit bounds the desired attitude inside the controller, which "
                "tl.Controller computes without it; tl.Plant applies the thrust, moment and "
                "rotor limits, the rate, the delay and the lag (docs/controller.md)",
                field="vehicle.max_tilt")
        if scenario.sensors.active:
            raise ScenarioError(
                "sensors: tl.Plant is the plant only; the measurement belongs to the loop you "
                "write (tl.simulate and tl.simulate_batch run [sensors], docs/vehicle.md)",
                field="sensors")
        if scenario.estimator.active:
            raise ScenarioError(
                "estimator: tl.Plant is the plant only; an estimator belongs to the loop you "
                "write (tl.simulate and tl.simulate_batch run [estimator], docs/vehicle.md)",
                field="estimator")
        if integrator is not None:
            _check_step_method(integrator)
        # a scenario's own rk4/radau/lsoda leaves initial_state and rhs usable; step says why not
        default = scenario.solver.integrator
        self.scenario = scenario
        self.integrator = integrator or (default if default in STEP_METHODS else None)
        self._prep = compile_scenario(scenario, warn=False)
        self._model = self._prep.model
        self._engine_plant = plant_for(self._model, getattr(self._prep, "controller",
                                                            "geometric"))
        self.size = 24 if uses_reduced_plant(self._model) else FULL_SIZE
        self.kind = "reduced" if self.size == 24 else "full"
        self.plant = scenario.model
        self._x0 = initial_plant_state(scenario, self._prep)
        self._dist = scenario.disturbance if scenario.disturbance.active else None
        self._ws = None
        self._rhs_out = np.zeros(FULL_SIZE)
        self._vehicle = None  # the vehicle's memory (delay ring, lag), made by the first step
        self.vehicle_on = bool(scenario.vehicle.active)

    def reset(self) -> None:
        """Forget the vehicle's memory (delay ring, motor lag, sample count): the next
        :meth:`step` is the first of a run. Without ``[vehicle]`` a plant has no memory."""
        self._vehicle = None

    @property
    def applied(self) -> dict[str, np.ndarray] | None:
        """``[vehicle]``: what the last :meth:`step` applied — ``forces`` (2, 3) N (world),
        ``moments`` (2, 3) N m (body) and ``limits`` (2,) (bit flags of
        :attr:`twinlift.Result.LIMIT_FLAGS`); ``None`` before the first step or without a
        vehicle."""
        if self._vehicle is None:
            return None
        from twinlift.layout import CMD_SATURATED

        ws = self._vehicle
        return {"forces": ws.forces.copy(), "moments": ws.moments.copy(),
                "limits": ws.act_state[2, :, CMD_SATURATED].copy()}

    @classmethod
    def from_scenario(cls, scenario, *, integrator: str | None = None) -> Plant:
        """The plant of ``scenario``; ``integrator`` (``"euler"`` or ``"rk4-zoh"``) is the
        scheme of :meth:`step` (default: the scenario's; a scenario integrating with ``rk4``,
        ``radau`` or ``lsoda`` gives a plant whose :meth:`initial_state` and :meth:`rhs` work
        and whose :meth:`step` raises, naming ``integrator``)."""
        from twinlift.scenario import Scenario

        if not isinstance(scenario, Scenario):
            raise ScenarioError(f"scenario: expected a twinlift.Scenario, got "
                                f"{type(scenario).__name__}", field="scenario")
        return cls(scenario, integrator=integrator)

    # ---------------------------------------------------------------- states
    def initial_state(self) -> State:
        """A fresh copy of the initial state ``simulate`` starts from: projected onto the
        manifold, elastic cables at their static stretch, quadrotors aligned with R_jd(0)."""
        return State(self._x0.copy(), self.kind, self.plant if self.kind == "full" else None)

    def _array(self, state) -> np.ndarray:
        a = state.to_array() if isinstance(state, State) else np.asarray(state, dtype=float)
        if a.shape != (self.size,):
            raise ScenarioError(f"state: shape {a.shape}; this plant's state is ({self.size},) "
                                f"({self.kind} layout)", field="state")
        return writable(a)

    def _command_arrays(self, command) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(u (2, 3), f (2,), M (2, 3))`` of a command, checked; ``f`` and ``M`` are zeros
        without the attitude layer."""
        u = writable(command.u)
        if u.shape != (2, 3):
            raise ScenarioError(f"command.u: shape {u.shape}; allowed: (2, 3) (one state)",
                                field="command.u")
        if not self._model.attitude_on:
            return u, np.zeros(2), np.zeros((2, 3))
        f = writable(command.f)
        M = writable(command.M)
        if f.shape != (2,) or M.shape != (2, 3):
            raise ScenarioError(f"command.f, command.M: shapes {f.shape}, {M.shape}; allowed: "
                                "(2,) and (2, 3)", field="command")
        return u, f, M

    def _inputs(self, X: np.ndarray, command) -> tuple[np.ndarray, np.ndarray]:
        """Applied forces (2, 3) N (world) and body moments (2, 3) N m at the state ``X``."""
        u, f, M = self._command_arrays(command)
        if not self._model.attitude_on:
            return u, M
        forces = np.empty((2, 3))
        for j in range(2):
            R = X[F_R_1 + 12 * j:F_R_1 + 12 * j + 9].reshape(3, 3)
            forces[j] = f[j] * R[:, 2]  # f_j R_j e3, as the engine forms it
        return forces, M

    def _disturbance(self, times) -> np.ndarray:
        """(len(times), 4, 3) the §6 disturbances at ``times`` (zeros when there are none)."""
        if self._dist is None:
            return np.zeros((len(times), 4, 3))
        return self._dist.sample(np.asarray(times, dtype=float))

    def _vehicle_inputs(self, X: np.ndarray, command, dt: float) -> None:
        """One sample of the vehicle (``engine.plants.take_command``) into its workspace."""
        from twinlift.engine.plants import delay_ring, make_workspace, take_command

        h = self.scenario.solver.dt
        if abs(dt - h) > 1e-9 * h:
            raise ScenarioError(f"dt = {dt!r}: with [vehicle] Plant.step takes the scenario's "
                                f"step (solver.dt = {h!r} s), on which the delay and the lag "
                                "are built", field="dt")
        u, f, M = self._command_arrays(command)
        if self._vehicle is None:
            self._vehicle = make_workspace(FULL_SIZE, np.zeros((0, FULL_SIZE)),
                                          delay_ring(self._model))
        take_command(self._model, X, u, f, M, self._vehicle)

    # ---------------------------------------------------------------- dynamics
    def rhs(self, t: float, state, command) -> np.ndarray:
        """dX/dt (n,) at time ``t`` (s) under ``command`` (inputs as in the class docstring)."""
        from twinlift.engine.plants import plant_rhs

        X = self._array(state)
        forces, moments = self._inputs(X, command)
        out = np.zeros(FULL_SIZE)
        plant_rhs(self._model, X, forces, moments, self._disturbance([t])[0], out)
        return out[:self.size]

    def step(self, state, command, dt: float, t: float = 0.0) -> State:
        """The state at ``t + dt`` from ``state`` at ``t`` (s), retracted onto the manifold.

        What is held over the step (``docs/integrators.md``):

        * ``euler``: the applied forces (``u_j``, or ``f_j R_j(t) e3``) and moments ``M_j``;
        * ``rk4-zoh``: without the attitude layer ``u_j``; with it the thrust magnitudes
          ``f_j`` and moments ``M_j`` — the applied force ``f_j R_j e3`` turns with the body
          inside the step. Disturbances are taken at ``t``, ``t + dt/2`` and ``t + dt``.
        """
        from twinlift.engine.loop import advance_for
        from twinlift.engine.plants import make_workspace, plant_rhs

        if self.integrator is None:  # the scenario's own integrator, which step cannot express
            _check_step_method(self.scenario.solver.integrator)
        dt = float(dt)
        if not (np.isfinite(dt) and dt > 0.0):
            raise ScenarioError(f"dt = {dt!r}: the step must be a positive number of seconds",
                                field="dt")
        X = self._array(state).copy()
        if self._ws is None:
            self._ws = make_workspace(self.size, np.zeros((0, self.size)))
        ws = self._ws
        if self.vehicle_on:
            self._vehicle_inputs(X, command, dt)
            ws.forces[:], ws.moments[:] = self._vehicle.forces, self._vehicle.moments
        else:
            ws.forces[:], ws.moments[:] = self._inputs(X, command)
        dist = np.ascontiguousarray(self._disturbance([t, t + 0.5 * dt, t + dt]))
        # the first slope: the full plant reads it from ws.slopes[0], the reduced one re-forms
        # it from the sample's tensions (engine.plants)
        first = ws.slopes[0] if self.size == FULL_SIZE else self._rhs_out
        T_1, T_2 = plant_rhs(self._model, X, ws.forces, ws.moments, dist[0], first)
        u_1, u_2 = (tuple(float(c) for c in ws.forces[j]) for j in range(2))
        sample = Sample(0.0, 0.0, u_1, u_2, T_1, T_2, 0, 0, 0.0)
        o = self._prep.options
        opts = Options(INTEGRATORS[self.integrator], dt, o.n_steps, o.min_cable_force,
                       o.divergence_limit, o.min_separation)
        s = self._prep.signals  # the reference rows are read by rk4 only
        sig = Signals(s.xd, s.qd, dist, s.stride, s.random, s.hold, s.bound, s.channel_seed,
                      s.sample_seed)
        advance_for(self._engine_plant)(self._model, opts, sig, X, 0, 0, dist, 0, ws, sample)
        return State(ws.X_next.copy(), self.kind, self.plant if self.kind == "full" else None)
