"""The guide adapter: turns anything that can act (an SB3 model or policy, a scripted callable, the sub-envs' own
privileged expert) into batched actions for a VecEnv."""

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs

from sb3_jsrl.common.guide_specs import load_guide
from sb3_jsrl.common.numpy_forward import NumpyMlpForward, env_actions
from sb3_jsrl.common.sb3_compat import policy_actions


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


class RandomGuide:
    """
    Uniformly random actions from an action space, seeded, with SB3's ``predict`` signature.

    :param action_space: the space to sample from
    :param seed: seed of the action space's generator
    """

    def __init__(self, action_space: spaces.Space, seed: int | None = None) -> None:
        self.action_space = action_space
        self.action_space.seed(seed)

    def __repr__(self) -> str:
        return f"RandomGuide({self.action_space})"

    def predict(
        self,
        observation: Any,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, None]:
        """:return: one random action per observation in the batch, and no state"""
        first = next(iter(observation.values())) if isinstance(observation, dict) else observation
        return np.stack([self.action_space.sample() for _ in range(len(first))]), None


GuideLike = PredictingGuide | EnvMethodGuide | Callable[[Any], Any]


def spaces_match(first: spaces.Space, second: spaces.Space) -> bool:
    """
    :param first: a space (of a guide, a dataset, an env)
    :param second: another space
    :return: whether they are equal, or image spaces that differ only by SB3's channel-first transposition
        (which SB3's ``predict`` and the package's guides undo)
    """
    if isinstance(first, spaces.Dict) and isinstance(second, spaces.Dict):
        return first.spaces.keys() == second.spaces.keys() and all(
            spaces_match(first[key], second[key]) for key in first.spaces
        )
    if first == second:
        return True
    return _is_transposed_image(first, second) or _is_transposed_image(second, first)


def _is_transposed_image(channel_first: spaces.Space, channel_last: spaces.Space) -> bool:
    if not (isinstance(channel_first, spaces.Box) and isinstance(channel_last, spaces.Box) and is_image_space(channel_last)):
        return False
    height, width, channels = channel_last.shape
    return channel_first.shape == (channels, height, width) and channel_first.dtype == channel_last.dtype


def check_spaces_match(given: Any, expected: Any, given_name: str, expected_name: str) -> None:
    """
    :param given: what must fit (a guide, a dataset, an env), by its ``observation_space`` and ``action_space``;
        a missing space is not checked
    :param expected: what it must fit
    :param given_name: ``given`` in the message, e.g. ``"The guide"``
    :param expected_name: ``expected`` in the message, e.g. ``"the env"``
    :raises ValueError: naming the first space that does not match (see :func:`spaces_match`)
    """
    for name in ("observation_space", "action_space"):
        given_space, expected_space = getattr(given, name, None), getattr(expected, name)
        if isinstance(given_space, spaces.Space) and not spaces_match(given_space, expected_space):
            raise ValueError(f"{given_name} has {name} {given_space}, but {expected_name} has {expected_space}")


