"""Roll-in schedules and stage rules for :class:`~sb3_jsrl.JSRLCallback` (``JSRLCallback(schedule=...)``,
``Curriculum(rule=...)``); docs/algorithm.md describes each."""

from sb3_jsrl.common.schedules import (
    Curriculum,
    DecayingCap,
    FixedHorizon,
    Geometric,
    GuideMeasurement,
    RandomHorizons,
    RunClock,
    Schedule,
    TimeCurriculum,
    stage_horizons,
)
from sb3_jsrl.common.stage_rules import MovingAverageRule, SequentialTestRule, StageRule, StageVerdict, rule_from_state

__all__ = [
    "Curriculum",
    "DecayingCap",
    "FixedHorizon",
    "Geometric",
    "GuideMeasurement",
    "MovingAverageRule",
    "RandomHorizons",
    "RunClock",
    "Schedule",
    "SequentialTestRule",
    "StageRule",
    "StageVerdict",
    "TimeCurriculum",
    "rule_from_state",
    "stage_horizons",
]
