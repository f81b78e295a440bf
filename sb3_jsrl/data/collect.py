"""The one collection code path: roll any policy in any gymnasium env into a Minari dataset, images stored exactly."""

import contextlib
import glob
import os
import shutil
import socket
import tempfile
import warnings
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import minari
import numpy as np
from minari import MinariDataset
from minari.data_collector import EpisodeBuffer
from minari.dataset.minari_dataset import parse_dataset_id
from minari.namespace import create_namespace, list_local_namespaces
from stable_baselines3.common.vec_env import DummyVecEnv
from tqdm.auto import tqdm

from sb3_jsrl.common.guides import GuideAdapter, GuideLike
from sb3_jsrl.common.observations import map_observation
from sb3_jsrl.data.datasets import check_dataset_id, dataset_exists, datasets_root, non_finite_field
from sb3_jsrl.data.policies import resolve_policy

# Minari warns about every piece of optional provenance it was not given; the caller chose what to give.
_MINARI_PROVENANCE_WARNINGS = r"`(code_permalink|author|author_email|algorithm_name|description|eval_env)` is set to None"
_STAGING_PREFIX = ".sb3-jsrl-staging-"


def _stack(items: list[Any]) -> Any:
    """Stack a list of per-step values into arrays, keeping the nesting of Dict and Tuple values."""
    first = items[0]
    if isinstance(first, dict):
        keys = list(first)
        for item in items:
            if list(item) != keys:
                raise ValueError(
                    f"Minari needs the same keys at every step (reset info included): got {sorted(keys)} and {sorted(item)}"
                )
        return {key: _stack([item[key] for item in items]) for key in keys}
    if isinstance(first, tuple):
        return tuple(_stack([item[index] for item in items]) for index in range(len(first)))
    return np.stack([np.asarray(item) for item in items])


def _recoverable_env(env: gym.Env) -> gym.Env | None:
    """The env itself if Minari can store its spec (so ``recover_environment()`` works), else ``None`` with a warning."""
    if env.spec is None:
        return None
    try:
        env.spec.to_json()
    except (TypeError, ValueError) as error:
        warnings.warn(f"The dataset will not record the env (recover_environment() will not work): {error}")
        return None
    return env


