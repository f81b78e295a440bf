"""QT-Opt's networks from SB3's parts: a Q network ``Q(s, a)`` that fuses the action into the observation's features
after the features extractor, its Polyak-averaged target and a lagged copy of the target, and the cross-entropy method
(CEM) that maximises ``Q`` over the action box for a whole batch of states at once."""

from collections.abc import Callable
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn


def cem_maximise(
    objective: Callable[[th.Tensor], th.Tensor],
    batch_size: int,
    action_dim: int,
    iterations: int,
    samples: int,
    elites: int,
    device: th.device,
    generator: th.Generator | None = None,
) -> tuple[th.Tensor, th.Tensor]:
    """
    The cross-entropy method over the scaled action box [-1, 1]^action_dim, for ``batch_size`` states in parallel: the
    first iteration samples uniformly over the box, each later one from the Gaussian (per-dimension mean and standard
    deviation) fitted to the previous iteration's ``elites`` best samples, clipped to the box.

    :param objective: maps candidate actions ``(batch_size, samples, action_dim)`` to their values ``(batch_size, samples)``
    :param batch_size: number of states
    :param action_dim: size of an action
    :param iterations: CEM iterations (>= 1)
    :param samples: candidates per state and iteration
    :param elites: best candidates the Gaussian is fitted to (<= samples)
    :param device: torch device of the candidates
    :param generator: random number generator of the candidates (default: torch's global one)
    :return: the best candidate seen per state ``(batch_size, action_dim)`` and its value ``(batch_size,)``
    """
    shape = (batch_size, samples, action_dim)
    candidates = th.rand(shape, generator=generator, device=device) * 2.0 - 1.0
    best_action = th.zeros((batch_size, action_dim), device=device)
    best_value = th.full((batch_size,), -th.inf, device=device)
    for iteration in range(iterations):
        values = objective(candidates)
        elite_values, elite_indices = values.topk(elites, dim=1)
        elite = candidates.gather(1, elite_indices.unsqueeze(-1).expand(-1, -1, action_dim))
        if iteration + 1 < iterations:
            mean, std = elite.mean(dim=1, keepdim=True), elite.std(dim=1, unbiased=False, keepdim=True)
            noise = th.randn(shape, generator=generator, device=device)
            candidates = (mean + std * noise).clamp(-1.0, 1.0)
        improved = elite_values[:, 0] > best_value
        best_action = th.where(improved.unsqueeze(-1), elite[:, 0], best_action)
        best_value = th.where(improved, elite_values[:, 0], best_value)
    return best_action, best_value


