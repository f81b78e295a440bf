"""JSRLCallback: jump-start training of any SB3 algorithm, off-policy or on-policy, with one added line."""

import math
import warnings
from collections.abc import Sequence
from typing import Any, Literal, get_args

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecEnv, sync_envs_normalization

from sb3_jsrl.common import extensions
from sb3_jsrl.common.env_stack import EvaluationWrapper, TrainingWrapper, resolve_roll_in
from sb3_jsrl.common.evaluation import check_training_returns_available, measure_guide
from sb3_jsrl.common.guides import GuideLike
from sb3_jsrl.common.jsrl_state import check_jsrl_state, resume_schedule
from sb3_jsrl.common.jsrl_vec_env import JSRLVecEnvWrapper
from sb3_jsrl.common.reporting import CurriculumReport, budget, json_number
from sb3_jsrl.common.roll_in import RollIn, check_roll_in
from sb3_jsrl.common.sb3_compat import (
    mark_episodes_under_way,
    progress_remaining,
    record_episodes,
    rollout_buffer_actions,
)
from sb3_jsrl.common.schedules import Curriculum, GuideMeasurement, RandomHorizons, RunClock, Schedule
from sb3_jsrl.common.stage_rules import MovingAverageRule, StageVerdict
from sb3_jsrl.common.step_permit import StepPermit
from sb3_jsrl.common.validation import check_bool, check_count, check_fraction, check_horizons

Strategy = Literal["curriculum", "random"]
STRATEGIES: tuple[str, ...] = get_args(Strategy)


def schedule_from_options(
    strategy: str | None,
    max_horizon: int | None,
    n_stages: int | None,
    horizons: Sequence[int] | None,
    rule_options: dict[str, Any],
) -> Schedule:
    """
    The callback's shorthands: ``strategy="curriculum"`` builds a :class:`Curriculum` (with the paper's
    :class:`MovingAverageRule` when any of its options is given, else the default rule), ``"random"`` a
    :class:`RandomHorizons`.

    :param strategy: ``"curriculum"`` (default) or ``"random"``
    :param max_horizon: H1, if given
    :param n_stages: n, if given (default 10)
    :param horizons: the stage horizons, if given
    :param rule_options: the moving-average rule's options that were given (``window``, ``tolerance``, ...)
    :return: the schedule
    """
    n = 10 if n_stages is None else n_stages
    if strategy == "random":
        if rule_options:
            raise ValueError(f"strategy='random' judges no stage: {sorted(rule_options)} would not be used")
        return RandomHorizons(horizons, max_horizon, n)
    rule = MovingAverageRule(**rule_options) if rule_options else None
    return Curriculum(horizons, max_horizon, n, rule=rule)


