"""
Kuka vision grasping with the privileged scripted expert as guide: DQN with a CnnPolicy on the 48x48 RGB images
and discrete actions of ``sb3_jsrl/KukaGrasp-v2`` (the newest version); the guide (``"kuka_expert"``) is each env's own
``expert_action()``, which reads the simulator's state, so it needs no data and no training.

The callback prints its plan, one line per evaluation and the stages passed; the script prints the learner's grasp
success alone and after a few expert steps. Needs the ``kuka`` extra (pybullet).
Run: ``python examples/kuka_grasp.py [--steps 20000] [--seed 0]``, or ``--smoke`` for a run of seconds.
"""

import argparse

import gymnasium as gym
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

import sb3_jsrl  # noqa: F401  (registers the sb3_jsrl/ env ids)
from sb3_jsrl import JSRLCallback, evaluate_combined_policy

ENV_ID = "sb3_jsrl/KukaGrasp-v2"
ENV_KWARGS = {"action_type": "discrete"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20_000, help="training steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, to check the script runs (seconds)")
    args = parser.parse_args()
    steps, buffer_size, learning_starts = (100, 500, 50) if args.smoke else (args.steps, 20_000, 200)
    eval_freq, n_eval_episodes, n_guide_episodes = (40, 1, 2) if args.smoke else (1000, 10, 20)

    env = make_vec_env(ENV_ID, env_kwargs=ENV_KWARGS, seed=args.seed)
    eval_env = Monitor(gym.make(ENV_ID, **ENV_KWARGS))
    model = DQN(
        "CnnPolicy",
        env,
        buffer_size=buffer_size,
        learning_starts=learning_starts,
        batch_size=64,
        exploration_fraction=0.2,
        target_update_interval=500,
        seed=args.seed,
    )
    callback = JSRLCallback(
        guide="kuka_expert",
        eval_env=eval_env,
        n_stages=5,
        eval_freq=eval_freq,
        n_eval_episodes=n_eval_episodes,
        n_guide_episodes=n_guide_episodes,
    )
    model.learn(steps, callback=callback)

    # The reward is 1 for a grasp that lifts an object, so the mean return is the success rate.
    alone, _ = evaluate_policy(model, eval_env, n_eval_episodes=n_eval_episodes)
    print(f"DQN + JSRL alone: grasp success {alone:.0%} of {n_eval_episodes} episodes")
    helped, _ = evaluate_combined_policy(model, eval_env, "kuka_expert", horizon=4, n_eval_episodes=n_eval_episodes)
    print(f"DQN + JSRL after 4 expert steps: grasp success {helped:.0%} of {n_eval_episodes} episodes")


if __name__ == "__main__":
    main()
