"""N copies of ``twinlift/TwinLift-v0`` advanced by one compiled call (``docs/gym.md``).

Every :meth:`TwinLiftVectorEnv.step` is one Numba ``parallel=True`` call
(:func:`twinlift.gym._kernel.step_rows`: one environment per thread row, the engine's controller,
tension solve, plant slope, step and guards). Autoreset is gymnasium's next-step mode
(``metadata["autoreset_mode"]``): the step after an episode ended resets that environment, its
action is ignored, and it returns the new episode's first observation with reward 0. Row ``i``
behaves exactly as a :class:`twinlift.gym.TwinLiftEnv` reset with seed ``seed + i``
(``tests/test_gym.py`` compares it with ``gymnasium.vector.SyncVectorEnv``).
"""

from __future__ import annotations

import os

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from twinlift.engine.notice import ESTIMATES, first_use
from twinlift.errors import ScenarioError
from twinlift.gym import _kernel as K
from twinlift.gym.env import (
    DEFAULT_PERTURBATION,
    DEFAULT_TERMINATION_PENALTY,
    KEY_MASK,
    Setup,
    check_render_mode,
    draw_key,
)
from twinlift.layout import STATE_SIZE

__all__ = ["TwinLiftVectorEnv", "PARALLEL_MIN_ENVS"]

#: from this many environments on, a step runs on Numba's threads (below: on the calling thread,
#: where waking the threads would cost more than the rows; benchmarks/bench_gym.py)
PARALLEL_MIN_ENVS = 256


