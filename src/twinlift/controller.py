"""The geometric controller as a library object: :class:`Controller` and its :class:`Command`.

The controller is the engine's own compiled code (:func:`twinlift.engine.plants.full_commands`:
the measured reduced state, the controller of §4 and, with the attitude layer, the desired
attitudes, the backward-difference desired rates and the attitude law of §5). One small
compiled entry point (:func:`_control_rows`) takes flat arrays and fills an output buffer, so a
call from Python costs a few microseconds (``benchmarks/bench_controller.py``).

**Memory.** :meth:`Controller.step` is a control instant: it advances the desired-attitude
history from which ``Ω_jd, Ω̇_jd`` are differenced (``docs/equations.md`` §5). The difference
step is the interval between the last two ``step`` calls; an interval within 1e-9 (relative) of
the nominal period ``dt`` (default: the scenario's ``solver.dt``) is taken as ``dt`` itself, so a
loop over ``t_k = k·dt`` gives the engine's bits. :meth:`Controller.evaluate` (an RK4 stage, a
what-if) uses the memory without advancing it.

**Reference.** ``x_d``, ``q̃_r`` and their derivatives are evaluated at the given ``t`` through
the scenario's reference objects; times within 1e-9·h of the scenario's sample grid (step ``h =
dt`` for ``euler``, ``dt/2`` for the RK4 variants) read the rows ``simulate`` samples there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from twinlift.control.attitude import desired_attitude
from twinlift.engine.borrow import borrowed
from twinlift.engine.estimator import EST_SIZE
from twinlift.engine.plants import full_commands
from twinlift.engine.structs import Model, Options, Workspace
from twinlift.errors import ScenarioError
from twinlift.events import EV_CABLE_FORCE_SINGULAR, event_from_code
from twinlift.geometry import column, cross, dot, norm, scale, unit, vec
from twinlift.layout import A_B1D, CMD_SIZE, ERROR_NAMES, VEH_SIZE
from twinlift.state import State, writable

__all__ = ["Controller", "Command"]

# ---- packed model (float and int arrays) ---------------------------------------------------
_PF_PLANT, _PF_CTRL, _PF_GAINS, _PF_ATT, _PF_JQ = 0, 6, 12, 20, 28
_PF_K, _PF_C, _PF_MIN_CABLE = 37, 38, 39
_PF_SIZE = 40
# ---- memory of one row: the Workspace fields full_commands reads and writes -----------------
_M_XM, _M_CABLES, _M_RD, _M_FORCES, _M_MOMENTS, _M_FHELD, _M_RATES, _M_HISTORY = (
    0, 24, 28, 46, 52, 58, 60, 72)
_M_SIZE = 108
# ---- output row ----------------------------------------------------------------------------
_O_U, _O_F, _O_M, _O_RD, _O_FORCE, _O_ERR, _O_MU = 0, 6, 8, 14, 32, 38, 46
_O_PROBLEM, _O_INDEX, _O_VALUE = 48, 49, 50
_O_SIZE = 51
#: snapping tolerance (relative to the step) for grid times and control periods
_SNAP = 1e-9


@njit(cache=True, nogil=True)
def _model(pf, pi, ctrl):
    """The engine's Model from the packed arrays (views, no copies; the ideal vehicle)."""
    return Model(pi[0], pi[1] != 0, pi[2] != 0, pf[_PF_PLANT:_PF_PLANT + 6],
                 pf[_PF_CTRL:_PF_CTRL + 6], pf[_PF_GAINS:_PF_GAINS + 8], pi[3], pf[_PF_K],
                 pf[_PF_C], pf[_PF_ATT:_PF_ATT + 8], pf[_PF_JQ:_PF_JQ + 9].reshape((3, 3)),
                 ctrl, np.zeros(VEH_SIZE), pi[5])


