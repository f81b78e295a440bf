"""Small datasets and envs shared by the data / BC tests."""

import pytest

pytest.importorskip("minari", reason='needs the "data" extra: pip install -e ".[data]"')

import gymnasium as gym

from sb3_jsrl.data import collect_dataset
from sb3_jsrl.envs.known_expert import KnownExpertEnv

TOY_ENV_ID = "test_bc/KnownExpert-v0"


def register_toy_env() -> str:
    if TOY_ENV_ID not in gym.registry:
        gym.register(TOY_ENV_ID, entry_point="sb3_jsrl.envs.known_expert:KnownExpertEnv")
    return TOY_ENV_ID


def expert_dataset(dataset_id: str, action_type: str = "box", observation_type: str = "vector", n_episodes: int = 30):
    env = KnownExpertEnv(action_type, observation_type)
    return collect_dataset(env, "expert", n_episodes, dataset_id, seed=0, progress_bar=False)
