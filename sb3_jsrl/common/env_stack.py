"""Where the JSRL wrapper sits in a VecEnv stack: placing it in the training and the evaluation env, taking it out
again, and telling envs apart."""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecEnv, VecEnvWrapper, VecMonitor, VecTransposeImage
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs

from sb3_jsrl.common.guides import GuideLike, check_spaces_match
from sb3_jsrl.common.jsrl_vec_env import JSRLVecEnvWrapper, find_jsrl_wrapper
from sb3_jsrl.common.roll_in import RollIn
from sb3_jsrl.common.sb3_compat import last_episode_starts, last_observations, restart_rollout

# Wrappers that change neither what the guide should see nor any statistics, so ours may go beneath them.
TRANSPARENT_WRAPPERS = (VecTransposeImage, VecMonitor, VecCheckNan)


def insert_jsrl_wrapper(
    venv: VecEnv, make_wrapper: Callable[[VecEnv], JSRLVecEnvWrapper], role: str
) -> tuple[VecEnv, JSRLVecEnvWrapper]:
    """
    Put a JSRL wrapper right above the base VecEnv, beneath transparent wrappers (such as the ``VecTransposeImage``
    SB3 adds for image observations), so the guide sees the env's raw observations.

    :param venv: the env stack
    :param make_wrapper: builds the JSRL wrapper around the base VecEnv
    :param role: "training" or "evaluation", for the error message
    :return: the new top of the stack and the JSRL wrapper
    """
    parent: VecEnvWrapper | None = None
    base = venv
    while isinstance(base, VecEnvWrapper):
        if not isinstance(base, TRANSPARENT_WRAPPERS):
            raise ValueError(
                f"The {role} env is wrapped in {type(base).__name__}, which sb3-jsrl cannot safely wrap on its own "
                f"(the guide must see the same observations in training and evaluation). Wrap both envs explicitly, "
                f"with JSRLVecEnvWrapper directly around the base VecEnv, e.g. "
                f"`VecNormalize(JSRLVecEnvWrapper(make_vec_env(...), guide))` for training and "
                f"`VecNormalize(JSRLVecEnvWrapper(make_vec_env(...), guide), training=False)` for evaluation, then "
                f"use JSRLCallback(eval_env=...) without a guide."
            )
        parent, base = base, base.venv
    wrapper = make_wrapper(base)
    if parent is None:
        return wrapper, wrapper
    parent.venv = wrapper
    return venv, wrapper


def remove_jsrl_wrapper(top: VecEnv, wrapper: JSRLVecEnvWrapper) -> VecEnv:
    """
    Undo :func:`insert_jsrl_wrapper`.

    :param top: the top of the stack
    :param wrapper: the JSRL wrapper in it
    :return: the top of the stack without the JSRL wrapper
    """
    if top is wrapper:
        return wrapper.venv
    parent = top
    while isinstance(parent, VecEnvWrapper) and parent.venv is not wrapper:
        parent = parent.venv
    if not isinstance(parent, VecEnvWrapper):
        raise ValueError("The JSRL wrapper to remove is not in this env stack")
    parent.venv = wrapper.venv
    return top


def observations_beneath(top: VecEnv, wrapper: VecEnv, observations: VecEnvObs) -> VecEnvObs:
    """
    :param top: the top of a stack of transparent wrappers
    :param wrapper: a VecEnv inside it
    :param observations: observations as ``top`` returns them
    :return: the same observations as ``wrapper`` returns them (channel-last images where ``VecTransposeImage``
        made them channel-first)
    """
    layers: list[VecEnv] = []
    venv = top
    while venv is not wrapper and isinstance(venv, VecEnvWrapper):
        layers.append(venv)
        venv = venv.venv
    for layer in layers:
        if isinstance(layer, VecTransposeImage):
            if isinstance(observations, dict):
                observations = {
                    key: np.transpose(value, (0, 2, 3, 1)) if key in layer.image_space_keys else value
                    for key, value in observations.items()
                }
            else:
                observations = np.transpose(observations, (0, 2, 3, 1))
    return observations


