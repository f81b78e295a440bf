"""
Environment steps per second of plain SB3 against the same run with JSRLCallback at h = 0 and h = H (the guide acts on
every step), side by side in one process, for SAC and DQN. Runs are interleaved and repeated; the median counts.

The guide is an untrained model of the same algorithm, so h = H includes a real network forward pass per step; that
inference is timed on its own and reported separately, as is the h = H ratio without it. A third JSRL run has a plain
function as guide (uniformly random actions, no network): the floor of h = H, what every guide step costs besides the
guide's own inference. Steps per CPU second of the process, so other jobs on the machine distort the figures less.

Run: ``python benchmarks/overhead.py [--steps 5000] [--repeats 3] [--algorithms SAC DQN]``
"""

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env

from sb3_jsrl import JSRLCallback
from sb3_jsrl.common.guides import GuideAdapter

CASES = {
    "SAC": (SAC, "Pendulum-v1", {"learning_starts": 1000}),
    "DQN": (DQN, "CartPole-v1", {"learning_starts": 1000}),
}


def random_actions(action_space: spaces.Space) -> Callable[[np.ndarray], np.ndarray]:
    """:return: a guide without a network: one uniformly random action per sub-env"""
    rng = np.random.default_rng(1)
    if isinstance(action_space, spaces.Discrete):
        return lambda observations: rng.integers(action_space.n, size=len(observations))
    assert isinstance(action_space, spaces.Box)
    low, high = action_space.low, action_space.high
    return lambda observations: rng.uniform(low, high, size=(len(observations), *low.shape)).astype(np.float32)


def steps_per_second(
    algo: type[BaseAlgorithm], env_id: str, kwargs: dict, steps: int, horizon: int | None, network_guide: bool = True
) -> float:
    env = make_vec_env(env_id, seed=0)
    model = algo("MlpPolicy", env, seed=0, **kwargs)
    callback = None
    if horizon is not None:
        guide = algo("MlpPolicy", make_vec_env(env_id), seed=1) if network_guide else random_actions(env.action_space)
        # One guide episode at set-up (its return seeds the stage rule): the set-up is not what is measured here.
        callback = JSRLCallback(
            guide, eval_env=make_vec_env(env_id), horizons=[horizon], eval_freq=10 * steps, n_horizon_episodes=1, verbose=0
        )
    start = time.process_time()
    model.learn(steps, callback=callback)
    return steps / (time.process_time() - start)


def guide_inference_seconds(algo: type[BaseAlgorithm], env_id: str, through_predict: bool, calls: int = 2000) -> float:
    """Seconds per guide call: the adapter's forward pass, or SB3's ``predict`` (what the adapter called before)."""
    env = make_vec_env(env_id)
    guide = algo("MlpPolicy", env, seed=1)
    adapter = GuideAdapter(guide, env)
    act = (lambda obs: guide.predict(obs, deterministic=True)[0]) if through_predict else adapter.act
    obs = env.reset()
    start = time.process_time()
    for _ in range(calls):
        act(obs)
    return (time.process_time() - start) / calls


def median_of(repeats: int, run: Callable[[], float]) -> float:
    return statistics.median(run() for _ in range(repeats))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=5000, help="environment steps per run (the first 1000 are warm-up)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--algorithms", nargs="+", choices=list(CASES), default=list(CASES))
    args = parser.parse_args()
    th.set_num_threads(1)

    print(
        "| algorithm | plain steps/s | h = 0 | ratio | h = H | ratio | guide call | SB3 predict | h = H without the call "
        "| h = H, guide without a network |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in args.algorithms:
        algo, env_id, kwargs = CASES[name]
        results: dict[str, list[float]] = {"plain": [], "h0": [], "hH": [], "free": []}
        for _ in range(args.repeats):
            # Interleaved, so a slow spell of the machine hits all three alike.
            results["plain"].append(steps_per_second(algo, env_id, kwargs, args.steps, None))
            results["h0"].append(steps_per_second(algo, env_id, kwargs, args.steps, 0))
            results["hH"].append(steps_per_second(algo, env_id, kwargs, args.steps, 10**9))
            results["free"].append(steps_per_second(algo, env_id, kwargs, args.steps, 10**9, network_guide=False))
        plain, h0, h_full, free = (statistics.median(results[key]) for key in ("plain", "h0", "hH", "free"))
        inference = median_of(args.repeats, lambda algo=algo, env_id=env_id: guide_inference_seconds(algo, env_id, False))
        predict = median_of(args.repeats, lambda algo=algo, env_id=env_id: guide_inference_seconds(algo, env_id, True))
        without_inference = 1.0 / (1.0 / h_full - inference)
        print(
            f"| {name} ({env_id}) | {plain:.0f} | {h0:.0f} | {h0 / plain:.3f} | {h_full:.0f} | {h_full / plain:.3f} "
            f"| {inference * 1e6:.0f} us | {predict * 1e6:.0f} us | {without_inference / plain:.3f} | {free / plain:.3f} |"
        )
    print(f"\n{args.steps} steps per run, median of {args.repeats} interleaved runs, per CPU second, torch on 1 thread")


if __name__ == "__main__":
    main()
