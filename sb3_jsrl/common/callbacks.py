"""JSRLCallback: jump-start training of any SB3 algorithm, off-policy or on-policy, with one added line."""

import warnings
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecEnv, sync_envs_normalization

from sb3_jsrl.common import extensions
from sb3_jsrl.common.curriculum import Curriculum, Judgement, check_fraction, check_horizon, check_horizons, check_stage_rule
from sb3_jsrl.common.guides import GuideLike
from sb3_jsrl.common.jsrl_setup import (
    STRATEGIES,
    GuideMeasurement,
    Strategy,
    TrainingWrapper,
    check_training_returns_available,
    evaluation_env,
    new_curriculum,
    resolve_roll_in,
    resumed_curriculum,
)
from sb3_jsrl.common.jsrl_vec_env import JSRLVecEnvWrapper
from sb3_jsrl.common.reporting import CurriculumReport
from sb3_jsrl.common.roll_in import RollIn, check_roll_in


class JSRLCallback(BaseCallback):
    """
    Jump-Start RL (Uchendu et al. 2023, Algorithm 1) for SB3 algorithms: the guide takes the first ``h`` steps of
    every training episode, the learner the rest, and ``h`` shrinks along a curriculum (or is drawn at random per
    episode).

    With the visible roll-in (off-policy default, the paper's), per step the replay buffer is made to hold what was
    executed (the guide's action on guide steps, scaled to [-1, 1] for Box actions as SB3 stores them). With the
    hidden roll-in (on-policy learners: PPO, A2C, RecurrentPPO, MaskablePPO) the guide's steps run inside the
    sub-envs before the learner sees each episode, so its rollout buffer holds only its own steps.

    Every ``eval_freq`` environment steps the combined policy (guide for
    ``h`` steps, then the deterministic learner) is evaluated on ``eval_env`` and the curriculum
    (:class:`~sb3_jsrl.common.curriculum.Curriculum`) decides whether the stage advances. The state lives on the
    model as JSON-safe ``model.jsrl_state``: it survives ``save``/``load``, and a new callback resumes it when
    training continues (``learn(..., reset_num_timesteps=False)``). The guide itself is never saved with the model.

    If the training env has no :class:`~sb3_jsrl.JSRLVecEnvWrapper`, the callback puts one beneath SB3's transparent
    wrappers for the duration of ``learn`` and removes it afterwards.

    :param guide: the guide policy (an SB3 model or policy, an ``EnvMethodGuide``, a callable ``obs -> actions`` or a
        guide spec string); ``None`` to use the guide of the ``JSRLVecEnvWrapper`` already in the training env
    :param eval_env: env (or gymnasium env id) for evaluating the combined policy, never the training env. Without
        it, the curriculum judges the returns of training episodes (the training env must have a ``Monitor``) and
        needs ``max_horizon`` or ``horizons``
    :param strategy: ``"curriculum"`` (JSRL) or ``"random"`` (JSRL-Random: ``h`` drawn uniformly from the stage
        horizons, per sub-env and per episode)
    :param max_horizon: H1, the guide's task length; ``None`` measures it as the guide's mean episode length over
        ``n_horizon_episodes`` episodes on ``eval_env``
    :param n_stages: number of curriculum stages n: ``h_k = H1 - k * H1 / n`` for ``k = 1 .. n``
    :param horizons: the stage horizons, used exactly as given (instead of ``max_horizon`` and ``n_stages``)
    :param eval_freq: evaluate every ``eval_freq`` environment steps (summed over sub-envs)
    :param n_eval_episodes: episodes per evaluation
    :param n_horizon_episodes: guide episodes used to measure H1 and the guide's return (paper: 100)
    :param window: evaluations in the stage's moving average (paper: 3 for grasping, 5 for D4RL)
    :param tolerance: a stage is mastered when its moving average is within this fraction of the best moving average
    :param threshold: absolute moving average that masters a stage; replaces the relative rule when given
    :param best_from_guide: start the best moving average from the guide's own mean return, so the first stage must be
        done about as well as the guide does it; ``False`` starts it from the first stage's own first moving average,
        which passes that stage as soon as its window is full
    :param deterministic_guide: whether SB3 guides act deterministically on their steps
    :param warm_start: copy the guide's (a ``BCGuide``) weights into the learner where the architectures match
    :param offline_dataset: a Minari dataset (id or ``MinariDataset``) mixed into every batch
    :param offline_fraction: fraction of every training batch drawn from ``offline_dataset`` (paper: 0.25)
    :param roll_in: ``"visible"`` (guide steps stored in the replay buffer with the guide's actions) or ``"hidden"``
        (the guide's steps are part of the start-state distribution and never reach the learner's buffer; the only
        choice for on-policy learners); ``None``: the training env's ``JSRLVecEnvWrapper``'s, else the algorithm's default
    :param horizon: deprecated name of ``max_horizon``
    :param verbose: 0 silent; 1 (default) a summary at the start and end of ``learn`` and a line per evaluation
    """

    train_wrapper: JSRLVecEnvWrapper
    eval_wrapper: JSRLVecEnvWrapper | None
    eval_vec_env: VecEnv
    curriculum: Curriculum
    guide_measurement: GuideMeasurement | None
    _next_eval: int
    _training_returns: list[float]
    _guide_steps: int
    _steps: int

    def __init__(
        self,
        guide: GuideLike | str | None = None,
        eval_env: gym.Env | VecEnv | str | None = None,
        strategy: Strategy = "curriculum",
        max_horizon: int | None = None,
        n_stages: int = 10,
        horizons: Sequence[int] | None = None,
        eval_freq: int = 10_000,
        n_eval_episodes: int = 10,
        n_horizon_episodes: int = 100,
        window: int = 3,
        tolerance: float = 0.05,
        threshold: float | None = None,
        best_from_guide: bool = True,
        deterministic_guide: bool = True,
        warm_start: bool = False,
        offline_dataset: Any = None,
        offline_fraction: float = 0.25,
        roll_in: RollIn | None = None,
        horizon: int | None = None,
        verbose: int = 1,
    ) -> None:
        super().__init__(verbose)
        if horizon is not None:
            warnings.warn("JSRLCallback(horizon=...) is now max_horizon=... (H1)", DeprecationWarning, stacklevel=2)
            if max_horizon is not None:
                raise ValueError("Give max_horizon only (horizon is its deprecated name)")
            max_horizon = horizon
        if strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {STRATEGIES}, got {strategy!r}")
        if max_horizon is not None and horizons is not None:
            raise ValueError("Give either max_horizon (with n_stages) or horizons, not both")
        if max_horizon is not None and check_horizon(max_horizon, "max_horizon") < 1:
            raise ValueError(f"max_horizon must be a positive whole number of steps, got {max_horizon!r}")
        for name, value in (("n_stages", n_stages), ("eval_freq", eval_freq), ("n_eval_episodes", n_eval_episodes)):
            if check_horizon(value, name) < 1:
                raise ValueError(f"{name} must be a positive whole number, got {value!r}")
        if check_horizon(n_horizon_episodes, "n_horizon_episodes") < 1:
            raise ValueError(f"n_horizon_episodes must be a positive whole number, got {n_horizon_episodes!r}")
        check_stage_rule(window, tolerance, threshold)
        if not isinstance(best_from_guide, bool):
            raise TypeError(f"best_from_guide must be True or False, got {best_from_guide!r}")
        check_fraction(offline_fraction, "offline_fraction")
        self.guide = guide
        self.eval_env = eval_env
        self.strategy = strategy
        self.max_horizon = None if max_horizon is None else int(max_horizon)
        self.n_stages = int(n_stages)
        self.horizons = None if horizons is None else check_horizons(horizons)
        self.eval_freq = int(eval_freq)
        self.n_eval_episodes = int(n_eval_episodes)
        self.n_horizon_episodes = int(n_horizon_episodes)
        self.window = window
        self.tolerance = tolerance
        self.threshold = threshold
        self.best_from_guide = best_from_guide
        self.deterministic_guide = deterministic_guide
        self.warm_start = warm_start
        self.offline_dataset = offline_dataset
        self.offline_fraction = offline_fraction
        self.roll_in: RollIn | None = None if roll_in is None else check_roll_in(roll_in)

    # --- Algorithm 1: per step, store the executed action; every eval_freq steps, evaluate and judge the stage ----

    def _on_step(self) -> bool:
        if self.roll_in == "hidden":
            self._report_roll_in_episodes()
        else:
            self._store_executed_actions()
        self._step_permit = True
        if self.eval_wrapper is None:
            self._training_returns += [info["episode"]["r"] for info in self.locals["infos"] if "episode" in info]
        if self.num_timesteps >= self._next_eval:
            while self._next_eval <= self.num_timesteps:
                self._next_eval += self.eval_freq
            self._evaluate_and_judge()
        return True

    def _store_executed_actions(self) -> None:
        """Make the transition SB3 is about to store hold the guide's action on the guide's steps."""
        buffer_actions = self.locals.get("buffer_actions")
        if buffer_actions is None:
            raise RuntimeError(
                f"{type(self.model).__name__}.collect_rollouts does not expose `buffer_actions` to callbacks, so "
                f"JSRLCallback cannot store the guide's actions in the replay buffer; this algorithm is not supported"
            )
        self._steps += len(buffer_actions)
        if not self.train_wrapper.guide_acted:
            return
        for i, info in enumerate(self.locals["infos"]):
            if info.get("guide_acted"):
                self._guide_steps += 1
                action = info["executed_action"]
                if self._box_actions:
                    action = self.model.policy.scale_action(action)
                buffer_actions[i] = action

    def _report_roll_in_episodes(self) -> None:
        """Hidden roll-in: nothing to rewrite in the buffer; episodes that ended during a roll-in reach SB3's logs."""
        ended = [episode for info in self.locals["infos"] for episode in info.get("roll_in_episodes", ())]
        if ended:
            self.model._update_info_buffer(ended, np.ones(len(ended), dtype=bool))
            if self.eval_wrapper is None:
                self._training_returns += [info["episode"]["r"] for info in ended if "episode" in info]
        self._steps += len(self.locals["infos"])

    def _evaluate_and_judge(self) -> None:
        """Judge the stage (curriculum) or just record the learner alone (random), then report."""
        horizon = self.curriculum.horizon if self.strategy == "curriculum" else 0
        mean_return = self._evaluate(horizon)
        if mean_return is None:
            return
        judgement = self.curriculum.judge(self.num_timesteps, mean_return, advance=self.strategy == "curriculum")
        if judgement.advanced:
            self._apply_horizon()
        self._save_state()
        self._log_evaluation(horizon, mean_return, judgement)

    def _evaluate(self, horizon: int) -> float | None:
        """:return: the combined policy's mean return on ``eval_env`` (or of the training episodes since the last time)"""
        if self.eval_wrapper is None:
            if not self._training_returns:
                return None
            mean_return = float(np.mean(self._training_returns))
            self._training_returns = []
            return mean_return
        if self.model.get_vec_normalize_env() is not None:
            sync_envs_normalization(self.training_env, self.eval_vec_env)
        self.eval_wrapper.horizon = horizon
        mean, _ = evaluate_policy(self.model, self.eval_vec_env, n_eval_episodes=self.n_eval_episodes, deterministic=True)
        return float(mean)  # type: ignore[arg-type]

    def _apply_horizon(self) -> None:
        """Curriculum: every new training episode uses the stage's horizon; random: each draws one of the horizons."""
        if self.strategy == "random":
            self.train_wrapper.random_horizons = self.curriculum.horizons
        else:
            self.train_wrapper.horizon = self.curriculum.horizon

    # --- set-up: the wrapper in the training env, the evaluation env, the curriculum, warm start, offline data -----

    def _init_callback(self) -> None:
        self.roll_in = resolve_roll_in(self.model, self.roll_in, self.warm_start, self.offline_dataset)
        self._placement = TrainingWrapper.place(self.model, self.guide, self.deterministic_guide, self.roll_in)
        try:
            self._set_up_run()
        except BaseException:
            # A refused set-up leaves the user's env as it was.
            self._placement.remove(self.model)
            raise
        self._learn_start_time = self.model.start_time
        self._box_actions = isinstance(self.model.action_space, spaces.Box)
        self._step_permit = False
        self.train_wrapper.record_with(self._permits_step)

    def _set_up_run(self) -> None:
        self.train_wrapper = self._placement.wrapper
        self.guide = self.train_wrapper.guide
        self.eval_wrapper = None
        if self.eval_env is None:
            check_training_returns_available(self.training_env)
        else:
            self.eval_vec_env, self.eval_wrapper = evaluation_env(self.eval_env, self.model, self.guide)
        saved_state: dict[str, Any] | None = getattr(self.model, "jsrl_state", None)
        resuming = saved_state is not None and self._is_resuming()
        if saved_state is not None and resuming:
            self.curriculum = resumed_curriculum(saved_state, self.strategy, self.horizons)
            if saved_state.get("roll_in", "visible") != self.roll_in:
                raise ValueError(
                    f"The model was trained with roll_in={saved_state.get('roll_in', 'visible')!r}; continue with the "
                    f"same roll-in, or start a new run (reset_num_timesteps=True)"
                )
            self.guide_measurement = None
        else:
            self.guide_measurement = GuideMeasurement.run(self.eval_wrapper, self.n_horizon_episodes)
            self.curriculum = new_curriculum(
                self.guide_measurement,
                self.max_horizon,
                self.n_stages,
                self.horizons,
                self.window,
                self.tolerance,
                self.threshold,
                self.best_from_guide,
            )
        self._guide_steps_before = int(saved_state.get("guide_steps", 0)) if saved_state is not None and resuming else 0
        self._wrapper_guide_steps_at_start = self.train_wrapper.guide_steps
        self._apply_horizon()
        self._placement.start_hidden_roll_ins(self.model)
        self._save_state()
        self._next_eval = (self.model.num_timesteps // self.eval_freq + 1) * self.eval_freq
        self._guide_steps = 0
        self._steps = 0
        self._window_guide_steps_start = self._total_guide_steps()
        self._training_returns = []
        self._report = CurriculumReport(self.curriculum, self.strategy, self.verbose)
        # The guide's weights go into a fresh learner only; the offline data is never saved, so it is always attached.
        if self.warm_start and not resuming:
            extensions.call("warm_start", "JSRLCallback(warm_start=True)", self.model, self.guide)
        if self.offline_dataset is not None:
            self._attach_offline_dataset()

    def _attach_offline_dataset(self) -> None:
        buffer = self.model.replay_buffer  # type: ignore[attr-defined]
        if getattr(buffer, "offline_dataset_id", None) is not None:
            return  # mixed already (learn() called again on the same model)
        extensions.call(
            "offline_data", "JSRLCallback(offline_dataset=...)", self.model, self.offline_dataset, self.offline_fraction
        )

    def _is_resuming(self) -> bool:
        """Whether this ``learn`` call continues the saved curriculum: it continues the model's timesteps."""
        return self.model.num_timesteps > 0

    def _on_training_start(self) -> None:
        total = int(self.locals.get("total_timesteps", 0))
        if self._next_eval > total:
            warnings.warn(
                f"JSRLCallback evaluates first at {self._next_eval} steps, after this learn() ends ({total} steps): the "
                f"curriculum will not advance. Lower eval_freq (now {self.eval_freq})"
            )
        measurement = self.guide_measurement
        # Each stage is judged on a full window of its own evaluations: a short learn() ends mid-curriculum.
        last_stage_at = self._next_eval + (self.curriculum.evaluations_to_finish - 1) * self.eval_freq
        self._report.start(
            None if measurement is None else measurement.mean_return,
            None if measurement is None else measurement.mean_length,
            self.model.num_timesteps,
            last_stage_at,
            total,
        )

    # --- only steps that this callback will store may be taken by the guide ----------------------------------------

    def _permits_step(self) -> bool:
        # start_time is set by every learn(): a later learn() without this callback gets no guide steps.
        permitted = self._step_permit and self.model.start_time == self._learn_start_time
        self._step_permit = False
        return permitted

    def _on_rollout_start(self) -> None:
        self._step_permit = True

    def _on_rollout_end(self) -> None:
        self._step_permit = False
        self._record_horizon()

    # --- state, logging --------------------------------------------------------------------------------------------

    def _total_guide_steps(self) -> int:
        """Guide steps of the whole run, earlier ``learn`` calls of a resumed run included."""
        return self._guide_steps_before + self.train_wrapper.guide_steps - self._wrapper_guide_steps_at_start

    @property
    def env_steps(self) -> int:
        """
        Environment steps of the run so far, the guide's included: ``num_timesteps`` counts only the steps the learner
        saw, which with a hidden roll-in leaves the guide's out.
        """
        return self.model.num_timesteps + (self._total_guide_steps() if self.roll_in == "hidden" else 0)

    def _save_state(self) -> None:
        self.model.jsrl_state = {  # type: ignore[attr-defined]
            "strategy": self.strategy,
            "curriculum": self.curriculum.to_dict(),
            "roll_in": self.roll_in,
            "guide_steps": self._total_guide_steps(),
        }

    def _log_evaluation(self, horizon: int, mean_return: float, judgement: Judgement) -> None:
        self.logger.record("jsrl/eval_mean", mean_return)
        # The judged stage's: nan while its window of evaluations is not yet full.
        self.logger.record("jsrl/moving_average", judgement.moving_average)
        if np.isfinite(judgement.target):
            self.logger.record("jsrl/target", judgement.target)
        self.logger.record("jsrl/best", self.curriculum.best_moving_average)
        self._record_horizon()
        self._guide_steps = self._steps = 0
        self._window_guide_steps_start = self._total_guide_steps()
        self._report.evaluation(self.num_timesteps, horizon, mean_return, judgement)

    def _record_horizon(self) -> None:
        # The horizons of the episodes under way: a stage change reaches each sub-env at its next episode.
        horizons = self.train_wrapper.episode_horizons.tolist()
        self.logger.record("jsrl/horizon", sum(horizons) / len(horizons))
        self.logger.record("jsrl/stage", self.curriculum.stage)
        guide_steps = self._total_guide_steps()
        self.logger.record("jsrl/guide_steps", guide_steps)
        self.logger.record("jsrl/env_steps", self.env_steps)
        if self.roll_in == "hidden":
            window_guide_steps = guide_steps - self._window_guide_steps_start
            if self._steps + window_guide_steps > 0:
                self.logger.record("jsrl/guide_fraction", window_guide_steps / (self._steps + window_guide_steps))
        elif self._steps > 0:
            self.logger.record("jsrl/guide_fraction", self._guide_steps / self._steps)

    def _on_training_end(self) -> None:
        self._placement.remove(self.model)
        self._save_state()
        self._report.end(self.num_timesteps)
