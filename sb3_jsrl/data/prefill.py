"""Pre-filling an off-policy learner's replay buffer from a Minari dataset before ``learn``: the JSRL paper's fair
QT-Opt baseline, "QT-Opt with its replay buffer initialised with the demonstrations" (Section 6.2)."""

from typing import Any

import numpy as np
from minari import MinariDataset
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.her import HerReplayBuffer

from sb3_jsrl.data.datasets import check_spaces, load_dataset
from sb3_jsrl.data.offline import dataset_transitions


def _stack(items: list[Any]) -> Any:
    """One ``add`` argument for ``n_envs`` envs from the one-env arguments of ``n_envs`` transitions."""
    first = items[0]
    if isinstance(first, dict):
        return {key: np.concatenate([item[key] for item in items]) for key in first}
    if isinstance(first, list):
        return [info for item in items for info in item]
    return np.concatenate(items)


def prefill_replay_buffer(model: OffPolicyAlgorithm, dataset: str | MinariDataset) -> int:
    """
    Add every transition of a Minari dataset to the model's replay buffer, in the dataset's order, as the model itself
    would have stored it: Box actions scaled to [-1, 1] by the action space's bounds (SAC, TD3, QT-Opt, ...), Discrete
    actions raw (DQN), channel-last images transposed as SB3 transposes them, truncations stored as timeouts. Call it
    between building the model and ``learn`` (``learn(..., reset_num_timesteps=True)`` keeps the buffer); the
    transitions then age out of the buffer first-in first-out, as the online ones do. With ``n_envs`` sub-envs,
    ``n_envs`` consecutive transitions fill each row of the buffer.

    :param model: an off-policy learner with a replay buffer of SB3's ``ReplayBuffer`` family (not HER, whose goals
        are relabelled within online episodes)
    :param dataset: a local Minari dataset id or a ``MinariDataset`` with the model's spaces
    :return: the number of transitions added
    :raises TypeError: for a model without a replay buffer, or a HER buffer
    :raises ValueError: for an unknown, empty, lossy or mismatched dataset, one that does not fit into the buffer, or
        whose number of transitions is not a multiple of the model's number of sub-envs
    """
    buffer = getattr(model, "replay_buffer", None)
    if not isinstance(buffer, ReplayBuffer):
        raise TypeError(f"prefill_replay_buffer needs an off-policy model with a replay buffer, got {type(model).__name__}")
    if isinstance(buffer, HerReplayBuffer):
        raise TypeError(
            "HerReplayBuffer relabels goals within the episodes it collects; it cannot be pre-filled from a dataset"
        )
    data = load_dataset(dataset)
    check_spaces(data, model.observation_space, model.action_space, target=f"the {type(model).__name__} model")
    n_transitions, n_envs = int(data.total_steps), buffer.n_envs
    if n_transitions % n_envs != 0:
        raise ValueError(
            f"The dataset {data.id!r} has {n_transitions} transitions, not a multiple of the model's {n_envs} sub-envs: "
            "each row of the buffer holds one transition per sub-env (build the model on a number of envs that divides it)"
        )
    rows = n_transitions // n_envs
    free_rows = buffer.buffer_size - buffer.size()
    if rows > free_rows:
        raise ValueError(
            f"The dataset {data.id!r} needs {rows} rows of the replay buffer ({n_transitions} transitions, {n_envs} "
            f"sub-envs), but the buffer has {free_rows} free of {buffer.buffer_size}: raise buffer_size"
        )
    pending: list[tuple[Any, ...]] = []
    for transition in dataset_transitions(data, model.observation_space, model.action_space):
        pending.append(transition)
        if len(pending) == n_envs:
            buffer.add(*(_stack([item[index] for item in pending]) for index in range(len(transition))))
            pending = []
    return n_transitions
