import zipfile

import numpy as np
import pytest
import torch as th
from bc_support import expert_dataset
from stable_baselines3 import DQN, SAC
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.her import HerReplayBuffer

from sb3_jsrl import JSRLCallback
from sb3_jsrl.data.offline import (
    OfflineMixedDictReplayBuffer,
    OfflineMixedReplayBuffer,
    attach_offline_dataset,
    detach_offline_dataset,
)
from sb3_jsrl.envs.known_expert import KnownExpertEnv

# Runs here that end before the callback's first evaluation do so on purpose: they test the roll-in, not the
# curriculum (tests/test_callback_reliability.py checks the warning itself).

# Online transitions get this observation, which no dataset observation (in [-1, 1]) can have.
ONLINE_MARK = 5.0


def fill_online(model, n: int = 50) -> None:
    buffer = model.replay_buffer
    observation_space = model.observation_space
    for _ in range(n):
        if isinstance(buffer, DictReplayBuffer):
            observation = {
                key: np.full((1, *space.shape), ONLINE_MARK, np.float32) for key, space in observation_space.items()
            }
        else:
            observation = np.full((1, *observation_space.shape), ONLINE_MARK, np.float32)
        action = np.array([model.action_space.sample()])
        buffer.add(observation, observation, action, np.zeros(1), np.zeros(1), [{}])


def is_online(observations) -> th.Tensor:
    first = next(iter(observations.values())) if isinstance(observations, dict) else observations
    return (first == ONLINE_MARK).all(dim=1)


@pytest.mark.parametrize("fraction, batch_size", [(0.25, 256), (0.25, 10), (0.5, 7), (0.9, 3)])
def test_every_batch_draws_exactly_the_stated_offline_fraction(fraction, batch_size):
    dataset = expert_dataset("test/offline-v0", n_episodes=5)
    model = SAC("MlpPolicy", KnownExpertEnv(), buffer_size=100, policy_kwargs={"net_arch": [8]}, seed=0)
    fill_online(model)
    attach_offline_dataset(model, dataset, fraction=fraction)
    for _ in range(5):
        samples = model.replay_buffer.sample(batch_size)
        online = is_online(samples.observations)
        n_offline = round(fraction * batch_size)
        assert len(online) == batch_size and int((~online).sum()) == n_offline
        assert not online[batch_size - n_offline :].any()  # offline samples come last


def test_offline_transitions_are_stored_in_the_algorithms_action_convention():
    dataset = expert_dataset("test/offline-v0", n_episodes=3)
    model = SAC("MlpPolicy", KnownExpertEnv(), buffer_size=100, policy_kwargs={"net_arch": [8]})
    offline = attach_offline_dataset(model, dataset)
    assert offline.size() == dataset.total_steps == 30
    episode = dataset[0]
    # SAC stores Box actions scaled to [-1, 1]: the toy env's [-2, 2] actions are halved.
    np.testing.assert_allclose(offline.actions[:10, 0], episode.actions / 2.0, atol=1e-6)
    np.testing.assert_allclose(offline.observations[:10, 0], episode.observations[:-1])
    np.testing.assert_allclose(offline.next_observations[:10, 0], episode.observations[1:])
    # Truncation is a timeout, not a terminal: SB3 then bootstraps through it.
    assert offline.dones[9, 0] == 1.0 and offline.timeouts[9, 0]


def test_discrete_and_dict_datasets_fill_the_matching_buffers():
    discrete = expert_dataset("test/discrete-v0", "discrete", n_episodes=2)
    dqn = DQN("MlpPolicy", KnownExpertEnv("discrete"), buffer_size=100, policy_kwargs={"net_arch": [8]})
    offline = attach_offline_dataset(dqn, discrete)
    np.testing.assert_array_equal(offline.actions[:10, 0, 0], discrete[0].actions)

    dict_data = expert_dataset("test/dict-v0", "box", "dict", n_episodes=2)
    sac = SAC("MultiInputPolicy", KnownExpertEnv("box", "dict"), buffer_size=100, policy_kwargs={"net_arch": [8]})
    fill_online(sac)
    attach_offline_dataset(sac, dict_data, fraction=0.5)
    samples = sac.replay_buffer.sample(8)
    assert int(is_online(samples.observations).sum()) == 4 and set(samples.observations) == {"head", "tail"}


