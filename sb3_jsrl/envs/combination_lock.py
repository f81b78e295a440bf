"""The combination lock of the JSRL paper's lower bound (Uchendu et al. 2023, Theorem 4.1): a hard exploration task."""

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

_COMBINATION_STREAM = 0x10C4


def lock_combination(horizon: int, n_actions: int, combination_seed: int) -> np.ndarray:
    """
    :param horizon: number of steps of the lock
    :param n_actions: number of actions per step
    :param combination_seed: seed that fixes the combination
    :return: the one correct action of each step
    """
    # A stream of its own: with default_rng(seed), a learner seeded with the same number samples its warm-up
    # actions from the very same stream (gymnasium seeds spaces that way) and replays the combination by chance.
    return np.random.default_rng([_COMBINATION_STREAM, combination_seed]).integers(n_actions, size=horizon)


class CombinationLock(gym.Env[np.ndarray, np.int64]):
    """
    ``horizon`` steps, ``n_actions`` actions, one correct action per step. A wrong action drops the agent into an
    absorbing dead state for the rest of the episode; the only reward is 1 for the correct last action of a lock
    that was never failed. An epsilon-greedy learner from scratch needs about ``n_actions ** horizon`` episodes to
    see a reward; a guide that opens the first ``h`` positions leaves it ``horizon - h`` to find.

    The observation is a one-hot vector over the ``horizon`` positions and the dead state. Every episode lasts
    exactly ``horizon`` steps and ends with ``terminated=True``, so a guide's mean episode length is ``horizon``.

    :param horizon: number of steps (H)
    :param n_actions: number of actions (A)
    :param combination_seed: seed of the combination, fixed for the env's lifetime (guide and learner share it)
    :param render_mode: ``"rgb_array"`` renders the positions as a strip of cells, the current one lit (red if dead)
    """

    # Not a ClassVar: gymnasium declares metadata as an instance attribute.
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012

    def __init__(
        self, horizon: int = 12, n_actions: int = 4, combination_seed: int = 0, render_mode: str | None = None
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        if horizon < 1:
            raise ValueError(f"horizon must be at least 1 step, got {horizon}")
        if n_actions < 2:
            raise ValueError(f"n_actions must be at least 2 (one correct, one wrong), got {n_actions}")
        self.horizon = horizon
        self.n_actions = n_actions
        self.combination = lock_combination(horizon, n_actions, combination_seed)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(horizon + 1,), dtype=np.float32)
        self.action_space = spaces.Discrete(n_actions)
        self._step = 0
        self._failed = False

    def _observation(self) -> np.ndarray:
        observation = np.zeros(self.horizon + 1, dtype=np.float32)
        observation[self.horizon if self._failed else self._step] = 1.0
        return observation

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._step = 0
        self._failed = False
        return self._observation(), {}

    def step(self, action: np.int64) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"action must be an integer in [0, {self.n_actions}), got {action!r}")
        self._failed = self._failed or int(action) != self.combination[self._step]
        self._step += 1
        terminated = self._step == self.horizon
        reward = 1.0 if terminated and not self._failed else 0.0
        # After the last step the position index would overflow: show the dead state or the last position.
        self._step = min(self._step, self.horizon - 1)
        return self._observation(), reward, terminated, False, {"is_success": reward > 0}

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode is None:
            return None
        cells = np.full((self.horizon, 3), 64, dtype=np.uint8)
        cells[self._step] = (255, 0, 0) if self._failed else (0, 255, 0)
        return np.repeat(np.repeat(cells[np.newaxis], 16, axis=0), 16, axis=1)

    def expert_action(self) -> int:
        """:return: the correct action at the current position (the optimal policy, from privileged state)."""
        return int(self.combination[self._step])


class CombinationLockGuide:
    """
    A noisy optimal guide for :class:`CombinationLock`: reads the position from the observation and plays the correct
    action, or a uniformly random one with probability ``epsilon`` (a mediocre prior policy, as in the paper).

    :param combination: the lock's combination (``CombinationLock.combination``)
    :param n_actions: the lock's number of actions
    :param epsilon: probability of a random action at each step
    :param seed: seed of the guide's own noise
    """

    def __init__(self, combination: np.ndarray, n_actions: int, epsilon: float = 0.0, seed: int | None = None) -> None:
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon must be a probability in [0, 1], got {epsilon}")
        self.combination = np.asarray(combination, dtype=np.int64)
        self.n_actions = n_actions
        self.epsilon = epsilon
        self.rng = np.random.default_rng(seed)

    @classmethod
    def from_env(cls, env: gym.Env, epsilon: float = 0.0, seed: int | None = None) -> "CombinationLockGuide":
        """
        :param env: a :class:`CombinationLock`, possibly wrapped
        :param epsilon: probability of a random action at each step
        :param seed: seed of the guide's noise
        :return: the guide for that lock
        """
        lock = env.unwrapped
        if not isinstance(lock, CombinationLock):
            raise TypeError(f"env must be a CombinationLock, got {type(lock).__name__}")
        return cls(lock.combination, lock.n_actions, epsilon=epsilon, seed=seed)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """
        :param observations: batch of one-hot observations
        :return: one action per observation
        """
        positions = np.argmax(observations, axis=-1)
        # In the dead state any action is as good as any other.
        actions = self.combination[np.minimum(positions, len(self.combination) - 1)]
        noisy = self.rng.random(len(actions)) < self.epsilon
        actions[noisy] = self.rng.integers(self.n_actions, size=int(noisy.sum()))
        return actions
