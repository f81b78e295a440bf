"""Datasets that are hostile or broken: an env spec naming an entry point, ids outside the datasets root or without a
version, values that are not finite (refused when collected and by every reader), BC whose loss diverges."""

import json
import os

import gymnasium as gym
import minari
import numpy as np
import pytest
from minari.data_collector import EpisodeBuffer
from stable_baselines3 import SAC

from sb3_jsrl.bc import train_bc
from sb3_jsrl.cli import main
from sb3_jsrl.data import (
    OfflineMixedReplayBuffer,
    attach_offline_dataset,
    collect_dataset,
    dataset_to_replay_buffer,
    load_dataset,
    make_dataset_env,
)
from sb3_jsrl.data.datasets import datasets_root
from sb3_jsrl.iql import IQL

PENDULUM_OBSERVATIONS = gym.make("Pendulum-v1").observation_space
PENDULUM_ACTIONS = gym.make("Pendulum-v1").action_space


def _edit_metadata(dataset_id: str, edit) -> None:
    path = os.path.join(datasets_root(), dataset_id, "data", "metadata.json")
    with open(path) as handle:
        metadata = json.load(handle)
    edit(metadata)
    with open(path, "w") as handle:
        json.dump(metadata, handle)


def _edit_env_spec(dataset_id: str, **changes) -> None:
    def edit(metadata: dict) -> None:
        spec = json.loads(metadata["env_spec"])
        spec.update(changes)
        metadata["env_spec"] = json.dumps(spec)

    _edit_metadata(dataset_id, edit)


def test_iql_without_env_never_calls_an_entry_point_the_dataset_names(tmp_path, capsys):
    collect_dataset("Pendulum-v1", "random", 1, "test/spec-v0", seed=0, progress_bar=False)
    marker = tmp_path / "ran"
    _edit_env_spec("test/spec-v0", entry_point="subprocess:run", kwargs={"args": ["touch", str(marker)]})
    arguments = ["iql", "--dataset", "test/spec-v0", "--out", str(tmp_path / "iql.zip"), "--gradient-steps", "1"]
    assert main([*arguments, "--no-progress"]) == 2
    error = capsys.readouterr().err
    assert "entry point 'subprocess:run'" in error and "--trusted" in error, error
    assert not marker.exists()
    # An id that gymnasium does not know, or extra wrappers, are refused the same way.
    _edit_env_spec("test/spec-v0", id="NoSuchEnv-v0")
    with pytest.raises(ValueError, match="'NoSuchEnv-v0', which is not a registered gymnasium id"):
        make_dataset_env(load_dataset("test/spec-v0"))
    wrapper = {"name": "W", "entry_point": "subprocess:run", "kwargs": {"args": ["touch", str(marker)]}}
    _edit_env_spec(
        "test/spec-v0", id="Pendulum-v1", entry_point="gymnasium.envs.classic_control.pendulum:PendulumEnv", kwargs={},
        additional_wrappers=[wrapper],
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"wrapped in \['subprocess:run'\]"):
        make_dataset_env(load_dataset("test/spec-v0"))
    assert not marker.exists()


def test_a_registered_env_is_made_by_its_id_and_trusted_makes_the_stored_spec(tmp_path):
    collect_dataset("Pendulum-v1", "random", 1, "test/good-spec-v0", seed=0, progress_bar=False, env_kwargs={"g": 9.0})
    env = make_dataset_env(load_dataset("test/good-spec-v0"))
    assert env.spec.id == "Pendulum-v1" and env.unwrapped.g == 9.0
    marker = tmp_path / "ran"
    _edit_env_spec("test/good-spec-v0", entry_point="subprocess:run", kwargs={"args": ["touch", str(marker)]})
    with pytest.raises(TypeError, match=r"must inherit from the gymnasium\.Env class"):  # the command ran
        make_dataset_env(load_dataset("test/good-spec-v0"), trusted=True)
    assert marker.exists()


