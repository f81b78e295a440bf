"""
Stage rules: when the combined policy has mastered a stage of the JSRL curriculum, judged on one evaluation at a time.

Pure Python and numpy (no SB3), so a rule can be simulated, tested and resumed on its own. The derivations and the
measured error rates are in docs/algorithm.md ("Stage rules") and docs/benchmarks.md.
"""

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class StageVerdict:
    """
    What one evaluation decided.

    :param passed: this evaluation passes the current stage
    :param statistic: what the rule compared (moving average, test statistic); nan while undecided
    :param target: what the statistic had to reach; nan if none
    """

    passed: bool
    statistic: float
    target: float


def _episode_returns(values: Sequence[float] | np.ndarray, name: str) -> np.ndarray:
    """
    :param values: per-episode returns given to a rule
    :param name: their name, for the message
    :return: them as a 1-d float array
    :raises ValueError: unless they are a non-empty sequence of finite numbers
    """
    if isinstance(values, np.ndarray):
        if values.dtype.kind not in "iuf":
            raise ValueError(f"{name} must hold numbers (one return per episode), got an array of {values.dtype}")
    elif isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
        raise ValueError(f"{name} must be a sequence of per-episode returns, got {values!r}")
    elif any(isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)) for v in values):
        raise ValueError(f"{name} must hold numbers (one return per episode), got {list(values)!r}")
    array = np.asarray(values, dtype=np.float64).reshape(-1)
    if array.size == 0:
        raise ValueError(f"{name} must hold at least one episode's return, got an empty sequence")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite numbers, got {array.tolist()}")
    return array


def _zeros_and_ones(returns: np.ndarray) -> bool:
    """:return: whether every return is 0 or 1 (a success rate)"""
    return bool(((returns == 0.0) | (returns == 1.0)).all())


def _number(state: dict[str, Any], key: str, *, optional: bool = False) -> float | None:
    """
    :param state: a rule's saved state
    :param key: the key of a finite number in it
    :param optional: whether ``None`` is allowed
    :return: the number as a float (or ``None``)
    :raises ValueError: when the key is missing, not a number, or NaN / infinite
    """
    if key not in state:
        raise ValueError(f"stage rule state has no {key!r} (keys: {sorted(state)})")
    value = state[key]
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"stage rule state's {key!r} must be a finite number{' or None' if optional else ''}, got {value!r}")
    return float(value)


def _count(state: dict[str, Any], key: str) -> int:
    """:return: the non-negative whole number ``state[key]``, or a ValueError naming it"""
    value = state.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"stage rule state's {key!r} must be a non-negative whole number, got {value!r}")
    return value


def _flag(state: dict[str, Any], key: str) -> bool:
    """:return: the bool ``state[key]``, or a ValueError naming it"""
    value = state.get(key)
    if not isinstance(value, bool):
        raise ValueError(f"stage rule state's {key!r} must be true or false, got {value!r}")
    return value


def _check_name(state: dict[str, Any], name: str) -> None:
    """:raises ValueError: unless ``state`` is a dict saved by the rule called ``name``"""
    if not isinstance(state, dict):
        raise ValueError(f"a stage rule state must be a dict, got {type(state).__name__}")
    if state.get("name") != name:
        raise ValueError(f"this state is for the stage rule {state.get('name')!r}, not {name!r}")


class StageRule(ABC):
    """
    Decides, one evaluation at a time, whether the combined policy has mastered the current stage. A rule keeps its
    own per-stage state (it knows nothing of horizons): :meth:`judge` moves it to the next stage on a pass.
    """

    #: the key of this rule in :func:`rule_from_state`'s table, saved as ``state_dict()["name"]``
    name: str

    @abstractmethod
    def start(self, reference_returns: Sequence[float] | np.ndarray | None) -> None:
        """
        Begin a new run (a resumed run calls :meth:`load_state_dict` instead).

        :param reference_returns: the guide's measured per-episode returns (``None``: none measured)
        """

    @abstractmethod
    def judge(self, episode_returns: Sequence[float] | np.ndarray) -> StageVerdict:
        """
        One evaluation of the current stage; on a pass the rule moves its own per-stage state to the next stage.

        :param episode_returns: the evaluation's per-episode returns
        :return: what the evaluation decided
        """

    @abstractmethod
    def fewest_evaluations(self, n_eval_episodes: int) -> int:
        """
        :param n_eval_episodes: episodes per evaluation
        :return: the fewest evaluations that can pass one stage (a lower bound, for the budget check)
        """

    @abstractmethod
    def describe(self) -> str:
        """:return: one line for the plan, naming the rule's tolerance or its test and error rates"""

    @abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """:return: the rule's parameters and state, JSON-safe, with its ``"name"``"""

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None:
        """
        :param state: what :meth:`state_dict` returned
        :raises ValueError: on NaN / infinite numbers, missing keys or wrong types
        """


