"""The sweep spec: a YAML file naming tasks x methods x seeds, read, checked and resolved into one config per trial."""

import ast
import dataclasses
import hashlib
import inspect
import json
import math
import re
from pathlib import Path
from typing import Any

from sb3_jsrl.sweep.policies import SWEEP_POLICIES

TRIAL_KINDS = ("sb3", "busy")
_TOP_KEYS = {"name", "budget", "eval", "seeds", "tasks", "methods", "resources", "trial_kind", "busy_seconds"}
_TASK_KEYS = {"env", "env_kwargs", "jsrl", "score_range", "vars"}
_PLACEHOLDER = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")
_METHOD_KEYS = {"algo", "policy", "hyperparams", "jsrl", "zoo", "base", "n_envs", "offline_pretrain"}
_OFFLINE_PRETRAIN_KEYS = {"dataset", "gradient_steps", "batch_size", "cosine_actor_decay", "mix_online"}
_RESOURCE_KEYS = {"cpu", "gpu", "fresh_process"}
# Set by the runner, not by the spec: the trial's seed, its envs and its budget.
_RESERVED_HYPERPARAMS = {"env", "seed", "policy", "verbose"}
_RESERVED_JSRL = {"eval_env"}
# rl_zoo3 keys that change the env stack; a trial builds a plain make_vec_env stack, so these are refused.
_ZOO_UNSUPPORTED = {"normalize", "frame_stack", "env_wrapper", "callback_kwargs", "normalize_kwargs"}
_ZOO_JSRL_WRAPPERS = {"sb3_jsrl.JSRLVecEnvWrapper"}
_ZOO_JSRL_CALLBACKS = {"sb3_jsrl.zoo.ZooJSRLCallback", "sb3_jsrl.JSRLCallback"}


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """
    A checked sweep spec; :func:`load_spec` makes one from a YAML file.

    :param name: the sweep's name
    :param budget: environment steps per trial, guide steps included
    :param eval_freq: evaluate the learner alone every ``eval_freq`` environment steps
    :param eval_episodes: episodes per evaluation
    :param stop_at_success: end a trial at the first evaluation whose success rate reaches this (``None``: run the
        whole budget)
    :param seeds: the seeds of every (task, method) cell
    :param tasks: task name -> its mapping (``env``, ``env_kwargs``, ``jsrl``, ``score_range``, ``vars``)
    :param methods: method name -> its mapping, with a ``zoo`` entry already merged in
    :param resources: per trial: ``cpu``, ``gpu`` (Ray resources) and ``fresh_process`` (a new worker per trial)
    :param trial_kind: ``"sb3"`` (train) or ``"busy"`` (busy-loop ``busy_seconds``: measures the runner itself)
    :param busy_seconds: length of a ``"busy"`` trial
    :param path: the file the spec was read from, if any
    """

    name: str
    budget: int
    eval_freq: int
    eval_episodes: int
    seeds: tuple[int, ...]
    tasks: dict[str, dict[str, Any]]
    methods: dict[str, dict[str, Any]]
    resources: dict[str, Any]
    trial_kind: str = "sb3"
    busy_seconds: float = 1.0
    path: str | None = None
    stop_at_success: float | None = None

    def to_record(self) -> dict[str, Any]:
        """:return: the resolved spec as JSON-safe data, which :meth:`from_record` turns back into this spec"""
        return {**dataclasses.asdict(self), "seeds": list(self.seeds)}

    @classmethod
    def from_record(cls, record: Any, where: str) -> "SweepSpec":
        """
        :param record: what :meth:`to_record` returned (``sweep.json``'s ``spec``)
        :param where: the file it was read from, for the error
        :return: the spec it records
        """
        fields = dataclasses.fields(cls)
        names = {field.name for field in fields}
        required = {field.name for field in fields if field.default is dataclasses.MISSING}
        if not isinstance(record, dict) or not required <= set(record) <= names:
            keys = sorted(record) if isinstance(record, dict) else type(record).__name__
            raise ValueError(
                f"{where}: its spec record has {keys}, expected the keys {sorted(required)} and some of "
                f"{sorted(names - required)}"
            )
        spec = cls(**{**record, "seeds": tuple(_check_seeds(record["seeds"]))})
        for name in ("tasks", "methods", "resources"):
            _mapping(getattr(spec, name), f"{where}: spec.{name}")
        return spec

    def cells(self) -> list[tuple[str, str, int]]:
        """:return: every trial as (task, method, seed), task-major, in the spec's order"""
        return [(task, method, seed) for task in self.tasks for method in self.methods for seed in self.seeds]

    def base_of(self, method: str) -> str | None:
        """
        :param method: a method name
        :return: the method a JSRL method is compared with: its ``base`` key, else the only method without ``jsrl``
            that uses the same algorithm; ``None`` for a method without ``jsrl`` or when no single base exists
        """
        entry = self.methods[method]
        if entry["jsrl"] is None:
            return None
        if entry["base"] is not None:
            return str(entry["base"])
        bases = [name for name, other in self.methods.items() if other["jsrl"] is None and other["algo"] == entry["algo"]]
        return bases[0] if len(bases) == 1 else None

    def trial_config(self, task: str, method: str, seed: int) -> dict[str, Any]:
        """
        :param task: a task name of the spec
        :param method: a method name of the spec
        :param seed: a seed: one of the spec's makes a cell of its grid, another one a trial outside it (a check that
            a cell reproduces, which reports leave out)
        :return: the JSON-safe, fully resolved config of that trial (what a worker needs, and what result.json records)
        """
        if task not in self.tasks:
            raise ValueError(f"Unknown task {task!r}; the spec has {sorted(self.tasks)}")
        if method not in self.methods:
            raise ValueError(f"Unknown method {method!r}; the spec has {sorted(self.methods)}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"A trial's seed must be a non-negative integer, got {seed!r}")
        task_entry, method_entry = self.tasks[task], self.methods[method]
        # "{seed}" and the task's vars in a method's strings (a guide's noise seed, the task's dataset) are filled in
        # per trial, so one method serves every task and each cell reproduces.
        values = {**task_entry["vars"], "seed": str(seed), "task": task}
        where = f"method {method!r} on task {task!r}"
        jsrl = None
        if method_entry["jsrl"] is not None:
            # The task may carry its own guide recipe or dataset; the method's own options win.
            jsrl = _substitute({**task_entry["jsrl"], **method_entry["jsrl"]}, values, f"{where} jsrl")
            if "guide" not in jsrl:
                raise ValueError(f"Method {method!r} on task {task!r} has no guide: give jsrl.guide in the method or task")
        hyperparams = _substitute(method_entry["hyperparams"], values, f"{where} hyperparams")
        offline_pretrain = _substitute(method_entry.get("offline_pretrain"), values, f"{where} offline_pretrain")
        return {
            "name": self.name,
            "task": task,
            "method": method,
            "seed": seed,
            "trial_kind": self.trial_kind,
            "busy_seconds": self.busy_seconds,
            "env": task_entry["env"],
            "env_kwargs": _env_kwargs({**method_entry["zoo_env_kwargs"], **task_entry["env_kwargs"]}, seed, values, where),
            "algo": method_entry["algo"],
            "policy": method_entry["policy"],
            "n_envs": method_entry["n_envs"],
            "hyperparams": hyperparams,
            "offline_pretrain": offline_pretrain,
            "jsrl": jsrl,
            "budget": self.budget,
            "eval": {"freq": self.eval_freq, "episodes": self.eval_episodes, "stop_at_success": self.stop_at_success},
            "resources": self.resources,
        }


#: Config keys that say where and how a trial is scheduled, not what it computes: a change keeps its result.
_SCHEDULING_KEYS = ("resources",)


def config_hash(config: dict[str, Any]) -> str:
    """
    :param config: a resolved trial config (:meth:`SweepSpec.trial_config`)
    :return: the sha256 of what the trial computes: the config without its scheduling keys (``resources``), as
        canonical JSON
    """
    kept = {key: value for key, value in config.items() if key not in _SCHEDULING_KEYS}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(value, dict) and value:
        flat: dict[str, Any] = {}
        for key, item in value.items():
            flat.update(_flatten(item, f"{prefix}.{key}" if prefix else str(key)))
        return flat
    return {prefix: value}


def config_changes(recorded: Any, config: dict[str, Any]) -> list[str]:
    """
    :param recorded: the config a finished trial recorded in its result.json
    :param config: the config the spec resolves for that trial now
    :return: every setting that differs, as ``"key: recorded -> now"`` (dotted keys; a key one side lacks and the
        other holds as ``null`` is no change: an option added to sb3-jsrl after the trial ran, left unset); empty when
        they agree
    """
    if not isinstance(recorded, dict):
        return [f"config: not recorded ({type(recorded).__name__}) -> the spec's"]
    old, new = _flatten({k: v for k, v in recorded.items() if k not in _SCHEDULING_KEYS}), _flatten(
        {k: v for k, v in config.items() if k not in _SCHEDULING_KEYS}
    )
    unset: tuple[Any, ...] = (None, {})
    changes = []
    for key in sorted(set(old) | set(new)):
        if (key not in old and new[key] in unset) or (key not in new and old[key] in unset):
            continue
        if key in old and key in new and old[key] == new[key]:
            continue
        shown = [json.dumps(side[key]) if key in side else "(absent)" for side in (old, new)]
        changes.append(f"{key}: {shown[0]} -> {shown[1]}")
    return changes


def _substitute(value: Any, values: dict[str, str], where: str) -> Any:
    """``value`` with every ``{name}`` in its strings (nested ones too) replaced by ``values[name]``."""
    if isinstance(value, dict):
        return {key: _substitute(item, values, where) for key, item in value.items()}
    if isinstance(value, list):
        return [_substitute(item, values, where) for item in value]
    if not isinstance(value, str):
        return value

    def replace(match: re.Match[str]) -> str:
        if match.group(1) not in values:
            raise ValueError(f"{where}: {value!r} names {{{match.group(1)}}}, which is not one of {sorted(values)}")
        return values[match.group(1)]

    return _PLACEHOLDER.sub(replace, value)


def _env_kwargs(env_kwargs: dict[str, Any], seed: int, values: dict[str, str], where: str) -> dict[str, Any]:
    """
    :return: ``env_kwargs`` for one trial: a value that is exactly ``"{seed}"`` becomes the trial's seed as an integer
        (e.g. the combination lock's ``combination_seed``, a combination per seed), other strings are filled in as
        a method's are
    """
    return {
        key: seed if value == "{seed}" else _substitute(value, values, f"{where} env_kwargs")
        for key, value in env_kwargs.items()
    }


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise TypeError(f"{where} must be a mapping, got {type(value).__name__}: {value!r}")
    for key in value:
        if not isinstance(key, str):
            raise TypeError(f"{where} has a key {key!r} that is not a string")
    return value


def _check_keys(entry: dict[str, Any], allowed: set[str], where: str) -> None:
    unknown = set(entry) - allowed
    if unknown:
        raise ValueError(f"{where} has unknown keys {sorted(unknown)}; expected some of {sorted(allowed)}")


def _positive_int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{where} must be a positive whole number, got {value!r}")
    return value


def _json_safe(value: Any, where: str) -> Any:
    try:
        json.dumps(value, allow_nan=False)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{where} must hold only strings, numbers, booleans, lists and mappings: {error}") from None
    return value


def _literal_dict_call(text: str, where: str) -> dict[str, Any]:
    """``"dict(net_arch=[64, 64])"`` (the zoo's policy_kwargs strings) as a dict, without evaluating any code."""
    try:
        node = ast.parse(text, mode="eval").body
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args):
            raise ValueError
        return {str(keyword.arg): ast.literal_eval(keyword.value) for keyword in node.keywords if keyword.arg is not None}
    except (SyntaxError, ValueError):
        raise ValueError(
            f"{where} is {text!r}: only dict(...) of literals is read from a zoo file (code is never run); "
            f"give it as a mapping under the method's hyperparams instead"
        ) from None


