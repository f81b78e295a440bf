"""
A guide from data, then JSRL: generate a small noisy-expert PointMaze dataset locally (Minari, nothing downloaded),
train a behavioural-cloning guide on it, and train SAC with that guide rolling in.

The callback prints its plan, one line per evaluation and the stages passed; the script prints the guide's and the
learner's success. Datasets go to ``--data-dir`` (default: a new temporary folder).
Run: ``python examples/bc_pointmaze.py [--steps 30000] [--seed 0]``, or ``--smoke`` for a run of seconds.
"""

import argparse
import os
import tempfile

from stable_baselines3 import SAC
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import JSRLCallback, evaluate_guide
from sb3_jsrl.bc import train_bc
from sb3_jsrl.data import generate_pointmaze_dataset, make_pointmaze_env

DATASET_ID = "jsrl/pointmaze-umaze/noisy-v0"


def success_rate(returns: list[float]) -> float:
    """PointMaze's sparse reward is 1 at the goal, where the episode ends: a positive return is a success."""
    return sum(episode_return > 0 for episode_return in returns) / len(returns)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=30_000, help="SAC training steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data-dir", default=None, help="MINARI_DATASETS_PATH for the generated dataset")
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, to check the script runs (seconds)")
    args = parser.parse_args()
    os.environ["MINARI_DATASETS_PATH"] = args.data_dir or tempfile.mkdtemp(prefix="sb3_jsrl_pointmaze_")
    if args.smoke:
        n_transitions, n_epochs, steps, net_arch, learning_starts = 500, 2, 600, [16], 400
        eval_freq, n_eval_episodes, n_guide_episodes = 200, 1, 2
    else:
        n_transitions, n_epochs, steps, net_arch, learning_starts = 10_000, 50, args.steps, [256, 256], 1000
        eval_freq, n_eval_episodes, n_guide_episodes = 2000, 10, 20

    # The recipe of docs/zoo.md: 10k transitions of the expert with action noise 0.3, BC for 50 epochs.
    generate_pointmaze_dataset(DATASET_ID, "umaze", n_transitions=n_transitions, noise=0.3, seed=args.seed, progress_bar=False)
    print(f"Dataset {DATASET_ID}: {n_transitions} transitions under {os.environ['MINARI_DATASETS_PATH']}")
    guide = train_bc(DATASET_ID, seed=args.seed, n_epochs=n_epochs)

    eval_env = Monitor(make_pointmaze_env("umaze"))
    guide_returns, _ = evaluate_guide(guide, eval_env, n_eval_episodes=n_eval_episodes, return_episode_rewards=True)
    assert isinstance(guide_returns, list)
    print(f"BC guide alone: success {success_rate(guide_returns):.0%} of {n_eval_episodes} episodes")

    model = SAC(
        "MultiInputPolicy",
        make_pointmaze_env("umaze"),
        learning_starts=learning_starts,
        ent_coef="auto_0.01",  # start low on tasks that end at success (docs/algorithm.md)
        policy_kwargs={"net_arch": net_arch},
        seed=args.seed,
    )
    callback = JSRLCallback(
        guide=guide,
        eval_env=eval_env,
        n_stages=5,
        eval_freq=eval_freq,
        n_eval_episodes=n_eval_episodes,
        n_guide_episodes=n_guide_episodes,
    )
    model.learn(steps, callback=callback)

    returns, _ = evaluate_policy(model, eval_env, n_eval_episodes=n_eval_episodes, return_episode_rewards=True)
    assert isinstance(returns, list)
    print(f"SAC + JSRL alone: success {success_rate(returns):.0%} of {n_eval_episodes} episodes")


if __name__ == "__main__":
    main()
