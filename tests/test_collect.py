import json
import os

import pytest

pytest.importorskip("minari", reason='needs the "data" extra: pip install -e ".[data]"')

import gymnasium as gym
import minari
import numpy as np
from bc_support import expert_dataset, register_toy_env
from minari.data_collector import EpisodeBuffer
from stable_baselines3 import SAC

from sb3_jsrl.bc import train_bc
from sb3_jsrl.cli import main
from sb3_jsrl.data import collect_dataset, load_dataset
from sb3_jsrl.envs.known_expert import KnownExpertEnv


def test_random_episodes_are_stored_whole_with_their_seeds_and_reproducibly():
    first = collect_dataset(KnownExpertEnv(), "random", 3, "test/random-v0", seed=7, progress_bar=False)
    again = collect_dataset(KnownExpertEnv(), "random", 3, "test/random-v1", seed=7, progress_bar=False)
    assert (first.total_episodes, first.total_steps) == (3, 30)
    for index, (episode, twin) in enumerate(zip(first.iterate_episodes(), again.iterate_episodes(), strict=True)):
        assert episode.observations.shape == (11, 4) and episode.actions.shape == (10, 2)
        assert np.all(np.abs(episode.actions) <= 2.0)
        assert episode.truncations[-1] and not episode.truncations[:-1].any() and not episode.terminations.any()
        np.testing.assert_array_equal(episode.observations, twin.observations)
        np.testing.assert_array_equal(episode.actions, twin.actions)
        assert first.storage.get_episode_metadata([index]).__next__()["seed"] == 7 + index


def test_a_relative_datasets_path_is_written_and_read_from_where_it_points(tmp_path, monkeypatch):
    # experiments/pointmaze.yml's header runs from the repository root with MINARI_DATASETS_PATH=runs/minari.
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", "runs/minari")
    collect_dataset(KnownExpertEnv(), "random", 2, "test/relative-v0", seed=0, progress_bar=False)
    assert (tmp_path / "runs/minari/test/relative-v0/data/main_data.hdf5").is_file()
    assert load_dataset("test/relative-v0").total_episodes == 2
    assert os.listdir(tmp_path / "runs/minari") == ["test"]  # no staging folder left behind


def test_an_exact_number_of_transitions_cuts_the_last_episode_as_truncated():
    dataset = collect_dataset("Pendulum-v1", "random", None, "test/pendulum-v0", seed=0, n_transitions=450, progress_bar=False)
    lengths = [len(episode.rewards) for episode in dataset.iterate_episodes()]
    assert lengths == [200, 200, 50] and dataset.total_steps == 450
    assert dataset[2].truncations[-1]
    # The env's spec (with its kwargs) is in the dataset, so the env can be recovered.
    assert dataset.recover_environment().spec.id == "Pendulum-v1"


def test_the_expert_spec_calls_the_envs_expert_action():
    dataset = expert_dataset("test/expert-v0", n_episodes=2)
    # The toy env rewards -|a - expert(x)|^2: stored expert actions earn exactly 0.
    assert all(np.all(episode.rewards == 0.0) for episode in dataset.iterate_episodes())


def test_uint8_images_are_stored_exactly():
    dataset = collect_dataset(KnownExpertEnv("discrete", "image"), "random", 2, "test/images-v0", seed=3, progress_bar=False)
    assert dataset.storage.metadata["jpeg_encoding"] is False
    env = KnownExpertEnv("discrete", "image")
    for episode in dataset.iterate_episodes():
        observation, _ = env.reset(seed=int(episode.id) + 3)
        replayed = [observation] + [env.step(action)[0] for action in episode.actions]
        assert episode.observations.dtype == np.uint8
        np.testing.assert_array_equal(episode.observations, np.stack(replayed))


def _image_episode(seed: int) -> EpisodeBuffer:
    env = KnownExpertEnv("discrete", "image")
    observations = [env.reset(seed=seed)[0]]
    actions = [0, 1, 2]
    observations += [env.step(action)[0] for action in actions]
    return EpisodeBuffer(
        observations=np.stack(observations),
        actions=np.array(actions),
        rewards=[0.0] * 3,
        terminations=[False] * 3,
        truncations=[False, False, True],
    )


def test_a_dataset_with_jpeg_images_is_refused_by_loading_and_bc():
    env = KnownExpertEnv("discrete", "image")
    with pytest.warns(UserWarning):
        minari.create_dataset_from_buffers(
            "test/lossy-v0", [_image_episode(0)], observation_space=env.observation_space, action_space=env.action_space
        )
    decoded = minari.load_dataset("test/lossy-v0")[0].observations
    assert not np.array_equal(decoded, _image_episode(0).observations)  # the reason for the error: JPEG is lossy
    with pytest.raises(ValueError, match=r"stores observations as JPEG \(lossy"):
        load_dataset("test/lossy-v0")
    with pytest.raises(ValueError, match="JPEG"):
        train_bc("test/lossy-v0")


