"""
On-policy JSRL on the combination lock: PPO and A2C alone, with JSRL and with JSRL-Random (hidden roll-in), over
seeds; the learner alone (deterministic) is evaluated against the **total** environment steps, guide steps included.
A second part measures the roll-in's cost in environment steps per second beside plain PPO.

Run: ``nice python benchmarks/on_policy.py [--horizons 8 12] [--seeds 5] [--env-steps 60000] [--workers 2]``
and ``python benchmarks/on_policy.py --overhead [--repeats 3]``.
Writes markdown tables to stdout and the per-run curves to ``benchmarks/.cache/on_policy.jsonl``.
"""

import argparse
import json
import statistics
import time
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import A2C, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_jsrl import CombinationLockGuide, JSRLCallback, find_jsrl_wrapper

N_ACTIONS = 4
N_ENVS = 4
GUIDE_EPSILON = 0.1
ALGOS: dict[str, tuple[type[BaseAlgorithm], dict[str, Any]]] = {
    "PPO": (PPO, {"n_steps": 64, "batch_size": 64, "n_epochs": 10, "learning_rate": 3e-3, "ent_coef": 0.01}),
    "A2C": (A2C, {"n_steps": 16, "learning_rate": 3e-3, "ent_coef": 0.01}),
}
VARIANTS = ("", " + JSRL", " + JSRL-Random")
# Fewer, bigger stages than the default 10: with the hidden roll-in a stage of horizon h costs h guide steps per episode.
JSRL_KWARGS: dict[str, Any] = {"n_stages": 4, "eval_freq": 500, "n_guide_episodes": 20}


class SuccessCurve(BaseCallback):
    """Every ``every`` learner steps: the learner alone, deterministic, on a fresh lock (one episode is exact: the lock
    and the deterministic learner are both deterministic), against the total environment steps so far."""

    def __init__(self, eval_env: gym.Env, every: int, max_env_steps: int) -> None:
        super().__init__()
        self.eval_env = eval_env
        self.every = every
        self.max_env_steps = max_env_steps
        self.curve: list[tuple[int, float]] = []
        self.env_steps = 0
        self._next = every

    def _on_step(self) -> bool:
        # JSRLCallback takes its wrapper out when learn() ends: count while it is in.
        wrapper = find_jsrl_wrapper(self.model.env)
        self.env_steps = self.num_timesteps + (0 if wrapper is None else wrapper.guide_steps)
        if self.num_timesteps >= self._next:
            self._next += self.every
            success, _ = evaluate_policy(self.model, self.eval_env, n_eval_episodes=1)
            self.curve.append((self.env_steps, float(success)))
        return self.env_steps < self.max_env_steps


def run(method: str, horizon: int, seed: int, max_env_steps: int) -> dict:
    import torch as th

    import sb3_jsrl  # noqa: F401  (registers the env in the worker)

    th.set_num_threads(1)
    algo_name, _, variant = method.partition(" + ")
    algo, kwargs = ALGOS[algo_name]
    lock = {"horizon": horizon, "n_actions": N_ACTIONS}
    env = make_vec_env("sb3_jsrl/CombinationLock-v0", n_envs=N_ENVS, env_kwargs=lock, seed=seed)
    model = algo("MlpPolicy", env, policy_kwargs={"net_arch": [16]}, seed=seed, **kwargs)  # type: ignore[arg-type]
    curve = SuccessCurve(Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **lock)), every=500, max_env_steps=max_env_steps)
    callbacks: list[BaseCallback] = [curve]
    jsrl = None
    if variant:
        eval_env = Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **lock))
        guide = CombinationLockGuide.from_env(eval_env, epsilon=GUIDE_EPSILON, seed=seed)
        strategy = "random" if variant == "JSRL-Random" else "curriculum"
        jsrl = JSRLCallback(guide, eval_env=eval_env, strategy=strategy, **JSRL_KWARGS)
        callbacks.insert(0, jsrl)
    start = time.process_time()
    model.learn(max_env_steps, callback=CallbackList(callbacks))
    seconds = time.process_time() - start
    success, _ = evaluate_policy(model, curve.eval_env, n_eval_episodes=1)
    return {
        "method": method,
        "horizon": horizon,
        "seed": seed,
        "env_steps": curve.env_steps,
        "learner_steps": model.num_timesteps,
        "success": float(success),
        "stage": None if jsrl is None else jsrl.curriculum.stage,
        "curve": curve.curve,
        "cpu_seconds": seconds,
    }


def run_job(job: tuple[str, int, int, int]) -> dict:
    return run(*job)


def first_success(curve: list[list[float]]) -> float:
    """:return: total env steps at the first evaluation from which the learner stays successful, or inf"""
    for k, (steps, _) in enumerate(curve):
        if all(success >= 1.0 for _, success in curve[k:]):
            return steps
    return float("inf")


