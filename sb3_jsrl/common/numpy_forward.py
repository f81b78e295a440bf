"""The guide's forward pass in numpy: a copy of a small SB3 MLP policy's weights, evaluated without torch's per-call
overhead, which dominates the cost of a guide step for the networks SB3 builds by default (docs/benchmarks.md)."""

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.distributions import (
    CategoricalDistribution,
    DiagGaussianDistribution,
    MultiCategoricalDistribution,
)
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import FlattenExtractor, MlpExtractor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs
from stable_baselines3.dqn.policies import DQNPolicy
from stable_baselines3.sac.policies import Actor as SACActor
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import Actor as TD3Actor
from stable_baselines3.td3.policies import TD3Policy
from torch import nn

from sb3_jsrl.common.sb3_compat import has_own_predict, parameter_versions

Layer = Callable[[np.ndarray], np.ndarray]

# In place: the input of an activation is always a fresh array made by the linear layer before it. A float32 zero,
# as a Python float costs a conversion on every call.
_ZERO = np.float32(0.0)
_ACTIVATIONS: dict[type[nn.Module], Layer] = {
    nn.ReLU: lambda x: np.maximum(x, _ZERO, out=x),
    nn.Tanh: lambda x: np.tanh(x, out=x),
}


def _flat_modules(networks: Sequence[nn.Module]) -> list[nn.Module] | None:
    """:return: the layers of these networks in order, or ``None`` if one is not a linear layer or a known activation"""
    layers: list[nn.Module] = []
    for network in networks:
        for module in network if isinstance(network, nn.Sequential) else [network]:
            if isinstance(module, nn.Sequential):
                nested = _flat_modules([module])
                if nested is None:
                    return None
                layers.extend(nested)
            elif type(module) is nn.Linear or type(module) in _ACTIVATIONS:
                layers.append(module)
            elif type(module) is not nn.Identity:
                return None
    return layers


def env_actions(policy: Any, actions: np.ndarray) -> np.ndarray:
    """
    :param policy: an SB3 policy
    :param actions: its deterministic actions for a batch, as its network computes them
    :return: one action per observation, Box actions in the env's range when the policy squashes them into [-1, 1]
    """
    actions = actions.reshape((-1, *policy.action_space.shape))
    if isinstance(policy.action_space, spaces.Box) and policy.squash_output:
        return policy.unscale_action(actions)
    return actions


def _argmax(values: np.ndarray) -> np.ndarray:
    return values.argmax(axis=1)


def _networks_and_head(policy: Any) -> tuple[list[nn.Module], nn.Module, Layer] | None:
    """
    :return: the networks that map the flattened observation to the action's parameters, the features extractor in
        front of them, and the head that turns those parameters into the deterministic action; ``None`` for a policy
        whose deterministic action is computed differently
    """
    if isinstance(policy, DQNPolicy) and not has_own_predict(policy, DQNPolicy):
        q_net = policy.q_net
        return [q_net.q_net], q_net.features_extractor, _argmax
    if isinstance(policy, SACPolicy) and type(policy.actor).forward is SACActor.forward and not policy.actor.use_sde:
        return [policy.actor.latent_pi, policy.actor.mu], policy.actor.features_extractor, lambda x: np.tanh(x, out=x)
    if isinstance(policy, TD3Policy) and type(policy.actor).forward is TD3Actor.forward:
        return [policy.actor.mu], policy.actor.features_extractor, lambda x: x
    if (
        isinstance(policy, ActorCriticPolicy)
        and not has_own_predict(policy, ActorCriticPolicy)
        and type(policy).get_distribution is ActorCriticPolicy.get_distribution
        and type(policy.mlp_extractor).forward_actor is MlpExtractor.forward_actor
    ):
        networks = [policy.mlp_extractor.policy_net, policy.action_net]
        distribution = policy.action_dist
        if type(distribution) is CategoricalDistribution:
            return networks, policy.pi_features_extractor, _argmax
        if type(distribution) is DiagGaussianDistribution:
            return networks, policy.pi_features_extractor, lambda x: x
        if type(distribution) is MultiCategoricalDistribution:
            splits = np.cumsum(distribution.action_dims)[:-1]
            return (
                networks,
                policy.pi_features_extractor,
                lambda x: np.stack([part.argmax(axis=1) for part in np.split(x, splits, axis=1)], axis=1),
            )
    return None


class NumpyMlpForward:
    """
    The deterministic action of an SB3 MLP policy (DQN, SAC, TD3, PPO or A2C with SB3's ``FlattenExtractor`` on a
    Box observation space that is not an image, ReLU or Tanh activations) computed in numpy from a copy of its weights.
    The copy is refreshed whenever a weight changes in place (torch counts each tensor's in-place updates), so a guide
    that is trained or loaded into later is followed exactly.

    :param policy: the SB3 policy
    :param layers: its layers from the flattened observation to the action's parameters
    :param head: maps those parameters to actions (argmax for discrete actions, tanh for SAC)
    """

    def __init__(self, policy: Any, layers: list[nn.Module], head: Layer) -> None:
        self.policy = policy
        self._modules = layers
        self._parameters = [parameter for module in layers for parameter in module.parameters()]
        self._head = head
        self._flat_size = int(np.prod(policy.observation_space.shape))
        self._versions: list[int] = []
        self._layers: list[Layer] = []

    @classmethod
    def of(cls, guide: Any) -> "NumpyMlpForward | None":
        """
        :param guide: any guide
        :return: its numpy forward pass, or ``None`` if the guide is not an SB3 model or policy of that form
        """
        policy = guide.policy if isinstance(guide, BaseAlgorithm) else guide
        space = getattr(policy, "observation_space", None)
        if not isinstance(space, spaces.Box) or is_image_space(space, check_channels=False):
            return None
        found = _networks_and_head(policy)
        if found is None:
            return None
        networks, features_extractor, head = found
        layers = _flat_modules(networks)
        if type(features_extractor) is not FlattenExtractor or layers is None:
            return None
        return cls(policy, layers, head)

    def _copy_weights(self) -> None:
        def linear(weight: np.ndarray, bias: np.ndarray | None) -> Layer:
            # ndarray.dot and an in-place add: less per-call work than the matmul ufunc and a new array for the sum.
            def with_bias(x: np.ndarray) -> np.ndarray:
                y = x.dot(weight)
                y += bias
                return y

            return with_bias if bias is not None else (lambda x: x.dot(weight))

        layers: list[Layer] = []
        for module in self._modules:
            if isinstance(module, nn.Linear):
                weight = np.ascontiguousarray(module.weight.detach().cpu().numpy().T, dtype=np.float32)
                bias = None if module.bias is None else module.bias.detach().cpu().numpy().astype(np.float32)
                layers.append(linear(weight, bias))
            elif type(module) in _ACTIVATIONS:
                layers.append(_ACTIVATIONS[type(module)])
        self._layers = layers
        self._versions = parameter_versions(self._parameters)

    def __call__(self, observations: VecEnvObs) -> np.ndarray:
        """
        :param observations: a batch of observations
        :return: the policy's deterministic actions, in the env's range for Box actions
        """
        if parameter_versions(self._parameters) != self._versions:
            self._copy_weights()
        x = np.asarray(observations, dtype=np.float32).reshape(-1, self._flat_size)
        for layer in self._layers:
            x = layer(x)
        return env_actions(self.policy, self._head(x))
