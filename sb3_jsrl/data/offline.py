"""Offline data in a second replay buffer (paper, appendix: 25% of every batch offline, 75% online).

``attach_offline_dataset`` swaps the model's replay buffer to a subclass whose ``sample`` draws a fixed share of the
batch from the dataset. The buffer pickles as the plain SB3 class without the dataset, so ``model.save`` (which never
saves the buffer) and ``save_replay_buffer`` / ``load_replay_buffer`` keep working and write only online data: attach
the dataset again after loading a buffer."""

import copyreg
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from minari import MinariDataset
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecNormalize, VecTransposeImage

from sb3_jsrl.data.datasets import check_spaces, load_dataset

_OFFLINE_ATTRIBUTES = ("offline_buffer", "offline_fraction")


def _concatenate(first: Any, second: Any) -> Any:
    if isinstance(first, dict):
        return {key: th.cat([first[key], second[key]]) for key in first}
    return th.cat([first, second])


class _OfflineSampling(ReplayBuffer):
    """Mixed into SB3's replay buffers: ``round(offline_fraction * batch_size)`` samples come from ``offline_buffer``."""

    offline_buffer: ReplayBuffer
    offline_fraction: float
    plain_class: type[ReplayBuffer]

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> Any:
        n_offline = round(self.offline_fraction * batch_size)
        online = super().sample(batch_size - n_offline, env=env)
        offline = self.offline_buffer.sample(n_offline, env=env)
        return type(online)(
            observations=_concatenate(online.observations, offline.observations),
            actions=th.cat([online.actions, offline.actions]),
            next_observations=_concatenate(online.next_observations, offline.next_observations),
            dones=th.cat([online.dones, offline.dones]),
            rewards=th.cat([online.rewards, offline.rewards]),
        )

    def __reduce_ex__(self, protocol: Any) -> Any:
        # Pickle as the plain SB3 buffer, without the dataset: a saved buffer holds what the agent collected.
        state = {key: value for key, value in self.__dict__.items() if key not in _OFFLINE_ATTRIBUTES}
        # copyreg's reconstructor (what pickle protocols 0-1 use) names only the stdlib and SB3: loading needs no sb3_jsrl.
        return copyreg._reconstructor, (self.plain_class, object, None), state  # type: ignore[attr-defined]


class OfflineMixedReplayBuffer(_OfflineSampling):
    """A ``ReplayBuffer`` whose batches mix in offline transitions (made by :func:`attach_offline_dataset`)."""

    plain_class = ReplayBuffer


class OfflineMixedDictReplayBuffer(_OfflineSampling, DictReplayBuffer):
    """A ``DictReplayBuffer`` whose batches mix in offline transitions (made by :func:`attach_offline_dataset`)."""

    plain_class = DictReplayBuffer


_MIXED_CLASSES: dict[type[ReplayBuffer], type[ReplayBuffer]] = {
    ReplayBuffer: OfflineMixedReplayBuffer,
    DictReplayBuffer: OfflineMixedDictReplayBuffer,
}


def _as_model_observations(values: Any, data_space: spaces.Space, model_space: spaces.Space) -> Any:
    """Dataset observations in the model's layout (SB3 transposes channel-last images to channel-first)."""
    if isinstance(data_space, spaces.Dict):
        return {
            key: _as_model_observations(values[key], subspace, model_space[key])  # type: ignore[index]
            for key, subspace in data_space.spaces.items()
        }
    array = np.asarray(values)
    if data_space.shape != model_space.shape:
        return VecTransposeImage.transpose_image(array)
    return array


def offline_buffer_from_dataset(model: OffPolicyAlgorithm, dataset: MinariDataset) -> ReplayBuffer:
    """
    :param model: the learner (its spaces, device and action scaling are used)
    :param dataset: a checked Minari dataset with the model's spaces
    :return: a full replay buffer of every transition of the dataset, actions in the algorithm's convention (Box
        actions scaled to [-1, 1] as SB3 stores them); truncations are stored as timeouts, not terminals
    """
    observation_space, action_space = model.observation_space, model.action_space
    buffer_class = DictReplayBuffer if isinstance(observation_space, spaces.Dict) else ReplayBuffer
    buffer = buffer_class(
        int(dataset.total_steps),
        observation_space,  # type: ignore[arg-type]
        action_space,
        device=model.device,
        n_envs=1,
        handle_timeout_termination=True,
    )

    def add_batch_dim(value: Any) -> Any:
        return {key: item[None] for key, item in value.items()} if isinstance(value, dict) else value[None]

    def take(value: Any, index: int) -> Any:
        return {key: item[index] for key, item in value.items()} if isinstance(value, dict) else value[index]

    for episode in dataset.iterate_episodes():
        observations = _as_model_observations(episode.observations, dataset.observation_space, observation_space)
        actions = np.asarray(episode.actions)
        if isinstance(action_space, spaces.Box):
            actions = model.policy.scale_action(actions.reshape((-1, *action_space.shape)))
        for step in range(len(actions)):
            terminated, truncated = bool(episode.terminations[step]), bool(episode.truncations[step])
            buffer.add(
                add_batch_dim(take(observations, step)),
                add_batch_dim(take(observations, step + 1)),
                np.asarray(actions[step])[None],
                np.array([episode.rewards[step]], dtype=np.float32),
                np.array([terminated or truncated]),
                [{"TimeLimit.truncated": truncated and not terminated}],
            )
    return buffer


def attach_offline_dataset(model: OffPolicyAlgorithm, dataset: str | MinariDataset, fraction: float = 0.25) -> ReplayBuffer:
    """
    Keep a Minari dataset in a second replay buffer and make every ``model.replay_buffer.sample(batch_size)`` draw
    ``round(fraction * batch_size)`` transitions from it and the rest from the online buffer (offline samples last).

    :param model: an off-policy learner with a ``ReplayBuffer`` or ``DictReplayBuffer`` (not HER or n-step)
    :param dataset: a local Minari dataset id or a ``MinariDataset`` with the model's spaces
    :param fraction: share of every batch drawn from the dataset, in (0, 1) (paper: 0.25)
    :return: the offline buffer
    :raises ValueError: for a fraction outside (0, 1), or an unknown, empty, lossy or mismatched dataset
    :raises TypeError: for another kind of replay buffer
    """
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"The offline fraction must be in (0, 1), got {fraction}")
    online = model.replay_buffer
    plain_class = getattr(online, "plain_class", type(online))
    if plain_class not in _MIXED_CLASSES:
        raise TypeError(
            f"Offline data mixes into SB3's ReplayBuffer and DictReplayBuffer, got {type(online).__name__} "
            "(HER and n-step buffers relabel or chain transitions, which offline episodes cannot join)"
        )
    data = load_dataset(dataset)
    check_spaces(data, model.observation_space, model.action_space, target=f"the {type(model).__name__} model")
    offline = offline_buffer_from_dataset(model, data)
    online.__class__ = _MIXED_CLASSES[plain_class]
    online.offline_buffer = offline  # type: ignore[union-attr]
    online.offline_fraction = fraction  # type: ignore[union-attr]
    return offline


def detach_offline_dataset(model: OffPolicyAlgorithm) -> None:
    """Make the model's replay buffer a plain SB3 buffer again (sampling only online data); no-op if none attached."""
    buffer = model.replay_buffer
    if isinstance(buffer, _OfflineSampling):
        buffer.__class__ = buffer.plain_class  # type: ignore[assignment]
        for name in _OFFLINE_ATTRIBUTES:
            delattr(buffer, name)