def overhead_run(vec_env: str, h: int | None, steps: int) -> tuple[float, float]:
    """:return: (env steps, learner steps) per second of one PPO run: per CPU second of this process on DummyVecEnv,
    per wall second on SubprocVecEnv (its envs' CPU time is in other processes)"""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    lock = {"horizon": 12, "n_actions": N_ACTIONS}
    cls = DummyVecEnv if vec_env == "DummyVecEnv" else SubprocVecEnv
    clock = time.process_time if cls is DummyVecEnv else time.perf_counter
    env = make_vec_env("sb3_jsrl/CombinationLock-v0", n_envs=N_ENVS, env_kwargs=lock, seed=0, vec_env_cls=cls)
    model = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [16]}, seed=0, **ALGOS["PPO"][1])  # type: ignore[arg-type]
    callback = None
    if h is not None:
        eval_env = Monitor(gym.make("sb3_jsrl/CombinationLock-v0", **lock))
        guide = CombinationLockGuide.from_env(eval_env, epsilon=GUIDE_EPSILON)
        callback = JSRLCallback(guide, eval_env=eval_env, horizons=[h], eval_freq=10**9, n_guide_episodes=1)
    start = clock()
    model.learn(steps, callback=callback)
    seconds = clock() - start
    env.close()
    guide_steps = 0 if callback is None else model.jsrl_state["guide_steps"]
    return (model.num_timesteps + guide_steps) / seconds, model.num_timesteps / seconds


def overhead(steps: int, repeats: int) -> None:
    """Environment steps per second (learner + guide) of PPO alone and PPO + JSRL at fixed horizons, interleaved."""
    import torch as th

    import sb3_jsrl  # noqa: F401

    th.set_num_threads(1)
    settings = [(vec_env, h) for vec_env in ("DummyVecEnv", "SubprocVecEnv") for h in (None, 0, 6, 11)]
    runs: dict[tuple[str, int | None], list[tuple[float, float]]] = {setting: [] for setting in settings}
    for _ in range(repeats):
        for vec_env, h in settings:
            runs[(vec_env, h)].append(overhead_run(vec_env, h, steps))
    print("| setting | env steps/s | learner steps/s | learner steps/s, ratio to plain PPO |")
    print("| --- | --- | --- | --- |")
    for vec_env, h in settings:
        env_rate = statistics.median(rate for rate, _ in runs[(vec_env, h)])
        learner_rate = statistics.median(rate for _, rate in runs[(vec_env, h)])
        plain = statistics.median(rate for _, rate in runs[(vec_env, None)])
        name = f"{vec_env}, PPO" + ("" if h is None else f" + JSRL h = {h}")
        print(f"| {name} | {env_rate:.0f} | {learner_rate:.0f} | {learner_rate / plain:.2f} |")
    print(f"\n{steps} learner steps per run, median of {repeats} interleaved runs")
    print("DummyVecEnv per CPU second, SubprocVecEnv per wall second")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--horizons", type=int, nargs="+", default=[8, 12])
    parser.add_argument("--algos", nargs="+", default=list(ALGOS))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--env-steps", type=int, default=60_000, help="budget of total env steps (learner + guide)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--overhead", action="store_true", help="measure the roll-in's steps per second instead")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved runs per setting of --overhead")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / ".cache" / "on_policy.jsonl")
    args = parser.parse_args()
    if args.overhead:
        overhead(2048, args.repeats)
        return

    methods = [algo + variant for algo in args.algos for variant in VARIANTS]
    jobs = [(m, h, s, args.env_steps) for h in args.horizons for m in methods for s in range(args.seeds)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    results = []
    # One JSON line per finished run: an interrupted benchmark keeps what it measured.
    with Pool(args.workers) as pool, args.out.open("w") as out:
        for result in pool.imap_unordered(run_job, jobs):
            results.append(result)
            out.write(json.dumps(result) + "\n")
            out.flush()

    print(f"Learner alone, deterministic; budget {args.env_steps} env steps (learner + guide), {N_ACTIONS} actions,")
    print(f"{N_ENVS} envs, guide epsilon {GUIDE_EPSILON}, {args.seeds} seeds")
    print("| lock horizon | method | opened at the end | final stage | env steps to stay open (median) | learner steps |")
    print("| --- | --- | --- | --- | --- | --- |")
    for horizon in args.horizons:
        for method in methods:
            rows = [r for r in results if r["horizon"] == horizon and r["method"] == method]
            opened = sum(r["success"] >= 1.0 for r in rows)
            stages = [r["stage"] for r in rows if r["stage"] is not None]
            stage = f"{statistics.mean(stages):.1f}" if stages else "-"
            reach = statistics.median(first_success(r["curve"]) for r in rows)
            reach_text = "never" if np.isinf(reach) else f"{reach:.0f}"
            learner = statistics.mean(r["learner_steps"] for r in rows)
            print(f"| {horizon} | {method} | {opened}/{len(rows)} | {stage} | {reach_text} | {learner:.0f} |")


if __name__ == "__main__":
    main()
