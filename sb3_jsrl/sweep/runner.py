"""The sweep driver: every unfinished trial of a spec as a Ray task, embedded Ray by default or a cluster by address."""

import dataclasses
import json
import os
import shlex
import time
import uuid
from collections import deque
from pathlib import Path
from typing import Any

from sb3_jsrl.sweep.progress import Progress
from sb3_jsrl.sweep.spec import SweepSpec, config_changes
from sb3_jsrl.sweep.storage import Storage, open_storage, read_result, record_failure, release_claim, trial_key
from sb3_jsrl.sweep.trial import execute_trial, trial_command, warm_up

Cell = tuple[str, str, int]
#: Embedded Ray's object store: trials pass only small dicts through it.
OBJECT_STORE_BYTES = 100 * 1024**2
_POLL_SECONDS = 0.5


@dataclasses.dataclass
class SweepSummary:
    """What one ``run_sweep`` call did, in trials."""

    total: int
    #: retries of a trial that raises
    max_failures: int = 1
    #: trials finished before this run started (not run)
    skipped: int = 0
    #: trials this run finished
    finished: int = 0
    #: trials another sweep on the same storage finished after this run's scan, before this run reached them
    finished_elsewhere: int = 0
    #: finished trials whose recorded config differs from the spec's, run again (``rerun_changed``)
    rerun: int = 0
    failed: int = 0
    held: int = 0
    retried: int = 0
    interrupted: bool = False
    failed_cells: list[Cell] = dataclasses.field(default_factory=list)
    #: trials another sweep finished, meanwhile, with a config other than this spec's (left as they are)
    changed_cells: list[Cell] = dataclasses.field(default_factory=list)
    #: seconds from the call until the first trial was dispatched: the storage scan, Ray's start, the workers' warm-up
    setup_s: float = 0.0
    #: seconds from then until the last trial ended
    trials_s: float = 0.0


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as error:
        raise ImportError("sb3-jsrl sweep runs on Ray: pip install 'sb3-jsrl[sweep]' (ray[tune], rliable, ...)") from error
    return ray


def _start_ray(ray: Any, address: str | None, runtime_env: dict[str, Any] | None) -> bool:
    """:return: whether this call started Ray (and must shut it down)"""
    if ray.is_initialized():
        return False
    if address is None:
        # "local": a new instance of our own, never a cluster that happens to run on this machine (another sweep's).
        ray.init(
            address="local",
            num_cpus=os.cpu_count(),
            include_dashboard=False,
            object_store_memory=OBJECT_STORE_BYTES,
            runtime_env=runtime_env,
            log_to_driver=False,
            configure_logging=False,
        )
    else:
        ray.init(address=address, runtime_env=runtime_env, log_to_driver=False, configure_logging=False)
    return True


def _warm_up(ray: Any, options: dict[str, Any], workers: int, progress: Progress, name: str) -> None:
    """
    Have ``workers`` worker processes import the trial code (torch, SB3) at once, before the first trial is
    dispatched: the reused workers then start their trials warm, and the set-up is timed apart from the trials.
    """
    start = time.monotonic()
    probe = ray.remote(**options)(warm_up)
    try:
        processes = set(ray.get([probe.remote() for _ in range(workers)]))
    except ray.exceptions.RayError as error:  # the trials will fail and record why
        progress.say(f"[{name}] warming up the workers failed: {type(error).__name__}: {error}")
        return
    progress.say(f"[{name}] {len(processes)} worker processes ready in {time.monotonic() - start:.1f} s")


def changed_trials(spec: SweepSpec, storage: Storage, cells: list[Cell]) -> tuple[list[Cell], dict[Cell, list[str]]]:
    """
    :param spec: the checked spec
    :param storage: the sweep's storage
    :param cells: the trials to look at
    :return: the trials without a complete result, and the finished ones whose recorded config differs from the
        spec's, each with its changed settings (:func:`~sb3_jsrl.sweep.spec.config_changes`)
    """
    unfinished, changed = [], {}
    for cell in cells:
        result = read_result(storage, trial_key(*cell))
        if result is None:
            unfinished.append(cell)
        elif changes := config_changes(result.get("config"), spec.trial_config(*cell)):
            changed[cell] = changes
    return unfinished, changed


