"""``twinlift/TwinLift-v0``: the paper's two-quadrotor rod transport as a Gymnasium environment.

One environment step is one control period ``solver.dt`` of the scenario's integrator on the
reduced plant (``docs/equations.md`` §3): the action (the thrust forces ``u_1, u_2``, or a
residual added to the geometric controller's command, §4) is held over the step. The
controller is :class:`twinlift.Controller` and the step :meth:`twinlift.Plant.step`, so with
``action="residual"`` and a zero action an episode is ``twinlift.simulate`` of the same scenario,
state for state (``tests/test_gym.py``). Spaces, reward and termination: ``docs/gym.md``.
"""

from __future__ import annotations

from collections import namedtuple
from pathlib import Path

import gymnasium
import numpy as np
from gymnasium import spaces

from twinlift.engine.notice import ESTIMATES, first_use
from twinlift.errors import ScenarioError, did_you_mean
from twinlift.events import event_from_code
from twinlift.gym import _kernel as K
from twinlift.layout import ERROR_NAMES, P_G, P_M_Q, P_M_R, STATE_FIELDS, STATE_SIZE

__all__ = ["TwinLiftEnv", "OBSERVATION_FIELDS", "ACTION_FIELDS", "DEFAULT_WEIGHTS",
           "DEFAULT_PERTURBATION", "ACTION_MODES"]

#: observation slots: name -> first slot (each a 3-vector; world frame)
OBSERVATION_FIELDS: dict[str, int] = {**STATE_FIELDS,
                                      **{name: STATE_SIZE + 3 * i
                                         for i, name in enumerate(ERROR_NAMES)}}
#: action slots: name -> first slot (world frame, N)
ACTION_FIELDS: dict[str, int] = {"u_1": 0, "u_2": 3}
ACTION_MODES = ("thrust", "residual")
#: reward weights (``docs/gym.md``): squared error norms (per unit of the norm squared) and the
#: control penalty (1/N²)
DEFAULT_WEIGHTS: dict[str, float] = {"e_x": 1.0, "e_v": 0.1, "e_qr": 1.0, "e_wr": 0.1,
                                     "e_q": 0.1, "e_w": 0.01, "u": 1e-4}
#: initial-state perturbation half-widths: position m, velocity m/s, unit vectors (≈ rad),
#: angular velocities rad/s
DEFAULT_PERTURBATION: dict[str, float] = {"position": 0.1, "velocity": 0.1, "angle": 0.05,
                                          "rate": 0.1}
#: default action bound per component, in hover thrusts (m_Q + m_r/2) g of one quadrotor
DEFAULT_LIMIT_IN_HOVERS = {"thrust": 6.0, "residual": 1.0}
DEFAULT_TERMINATION_PENALTY = 100.0
_INTEGRATORS = ("euler", "rk4-zoh")

#: what Plant.step reads of a command without the attitude layer
_Applied = namedtuple("_Applied", "u")


def resolve_scenario(scenario):
    """A :class:`twinlift.Scenario` from a Scenario, a preset name or a TOML path."""
    from twinlift.scenario import PRESETS, Scenario, load_scenario, unknown_preset_message

    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str) and scenario in PRESETS:
        return Scenario.preset(scenario)
    if isinstance(scenario, (str, Path)) and (Path(scenario).suffix == ".toml"
                                              or Path(scenario).is_file()):
        return load_scenario(scenario)
    if isinstance(scenario, str) and did_you_mean(scenario, list(PRESETS)):
        raise ScenarioError(f"scenario = {scenario!r}: {unknown_preset_message(scenario)} (or "
                            f"a twinlift.Scenario, or a .toml path)", field="scenario")
    raise ScenarioError(f"scenario = {scenario!r}: expected a twinlift.Scenario, a preset name "
                        f"({', '.join(map(repr, sorted(PRESETS)))}) or a .toml path",
                        field="scenario")


