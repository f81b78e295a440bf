import json
import math

import pytest

from sb3_jsrl import Curriculum, stage_horizons


def test_stage_horizons_follow_the_paper_and_end_at_zero():
    assert stage_horizons(100, 10) == [90, 80, 70, 60, 50, 40, 30, 20, 10, 0]
    assert stage_horizons(12, 10) == [11, 10, 8, 7, 6, 5, 4, 2, 1, 0]
    assert stage_horizons(5, 1) == [0]


@pytest.mark.parametrize("max_horizon, n_stages", [(0, 10), (10, 0)])
def test_stage_horizons_refuse_empty_curricula(max_horizon, n_stages):
    with pytest.raises(ValueError):
        stage_horizons(max_horizon, n_stages)


def test_a_stage_is_judged_only_on_a_full_window_of_its_own_evaluations():
    curriculum = Curriculum([4, 2, 0], window=2, tolerance=0.0)
    assert not curriculum.record(1, 1.0)  # one evaluation: not judged yet
    assert curriculum.record(2, 1.0)  # moving average 1.0 = best
    assert curriculum.stage == 1 and math.isnan(curriculum.moving_average)
    # The learner is worse at the harder stage: it waits until it matches the best again.
    assert not curriculum.record(3, 0.2)
    assert not curriculum.record(4, 0.4)
    assert not curriculum.record(5, 1.0)  # window (0.4, 1.0) -> 0.7 < 1.0
    assert curriculum.record(6, 1.0)
    assert curriculum.horizon == 0 and curriculum.finished
    assert not curriculum.record(7, 5.0) and curriculum.stage == 2


def test_evaluations_to_finish_is_a_full_window_for_every_stage_before_the_last():
    always = Curriculum(stage_horizons(10, 10), window=3, threshold=0.0)  # every full window passes
    assert always.evaluations_to_finish == 27
    for n in range(1, 28):
        always.record(n, 1.0)
        assert always.finished == (n == 27) and always.evaluations_to_finish == 27 - n
    curriculum = Curriculum([4, 2, 0], window=2, threshold=1.0)
    curriculum.record(1, 0.0)
    curriculum.record(2, 0.0)  # a full window, not mastered: the next evaluation may pass it
    assert curriculum.stage == 0 and curriculum.evaluations_to_finish == 3
    curriculum.record(3, 1.0)
    curriculum.record(4, 1.0)
    assert curriculum.stage == 1 and curriculum.evaluations_to_finish == 2


def test_tolerance_is_relative_and_sign_safe_for_negative_returns():
    curriculum = Curriculum([2, 1, 0], window=1, tolerance=0.1)
    assert curriculum.record(1, -100.0)  # best -100
    assert not curriculum.record(2, -111.0)  # below -100 - 10
    assert curriculum.record(3, -109.0)
    assert curriculum.best_moving_average == -100.0


def test_threshold_replaces_the_relative_rule():
    curriculum = Curriculum([2, 0], window=1, threshold=0.8)
    assert not curriculum.record(1, 0.5)  # the best so far, but under the threshold
    assert curriculum.record(2, 0.9)


def test_record_without_advancing_only_records():
    curriculum = Curriculum([2, 0], window=1)
    assert not curriculum.record(1, 1.0, advance=False)
    assert curriculum.stage == 0 and len(curriculum.evaluations) == 1


def test_state_round_trips_through_json():
    curriculum = Curriculum([3, 1, 0], window=2, tolerance=0.05, threshold=None)
    fresh = Curriculum.from_dict(json.loads(json.dumps(curriculum.to_dict())))
    assert fresh == curriculum and fresh.best_moving_average == -math.inf
    for t, value in enumerate([0.5, 0.5, 0.1]):
        curriculum.record(t, value)
    restored = Curriculum.from_dict(json.loads(json.dumps(curriculum.to_dict())))
    assert restored == curriculum and restored.stage == 1


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"horizons": []}, "at least one stage"),
        ({"horizons": [2, -1]}, "non-negative"),
        ({"horizons": [2.5]}, "non-negative whole"),
        ({"horizons": [1], "window": 0}, "window"),
        ({"horizons": [1], "tolerance": 1.5}, "tolerance"),
    ],
)
def test_bad_curricula_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Curriculum(**kwargs)


def test_non_finite_returns_are_refused():
    with pytest.raises(ValueError, match="finite"):
        Curriculum([1, 0]).record(1, math.nan)