def collect_dataset(
    env: str | gym.Env,
    policy: str | GuideLike,
    n_episodes: int | None,
    dataset_id: str,
    seed: int | None = None,
    progress_bar: bool = True,
    *,
    n_transitions: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    deterministic: bool = True,
    record_infos: bool = False,
    algorithm_name: str | None = None,
    description: str | None = None,
    author: str | None = None,
    code_permalink: str | None = None,
    data_format: str = "hdf5",
    trusted: bool = False,
) -> MinariDataset:
    """
    Roll a policy in a gymnasium env and write the episodes as a Minari dataset under ``MINARI_DATASETS_PATH``.
    Images are stored exactly (``jpeg_encoding=False``); the stored actions are the executed ones (a Box action is
    clipped to the action space). Nothing is written until collection is complete, the dataset is written in a hidden
    staging folder and moved into place only when complete (so an interrupted write leaves nothing under its id), and
    an existing dataset is never overwritten.

    :param env: a gymnasium env id (made with ``env_kwargs``; its spec, kwargs included, goes into the dataset so
        ``recover_environment()`` works) or an env instance (not closed afterwards)
    :param policy: a policy spec for :func:`~sb3_jsrl.data.policies.resolve_policy` (``"random"``, ``"expert"``,
        a BCGuide path, ``"sac:model.zip"``, any guide registry spec), or any guide the core accepts: an SB3 model
        or policy, a ``BCGuide``, an :class:`~sb3_jsrl.common.guides.EnvMethodGuide`, or a callable mapping a batch
        of observations to a batch of actions
    :param n_episodes: number of whole episodes to collect (``None`` when ``n_transitions`` is given)
    :param dataset_id: the new dataset's id, ``namespace/name-vN``
    :param seed: episode ``i`` is reset with seed ``seed + i`` (stored per episode); also seeds ``"random"``
    :param progress_bar: show a tqdm progress bar
    :param n_transitions: collect exactly this many transitions instead: the last episode is cut there and marked
        truncated, as in D4RL-style fixed-size datasets
    :param env_kwargs: keyword arguments for ``gymnasium.make`` when ``env`` is an id
    :param deterministic: passed to the policy's ``predict``
    :param record_infos: also store the step infos (Minari needs the same keys at reset and at every step)
    :param algorithm_name: provenance stored in the dataset's metadata (defaults to the policy spec or class)
    :param description: provenance stored in the dataset's metadata
    :param author: provenance stored in the dataset's metadata
    :param code_permalink: provenance stored in the dataset's metadata
    :param data_format: Minari storage backend, ``"hdf5"`` or ``"arrow"``
    :param trusted: a policy spec naming a saved SB3 model is loaded with SB3's own ``load``, which runs code from
        the file (see :func:`~sb3_jsrl.common.model_loading.load_model`)
    :return: the new dataset
    :raises ValueError: for a malformed or existing dataset id, or one outside the datasets root, not exactly one of
        ``n_episodes`` / ``n_transitions``, or an observation or reward that is not finite (nothing is written)
    """
    if (n_episodes is None) == (n_transitions is None):
        raise ValueError(f"Give exactly one of n_episodes and n_transitions, got {n_episodes=} and {n_transitions=}")
    target = n_episodes if n_episodes is not None else n_transitions
    if not isinstance(target, int) or target < 1:
        raise ValueError(f"The number of episodes or transitions must be a positive int, got {target!r}")
    check_dataset_id(dataset_id)
    if dataset_exists(dataset_id):
        raise ValueError(
            f"A Minari dataset {dataset_id!r} already exists under {datasets_root()}: choose another id or delete it "
            "first (minari.delete_dataset)"
        )
    owns_env = isinstance(env, str)
    gym_env = gym.make(env, **(env_kwargs or {})) if isinstance(env, str) else env
    if algorithm_name is None:
        algorithm_name = policy if isinstance(policy, str) else type(policy).__name__
    try:
        # A one-env VecEnv over the same env gives the core adapter its spaces and env_method; stepping stays ours so
        # the final observation of each episode is kept (a VecEnv would auto-reset it away).
        venv = DummyVecEnv([lambda: gym_env])
        guide = resolve_policy(policy, venv, seed=seed, trusted=trusted) if isinstance(policy, str) else policy
        adapter = GuideAdapter(guide, venv, deterministic=deterministic)
        episodes = _roll_episodes(dataset_id, gym_env, adapter, n_episodes, n_transitions, seed, progress_bar, record_infos)
        with warnings.catch_warnings(), _staging_folder() as staging:
            warnings.filterwarnings("ignore", message=_MINARI_PROVENANCE_WARNINGS)
            warnings.filterwarnings("ignore", message="env_spec is None")
            with _datasets_root_set_to(staging):
                minari.create_dataset_from_buffers(
                    dataset_id,
                    episodes,
                    env=_recoverable_env(gym_env),
                    observation_space=gym_env.observation_space,
                    action_space=gym_env.action_space,
                    algorithm_name=algorithm_name,
                    description=description,
                    author=author,
                    code_permalink=code_permalink,
                    data_format=data_format,
                    jpeg_encoding=False,
                )
            _move_into_place(staging, dataset_id)
        return minari.load_dataset(dataset_id)
    finally:
        if owns_env:
            gym_env.close()


