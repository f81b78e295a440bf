"""Kuka expert demonstrations through the shared collection path into Minari and back, images bit-exact."""

import pytest

pytest.importorskip("minari", reason='needs the "data" extra: pip install -e ".[data]"')
pytest.importorskip("pybullet", reason='needs the "kuka" extra: pip install -e ".[kuka]"')

import minari
import numpy as np

from sb3_jsrl.data import collect_dataset, load_dataset
from sb3_jsrl.envs.kuka import KukaInstanceGraspEnv


def test_expert_episodes_round_trip_through_minari(monkeypatch, tmp_path):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    # The instance task's 4-channel images are the case Minari's default JPEG encoding would corrupt or reject.
    dataset = collect_dataset(
        "sb3_jsrl/KukaInstanceGrasp-v0", "expert", 3, "test/kuka-instance-v0", seed=10, progress_bar=False, record_infos=True
    )
    assert str(tmp_path) in str(dataset.storage.data_path)
    loaded = load_dataset("test/kuka-instance-v0")
    assert loaded.total_episodes == 3

    env = KukaInstanceGraspEnv()
    for index, episode in enumerate(loaded.iterate_episodes()):
        observation, _ = env.reset(seed=10 + index)
        expected = [observation]
        for action in episode.actions:
            assert env.action_space.contains(action)
            observation, *_ = env.step(action)
            expected.append(observation)
        assert episode.observations.dtype == np.uint8
        np.testing.assert_array_equal(episode.observations, np.stack(expected))
        assert episode.terminations[-1] or episode.truncations[-1]
        assert episode.infos["is_success"].shape == (len(episode.actions) + 1,)
        assert bool(episode.infos["is_success"][-1]) == (episode.rewards[-1] == 1.0)
    env.close()

    recovered = loaded.recover_environment()
    assert recovered.observation_space == loaded.observation_space
    recovered.close()
    assert "test/kuka-instance-v0" in minari.list_local_datasets()
