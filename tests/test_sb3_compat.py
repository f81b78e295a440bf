"""Each private SB3 / torch access of sb3_jsrl.common.sb3_compat against the installed versions: an upgrade that moves
one fails here, by name."""

import numpy as np
import pytest
import torch as th
from counting_env import CountingEnv
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.dqn.policies import DQNPolicy

from sb3_jsrl.common import sb3_compat


def dqn(n_envs: int = 2) -> DQN:
    env = make_vec_env(CountingEnv, n_envs=n_envs, env_kwargs={"discrete": True, "episode_length": 5})
    return DQN("MlpPolicy", env, learning_starts=5, buffer_size=100, policy_kwargs={"net_arch": [8]}, seed=0)


def test_last_observations_and_episode_starts_are_the_next_rollout_steps():
    model = PPO("MlpPolicy", make_vec_env(CountingEnv, n_envs=2), n_steps=4, batch_size=8, policy_kwargs={"net_arch": [8]})
    assert sb3_compat.last_episode_starts(model) is None  # before any learn
    model.learn(8)  # 4 steps of each sub-env's 5-step episodes
    np.testing.assert_array_equal(sb3_compat.last_observations(model)[:, 0], [4, 4])
    starts = sb3_compat.last_episode_starts(model)
    assert starts is not None and starts.dtype == bool and not starts.any()


def test_restart_rollout_resets_the_env_and_the_next_step_starts_from_it():
    model = dqn()
    model.learn(6)
    sb3_compat.restart_rollout(model)
    np.testing.assert_array_equal(sb3_compat.last_observations(model)[:, 0], [0, 0])
    assert sb3_compat.last_episode_starts(model).all()  # type: ignore[union-attr]
    model.learn(2, reset_num_timesteps=False)  # 4 steps of each sub-env, from the new episodes' first
    np.testing.assert_array_equal(sb3_compat.last_observations(model)[:, 0], [4, 4])
    assert model.replay_buffer.observations[8:10, 0, 0].tolist() == [0, 0]


def test_progress_remaining_runs_from_one_to_zero_over_a_learn():
    seen = []

    class Watch(BaseCallback):
        def _on_step(self) -> bool:
            seen.append(sb3_compat.progress_remaining(self.model))
            return True

    dqn(n_envs=1).learn(10, callback=Watch())
    assert seen[0] == pytest.approx(1.0) and seen[-1] <= 0.1 and seen == sorted(seen, reverse=True)


def test_recorded_episodes_reach_the_public_info_buffers():
    model = PPO("MlpPolicy", make_vec_env(CountingEnv), n_steps=8, batch_size=8)
    model._setup_learn(8)
    episode = {"r": 2.5, "l": 3, "t": 0.1}
    sb3_compat.record_episodes(model, [{"episode": episode, "is_success": True}, {"other": 1}])
    assert list(model.ep_info_buffer) == [episode] and list(model.ep_success_buffer) == [True]


def test_rollout_buffer_actions_are_the_locals_an_off_policy_step_stores():
    stored = []

    class Rewrite(BaseCallback):
        def _on_step(self) -> bool:
            actions = sb3_compat.rollout_buffer_actions(self.locals, self.model)
            actions[:] = 2  # what the replay buffer then holds
            stored.append(actions.shape)
            return True

    model = dqn(n_envs=1)
    model.learn(4, callback=Rewrite())
    assert stored == [(1,)] * 4 and (model.replay_buffer.actions[:4] == 2).all()
    with pytest.raises(RuntimeError, match="does not expose `buffer_actions`"):
        sb3_compat.rollout_buffer_actions({"infos": []}, model)


def test_policy_actions_are_predicts_deterministic_actions_and_own_predicts_are_told_apart():
    model = dqn()
    observations = np.array([[0.0, 0.0], [3.0, 1.0], [4.0, 2.0]], dtype=np.float32)
    obs_tensor, _ = model.policy.obs_to_tensor(observations)
    with th.no_grad():
        actions = sb3_compat.policy_actions(model.policy, obs_tensor).numpy()
    np.testing.assert_array_equal(actions, model.predict(observations, deterministic=True)[0])

    class OwnPredict(DQNPolicy):
        def _predict(self, observation, deterministic=True):  # type: ignore[no-untyped-def]
            return super()._predict(observation, deterministic)

    assert not sb3_compat.has_own_predict(model.policy, DQNPolicy)
    own = DQN(OwnPredict, model.env, buffer_size=10, policy_kwargs={"net_arch": [8]})
    assert sb3_compat.has_own_predict(own.policy, DQNPolicy)


def test_parameter_versions_move_with_every_in_place_write():
    parameters = list(dqn().policy.q_net.parameters())
    before = sb3_compat.parameter_versions(parameters)
    with th.no_grad():
        parameters[0].add_(1.0)
    after = sb3_compat.parameter_versions(parameters)
    assert after[0] > before[0] and after[1:] == before[1:]


def test_episodes_under_way_are_marked_for_an_off_policy_learner_only():
    model = dqn()
    model.learn(6)
    assert sb3_compat.last_episode_starts(model).all()  # type: ignore[union-attr]  # SB3 off-policy never updates it
    sb3_compat.mark_episodes_under_way(model)
    assert not sb3_compat.last_episode_starts(model).any()  # type: ignore[union-attr]
    model.learn(2)  # a reset marks them again
    assert sb3_compat.last_episode_starts(model).all()  # type: ignore[union-attr]
    ppo = PPO("MlpPolicy", make_vec_env(CountingEnv), n_steps=4, batch_size=4, policy_kwargs={"net_arch": [8]})
    ppo.learn(5)
    before = sb3_compat.last_episode_starts(ppo)
    sb3_compat.mark_episodes_under_way(ppo)
    np.testing.assert_array_equal(sb3_compat.last_episode_starts(ppo), before)  # PPO keeps its own
