"""``model.jsrl_state``: the JSON-safe record of a JSRL run that a saved model carries, its checks (a file may have been
edited) and how a new JSRLCallback resumes from it. sb3-jsrl 0.1's records are read too."""

import math
import warnings
from typing import Any

from sb3_jsrl.common.roll_in import ROLL_INS
from sb3_jsrl.common.schedules import (
    SCHEDULES,
    Curriculum,
    DecayingCap,
    FixedHorizon,
    Geometric,
    RandomHorizons,
    RunClock,
    Schedule,
    TimeCurriculum,
)
from sb3_jsrl.common.stage_rules import MovingAverageRule
from sb3_jsrl.common.validation import MAX_STEPS, check_count, check_horizons, is_number, is_whole_number

# What an evaluation's entry in jsrl_state["curriculum"]["evaluations"] holds; 0.1's entries have the first three.
EVALUATION_KEYS = ("timestep", "stage", "mean_return", "horizon", "target", "statistic", "passed", "guide_steps")


def _blank(name: str) -> Schedule:
    """:return: a schedule of this name whose every parameter a saved state replaces"""
    blanks: dict[str, Schedule] = {
        "curriculum": Curriculum(horizons=[0]),
        "random": RandomHorizons(horizons=[0]),
        "geometric": Geometric(0.0),
        "decaying_cap": DecayingCap(max_horizon=1),
        "time_curriculum": TimeCurriculum(1, horizons=[0]),
        "fixed": FixedHorizon(0),
    }
    return blanks[name]


def _required(data: dict[str, Any], key: str, where: str) -> Any:
    if key not in data:
        raise ValueError(f"The saved jsrl_state's {where} has no {key!r} (keys: {sorted(data)}): it is not sb3-jsrl's")
    return data[key]


def _check_stage(stage: int, horizons: list[int], what: str) -> None:
    """A stage indexes the horizons; a schedule that draws from a distribution has none, and only stage 0."""
    if stage >= max(1, len(horizons)):
        raise ValueError(f"{what} {stage} is outside the saved horizons {horizons} (stages 0 to {max(1, len(horizons)) - 1})")


def _check_evaluation(entry: object, horizons: list[int]) -> None:
    if not isinstance(entry, dict):
        raise ValueError(f"Every saved evaluation must be a dict, got {entry!r}")
    check_count(_required(entry, "timestep", "evaluation"), "a saved evaluation's timestep", "steps", minimum=0)
    stage = check_count(_required(entry, "stage", "evaluation"), "a saved evaluation's stage", "stages", minimum=0)
    _check_stage(stage, horizons, "A saved evaluation's stage")
    mean = _required(entry, "mean_return", "evaluation")
    if not is_number(mean) or not math.isfinite(mean):
        raise ValueError(f"A saved evaluation's mean_return must be a finite number, got {mean!r}")


def _upgraded_0_1(state: dict[str, Any], curriculum: dict[str, Any], horizons: list[int], stage: int) -> dict[str, Any]:
    """:return: the ``"schedule"`` of a 0.1 record: its curriculum with the paper's rule as 0.1 ran it"""
    if state["strategy"] == "random":
        return {"name": "random", "horizons": horizons, "stage": 0}
    rule = MovingAverageRule(
        window=_required(curriculum, "window", "curriculum"),
        tolerance=_required(curriculum, "tolerance", "curriculum"),
        threshold=curriculum.get("threshold"),
        per_stage_window=True,
    )
    best = curriculum.get("best_moving_average")
    if best is not None and (not is_number(best) or not math.isfinite(best)):
        raise ValueError(f"The saved best_moving_average must be a finite number (or None), got {best!r}")
    means = [e["mean_return"] for e in curriculum.get("evaluations", []) if e["stage"] == stage][-rule.window :]
    rule.load_state_dict({**rule.state_dict(), "best": best, "means": means})
    return {"name": "curriculum", "horizons": horizons, "stage": stage, "rule": rule.state_dict()}


