"""The JSRL curriculum as plain Python: which guide horizon each stage uses and when a stage is mastered."""

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np


def stage_horizons(max_horizon: int, n_stages: int) -> list[int]:
    """
    The paper's horizons ``h_k = H1 - k * H1 / n`` for ``k = 1 .. n``, rounded to whole steps: the guide's share
    shrinks by one ``n``-th per stage and the last stage (``h = 0``) is the learner alone.

    :param max_horizon: H1, the guide's task length (its mean episode length)
    :param n_stages: n, the number of stages
    :return: the horizons, from the first stage to the last
    """
    if max_horizon < 1:
        raise ValueError(f"max_horizon must be a positive number of steps, got {max_horizon}")
    if n_stages < 1:
        raise ValueError(f"n_stages must be at least 1, got {n_stages}")
    return [round(max_horizon - k * max_horizon / n_stages) for k in range(1, n_stages + 1)]


def is_whole_number(value: object) -> bool:
    """:return: whether ``value`` is a Python or numpy integer (``bool`` is not)"""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def check_horizon(horizon: object, name: str) -> int:
    """
    :param horizon: a guide horizon given by the user
    :param name: its name, for the message
    :return: the horizon as an int
    :raises ValueError: unless it is a non-negative whole number (a Python or numpy integer)
    """
    if not is_whole_number(horizon) or horizon < 0:  # type: ignore[operator]
        raise ValueError(f"{name} must be a non-negative whole number of steps, got {horizon!r}")
    return int(horizon)  # type: ignore[call-overload]


def check_horizons(horizons: Sequence[int]) -> list[int]:
    """
    :param horizons: guide horizons given by the user, one per stage
    :return: the same horizons as a list of ints
    """
    if isinstance(horizons, (str, bytes)) or not isinstance(horizons, Sequence | np.ndarray):
        raise ValueError(f"horizons must be a sequence of whole numbers of steps, got {horizons!r}")
    if len(horizons) == 0:
        raise ValueError("horizons must name at least one stage, got an empty sequence")
    if any(not is_whole_number(h) or h < 0 for h in horizons):
        raise ValueError(f"horizons must be non-negative whole numbers of steps, got {list(horizons)}")
    return [int(h) for h in horizons]


def check_fraction(value: object, name: str) -> float:
    """
    :param value: a share given by the user, such as ``offline_fraction``
    :param name: its name, for the message
    :return: the share as a float
    :raises ValueError: unless it is a number strictly between 0 and 1
    """
    if not isinstance(value, (float, int, np.floating)) or isinstance(value, bool) or not 0.0 < value < 1.0:
        raise ValueError(f"{name} must be in (0, 1), got {value!r}")
    return float(value)


def check_stage_rule(window: int, tolerance: float, threshold: float | None = None) -> None:
    """
    :param window: evaluations in the moving average
    :param tolerance: relative tolerance on the best moving average
    :param threshold: absolute moving average that passes a stage, if given
    """
    if not is_whole_number(window) or window < 1:
        raise ValueError(f"window must be a positive whole number of evaluations, got {window!r}")
    if not isinstance(tolerance, (float, int)) or not 0.0 <= tolerance < 1.0:
        raise ValueError(f"tolerance must be a fraction in [0, 1), got {tolerance!r}")
    if threshold is not None and (not isinstance(threshold, (float, int)) or not math.isfinite(threshold)):
        raise ValueError(f"threshold must be a finite number of return (or None), got {threshold!r}")


@dataclass
class Evaluation:
    """One evaluation of the combined policy: when, at which stage, and its mean return."""

    timestep: int
    stage: int
    mean_return: float


@dataclass
class Judgement:
    """What one evaluation decided: the stage judged, its moving average (nan until the window is full), the target
    that moving average had to reach, and whether the stage advanced."""

    stage: int
    moving_average: float
    target: float
    advanced: bool