def test_training_works_and_saving_keeps_the_dataset_out_of_the_model_and_the_replay_buffer(tmp_path, monkeypatch):
    dataset = expert_dataset("test/offline-v0", n_episodes=5)
    model = SAC(
        "MlpPolicy", KnownExpertEnv(), buffer_size=200, learning_starts=20, batch_size=16, policy_kwargs={"net_arch": [8]}
    )
    attach_offline_dataset(model, dataset)
    model.learn(60)
    model.save(tmp_path / "model.zip")
    assert b"offline" not in zipfile.ZipFile(tmp_path / "model.zip").read("data")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    # The saved buffer holds the online transitions and the dataset's id, not the dataset: it reads the dataset again.
    with monkeypatch.context() as elsewhere:
        elsewhere.setenv("MINARI_DATASETS_PATH", str(tmp_path / "no-datasets"))
        with pytest.raises(ValueError, match="No Minari dataset 'test/offline-v0'"):
            model.load_replay_buffer(tmp_path / "buffer.pkl")
    model.load_replay_buffer(tmp_path / "buffer.pkl")
    loaded = model.replay_buffer
    assert isinstance(loaded, OfflineMixedReplayBuffer) and loaded.size() == 60
    assert loaded.offline_buffer.size() == dataset.total_steps
    model.learn(20, reset_num_timesteps=False)
    detach_offline_dataset(model)
    assert type(model.replay_buffer) is ReplayBuffer and model.replay_buffer.size() == 80
    np.testing.assert_array_equal(model.replay_buffer.observations[:60], loaded.observations[:60])


@pytest.mark.parametrize("env_kind", ["vector", "dict"])
def test_the_buffer_classes_are_built_by_sb3_from_replay_buffer_class(env_kind):
    expert_dataset(f"test/{env_kind}-v0", "box", env_kind, n_episodes=3)
    buffer_class = OfflineMixedDictReplayBuffer if env_kind == "dict" else OfflineMixedReplayBuffer
    model = SAC(
        "MultiInputPolicy" if env_kind == "dict" else "MlpPolicy",
        KnownExpertEnv("box", env_kind),
        buffer_size=100,
        learning_starts=10,
        batch_size=8,
        policy_kwargs={"net_arch": [8]},
        replay_buffer_class=buffer_class,
        replay_buffer_kwargs={"offline_dataset": "test/" + env_kind + "-v0", "offline_fraction": 0.5},
    )
    assert type(model.replay_buffer) is buffer_class and model.replay_buffer.offline_buffer.size() == 30
    fill_online(model)
    assert int(is_online(model.replay_buffer.sample(8).observations).sum()) == 4
    model.learn(30)


def test_bad_fractions_buffers_and_spaces_are_refused():
    dataset = expert_dataset("test/offline-v0", n_episodes=1)
    model = SAC("MlpPolicy", KnownExpertEnv(), buffer_size=100, policy_kwargs={"net_arch": [8]})
    for fraction in (0.0, 1.0):
        with pytest.raises(ValueError, match=r"offline_fraction must be in \(0, 1\)"):
            attach_offline_dataset(model, dataset, fraction=fraction)
    dqn = DQN("MlpPolicy", KnownExpertEnv("discrete"), buffer_size=100, policy_kwargs={"net_arch": [8]})
    with pytest.raises(ValueError, match=r"has action_space Box.* but the DQN model has Discrete"):
        attach_offline_dataset(dqn, dataset)
    with pytest.raises(ValueError, match="Local datasets: test/offline-v0"):
        attach_offline_dataset(model, "test/missing-v0")


def test_her_buffers_are_refused():
    from stable_baselines3.common.envs import BitFlippingEnv

    env = BitFlippingEnv(n_bits=4, continuous=True)
    model = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer, buffer_size=100, learning_starts=10)
    with pytest.raises(TypeError, match="HerReplayBuffer"):
        attach_offline_dataset(model, "test/any-v0")


def test_jsrl_callback_attaches_the_offline_dataset_again_when_training_resumes(tmp_path):
    dataset = expert_dataset("test/offline-resume-v0", n_episodes=5)
    env = KnownExpertEnv()
    model = SAC("MlpPolicy", env, buffer_size=200, learning_starts=20, batch_size=16, policy_kwargs={"net_arch": [8]})
    guide = lambda obs: np.zeros((len(obs), 2), dtype=np.float32)  # noqa: E731
    callback_kwargs = {"eval_env": KnownExpertEnv(), "horizons": [2, 0], "offline_dataset": dataset}
    model.learn(40, callback=JSRLCallback(guide, **callback_kwargs))
    assert isinstance(model.replay_buffer, OfflineMixedReplayBuffer)
    model.save(tmp_path / "model.zip")
    loaded = SAC.load(tmp_path / "model.zip", env=KnownExpertEnv())
    assert type(loaded.replay_buffer) is ReplayBuffer
    loaded.learn(40, callback=JSRLCallback(guide, **callback_kwargs), reset_num_timesteps=False)
    assert isinstance(loaded.replay_buffer, OfflineMixedReplayBuffer)