class TwinLiftVectorEnv(VectorEnv):
    """``num_envs`` environments of one scenario in one compiled call per step.

    The options are those of :class:`twinlift.gym.TwinLiftEnv`; ``parallel`` (default: from
    :data:`PARALLEL_MIN_ENVS` environments on) runs the rows on Numba's threads.
    ``reset(seed=s)`` gives row ``i`` the stream ``s + i`` (a list gives one seed per row);
    each autoreset starts the next episode of the row's stream, so a seeded run is reproducible
    whatever the thread count.
    Observations (N, 48), rewards (N,), flags (N,) are fresh arrays at every call;
    ``info["event"]`` (N,) holds the event codes (``twinlift.events``, 0: none) and
    ``info["t"]`` (N,) the time of each row's sample (s).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, scenario="paper", *, action: str = "thrust",
                 action_limit=None, perturbation=DEFAULT_PERTURBATION, reward_weights=None,
                 termination_penalty: float = DEFAULT_TERMINATION_PENALTY,
                 terminate_on_slack: bool = False, parallel: bool | None = None,
                 render_mode=None):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or num_envs < 1:
            raise ScenarioError(f"num_envs = {num_envs!r}: must be a positive integer",
                                field="num_envs")
        check_render_mode(render_mode)
        # OpenMP threads that spin at the end of every parallel region cost 10x on a busy
        # machine for calls this short (benchmarks/bench_gym.py); an explicit setting wins, and
        # it takes effect only if Numba has not started its threads yet (docs/gym.md)
        os.environ.setdefault("OMP_WAIT_POLICY", "passive")
        self.setup = Setup(scenario, action=action, action_limit=action_limit,
                           perturbation=perturbation, reward_weights=reward_weights,
                           termination_penalty=termination_penalty,
                           terminate_on_slack=terminate_on_slack)
        s = self.setup
        self.scenario = s.scenario
        self.num_envs = n = int(num_envs)
        self.single_action_space = s.action_space()
        self.single_observation_space = s.observation_space()
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        self._X = np.zeros((n, STATE_SIZE))
        self._obs = np.zeros((n, K.OBS_SIZE))
        self._U = np.zeros((n, 2, 3))
        self._NC = np.zeros((n, 2))
        self._ERR = np.zeros((n, 8))
        self._K = np.zeros(n, dtype=np.int64)
        self._keys = np.zeros(n, dtype=np.int64)
        self._episodes = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._seeded = False
        if parallel not in (None, True, False):
            raise ScenarioError(f"parallel = {parallel!r}: allowed: None (automatic), True, False",
                                field="parallel")
        self.parallel = n >= PARALLEL_MIN_ENVS if parallel is None else parallel
        self._step_kernel = K.step_rows if self.parallel else K.step_rows_serial
        self._work = (np.zeros((n, 2, 3)), np.zeros((n, 6)), np.zeros((n, 4, STATE_SIZE)),
                      np.zeros((n, STATE_SIZE)), np.zeros((n, STATE_SIZE)))

    # ---------------------------------------------------------------- gymnasium API
    def reset(self, *, seed=None, options: dict | None = None):
        """Reset every row (or, with ``options={"reset_mask": mask}``, the rows of the boolean
        mask (N,)). ``seed``: an int (row i gets ``seed + i``), a list of N ints or None (next
        episode of each row's stream; fresh streams on first use). Returns ``(obs, info)``."""
        n = self.num_envs
        mask = np.ones(n, dtype=np.bool_)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (n,) or mask.dtype != np.bool_:
                raise ScenarioError(f"options['reset_mask']: shape {mask.shape}, dtype "
                                    f"{mask.dtype}; allowed: ({n},) bool", field="reset_mask")
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) else None)
        if seed is not None:
            seeds = ([int(seed) + i for i in range(n)] if isinstance(seed, (int, np.integer))
                     else list(seed))
            if len(seeds) != n or not all(isinstance(v, (int, np.integer)) and v >= 0
                                          for v in seeds):
                raise ScenarioError(f"seed: {n} non-negative integers expected (an int or a "
                                    f"list of num_envs = {n}), got {seed!r}", field="seed")
            self._keys[mask] = np.array([int(v) & KEY_MASK for v in seeds])[mask]
            self._episodes[mask] = 0
        elif not self._seeded:
            self._keys[:] = [draw_key(self.np_random) for _ in range(n)]
            self._episodes[:] = 0
        else:
            self._episodes[mask] += 1
        self._seeded = True
        self._autoreset[mask] = False
        s = self.setup
        with first_use((K.reset_rows,), "the Gymnasium reset kernel",
                       ESTIMATES["controller"]):
            K.reset_rows(mask, self._X, self._obs, self._U, self._NC, self._ERR, self._K,
                         self._keys, self._episodes, s.x0, s.scales, s.xd, s.qd, s.p_ctrl,
                         s.gains, s.ff_mode)
        return self._obs.copy(), {"t": self._K * s.dt}

    def step(self, actions):
        """One control period of every row under ``actions`` (N, 6) N (see the class)."""
        s = self.setup
        n = self.num_envs
        a = np.ascontiguousarray(actions, dtype=np.float64)
        if a.shape != (n, 6):
            raise ScenarioError(f"actions: shape {a.shape}; allowed: ({n}, 6) (u_1, u_2 in N "
                                "per environment)", field="actions")
        if not self._seeded:
            raise ScenarioError("step() before reset(): call reset() first", field="reset")
        reward = np.empty(n)
        terminated = np.empty(n, dtype=np.bool_)
        truncated = np.empty(n, dtype=np.bool_)
        event = np.empty(n, dtype=np.int64)
        with first_use((self._step_kernel,), "the Gymnasium step kernel",
                       ESTIMATES["controller"]):
            self._step_kernel(a, self._autoreset, self._X, self._obs, self._U, self._NC,
                              self._ERR, self._K, self._keys, self._episodes, s.x0, s.scales,
                              s.xd, s.qd, s.dist, s.stride, s.p_plant, s.p_ctrl, s.gains,
                              s.ff_mode, s.method, s.dt, s.n_steps, s.residual, s.limit,
                              s.action_ref, s.weights, s.penalty, s.min_cable_force,
                              s.divergence_limit, s.min_separation, s.slack, s.tension_only,
                              *self._work, reward, terminated, truncated, event)
        np.logical_or(terminated, truncated, out=self._autoreset)
        return (self._obs.copy(), reward, terminated, truncated,
                {"t": self._K * s.dt, "event": event})

    # ---------------------------------------------------------------- inspection
    @property
    def states(self) -> np.ndarray:
        """(N, 24) the current plant states (a copy; reduced layout)."""
        return self._X.copy()
