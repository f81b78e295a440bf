"""Where the Kuka grasping assets live: everything is read from ``pybullet_data`` at run time, nothing is copied."""

import glob
import os
from typing import Literal

import pybullet_data

ObjectSplit = Literal["train", "test"]

# The reference env's 90/10 split of pybullet_data's 1000 random objects by the last digit of the folder name.
_SPLIT_PATTERNS: dict[str, str] = {"train": "random_urdfs/*[1-9]/*.urdf", "test": "random_urdfs/*0/*.urdf"}
# Objects whose mesh has only NaN vertices: pybullet draws them as nothing and no collision holds them up. A fixed
# list, not a test at run time, so that a version that leaves them out picks the same objects for a seed on every
# pybullet_data (a test checks the list against the installed objects).
BROKEN_OBJECTS: tuple[str, ...] = ("random_urdfs/168/168.urdf",)


def data_path() -> str:
    """:return: the folder of the assets shipped with pybullet (``pybullet_data.getDataPath()``)"""
    return pybullet_data.getDataPath()


def asset(relative_path: str) -> str:
    """
    :param relative_path: a path inside ``pybullet_data``, e.g. ``"tray/tray.urdf"``
    :return: the absolute path of that asset
    """
    return os.path.join(data_path(), relative_path)


def object_urdfs(split: ObjectSplit) -> list[str]:
    """
    The random objects of one split, sorted so that a seed picks the same objects on every machine.

    :param split: ``"train"`` (900 objects, folders ``*[1-9]``) or ``"test"`` (100 objects, folders ``*0``)
    :return: absolute paths of the objects' URDF files
    """
    if split not in _SPLIT_PATTERNS:
        raise ValueError(f"object_split must be one of {sorted(_SPLIT_PATTERNS)}, got {split!r}")
    urdfs = sorted(glob.glob(asset(_SPLIT_PATTERNS[split])))
    if not urdfs:
        raise FileNotFoundError(f"No objects of the {split!r} split found under {data_path()}; is pybullet installed fully?")
    return urdfs
