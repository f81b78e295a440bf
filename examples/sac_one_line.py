"""
The one added line: an existing SAC script on MountainCarContinuous-v0, and JSRL with the package's scripted
energy-pumping guide (``"mountain_car"``, sb3_jsrl.guides.MountainCarEnergyGuide).

The callback prints its plan (H1 measured from the guide, the stage horizons, the rule), one line per evaluation
and the stages passed; the script then prints how many steps the guide took and how the learner does alone.
Run: ``python examples/sac_one_line.py [--steps 30000] [--seed 0]``, or ``--smoke`` for a run of seconds.
"""

import argparse

import gymnasium as gym
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import JSRLCallback

# The RL Zoo's tuned SAC settings for this task (hyperparams/sac_jsrl.yml), with a smaller network.
SAC_KWARGS = {
    "learning_rate": 3e-4,
    "buffer_size": 50_000,
    "batch_size": 512,
    "ent_coef": 0.1,
    "train_freq": 32,
    "gradient_steps": 32,
    "gamma": 0.9999,
    "tau": 0.01,
    "use_sde": True,
    "policy_kwargs": {"log_std_init": -3.67, "net_arch": [64, 64], "use_expln": True},
}


class GuideSteps(BaseCallback):
    """Counts the environment steps the guide took (the wrapper reports them in ``infos[i]["guide_acted"]``)."""

    count = 0

    def _on_step(self) -> bool:
        self.count += sum(bool(info.get("guide_acted")) for info in self.locals["infos"])
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=30_000, help="training steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, to check the script runs (seconds)")
    args = parser.parse_args()
    steps, eval_freq, n_eval_episodes, n_guide_episodes = (600, 200, 1, 2) if args.smoke else (args.steps, 1000, 5, 10)
    kwargs = {**SAC_KWARGS, "learning_starts": 400} if args.smoke else SAC_KWARGS

    eval_env = Monitor(gym.make("MountainCarContinuous-v0"))
    model = SAC("MlpPolicy", "MountainCarContinuous-v0", seed=args.seed, **kwargs)
    jsrl = JSRLCallback(
        guide="mountain_car",
        eval_env=eval_env,
        n_stages=5,
        eval_freq=eval_freq,
        n_eval_episodes=n_eval_episodes,
        n_guide_episodes=n_guide_episodes,
    )
    guide_steps = GuideSteps()
    model.learn(steps, callback=[jsrl, guide_steps])  # the one added line: callback=JSRLCallback(...)

    print(f"The guide took {guide_steps.count} of {model.num_timesteps} training steps")
    returns, lengths = evaluate_policy(model, eval_env, n_eval_episodes=n_eval_episodes, return_episode_rewards=True)
    assert isinstance(returns, list) and isinstance(lengths, list)
    # An episode shorter than the 999-step time limit ended at the goal.
    reached = sum(length < 999 for length in lengths)
    mean_return = sum(returns) / len(returns)
    print(f"SAC + JSRL alone: mean return {mean_return:.1f}, goal reached in {reached} of {len(lengths)} episodes")


if __name__ == "__main__":
    main()
