"""
Speed and expert success of the Kuka grasping envs at their default settings, on one core.

For each task and action space, the privileged scripted expert plays ``--episodes`` seeded episodes (seeds
``0 .. episodes-1``); a uniformly random policy plays as many. Speed counts every ``reset()`` and ``step()`` (grasps
included) and is reported per CPU second of this process (``time.process_time``, immune to other jobs on the
machine) and per wall-clock second. The expert's own planning time is timed apart and not counted as env time.

Run: ``python benchmarks/kuka_speed.py [--episodes 100] [--core 0] [--out-dir benchmarks/.cache]``
"""

import argparse
import json
import os
import time
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

import sb3_jsrl  # noqa: F401  (registers the env ids)

CASES = [
    ("sb3_jsrl/KukaGrasp-v0", "continuous"),
    ("sb3_jsrl/KukaInstanceGrasp-v0", "continuous"),
    ("sb3_jsrl/KukaGrasp-v0", "discrete"),
    ("sb3_jsrl/KukaInstanceGrasp-v0", "discrete"),
]


def run(env_id: str, action_type: str, policy: str, episodes: int) -> dict[str, Any]:
    """Play ``episodes`` seeded episodes; :return: success rate, mean length, env steps per CPU and wall second."""
    env = gymnasium.make(env_id, action_type=action_type)
    env.action_space.seed(0)
    act: Callable[[], Any] = env.unwrapped.expert_action if policy == "expert" else env.action_space.sample
    env_cpu = env_wall = policy_cpu = 0.0
    steps = successes = 0
    for seed in range(episodes):
        cpu, wall = time.process_time(), time.perf_counter()
        env.reset(seed=seed)
        env_cpu += time.process_time() - cpu
        env_wall += time.perf_counter() - wall
        done = False
        while not done:
            cpu = time.process_time()
            action = act()
            policy_cpu += time.process_time() - cpu
            cpu, wall = time.process_time(), time.perf_counter()
            _, reward, terminated, truncated, _ = env.step(action)
            env_cpu += time.process_time() - cpu
            env_wall += time.perf_counter() - wall
            steps += 1
            done = terminated or truncated
        successes += int(reward == 1.0)
    env.close()
    return {
        "env_id": env_id,
        "action_type": action_type,
        "policy": policy,
        "episodes": episodes,
        "success_rate": successes / episodes,
        "mean_length": steps / episodes,
        "steps_per_cpu_second": steps / env_cpu,
        "steps_per_wall_second": steps / env_wall,
        "policy_ms_per_step": 1000.0 * policy_cpu / steps,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=100, help="seeded episodes per task, action space and policy")
    parser.add_argument("--core", type=int, default=0, help="CPU core to pin this process to (-1: do not pin)")
    parser.add_argument("--out-dir", default=os.path.join(os.path.dirname(__file__), ".cache"), help="where to write the JSON")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    if args.core >= 0:
        os.sched_setaffinity(0, {args.core})

    results = [
        run(env_id, action_type, policy, args.episodes) for env_id, action_type in CASES for policy in ("expert", "random")
    ]
    header = f"{'env':32} {'actions':10} {'policy':7} {'success':>8} {'length':>7} {'steps/s cpu':>12} {'steps/s wall':>13}"
    print(header)
    print("-" * len(header))
    for result in results:
        print(
            f"{result['env_id']:32} {result['action_type']:10} {result['policy']:7} {result['success_rate']:8.2f} "
            f"{result['mean_length']:7.2f} {result['steps_per_cpu_second']:12.1f} {result['steps_per_wall_second']:13.1f}"
        )
    expert_ms = np.mean([result["policy_ms_per_step"] for result in results if result["policy"] == "expert"])
    print(f"\nexpert planning, not counted above: {expert_ms:.2f} ms per step (CPU); {args.episodes} seeded episodes per row")
    os.makedirs(args.out_dir, exist_ok=True)
    path = os.path.join(args.out_dir, "kuka_speed.json")
    with open(path, "w") as file:
        json.dump({"episodes": args.episodes, "core": args.core, "results": results}, file, indent=2)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
