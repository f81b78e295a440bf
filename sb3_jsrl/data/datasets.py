"""Loading local Minari datasets with errors that say what is wrong: an id that is malformed or points outside the
datasets root, an unknown id (with the local ids listed), an empty dataset, values that are not finite, image
observations that Minari stored lossy (JPEG), spaces that do not match an env; and the env a dataset records, made
without importing what the file names."""

import dataclasses
import os
import re
from collections.abc import Iterable, Iterator
from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import minari
import numpy as np
from gymnasium import spaces
from minari import EpisodeData, MinariDataset
from minari.dataset.minari_dataset import parse_dataset_id
from minari.dataset.minari_storage import is_image_space as minari_encodes_as_image
from minari.storage.datasets_root_dir import get_dataset_path

from sb3_jsrl.common.guides import check_spaces_match


def datasets_root() -> str:
    """:return: the folder Minari reads local datasets from (``MINARI_DATASETS_PATH`` or ``~/.minari/datasets``)"""
    return str(get_dataset_path())


def local_dataset_ids() -> list[str]:
    """:return: the ids of the Minari datasets under :func:`datasets_root`, sorted"""
    return sorted(minari.list_local_datasets())


def check_dataset_id(dataset_id: Any) -> None:
    """
    :param dataset_id: a Minari dataset id to read or write
    :raises TypeError: if it is not a string
    :raises ValueError: if it is not of the form ``namespace/name-vN`` (the version is required) or its folder would lie
        outside :func:`datasets_root` (``../x/y-v0``, an absolute path)
    """
    if not isinstance(dataset_id, str):
        raise TypeError(f"A Minari dataset id must be a string, got {type(dataset_id).__name__}")
    root = os.path.normpath(os.path.abspath(datasets_root()))
    folder = os.path.normpath(os.path.join(root, dataset_id))
    if os.path.commonpath([root, folder]) != root or folder == root:
        raise ValueError(
            f"The dataset id {dataset_id!r} names {folder}, outside the datasets root {root} (MINARI_DATASETS_PATH): "
            "set MINARI_DATASETS_PATH to read or write another folder"
        )
    try:
        parse_dataset_id(dataset_id)
    except (ValueError, TypeError) as error:  # Minari raises TypeError for an id without a version
        missing = " (the version -vN is required)" if re.search(r"-v\d+$", dataset_id) is None else ""
        raise ValueError(
            f"Malformed dataset ID {dataset_id!r}: expected (namespace/)name-vN as Minari writes it, e.g. "
            f"'jsrl/pointmaze-v0'{missing}"
        ) from error


def dataset_exists(dataset_id: str) -> bool:
    """
    :param dataset_id: a Minari dataset id (``namespace/name-vN``)
    :return: whether a dataset with this id is stored under :func:`datasets_root`
    """
    check_dataset_id(dataset_id)
    return os.path.exists(os.path.join(get_dataset_path(dataset_id), "data"))


def _leaves(values: Any, path: str) -> Iterator[tuple[str, np.ndarray]]:
    if isinstance(values, dict):
        for key, value in values.items():
            yield from _leaves(value, f"{path}[{key!r}]")
    elif isinstance(values, tuple):
        for index, value in enumerate(values):
            yield from _leaves(value, f"{path}[{index}]")
    else:
        yield path, np.asarray(values)


def non_finite_field(observations: Any, actions: Any, rewards: Any) -> str | None:
    """
    :param observations: one episode's observations (arrays, or Dicts / Tuples of arrays)
    :param actions: its actions
    :param rewards: its rewards
    :return: the first field holding a NaN or an infinity, with its first such step, e.g.
        ``"observations['goal'] (step 3)"``; ``None`` if every value is finite
    """
    for name, values in (("observations", observations), ("actions", actions), ("rewards", rewards)):
        for path, array in _leaves(values, name):
            if array.dtype.kind not in "fc":
                continue
            finite = np.isfinite(array.reshape(len(array), -1) if array.ndim > 0 else array.reshape(1, 1)).all(axis=1)
            if not finite.all():
                return f"{path} (step {int(np.flatnonzero(~finite)[0])})"
    return None


