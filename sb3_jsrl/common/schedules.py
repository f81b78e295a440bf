"""Roll-in schedules: per new episode of each sub-env, how many steps the guide takes, at which ``h`` the combined
policy is judged, and what an evaluation does to the hand-off (docs/algorithm.md, "Schedules")."""

import math
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from sb3_jsrl.common.stage_rules import SequentialTestRule, StageRule, StageVerdict, rule_from_state
from sb3_jsrl.common.validation import check_count, check_horizon, check_horizons, check_probability

# A verdict for an evaluation that judges nothing (a schedule without a stage rule, or the last stage).
NOT_JUDGED = StageVerdict(passed=False, statistic=math.nan, target=math.nan)


def stage_horizons(max_horizon: int, n_stages: int) -> list[int]:
    """
    The paper's horizons ``h_k = H1 - k * H1 / n`` for ``k = 1 .. n``, rounded to whole steps: the guide's share
    shrinks by one ``n``-th per stage and the last stage (``h = 0``) is the learner alone. Stages whose horizons round
    to the same ``h`` are listed as often as they occur (see :func:`distinct_stage_horizons`).

    :param max_horizon: H1, the guide's task length (its mean episode length)
    :param n_stages: n, the number of stages
    :return: the horizons, from the first stage to the last
    """
    if max_horizon < 1:
        raise ValueError(f"max_horizon must be a positive number of steps, got {max_horizon}")
    if n_stages < 1:
        raise ValueError(f"n_stages must be at least 1, got {n_stages}")
    return [round(max_horizon - k * max_horizon / n_stages) for k in range(1, n_stages + 1)]


def distinct_stage_horizons(max_horizon: int, n_stages: int) -> tuple[list[int], str]:
    """
    :param max_horizon: H1
    :param n_stages: n
    :return: :func:`stage_horizons` with stages that round to the same ``h`` merged into one, and a note for the plan
        line saying which were merged (empty when none were)
    """
    horizons = stage_horizons(max_horizon, n_stages)
    distinct = list(dict.fromkeys(horizons))  # non-increasing, so repeats are neighbours
    if len(distinct) == len(horizons):
        return horizons, ""
    repeated = sorted({h for h in horizons if horizons.count(h) > 1}, reverse=True)
    return distinct, (
        f" ({n_stages} stages of H1 = {max_horizon} round to {len(distinct)} distinct horizons: the stages at "
        f"h = {', '.join(map(str, repeated))} are merged)"
    )


@dataclass
class GuideMeasurement:
    """The guide alone on the evaluation env at the start of a run (paper Section 5: its mean episode length is H1)."""

    mean_return: float
    ci95: tuple[float, float]
    mean_length: float
    n_episodes: int
    #: per-episode returns: the first reference of a stage rule (not saved with the model)
    returns: list[float] = field(default_factory=list, repr=False)

    @classmethod
    def of_episodes(cls, returns: Sequence[float], lengths: Sequence[int]) -> "GuideMeasurement":
        """
        :param returns: the guide's episode returns
        :param lengths: their lengths
        :return: the measurement, with a normal-approximation 95% interval of the mean return (none below 2 episodes)
        """
        values = np.asarray(returns, dtype=float)
        mean = float(values.mean())
        half = 1.96 * float(values.std(ddof=1)) / math.sqrt(len(values)) if len(values) > 1 else math.nan
        return cls(mean, (mean - half, mean + half), float(np.mean(lengths)), len(values), [float(r) for r in values])

    @classmethod
    def nothing(cls) -> "GuideMeasurement":
        """:return: no measurement (no evaluation env to measure on)"""
        return cls(math.nan, (math.nan, math.nan), math.nan, 0)

    def to_dict(self) -> dict[str, Any]:
        """:return: JSON-safe: ``mean_return``, ``ci95`` ``[low, high]``, ``mean_length``, ``n_episodes`` (nan: ``None``)"""

        def safe(value: float) -> float | None:
            return value if math.isfinite(value) else None

        return {
            "mean_return": safe(self.mean_return),
            "ci95": [safe(self.ci95[0]), safe(self.ci95[1])],
            "mean_length": safe(self.mean_length),
            "n_episodes": self.n_episodes,
        }

    def describe(self) -> str:
        """:return: e.g. ``"the guide alone returns 0.9 (95% interval 0.84-0.96, 100 episodes) in 12.3 steps"``"""
        if self.n_episodes == 0:
            return ""
        interval = "" if math.isnan(self.ci95[0]) else f"95% interval {self.ci95[0]:.4g} to {self.ci95[1]:.4g}, "
        return (
            f"the guide alone returns {self.mean_return:.4g} ({interval}{self.n_episodes} episodes) in "
            f"{self.mean_length:.1f} steps"
        )