def changed_message(storage: Storage, changed: dict[Cell, list[str]], rerun_command: str) -> str:
    """
    :param storage: the sweep's storage
    :param changed: the finished trials whose settings differ, each with its changes
    :param rerun_command: the command that replaces them (``--rerun-changed`` is added)
    :return: which finished trials' settings differ from the spec's, and the three ways to proceed
    """
    groups: dict[tuple[str, ...], list[str]] = {}
    for cell, changes in changed.items():
        groups.setdefault(tuple(changes), []).append("{}/{}/seed_{}".format(*cell))
    lines = [
        f"storage {storage.locate()} holds {len(changed)} finished trial{'' if len(changed) == 1 else 's'} that ran "
        f"with other settings than the spec's (not counted as done):"
    ]
    for settings, trials in groups.items():
        shown = ", ".join(trials[:6]) + (f" and {len(trials) - 6} more" if len(trials) > 6 else "")
        lines.append(f"  {shown}: {'; '.join(settings)} (recorded -> spec).")
    lines.append(
        f"To proceed: run the changed spec into a new storage (--storage NEW); or replace those trials with the spec's "
        f"settings ({rerun_command} --rerun-changed); or restore the settings the storage's trials ran with."
    )
    return "\n".join(lines)


def record_spec(spec: SweepSpec, storage: Storage) -> None:
    """Write the resolved spec to ``<storage>/sweep.json``: the report reads the grid and the commands from it."""
    record = {
        "spec": spec.to_record(),
        "name": spec.name,
        "spec_path": spec.path,
        "seeds": list(spec.seeds),
        "tasks": spec.tasks,
        "methods": spec.methods,
        "bases": {method: spec.base_of(method) for method in spec.methods},
        "budget": spec.budget,
        "eval": {"freq": spec.eval_freq, "episodes": spec.eval_episodes},
    }
    previous = storage.read_text("sweep.json")
    if previous is not None:
        name = json.loads(previous).get("name")
        if name != spec.name:
            raise ValueError(
                f"storage {storage.locate()} holds sweep {name!r}, not {spec.name!r}: give each sweep its own storage"
            )
    storage.write("sweep.json", json.dumps(record, indent=1))


def _count(
    summary: SweepSummary, cell: Cell, outcome: dict[str, Any], attempts: int, progress: Progress, name: str, store: Storage
) -> bool:
    """Count one trial's outcome into ``summary`` and say what happened; :return: whether to run it again"""
    status = outcome["status"]
    if status == "finished":
        summary.finished += 1
    elif status == "skipped":  # another sweep finished it after this one's scan: not this run's
        summary.finished_elsewhere += 1
    elif status == "changed":
        summary.changed_cells.append(cell)
        progress.say(f"[{name}] {cell}: another sweep finished it meanwhile with other settings; left as it is")
    elif status == "held":
        summary.held += 1
        progress.say(f"[{name}] {cell}: its claim is held (by another sweep, see docs/sweep.md); left to it")
    elif attempts <= summary.max_failures:
        summary.retried += 1
        progress.say(f"[{name}] {cell} failed ({outcome['error']}); retrying")
        return True
    else:
        summary.failed += 1
        summary.failed_cells.append(cell)
        progress.say(f"[{name}] {cell} failed {attempts} times; see {store.locate(trial_key(*cell))}")
    return False


