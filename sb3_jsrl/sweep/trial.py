"""One trial, (task, method, seed): train with the package's public API, evaluate the learner alone, write the results."""

import copy
import functools
import hashlib
import importlib.metadata
import json
import os
import shlex
import socket
import subprocess
import tempfile
import threading
import time
import traceback
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_jsrl.common.callbacks import JSRLCallback
from sb3_jsrl.common.evaluation import evaluate_with_success
from sb3_jsrl.sweep.policies import SWEEP_POLICIES
from sb3_jsrl.sweep.storage import (
    HEARTBEAT_SECONDS,
    RESULT,
    Storage,
    acquire_claim,
    open_storage,
    read_result,
    record_failure,
    refresh_claim,
    release_claim,
    trial_key,
)

_VERSIONED = ("sb3-jsrl", "stable-baselines3", "sb3-contrib", "gymnasium", "torch", "ray")
Curve = list[list[float | int | None]]


def algorithm_class(name: str) -> type[BaseAlgorithm]:
    """
    :param name: an SB3 or sb3-contrib algorithm, or the package's IQL, any case (``dqn``, ``SAC``, ``qrdqn``, ``iql``)
    :return: its class
    """
    import sb3_contrib
    import stable_baselines3

    from sb3_jsrl.iql import IQL

    classes: dict[str, type[BaseAlgorithm]] = {"iql": IQL}
    for module in (stable_baselines3, sb3_contrib):
        for attribute in module.__all__:
            value = getattr(module, attribute)
            if isinstance(value, type) and issubclass(value, BaseAlgorithm):
                classes[attribute.lower()] = value
    if name.lower() not in classes:
        raise ValueError(f"Unknown algorithm {name!r}; expected one of {sorted(classes)}")
    return classes[name.lower()]


def trial_command(spec_path: str, task: str, method: str, seed: int, storage: str | Path) -> str:
    """:return: the command that runs one trial alone and writes the same files (quoted for a POSIX shell)"""
    words = ["sb3-jsrl", "sweep", "trial", spec_path, "--task", task, "--method", method, "--seed", str(seed)]
    return shlex.join([*words, "--storage", str(storage)])


def evaluate_learner(model: BaseAlgorithm, env: VecEnv, n_episodes: int) -> tuple[float, float | None]:
    """
    :param model: the learner
    :param env: the evaluation env (one sub-env, ``Monitor``-wrapped)
    :param n_episodes: number of episodes
    :return: the mean return of the deterministic learner, and its success rate (``None`` when the env reports no
        ``is_success`` / ``success`` in its final infos)
    """
    returns, successes = evaluate_with_success(model, env, n_episodes)
    return float(np.mean(returns)), float(np.mean(successes)) if successes is not None else None


class LearnerEvaluation(BaseCallback):
    """
    Evaluate the learner alone every ``freq`` environment steps, keep the curve, and stop training at the budget.

    :param eval_env: the evaluation env, separate from the training env
    :param freq: environment steps between evaluations
    :param n_episodes: episodes per evaluation
    :param budget: environment steps of the trial
    :param jsrl: the run's JSRL callback, whose count of environment steps includes a hidden roll-in's guide steps
        (``num_timesteps`` does not); ``None`` for a run without JSRL
    :param stop_at_success: stop training at the first evaluation whose success rate reaches this
    """

    def __init__(
        self,
        eval_env: VecEnv,
        freq: int,
        n_episodes: int,
        budget: int,
        jsrl: JSRLCallback | None = None,
        stop_at_success: float | None = None,
    ) -> None:
        super().__init__()
        self.stop_at_success = stop_at_success
        self.eval_env = eval_env
        self.freq = freq
        self.n_episodes = n_episodes
        self.budget = budget
        self.jsrl = jsrl
        self.curve: Curve = []
        self._next = freq

    @property
    def env_steps(self) -> int:
        """:return: environment steps so far, guide steps included"""
        return self.model.num_timesteps if self.jsrl is None else self.jsrl.env_steps

    def evaluate(self) -> None:
        """Add one point, at the current environment step."""
        mean_return, success_rate = evaluate_learner(self.model, self.eval_env, self.n_episodes)
        self.curve.append([self.env_steps, mean_return, success_rate])

    @property
    def succeeded(self) -> bool:
        """:return: whether the last evaluation reached ``stop_at_success``"""
        success_rate = self.curve[-1][2] if self.curve else None
        return self.stop_at_success is not None and success_rate is not None and success_rate >= self.stop_at_success

    def _on_step(self) -> bool:
        env_steps = self.env_steps
        if env_steps >= self._next:
            self.evaluate()
            while self._next <= env_steps:
                self._next += self.freq
        return env_steps < self.budget and not self.succeeded


