"""
A sweep's records read back for a report: ``sweep.json`` and every trial's ``result.json`` (and ``jsrl_state.json``),
each checked against its folder, the spec and itself. A file that fails a check is refused, with the reason.
"""

import dataclasses
import hashlib
import json
import math
import re
from typing import Any

from sb3_jsrl.sweep.spec import SweepSpec, config_changes, config_hash
from sb3_jsrl.sweep.storage import JSRL_STATE, RESULT, Storage

_SWEEP_KEYS = ("name", "spec_path", "seeds", "tasks", "methods", "bases", "budget", "eval")
_TRIAL_FOLDER = re.compile(r"trials/([^/]+)/([^/]+)/seed_(0|[1-9][0-9]*)")


@dataclasses.dataclass(frozen=True)
class Refusal:
    """A record the report leaves out: the file, as the user names it, and why."""

    file: str
    reason: str

    def __str__(self) -> str:
        return f"{self.file}: {self.reason}"


@dataclasses.dataclass
class Records:
    """What a report is made of: the accepted results, the JSRL states that belong to them, the refused files."""

    #: (task, method, seed) -> its result.json
    results: dict[tuple[str, str, int], dict[str, Any]]
    #: (task, method, seed) -> its jsrl_state.json, for the JSRL trials whose state was accepted
    states: dict[tuple[str, str, int], dict[str, Any]]
    refused: list[Refusal]
    #: whether the configs were checked against the spec (``sweep.json`` of sb3-jsrl before 0.2 records no spec)
    configs_checked: bool


def _load_json(storage: Storage, key: str) -> Any:
    """:return: the file's content as JSON; :raises ValueError: naming the file, if it is not JSON"""
    text = storage.read_text(key)
    if text is None:
        raise FileNotFoundError(f"{storage.locate(key)} does not exist")
    try:
        return json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{storage.locate(key)} is not valid JSON ({error})") from None


def read_sweep(storage: Storage) -> tuple[dict[str, Any], SweepSpec | None]:
    """
    :param storage: a sweep's storage
    :return: its ``sweep.json`` and the spec it records (``None`` for a record written before specs were recorded)
    :raises FileNotFoundError: without a ``sweep.json``
    :raises ValueError: naming the file, for a record that is not a sweep's
    """
    where = storage.locate("sweep.json")
    if not storage.exists("sweep.json"):
        raise FileNotFoundError(f"{where} does not exist: is {storage.locate()} the --storage of a sweep run?")
    record = _load_json(storage, "sweep.json")
    if not isinstance(record, dict) or any(key not in record for key in _SWEEP_KEYS):
        keys = sorted(record) if isinstance(record, dict) else type(record).__name__
        raise ValueError(f"{where} is not a sweep's record: it has {keys}, expected the keys {list(_SWEEP_KEYS)}")
    for key in ("tasks", "methods", "bases", "eval"):
        if not isinstance(record[key], dict):
            raise ValueError(f"{where}: {key} must be a mapping, got {type(record[key]).__name__}")
    seeds = record["seeds"]
    if not isinstance(seeds, list) or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise ValueError(f"{where}: seeds must be a list of whole numbers, got {record['seeds']!r}")
    spec = None
    if "spec" in record:
        try:
            spec = SweepSpec.from_record(record["spec"], where)
        except TypeError as error:
            raise ValueError(f"{where}: its spec record does not describe a sweep ({error})") from None
    return record, spec


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _curve_problem(curve: Any) -> str | None:
    """:return: what is wrong with a result's curve, ``None`` if nothing"""
    if not isinstance(curve, list) or not curve:
        return "its curve is not a non-empty list of [timestep, mean_return, success_rate] points"
    previous = -1
    for index, point in enumerate(curve):
        if not isinstance(point, list) or len(point) != 3:
            return f"curve point {index} is {point!r}, not [timestep, mean_return, success_rate]"
        timestep, mean_return, success = point
        if not isinstance(timestep, int) or isinstance(timestep, bool) or timestep <= previous:
            return f"curve point {index} has timestep {timestep!r}: expected a whole number above the previous one"
        if not _is_number(mean_return) or not math.isfinite(mean_return):
            return f"curve point {index} (timestep {timestep}) has mean_return {mean_return!r}: expected a finite number"
        if success is not None and not (_is_number(success) and 0 <= success <= 1):
            return f"curve point {index} (timestep {timestep}) has success_rate {success!r}: expected null or in [0, 1]"
        previous = timestep
    return None