@njit(cache=True, nogil=True)
def _control_rows(pf, pi, ctrl, X, ref, mem, n_history, dt, at_sample, out):
    """The controller on every row of ``X`` (N, n) at one instant (``ctrl``: the control law's
    data of the engine's Model, if it has that field) (reference rows ``ref``
    (2, 5, 3)); each row's memory is ``mem[r]`` (_M_SIZE,) and ``n_history[r]``; results into
    ``out`` (N, _O_SIZE). ``at_sample``: advance the desired-attitude history (a control
    instant) with difference step ``dt`` (s)."""
    pf, pi, ctrl, X, ref, mem, n_history, out = borrowed((pf, pi, ctrl, X, ref, mem, n_history,
                                                          out))
    model = _model(pf, pi, ctrl)
    opts = Options(pi[4], dt, 0, pf[_PF_MIN_CABLE], 0.0, 0.0)
    n_state = X.shape[1]
    slopes = np.zeros((4, 0))
    scratch = np.zeros(0)
    dist_local = np.zeros((3, 4, 3))
    attitudes = np.zeros((2, 3, 3))
    given = np.zeros((0, n_state))
    act_queue = np.zeros((1, 2, CMD_SIZE))
    act_state = np.zeros((3, 2, CMD_SIZE))
    act_count = np.zeros(1, dtype=np.int64)
    estimate = np.zeros(EST_SIZE)  # unused: the controller ignores [sensors] and [estimator]
    for r in range(X.shape[0]):
        m = mem[r]
        ws = Workspace(m[_M_XM:_M_XM + 24], m[_M_CABLES:_M_CABLES + 4].reshape((2, 2)),
                       m[_M_RD:_M_RD + 18].reshape((2, 3, 3)),
                       m[_M_FORCES:_M_FORCES + 6].reshape((2, 3)),
                       m[_M_MOMENTS:_M_MOMENTS + 6].reshape((2, 3)), m[_M_FHELD:_M_FHELD + 2],
                       m[_M_RATES:_M_RATES + 12].reshape((2, 2, 3)),
                       m[_M_HISTORY:_M_HISTORY + 36].reshape((2, 2, 3, 3)),
                       n_history[r:r + 1], slopes, scratch, scratch,
                       out[r, _O_ERR:_O_ERR + 8], dist_local, given, attitudes, act_queue,
                       act_state, act_count, estimate, attitudes)
        x = X[r]
        o = out[r]
        if not at_sample:  # the law computes the error norms at control instants only
            o[_O_ERR:_O_ERR + 8] = np.nan
        u_1, u_2, n_1, n_2, problem, index, value = full_commands(model, opts, x, ref[0],
                                                                  ref[1], ws, at_sample)
        o[_O_MU] = n_1
        o[_O_MU + 1] = n_2
        o[_O_PROBLEM] = problem
        o[_O_INDEX] = index
        o[_O_VALUE] = value
        b1d = vec(model.att, A_B1D)
        for j in range(2):
            u = u_1 if j == 0 else u_2
            R_d = o[_O_RD + 9 * j:_O_RD + 9 * j + 9].reshape((3, 3))
            for c in range(3):
                o[_O_U + 3 * j + c] = u[c]
            if model.attitude_on:
                ok = problem == 0
                f = dot(u, column(x[24 + 12 * j:33 + 12 * j].reshape((3, 3)), 2))
                for c in range(3):
                    o[_O_FORCE + 3 * j + c] = ws.forces[j, c] if ok else np.nan
                    o[_O_M + 3 * j + c] = ws.moments[j, c] if ok else np.nan
                o[_O_F + j] = f if ok else np.nan
                if ok:
                    R_d[:, :] = ws.R_d[j]
                else:
                    R_d[:, :] = np.nan
            else:
                thrust = norm(u)
                for c in range(3):
                    o[_O_FORCE + 3 * j + c] = u[c]
                    o[_O_M + 3 * j + c] = 0.0
                o[_O_F + j] = thrust
                # the desired attitude an attitude controller would track (NaN if undefined)
                if thrust > 0.0 and norm(cross(scale(1.0 / thrust, u), unit(b1d))) >= 1e-6:
                    desired_attitude(u, b1d, R_d)
                else:
                    R_d[:, :] = np.nan


