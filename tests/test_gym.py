"""The Gymnasium environments (``twinlift.gym``, docs/gym.md).

The single environment runs ``tl.Controller`` and ``tl.Plant.step``; the vector environment its
own compiled kernel over the engine's functions. The tests pin both to ``tl.simulate`` and to
each other: a zero residual reproduces ``simulate`` bit for bit, one vector step equals
``Plant.step`` row by row, and the vector environment equals gymnasium's own
``SyncVectorEnv`` over single environments (next-step autoreset, seeds) bit for bit.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import twinlift as tl
from twinlift.events import EV_DIVERGED, EV_TENSION_NEGATIVE
from twinlift.gym import (
    DEFAULT_WEIGHTS,
    ENV_ID,
    OBSERVATION_FIELDS,
    TwinLiftEnv,
    TwinLiftVectorEnv,
)
from twinlift.layout import ERROR_NAMES

pytestmark = pytest.mark.filterwarnings("ignore::twinlift.InitialStateProjectedWarning")


def _paper(duration: float = 0.2, **changes):
    return tl.Scenario.preset("paper").replace({"solver.duration": duration, **changes})


def _rollout(env, actions, seed):
    """(observations, rewards, terminated, truncated) of one seeded episode under ``actions``."""
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards, flags = [], []
    for a in actions:
        obs, r, te, tr, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        flags.append((te, tr))
        if te or tr:
            break
    return np.array(out), np.array(rewards), flags


def test_import_twinlift_does_not_import_gymnasium():
    code = ("import sys, twinlift as tl; tl.Scenario; tl.simulate; "
            "assert 'gymnasium' not in sys.modules, 'gymnasium imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_registered_id_makes_both_environments():
    env = gymnasium.make(ENV_ID, scenario=_paper(), action="residual")
    assert isinstance(env.unwrapped, TwinLiftEnv)
    assert env.observation_space.shape == (48,) and env.action_space.shape == (6,)
    envs = gymnasium.make_vec(ENV_ID, num_envs=3, scenario=_paper())
    assert isinstance(envs, TwinLiftVectorEnv) and envs.num_envs == 3
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.observation_space.shape == (3, 48) and envs.action_space.shape == (3, 6)
    hover = (0.755 + 0.25) * 9.81
    assert env.action_space.high[0] == pytest.approx(1.0 * hover)  # residual: 1 hover thrust
    assert envs.single_action_space.high[0] == pytest.approx(6.0 * hover)  # thrust: 6


#: a sinusoidal rod force and a random cable disturbance (docs/equations.md §6)
DISTURBED = {"disturbance.rod_force.kind": "sinusoidal", "disturbance.rod_force.bound": 0.5,
             "disturbance.cable_1.kind": "random", "disturbance.cable_1.bound": 0.3,
             "disturbance.cable_1.hold": 0.01}


@pytest.mark.parametrize(("integrator", "changes"),
                         [("euler", {}), ("rk4-zoh", {}), ("rk4-zoh", DISTURBED)])
def test_zero_residual_reproduces_simulate(integrator, changes):
    sc = _paper(0.2, **{"solver.integrator": integrator, **changes})
    env = TwinLiftEnv(sc, action="residual", perturbation=None)
    obs, rewards, flags = _rollout(env, [np.zeros(6)] * 1000, seed=0)
    res = tl.simulate(sc)
    np.testing.assert_array_equal(obs[:, :24], res.state)  # every state, bit for bit
    assert flags[-1] == (False, True) and len(flags) == sc.solver.n_steps  # truncated at T
    assert not any(te for te, _ in flags[:-1])
    envs = TwinLiftVectorEnv(2, sc, action="residual", perturbation=None)
    rows = [envs.reset(seed=0)[0]] + [envs.step(np.zeros((2, 6)))[0] for _ in flags]
    for i in range(2):
        np.testing.assert_array_equal(np.array(rows)[:, i], obs)


def test_observation_holds_the_controllers_errors():
    sc = _paper(0.02)
    env = TwinLiftEnv(sc, action="residual")
    obs, info = env.reset(seed=4)
    ctrl = tl.Controller.from_scenario(sc)
    command = ctrl.step(0.0, obs[:24].copy())
    for i, name in enumerate(ERROR_NAMES):
        s = OBSERVATION_FIELDS[name]
        assert np.linalg.norm(obs[s:s + 3]) == pytest.approx(command.errors[name], rel=1e-12)
        assert info["error_norms"][i] == pytest.approx(command.errors[name], rel=1e-12)
    x_d = env.unwrapped.setup.xd[0, 0]
    np.testing.assert_allclose(obs[OBSERVATION_FIELDS["e_x"]:][:3], obs[:3] - x_d, rtol=0,
                               atol=1e-15)
    np.testing.assert_array_equal(info["command"], command.u)


def test_reward_is_the_documented_cost():
    weights = {"e_x": 2.0, "u": 1e-2}
    env = TwinLiftEnv(_paper(0.02), reward_weights=weights, termination_penalty=7.0)
    env.reset(seed=1)
    a = np.array([1.0, -2.0, 12.0, 0.5, 0.0, 8.0])
    obs, r, te, tr, _ = env.step(a)
    w = {**DEFAULT_WEIGHTS, **weights}

    def sq(name):
        s = OBSERVATION_FIELDS[name]
        return float(obs[s:s + 3] @ obs[s:s + 3])

    hover = (0.755 + 0.25) * 9.81
    du = a - np.array([0, 0, hover, 0, 0, hover])
    cost = (w["e_x"] * sq("e_x") + w["e_v"] * sq("e_v") + w["e_qr"] * sq("e_qr")
            + w["e_wr"] * sq("e_wr") + w["e_q"] * (sq("e_q1") + sq("e_q2"))
            + w["e_w"] * (sq("e_w1") + sq("e_w2")) + w["u"] * float(du @ du))
    assert not te and r == pytest.approx(-cost, rel=1e-12)


@pytest.mark.parametrize("action", ["thrust", "residual"])
def test_check_env_passes(action):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the checker's advice on unnormalised Box
        check_env(gymnasium.make(ENV_ID, scenario=_paper(0.02), action=action).unwrapped,
                  skip_render_check=True)


def test_seeded_resets_give_identical_episodes():
    env = TwinLiftEnv(_paper(0.02), action="residual")
    actions = np.random.default_rng(0).uniform(-2.0, 2.0, (20, 6))
    first = _rollout(env, actions, seed=11)
    again = _rollout(env, actions, seed=11)
    for a, b in zip(first[:2], again[:2], strict=True):
        np.testing.assert_array_equal(a, b)
    other, _ = env.reset(seed=12)
    assert np.abs(other[:24] - first[0][0, :24]).max() > 1e-3  # another perturbation
    unseeded, _ = env.reset()  # the next episode of stream 12: neither start again
    assert not np.array_equal(unseeded, other) and not np.array_equal(unseeded, first[0][0])
    # the perturbation stays within its half-widths and on the manifold
    x0 = env.setup.x0
    assert np.abs(other[:3] - x0[:3]).max() <= 0.1
    for q in (6, 12, 18):
        assert np.linalg.norm(other[q:q + 3]) == pytest.approx(1.0, abs=1e-15)
        assert abs(other[q:q + 3] @ other[q + 3:q + 6]) < 1e-15


def test_termination_on_divergence_and_on_slack():
    sc = _paper(0.2, **{"solver.divergence_limit": 3.1})
    env = TwinLiftEnv(sc, perturbation=None, termination_penalty=50.0)
    obs, rewards, flags = _rollout(env, [np.zeros(6)] * 100, seed=0)  # no thrust: free fall
    assert flags[-1] == (True, False) and len(flags) < 100
    assert rewards[-1] < -50.0
    envs = TwinLiftVectorEnv(2, sc, perturbation=None, termination_penalty=50.0)
    envs.reset(seed=0)
    ended = [envs.step(np.zeros((2, 6))) for _ in range(len(flags))]
    assert not any(step[2].any() for step in ended[:-1])  # the same step as the single env
    _, r, te, tr, info = ended[-1]
    assert te.all() and info["event"].tolist() == [EV_DIVERGED] * 2
    assert r[0] == rewards[-1]
    # pushing the quadrotors down makes the taut-cable tension negative at once
    env = TwinLiftEnv(_paper(0.02), perturbation=None, terminate_on_slack=True)
    env.reset(seed=0)
    obs0 = env.unwrapped._obs.copy()
    obs, r, te, tr, info = env.step(np.array([0.0, 0, -20, 0, 0, -20]))
    assert te and info["event"] == "tension_negative" and "T_1" in info["message"]
    np.testing.assert_array_equal(obs, obs0)  # the state is not advanced past the event
    envs = TwinLiftVectorEnv(1, _paper(0.02), perturbation=None, terminate_on_slack=True)
    envs.reset(seed=0)
    _, _, te, _, info = envs.step(np.array([[0.0, 0, -20, 0, 0, -20]]))
    assert te[0] and info["event"][0] == EV_TENSION_NEGATIVE


def test_vector_step_is_plant_step_row_by_row():
    sc = _paper(0.02)
    n = 5
    envs = TwinLiftVectorEnv(n, sc, action="thrust")
    envs.reset(seed=3)
    X = envs.states
    hover = (0.755 + 0.25) * 9.81
    actions = np.random.default_rng(1).normal([0, 0, hover] * 2, 2.0, (n, 6))
    envs.step(actions)
    plant = tl.Plant.from_scenario(sc)

    class Applied:
        def __init__(self, u):
            self.u = u

    for i in range(n):
        expected = plant.step(X[i], Applied(actions[i].reshape(2, 3)), sc.solver.dt, 0.0)
        np.testing.assert_array_equal(envs.states[i], expected.to_array())


@pytest.mark.parametrize(("action", "integrator", "parallel"),
                         [("residual", "euler", True), ("thrust", "rk4-zoh", False)])
def test_vector_env_equals_sync_vector_env(action, integrator, parallel):
    """Same seeds and actions: the same observations, rewards and flags, through two autoresets
    (episodes of 10 steps) and an early termination."""
    sc = _paper(0.02, **{"solver.integrator": integrator})
    n = 3
    kwargs = {"action": action, "termination_penalty": 5.0, "terminate_on_slack": True,
              "action_limit": 100.0}
    envs = TwinLiftVectorEnv(n, sc, parallel=parallel, **kwargs)
    sync = SyncVectorEnv([lambda: TwinLiftEnv(sc, **kwargs) for _ in range(n)])
    assert envs.parallel is parallel
    rng = np.random.default_rng(2)
    base = np.zeros(6) if action == "residual" else np.array([0, 0, 9.86] * 2)
    o_vec, _ = envs.reset(seed=7)
    o_sync, _ = sync.reset(seed=7)
    np.testing.assert_array_equal(o_vec, o_sync)
    ends = 0
    for k in range(26):
        a = base + rng.uniform(-4.0, 4.0, (n, 6))
        if k == 3:
            a[1] = [0.0, 0.0, -60.0, 0.0, 0.0, -60.0]  # row 1 pushed down: a slack cable
        got, want = envs.step(a), sync.step(a)
        for x, y in zip(got[:4], want[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert got[2][1] or k != 3
        ends += int(np.sum(got[2] | got[3]))
    assert ends >= 2 * n + 1  # two autoresets on every row, and the termination
    o_vec, _ = envs.reset()  # unseeded: the next episode of each row's stream
    o_sync, _ = sync.reset()
    np.testing.assert_array_equal(o_vec, o_sync)


def test_vector_reset_mask_and_seed_list():
    envs = TwinLiftVectorEnv(3, _paper(0.02))
    first, _ = envs.reset(seed=[5, 6, 7])
    again, _ = envs.reset(seed=5)  # 5, 6, 7 again
    np.testing.assert_array_equal(first, again)
    envs.step(np.tile([0, 0, 9.86, 0, 0, 9.86], (3, 1)))
    moved = envs.states
    obs, _ = envs.reset(seed=[5, 0, 0], options={"reset_mask": np.array([True, False, False])})
    np.testing.assert_array_equal(obs[0], first[0])
    np.testing.assert_array_equal(obs[1:, :24], moved[1:])


def test_scenario_from_a_toml_path(tmp_path):
    sc = _paper(0.02)
    path = sc.save(tmp_path / "short.toml")
    a = TwinLiftEnv(str(path)).reset(seed=1)[0]
    b = TwinLiftEnv(sc).reset(seed=1)[0]
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"action": "torque"}, "action"),
    ({"scenario": "no-such-preset"}, "scenario"),
    ({"scenario": "paper-full"}, "model"),
    ({"scenario": _paper(0.02, **{"solver.integrator": "rk4"})}, "solver.integrator"),
    ({"reward_weights": {"e_z": 1.0}}, "reward_weights.e_z"),
    ({"reward_weights": {"e_x": -1.0}}, "reward_weights.e_x"),
    ({"action_limit": 0.0}, "action_limit"),
    ({"perturbation": {"position": float("nan")}}, "perturbation.position"),
    ({"termination_penalty": "high"}, "termination_penalty"),
])
def test_bad_options_name_the_field(kwargs, field):
    kwargs = {"scenario": _paper(0.02), **kwargs}
    with pytest.raises(tl.ScenarioError) as err:
        TwinLiftEnv(**kwargs)
    assert err.value.field == field and field.split(".")[0] in str(err.value)
    assert "\n" not in str(err.value)


def test_bad_step_inputs_name_the_field():
    env = TwinLiftEnv(_paper(0.004))  # two steps
    with pytest.raises(tl.ScenarioError) as err:
        env.step(np.zeros(6))
    assert err.value.field == "reset"
    env.reset(seed=0)
    assert env.step(np.zeros(6))[3] is False and env.step(np.zeros(6))[3] is True
    with pytest.raises(tl.ScenarioError, match="after it was terminated or truncated"):
        env.step(np.zeros(6))
    env.reset(seed=0)
    with pytest.raises(tl.ScenarioError, match="action: shape") as err:
        env.step(np.zeros(5))
    assert err.value.field == "action"
    with pytest.raises(tl.ScenarioError) as err:
        TwinLiftVectorEnv(0, _paper(0.02))
    assert err.value.field == "num_envs"
    envs = TwinLiftVectorEnv(2, _paper(0.02))
    with pytest.raises(tl.ScenarioError) as err:
        envs.step(np.zeros((2, 6)))
    assert err.value.field == "reset"
    envs.reset(seed=0)
    with pytest.raises(tl.ScenarioError) as err:
        envs.step(np.zeros((3, 6)))
    assert err.value.field == "actions"
    with pytest.raises(tl.ScenarioError) as err:
        envs.reset(seed=[1, 2, 3])
    assert err.value.field == "seed"