@dataclass
class RunClock:
    """What a schedule may read about the run it serves, from :class:`~sb3_jsrl.JSRLCallback`."""

    #: environment steps of the run so far, the guide's included
    env_steps: Callable[[], int]
    #: SB3's progress remaining of this ``learn``, 1 at its start to 0 at its end
    progress_remaining: Callable[[], float]


class Schedule(ABC):
    """
    A roll-in schedule. The training env's :class:`~sb3_jsrl.JSRLVecEnvWrapper` asks it, at every new episode of its
    sub-envs, how many steps the guide takes (:meth:`episode_horizons`: called per episode start, never per step);
    :class:`~sb3_jsrl.JSRLCallback` evaluates the combined policy at :meth:`eval_horizon` every ``eval_freq`` steps and
    hands the evaluation to :meth:`judge`. Its state is JSON-safe data (:meth:`state_dict`), saved with the model.
    """

    #: the schedule's name in ``jsrl_state["strategy"]`` and in its state
    name: ClassVar[str]
    #: whether it moves through stages (its :attr:`horizons`, one after the other)
    staged: ClassVar[bool] = False

    def start(self, measurement: GuideMeasurement, clock: RunClock | None) -> None:  # noqa: B027 (optional hook)
        """
        A new run begins.

        :param measurement: the guide alone on the evaluation env (:meth:`GuideMeasurement.nothing` without one)
        :param clock: the run's step counts (``None``: the wrapper on its own, no run)
        """

    def resume(self, clock: RunClock | None) -> None:  # noqa: B027 (optional hook)
        """
        A saved run continues (after :meth:`load_state_dict`).

        :param clock: the run's step counts
        """

    @property
    def horizons(self) -> list[int]:
        """The horizons this schedule moves through or draws from (empty when it draws from a distribution)."""
        return []

    @property
    def stage(self) -> int:
        """The current stage (0 for schedules without stages)."""
        return 0

    @abstractmethod
    def episode_horizons(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """
        :param n: number of sub-envs whose episodes start now
        :param rng: the wrapper's generator, for schedules that draw
        :return: the guide's steps at the start of each of those episodes (int64, one per sub-env)
        """

    def eval_horizon(self) -> int:
        """:return: the guide horizon the combined policy is evaluated at (0: the learner alone)"""
        return 0

    def judge(self, episode_returns: Sequence[float]) -> StageVerdict:
        """
        :param episode_returns: the per-episode returns of one evaluation at :meth:`eval_horizon`
        :return: what it decided (a pass moves the schedule to its next stage); by default nothing is judged
        """
        return NOT_JUDGED

    def fewest_evaluations(self, n_eval_episodes: int) -> int | None:
        """
        :param n_eval_episodes: episodes per evaluation
        :return: the fewest evaluations after which the last stage can be reached (0 once there); ``None`` when
            evaluations do not move this schedule
        """
        return None

    def finishes_at(self) -> int | None:
        """:return: the run's environment step at which the last stage is reached without judging, if it is"""
        return None

    @abstractmethod
    def describe(self) -> str:
        """:return: the schedule in words, for the plan line printed when training starts"""

    @abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """:return: the schedule's state as JSON-safe data, with its ``"name"``"""

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None:
        """
        :param state: what :meth:`state_dict` returned (possibly read from a file)
        :raises ValueError: for a state of another schedule, missing keys or values out of range
        """

    def _check_name(self, state: dict[str, Any]) -> None:
        if not isinstance(state, dict) or state.get("name") != self.name:
            found = state.get("name") if isinstance(state, dict) else state
            raise ValueError(f"The saved schedule state is {found!r}'s, not {self.name!r}'s")


def _saved(state: dict[str, Any], key: str, schedule: str) -> Any:
    if key not in state:
        raise ValueError(f"The saved {schedule} state has no {key!r} (keys: {sorted(state)})")
    return state[key]


def _check_stage(stage: object, horizons: list[int]) -> int:
    stage = check_count(stage, "the saved stage", "stages", minimum=0)
    if stage >= len(horizons):
        raise ValueError(f"The saved stage {stage} is outside the saved horizons {horizons} (stages 0 to {len(horizons) - 1})")
    return stage


class FixedHorizon(Schedule):
    """
    The same ``h`` for every episode: what :attr:`JSRLVecEnvWrapper.horizon <sb3_jsrl.JSRLVecEnvWrapper.horizon>`
    sets, and what evaluation uses.

    :param horizon: the guide's steps at the start of every episode
    """

    name = "fixed"

    def __init__(self, horizon: int) -> None:
        self.horizon = check_horizon(horizon, "horizon")

    def episode_horizons(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.full(n, self.horizon, dtype=np.int64)

    def eval_horizon(self) -> int:
        return self.horizon

    @property
    def horizons(self) -> list[int]:
        return [self.horizon]

    def describe(self) -> str:
        return f"h = {self.horizon} in every episode"

    def state_dict(self) -> dict[str, Any]:
        return {"name": self.name, "horizon": self.horizon}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._check_name(state)
        self.horizon = check_horizon(_saved(state, "horizon", self.name), "the saved horizon")


class _StageHorizons(Schedule):
    """Horizons given, or the paper's ``stage_horizons(H1, n_stages)`` once the guide's length H1 is known."""

    def __init__(self, horizons: Sequence[int] | None, max_horizon: int | None, n_stages: int) -> None:
        if horizons is not None and max_horizon is not None:
            raise ValueError("Give either max_horizon (with n_stages) or horizons, not both")
        self._given = None if horizons is None else check_horizons(horizons)
        if self._given is not None and len(set(self._given)) < len(self._given):
            warnings.warn(
                f"horizons {self._given} repeat an h: each repeated stage is passed again at the same h", stacklevel=3
            )
        self.max_horizon = None if max_horizon is None else check_count(max_horizon, "max_horizon", "steps")
        self.n_stages = check_count(n_stages, "n_stages", "stages")
        self._horizons: list[int] = [] if self._given is None else list(self._given)
        self._note = ""

    @property
    def horizons(self) -> list[int]:
        return self._horizons

    def start(self, measurement: GuideMeasurement, clock: RunClock | None) -> None:
        if self._given is not None:
            return
        max_horizon = self.max_horizon
        if max_horizon is None:
            if math.isnan(measurement.mean_length):
                raise ValueError(
                    f"{type(self).__name__} measures H1 (the guide's mean episode length) on eval_env; without "
                    f"eval_env, give max_horizon=... or horizons=..."
                )
            max_horizon = max(1, round(measurement.mean_length))
        self._horizons, self._note = distinct_stage_horizons(max_horizon, self.n_stages)

    def _load_horizons(self, state: dict[str, Any]) -> int:
        """:return: the saved stage, after the saved horizons replaced these"""
        horizons = check_horizons(_saved(state, "horizons", self.name), "the saved horizons")
        stage = _check_stage(_saved(state, "stage", self.name), horizons)
        self._horizons, self._note = horizons, ""
        return stage


class Curriculum(_StageHorizons):
    """
    JSRL's curriculum (Uchendu et al. 2023, Algorithm 1): every episode's guide takes the current stage's ``h``; the
    combined policy is evaluated at that ``h`` and the stage rule decides when the stage passes to the next.

    :param horizons: the stage horizons, used exactly as given (instead of ``max_horizon`` and ``n_stages``)
    :param max_horizon: H1; ``None`` measures it as the guide's mean episode length on the evaluation env
    :param n_stages: n: ``h_k = H1 - k * H1 / n`` for ``k = 1 .. n``; stages that round to the same ``h`` are merged
    :param rule: the stage rule (default :class:`~sb3_jsrl.common.stage_rules.SequentialTestRule`)
    """

    name = "curriculum"
    staged = True

    def __init__(
        self,
        horizons: Sequence[int] | None = None,
        max_horizon: int | None = None,
        n_stages: int = 10,
        rule: StageRule | None = None,
    ) -> None:
        super().__init__(horizons, max_horizon, n_stages)
        if rule is not None and not isinstance(rule, StageRule):
            raise TypeError(f"rule must be a StageRule (MovingAverageRule, SequentialTestRule, ...), got {rule!r}")
        self.rule: StageRule = SequentialTestRule() if rule is None else rule
        self._stage = 0

    @property
    def stage(self) -> int:
        return self._stage

    @property
    def finished(self) -> bool:
        """Whether the last stage is reached: from here on evaluations are only recorded."""
        return self._stage == len(self._horizons) - 1

    def start(self, measurement: GuideMeasurement, clock: RunClock | None) -> None:
        super().start(measurement, clock)
        self._stage = 0
        self.rule.start(measurement.returns or None)

    def episode_horizons(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.full(n, self._horizons[self._stage], dtype=np.int64)

    def eval_horizon(self) -> int:
        return self._horizons[self._stage]

    def judge(self, episode_returns: Sequence[float]) -> StageVerdict:
        verdict = self.rule.judge(episode_returns)
        if self.finished:
            # The last stage is judged for the record only: there is no stage to pass to.
            return StageVerdict(passed=False, statistic=verdict.statistic, target=verdict.target)
        if verdict.passed:
            self._stage += 1
        return verdict

    def fewest_evaluations(self, n_eval_episodes: int) -> int | None:
        return self.rule.fewest_evaluations(n_eval_episodes) * (len(self._horizons) - 1 - self._stage)

    def describe(self) -> str:
        return f"stage horizons {self._horizons}{self._note}; a stage passes when {self.rule.describe()}"

    def state_dict(self) -> dict[str, Any]:
        return {"name": self.name, "horizons": list(self._horizons), "stage": self._stage, "rule": self.rule.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._check_name(state)
        rule_state = _saved(state, "rule", self.name)
        stage = self._load_horizons(state)
        # The saved rule carries the run's reference: it replaces the one given (a resumed run keeps its rule).
        self.rule = rule_from_state(rule_state)
        self._stage = stage


class RandomHorizons(_StageHorizons):
    """
    JSRL-Random (Uchendu et al. 2023): every episode of every sub-env draws ``h`` uniformly from the stage horizons;
    evaluations judge nothing and evaluate the learner alone (``h = 0``).

    :param horizons: the horizons to draw from (instead of ``max_horizon`` and ``n_stages``)
    :param max_horizon: H1; ``None`` measures it on the evaluation env
    :param n_stages: n, as for :class:`Curriculum`
    """

    name = "random"

    def __init__(self, horizons: Sequence[int] | None = None, max_horizon: int | None = None, n_stages: int = 10) -> None:
        super().__init__(horizons, max_horizon, n_stages)
        self._choices = np.asarray(self._horizons, dtype=np.int64)

    def start(self, measurement: GuideMeasurement, clock: RunClock | None) -> None:
        super().start(measurement, clock)
        self._choices = np.asarray(self._horizons, dtype=np.int64)

    def episode_horizons(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.choice(self._choices, size=n)

    def describe(self) -> str:
        return f"h drawn per sub-env and episode uniformly from {self._horizons}{self._note}; evaluations of the learner alone"

    def state_dict(self) -> dict[str, Any]:
        return {"name": self.name, "horizons": list(self._horizons), "stage": 0}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._check_name(state)
        self._load_horizons(state)
        self._choices = np.asarray(self._horizons, dtype=np.int64)


class Geometric(Schedule):
    """
    The geometric roll-in of ExPLORe (Li et al. 2023): the guide acts at step 0 with probability ``rollin_prob``, and
    after each of its steps acts again with probability ``continue_prob``. So ``P(h = 0) = 1 - rollin_prob`` and the
    mean ``h`` is ``rollin_prob / (1 - continue_prob)`` before the cap. Evaluations judge nothing and evaluate the
    learner alone.

    :param continue_prob: probability that the guide takes another step after each of its steps, in [0, 1)
    :param rollin_prob: probability that the guide takes the first step of an episode
    :param max_horizon: the largest ``h`` (``None``: no cap)
    """

    name = "geometric"

    def __init__(self, continue_prob: float, rollin_prob: float = 1.0, max_horizon: int | None = None) -> None:
        self.continue_prob = check_probability(continue_prob, "continue_prob", upper_open=True)
        self.rollin_prob = check_probability(rollin_prob, "rollin_prob")
        self.max_horizon = None if max_horizon is None else check_horizon(max_horizon, "max_horizon")

    def episode_horizons(self, n: int, rng: np.random.Generator) -> np.ndarray:
        # numpy's geometric counts the trials up to the first failure to continue: the guide's steps.
        horizons = rng.geometric(1.0 - self.continue_prob, size=n).astype(np.int64)
        horizons[rng.random(n) >= self.rollin_prob] = 0
        if self.max_horizon is not None:
            np.minimum(horizons, self.max_horizon, out=horizons)
        return horizons

    def describe(self) -> str:
        cap = "" if self.max_horizon is None else f", capped at {self.max_horizon}"
        return (
            f"geometric roll-in: the guide starts with probability {self.rollin_prob:g} and continues with probability "
            f"{self.continue_prob:g} (mean h {self.rollin_prob / (1 - self.continue_prob):.3g} before the cap{cap}); "
            f"evaluations of the learner alone"
        )

    def state_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "continue_prob": self.continue_prob,
            "rollin_prob": self.rollin_prob,
            "max_horizon": self.max_horizon,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._check_name(state)
        self.continue_prob = check_probability(_saved(state, "continue_prob", self.name), "continue_prob", upper_open=True)
        self.rollin_prob = check_probability(_saved(state, "rollin_prob", self.name), "rollin_prob")
        cap = _saved(state, "max_horizon", self.name)
        self.max_horizon = None if cap is None else check_horizon(cap, "max_horizon")


class DecayingCap(Schedule):
    """
    The roll-in of Reincarnating RL's JSRL-DQN (Agarwal et al. 2022): every episode draws ``h`` uniformly from
    ``0 .. cap``, the cap a fraction of H1 that an SB3 schedule of progress gives (1 at the start of ``learn`` to 0 at
    its end, as for learning rates). Evaluations judge nothing and evaluate the learner alone.

    :param cap: ``progress_remaining -> fraction of H1`` (an SB3 schedule, such as
        ``LinearSchedule(1.0, 0.0, 0.5)``), or a constant fraction; default: from H1 at the start to 0 at the end
    :param max_horizon: H1; ``None`` measures it on the evaluation env
    """

    name = "decaying_cap"

    def __init__(self, cap: Callable[[float], float] | float | None = None, max_horizon: int | None = None) -> None:
        if cap is None:
            self.cap: Callable[[float], float] = lambda progress_remaining: progress_remaining
            self._cap_words = "the progress remaining"
        elif callable(cap):
            self.cap = cap
            self._cap_words = repr(cap)
        else:
            fraction = check_probability(cap, "cap")
            self.cap = lambda _: fraction
            self._cap_words = f"{fraction:g}"
        self.max_horizon = None if max_horizon is None else check_count(max_horizon, "max_horizon", "steps")
        self._clock: RunClock | None = None

    def start(self, measurement: GuideMeasurement, clock: RunClock | None) -> None:
        if self.max_horizon is None:
            if math.isnan(measurement.mean_length):
                raise ValueError("DecayingCap measures H1 on eval_env; without eval_env, give max_horizon=...")
            self.max_horizon = max(1, round(measurement.mean_length))
        self._clock = clock

    def resume(self, clock: RunClock | None) -> None:
        self._clock = clock

    def current_cap(self) -> int:
        """:return: the largest ``h`` an episode starting now may draw"""
        if self._clock is None or self.max_horizon is None:
            raise RuntimeError("DecayingCap follows a run's progress: use it through JSRLCallback(schedule=DecayingCap(...))")
        fraction = float(self.cap(self._clock.progress_remaining()))
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"DecayingCap's cap must give a fraction of H1 in [0, 1], got {fraction!r}")
        return round(fraction * self.max_horizon)

    def episode_horizons(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.integers(0, self.current_cap() + 1, size=n, dtype=np.int64)

    def describe(self) -> str:
        return (
            f"h drawn per sub-env and episode uniformly from 0 to a cap ({self._cap_words} of H1 = {self.max_horizon}); "
            f"evaluations of the learner alone"
        )

    def state_dict(self) -> dict[str, Any]:
        return {"name": self.name, "max_horizon": self.max_horizon}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._check_name(state)
        self.max_horizon = check_count(_saved(state, "max_horizon", self.name), "the saved max_horizon", "steps")


class TimeCurriculum(_StageHorizons):
    """
    The curriculum of JSRL's theory (Uchendu et al. 2023, Section 4): the stage moves every ``steps_per_stage``
    environment steps of the run (the guide's included), with no judging. Evaluations are recorded at the current
    stage's ``h``.

    :param steps_per_stage: environment steps per stage
    :param horizons: the stage horizons (instead of ``max_horizon`` and ``n_stages``)
    :param max_horizon: H1; ``None`` measures it on the evaluation env
    :param n_stages: n, as for :class:`Curriculum`
    """

    name = "time_curriculum"
    staged = True

    def __init__(
        self,
        steps_per_stage: int,
        horizons: Sequence[int] | None = None,
        max_horizon: int | None = None,
        n_stages: int = 10,
    ) -> None:
        super().__init__(horizons, max_horizon, n_stages)
        self.steps_per_stage = check_count(steps_per_stage, "steps_per_stage", "environment steps")
        self._clock: RunClock | None = None

    def start(self, measurement: GuideMeasurement, clock: RunClock | None) -> None:
        super().start(measurement, clock)
        self._clock = clock

    def resume(self, clock: RunClock | None) -> None:
        self._clock = clock

    @property
    def stage(self) -> int:
        if self._clock is None:
            raise RuntimeError(
                "TimeCurriculum counts a run's steps: use it through JSRLCallback(schedule=TimeCurriculum(...))"
            )
        return min(self._clock.env_steps() // self.steps_per_stage, len(self._horizons) - 1)

    def episode_horizons(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.full(n, self._horizons[self.stage], dtype=np.int64)

    def eval_horizon(self) -> int:
        return self._horizons[self.stage]

    def finishes_at(self) -> int | None:
        return self.steps_per_stage * (len(self._horizons) - 1)

    def describe(self) -> str:
        return f"stage horizons {self._horizons}{self._note}; the stage moves every {self.steps_per_stage} environment steps"

    def state_dict(self) -> dict[str, Any]:
        stage = 0 if self._clock is None else self.stage
        return {"name": self.name, "horizons": list(self._horizons), "stage": stage, "steps_per_stage": self.steps_per_stage}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._check_name(state)
        self._load_horizons(state)
        self.steps_per_stage = check_count(_saved(state, "steps_per_stage", self.name), "steps_per_stage", "environment steps")


SCHEDULES: dict[str, type[Schedule]] = {
    schedule.name: schedule for schedule in (Curriculum, RandomHorizons, Geometric, DecayingCap, TimeCurriculum, FixedHorizon)
}