@dataclass(frozen=True, slots=True)
class Command:
    """What the controller commands at one instant (a leading axis N for a batch).

    ``u`` (2, 3) N: commanded thrust forces u_j (world frame). ``f`` (2,) N: thrust magnitudes
    (attitude layer: ``u_j·R_j e3``; without it ``|u_j|``). ``M`` (2, 3) N m: body moments
    (zero without the attitude layer). ``R_d`` (2, 3, 3): desired attitudes (body -> world; NaN
    where undefined). ``force`` (2, 3) N: the force applied to quadrotor j at the state the
    controller saw (``f_j R_j e3``, or ``u_j``). ``cable_force`` (2,) N: desired cable-force
    magnitudes ``|μ̃_j|``. ``errors``: the eight error norms by name (``e_x`` m, ``e_v`` m/s,
    ``e_qr``, ``e_wr`` rad/s, ``e_q1``, ``e_w1``, ``e_q2``, ``e_w2``). ``events``: the fatal
    conditions met (:class:`twinlift.Event`: ``cable_force_singular``, ``thrust_singular``,
    ``heading_singular``; the engine would stop the run there), a tuple per row for a batch.
    With the attitude layer, a thrust or heading event leaves ``f``, ``M``, ``R_d`` NaN.

    The arrays are read-only views of one buffer ``data`` (the kernel's output row).
    """

    t: float
    data: np.ndarray = field(repr=False)
    events: tuple = ()

    def _part(self, start: int, stop: int, shape: tuple) -> np.ndarray:
        return self.data[..., start:stop].reshape(*self.data.shape[:-1], *shape)

    @property
    def u(self) -> np.ndarray:
        return self._part(_O_U, _O_U + 6, (2, 3))

    @property
    def f(self) -> np.ndarray:
        return self.data[..., _O_F:_O_F + 2]

    @property
    def M(self) -> np.ndarray:
        return self._part(_O_M, _O_M + 6, (2, 3))

    @property
    def R_d(self) -> np.ndarray:
        return self._part(_O_RD, _O_RD + 18, (2, 3, 3))

    @property
    def force(self) -> np.ndarray:
        return self._part(_O_FORCE, _O_FORCE + 6, (2, 3))

    @property
    def cable_force(self) -> np.ndarray:
        return self.data[..., _O_MU:_O_MU + 2]

    @property
    def errors(self) -> dict:
        """Error name -> norm (a float; an (N,) array for a batch)."""
        block = self.data[..., _O_ERR:_O_ERR + 8]
        if block.ndim == 1:
            return dict(zip(ERROR_NAMES, block.tolist(), strict=True))
        return {name: block[:, i] for i, name in enumerate(ERROR_NAMES)}

    @property
    def ok(self) -> bool:
        """No event was raised (for a batch: on no row)."""
        if self.data.ndim == 1:
            return not self.events
        return not any(self.events)


def _kernel_for(kind: str):
    """:func:`_control_rows`, which flies every built-in law (``Model.law``,
    :mod:`twinlift.engine.laws`); for a law registered in ``engine.controllers.CONTROLLERS``
    under another name, a copy with that law bound in the engine's ``full_commands``."""
    from twinlift.engine.controllers import bound_law

    bound = bound_law(kind)
    if bound is None:
        return _control_rows
    from twinlift.engine import plants
    from twinlift.engine.specialise import bound_copy

    suffix, law = bound
    commands = bound_copy(plants.full_commands.py_func, suffix, plants.PART, controller_law=law)
    return bound_copy(_control_rows.py_func, suffix, full_commands=commands)


def _model_packs(model, options, min_cable_force: float) -> tuple[np.ndarray, np.ndarray]:
    """The compiled model as the kernel's (float, int) arrays."""
    pf = np.zeros(_PF_SIZE)
    pf[_PF_PLANT:_PF_PLANT + 6] = model.p_plant
    pf[_PF_CTRL:_PF_CTRL + 6] = model.p_ctrl
    pf[_PF_GAINS:_PF_GAINS + 8] = model.gains
    pf[_PF_ATT:_PF_ATT + 8] = model.att
    pf[_PF_JQ:_PF_JQ + 9] = np.asarray(model.J_Q, dtype=float).ravel()
    pf[_PF_K], pf[_PF_C], pf[_PF_MIN_CABLE] = model.cable_k, model.cable_c, min_cable_force
    pi = np.array([model.plant, int(model.attitude_on), int(model.tension_only),
                   model.ff_mode, options.method, model.law], dtype=np.int64)
    return pf, pi


