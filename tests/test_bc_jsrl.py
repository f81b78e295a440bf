"""A BC guide drives JSRL end to end: data collected with the one collection path, BC, then JSRLCallback."""

import gymnasium as gym
import numpy as np
from bc_support import expert_dataset
from stable_baselines3 import DQN, SAC
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import JSRLCallback
from sb3_jsrl.bc import train_bc
from sb3_jsrl.common.evaluation import evaluate_guide_success
from sb3_jsrl.data import collect_dataset
from sb3_jsrl.data.offline import OfflineMixedReplayBuffer
from sb3_jsrl.envs.known_expert import KnownExpertEnv

# Runs here that end before the callback's first evaluation do so on purpose: they test the roll-in, not the
# curriculum (tests/test_callback_reliability.py checks the warning itself).

LOCK = {"horizon": 6, "n_actions": 3}
GUIDE_HORIZON = 3


def test_a_bc_guide_of_combination_lock_demonstrations_jump_starts_dqn():
    dataset = collect_dataset(
        "sb3_jsrl/CombinationLock-v0", "expert", 20, "test/lock-v0", seed=0, progress_bar=False, env_kwargs=LOCK
    )
    guide = train_bc(dataset, net_arch=[16], n_epochs=10, seed=0)
    _, successes = evaluate_guide_success(guide, gym.make("sb3_jsrl/CombinationLock-v0", **LOCK), 3, seed=0)
    assert successes == [True, True, True]

    env = Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **LOCK))
    model = DQN("MlpPolicy", env, learning_starts=100, buffer_size=1000, policy_kwargs={"net_arch": [16]}, seed=0)
    callback = JSRLCallback(guide, eval_env=gym.make("sb3_jsrl/CombinationLock-v0", **LOCK), horizons=[GUIDE_HORIZON])
    model.learn(300, callback=callback)

    n = model.replay_buffer.pos
    observations = model.replay_buffer.observations[:n, 0]
    positions, actions = observations.argmax(axis=1), model.replay_buffer.actions[:n, 0, 0]
    combination = env.unwrapped.combination
    guide_steps = positions < GUIDE_HORIZON  # a guide never fails, so these are the alive first positions
    assert guide_steps.sum() >= 3 * (300 // LOCK["horizon"])
    np.testing.assert_array_equal(actions[guide_steps], combination[positions[guide_steps]])
    learner_steps = (positions >= GUIDE_HORIZON) & (positions < LOCK["horizon"])
    assert learner_steps.any() and (actions[learner_steps] != combination[positions[learner_steps]]).any()


def test_warm_start_and_offline_data_are_options_of_the_callback():
    dataset = expert_dataset("test/box-v0", n_episodes=5)
    guide = train_bc(dataset, net_arch=[16, 16], n_epochs=3)
    # No gradient step happens (learning_starts), so the learner still holds the guide's weights at the end.
    model = SAC("MlpPolicy", KnownExpertEnv(), learning_starts=10_000, buffer_size=500, policy_kwargs={"net_arch": [16, 16]})
    callback = JSRLCallback(
        guide, eval_env=KnownExpertEnv(), horizons=[4], warm_start=True, offline_dataset="test/box-v0", offline_fraction=0.5
    )
    model.learn(100, callback=callback)
    assert isinstance(model.replay_buffer, OfflineMixedReplayBuffer) and model.replay_buffer.offline_fraction == 0.5
    assert model.replay_buffer.offline_buffer.size() == dataset.total_steps
    observations = model.replay_buffer.observations[:100, 0]
    np.testing.assert_allclose(model.predict(observations, deterministic=True)[0], guide.predict(observations)[0], atol=1e-5)
    # Guide steps (the first 4 of every 10-step episode) hold the guide's action, scaled to [-1, 1] as SAC stores it.
    guide_steps = np.arange(100) % 10 < 4
    stored = model.replay_buffer.actions[:100, 0]
    np.testing.assert_allclose(stored[guide_steps], guide.predict(observations[guide_steps])[0] / 2.0, atol=1e-6)
    # The learner's steps are SAC's random warm-up actions, not the guide's.
    assert not np.allclose(stored[~guide_steps], guide.predict(observations[~guide_steps])[0] / 2.0, atol=0.1)
