"""Evaluating the combined policy: the guide for the first h steps of each episode, the learner afterwards."""

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.type_aliases import PolicyPredictor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor, is_vecenv_wrapped

from sb3_jsrl.common.guides import GuideAdapter, GuideLike
from sb3_jsrl.common.jsrl_vec_env import JSRLVecEnvWrapper
from sb3_jsrl.common.schedules import GuideMeasurement

SUCCESS_KEYS = ("is_success", "success")


def evaluate_combined_policy(
    model: PolicyPredictor,
    env: gym.Env | VecEnv,
    guide: GuideLike | str,
    horizon: int,
    n_eval_episodes: int = 10,
    deterministic: bool = True,
    **kwargs: Any,
) -> tuple[float, float] | tuple[list[float], list[int]]:
    """
    SB3's ``evaluate_policy`` for the combined policy: in each episode the guide acts for the first ``horizon``
    steps and ``model`` afterwards. Wrap ``env`` in a ``Monitor`` for exact episode returns.

    :param model: the learner (anything with SB3's ``predict``)
    :param env: the evaluation environment (never the training env: evaluation resets it)
    :param guide: the guide (see :class:`~sb3_jsrl.JSRLVecEnvWrapper`)
    :param horizon: number of steps the guide takes at the start of each episode
    :param n_eval_episodes: number of episodes
    :param deterministic: whether the learner acts deterministically
    :param kwargs: further arguments of ``stable_baselines3.common.evaluation.evaluate_policy``
    :return: what ``evaluate_policy`` returns: mean and std of the returns, or the per-episode returns and lengths
        with ``return_episode_rewards=True``
    """
    combined_env = JSRLVecEnvWrapper(_as_vec_env(env), guide, horizon=horizon)
    return evaluate_policy(model, combined_env, n_eval_episodes=n_eval_episodes, deterministic=deterministic, **kwargs)


def evaluate_guide(
    guide: GuideLike | str, env: gym.Env | VecEnv, n_eval_episodes: int = 10, **kwargs: Any
) -> tuple[float, float] | tuple[list[float], list[int]]:
    """
    SB3's ``evaluate_policy`` for the guide alone (deterministic, as the guide acts in JSRL by default).

    :param guide: the guide (see :class:`~sb3_jsrl.JSRLVecEnvWrapper`)
    :param env: the evaluation environment
    :param n_eval_episodes: number of episodes
    :param kwargs: further arguments of ``stable_baselines3.common.evaluation.evaluate_policy``
    :return: what ``evaluate_policy`` returns
    """
    venv = _as_vec_env(env)
    return evaluate_policy(GuideAdapter(guide, venv), venv, n_eval_episodes=n_eval_episodes, **kwargs)


def measure_guide(eval_wrapper: JSRLVecEnvWrapper | None, n_episodes: int) -> GuideMeasurement:
    """
    The guide alone on the evaluation env: its returns (a stage rule's first reference) and mean episode length (H1).

    :param eval_wrapper: the evaluation env's JSRL wrapper (``None``: nothing to measure on)
    :param n_episodes: guide episodes (paper: 100)
    :return: the measurement (:meth:`GuideMeasurement.nothing` without an evaluation env)
    """
    if eval_wrapper is None:
        return GuideMeasurement.nothing()
    returns, lengths = evaluate_guide(
        eval_wrapper.guide_adapter, eval_wrapper.venv, n_eval_episodes=n_episodes, return_episode_rewards=True
    )
    return GuideMeasurement.of_episodes(returns, lengths)  # type: ignore[arg-type]


def check_training_returns_available(training_env: VecEnv) -> None:
    """
    :param training_env: the training env, when no eval_env is given
    :raises ValueError: without a ``Monitor`` to report the returns of training episodes
    """
    if not (is_vecenv_wrapped(training_env, VecMonitor) or training_env.env_is_wrapped(Monitor)[0]):
        raise ValueError(
            "Without eval_env, JSRLCallback judges the training episodes' returns, which needs a Monitor around "
            "the training env (make_vec_env adds one); pass eval_env=... or wrap the env in Monitor"
        )
    warnings.warn(
        "JSRLCallback has no eval_env: the schedule judges the returns of training episodes (stochastic "
        "learner, episodes that straddle a stage change). Pass eval_env=... for the paper's evaluation."
    )


def evaluate_with_success(
    model: PolicyPredictor, env: VecEnv, n_episodes: int, deterministic: bool = True
) -> tuple[list[float], list[bool] | None]:
    """
    :param model: anything with SB3's ``predict`` (a learner, a :class:`~sb3_jsrl.common.guides.GuideAdapter`)
    :param env: the evaluation env (``Monitor``-wrapped sub-envs for exact returns)
    :param n_episodes: number of episodes
    :param deterministic: passed to ``predict``
    :return: the episode returns, and per episode whether the final info said ``is_success`` / ``success`` (``None``
        if the env reports neither)
    """
    successes: list[bool] = []

    def record(local_vars: dict[str, Any], _globals: dict[str, Any]) -> None:
        if local_vars["done"]:
            info = local_vars["info"]
            for key in SUCCESS_KEYS:
                if key in info:
                    successes.append(bool(info[key]))
                    break

    returns, _ = evaluate_policy(
        model, env, n_eval_episodes=n_episodes, deterministic=deterministic, return_episode_rewards=True, callback=record
    )
    return list(map(float, returns)), successes if successes else None  # type: ignore[arg-type]


def evaluate_guide_success(
    guide: GuideLike | str, env: gym.Env, n_episodes: int, seed: int
) -> tuple[list[float], list[bool] | None]:
    """
    :param guide: the guide (see :class:`~sb3_jsrl.JSRLVecEnvWrapper`)
    :param env: the env (closed by the caller)
    :param n_episodes: number of episodes
    :param seed: seed of the first reset
    :return: what :func:`evaluate_with_success` returns for the guide alone
    """
    venv = DummyVecEnv([lambda: Monitor(env)])
    venv.seed(seed)
    return evaluate_with_success(GuideAdapter(guide, venv), venv, n_episodes)


def evaluation_summary(returns: list[float], successes: list[bool] | None) -> str:
    """
    :param returns: episode returns
    :param successes: per episode whether it succeeded, ``None`` if the env reports no success
    :return: e.g. ``"20 episodes: return 0.85 +/- 0.36, success 0.85 (17/20)"``
    """
    line = f"{len(returns)} episodes: return {np.mean(returns):.4g} +/- {np.std(returns):.4g}"
    if successes is None:
        return line + ", success: not reported by the env"
    return line + f", success {np.mean(successes):.2f} ({sum(successes)}/{len(successes)})"


def evaluation_line(guide: Any, env_id: str, env_kwargs: dict[str, Any], n_episodes: int, seed: int) -> str:
    """
    :param guide: anything with SB3's ``predict``
    :param env_id: gymnasium id of the env to evaluate in
    :param env_kwargs: its ``gymnasium.make`` keyword arguments
    :param n_episodes: number of episodes
    :param seed: seed of the first reset
    :return: the line the commands print, e.g. ``"guide on X-v0, 20 episodes: return ..., success 0.85 (17/20)"``
    """
    env = gym.make(env_id, **env_kwargs)
    try:
        returns, successes = evaluate_guide_success(guide, env, n_episodes, seed)
    finally:
        env.close()
    return f"guide on {env_id}, {evaluation_summary(returns, successes)}"


def _as_vec_env(env: gym.Env | VecEnv) -> VecEnv:
    return env if isinstance(env, VecEnv) else DummyVecEnv([lambda: env])
