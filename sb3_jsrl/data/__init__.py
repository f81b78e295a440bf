"""Offline data for guides: the one collection code path, local Minari datasets, a PointMaze generator, offline buffers."""

from sb3_jsrl.data.collect import collect_dataset
from sb3_jsrl.data.datasets import check_dataset, check_spaces, datasets_root, load_dataset, local_dataset_ids
from sb3_jsrl.data.policies import RandomGuide, resolve_policy

__all__ = [
    "RandomGuide",
    "check_dataset",
    "check_spaces",
    "collect_dataset",
    "datasets_root",
    "load_dataset",
    "local_dataset_ids",
    "resolve_policy",
]
