"""Every access sb3-jsrl makes to private parts of Stable-Baselines3 and torch, in one place.

SB3 offers no public way to do these few things; each function says why it is needed, and tests/test_sb3_compat.py
checks each against the installed SB3 and torch, so an upgrade that moves one fails there first.
"""

from collections.abc import Iterable, Sequence
from operator import attrgetter
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs


def last_observations(model: BaseAlgorithm) -> VecEnvObs:
    """
    :param model: the learner, inside ``learn``
    :return: the observations its next rollout step acts on (``_setup_learn`` reset the env before callbacks start)
    """
    return model._last_obs  # type: ignore[return-value]


def last_episode_starts(model: BaseAlgorithm) -> np.ndarray | None:
    """
    :param model: the learner
    :return: per sub-env, whether its episode under way has not taken a step yet (``None`` before the first ``learn``)
    """
    starts = model._last_episode_starts
    return None if starts is None else np.asarray(starts, dtype=bool)


def mark_episodes_under_way(model: BaseAlgorithm) -> None:
    """
    At the end of ``learn``, mark the episodes under way as started: off-policy algorithms never update
    ``_last_episode_starts`` after the reset of ``_setup_learn``, so a later ``learn(reset_num_timesteps=False)``
    would otherwise show them as just begun (and a JSRL wrapper would jump-start them mid-episode). SB3's off-policy
    code does not read it; its next reset sets it again.

    :param model: an off-policy learner whose ``learn`` ends
    """
    if isinstance(model, OffPolicyAlgorithm) and model.env is not None:
        model._last_episode_starts = np.zeros(model.env.num_envs, dtype=bool)


def restart_rollout(model: BaseAlgorithm) -> None:
    """
    Reset the model's training env and make the next rollout start from the new episodes. ``set_env`` only discards
    the observations and the next ``_setup_learn`` (which has already run) would reset: this is the one place
    sb3-jsrl writes the learner's private rollout state.

    :param model: the learner, inside ``learn`` (from a callback's set-up on)
    """
    assert model.env is not None
    model._last_obs = model.env.reset()  # type: ignore[assignment]
    model._last_episode_starts = np.ones(model.env.num_envs, dtype=bool)
    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None and isinstance(model, OffPolicyAlgorithm):
        # Off-policy learners store unnormalised observations next to the normalised ones.
        model._last_original_obs = vec_normalize.get_original_obs()


def progress_remaining(model: BaseAlgorithm) -> float:
    """
    :param model: the learner, inside ``learn``
    :return: SB3's progress remaining, 1 at the start of ``learn`` to 0 at its end (what its schedules take)
    """
    return float(model._current_progress_remaining)


def record_episodes(model: BaseAlgorithm, infos: Sequence[dict[str, Any]]) -> None:
    """
    Put finished episodes into the model's public ``ep_info_buffer`` / ``ep_success_buffer`` (what SB3's logger
    averages into ``rollout/ep_rew_mean`` and ``rollout/success_rate``), as SB3 does for the episodes it sees.

    :param model: the learner, inside ``learn``
    :param infos: the final infos of the episodes, with the ``Monitor``'s ``"episode"`` entry
    """
    for info in infos:
        if "episode" in info and model.ep_info_buffer is not None:
            model.ep_info_buffer.append(info["episode"])
        if "is_success" in info and model.ep_success_buffer is not None:
            model.ep_success_buffer.append(info["is_success"])


def rollout_buffer_actions(callback_locals: dict[str, Any], model: BaseAlgorithm) -> np.ndarray:
    """
    :param callback_locals: a callback's ``locals`` in an off-policy ``collect_rollouts``
    :param model: the learner
    :return: the actions SB3 is about to store in the replay buffer (changed in place, they are what it stores)
    :raises RuntimeError: for a rollout loop that does not expose them
    """
    buffer_actions = callback_locals.get("buffer_actions")
    if buffer_actions is None:
        raise RuntimeError(
            f"{type(model).__name__}.collect_rollouts does not expose `buffer_actions` to callbacks, so "
            f"JSRLCallback cannot store the guide's actions in the replay buffer; this algorithm is not supported"
        )
    return buffer_actions  # type: ignore[no-any-return]


def policy_actions(policy: BasePolicy, observations: th.Tensor | dict[str, th.Tensor]) -> th.Tensor:
    """
    :param policy: an SB3 policy
    :param observations: a batch of observations as a tensor (``obs_to_tensor``)
    :return: its deterministic actions, without ``predict``'s per-call checks
    """
    return policy._predict(observations, deterministic=True)


def has_own_predict(policy: BasePolicy, base: type[BasePolicy]) -> bool:
    """
    :param policy: an SB3 policy
    :param base: an SB3 policy class
    :return: whether the policy's class overrides ``base``'s ``_predict``
    """
    return type(policy)._predict is not base._predict


def parameter_versions(parameters: Iterable[th.Tensor]) -> list[int]:
    """
    :param parameters: tensors
    :return: torch's count of in-place changes of each (it moves whenever an optimiser or ``load_state_dict`` writes)
    """
    # map and attrgetter: no Python frame per call, as a comprehension has (this runs on every guide step).
    return list(map(_version, parameters))


_version = attrgetter("_version")
