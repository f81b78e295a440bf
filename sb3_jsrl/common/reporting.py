"""What JSRLCallback prints: the plan when training starts, the numbers that decide each stage, the outcome."""

import math

from sb3_jsrl.common.curriculum import Curriculum, Judgement


class CurriculumReport:
    """
    :param curriculum: the curriculum being followed
    :param strategy: ``"curriculum"`` or ``"random"``
    :param verbose: prints nothing below 1
    """

    def __init__(self, curriculum: Curriculum, strategy: str, verbose: int) -> None:
        self.curriculum = curriculum
        self.strategy = strategy
        self.verbose = verbose
        self._ended = False

    def _print(self, line: str) -> None:
        if self.verbose >= 1:
            print(line)

    def rule(self) -> str:
        """:return: the stage rule in words"""
        curriculum = self.curriculum
        if curriculum.threshold is not None:
            return f"moving average of {curriculum.window} evaluations >= {curriculum.threshold:g}"
        return f"moving average of {curriculum.window} evaluations >= best - {curriculum.tolerance:.0%} of |best|"

    def start(
        self, guide_return: float | None, guide_length: float | None, timesteps: int, last_stage_at: int, total: int
    ) -> None:
        """
        :param guide_return: the guide's own mean return (``None`` when resuming)
        :param guide_length: the guide's mean episode length (``None`` when resuming)
        :param timesteps: the model's timesteps now
        :param last_stage_at: the earliest timestep at which the last stage can be reached
        :param total: the timestep at which this ``learn`` ends
        """
        curriculum = self.curriculum
        last = ""
        if not curriculum.finished:
            after = f", after this learn() ends at {total}" if last_stage_at > total else ""
            last = f"; the last stage (h = {curriculum.horizons[-1]}) from step {last_stage_at} at the earliest{after}"
        if guide_return is None:
            self._print(
                f"JSRL: resuming at {timesteps} steps, stage {curriculum.stage} (h = {curriculum.horizon}) of horizons "
                f"{curriculum.horizons}; target {curriculum.target:.4g}{last}"
            )
            return
        guide = (
            ""
            if guide_length is None or math.isnan(guide_length)
            else (f"the guide alone returns {guide_return:.4g} in {guide_length:.1f} steps; ")
        )
        if self.strategy == "random":
            self._print(f"JSRL-Random: {guide}h drawn per episode from {curriculum.horizons}")
            return
        target = "" if math.isinf(curriculum.target) else f" (first target {curriculum.target:.4g})"
        self._print(f"JSRL: {guide}stage horizons {curriculum.horizons}; a stage passes when {self.rule()}{target}{last}")

    def evaluation(self, timesteps: int, horizon: int, mean_return: float, judgement: Judgement) -> None:
        """
        :param timesteps: the model's timesteps at the evaluation
        :param horizon: the guide horizon the combined policy was evaluated with
        :param mean_return: the evaluation's mean return
        :param judgement: what the curriculum decided
        """
        if self.strategy == "random":
            self._print(f"JSRL {timesteps} steps: learner alone returns {mean_return:.4g}")
            return
        curriculum = self.curriculum
        if math.isnan(judgement.moving_average):
            # Not judged yet, so not advanced: the judged stage is the current one.
            decision = f"{len(curriculum.stage_returns)} of {curriculum.window} evaluations for the moving average"
        else:
            decision = (
                f"moving average {judgement.moving_average:.4g} vs target {judgement.target:.4g} "
                f"(best {curriculum.best_moving_average:.4g})"
            )
        change = f" -> stage {curriculum.stage} (h = {curriculum.horizon})" if judgement.advanced else ""
        self._print(
            f"JSRL {timesteps} steps: stage {judgement.stage} (h = {horizon}) returns {mean_return:.4g}; {decision}{change}"
        )

    def end(self, timesteps: int) -> None:
        """:param timesteps: the model's timesteps at the end of ``learn``"""
        if self._ended:
            return
        self._ended = True
        curriculum = self.curriculum
        if self.strategy == "random":
            self._print(f"JSRL-Random done at {timesteps} steps: {len(curriculum.evaluations)} evaluations")
            return
        passed = ", ".join(f"stage {stage} at {step}" for stage, step in curriculum.passed_stages()) or "none"
        self._print(
            f"JSRL done at {timesteps} steps: stage {curriculum.stage} of {len(curriculum.horizons) - 1} "
            f"(h = {curriculum.horizon}); passed: {passed}"
        )