def _algorithm_parameters(algo: str) -> set[str]:
    from sb3_jsrl.sweep.trial import algorithm_class

    return set(inspect.signature(algorithm_class(algo).__init__).parameters) - {"self"}


def _jsrl_parameters() -> set[str]:
    from sb3_jsrl.common import JSRLCallback

    return set(inspect.signature(JSRLCallback.__init__).parameters) - {"self"}


def _zoo_entry(path: Path, env_id: str | None, where: str) -> dict[str, Any]:
    import yaml

    if not path.is_file():
        raise FileNotFoundError(f"{where}: zoo file {path} does not exist")
    content = yaml.safe_load(path.read_text())
    content = _mapping(content, f"zoo file {path}")
    if env_id is None or env_id not in content:
        raise ValueError(f"{where}: zoo file {path} has no entry for env {env_id!r}; it has {sorted(content)}")
    return dict(_mapping(content[env_id], f"entry {env_id!r} of {path}"))


def _zoo_component(value: Any, allowed: set[str], where: str) -> dict[str, Any]:
    """One zoo ``vec_env_wrapper``/``callback`` item: a name or ``{name: kwargs}``; only sb3-jsrl's own are read."""
    items = value if isinstance(value, list) else [value]
    options: dict[str, Any] = {}
    for item in items:
        name, kwargs = (item, {}) if isinstance(item, str) else next(iter(_mapping(item, where).items()))
        if name not in allowed:
            raise ValueError(f"{where} names {name!r}; a sweep trial builds only {sorted(allowed)} from a zoo file")
        options.update(_mapping(kwargs or {}, where))
    return options


