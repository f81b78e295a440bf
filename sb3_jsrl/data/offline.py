"""Offline data mixed into every training batch (paper, appendix: 25% of each batch offline, 75% online), as replay
buffer classes that SB3 builds itself through ``replay_buffer_class`` / ``replay_buffer_kwargs``."""

from collections.abc import Iterator
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from minari import MinariDataset
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecNormalize, VecTransposeImage

from sb3_jsrl.common.observations import map_observation
from sb3_jsrl.common.validation import check_fraction
from sb3_jsrl.data.datasets import check_spaces, iterate_finite_episodes, load_dataset


def _as_buffer_observations(values: Any, data_space: spaces.Space, buffer_space: spaces.Space) -> Any:
    """Dataset observations in the buffer's layout (SB3 transposes channel-last images to channel-first)."""
    if isinstance(data_space, spaces.Dict):
        return {
            key: _as_buffer_observations(values[key], subspace, buffer_space[key])  # type: ignore[index]
            for key, subspace in data_space.spaces.items()
        }
    array = np.asarray(values)
    return VecTransposeImage.transpose_image(array) if data_space.shape != buffer_space.shape else array


def scale_actions(actions: np.ndarray, action_space: spaces.Space) -> np.ndarray:
    """
    :param actions: actions as the env takes them
    :param action_space: the env's action space
    :return: the actions as SB3's off-policy algorithms store them: Box actions scaled to [-1, 1] by the space's
        bounds (``BasePolicy.scale_action``), others unchanged
    """
    if isinstance(action_space, spaces.Box):
        low, high = action_space.low, action_space.high
        return 2.0 * ((actions.reshape((-1, *action_space.shape)) - low) / (high - low)) - 1.0
    return actions


def _transition_observation(observations: Any, index: int) -> Any:
    return map_observation(lambda value: value[index][None], observations)


def dataset_to_replay_buffer(
    dataset: str | MinariDataset,
    observation_space: spaces.Space,
    action_space: spaces.Space,
    device: th.device | str = "auto",
) -> ReplayBuffer:
    """
    :param dataset: a local Minari dataset id or a ``MinariDataset``
    :param observation_space: the learner's observation space (channel-first images are filled from channel-last data)
    :param action_space: the learner's action space
    :param device: torch device of the samples
    :return: a full replay buffer holding every transition of the dataset, actions as SB3 stores them
        (:func:`scale_actions`); truncations are stored as timeouts, not terminals
    :raises ValueError: for an unknown, empty, lossy or mismatched dataset, or one holding values that are not finite
    """
    data = load_dataset(dataset)
    check_spaces(data, observation_space, action_space, target="the learner")
    buffer_class = DictReplayBuffer if isinstance(observation_space, spaces.Dict) else ReplayBuffer
    buffer = buffer_class(
        int(data.total_steps),
        observation_space,  # type: ignore[arg-type]
        action_space,
        device=device,
        n_envs=1,
        handle_timeout_termination=True,
    )
    for transition in dataset_transitions(data, observation_space, action_space):
        buffer.add(*transition)
    return buffer


def dataset_transitions(
    data: MinariDataset, observation_space: spaces.Space, action_space: spaces.Space
) -> Iterator[tuple[Any, Any, np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]]:
    """
    :param data: a loaded and checked Minari dataset (:func:`~sb3_jsrl.data.load_dataset`, :func:`~sb3_jsrl.data.check_spaces`)
    :param observation_space: the learner's observation space
    :param action_space: the learner's action space
    :return: the dataset's transitions in order, each as the arguments of ``ReplayBuffer.add`` for one env
        (observation, next observation, action as SB3 stores it, reward, done, infos with ``TimeLimit.truncated``)
    """
    for episode in iterate_finite_episodes(data):
        observations = _as_buffer_observations(episode.observations, data.observation_space, observation_space)
        actions = scale_actions(np.asarray(episode.actions), action_space)
        for step in range(len(actions)):
            terminated, truncated = bool(episode.terminations[step]), bool(episode.truncations[step])
            yield (
                _transition_observation(observations, step),
                _transition_observation(observations, step + 1),
                np.asarray(actions[step])[None],
                np.array([episode.rewards[step]], dtype=np.float32),
                np.array([terminated or truncated]),
                [{"TimeLimit.truncated": truncated and not terminated}],
            )


def _concatenate(first: Any, second: Any) -> Any:
    if isinstance(first, dict):
        return {key: th.cat([first[key], second[key]]) for key in first}
    return th.cat([first, second])


