"""``train_bc``: behavioural cloning from a local Minari dataset.

Loss for Box actions: mean squared error between the network's tanh-squashed output and the dataset action scaled to
[-1, 1] by the action space's bounds. A guide is used deterministically, so what matters is the conditional mean
action, which MSE estimates directly; MSE is the Gaussian negative log-likelihood with a fixed variance, and learning
the variance as well (Gaussian NLL) lets the network shrink it on easy states and inflate it on hard ones, which
re-weights the mean's fit and is unstable on the small datasets JSRL is for (20 demonstrations). Scaling to [-1, 1]
makes action dimensions of different ranges count equally, and the tanh output is TD3's actor head, so the weights
warm-start an SB3 actor exactly. Discrete actions use cross-entropy on logits, the head of DQN's Q-network."""

import copy
import json
import math
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from minari import MinariDataset
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.utils import get_device
from torch import nn
from torch.nn import functional as F
from tqdm.auto import tqdm

from sb3_jsrl.bc.guide import BCGuide, class_path
from sb3_jsrl.bc.network import BCNetwork, normalizable_keys
from sb3_jsrl.common.observations import map_observation
from sb3_jsrl.data.datasets import iterate_finite_episodes, load_dataset

Observations = np.ndarray | dict[str, np.ndarray]


def load_transitions(dataset: MinariDataset, episode_indices: np.ndarray) -> tuple[Observations, np.ndarray, np.ndarray]:
    """
    :param dataset: a Minari dataset
    :param episode_indices: the episodes to read
    :return: the observations each action was taken in (the final observation of each episode dropped), the actions,
        and the episode index of every transition
    :raises ValueError: if an episode holds a value that is not finite
    """
    observation_parts: list[Any] = []
    action_parts, episode_parts = [], []
    for episode in iterate_finite_episodes(dataset, episode_indices.tolist()):
        observations = episode.observations
        if isinstance(observations, dict):
            if any(isinstance(value, dict) for value in observations.values()):
                raise TypeError(
                    f"Nested Dict observations are not supported (SB3 does not support them): {dataset.observation_space}"
                )
            observation_parts.append({key: np.asarray(value)[:-1] for key, value in observations.items()})
        else:
            observation_parts.append(np.asarray(observations)[:-1])
        action_parts.append(np.asarray(episode.actions))
        episode_parts.append(np.full(len(episode.actions), episode.id))
    if isinstance(dataset.observation_space, spaces.Dict):
        stacked: Observations = {
            key: np.concatenate([part[key] for part in observation_parts]) for key in dataset.observation_space.spaces
        }
    else:
        stacked = np.concatenate(observation_parts)
    return stacked, np.concatenate(action_parts), np.concatenate(episode_parts)


def _targets(actions: np.ndarray, action_space: spaces.Space) -> th.Tensor:
    if isinstance(action_space, spaces.Box):
        low, high = action_space.low, action_space.high
        flat = actions.reshape((len(actions), *action_space.shape))
        outside = (flat < low - 1e-6) | (flat > high + 1e-6)
        if np.any(outside):
            raise ValueError(
                f"{int(outside.any(axis=tuple(range(1, flat.ndim))).sum())} dataset actions lie outside the action space "
                f"{action_space} (e.g. {flat[outside.any(axis=tuple(range(1, flat.ndim)))][0]})"
            )
        scaled = 2.0 * (flat - low) / (high - low) - 1.0
        return th.as_tensor(np.clip(scaled, -1.0, 1.0).reshape(len(actions), -1), dtype=th.float32)
    if isinstance(action_space, spaces.Discrete):
        return th.as_tensor(actions.reshape(-1).astype(np.int64) - int(action_space.start))
    raise TypeError(f"BC supports Box and Discrete action spaces, got {action_space}")


def _loss(output: th.Tensor, target: th.Tensor, discrete: bool) -> th.Tensor:
    return F.cross_entropy(output, target) if discrete else F.mse_loss(output, target)