def _gym_envs(env: gym.Env | VecEnv) -> list[gym.Env]:
    """The unwrapped gymnasium envs of an env or of a VecEnv's sub-envs (empty where a VecEnv hides them)."""
    if isinstance(env, gym.Env):
        return [env.unwrapped]
    base = env.unwrapped
    return [sub_env.unwrapped for sub_env in base.envs] if isinstance(base, DummyVecEnv) else []


def is_same_env(env: gym.Env | VecEnv, training_env: VecEnv) -> bool:
    """
    :param env: an env or VecEnv, possibly wrapped (``Monitor``, ``DummyVecEnv``, VecEnv wrappers)
    :param training_env: the training VecEnv
    :return: whether stepping ``env`` would step (some of) the training env
    """
    if isinstance(env, VecEnv) and env.unwrapped is training_env.unwrapped:
        return True
    training = _gym_envs(training_env)
    return any(any(candidate is sub_env for sub_env in training) for candidate in _gym_envs(env))


def resolve_roll_in(model: BaseAlgorithm, roll_in: RollIn | None, warm_start: bool, offline_dataset: Any) -> RollIn:
    """
    :param model: the learner
    :param roll_in: the callback's ``roll_in`` (``None``: the training env's wrapper's, else the algorithm's default)
    :param warm_start: the callback's ``warm_start``
    :param offline_dataset: the callback's ``offline_dataset``
    :return: ``"visible"`` (off-policy default, the paper's) or ``"hidden"`` (on-policy default and only choice)
    :raises TypeError: for an algorithm that is neither on- nor off-policy
    :raises ValueError: for a visible roll-in, warm start or offline data with an on-policy learner
    """
    on_policy = isinstance(model, OnPolicyAlgorithm)
    if not (on_policy or isinstance(model, OffPolicyAlgorithm)):
        raise TypeError(f"JSRLCallback needs an SB3 on-policy or off-policy algorithm, got {type(model).__name__}")
    env = model.get_env()
    wrapper = None if env is None else find_jsrl_wrapper(env)
    if wrapper is not None and not wrapper.inserted_by_callback:
        if roll_in is not None and roll_in != wrapper.roll_in:
            raise ValueError(
                f"JSRLCallback(roll_in={roll_in!r}) but the training env's JSRLVecEnvWrapper has "
                f"roll_in={wrapper.roll_in!r}: give the mode to one of them, or the same to both"
            )
        roll_in = wrapper.roll_in
    elif roll_in is None:
        roll_in = "hidden" if on_policy else "visible"
    if on_policy and roll_in == "visible":
        raise ValueError(
            f"{type(model).__name__} is on-policy: its rollout buffer holds the policy's own actions and "
            f"log-probabilities, which visible guide steps would silently corrupt; use roll_in='hidden' "
            f"(JSRLCallback's default for on-policy learners, or JSRLVecEnvWrapper(..., roll_in='hidden'))"
        )
    if on_policy and (warm_start or offline_dataset is not None):
        raise ValueError(
            f"warm_start and offline_dataset need an off-policy learner (an actor or Q-network to copy into, a "
            f"replay buffer to mix into), got {type(model).__name__}"
        )
    return roll_in


def _without_stale_wrapper(venv: VecEnv) -> VecEnv:
    """:return: ``venv`` without a wrapper that a ``learn`` which ended with an exception left behind (it no longer acts)"""
    existing = find_jsrl_wrapper(venv)
    return venv if existing is None or not existing.inserted_by_callback else remove_jsrl_wrapper(venv, existing)