@contextlib.contextmanager
def _datasets_root_set_to(folder: str) -> Iterator[None]:
    """Minari writes under ``MINARI_DATASETS_PATH``, read at every call: pointing it at a folder stages a dataset."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = folder
    try:
        yield
    finally:
        if previous is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


@contextlib.contextmanager
def _staging_folder() -> Iterator[str]:
    """
    A hidden folder in the datasets root (Minari lists no hidden folders, and a rename from there is atomic): the
    dataset is written there and moved into place only when complete, so a killed ``collect`` leaves no partial dataset
    under its id. Leftovers of killed collections on this host are removed here.
    """
    # Absolute: Minari joins a relative MINARI_DATASETS_PATH onto paths it has already made from it.
    root = os.path.abspath(datasets_root())
    for leftover in glob.glob(os.path.join(root, f"{_STAGING_PREFIX}{socket.gethostname()}-*")):
        if not _process_alive(int(leftover.rsplit("-", 2)[-2])):
            warnings.warn(f"Removing {leftover}, the unfinished dataset of an interrupted collection")
            shutil.rmtree(leftover, ignore_errors=True)
    staging = tempfile.mkdtemp(prefix=f"{_STAGING_PREFIX}{socket.gethostname()}-{os.getpid()}-", dir=root)
    try:
        yield staging
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)  # signal 0 only checks that the process exists
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # it exists, under another user
    return True


def _move_into_place(staging: str, dataset_id: str) -> None:
    namespace = parse_dataset_id(dataset_id)[0]
    if namespace is not None and namespace not in list_local_namespaces():
        create_namespace(namespace)
    target = os.path.join(datasets_root(), dataset_id)
    os.makedirs(os.path.dirname(target), exist_ok=True)
    try:
        os.rename(os.path.join(staging, dataset_id), target)
    except OSError as error:
        # Another collection of this id finished first (the id was free when this one started).
        raise ValueError(f"Could not store the dataset {dataset_id!r} at {target}: {error}") from error


def _roll_episodes(
    dataset_id: str,
    env: gym.Env,
    adapter: GuideAdapter,
    n_episodes: int | None,
    n_transitions: int | None,
    seed: int | None,
    progress_bar: bool,
    record_infos: bool,
) -> list[EpisodeBuffer]:
    episodes: list[EpisodeBuffer] = []
    total_steps = 0
    with tqdm(
        total=n_episodes if n_episodes is not None else n_transitions,
        unit="episode" if n_episodes is not None else "step",
        disable=not progress_bar,
    ) as bar:
        while (n_episodes is not None and len(episodes) < n_episodes) or (
            n_transitions is not None and total_steps < n_transitions
        ):
            episode_seed = None if seed is None else seed + len(episodes)
            observation, info = env.reset(seed=episode_seed)
            adapter.reset()
            observations, actions, rewards, terminations, truncations, infos = [observation], [], [], [], [], [info]
            done = False
            while not done:
                action = adapter.act(map_observation(lambda value: np.asarray(value)[None], observation))[0]
                observation, reward, terminated, truncated, info = env.step(action)
                total_steps += 1
                if n_transitions is not None and total_steps == n_transitions:
                    truncated = True
                observations.append(observation)
                actions.append(action)
                rewards.append(float(reward))
                terminations.append(bool(terminated))
                truncations.append(bool(truncated))
                infos.append(info)
                done = terminated or truncated
                if n_transitions is not None:
                    bar.update(1)
            if n_episodes is not None:
                bar.update(1)
            episode = EpisodeBuffer(
                seed=episode_seed,
                observations=_stack(observations),
                actions=_stack(actions),
                rewards=rewards,
                terminations=terminations,
                truncations=truncations,
                infos=_stack(infos) if record_infos else None,
            )
            field = non_finite_field(episode.observations, episode.actions, episode.rewards)
            if field is not None:
                raise ValueError(
                    f"The dataset {dataset_id!r} was not written: episode {len(episodes)} holds values that are not "
                    f"finite (NaN or infinite) in {field}, which would spread through every network trained on it"
                )
            episodes.append(episode)
    return episodes