def _split(episode_of: np.ndarray, validation_fraction: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Hold out whole episodes (consecutive steps are correlated); a single episode is split by transitions."""
    if validation_fraction <= 0.0:
        return np.arange(len(episode_of)), np.arange(0)
    episodes = np.unique(episode_of)
    if len(episodes) >= 2:
        n_validation = min(len(episodes) - 1, max(1, round(validation_fraction * len(episodes))))
        held_out = rng.choice(episodes, size=n_validation, replace=False)
        is_validation = np.isin(episode_of, held_out)
    else:
        order = rng.permutation(len(episode_of))
        is_validation = np.zeros(len(episode_of), dtype=bool)
        is_validation[order[: max(1, round(validation_fraction * len(episode_of)))]] = True
    return np.flatnonzero(~is_validation), np.flatnonzero(is_validation)


def _json_safe(name: str, value: Any) -> Any:
    try:
        json.dumps(value, allow_nan=False)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be JSON-safe to be saved in the guide file without pickle, got {value!r}") from error
    return value


def train_bc(
    dataset: str | MinariDataset,
    n_episodes: int | None = None,
    n_transitions: int | None = None,
    seed: int = 0,
    net_arch: list[int] | None = None,
    features_extractor_class: type[BaseFeaturesExtractor] | None = None,
    features_extractor_kwargs: dict[str, Any] | None = None,
    activation_fn: type[nn.Module] = nn.ReLU,
    normalize_observations: bool = True,
    learning_rate: float = 1e-3,
    batch_size: int = 256,
    n_epochs: int = 200,
    min_epoch_steps: int = 50,
    validation_fraction: float = 0.1,
    patience: int = 20,
    min_delta: float = 1e-5,
    device: th.device | str = "auto",
    progress_bar: bool = False,
    verbose: int = 0,
) -> BCGuide:
    """
    Behavioural cloning: fit a network to the dataset's (observation, action) pairs. See the module docstring for
    the choice of loss.

    :param dataset: a local Minari dataset id (under ``MINARI_DATASETS_PATH``) or a ``MinariDataset``
    :param n_episodes: train on this many episodes drawn at random (with ``seed``), for small-data ablations
    :param n_transitions: or on this many transitions drawn at random from the whole dataset
    :param seed: seeds the data subset, the validation split, the initial weights and the batches
    :param net_arch: hidden layers of the MLP after the features extractor; match the learner's actor
        (SAC/TD3: ``[256, 256]``, DQN: ``[64, 64]``) for a full warm start
    :param features_extractor_class: SB3 features extractor (default: ``CombinedExtractor`` for Dict, ``NatureCNN``
        for images, ``FlattenExtractor`` otherwise)
    :param features_extractor_kwargs: its keyword arguments (JSON-safe values, as they are saved)
    :param activation_fn: activation of the MLP
    :param normalize_observations: standardise vector observations with the training data's mean and std (stored in
        the guide; images are scaled by 1/255 as SB3 does)
    :param learning_rate: Adam learning rate
    :param batch_size: minibatch size
    :param n_epochs: maximum number of passes over the training data
    :param min_epoch_steps: an epoch makes at least this many gradient steps (several passes over a tiny dataset),
        so that ``patience`` counts comparable amounts of training whatever the dataset size
    :param validation_fraction: fraction of episodes held out to measure the validation loss (0 to train on all)
    :param patience: stop after this many epochs without a validation loss ``min_delta`` below the best so far; the
        weights of the lowest validation loss are kept
    :param min_delta: smaller improvements do not count (a separable Discrete dataset drives cross-entropy towards 0
        forever in ever smaller steps)
    :param device: torch device
    :param progress_bar: show a tqdm progress bar over epochs
    :param verbose: 1 prints the losses of every epoch
    :return: the trained guide; ``guide.train_losses`` and ``guide.validation_losses`` hold the loss curves and
        ``guide.training`` the rest of the run's facts (also saved with the guide)
    :raises ValueError: for an unknown, empty or lossy dataset, one with values that are not finite, sizes it cannot
        satisfy, or a training loss that becomes NaN or infinite
    """
    if n_episodes is not None and n_transitions is not None:
        raise ValueError(f"Give at most one of n_episodes and n_transitions, got {n_episodes=} and {n_transitions=}")
    if not 0.0 <= validation_fraction < 1.0:
        raise ValueError(f"validation_fraction must be in [0, 1), got {validation_fraction}")
    data = load_dataset(dataset)
    rng = np.random.default_rng(seed)
    th.manual_seed(seed)
    episode_indices = np.asarray(data.episode_indices)
    if n_episodes is not None:
        if not 1 <= n_episodes <= len(episode_indices):
            raise ValueError(f"n_episodes={n_episodes}, but the dataset {data.id!r} has {len(episode_indices)} episodes")
        episode_indices = np.sort(rng.choice(episode_indices, size=n_episodes, replace=False))
    observations, actions, episode_of = load_transitions(data, episode_indices)
    if n_transitions is not None:
        if not 1 <= n_transitions <= len(actions):
            raise ValueError(f"n_transitions={n_transitions}, but the dataset {data.id!r} has {len(actions)} transitions")
        chosen = np.sort(rng.choice(len(actions), size=n_transitions, replace=False))
        observations, actions, episode_of = _take(observations, chosen), actions[chosen], episode_of[chosen]
    train_indices, validation_indices = _split(episode_of, validation_fraction, rng)

    observation_space, action_space = data.observation_space, data.action_space
    architecture = {
        "net_arch": list(net_arch) if net_arch is not None else [256, 256],
        "features_extractor_class": None,
        "features_extractor_kwargs": _json_safe("features_extractor_kwargs", dict(features_extractor_kwargs or {})),
        "activation_fn": class_path(activation_fn),
    }
    network = BCNetwork(
        observation_space,
        action_space,
        net_arch=architecture["net_arch"],
        features_extractor_class=features_extractor_class,
        features_extractor_kwargs=architecture["features_extractor_kwargs"],
        activation_fn=activation_fn,
        normalized_keys=normalizable_keys(observation_space) if normalize_observations else [],
    )
    network.to(get_device(device))
    architecture["features_extractor_class"] = class_path(type(network.features_extractor))
    train_observations = _take(observations, train_indices)
    for key in network.normalized_keys:
        values = (train_observations[key] if key else train_observations).astype(np.float64)  # type: ignore[index, union-attr]
        network.set_normalization(key, values.mean(axis=0), values.std(axis=0))

    discrete = isinstance(action_space, spaces.Discrete)
    inputs = network.obs_to_tensor(observations)
    targets = _targets(actions, action_space).to(get_device(device))
    history = _fit(
        network,
        inputs,
        targets,
        th.as_tensor(train_indices),
        th.as_tensor(validation_indices),
        discrete=discrete,
        learning_rate=learning_rate,
        batch_size=batch_size,
        n_epochs=n_epochs,
        min_epoch_steps=min_epoch_steps,
        patience=patience,
        min_delta=min_delta,
        progress_bar=progress_bar,
        verbose=verbose,
    )
    training = {
        "dataset_id": data.id,
        "n_episodes": len(np.unique(episode_of)),
        "n_transitions": len(actions),
        "n_train": len(train_indices),
        "n_validation": len(validation_indices),
        "seed": seed,
        "loss": "cross_entropy" if discrete else "mse_on_actions_scaled_to_[-1,1]",
        **history,
    }
    return BCGuide(network, architecture, training)


def _take(inputs: Any, indices: Any) -> Any:
    return map_observation(lambda value: value[indices], inputs)


def _evaluate(
    network: BCNetwork, inputs: Any, targets: th.Tensor, indices: th.Tensor, discrete: bool, batch_size: int
) -> float:
    total = 0.0
    with th.no_grad():
        for start in range(0, len(indices), batch_size):
            batch = indices[start : start + batch_size]
            total += float(_loss(network(_take(inputs, batch)), targets[batch], discrete)) * len(batch)
    return total / len(indices)


def _fit(
    network: BCNetwork,
    inputs: th.Tensor | dict[str, th.Tensor],
    targets: th.Tensor,
    train_indices: th.Tensor,
    validation_indices: th.Tensor,
    discrete: bool,
    learning_rate: float,
    batch_size: int,
    n_epochs: int,
    min_epoch_steps: int,
    patience: int,
    min_delta: float,
    progress_bar: bool,
    verbose: int,
) -> dict[str, Any]:
    optimizer = th.optim.Adam(network.parameters(), lr=learning_rate)
    train_losses: list[float] = []
    validation_losses: list[float] = []
    best_loss, best_epoch, best_state = np.inf, 0, copy.deepcopy(network.state_dict())
    reference_loss, last_improvement = np.inf, 0
    steps_per_epoch = -(-len(train_indices) // batch_size)
    passes_per_epoch = max(1, -(-min_epoch_steps // steps_per_epoch))
    gradient_steps = 0
    with tqdm(range(n_epochs), disable=not progress_bar, unit="epoch") as epochs:
        for epoch in epochs:
            network.train()
            epoch_loss, epoch_samples = 0.0, 0
            for _ in range(passes_per_epoch):
                for batch in th.randperm(len(train_indices)).split(batch_size):
                    indices = train_indices[batch]
                    loss = _loss(network(_take(inputs, indices)), targets[indices], discrete)
                    value = loss.item()
                    if not math.isfinite(value):
                        raise ValueError(
                            f"BC diverged: the training loss became {value} at epoch {epoch} (gradient step "
                            f"{gradient_steps}), so the network is not trained; lower the learning rate "
                            f"({learning_rate}), or standardise the observations (normalize_observations=True)"
                        )
                    optimizer.zero_grad()
                    loss.backward()
                    optimizer.step()
                    gradient_steps += 1
                    epoch_loss += value * len(indices)
                    epoch_samples += len(indices)
            network.eval()
            train_losses.append(epoch_loss / epoch_samples)
            postfix = {"train_loss": f"{train_losses[-1]:.4g}"}
            if len(validation_indices) > 0:
                validation_losses.append(_evaluate(network, inputs, targets, validation_indices, discrete, batch_size))
                postfix["validation_loss"] = f"{validation_losses[-1]:.4g}"
                if validation_losses[-1] < best_loss:
                    best_loss, best_epoch, best_state = validation_losses[-1], epoch, copy.deepcopy(network.state_dict())
                if validation_losses[-1] < reference_loss - min_delta:
                    reference_loss, last_improvement = validation_losses[-1], epoch
                elif epoch - last_improvement >= patience:
                    break
            epochs.set_postfix(postfix)
            if verbose >= 1:
                print(f"epoch {epoch}: " + ", ".join(f"{name} {value}" for name, value in postfix.items()))
    if len(validation_indices) > 0:
        network.load_state_dict(best_state)
    else:
        best_epoch = len(train_losses) - 1
    return {
        "train_loss": train_losses,
        "validation_loss": validation_losses,
        "best_epoch": best_epoch,
        "best_validation_loss": float(best_loss) if len(validation_indices) > 0 else None,
        "gradient_steps": gradient_steps,
    }
