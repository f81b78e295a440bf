"""
Environment steps per second of plain SB3 against the same run with JSRLCallback at h = 0 and h = H (the guide acts on
every step), side by side in one process, for SAC and DQN. Runs are interleaved and repeated, each
ratio taken against the plain run beside it; the median counts, with the interquartile range.

The guide is an untrained model of the same algorithm, so h = H includes a real network forward pass per step; that
inference is timed on its own and reported separately, as is the h = H ratio without it. A third JSRL run has
``RandomGuide`` as guide (uniformly random actions, no network): the floor of h = H, what every guide step costs besides the
guide's own inference. Steps per CPU second of the process, so other jobs on the machine distort the figures less.

Run: ``python benchmarks/overhead.py [--steps 4000] [--repeats 15] [--algorithms SAC DQN]``
"""

import argparse
import statistics
import time
from collections.abc import Callable

import torch as th
from stable_baselines3 import DQN, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

from sb3_jsrl import JSRLCallback
from sb3_jsrl.common.guides import GuideAdapter, RandomGuide

CASES = {
    "SAC": (SAC, "Pendulum-v1", {"learning_starts": 1000}),
    "DQN": (DQN, "CartPole-v1", {"learning_starts": 1000}),
}


def build_run(
    algo: type[BaseAlgorithm],
    make_env: Callable[[int | None], VecEnv],
    kwargs: dict,
    steps: int,
    horizon: int | None,
    network_guide: bool = True,
) -> tuple[BaseAlgorithm, JSRLCallback | None]:
    """
    The runs this benchmark and ``overhead_instructions.py`` measure.

    :param make_env: makes a vectorised env from a seed (``None``: unseeded)
    :param horizon: the guide's horizon, or ``None`` for plain SB3 (no callback)
    :param network_guide: an untrained model of ``algo`` as guide, else ``RandomGuide``
    :return: the model and its JSRL callback
    """
    env = make_env(0)
    model = algo("MlpPolicy", env, seed=0, **kwargs)
    if horizon is None:
        return model, None
    guide = algo("MlpPolicy", make_env(None), seed=1) if network_guide else RandomGuide(env.action_space, seed=1)
    # One guide episode at set-up (its return seeds the stage rule): the set-up is not what is measured here.
    callback = JSRLCallback(
        guide, eval_env=make_env(None), horizons=[horizon], eval_freq=10 * steps, n_guide_episodes=1, verbose=0
    )
    return model, callback


def steps_per_second(
    algo: type[BaseAlgorithm], env_id: str, kwargs: dict, steps: int, horizon: int | None, network_guide: bool = True
) -> float:
    model, callback = build_run(algo, lambda seed: make_vec_env(env_id, seed=seed), kwargs, steps, horizon, network_guide)
    start = time.process_time()
    model.learn(steps, callback=callback)
    return steps / (time.process_time() - start)


def guide_inference_seconds(algo: type[BaseAlgorithm], env_id: str, through_predict: bool, calls: int = 2000) -> float:
    """Seconds per guide call: the adapter's forward pass (numpy for these MLPs), or SB3's ``predict``."""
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


def paired(ratios: list[float]) -> str:
    """:return: the median of per-repeat ratios and their interquartile range"""
    low, _, high = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else (ratios[0],) * 3
    return f"{statistics.median(ratios):.2f} [{low:.2f}, {high:.2f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=4000, help="environment steps per run (the first 1000 are warm-up)")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--algorithms", nargs="+", choices=list(CASES), default=list(CASES))
    args = parser.parse_args()
    th.set_num_threads(1)

    print(
        "| algorithm | plain steps/s | h = 0 | h = H | guide call | SB3 predict | h = H without the call "
        "| h = H, guide without a network |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in args.algorithms:
        algo, env_id, kwargs = CASES[name]
        inference = median_of(args.repeats, lambda algo=algo, env_id=env_id: guide_inference_seconds(algo, env_id, False))
        predict = median_of(args.repeats, lambda algo=algo, env_id=env_id: guide_inference_seconds(algo, env_id, True))
        plain: list[float] = []
        ratios: dict[str, list[float]] = {"h0": [], "hH": [], "without": [], "free": []}
        for _ in range(args.repeats):
            # Interleaved and paired: each run is compared with the plain run next to it, so a slow spell of the
            # machine (CPU seconds here vary by +-20% between identical runs) hits both sides of a ratio alike.
            plain.append(steps_per_second(algo, env_id, kwargs, args.steps, None))
            h_full = steps_per_second(algo, env_id, kwargs, args.steps, 10**9)
            ratios["h0"].append(steps_per_second(algo, env_id, kwargs, args.steps, 0) / plain[-1])
            ratios["hH"].append(h_full / plain[-1])
            ratios["without"].append(1.0 / (1.0 / h_full - inference) / plain[-1])
            ratios["free"].append(steps_per_second(algo, env_id, kwargs, args.steps, 10**9, network_guide=False) / plain[-1])
        print(
            f"| {name} ({env_id}) | {statistics.median(plain):.0f} | {paired(ratios['h0'])} | {paired(ratios['hH'])} "
            f"| {inference * 1e6:.0f} us | {predict * 1e6:.0f} us | {paired(ratios['without'])} | {paired(ratios['free'])} |"
        )
    print(
        f"\n{args.steps} steps per run, {args.repeats} interleaved repeats: the median ratio to the plain run beside it "
        "[interquartile range], per CPU second, torch on 1 thread"
    )


if __name__ == "__main__":
    main()
