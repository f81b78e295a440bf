"""QT-Opt's cost and learning beside the learners it stands in for, two parts:

``kuka``: training steps per CPU second from 48x48 images on ``sb3_jsrl/KukaGrasp-v1``: QT-Opt ``CnnPolicy`` on the
continuous env beside DQN ``CnnPolicy`` on the discrete one and SAC ``CnnPolicy`` on the continuous one, in the same
process, in turns (``--rounds`` of QT-Opt, DQN, SAC), all with one torch thread and the same schedule (batch 128, one
gradient step per env step, as hyperparams/sac_jsrl.yml's Kuka entries), then QT-Opt and DQN with DQN's default of
one update every 4 steps. Per algorithm it reports apart the set-up
(env and model construction), the warm-up (``learning_starts`` steps of random actions: the env and the buffer) and
the steady state (the steps after it, each with an update), in CPU seconds of this process (``time.process_time``).

``pendulum``: the deterministic return on Pendulum-v1 of QT-Opt and SAC at equal env steps (``--seeds``), evaluated
every ``--eval-freq`` steps on ``--eval-episodes`` seeded episodes, with the same learning rate, batch, buffer and
warm-up, and each one's CPU seconds.

    nice python benchmarks/qtopt.py kuka --out experiments/results/qtopt
    nice python benchmarks/qtopt.py pendulum --out experiments/results/qtopt
"""

import argparse
import csv
import os
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DQN, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy

import sb3_jsrl  # noqa: F401  (registers the env ids)
from sb3_jsrl.qtopt import QTOpt

KUKA_ID = "sb3_jsrl/KukaGrasp-v1"
#: name -> (algorithm, the env's action type, train_freq). The targets compare the first three, on one schedule; the
#: last two show DQN's default schedule (an update every 4 steps), the one docs/kuka.md's DQN figures were measured on.
KUKA_LEARNERS: dict[str, tuple[type[BaseAlgorithm], str, int]] = {
    "QT-Opt": (QTOpt, "continuous", 1),
    "DQN": (DQN, "discrete", 1),
    "SAC": (SAC, "continuous", 1),
    "QT-Opt, train_freq 4": (QTOpt, "continuous", 4),
    "DQN, train_freq 4": (DQN, "discrete", 4),
}


def kuka_run(name: str, warmup: int, steps: int, seed: int) -> dict[str, Any]:
    """Set-up, warm-up and steady-state CPU seconds of one learner on KukaGrasp-v1."""
    algorithm, action_type, train_freq = KUKA_LEARNERS[name]
    cpu = time.process_time()
    env = gym.make(KUKA_ID, action_type=action_type)
    model = algorithm(
        "CnnPolicy",
        env,
        buffer_size=warmup + steps,
        learning_starts=warmup,
        batch_size=128,
        train_freq=train_freq,
        gradient_steps=1,
        seed=seed,  # type: ignore[call-arg]
    )
    setup = time.process_time() - cpu
    cpu = time.process_time()
    model.learn(warmup)
    warmup_cpu = time.process_time() - cpu
    cpu = time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    steady_cpu = time.process_time() - cpu
    env.close()
    return {
        "algorithm": name,
        "env": f"{KUKA_ID} ({action_type})",
        "train_freq": train_freq,
        "seed": seed,
        "setup_cpu_s": round(setup, 2),
        "warmup_steps": warmup,
        "warmup_steps_per_cpu_s": round(warmup / warmup_cpu, 2),
        "steady_steps": steps,
        "steady_steps_per_cpu_s": round(steps / steady_cpu, 2),
        "steady_cpu_ms_per_step": round(1000.0 * steady_cpu / steps, 1),
    }