class Controller:
    """The paper's geometric controller (+ the attitude layer) on states the user provides.

    Build it with :meth:`from_scenario`. The state it reads is the plant's layout
    (:attr:`kind`, :attr:`plant`, :attr:`size`: 24 reduced slots for the paper's setup, 48
    full slots with elastic cables or the attitude layer), as a :class:`twinlift.State` or an
    array (n,) / (N, n) for N states at once (each row with its own memory). A scenario's
    ``[vehicle]`` (limits, rate, delay, lag) belongs to the plant and is not applied here: the
    command is what the control law asks for.
    """

    def __init__(self, scenario, *, dt: float | None = None):
        from twinlift.engine.compile import compile_scenario
        from twinlift.engine.controllers import uses_reduced_plant

        if scenario.vehicle.active or scenario.sensors.active or scenario.estimator.active:
            # the vehicle, the sensors and the estimator are the loop's: the law runs on the
            # state it is given
            scenario = scenario.replace({"vehicle": {}, "sensors": {}, "estimator": {}})
        prep = compile_scenario(scenario, warn=False)
        self._kernel = _kernel_for(getattr(prep, "controller", "geometric"))
        self.scenario = scenario
        self.dt = float(scenario.solver.dt if dt is None else dt)
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ScenarioError(f"dt = {dt!r}: the control period must be a positive number "
                                "of seconds", field="dt")
        model = prep.model
        self.size = 24 if uses_reduced_plant(model) else 48
        self.kind = "reduced" if self.size == 24 else "full"
        self.plant = scenario.model
        self._pf, self._pi = _model_packs(model, prep.options,
                                          float(scenario.controller.min_cable_force))
        self._ctrl = np.ascontiguousarray(getattr(model, "ctrl", np.zeros(0)), dtype=float)
        self._min_cable_force = float(scenario.controller.min_cable_force)
        self._table = np.ascontiguousarray(np.stack([prep.xd, prep.qd], axis=1))
        self._h = scenario.solver.dt / prep.ref_stride
        self._position = scenario.reference.position
        self._attitude = scenario.reference.attitude
        self.reset()

    @classmethod
    def from_scenario(cls, scenario, *, dt: float | None = None) -> Controller:
        """The controller of ``scenario`` (gains, the parameters it believes, feed-forward,
        attitude layer, reference); ``dt``: nominal control period (s, default solver.dt)."""
        from twinlift.scenario import Scenario

        if not isinstance(scenario, Scenario):
            raise ScenarioError(f"scenario: expected a twinlift.Scenario, got "
                                f"{type(scenario).__name__}", field="scenario")
        return cls(scenario, dt=dt)

    @classmethod
    def from_parts(cls, params, gains, reference, *, dt: float, kind: str = "geometric",
                   model: str = "reduced", attitude=None, controller=None,
                   cable=None) -> Controller:
        """The controller from its parts, without a scenario file.

        ``params`` (:class:`twinlift.params.PhysicalParams` or a dict of its fields, SI): what the
        controller believes; ``gains`` (:class:`twinlift.params.Gains` or dict); ``reference``
        (:class:`twinlift.Reference` or dict, e.g. ``{"position": {"kind": "setpoint", ...},
        "attitude": {...}}``); ``dt``: the control period (s); ``kind``: the control law
        (``geometric``, ``decoupled``, ``lqr``, ``cooperative``). The state layout follows the
        plant it will read: ``model`` ``"reduced"`` or ``"elastic"`` and ``attitude`` (a dict
        or :class:`~twinlift.scenario.AttitudeOptions`; ``{"enabled": True}`` turns the
        attitude layer on); ``controller``: the other ``[controller]`` options
        (``feedforward``, ``min_cable_force``, ``lqr``); ``cable``: ``[cable]`` of an elastic
        plant. Invalid parts raise :class:`ScenarioError` naming the field. Equivalent to
        :meth:`from_scenario` of the scenario with these tables.
        """
        from pydantic import BaseModel, ValidationError

        from twinlift.reference import Reference
        from twinlift.scenario import Scenario

        def table(value, name):
            if value is None:
                return {}
            if isinstance(value, BaseModel):
                return value.model_dump()
            if isinstance(value, dict):
                return dict(value)
            raise ScenarioError(f"{name}: expected a dict or a twinlift model, got "
                                f"{type(value).__name__}", field=name)

        ref = table(reference, "reference")
        try:
            start = Reference.model_validate(ref)
        except ValidationError:  # reported with its field by the scenario's validation below
            start = None
        initial = {"x_r": (0.0, 0.0, 0.0), "q_r": (1.0, 0.0, 0.0),
                   "q_1": (0.0, 0.0, -1.0), "q_2": (0.0, 0.0, -1.0)}
        if start is not None:  # at rest under the reference at t = 0, cables straight down
            t0 = np.zeros(1)
            initial["x_r"] = tuple(start.position.evaluate(t0, 0)[0, 0])
            initial["q_r"] = tuple(start.attitude.evaluate(t0, 0)[0, 0])
        data = {"name": "controller", "model": model, "params": table(params, "params"),
                "gains": table(gains, "gains"), "reference": ref, "initial": initial,
                "controller": {**table(controller, "controller"), "kind": kind},
                "attitude": table(attitude, "attitude"), "cable": table(cable, "cable"),
                "solver": {"dt": dt, "duration": dt}}
        return cls(Scenario.from_dict(data))

    # ---------------------------------------------------------------- memory
    def reset(self, t0: float = 0.0, state=None) -> None:
        """Forget the desired-attitude history; the next :meth:`step` is the first control
        instant, at a time ``>= t0`` (s). ``state`` (a State or (n,) / (N, n) array) fixes the
        number of rows N (default: one state)."""
        rows = 1 if state is None else self._rows(state)[0].shape[0]
        self._mem = np.zeros((rows, _M_SIZE))
        self._n_history = np.zeros(rows, dtype=np.int64)
        self._out = np.empty((rows, _O_SIZE))
        self._t0 = float(t0)
        self._t_prev: float | None = None
        self._count = 0

    # ---------------------------------------------------------------- calls
    def step(self, t: float, state, reference=None) -> Command:
        """The command at control instant ``t`` (s): advances the memory (see the module).

        ``reference``: optional (2, 5, 3) rows ``[x_d, q̃_r]`` with derivatives 0..4 (m/s^k,
        1/s^k) to track instead of the scenario's reference at ``t``."""
        t = float(t)
        X, single = self._rows(state)
        if X.shape[0] != self._mem.shape[0]:
            if self._count:
                raise ScenarioError(f"state: {X.shape[0]} rows, but the controller's memory "
                                    f"holds {self._mem.shape[0]}; call reset(t0, state) first",
                                    field="state")
            self.reset(self._t0, X)
        if not (t >= (self._t0 if self._t_prev is None else self._t_prev)) or \
                (self._t_prev is not None and t == self._t_prev):
            last = self._t0 if self._t_prev is None else self._t_prev
            raise ScenarioError(f"t = {t!r}: control instants must increase (previous "
                                f"{last!r}); call reset() to start again", field="t")
        interval = self.dt if self._t_prev is None else t - self._t_prev
        if abs(interval - self.dt) <= _SNAP * self.dt:
            interval = self.dt
        self._call_kernel(self._pf, self._pi, self._ctrl, X, self._reference(t, reference),
                          self._mem, self._n_history, interval, True, self._out)
        self._t_prev = t
        command = self._command(t, single, self._out)
        self._count += 1
        return command

    def evaluate(self, t: float, state, reference=None) -> Command:
        """The command at ``t`` (s) without advancing the memory (RK4 stages, what-ifs);
        ``reference`` as in :meth:`step`."""
        t = float(t)
        X, single = self._rows(state)
        out = np.empty((X.shape[0], _O_SIZE))
        mem = self._mem if X.shape[0] == self._mem.shape[0] else np.zeros((X.shape[0], _M_SIZE))
        hist = self._n_history if mem is self._mem else np.zeros(X.shape[0], dtype=np.int64)
        # at_sample=False: only scratch slots change; the history and the rates stay
        self._call_kernel(self._pf, self._pi, self._ctrl, X, self._reference(t, reference), mem,
                          hist, self.dt, False, out)
        return self._command(t, single, out)

    # ---------------------------------------------------------------- helpers
    def _call_kernel(self, *args) -> None:
        """The compiled controller on ``args``; its first call in a process compiles (or loads)
        it first, and says so when it compiles (``twinlift.engine.notice``)."""
        if not self._kernel.overloads:
            from twinlift.engine import notice

            notice.prepare([(self._kernel, args)], None, "the controller kernel",
                           notice.ESTIMATES["controller"])
        self._kernel(*args)

    def _rows(self, state) -> tuple[np.ndarray, bool]:
        """The state as a C-contiguous (N, n) float64 array (a view when possible), and
        whether it was a single state (n,)."""
        if isinstance(state, State):
            if state.size != self.size or (self.size == 48 and state.plant != self.plant):
                raise ScenarioError(f"state: a {state.kind!r} ({state.plant}) state, but the "
                                    f"controller reads {self._layout()}", field="state")
            a = state.to_array()
        else:
            a = np.asarray(state, dtype=np.float64)
        single = a.ndim == 1
        if single:
            a = a.reshape(1, -1)
        if a.ndim != 2 or a.shape[1] != self.size:
            raise ScenarioError(f"state: shape {np.shape(state)}; the controller reads "
                                f"{self._layout()}: ({self.size},) or (N, {self.size})",
                                field="state")
        return writable(a), single

    def _layout(self) -> str:
        return "the 24-slot reduced layout" if self.size == 24 else \
            f"the 48-slot full layout ({self.plant} plant)"

    def _reference(self, t: float, given=None) -> np.ndarray:
        """(2, 5, 3): x_d and q̃_r with derivatives 0..4 at ``t`` (the grid row when on it)."""
        if given is not None:
            ref = writable(given)
            if ref.shape != (2, 5, 3):
                raise ScenarioError(f"reference: shape {np.shape(given)}; allowed: (2, 5, 3) "
                                    "rows [x_d, q_r_d] with derivatives 0..4", field="reference")
            return ref
        k = round(t / self._h)
        if 0 <= k < self._table.shape[0] and abs(t - k * self._h) <= _SNAP * self._h:
            return self._table[k]
        ref = np.empty((2, 5, 3))
        ref[0] = self._position.evaluate(np.array([t]), 4)[0]
        ref[1] = self._attitude.evaluate(np.array([t]), 4)[0]
        return ref

    def _command(self, t: float, single: bool, out: np.ndarray) -> Command:
        """The Command of the output rows ``out`` (over a read-only copy: the buffer is reused)."""
        if single:
            o = out[0].copy()
            o.flags.writeable = False
            n_1, n_2, problem = o[_O_MU:_O_PROBLEM + 1].tolist()
            mcf = self._min_cable_force
            if n_1 >= mcf and n_2 >= mcf and problem == 0:
                return Command(t, o)
            return Command(t, o, self._events(t, o))
        o = out.copy()
        o.flags.writeable = False
        mcf = self._min_cable_force
        flagged = ~((o[:, _O_MU] >= mcf) & (o[:, _O_MU + 1] >= mcf) & (o[:, _O_PROBLEM] == 0))
        events = [()] * o.shape[0]
        for r in np.flatnonzero(flagged):
            events[r] = self._events(t, o[r])
        return Command(t, o, tuple(events))

    def _events(self, t: float, row: np.ndarray) -> tuple:
        """The fatal conditions of one output row, as Events (empty when all is well)."""
        found = []
        n_1, n_2 = row[_O_MU], row[_O_MU + 1]
        if not (n_1 >= self._min_cable_force and n_2 >= self._min_cable_force):
            j, value = (1, n_1) if not n_1 >= self._min_cable_force else (2, n_2)
            found.append((EV_CABLE_FORCE_SINGULAR, j, value))
        if row[_O_PROBLEM] != 0:
            found.append((int(row[_O_PROBLEM]), int(row[_O_INDEX]), float(row[_O_VALUE])))
        if not found:
            return ()
        return tuple(event_from_code(code, t, self._count, index, float(value))
                     for code, index, value in found)
