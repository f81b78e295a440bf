"""
Speed and expert success of the Kuka grasping envs, version against version, on one core.

For each task and action space, every version in ``--versions`` plays the same ``--episodes`` seeded episodes
(seeds ``0 .. episodes-1``), episode by episode in turn, so that the versions share whatever load the machine has.
``env`` speed counts every ``reset()`` and ``step()`` (grasps included); ``+expert`` adds the scripted expert's own
planning, the speed at which the expert collects demonstrations or guides JSRL. Both are per CPU second of this
process (``time.process_time``, the figure least affected by other jobs); ``wall`` is env steps per wall second.
``--dqn-steps`` then trains SB3's DQN ``CnnPolicy`` on the discrete KukaGrasp of each version (one torch thread),
the learner's speed beside the env's.

Run: ``python benchmarks/kuka_speed.py [--episodes 100] [--versions 0 1] [--policies expert random] [--dqn-steps 2000]``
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
from sb3_jsrl.envs.kuka import VERSIONS, object_urdfs
from sb3_jsrl.envs.kuka.meshes import coarse_object_urdf

CASES = [
    ("KukaGrasp", "continuous"),
    ("KukaInstanceGrasp", "continuous"),
    ("KukaGrasp", "discrete"),
    ("KukaInstanceGrasp", "discrete"),
]


class Counter:
    """One env of one version and the time, steps and successes it has taken so far."""

    def __init__(self, task: str, action_type: str, version: int, policy: str) -> None:
        self.env = gymnasium.make(f"sb3_jsrl/{task}-v{version}", action_type=action_type)
        self.env.action_space.seed(0)
        self.act: Callable[[], Any] = self.env.unwrapped.expert_action if policy == "expert" else self.env.action_space.sample
        self.env_cpu = self.env_wall = self.policy_cpu = 0.0
        self.steps = self.successes = self.episodes = 0

    def episode(self, seed: int) -> None:
        """Play the episode of ``seed``, timing the env and the policy apart."""
        cpu, wall = time.process_time(), time.perf_counter()
        self.env.reset(seed=seed)
        self.env_cpu += time.process_time() - cpu
        self.env_wall += time.perf_counter() - wall
        done = False
        reward = 0.0
        while not done:
            cpu = time.process_time()
            action = self.act()
            self.policy_cpu += time.process_time() - cpu
            cpu, wall = time.process_time(), time.perf_counter()
            _, reward, terminated, truncated, _ = self.env.step(action)
            self.env_cpu += time.process_time() - cpu
            self.env_wall += time.perf_counter() - wall
            self.steps += 1
            done = terminated or truncated
        self.successes += int(reward == 1.0)
        self.episodes += 1

    def result(self) -> dict[str, Any]:
        """:return: success rate, mean length and speeds so far"""
        self.env.close()
        return {
            "success_rate": self.successes / self.episodes,
            "mean_length": self.steps / self.episodes,
            "env_steps_per_cpu_second": self.steps / self.env_cpu,
            "with_policy_steps_per_cpu_second": self.steps / (self.env_cpu + self.policy_cpu),
            "env_steps_per_wall_second": self.steps / self.env_wall,
            "policy_ms_per_step": 1000.0 * self.policy_cpu / self.steps,
        }


def compare(task: str, action_type: str, policy: str, versions: list[int], episodes: int) -> list[dict[str, Any]]:
    """:return: one result per version, all over the same seeds, played in turn"""
    counters = [Counter(task, action_type, version, policy) for version in versions]
    for seed in range(episodes):
        for counter in counters:
            counter.episode(seed)
    return [
        {
            "env_id": f"sb3_jsrl/{task}-v{version}",
            "action_type": action_type,
            "policy": policy,
            "version": version,
            **counter.result(),
        }
        for version, counter in zip(versions, counters, strict=True)
    ]


def dqn_speed(version: int, steps: int) -> float:
    """:return: DQN ``CnnPolicy`` training steps per CPU second on the discrete KukaGrasp of ``version``"""
    import torch
    from stable_baselines3 import DQN

    torch.set_num_threads(1)
    env = gymnasium.make(f"sb3_jsrl/KukaGrasp-v{version}", action_type="discrete")
    # SB3's Atari-like defaults scaled to a short run: updates every 4 steps from step 500 on, batch 32.
    model = DQN("CnnPolicy", env, buffer_size=10_000, learning_starts=min(500, steps // 2), train_freq=4, seed=0)
    cpu = time.process_time()
    model.learn(steps)
    elapsed = time.process_time() - cpu
    env.close()
    return steps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=100, help="seeded episodes per task, action space and policy")
    parser.add_argument("--versions", type=int, nargs="+", default=sorted(VERSIONS), help="env versions to compare")
    parser.add_argument("--policies", nargs="+", default=["expert"], choices=["expert", "random"], help="who acts")
    parser.add_argument("--dqn-steps", type=int, default=2000, help="DQN CnnPolicy training steps per version (0: skip)")
    parser.add_argument("--core", type=int, default=0, help="CPU core to pin this process to (-1: do not pin)")
    parser.add_argument("--out-dir", default=os.path.join(os.path.dirname(__file__), ".cache"), help="where to write the JSON")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    if args.dqn_steps < 0:
        parser.error(f"--dqn-steps must be at least 0, got {args.dqn_steps}")
    unknown = sorted(set(args.versions) - set(VERSIONS))
    if unknown:
        parser.error(f"--versions must be among {sorted(VERSIONS)}, got {unknown}")
    if args.core >= 0:
        os.sched_setaffinity(0, {args.core})
    if any(VERSIONS[version].coarse_objects for version in args.versions):
        # Coarse object meshes are made once per process, at an object's first use: a cost of the first few hundred
        # resets, not of a long run. Made here for all objects, so that the figures below are those of a long run.
        cpu = time.process_time()
        for urdf in object_urdfs("train"):
            coarse_object_urdf(urdf)
        print(f"coarse meshes of the 900 train objects made in {time.process_time() - cpu:.1f} CPU s (once per process)")

    results = [
        result
        for task, action_type in CASES
        for policy in args.policies
        for result in compare(task, action_type, policy, args.versions, args.episodes)
    ]
    header = (
        f"{'env':30} {'actions':10} {'policy':7} {'success':>8} {'length':>7} "
        f"{'env/s cpu':>10} {'+expert/s':>10} {'env/s wall':>11}"
    )
    print(header)
    print("-" * len(header))
    for result in results:
        print(
            f"{result['env_id'].split('/')[1]:30} {result['action_type']:10} {result['policy']:7} "
            f"{result['success_rate']:8.2f} {result['mean_length']:7.2f} {result['env_steps_per_cpu_second']:10.1f} "
            f"{result['with_policy_steps_per_cpu_second']:10.1f} {result['env_steps_per_wall_second']:11.1f}"
        )
    base = args.versions[0]
    for version in args.versions[1:]:
        olds, news = results[:: len(args.versions)], results[args.versions.index(version) :: len(args.versions)]
        ratios = [
            new["env_steps_per_cpu_second"] / old["env_steps_per_cpu_second"] for old, new in zip(olds, news, strict=True)
        ]
        print(f"v{version} / v{base} env steps per CPU second: " + ", ".join(f"{ratio:.2f}" for ratio in ratios))
    expert_ms = np.mean([result["policy_ms_per_step"] for result in results if result["policy"] == "expert"] or [0.0])
    print(f"expert planning: {expert_ms:.2f} ms per step (CPU); {args.episodes} seeded episodes per row")
    dqn = {version: dqn_speed(version, args.dqn_steps) for version in args.versions} if args.dqn_steps else {}
    for version, speed in dqn.items():
        print(
            f"DQN CnnPolicy learning, discrete KukaGrasp-v{version}: {speed:.1f} steps per CPU second ({args.dqn_steps} steps)"
        )
    os.makedirs(args.out_dir, exist_ok=True)
    path = os.path.join(args.out_dir, "kuka_speed.json")
    with open(path, "w") as file:
        summary = {"episodes": args.episodes, "core": args.core, "results": results, "dqn_steps_per_cpu_second": dqn}
        json.dump(summary, file, indent=2)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
