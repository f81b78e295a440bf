"""Policies a sweep spec can name beside SB3's own aliases (``MlpPolicy``, ``CnnPolicy``...)."""

from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.dqn.policies import DQNPolicy, QNetwork
from torch import nn


class ZeroQHeadDQNPolicy(DQNPolicy):
    """
    DQN's ``MlpPolicy`` whose every initial Q-value is 0: the last layer's weights and biases start at zero. This is
    the combination-lock theorem's "initialised at 0" (Uchendu et al. 2023, Theorem 4.1): greedy ties go to the first
    action, and no random initial Q-value acts as optimism that drives exploration.
    """

    def make_q_net(self) -> QNetwork:
        q_net = super().make_q_net()
        head = q_net.q_net[-1]
        assert isinstance(head, nn.Linear)  # DQN's q_net always ends with its Linear output layer
        nn.init.zeros_(head.weight)
        nn.init.zeros_(head.bias)
        return q_net


#: policy name -> (the algorithm it belongs to, its class)
SWEEP_POLICIES: dict[str, tuple[str, type[BasePolicy]]] = {"ZeroQHeadMlpPolicy": ("dqn", ZeroQHeadDQNPolicy)}