@dataclass
class TrainingWrapper:
    """The JSRL wrapper of the training env, and whether the callback inserted it (and so must take it out)."""

    wrapper: JSRLVecEnvWrapper
    inserted: bool

    @classmethod
    def place(
        cls, model: BaseAlgorithm, guide: GuideLike | str | None, deterministic_guide: bool, roll_in: RollIn
    ) -> "TrainingWrapper":
        """
        Use the training env's own wrapper, or insert one beneath SB3's transparent wrappers, where it takes over the
        episodes under way (those at their first step are jump-started).

        :param model: the learner
        :param guide: the callback's guide (``None``: the existing wrapper's)
        :param deterministic_guide: whether SB3 guides act deterministically
        :param roll_in: the roll-in of an inserted wrapper
        :return: the placement
        """
        env = model.get_env()
        assert env is not None
        cleaned = _without_stale_wrapper(env)
        if cleaned is not env:
            model.set_env(cleaned, force_reset=False)
        env = cleaned
        existing = find_jsrl_wrapper(env)
        if existing is not None:
            if guide is not None and guide is not existing.guide:
                raise ValueError(
                    "The training env already has a JSRLVecEnvWrapper with its own guide: pass the guide to the wrapper "
                    "or to JSRLCallback, not both"
                )
            return cls(existing, inserted=False)
        if guide is None:
            raise ValueError("JSRLCallback needs a guide: pass guide=..., or wrap the training env in JSRLVecEnvWrapper")
        top, wrapper = insert_jsrl_wrapper(
            env,
            lambda venv: JSRLVecEnvWrapper(
                venv, guide, deterministic_guide=deterministic_guide, seed=model.seed, roll_in=roll_in
            ),
            "training",
        )
        wrapper.inserted_by_callback = True
        if top is not env:
            model.set_env(top, force_reset=False)
        # learn() reset the env before callbacks start: adopt its episodes rather than resetting them again.
        starts = last_episode_starts(model)
        assert starts is not None
        wrapper.adopt_episodes(observations_beneath(top, wrapper, last_observations(model)), starts)
        return cls(wrapper, inserted=True)

    def start_hidden_roll_ins(self, model: BaseAlgorithm) -> bool:
        """
        With a hidden roll-in, episodes that ``learn`` started before the schedule was set start again, rolled in.

        :param model: the learner, inside ``learn``
        :return: whether they were restarted
        """
        starts = last_episode_starts(model)
        if self.wrapper.roll_in == "hidden" and (starts is None or starts.all()):
            restart_rollout(model)
            return True
        return False

    def remove(self, model: BaseAlgorithm) -> None:
        """Take an inserted wrapper out of the training env again (once: rl_zoo3 may end training twice)."""
        self.wrapper.record_with(None)
        if self.inserted:
            env = model.get_env()
            assert env is not None
            model.set_env(remove_jsrl_wrapper(env, self.wrapper), force_reset=False)
            self.inserted = False


@dataclass
class EvaluationWrapper:
    """
    The evaluation env as the callback uses it: the user's env with a JSRL wrapper of this run's guide (inserted for
    the run and taken out again, so the env the user gave is left as it was), or the user's own JSRL wrapper.
    """

    venv: VecEnv
    wrapper: JSRLVecEnvWrapper
    #: the user's VecEnv stack the wrapper was inserted into, if it was
    inserted_into: VecEnv | None

    @classmethod
    def place(cls, eval_env: gym.Env | VecEnv | str, model: BaseAlgorithm, guide: GuideLike) -> "EvaluationWrapper":
        """
        :param eval_env: the evaluation env, a VecEnv or a gymnasium env id (made with a ``Monitor``, as SB3 does)
        :param model: the learner (its training env must not be ``eval_env``, and its spaces must fit it)
        :param guide: this run's guide
        :return: the placement
        :raises ValueError: for the training env itself, or other spaces
        """
        training_env = model.get_env()
        assert training_env is not None
        if isinstance(eval_env, str):
            env_id = eval_env
            eval_env = DummyVecEnv([lambda: Monitor(gym.make(env_id))])
        if is_same_env(eval_env, training_env):
            raise ValueError(
                "eval_env is the training env: evaluating on it would reset training episodes midway and leave "
                "impossible transitions in the replay buffer; pass a separate env of the same kind"
            )
        given: VecEnv = eval_env if isinstance(eval_env, VecEnv) else DummyVecEnv([lambda: eval_env])  # type: ignore[list-item, return-value]
        check_spaces_match(given, training_env, "The evaluation env", "the training env")
        venv = _without_stale_wrapper(given)
        wrapper = find_jsrl_wrapper(venv)
        if wrapper is not None:
            return cls(venv, wrapper, None)
        top, wrapper = insert_jsrl_wrapper(venv, lambda base: JSRLVecEnvWrapper(base, guide), "evaluation")
        wrapper.inserted_by_callback = True
        return cls(top, wrapper, venv)

    def remove(self) -> None:
        """Take an inserted wrapper out of the user's evaluation env again (once)."""
        if self.inserted_into is not None:
            remove_jsrl_wrapper(self.venv, self.wrapper)
            self.inserted_into = None
