import json
import math

import pytest

from sb3_jsrl import Curriculum, stage_horizons
from sb3_jsrl.schedules import GuideMeasurement, MovingAverageRule, SequentialTestRule

NO_GUIDE = GuideMeasurement.nothing()


def test_stage_horizons_follow_the_paper_and_end_at_zero():
    assert stage_horizons(100, 10) == [90, 80, 70, 60, 50, 40, 30, 20, 10, 0]
    assert stage_horizons(12, 10) == [11, 10, 8, 7, 6, 5, 4, 2, 1, 0]
    assert stage_horizons(5, 1) == [0]


@pytest.mark.parametrize("max_horizon, n_stages", [(0, 10), (10, 0)])
def test_stage_horizons_refuse_empty_curricula(max_horizon, n_stages):
    with pytest.raises(ValueError):
        stage_horizons(max_horizon, n_stages)


def test_stages_that_round_to_the_same_horizon_are_merged_and_the_plan_says_so():
    # H1 = 9.4 is measured as 9: ten stages round to [8, 7, 6, 5, 4, 4, 3, 2, 1, 0].
    assert stage_horizons(9, 10) == [8, 7, 6, 5, 4, 4, 3, 2, 1, 0]
    curriculum = Curriculum(n_stages=10)
    curriculum.start(GuideMeasurement.of_episodes([1.0] * 5, [9, 9, 10, 9, 10]), None)
    assert curriculum.horizons == [8, 7, 6, 5, 4, 3, 2, 1, 0]
    assert "10 stages of H1 = 9 round to 9 distinct horizons: the stages at h = 4 are merged" in curriculum.describe()
    # Distinct horizons are left alone, and horizons given by the user are used as given, with a warning.
    distinct = Curriculum(max_horizon=100)
    distinct.start(NO_GUIDE, None)
    assert distinct.horizons == stage_horizons(100, 10) and "merged" not in distinct.describe()
    with pytest.warns(UserWarning, match=r"horizons \[4, 4, 0\] repeat an h"):
        assert Curriculum(horizons=[4, 4, 0]).horizons == [4, 4, 0]


def test_the_rule_decides_when_the_stage_passes_and_the_last_stage_is_only_recorded():
    curriculum = Curriculum([4, 2, 0], rule=MovingAverageRule(window=2, tolerance=0.0, per_stage_window=True))
    curriculum.start(GuideMeasurement.of_episodes([1.0, 1.0], [4, 4]), None)
    assert curriculum.episode_horizons(3, None).tolist() == [4, 4, 4]  # type: ignore[arg-type]
    assert not curriculum.judge([1.0]).passed  # one evaluation: no full window yet
    assert curriculum.judge([1.0]).passed and curriculum.stage == 1 and curriculum.eval_horizon() == 2
    assert not curriculum.judge([0.2]).passed and not curriculum.judge([1.0]).passed  # (0.2 + 1) / 2 < 1
    assert curriculum.judge([1.0]).passed and curriculum.finished and curriculum.eval_horizon() == 0
    verdict = curriculum.judge([5.0])
    assert not verdict.passed and curriculum.stage == 2


def test_the_default_rule_is_the_sequential_test_and_the_budget_counts_its_evaluations():
    curriculum = Curriculum([4, 2, 0])
    assert isinstance(curriculum.rule, SequentialTestRule)
    curriculum.start(NO_GUIDE, None)
    per_stage = curriculum.rule.fewest_evaluations(10)
    assert curriculum.fewest_evaluations(10) == 2 * per_stage


def test_state_round_trips_through_json_and_resumes_with_its_rule():
    curriculum = Curriculum([3, 1, 0], rule=MovingAverageRule(window=1))
    curriculum.start(GuideMeasurement.of_episodes([0.5, 0.5], [3, 3]), None)
    assert curriculum.judge([0.5]).passed
    state = json.loads(json.dumps(curriculum.state_dict()))
    restored = Curriculum([9, 0])  # another rule and horizons: the saved ones win
    restored.load_state_dict(state)
    assert restored.horizons == [3, 1, 0] and restored.stage == 1
    assert isinstance(restored.rule, MovingAverageRule) and restored.rule.best == 0.5
    assert restored.state_dict() == state


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"horizons": []}, "at least one stage"),
        ({"horizons": [2, -1]}, "non-negative"),
        ({"horizons": [2.5]}, "non-negative whole"),
        ({"horizons": [2**63]}, "at most 2\\*\\*62"),
        ({"max_horizon": 0}, "max_horizon must be a positive whole number of steps"),
        ({"n_stages": 1.5}, "n_stages must be a positive whole number of stages"),
        ({"horizons": [1], "max_horizon": 3}, "not both"),
    ],
)
def test_bad_curricula_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Curriculum(**kwargs)


def test_a_rule_that_is_no_stage_rule_is_refused():
    with pytest.raises(TypeError, match="rule must be a StageRule"):
        Curriculum([1, 0], rule=lambda returns: True)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "change, message",
    [
        ({"stage": 1.5}, "saved stage must be a non-negative whole number"),
        ({"stage": 3}, "outside the saved horizons"),
        ({"horizons": [2**62 + 1, 0, 0]}, "at most 2\\*\\*62"),
        ({"name": "random"}, "not 'curriculum'"),
    ],
)
def test_a_tampered_state_is_refused(change, message):
    curriculum = Curriculum([2, 1, 0], rule=MovingAverageRule())
    curriculum.start(NO_GUIDE, None)
    with pytest.raises(ValueError, match=message):
        Curriculum([2, 1, 0]).load_state_dict({**curriculum.state_dict(), **change})
    state = curriculum.state_dict()
    del state["rule"]
    with pytest.raises(ValueError, match="has no 'rule'"):
        Curriculum([2, 1, 0]).load_state_dict(state)
    assert math.isinf(curriculum.rule.best)
