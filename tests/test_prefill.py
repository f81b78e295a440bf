"""prefill_replay_buffer: a learner's replay buffer holds exactly a Minari dataset's transitions before learn."""

import numpy as np
import pytest
from bc_support import expert_dataset
from stable_baselines3 import DQN, SAC, HerReplayBuffer
from stable_baselines3.common.env_util import make_vec_env

from sb3_jsrl.data import prefill_replay_buffer
from sb3_jsrl.envs.known_expert import KnownExpertEnv
from sb3_jsrl.qtopt import QTOpt


def episode_arrays(dataset):
    """The dataset's transitions in order: observations, next observations, actions, rewards, terminals, truncations."""
    parts = [[], [], [], [], [], []]
    for episode in dataset.iterate_episodes():
        for part, values in zip(
            parts,
            (
                episode.observations[:-1],
                episode.observations[1:],
                episode.actions,
                episode.rewards,
                episode.terminations,
                episode.truncations,
            ),
            strict=True,
        ):
            part.append(np.asarray(values))
    return [np.concatenate(part) for part in parts]


@pytest.mark.parametrize("algo, action_type", [(SAC, "box"), (QTOpt, "box"), (DQN, "discrete")])
def test_the_buffer_holds_exactly_the_datasets_transitions(algo, action_type):
    dataset = expert_dataset(f"test/prefill-{action_type}-v0", action_type, n_episodes=3)
    model = algo("MlpPolicy", KnownExpertEnv(action_type), buffer_size=100, policy_kwargs={"net_arch": [8]}, seed=0)
    assert prefill_replay_buffer(model, dataset) == 30
    buffer = model.replay_buffer
    observations, next_observations, actions, rewards, terminations, truncations = episode_arrays(dataset)
    assert buffer.size() == 30
    np.testing.assert_array_equal(buffer.observations[:30, 0], observations)
    np.testing.assert_array_equal(buffer.next_observations[:30, 0], next_observations)
    # Box actions in [-2, 2] are stored scaled to [-1, 1] (halved), as SB3 stores its own; Discrete ones raw.
    stored = buffer.actions[:30, 0]
    expected = actions / 2.0 if action_type == "box" else actions[:, None]
    np.testing.assert_allclose(stored, expected, atol=1e-6)
    np.testing.assert_array_equal(buffer.rewards[:30, 0], rewards)
    np.testing.assert_array_equal(buffer.dones[:30, 0], terminations | truncations)
    np.testing.assert_array_equal(buffer.timeouts[:30, 0], truncations & ~terminations)
    assert truncations.sum() == 3  # the toy env's episodes end by truncation: stored as timeouts
    model.learn(20)  # and learns on from them
    assert buffer.size() == 50


def test_several_sub_envs_fill_each_row_with_consecutive_transitions():
    dataset = expert_dataset("test/prefill-rows-v0", n_episodes=3)
    model = QTOpt("MlpPolicy", make_vec_env(KnownExpertEnv, n_envs=2), buffer_size=100, policy_kwargs={"net_arch": [8]})
    prefill_replay_buffer(model, dataset)
    observations = episode_arrays(dataset)[0]
    assert model.replay_buffer.pos == 15
    np.testing.assert_array_equal(model.replay_buffer.observations[:15].reshape(30, 4), observations)

    three = QTOpt("MlpPolicy", make_vec_env(KnownExpertEnv, n_envs=4), buffer_size=100, policy_kwargs={"net_arch": [8]})
    with pytest.raises(ValueError, match="30 transitions, not a multiple of the model's 4 sub-envs"):
        prefill_replay_buffer(three, dataset)


def test_refusals_name_the_problem():
    dataset = expert_dataset("test/prefill-refusals-v0", n_episodes=3)
    small = SAC("MlpPolicy", KnownExpertEnv(), buffer_size=20, policy_kwargs={"net_arch": [8]})
    with pytest.raises(ValueError, match=r"needs 30 rows of the replay buffer.*raise buffer_size"):
        prefill_replay_buffer(small, dataset)
    assert small.replay_buffer.size() == 0  # nothing added
    with pytest.raises(ValueError, match="action"):
        prefill_replay_buffer(DQN("MlpPolicy", KnownExpertEnv("discrete"), buffer_size=100), dataset)
    with pytest.raises(ValueError, match="No Minari dataset 'test/none-v0'"):
        prefill_replay_buffer(small, "test/none-v0")
    with pytest.raises(TypeError, match="off-policy model with a replay buffer"):
        prefill_replay_buffer(object(), dataset)  # type: ignore[arg-type]


def test_her_buffers_are_refused():
    from test_replay_buffer_actions import CountingGoalEnv

    model = SAC("MultiInputPolicy", CountingGoalEnv(), replay_buffer_class=HerReplayBuffer, buffer_size=100)
    with pytest.raises(TypeError, match="HerReplayBuffer"):
        prefill_replay_buffer(model, expert_dataset("test/prefill-her-v0", n_episodes=1))
