"""
The final policies of a sweep's cells (task, method), evaluated again with many episodes: separates the spread between
seeds from the noise of the sweep's own evaluation (a few episodes per point). Out-of-grid trials (``sb3-jsrl sweep
trial ... --seed 99 --storage other``) are read from further storages and marked as such.

Models are loaded without unpickling (``sb3_jsrl.common.model_loading.load_model``); the evaluation env's seeds
(from 30000 on) are apart from the trial's own train and evaluation seeds. With ``--csv`` every evaluated policy is
kept in that file (rewritten whole after each, so an interrupted run loses at most the policy in progress) and a
second run evaluates only the trials it does not hold yet: run it again as the grid fills.

Run (``MINARI_DATASETS_PATH`` as for the sweep, for IQL models that mixed a dataset):
``python benchmarks/final_success.py runs/pointmaze runs/pointmaze_seed99 --task medium_1k --method iql`` for one
cell, or ``python benchmarks/final_success.py runs/pointmaze --csv experiments/results/pointmaze/final_100.csv`` for
every finished trial; prints Markdown tables (each cell's seeds with the interval a further seed should land in,
then every cell's IQM beside the sweep's).
"""

import argparse
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import sb3_jsrl  # noqa: F401  (registers the package's envs)
from sb3_jsrl.common.evaluation import evaluate_with_success
from sb3_jsrl.common.model_loading import load_model
from sb3_jsrl.sweep.report import _format, _interval, _prediction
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


def finished_trials(storage: Path, tasks: list[str], methods: list[str]) -> Iterator[tuple[str, str, Path, dict[str, Any]]]:
    """:return: the task, method, folder and result of each of the cells' trials with a complete result.json"""
    store = open_storage(storage)
    for task in tasks:
        for method in methods:
            for key in [key.rsplit("/", 1)[0] for key in store.find(f"trials/{task}/{method}", RESULT)]:
                result = read_result(store, key)
                if result is not None:
                    yield task, method, Path(store.locate(key)), result


COLUMNS = ["task", "method", "seed", "in_grid", "sweep_last", "episodes", "successes"]


def read_rows(csv: Path | None, episodes: int) -> list[dict[str, Any]]:
    """:return: the evaluations already in ``csv`` (none if it is not given or does not exist yet)"""
    if csv is None or not csv.exists():
        return []
    rows: list[dict[str, Any]] = pd.read_csv(csv).to_dict("records")
    counts = {int(row["episodes"]) for row in rows}
    if counts - {episodes}:
        raise ValueError(f"{csv} holds evaluations on {sorted(counts)} episodes, not {episodes}: give another --csv")
    return rows


def cell_table(rows: list[dict[str, Any]], episodes: int) -> list[str]:
    """:return: one cell's seeds as Markdown lines, and the grid seeds' mean and spread"""
    lines = [f"| seed | in grid | sweep's last evaluation | {episodes} new episodes [95% Wilson CI] |", "|---|---|---|---|"]
    for row in sorted(rows, key=lambda row: (not row["in_grid"], row["seed"])):
        low, high = wilson_interval(int(row["successes"]), episodes)
        rate = row["successes"] / episodes
        in_grid = "yes" if row["in_grid"] else "no"
        lines.append(f"| {row['seed']} | {in_grid} | {row['sweep_last']:.2f} | {rate:.2f} [{low:.2f}, {high:.2f}] |")
    grid = np.array([row["successes"] / episodes for row in rows if row["in_grid"]])
    predicted = _prediction(grid, (0.0, 1.0))  # a success rate; None below 2 grid seeds
    if predicted is not None:
        low, high = predicted
        lines.append(
            f"\nGrid seeds: mean {grid.mean():.3f}, sd between seeds {grid.std(ddof=1):.3f} (n = {len(grid)}); "
            f"95% prediction interval of a further seed [{low:.2f}, {high:.2f}]"
        )
    return lines


def summary_table(
    cells: dict[tuple[str, str], list[dict[str, Any]]], methods: list[str], episodes: int, reps: int
) -> list[str]:
    """
    :param methods: the sweep's methods: a method's bootstrap is seeded with its index, as in the sweep's report, so the
        sweep column repeats the report's intervals
    :return: every cell's IQM [95% stratified bootstrap CI] over its grid seeds, the sweep's and the re-evaluation's
    """
    lines = [
        f"| task | method | seeds | sweep's last evaluation: IQM [95% CI] | {episodes} new episodes: IQM [95% CI] |",
        "|---|---|---|---|---|",
    ]
    for (task, method), rows in cells.items():
        grid = sorted((row for row in rows if row["in_grid"]), key=lambda row: row["seed"])
        if not grid:
            continue
        index = methods.index(method)
        last = _interval(np.array([[row["sweep_last"]] for row in grid]), reps, index)
        new = _interval(np.array([[row["successes"] / episodes] for row in grid]), reps, index)
        lines.append(f"| {task} | {method} | {len(grid)} | {_format(last)} | {_format(new)} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("storages", type=Path, nargs="+", help="the sweep's storage first, then out-of-grid ones")
    parser.add_argument("--task", help="one task (default: all of the sweep's)")
    parser.add_argument("--method", help="one method (default: all of the sweep's)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--csv", type=Path, help="keep the evaluations here and evaluate only the trials it lacks")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap resamples for the IQM's interval")
    args = parser.parse_args()
    sweep = json.loads((args.storages[0] / "sweep.json").read_text())
    grid_seeds = set(sweep["seeds"])
    tasks = [args.task] if args.task else list(sweep["tasks"])
    methods = [args.method] if args.method else list(sweep["methods"])
    rows = read_rows(args.csv, args.episodes)
    done = {(row["task"], row["method"], row["seed"], row["in_grid"]) for row in rows}
    for storage in args.storages:
        for task, method, trial, result in finished_trials(storage, tasks, methods):
            in_grid = storage == args.storages[0] and result["seed"] in grid_seeds
            if (task, method, result["seed"], in_grid) in done:
                continue
            seed, last, successes = final_success(trial, result, args.episodes)
            row = {"task": task, "method": method, "seed": seed, "in_grid": in_grid, "sweep_last": last}
            rows.append({**row, "episodes": args.episodes, "successes": successes})
            if args.csv is not None:
                open_storage(args.csv.parent).write(args.csv.name, pd.DataFrame(rows, columns=COLUMNS).to_csv(index=False))
    cells: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in rows:
        if row["task"] in tasks and row["method"] in methods:
            cells.setdefault((row["task"], row["method"]), []).append(row)
    for (task, method), cell_rows in cells.items():
        print(f"\n### {task} / {method}\n")
        print("\n".join(cell_table(cell_rows, args.episodes)))
    print("\n" + "\n".join(summary_table(cells, list(sweep["methods"]), args.episodes, args.reps)))


if __name__ == "__main__":
    main()
