"""
PPO with JSRL: the same one line as for off-policy learners, through the hidden roll-in (docs/on_policy.md).

On a 6-step combination lock with 4 actions (4 ** 6 = 4096 combinations: a random episode opens it once in 4096)
a 10%-noisy guide rolls in for the first h steps of every episode *inside* the sub-envs: PPO's rollout buffer holds
only its own steps, with its own log-probabilities, and each episode starts for it where the guide stopped. Plain
PPO with the same settings and as many environment steps is trained beside it, as the baseline: its entropy bonus
explores enough to open this short lock in some seeds, so the comparison, not the lock's size, says what JSRL adds.
``num_timesteps`` counts PPO's steps; the guide's are logged as ``jsrl/guide_steps`` and both as ``jsrl/env_steps``.
The callback prints its plan, one line per evaluation and the stages passed; the script prints the step accounting,
the learner's success alone beside plain PPO's, and draws the curriculum into ``--out`` (needs matplotlib, the
``bench`` extra).
Run: ``python examples/ppo_lock.py [--steps 12000] [--seed 0] [--out DIR]``, or ``--smoke`` for a run of seconds.
"""

import argparse
from pathlib import Path

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import CombinationLockGuide, JSRLCallback
from sb3_jsrl.cli import plot_curriculum

LOCK = {"horizon": 6, "n_actions": 4}
# The settings of tests/test_on_policy.py and benchmarks/on_policy.py, chosen there from a fixed-horizon probe.
PPO_KWARGS = {"n_steps": 64, "batch_size": 64, "n_epochs": 10, "learning_rate": 3e-3, "ent_coef": 0.01}
CACHE = Path(__file__).resolve().parent / ".cache"  # git-ignored


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=12_000, help="PPO's (learner) steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(CACHE / "ppo_lock"), help="folder for the PNG")
    parser.add_argument("--smoke", action="store_true", help="a tiny budget, to check the script runs (seconds)")
    args = parser.parse_args()
    steps, eval_freq = (512, 128) if args.smoke else (args.steps, 500)

    env = make_vec_env("sb3_jsrl/CombinationLock-v0", n_envs=4, seed=args.seed, env_kwargs=LOCK)
    eval_env = Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **LOCK))
    guide = CombinationLockGuide.from_env(eval_env, epsilon=0.1, seed=args.seed)
    model = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [16]}, seed=args.seed, **PPO_KWARGS)
    callback = JSRLCallback(guide, eval_env=eval_env, n_stages=3, eval_freq=eval_freq, n_guide_episodes=20)
    model.learn(steps, callback=callback)  # roll_in="hidden" is the on-policy default

    guide_steps = model.jsrl_state["guide_steps"]  # type: ignore[attr-defined]
    print(
        f"PPO took {model.num_timesteps} steps (num_timesteps, what its buffer held), the guide {guide_steps} "
        f"(jsrl/guide_steps): {model.num_timesteps + guide_steps} environment steps (jsrl/env_steps)"
    )
    success, _ = evaluate_policy(model, eval_env, n_eval_episodes=20)
    print(f"PPO + JSRL alone: opens the lock in {success:.0%} of 20 episodes")
    # The baseline: the same PPO, as many environment steps as PPO and the guide took together.
    plain = PPO(
        "MlpPolicy",
        make_vec_env("sb3_jsrl/CombinationLock-v0", n_envs=4, seed=args.seed, env_kwargs=LOCK),
        policy_kwargs={"net_arch": [16]},
        seed=args.seed,
        **PPO_KWARGS,
    )
    plain.learn(model.num_timesteps + guide_steps)
    plain_success, _ = evaluate_policy(plain, eval_env, n_eval_episodes=20)
    print(f"plain PPO ({plain.num_timesteps} steps, the same settings): opens the lock in {plain_success:.0%} of 20 episodes")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot_curriculum(model.jsrl_state, str(out / "curriculum.png"), title="PPO + JSRL, 6-step lock")
    print(f"Curriculum plot: {out / 'curriculum.png'}")


if __name__ == "__main__":
    main()
