"""
JSRL on the combination lock (the paper's Theorem 4.1): DQN with a noisy guide against plain DQN, over a few seeds.

A LOCK["horizon"]-step lock with LOCK["n_actions"] actions pays 1 only when every action was right; a wrong one
drops the agent into a dead state for the rest of the episode. The guide knows the combination but plays a random
action 10% of the time. Each seed trains both learners with the same hyperparameters and budget, two runs at a time,
and the learner alone is then evaluated; the script says per seed which stage the curriculum reached, and why a
learner may open the lock alone before h = 0. The figures over ten seeds: benchmarks/lock_success.py,
docs/benchmarks.md.

Run: ``python examples/combination_lock.py [--seeds 4] [--steps STEPS] [--workers 2] [--smoke]``
"""

import argparse
import contextlib
import io
import os
import sys
from multiprocessing import Pool
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import CombinationLockGuide, JSRLCallback

LOCK = {"horizon": 16, "n_actions": 4}
STEPS = 8_000
GUIDE_EPSILON = 0.1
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
#: the success rate from which a learner alone counts as opening the lock
OPENED = 0.9
#: the ways a learner is trained: plain DQN, or with JSRL (the curriculum, or JSRL-Random's random horizons)
METHODS = {"DQN + JSRL": "curriculum", "plain DQN": None, "DQN + JSRL-Random": "random"}


class Progress(BaseCallback):
    """Prints the steps done every ``every`` steps, so a run without JSRL's evaluations is not a silent minute."""

    def __init__(self, every: int) -> None:
        super().__init__()
        self.every = every

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            print(f"{self.num_timesteps} steps")
        return True


class Prefixed(io.TextIOBase):
    """A stdout that starts every line with ``prefix`` and flushes it at once: runs in parallel stay readable."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.pending = ""

    def write(self, text: str) -> int:
        self.pending += text
        *lines, self.pending = self.pending.split("\n")
        for line in lines:
            sys.__stdout__.write(f"{self.prefix}{line}\n")
        sys.__stdout__.flush()
        return len(text)


def train_and_evaluate(method: str, seed: int, steps: int, lock: dict[str, int], verbose: int = 1) -> dict[str, Any]:
    """
    :param method: a key of ``METHODS``
    :param seed: seed of the learner, its env and the guide's noise
    :param steps: training steps
    :param lock: the ``CombinationLock`` kwargs
    :param verbose: 1 prints the curriculum (JSRL) or the steps done (plain DQN)
    :return: the method, seed, steps, the learner's success alone (deterministic, 20 episodes), and for JSRL the
        final stage and the stage horizons
    """
    # One thread per run: the runs share the cores, and torch's own threads would fight them.
    torch.set_num_threads(1)
    eval_env = Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **lock))
    model = DQN("MlpPolicy", make_vec_env("sb3_jsrl/CombinationLock-v0", env_kwargs=lock, seed=seed), seed=seed, **DQN_KWARGS)
    strategy = METHODS[method]
    callback: BaseCallback | None
    if strategy is None:
        callback = Progress(every=max(steps // 5, 1)) if verbose else None
    else:
        guide = CombinationLockGuide.from_env(eval_env, epsilon=GUIDE_EPSILON, seed=seed)
        callback = JSRLCallback(
            guide, eval_env=eval_env, strategy=strategy, eval_freq=500, n_guide_episodes=20, verbose=verbose
        )
    model.learn(steps, callback=callback)
    success, _ = evaluate_policy(model, eval_env, n_eval_episodes=20)
    stage, horizons = (
        (callback.curriculum.stage, callback.curriculum.horizons) if isinstance(callback, JSRLCallback) else (None, None)
    )
    result = {"method": method, "seed": seed, "steps": steps, **lock, "success": float(success)}
    return {**result, "stage": stage, "horizons": horizons}


def curriculum_line(result: dict[str, Any]) -> str:
    """
    :param result: a JSRL run's result from :func:`train_and_evaluate`
    :return: which stage its curriculum reached and, when the learner opens the lock alone before ``h = 0``, why
    """
    stage, horizons = result["stage"], result["horizons"]
    line = f"seed {result['seed']}: the curriculum reached stage {stage} of {len(horizons) - 1} (h = {horizons[stage]})"
    if horizons[stage] == 0:
        return line + ", the learner alone"
    if result["success"] >= OPENED:
        line += (
            "; the learner opens the lock alone all the same: DQN is off-policy, and its replay buffer holds the "
            "guide's steps too, from which it learns the whole combination (docs/faq.md)"
        )
    return line


def _run(method: str, seed: int, steps: int) -> dict[str, Any]:
    import sb3_jsrl  # noqa: F401  (registers the env in a spawned worker)

    with contextlib.redirect_stdout(Prefixed(f"[{method}, seed {seed}] ")):
        return train_and_evaluate(method, seed, steps, LOCK)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=4, help="seeds 0 .. N-1, each trains both learners")
    parser.add_argument("--steps", type=int, default=STEPS, help="training steps of each learner")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="runs in parallel")
    parser.add_argument("--smoke", action="store_true", help="one seed, 600 steps: checks the script runs (CI)")
    args = parser.parse_args()
    if args.smoke:
        args.seeds, args.steps = 1, 600

    print(
        f"A {LOCK['horizon']}-step lock with {LOCK['n_actions']} actions; {args.seeds} seeds x (DQN + JSRL, plain DQN), "
        f"{args.steps} steps each, {args.workers} at a time. On the lock a return is the fraction of episodes that "
        "open it (reward 1 for opening, else 0), so the guide's return below is its success rate."
    )
    jobs = [(method, seed, args.steps) for seed in range(args.seeds) for method in ("DQN + JSRL", "plain DQN")]
    with Pool(args.workers) as pool:
        results = pool.starmap(_run, jobs)

    print("The learner alone afterwards (deterministic, 20 episodes):")
    for method in ("DQN + JSRL", "plain DQN"):
        successes = [r["success"] for r in results if r["method"] == method]
        opened = sum(success >= OPENED for success in successes)
        listed = ", ".join(f"{success:.0%}" for success in successes)
        print(f"{method:>10}: opens the lock in {listed} of the episodes; {opened} of {len(successes)} seeds open it")
    print("The curriculum of DQN + JSRL (the stage it ended at; the last one, h = 0, is the learner alone):")
    for result in results:
        if result["method"] == "DQN + JSRL":
            print(f"  {curriculum_line(result)}")


if __name__ == "__main__":
    main()
