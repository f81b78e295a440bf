"""
Whether JSRL's per-step cost grows with the number of sub-envs: DQN on CartPole with 1, 4 and 16 sub-envs, plain SB3
against JSRLCallback at h = H (an untrained DQN as guide, its numpy forward pass on every step), the runs of
``benchmarks/overhead.py`` (``build_run``). Steps per CPU second of the process; the plain and the JSRL run of one
repeat are run back to back and their ratio taken, and the median of those paired ratios is reported per sub-env
count, with the interquartile range.

Run: ``python benchmarks/overhead_sub_envs.py [--steps 3000] [--repeats 3] [--n-envs 1 4 16]``
"""

import argparse
import time

import torch as th
from overhead import build_run, paired  # beside this script
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env


def steps_per_cpu_second(n_envs: int, steps: int, horizon: int | None) -> float:
    model, callback = build_run(
        DQN, lambda seed: make_vec_env("CartPole-v1", n_envs=n_envs, seed=seed), {"learning_starts": 1000}, steps, horizon
    )
    start = time.process_time()
    model.learn(steps, callback=callback)
    return steps / (time.process_time() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=3000, help="environment steps per run, summed over sub-envs")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--n-envs", type=int, nargs="+", default=[1, 4, 16])
    args = parser.parse_args()
    th.set_num_threads(1)
    print("| sub-envs | plain steps/CPU-s | h = H ratio to plain (median [IQR]) |")
    print("| --- | --- | --- |")
    for n_envs in args.n_envs:
        plain, ratios = [], []
        for _ in range(args.repeats):
            plain.append(steps_per_cpu_second(n_envs, args.steps, None))
            ratios.append(steps_per_cpu_second(n_envs, args.steps, 10**9) / plain[-1])
        print(f"| {n_envs} | {sorted(plain)[len(plain) // 2]:.0f} | {paired(ratios)} |", flush=True)


if __name__ == "__main__":
    main()