def check_jsrl_state(state: object) -> dict[str, Any]:
    """
    Check a saved ``jsrl_state`` (a model's, or one read from a file) and return it in the current form: a 0.1 record
    gains the ``"schedule"`` it implies (the paper's rule with 0.1's per-stage window and its best).

    :param state: the record
    :return: the checked record (a new dict; ``state`` is not changed)
    :raises ValueError: for a record that is not sb3-jsrl's or was edited into one no run can have made: missing keys,
        a NaN or infinite number, a fractional stage or one outside the horizons, horizons above 2**62
    """
    if not isinstance(state, dict):
        raise ValueError(f"jsrl_state must be a dict, got {type(state).__name__}")
    strategy = _required(state, "strategy", "top level")
    if strategy not in SCHEDULES:
        raise ValueError(f"The saved strategy {strategy!r} is none of sb3-jsrl's schedules {sorted(SCHEDULES)}")
    curriculum = _required(state, "curriculum", "top level")
    if not isinstance(curriculum, dict):
        raise ValueError(f"The saved curriculum must be a dict, got {curriculum!r}")
    saved_horizons = _required(curriculum, "horizons", "curriculum")
    staged = SCHEDULES[strategy].staged or strategy == "random"
    horizons = check_horizons(saved_horizons, "the saved horizons") if staged or saved_horizons else []
    stage = check_count(_required(curriculum, "stage", "curriculum"), "the saved stage", "stages", minimum=0)
    _check_stage(stage, horizons, "The saved stage")
    evaluations = curriculum.get("evaluations", [])
    if not isinstance(evaluations, list):
        raise ValueError(f"The saved evaluations must be a list, got {evaluations!r}")
    for entry in evaluations:
        _check_evaluation(entry, horizons)
    roll_in = state.get("roll_in", "visible")
    if roll_in not in ROLL_INS:
        raise ValueError(f"The saved roll_in must be one of {ROLL_INS}, got {roll_in!r}")
    guide_steps = state.get("guide_steps", 0)
    if not is_whole_number(guide_steps) or not 0 <= guide_steps <= MAX_STEPS:
        raise ValueError(f"The saved guide_steps must be a non-negative whole number, got {guide_steps!r}")
    checked = {**state, "curriculum": {**curriculum, "horizons": horizons}, "roll_in": roll_in, "guide_steps": guide_steps}
    if "schedule" not in state:
        checked["schedule"] = _upgraded_0_1(state, curriculum, horizons, stage)
    schedule = checked["schedule"]
    if not isinstance(schedule, dict) or schedule.get("name") != strategy:
        found = schedule.get("name") if isinstance(schedule, dict) else schedule
        raise ValueError(f"The saved schedule {found!r} is not the saved strategy {strategy!r}")
    _blank(strategy).load_state_dict(schedule)  # raises for a state no schedule of its kind can have
    return checked


def resume_schedule(schedule: Schedule, state: dict[str, Any], clock: RunClock) -> None:
    """
    Continue a saved run with the callback's schedule: its state becomes the saved one.

    :param schedule: the callback's schedule
    :param state: the model's checked ``jsrl_state``
    :param clock: the run's step counts
    :raises ValueError: for another kind of schedule than the one the model was trained with
    """
    if state["strategy"] != schedule.name:
        raise ValueError(
            f"The model was trained with strategy={state['strategy']!r}, not {schedule.name!r}; continue with the same "
            f"schedule, or start a new run (reset_num_timesteps=True)"
        )
    given = list(schedule.horizons)
    schedule.load_state_dict(state["schedule"])
    schedule.resume(clock)
    if given and given != schedule.horizons:
        warnings.warn(
            f"Resuming the model's curriculum with horizons {schedule.horizons} at stage {schedule.stage}; the horizons "
            f"{given} given to JSRLCallback are not used"
        )


def saved_schedule(state: dict[str, Any]) -> Schedule:
    """
    :param state: a checked ``jsrl_state`` (:func:`check_jsrl_state`)
    :return: the schedule it saved, to describe (a schedule's callables, such as ``DecayingCap``'s cap, are not saved)
    """
    schedule = _blank(state["strategy"])
    schedule.load_state_dict(state["schedule"])
    return schedule


def passed_stages(curriculum: dict[str, Any]) -> list[tuple[int, int]]:
    """
    :param curriculum: a checked ``jsrl_state["curriculum"]``
    :return: ``(stage, timestep of the evaluation that passed it)`` for every stage before the current one
    """
    passed: dict[int, int] = {}
    for evaluation in curriculum.get("evaluations", []):
        if evaluation["stage"] < curriculum["stage"]:
            passed[evaluation["stage"]] = evaluation["timestep"]
    return sorted(passed.items())
