"""Where each JSRL trial's curriculum went: a stage table per task for the report, and ``curricula.csv``, one row per
evaluation of every JSRL-curriculum trial (the record the reproduction's statements about curricula come from)."""

import csv
import io
import math
from typing import Any

Trial = tuple[str, str, int]
CURRICULA_COLUMNS = [
    "task",
    "method",
    "seed",
    "timestep",
    "stage",
    "horizon",
    "mean_return",
    "target",
    "guide_return",
    "guide_return_low",
    "guide_return_high",
    "guide_steps",
]


def _cell(value: Any) -> Any:
    """A CSV cell: a finite number or a string as it is, anything unknown (absent, ``null``, non-finite) blank."""
    if value is None or isinstance(value, bool):
        return ""
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    return value if isinstance(value, (int, float, str)) else ""


def _guide_measurement(state: dict[str, Any]) -> tuple[Any, Any, Any]:
    """:return: the guide's measured mean return and its 95% interval, blank where the state does not hold them"""
    measurement = state.get("guide_measurement")
    if not isinstance(measurement, dict):
        return "", "", ""
    interval = measurement.get("ci95")
    low, high = interval if isinstance(interval, list) and len(interval) == 2 else (None, None)
    return _cell(measurement.get("mean_return")), _cell(low), _cell(high)


def curricula_csv(states: dict[Trial, dict[str, Any]]) -> str:
    """
    :param states: each JSRL trial's ``jsrl_state.json`` (checked: :func:`~sb3_jsrl.sweep.records.load_records`)
    :return: ``curricula.csv``: per JSRL-curriculum trial one row per evaluation of the combined policy (``horizon``
        is the stage's when the state does not record it; unknown cells are blank), or one row without an
        evaluation for a trial that had none
    """
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CURRICULA_COLUMNS)
    for (task, method, seed), state in sorted(states.items()):
        if state["strategy"] != "curriculum":
            continue
        curriculum = state["curriculum"]
        horizons = curriculum["horizons"]
        guide = _guide_measurement(state)
        evaluations = curriculum.get("evaluations", [])
        for evaluation in evaluations:
            stage = evaluation["stage"]
            horizon = evaluation.get("horizon", horizons[stage])
            scores = [
                evaluation["timestep"],
                stage,
                _cell(horizon),
                evaluation["mean_return"],
                _cell(evaluation.get("target")),
            ]
            writer.writerow([task, method, seed, *scores, *guide, _cell(evaluation.get("guide_steps"))])
        if not evaluations:
            stage = curriculum["stage"]
            writer.writerow([task, method, seed, "", stage, horizons[stage], "", "", *guide, state["guide_steps"]])
    return buffer.getvalue()


def stage_table(task: str, results: dict[Trial, dict[str, Any]], states: dict[Trial, dict[str, Any]]) -> list[str]:
    """
    :param task: the task
    :param results: the accepted results
    :param states: the accepted JSRL states
    :return: report.md lines: per JSRL trial of the task its strategy, the stage it ended at, the guide's share of
        the environment steps and its guide file's digest (none when the task has no JSRL trial)
    """
    jsrl = sorted(trial for trial, result in results.items() if trial[0] == task and result.get("jsrl_state") is not None)
    if not jsrl:
        return []
    lines = [
        "Where each JSRL trial ended (the learner's curriculum; JSRL-Random draws h anew each episode), and the share of "
        "the environment steps the guide took:",
        "",
        "| method | seed | strategy | stage at the end (last) | h at the end | evaluations | guide's steps / env steps "
        "| guide file sha256 |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for trial in jsrl:
        result, state = results[trial], states.get(trial)
        guide = result.get("guide") or {}
        sha256 = guide.get("sha256")
        digest = sha256[:12] if isinstance(sha256, str) else "scripted" if guide else "-"
        if state is None:
            lines.append(f"| {trial[1]} | {trial[2]} | - | - | - | - | - (jsrl_state.json refused) | {digest} |")
            continue
        curriculum = state["curriculum"]
        env_steps = result["curve"][-1][0]
        share = f"{state['guide_steps']} / {env_steps} = {state['guide_steps'] / env_steps:.2f}" if env_steps else "-"
        if state["strategy"] == "curriculum":
            stage = f"{curriculum['stage']} ({len(curriculum['horizons']) - 1})"
            horizon = str(curriculum["horizons"][curriculum["stage"]])
        else:
            stage, horizon = "-", f"drawn from {min(curriculum['horizons'])}-{max(curriculum['horizons'])}"
        evaluations = len(curriculum.get("evaluations", []))
        lines.append(
            f"| {trial[1]} | {trial[2]} | {state['strategy']} | {stage} | {horizon} | {evaluations} | {share} | {digest} |"
        )
    return [*lines, "", *_mixed_guides(jsrl, results)]


def _mixed_guides(trials: list[Trial], results: dict[Trial, dict[str, Any]]) -> list[str]:
    """:return: a warning per method whose seeds ran behind different guide files (a batch effect to rule out)"""
    seeds: dict[str, dict[str, list[int]]] = {}
    for task, method, seed in trials:
        sha256 = (results[(task, method, seed)].get("guide") or {}).get("sha256")
        if isinstance(sha256, str):
            seeds.setdefault(method, {}).setdefault(sha256[:12], []).append(seed)
    lines = []
    for method, by_digest in seeds.items():
        if len(by_digest) > 1:
            shown = "; ".join(f"{digest}: seeds {', '.join(map(str, group))}" for digest, group in by_digest.items())
            lines.append(f"**{method}'s seeds ran behind {len(by_digest)} different guide files** ({shown}).")
    return [*lines, ""] if lines else []