def _single_env(config: dict[str, Any], seed: int) -> VecEnv:
    env = DummyVecEnv([lambda: Monitor(gym.make(config["env"], **config["env_kwargs"]))])
    env.seed(seed)
    return env


def train(config: dict[str, Any], storage: Storage, key: str) -> Curve:
    """
    Train one trial and save its model (``model.zip``) and, for a JSRL method, ``jsrl_state.json`` into its folder.

    :param config: a resolved trial config (:meth:`SweepSpec.trial_config`)
    :param storage: the sweep's storage
    :param key: the trial's key
    :return: the evaluation curve, ``[[timestep, mean_return, success_rate_or_null], ...]``
    """
    seed = config["seed"]
    # Offset seeds keep the three envs' episodes distinct from one another.
    env = make_vec_env(config["env"], n_envs=config["n_envs"], seed=seed, env_kwargs=config["env_kwargs"])
    jsrl = None if config["jsrl"] is None else JSRLCallback(eval_env=_single_env(config, seed + 20_000), **config["jsrl"])
    evaluation = LearnerEvaluation(
        _single_env(config, seed + 10_000),
        config["eval"]["freq"],
        config["eval"]["episodes"],
        config["budget"],
        jsrl,
        config["eval"].get("stop_at_success"),
    )
    callbacks: list[BaseCallback] = [evaluation] if jsrl is None else [jsrl, evaluation]
    policy = SWEEP_POLICIES[config["policy"]][1] if config["policy"] in SWEEP_POLICIES else config["policy"]
    # A copy: SB3 algorithms write into the dicts they are given (A2C adds its optimizer class to policy_kwargs), and
    # the config is written to result.json afterwards.
    model = algorithm_class(config["algo"])(policy, env, seed=seed, **copy.deepcopy(config["hyperparams"]))
    if model.tensorboard_log is None and model.verbose == 0:
        # What SB3 would configure (no output), without the empty SB3-<date> folder it makes in the system's temporary
        # folder at every learn: a sweep would leave one per trial on every node.
        model.set_logger(Logger(None, []))
    if config.get("offline_pretrain") is not None:
        model.learn_offline(**config["offline_pretrain"])  # type: ignore[attr-defined]
    model.learn(config["budget"], callback=CallbackList(callbacks))
    if not evaluation.curve or evaluation.curve[-1][0] != evaluation.env_steps:
        evaluation.evaluate()
    with tempfile.TemporaryDirectory() as local:
        model.save(Path(local, "model.zip"))
        storage.write(f"{key}/model.zip", Path(local, "model.zip").read_bytes())
    if jsrl is not None:
        storage.write(f"{key}/jsrl_state.json", json.dumps(model.jsrl_state, indent=1))  # type: ignore[attr-defined]
    return evaluation.curve


def busy(config: dict[str, Any]) -> Curve:
    """A trial that keeps one core busy for ``busy_seconds``: what the runner's overhead is measured against."""
    end = time.perf_counter() + config["busy_seconds"]
    while time.perf_counter() < end:
        pass
    return [[config["budget"], 0.0, None]]


@functools.cache  # a worker process reuses the packages it imported first: look them up once
def versions() -> dict[str, str | None]:
    """:return: the versions of the packages a result depends on (``None`` if one is not installed)"""
    found: dict[str, str | None] = {}
    for name in _VERSIONED:
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = None
    return found


