"""Policies a sweep spec can name beside SB3's own aliases (``MlpPolicy``, ``CnnPolicy``...)."""

import torch as th
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.dqn.policies import DQNPolicy, QNetwork
from torch import nn


def _zero_head(q_net: QNetwork) -> QNetwork:
    """:return: ``q_net`` with its output layer's weights and biases set to zero: every Q-value starts at 0"""
    head = q_net.q_net[-1]
    assert isinstance(head, nn.Linear)  # DQN's q_net always ends with its Linear output layer
    nn.init.zeros_(head.weight)
    nn.init.zeros_(head.bias)
    return q_net


class ZeroQHeadDQNPolicy(DQNPolicy):
    """
    DQN's ``MlpPolicy`` whose every initial Q-value is 0: the last layer's weights and biases start at zero, so no
    random initial Q-value acts as optimism that drives exploration. Greedy ties go to the first action (torch's
    ``argmax``), as in the committed ``experiments/lock_theory.yml`` results; :class:`UniformTieZeroQDQNPolicy` is the
    theorem's learner, which breaks them uniformly at random.
    """

    def make_q_net(self) -> QNetwork:
        return _zero_head(super().make_q_net())


class UniformTieQNetwork(QNetwork):
    """
    DQN's Q-network whose greedy action is drawn uniformly among the actions of highest Q-value, from a generator of
    its own seeded with torch's seed at construction (the model's ``seed``: SB3 seeds torch before it builds the
    policy), so the draws neither depend on nor disturb the global stream.
    """

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.tie_generator = th.Generator().manual_seed(th.initial_seed())

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        q_values = self(observation)
        ties = q_values == q_values.max(dim=1, keepdim=True).values
        # A uniform draw in (0, 1] for every tied action and 0 for the others: its argmax is a uniform pick of the ties.
        draws = 1.0 - th.rand(q_values.shape, generator=self.tie_generator).to(q_values.device)
        return (draws * ties).argmax(dim=1).reshape(-1)


class UniformTieZeroQDQNPolicy(ZeroQHeadDQNPolicy):
    """
    The combination-lock theorem's Q-learner (Uchendu et al. 2023, Theorem 4.1): every initial Q-value 0, and greedy
    ties broken uniformly at random (:class:`UniformTieQNetwork`), so a zero-initialised learner has no bias towards
    action 0 (which a lock whose combination holds zeros would reward).
    """

    def make_q_net(self) -> QNetwork:
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return _zero_head(UniformTieQNetwork(**net_args).to(self.device))


#: policy name -> (the algorithm it belongs to, its class)
SWEEP_POLICIES: dict[str, tuple[str, type[BasePolicy]]] = {
    "ZeroQHeadMlpPolicy": ("dqn", ZeroQHeadDQNPolicy),
    "ZeroQUniformTieMlpPolicy": ("dqn", UniformTieZeroQDQNPolicy),
}
