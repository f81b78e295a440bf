"""Small envs that make JSRL's step accounting visible: each observation carries the step index and the last action."""

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

# SubprocVecEnv's keyword arguments for sub-envs of these envs: forked, since they need nothing but this module, where
# SB3's default (forkserver) starts each in a new interpreter that imports torch again (seconds per test).
FORKED = {"start_method": "fork"}


class CountingEnv(gym.Env):
    """
    Observation ``[t, last action]``: ``t`` is the step index within the episode, so a stored transition tells which
    step it was and which action the env really received.

    :param episode_length: steps per episode
    :param truncate: end episodes with ``truncated`` instead of ``terminated``
    :param discrete: Discrete(3) actions instead of a Box in [-2, 2]
    :param obs_type: ``"vector"``, ``"image"`` (uint8 36x36x3, t in every pixel of channel 0) or ``"dict"``
    """

    def __init__(self, episode_length: int = 5, truncate: bool = False, discrete: bool = False, obs_type: str = "vector"):
        self.episode_length = episode_length
        self.truncate = truncate
        self.obs_type = obs_type
        self.action_space = spaces.Discrete(3) if discrete else spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)
        vector_space = spaces.Box(-1000.0, 1000.0, shape=(2,), dtype=np.float32)
        image_space = spaces.Box(0, 255, shape=(36, 36, 3), dtype=np.uint8)
        self.observation_space: spaces.Space = {
            "vector": vector_space,
            "image": image_space,
            "dict": spaces.Dict({"vector": vector_space, "image": image_space}),
        }[obs_type]
        self.t = 0
        self.last_action = 0.0
        # Every action received, per episode (the last list is the episode under way).
        self.episode_actions: list[list[Any]] = []

    def _obs(self) -> Any:
        vector = np.array([self.t, self.last_action], dtype=np.float32)
        image = np.zeros((36, 36, 3), dtype=np.uint8)
        image[..., 0] = self.t
        return {"vector": vector, "image": image, "dict": {"vector": vector, "image": image}}[self.obs_type]

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        self.t = 0
        self.last_action = 0.0
        self.episode_actions.append([])
        return self._obs(), {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        self.last_action = float(np.asarray(action).reshape(-1)[0])
        self.episode_actions[-1].append(np.asarray(action).tolist())
        self.t += 1
        done = self.t >= self.episode_length
        return self._obs(), 0.0, done and not self.truncate, done and self.truncate, {"received_action": self.last_action}


class ConstantGuide:
    """A callable guide that always plays ``action`` and counts its calls."""

    def __init__(self, action: float | int, discrete: bool = False) -> None:
        self.action = action
        self.discrete = discrete
        self.calls = 0

    def __call__(self, observations: Any) -> np.ndarray:
        self.calls += 1
        n = len(next(iter(observations.values())) if isinstance(observations, dict) else observations)
        if self.discrete:
            return np.full(n, self.action, dtype=np.int64)
        return np.full((n, 1), self.action, dtype=np.float32)


class MaskedCountingEnv(CountingEnv):
    """Discrete(3) (or MultiDiscrete([3, 2])) counting env whose action masks forbid action 1 (of the first dimension)."""

    def __init__(self, episode_length: int = 5, multi_discrete: bool = False) -> None:
        super().__init__(episode_length=episode_length, discrete=True)
        if multi_discrete:
            self.action_space = spaces.MultiDiscrete([3, 2])

    def action_masks(self) -> np.ndarray:
        first = [True, False, True]
        return np.array([*first, True, True] if isinstance(self.action_space, spaces.MultiDiscrete) else first)