def _merge_zoo(method: dict[str, Any], env_id: str, base_dir: Path, where: str) -> dict[str, Any]:
    """The method with its ``zoo`` file's entry for ``env_id`` beneath it (the method's own keys win)."""
    path = Path(method["zoo"])
    if not path.is_absolute() and not path.is_file():
        path = base_dir / path
    entry = _zoo_entry(path, env_id, where)
    unsupported = set(entry) & _ZOO_UNSUPPORTED
    if unsupported:
        raise ValueError(f"{where}: the zoo keys {sorted(unsupported)} of {path} are not supported by sweep trials")
    entry.pop("n_timesteps", None)  # the spec's budget is every trial's length
    merged: dict[str, Any] = {"zoo_env_kwargs": _mapping(entry.pop("env_kwargs", {}), f"{where} env_kwargs")}
    if "policy" in entry:
        merged["policy"] = entry.pop("policy")
    if "n_envs" in entry:
        merged["n_envs"] = entry.pop("n_envs")
    jsrl: dict[str, Any] | None = None
    if "vec_env_wrapper" in entry:
        jsrl = _zoo_component(entry.pop("vec_env_wrapper"), _ZOO_JSRL_WRAPPERS, f"{where} vec_env_wrapper")
    if "callback" in entry:
        jsrl = {**(jsrl or {}), **_zoo_component(entry.pop("callback"), _ZOO_JSRL_CALLBACKS, f"{where} callback")}
    if isinstance(entry.get("policy_kwargs"), str):
        entry["policy_kwargs"] = _literal_dict_call(entry["policy_kwargs"], f"{where} policy_kwargs")
    merged["hyperparams"] = {**entry, **(method.get("hyperparams") or {})}
    if "jsrl" in method and method["jsrl"] is None:
        merged["jsrl"] = None  # the zoo entry without its JSRL keys: the baseline of zoo_train.py
    elif jsrl is not None or method.get("jsrl") is not None:
        merged["jsrl"] = {**(jsrl or {}), **(method.get("jsrl") or {})}
    if "algo" not in method:
        merged["algo"] = path.stem.removesuffix("_jsrl")
    return {**method, **merged}


