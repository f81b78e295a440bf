import argparse
import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from sb3_jsrl.common.stage_rules import MovingAverageRule, SequentialTestRule, StageRule, StageVerdict, rule_from_state

HALF = [1.0] * 50 + [0.0] * 50  # a guide measured at 0.5 on 100 episodes


def successes(k: int, n: int = 10) -> list[float]:
    return [1.0] * k + [0.0] * (n - k)


def round_trip(rule: StageRule) -> StageRule:
    return rule_from_state(json.loads(json.dumps(rule.state_dict(), allow_nan=False)))


# MovingAverageRule: the paper's rule


def test_moving_average_paper_reading_carries_the_window_across_stages():
    rule = MovingAverageRule(window=2, tolerance=0.0)
    rule.start([1.0, 1.0])  # best 1.0 from the guide
    assert not rule.judge([1.0]).passed and math.isnan(rule.judge([0.0]).statistic) is False
    verdict = rule.judge([1.0])  # window (0.0, 1.0): 0.5 < 1.0
    assert not verdict.passed and verdict.statistic == 0.5 and verdict.target == 1.0
    assert rule.judge([1.0]).passed  # window (1.0, 1.0)
    assert rule.judge([1.0]).passed  # the next stage passes on one evaluation: the window carried over
    assert rule.fewest_evaluations(10) == 1


def test_moving_average_per_stage_window_needs_a_full_window_of_the_stage_own():
    rule = MovingAverageRule(window=3, tolerance=0.05, per_stage_window=True)
    rule.start(None)  # no guide measured: the first full window sets best and passes
    verdicts = [rule.judge([1.0]) for _ in range(6)]
    assert [v.passed for v in verdicts] == [False, False, True, False, False, True]
    assert math.isnan(verdicts[0].statistic) and math.isnan(verdicts[0].target)
    assert rule.fewest_evaluations(10) == 3


def test_moving_average_first_target_is_the_guide_and_tolerance_is_relative_to_its_size():
    rule = MovingAverageRule(window=1, tolerance=0.1)
    rule.start([-100.0, -100.0])
    assert rule.judge([-111.0]) == StageVerdict(passed=False, statistic=-111.0, target=-110.0)
    assert rule.judge([-109.0]).passed
    unseeded = MovingAverageRule(window=1, tolerance=0.1, best_from_guide=False)
    unseeded.start([5.0])
    assert unseeded.judge([0.5]).passed  # the guide's 5.0 is not the target


def test_moving_average_best_ratchets_on_lucky_windows_as_the_paper_rule_does():
    rule = MovingAverageRule(window=1, tolerance=0.05)
    rule.start([0.5])
    assert rule.judge([0.9]).passed  # a lucky evaluation: a new best
    assert not rule.judge([0.5]).passed  # the guide's own level no longer passes
    assert rule.best == 0.9


def test_moving_average_threshold_replaces_the_relative_target():
    rule = MovingAverageRule(window=1, threshold=0.8)
    rule.start([0.1])
    assert not rule.judge([0.5]).passed
    assert rule.judge([0.9]) == StageVerdict(passed=True, statistic=0.9, target=0.8)


@pytest.mark.parametrize("per_stage_window", [False, True])
def test_moving_average_state_round_trips_and_continues_identically(per_stage_window):
    rule = MovingAverageRule(window=3, tolerance=0.05, per_stage_window=per_stage_window)
    rule.start([0.5] * 10)
    rng = np.random.default_rng(0)
    evaluations = [(rng.random(10) < 0.5).astype(float).tolist() for _ in range(20)]
    for returns in evaluations[:7]:
        rule.judge(returns)
    restored = round_trip(rule)
    assert isinstance(restored, MovingAverageRule) and restored.state_dict() == rule.state_dict()
    assert [rule.judge(r) for r in evaluations[7:]] == [restored.judge(r) for r in evaluations[7:]]