class JSRLCallback(BaseCallback):
    """
    Jump-Start RL (Uchendu et al. 2023, Algorithm 1) for SB3 algorithms: the guide takes the first ``h`` steps of
    training episodes, the learner the rest, and a schedule (:mod:`sb3_jsrl.schedules`) decides ``h``: by default the
    paper's curriculum, whose ``h`` shrinks stage by stage as the combined policy passes its stage rule.

    With the visible roll-in (off-policy default, the paper's), per step the replay buffer is made to hold what was
    executed (the guide's action on guide steps, scaled to [-1, 1] for Box actions as SB3 stores them). With the
    hidden roll-in (on-policy learners: PPO, A2C, RecurrentPPO, MaskablePPO) the guide's steps run inside the
    sub-envs before the learner sees each episode, so its rollout buffer holds only its own steps.

    Every ``eval_freq`` environment steps the combined policy (the guide for the schedule's evaluation ``h``, then the
    learner) is evaluated on ``eval_env`` and the schedule hears the per-episode returns. ``eval_freq`` counts
    ``num_timesteps``, the steps summed over sub-envs, where SB3's ``EvalCallback`` counts calls (``eval_freq=1000``
    with 8 sub-envs evaluates every 8000 steps there and every 1000 here); with a hidden roll-in ``num_timesteps``
    leaves the guide's steps out. The state lives on the model as JSON-safe ``model.jsrl_state``: it survives
    ``save``/``load``, and a new callback resumes it when training continues (``learn(..., reset_num_timesteps=False)``).
    The guide itself is never saved with the model.

    If the training env has no :class:`~sb3_jsrl.JSRLVecEnvWrapper`, the callback puts one beneath SB3's transparent
    wrappers for the duration of ``learn`` and removes it afterwards; the same for the evaluation env. The callback's
    arguments are never changed by a run, so one callback can serve several.

    :param guide: the guide policy (an SB3 model or policy, an ``EnvMethodGuide``, a callable ``obs -> actions`` or a
        guide spec string); ``None`` to use the guide of the ``JSRLVecEnvWrapper`` already in the training env
    :param eval_env: env (a gymnasium env, a VecEnv or a gymnasium env id) for evaluating the combined policy, never
        the training env. Without it, the schedule hears the returns of training episodes (the training env must have
        a ``Monitor``), and H1 must be given (``max_horizon`` or ``horizons``)
    :param strategy: shorthand for a schedule: ``"curriculum"`` (JSRL, :class:`~sb3_jsrl.schedules.Curriculum`) or
        ``"random"`` (JSRL-Random, :class:`~sb3_jsrl.schedules.RandomHorizons`)
    :param max_horizon: H1, the guide's task length; ``None`` measures it as the guide's mean episode length over
        ``n_guide_episodes`` episodes on ``eval_env``
    :param n_stages: number of curriculum stages n: ``h_k = H1 - k * H1 / n`` for ``k = 1 .. n`` (default 10)
    :param horizons: the stage horizons, used exactly as given (instead of ``max_horizon`` and ``n_stages``)
    :param eval_freq: evaluate every ``eval_freq`` of ``num_timesteps`` (steps summed over sub-envs, see above)
    :param n_eval_episodes: episodes per evaluation
    :param n_guide_episodes: guide episodes that measure H1 and the guide's returns (paper: 100)
    :param window: shorthand for ``Curriculum(rule=MovingAverageRule(window=...))``, the paper's rule
    :param tolerance: the same for ``MovingAverageRule``'s ``tolerance``
    :param threshold: the same for ``MovingAverageRule``'s ``threshold``
    :param best_from_guide: the same for ``MovingAverageRule``'s ``best_from_guide``
    :param deterministic_guide: whether SB3 guides act deterministically on their steps
    :param warm_start: copy the guide's (a ``BCGuide``) weights into the learner where the architectures match
    :param offline_dataset: a Minari dataset (id or ``MinariDataset``) mixed into every batch
    :param offline_fraction: fraction of every training batch drawn from ``offline_dataset`` (paper: 0.25)
    :param roll_in: ``"visible"`` (guide steps stored in the replay buffer with the guide's actions) or ``"hidden"``
        (the guide's steps are part of the start-state distribution and never reach the learner's buffer; the only
        choice for on-policy learners); ``None``: the training env's ``JSRLVecEnvWrapper``'s, else the algorithm's default
    :param schedule: the roll-in schedule (:mod:`sb3_jsrl.schedules`); instead of ``strategy``, ``max_horizon``,
        ``n_stages``, ``horizons`` and the rule's options, which it does not take beside it
    :param deterministic: whether the learner acts deterministically in evaluations (as in SB3's ``EvalCallback``)
    :param horizon: deprecated name of ``max_horizon``
    :param n_horizon_episodes: deprecated name of ``n_guide_episodes``
    :param verbose: 0 silent; 1 (default) a summary at the start and end of ``learn`` and a line per evaluation
    """

    train_wrapper: JSRLVecEnvWrapper
    eval_wrapper: JSRLVecEnvWrapper | None
    guide_measurement: GuideMeasurement | None
    _evaluation: EvaluationWrapper | None
    _permit: StepPermit
    _evaluations: list[dict[str, Any]]
    _next_eval: int
    _training_returns: list[float]
    _window_start: tuple[int, int]

    def __init__(
        self,
        guide: GuideLike | str | None = None,
        eval_env: gym.Env | VecEnv | str | None = None,
        strategy: Strategy | None = None,
        max_horizon: int | None = None,
        n_stages: int | None = None,
        horizons: Sequence[int] | None = None,
        eval_freq: int = 10_000,
        n_eval_episodes: int = 10,
        n_guide_episodes: int = 100,
        window: int | None = None,
        tolerance: float | None = None,
        threshold: float | None = None,
        best_from_guide: bool | None = None,
        deterministic_guide: bool = True,
        warm_start: bool = False,
        offline_dataset: Any = None,
        offline_fraction: float = 0.25,
        roll_in: RollIn | None = None,
        *,
        schedule: Schedule | None = None,
        deterministic: bool = True,
        horizon: int | None = None,
        n_horizon_episodes: int | None = None,
        verbose: int = 1,
    ) -> None:
        super().__init__(verbose)
        if horizon is not None:
            warnings.warn("JSRLCallback(horizon=...) is now max_horizon=... (H1)", DeprecationWarning, stacklevel=2)
            if max_horizon is not None:
                raise ValueError("Give max_horizon only (horizon is its deprecated name)")
            max_horizon = horizon
        if n_horizon_episodes is not None:
            warnings.warn("JSRLCallback(n_horizon_episodes=...) is now n_guide_episodes=...", DeprecationWarning, stacklevel=2)
            n_guide_episodes = n_horizon_episodes
        if eval_env is not None and not isinstance(eval_env, (gym.Env, VecEnv, str)):
            raise TypeError(
                f"eval_env must be a gymnasium Env, a VecEnv or a gymnasium env id, got {type(eval_env).__name__} "
                f"{eval_env!r}"
            )
        if strategy is not None and strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {STRATEGIES}, got {strategy!r}")
        rule_options = {
            name: value
            for name, value in (
                ("window", window),
                ("tolerance", tolerance),
                ("threshold", threshold),
                ("best_from_guide", best_from_guide),
            )
            if value is not None
        }
        if best_from_guide is not None:
            check_bool(best_from_guide, "best_from_guide")
        if schedule is not None:
            given = {"strategy": strategy, "max_horizon": max_horizon, "n_stages": n_stages, "horizons": horizons}
            conflicting = sorted([name for name, value in given.items() if value is not None] + list(rule_options))
            if conflicting:
                raise ValueError(
                    f"schedule={type(schedule).__name__}(...) is given together with {conflicting}: give these to the "
                    f"schedule (and its rule) instead"
                )
            if not isinstance(schedule, Schedule):
                raise TypeError(f"schedule must be a Schedule (sb3_jsrl.schedules), got {schedule!r}")
        else:
            schedule = schedule_from_options(strategy, max_horizon, n_stages, horizons, rule_options)
        self.guide = guide
        self.eval_env = eval_env
        self.schedule = schedule
        self.strategy = schedule.name
        self.max_horizon = None if max_horizon is None else check_count(max_horizon, "max_horizon", "steps")
        self.horizons = None if horizons is None else check_horizons(horizons)
        self.eval_freq = check_count(eval_freq, "eval_freq", "environment steps")
        self.n_eval_episodes = check_count(n_eval_episodes, "n_eval_episodes", "episodes")
        self.n_guide_episodes = check_count(n_guide_episodes, "n_guide_episodes", "episodes")
        self.deterministic = check_bool(deterministic, "deterministic")
        self.deterministic_guide = deterministic_guide
        self.warm_start = warm_start
        self.offline_dataset = offline_dataset
        self.offline_fraction = check_fraction(offline_fraction, "offline_fraction")
        self.roll_in: RollIn | None = None if roll_in is None else check_roll_in(roll_in)

    @property
    def curriculum(self) -> Schedule:
        """The schedule (the name from before schedules were plug-ins)."""
        return self.schedule

    # --- Algorithm 1: per step, store the executed action; every eval_freq steps, evaluate and judge ---------------

    def _on_step(self) -> bool:
        if self._visible:
            # The first step checks that the rollout loop exposes the buffer's actions, before the guide ever acts.
            if self.train_wrapper.guide_acted or self._first_step:
                self._store_executed_actions()
        else:
            self._report_roll_in_episodes()
        self._permit.grant_step()
        if self._evaluation is None:
            # A loop, not a comprehension: no new list and no Python frame on the steps that end no episode.
            for info in self.locals["infos"]:
                if "episode" in info:
                    self._training_returns.append(info["episode"]["r"])
        if self.num_timesteps >= self._next_eval:
            while self._next_eval <= self.num_timesteps:
                self._next_eval += self.eval_freq
            self._evaluate_and_judge()
        return True

    def _store_executed_actions(self) -> None:
        """Make the transition SB3 is about to store hold the guide's action on the guide's steps."""
        buffer_actions = rollout_buffer_actions(self.locals, self.model)
        self._first_step = False
        wrapper = self.train_wrapper
        if not wrapper.guide_acted:
            return
        guide_acting = wrapper.guide_acting
        # The executed actions of every sub-env, in the env's units; Box actions are stored scaled to [-1, 1].
        actions = wrapper.executed_actions
        if self._box_actions:
            actions = self.model.policy.scale_action(actions)
        if wrapper.guide_acted_everywhere:
            buffer_actions[:] = actions
        else:
            buffer_actions[guide_acting] = actions[guide_acting]

    def _report_roll_in_episodes(self) -> None:
        """Hidden roll-in: nothing to rewrite in the buffer; episodes that ended during a roll-in reach SB3's logs."""
        ended = [episode for info in self.locals["infos"] for episode in info.get("roll_in_episodes", ())]
        if ended:
            record_episodes(self.model, ended)
            if self._evaluation is None:
                self._training_returns += [info["episode"]["r"] for info in ended if "episode" in info]

    def _evaluate_and_judge(self) -> None:
        """Evaluate at the schedule's evaluation ``h``, let the schedule judge, then record and report."""
        horizon = self.schedule.eval_horizon()
        stage = self.schedule.stage
        returns = self._evaluate(horizon)
        if returns is None:
            return
        verdict = self.schedule.judge(returns)
        advanced = self.schedule.stage != stage
        if advanced:
            self.train_wrapper.schedule_changed()
        record = self._record(stage, horizon, returns, verdict)
        self._evaluations.append(record)
        self._save_state()
        self._log_evaluation(record)
        self._report.evaluation(record, advanced)

    def _evaluate(self, horizon: int) -> list[float] | None:
        """:return: the combined policy's per-episode returns on ``eval_env`` (or the training episodes' since last time)"""
        if self._evaluation is None:
            training_returns, self._training_returns = self._training_returns, []
            return [float(r) for r in training_returns] if training_returns else None
        if self.model.get_vec_normalize_env() is not None:
            sync_envs_normalization(self.training_env, self._evaluation.venv)
        self._evaluation.wrapper.horizon = horizon
        returns, _ = evaluate_policy(
            self.model,
            self._evaluation.venv,
            n_eval_episodes=self.n_eval_episodes,
            deterministic=self.deterministic,
            return_episode_rewards=True,
        )
        return [float(r) for r in returns]  # type: ignore[union-attr]

    def _record(self, stage: int, horizon: int, returns: list[float], verdict: StageVerdict) -> dict[str, Any]:
        return {
            "timestep": self.num_timesteps,
            "stage": stage,
            "horizon": horizon,
            "mean_return": float(np.mean(returns)),
            "target": json_number(verdict.target),
            "statistic": json_number(verdict.statistic),
            "passed": bool(verdict.passed),
            "guide_steps": self.train_wrapper.guide_steps,
        }

    # --- set-up: the wrapper in the training env, the evaluation env, the schedule, warm start, offline data --------

    def _init_callback(self) -> None:
        self._roll_in = resolve_roll_in(self.model, self.roll_in, self.warm_start, self.offline_dataset)
        self._visible = self._roll_in == "visible"
        self._placement = TrainingWrapper.place(self.model, self.guide, self.deterministic_guide, self._roll_in)
        self._evaluation = None
        try:
            self._set_up_run()
        except BaseException:
            # A refused set-up leaves the user's envs as they were.
            self._remove_wrappers()
            raise
        self._box_actions = isinstance(self.model.action_space, spaces.Box)
        self._first_step = True

    def _set_up_run(self) -> None:
        self.train_wrapper = self._placement.wrapper
        guide = self.train_wrapper.guide
        if self.eval_env is None:
            check_training_returns_available(self.training_env)
        else:
            self._evaluation = EvaluationWrapper.place(self.eval_env, self.model, guide)
        self.eval_wrapper = None if self._evaluation is None else self._evaluation.wrapper
        saved = getattr(self.model, "jsrl_state", None)
        resuming = saved is not None and self._is_resuming()
        clock = RunClock(env_steps=lambda: self.env_steps, progress_remaining=lambda: progress_remaining(self.model))
        if resuming:
            state = check_jsrl_state(saved)
            if state["roll_in"] != self._roll_in:
                raise ValueError(
                    f"The model was trained with roll_in={state['roll_in']!r}; continue with the same roll-in, or start "
                    f"a new run (reset_num_timesteps=True)"
                )
            self.train_wrapper.guide_steps = state["guide_steps"]
            resume_schedule(self.schedule, state, clock)
            self._evaluations = list(state["curriculum"].get("evaluations", []))
            self._measurement_record = state.get("guide_measurement")
            self.guide_measurement = None
        else:
            self.train_wrapper.guide_steps = 0
            self.guide_measurement = measure_guide(self.eval_wrapper, self.n_guide_episodes)
            self.schedule.start(self.guide_measurement, clock)
            self._evaluations = []
            self._measurement_record = self.guide_measurement.to_dict()
        self._permit = StepPermit(self.model)
        self.train_wrapper.record_with(self._permit)
        self.train_wrapper.schedule = self.schedule
        self._permit.grant_reset()
        if not self._placement.start_hidden_roll_ins(self.model):
            self._permit.withdraw()
        self._save_state()
        self._next_eval = (self.model.num_timesteps // self.eval_freq + 1) * self.eval_freq
        self._window_start = (self.train_wrapper.guide_steps, self.env_steps)
        self._training_returns = []
        self._report = CurriculumReport(self.schedule, self.verbose)
        # The guide's weights go into a fresh learner only; the offline data is never saved, so it is always attached.
        if self.warm_start and not resuming:
            extensions.call("warm_start", "JSRLCallback(warm_start=True)", self.model, guide)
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
        """Whether this ``learn`` call continues the saved run: it continues the model's timesteps."""
        return self.model.num_timesteps > 0

    def _on_training_start(self) -> None:
        total = int(self.locals.get("total_timesteps", 0))
        if self._next_eval > total:
            warnings.warn(
                f"JSRLCallback evaluates first at {self._next_eval} steps, after this learn() ends ({total} steps): the "
                f"schedule will hear no evaluation. Lower eval_freq (now {self.eval_freq})"
            )
        words, reachable = budget(
            self.schedule,
            self._next_eval,
            self.eval_freq,
            self.n_eval_episodes,
            self.env_steps,
            self.model.num_timesteps,
            total,
        )
        if not reachable and self._next_eval <= total:
            warnings.warn(f"JSRLCallback: {words.removeprefix('; ')}. Raise total_timesteps or lower eval_freq")
        self._report.start(self.guide_measurement, self.model.num_timesteps, words)

    # --- the guide acts only on steps that this callback will store ---------------------------------------------------

    def _on_rollout_start(self) -> None:
        self._permit.grant_step()

    def _on_rollout_end(self) -> None:
        self._permit.withdraw()
        self._record_horizon()

    # --- state, logging -----------------------------------------------------------------------------------------------

    @property
    def env_steps(self) -> int:
        """
        Environment steps of the run so far, the guide's included: ``num_timesteps`` counts only the steps the learner
        saw, which with a hidden roll-in leaves the guide's out.
        """
        return self.model.num_timesteps + (0 if self._visible else self.train_wrapper.guide_steps)

    def _save_state(self) -> None:
        self.model.jsrl_state = {  # type: ignore[attr-defined]
            "strategy": self.schedule.name,
            "curriculum": {
                "stage": self.schedule.stage,
                "horizons": list(self.schedule.horizons),
                "evaluations": self._evaluations,
            },
            "schedule": self.schedule.state_dict(),
            "roll_in": self._roll_in,
            "guide_steps": self.train_wrapper.guide_steps,
            "guide_measurement": self._measurement_record,
        }

    def _log_evaluation(self, record: dict[str, Any]) -> None:
        self.logger.record("jsrl/eval_mean", record["mean_return"])
        # The judged stage's: nan while the rule has not decided.
        self.logger.record("jsrl/statistic", math.nan if record["statistic"] is None else record["statistic"])
        if record["target"] is not None:
            self.logger.record("jsrl/target", record["target"])
        self._record_horizon()
        self._window_start = (self.train_wrapper.guide_steps, self.env_steps)

    def _record_horizon(self) -> None:
        # The horizons of the episodes under way: a stage change reaches each sub-env at its next episode.
        horizons = self.train_wrapper.episode_horizons.tolist()
        self.logger.record("jsrl/horizon", sum(horizons) / len(horizons))
        self.logger.record("jsrl/stage", self.schedule.stage)
        guide_steps, env_steps = self.train_wrapper.guide_steps, self.env_steps
        self.logger.record("jsrl/guide_steps", guide_steps)
        self.logger.record("jsrl/env_steps", env_steps)
        window_guide_steps, window_env_steps = guide_steps - self._window_start[0], env_steps - self._window_start[1]
        if window_env_steps > 0:
            self.logger.record("jsrl/guide_fraction", window_guide_steps / window_env_steps)

    def _remove_wrappers(self) -> None:
        self._placement.remove(self.model)
        if self._evaluation is not None:
            self._evaluation.remove()

    def _on_training_end(self) -> None:
        self._permit.close()
        self._remove_wrappers()
        mark_episodes_under_way(self.model)
        self._save_state()
        self._report.end(self.num_timesteps, self._evaluations)