def kuka(args: argparse.Namespace) -> None:
    # One-time costs (pybullet's start, the objects' coarse meshes) are paid here, not by the first learner measured.
    # So are the first construction of each learner's networks (torch's lazy initialisation).
    for algorithm, action_type, _ in KUKA_LEARNERS.values():
        primer = gym.make(KUKA_ID, action_type=action_type)
        primer.reset(seed=0)
        algorithm("CnnPolicy", primer, buffer_size=1)  # type: ignore[call-arg]
        primer.close()
    rows = [kuka_run(name, args.warmup, args.steps, seed) for seed in range(args.rounds) for name in KUKA_LEARNERS]
    write_csv(args.out / "kuka_speed.csv", rows)
    mean = {
        name: float(np.mean([row["steady_cpu_ms_per_step"] for row in rows if row["algorithm"] == name]))
        for name in KUKA_LEARNERS
    }
    setup = {name: float(np.mean([row["setup_cpu_s"] for row in rows if row["algorithm"] == name])) for name in KUKA_LEARNERS}
    env_speed = {
        name: float(np.mean([row["warmup_steps_per_cpu_s"] for row in rows if row["algorithm"] == name]))
        for name in KUKA_LEARNERS
    }
    lines = [
        f"# QT-Opt, DQN and SAC CnnPolicy on {KUKA_ID}: CPU cost per step",
        "",
        f"`nice python benchmarks/qtopt.py kuka --rounds {args.rounds} --warmup {args.warmup} --steps {args.steps}`: "
        f"{args.rounds} rounds in turns, one torch thread, batch 128, one update per `train_freq` steps; kuka_speed.csv "
        "has every run.",
        "",
        "| learner | set-up (CPU s) | warm-up steps per CPU s (env + buffer) | steady state: CPU ms per step "
        "| steps per CPU s |",
        "|---|---|---|---|---|",
    ]
    for name in KUKA_LEARNERS:
        lines.append(f"| {name} | {setup[name]:.2f} | {env_speed[name]:.1f} | {mean[name]:.1f} | {1000.0 / mean[name]:.1f} |")
    lines += [
        "",
        f"QT-Opt / DQN cost per step: **{mean['QT-Opt'] / mean['DQN']:.2f}x** (target: at most 1.5x).",
        f"QT-Opt / SAC steps per second: **{mean['SAC'] / mean['QT-Opt']:.2f}x** (target: at least 5x).",
    ]
    (args.out / "kuka_speed.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


PENDULUM_SETTINGS = {"learning_rate": 1e-3, "batch_size": 128, "buffer_size": 50_000, "learning_starts": 1000}


def pendulum_run(name: str, seed: int, steps: int, eval_freq: int, eval_episodes: int) -> list[dict[str, Any]]:
    env = gym.make("Pendulum-v1")
    if name == "QT-Opt":
        model: BaseAlgorithm = QTOpt("MlpPolicy", env, seed=seed, policy_kwargs={"net_arch": [64, 64]}, **PENDULUM_SETTINGS)
    else:
        model = SAC("MlpPolicy", env, seed=seed, policy_kwargs={"net_arch": [64, 64]}, **PENDULUM_SETTINGS)
    rows = []
    cpu = 0.0
    for _ in range(steps // eval_freq):
        start = time.process_time()
        model.learn(eval_freq, reset_num_timesteps=False)
        cpu += time.process_time() - start
        eval_env = gym.make("Pendulum-v1")
        eval_env.reset(seed=1000 + seed)
        returns, _ = evaluate_policy(model, eval_env, n_eval_episodes=eval_episodes, return_episode_rewards=True)
        rows.append(
            {
                "algorithm": name,
                "seed": seed,
                "steps": model.num_timesteps,
                "mean_return": round(float(np.mean(returns)), 1),
                "train_cpu_s": round(cpu, 1),
            }
        )
        print(rows[-1], flush=True)
    return rows


def pendulum(args: argparse.Namespace) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ("QT-Opt", "SAC")
    rows = [
        row
        for seed in range(args.seeds)
        for name in names
        for row in pendulum_run(name, seed, args.steps, args.eval_freq, args.eval_episodes)
    ]
    write_csv(args.out / "pendulum.csv", rows)
    figure, axis = plt.subplots(figsize=(5, 3.2))
    lines = [
        "# QT-Opt and SAC on Pendulum-v1 at equal env steps",
        "",
        f"`nice python benchmarks/qtopt.py pendulum --seeds {args.seeds} --steps {args.steps} --eval-freq {args.eval_freq} "
        f"--eval-episodes {args.eval_episodes}`: both with lr 1e-3, batch 128, two hidden layers of 64, "
        "1000 warm-up steps; deterministic returns, mean (min, max) over seeds.",
        "",
        "| steps | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    table: dict[int, list[str]] = {}
    for name in names:
        runs = [row for row in rows if row["algorithm"] == name]
        steps = sorted({row["steps"] for row in runs})
        returns = np.array([[row["mean_return"] for row in runs if row["steps"] == step] for step in steps])
        axis.plot(steps, returns.mean(axis=1), label=name)
        axis.fill_between(steps, returns.min(axis=1), returns.max(axis=1), alpha=0.2)
        for step, values in zip(steps, returns, strict=True):
            table.setdefault(step, []).append(f"{values.mean():.0f} ({values.min():.0f}, {values.max():.0f})")
    lines += [f"| {step} | " + " | ".join(cells) + " |" for step, cells in sorted(table.items())]
    cpu = {
        name: np.mean([row["train_cpu_s"] for row in rows if row["algorithm"] == name and row["steps"] == args.steps])
        for name in names
    }
    lines += ["", "Training CPU seconds per run (mean): " + ", ".join(f"{name} {cpu[name]:.0f}" for name in names) + "."]
    axis.set_xlabel("env steps")
    axis.set_ylabel("deterministic return")
    axis.set_title(f"Pendulum-v1, {args.seeds} seeds (mean, min-max)")
    axis.legend()
    figure.tight_layout()
    figure.savefig(args.out / "pendulum.png", dpi=100)
    (args.out / "pendulum.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    temporary = path.with_suffix(".csv.tmp")
    with open(temporary, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    os.replace(temporary, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("part", choices=["kuka", "pendulum"])
    parser.add_argument("--out", type=Path, default=Path("experiments/results/qtopt"))
    parser.add_argument("--rounds", type=int, default=2, help="kuka: rounds of the three learners in turn")
    parser.add_argument("--warmup", type=int, default=200, help="kuka: random-action steps before training")
    parser.add_argument(
        "--steps", type=int, default=None, help="steps after the warm-up (kuka, default 300) / in all (pendulum, default 6000)"
    )
    parser.add_argument("--seeds", type=int, default=3, help="pendulum: seeds")
    parser.add_argument("--eval-freq", type=int, default=1000, help="pendulum: env steps between evaluations")
    parser.add_argument("--eval-episodes", type=int, default=5, help="pendulum: episodes per evaluation")
    args = parser.parse_args()
    if args.steps is None:
        args.steps = 300 if args.part == "kuka" else 6000
    th.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    kuka(args) if args.part == "kuka" else pendulum(args)


if __name__ == "__main__":
    main()