def _check_method(name: str, raw: Any, tasks: dict[str, dict[str, Any]], base_dir: Path) -> dict[str, Any]:
    where = f"method {name!r}"
    entry = dict(_mapping(raw, where))
    _check_keys(entry, _METHOD_KEYS, where)
    if "zoo" in entry:
        envs = {task["env"] for task in tasks.values()}
        if len(envs) != 1:
            raise ValueError(f"{where} names a zoo file, whose entries are per env: the spec's tasks use envs {sorted(envs)}")
        entry = _merge_zoo(entry, envs.pop(), base_dir, where)
    if not isinstance(entry.get("algo"), str):
        raise ValueError(f"{where} needs algo: the name of an SB3 or sb3-contrib algorithm (e.g. dqn, sac, qrdqn)")
    algo = entry["algo"].lower()
    hyperparams = dict(_json_safe(_mapping(entry.get("hyperparams") or {}, f"{where} hyperparams"), f"{where} hyperparams"))
    unknown = set(hyperparams) - _algorithm_parameters(algo)
    reserved = set(hyperparams) & _RESERVED_HYPERPARAMS
    if unknown or reserved:
        raise ValueError(
            f"{where} hyperparams {sorted(unknown | reserved)} are not keyword arguments a trial passes to {algo} "
            f"(the trial sets {sorted(_RESERVED_HYPERPARAMS)} itself)"
        )
    jsrl = entry.get("jsrl")
    if jsrl is not None:
        jsrl = dict(_json_safe(_mapping(jsrl, f"{where} jsrl"), f"{where} jsrl"))
        bad = (set(jsrl) - _jsrl_parameters()) | (set(jsrl) & _RESERVED_JSRL)
        if bad:
            raise ValueError(f"{where} jsrl options {sorted(bad)} are not JSRLCallback keyword arguments a trial passes")
    policy = entry.get("policy", "MlpPolicy")
    if not isinstance(policy, str):
        raise TypeError(f"{where} policy must be a policy name such as 'MlpPolicy', got {policy!r}")
    if policy in SWEEP_POLICIES and SWEEP_POLICIES[policy][0] != algo:
        raise ValueError(f"{where} policy {policy!r} is a {SWEEP_POLICIES[policy][0]} policy, not one for {algo}")
    offline_pretrain = entry.get("offline_pretrain")
    if offline_pretrain is not None:
        if algo != "iql":
            raise ValueError(f"{where} offline_pretrain trains offline before learn(): only iql has it, not {algo}")
        offline_pretrain = dict(
            _json_safe(_mapping(offline_pretrain, f"{where} offline_pretrain"), f"{where} offline_pretrain")
        )
        _check_keys(offline_pretrain, _OFFLINE_PRETRAIN_KEYS, f"{where} offline_pretrain")
        if not isinstance(offline_pretrain.get("dataset"), str):
            raise ValueError(f"{where} offline_pretrain needs dataset: a local Minari dataset id")
    return {
        "algo": algo,
        "policy": policy,
        "offline_pretrain": offline_pretrain,
        "n_envs": _positive_int(entry.get("n_envs", 1), f"{where} n_envs"),
        "hyperparams": hyperparams,
        "jsrl": jsrl,
        "base": entry.get("base"),
        "zoo_env_kwargs": dict(entry.get("zoo_env_kwargs", {})),
    }