class QNetwork(BasePolicy):
    """
    ``Q(s, a)`` with the action fused into the observation's features, the original's late fusion in a form that suits
    any SB3 features extractor: ``relu(W_s phi(s) + W_a a + b)``, then the hidden layers ``net_arch[1:]``, then one
    output. The state part ``W_s phi(s) + b`` is computed once per state (:meth:`state_embedding`) and reused for
    every candidate action of the CEM (:meth:`fused_values`), so a maximisation costs one image encoding per state.

    :param observation_space: observation space
    :param action_space: action space (Box)
    :param features_extractor: the network's features extractor
    :param features_dim: its output size
    :param net_arch: sizes of the fused layer and the hidden layers after it (at least one)
    :param activation_fn: activation function
    :param normalize_images: divide images by 255
    """

    action_space: spaces.Box

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        net_arch: list[int],
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
            squash_output=True,
        )
        self.net_arch = net_arch
        self.features_dim = features_dim
        self.activation_fn = activation_fn
        self.state_layer = nn.Linear(features_dim, net_arch[0])
        self.action_layer = nn.Linear(get_action_dim(action_space), net_arch[0], bias=False)
        self.head = nn.Sequential(activation_fn(), *create_mlp(net_arch[0], 1, net_arch[1:], activation_fn))

    def state_embedding(self, obs: PyTorchObs) -> th.Tensor:
        """
        :param obs: a batch of observations
        :return: ``W_s phi(s) + b``, shape ``(batch, net_arch[0])``
        """
        return self.state_layer(self.extract_features(obs, self.features_extractor))

    def preprocessed_embedding(self, preprocessed: PyTorchObs) -> th.Tensor:
        """
        :param preprocessed: a batch of observations after SB3's ``preprocess_obs`` (images as floats in [0, 1]), which
            networks of the same spaces can share
        :return: :meth:`state_embedding` of the batch
        """
        return self.state_layer(self.features_extractor(preprocessed))

    def fused_values(self, embedding: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        :param embedding: :meth:`state_embedding` of a batch of states, ``(batch, net_arch[0])``
        :param actions: scaled actions, ``(batch, action_dim)`` or ``(batch, n_candidates, action_dim)``
        :return: ``Q``, shape ``(batch, 1)`` or ``(batch, n_candidates)``
        """
        if actions.dim() == 3:
            return self.head(embedding.unsqueeze(1) + self.action_layer(actions)).squeeze(-1)
        return self.head(embedding + self.action_layer(actions))

    def forward(self, obs: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """
        :param obs: a batch of observations
        :param actions: their scaled actions, ``(batch, action_dim)``
        :return: ``Q(s, a)``, shape ``(batch, 1)``
        """
        return self.fused_values(self.state_embedding(obs), actions)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        raise NotImplementedError("A QNetwork has no policy of its own: QTOptPolicy maximises it with the CEM")

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                features_dim=self.features_dim,
                activation_fn=self.activation_fn,
                features_extractor=self.features_extractor,
            )
        )
        return data


class QTOptPolicy(BasePolicy):
    """
    The networks of QT-Opt and its greedy policy: :class:`QNetwork` ``q_net`` (trained), ``q_net_target`` (its
    Polyak average) and ``q_net_lagged`` (a copy of the target made every ``target_lag_interval`` updates: the
    original's second, further-lagged target), each with its own features extractor. Actions are the CEM argmax of
    ``q_net``; ``deterministic=True`` draws the CEM's candidates from a generator seeded with ``cem_seed`` at every
    call, so an observation always gets the same action.

    :param observation_space: observation space
    :param action_space: action space (Box with finite bounds)
    :param lr_schedule: learning-rate schedule
    :param net_arch: sizes of the fused layer and the hidden layers after it (default ``[64, 64]``, the original's
        two fully connected layers of 64 after the fusion, and DQN's default)
    :param activation_fn: activation function
    :param features_extractor_class: features extractor class
    :param features_extractor_kwargs: its keyword arguments
    :param normalize_images: divide images by 255
    :param optimizer_class: optimiser class
    :param optimizer_kwargs: its keyword arguments, without the learning rate
    :param cem_iterations: CEM iterations (QT-Opt paper: 2)
    :param cem_samples: CEM candidates per iteration (QT-Opt paper: 64)
    :param cem_elites: candidates the CEM's Gaussian is fitted to (QT-Opt paper: 6)
    :param cem_seed: seed of the CEM's candidates for deterministic actions
    """

    q_net: QNetwork
    q_net_target: QNetwork
    q_net_lagged: QNetwork
    action_space: spaces.Box

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        cem_iterations: int = 2,
        cem_samples: int = 64,
        cem_elites: int = 6,
        cem_seed: int = 0,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            squash_output=True,
            normalize_images=normalize_images,
        )
        net_arch = [64, 64] if net_arch is None else net_arch
        if not (isinstance(net_arch, list) and len(net_arch) > 0 and all(isinstance(size, int) for size in net_arch)):
            raise ValueError(
                f"net_arch must be a non-empty list of layer sizes (the first is the layer the action is fused into), "
                f"got {net_arch!r}"
            )
        for name, value in (("cem_iterations", cem_iterations), ("cem_samples", cem_samples), ("cem_elites", cem_elites)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive whole number, got {value!r}")
        if cem_elites > cem_samples:
            raise ValueError(f"cem_elites ({cem_elites}) must not exceed cem_samples ({cem_samples})")
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.cem_iterations = cem_iterations
        self.cem_samples = cem_samples
        self.cem_elites = cem_elites
        self.cem_seed = int(cem_seed)
        self._build(lr_schedule)

    def make_q_net(self) -> QNetwork:
        """:return: a new Q network with its own features extractor"""
        extractor = self.make_features_extractor()
        return QNetwork(
            self.observation_space,
            self.action_space,
            features_extractor=extractor,
            features_dim=extractor.features_dim,
            net_arch=self.net_arch,
            activation_fn=self.activation_fn,
            normalize_images=self.normalize_images,
        ).to(self.device)

    def _build(self, lr_schedule: Schedule) -> None:
        self.q_net = self.make_q_net()
        self.q_net_target = self.make_q_net()
        self.q_net_lagged = self.make_q_net()
        for target in (self.q_net_target, self.q_net_lagged):
            target.load_state_dict(self.q_net.state_dict())
            target.set_training_mode(False)
            target.requires_grad_(False)
        self.optimizer = self.optimizer_class(  # type: ignore[call-arg]
            self.q_net.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )

    def maximise(
        self, q_net: QNetwork, embedding: th.Tensor, generator: th.Generator | None = None
    ) -> tuple[th.Tensor, th.Tensor]:
        """
        :param q_net: one of the policy's Q networks
        :param embedding: its :meth:`QNetwork.state_embedding` of a batch of states
        :param generator: random number generator of the CEM's candidates (default: torch's global one)
        :return: the CEM argmax per state (scaled actions, ``(batch, action_dim)``) and its value ``(batch,)``
        """
        return cem_maximise(
            lambda candidates: q_net.fused_values(embedding, candidates),
            batch_size=embedding.shape[0],
            action_dim=get_action_dim(self.action_space),
            iterations=self.cem_iterations,
            samples=self.cem_samples,
            elites=self.cem_elites,
            device=embedding.device,
            generator=generator,
        )

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._predict(obs, deterministic=deterministic)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        generator = th.Generator(device=self.device).manual_seed(self.cem_seed) if deterministic else None
        actions, _ = self.maximise(self.q_net, self.q_net.state_embedding(observation), generator)
        return actions

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                activation_fn=self.activation_fn,
                lr_schedule=self._dummy_schedule,
                optimizer_class=self.optimizer_class,
                optimizer_kwargs=self.optimizer_kwargs,
                features_extractor_class=self.features_extractor_class,
                features_extractor_kwargs=self.features_extractor_kwargs,
                cem_iterations=self.cem_iterations,
                cem_samples=self.cem_samples,
                cem_elites=self.cem_elites,
                cem_seed=self.cem_seed,
            )
        )
        return data

    def set_training_mode(self, mode: bool) -> None:
        """:param mode: training mode or evaluation mode of ``q_net``; the targets stay in evaluation mode"""
        self.q_net.set_training_mode(mode)
        self.training = mode


MlpPolicy = QTOptPolicy


class CnnPolicy(QTOptPolicy):
    """:class:`QTOptPolicy` with SB3's ``NatureCNN`` features extractor, for image observations."""

    def __init__(
        self, observation_space: spaces.Space, action_space: spaces.Box, lr_schedule: Schedule, **kwargs: Any
    ) -> None:
        kwargs.setdefault("features_extractor_class", NatureCNN)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)


class MultiInputPolicy(QTOptPolicy):
    """:class:`QTOptPolicy` with SB3's ``CombinedExtractor``, for Dict observations."""

    def __init__(
        self, observation_space: spaces.Space, action_space: spaces.Box, lr_schedule: Schedule, **kwargs: Any
    ) -> None:
        kwargs.setdefault("features_extractor_class", CombinedExtractor)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)