def iterate_finite_episodes(dataset: MinariDataset, episode_indices: Iterable[int] | None = None) -> Iterator[EpisodeData]:
    """
    The dataset's episodes, each checked for values that are not finite before it is given: every reader of a dataset
    (BC, IQL's ``learn_offline``, offline mixing, replay-buffer pre-fills) reads its episodes through this, so a NaN or
    an infinity cannot spread through the networks trained on it, and the check costs no second pass over the data.

    :param dataset: a Minari dataset
    :param episode_indices: the episodes to read (default: all)
    :return: the episodes, as ``dataset.iterate_episodes`` gives them
    :raises ValueError: naming the dataset, the episode, the field and the step of the first value that is not finite
    """
    for episode in dataset.iterate_episodes(None if episode_indices is None else list(episode_indices)):
        field = non_finite_field(episode.observations, episode.actions, episode.rewards)
        if field is not None:
            raise ValueError(
                f"The Minari dataset {dataset.id!r} holds values that are not finite (NaN or infinite) in episode "
                f"{episode.id}, {field}: fix or re-collect the data"
            )
        yield episode


def check_finite(dataset: MinariDataset) -> None:
    """
    :param dataset: a Minari dataset
    :raises ValueError: as :func:`iterate_finite_episodes`, for the first value of the dataset that is not finite
    """
    for _ in iterate_finite_episodes(dataset):
        pass


def _image_paths(space: spaces.Space, prefix: str) -> list[str]:
    if isinstance(space, spaces.Dict):
        return [path for key, subspace in space.spaces.items() for path in _image_paths(subspace, f"{prefix}[{key!r}]")]
    if isinstance(space, spaces.Tuple):
        return [path for index, subspace in enumerate(space.spaces) for path in _image_paths(subspace, f"{prefix}[{index}]")]
    return [prefix] if minari_encodes_as_image(space) else []


def lossy_image_fields(dataset: MinariDataset) -> list[str]:
    """
    The image fields of a dataset that Minari stored as JPEG. Minari encodes uint8 images of at least 32x32 unless the
    dataset was created with ``jpeg_encoding=False``; a dataset without the ``jpeg_encoding`` key (older Minari)
    was encoded, which is also how Minari itself reads it back.

    :param dataset: a Minari dataset
    :return: the lossy fields, e.g. ``["observations['image']"]``; empty when every field is stored exactly
    """
    if not bool(dataset.storage.metadata.get("jpeg_encoding", True)):
        return []
    return _image_paths(dataset.observation_space, "observations") + _image_paths(dataset.action_space, "actions")


def check_dataset(dataset: MinariDataset) -> None:
    """
    :param dataset: a Minari dataset to train or fill a buffer from
    :raises ValueError: if it holds no transitions or its images were stored lossy (values that are not finite are
        refused as the episodes are read: :func:`iterate_finite_episodes`)
    """
    if dataset.total_episodes == 0 or dataset.total_steps == 0:
        raise ValueError(
            f"The Minari dataset {dataset.id!r} is empty ({dataset.total_episodes} episodes, {dataset.total_steps} steps)"
        )
    lossy = lossy_image_fields(dataset)
    if lossy:
        raise ValueError(
            f"The Minari dataset {dataset.id!r} stores {', '.join(lossy)} as JPEG (lossy: pixel errors up to ~140/255), "
            "so a guide trained on it would not see the env's images. Re-create it with "
            "minari.create_dataset_from_buffers(..., jpeg_encoding=False) or sb3_jsrl.data.collect_dataset"
        )