def _check_task(name: str, raw: Any) -> dict[str, Any]:
    where = f"task {name!r}"
    entry = _mapping(raw, where)
    _check_keys(entry, _TASK_KEYS, where)
    if not isinstance(entry.get("env"), str):
        raise ValueError(f"{where} needs env: an id gymnasium.make accepts (module:Id imports the module first)")
    score_range = entry.get("score_range")
    if score_range is not None and not (
        isinstance(score_range, list)
        and len(score_range) == 2
        and all(isinstance(v, (int, float)) and math.isfinite(v) for v in score_range)
        and score_range[0] < score_range[1]
    ):
        raise ValueError(f"{where} score_range must be [low, high] with low < high, got {score_range!r}")
    variables = _mapping(entry.get("vars") or {}, f"{where} vars")
    for key, value in variables.items():
        if not key.isidentifier() or key in ("seed", "task"):
            raise ValueError(f"{where} vars: {key!r} must be a name (letters, digits, _) other than seed and task")
        if not isinstance(value, str):
            raise TypeError(f"{where} vars.{key} must be a string, got {value!r}")
    return {
        "env": entry["env"],
        "vars": dict(variables),
        "env_kwargs": dict(_json_safe(_mapping(entry.get("env_kwargs") or {}, f"{where} env_kwargs"), f"{where} env_kwargs")),
        "jsrl": dict(_json_safe(_mapping(entry.get("jsrl") or {}, f"{where} jsrl"), f"{where} jsrl")),
        "score_range": score_range,
    }


def _check_seeds(seeds: Any) -> tuple[int, ...]:
    if not isinstance(seeds, list) or not seeds or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in seeds):
        raise ValueError(f"seeds must be a non-empty list of whole numbers >= 0, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must not repeat, got {seeds!r}")
    return tuple(seeds)