@functools.cache  # the code a reused worker runs is what it imported when it started (warm_up)
def git_commit() -> str | None:
    """:return: the commit of the sb3-jsrl checkout being run (``+dirty`` if it has changes), ``None`` if installed"""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, check=True)
        status = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--", "sb3_jsrl"], capture_output=True, text=True
        )
    except (OSError, subprocess.CalledProcessError):
        return None
    return commit.stdout.strip() + ("+dirty" if status.stdout.strip() else "")


def warm_up() -> int:
    """
    Ray's ``worker_process_setup_hook`` for a sweep: a worker imports this module (torch, SB3, gymnasium) when it
    starts, before a trial is dispatched to it, not in its first trial.

    :return: the worker's process id
    """
    git_commit()  # the checkout this worker imported, cached for all its trials
    return os.getpid()


def _ray_node() -> str | None:
    try:
        import ray

        return str(ray.get_runtime_context().get_node_id()) if ray.is_initialized() else None
    except ImportError:
        return None


def _heartbeat(storage: Storage, key: str, owner: str, stop: threading.Event) -> None:
    while not stop.wait(HEARTBEAT_SECONDS):
        refresh_claim(storage, key, owner)


def guide_digest(guide: Any) -> str | None:
    """
    :param guide: a trial's ``jsrl.guide`` spec
    :return: the SHA-256 of the file a ``KIND:path`` spec names, resolved from the working folder as the trial
        resolves it (a guide remade on another machine is another guide, and its seeds another batch); None for a
        guide without a file (``combination_lock``, a callable)
    """
    if not isinstance(guide, str):
        return None
    _, separator, path = guide.partition("?")[0].partition(":")
    file = Path(path).expanduser()
    return hashlib.sha256(file.read_bytes()).hexdigest() if separator and file.is_file() else None


def execute_trial(config: dict[str, Any], storage: str, command: str, owner: str, attempt: int = 1) -> dict[str, Any]:
    """
    Run one trial unless it is finished or another writer holds it, and write ``result.json`` last (its presence
    means the trial is complete). A raised error is recorded in ``error.txt`` and returned, not raised.

    :param config: the resolved trial config
    :param storage: the sweep's storage: a folder or an object-store URI
    :param command: the command that runs this trial alone, for the record
    :param owner: the id of the sweep run, written into the claim
    :param attempt: the attempt number, for error.txt
    :return: ``{"status": "finished" | "skipped" | "held" | "failed", ...}``
    """
    store = open_storage(storage)
    key = trial_key(config["task"], config["method"], config["seed"])
    if not acquire_claim(store, key, owner):
        return {"status": "held"}
    stop = threading.Event()
    heartbeat = threading.Thread(target=_heartbeat, args=(store, key, owner, stop), daemon=True)
    heartbeat.start()
    try:
        if read_result(store, key) is not None:
            return {"status": "skipped"}
        th.set_num_threads(max(1, int(config["resources"]["cpu"])))
        # Before training: the checkout may move on while the trial runs, and the record is of the code that ran.
        code = {
            "versions": dict(versions()),
            "git_commit": git_commit(),
            "guide_sha256": guide_digest((config["jsrl"] or {}).get("guide")),
        }
        start = time.perf_counter()
        try:
            curve = busy(config) if config["trial_kind"] == "busy" else train(config, store, key)
        except Exception:
            text = traceback.format_exc()
            record_failure(store, key, attempt, text)
            return {"status": "failed", "error": text.strip().splitlines()[-1]}
        result = {
            "complete": True,
            "task": config["task"],
            "method": config["method"],
            "seed": config["seed"],
            "command": command,
            "config": config,
            **code,
            "host": socket.gethostname(),
            "ray_node": _ray_node(),
            "wall_time_s": time.perf_counter() - start,
            "curve": curve,
            "model": None if config["trial_kind"] == "busy" else "model.zip",
            "jsrl_state": "jsrl_state.json" if config["jsrl"] is not None else None,
        }
        store.write(f"{key}/{RESULT}", json.dumps(result, indent=1))
        return {"status": "finished", "wall_time_s": result["wall_time_s"]}
    finally:
        stop.set()
        heartbeat.join()  # on an object store a refresh in progress would write the claim again after its release
        release_claim(store, key, owner)