def _check_evaluations(n_eval_episodes: int) -> None:
    """:raises ValueError: unless ``n_eval_episodes`` is a positive whole number"""
    if isinstance(n_eval_episodes, bool) or not isinstance(n_eval_episodes, (int, np.integer)) or n_eval_episodes < 1:
        raise ValueError(f"n_eval_episodes must be a positive whole number of episodes, got {n_eval_episodes!r}")


class MovingAverageRule(StageRule):
    """
    The paper's stage rule (Uchendu et al. 2023, Algorithm 1): "if the current moving average is close enough to the
    best previous moving average, move on". The moving average is the mean of the last ``window`` evaluations' mean
    returns; a stage passes when it reaches ``best - tolerance * |best|`` (``|best|`` keeps the rule right for
    negative returns), where ``best`` is the largest moving average so far, over every evaluation with a full window
    in any stage, starting from the guide's mean return when ``best_from_guide``; with ``threshold`` given, when it
    reaches ``threshold`` instead. Until the window is full the stage cannot pass.

    ``per_stage_window=False`` is the paper's reading: the window runs over the last ``window`` evaluations whatever
    their stage, so the evaluation after a pass can pass the next stage. ``per_stage_window=True`` is sb3-jsrl 0.1's
    variant: the window holds only the current stage's evaluations, so every stage needs a full window of its own.

    State keys (:meth:`state_dict`): ``"name"`` (``"moving_average"``), the parameters ``"window"``, ``"tolerance"``,
    ``"threshold"`` (number or ``None``), ``"per_stage_window"``, ``"best_from_guide"``; ``"best"``, the best moving
    average so far (``None`` before there is one); ``"means"``, the mean returns of the evaluations in the current
    window, oldest first (at most ``window``; with ``per_stage_window``, the current stage's only). sb3-jsrl 0.1's
    saved ``"curriculum"`` maps onto it as ``best = best_moving_average`` and
    ``means = [e["mean_return"] for e in evaluations if e["stage"] == stage][-window:]`` with ``per_stage_window=True``.

    :param window: evaluations in the moving average (paper: 3 for grasping, 5 for D4RL)
    :param tolerance: relative tolerance on the best moving average, in [0, 1) (paper: 0-5% works, 15% hurts)
    :param threshold: absolute moving average that passes a stage; replaces the relative target when given
    :param per_stage_window: whether the window holds the current stage's evaluations only (sb3-jsrl 0.1)
    :param best_from_guide: whether ``best`` starts from the guide's mean return (else from the first full window)
    """

    name = "moving_average"

    def __init__(
        self,
        window: int = 3,
        tolerance: float = 0.05,
        threshold: float | None = None,
        per_stage_window: bool = False,
        best_from_guide: bool = True,
    ) -> None:
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
            raise ValueError(f"window must be a positive whole number of evaluations, got {window!r}")
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not 0.0 <= tolerance < 1.0:
            raise ValueError(f"tolerance must be a fraction in [0, 1), got {tolerance!r}")
        if threshold is not None and (
            isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not math.isfinite(threshold)
        ):
            raise ValueError(f"threshold must be a finite return (or None), got {threshold!r}")
        for flag_name, flag in (("per_stage_window", per_stage_window), ("best_from_guide", best_from_guide)):
            if not isinstance(flag, bool):
                raise ValueError(f"{flag_name} must be True or False, got {flag!r}")
        self.window = int(window)
        self.tolerance = float(tolerance)
        self.threshold = None if threshold is None else float(threshold)
        self.per_stage_window = per_stage_window
        self.best_from_guide = best_from_guide
        self.best = -math.inf
        self.means: list[float] = []

    @property
    def target(self) -> float:
        """The moving average that passes the current stage: ``threshold``, or ``best - tolerance * |best|``."""
        if self.threshold is not None:
            return self.threshold
        return self.best - self.tolerance * abs(self.best)

    def start(self, reference_returns: Sequence[float] | np.ndarray | None) -> None:
        """
        Begin a new run: an empty window, and ``best`` from the guide's mean return (when ``best_from_guide``).

        :param reference_returns: the guide's measured per-episode returns (``None``: none measured)
        """
        self.means = []
        self.best = -math.inf
        if reference_returns is not None:
            reference = _episode_returns(reference_returns, "reference_returns")
            if self.best_from_guide:
                self.best = float(reference.mean())

    def judge(self, episode_returns: Sequence[float] | np.ndarray) -> StageVerdict:
        """
        Add this evaluation's mean to the window; with a full window, update ``best`` and compare.

        :param episode_returns: the evaluation's per-episode returns
        :return: the moving average (nan until the window is full) against its target
        """
        self.means = [*self.means, float(_episode_returns(episode_returns, "episode_returns").mean())][-self.window :]
        if len(self.means) < self.window:
            return StageVerdict(passed=False, statistic=math.nan, target=self._reported_target())
        moving_average = sum(self.means) / self.window
        # A window at least as good as the best passes either way, so updating first changes no decision.
        self.best = max(self.best, moving_average)
        target = self.target
        passed = moving_average >= target
        if passed and self.per_stage_window:
            self.means = []
        return StageVerdict(passed=passed, statistic=moving_average, target=target)

    def _reported_target(self) -> float:
        """:return: the current target, nan while there is none (no threshold, no best yet)"""
        return self.target if math.isfinite(self.target) else math.nan

    def fewest_evaluations(self, n_eval_episodes: int) -> int:
        """
        :param n_eval_episodes: episodes per evaluation (the rule does not depend on it)
        :return: ``window`` with ``per_stage_window``; else 1 (a run's first stage also waits for its first full
            window, ``window - 1`` evaluations more)
        """
        _check_evaluations(n_eval_episodes)
        return self.window if self.per_stage_window else 1

    def describe(self) -> str:
        """:return: one line for the plan"""
        scope = "of this stage's evaluations" if self.per_stage_window else "of evaluations"
        if self.threshold is not None:
            rule = f"reaches {self.threshold:g}"
        else:
            start = "the guide's return" if self.best_from_guide else "the first full window"
            rule = f"within {self.tolerance:.0%} of the best moving average so far (from {start})"
        return f"moving average of the last {self.window} evaluations {scope} {rule} (the paper's rule)"

    def state_dict(self) -> dict[str, Any]:
        """:return: JSON-safe parameters and state (see the class docstring)"""
        return {
            "name": self.name,
            "window": self.window,
            "tolerance": self.tolerance,
            "threshold": self.threshold,
            "per_stage_window": self.per_stage_window,
            "best_from_guide": self.best_from_guide,
            "best": None if math.isinf(self.best) else self.best,
            "means": list(self.means),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """
        :param state: what :meth:`state_dict` returned; its parameters replace this rule's
        :raises ValueError: on NaN / infinite numbers, missing keys or wrong types
        """
        _check_name(state, self.name)
        saved = MovingAverageRule(
            window=_count(state, "window"),
            tolerance=_number(state, "tolerance"),  # type: ignore[arg-type]
            threshold=_number(state, "threshold", optional=True),
            per_stage_window=_flag(state, "per_stage_window"),
            best_from_guide=_flag(state, "best_from_guide"),
        )
        best = _number(state, "best", optional=True)
        means = state.get("means")
        if not isinstance(means, list) or len(means) > saved.window:
            raise ValueError(f"stage rule state's 'means' must be a list of at most {saved.window} returns, got {means!r}")
        means = [_number({"means": m}, "means") for m in means]
        self.__dict__.update(saved.__dict__)
        self.best = -math.inf if best is None else best
        self.means = means  # type: ignore[assignment]


@dataclass
class _Pool:
    """Episodes pooled as a count, a mean and a sum of squared deviations (Welford), so a state stays small."""

    n: int = 0
    mean: float = 0.0
    m2: float = 0.0

    def add(self, values: np.ndarray) -> None:
        """:param values: returns to pool (Chan et al.'s parallel update, exact for any batch)"""
        n, mean = values.size, float(values.mean())
        deviations = values - mean
        m2 = float(deviations @ deviations)
        total = self.n + n
        delta = mean - self.mean
        self.m2 += m2 + delta**2 * self.n * n / total
        self.mean += delta * n / total
        self.n = total

    def merge(self, other: "_Pool") -> None:
        """:param other: another pool, added to this one"""
        if other.n == 0:
            return
        total = self.n + other.n
        delta = other.mean - self.mean
        self.m2 += other.m2 + delta**2 * self.n * other.n / total
        self.mean += delta * other.n / total
        self.n = total

    def to_dict(self) -> dict[str, Any]:
        """:return: JSON-safe"""
        return {"n": self.n, "mean": self.mean, "m2": self.m2}

    @classmethod
    def from_dict(cls, data: Any, key: str) -> "_Pool":
        """
        :param data: what :meth:`to_dict` returned
        :param key: its key in the rule's state, for the message
        :return: the pool
        """
        if not isinstance(data, dict):
            raise ValueError(f"stage rule state's {key!r} must be a dict with n, mean and m2, got {data!r}")
        pool = cls(n=_count(data, "n"), mean=_number(data, "mean"), m2=_number(data, "m2"))  # type: ignore[arg-type]
        if pool.m2 < 0:
            raise ValueError(f"stage rule state's {key!r} has a negative m2 ({pool.m2})")
        return pool


class SequentialTestRule(StageRule):
    """
    The default stage rule: Wald's sequential probability ratio test (SPRT) of "the current stage is close enough to
    the reference" against "it is clearly worse", fed with every episode of every evaluation, so that evaluation
    noise is accounted for at stated error rates.

    The **reference** pools episodes: the guide's measured episodes at first, then every episode judged at each
    stage that passed (what the pair has achieved). With 0/1 returns (success rates, reference rate ``r``) the test
    is the Bernoulli SPRT of ``p0 = (1 - tolerance) r`` against ``p1 = (1 - worse) r`` (by default a third of
    ``r``); with any other returns it is the Gaussian SPRT of ``m - tolerance_sd * s`` against ``m - worse_sd * s``,
    where ``m`` and ``s`` are the reference's mean and standard deviation (so the rule does not depend on the
    returns' sign, offset or scale) and the likelihood uses the variance pooled over the reference and the stage.
    The log-likelihood ratio sums over the stage's episodes; the stage passes when the sum reaches
    ``ln((1 - beta) / alpha)``. Where Wald's test would stop and accept "clearly worse", at ``ln(beta / (1 - alpha))``,
    the sum is held instead (it never goes lower), and judging goes on: a learner that improves can still pass later,
    and a clearly worse stage does not get a fresh test, with a fresh chance of a lucky pass, after every restart.
    ``alpha`` is one test's chance of passing a stage that is clearly worse, ``beta`` its chance of reaching the floor
    with a stage that is close enough; the run-level rates, measured, are in docs/benchmarks.md.

    Degenerate references: ``None`` (nothing measured) lets the first evaluation pass the first stage and become
    the reference; a success rate of 0 passes every stage (there is nothing to fall short of); a reference without
    spread (every episode the same return) measures the tolerance in units of ``|m|`` instead (1 if ``m`` is 0).
    Once a return that is not 0 or 1 is seen, the rule judges returns from then on (the stage's sum restarts at 0).

    State keys (:meth:`state_dict`): ``"name"`` (``"sequential_test"``), the parameters, ``"binary"`` (every return
    so far 0 or 1), ``"reference"`` (``None`` or a pool ``{"n", "mean", "m2"}``: count, mean and sum of squared
    deviations), ``"stage_episodes"`` (the current stage's pool) and ``"llr"`` (the current stage's log-likelihood
    ratio).

    :param tolerance: "close enough" for success rates: within this fraction of the reference rate
    :param worse: "clearly worse" for success rates: this fraction or more below the reference rate
    :param tolerance_sd: "close enough" for returns: within this many reference standard deviations
    :param worse_sd: "clearly worse" for returns: this many reference standard deviations or more below
    :param alpha: one test's error rate of passing a clearly worse stage
    :param beta: one test's error rate of flooring a stage that is close enough
    """

    name = "sequential_test"

    def __init__(
        self,
        tolerance: float = 0.05,
        worse: float = 2 / 3,
        tolerance_sd: float = 0.05,
        worse_sd: float = 0.5,
        alpha: float = 0.05,
        beta: float = 0.01,
    ) -> None:
        for key, value in (("tolerance", tolerance), ("worse", worse), ("alpha", alpha), ("beta", beta)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value < 1.0:
                raise ValueError(f"{key} must be a fraction in [0, 1), got {value!r}")
        for key, value in (("tolerance_sd", tolerance_sd), ("worse_sd", worse_sd)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value < math.inf:
                raise ValueError(f"{key} must be a non-negative finite number of standard deviations, got {value!r}")
        if not tolerance < worse:
            raise ValueError(f"tolerance ({tolerance}) must be below worse ({worse}): close enough is less of a drop")
        if not tolerance_sd < worse_sd:
            raise ValueError(f"tolerance_sd ({tolerance_sd}) must be below worse_sd ({worse_sd})")
        if not (alpha > 0.0 and beta > 0.0 and alpha + beta < 1.0):
            raise ValueError(f"alpha and beta must be positive with alpha + beta < 1, got {alpha} and {beta}")
        self.tolerance = float(tolerance)
        self.worse = float(worse)
        self.tolerance_sd = float(tolerance_sd)
        self.worse_sd = float(worse_sd)
        self.alpha = float(alpha)
        self.beta = float(beta)
        self.binary = True
        self.reference: _Pool | None = None
        self.stage_episodes = _Pool()
        self.llr = 0.0

    @property
    def pass_bound(self) -> float:
        """The log-likelihood ratio that passes a stage, ``ln((1 - beta) / alpha)``."""
        return math.log((1.0 - self.beta) / self.alpha)

    @property
    def floor(self) -> float:
        """The log-likelihood ratio below which the sum is held, ``ln(beta / (1 - alpha))``."""
        return math.log(self.beta / (1.0 - self.alpha))

    def start(self, reference_returns: Sequence[float] | np.ndarray | None) -> None:
        """
        Begin a new run, with the guide's episodes as the reference.

        :param reference_returns: the guide's measured per-episode returns (``None``: none measured)
        """
        self.reference = None
        self.binary = True
        if reference_returns is not None:
            reference = _episode_returns(reference_returns, "reference_returns")
            self.binary = _zeros_and_ones(reference)
            self.reference = _Pool()
            self.reference.add(reference)
        self.stage_episodes = _Pool()
        self.llr = 0.0

    def _log_likelihood_ratio(self, returns: np.ndarray) -> float:
        """
        :param returns: this evaluation's episodes (already pooled into ``stage_episodes``)
        :return: their log-likelihood ratio of "close enough" against "clearly worse"
        """
        assert self.reference is not None
        if self.binary:
            rate = self.reference.mean
            p0, p1 = (1.0 - self.tolerance) * rate, (1.0 - self.worse) * rate
            successes = float(returns.sum())
            failures = returns.size - successes
            llr = successes * math.log(p0 / p1) if successes else 0.0
            if failures:  # p0 = 1 (tolerance 0, rate 1): one failure rules "close enough" out
                llr += failures * math.log((1.0 - p0) / (1.0 - p1)) if p0 < 1.0 else -math.inf
            return llr
        scale = self._scale()
        mu0 = self.reference.mean - self.tolerance_sd * scale
        mu1 = self.reference.mean - self.worse_sd * scale
        dof = self.reference.n + self.stage_episodes.n - 2
        variance = (self.reference.m2 + self.stage_episodes.m2) / dof if dof > 0 else 0.0
        if variance <= 0.0:
            variance = scale**2
        return float((mu0 - mu1) / variance * (returns - (mu0 + mu1) / 2.0).sum())

    def _scale(self) -> float:
        """:return: the reference's standard deviation, or ``|mean|`` (else 1) when it has no spread"""
        assert self.reference is not None
        if self.reference.n > 1 and self.reference.m2 > 0.0:
            return math.sqrt(self.reference.m2 / (self.reference.n - 1))
        return abs(self.reference.mean) if self.reference.mean != 0.0 else 1.0

    def judge(self, episode_returns: Sequence[float] | np.ndarray) -> StageVerdict:
        """
        Add this evaluation's episodes to the stage's test; on a pass they join the reference.

        :param episode_returns: the evaluation's per-episode returns
        :return: the test's log-likelihood ratio against the bound that passes
        """
        returns = _episode_returns(episode_returns, "episode_returns")
        if self.binary and not _zeros_and_ones(returns):
            self.binary, self.llr = False, 0.0
        self.stage_episodes.add(returns)
        if self.reference is None or (self.binary and self.reference.mean == 0.0):
            self._next_stage()
            return StageVerdict(passed=True, statistic=math.nan, target=math.nan)
        self.llr += self._log_likelihood_ratio(returns)
        statistic = self.llr
        passed = self.llr >= self.pass_bound
        if passed:
            self._next_stage()
        else:
            self.llr = max(self.llr, self.floor)
        return StageVerdict(passed=passed, statistic=statistic, target=self.pass_bound)

    def _next_stage(self) -> None:
        """The passed stage's episodes join the reference; the next stage's test starts from zero."""
        if self.reference is None:
            self.reference = _Pool()
        self.reference.merge(self.stage_episodes)
        self.stage_episodes = _Pool()
        self.llr = 0.0

    def fewest_evaluations(self, n_eval_episodes: int) -> int:
        """
        :param n_eval_episodes: episodes per evaluation
        :return: for success rates, the evaluations of all-successes that reach the pass bound,
            ``ceil(ln((1 - beta) / alpha) / (n ln((1 - tolerance) / (1 - worse))))``; 1 for returns (one evaluation
            can carry any evidence), without a reference, or with a reference rate of 0
        """
        _check_evaluations(n_eval_episodes)
        if not self.binary or self.reference is None or self.reference.mean == 0.0:
            return 1
        per_success = math.log((1.0 - self.tolerance) / (1.0 - self.worse))
        # A hair below the bound: rounding in the sum must not make the fewest evaluations one more than the truth.
        return max(1, math.ceil(self.pass_bound / (n_eval_episodes * per_success) - 1e-9))

    def describe(self) -> str:
        """:return: one line for the plan"""
        return (
            f"sequential test (SPRT, alpha {self.alpha:g}, beta {self.beta:g}) of close enough (success within"
            f" {self.tolerance:.0%} of the reference's, returns within {self.tolerance_sd:g} sd) against clearly worse"
            f" ({self.worse:.0%} below; {self.worse_sd:g} sd below), reference: the guide's episodes, then the passed stages'"
        )

    def state_dict(self) -> dict[str, Any]:
        """:return: JSON-safe parameters and state (see the class docstring)"""
        return {
            "name": self.name,
            "tolerance": self.tolerance,
            "worse": self.worse,
            "tolerance_sd": self.tolerance_sd,
            "worse_sd": self.worse_sd,
            "alpha": self.alpha,
            "beta": self.beta,
            "binary": self.binary,
            "reference": None if self.reference is None else self.reference.to_dict(),
            "stage_episodes": self.stage_episodes.to_dict(),
            "llr": self.llr,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """
        :param state: what :meth:`state_dict` returned; its parameters replace this rule's
        :raises ValueError: on NaN / infinite numbers, missing keys or wrong types
        """
        _check_name(state, self.name)
        saved = SequentialTestRule(
            **{key: _number(state, key) for key in ("tolerance", "worse", "tolerance_sd", "worse_sd", "alpha", "beta")}  # type: ignore[arg-type]
        )
        binary = _flag(state, "binary")
        reference = None if state.get("reference", ...) is None else _Pool.from_dict(state.get("reference"), "reference")
        stage_episodes = _Pool.from_dict(state.get("stage_episodes"), "stage_episodes")
        llr = _number(state, "llr")
        if reference is not None and reference.n == 0:
            raise ValueError("stage rule state's 'reference' pools no episode (save None when nothing was measured)")
        if binary and reference is not None and not 0.0 <= reference.mean <= 1.0:
            raise ValueError(f"stage rule state says 0/1 returns but its reference rate is {reference.mean}")
        self.__dict__.update(saved.__dict__)
        self.binary, self.reference, self.stage_episodes, self.llr = binary, reference, stage_episodes, llr  # type: ignore[assignment]


#: the stage rules a saved state may name; nothing else is ever built from a file
STAGE_RULES: dict[str, type[StageRule]] = {rule.name: rule for rule in (MovingAverageRule, SequentialTestRule)}


def rule_from_state(state: dict[str, Any]) -> StageRule:
    """
    :param state: what a rule's ``state_dict()`` returned
    :return: that rule, with its parameters and state, from the fixed table :data:`STAGE_RULES` (never an import)
    :raises ValueError: when the state names no known rule or is malformed
    """
    if not isinstance(state, dict):
        raise ValueError(f"a stage rule state must be a dict, got {type(state).__name__}")
    name = state.get("name")
    if not isinstance(name, str) or name not in STAGE_RULES:
        raise ValueError(f"unknown stage rule {name!r}; expected one of {sorted(STAGE_RULES)}")
    rule = STAGE_RULES[name]()
    rule.load_state_dict(state)
    return rule