def _check_resources(raw: Any) -> dict[str, Any]:
    entry = _mapping(raw, "resources")
    _check_keys(entry, _RESOURCE_KEYS, "resources")
    cpu, gpu = entry.get("cpu", 1), entry.get("gpu", 0)
    for key, value in (("cpu", cpu), ("gpu", gpu)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
            raise ValueError(f"resources.{key} must be a number >= 0, got {value!r}")
    if cpu <= 0:
        raise ValueError(f"resources.cpu must be > 0, got {cpu!r}")
    fresh_process = entry.get("fresh_process", False)
    if not isinstance(fresh_process, bool):
        raise TypeError(f"resources.fresh_process must be true or false, got {fresh_process!r}")
    return {"cpu": cpu, "gpu": gpu, "fresh_process": fresh_process}


def spec_from_dict(raw: Any, base_dir: str | Path = ".", path: str | None = None) -> SweepSpec:
    """
    :param raw: the spec as parsed YAML
    :param base_dir: where relative ``zoo`` paths are looked up when they are not found from the working directory
    :param path: the file the spec came from, for the record
    :return: the checked spec
    """
    raw = _mapping(raw, "the spec")
    _check_keys(raw, _TOP_KEYS, "the spec")
    for key in ("name", "budget", "eval", "seeds", "tasks", "methods"):
        if key not in raw:
            raise ValueError(f"the spec needs {key!r} (it has {sorted(raw)})")
    name = raw["name"]
    if not isinstance(name, str) or not name or "/" in name:
        raise ValueError(f"name must be a non-empty string without '/', got {name!r}")
    evaluation = _mapping(raw["eval"], "eval")
    _check_keys(evaluation, {"freq", "episodes", "stop_at_success"}, "eval")
    stop_at_success = evaluation.get("stop_at_success")
    if stop_at_success is not None and (
        isinstance(stop_at_success, bool) or not isinstance(stop_at_success, (int, float)) or not 0 < stop_at_success <= 1
    ):
        raise ValueError(f"eval.stop_at_success must be a success rate in (0, 1], got {stop_at_success!r}")
    seeds = _check_seeds(raw["seeds"])
    tasks_raw, methods_raw = _mapping(raw["tasks"], "tasks"), _mapping(raw["methods"], "methods")
    if not tasks_raw or not methods_raw:
        raise ValueError("the spec needs at least one task and one method")
    for kind, names in (("task", tasks_raw), ("method", methods_raw)):
        for entry_name in names:
            if not entry_name or "/" in entry_name or entry_name.startswith("."):
                raise ValueError(f"{kind} name {entry_name!r} must be usable as a folder name (no '/', no leading '.')")
    tasks = {task: _check_task(task, entry) for task, entry in tasks_raw.items()}
    methods = {method: _check_method(method, entry, tasks, Path(base_dir)) for method, entry in methods_raw.items()}
    for method, entry in methods.items():
        if entry["base"] is not None and (entry["base"] not in methods or methods[entry["base"]]["jsrl"] is not None):
            raise ValueError(f"method {method!r} base must name a method without jsrl, got {entry['base']!r}")
    trial_kind = raw.get("trial_kind", "sb3")
    if trial_kind not in TRIAL_KINDS:
        raise ValueError(f"trial_kind must be one of {TRIAL_KINDS}, got {trial_kind!r}")
    busy_seconds = raw.get("busy_seconds", 1.0)
    if isinstance(busy_seconds, bool) or not isinstance(busy_seconds, (int, float)) or not busy_seconds > 0:
        raise ValueError(f"busy_seconds must be a number > 0, got {busy_seconds!r}")
    spec = SweepSpec(
        name=name,
        budget=_positive_int(raw["budget"], "budget"),
        eval_freq=_positive_int(evaluation.get("freq"), "eval.freq"),
        eval_episodes=_positive_int(evaluation.get("episodes"), "eval.episodes"),
        seeds=seeds,
        tasks=tasks,
        methods=methods,
        resources=_check_resources(raw.get("resources") or {}),
        trial_kind=trial_kind,
        busy_seconds=float(busy_seconds),
        path=path,
        stop_at_success=None if stop_at_success is None else float(stop_at_success),
    )
    for task in tasks:
        for method in methods:
            spec.trial_config(task, method, spec.seeds[0])  # an unknown {name} or a missing guide fails here, not in a worker
    return spec


def load_spec(path: str | Path) -> SweepSpec:
    """
    Read a sweep spec (see docs/sweep.md). Nothing in the file is executed: YAML is read with ``safe_load`` and a
    zoo file's ``policy_kwargs`` string is parsed as a literal.

    :param path: the YAML file
    :return: the checked spec
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"Sweep spec {path} does not exist")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f"Sweep spec {path} is not valid YAML: {error}") from None
    return spec_from_dict(raw, base_dir=path.parent, path=str(path))