def load_dataset(dataset: str | MinariDataset) -> MinariDataset:
    """
    Load a local Minari dataset (nothing is ever downloaded) and check it is usable.

    :param dataset: a dataset id under :func:`datasets_root`, or an already loaded ``MinariDataset``
    :return: the dataset
    :raises ValueError: if the id is malformed, points outside :func:`datasets_root` or is not stored there (the
        message lists the local ids), or the dataset fails :func:`check_dataset`
    """
    if isinstance(dataset, str):
        if not dataset_exists(dataset):
            local = local_dataset_ids()
            listing = ", ".join(local) if local else "none"
            raise ValueError(
                f"No Minari dataset {dataset!r} under {datasets_root()} (set MINARI_DATASETS_PATH to read another folder). "
                f"Local datasets: {listing}"
            )
        dataset = minari.load_dataset(dataset)
    elif not isinstance(dataset, MinariDataset):
        raise TypeError(f"dataset must be a Minari dataset id or a MinariDataset, got {type(dataset).__name__}")
    check_dataset(dataset)
    return dataset


def check_spaces(dataset: MinariDataset, observation_space: spaces.Space, action_space: spaces.Space, target: str) -> None:
    """
    :param dataset: a Minari dataset
    :param observation_space: the observation space the data is meant for (channel-first images are accepted for
        channel-last data, as SB3 transposes images)
    :param action_space: the action space the data is meant for
    :param target: what the spaces belong to, for the message (e.g. ``"the model"``)
    :raises ValueError: naming the first space that does not match
    """
    expected = SimpleNamespace(observation_space=observation_space, action_space=action_space)
    check_spaces_match(dataset, expected, f"The dataset {dataset.id!r}", target)


def _entry_point_name(entry_point: Any) -> str:
    return entry_point if isinstance(entry_point, str) else f"{entry_point.__module__}:{entry_point.__qualname__}"


def make_dataset_env(dataset: MinariDataset, trusted: bool = False, **kwargs: Any) -> gym.Env:
    """
    Make the env a dataset records, as Minari's ``recover_environment()`` does, but only by a registered gymnasium id:
    ``recover_environment()`` imports and calls the entry point written in the dataset's metadata, so an edited
    ``metadata.json`` naming ``subprocess:run`` would run a command.

    :param dataset: a Minari dataset
    :param trusted: make the env from the spec as stored (entry point and wrappers included), as
        ``recover_environment()`` does: only for datasets you trust
    :param kwargs: keyword arguments for ``gymnasium.make``, on top of the recorded ones
    :return: the env
    :raises ValueError: if the dataset records no env, or (unless ``trusted``) an id that is not registered, an entry
        point other than the registered one, or wrappers
    """
    spec = dataset.env_spec
    if spec is None:
        raise ValueError(f"The Minari dataset {dataset.id!r} records no env to make: pass the env id yourself (--env)")
    if trusted:
        return gym.make(spec, **kwargs)
    opt_in = "pass the env id yourself (--env), or opt in with trusted=True (--trusted) if you trust the dataset"
    registered = gym.registry.get(spec.id)
    if registered is None:
        raise ValueError(
            f"The Minari dataset {dataset.id!r} records the env {spec.id!r}, which is not a registered gymnasium id "
            f"(import the package that registers it first): {opt_in}"
        )
    stored, expected = _entry_point_name(spec.entry_point), _entry_point_name(registered.entry_point)
    if stored != expected:
        raise ValueError(
            f"The Minari dataset {dataset.id!r} records the env {spec.id!r} with the entry point {stored!r}, but that id "
            f"is registered with {expected!r}: making it would import and call what the file names. Refused: {opt_in}"
        )
    if spec.additional_wrappers:
        names = [_entry_point_name(wrapper.entry_point) for wrapper in spec.additional_wrappers]
        raise ValueError(
            f"The Minari dataset {dataset.id!r} records the env {spec.id!r} wrapped in {names}: applying them would "
            f"import and call what the file names. Refused: {opt_in}"
        )
    return gym.make(dataclasses.replace(spec, entry_point=registered.entry_point), **kwargs)