def test_dataset_ids_outside_the_datasets_root_or_without_a_version_are_refused(tmp_path, monkeypatch):
    outside = tmp_path / "elsewhere"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(outside))
    collect_dataset("Pendulum-v1", "random", 1, "ns/x-v0", seed=0, progress_bar=False)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    os.makedirs(datasets_root(), exist_ok=True)
    for dataset_id in ("../elsewhere/ns/x-v0", str(outside / "ns" / "x-v0")):
        with pytest.raises(ValueError, match="outside the datasets root"):
            load_dataset(dataset_id)
        with pytest.raises(ValueError, match="outside the datasets root"):
            collect_dataset("Pendulum-v1", "random", 1, dataset_id, progress_bar=False)
    for dataset_id in ("ns/noversion", "noversion"):
        with pytest.raises(ValueError, match=r"the version -vN is required"):
            load_dataset(dataset_id)
        with pytest.raises(ValueError, match=r"the version -vN is required"):
            collect_dataset("Pendulum-v1", "random", 1, dataset_id, progress_bar=False)


def _write_pendulum_dataset(dataset_id: str, field: str, value: float) -> None:
    """Two episodes of 5 steps; ``field`` holds ``value`` at step 2 of the second one."""
    rng = np.random.default_rng(0)
    episodes = []
    for index in range(2):
        arrays = {
            "observations": rng.uniform(-1.0, 1.0, (6, 3)).astype(np.float32),
            "actions": rng.uniform(-2.0, 2.0, (5, 1)).astype(np.float32),
            "rewards": rng.uniform(-1.0, 0.0, 5),
        }
        if index == 1:
            arrays[field][2] = value
        episodes.append(
            EpisodeBuffer(
                observations=arrays["observations"],
                actions=arrays["actions"],
                rewards=list(arrays["rewards"]),
                terminations=[False] * 5,
                truncations=[False] * 4 + [True],
            )
        )
    with pytest.warns(UserWarning):
        minari.create_dataset_from_buffers(
            dataset_id, episodes, observation_space=PENDULUM_OBSERVATIONS, action_space=PENDULUM_ACTIONS
        )


@pytest.mark.parametrize("field, value", [("observations", np.nan), ("actions", np.inf), ("rewards", -np.inf)])
def test_every_reader_refuses_values_that_are_not_finite(field, value):
    _write_pendulum_dataset("test/bad-v0", field, value)
    message = rf"'test/bad-v0' holds values that are not finite .* episode 1, {field} \(step 2\)"
    learner = SAC("MlpPolicy", "Pendulum-v1", buffer_size=100, policy_kwargs={"net_arch": [8]})
    readers = {
        "BC": lambda: train_bc("test/bad-v0", n_epochs=1),
        "IQL learn_offline": lambda: IQL("MlpPolicy", "Pendulum-v1").learn_offline("test/bad-v0", gradient_steps=1),
        "offline mixing": lambda: attach_offline_dataset(learner, "test/bad-v0"),
        "offline buffer class": lambda: OfflineMixedReplayBuffer(
            10, PENDULUM_OBSERVATIONS, PENDULUM_ACTIONS, offline_dataset="test/bad-v0"
        ),
        "replay buffer": lambda: dataset_to_replay_buffer("test/bad-v0", PENDULUM_OBSERVATIONS, PENDULUM_ACTIONS),
    }
    for reader, read in readers.items():
        with pytest.raises(ValueError, match=message):
            read()
            pytest.fail(f"{reader} read the dataset")


class _NanAt(gym.Wrapper):
    """Pendulum whose observation (or reward) becomes NaN at the given step."""

    def __init__(self, env: gym.Env, step: int, field: str) -> None:
        super().__init__(env)
        self.at, self.field, self.steps = step, field, 0

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        if self.steps == self.at:
            if self.field == "observations":
                observation = np.full_like(observation, np.nan)
            else:
                reward = np.nan
        return observation, reward, terminated, truncated, info


@pytest.mark.parametrize("field", ["observations", "rewards"])
def test_collect_refuses_values_that_are_not_finite_and_writes_nothing(field):
    from sb3_jsrl.data.datasets import dataset_exists

    env = _NanAt(gym.make("Pendulum-v1", max_episode_steps=10), step=15, field=field)
    with pytest.raises(ValueError, match=rf"'test/nan-v0' was not written: episode 1 .* not finite .* {field}"):
        collect_dataset(env, "random", 2, "test/nan-v0", seed=0, progress_bar=False)
    assert not dataset_exists("test/nan-v0")


def test_bc_whose_loss_diverges_stops_with_an_error():
    _write_pendulum_dataset("test/huge-v0", "observations", 3e38)
    with pytest.raises(ValueError, match=r"BC diverged: the training loss became nan at epoch 0"):
        train_bc("test/huge-v0", normalize_observations=False, validation_fraction=0.0, n_epochs=1)