def test_an_unknown_id_lists_the_local_datasets():
    expert_dataset("test/present-v0", n_episodes=1)
    with pytest.raises(ValueError, match=r"No Minari dataset 'test/absent-v0' under .*Local datasets: test/present-v0"):
        load_dataset("test/absent-v0")


def test_an_empty_dataset_is_refused():
    env = KnownExpertEnv()
    with pytest.warns(UserWarning):
        minari.create_dataset_from_buffers(
            "test/empty-v0", [], observation_space=env.observation_space, action_space=env.action_space
        )
    with pytest.raises(ValueError, match="is empty"):
        load_dataset("test/empty-v0")


def test_an_existing_dataset_is_never_overwritten():
    original = expert_dataset("test/kept-v0", n_episodes=2)
    with pytest.raises(ValueError, match="already exists"):
        collect_dataset(KnownExpertEnv(), "random", 1, "test/kept-v0", progress_bar=False)
    assert minari.load_dataset("test/kept-v0").total_steps == original.total_steps == 20


def test_bad_sizes_and_ids_fail_before_collecting():
    with pytest.raises(ValueError, match="exactly one of n_episodes and n_transitions"):
        collect_dataset(KnownExpertEnv(), "random", 2, "test/x-v0", n_transitions=5)
    with pytest.raises(ValueError, match="positive int"):
        collect_dataset(KnownExpertEnv(), "random", 0, "test/x-v0")
    with pytest.raises(ValueError, match="Malformed dataset ID"):
        collect_dataset(KnownExpertEnv(), "random", 1, "no version")


def test_saved_sb3_models_and_bc_guides_are_policy_specs(tmp_path):
    model = SAC("MlpPolicy", KnownExpertEnv(), policy_kwargs={"net_arch": [8]}, buffer_size=10, seed=0)
    model.save(tmp_path / "sac.zip")
    dataset = collect_dataset(KnownExpertEnv(), f"sac:{tmp_path / 'sac.zip'}", 1, "test/sac-v0", seed=0, progress_bar=False)
    episode = dataset[0]
    np.testing.assert_allclose(episode.actions, model.predict(episode.observations[:-1], deterministic=True)[0], atol=1e-6)

    guide = train_bc(expert_dataset("test/expert-v0", n_episodes=3), net_arch=[8], n_epochs=1)
    guide.save(tmp_path / "guide.pt")
    from_guide = collect_dataset(KnownExpertEnv(), str(tmp_path / "guide.pt"), 1, "test/bc-v0", seed=0, progress_bar=False)
    np.testing.assert_allclose(from_guide[0].actions, guide.predict(from_guide[0].observations[:-1])[0], atol=1e-6)


def test_an_unknown_policy_spec_is_explained():
    with pytest.raises(ValueError, match="Unknown guide 'greedy'"):
        collect_dataset(KnownExpertEnv(), "greedy", 1, "test/x-v0", progress_bar=False)


def test_cli_collect_writes_a_dataset(capsys):
    env_id = register_toy_env()
    status = main(
        ["collect", "--env", env_id, "--policy", "expert", "--episodes", "4", "--dataset-id", "test/cli-v0", "--no-progress"]
    )
    assert status == 0
    assert "wrote test/cli-v0: 4 episodes, 40 transitions" in capsys.readouterr().out
    assert minari.load_dataset("test/cli-v0").total_steps == 40
    metadata = json.load(open(os.path.join(os.environ["MINARI_DATASETS_PATH"], "test/cli-v0/data/metadata.json")))
    assert metadata["algorithm_name"] == "expert"


def test_cli_reports_bad_input_without_a_traceback(capsys):
    status = main(["collect", "--env", "CartPole-v1", "--policy", "random", "--episodes", "1", "--dataset-id", "bad id"])
    assert status == 2
    assert "sb3-jsrl collect: error: Malformed dataset ID" in capsys.readouterr().err


def test_an_env_whose_spec_cannot_be_stored_is_collected_with_a_warning():
    gym.register("test_bc/Callable-v0", entry_point=KnownExpertEnv)
    with pytest.warns(UserWarning, match="will not record the env"):
        dataset = collect_dataset("test_bc/Callable-v0", "expert", 1, "test/callable-v0", progress_bar=False)
    assert dataset.total_steps == 10 and dataset.env_spec is None
