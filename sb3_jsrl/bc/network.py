"""The behavioural-cloning network, built from SB3's own parts so it has the layout of SB3's actors: a features
extractor (``FlattenExtractor``, ``NatureCNN``, ``CombinedExtractor``) then ``create_mlp``, squashed by tanh for Box
actions exactly like TD3's actor, and plain logits for Discrete actions exactly like DQN's Q-network."""

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first, preprocess_obs
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.vec_env import VecTransposeImage
from torch import nn

ObservationBatch = np.ndarray | dict[str, np.ndarray]


def _is_channel_last_image(space: spaces.Space) -> bool:
    return isinstance(space, spaces.Box) and is_image_space(space) and not is_image_space_channels_first(space)


def network_observation_space(observation_space: spaces.Space) -> spaces.Space:
    """
    :param observation_space: the env's observation space (images channel-last, as envs give them)
    :return: the space the network sees: images channel-first, as SB3's ``VecTransposeImage`` gives them to policies
    """
    if isinstance(observation_space, spaces.Dict):
        return spaces.Dict({key: network_observation_space(subspace) for key, subspace in observation_space.spaces.items()})
    if _is_channel_last_image(observation_space):
        return VecTransposeImage.transpose_space(observation_space)  # type: ignore[arg-type]
    return observation_space


def to_env_layout(observation: ObservationBatch, observation_space: spaces.Space) -> ObservationBatch:
    """
    :param observation: one observation or a batch, images channel-last or channel-first (behind ``VecTransposeImage``)
    :param observation_space: the env's observation space (images channel-last)
    :return: the observation with every image channel-last, as the env gives it
    """
    if isinstance(observation, dict) and isinstance(observation_space, spaces.Dict):
        return {key: to_env_layout(value, observation_space[key]) for key, value in observation.items()}  # type: ignore[misc]
    array = np.asarray(observation)
    if _is_channel_last_image(observation_space):
        height, width, channels = observation_space.shape  # type: ignore[misc]
        if array.shape[-3:] == (channels, height, width) and array.shape[-3:] != (height, width, channels):
            return np.moveaxis(array, -3, -1)
    return array


def default_features_extractor(observation_space: spaces.Space) -> type[BaseFeaturesExtractor]:
    """:return: the extractor SB3 would pick (``MultiInputPolicy``, ``CnnPolicy`` or ``MlpPolicy``) for this space"""
    if isinstance(observation_space, spaces.Dict):
        return CombinedExtractor
    if isinstance(observation_space, spaces.Box) and is_image_space(observation_space):
        return NatureCNN
    return FlattenExtractor


def normalizable_keys(observation_space: spaces.Space) -> list[str]:
    """
    :param observation_space: the env's observation space
    :return: the observations standardised with dataset statistics: vector Box entries (``""`` for a non-Dict space);
        images are scaled by 1/255 and discrete entries one-hot encoded, as SB3 does
    """
    if isinstance(observation_space, spaces.Dict):
        return [key for key, subspace in observation_space.spaces.items() if normalizable_keys(subspace) == [""]]
    if isinstance(observation_space, spaces.Box) and not is_image_space(observation_space):
        return [""]
    return []


class BCNetwork(nn.Module):
    """
    :param observation_space: the env's observation space (images channel-last)
    :param action_space: Box (finite bounds) or Discrete
    :param net_arch: hidden layer sizes of the MLP after the features extractor
    :param features_extractor_class: an SB3 features extractor class (default: the one SB3 picks for the space)
    :param features_extractor_kwargs: its keyword arguments
    :param activation_fn: activation between the MLP's layers
    :param normalized_keys: observation entries to standardise (see :func:`normalizable_keys`); their mean and std are
        buffers of the module, saved with its weights
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        net_arch: list[int],
        features_extractor_class: type[BaseFeaturesExtractor] | None = None,
        features_extractor_kwargs: dict[str, Any] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalized_keys: list[str] | None = None,
    ) -> None:
        super().__init__()
        if isinstance(action_space, spaces.Box):
            if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
                raise ValueError(
                    f"BC needs a Box action space with finite bounds (to scale actions to [-1, 1]), got {action_space}"
                )
            output_dim = int(np.prod(action_space.shape))
        elif isinstance(action_space, spaces.Discrete):
            output_dim = int(action_space.n)
        else:
            raise TypeError(f"BC supports Box and Discrete action spaces, got {action_space}")
        self.observation_space = observation_space
        self.action_space = action_space
        self.network_space = network_observation_space(observation_space)
        extractor_class = features_extractor_class or default_features_extractor(observation_space)
        self.features_extractor = extractor_class(self.network_space, **(features_extractor_kwargs or {}))
        self.action_net = nn.Sequential(
            *create_mlp(
                self.features_extractor.features_dim,
                output_dim,
                list(net_arch),
                activation_fn,
                squash_output=isinstance(action_space, spaces.Box),
            )
        )
        self.normalized_keys = list(normalized_keys or [])
        for index, key in enumerate(self.normalized_keys):
            space = observation_space[key] if isinstance(observation_space, spaces.Dict) else observation_space
            shape = tuple(space.shape or ())
            self.register_buffer(f"obs_mean_{index}", th.zeros(shape))
            self.register_buffer(f"obs_std_{index}", th.ones(shape))

    def normalization(self, key: str) -> tuple[th.Tensor, th.Tensor]:
        """:return: the mean and std used to standardise the observation entry ``key``"""
        index = self.normalized_keys.index(key)
        return getattr(self, f"obs_mean_{index}"), getattr(self, f"obs_std_{index}")

    def set_normalization(self, key: str, mean: np.ndarray, std: np.ndarray) -> None:
        """Set the statistics of the observation entry ``key`` (std values near zero are replaced by 1)."""
        safe_std = np.where(std < 1e-6, 1.0, std)
        index = self.normalized_keys.index(key)
        getattr(self, f"obs_mean_{index}").copy_(th.as_tensor(mean, dtype=th.float32))
        getattr(self, f"obs_std_{index}").copy_(th.as_tensor(safe_std, dtype=th.float32))

    def obs_to_tensor(self, observation: ObservationBatch) -> th.Tensor | dict[str, th.Tensor]:
        """
        :param observation: a batch of observations as the env gives them (images channel-last)
        :return: tensors on the network's device, images channel-first
        """
        device = next(self.parameters()).device

        def convert(value: np.ndarray, space: spaces.Space) -> th.Tensor:
            array = VecTransposeImage.transpose_image(value) if _is_channel_last_image(space) else value
            return th.as_tensor(np.asarray(array), device=device)

        if isinstance(self.observation_space, spaces.Dict):
            if not isinstance(observation, dict):
                raise TypeError(f"Expected a dict observation for {self.observation_space}, got {type(observation).__name__}")
            return {key: convert(observation[key], subspace) for key, subspace in self.observation_space.spaces.items()}
        return convert(observation, self.observation_space)  # type: ignore[arg-type]

    def forward(self, observation: th.Tensor | dict[str, th.Tensor]) -> th.Tensor:
        """
        :param observation: output of :meth:`obs_to_tensor`
        :return: actions scaled to [-1, 1] (Box) or logits (Discrete), one row per observation
        """
        features_input = preprocess_obs(observation, self.network_space, normalize_images=True)
        for key in self.normalized_keys:
            mean, std = self.normalization(key)
            if isinstance(features_input, dict):
                features_input[key] = (features_input[key] - mean) / std
            else:
                features_input = (features_input - mean) / std
        return self.action_net(self.features_extractor(features_input))