class OfflineMixing:
    """
    The part shared by :class:`OfflineMixedReplayBuffer` and :class:`OfflineMixedDictReplayBuffer`: a second, full
    buffer holding a Minari dataset, from which ``round(offline_fraction * batch_size)`` samples of every batch
    come (offline samples last). A pickled buffer (``save_replay_buffer``) holds only the online transitions and the
    dataset's id; loading it reads the dataset again.

    :param args: the arguments of the SB3 buffer
    :param offline_dataset: a local Minari dataset id or a ``MinariDataset`` with the learner's spaces
    :param offline_fraction: share of every batch drawn from the dataset, in (0, 1) (paper: 0.25)
    :param kwargs: the keyword arguments of the SB3 buffer
    """

    observation_space: Any
    action_space: Any
    device: Any

    def __init__(self, *args: Any, offline_dataset: str | MinariDataset, offline_fraction: float = 0.25, **kwargs: Any):
        fraction = check_fraction(offline_fraction, "offline_fraction")
        super().__init__(*args, **kwargs)
        data = load_dataset(offline_dataset)
        self.offline_fraction = fraction
        self.offline_dataset_id: str = data.id
        self.offline_buffer = dataset_to_replay_buffer(data, self.observation_space, self.action_space, self.device)

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> Any:
        """
        :param batch_size: number of transitions, online and offline together
        :param env: SB3's ``VecNormalize`` to normalise the samples with, if any
        :return: the online samples followed by the offline ones
        """
        n_offline = round(self.offline_fraction * batch_size)
        online = super().sample(batch_size - n_offline, env=env)  # type: ignore[misc]
        offline = self.offline_buffer.sample(n_offline, env=env)
        return type(online)(
            observations=_concatenate(online.observations, offline.observations),
            actions=th.cat([online.actions, offline.actions]),
            next_observations=_concatenate(online.next_observations, offline.next_observations),
            dones=th.cat([online.dones, offline.dones]),
            rewards=th.cat([online.rewards, offline.rewards]),
        )

    def __getstate__(self) -> dict[str, Any]:
        return {key: value for key, value in self.__dict__.items() if key != "offline_buffer"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.offline_buffer = dataset_to_replay_buffer(
            state["offline_dataset_id"], self.observation_space, self.action_space, self.device
        )


class OfflineMixedReplayBuffer(OfflineMixing, ReplayBuffer):
    """
    SB3's ``ReplayBuffer`` with offline data mixed into every batch (see :class:`OfflineMixing`), e.g.
    ``SAC(..., replay_buffer_class=OfflineMixedReplayBuffer, replay_buffer_kwargs={"offline_dataset": "ns/data-v0"})``.
    """


class OfflineMixedDictReplayBuffer(OfflineMixing, DictReplayBuffer):
    """SB3's ``DictReplayBuffer`` with offline data mixed into every batch (see :class:`OfflineMixing`)."""


_MIXED_CLASSES: dict[type[ReplayBuffer], type[ReplayBuffer]] = {
    ReplayBuffer: OfflineMixedReplayBuffer,
    DictReplayBuffer: OfflineMixedDictReplayBuffer,
}
_PLAIN_CLASSES = {mixed: plain for plain, mixed in _MIXED_CLASSES.items()}


def _copy_transitions(source: ReplayBuffer, target: ReplayBuffer) -> None:
    for name, value in vars(source).items():
        if isinstance(value, np.ndarray):
            getattr(target, name)[...] = value
        elif isinstance(value, dict) and all(isinstance(item, np.ndarray) for item in value.values()):
            for key, item in value.items():
                getattr(target, name)[key][...] = item
    target.pos, target.full = source.pos, source.full


def _rebuilt(buffer: ReplayBuffer, buffer_class: type[ReplayBuffer], **kwargs: Any) -> ReplayBuffer:
    """A buffer of another class with the same size, spaces and online transitions."""
    rebuilt = buffer_class(
        buffer.buffer_size,
        buffer.observation_space,
        buffer.action_space,
        device=buffer.device,
        n_envs=buffer.n_envs,
        optimize_memory_usage=buffer.optimize_memory_usage,
        handle_timeout_termination=buffer.handle_timeout_termination,
        **kwargs,
    )
    if buffer.size() > 0:
        _copy_transitions(buffer, rebuilt)
    return rebuilt


def attach_offline_dataset(model: OffPolicyAlgorithm, dataset: str | MinariDataset, fraction: float = 0.25) -> ReplayBuffer:
    """
    Give a model whose replay buffer is SB3's ``ReplayBuffer`` or ``DictReplayBuffer`` the matching offline-mixed
    buffer, with the online transitions it holds; the same as building the model with ``replay_buffer_class``.

    :param model: an off-policy learner
    :param dataset: a local Minari dataset id or a ``MinariDataset`` with the model's spaces
    :param fraction: share of every batch drawn from the dataset, in (0, 1) (paper: 0.25)
    :return: the offline buffer
    :raises ValueError: for a fraction outside (0, 1), or an unknown, empty, lossy or mismatched dataset
    :raises TypeError: for another kind of replay buffer (HER, n-step, or one already mixing offline data)
    """
    buffer = model.replay_buffer
    if type(buffer) not in _MIXED_CLASSES:
        raise TypeError(
            f"Offline data mixes into SB3's ReplayBuffer and DictReplayBuffer, got {type(buffer).__name__} "
            "(HER and n-step buffers relabel or chain transitions, which offline episodes cannot join; a buffer that "
            "mixes offline data already is not mixed again)"
        )
    assert buffer is not None
    data = load_dataset(dataset)
    check_spaces(data, model.observation_space, model.action_space, target=f"the {type(model).__name__} model")
    mixed = _rebuilt(buffer, _MIXED_CLASSES[type(buffer)], offline_dataset=data, offline_fraction=fraction)
    model.replay_buffer = mixed
    return mixed.offline_buffer  # type: ignore[attr-defined]


def detach_offline_dataset(model: OffPolicyAlgorithm) -> None:
    """Give the model a plain SB3 buffer with the same online transitions again; no-op if no dataset is attached."""
    buffer = model.replay_buffer
    if type(buffer) in _PLAIN_CLASSES:
        assert buffer is not None
        model.replay_buffer = _rebuilt(buffer, _PLAIN_CLASSES[type(buffer)])
