"""An env whose success is a coin the test controls, for judging stage rules through the real callback."""

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class CoinEnv(gym.Env):
    """
    Episodes of ``episode_length`` steps with one constant observation; the last step pays 1 with probability
    ``success`` when the episode's first ``needs_guide_steps`` actions were all ``guide_action``, else with probability
    ``success * collapse``. So a combined policy whose guide acts at least ``needs_guide_steps`` steps is exactly as
    good as the guide, and one whose guide acts fewer is worse by ``collapse``, whatever the untrained learner does
    (as long as it never plays ``guide_action`` itself).

    :param success: the guide's success rate
    :param guide_action: the guide's action (0 or 1)
    :param needs_guide_steps: guide steps an episode needs for the full success rate (0: every pair is as good)
    :param collapse: the factor on the success rate of the other episodes
    :param episode_length: steps per episode
    """

    observation_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def __init__(
        self,
        success: float = 0.5,
        guide_action: int = 1,
        needs_guide_steps: int = 0,
        collapse: float = 1 / 3,
        episode_length: int = 10,
    ) -> None:
        self.success = success
        self.guide_action = guide_action
        self.needs_guide_steps = needs_guide_steps
        self.collapse = collapse
        self.episode_length = episode_length
        self.t = 0
        self.guided = True

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t = 0
        self.guided = True
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self.t < self.needs_guide_steps and int(action) != self.guide_action:
            self.guided = False
        self.t += 1
        terminated = self.t == self.episode_length
        rate = self.success if self.guided else self.success * self.collapse
        reward = float(self.np_random.random() < rate) if terminated else 0.0
        return np.zeros(1, dtype=np.float32), reward, terminated, False, {}
