"""
JSRL on the combination lock (the paper's Theorem 4.1): DQN with a noisy guide against plain DQN.

A 12-step lock with 4 actions pays 1 only when all 12 actions were right: epsilon-greedy exploration sees that
reward about once in 4**12 = 16.7 million episodes. The guide knows the combination but errs 10% of the time.
Run: ``python examples/combination_lock.py [--steps 20000] [--seed 0]``
"""

import argparse

import gymnasium as gym
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import CombinationLockGuide, JSRLCallback, evaluate_guide

LOCK = {"horizon": 12, "n_actions": 4}
DQN_KWARGS = {
    "learning_starts": 500,
    "train_freq": 4,
    "target_update_interval": 250,
    "exploration_fraction": 0.1,
    "exploration_final_eps": 0.05,
    "learning_rate": 1e-3,
    "batch_size": 64,
    "policy_kwargs": {"net_arch": [64]},
}


def make_model(seed: int) -> DQN:
    env = make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=LOCK, seed=seed)
    return DQN("MlpPolicy", env, seed=seed, **DQN_KWARGS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=30_000, help="training steps for each of the two learners")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    eval_env = Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **LOCK))
    guide = CombinationLockGuide.from_env(eval_env, epsilon=0.1, seed=args.seed)
    guide_success, _ = evaluate_guide(guide, eval_env, n_eval_episodes=100)

    print(f"JSRL: DQN with the noisy guide (the guide alone succeeds {guide_success:.0%} of the time)")
    jsrl_model = make_model(args.seed)
    callback = JSRLCallback(guide=guide, eval_env=eval_env, eval_freq=500, n_eval_episodes=10, verbose=1)
    jsrl_model.learn(args.steps, callback=callback)

    print("Plain DQN, same hyperparameters and budget")
    plain_model = make_model(args.seed)
    plain_model.learn(args.steps)

    for name, model in (("DQN + JSRL", jsrl_model), ("plain DQN", plain_model)):
        success, _ = evaluate_policy(model, eval_env, n_eval_episodes=20)
        print(f"{name:>10}: the learner alone opens the lock in {success:.0%} of 20 episodes")


if __name__ == "__main__":
    main()
