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
#: An activation writing its result into ``out`` (which may be its input).
Activation = Callable[[np.ndarray, np.ndarray], np.ndarray]

# A float32 zero, as a Python float costs a conversion on every call.
_ZERO = np.float32(0.0)
_ACTIVATIONS: dict[type[nn.Module], Activation] = {
    nn.ReLU: lambda x, out: np.maximum(x, _ZERO, out=out),
    nn.Tanh: lambda x, out: np.tanh(x, out=out),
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
        self._parameters = [parameter for module in layers for parameter in module.parameters()]
        self._head = head
        self._flat_size = int(np.prod(policy.observation_space.shape))
        # Each linear layer with the activations after it; activations before the first one act on its input.
        self._linears: list[nn.Linear] = []
        self._activations: list[list[Activation]] = [[]]
        for module in layers:
            if isinstance(module, nn.Linear):
                self._linears.append(module)
                self._activations.append([])
            else:
                self._activations[-1].append(_ACTIVATIONS[type(module)])
        # Decided once: the action's shape and range do not change.
        action_space = policy.action_space
        self._action_shape: tuple[int, ...] | None = (-1, *action_space.shape) if len(action_space.shape) > 1 else None
        self._unscale = isinstance(action_space, spaces.Box) and bool(policy.squash_output)
        self._versions: list[int] = []
        self._weights: list[np.ndarray] = []
        self._batch_shape: tuple[int, ...] = ()
        self._inputs: list[np.ndarray] = []
        self._input_views: list[np.ndarray] = []
        # Per layer but the last: its input buffer, its weights, what takes its output into the next one's input.
        self._hidden: list[tuple[np.ndarray, np.ndarray, Activation, np.ndarray]] = []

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
        if not any(isinstance(module, nn.Linear) for module in layers):
            return None
        return cls(policy, layers, head)

    def _copy_weights(self) -> None:
        # A layer with a bias is one matrix product: its input carries a constant 1 in a last column (_allocate) and
        # its weight matrix the bias in a last row, which spares a numpy call per layer.
        weights = []
        for module in self._linears:
            weight = module.weight.detach().cpu().numpy().T
            if module.bias is not None:
                weight = np.vstack([weight, module.bias.detach().cpu().numpy()[np.newaxis]])
            weights.append(np.ascontiguousarray(weight, dtype=np.float32))
        self._weights = weights
        self._versions = parameter_versions(self._parameters)
        self._build_plan()

    def _allocate(self, n: int) -> None:
        """The input buffers of every linear layer for batches of ``n`` observations."""
        self._inputs, self._input_views = [], []
        for module in self._linears:
            inputs = np.empty((n, module.in_features + (module.bias is not None)), dtype=np.float32)
            inputs[:, module.in_features :] = 1.0
            self._inputs.append(inputs)
            self._input_views.append(inputs[:, : module.in_features])
        self._batch_shape = (n, self._flat_size)
        self._build_plan()

    def _build_plan(self) -> None:
        if self._inputs and self._weights:
            self._hidden = [
                (self._inputs[i], self._weights[i], _hand_off(self._activations[i + 1]), self._input_views[i + 1])
                for i in range(len(self._weights) - 1)
            ]

    def __call__(self, observations: VecEnvObs) -> np.ndarray:
        """
        :param observations: a batch of observations
        :return: the policy's deterministic actions, in the env's range for Box actions
        """
        if parameter_versions(self._parameters) != self._versions:
            self._copy_weights()
        if type(observations) is not np.ndarray or observations.shape != self._batch_shape:
            observations = np.asarray(observations, dtype=np.float32).reshape(-1, self._flat_size)
            if observations.shape != self._batch_shape:
                self._allocate(len(observations))
        # Copied into the first layer's input buffer, in float32 (as np.asarray(..., dtype=np.float32) converts).
        x = self._input_views[0]
        x[...] = observations
        for activation in self._activations[0]:
            activation(x, x)
        for inputs, weight, hand_off, next_inputs in self._hidden:
            hand_off(inputs.dot(weight), next_inputs)
        # A new array, as the actions returned are.
        x = self._inputs[-1].dot(self._weights[-1])
        for activation in self._activations[-1]:
            activation(x, x)
        actions = self._head(x)
        if self._action_shape is not None:
            actions = actions.reshape(self._action_shape)
        return self.policy.unscale_action(actions) if self._unscale else actions  # type: ignore[no-any-return]


def _hand_off(activations: list[Activation]) -> Activation:
    """:return: the activations between two linear layers, as one writing into the next layer's input buffer"""
    if len(activations) == 1:
        return activations[0]
    if not activations:
        return _copy

    def chained(x: np.ndarray, out: np.ndarray) -> np.ndarray:
        for activation in activations[:-1]:
            activation(x, x)
        return activations[-1](x, out)

    return chained


def _copy(x: np.ndarray, out: np.ndarray) -> np.ndarray:
    out[...] = x
    return out
