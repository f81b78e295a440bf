"""The replay buffer must hold what was executed: the guide's action on guide steps, the learner's own elsewhere."""

import gymnasium as gym
import numpy as np
import pytest
from counting_env import FORKED, ConstantGuide, CountingEnv
from gymnasium import spaces
from sb3_contrib import QRDQN, TQC, CrossQ
from stable_baselines3 import DDPG, DQN, SAC, TD3, HerReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import SubprocVecEnv

from sb3_jsrl import JSRLCallback
from sb3_jsrl.qtopt import QTOpt

# Runs here that end before the callback's first evaluation do so on purpose: they test the roll-in, not the
# curriculum (tests/test_callback_reliability.py checks the warning itself).

HORIZON = 2
GUIDE_BOX_ACTION = 1.0  # in [-2, 2]: SB3 stores it scaled, as 0.5
GUIDE_DISCRETE_ACTION = 2


def stored_transitions(model):
    buffer = model.replay_buffer
    n = buffer.buffer_size if buffer.full else buffer.pos
    obs = buffer.observations[:n].reshape(-1, 2)
    next_obs = buffer.next_observations[:n].reshape(-1, 2)
    return obs[:, 0], buffer.actions[:n].reshape(-1), next_obs[:, 1]


def check_buffer(model, guide_action_stored, executed_to_stored):
    # next_observations carry the action the env received (terminal observations included).
    t, stored, executed = stored_transitions(model)
    guide_steps = t < HORIZON
    assert guide_steps.any() and (~guide_steps).any()
    np.testing.assert_allclose(stored[guide_steps], guide_action_stored, atol=1e-6)
    np.testing.assert_allclose(stored, executed_to_stored(executed), atol=1e-5)
    assert not np.allclose(stored[~guide_steps], guide_action_stored)


BOX_ALGOS = [
    (SAC, {}),
    (TD3, {"action_noise": NormalActionNoise(np.zeros(1), 0.3 * np.ones(1))}),
    (DDPG, {"action_noise": NormalActionNoise(np.zeros(1), 0.3 * np.ones(1))}),
    (TQC, {"policy_kwargs": {"net_arch": [8], "n_critics": 2, "n_quantiles": 5}}),
    (CrossQ, {"policy_kwargs": {"net_arch": [8]}}),
    (QTOpt, {"exploration_epsilon": 0.3}),
]


@pytest.mark.parametrize("algo, kwargs", BOX_ALGOS, ids=lambda x: getattr(x, "__name__", ""))
def test_box_algorithms_store_the_scaled_guide_action_and_their_own_elsewhere(algo, kwargs):
    env = make_vec_env(CountingEnv, n_envs=2, env_kwargs={"episode_length": 5})
    kwargs = {"policy_kwargs": {"net_arch": [8]}, **kwargs}
    model = algo("MlpPolicy", env, learning_starts=30, buffer_size=500, batch_size=8, seed=0, **kwargs)
    guide = ConstantGuide(GUIDE_BOX_ACTION)
    model.learn(120, callback=JSRLCallback(guide, eval_env=CountingEnv(), horizons=[HORIZON], eval_freq=10_000))
    # Executed actions in [-2, 2] are stored scaled to [-1, 1]; warm-up and the learner's own steps included.
    check_buffer(model, GUIDE_BOX_ACTION / 2, lambda executed: executed / 2)


@pytest.mark.parametrize("algo", [DQN, QRDQN])
def test_discrete_algorithms_store_the_raw_guide_action_and_keep_epsilon_greedy(algo):
    env = make_vec_env(CountingEnv, n_envs=2, env_kwargs={"episode_length": 5, "discrete": True})
    model = algo(
        "MlpPolicy",
        env,
        learning_starts=30,
        buffer_size=500,
        batch_size=8,
        exploration_initial_eps=0.5,
        exploration_final_eps=0.5,
        policy_kwargs={"net_arch": [8]},
        seed=0,
    )
    guide = ConstantGuide(GUIDE_DISCRETE_ACTION, discrete=True)
    model.learn(300, callback=JSRLCallback(guide, eval_env=CountingEnv(discrete=True), horizons=[HORIZON], eval_freq=10_000))
    check_buffer(model, GUIDE_DISCRETE_ACTION, lambda executed: executed)
    t, stored, _ = stored_transitions(model)
    learner = stored[t >= HORIZON]
    # Epsilon-greedy at 0.5 over 3 actions: every action appears on the learner's steps.
    assert set(np.unique(learner)) == {0, 1, 2}


def test_subproc_vec_env_one_line_use_stores_guide_actions():
    env = make_vec_env(
        CountingEnv, n_envs=2, env_kwargs={"episode_length": 5}, vec_env_cls=SubprocVecEnv, vec_env_kwargs=FORKED
    )
    model = SAC("MlpPolicy", env, learning_starts=20, buffer_size=500, batch_size=8, policy_kwargs={"net_arch": [8]})
    model.learn(60, callback=JSRLCallback(ConstantGuide(GUIDE_BOX_ACTION), eval_env=CountingEnv(), horizons=[HORIZON]))
    check_buffer(model, GUIDE_BOX_ACTION / 2, lambda executed: executed / 2)
    env.close()


class CountingGoalEnv(CountingEnv):
    """CountingEnv as a goal-conditioned env for HerReplayBuffer: reach t = episode_length."""

    def __init__(self):
        super().__init__(episode_length=5, obs_type="vector")
        vector = self.observation_space
        goal = spaces.Box(0.0, 10.0, shape=(1,), dtype=np.float32)
        self.observation_space = spaces.Dict({"observation": vector, "achieved_goal": goal, "desired_goal": goal})

    def _obs(self):
        return {
            "observation": super()._obs(),
            "achieved_goal": np.array([self.t], dtype=np.float32),
            "desired_goal": np.array([self.episode_length], dtype=np.float32),
        }

    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        return obs, float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)), terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info):
        return -(np.abs(achieved_goal - desired_goal).sum(axis=-1) > 0).astype(np.float32)


@pytest.mark.parametrize("algo", [SAC, QTOpt])
def test_her_replay_buffer_on_dict_observations_stores_guide_actions(algo):
    model = algo(
        "MultiInputPolicy",
        make_vec_env(CountingGoalEnv, n_envs=1),
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 2},
        learning_starts=20,
        buffer_size=500,
        batch_size=8,
        policy_kwargs={"net_arch": [8]},
    )
    eval_env = gym.wrappers.TimeLimit(CountingGoalEnv(), max_episode_steps=5)
    model.learn(60, callback=JSRLCallback(ConstantGuide(GUIDE_BOX_ACTION), eval_env=eval_env, horizons=[HORIZON]))
    buffer = model.replay_buffer
    t = buffer.observations["observation"][: buffer.pos, 0, 0]
    actions = buffer.actions[: buffer.pos, 0, 0]
    np.testing.assert_allclose(actions[t < HORIZON], GUIDE_BOX_ACTION / 2)
    assert not np.allclose(actions[t >= HORIZON], GUIDE_BOX_ACTION / 2)
