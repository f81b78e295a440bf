import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3 import DQN
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import CombinationLock, CombinationLockGuide, JSRLCallback, evaluate_combined_policy, evaluate_guide


def test_env_passes_the_checkers_and_is_registered():
    env = gym.make("sb3_jsrl/CombinationLock-v0", horizon=5, n_actions=3)
    assert isinstance(env.unwrapped, CombinationLock) and env.unwrapped.horizon == 5
    check_env(env.unwrapped)
    sb3_check_env(CombinationLock())


def test_only_the_full_combination_pays_and_every_episode_lasts_the_horizon():
    lock = CombinationLock(horizon=4, n_actions=3, combination_seed=1)
    lock.reset(seed=0)
    rewards = [lock.step(int(a))[1] for a in lock.combination]
    assert rewards == [0.0, 0.0, 0.0, 1.0]
    lock.reset()
    wrong = (int(lock.combination[0]) + 1) % 3
    _, _, terminated, _, _ = lock.step(wrong)
    assert not terminated  # dead, but the episode goes on
    steps = [lock.step(int(a)) for a in lock.combination[1:]]
    assert [s[1] for s in steps] == [0.0, 0.0, 0.0] and steps[-1][2]
    assert steps[0][0][-1] == 1.0  # the dead state is observed


def test_combination_is_fixed_by_its_seed_and_independent_of_the_learners_seed():
    assert np.array_equal(CombinationLock(combination_seed=3).combination, CombinationLock(combination_seed=3).combination)
    assert not np.array_equal(CombinationLock(combination_seed=3).combination, CombinationLock(combination_seed=4).combination)
    # Actions sampled from a space seeded with the same number must not replay the combination.
    space = gym.spaces.Discrete(4, seed=0)
    assert not np.array_equal([space.sample() for _ in range(12)], CombinationLock(combination_seed=0).combination)


def test_guide_and_evaluations_of_the_combined_policy():
    env = Monitor(CombinationLock(horizon=6, n_actions=3))
    perfect = CombinationLockGuide.from_env(env)
    assert evaluate_guide(perfect, env, n_eval_episodes=5) == (1.0, 0.0)
    noisy = CombinationLockGuide.from_env(env, epsilon=1.0, seed=0)
    assert evaluate_guide(noisy, env, n_eval_episodes=50)[0] < 0.1
    learner = DQN("MlpPolicy", env, buffer_size=100, policy_kwargs={"net_arch": [8]}, seed=0)
    # The perfect guide for all 6 steps opens the lock whatever the learner; h = 0 is the learner alone.
    assert evaluate_combined_policy(learner, env, perfect, horizon=6, n_eval_episodes=5) == (1.0, 0.0)
    alone = evaluate_policy(learner, env, n_eval_episodes=5, return_episode_rewards=True)
    assert evaluate_combined_policy(learner, env, perfect, horizon=0, n_eval_episodes=5, return_episode_rewards=True) == alone
    with pytest.raises(TypeError, match="CombinationLock"):
        CombinationLockGuide.from_env(gym.make("CartPole-v1"))


@pytest.mark.slow
def test_dqn_with_jsrl_opens_a_lock_that_needs_a_curriculum():
    """A 10-step lock with 4 actions (~10^6 random episodes per success) and a 10%-noisy guide."""
    lock = {"horizon": 10, "n_actions": 4}
    eval_env = Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **lock))
    guide = CombinationLockGuide.from_env(eval_env, epsilon=0.1, seed=0)
    model = DQN(
        "MlpPolicy",
        make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=lock, seed=0),
        learning_starts=500,
        train_freq=4,
        target_update_interval=250,
        exploration_fraction=0.1,
        exploration_final_eps=0.05,
        learning_rate=1e-3,
        batch_size=64,
        policy_kwargs={"net_arch": [64]},
        seed=0,
    )
    callback = JSRLCallback(guide, eval_env=eval_env, n_stages=5, eval_freq=500, n_eval_episodes=10, n_guide_episodes=20)
    model.learn(12_000, callback=callback)
    assert callback.curriculum.horizons == [8, 6, 4, 2, 0]
    assert callback.curriculum.finished
    assert evaluate_policy(model, eval_env, n_eval_episodes=10) == (1.0, 0.0)
