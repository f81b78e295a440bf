"""Policy specs for data collection: ``random``, ``expert``, a BCGuide file, or a saved SB3 model ``ALGO:path.zip``."""

import os
from typing import Any

import numpy as np
import sb3_contrib
import stable_baselines3
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_jsrl.common.guides import EnvMethodGuide, GuideLike


class RandomGuide:
    """
    Uniformly random actions from an action space, seeded, with SB3's ``predict`` signature.

    :param action_space: the space to sample from
    :param seed: seed of the action space's generator
    """

    def __init__(self, action_space: spaces.Space, seed: int | None = None) -> None:
        self.action_space = action_space
        self.action_space.seed(seed)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, None]:
        """:return: one random action per observation in the batch, and no state"""
        first = next(iter(observation.values())) if isinstance(observation, dict) else observation
        return np.stack([self.action_space.sample() for _ in range(len(first))]), None


def sb3_algorithms() -> dict[str, type[BaseAlgorithm]]:
    """:return: the algorithm classes of stable-baselines3 and sb3-contrib by lower-case name (``sac``, ``qrdqn``, ...)"""
    algorithms: dict[str, type[BaseAlgorithm]] = {}
    for module in (stable_baselines3, sb3_contrib):
        for name in module.__all__:
            candidate = getattr(module, name)
            if isinstance(candidate, type) and issubclass(candidate, BaseAlgorithm):
                algorithms[name.lower()] = candidate
    return algorithms


def resolve_policy(spec: str, action_space: spaces.Space, seed: int | None = None, device: str = "auto") -> GuideLike:
    """
    Turn a policy spec into a guide for :class:`~sb3_jsrl.common.guides.GuideAdapter`.

    :param spec: ``random``; ``expert`` (the env's own ``expert_action()`` method, found through wrappers);
        the path of a saved :class:`~sb3_jsrl.bc.BCGuide`; or ``ALGO:path.zip`` for a saved SB3 / sb3-contrib model
        (``sac:model.zip``, ``qrdqn:model.zip``)
    :param action_space: the env's action space (for ``random``)
    :param seed: seed for ``random``
    :param device: torch device for loaded models and guides
    :return: the guide
    :raises ValueError: if the spec is none of these or names a missing file or an unknown algorithm
    """
    if spec == "random":
        return RandomGuide(action_space, seed=seed)
    if spec == "expert":
        return EnvMethodGuide("expert_action")
    algo_name, separator, model_path = spec.partition(":")
    if separator and algo_name.lower() in sb3_algorithms():
        if not os.path.isfile(model_path):
            raise ValueError(f"Policy spec {spec!r}: no saved model at {model_path!r}")
        model: Any = sb3_algorithms()[algo_name.lower()].load(model_path, device=device)
        return model
    if os.path.isfile(spec):
        from sb3_jsrl.bc.guide import BCGuide  # bc imports data: import lazily to keep the packages acyclic at import

        return BCGuide.load(spec, device=device)
    raise ValueError(
        f"Unknown policy spec {spec!r}: expected 'random', 'expert', the path of a saved BCGuide, or ALGO:path.zip "
        f"with ALGO one of {sorted(sb3_algorithms())}"
    )
