"""JSRLCallback: jump-start training of any SB3 off-policy algorithm with one added line."""

import math
import warnings
from collections.abc import Sequence
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    VecEnv,
    VecEnvWrapper,
    VecMonitor,
    is_vecenv_wrapped,
    sync_envs_normalization,
)

from sb3_jsrl.common.curriculum import Curriculum, check_horizons, check_stage_rule, stage_horizons
from sb3_jsrl.common.env_stack import base_vec_env, insert_jsrl_wrapper, remove_jsrl_wrapper
from sb3_jsrl.common.evaluation import evaluate_guide
from sb3_jsrl.common.guides import GuideLike
from sb3_jsrl.common.jsrl_vec_env import JSRLVecEnvWrapper, find_jsrl_wrapper

Strategy = Literal["curriculum", "random"]
STRATEGIES = ("curriculum", "random")


class JSRLCallback(BaseCallback):
    """
    Jump-Start RL (Uchendu et al. 2023) for SB3 off-policy algorithms: the guide takes the first ``h`` steps of every
    training episode, the learner the rest, and ``h`` shrinks along a curriculum (or is drawn at random per episode).

    Per step, the callback makes the replay buffer hold what was executed (the guide's action on guide steps, scaled
    to [-1, 1] for Box actions as SB3 stores them); every ``eval_freq`` environment steps it evaluates the combined
    policy (guide for ``h`` steps, then the deterministic learner) on ``eval_env`` and advances the curriculum
    stage by the rule of :class:`~sb3_jsrl.common.curriculum.Curriculum`. Its state lives on the model as JSON-safe
    ``model.jsrl_state``: it survives ``save``/``load``, and a new callback resumes it when training continues
    (``learn(..., reset_num_timesteps=False)``). The guide itself is never saved with the model.

    If the training env has no :class:`~sb3_jsrl.JSRLVecEnvWrapper`, the callback puts one beneath SB3's transparent
    wrappers for the duration of ``learn`` and removes it afterwards.

    :param guide: the guide policy (an SB3 model or policy, an ``EnvMethodGuide``, a callable ``obs -> actions`` or a
        guide spec string); ``None`` to use the guide of the ``JSRLVecEnvWrapper`` already in the training env
    :param eval_env: env for evaluating the combined policy (never the training env). Without it, the curriculum
        judges the returns of training episodes (the training env must then be wrapped in a ``Monitor``)
    :param strategy: ``"curriculum"`` (JSRL) or ``"random"`` (JSRL-Random: ``h`` drawn uniformly from the stage
        horizons, per sub-env and per episode)
    :param horizon: H1, the guide's task length; ``None`` estimates it as the guide's mean episode length over
        ``n_horizon_episodes`` episodes on ``eval_env``
    :param n_stages: number of curriculum stages n: ``h_k = H1 - k * H1 / n`` for ``k = 1 .. n``
    :param horizons: the stage horizons, used exactly as given (instead of ``horizon`` and ``n_stages``)
    :param eval_freq: evaluate every ``eval_freq`` environment steps (summed over sub-envs)
    :param n_eval_episodes: episodes per evaluation
    :param n_horizon_episodes: guide episodes used to estimate H1 (paper: 100)
    :param window: evaluations in the stage's moving average (paper: 3 for grasping, 5 for D4RL)
    :param tolerance: a stage is mastered when its moving average is within this fraction of the best moving average
    :param threshold: absolute moving average that masters a stage; replaces the relative rule when given
    :param deterministic_guide: whether SB3 guides act deterministically on their steps
    :param warm_start: copy the guide's (a ``BCGuide``) weights into the learner where the architectures match
    :param offline_dataset: a Minari dataset (id or ``MinariDataset``) kept in a second replay buffer
    :param offline_fraction: fraction of every training batch drawn from ``offline_dataset`` (paper: 0.25)
    :param verbose: 1 prints each evaluation and stage change
    """

    def __init__(
        self,
        guide: GuideLike | str | None = None,
        eval_env: gym.Env | VecEnv | None = None,
        strategy: Strategy = "curriculum",
        horizon: int | None = None,
        n_stages: int = 10,
        horizons: Sequence[int] | None = None,
        eval_freq: int = 10_000,
        n_eval_episodes: int = 10,
        n_horizon_episodes: int = 100,
        window: int = 3,
        tolerance: float = 0.05,
        threshold: float | None = None,
        deterministic_guide: bool = True,
        warm_start: bool = False,
        offline_dataset: Any = None,
        offline_fraction: float = 0.25,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        if strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {STRATEGIES}, got {strategy!r}")
        if horizon is not None and horizons is not None:
            raise ValueError("Give either horizon (with n_stages) or horizons, not both")
        if horizon is not None and (not isinstance(horizon, int) or horizon < 1):
            raise ValueError(f"horizon must be a positive whole number of steps, got {horizon!r}")
        for name, value in (("n_stages", n_stages), ("eval_freq", eval_freq), ("n_eval_episodes", n_eval_episodes)):
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive whole number, got {value!r}")
        check_stage_rule(window, tolerance)
        if not isinstance(n_horizon_episodes, int) or n_horizon_episodes < 1:
            raise ValueError(f"n_horizon_episodes must be a positive whole number, got {n_horizon_episodes!r}")
        if not 0.0 < offline_fraction < 1.0:
            raise ValueError(f"offline_fraction must be in (0, 1), got {offline_fraction}")
        self.guide = guide
        self.eval_env = eval_env
        self.strategy = strategy
        self.max_horizon = horizon
        self.n_stages = n_stages
        self.horizons = None if horizons is None else check_horizons(horizons)
        self.eval_freq = eval_freq
        self.n_eval_episodes = n_eval_episodes
        self.n_horizon_episodes = n_horizon_episodes
        self.window = window
        self.tolerance = tolerance
        self.threshold = threshold
        self.deterministic_guide = deterministic_guide
        self.warm_start = warm_start
        self.offline_dataset = offline_dataset
        self.offline_fraction = offline_fraction

    # --- set-up -------------------------------------------------------------------------------------------------

    def _init_callback(self) -> None:
        if not isinstance(self.model, OffPolicyAlgorithm):
            raise TypeError(
                f"JSRLCallback needs an off-policy algorithm (SAC, TD3, DDPG, DQN, QR-DQN, TQC, CrossQ), got "
                f"{type(self.model).__name__}: on-policy algorithms store the policy's own actions and log-probabilities, "
                f"which guide actions would silently corrupt"
            )
        self._inserted_parent: VecEnvWrapper | None = None
        self._inserted = False
        self.train_wrapper = self._setup_training_env()
        try:
            self._setup_run()
        except BaseException:
            # A refused set-up leaves the user's env as it was.
            self._remove_training_wrapper()
            raise

    def _setup_run(self) -> None:
        self.eval_wrapper = self._setup_eval_env()
        saved_state: dict[str, Any] | None = getattr(self.model, "jsrl_state", None)
        resuming = saved_state is not None and self._is_resuming()
        if saved_state is not None and resuming:
            if saved_state["strategy"] != self.strategy:
                raise ValueError(
                    f"The model was trained with strategy={saved_state['strategy']!r}; "
                    f"continue with the same strategy, or start a new run (reset_num_timesteps=True) for a new curriculum"
                )
            self.curriculum = Curriculum.from_dict(saved_state["curriculum"])
        else:
            self.curriculum = self._new_curriculum()
        if resuming and self.horizons is not None and self.horizons != self.curriculum.horizons:
            warnings.warn(
                f"Resuming the model's curriculum with horizons {self.curriculum.horizons} at stage "
                f"{self.curriculum.stage}; the horizons {self.horizons} given to JSRLCallback are not used"
            )
        self._apply_horizon()
        if self._inserted and self.model.num_timesteps == 0:
            # learn() reset the env before the wrapper was in it: start the episodes again, jump-started this time.
            self.model._last_obs = self.model.env.reset()  # type: ignore[assignment, union-attr]
        self._save_state()
        self._next_eval = (self.model.num_timesteps // self.eval_freq + 1) * self.eval_freq
        self._guide_steps = 0
        self._steps = 0
        self._training_returns: list[float] = []
        # The guide's weights go into a fresh learner only; the offline buffer is never saved, so it is always attached.
        if self.warm_start and not resuming:
            self._warm_start()
        if self.offline_dataset is not None:
            self._attach_offline_dataset()

    def _is_resuming(self) -> bool:
        """Whether this ``learn`` call continues the saved curriculum: it continues the model's timesteps."""
        return self.model.num_timesteps > 0

    def _setup_training_env(self) -> JSRLVecEnvWrapper:
        model = self.model
        assert model.env is not None
        wrapper = find_jsrl_wrapper(model.env)
        if wrapper is not None:
            if self.guide is not None and self.guide is not wrapper.guide.guide:
                raise ValueError(
                    "The training env already has a JSRLVecEnvWrapper with its own guide: pass the guide to the wrapper "
                    "or to JSRLCallback, not both"
                )
            self.guide = wrapper.guide.guide
            return wrapper
        if self.guide is None:
            raise ValueError("JSRLCallback needs a guide: pass guide=..., or wrap the training env in JSRLVecEnvWrapper")
        guide = self.guide
        model.env, wrapper, self._inserted_parent = insert_jsrl_wrapper(
            model.env,
            lambda venv: JSRLVecEnvWrapper(venv, guide, deterministic_guide=self.deterministic_guide, seed=model.seed),
            role="training",
        )
        self._inserted = True
        return wrapper

    def _setup_eval_env(self) -> JSRLVecEnvWrapper | None:
        if self.eval_env is None:
            if not (is_vecenv_wrapped(self.training_env, VecMonitor) or self.training_env.env_is_wrapped(Monitor)[0]):
                raise ValueError(
                    "Without eval_env, JSRLCallback judges the training episodes' returns, which needs a Monitor around "
                    "the training env (make_vec_env adds one); pass eval_env=... or wrap the env in Monitor"
                )
            warnings.warn(
                "JSRLCallback has no eval_env: the curriculum judges the returns of training episodes (stochastic "
                "learner, episodes that straddle a stage change). Pass eval_env=... for the paper's evaluation."
            )
            return None
        eval_env = self.eval_env
        training_base = base_vec_env(self.training_env)
        if (isinstance(eval_env, VecEnv) and base_vec_env(eval_env) is training_base) or (
            isinstance(training_base, DummyVecEnv) and any(env is eval_env for env in training_base.envs)
        ):
            raise ValueError(
                "eval_env is the training env: evaluating on it would reset training episodes midway and leave "
                "impossible transitions in the replay buffer; pass a separate env of the same kind"
            )
        guide = self.guide
        assert guide is not None
        venv: VecEnv = eval_env if isinstance(eval_env, VecEnv) else DummyVecEnv([lambda: eval_env])  # type: ignore[list-item, return-value]
        wrapper = find_jsrl_wrapper(venv)
        if wrapper is None:
            venv, wrapper, _ = insert_jsrl_wrapper(
                venv, lambda base: JSRLVecEnvWrapper(base, guide, deterministic_guide=True), role="evaluation"
            )
        self.eval_vec_env = venv
        return wrapper

    def _new_curriculum(self) -> Curriculum:
        """
        Horizons as given, or from H1 = the guide's mean episode length (paper, Section 5). The guide's own mean
        return is where the best moving average starts: the first stage is mastered only when the pair does about as
        well as the guide alone, not merely as well as an untrained learner did at its first evaluations.
        """
        if self.eval_wrapper is None:
            if self.horizons is None and self.max_horizon is None:
                raise ValueError("JSRLCallback needs horizon=..., horizons=... or an eval_env to measure the guide's episodes")
            guide_return, guide_length = -math.inf, math.nan
        else:
            returns, lengths = evaluate_guide(
                self.eval_wrapper.guide,
                self.eval_wrapper.venv,
                n_eval_episodes=self.n_horizon_episodes,
                return_episode_rewards=True,
            )
            guide_return, guide_length = float(np.mean(returns)), float(np.mean(lengths))
            if self.verbose >= 1:
                print(f"JSRL: the guide alone returns {guide_return:.3f} in {guide_length:.1f} steps on average")
        if self.horizons is not None:
            horizons = self.horizons
        else:
            max_horizon = self.max_horizon if self.max_horizon is not None else max(1, round(guide_length))
            horizons = stage_horizons(max_horizon, self.n_stages)
        return Curriculum(
            horizons,
            window=self.window,
            tolerance=self.tolerance,
            threshold=self.threshold,
            best_moving_average=guide_return,
        )

    def _warm_start(self) -> None:
        from sb3_jsrl.bc import BCGuide
        from sb3_jsrl.bc.warm_start import warm_start_actor

        guide = self.train_wrapper.guide.guide
        if not isinstance(guide, BCGuide):
            raise TypeError(f"warm_start=True copies the weights of a BCGuide, but the guide is a {type(guide).__name__}")
        assert isinstance(self.model, OffPolicyAlgorithm)
        warm_start_actor(self.model, guide)

    def _attach_offline_dataset(self) -> None:
        from sb3_jsrl.data.offline import attach_offline_dataset

        assert isinstance(self.model, OffPolicyAlgorithm)
        attach_offline_dataset(self.model, self.offline_dataset, fraction=self.offline_fraction)

    # --- the JSRL steps -----------------------------------------------------------------------------------------

    def _apply_horizon(self) -> None:
        """Curriculum: every new training episode uses the stage's horizon; random: each draws one of the horizons."""
        if self.strategy == "random":
            self.train_wrapper.random_horizons = self.curriculum.horizons
        else:
            self.train_wrapper.horizon = self.curriculum.horizon

    def _store_executed_actions(self) -> None:
        """Make the transition SB3 is about to store hold the guide's action on the guide's steps."""
        buffer_actions = self.locals.get("buffer_actions")
        if buffer_actions is None:
            raise RuntimeError(
                f"{type(self.model).__name__}.collect_rollouts does not expose `buffer_actions` to callbacks, so "
                f"JSRLCallback cannot store the guide's actions in the replay buffer; this algorithm is not supported"
            )
        for i, info in enumerate(self.locals["infos"]):
            if info.get("guide_acted"):
                self._guide_steps += 1
                action = info["executed_action"]
                if isinstance(self.model.action_space, spaces.Box):
                    action = self.model.policy.scale_action(action)
                buffer_actions[i] = action
        self._steps += len(buffer_actions)

    def _on_step(self) -> bool:
        self._store_executed_actions()
        if self.eval_wrapper is None:
            self._training_returns += [info["episode"]["r"] for info in self.locals["infos"] if "episode" in info]
        if self.num_timesteps >= self._next_eval:
            while self._next_eval <= self.num_timesteps:
                self._next_eval += self.eval_freq
            self._evaluate()
        return True

    def _evaluate(self) -> None:
        """Judge the stage (curriculum) or just report the learner alone (random), then log."""
        horizon = self.curriculum.horizon if self.strategy == "curriculum" else 0
        if self.eval_wrapper is None:
            if not self._training_returns:
                return
            mean_return = float(np.mean(self._training_returns))
            self._training_returns = []
        else:
            if self.model.get_vec_normalize_env() is not None:
                sync_envs_normalization(self.training_env, self.eval_vec_env)
            self.eval_wrapper.horizon = horizon
            mean, _ = evaluate_policy(self.model, self.eval_vec_env, n_eval_episodes=self.n_eval_episodes, deterministic=True)
            mean_return = float(mean)  # type: ignore[arg-type]
        advanced = self.curriculum.record(self.num_timesteps, mean_return, advance=self.strategy == "curriculum")
        if advanced:
            self._apply_horizon()
        if self._inserted and self.model.num_timesteps == 0:
            # learn() reset the env before the wrapper was in it: start the episodes again, jump-started this time.
            self.model._last_obs = self.model.env.reset()  # type: ignore[assignment, union-attr]
        self._save_state()
        self.logger.record("jsrl/eval_mean", mean_return)
        self.logger.record("jsrl/moving_average", self.curriculum.moving_average)
        self.logger.record("jsrl/best", self.curriculum.best_moving_average)
        self._record_horizon()
        self._guide_steps = self._steps = 0
        if self.verbose >= 1:
            change = f", stage {self.curriculum.stage} (h = {self.curriculum.horizon}) from now on" if advanced else ""
            print(f"JSRL {self.num_timesteps} steps: h = {horizon}, eval mean {mean_return:.3f}{change}")

    def _record_horizon(self) -> None:
        # The horizons of the episodes under way: a stage change reaches each sub-env at its next episode.
        self.logger.record("jsrl/horizon", float(np.mean(self.train_wrapper.episode_horizons)))
        self.logger.record("jsrl/stage", self.curriculum.stage)
        if self._steps > 0:
            self.logger.record("jsrl/guide_fraction", self._guide_steps / self._steps)

    def _on_rollout_end(self) -> None:
        self._record_horizon()

    # --- state --------------------------------------------------------------------------------------------------

    def _save_state(self) -> None:
        self.model.jsrl_state = {"strategy": self.strategy, "curriculum": self.curriculum.to_dict()}  # type: ignore[attr-defined]

    def _remove_training_wrapper(self) -> None:
        # rl_zoo3 may call on_training_end twice; the wrapper only comes out once.
        if self._inserted:
            assert self.model.env is not None
            self.model.env = remove_jsrl_wrapper(self.model.env, self.train_wrapper, self._inserted_parent)
            self._inserted = False

    def _on_training_end(self) -> None:
        self._remove_training_wrapper()
        self._save_state()
