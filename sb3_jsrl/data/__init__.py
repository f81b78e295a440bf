"""Offline data for guides: the one collection code path, local Minari datasets, a PointMaze generator, offline buffers, replay
buffers pre-filled from a dataset."""

from sb3_jsrl.common.guides import RandomGuide
from sb3_jsrl.data.collect import collect_dataset
from sb3_jsrl.data.datasets import (
    check_dataset,
    check_dataset_id,
    check_finite,
    check_spaces,
    datasets_root,
    iterate_finite_episodes,
    load_dataset,
    local_dataset_ids,
    make_dataset_env,
)
from sb3_jsrl.data.offline import (
    OfflineMixedDictReplayBuffer,
    OfflineMixedReplayBuffer,
    attach_offline_dataset,
    dataset_to_replay_buffer,
    detach_offline_dataset,
)
from sb3_jsrl.data.pointmaze import generate_pointmaze_dataset
from sb3_jsrl.data.policies import resolve_policy
from sb3_jsrl.data.prefill import prefill_replay_buffer
from sb3_jsrl.envs.pointmaze import PointMazeExpert, make_pointmaze_env

__all__ = [
    "OfflineMixedDictReplayBuffer",
    "OfflineMixedReplayBuffer",
    "PointMazeExpert",
    "RandomGuide",
    "attach_offline_dataset",
    "check_dataset",
    "check_dataset_id",
    "check_finite",
    "check_spaces",
    "collect_dataset",
    "dataset_to_replay_buffer",
    "datasets_root",
    "detach_offline_dataset",
    "generate_pointmaze_dataset",
    "iterate_finite_episodes",
    "load_dataset",
    "local_dataset_ids",
    "make_dataset_env",
    "make_pointmaze_env",
    "prefill_replay_buffer",
    "resolve_policy",
]