def test_moving_average_state_expresses_a_saved_0_1_curriculum():
    curriculum = {"window": 3, "tolerance": 0.05, "threshold": None, "stage": 1, "best_moving_average": 0.6}
    stage_means = [0.5, 0.7]  # the current stage's evaluations
    rule = rule_from_state(
        {
            "name": "moving_average",
            **{key: curriculum[key] for key in ("window", "tolerance", "threshold")},
            "per_stage_window": True,
            "best_from_guide": True,
            "best": curriculum["best_moving_average"],
            "means": stage_means,
        }
    )
    verdict = rule.judge([0.6])  # completes the stage's window: (0.5 + 0.7 + 0.6) / 3 = 0.6 >= 0.6 - 0.03
    assert verdict.passed and verdict.statistic == pytest.approx(0.6) and verdict.target == pytest.approx(0.57)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"best": math.nan}, "'best' must be a finite number"),
        ({"best": math.inf}, "'best' must be a finite number"),
        ({"window": 2.5}, "'window' must be a non-negative whole number"),
        ({"window": True}, "'window' must be a non-negative whole number"),
        ({"tolerance": "0.05"}, "'tolerance' must be a finite number"),
        ({"per_stage_window": 1}, "'per_stage_window' must be true or false"),
        ({"means": [0.1, 0.2, 0.3, 0.4]}, "at most 3 returns"),
        ({"means": [math.nan]}, "'means' must be a finite number"),
        ({"means": "0.5"}, "'means' must be a list"),
        ({"name": "sequential_test"}, "not 'moving_average'"),
    ],
)
def test_moving_average_refuses_tampered_states(change, message):
    state = {**MovingAverageRule().state_dict(), **change}
    with pytest.raises(ValueError, match=message):
        MovingAverageRule().load_state_dict(state)


def test_moving_average_refuses_missing_keys():
    state = MovingAverageRule().state_dict()
    del state["best"]
    with pytest.raises(ValueError, match="no 'best'"):
        rule_from_state(state)


# SequentialTestRule: the default


def test_sequential_test_passes_a_pair_as_good_as_the_guide_and_holds_a_collapsed_one():
    good, collapsed = SequentialTestRule(), SequentialTestRule()
    good.start(HALF)
    collapsed.start(HALF)
    # 5 of 10 at a reference of 0.5: +2.93 per evaluation against a bound of ln(0.99 / 0.05) = 2.99
    assert [good.judge(successes(5)).passed for _ in range(2)] == [False, True]
    assert not any(collapsed.judge(successes(2)).passed for _ in range(60))  # 0.2, below a third of 0.5 + margin
    assert collapsed.llr == pytest.approx(collapsed.floor)


def test_sequential_test_keeps_judging_so_a_learner_that_improves_passes_later():
    rule = SequentialTestRule()
    rule.start(HALF)
    for _ in range(30):
        assert not rule.judge(successes(0)).passed
    # From the floor, ln(0.01 / 0.95) = -4.55, three evaluations at the guide's level reach +2.99 (two do not).
    assert [rule.judge(successes(5)).passed for _ in range(3)] == [False, False, True]


def test_sequential_test_pools_the_passed_stage_into_the_reference():
    rule = SequentialTestRule()
    rule.start(HALF)
    assert rule.judge(successes(10)).passed
    state = rule.state_dict()
    assert state["reference"]["n"] == 110 and state["reference"]["mean"] == pytest.approx(60 / 110)
    assert state["stage_episodes"]["n"] == 0 and state["llr"] == 0.0


def test_sequential_test_on_returns_ignores_sign_offset_and_scale():
    rng = np.random.default_rng(1)
    guide = rng.normal(0.0, 1.0, 100)
    evaluations = [rng.normal(-0.5 if k > 10 else 0.0, 1.0, 10) for k in range(40)]
    verdicts = []
    for scale, offset in ((1.0, 0.0), (20.0, -100.0), (0.01, 3.0)):
        rule = SequentialTestRule()
        rule.start((guide * scale + offset).tolist())
        verdicts.append([rule.judge((e * scale + offset).tolist()).passed for e in evaluations])
    assert verdicts[0] == verdicts[1] == verdicts[2]
    assert any(verdicts[0]) and not all(verdicts[0])


def test_sequential_test_on_negative_returns_passes_the_equal_pair_and_holds_the_worse():
    rng = np.random.default_rng(2)
    good, worse = SequentialTestRule(), SequentialTestRule()
    guide = rng.normal(-200.0, 30.0, 100).tolist()
    good.start(guide)
    worse.start(guide)
    assert sum(good.judge(rng.normal(-200.0, 30.0, 10).tolist()).passed for _ in range(60)) >= 9  # ten stages
    assert not any(worse.judge(rng.normal(-230.0, 30.0, 10).tolist()).passed for _ in range(60))


def test_sequential_test_switches_to_returns_when_a_return_is_not_0_or_1():
    rule = SequentialTestRule()
    rule.start(HALF)
    rule.judge(successes(3))
    assert rule.binary and rule.llr != 0.0
    rule.judge([0.5] * 10)
    assert not rule.binary and rule.state_dict()["stage_episodes"]["n"] == 20


