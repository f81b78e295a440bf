"""
The final policies of one sweep cell (task, method), evaluated again with many episodes: separates the spread between
seeds from the noise of the sweep's own evaluation (a few episodes per point). Out-of-grid trials (``sb3-jsrl sweep
trial ... --seed 99 --storage other``) are read from further storages and marked as such.

Models are loaded without unpickling (``sb3_jsrl.common.model_loading.load_model``); the evaluation env's seeds
(from 30000 on) are apart from the trial's own train and evaluation seeds.

Run: ``python benchmarks/final_success.py runs/pointmaze runs/pointmaze_seed99 --task medium_1k --method iql``
(``MINARI_DATASETS_PATH`` as for the sweep, for IQL models that mixed a dataset); prints a Markdown table.
"""

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

import sb3_jsrl  # noqa: F401  (registers the package's envs)
from sb3_jsrl.common.evaluation import evaluate_with_success
from sb3_jsrl.common.model_loading import load_model
from sb3_jsrl.sweep.storage import RESULT, open_storage, read_result
from sb3_jsrl.sweep.trial import _single_env, algorithm_class

EVAL_SEED_OFFSET = 30_000


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """:return: the 95% Wilson score interval of a success rate"""
    centre = (successes + z * z / 2) / (n + z * z)
    half = z * math.sqrt(successes * (n - successes) / n + z * z / 4) / (n + z * z)
    return centre - half, centre + half


def final_success(trial: Path, result: dict[str, Any], n_episodes: int) -> tuple[int, float, int]:
    """
    :param trial: the trial's folder
    :param result: its complete result.json
    :return: the trial's seed, its last success rate in the sweep, and its successes in ``n_episodes`` new episodes
    """
    config = result["config"]
    env = _single_env(config, config["seed"] + EVAL_SEED_OFFSET)
    model = load_model(algorithm_class(config["algo"]), trial / "model.zip", env=env, device="cpu")
    _, successes = evaluate_with_success(model, env, n_episodes)
    env.close()
    if successes is None:
        raise ValueError(f"{config['env']} reports no success in its final infos; this benchmark needs success rates")
    return int(config["seed"]), float(result["curve"][-1][2]), int(sum(successes))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("storages", type=Path, nargs="+", help="the sweep's storage first, then out-of-grid ones")
    parser.add_argument("--task", required=True)
    parser.add_argument("--method", required=True)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    grid_seeds = set(json.loads((args.storages[0] / "sweep.json").read_text())["seeds"])
    print(f"| seed | in grid | sweep's last evaluation | {args.episodes} new episodes [95% Wilson CI] |")
    print("|---|---|---|---|")
    rates: dict[bool, list[float]] = {True: [], False: []}
    for storage in args.storages:
        store = open_storage(storage)
        keys = [key.rsplit("/", 1)[0] for key in store.find(f"trials/{args.task}/{args.method}", RESULT)]
        finished = [(key, result) for key in keys if (result := read_result(store, key)) is not None]
        for key, result in sorted(finished, key=lambda item: item[1]["seed"]):
            seed, last, successes = final_success(Path(store.locate(key)), result, args.episodes)
            low, high = wilson_interval(successes, args.episodes)
            in_grid = storage == args.storages[0] and seed in grid_seeds
            rate = successes / args.episodes
            rates[in_grid].append(rate)
            print(f"| {seed} | {'yes' if in_grid else 'no'} | {last:.2f} | {rate:.2f} [{low:.2f}, {high:.2f}] |")
    grid = np.array(rates[True])
    if len(grid) > 1:
        print(f"\nGrid seeds: mean {grid.mean():.3f}, sd between seeds {grid.std(ddof=1):.3f} (n = {len(grid)})")


if __name__ == "__main__":
    main()
