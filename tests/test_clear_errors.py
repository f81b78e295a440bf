"""Bad input that used to end in a traceback from deep inside a library: now an error naming what was wrong."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_jsrl.cli import main
from sb3_jsrl.common.guides import GuideAdapter


def test_collect_with_the_combination_lock_guide_on_another_env_says_so(capsys):
    arguments = ["collect", "--env", "CartPole-v1", "--policy", "combination_lock", "--episodes", "1"]
    assert main([*arguments, "--dataset-id", "test/lock-v0", "--no-progress"]) == 2
    error = capsys.readouterr().err
    assert "Traceback" not in error and "AttributeError" not in error
    assert "the env 'CartPole-v1' has none: it guides only sb3_jsrl/CombinationLock-v0" in error, error


def test_a_guide_returning_predicts_tuple_is_told_to_return_only_the_actions():
    venv = DummyVecEnv([lambda: gym.make("CartPole-v1")])
    model = DQN("MlpPolicy", venv, buffer_size=10, policy_kwargs={"net_arch": [8]})
    adapter = GuideAdapter(lambda observations: model.predict(observations), venv)
    with pytest.raises(ValueError, match=r"returned a tuple \(actions, state\), as SB3's model.predict does"):
        adapter.act(venv.reset())
    # The model itself, or only the actions, work.
    assert GuideAdapter(model, venv).act(venv.reset()).shape == (1,)
    assert GuideAdapter(lambda observations: model.predict(observations)[0], venv).act(venv.reset()).dtype == np.int64
