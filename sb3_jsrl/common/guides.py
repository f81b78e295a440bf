"""The guide adapter: turns anything that can act (an SB3 model or policy, a scripted callable, the sub-envs' own
privileged expert) into batched actions for a VecEnv."""

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs


@runtime_checkable
class PredictingGuide(Protocol):
    """Anything with SB3's ``predict`` signature: SB3 models and policies (recurrent ones too), ``BCGuide``."""

    def predict(
        self,
        observation: Any,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]: ...


class EnvMethodGuide:
    """
    A guide that asks every sub-env for its own action through ``VecEnv.env_method``, for scripted experts that
    read privileged simulator state (``KukaGraspEnv.expert_action``) rather than the observation.

    :param method_name: name of the env method that returns the expert action for the current state
    """

    def __init__(self, method_name: str = "expert_action") -> None:
        self.method_name = method_name

    def __repr__(self) -> str:
        return f"EnvMethodGuide({self.method_name!r})"


GuideLike = PredictingGuide | EnvMethodGuide | Callable[[Any], Any]


def spaces_match(guide_space: spaces.Space, env_space: spaces.Space) -> bool:
    """
    :param guide_space: a space the guide (or a dataset) was made for
    :param env_space: the env's space
    :return: whether they are equal, or image spaces that differ only by SB3's channel-first transposition
        (which SB3's ``predict`` undoes)
    """
    if isinstance(guide_space, spaces.Dict) and isinstance(env_space, spaces.Dict):
        return guide_space.spaces.keys() == env_space.spaces.keys() and all(
            spaces_match(guide_space[key], env_space[key]) for key in env_space.spaces
        )
    if guide_space == env_space:
        return True
    if isinstance(guide_space, spaces.Box) and isinstance(env_space, spaces.Box) and is_image_space(env_space):
        transposed = (env_space.shape[2], env_space.shape[0], env_space.shape[1])
        return guide_space.shape == transposed and guide_space.dtype == env_space.dtype
    return False


class GuideAdapter:
    """
    Gives any guide one interface: batched observations in, valid batched actions out, with the recurrent state of
    SB3 guides kept per sub-env and reset at episode starts.

    :param guide: an SB3 model or policy (anything with SB3's ``predict``), an :class:`EnvMethodGuide`,
        a callable mapping a batch of observations to a batch of actions, or a guide spec string
        (see :func:`sb3_jsrl.common.guide_registry.load_guide`)
    :param venv: the VecEnv the guide acts in (its spaces are checked; ``EnvMethodGuide`` calls its sub-envs)
    :param deterministic: passed to ``predict``; ``False`` lets a stochastic guide explore on its own steps
    """

    def __init__(self, guide: GuideLike | str, venv: VecEnv, deterministic: bool = True) -> None:
        if isinstance(guide, str):
            # Imported here: the registry imports this module, and loads SB3 / BC guides only when named.
            from sb3_jsrl.common.guide_registry import load_guide

            guide = load_guide(guide, venv=venv)
        if isinstance(guide, GuideAdapter):
            guide = guide.guide
        if not (isinstance(guide, (PredictingGuide, EnvMethodGuide)) or callable(guide)):
            raise TypeError(
                f"guide must be an SB3 model or policy, an object with SB3's predict(), an EnvMethodGuide or a callable "
                f"obs -> actions, got {type(guide).__name__}"
            )
        self.guide: GuideLike = guide
        self.venv = venv
        self.deterministic = deterministic
        self.action_space = venv.action_space
        self._state: tuple[np.ndarray, ...] | None = None
        self._episode_start = np.ones(venv.num_envs, dtype=bool)
        # Decided once: isinstance on a runtime-checkable Protocol is slow enough to show on every guide step.
        self._predicts = isinstance(guide, PredictingGuide) and not isinstance(guide, EnvMethodGuide)
        self._check_spaces()

    def _check_spaces(self) -> None:
        for name in ("observation_space", "action_space"):
            guide_space = getattr(self.guide, name, None)
            env_space = getattr(self.venv, name)
            if isinstance(guide_space, spaces.Space) and not spaces_match(guide_space, env_space):
                raise ValueError(f"The guide's {name} {guide_space} does not match the env's {name} {env_space}")

    def reset(self, env_indices: np.ndarray | None = None) -> None:
        """Mark the episodes of these sub-envs (all by default) as new, so a recurrent guide starts from a fresh state."""
        if env_indices is None:
            self._episode_start[:] = True
        else:
            self._episode_start[env_indices] = True

    def act(self, observations: VecEnvObs) -> np.ndarray:
        """
        :param observations: the batch of current observations, one per sub-env
        :return: one valid action per sub-env (clipped to a Box action space)
        """
        if isinstance(self.guide, EnvMethodGuide):
            raw_actions: Any = self.venv.env_method(self.guide.method_name)
        elif self._predicts:
            raw_actions, self._state = self.guide.predict(  # type: ignore[union-attr]
                observations, state=self._state, episode_start=self._episode_start.copy(), deterministic=self.deterministic
            )
        else:
            raw_actions = self.guide(observations)  # type: ignore[operator]
        self._episode_start[:] = False
        return self._validate(raw_actions)

    def predict(
        self,
        observation: VecEnvObs,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """SB3's ``predict`` signature, so the guide alone can be passed to ``evaluate_policy``."""
        if episode_start is not None:
            self.reset(np.flatnonzero(episode_start))
        return self.act(observation), None

    def _validate(self, raw_actions: Any) -> np.ndarray:
        n_envs = self.venv.num_envs
        if isinstance(self.action_space, spaces.Box):
            actions = np.asarray(raw_actions, dtype=self.action_space.dtype)
            expected: tuple[int, ...] = (n_envs, *self.action_space.shape)
            if actions.shape != expected:
                raise ValueError(f"The guide returned actions of shape {actions.shape}, expected {expected} for {n_envs} envs")
            return np.clip(actions, self.action_space.low, self.action_space.high)
        if isinstance(self.action_space, spaces.Discrete):
            actions = np.asarray(raw_actions).reshape(-1) if np.ndim(raw_actions) == 2 else np.asarray(raw_actions)
            if actions.shape != (n_envs,) or not np.issubdtype(actions.dtype, np.integer):
                raise ValueError(
                    f"The guide returned actions {actions!r} (shape {actions.shape}, dtype {actions.dtype}), "
                    f"expected {n_envs} integers in {self.action_space}"
                )
            start, n = int(self.action_space.start), int(self.action_space.n)
            if np.any((actions < start) | (actions >= start + n)):
                raise ValueError(f"The guide returned actions {actions.tolist()} outside the action space {self.action_space}")
            return actions.astype(np.int64)
        raise TypeError(f"sb3-jsrl supports Box and Discrete action spaces, got {self.action_space}")