@dataclass
class Curriculum:
    """
    The stage rule of JSRL (Uchendu et al. 2023, Algorithm 1): a stage is mastered when the moving average of the
    combined policy's evaluations at that stage comes within ``tolerance`` of the best moving average seen so far,
    across all stages (the guide did more of the work earlier, so the learner must match what the pair already
    achieved), or, when ``threshold`` is given, when that moving average reaches ``threshold`` instead.
    ``best_moving_average`` may start from the guide's own mean return, so that the first stage, too, must be done
    about as well as the guide does it.

    The moving average covers the last ``window`` evaluations of the current stage only, and a stage is judged once
    it has that many: an earlier stage's good returns can never carry the learner past a stage it has not mastered,
    and one lucky evaluation can neither pass a stage nor set an unreachable best.

    :param horizons: guide horizon of each stage, first to last
    :param window: number of evaluations in the moving average (paper: 3 for grasping, 5 for D4RL)
    :param tolerance: relative tolerance on the best moving average (paper: 0-5% works, 15% hurts)
    :param threshold: absolute moving average that masters a stage; replaces the relative rule when given
    """

    horizons: list[int]
    window: int = 3
    tolerance: float = 0.05
    threshold: float | None = None
    stage: int = 0
    best_moving_average: float = -math.inf
    evaluations: list[Evaluation] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.horizons = check_horizons(self.horizons)
        check_stage_rule(self.window, self.tolerance, self.threshold)
        if not 0 <= self.stage < len(self.horizons):
            raise ValueError(f"stage must be in [0, {len(self.horizons)}), got {self.stage}")

    @property
    def horizon(self) -> int:
        """The guide horizon of the current stage."""
        return self.horizons[self.stage]

    @property
    def finished(self) -> bool:
        """Whether the last stage is reached: from here on the curriculum only records evaluations."""
        return self.stage == len(self.horizons) - 1

    @property
    def stage_returns(self) -> list[float]:
        """The mean returns of the current stage's evaluations so far."""
        return [e.mean_return for e in self.evaluations if e.stage == self.stage]

    @property
    def moving_average(self) -> float:
        """Mean return over the last ``window`` evaluations of the current stage (nan until it has ``window``)."""
        returns = self.stage_returns[-self.window :]
        return sum(returns) / len(returns) if len(returns) == self.window else math.nan

    @property
    def target(self) -> float:
        """The moving average that masters the current stage: ``threshold``, or ``best - tolerance * |best|``."""
        if self.threshold is not None:
            return float(self.threshold)
        # Relative to |best| so the rule also holds for negative returns.
        return self.best_moving_average - self.tolerance * abs(self.best_moving_average)

    @property
    def evaluations_to_finish(self) -> int:
        """The fewest evaluations after which the last stage can be reached: every stage before it needs a full window."""
        if self.finished:
            return 0
        return max(1, self.window - len(self.stage_returns)) + self.window * (len(self.horizons) - 2 - self.stage)

    def is_mastered(self) -> bool:
        """Whether the current stage meets the stage rule (see the class docstring)."""
        moving_average = self.moving_average
        return not math.isnan(moving_average) and moving_average >= self.target

    def judge(self, timestep: int, mean_return: float, advance: bool = True) -> "Judgement":
        """
        Record an evaluation of the combined policy at the current stage and advance if the stage is mastered.

        :param timestep: the model's ``num_timesteps`` at the evaluation
        :param mean_return: the evaluation's mean episode return
        :param advance: whether the stage may advance (``False`` only records, as for JSRL-Random)
        :return: the stage that was judged, its moving average and target, and whether it advanced
        """
        if not math.isfinite(mean_return):
            raise ValueError(f"mean_return must be a finite number, got {mean_return}")
        self.evaluations.append(Evaluation(timestep, self.stage, float(mean_return)))
        if not math.isnan(self.moving_average):
            self.best_moving_average = max(self.best_moving_average, self.moving_average)
        judged = Judgement(self.stage, self.moving_average, self.target, advanced=False)
        if advance and not self.finished and self.is_mastered():
            self.stage += 1
            judged.advanced = True
        return judged

    def record(self, timestep: int, mean_return: float, advance: bool = True) -> bool:
        """
        :meth:`judge`, returning only whether the stage advanced.

        :param timestep: the model's ``num_timesteps`` at the evaluation
        :param mean_return: the evaluation's mean episode return
        :param advance: whether the stage may advance
        :return: whether the stage advanced
        """
        return self.judge(timestep, mean_return, advance).advanced

    def passed_stages(self) -> list[tuple[int, int]]:
        """:return: ``(stage, timestep of the evaluation that passed it)`` for every stage before the current one"""
        passed: dict[int, int] = {}
        for evaluation in self.evaluations:
            if evaluation.stage < self.stage:
                passed[evaluation.stage] = evaluation.timestep
        return sorted(passed.items())

    def to_dict(self) -> dict[str, Any]:
        """:return: the curriculum as JSON-safe data (``-inf`` becomes ``None``)."""
        data = asdict(self)
        if math.isinf(self.best_moving_average):
            data["best_moving_average"] = None
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Curriculum":
        """
        :param data: what :meth:`to_dict` returned
        :return: the curriculum it describes
        """
        best = data.get("best_moving_average")
        return cls(
            horizons=list(data["horizons"]),
            window=int(data["window"]),
            tolerance=float(data["tolerance"]),
            threshold=data.get("threshold"),
            stage=int(data["stage"]),
            best_moving_average=-math.inf if best is None else float(best),
            evaluations=[Evaluation(**e) for e in data.get("evaluations", [])],
        )