def check_result(
    folder: str, result: Any, record: dict[str, Any] | None, spec: SweepSpec | None
) -> tuple[tuple[str, str, int] | None, str | None]:
    """
    :param folder: the result's folder below the storage root (``trials/<task>/<method>/seed_<n>``)
    :param result: its parsed result.json
    :param record: the sweep's ``sweep.json`` (``None``: the task and method are not checked against it)
    :param spec: the spec it records, against whose config the result's is checked (``None``: not checked)
    :return: the trial it is, or ``None`` and why it is refused
    """
    match = _TRIAL_FOLDER.fullmatch(folder)
    if match is None:
        return None, "not in a trial folder (trials/TASK/METHOD/seed_N)"
    task, method, seed = match.group(1), match.group(2), int(match.group(3))
    if not isinstance(result, dict):
        return None, f"holds a {type(result).__name__}, not a trial's result"
    if result.get("complete") is not True:
        return None, 'has no "complete": true'
    recorded = (result.get("task"), result.get("method"), result.get("seed"))
    if recorded != (task, method, seed) or isinstance(result.get("seed"), bool):
        return None, (
            f"says task {recorded[0]!r}, method {recorded[1]!r}, seed {recorded[2]!r}, but lies in the folder of task "
            f"{task!r}, method {method!r}, seed {seed} (a copied or moved file)"
        )
    if record is not None and (task not in record["tasks"] or method not in record["methods"]):
        return None, f"task {task!r} / method {method!r} is not in sweep {record['name']!r}"
    problem = _curve_problem(result.get("curve"))
    if problem is not None:
        return None, problem
    config = result.get("config")
    if "config_sha256" in result and (not isinstance(config, dict) or result["config_sha256"] != config_hash(config)):
        return None, "its config_sha256 is not the hash of its config (the file was edited)"
    if spec is not None:
        changes = config_changes(config, spec.trial_config(task, method, seed))
        if changes:
            return None, f"ran with other settings than the spec's: {'; '.join(changes)} (recorded -> spec)"
    return (task, method, seed), None


def _state_problem(state: Any, result: dict[str, Any], content: bytes) -> str | None:
    """:return: why a JSRL trial's jsrl_state.json is refused, ``None`` if it is not"""
    digest = result.get("jsrl_state_sha256")
    if digest is not None and digest != hashlib.sha256(content).hexdigest():
        return "its sha256 is not the one its result.json recorded (the file of another run, or edited)"
    if not isinstance(state, dict) or state.get("strategy") not in ("curriculum", "random"):
        return 'not a JSRL state (no "strategy": "curriculum" or "random")'
    curriculum = state.get("curriculum")
    if not isinstance(curriculum, dict):
        return "has no curriculum"
    horizons, stage = curriculum.get("horizons"), curriculum.get("stage")
    if not isinstance(horizons, list) or not all(isinstance(h, int) for h in horizons) or not horizons:
        return "its curriculum's horizons are not a list of whole numbers"
    if not isinstance(stage, int) or not 0 <= stage < len(horizons):
        return f"its curriculum's stage {stage!r} is not one of its {len(horizons)} stages"
    evaluations = curriculum.get("evaluations", [])
    if not isinstance(evaluations, list):
        return "its curriculum's evaluations are not a list"
    for index, evaluation in enumerate(evaluations):
        if not (
            isinstance(evaluation, dict)
            and isinstance(evaluation.get("timestep"), int)
            and isinstance(evaluation.get("stage"), int)
            and 0 <= evaluation["stage"] < len(horizons)
            and _is_number(evaluation.get("mean_return"))
            and math.isfinite(evaluation["mean_return"])
        ):
            return f"its curriculum's evaluation {index} is not a timestep, a stage and a finite mean_return"
    guide_steps = state.get("guide_steps")
    if not isinstance(guide_steps, int) or isinstance(guide_steps, bool) or guide_steps < 0:
        return f"its guide_steps {guide_steps!r} is not a whole number >= 0"
    return None


def load_records(storage: Storage, record: dict[str, Any] | None, spec: SweepSpec | None) -> Records:
    """
    Read and check every ``result.json`` below ``<storage>/trials`` and the ``jsrl_state.json`` each JSRL trial names.

    :param storage: the sweep's storage
    :param record: its ``sweep.json`` (``None``: tasks and methods are not checked against it)
    :param spec: the spec it records (``None``: the configs are not checked)
    :return: the accepted results and states, and the refused files
    """
    records = Records(results={}, states={}, refused=[], configs_checked=spec is not None)
    for key in storage.find("trials", RESULT):
        folder = key.rsplit("/", 1)[0]
        try:
            result = json.loads(storage.read_bytes(key) or b"")
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            records.refused.append(Refusal(storage.locate(key), f"not valid JSON ({error})"))
            continue
        trial, reason = check_result(folder, result, record, spec)
        if trial is None:
            records.refused.append(Refusal(storage.locate(key), str(reason)))
            continue
        records.results[trial] = result
        if result.get("jsrl_state") is None:
            continue
        state_key = f"{folder}/{JSRL_STATE}"
        content = storage.read_bytes(state_key)
        if content is None:
            records.refused.append(Refusal(storage.locate(state_key), "missing: its trial's curriculum is not reported"))
            continue
        try:
            state = json.loads(content)
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            problem: str | None = f"not valid JSON ({error})"
        else:
            problem = _state_problem(state, result, content)
        if problem is not None:
            records.refused.append(Refusal(storage.locate(state_key), f"{problem}; its trial's curriculum is not reported"))
        else:
            records.states[trial] = state
    return records