def _check_supported(sc) -> None:
    """The environments fly the reduced plant with the geometric controller (one line each)."""
    if sc.model != "reduced":
        raise ScenarioError(f"model = {sc.model!r}: the environment runs the reduced plant; "
                            "allowed: 'reduced'", field="model")
    if sc.attitude.enabled:
        raise ScenarioError("attitude.enabled = True: the environment applies thrust vectors "
                            "directly; allowed: false", field="attitude.enabled")
    if sc.solver.integrator not in _INTEGRATORS:
        raise ScenarioError(f"solver.integrator = {sc.solver.integrator!r}: one environment "
                            f"step holds the action; allowed: {', '.join(map(repr, _INTEGRATORS))}",
                            field="solver.integrator")
    for table, on in (("vehicle", sc.vehicle.active), ("sensors", sc.sensors.active),
                      ("estimator", sc.estimator.active)):
        if on:
            raise ScenarioError(f"{table}: the environment flies the ideal vehicle with exact "
                                f"observations (no [{table}] yet); remove the table",
                                field=table)
    if sc.controller.kind != "geometric":
        raise ScenarioError(f"controller.kind = {sc.controller.kind!r}: the observation and the "
                            "residual use the geometric controller; allowed: 'geometric'",
                            field="controller.kind")


def _real(value, field: str, *, positive: bool = False) -> float:
    """A finite non-negative (or positive) float, else a ScenarioError naming ``field``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = float("nan")
    if not np.isfinite(x) or x < 0.0 or (positive and x == 0.0):
        what = "a positive" if positive else "a non-negative"
        raise ScenarioError(f"{field} = {value!r}: must be {what} finite number", field=field)
    return x


def _named(values, defaults: dict[str, float], field: str) -> np.ndarray:
    """``defaults`` with the entries of the dict ``values`` replaced (unknown keys rejected)."""
    out = dict(defaults)
    if values is not None:
        if not isinstance(values, dict):
            raise ScenarioError(f"{field} = {values!r}: expected a dict with keys "
                                f"{', '.join(defaults)}", field=field)
        for name, value in values.items():
            if name not in defaults:
                raise ScenarioError(f"{field}.{name}: unknown key; allowed: "
                                    f"{', '.join(defaults)}", field=f"{field}.{name}")
            out[name] = _real(value, f"{field}.{name}")
    return np.array(list(out.values()), dtype=float)


def check_render_mode(render_mode) -> None:
    """Nothing renders: any ``render_mode`` but None is a ScenarioError naming the field."""
    if render_mode is not None:
        raise ScenarioError(f"render_mode = {render_mode!r}: no render modes; allowed: None",
                            field="render_mode")


class Setup:
    """What both environments compile from a scenario and the options (``docs/gym.md``).

    Arrays: ``x0`` (24,) the projected initial state, ``xd``/``qd`` (m, 5, 3) the reference on
    the grid (sample k at row ``k * stride``), ``dist`` (m, 4, 3) the disturbances, plant and
    controller parameters, gains; options: ``residual``, ``limit`` (N), ``action_ref`` (6,) N,
    ``weights`` (7,), ``penalty``, ``scales`` (4,), ``slack``.
    """

    def __init__(self, scenario="paper", *, action: str = "thrust", action_limit=None,
                 perturbation=DEFAULT_PERTURBATION, reward_weights=None,
                 termination_penalty: float = DEFAULT_TERMINATION_PENALTY,
                 terminate_on_slack: bool = False):
        from twinlift.engine.compile import compile_scenario

        sc = resolve_scenario(scenario)
        _check_supported(sc)
        if action not in ACTION_MODES:
            raise ScenarioError(f"action = {action!r}: unknown action mode; allowed: "
                                f"{', '.join(map(repr, ACTION_MODES))}", field="action")
        if not isinstance(terminate_on_slack, bool):
            raise ScenarioError(f"terminate_on_slack = {terminate_on_slack!r}: expected True or "
                                "False", field="terminate_on_slack")
        self.scenario = sc
        prep = compile_scenario(sc, warn=False)
        model, opts = prep.model, prep.options
        self.x0 = np.ascontiguousarray(prep.x0, dtype=float)
        self.xd = np.ascontiguousarray(prep.xd, dtype=float)
        self.qd = np.ascontiguousarray(prep.qd, dtype=float)
        self.dist = np.ascontiguousarray(prep.dist, dtype=float)
        self.stride = int(prep.ref_stride)
        self.p_plant = np.ascontiguousarray(model.p_plant, dtype=float)
        self.p_ctrl = np.ascontiguousarray(model.p_ctrl, dtype=float)
        self.gains = np.ascontiguousarray(model.gains, dtype=float)
        self.ff_mode = int(model.ff_mode)
        self.method = int(opts.method)
        self.dt = float(opts.dt)
        self.n_steps = int(opts.n_steps)
        self.min_cable_force = float(opts.min_cable_force)
        self.divergence_limit = float(opts.divergence_limit)
        self.min_separation = float(opts.min_separation)
        self.tension_only = bool(model.tension_only)
        self.action = action
        self.residual = action == "residual"
        p = self.p_plant
        self.hover = (p[P_M_Q] + 0.5 * p[P_M_R]) * p[P_G]  # N per quadrotor (§3, hover)
        self.limit = (DEFAULT_LIMIT_IN_HOVERS[action] * self.hover if action_limit is None
                      else _real(action_limit, "action_limit", positive=True))
        self.action_ref = np.zeros(6)
        if not self.residual:
            self.action_ref[2] = self.action_ref[5] = self.hover
        self.weights = _named(reward_weights, DEFAULT_WEIGHTS, "reward_weights")
        # a dict gives every scale it names; the others are 0 (None: no perturbation)
        self.scales = _named(perturbation, dict.fromkeys(DEFAULT_PERTURBATION, 0.0),
                             "perturbation")
        self.penalty = _real(termination_penalty, "termination_penalty")
        self.slack = terminate_on_slack

    def action_space(self) -> spaces.Box:
        return spaces.Box(-self.limit, self.limit, shape=(6,), dtype=np.float64)

    def observation_space(self) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, shape=(K.OBS_SIZE,), dtype=np.float64)


#: stream keys are the seeds' low 63 bits (the kernels take int64)
KEY_MASK = 2**63 - 1


def draw_key(rng: np.random.Generator) -> int:
    """A non-negative 63-bit stream key from a generator (episodes without an explicit seed)."""
    return int(rng.integers(0, KEY_MASK))


class TwinLiftEnv(gymnasium.Env):
    """Two quadrotors carrying a rod along the scenario's reference (``docs/gym.md``).

    ``scenario``: a :class:`twinlift.Scenario`, a preset name or a TOML path (default
    ``"paper"``; reduced plant, geometric controller, ``euler`` or ``rk4-zoh``). ``action``:
    ``"thrust"`` (the thrust forces u_1, u_2, world frame, N) or ``"residual"`` (added to the
    controller's command); ``action_limit`` (N) bounds every component (default 6 hover thrusts
    ``(m_Q + m_r/2) g`` for ``thrust``, 1 hover thrust for ``residual``: 59.2 N and 9.86 N on
    ``paper``); actions are clipped to it.
    ``perturbation``: half-widths of the uniform initial offsets (``DEFAULT_PERTURBATION``;
    ``None``: the scenario's projected start exactly). ``reward_weights`` override entries of
    ``DEFAULT_WEIGHTS``; ``termination_penalty`` is subtracted on a fatal event;
    ``terminate_on_slack`` also ends an episode at a negative (taut-cable model) tension.

    Observation (48,) float64: the reduced state, then the error vectors (``OBSERVATION_FIELDS``).
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario="paper", *, action: str = "thrust", action_limit=None,
                 perturbation=DEFAULT_PERTURBATION, reward_weights=None,
                 termination_penalty: float = DEFAULT_TERMINATION_PENALTY,
                 terminate_on_slack: bool = False, render_mode=None):
        from twinlift.controller import Controller
        from twinlift.plant import Plant

        check_render_mode(render_mode)
        self.setup = Setup(scenario, action=action, action_limit=action_limit,
                           perturbation=perturbation, reward_weights=reward_weights,
                           termination_penalty=termination_penalty,
                           terminate_on_slack=terminate_on_slack)
        s = self.setup
        self.scenario = s.scenario
        self.action_space = s.action_space()
        self.observation_space = s.observation_space()
        self._ctrl = Controller.from_scenario(s.scenario)
        self._plant = Plant.from_scenario(s.scenario)
        self._key: int | None = None
        self._episode = 0
        self._x = s.x0.copy()
        self._obs = np.zeros(K.OBS_SIZE)
        self._u = np.zeros((2, 3))
        self._n = (0.0, 0.0)
        self._err = np.zeros(8)
        self._k = 0
        self._applied = np.zeros((2, 3))
        self._clipped = np.zeros(6)
        self._ended = True  # step() needs a reset() first

    # ---------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: ``seed`` fixes the stream of initial perturbations (episode 0 of
        it); without a seed the next episode of the current stream. Returns ``(obs, info)``."""
        super().reset(seed=seed)
        if seed is not None:
            self._key, self._episode = int(seed) & KEY_MASK, 0
        elif self._key is None:
            self._key, self._episode = draw_key(self.np_random), 0
        else:
            self._episode += 1
        s = self.setup
        with first_use((K.initial_into, K.evaluate_into), "the Gymnasium kernels",
                       ESTIMATES["controller"]):
            K.initial_into(s.x0, s.scales, self._key, self._episode, self._x)
            self._k = 0
            self._ended = False
            self._ctrl.reset()
            self._sample(self._ctrl.step(0.0, self._x))
        return self._obs.copy(), self._info(0)

    def step(self, action):
        """One control period under ``action`` (6,) N. Returns ``(obs, reward, terminated,
        truncated, info)``; ``info["event"]`` names the fatal event that ended the episode."""
        with first_use((K.applied_into, K.tensions, K.step_fault, K.sample_fault, K.step_cost),
                       "the Gymnasium step kernels", ESTIMATES["controller"]):
            return self._step(action)

    def _step(self, action):
        s = self.setup
        if self._ended:
            raise ScenarioError("step() outside an episode (before reset(), or after it was "
                                "terminated or truncated): call reset() first", field="reset")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (6,):
            raise ScenarioError(f"action: shape {a.shape}; allowed: (6,) (u_1, u_2 in N)",
                                field="action")
        K.applied_into(self._u, a, s.residual, s.limit, self._applied, self._clipped)
        k = self._k
        t = k * s.dt
        T_1, T_2 = K.tensions(self._x, self._applied, s.p_plant, s.dist[k * s.stride])
        code, index, value = K.step_fault(self._n[0], self._n[1], self._applied, T_1, T_2,
                                          self._err, s.min_cable_force, s.slack, s.tension_only)
        if code == 0:
            x_next = self._plant.step(self._x, _Applied(self._applied), s.dt, t).to_array()
            if not np.all(np.isfinite(x_next)):
                code, index, value = K.EV_NON_FINITE, 0, np.nan
        if code == 0:
            self._x = np.ascontiguousarray(x_next)
            self._k = k = k + 1
            t = k * s.dt
            self._sample(self._ctrl.step(t, self._x))
            code, index, value = K.sample_fault(
                self._x, self._n[0], self._n[1], self._u, T_1, T_2, self._err,
                s.min_cable_force, s.divergence_limit, s.min_separation, s.p_plant)
        done = code != 0
        reward = -float(K.step_cost(self._obs, self._clipped, s.action_ref, s.weights))
        if done:
            reward -= s.penalty
        truncated = (not done) and k >= s.n_steps
        self._ended = done or truncated
        info = self._info(k)
        if done:
            event = event_from_code(int(code), t, k, int(index), float(value))
            info["event"] = event.kind
            info["message"] = event.message
        return self._obs.copy(), reward, done, truncated, info

    # ---------------------------------------------------------------- helpers
    def _sample(self, command) -> None:
        """The controller's command at the current sample, the observation and the norms."""
        s = self.setup
        row = self._k * s.stride
        self._u = np.ascontiguousarray(command.u)
        self._n = tuple(float(v) for v in command.cable_force)
        K.evaluate_into(self._x, s.xd[row], s.qd[row], s.p_ctrl, s.gains, s.ff_mode, self._obs,
                        np.empty((2, 3)), self._err)

    def _info(self, k: int) -> dict:
        return {"t": k * self.setup.dt, "step": k, "error_norms": self._err.copy(),
                "command": self._u.copy(), "event": None}

    @property
    def state(self):
        """The current plant state as a :class:`twinlift.State` (a copy)."""
        from twinlift.state import State

        return State(self._x.copy())