def test_sequential_test_without_a_reference_passes_the_first_stage_and_learns_it():
    rule = SequentialTestRule()
    rule.start(None)
    verdict = rule.judge(successes(4))
    assert verdict.passed and math.isnan(verdict.statistic) and math.isnan(verdict.target)
    assert rule.state_dict()["reference"] == {"n": 10, "mean": 0.4, "m2": pytest.approx(2.4)}
    assert not rule.judge(successes(0)).passed  # the next stage is judged against the first


def test_sequential_test_degenerate_success_rates():
    never = SequentialTestRule()
    never.start([0.0] * 100)  # a guide that never succeeds: nothing to fall short of
    assert never.judge(successes(0)).passed
    always = SequentialTestRule()
    always.start([1.0] * 100)
    assert always.judge(successes(10)).passed
    assert not any(always.judge(successes(3)).passed for _ in range(60))
    strict = SequentialTestRule(tolerance=0.0)  # p0 = 1: one failure floors the sum, with no NaN
    strict.start([1.0] * 100)
    verdict = strict.judge(successes(9))
    assert not verdict.passed and verdict.statistic == -math.inf and strict.llr == strict.floor


def test_sequential_test_reference_without_spread_measures_in_its_size():
    rule, lower = SequentialTestRule(), SequentialTestRule()
    rule.start([500.0] * 100)  # CartPole's solved guide
    lower.start([500.0] * 100)
    assert [rule.judge([500.0] * 10).passed for _ in range(3)] == [False, False, True]  # |m| as the sd: 0.12 an episode
    assert not any(lower.judge([300.0] * 10).passed for _ in range(60))  # below 500 - 0.5 * 500 and the midpoint


@pytest.mark.parametrize("n_eval_episodes", [1, 2, 3, 5, 10, 20])
def test_fewest_evaluations_is_the_real_minimum_for_success_rates(n_eval_episodes):
    rule = SequentialTestRule()
    rule.start(HALF)
    fewest = rule.fewest_evaluations(n_eval_episodes)
    # All successes is the most evidence an evaluation can carry; this many and no fewer pass.
    verdicts = [rule.judge([1.0] * n_eval_episodes).passed for _ in range(fewest)]
    assert verdicts == [False] * (fewest - 1) + [True]
    assert fewest == math.ceil(math.log(0.99 / 0.05) / (n_eval_episodes * math.log(0.95 / (1 / 3))))


def test_fewest_evaluations_is_one_for_returns_and_without_reference():
    rule = SequentialTestRule()
    rule.start([1.0, 2.0, 3.0])
    assert rule.fewest_evaluations(1) == 1 and rule.judge([10.0]).passed
    rule.start(None)
    assert rule.fewest_evaluations(1) == 1
    with pytest.raises(ValueError, match="n_eval_episodes"):
        rule.fewest_evaluations(0)


def test_fewest_evaluations_of_the_moving_average_rule_is_the_real_minimum():
    for per_stage_window in (False, True):
        rule = MovingAverageRule(window=3, threshold=-1.0, per_stage_window=per_stage_window)
        rule.start(None)
        passes = [rule.judge([0.0]).passed for _ in range(12)]
        gaps = np.diff([-1] + [i for i, passed in enumerate(passes) if passed])
        assert gaps.min() == rule.fewest_evaluations(10)  # after the first window: every evaluation or every window


def test_sequential_test_state_round_trips_and_continues_identically():
    rng = np.random.default_rng(3)
    rule = SequentialTestRule()
    rule.start(rng.normal(-5.0, 2.0, 100).tolist())
    evaluations = [rng.normal(-6.0, 2.0, 10).tolist() for _ in range(30)]
    for returns in evaluations[:10]:
        rule.judge(returns)
    restored = round_trip(rule)
    assert isinstance(restored, SequentialTestRule) and restored.state_dict() == rule.state_dict()
    assert [rule.judge(r) for r in evaluations[10:]] == [restored.judge(r) for r in evaluations[10:]]


