"""Shared setup of the data/BC tests (no tests here): every test writes its Minari datasets under its own tmp_path,
and torch uses one thread (other jobs share the two cores, and thread contention made tiny nets 20x slower)."""

from collections.abc import Iterator

import gymnasium as gym
import pytest
import torch as th

from sb3_jsrl.data import collect_dataset
from sb3_jsrl.data.toy_envs import KnownExpertEnv

TOY_ENV_ID = "test_bc/KnownExpert-v0"


def isolate(monkeypatch: pytest.MonkeyPatch, tmp_path) -> Iterator[None]:
    """Body of each test module's autouse fixture: ``yield from isolate(monkeypatch, tmp_path)``."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)


def register_toy_env() -> str:
    if TOY_ENV_ID not in gym.registry:
        gym.register(TOY_ENV_ID, entry_point="sb3_jsrl.data.toy_envs:KnownExpertEnv")
    return TOY_ENV_ID


def expert_dataset(dataset_id: str, action_type: str = "box", observation_type: str = "vector", n_episodes: int = 30):
    env = KnownExpertEnv(action_type, observation_type)
    return collect_dataset(env, "expert", n_episodes, dataset_id, seed=0, progress_bar=False)