def run_sweep(
    spec: SweepSpec,
    storage: str | Path,
    address: str | None = None,
    max_concurrent: int | None = None,
    max_failures: int = 1,
    quiet: bool = False,
    runtime_env: dict[str, Any] | None = None,
    rerun_changed: bool = False,
) -> SweepSummary:
    """
    Run every trial of ``spec`` that has no complete result.json yet. A trial that raises is recorded in its
    error.txt and retried up to ``max_failures`` times; the others go on. Ctrl-C cancels the trials in flight
    (their claims are released) and returns; the next call continues where this one stopped. A finished trial whose
    recorded config differs from the spec's is never counted as done: the call refuses to start (``ValueError``,
    naming the settings that changed) unless ``rerun_changed``.

    :param spec: the checked spec
    :param storage: the results folder or object-store URI (``s3://bucket/prefix``, ...), shared by every node on a
        cluster
    :param address: ``None`` starts Ray embedded on this machine's cores; ``"auto"`` or ``HOST:PORT`` joins a cluster
        (an already initialised Ray is used as it is)
    :param max_concurrent: at most this many trials at once (default: as many as the cluster's CPUs hold)
    :param max_failures: retries of a failing trial
    :param quiet: no progress line
    :param runtime_env: Ray's ``runtime_env`` for the workers (e.g. ``{"working_dir": "."}``)
    :param rerun_changed: run again the finished trials whose recorded config differs from the spec's
    :return: the counts
    """
    called = time.monotonic()
    if max_concurrent is not None and (not isinstance(max_concurrent, int) or max_concurrent < 1):
        raise ValueError(f"max_concurrent must be a positive whole number, got {max_concurrent!r}")
    if not isinstance(max_failures, int) or max_failures < 0:
        raise ValueError(f"max_failures must be a whole number >= 0, got {max_failures!r}")
    store = open_storage(storage)
    cells = spec.cells()
    configs = {cell: spec.trial_config(*cell) for cell in cells}
    unfinished, changed = changed_trials(spec, store, cells)
    if changed and not rerun_changed:
        command = f"sb3-jsrl sweep run {shlex.quote(spec.path or 'SPEC.yml')} --storage {shlex.quote(str(storage))}"
        raise ValueError(changed_message(store, changed, command))
    record_spec(spec, store)  # after the check: a refused spec leaves the record of the trials that ran
    queue = deque(cell for cell in cells if cell in changed or cell in unfinished)
    summary = SweepSummary(len(cells), max_failures, skipped=len(cells) - len(queue), rerun=len(changed))
    progress = Progress(spec.name, len(queue), quiet=quiet)
    rerun = f" ({len(changed)} of them finished with other settings, run again)" if changed else ""
    progress.say(f"[{spec.name}] {len(cells)} trials: {summary.skipped} finished before (skipped), {len(queue)} to run{rerun}")
    if not queue:
        return summary
    ray = _import_ray()
    started = _start_ray(ray, address, runtime_env)
    owner = uuid.uuid4().hex
    resources = spec.resources
    options = {"num_cpus": resources["cpu"], "num_gpus": resources["gpu"], "max_retries": 0}
    remote = ray.remote(max_calls=1 if resources["fresh_process"] else 0, **options)(execute_trial)
    in_flight: dict[Any, Cell] = {}
    attempts: dict[Cell, int] = {}
    try:
        limit = max_concurrent or max(1, int(ray.cluster_resources().get("CPU", 1) // resources["cpu"]))
        if not resources["fresh_process"]:
            _warm_up(ray, options, min(limit, len(queue)), progress, spec.name)
        summary.setup_s = time.monotonic() - called
        progress.trials_start = time.monotonic()
        while queue or in_flight:
            limit = max_concurrent or max(1, int(ray.cluster_resources().get("CPU", 1) // resources["cpu"]))
            while queue and len(in_flight) < limit:
                cell = queue.popleft()
                attempts[cell] = attempts.get(cell, 0) + 1
                command = trial_command(spec.path or "SPEC.yml", *cell, storage)
                reference = remote.remote(configs[cell], store.portable, command, owner, attempts[cell], rerun_changed)
                in_flight[reference] = cell
            progress.update(summary.finished, len(in_flight), len(queue), summary.failed)
            ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=_POLL_SECONDS)
            for reference in ready:
                cell = in_flight.pop(reference)
                try:
                    outcome = ray.get(reference)
                except ray.exceptions.RayError as error:  # the worker died: nothing in it could record the failure
                    record_failure(store, trial_key(*cell), attempts[cell], f"{type(error).__name__}: {error}")
                    release_claim(store, trial_key(*cell), owner)
                    outcome = {"status": "failed", "error": type(error).__name__}
                if _count(summary, cell, outcome, attempts[cell], progress, spec.name, store):
                    queue.append(cell)
        progress.update(summary.finished, 0, 0, summary.failed)
        summary.trials_s = time.monotonic() - (progress.trials_start or progress.start)
    except KeyboardInterrupt:
        summary.interrupted = True
        for reference, cell in in_flight.items():
            ray.cancel(reference, force=True)
            release_claim(store, trial_key(*cell), owner)
    finally:
        progress.close()
        if started:
            ray.shutdown()
    return summary