@pytest.mark.parametrize(
    "change, message",
    [
        ({"llr": math.nan}, "'llr' must be a finite number"),
        ({"llr": -math.inf}, "'llr' must be a finite number"),
        ({"reference": {"n": 10, "mean": math.inf, "m2": 0.0}}, "'mean' must be a finite number"),
        ({"reference": {"n": -1, "mean": 0.5, "m2": 0.0}}, "'n' must be a non-negative whole number"),
        ({"reference": {"n": 0, "mean": 0.0, "m2": 0.0}}, "pools no episode"),
        ({"reference": {"n": 10, "mean": 0.5, "m2": -1.0}}, "negative m2"),
        ({"reference": {"n": 10, "mean": 1.5, "m2": 0.0}}, "reference rate is 1.5"),
        ({"reference": [10, 0.5, 2.5]}, "'reference' must be a dict"),
        ({"stage_episodes": None}, "'stage_episodes' must be a dict"),
        ({"binary": "yes"}, "'binary' must be true or false"),
        ({"alpha": 0.0}, "alpha and beta must be positive"),
        ({"worse": 0.01}, "must be below worse"),
    ],
)
def test_sequential_test_refuses_tampered_states(change, message):
    rule = SequentialTestRule()
    rule.start(HALF)
    state = {**rule.state_dict(), **change}
    with pytest.raises(ValueError, match=message):
        SequentialTestRule().load_state_dict(state)


def test_sequential_test_refuses_missing_keys():
    state = SequentialTestRule().state_dict()
    del state["llr"]
    with pytest.raises(ValueError, match="no 'llr'"):
        rule_from_state(state)


@pytest.mark.parametrize("state", [{"name": "os.system"}, {"name": None}, {}, ["moving_average"]])
def test_rule_from_state_builds_only_rules_of_its_table(state):
    with pytest.raises(ValueError, match=r"unknown stage rule|must be a dict"):
        rule_from_state(state)


@pytest.mark.parametrize("rule", [MovingAverageRule(), SequentialTestRule()])
@pytest.mark.parametrize("returns", [[], [math.nan], [math.inf, 1.0], "1.0", [True, False], None])
def test_rules_refuse_bad_returns(rule, returns):
    rule.start(HALF)
    with pytest.raises(ValueError, match="episode_returns"):
        rule.judge(returns)
    if returns is not None:  # None is "no guide measured"
        with pytest.raises(ValueError, match="reference_returns"):
            rule.start(returns)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"tolerance": 0.7}, "must be below worse"),
        ({"worse": 1.0}, "worse must be a fraction"),
        ({"tolerance_sd": -0.1}, "tolerance_sd must be a non-negative"),
        ({"worse_sd": math.inf}, "worse_sd must be a non-negative"),
        ({"alpha": 0.6, "beta": 0.5}, "alpha \\+ beta < 1"),
        ({"beta": 0.0}, "alpha and beta must be positive"),
    ],
)
def test_sequential_test_refuses_bad_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SequentialTestRule(**kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"window": 0}, "window"),
        ({"tolerance": 1.0}, "tolerance"),
        ({"threshold": math.nan}, "threshold"),
        ({"per_stage_window": 1}, "per_stage_window"),
    ],
)
def test_moving_average_refuses_bad_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MovingAverageRule(**kwargs)


def test_describe_names_the_tolerance_or_the_test_and_its_error_rates():
    assert "within 5% of the best moving average" in MovingAverageRule().describe()
    assert "alpha 0.05, beta 0.01" in SequentialTestRule().describe()
    assert "\n" not in SequentialTestRule().describe() + MovingAverageRule(threshold=1.0).describe()


# The harness's targets (benchmarks/stage_rules.py; the full table, 1000 runs a cell, is on docs/benchmarks.md)


def load_harness():
    sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))  # as when run as a script: its sibling modules
    spec = importlib.util.spec_from_file_location(
        "stage_rules_harness", Path(__file__).parent.parent / "benchmarks/stage_rules.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


HARNESS = load_harness()
SETTINGS = argparse.Namespace(runs=300, stages=10, evaluations=60, episodes=10, guide_episodes=100, drop_stage=0)


@pytest.mark.parametrize(
    "outcomes",
    [HARNESS.bernoulli(0.2), HARNESS.bernoulli(0.5), HARNESS.bernoulli(0.95), HARNESS.gaussian(-100.0, 20.0, 2 / 3)],
)
def test_the_default_rule_meets_both_targets(outcomes):
    # Table at 1000 runs: power 0.96-1.00, specificity 0.93-1.00 on these rows; 300 runs here (standard error < 0.015).
    assert HARNESS.power(SequentialTestRule, outcomes, 0, SETTINGS).value >= 0.9
    assert HARNESS.specificity(SequentialTestRule, outcomes, 1, SETTINGS).value >= 0.9


def test_the_paper_rule_stalls_where_the_default_moves():
    per_stage = HARNESS.RULES["MovingAverageRule(3, 0.05, per_stage_window=True) (0.1)"]
    assert HARNESS.power(per_stage, HARNESS.bernoulli(0.5), 0, SETTINGS).value <= 0.15  # about 0.06 in DESIGN.md