class GuideAdapter:
    """
    Gives any guide one interface: batched observations in, valid batched actions out, with the recurrent state of
    SB3 guides kept per sub-env and reset at episode starts. A deterministic SB3 model or policy that is not
    recurrent is called through one forward pass of its network, skipping ``predict``'s per-call checks: in numpy
    for SB3's MLP policies on vector observations (:class:`~sb3_jsrl.common.numpy_forward.NumpyMlpForward`), else
    in torch (:class:`PolicyForward`).

    :param guide: an SB3 model or policy (anything with SB3's ``predict``), an :class:`EnvMethodGuide`,
        a callable mapping a batch of observations to a batch of actions, or a guide spec string
        (see :func:`sb3_jsrl.common.guide_specs.load_guide`)
    :param venv: the VecEnv the guide acts in (its spaces are checked; ``EnvMethodGuide`` calls its sub-envs)
    :param deterministic: passed to ``predict``; ``False`` lets a stochastic guide explore on its own steps
    """

    def __init__(self, guide: GuideLike | str, venv: VecEnv, deterministic: bool = True) -> None:
        if isinstance(guide, str):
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
        self._check_spaces()
        # Decided once: isinstance on a runtime-checkable Protocol is slow enough to show on every guide step.
        self._act, self._checked_by_construction = self._choose_act()
        self._keeps_state = self._act == self._predict_with_state

    def __repr__(self) -> str:
        return f"GuideAdapter({self.guide!r})"

    def _check_spaces(self) -> None:
        check_spaces_match(self.guide, self.venv, f"The guide {self.guide!r}", "the env")
        if isinstance(self.guide, EnvMethodGuide):
            if not self.venv.has_attr(self.guide.method_name):
                raise ValueError(
                    f"{self.guide!r} calls each sub-env's {self.guide.method_name}(), but the sub-envs of the "
                    f"{type(self.venv).__name__} have no such method"
                )

    def _choose_act(self) -> tuple[Callable[[VecEnvObs], Any], bool]:
        """:return: the call that gives the guide's actions, and whether they are valid by construction"""
        guide = self.guide
        if isinstance(guide, EnvMethodGuide):
            return (lambda _observations: self.venv.env_method(guide.method_name)), False
        numpy_forward = NumpyMlpForward.of(guide) if self.deterministic else None
        if numpy_forward is not None:
            return numpy_forward, self._numpy_forward_actions_valid()
        forward = PolicyForward.of(guide) if self.deterministic else None
        if forward is not None:
            return forward, False
        if isinstance(guide, PredictingGuide):
            return self._predict_with_state, False
        return guide, False  # type: ignore[return-value]

    def _numpy_forward_actions_valid(self) -> bool:
        # Its argmax is one integer action per observation in [0, n): valid unless the space starts elsewhere (SB3
        # ignores the start). Box actions are checked on every step, as they may not be finite.
        space = self.action_space
        if isinstance(space, spaces.Discrete):
            return int(space.start) == 0
        if isinstance(space, spaces.MultiDiscrete):
            return not np.any(space.start)
        return False

    def _predict_with_state(self, observations: VecEnvObs) -> Any:
        actions, self._state = self.guide.predict(  # type: ignore[union-attr]
            observations, state=self._state, episode_start=self._episode_start.copy(), deterministic=self.deterministic
        )
        return actions

    def reset(self, env_indices: np.ndarray | None = None) -> None:
        """Mark the episodes of these sub-envs (all by default) as new, so a recurrent guide starts from a fresh state."""
        if not self._keeps_state:
            return
        if env_indices is None:
            self._episode_start[:] = True
        else:
            self._episode_start[env_indices] = True

    def act(self, observations: VecEnvObs) -> np.ndarray:
        """
        :param observations: the batch of current observations, one per sub-env
        :return: one valid action per sub-env (clipped to a Box action space)
        :raises ValueError: for actions of the wrong shape or type, outside a Discrete space, or not finite
        """
        raw_actions = self._act(observations)
        if self._keeps_state:
            self._episode_start[:] = False
        return raw_actions if self._checked_by_construction else self._validate(raw_actions)  # type: ignore[no-any-return]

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
        if isinstance(raw_actions, tuple) and len(raw_actions) == 2 and isinstance(raw_actions[1], (tuple, type(None))):
            raise ValueError(
                f"The guide {self.guide!r} returned a tuple (actions, state), as SB3's model.predict does: a callable "
                "guide returns only the actions (model.predict(observations)[0]), or pass the model itself as the guide"
            )
        if isinstance(self.action_space, spaces.Box):
            actions = np.asarray(raw_actions, dtype=self.action_space.dtype)
            expected: tuple[int, ...] = (n_envs, *self.action_space.shape)
            if actions.shape != expected:
                raise ValueError(
                    f"The guide {self.guide!r} returned actions of shape {actions.shape}, "
                    f"expected {expected} for {n_envs} envs"
                )
            if not np.isfinite(actions).all():
                raise ValueError(f"The guide {self.guide!r} returned actions that are not finite: {actions.tolist()}")
            return np.clip(actions, self.action_space.low, self.action_space.high)
        if isinstance(self.action_space, spaces.Discrete):
            actions = np.asarray(raw_actions)
            if actions.ndim == 2:
                actions = actions.reshape(-1)
            if actions.shape != (n_envs,) or actions.dtype.kind not in "iu":
                raise ValueError(
                    f"The guide {self.guide!r} returned actions {actions!r} (shape {actions.shape}, dtype {actions.dtype}), "
                    f"expected {n_envs} integers in {self.action_space}"
                )
            start, n = int(self.action_space.start), int(self.action_space.n)
            if n_envs > 0 and (actions.min() < start or actions.max() >= start + n):
                raise ValueError(
                    f"The guide {self.guide!r} returned actions {actions.tolist()} "
                    f"outside the action space {self.action_space}"
                )
            return actions.astype(np.int64)
        if isinstance(self.action_space, spaces.MultiDiscrete):
            actions = np.asarray(raw_actions)
            expected = (n_envs, *self.action_space.shape)
            if actions.shape != expected or not np.issubdtype(actions.dtype, np.integer):
                raise ValueError(
                    f"The guide {self.guide!r} returned actions of shape {actions.shape} and dtype {actions.dtype}, "
                    f"expected integers of shape {expected} for {n_envs} envs in {self.action_space}"
                )
            low, high = self.action_space.start, self.action_space.start + self.action_space.nvec
            if np.any((actions < low) | (actions >= high)):
                raise ValueError(
                    f"The guide {self.guide!r} returned actions {actions.tolist()} "
                    f"outside the action space {self.action_space}"
                )
            return actions.astype(np.int64)
        raise TypeError(f"sb3-jsrl supports Box, Discrete and MultiDiscrete action spaces, got {self.action_space}")


class PolicyForward:
    """
    A deterministic, non-recurrent SB3 policy as a batched function: the observation tensor, one forward pass under
    ``no_grad``, the actions in the env's range. That is what ``predict`` computes, without its per-call checks and
    its switch of every module to evaluation mode (done here only when the policy is in training mode).

    :param policy: the SB3 policy
    """

    def __init__(self, policy: BasePolicy) -> None:
        self.policy = policy

    @classmethod
    def of(cls, guide: Any) -> "PolicyForward | None":
        """
        :param guide: any guide
        :return: its forward pass, or ``None`` if the guide is not an SB3 model or policy that this fits (recurrent
            policies keep a state, algorithms such as DQN add exploration in their own ``predict``)
        """
        policy = guide.policy if isinstance(guide, BaseAlgorithm) else guide
        if not isinstance(policy, BasePolicy) or isinstance(policy, RecurrentActorCriticPolicy):
            return None
        return cls(policy)

    def __call__(self, observations: VecEnvObs) -> np.ndarray:
        """
        :param observations: a batch of observations
        :return: the policy's deterministic actions
        """
        policy = self.policy
        if policy.training:
            policy.set_training_mode(False)
        obs_tensor, _ = policy.obs_to_tensor(observations)  # type: ignore[arg-type]
        with th.no_grad():
            return env_actions(policy, policy_actions(policy, obs_tensor).cpu().numpy())
