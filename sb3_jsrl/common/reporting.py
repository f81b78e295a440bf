"""What JSRLCallback prints: the plan when training starts (with whether the last stage is within reach), the numbers
that decide each evaluation, the outcome."""

import math
from collections.abc import Sequence
from typing import Any

from sb3_jsrl.common.schedules import GuideMeasurement, Schedule


def budget(
    schedule: Schedule, next_eval: int, eval_freq: int, n_eval_episodes: int, env_steps: int, timesteps: int, total: int
) -> tuple[str, bool]:
    """
    Whether the last stage can be reached within this ``learn``.

    :param schedule: the run's schedule
    :param next_eval: the timestep of the next evaluation
    :param eval_freq: timesteps between evaluations
    :param n_eval_episodes: episodes per evaluation
    :param env_steps: the run's environment steps so far (the guide's included)
    :param timesteps: the model's timesteps now
    :param total: the timestep at which this ``learn`` ends
    :return: the plan's words on it (empty for a schedule without stages to pass) and whether it is reachable
    """
    last = f"the last stage (h = {schedule.horizons[-1]})" if schedule.staged else ""
    evaluations = schedule.fewest_evaluations(n_eval_episodes)
    if evaluations is not None:
        if evaluations == 0:
            return "", True
        at = next_eval + (evaluations - 1) * eval_freq
        available = max(0, (total - next_eval) // eval_freq + 1)
        plural = "s" if evaluations > 1 else ""
        if at <= total:
            return f"; {last} from step {at} at the earliest ({evaluations} evaluation{plural} of {available})", True
        return (
            f"; {last} NOT reachable in this learn(): it needs {evaluations} evaluation{plural} at the least, one every "
            f"{eval_freq} steps, so step {at}, after this learn() ends at {total} ({available} evaluations)",
            False,
        )
    finish = schedule.finishes_at()
    if finish is None or finish <= env_steps:
        return "", True
    # Learner steps and environment steps are the same with a visible roll-in and the ones to compare then.
    reachable = finish - env_steps <= total - timesteps
    after = "" if reachable else f", after this learn() ends ({total - timesteps} steps from now)"
    return f"; {last} at environment step {finish}{after}", reachable


class CurriculumReport:
    """
    :param schedule: the schedule being followed
    :param verbose: prints nothing below 1
    """

    def __init__(self, schedule: Schedule, verbose: int) -> None:
        self.schedule = schedule
        self.verbose = verbose
        self._ended = False

    def _print(self, line: str) -> None:
        if self.verbose >= 1:
            print(line)

    def start(self, measurement: GuideMeasurement | None, timesteps: int, budget_words: str) -> None:
        """
        :param measurement: the guide alone at the start of a new run (``None`` when resuming)
        :param timesteps: the model's timesteps now
        :param budget_words: what :func:`budget` says
        """
        schedule = self.schedule
        if measurement is None:
            where = f"stage {schedule.stage} (h = {schedule.eval_horizon()}); " if schedule.staged else ""
            self._print(f"JSRL: resuming at {timesteps} steps, {where}{schedule.describe()}{budget_words}")
            return
        guide = measurement.describe()
        self._print(f"JSRL: {guide + '; ' if guide else ''}{schedule.describe()}{budget_words}")

    def evaluation(self, record: dict[str, Any], advanced: bool) -> None:
        """
        :param record: the evaluation's entry in ``jsrl_state["curriculum"]["evaluations"]``
        :param advanced: whether it moved the schedule to its next stage
        """
        statistic, target = record["statistic"], record["target"]
        if statistic is None and target is None:
            decision = ""
        elif statistic is None:
            decision = "; not decided yet" + ("" if target is None else f" (target {target:.4g})")
        else:
            decision = f"; statistic {statistic:.4g} vs target {target:.4g}"
        where = f"stage {record['stage']} (h = {record['horizon']})" if self.schedule.staged else f"h = {record['horizon']}"
        change = f" -> stage {self.schedule.stage} (h = {self.schedule.eval_horizon()})" if advanced else ""
        self._print(f"JSRL {record['timestep']} steps: {where} returns {record['mean_return']:.4g}{decision}{change}")

    def end(self, timesteps: int, evaluations: Sequence[dict[str, Any]]) -> None:
        """
        :param timesteps: the model's timesteps at the end of ``learn``
        :param evaluations: the run's evaluations
        """
        if self._ended:
            return
        self._ended = True
        schedule = self.schedule
        if not schedule.staged:
            self._print(f"JSRL done at {timesteps} steps: {len(evaluations)} evaluations")
            return
        passed = ", ".join(f"stage {e['stage']} at {e['timestep']}" for e in evaluations if e.get("passed")) or "none"
        self._print(
            f"JSRL done at {timesteps} steps: stage {schedule.stage} of {len(schedule.horizons) - 1} "
            f"(h = {schedule.eval_horizon()}); passed: {passed}"
        )


def json_number(value: float) -> float | None:
    """:return: ``value``, or ``None`` for nan and infinities (JSON has no such numbers)"""
    return value if math.isfinite(value) else None
